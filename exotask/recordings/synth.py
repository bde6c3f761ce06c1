"""The embedded synthetic data set: thigh IMU + heel/toe FSR of simulated walkers.

Physically motivated rather than a toy:

- a sagittal thigh-angle trajectory per terrain (stairs ascent flexes the hip far more than level walking),
  plus small abduction and axial-rotation components, on the gait cycle measured from foot-off;
- stance ≈ 60–64 % of the cycle, shrinking as cadence rises; cadence from the metronome (steps/min,
  a stride is two steps);
- stride-to-stride variation of duration, amplitude and stance fraction, smoothly interpolated;
- per-subject differences: height (thigh length, sensor position, walking speed), range of motion, posture,
  mounting twist, per-axis gain and bias of the IMU, body weight (FSR amplitude);
- rigid-body kinematics of a sensor on the thigh: hip translation (with vertical oscillation and, on stairs,
  the climb) plus the thigh's rotation give the specific force incl. gravity and the angular rate in the
  sensor frame; white sensor noise on top;
- FSR heel/toe loading patterns per terrain (heel-first on level ground, forefoot-first on stairs);
- or (``contact: foot_imu``) an IMU on the foot of the same leg: the foot's pitch rate is a push-off trough
  ending at foot-off, a swing peak, and a loading trough starting at foot-strike (the shape a foot gyroscope
  shows, Rampp et al. 2014), with the foot still and flat in mid-stance; gravity turns with the foot's pitch,
  the sensor sits turned on the foot (a random mounting per subject), plus small out-of-plane rates and noise.

Deterministic for a seed; ``exotask data synth`` writes it as the generic CSV format.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator
from scipy.interpolate import CubicSpline
from scipy.ndimage import gaussian_filter1d

from .recording import GRAVITY, Recording

TERRAINS = ("level_walking", "stair_ascent", "stair_descent")

# Sagittal thigh angle (deg, flexion +) at % of the cycle from heel strike (0 %), after published
# hip-kinematics curves for each terrain; the last point closes the cycle.
_TEMPLATES = {
    "level_walking": ([0, 10, 30, 50, 60, 75, 87, 100], [25, 22, 5, -10, -5, 15, 28, 25]),
    "stair_ascent": ([0, 15, 35, 55, 65, 75, 88, 100], [60, 50, 30, 10, 8, 30, 65, 60]),
    "stair_descent": ([0, 15, 40, 55, 65, 80, 92, 100], [20, 27, 12, 5, 12, 35, 28, 20]),
}
_STANCE_AT_70 = {"level_walking": 0.64, "stair_ascent": 0.66, "stair_descent": 0.63}
_TEMPLATE_STANCE = 0.60  # the templates put toe-off at 60 %
_SPLINES = {k: CubicSpline(np.array(x, float), np.array(y, float), bc_type="periodic") for k, (x, y) in _TEMPLATES.items()}


class SynthSettings(BaseModel):
    """What the synthetic data set contains."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    subjects: int = Field(default=5, ge=1, le=100, description="simulated people")
    terrains: list[str] = Field(default=list(TERRAINS), min_length=1, description="level_walking, stair_ascent, stair_descent: one recording each per cadence")
    cadences: list[float] = Field(default=[70, 90, 110, 130], min_length=1, description="steps per minute")
    seconds: float = Field(default=20.0, gt=2, description="duration of each recording")
    rate: float = Field(default=50.0, ge=20, le=1000, description="sampling rate in Hz")
    seed: int = Field(default=0, description="same seed, same data")
    contact: Literal["fsr", "foot_imu"] = Field(
        default="fsr", description="the foot sensor simulated: heel/toe FSR, or an IMU on the foot of the same leg"
        " (gait events then come from the foot-IMU event detector)")

    @field_validator("terrains")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        bad = [t for t in v if t not in TERRAINS]
        if bad:
            raise ValueError(f"unknown terrain {bad[0]!r}; allowed: {', '.join(TERRAINS)}")
        return v

    @field_validator("cadences")
    @classmethod
    def _cadence(cls, v: list[float]) -> list[float]:
        if any(not 40 <= c <= 160 for c in v):
            raise ValueError(f"cadences must lie in 40–160 steps/min, got {v}")
        return v


@dataclass(frozen=True)
class SynthTruth:
    """The generator's own event times (seconds): what a contact detector should find."""

    flp_times: np.ndarray
    fsp_times: np.ndarray


