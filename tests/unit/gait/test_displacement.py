"""Each swing's rise and travel, integrated from a foot IMU between still stances, on feet of known motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exotask.gait.displacement import level_rotation, swing_displacements
from exotask.recordings.recording import GRAVITY

#: (rise, travel) of each swing, metres: a level stride, a stair climbed, a stair gone down
SWINGS = [(0.0, 1.2), (0.34, 0.6), (-0.34, 0.6)]


def moving_foot(rate: float, mounting: Rotation, stance_s: float = 0.6, swing_s: float = 0.8, pitch: float = 0.6):
    """A foot IMU (acc m/s², gyro rad/s, in a sensor frame turned by ``mounting`` from the foot's) that stands,
    then makes each swing of SWINGS: its position follows a smooth step (no velocity or acceleration at either
    end) while the foot pitches up to ``pitch`` rad and back."""
    acc, gyro = [], []
    stance = int(round(stance_s * rate))
    for swing in [*SWINGS, None]:
        acc.append(np.tile(mounting.inv().apply([0.0, 0.0, GRAVITY]), (stance, 1)))
        gyro.append(np.zeros((stance, 3)))
        if swing is None:
            break
        rise, travel = swing
        tau = np.arange(1, int(round(swing_s * rate))) / (swing_s * rate)
        pp = np.sin(2 * np.pi * tau)[:, None] * (2 * np.pi / swing_s ** 2) * np.array([travel, 0.0, rise])
        theta = pitch * np.sin(np.pi * tau) ** 2
        omega = pitch * np.pi / swing_s * np.sin(2 * np.pi * tau)
        foot = Rotation.from_rotvec(theta[:, None] * [0.0, 1.0, 0.0])
        to_world = foot * mounting  # sensor → world
        acc.append(to_world.inv().apply(pp + [0.0, 0.0, GRAVITY]))
        gyro.append(to_world.inv().apply(omega[:, None] * [0.0, 1.0, 0.0]))
    return np.concatenate(acc), np.concatenate(gyro)


@pytest.mark.parametrize("rate", [100.0, 58.8])
@pytest.mark.parametrize("seed", [0, 1])
def test_each_swings_rise_and_travel_are_recovered_for_any_mounting(rate, seed):
    acc, gyro = moving_foot(rate, Rotation.random(random_state=seed))
    swings = swing_displacements(acc, gyro, rate)
    assert len(swings) == len(SWINGS)
    np.testing.assert_allclose(swings.rise, [r for r, _ in SWINGS], atol=0.02)
    np.testing.assert_allclose(swings.travel, [t for _, t in SWINGS], atol=0.03)
    assert np.all(swings.start < swings.stop) and np.all(swings.stop[:-1] < swings.start[1:])


@pytest.mark.parametrize("up", [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.3, -0.2, 0.9], [1.0, 0.0, 0.0]])
def test_the_level_rotation_takes_the_stance_gravity_to_up(up):
    g = 9.8 * np.asarray(up) / np.linalg.norm(up)
    np.testing.assert_allclose(level_rotation(g).apply(g), [0.0, 0.0, 9.8], atol=1e-9)


def test_a_foot_that_never_moves_has_no_swings_and_bad_shapes_are_refused():
    still = np.tile([0.0, 0.0, GRAVITY], (300, 1))
    none = swing_displacements(still, np.zeros((300, 3)), 100.0)
    assert len(none) == 0 and none.rise.shape == (0,)
    with pytest.raises(ValueError, match=r"\(n, 3\)"):
        swing_displacements(still, np.zeros((300, 2)), 100.0)
