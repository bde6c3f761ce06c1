"""Sensor frames: axis maps, the other leg's mirror and units bring a sensor into the model's frame, implausible units
are one line, and the rotation between two sets' frames is found from gravity and the swing axis."""

import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from exotask.contracts.reader import open_data
from exotask.errors import ConfigError, DataError
from exotask.recordings.alignment import AXIS_TURNS, match_frames, signature
from exotask.recordings.csvformat import write_folder
from exotask.recordings.frame import SensorFrame, axes_text, axis_matrix, rotation_angle
from exotask.recordings.recording import GRAVITY
from exotask.recordings.synth import SynthSettings, generate
from tests.helpers import turned


@pytest.fixture(scope="module")
def people():
    return generate(SynthSettings(subjects=4, cadences=[90, 110], seconds=8.0, seed=4))


def test_an_axis_map_names_the_models_axes_as_signed_sensor_axes():
    m = axis_matrix(["-x", "z", "y"])
    np.testing.assert_array_equal(m @ [1.0, 2.0, 3.0], [-1.0, 3.0, 2.0])
    assert axes_text(m) == "[-x,z,y]"
    turn = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    assert axes_text(turn).startswith("[[0.8660,")  # not a turn of the axes: the matrix
    for bad, why in ((["x", "x", "y"], "twice"), (["x", "w", "y"], "not one of x, y, z"),
                     ([[1, 0, 0], [0, 2, 0], [0, 0, 1]], "neither a rotation nor a reflection"), (["x", "y"], "3 entries")):
        with pytest.raises(ValueError, match=why):
            axis_matrix(bad)


def test_acc_turns_as_a_vector_and_the_rate_as_a_pseudo_vector():
    sample = np.array([[1.0, 2.0, 3.0, 0.1, 0.2, 0.3]])
    # the other leg: the HuGaDB reader's right-leg reflection (acc y, gyro x and z negated)
    np.testing.assert_allclose(SensorFrame(mirror=True).apply(sample), [[1, -2, 3, -0.1, 0.2, -0.3]], rtol=1e-6)
    # the synthetic set's medio-lateral axis is z
    np.testing.assert_allclose(SensorFrame(mirror="z").apply(sample), [[1, 2, -3, -0.1, -0.2, 0.3]], rtol=1e-6)
    # a rotation turns both alike; units scale them
    frame = SensorFrame(axes=["y", "-x", "z"], acc_unit="g", gyro_unit="deg/s")
    np.testing.assert_allclose(frame.apply(sample), [[2 * GRAVITY, -GRAVITY, 3 * GRAVITY,
                                                      *np.radians([0.2, -0.1, 0.3])]], rtol=1e-6)
    counts = SensorFrame(acc_unit="counts", acc_scale=GRAVITY / 16384, gyro_unit="counts", gyro_scale=0.001)
    np.testing.assert_allclose(counts.apply([[16384, 0, 0, 1000, 0, 0]]), [[GRAVITY, 0, 0, 1, 0, 0]], rtol=1e-6)
    assert SensorFrame().identity and not frame.identity
    with pytest.raises(ValueError, match="acc_unit counts needs acc_scale"):
        SensorFrame(acc_unit="counts")


def test_every_reader_takes_the_frame_options_and_checks_the_units(tmp_path, people):
    walk = people[:2]
    sensor = axis_matrix(["-x", "z", "y"]).T  # the sensor's axes: the map's inverse
    raw = turned(walk, sensor)
    write_folder(raw, tmp_path / "turned")
    back, _ = open_data(tmp_path / "turned", None, {"axes": ["-x", "z", "y"]})
    by_id = {r.recording_id: r for r in walk}
    for a in back:
        np.testing.assert_allclose(a.imu, by_id[a.recording_id].imu, atol=2e-4)
    with pytest.raises(ConfigError, match="data.options.axes: .*twice"):
        open_data(tmp_path / "turned", None, {"axes": ["x", "x", "z"]})
    # a gyroscope in deg/s read as rad/s turns faster than any leg
    write_folder([dataclasses.replace(walk[0], imu=np.concatenate([walk[0].imu[:, :3], np.degrees(walk[0].imu[:, 3:])],
                                                                   axis=1))], tmp_path / "degrees")
    with pytest.raises(DataError, match="angular rate reaches .* rad/s.*gyro_unit=deg/s"):
        open_data(tmp_path / "degrees")
    assert open_data(tmp_path / "degrees", None, {"gyro_unit": "deg/s"})[0][0].imu.shape == walk[0].imu.shape


def test_twenty_random_rotations_of_recordings_are_recovered_within_5_degrees(people):
    model = signature(people[: len(people) // 2])  # the model's training people
    new = people[len(people) // 2 :]  # other people, whose own mounting differs by a few degrees
    base = match_frames(signature(new), model).rotation
    for q in Rotation.random(20, random_state=7).as_matrix():
        found = match_frames(signature(turned(new, q)), model)
        # the rotation found undoes the turn (model = R · sensor = R · q · model-frame data), the swing's sign too
        assert rotation_angle(found.rotation @ q @ base.T) < 5.0
        assert rotation_angle(found.rotation @ q) < rotation_angle(base) + 5.0


def test_a_turned_and_flipped_sensor_gets_the_axis_map_that_undoes_it(people):
    model = signature(people[:4])
    new = people[4:]
    assert match_frames(signature(new), model).agree  # other people, same mounting: they agree
    rng = np.random.default_rng(3)
    for k in rng.choice(len(AXIS_TURNS), size=20, replace=False):
        q = AXIS_TURNS[k]
        found = match_frames(signature(turned(new, q)), model)
        np.testing.assert_array_equal(found.turn, q.T)
        assert found.agree == bool(np.allclose(q, np.eye(3)))
        assert found.record()["axes"] == axes_text(q.T)
