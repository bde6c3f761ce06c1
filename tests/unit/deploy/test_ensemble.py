"""Ensembles: several checkpoints exported as one ONNX graph that combines each task's outputs by the task's own
rule (mean class probabilities, circular mean of gait phase), streamed like one model; members that cannot be
joined are one-line errors."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch

from exotask.deploy.export import export_model
from exotask.errors import ConfigError
from exotask.stream import StreamPredictor
from tests.helpers import PHASE_TOL, PROB_TOL, circular

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")


def changed_copy(ckpt, path, seed: int, meta=None):
    """``ckpt`` saved at ``path`` with every weight moved by seeded noise (another model of the same tasks), its
    description changed by ``meta(description)`` when given."""
    raw = torch.load(ckpt, map_location="cpu", weights_only=True)
    gen = torch.Generator().manual_seed(seed)
    for key, value in raw["state_dict"].items():
        if value.is_floating_point():
            raw["state_dict"][key] = value + 0.05 * value.std().nan_to_num(0.0) * torch.randn(value.shape, generator=gen)
    if meta is not None:
        meta(raw["exotask"])
    torch.save(raw, path)
    return path


@pytest.fixture(scope="module")
def members(gpr, two_task_ckpt, tmp_path_factory):
    """Three models of gait phase and terrain (the shared one, a moved copy, and a terrain head on block 2 of
    another moved copy), each exported alone, and their ensemble: (checkpoints, the members' ONNX files, the
    ensemble's file, its metadata)."""
    from exotask.workflows.transfer import transfer
    from tests.helpers import small_config

    tmp = tmp_path_factory.mktemp("ensemble")
    transfer(changed_copy(gpr, tmp / "gpr2.ckpt", 2), "terrain",
             small_config(tasks={"terrain": {"attach": "block2"}}, transfer={"head": {"epochs": 2}}), tmp / "block2")
    ckpts = [two_task_ckpt, changed_copy(two_task_ckpt, tmp / "m1.ckpt", 1), tmp / "block2" / "model.ckpt"]
    alone = [tmp / f"alone{k}.onnx" for k in range(3)]
    for c, a in zip(ckpts, alone):
        export_model(c, a)
    meta = export_model(ckpts, tmp / "ensemble.onnx")
    return ckpts, alone, tmp / "ensemble.onnx", meta


def test_the_ensemble_combines_each_task_by_its_rule(members, synthetic_set):
    ckpts, alone, ensemble, meta = members
    n = meta["input"]["window_samples"]
    rec = synthetic_set[3]
    ends = np.arange(n - 1, rec.n_samples, 7)
    raw = np.stack([rec.imu[e - n + 1 : e + 1] for e in ends]).astype(np.float32)
    outs = [StreamPredictor(a).predict_windows(raw) for a in alone]
    phase, terrain = StreamPredictor(ensemble).predict_windows(raw)
    angles = np.stack([o[0] for o in outs]) * (2 * np.pi / 100)
    circular_mean = np.arctan2(np.sin(angles).mean(0), np.cos(angles).mean(0)) * (100 / (2 * np.pi)) % 100
    assert circular(phase, circular_mean).max() < PHASE_TOL
    assert np.abs(terrain - np.mean([o[1] for o in outs], axis=0)).max() < PROB_TOL
    # the members differ, so the ensemble is none of them
    assert min(circular(phase, o[0]).max() for o in outs) > 10 * PHASE_TOL
    assert np.allclose(terrain.sum(1), 1, atol=1e-5) and ((phase >= 0) & (phase < 100)).all()


def test_the_ensemble_says_what_it_is_and_what_it_costs(members):
    ckpts, alone, ensemble, meta = members
    assert [m["checkpoint"] for m in meta["ensemble"]["members"]] == [str(c.resolve()) for c in ckpts]
    assert meta["test"] == {} and meta["checkpoint"] is None
    assert all("gait_phase/rmse" in m["test"] for m in meta["ensemble"]["members"])
    assert [m["attach"]["terrain"] for m in meta["ensemble"]["members"]] == ["block4", "block4", "block2"]
    one = StreamPredictor(alone[0]).meta["costs"]
    costs = meta["costs"]
    for part in ("backbone", "gait_phase"):  # block 9 for gait phase: every member runs its whole backbone
        assert costs["parameters"][part] == 3 * one["parameters"][part]
    macs, one_macs = costs["macs_per_update"], one["macs_per_update"]
    assert macs["resampling"] == one_macs["resampling"]  # the input pipeline runs once
    assert macs["backbone"] == 3 * one_macs["backbone"]
    assert costs["parameters"]["terrain"] == sum(StreamPredictor(a).meta["costs"]["parameters"]["terrain"] for a in alone)
    assert costs["parameters"]["terrain"] != 3 * one["parameters"]["terrain"]  # block 2's head reads another shape


def test_an_ensemble_streams_sample_by_sample_as_one_model(members, synthetic_set):
    _, _, ensemble, meta = members
    predictor = StreamPredictor(ensemble)
    rec = synthetic_set[1]
    n = predictor.window
    streamed = [predictor.update(s) for s in rec.imu[: n + 40]]
    assert streamed[n - 2] is None and streamed[-1] is not None
    raw = rec.imu[40 : n + 40][None].astype(np.float32)  # the window of the last streamed sample
    phase, terrain = predictor.predict_windows(raw)
    assert circular(np.array([streamed[-1]["gait_phase"]]), phase).max() < PHASE_TOL
    assert streamed[-1]["terrain"] in meta["tasks"]["terrain"]["class_names"]


def test_members_that_cannot_join_are_one_line_errors(members, gpr, two_task_ckpt, tmp_path, cli):
    from exotask.config import DataSettings
    from exotask.workflows.predict import predict

    ckpts, *_ = members

    def other_classes(meta):
        meta["tasks"]["terrain"]["options"]["classes"] = ["flat", "up", "down"]

    def other_smoothing(meta):
        meta["pipeline"]["smoothing"] = 3

    def other_rate(meta):
        meta["data"]["rates"] = [100.0]

    for change, says in ((other_classes, "other classes of terrain (flat, up, down)"),
                         (other_smoothing, "another input pipeline"), (other_rate, "another training rate")):
        odd = changed_copy(two_task_ckpt, tmp_path / f"{change.__name__}.ckpt", 3, change)
        with pytest.raises(ConfigError, match=rf"--ckpt {re.escape(str(odd))}: cannot join an ensemble with .*{re.escape(says)}"):
            export_model([two_task_ckpt, odd], tmp_path / "x.onnx")
    proc = cli("export", "--ckpt", ckpts[0], "--ckpt", ckpts[1], "--out", tmp_path / "x.onnx", "--quantize", "int8")
    assert proc.returncode != 0 and "--quantize takes one checkpoint, not an ensemble of 2" in proc.stderr
    assert "Traceback" not in proc.stderr
    with pytest.raises(ConfigError, match="exported as ONNX"):
        export_model(ckpts[:2], tmp_path / "x.tflite")
    with pytest.raises(ConfigError, match="cannot join an ensemble with .*: it has no task terrain"):
        export_model([two_task_ckpt, gpr], tmp_path / "x.onnx")
    with pytest.raises(ConfigError, match="the same checkpoint as .*given once each"):
        export_model([ckpts[0], ckpts[1], ckpts[0].parent / ".." / ckpts[0].parent.name / "model.ckpt"],
                     tmp_path / "x.onnx")
    with pytest.raises(ConfigError, match="the same checkpoint as"):
        predict([ckpts[0], ckpts[0]], DataSettings(path="x"), tmp_path / "p")
    assert not list(tmp_path.glob("x.*")) and not (tmp_path / "p").exists()


def test_a_task_that_cannot_be_combined_refuses_with_its_own_words(members, monkeypatch, tmp_path):
    from exotask_plugins.gait_phase import GaitPhaseTask

    def refuse(self, outputs):
        raise NotImplementedError("gait phase of several models is not averaged here")

    monkeypatch.setattr(GaitPhaseTask, "average", refuse)
    ckpts, *_ = members
    with pytest.raises(ConfigError, match="task 'gait_phase' cannot be combined into an ensemble: gait phase of"
                                          " several models is not averaged here"):
        export_model(ckpts[:2], tmp_path / "x.onnx")
    # a classification plugin that does not say how to combine its classes is not averaged by its logits
    from exotask.api import Task
    from exotask.model.classification import ClassificationTask

    monkeypatch.undo()
    monkeypatch.setattr(ClassificationTask, "average", Task.average)
    with pytest.raises(ConfigError, match="task 'terrain' .* has classes but its plugin does not say how to combine"):
        export_model(ckpts[:2], tmp_path / "x.onnx")
    assert not list(tmp_path.iterdir())


def test_the_combining_rules_in_torch():
    from exotask_plugins.gait_phase import GaitPhaseTask, phase_to_vector, vector_to_phase

    from exotask.api import Task
    from exotask.model.classification import ClassificationTask

    logits = torch.randn(4, 5, 3, generator=torch.Generator().manual_seed(0))
    probs = torch.softmax(ClassificationTask.average(None, logits), -1)
    assert torch.allclose(probs, torch.softmax(logits, -1).mean(0), atol=1e-6)
    phases = np.array([[98.0, 1.0, 3.0], [10.0, 20.0, 30.0]])  # per window, three members
    vectors = torch.from_numpy(phase_to_vector(phases.T).astype(np.float32))  # (members, windows, 2)
    scaled = vectors * torch.tensor([1.0, 5.0, 0.2])[:, None, None]  # a vector's length is no vote
    got = vector_to_phase(GaitPhaseTask().average(scaled)).numpy()
    a = phases * (2 * np.pi / 100)
    want = np.arctan2(np.sin(a).mean(1), np.cos(a).mean(1)) * (100 / (2 * np.pi)) % 100
    assert circular(got, want).max() < 1e-3 and circular(got, np.array([0.67, 20.0])).max() < 0.01
    assert torch.equal(Task.average(None, torch.arange(6.0).reshape(3, 2)), torch.tensor([2.0, 3.0]))


def test_export_and_stream_an_ensemble_from_the_command_line(members, tmp_path, cli):
    from exotask.recordings.csvformat import write_folder
    from exotask.recordings.synth import SynthSettings, generate

    ckpts, *_ = members
    write_folder(generate(SynthSettings(subjects=1, cadences=[90], terrains=["stair_ascent"], seconds=5)),
                 tmp_path / "d")
    res = cli("export", *[a for c in ckpts for a in ("--ckpt", c)], "--out", tmp_path / "e.onnx")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "An ensemble of 3 checkpoints" in res.stdout and "input imu (batch, 80, 6)" in res.stdout
    res = cli("stream", "--model", tmp_path / "e.onnx", "--data", tmp_path / "d")
    assert res.returncode == 0, res.stderr
    assert "Update latency over" in res.stdout and "(the ensemble of 3 checkpoints), terrain: samples 171, same class 1," in res.stdout
    res = cli("predict", *[a for c in ckpts[:2] for a in ("--ckpt", c)], "--data", tmp_path / "d", "--out", tmp_path / "p")
    assert res.returncode == 0 and "An ensemble of 2 checkpoints" in res.stdout, res.stdout + res.stderr
    header = next(iter((tmp_path / "p").glob("*.csv"))).read_text().splitlines()[0].split(",")
    assert {"gait_phase", "terrain", "terrain_p_stair_ascent", "gait_phase_true"} <= set(header)


def test_offline_prediction_of_an_ensemble_is_the_exported_graph(members, synthetic_set):
    from exotask.model.checkpoint import load_model
    from exotask.workflows.predict import predict_recording

    ckpts, _, ensemble, _ = members
    rec = synthetic_set[5]
    columns, has = predict_recording([load_model(c) for c in ckpts], rec, ["gait_phase", "terrain"])
    predictor = StreamPredictor(ensemble)
    n = predictor.window
    ends = np.flatnonzero(has)[::5]
    phase, terrain = predictor.predict_windows(np.stack([rec.imu[e - n + 1 : e + 1] for e in ends]))
    assert circular(columns["gait_phase"][ends].astype(float), phase).max() < PHASE_TOL
    names = predictor.tasks["terrain"]["class_names"]
    offline = np.stack([columns[f"terrain_p_{c}"][ends].astype(float) for c in names], 1)
    assert np.abs(offline - terrain).max() < PROB_TOL


def test_evaluate_an_ensemble_on_new_data(members, tmp_path, cli):
    from exotask.config import DataSettings
    from exotask.model.checkpoint import load_model
    from exotask.model.ensemble import EnsembleModule
    from exotask.recordings.csvformat import write_folder
    from exotask.recordings.synth import SynthSettings, generate
    from exotask.workflows.evaluate import evaluate

    ckpts, *_ = members
    write_folder(generate(SynthSettings(subjects=1, cadences=[100], seconds=6, seed=11)), tmp_path / "d")
    with pytest.raises(ConfigError, match="is evaluated on new data: give --data"):
        evaluate(ckpts)
    both = evaluate(ckpts, DataSettings(path=str(tmp_path / "d")))
    alone = [evaluate(c, DataSettings(path=str(tmp_path / "d")))["test"] for c in ckpts]
    assert both["ensemble"] == [str(c) for c in ckpts] and both["checkpoint"] is None
    for key in ("gait_phase/rmse", "terrain/balanced_accuracy"):
        assert np.isfinite(both["test"][key]) and all(both["test"][key] != a[key] for a in alone)
    assert "gait_phase/loss" in alone[0] and not any(k.endswith("loss") for k in both["test"])
    # its forward is the members' outputs averaged by each task's own rule
    loaded = [load_model(c) for c in ckpts]
    module = EnsembleModule([m.module for m in loaded])
    x, scale = torch.randn(4, 6, 200, generator=torch.Generator().manual_seed(1)), torch.randn(4, 12)
    with torch.no_grad():
        got, outs = module(x, None, scale), [m.module(x, None, scale) for m in loaded]
    for t in ("gait_phase", "terrain"):
        assert torch.allclose(got[t], loaded[0].module.tasks[t].average(torch.stack([o[t] for o in outs])))
    res = cli("evaluate", *[a for c in ckpts[:2] for a in ("--ckpt", c)], "--data", tmp_path / "d")
    assert res.returncode == 0 and "An ensemble of 2 checkpoints" in res.stdout and "gait_phase/rmse" in res.stdout
    res = cli("evaluate", "--ckpt", ckpts[0], "--ckpt", ckpts[1])
    assert res.returncode != 0 and "give --data" in res.stderr and "Traceback" not in res.stderr
