"""Gait events from foot contact and the paper's piecewise-linear gait-phase labels.

Two events per cycle (Kim et al.): FLP, foot lifting point (first sample off the ground, 0 %), and FSP, foot
stepping point (first sample on the ground, 40 % by default). A cycle runs from one FLP to the next.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from ..errors import DataError
from ..recordings.recording import Recording
from .foot_imu import FootEventSettings, contact_from_events, detect


@dataclass(frozen=True)
class GaitCycles:
    """Complete gait cycles: ``start[k]`` (FLP) < ``strike[k]`` (FSP) < ``end[k]`` (next FLP), sample indices."""

    start: np.ndarray
    strike: np.ndarray
    end: np.ndarray

    def __len__(self) -> int:
        return int(self.start.size)


def hysteresis(signal: np.ndarray, on: float, off: float) -> np.ndarray:
    """Boolean state that turns on above ``on`` and off below ``off`` (``off < on``), vectorised."""
    if not off < on:
        raise ValueError(f"hysteresis needs off < on, got off={off}, on={on}")
    decided = np.full(signal.shape, -1, dtype=np.int64)
    decided[signal > on] = 1
    decided[signal < off] = 0
    idx = np.where(decided >= 0, np.arange(signal.size), -1)
    np.maximum.accumulate(idx, out=idx)
    first = np.flatnonzero(decided >= 0)
    if first.size == 0:
        return np.zeros(signal.shape, dtype=bool)
    idx[idx < 0] = first[0]  # before the first decisive sample: take its state
    return decided[idx] == 1


def _runs(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start indices and lengths of the constant runs of a boolean array."""
    change = np.flatnonzero(np.diff(state.astype(np.int8))) + 1
    starts = np.concatenate(([0], change))
    lengths = np.diff(np.concatenate((starts, [state.size])))
    return starts, lengths


def _fill_short(state: np.ndarray, value: bool, min_len: int) -> np.ndarray:
    """Flip inner runs of ``value`` shorter than ``min_len`` samples (the first and last run are kept)."""
    out = state.copy()
    if out.size == 0 or min_len <= 1:
        return out
    starts, lengths = _runs(out)
    for s, n in zip(starts[1:-1], lengths[1:-1]):
        if out[s] == value and n < min_len:
            out[s : s + n] = not value
    return out


def debounce(contact: np.ndarray, rate: float, min_stance_s: float, min_swing_s: float) -> np.ndarray:
    """Remove contact blips shorter than ``min_stance_s`` and lift-offs shorter than ``min_swing_s``."""
    state = _fill_short(np.asarray(contact, dtype=bool), True, int(round(min_stance_s * rate)))
    return _fill_short(state, False, int(round(min_swing_s * rate)))


def contact_from_fsr(
    fsr: np.ndarray,
    rate: float,
    on: float = 0.2,
    off: float = 0.1,
    min_stance_s: float = 0.2,
    min_swing_s: float = 0.15,
) -> np.ndarray:
    """Foot contact from heel and toe FSR values ``(n, 2)``.

    The summed pressure is scaled to its robust range (2nd–98th percentile) so ``on``/``off`` are fractions of
    it, whatever the sensor's unit; contact starts above ``on`` and ends below ``off``; then contacts and
    lift-offs shorter than the minimum durations are removed.
    """
    total = np.asarray(fsr, dtype=np.float64).sum(axis=1)
    lo, hi = np.percentile(total, [2, 98]) if total.size else (0.0, 0.0)
    if hi - lo <= 1e-9 * max(1.0, abs(hi)):
        return np.zeros(total.shape, dtype=bool)
    state = hysteresis((total - lo) / (hi - lo), on, off)
    return debounce(state, rate, min_stance_s, min_swing_s)


