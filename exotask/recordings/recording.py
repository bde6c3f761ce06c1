"""The in-memory recording: what every reader produces and every task's label function consumes."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import DataError

#: The six model-input channels, in order: thigh IMU, sensor frame.
IMU_CHANNELS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
#: Standard gravity in m/s² (accelerometer units, stillness tests, the synthetic set's physics).
GRAVITY = 9.80665
#: Capabilities a recording can provide; tasks declare which they need (``Task.requires``).
IMU = "imu"
CONTACT = "contact"


def label_capability(name: str) -> str:
    """Capability string for a per-sample label column, e.g. ``label:terrain``."""
    return f"label:{name}"


@dataclass(frozen=True, eq=False)
class Recording:
    """One continuous, uniformly sampled recording of one person.

    Attributes:
        rate: sampling rate in Hz.
        imu: ``(n, 6)`` float32 thigh IMU, columns :data:`IMU_CHANNELS` (acc m/s² incl. gravity, gyro rad/s).
        fsr: optional ``(n, 2)`` foot-pressure values (heel, toe), any unit; gait events are found by threshold.
        contact: optional ``(n,)`` 0/1 foot-contact channel (1 = foot on the ground).
        labels: per-sample label columns, each an ``(n,)`` array of strings ("" = unknown), e.g. ``terrain``.
        subject: subject id (splits by subject use it).
        recording_id: unique id of the recording within its data set.
        source: where it came from (a file path, or ``synthetic``), for error messages.
        foot_imu: optional ``(n, 6)`` IMU on the foot of the same side (acc m/s², gyro rad/s, sensor frame);
            gait events are then found from it (:mod:`exotask.gait.foot_imu`).
        input_valid: optional ``(n,)`` bool, False where the model input (thigh IMU) is faulty; windows
            touching such samples are not used.
        notes: one-line notes of what the reader found and did (faults, gaps), for reports.
        session: recordings of one session share it (e.g. the left and the right leg of one walk, read as two
            recordings); a split by recording keeps a session on one side. Default: the recording id.
        side: which leg the IMUs are on ("left", "right"), when the reader knows; for reports.
    """

    rate: float
    imu: np.ndarray
    subject: str
    recording_id: str
    fsr: np.ndarray | None = None
    contact: np.ndarray | None = None
    labels: Mapping[str, np.ndarray] = field(default_factory=dict)
    source: str = "memory"
    foot_imu: np.ndarray | None = None
    input_valid: np.ndarray | None = None
    contact_valid: np.ndarray | None = None
    notes: tuple[str, ...] = ()
    session: str | None = None
    side: str | None = None

    def __post_init__(self) -> None:
        where = self.source
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise DataError(f"{where}: sampling rate must be a positive number of Hz, got {self.rate!r}")
        if self.imu.ndim != 2 or self.imu.shape[1] != len(IMU_CHANNELS):
            raise DataError(f"{where}: imu must have shape (n, 6), got {self.imu.shape}")
        n = self.imu.shape[0]
        _check_finite(self.imu, IMU_CHANNELS, where)
        if self.fsr is not None:
            if self.fsr.shape != (n, 2):
                raise DataError(f"{where}: fsr must have shape ({n}, 2), got {self.fsr.shape}")
            _check_finite(self.fsr, ("fsr_heel", "fsr_toe"), where)
        if self.contact is not None:
            if self.contact.shape != (n,):
                raise DataError(f"{where}: contact must have shape ({n},), got {self.contact.shape}")
            bad = np.flatnonzero((self.contact != 0) & (self.contact != 1))
            if bad.size:
                raise DataError(
                    f"{where}: column 'contact' row {bad[0]}: expected 0 or 1, got {self.contact[bad[0]]!r}"
                )
        if self.foot_imu is not None:
            if self.foot_imu.shape != (n, 6):
                raise DataError(f"{where}: foot_imu must have shape ({n}, 6), got {self.foot_imu.shape}")
            _check_finite(self.foot_imu, tuple("foot_" + c for c in IMU_CHANNELS), where)
        for name in ("input_valid", "contact_valid"):
            mask = getattr(self, name)
            if mask is not None and mask.shape != (n,):
                raise DataError(f"{where}: {name} must have shape ({n},), got {mask.shape}")
        for name, values in self.labels.items():
            if values.shape != (n,):
                raise DataError(f"{where}: label '{name}' must have shape ({n},), got {values.shape}")

    @property
    def session_id(self) -> str:
        return self.session if self.session is not None else self.recording_id

    @property
    def n_samples(self) -> int:
        return int(self.imu.shape[0])

    @property
    def duration(self) -> float:
        return self.n_samples / self.rate

    def provides(self) -> frozenset[str]:
        """The capabilities this recording offers (see :data:`IMU`, :data:`CONTACT`, :func:`label_capability`)."""
        caps = {IMU}
        if self.fsr is not None or self.contact is not None or self.foot_imu is not None:
            caps.add(CONTACT)
        caps.update(label_capability(k) for k in self.labels)
        return frozenset(caps)


def of_subjects(recordings: list[Recording], subjects: list[str] | None, exclude: list[str] | None = None
                ) -> list[Recording]:
    """The recordings of ``subjects`` (None: every subject) but not of ``exclude``: a data setting's subject filters."""
    drop = set(exclude or [])
    return [r for r in recordings if (subjects is None or r.subject in subjects) and r.subject not in drop]


def _check_finite(values: np.ndarray, names: tuple[str, ...], where: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(f"{where}: column '{names[col]}' row {row}: expected a finite number, got {values[row, col]}")
