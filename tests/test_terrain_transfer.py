"""Terrain plugin, few-shot splits, frozen-backbone transfer, joint training and the data-efficiency experiment."""

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from exotask.model.checkpoint import load_model
from exotask.config import ExotaskConfig, parse_config
from exotask.data.windowset import WindowSet
from exotask.errors import CheckpointError, ConfigError, DataError, PluginError
from exotask.gait.contact import ContactSettings
from exotask.data.fewshot import cycle_intervals, fewshot_split, piece_intervals
from exotask.data.specs import FewShotSplit
from exotask.recordings.recording import Recording
from exotask.workflows.evaluate import evaluate
from exotask.workflows.fit import fit
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.transfer import transfer
from exotask.data.pipeline import PipelineSettings
from exotask_plugins.terrain import TerrainTask

SYNTH3 = dict(subjects=2, cadences=[100], seconds=10.0, seed=5)  # 3 terrains, ~7 cycles per recording


def config(**over) -> ExotaskConfig:
    raw = {"seed": 2, "data": {"synth": SYNTH3}, "pipeline": {"stride": 4},
           "train": {"epochs": 1, "batch_size": 64, "lr": 1e-3},
           "transfer": {"epochs": 3, "train_cycles": 3}}
    for k, v in over.items():
        raw[k] = {**raw.get(k, {}), **v} if isinstance(v, dict) else v
    return parse_config(raw)


