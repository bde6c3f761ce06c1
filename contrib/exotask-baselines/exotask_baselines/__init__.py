"""Gait-phase estimators that controllers use without learning, as exotask estimator plugins
(``exotask.api.PhaseEstimator``, entry-point group ``exotask.estimators``).

- ``adaptive_oscillator``: an adaptive frequency oscillator with a Fourier series of the thigh's sagittal angle
  (Righetti, Buchli and Ijspeert, Physica D 2006; in the form of Ronsse et al., Med. Biol. Eng. Comput. 2011,
  "Oscillator-based assistance of cyclical movements"), integrated sample by sample (explicit Euler). The thigh
  angle is the sagittal gyro integrated with a leak (a high-pass at ``leak_s``), so drift does not accumulate.
  Its phase ``φ₁`` is mapped to exotask's gait phase by a constant offset fit on the training people; its frequency
  stays within the training people's stride frequencies (their 1st–99th percentile, ±10 %), and it holds (no
  output, no adaptation) while the thigh is still, so standing and sitting do not unlearn the gait.
- ``strike_timer_foot`` / ``strike_timer_thigh``: the time since the last detected foot strike divided by the
  previous stride's duration, from the foot IMU (a controller with a foot sensor) or the thigh gyro alone. A
  strike is detected causally as the sagittal rate's first zero crossing after a swing peak (a peak above
  ``peak_fraction`` of the training people's typical swing peak, at least ``min_stride_s`` after the last
  strike); the phase at a detected strike is fit on the training people (the detector's lag and the labels'
  strike position at once). Which sign of the rate is the swing is fit too: the sign whose detections fall at the
  most consistent phase of the training people's labels, one per cycle (on a foot the push-off can be larger
  than the swing).

Every estimator fits on the training people only what its docstring names: the sagittal axis (the gyro axis of
largest variance) and its sign, a threshold, an offset. Nothing is tuned on the people it is tested on.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from exotask.api import PhaseEstimator

__all__ = ["AdaptiveOscillator", "FootStrikeTimer", "ThighStrikeTimer", "circular_mean", "sagittal_axis",
           "stride_seconds"]


def sagittal_axis(gyros: list[np.ndarray]) -> np.ndarray:
    """The unit axis of largest angular-rate variance over the recordings' gyro samples ``(n, 3)``: the sagittal
    axis for a thigh or a foot (walking turns both about it)."""
    g = np.concatenate([x[np.isfinite(x).all(axis=1)] for x in gyros])
    w, v = np.linalg.eigh(np.cov(g.T))
    axis = v[:, np.argmax(w)]
    return axis / np.linalg.norm(axis)


def stride_seconds(phase: np.ndarray, rate: float) -> np.ndarray:
    """The durations (s) of the whole labelled cycles of a phase label ``(n,)`` (%, NaN where unlabelled): from one
    wrap (100 → 0 %) to the next within a labelled stretch."""
    p = np.asarray(phase, dtype=float)
    ok = np.isfinite(p)
    wraps = np.flatnonzero(ok[1:] & ok[:-1] & (np.diff(np.where(ok, p, 0.0)) < -50)) + 1
    if wraps.size < 2:
        return np.zeros(0)
    gaps = np.concatenate(([0], np.cumsum(~ok)))  # unlabelled samples between two wraps: not one cycle
    whole = gaps[wraps[1:]] == gaps[wraps[:-1]]
    return np.diff(wraps)[whole] / rate


def circular_mean(percent: np.ndarray) -> float:
    """The circular mean of phases in % of the cycle, in [0, 100)."""
    a = np.asarray(percent, dtype=float)[np.isfinite(percent)] * (2 * math.pi / 100)
    if a.size == 0:
        return 0.0
    return float(np.mod(math.atan2(np.sin(a).mean(), np.cos(a).mean()) * 100 / (2 * math.pi), 100))


class _Fitted(BaseModel):
    """What fit learned (kept with the estimator; plain numbers)."""

    model_config = ConfigDict(arbitrary_types_allowed=True)
    axis: list[float] = [0.0, 0.0, 1.0]
    sign: float = 1.0
    peak: float = 1.0
    offset: float = 0.0
    f_lo: float = 0.3
    f_hi: float = 3.0


class AdaptiveOscillator(PhaseEstimator):
    """Adaptive frequency oscillator on the thigh's sagittal angle (see the module's documentation)."""

    name = "adaptive_oscillator"
    description = "adaptive oscillator (Fourier series) on the thigh's sagittal angle, offset fit on training people"
    needs = ("imu",)

    class Options(BaseModel):
        model_config = ConfigDict(extra="forbid")
        harmonics: int = Field(default=3, ge=1, le=8, description="Fourier terms of the angle's shape")
        nu_phi: float = Field(default=20.0, gt=0, description="phase coupling gain")
        nu_omega: float = Field(default=20.0, gt=0, description="frequency adaptation gain")
        eta: float = Field(default=2.0, gt=0, description="amplitude learning rate")
        f0_hz: float = Field(default=0.9, gt=0, description="initial stride frequency")
        leak_s: float = Field(default=2.0, gt=0, description="time constant of the angle's leaky integration")
        warmup_s: float = Field(default=8.0, ge=0, description="no phase before this many seconds of a recording")
        still_rad_s: float = Field(default=0.5, ge=0, description="the thigh is still (standing, sitting) while its"
                                   " sagittal rate's RMS over the last second is below this: the oscillator holds")
        rewarm_s: float = Field(default=3.0, ge=0, description="no phase for this long after the thigh moves again")

    def __init__(self, options=None):
        super().__init__(options)
        self.fitted = _Fitted()
        self.reset(100.0)

    def fit(self, recordings, phases) -> None:
        axis = sagittal_axis([r.imu[:, 3:] for r in recordings])
        strides = np.concatenate([stride_seconds(p, r.rate) for r, p in zip(recordings, phases)] or [np.zeros(0)])
        lo, hi = (1 / np.percentile(strides, 99), 1 / np.percentile(strides, 1)) if strides.size else (0.3, 3.0)
        self.fitted = _Fitted(axis=axis.tolist(), f_lo=0.9 * lo, f_hi=1.1 * hi)
        residues = []
        for rec, phase in zip(recordings, phases):
            mine = self.run(rec)
            ok = np.isfinite(mine) & np.isfinite(phase)
            residues.append(phase[ok] - mine[ok])
        self.fitted.offset = circular_mean(np.concatenate(residues)) if residues else 0.0

    def reset(self, rate: float) -> None:
        o = self.options
        self.dt, self.t0 = 1.0 / rate, None
        self.angle = 0.0
        self.power = 0.0             # the sagittal rate's mean square over about the last second
        self.moving_since = None
        self.omega = 2 * math.pi * o.f0_hz
        self.alpha0 = 0.0
        self.alpha = np.full(o.harmonics, 0.1)
        self.phi = np.arange(1, o.harmonics + 1, dtype=float) * 0.0
        self.k = np.arange(1, o.harmonics + 1, dtype=float)

    def update(self, t, sample):
        o, f = self.options, self.fitted
        if self.t0 is None:
            self.t0 = t
        rate = float(np.dot(sample["imu"][3:], f.axis))
        if not math.isfinite(rate):
            rate = 0.0
        self.angle += self.dt * (rate - self.angle / o.leak_s)  # leaky integration: a high-pass at leak_s
        self.power += min(self.dt, 1.0) * (rate * rate - self.power)
        if self.power < o.still_rad_s ** 2:  # still: hold the oscillator, so it does not unlearn the gait
            self.moving_since = None
            return None
        if self.moving_since is None:
            self.moving_since = t
        err = self.angle - (self.alpha0 + float(np.dot(self.alpha, np.sin(self.phi))))
        norm = float(np.abs(self.alpha).sum()) + 1e-6
        cos1 = math.cos(self.phi[0])
        self.phi = self.phi + self.dt * (self.k * self.omega + o.nu_phi * err * np.cos(self.phi) / norm)
        self.omega = min(max(self.omega + self.dt * o.nu_omega * err * cos1 / norm, 2 * math.pi * f.f_lo),
                         2 * math.pi * f.f_hi)
        self.alpha = self.alpha + self.dt * o.eta * err * np.sin(self.phi)
        self.alpha0 += self.dt * o.eta * err
        self.phi = np.mod(self.phi, 2 * math.pi)
        if t - self.t0 < o.warmup_s or (self.moving_since > self.t0 and t - self.moving_since < o.rewarm_s):
            return None
        return float(np.mod(self.phi[0] * 100 / (2 * math.pi) + f.offset, 100.0))


class _StrikeTimer(PhaseEstimator):
    """Time since the last detected strike over the previous stride's duration (see the module's documentation)."""

    stream = "imu"

    class Options(BaseModel):
        model_config = ConfigDict(extra="forbid")
        peak_fraction: float = Field(default=0.4, gt=0, lt=1, description="a swing peak is above this fraction of"
                                     " the training people's typical one (their median stride peak)")
        min_stride_s: float = Field(default=0.6, gt=0, description="no strike sooner than this after the last")
        max_stride_s: float = Field(default=2.5, gt=0, description="a longer stride is not a stride: start again")

    def __init__(self, options=None):
        super().__init__(options)
        self.fitted = _Fitted()
        self.reset(100.0)

    def _rate(self, sample) -> float:
        gyro = sample[self.stream][3:]
        return float(np.dot(gyro, self.fitted.axis)) * self.fitted.sign

    def fit(self, recordings, phases) -> None:
        gyros = [getattr(r, self.stream)[:, 3:] for r in recordings]
        axis = sagittal_axis(gyros)
        g = np.concatenate([x @ axis for x in gyros])
        g = g[np.isfinite(g)]
        cycles = sum(int((np.diff(p[np.isfinite(p)]) < -50).sum()) for p in phases)  # label wraps: one per cycle
        best = None
        for sign in (1.0, -1.0):  # which side of the axis the swing peak lies on: the one whose strikes agree
            # the typical swing peak: the 95th percentile of the signed rate, a robust stand-in for the median peak
            self.fitted = _Fitted(axis=axis.tolist(), sign=sign, peak=float(np.percentile(sign * g, 95)))
            at_strike = self._phases_at_strikes(recordings, phases)
            n = max(len(at_strike), 1)
            # consistent (the phases at the strikes agree: mean resultant length) and one strike per cycle
            a = at_strike * (2 * math.pi / 100)
            agree = float(np.hypot(np.sin(a).mean(), np.cos(a).mean())) if a.size else 0.0
            score = agree * min(n / max(cycles, 1), max(cycles, 1) / n)
            if best is None or score > best[0]:
                best = (score, self.fitted, at_strike)
        self.fitted = best[1]
        self.fitted.offset = circular_mean(best[2])
        self.reset(100.0)

    def _phases_at_strikes(self, recordings, phases) -> np.ndarray:
        """The label's phase at every strike detected on the recordings (with the current fitted axis and sign)."""
        at_strike = []
        for rec, phase in zip(recordings, phases):
            self.reset(rec.rate)
            stream = getattr(rec, self.stream)
            for i in range(rec.n_samples):
                self.update(i / rec.rate, {self.stream: stream[i]})
                if self.just_struck and np.isfinite(phase[i]):
                    at_strike.append(phase[i])
        return np.array(at_strike)

    def reset(self, rate: float) -> None:
        self.armed = False          # a swing peak was seen since the last strike
        self.last_rate = 0.0
        self.strikes: list[float] = []
        self.just_struck = False

    def update(self, t, sample):
        o, f = self.options, self.fitted
        rate = self._rate(sample)
        if not math.isfinite(rate):
            rate = self.last_rate
        self.just_struck = False
        since = t - self.strikes[-1] if self.strikes else math.inf
        if rate > o.peak_fraction * f.peak and since > o.min_stride_s / 2:
            self.armed = True
        if self.armed and self.last_rate > 0 >= rate and since > o.min_stride_s:
            self.strikes = [*self.strikes[-1:], t]
            self.armed, self.just_struck = False, True
        self.last_rate = rate
        if len(self.strikes) < 2:
            return None
        stride = self.strikes[-1] - self.strikes[-2]
        since = t - self.strikes[-1]
        if stride > o.max_stride_s or since > o.max_stride_s:
            return None
        return float(np.mod(f.offset + 100.0 * min(since / stride, 0.99), 100.0))  # a slow stride: no wrap


class FootStrikeTimer(_StrikeTimer):
    name = "strike_timer_foot"
    description = "time since the last foot strike (foot IMU) over the previous stride, phase at strike fit"
    needs = ("foot_imu",)
    stream = "foot_imu"


class ThighStrikeTimer(_StrikeTimer):
    name = "strike_timer_thigh"
    description = "time since the last strike found in the thigh gyro over the previous stride, phase at strike fit"
    needs = ("imu",)
    stream = "imu"
