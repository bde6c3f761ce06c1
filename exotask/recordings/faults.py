"""Sensor faults found from the signal itself, so they are masked or excluded rather than trained on.

Checks on raw int16 IMU channels (acc xyz, gyro xyz) of each sensor:

- gyroscope samples pinned at the int16 rails (±32767/−32768): in HuGaDB, amplified ×10 gyroscopes clip
  there; a worn thigh or foot gyroscope never reaches ±2000 °/s in walking. (Accelerometers, ±2 g, also clip
  during normal walking, so a clipped accelerometer sample alone is not a fault.)
- flat-lined stretches: the same raw value for at least ``flat_s`` seconds (a stuck or dead channel);
- a dead channel: constant over the whole recording;
- values outside the int16 range of the sensor (they occur in the published HuGaDB files);
- implausible magnitudes: an accelerometer norm below ``acc_low_g`` g for ``flat_s`` seconds (a worn sensor is
  never in free fall that long).

Faulty samples are widened by ``margin_s`` and masked; a dead sensor, a gyroscope at the rails in more than
``rail_fraction_exclude`` of its samples, or more than ``exclude_fraction`` masked excludes the recording.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from scipy.ndimage import binary_dilation

from .recording import IMU_CHANNELS, Recording


class FaultSettings(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = Field(default=True, description="check the channels for faults at all")
    rail: int = Field(default=32767, description="|raw| at or above this is at the int16 rail")
    flat_s: float = Field(default=1.0, gt=0, description="seconds of one repeated raw value that make a channel stuck")
    acc_low_g: float = Field(default=0.3, ge=0, description="g: an accelerometer norm below this for flat_s is implausible")
    acc_counts_per_g: float = Field(default=16384.0, gt=0, description="raw accelerometer counts per g")
    margin_s: float = Field(default=0.25, ge=0, description="faulty stretches are widened by this many seconds")
    rail_fraction_exclude: float = Field(default=0.05, gt=0, le=1, description="a gyroscope at its rails in more than this fraction of samples excludes the recording")
    exclude_fraction: float = Field(default=0.5, gt=0, le=1, description="a recording with more than this fraction of its samples masked is excluded")


@dataclass(frozen=True)
class Fault:
    sensor: str
    channel: str
    kind: str  # "gyro at rail", "flat-lined", "dead", "implausible magnitude"
    samples: int
    first: int

    def note(self, rate: float) -> str:
        return f"{self.sensor} {self.channel}: {self.kind}, {self.samples} samples from t={self.first / rate:.1f} s"


@dataclass
class Faults:
    n: int
    rate: float
    masks: dict[str, np.ndarray] = field(default_factory=dict)  # sensor → samples to mask (widened)
    found: list[Fault] = field(default_factory=list)
    exclude: list[str] = field(default_factory=list)  # reasons to drop the recording

    def notes(self) -> list[str]:
        return self.exclude + [f.note(self.rate) for f in self.found]


def _runs_of_equal(x: np.ndarray, min_len: int) -> np.ndarray:
    """Mask of samples inside runs of identical values at least ``min_len`` long."""
    out = np.zeros(x.size, dtype=bool)
    if x.size == 0:
        return out
    change = np.flatnonzero(np.diff(x) != 0) + 1
    starts = np.concatenate(([0], change))
    ends = np.concatenate((change, [x.size]))
    for s, e in zip(starts, ends):
        if e - s >= min_len:
            out[s:e] = True
    return out


def find_faults(sensors: dict[str, np.ndarray], rate: float, settings: FaultSettings) -> Faults:
    """Faults of raw ``(n, 6)`` int sensors by name."""
    n = next(iter(sensors.values())).shape[0]
    faults = Faults(n, rate)
    if not settings.enabled:
        return faults
    flat = max(int(round(settings.flat_s * rate)), 2)
    margin = int(round(settings.margin_s * rate))
    for name, raw in sensors.items():
        bad = np.zeros(n, dtype=bool)
        for c, ch in enumerate(IMU_CHANNELS):
            x = raw[:, c].astype(np.int64)
            if n > 1 and np.all(x == x[0]):
                faults.found.append(Fault(name, ch, "dead (constant)", n, 0))
                faults.exclude.append(f"excluded: {name} {ch} is dead (constant over the whole recording)")
                continue
            outside = np.abs(x) > settings.rail + 1
            if outside.any():
                faults.found.append(Fault(name, ch, "outside the sensor's range", int(outside.sum()), int(np.argmax(outside))))
                bad |= outside
            if ch.startswith("gyro"):
                rail = (x >= settings.rail) | (x <= -settings.rail - 1)
                if rail.any():
                    faults.found.append(Fault(name, ch, "gyro at rail", int(rail.sum()), int(np.argmax(rail))))
                    bad |= rail
                    if rail.mean() > settings.rail_fraction_exclude:
                        faults.exclude.append(f"excluded: {name} {ch} at the rails in {100 * rail.mean():.1f} % of samples")
            stuck = _runs_of_equal(x, flat)
            if stuck.any():
                faults.found.append(Fault(name, ch, "flat-lined", int(stuck.sum()), int(np.argmax(stuck))))
                bad |= stuck
        norm = np.linalg.norm(raw[:, :3].astype(np.float64), axis=1) / settings.acc_counts_per_g
        low = norm < settings.acc_low_g
        if low.any():
            runs = _runs_of_equal(low.astype(np.int8), flat) & low
            if runs.any():
                faults.found.append(Fault(name, "acc", "implausible magnitude", int(runs.sum()), int(np.argmax(runs))))
                bad |= runs
        if bad.any() and margin > 0:
            bad = binary_dilation(bad, iterations=margin)
        faults.masks[name] = bad
        if bad.mean() > settings.exclude_fraction:
            faults.exclude.append(f"excluded: {100 * bad.mean():.0f} % of the {name} sensor is faulty")
    return faults


def apply_faults(rec: Recording, faults: Faults, roles: dict[str, str]) -> Recording | None:
    """Mask faulty stretches by role (``"input"``: model input; ``"contact"``: the gait-event source), add notes;
    None when the recording is to be excluded."""
    if faults.exclude:
        return None
    changes: dict = {}
    notes = list(rec.notes)
    for sensor, role in roles.items():
        bad = faults.masks.get(sensor)
        if bad is None or not bad.any():
            continue
        action = "model input masked" if role == "input" else "gait events masked"
        notes.append(f"{sensor}: {100 * bad.mean():.1f} % of samples faulty → {action}")
        key = "input_valid" if role == "input" else "contact_valid"
        current = getattr(rec, key)
        changes[key] = ~bad if current is None else (current & ~bad)
    notes += [f.note(faults.rate) for f in faults.found]
    return dataclasses.replace(rec, notes=tuple(notes), **changes)
