"""Deployment (issue 9): exotask predict, the ONNX export with the pipeline inside, the streaming predictor,
their parity with the checkpoint's torch outputs, and their one-line errors."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")

from exotask.config import parse_config  # noqa: E402
from exotask.data.pipeline import build_windows  # noqa: E402
from exotask.deploy.export import export_model  # noqa: E402
from exotask.errors import CheckpointError, ConfigError  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamError, StreamPredictor, read_metadata  # noqa: E402
from exotask.workflows.fit import fit  # noqa: E402
from exotask.workflows.predict import predict, predict_recording  # noqa: E402
from exotask.workflows.transfer import transfer  # noqa: E402
from exotask_plugins.gait_phase import vector_to_phase  # noqa: E402

quiet = lambda m: None  # noqa: E731
PHASE_TOL = 0.05  # % of the gait cycle
PROB_TOL = 1e-4


def circular(a, b, period=100.0):
    return np.abs((np.asarray(a) - np.asarray(b) + period / 2) % period - period / 2)


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    """Gait phase trained on the default synthetic set (1 epoch, a window every 8th sample) with a terrain head
    transferred onto it: one checkpoint, two tasks."""
    tmp = tmp_path_factory.mktemp("deploy")
    cfg = parse_config({"pipeline": {"stride": 8}, "train": {"epochs": 1, "lr": 1e-3}, "seed": 3,
                        "transfer": {"epochs": 2, "train_cycles": 3}})
    fit(cfg, ["gait_phase"], tmp / "gpr", say=quiet)
    transfer(tmp / "gpr" / "model.ckpt", "terrain", cfg, None, tmp / "both", say=quiet)
    ckpt = tmp / "both" / "model.ckpt"
    meta = export_model(ckpt, tmp / "model.onnx", say=quiet)
    return ckpt, tmp / "model.onnx", meta


@pytest.fixture(scope="module")
def recordings():
    return generate(SynthSettings())  # the synthetic default


def test_onnx_outputs_match_the_checkpoint_on_the_same_windows(model, recordings):
    ckpt, onnx_path, meta = model
    loaded = load_model(ckpt)
    n = meta["input"]["window_samples"]
    assert n == round(1.6 * 50) and meta["input"]["rate_hz"] == 50.0
    predictor = StreamPredictor(onnx_path)
    rng = np.random.default_rng(0)
    for rec in recordings[:: 7]:
        ends = np.sort(rng.choice(np.arange(n - 1, rec.n_samples), size=64, replace=False))
        raw = np.stack([rec.imu[e - n + 1 : e + 1] for e in ends]).astype(np.float32)
        phase_onnx, terrain_onnx = predictor.predict_windows(raw)
        x = torch.from_numpy(build_windows(rec.imu, ends, np.full(ends.size, n), loaded.pipeline))
        with torch.no_grad():
            out = loaded.module(x)
        phase = vector_to_phase(out["gait_phase"]).numpy()
        probs = torch.softmax(out["terrain"], -1).numpy()
        assert circular(phase_onnx, phase).max() < PHASE_TOL
        assert np.abs(terrain_onnx - probs).max() < PROB_TOL
        assert (terrain_onnx.argmax(1) == probs.argmax(1)).all()
        assert ((phase_onnx >= 0) & (phase_onnx < 100)).all()


def test_graph_decoding_equals_training_decoding_across_the_wrap(tmp_path):
    """The gait-phase decoding inside an ONNX graph against training's, for vectors on both sides of 0 %."""
    import onnxruntime as ort

    from exotask_plugins.gait_phase import GaitPhaseTask

    class Decode(torch.nn.Module):
        def forward(self, v):
            return GaitPhaseTask().export_decode(v)

    theta = np.concatenate([np.linspace(-1e-3, 1e-3, 201), np.linspace(0, 2 * np.pi, 1000, endpoint=False)])
    vec = np.stack([np.cos(theta), np.sin(theta)], 1).astype(np.float32) * 0.7  # not unit length: atan2 only
    program = torch.onnx.export(Decode().eval(), (torch.from_numpy(vec[:2]),), input_names=["v"],
                                dynamic_shapes={"v": {0: torch.export.Dim("batch")}}, dynamo=True, verbose=False)
    program.save(str(tmp_path / "d.onnx"))
    got = ort.InferenceSession(str(tmp_path / "d.onnx")).run(None, {"v": vec})[0]
    want = GaitPhaseTask().decode(torch.from_numpy(vec))
    assert circular(got, want).max() < 1e-3 and ((got >= 0) & (got < 100)).all()
    near = np.abs(theta) < 1e-3
    assert (got[near & (theta < 0)] > 99.9).all() and (got[near & (theta > 0)] < 0.1).all()


