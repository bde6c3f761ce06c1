"""Mounting correction: gravity onto −x, by the smallest rotation, in the model input only."""

import dataclasses

import numpy as np

from exotask.data import WindowSet
from exotask.orientation import TARGET, gravity_rotation, mean_gravity, rotate, rotation_between
from exotask.synth import SynthSettings, generate
from exotask.windows import PipelineSettings
from exotask_plugins.gait_phase import GaitPhaseTask


def about_y(deg: float) -> np.ndarray:
    t = np.deg2rad(deg)
    return np.array([[np.cos(t), 0, np.sin(t)], [0, 1, 0], [-np.sin(t), 0, np.cos(t)]])


def test_smallest_rotation_is_a_proper_rotation_onto_the_target():
    rng = np.random.default_rng(0)
    for a, b in rng.normal(size=(50, 2, 3)):
        a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
        r = rotation_between(a, b)
        np.testing.assert_allclose(r @ a, b, atol=1e-9)
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-9)
        assert np.isclose(np.linalg.det(r), 1.0)
    r = rotation_between(-TARGET, TARGET)  # opposite vectors: half a turn
    np.testing.assert_allclose(r @ -TARGET, TARGET, atol=1e-9)
    assert np.isclose(np.linalg.det(r), 1.0)


def test_a_tilted_mounting_is_undone():
    rec = generate(SynthSettings(subjects=1, cadences=[100], seconds=8.0, seed=3))[0]
    upright = rotate(rec.imu.astype(np.float64), gravity_rotation(rec.imu, rec.rate))
    np.testing.assert_allclose(mean_gravity(upright, rec.rate), TARGET, atol=1e-6)
    tilted = rotate(upright, about_y(48.0))  # strapped on 48° off in the sagittal plane (HuGaDB subject 15)
    assert mean_gravity(tilted, rec.rate) @ TARGET < 0.7
    np.testing.assert_allclose(rotate(tilted, gravity_rotation(tilted, rec.rate)), upright, atol=1e-5)


def test_window_set_aligns_the_input_only_when_asked():
    rec = generate(SynthSettings(subjects=1, cadences=[100], seconds=8.0, seed=3))[0]
    upright = dataclasses.replace(rec, imu=rotate(rec.imu.astype(np.float64), gravity_rotation(rec.imu, rec.rate)).astype(np.float32))
    tilted = dataclasses.replace(upright, imu=rotate(upright.imu.astype(np.float64), about_y(48.0)).astype(np.float32))
    tasks = {"gait_phase": GaitPhaseTask()}
    on, off = PipelineSettings(stride=8, align_gravity=True), PipelineSettings(stride=8)
    ref = WindowSet([upright], tasks, off).batch(np.arange(12))["x"]
    np.testing.assert_allclose(WindowSet([tilted], tasks, on).batch(np.arange(12))["x"], ref, atol=1e-4)
    assert not np.allclose(WindowSet([tilted], tasks, off).batch(np.arange(12))["x"], ref, atol=1e-2)
