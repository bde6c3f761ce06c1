"""Per-person sensor mounting (exotask.recordings.mounting) and its place in `exotask data inspect`."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exotask.recordings.mounting import mounting, parse_posture
from exotask.recordings.recording import GRAVITY, Recording


def person(subject: str, turn_deg: float = 0.0, gain: float = 1.0, seed: int = 0, n: int = 600) -> Recording:
    """A thigh sensor: standing still for the first half (gravity along −x, tilted a few degrees per person),
    then walking (a 1-Hz swing about y); ``turn_deg`` turns the sensor about z, ``gain`` scales its gyroscope."""
    rng = np.random.default_rng(seed)
    tilt = Rotation.from_euler("y", rng.uniform(-5, 5), degrees=True)
    turn = Rotation.from_euler("z", turn_deg, degrees=True)
    acc = np.tile(tilt.apply([-GRAVITY, 0.0, 0.0]), (n, 1)) + rng.normal(0, 0.05, (n, 3))
    gyro = rng.normal(0, 0.02, (n, 3))
    t = np.arange(n // 2) / 60.0
    gyro[n // 2:, 1] += 3.0 * np.sin(2 * np.pi * t)
    acc[n // 2:] += rng.normal(0, 2.0, (n // 2, 3))
    imu = np.concatenate([turn.apply(acc), turn.apply(gyro) * gain], axis=1).astype(np.float32)
    activity = np.array(["standing"] * (n // 2) + ["walking"] * (n - n // 2))
    return Recording(rate=60.0, imu=imu, labels={"activity": activity}, subject=subject, recording_id=f"{subject}_00")


def walking_mask(recs):
    return {r.recording_id: r.labels["activity"] == "walking" for r in recs}


def test_a_turned_sensor_is_flagged_and_the_others_are_not():
    recs = [person(f"{i:02d}", seed=i) for i in range(6)] + [person("15", turn_deg=49.0, seed=9)]
    out = {m.subject: m for m in mounting(recs, ("activity", "standing"), walking_mask(recs))}
    assert out["15"].angle_deg == pytest.approx(49.0, abs=6.0) and "sits turned" in out["15"].flags[0]
    assert all(out[s].angle_deg < 12.0 and not out[s].flags for s in out if s != "15")
    assert out["00"].posture_samples >= 250  # the still standing half only
    np.testing.assert_allclose(np.linalg.norm(out["00"].gravity), 1.0, atol=1e-6)


def test_a_gyroscope_gain_is_flagged_from_walking():
    recs = [person(f"{i:02d}", seed=i) for i in range(5)] + [person("07", gain=4.0, seed=7)]
    out = {m.subject: m for m in mounting(recs, ("activity", "standing"), walking_mask(recs))}
    assert out["07"].rate_ratio == pytest.approx(4.0, rel=0.1) and "4.0× the others'" in out["07"].flags[0]
    assert not out["07"].angle_deg > 12.0  # its gravity is where everyone's is
    assert all(not out[s].flags for s in out if s != "07")


def test_without_the_posture_nothing_is_estimated_or_flagged():
    recs = [person(f"{i:02d}", seed=i) for i in range(4)]
    out = mounting(recs, ("activity", "lying"), None)
    assert all(m.gravity is None and m.angle_deg is None and not m.flags for m in out)
    with pytest.raises(ValueError, match="LABEL=VALUE"):
        parse_posture("standing")
    assert parse_posture(" activity = standing ") == ("activity", "standing")


def test_a_sensor_turned_about_the_vertical_shows_in_its_swing_axis_not_in_gravity():
    recs = [person(f"{i:02d}", seed=i) for i in range(5)] + [person("09", seed=9)]
    turned = person("09", seed=9)  # rebuilt turned about x, the thigh's long axis (vertical while standing)
    imu = turned.imu.astype(np.float64)
    spin = Rotation.from_euler("x", 60, degrees=True)
    imu = np.concatenate([spin.apply(imu[:, :3]), spin.apply(imu[:, 3:])], axis=1).astype(np.float32)
    recs[-1] = Recording(rate=60.0, imu=imu, labels=turned.labels, subject="09", recording_id="09_00")
    out = {m.subject: m for m in mounting(recs, ("activity", "standing"), walking_mask(recs))}
    assert out["09"].angle_deg < 12.0  # standing cannot see a turn about gravity
    assert out["09"].axis_deg == pytest.approx(60.0, abs=8.0) and "turned about the leg" in out["09"].flags[0]
    assert all(out[s].axis_deg < 10.0 and not out[s].flags for s in out if s != "09")