@pytest.fixture(scope="module")
def gpr(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gpr") / "run"
    fit(config(), ["gait_phase"], out, say=lambda m: None)
    return out / "model.ckpt"


@pytest.fixture(scope="module")
def recordings():
    return generate(SynthSettings(**SYNTH3))


def test_terrain_labels_mask_other_and_unknown_terrains():
    names = np.array(["level_walking", "", "running", "stair_ascent", "stair_descent", "level_walking"])
    rec = Recording(rate=50, imu=np.zeros((6, 6), np.float32), subject="s", recording_id="r", labels={"terrain": names})
    lab = TerrainTask().labels(rec)
    np.testing.assert_array_equal(lab.valid, [1, 0, 0, 1, 1, 1])
    np.testing.assert_array_equal(lab.target[lab.valid], [0, 1, 2, 0])
    custom = TerrainTask({"classes": ["stair_ascent", "running"]}).labels(rec)
    np.testing.assert_array_equal(custom.target[custom.valid], [1, 0])
    ws = WindowSet([Recording(rate=50, imu=np.random.default_rng(0).normal(size=(200, 6)).astype(np.float32),
                              subject="s", recording_id="r", labels={"terrain": np.repeat(["level_walking", "running"], 100)})],
                   {"terrain": TerrainTask()}, PipelineSettings())
    rep = ws.reports["terrain"]
    assert (rep.valid_samples, rep.total_samples) == (100, 200)  # the masked count is reported


def test_terrain_decodes_to_class_names():
    t = TerrainTask()
    out = torch.tensor([[3.0, 0, 0], [0, 0, 5.0]])
    assert t.decode(out).tolist() == ["level_walking", "stair_descent"]
    assert sorted(t.metrics()) == ["accuracy", "balanced_accuracy", "confusion", "macro_f1"]


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def _record(k, seed, keep=False):
    return FewShotSplit.of(k, None, 1.0, seed, keep, ContactSettings())


def test_k_cycles_exactly_k_per_class_and_seeded(windows):
    names = TerrainTask().class_names()
    cand = cycle_intervals(windows, "terrain", ContactSettings())
    split_a, _ = fewshot_split(windows, "terrain", _record(3, seed=1))
    split_b, _ = fewshot_split(windows, "terrain", _record(3, seed=1))
    split_c, _ = fewshot_split(windows, "terrain", _record(3, seed=2))
    np.testing.assert_array_equal(split_a.train, split_b.train)
    assert not np.array_equal(split_a.train, split_c.train)
    # which cycles hold the training ends: exactly 3 per class
    ends = windows.ends[split_a.train]
    k = np.searchsorted(cand.start, ends, side="right") - 1
    chosen = np.unique(k)
    assert np.all(ends < cand.end[k])
    np.testing.assert_array_equal(np.bincount(cand.cls[chosen], minlength=3), [3, 3, 3])
    assert not set(split_a.train) & set(split_a.test)


def test_overlapping_test_windows_are_excluded_unless_kept(windows):
    names = TerrainTask().class_names()
    strict, excluded = fewshot_split(windows, "terrain", _record(3, seed=4))
    kept, excluded_kept = fewshot_split(windows, "terrain", _record(3, seed=4, keep=True))
    assert excluded > 0 and excluded == excluded_kept
    assert kept.test.size == strict.test.size + excluded
    cand = cycle_intervals(windows, "terrain", ContactSettings())
    train_ends = windows.ends[strict.train]
    k = np.unique(np.searchsorted(cand.start, train_ends, side="right") - 1)
    span = int(windows.spans.max())
    for e in windows.ends[strict.test]:
        assert not np.any((cand.start[k] <= e) & (cand.end[k] > e - span + 1))


def test_seconds_per_class_without_contact(recordings):
    no_contact = [Recording(rate=r.rate, imu=r.imu, subject=r.subject, recording_id=r.recording_id, labels=r.labels)
                  for r in recordings]
    ws = WindowSet(no_contact, {"terrain": TerrainTask()}, PipelineSettings(stride=2))
    with pytest.raises(DataError, match="use --train-seconds"):
        cycle_intervals(ws, "terrain", ContactSettings())
    rec = FewShotSplit.of(None, 3.0, 1.0, 0, False, ContactSettings())
    split, _ = fewshot_split(ws, "terrain", rec)
    pieces = piece_intervals(ws, "terrain", 1.0)
    ends = ws.ends[split.train]
    k = np.unique(np.searchsorted(pieces.start, ends, side="right") - 1)
    np.testing.assert_array_equal(np.bincount(pieces.cls[k], minlength=3), [3, 3, 3])  # 3 s = three 1-s stretches


def test_transfer_keeps_old_head_bit_identical_and_trains_the_new_one(gpr, tmp_path, recordings):
    before = load_model(gpr).module
    out = tmp_path / "tc"
    result = transfer(gpr, "terrain", config(), None, out, say=lambda m: None)
    after = load_model(out / "model.ckpt")
    assert set(after.module.tasks) == {"gait_phase", "terrain"}
    assert after.meta["tasks"]["terrain"]["attach"] == "block4"  # the plugin's default
    sd0, sd1 = before.state_dict(), after.module.state_dict()
    for key, value in sd0.items():
        if not key.startswith(("val_metrics", "test_metrics")):
            assert torch.equal(value, sd1[key]), key  # backbone, BN statistics and the old head untouched
    ws = WindowSet(recordings, {"gait_phase": before.tasks["gait_phase"]}, PipelineSettings())
    x = ws.batch(np.arange(64))["x"]
    with torch.no_grad():
        assert torch.equal(before(x)["gait_phase"], after.module(x)["gait_phase"])
    assert result.metrics["test"]["terrain/accuracy"] > 0.5
    assert result.metrics["protocol"]["per_class"] == 3 and result.metrics["excluded_overlapping_windows"] > 0
    # one checkpoint serves both tasks, each on its own test split
    ev = evaluate(out / "model.ckpt", say=lambda m: None)
    assert ev["test"]["terrain/accuracy"] == pytest.approx(result.metrics["test"]["terrain/accuracy"])
    gp = json.loads((gpr.parent / "metrics.json").read_text())["test"]["gait_phase/rmse"]
    assert ev["test"]["gait_phase/rmse"] == pytest.approx(gp, rel=1e-9)


def test_partial_freeze_trains_the_unfrozen_blocks(gpr, tmp_path):
    msgs = []
    transfer(gpr, "terrain", config(transfer={"freeze": "1"}), None, tmp_path / "p", say=msgs.append)
    assert any("block2" in m and "outputs of task 'gait_phase' will change" in m for m in msgs)
    a, b = load_model(gpr).module.state_dict(), load_model(tmp_path / "p" / "model.ckpt").module.state_dict()
    assert torch.equal(a["backbone.blocks.0.0.weight"], b["backbone.blocks.0.0.weight"])
    assert not torch.equal(a["backbone.blocks.1.0.weight"], b["backbone.blocks.1.0.weight"])
    # the unfrozen block trains in train mode: its BatchNorm statistics follow the new data; frozen ones do not
    assert not torch.equal(a["backbone.blocks.1.1.running_mean"], b["backbone.blocks.1.1.running_mean"])
    assert torch.equal(a["backbone.blocks.0.1.running_mean"], b["backbone.blocks.0.1.running_mean"])


def test_transfer_errors(gpr, tmp_path, recordings):
    quiet = lambda m: None  # noqa: E731
    out = tmp_path / "once"
    transfer(gpr, "terrain", config(), None, out, say=quiet)
    with pytest.raises(CheckpointError, match="already has task 'terrain'; pass --replace"):
        transfer(out / "model.ckpt", "terrain", config(), None, tmp_path / "twice", say=quiet)
    transfer(out / "model.ckpt", "terrain", config(), None, tmp_path / "replaced", replace=True, say=quiet)
    with pytest.raises(PluginError, match="attaches to 'block12'"):
        transfer(gpr, "terrain", config(tasks={"terrain": {"attach": "block12"}}), None, tmp_path / "e1", say=quiet)
    with pytest.raises(DataError, match="only .* gait cycles of class 'level_walking'.*1000 per class"):
        transfer(gpr, "terrain", config(transfer={"train_cycles": 1000}), None, tmp_path / "e2", say=quiet)
    ckpt = torch.load(gpr, weights_only=True)
    ckpt["exotask"]["format_version"] = 99
    torch.save(ckpt, tmp_path / "future.ckpt")
    with pytest.raises(CheckpointError, match="format version 99 is newer"):
        transfer(tmp_path / "future.ckpt", "terrain", config(), None, tmp_path / "e3", say=quiet)
    ckpt["exotask"] = {"format": "something-else"}
    torch.save(ckpt, tmp_path / "alien.ckpt")
    with pytest.raises(CheckpointError, match="not an exotask checkpoint"):
        transfer(tmp_path / "alien.ckpt", "terrain", config(), None, tmp_path / "e4", say=quiet)
    from exotask.recordings.csvformat import write_folder

    unlabelled = [Recording(rate=r.rate, imu=r.imu, fsr=r.fsr, subject=r.subject, recording_id=r.recording_id)
                  for r in recordings]
    write_folder(unlabelled, tmp_path / "nolabels")
    with pytest.raises(DataError, match="task 'terrain' has no labelled samples.*label:terrain"):
        transfer(gpr, "terrain", config(), str(tmp_path / "nolabels"), tmp_path / "e5", say=quiet)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith((".e", "e"))) == []


