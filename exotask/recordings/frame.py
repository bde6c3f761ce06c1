"""A sensor's frame and units, mapped into the frame and units the model works in (every reader's ``axes``,
``mirror``, ``acc_unit``/``gyro_unit`` options; docs/reference/data-format.md, "Sensor frames and units").

The model's frame is the frame of its training data. Another lab's IMU sits turned, on the other leg, or reports
g, deg/s or raw counts. :class:`SensorFrame` says how to bring its samples into the model's frame:

- ``axes``: an axis map, the model's x, y and z as signed axes of the sensor (``[-x, z, y]``: the model's x is the
  sensor's −x, its y the sensor's z, its z the sensor's y) or a 3×3 matrix ``M`` (model = ``M`` · sensor) whose
  rows are orthonormal (a rotation, or a rotation and a reflection);
- ``mirror``: a sensor on the other leg, reflected across the sagittal plane: the model's medio-lateral axis
  (``true``: y, as in HuGaDB's frame; or ``x``, ``y``, ``z`` by name: z in the synthetic set's) is negated in the
  acceleration, ``D = diag(1, -1, 1)`` for y, and the angular rate (a pseudo-vector) turns by ``-D``;
- units: ``acc_unit`` m/s2, g or counts (× ``acc_scale`` m/s² per count), ``gyro_unit`` rad/s, deg/s or counts (×
  ``gyro_scale`` rad/s per count).

Acceleration becomes ``A · acc`` and angular rate ``det(A) · A · gyro`` with ``A = D · M`` (a reflection turns a
pseudo-vector the other way), each times its unit's scale: :meth:`SensorFrame.matrices`. The same two matrices are
stored in an exported model's metadata and applied by the streaming predictor, so a map found offline holds on the
robot. After the map, a still sensor must read gravity (9.81 m/s²) within ``GRAVITY_TOLERANCE``, and no angular
rate may exceed ``MAX_RATE`` (a thigh does not turn at 50 rad/s: deg/s read as rad/s): :func:`check_units`.
"""

from __future__ import annotations

import dataclasses
import re
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ..errors import DataError
from .recording import GRAVITY, Recording

#: the reader options :class:`SensorFrame` takes (every reader takes them besides its own)
FRAME_KEYS = ("axes", "mirror", "acc_unit", "gyro_unit", "acc_scale", "gyro_scale")
#: a still sensor's acceleration norm must lie within this fraction of 1 g
GRAVITY_TOLERANCE = 0.3
#: rad/s: no angular rate of a leg segment comes near this (a deg/s signal read as rad/s does)
MAX_RATE = 50.0
STILL_RATE = 0.3  # rad/s
STILL_S = 0.5  # a still stretch lasts this long
MIN_STILL = 25  # samples
#: the reflection across the plane normal to each medio-lateral axis a mirror may name
MIRRORS = {axis: np.diag([-1.0 if a == axis else 1.0 for a in "xyz"]) for axis in "xyz"}
_AXIS = re.compile(r"^\s*([+-]?)\s*([xyz])\s*$")


