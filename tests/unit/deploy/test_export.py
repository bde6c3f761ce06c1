"""The ONNX export: the pipeline, one backbone pass and every head inside; parity with the checkpoint; its metadata;
other rates and task subsets; regression plugins; one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from exotask_plugins.gait_phase import vector_to_phase

from exotask.config import parse_config
from exotask.data.pipeline import build_windows
from exotask.deploy.export import export_model
from exotask.errors import ConfigError
from exotask.model.checkpoint import load_model
from exotask.stream import StreamError, StreamPredictor, read_metadata
from exotask.workflows.transfer import transfer
from tests.helpers import PHASE_TOL, PROB_TOL, circular

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")


def test_onnx_outputs_match_the_checkpoint_on_the_same_windows(exported, synthetic_set):
    ckpt, onnx_path, meta = exported
    loaded = load_model(ckpt)
    n = meta["input"]["window_samples"]
    assert n == round(1.6 * 50) and meta["input"]["rate_hz"] == 50.0
    predictor = StreamPredictor(onnx_path)
    rng = np.random.default_rng(0)
    for rec in synthetic_set[:: 7]:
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


def test_metadata_in_the_model_and_beside_it(exported):
    ckpt, onnx_path, meta = exported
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
    # the facts a C program reads, as plain strings (no JSON parser on the board), agree with the JSON
    props = {p.key: p.value for p in m.metadata_props}
    assert props["exotask.input"] == "imu" and float(props["exotask.rate_hz"]) == meta["input"]["rate_hz"]
    assert int(props["exotask.window_samples"]) == meta["input"]["window_samples"] and props["exotask.channels"] == "6"
    assert props["exotask.tasks"].split() == list(meta["tasks"])
    assert props["exotask.classes.terrain"].split(",") == meta["tasks"]["terrain"]["class_names"]
    assert "exotask.classes.gait_phase" not in props
    frame = [float(v) for v in props["exotask.frame"].split()]
    assert frame == [v for key in ("acc_matrix", "gyro_matrix") for row in meta["input"]["frame"][key] for v in row]


def test_export_at_another_rate_and_of_chosen_tasks(exported, tmp_path):
    ckpt, _, _ = exported
    meta = export_model(ckpt, tmp_path / "g.onnx", rate=100, window_seconds=1.5, tasks=["gait_phase"])
    assert meta["input"]["window_samples"] == 150 and meta["input"]["rate_hz"] == 100.0
    assert meta["training_rate_hz"] == 50.0 and meta["outputs"] == ["gait_phase", "gait_phase_raw"]
    out = StreamPredictor(tmp_path / "g.onnx").update(np.zeros((150, 6)))
    assert set(out) == {"gait_phase", "window_ok"}


def test_bad_inputs_are_one_line_errors_and_leave_nothing(exported, tmp_path, plugin_path, cli):
    ckpt, onnx_path, _ = exported
    with pytest.raises(ConfigError, match="has no task 'stance'; it has gait_phase, terrain"):
        export_model(ckpt, tmp_path / "x.onnx", tasks=["stance"])
    with pytest.raises(ConfigError, match="--rate must be a positive"):
        export_model(ckpt, tmp_path / "x.onnx", rate=0)
    with pytest.raises(ConfigError, match="--window-seconds must be a positive"):
        export_model(ckpt, tmp_path / "x.onnx", window_seconds=-1)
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
    proc = cli("predict", "--ckpt", ckpt, "--data", "x", "--out", tmp_path / "p", env={"EXOTASK_DISABLE_TASKS": "terrain"})
    err = proc.stderr.strip()
    assert proc.returncode == 2 and "\n" not in err and "pip install exotask" in err and "task 'terrain'" in err
    assert not (tmp_path / "p").exists()


def test_a_checkpoint_streams_directly_and_a_regression_plugin_exports(exported, tmp_path, plugin_path, synthetic_set):
    ckpt, onnx_path, _ = exported
    a, b = StreamPredictor(ckpt), StreamPredictor(onnx_path)  # the checkpoint is exported in memory
    for s in synthetic_set[2].imu[:100]:
        oa, ob = a.update(s), b.update(s)
    assert oa == ob
    plugin_path("cadence")
    cfg = parse_config({"transfer": {"head": {"epochs": 1}, "shots": {"cycles": 3}}})
    transfer(ckpt, "cadence", cfg, tmp_path / "cad")
    meta = export_model(tmp_path / "cad" / "model.ckpt", tmp_path / "cad.onnx", tasks=["cadence"])
    assert meta["tasks"]["cadence"]["kind"] == "regression" and meta["plugins"] == ["exotask-cadence 0.1.0"]
    out = StreamPredictor(tmp_path / "cad.onnx").update(synthetic_set[0].imu[:100])
    assert isinstance(out["cadence"], float) and np.isfinite(out["cadence"])


def test_the_export_states_what_the_model_costs(exported):
    from exotask.model.checkpoint import load_model

    ckpt, onnx_path, meta = exported
    costs = meta["costs"]
    module = load_model(ckpt).module
    n = meta["input"]["window_samples"]
    assert costs["file_bytes"] == onnx_path.stat().st_size  # its own metadata included
    # gait phase reads block 9: every block of the backbone runs
    assert costs["parameters"]["backbone"] == sum(p.numel() for p in module.backbone.parameters())
    for task in ("gait_phase", "terrain"):
        assert costs["parameters"][task] == sum(p.numel() for p in module.heads[task].parameters())
    assert costs["parameters"]["total"] == sum(v for k, v in costs["parameters"].items() if k != "total")
    macs = costs["macs_per_update"]
    assert macs["resampling"] == meta["pipeline"]["length"] * n * 6
    expected, channels, length = 0, 6, module.backbone.spec.in_length  # no padding, stride 1, then max-pooling
    for block in module.backbone.spec.blocks:
        length -= block.kernel - 1
        expected += block.channels * channels * block.kernel * length
        channels, length = block.channels, length // block.pool
    assert macs["backbone"] == expected
    assert macs["total"] == sum(v for k, v in macs.items() if k != "total")
    assert costs["peak_memory_kib"] is None or costs["peak_memory_kib"] > 0
    assert 0 < costs["latency_ms"]["p50"] <= costs["latency_ms"]["p99"]