def test_streaming_equals_predict_on_a_whole_recording(model, recordings, tmp_path):
    ckpt, onnx_path, meta = model
    loaded = load_model(ckpt)
    rec = recordings[5]
    offline, has = predict_recording(loaded, rec, ["gait_phase", "terrain"])
    predictor = StreamPredictor(onnx_path)
    n = predictor.window
    for i, sample in enumerate(rec.imu):
        out = predictor.update(sample)
        if i < n - 1:
            assert out is None and not has[i]
            continue
        assert has[i] and out["window_ok"]
        assert circular(out["gait_phase"], offline["gait_phase"][i]) < PHASE_TOL
        assert out["terrain"] == offline["terrain"][i]
        for c, p in out["terrain_p"].items():
            assert abs(p - offline[f"terrain_p_{c}"][i]) < PROB_TOL
    # a block of samples answers for its newest one; reset starts over
    predictor.reset()
    assert predictor.update(rec.imu[: n - 1]) is None
    out = predictor.update(rec.imu[n - 1 : n + 9])
    assert circular(out["gait_phase"], offline["gait_phase"][n + 8]) < PHASE_TOL


def test_a_non_finite_sample_is_held_and_flagged_not_propagated(model, recordings):
    _, onnx_path, _ = model
    predictor = StreamPredictor(onnx_path)
    n = predictor.window
    imu = recordings[0].imu[: 3 * n].copy()
    imu[n + 5, 2] = np.nan
    imu[n + 6] = np.inf
    flags = []
    for sample in imu:
        out = predictor.update(sample)
        if out is not None:
            assert np.isfinite(out["gait_phase"]) and all(np.isfinite(list(out["terrain_p"].values())))
            flags.append(out["window_ok"])
    flags = np.array(flags)  # outputs start at sample n-1
    bad = np.flatnonzero(~flags) + n - 1
    assert bad[0] == n + 5 and bad[-1] == n + 6 + n - 1  # flagged while a repaired sample is in the window
    assert flags[-1]


def test_metadata_in_the_model_and_beside_it(model):
    ckpt, onnx_path, meta = model
    assert read_metadata(onnx_path) == meta == json.loads(onnx_path.with_suffix(".json").read_text())
    assert meta["input"]["channels"] == ["acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"]
    assert meta["input"]["units"] == ["m/s^2"] * 3 + ["rad/s"] * 3
    assert meta["outputs"] == ["gait_phase", "gait_phase_raw", "terrain", "terrain_raw"]
    assert meta["tasks"]["terrain"]["class_names"] == ["level_walking", "stair_ascent", "stair_descent"]
    assert meta["tasks"]["terrain"]["attach"] == "block4" and meta["tasks"]["gait_phase"]["attach"] == "block9"
    assert meta["plugins"] == [f"exotask {meta['exotask_version']}"]
    assert {"gait_phase/rmse", "terrain/accuracy"} <= set(meta["test"]) and meta["training_rate_hz"] == 50.0
    import onnx

    m = onnx.load(str(onnx_path))
    assert not any(t.data_location == onnx.TensorProto.EXTERNAL for t in m.graph.initializer)  # weights inside
    assert m.graph.input[0].type.tensor_type.shape.dim[0].dim_param  # dynamic batch axis


