"""The gait-phase plugin: phase as a (cos, sin) vector, circular RMSE as a class and its functional twin, labels from
contact, a linear head."""

import numpy as np
import pytest
import torch
from exotask_plugins.gait_phase import GaitPhaseTask, PhaseRMSE, phase_to_vector, vector_to_phase

from exotask.model.metrics import CircularRMSE, circular_difference, circular_rmse
from exotask.recordings.recording import Recording


def test_vector_phase_round_trip():
    phase = np.linspace(0, 99.99, 1000)
    np.testing.assert_allclose(vector_to_phase(phase_to_vector(phase)), phase, atol=1e-9)
    t = torch.tensor([0.0, 12.5, 50.0, 75.0, 99.0], dtype=torch.float64)
    torch.testing.assert_close(vector_to_phase(phase_to_vector(t)), t)


def test_decode_uses_atan2_in_all_quadrants():
    task = GaitPhaseTask()
    out = torch.tensor([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0], [2.0, 2.0]])
    np.testing.assert_allclose(task.decode(out), [0, 25, 50, 75, 12.5], atol=1e-5)


def test_circular_rmse_known_values():
    assert circular_rmse(torch.tensor([99.0]), torch.tensor([1.0])).item() == pytest.approx(2.0)
    assert circular_rmse(torch.tensor([1.0]), torch.tensor([99.0])).item() == pytest.approx(2.0)
    assert circular_rmse(torch.tensor([10.0, 50.0]), torch.tensor([13.0, 46.0])).item() == pytest.approx(np.sqrt(12.5))
    assert circular_difference(torch.tensor(0.0), torch.tensor(60.0)).item() == pytest.approx(40.0)


def test_metric_class_matches_functional_over_batches():
    rng = np.random.default_rng(0)
    p, t = (torch.from_numpy(rng.uniform(0, 100, 300)) for _ in range(2))
    m = CircularRMSE()
    for i in range(0, 300, 64):
        m.update(p[i : i + 64], t[i : i + 64])
    assert m.compute().item() == pytest.approx(circular_rmse(p, t).item())


def test_phase_rmse_on_vectors():
    m = PhaseRMSE()
    m.update(phase_to_vector(torch.tensor([99.0])), phase_to_vector(torch.tensor([1.0])))
    assert m.compute().item() == pytest.approx(2.0)


def test_labels_from_contact_channel():
    contact = np.zeros(300, dtype=np.int8)
    for s in (40, 140, 240):  # swing 40→80 (40 samples), stance 80→140
        contact[s - 60 if s > 40 else 0 : s] = 1
    rec = Recording(rate=50, imu=np.zeros((300, 6), np.float32), subject="s", recording_id="r", contact=contact)
    lab = GaitPhaseTask().labels(rec)
    assert lab.target.shape == (300, 2) and lab.target.dtype == np.float32
    phase = vector_to_phase(lab.target)
    assert phase[40] == pytest.approx(0, abs=1e-4) and lab.valid[40]
    assert phase[80] == pytest.approx(40, abs=1e-4)
    assert not lab.valid[:40].any() and not lab.valid[240:].any()


def test_head_output_is_linear_not_relu():
    head = GaitPhaseTask().build_head((50, 33))
    assert not isinstance(list(head.children())[-1], torch.nn.ReLU)
    assert head(torch.randn(8, 50, 33)).shape == (8, 2)