def contact_events(contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """FLP (first sample off the ground) and FSP (first sample on the ground) indices of a 0/1 contact signal."""
    c = np.asarray(contact, dtype=np.int8)
    d = np.diff(c)
    flp = np.flatnonzero(d == -1) + 1
    fsp = np.flatnonzero(d == 1) + 1
    return flp, fsp


def gait_cycles(flp: np.ndarray, fsp: np.ndarray, rate: float, max_cycle_s: float = 3.0) -> GaitCycles:
    """Complete cycles FLP → FSP → FLP with exactly one FSP inside and a plausible duration (≤ ``max_cycle_s``)."""
    flp = np.asarray(flp, dtype=np.int64)
    fsp = np.asarray(fsp, dtype=np.int64)
    if flp.size < 2 or fsp.size == 0:
        empty = np.zeros(0, dtype=np.int64)
        return GaitCycles(empty, empty, empty)
    start, end = flp[:-1], flp[1:]
    first = np.searchsorted(fsp, start, side="right")  # first FSP after the FLP
    after_end = np.searchsorted(fsp, end, side="left")  # FSPs before the next FLP
    one_strike = (after_end - first) == 1
    ok = one_strike & ((end - start) <= max_cycle_s * rate)
    strike = fsp[np.minimum(first, fsp.size - 1)]
    return GaitCycles(start[ok], strike[ok], end[ok])


def phase_labels(n: int, cycles: GaitCycles, fsp_percent: float = 40.0) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample gait phase in % (0 at FLP, ``fsp_percent`` at FSP, linear between) and a validity mask.

    Samples outside complete cycles are not labelled (``valid`` False, phase 0).
    """
    phase = np.zeros(n, dtype=np.float64)
    valid = np.zeros(n, dtype=bool)
    if len(cycles) == 0:
        return phase, valid
    i = np.arange(n)
    k = np.searchsorted(cycles.start, i, side="right") - 1
    inside = (k >= 0) & (i < cycles.end[np.maximum(k, 0)])
    k, i = k[inside], i[inside]
    s, f, e = cycles.start[k], cycles.strike[k], cycles.end[k]
    swing = i < f
    phase_in = np.where(
        swing,
        fsp_percent * (i - s) / (f - s),
        fsp_percent + (100.0 - fsp_percent) * (i - f) / (e - f),
    )
    phase[i] = phase_in
    valid[i] = True
    return phase, valid


class ContactSettings(BaseModel):
    """How foot contact is found in a recording (FSR thresholds, debouncing) and which cycles are kept."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    fsr_on: float = Field(default=0.2, gt=0, lt=1, description="contact starts above this fraction of the FSR range")
    fsr_off: float = Field(default=0.1, gt=0, lt=1, description="contact ends below this fraction (< fsr_on)")
    min_stance_s: float = Field(default=0.2, ge=0, description="shorter contacts are noise")
    min_swing_s: float = Field(default=0.15, ge=0, description="shorter lift-offs are noise")
    max_cycle_s: float = Field(default=3.0, gt=0, description="longer cycles (pauses) are not labelled")
    max_cycle_ratio: float = Field(default=1.6, gt=1, description="cycles longer/shorter than this × the recording's"
                                   " median cycle are masked (a missed or spurious event)")
    stance_range: tuple[float, float] = Field(default=(0.35, 0.85), description="plausible stance fraction of a cycle")
    foot: FootEventSettings = Field(default_factory=FootEventSettings, description="foot-IMU event detection")
    foot_off_shift_s: float = Field(default=0.0, ge=-0.3, le=0.3, description="move every foot-off (FLP) found this"
                                    " many seconds later (negative: earlier): another definition of the event, e.g."
                                    " the toe's last contact where the sensor finds the heel's rise")
    foot_strike_shift_s: float = Field(default=0.0, ge=-0.3, le=0.3, description="move every foot strike (FSP)"
                                       " found this many seconds later (negative: earlier), e.g. foot-flat where the"
                                       " sensor finds the heel's contact")

    @model_validator(mode="after")
    def _order(self) -> ContactSettings:
        if not self.fsr_off < self.fsr_on:
            raise ValueError(f"fsr_off ({self.fsr_off}) must be below fsr_on ({self.fsr_on})")
        return self


def recording_contact(recording: Recording, settings: ContactSettings) -> np.ndarray:
    """Boolean foot contact of a recording: its 0/1 contact channel if present, else from its FSR, else from
    the gait events of its foot IMU."""
    if recording.contact is not None:
        return debounce(recording.contact.astype(bool), recording.rate, settings.min_stance_s, settings.min_swing_s)
    if recording.fsr is not None:
        return contact_from_fsr(
            recording.fsr, recording.rate, settings.fsr_on, settings.fsr_off, settings.min_stance_s, settings.min_swing_s
        )
    if recording.foot_imu is not None:
        ev = detect(recording.foot_imu[:, :3], recording.foot_imu[:, 3:], recording.rate, settings.foot)
        fo, fs = ev.indices()
        # the same minimum durations as a switch's or an FSR's: a lift-off shorter than min_swing_s is no step
        return debounce(contact_from_events(recording.n_samples, fo, fs), recording.rate, settings.min_stance_s,
                        settings.min_swing_s)
    raise DataError(f"{recording.source}: no foot-contact source (fsr_heel/fsr_toe, contact or a foot IMU)")


def plausible(cycles: GaitCycles, settings: ContactSettings) -> np.ndarray:
    """Which cycles have a duration near the recording's median and a plausible stance fraction."""
    if len(cycles) == 0:
        return np.zeros(0, dtype=bool)
    dur = (cycles.end - cycles.start).astype(float)
    med = np.median(dur)
    stance = (cycles.end - cycles.strike) / dur
    lo, hi = settings.stance_range
    return (dur <= med * settings.max_cycle_ratio) & (dur >= med / settings.max_cycle_ratio) & (stance >= lo) & (stance <= hi)


def shifted(events: np.ndarray, seconds: float, recording: Recording) -> np.ndarray:
    """Event indices moved by ``seconds`` (rounded to samples); those moved off the recording are dropped."""
    if seconds == 0:
        return events
    moved = events + int(round(seconds * recording.rate))
    return moved[(moved >= 0) & (moved < recording.n_samples)]


def recording_cycles(recording: Recording, settings: ContactSettings, report: dict | None = None,
                     contact: np.ndarray | None = None) -> GaitCycles:
    """The complete, plausible gait cycles of a recording (implausible ones and cycles touching a faulty
    contact source are dropped; ``report`` receives the counts). ``contact``: the recording's
    :func:`recording_contact`, when the caller has it already."""
    flp, fsp = contact_events(recording_contact(recording, settings) if contact is None else contact)
    flp, fsp = shifted(flp, settings.foot_off_shift_s, recording), shifted(fsp, settings.foot_strike_shift_s, recording)
    cycles = gait_cycles(flp, fsp, recording.rate, settings.max_cycle_s)
    keep = plausible(cycles, settings)
    if recording.contact_valid is not None and len(cycles):
        bad = np.concatenate(([0], np.cumsum(~recording.contact_valid)))
        keep &= (bad[cycles.end] - bad[cycles.start]) == 0
    if report is not None:
        report["cycles"] = report.get("cycles", 0) + int(keep.sum())
        report["masked_cycles"] = report.get("masked_cycles", 0) + int((~keep).sum())
    return GaitCycles(cycles.start[keep], cycles.strike[keep], cycles.end[keep])