def test_export_at_another_rate_and_of_chosen_tasks(model, tmp_path):
    ckpt, _, _ = model
    meta = export_model(ckpt, tmp_path / "g.onnx", rate=100, window_seconds=1.5, tasks=["gait_phase"], say=quiet)
    assert meta["input"]["window_samples"] == 150 and meta["input"]["rate_hz"] == 100.0
    assert meta["training_rate_hz"] == 50.0 and meta["outputs"] == ["gait_phase", "gait_phase_raw"]
    out = StreamPredictor(tmp_path / "g.onnx").update(np.zeros((150, 6)))
    assert set(out) == {"gait_phase", "window_ok"}


def test_bad_inputs_are_one_line_errors_and_leave_nothing(model, tmp_path, plugin_path):
    ckpt, onnx_path, _ = model
    with pytest.raises(ConfigError, match="has no task 'stance'; it has gait_phase, terrain"):
        export_model(ckpt, tmp_path / "x.onnx", tasks=["stance"], say=quiet)
    with pytest.raises(ConfigError, match="--rate must be a positive"):
        export_model(ckpt, tmp_path / "x.onnx", rate=0, say=quiet)
    with pytest.raises(ConfigError, match="--window-seconds must be a positive"):
        export_model(ckpt, tmp_path / "x.onnx", window_seconds=-1, say=quiet)
    assert not list(tmp_path.iterdir())
    with pytest.raises(StreamError, match="a sample must have 6 values"):
        StreamPredictor(onnx_path).update(np.zeros(5))
    foreign = tmp_path / "foreign.onnx"
    torch.onnx.export(torch.nn.Linear(6, 2).eval(), (torch.zeros(1, 6),), dynamo=True, verbose=False).save(str(foreign))
    with pytest.raises(StreamError, match="exotask did not write"):
        StreamPredictor(foreign)
    (tmp_path / "junk.onnx").write_text("not a model")
    with pytest.raises(StreamError, match="not an ONNX model"):
        StreamPredictor(tmp_path / "junk.onnx")
    env = {**os.environ, "EXOTASK_DISABLE_TASKS": "terrain"}
    proc = subprocess.run([sys.executable, "-m", "exotask.cli", "predict", "--ckpt", str(ckpt), "--data", "x",
                           "--out", str(tmp_path / "p")], capture_output=True, text=True, env=env)
    err = proc.stderr.strip()
    assert proc.returncode == 2 and "\n" not in err and "pip install exotask" in err and "task 'terrain'" in err
    assert not (tmp_path / "p").exists()


def test_predict_writes_one_csv_per_recording_with_empty_cells_before_the_first_window(model, tmp_path):
    ckpt, _, meta = model
    from exotask.recordings.csvformat import write_folder

    recs = generate(SynthSettings(subjects=1, cadences=[100], seconds=6, seed=9))
    raw = [r.__class__(rate=r.rate, imu=r.imu, subject=r.subject, recording_id=r.recording_id) for r in recs]
    write_folder(raw[:1], tmp_path / "raw")  # a new user's raw thigh IMU: no labels, no contact
    write_folder(recs, tmp_path / "labelled")
    predict(ckpt, tmp_path / "raw", tmp_path / "p1", say=quiet)
    predict(ckpt, tmp_path / "labelled", tmp_path / "p2", tasks=["terrain"], plot=True, say=quiet)
    import csv

    rows = list(csv.DictReader(open(next((tmp_path / "p1").glob("*.csv")))))
    n = meta["input"]["window_samples"]
    assert list(rows[0]) == ["t", "sample", "gait_phase", "terrain", "terrain_p_level_walking",
                             "terrain_p_stair_ascent", "terrain_p_stair_descent"]
    assert all(r["gait_phase"] == "" and r["terrain"] == "" for r in rows[: n - 1])
    assert all(r["gait_phase"] != "" for r in rows[n - 1 :]) and len(rows) == recs[0].n_samples
    assert float(rows[10]["t"]) == pytest.approx(10 / 50)
    rows = list(csv.DictReader(open(tmp_path / "p2" / f"{recs[0].recording_id}.csv")))
    assert "terrain_true" in rows[0] and "gait_phase" not in rows[0] and rows[0]["terrain_true"] == "level_walking"
    assert len(list((tmp_path / "p2").glob("*.png"))) == len(recs)