def test_joint_training_with_samples_labelled_for_one_task_only(tmp_path, recordings):
    mixed = []
    for i, r in enumerate(recordings):
        if i % 2:  # terrain labels but no foot sensor
            mixed.append(Recording(rate=r.rate, imu=r.imu, labels=r.labels, subject=r.subject, recording_id=r.recording_id))
        else:  # foot sensor but terrain unknown
            mixed.append(Recording(rate=r.rate, imu=r.imu, fsr=r.fsr, subject=r.subject, recording_id=r.recording_id,
                                   labels={"terrain": np.full(r.n_samples, "")}))
    ws = WindowSet(mixed, {"gait_phase": __import__("exotask_plugins.gait_phase", fromlist=["x"]).GaitPhaseTask(),
                           "terrain": TerrainTask()}, PipelineSettings(stride=4))
    b = ws.batch(np.arange(len(ws)))
    both = b["valid"]["gait_phase"] & b["valid"]["terrain"]
    assert not both.any() and (b["valid"]["gait_phase"] | b["valid"]["terrain"]).all()
    from exotask.recordings.csvformat import write_folder

    write_folder(mixed, tmp_path / "mixed")
    cfg = config(data={"path": str(tmp_path / "mixed")}, train={"epochs": 2},
                 tasks={"gait_phase": {}, "terrain": {"loss_weight": 2.0}})
    res = fit(cfg, ["gait_phase", "terrain"], tmp_path / "joint", say=lambda m: None)
    assert {"gait_phase/rmse", "terrain/accuracy", "terrain/macro_f1"} <= set(res.metrics["test"])
    assert np.array(res.metrics["matrices"]["terrain/confusion"]).shape == (3, 3)
    assert (tmp_path / "joint" / "terrain_confusion.png").is_file()
    meta = torch.load(tmp_path / "joint" / "model.ckpt", weights_only=True)["exotask"]
    assert meta["tasks"]["terrain"]["loss_weight"] == 2.0


def test_shipped_configs_parse():
    from exotask.config import load_config

    joint = load_config("configs/joint.yaml")
    assert set(joint.tasks) == {"gait_phase", "terrain"} and joint.tasks["terrain"].attach == "block2"
    tc = load_config("configs/paper_tc.yaml")
    assert (tc.transfer.epochs, tc.transfer.train_cycles, tc.train.lr, tc.train.batch_size) == (10, 5, 1e-4, 128)
    assert tc.experiment.seeds == [0, 1, 2, 3, 4]
    with pytest.raises(ConfigError, match="unknown field 'transfer.freze'"):
        parse_config({"transfer": {"freze": "all"}})