@dataclass(frozen=True)
class _Subject:
    sid: str
    height: float
    rom: float
    posture_deg: float
    stance_shift: float
    mount: np.ndarray
    gain: np.ndarray
    acc_bias: np.ndarray
    gyro_bias: np.ndarray
    weight_counts: float


def _rot(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (…, 3, 3) about body axis ``axis`` by ``angle`` (rad)."""
    c, s = np.cos(angle), np.sin(angle)
    m = np.zeros(np.shape(angle) + (3, 3))
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m[..., axis, axis] = 1
    m[..., i, i] = c
    m[..., j, j] = c
    m[..., i, j] = -s
    m[..., j, i] = s
    return m


def _make_subject(i: int, rng: np.random.Generator) -> _Subject:
    twist = np.deg2rad(rng.normal(0, 8, size=3))
    mount = _rot(0, twist[0]) @ _rot(1, twist[1]) @ _rot(2, twist[2])
    return _Subject(
        sid=f"S{i + 1:02d}",
        height=rng.uniform(1.55, 1.90),
        rom=rng.uniform(0.85, 1.15),
        posture_deg=rng.normal(0, 4),
        stance_shift=rng.normal(0, 0.015),
        mount=mount,
        gain=rng.uniform(0.97, 1.03, size=6),
        acc_bias=rng.normal(0, 0.15, size=3),
        gyro_bias=rng.normal(0, 0.02, size=3),
        weight_counts=rng.uniform(550, 900),
    )


def _raised(x: np.ndarray, a: np.ndarray, b: np.ndarray, edge: float) -> np.ndarray:
    """1 on [a, b] with raised-cosine edges of width ``edge`` starting at a and ending at b; 0 elsewhere."""
    up = np.clip((x - a) / edge, 0, 1)
    down = np.clip((b - x) / edge, 0, 1)
    return 0.5 - 0.5 * np.cos(np.pi * np.minimum(up, down))


def _recording(subject: _Subject, terrain: str, cadence: float, s: SynthSettings, rng: np.random.Generator):
    over = 10  # kinematics on a 10× finer grid, differentiated numerically, then sampled
    fine_rate = s.rate * over
    stride = 120.0 / cadence  # s; a stride is two steps
    stance = _STANCE_AT_70[terrain] - 0.0007 * (cadence - 70) + subject.stance_shift
    n_strides = int(np.ceil(s.seconds / stride)) + 3
    durations = stride * (1 + 0.025 * rng.standard_normal(n_strides))
    swing_frac = np.clip(1 - stance + 0.01 * rng.standard_normal(n_strides), 0.25, 0.5)
    amplitude = subject.rom * (0.75 + 0.25 * cadence / 100) * (1 + 0.04 * rng.standard_normal(n_strides))
    flp = -rng.uniform(0.3, 1.0) * durations[0] + np.concatenate(([0.0], np.cumsum(durations)))[:-1]
    fsp = flp + swing_frac * durations

    margin = 0.2
    t = np.arange(int(round((s.seconds + 2 * margin) * fine_rate))) / fine_rate - margin
    k = np.clip(np.searchsorted(flp, t, side="right") - 1, 0, n_strides - 1)
    u = (t - flp[k]) / durations[k]  # progress from foot-off
    sw = swing_frac[k]
    # % of the cycle from heel strike, with this stride's swing/stance proportions warped onto the template's
    hs = np.where(u < sw, 100 * _TEMPLATE_STANCE + 100 * (1 - _TEMPLATE_STANCE) * u / sw,
                  100 * _TEMPLATE_STANCE * (u - sw) / (1 - sw))
    hs = np.mod(hs, 100.0)
    mids = flp + durations / 2
    amp = CubicSpline(mids, amplitude)(t)
    spline = _SPLINES[terrain]
    mean = float(np.mean(_TEMPLATES[terrain][1][:-1]))
    theta = np.deg2rad(mean + amp * (spline(hs) - mean) + subject.posture_deg)
    cyc = 2 * np.pi * hs / 100
    abd = np.deg2rad(4 * amp * np.sin(cyc + 0.5))
    axial = np.deg2rad(5 * amp * np.sin(cyc + 1.2))
    # the warp has kinks at the events: soft tissue and joint compliance smooth them (σ = 15 ms)
    sigma = 0.015 * fine_rate
    theta, abd, axial = (gaussian_filter1d(a, sigma, mode="nearest") for a in (theta, abd, axial))

    # world frame: X forward, Y left, Z up; thigh body frame: x up the thigh, y forward, z to the left
    base = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])  # body → world at rest
    R = base @ _rot(2, -theta) @ _rot(1, abd) @ _rot(0, axial)
    dt = 1 / fine_rate
    R_dot = np.gradient(R, dt, axis=0)
    omega_skew = np.einsum("nji,njk->nik", R, R_dot)
    omega = np.stack([omega_skew[:, 2, 1], omega_skew[:, 0, 2], omega_skew[:, 1, 0]], axis=1)

    step_len = {"level_walking": 0.41 * subject.height * (0.75 + 0.25 * cadence / 100),
                "stair_ascent": 0.29, "stair_descent": 0.29}[terrain]
    climb = {"level_walking": 0.0, "stair_ascent": 0.17, "stair_descent": -0.17}[terrain]
    steps_per_s = cadence / 60
    bob = {"level_walking": 0.02, "stair_ascent": 0.03, "stair_descent": 0.025}[terrain]
    hip = np.stack([
        step_len * steps_per_s * t + 0.015 * np.sin(2 * cyc),
        0.02 * np.sin(cyc),
        climb * steps_per_s * t + bob * np.cos(2 * cyc),
    ], axis=1)
    hip = gaussian_filter1d(hip, sigma, axis=0, mode="nearest")
    thigh = 0.245 * subject.height
    offset = np.array([-(thigh - 0.17), 0.07, 0.0])  # sensor 17 cm above the knee, on the front of the thigh
    pos = hip + R @ offset
    acc_world = np.gradient(np.gradient(pos, dt, axis=0), dt, axis=0)
    specific = np.einsum("nji,nj->ni", R, acc_world + np.array([0.0, 0.0, GRAVITY]))

    pick = slice(int(round(margin * fine_rate)), int(round(margin * fine_rate)) + int(round(s.seconds * s.rate)) * over, over)
    acc = specific[pick] @ subject.mount  # sensor frame = thigh frame turned by the mounting twist
    gyr = omega[pick] @ subject.mount
    n = acc.shape[0]
    imu = np.concatenate([acc * subject.gain[:3] + subject.acc_bias, gyr * subject.gain[3:] + subject.gyro_bias], axis=1)
    imu += np.concatenate([rng.normal(0, 0.08, (n, 3)), rng.normal(0, 0.015, (n, 3))], axis=1)
    ts = np.arange(n) / s.rate

    # FSR: stance of stride k runs from fsp[k] to flp[k + 1]
    heel = np.zeros(n)
    toe = np.zeros(n)
    edge = 0.03
    for j in range(n_strides - 1):
        a, b = fsp[j], flp[j + 1]
        if b < ts[0] - 0.1 or a > ts[-1] + 0.1:
            continue
        d = b - a
        load = subject.weight_counts * (1 + 0.05 * rng.standard_normal())
        if terrain == "level_walking":  # heel strike, then roll over to the forefoot
            heel += load * _raised(ts, a, a + 0.6 * d, edge)
            toe += 0.9 * load * _raised(ts, a + 0.15 * d, b, edge)
        else:  # forefoot first on stairs; the heel loads partially in mid-stance
            toe += load * _raised(ts, a, b, edge)
            h0, h1 = (0.2, 0.7) if terrain == "stair_ascent" else (0.15, 0.75)
            heel += 0.45 * load * _raised(ts, a + h0 * d, a + h1 * d, edge)
    fsr = np.stack([heel, toe], axis=1) + rng.uniform(5, 20) + rng.normal(0, 4, (n, 2))

    foot = _foot_imu(ts, flp, fsp, subject, rng) if s.contact == "foot_imu" else None
    rid = f"{subject.sid}_{terrain}_{int(cadence)}"
    rec = Recording(
        rate=s.rate,
        imu=imu.astype(np.float32),
        fsr=fsr.astype(np.float32) if foot is None else None,
        foot_imu=foot,
        labels={"terrain": np.full(n, terrain)},
        subject=subject.sid,
        recording_id=rid,
        source=f"synthetic:{rid}",
    )
    inside = lambda e: e[(e >= 0) & (e <= ts[-1])]  # noqa: E731
    return rec, SynthTruth(inside(flp), inside(fsp))


# the foot's pitch rate (rad/s) around its events: push-off trough before foot-off, loading trough after
# foot-strike (depth, width σ in s); the swing peak's height closes each stride's pitch back to flat
_PUSH_OFF = (3.5, 0.08)
_LOADING = (2.5, 0.03)
#: at foot-off the pitch rate has recovered to this fraction of the push-off trough, at foot-strike it has
#: fallen to this fraction of the loading trough: where the foot-IMU detector places the events (its defaults)
_EVENT_FRACTION = 0.7
_SHIFT = np.sqrt(2 * np.log(1 / _EVENT_FRACTION))  # a Gaussian is at that fraction of its peak this many σ away


def _bump(t: np.ndarray, centre: np.ndarray, sigma: float | np.ndarray, height: np.ndarray) -> np.ndarray:
    sigma = np.broadcast_to(sigma, centre.shape)
    out = np.zeros_like(t)
    for c, sg, h in zip(centre, sigma, height):
        near = np.abs(t - c) < 5 * sg
        out[near] += h * np.exp(-0.5 * ((t[near] - c) / sg) ** 2)
    return out


def _foot_imu(ts: np.ndarray, flp: np.ndarray, fsp: np.ndarray, subject: _Subject, rng: np.random.Generator) -> np.ndarray:
    """``(n, 6)`` acc (m/s², incl. gravity) and gyro (rad/s) of an IMU on the foot, in its turned sensor frame."""
    n_strides = flp.size
    po_depth = _PUSH_OFF[0] * (1 + 0.08 * rng.standard_normal(n_strides))
    ld_depth = _LOADING[0] * (1 + 0.08 * rng.standard_normal(n_strides))
    swing = fsp - flp
    sw_sigma = 0.15 * swing
    # the pitch returns to flat over a stride: the swing peak's area equals the two troughs'
    sw_height = (po_depth * _PUSH_OFF[1] + ld_depth * _LOADING[1]) / sw_sigma
    pitch_rate = (_bump(ts, flp - _SHIFT * _PUSH_OFF[1], _PUSH_OFF[1], -po_depth)
                  + _bump(ts, flp + 0.5 * swing, sw_sigma, sw_height)
                  + _bump(ts, fsp + _SHIFT * _LOADING[1], _LOADING[1], -ld_depth))
    dt = ts[1] - ts[0] if ts.size > 1 else 1.0
    pitch = np.cumsum(pitch_rate) * dt  # toe-up positive, flat in mid-stance
    # foot frame: x forward, y to the left, z up; pitching toe-up turns about -y
    wobble = _bump(ts, flp + 0.5 * swing, sw_sigma, 0.08 * sw_height)
    gyro = np.stack([0.5 * wobble, -pitch_rate, 0.3 * wobble], axis=1)
    forward = np.gradient(_bump(ts, flp + 0.5 * swing, sw_sigma, 1.5 * np.ones(n_strides)), dt)  # speeds up, slows down
    acc = np.stack([GRAVITY * np.sin(pitch) + forward, np.zeros_like(ts), GRAVITY * np.cos(pitch)], axis=1)
    twist = np.deg2rad(rng.normal(0, 15, size=3))
    mount = _rot(0, twist[0]) @ _rot(1, twist[1]) @ _rot(2, twist[2])
    foot = np.concatenate([acc @ mount, gyro @ mount], axis=1)
    foot += np.concatenate([rng.normal(0, 0.1, (ts.size, 3)), rng.normal(0, 0.03, (ts.size, 3))], axis=1)
    return foot.astype(np.float32)


def generate_with_truth(settings: SynthSettings | None = None) -> list[tuple[Recording, SynthTruth]]:
    """Every recording of the synthetic set, with the generator's true event times."""
    s = settings or SynthSettings()
    root = np.random.default_rng(s.seed)
    subjects = [_make_subject(i, root) for i in range(s.subjects)]
    out = []
    for si, subj in enumerate(subjects):
        for ti, terrain in enumerate(s.terrains):
            for ci, cadence in enumerate(s.cadences):
                rng = np.random.default_rng([s.seed, si, ti, ci])
                out.append(_recording(subj, terrain, cadence, s, rng))
    return out


def generate(settings: SynthSettings | None = None) -> list[Recording]:
    """The synthetic recordings (subjects × terrains × cadences), deterministic for ``settings.seed``."""
    return [rec for rec, _ in generate_with_truth(settings)]