def axis_matrix(axes: list[Any]) -> np.ndarray:
    """``["-x", "z", "y"]`` (signed axis names) or a 3×3 nested list → the matrix ``M`` (model = M · sensor)."""
    if len(axes) != 3:
        raise ValueError(f"an axis map has 3 entries (the model's x, y, z), got {len(axes)}")
    if all(isinstance(a, str) for a in axes):
        m = np.zeros((3, 3))
        for i, a in enumerate(axes):
            hit = _AXIS.match(a)
            if hit is None:
                raise ValueError(f"axis {a!r} is not one of x, y, z with an optional sign (e.g. -x)")
            m[i, "xyz".index(hit[2])] = -1.0 if hit[1] == "-" else 1.0
        if sorted(abs(m).argmax(axis=1)) != [0, 1, 2]:
            raise ValueError(f"axes {axes} name a sensor axis twice; each of x, y, z once (e.g. [-x, z, y])")
        return m
    try:
        m = np.array(axes, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError("axes must be 3 signed axis names (e.g. [-x, z, y]) or a 3×3 matrix of numbers") from None
    if m.shape != (3, 3) or not np.isfinite(m).all():
        raise ValueError(f"axes must be 3 signed axis names or a 3×3 matrix of finite numbers, got shape {m.shape}")
    err = float(np.abs(m @ m.T - np.eye(3)).max())
    if err > 1e-3:
        raise ValueError(f"the axis matrix is neither a rotation nor a reflection (its rows are not orthonormal:"
                         f" M·Mᵀ is {err:.3g} off the identity)")
    return m


def axes_text(m: np.ndarray, tol_deg: float = 1.0) -> str:
    """The ``-o axes=...`` value of a matrix: signed axis names when it is (within ``tol_deg``) a signed
    permutation, else the matrix rounded to 4 decimals."""
    idx = np.abs(m).argmax(axis=1)
    if sorted(idx) == [0, 1, 2]:
        perm = np.zeros((3, 3))
        perm[np.arange(3), idx] = np.sign(m[np.arange(3), idx])
        if rotation_angle(perm.T @ m) <= tol_deg:
            return "[" + ",".join(("-" if perm[i, idx[i]] < 0 else "") + "xyz"[idx[i]] for i in range(3)) + "]"
    return "[" + ",".join("[" + ",".join(f"{v:.4f}" for v in row) + "]" for row in m) + "]"


def rotation_angle(m: np.ndarray) -> float:
    """Degrees of the rotation ``m`` (its distance from the identity)."""
    return float(np.degrees(np.arccos(np.clip((np.trace(m) - 1) / 2, -1.0, 1.0))))


class SensorFrame(BaseModel):
    """How a reader's sensor axes and units map into the model's frame (reader options of every format)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    axes: list[Any] | None = Field(default=None, description="the model's x, y, z as signed sensor axes (e.g."
                                   " [-x, z, y]) or a 3×3 matrix (model = M · sensor); default: the same axes")
    mirror: bool | Literal["x", "y", "z"] = Field(
        default=False, description="the sensor is on the other leg: reflect it across the sagittal plane, after the axis"
        " map; true: the model's medio-lateral axis is y (HuGaDB's frame: acc y, gyro x and gyro z negated), or name"
        " it (x, y, z; the synthetic set's is z)")
    acc_unit: Literal["m/s2", "g", "counts"] = Field(default="m/s2", description="unit of the accelerometer")
    gyro_unit: Literal["rad/s", "deg/s", "counts"] = Field(default="rad/s", description="unit of the gyroscope")
    acc_scale: float | None = Field(default=None, gt=0, description="m/s² per count (acc_unit: counts)")
    gyro_scale: float | None = Field(default=None, gt=0, description="rad/s per count (gyro_unit: counts)")

    @field_validator("axes")
    @classmethod
    def _valid_axes(cls, axes: list[Any] | None) -> list[Any] | None:
        if axes is not None:
            axis_matrix(axes)
        return axes

    @model_validator(mode="after")
    def _scales(self) -> SensorFrame:
        for kind in ("acc", "gyro"):
            unit, scale = getattr(self, f"{kind}_unit"), getattr(self, f"{kind}_scale")
            if unit == "counts" and scale is None:
                raise ValueError(f"{kind}_unit counts needs {kind}_scale (units per count)")
            if unit != "counts" and scale is not None:
                raise ValueError(f"{kind}_scale applies to {kind}_unit counts only (got {kind}_unit {unit})")
        return self

    @property
    def identity(self) -> bool:
        acc, gyro = self.matrices()
        return bool(np.allclose(acc, np.eye(3)) and np.allclose(gyro, np.eye(3)))

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """``(acc, gyro)`` 3×3 matrices taking sensor samples (in their units) to the model's frame in m/s², rad/s."""
        a = axis_matrix(self.axes) if self.axes is not None else np.eye(3)
        if self.mirror:
            a = MIRRORS["y" if self.mirror is True else self.mirror] @ a
        acc = {"m/s2": 1.0, "g": GRAVITY, "counts": self.acc_scale}[self.acc_unit]
        gyro = {"rad/s": 1.0, "deg/s": np.pi / 180.0, "counts": self.gyro_scale}[self.gyro_unit]
        return a * acc, np.sign(np.linalg.det(a)) * a * gyro

    def apply(self, imu: np.ndarray) -> np.ndarray:
        """``(n, 6)`` acc + gyro samples of the sensor → the model's frame (float32)."""
        acc, gyro = self.matrices()
        imu = np.asarray(imu, dtype=np.float64)
        return np.concatenate([imu[:, :3] @ acc.T, imu[:, 3:] @ gyro.T], axis=1).astype(np.float32)

    def options(self) -> dict[str, Any]:
        """The reader options that make this frame (only the ones that differ from the default)."""
        return self.model_dump(mode="json", exclude_defaults=True)


def split_frame(options: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Reader options → (the :class:`SensorFrame` keys, the reader's own)."""
    frame = {k: v for k, v in options.items() if k in FRAME_KEYS}
    return frame, {k: v for k, v in options.items() if k not in FRAME_KEYS}


def still_samples(imu: np.ndarray, rate: float) -> np.ndarray:
    """Samples inside a stretch of at least ``STILL_S`` whose angular rate stays below ``STILL_RATE`` (a thigh
    that stops turning for an instant mid-stride is not still: its acceleration is anything then)."""
    from scipy.ndimage import minimum_filter1d

    slow = np.linalg.norm(imu[:, 3:], axis=1) < STILL_RATE
    width = max(int(round(STILL_S * rate)), 1)
    return minimum_filter1d(slow.astype(np.uint8), width, mode="nearest").astype(bool) if slow.size else slow


def check_units(imu: np.ndarray, rate: float, source: str, what: str = "thigh IMU") -> None:
    """A one-line :class:`DataError` when the samples cannot be m/s² and rad/s: a still sensor that does not read
    gravity, or an angular rate no leg reaches (see the module's doc)."""
    if imu.shape[0] == 0:
        return
    top = float(np.percentile(np.linalg.norm(imu[:, 3:], axis=1), 99))
    if top > MAX_RATE:
        raise DataError(f"{source}: the {what}'s angular rate reaches {top:.0f} rad/s, more than a leg turns"
                        f" ({MAX_RATE:.0f} rad/s); if the gyroscope reports deg/s or counts, pass -o gyro_unit=deg/s"
                        " (or gyro_unit=counts with gyro_scale)")
    still = still_samples(imu, rate)
    if still.sum() < MIN_STILL:
        return
    norm = float(np.median(np.linalg.norm(imu[still, :3], axis=1)))
    if abs(norm / GRAVITY - 1) > GRAVITY_TOLERANCE:
        raise DataError(f"{source}: the {what}'s accelerometer reads {norm:.4g} while still, expected gravity"
                        f" ({GRAVITY:.2f} m/s²); if it reports g or counts, pass -o acc_unit=g (or acc_unit=counts"
                        " with acc_scale)")


def framed(rec: Recording, frame: SensorFrame) -> Recording:
    """``rec`` with its thigh and foot IMU in the model's frame (``frame`` applied), its units checked."""
    if not frame.identity:
        rec = dataclasses.replace(rec, imu=frame.apply(rec.imu),
                                  foot_imu=None if rec.foot_imu is None else frame.apply(rec.foot_imu))
    valid = rec.input_valid if rec.input_valid is not None else slice(None)
    check_units(rec.imu[valid], rec.rate, rec.source)
    if rec.foot_imu is not None:
        check_units(rec.foot_imu[valid], rec.rate, rec.source, "foot IMU")
    return rec