def test_test_windows_straddling_a_terrain_change_are_told_apart(recordings):
    import dataclasses

    from exotask.data.fewshot import one_class_windows

    rec = recordings[0]
    half = rec.n_samples // 2
    terrain = np.where(np.arange(rec.n_samples) < half, "level_walking", "stair_ascent")
    terrain[half + 300 : half + 310] = ""  # a short unlabelled activity
    rec = dataclasses.replace(rec, labels={"terrain": terrain})
    ws = WindowSet([rec], {"terrain": TerrainTask()}, PipelineSettings(stride=1))
    kind = np.where(one_class_windows(ws, "terrain", np.arange(ws.ends.size)), "one terrain", "terrain change")
    span = int(ws.spans.max())
    start = ws.ends - span + 1
    crosses = (start < half) & (ws.ends >= half) | ((start < half + 310) & (ws.ends >= half + 300))
    labelled = np.isin(ws.ends, np.flatnonzero(terrain != ""))
    np.testing.assert_array_equal(kind[labelled] == "terrain change", crosses[labelled])


def test_data_efficiency_end_to_end_with_two_seeds_and_resume(tmp_path):
    from exotask.experiments.data_efficiency import data_efficiency

    cfg = config(experiment={"seeds": [0, 1], "cycles": [2, 3], "pretrain_epochs": 1, "pretrain_stride": 8,
                             "curve_windows": 200}, transfer={"epochs": 2}, pipeline={"stride": 4})
    out = tmp_path / "de"
    res = data_efficiency(cfg, out, say=lambda m: None)
    assert set(res["summary"]) == {"2", "3"}
    for k in ("2", "3"):
        assert set(res["summary"][k]) == {"pretrained", "scratch", "mlp"}
        assert res["summary"][k]["scratch"]["seeds"] == 2
    assert len(res["runs"]) == 2 * 2 * 3 and all(len(r["curve"]) == 2 for r in res["runs"])
    assert all(sum(g["windows"] for g in r["by_window_span"].values()) == r["test_windows"] for r in res["runs"])
    md = (out / "results.md").read_text()
    assert "Model 1" in md and "±" in md and "most frequent test class" in md
    for png in ("curves_cycles2.png", "confusion_model1_cycles2.png", "data_efficiency.png"):
        assert (out / png).is_file(), png
    stamp = {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.json")}
    again = data_efficiency(cfg, out, say=lambda m: None)  # resumes: nothing is retrained
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.json")} == stamp
    assert again["summary"] == res["summary"]


def test_balanced_accuracy_averages_over_the_classes_present():
    m = TerrainTask().metrics()["balanced_accuracy"]
    logits = torch.tensor([[5.0, 0, 0], [5.0, 0, 0], [0, 0, 5.0], [5.0, 0, 0]])
    m.update(logits, torch.tensor([0, 0, 2, 2]))  # no stair ascent in the data
    assert float(m.compute()) == pytest.approx((1.0 + 0.5) / 2)  # torchmetrics' macro average says 0.5


def test_per_user_calibration_protocol_pretrains_without_each_person(tmp_path):
    from exotask.experiments.data_efficiency import data_efficiency

    cfg = parse_config({
        "seed": 0, "data": {"synth": {"subjects": 3, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3},
        "transfer": {"epochs": 1}, "tasks": {"terrain": {}},
        "experiment": {"protocol": "per_subject", "calibration_subjects": ["S01", "S02"], "seeds": [0], "cycles": [2],
                       "pretrain_epochs": 1, "pretrain_stride": 8, "models": ["pretrained", "scratch"],
                       "curve_windows": 100}})
    out = tmp_path / "cal"
    res = data_efficiency(cfg, out, say=lambda m: None)
    for person in ("S01", "S02"):  # each backbone never saw the person it calibrates for
        meta = torch.load(out / "pretrain" / f"subject{person}" / "model.ckpt", weights_only=True)["exotask"]
        assert person in meta["data"]["exclude_subjects"]
    assert {r["subject"] for r in res["runs"]} == {"S01", "S02"} and len(res["runs"]) == 4
    block = res["per_subject"]["2"]
    assert block["pretrained"]["people"] == 2 and set(block["pretrained"]["by_subject"]) == {"S01", "S02"}
    assert block["model1_minus_model2"]["pairs"] == 2
    assert "Per-user calibration" in (out / "results.md").read_text()
    with pytest.raises(ConfigError, match="no recordings of S09"):
        data_efficiency(cfg.model_copy(update={"experiment": cfg.experiment.model_copy(
            update={"calibration_subjects": ["S09"]})}), tmp_path / "bad", say=lambda m: None)