def test_streaming_needs_neither_torch_nor_lightning(model):
    _, onnx_path, _ = model
    code = ("import sys, numpy as np; from exotask.stream import StreamPredictor;"
            f" p = StreamPredictor({str(onnx_path)!r}); [p.update(np.ones(6)) for _ in range(200)];"
            " bad = [m for m in ('torch', 'lightning', 'torchmetrics', 'pydantic') if m in sys.modules];"
            " assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_export_predict_and_stream_from_the_command_line(model, tmp_path):
    ckpt, _, _ = model
    from typer.testing import CliRunner

    from exotask.cli import app
    from exotask.recordings.csvformat import write_folder

    write_folder(generate(SynthSettings(subjects=1, cadences=[90], terrains=["stair_ascent"], seconds=5)),
                 tmp_path / "d")
    runner = CliRunner()
    res = runner.invoke(app, ["export", "--ckpt", str(ckpt), "--out", str(tmp_path / "m.onnx")])
    assert res.exit_code == 0 and "input imu (batch, 80, 6)" in res.output, res.output
    res = runner.invoke(app, ["stream", "--model", str(tmp_path / "m.onnx"), "--data", str(tmp_path / "d")])
    assert res.exit_code == 0, res.output
    assert "Update latency over" in res.output and "same class 1" in res.output


def test_a_checkpoint_streams_directly_and_a_regression_plugin_exports(model, tmp_path, plugin_path, recordings):
    ckpt, onnx_path, _ = model
    a, b = StreamPredictor(ckpt), StreamPredictor(onnx_path)  # the checkpoint is exported in memory
    for s in recordings[2].imu[:100]:
        oa, ob = a.update(s), b.update(s)
    assert oa == ob
    plugin_path("cadence")
    cfg = parse_config({"transfer": {"epochs": 1, "train_cycles": 3}})
    transfer(ckpt, "cadence", cfg, None, tmp_path / "cad", say=quiet)
    meta = export_model(tmp_path / "cad" / "model.ckpt", tmp_path / "cad.onnx", tasks=["cadence"], say=quiet)
    assert meta["tasks"]["cadence"]["kind"] == "regression" and meta["plugins"] == ["exotask-cadence 0.1.0"]
    out = StreamPredictor(tmp_path / "cad.onnx").update(recordings[0].imu[:100])
    assert isinstance(out["cadence"], float) and np.isfinite(out["cadence"])


def test_terrain_smoothing_is_causal_and_the_same_in_streaming_and_predict(model, recordings):
    from exotask.stream import ProbabilitySmoother
    from exotask.workflows.predict import smooth_probabilities

    p = np.random.default_rng(0).dirichlet(np.ones(3), size=200)
    q = p.copy()
    q[120:] = np.roll(q[120:], 1, axis=1)  # a different future
    a, b = smooth_probabilities(p, 0.5, 50.0), smooth_probabilities(q, 0.5, 50.0)
    np.testing.assert_array_equal(a[:120], b[:120])  # nothing before sample 120 saw what came after it
    assert not np.allclose(a[120:], b[120:])
    np.testing.assert_allclose(smooth_probabilities(p, 0.0, 50.0), p)
    alpha = ProbabilitySmoother(0.5, 50.0, 3).alpha
    np.testing.assert_allclose(a[1], p[0] + alpha * (p[1] - p[0]))
    ckpt, onnx_path, _ = model
    rec = recordings[11]
    offline, _ = predict_recording(load_model(ckpt), rec, ["terrain"], smoothing={"terrain": 0.4})
    predictor = StreamPredictor(onnx_path, smoothing={"terrain": 0.4})
    for i, sample in enumerate(rec.imu):
        out = predictor.update(sample)
        if out is not None:
            assert out["terrain"] == offline["terrain"][i]
            assert all(abs(v - offline[f"terrain_p_{c}"][i]) < PROB_TOL for c, v in out["terrain_p"].items())
    with pytest.raises(StreamError, match="not a classification task"):
        StreamPredictor(onnx_path, smoothing={"gait_phase": 0.5})
