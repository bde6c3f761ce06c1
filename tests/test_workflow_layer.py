"""The workflow layer and the defects a review found in it (issue 8): each test fails on exotask 0.1."""

import json
import logging
import os
import pickle
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from exotask.cli import reader_options
from exotask.config import ExotaskConfig, load_config, parse_config
from exotask.contracts.registry import discover_readers, discover_tasks
from exotask.data.specs import AllWindows, FewShotSplit, GroupSplit, RandomSplit, parse_split
from exotask.errors import CheckpointError, ConfigError, PluginError
from exotask.experiments.summary import mean_std
from exotask.fileio import atomic_folder, atomic_write_text
from exotask.gait.contact import ContactSettings
from exotask.model.checkpoint import load_model, read_checkpoint
from exotask.model.module import MultiTaskModule
from exotask.model.specs import BackboneSpec
from exotask.workflows.evaluate import evaluate
from exotask.workflows.fit import fit
from exotask.workflows.reports import class_summary
from exotask.workflows.trainer import quiet_lightning
from exotask.workflows.transfer import transfer

from .conftest import FIXTURES, TINY_SYNTH, tiny_config

LEGACY = FIXTURES / "checkpoints" / "exotask-0.1.0-gait_phase+terrain.ckpt"
quiet = lambda m: None  # noqa: E731


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "exotask.cli", *map(str, args)], capture_output=True, text=True,
                          env={**os.environ, **(env or {})})


def one_line_error(proc, *needles):
    err = proc.stderr.strip()
    assert proc.returncode != 0 and err.startswith("error:") and "\n" not in err and "Traceback" not in proc.stderr, proc.stderr
    for n in needles:
        assert n in err, err
    return err


def test_a_checkpoint_written_by_exotask_0_1_loads_and_scores_as_then():
    expected = json.loads(LEGACY.with_suffix(".json").read_text())["test"]
    loaded = load_model(LEGACY)
    assert set(loaded.module.tasks) == {"gait_phase", "terrain"}
    got = evaluate(LEGACY, say=quiet)["test"]
    # the synthetic set is regenerated from the checkpoint's settings; since 0.2 it uses standard gravity
    # (9.80665 instead of 9.81 m/s²), which moves these figures by < 1e-6 relative
    assert got == pytest.approx(expected, rel=1e-5)


def test_split_specs_dump_to_the_json_of_0_1_and_read_back():
    cfg = ExotaskConfig()
    assert cfg.split.spec(1).record() == {"kind": "random", "seed": 1, "test_fraction": 0.1, "val_fraction": 0.1}
    grouped = parse_config({"split": {"kind": "subject", "folds": 5, "fold": 2}}).split.spec(0).record()
    assert grouped == {"kind": "subject", "seed": 0, "test_fraction": 0.1, "val_fraction": 0.1, "folds": 5, "fold": 2}
    few = FewShotSplit.of(5, None, 1.0, 3, False, ContactSettings()).record()
    assert list(few) == ["kind", "by", "per_class", "seed", "keep_overlap", "contact"]
    secs = FewShotSplit.of(None, 2.5, 1.0, 0, True, ContactSettings()).record()
    assert secs == {"kind": "few-shot", "by": "seconds", "seconds": 2.5, "piece_seconds": 1.0, "per_class": 3,
                    "seed": 0, "keep_overlap": True}
    for rec, cls in ((grouped, GroupSplit), (few, FewShotSplit), (secs, FewShotSplit), ({"kind": "all"}, AllWindows),
                     (cfg.split.spec(1).record(), RandomSplit)):
        spec = parse_split(rec)
        assert isinstance(spec, cls) and spec.record() == rec
    with pytest.raises(CheckpointError, match="split"):
        parse_split({"kind": "sideways"})


def test_task_loss_is_not_logged_for_batches_without_its_labels(tiny_recordings):
    from exotask_plugins.gait_phase import GaitPhaseTask
    from exotask_plugins.terrain import TerrainTask

    module = MultiTaskModule(BackboneSpec(), {"gait_phase": GaitPhaseTask(), "terrain": TerrainTask()},
                             {"gait_phase": "block9", "terrain": "block2"})
    logged = {}
    module.log = lambda key, value, **kw: logged.setdefault(key, (float(value.detach()), kw.get("batch_size")))
    x = torch.zeros(4, 6, 200)
    batch = {"x": x, "target": {"gait_phase": torch.zeros(4, 2), "terrain": torch.zeros(4, dtype=torch.long)},
             "valid": {"gait_phase": torch.tensor([True, True, False, True]), "terrain": torch.zeros(4, dtype=torch.bool)}}
    module._step(batch, "train")
    assert "train/terrain/loss" not in logged  # 0.1 logged 0 here, biasing the epoch mean down
    assert logged["train/gait_phase/loss"][1] == 3  # weighted by its labelled samples


def test_balanced_accuracy_per_group_is_over_the_classes_present():
    one_class = np.array([[0, 0, 0], [0, 0, 0], [1, 0, 499]])  # every window stair descent, one mistaken
    s = class_summary(one_class, ["level_walking", "stair_ascent", "stair_descent"])
    assert s["accuracy"] == pytest.approx(0.998) and s["balanced_accuracy"] == pytest.approx(0.998)
    assert s == {"accuracy": pytest.approx(0.998), "balanced_accuracy": pytest.approx(0.998),
                 "recall/stair_descent": pytest.approx(0.998)}
    two = np.array([[8, 2, 0], [0, 0, 0], [5, 0, 5]])
    assert class_summary(two, ["a", "b", "c"])["balanced_accuracy"] == pytest.approx((0.8 + 0.5) / 2)


def test_fit_of_another_task_saves_the_config_of_that_run_and_reports_terrain_per_group(tmp_path):
    cfg = parse_config({**yaml.safe_load(tiny_config(tmp_path).read_text()),
                        "tasks": {"terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}}},
                       "tiny.yaml")
    res = fit(cfg, ["terrain"], tmp_path / "tc", say=quiet)
    saved = load_config(tmp_path / "tc" / "config.yaml")
    assert list(saved.tasks) == ["terrain"] and saved.tasks["terrain"].attach == "block4"
    meta = torch.load(tmp_path / "tc" / "model.ckpt", weights_only=True)["exotask"]
    assert list(meta["config"]["tasks"]) == ["terrain"]
    for group in res.metrics["test_by_terrain"].values():  # one class per group: balanced = accuracy
        assert group["terrain/balanced_accuracy"] == pytest.approx(group["terrain/accuracy"])
    assert (tmp_path / "tc" / "terrain_confusion.png").is_file() and res.metrics["matrices"]["terrain/confusion"]


def test_transfer_of_a_regression_task_draws_cycles_or_seconds_in_all(tmp_path, plugin_path):
    plugin_path("cadence")
    gpr = tmp_path / "gpr"
    fit(load_config(tiny_config(tmp_path)), ["gait_phase"], gpr, say=quiet)
    cfg = parse_config({"transfer": {"epochs": 1, "train_cycles": 4}, "train": {"lr": 1e-3}})
    res = transfer(gpr / "model.ckpt", "cadence", cfg, None, tmp_path / "cad", say=quiet)
    assert res.metrics["protocol"]["per_class"] == 4 and "in all" in res.metrics["protocol"]["description"]
    assert res.metrics["test"]["cadence/mae"] > 0
    cfg = parse_config({"transfer": {"epochs": 1, "train_seconds": 3}})
    res = transfer(gpr / "model.ckpt", "cadence", cfg, None, tmp_path / "cad2", say=quiet)
    assert res.metrics["protocol"]["by"] == "seconds" and res.metrics["windows"]["train"] > 0
    assert set(load_model(tmp_path / "cad2" / "model.ckpt").module.tasks) == {"gait_phase", "cadence"}
    assert set(load_config(tmp_path / "cad2" / "config.yaml").tasks) == {"gait_phase", "cadence"}


def test_config_errors_name_the_file_and_every_problem(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  epochs: 0\n  lr: -1\n")
    with pytest.raises(ConfigError) as exc:
        load_config(bad)
    msg = str(exc.value)
    assert msg.startswith(str(bad)) and "train.epochs" in msg and "train.lr" in msg and "more problem" not in msg
    opt = tmp_path / "opt.yaml"
    opt.write_text("tasks:\n  gait_phase:\n    options: {fsp_percent: 140}\n")
    with pytest.raises(ConfigError, match=rf"^{opt}: tasks.gait_phase.options.fsp_percent"):
        fit(load_config(opt), ["gait_phase"], tmp_path / "r", say=quiet)


def test_an_existing_out_is_reported_before_any_data_is_read(tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "x").write_text("mine")
    cfg = parse_config({"data": {"path": str(tmp_path / "does-not-exist")}})
    with pytest.raises(ConfigError, match="already exists"):  # not "data folder ... does not exist"
        fit(cfg, ["gait_phase"], out, say=quiet)
    assert (out / "x").read_text() == "mine"


def test_unreadable_checkpoints_are_named_without_torchs_text(tmp_path, console):
    readme = Path(__file__).resolve().parents[1] / "README.md"
    err = one_line_error(cli("evaluate", "--ckpt", readme), "not a readable checkpoint", "not a file written by torch.save")
    assert "weights_only=False" not in err and "WeightsUnpickler" not in err

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    evil = tmp_path / "evil.ckpt"
    torch.save({"exotask": {}, "x": Payload()}, evil)
    err = one_line_error(console("evaluate", "--ckpt", evil), "could run code")
    assert "weights_only=False" not in err and not (tmp_path / "pwned").exists()
    bare = tmp_path / "bare.ckpt"
    bare.write_bytes(pickle.dumps({"a": 1}))
    one_line_error(console("evaluate", "--ckpt", bare), "bare pickle")
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(LEGACY.read_bytes()[:5000])
    with pytest.raises(CheckpointError, match="truncated or damaged"):
        read_checkpoint(cut)


def test_written_files_follow_the_umask(tmp_path):
    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
        with atomic_folder(tmp_path / "run") as tmp:
            (tmp / "f").write_text("x")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644  # mkstemp made 0600
    assert (tmp_path / "run").stat().st_mode & 0o777 == 0o755
    with pytest.raises(RuntimeError):
        with atomic_folder(tmp_path / "run2") as tmp:
            (tmp / "f").write_text("half")
            raise RuntimeError("boom")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "run"]


def test_usage_errors_are_one_line(tmp_path, console):
    one_line_error(cli("fit", "--tasks", "gait_phase", "--epochs", "0"), "--epochs")  # the real console script, once
    one_line_error(console("transfer", "--from", "x.ckpt", "--task", "terrain", "--train-cycles", "0"), "--train-cycles")
    one_line_error(console("fit"), "give --tasks")
    one_line_error(console("fit", "--tasks", "gait_phase", "--option", "novalue"), "expected KEY=VALUE")


def test_reader_options_from_the_command_line():
    assert reader_options(["side=both", "rate_hz=100", "faults.flat_s=0.5", "activities=[walking, various]"]) == {
        "side": "both", "rate_hz": 100, "faults": {"flat_s": 0.5}, "activities": ["walking", "various"]}
    with pytest.raises(ConfigError, match="both as a value and as a group"):
        reader_options(["faults=1", "faults.flat_s=2"])


def test_disable_variables_are_per_plugin_group(plugin_path, monkeypatch):
    plugin_path("demo", "reader")
    monkeypatch.setenv("EXOTASK_DISABLE_TASKS", "stance,demo_npz")
    assert "stance" not in discover_tasks().names() and "demo_npz" in discover_readers().names()
    monkeypatch.setenv("EXOTASK_DISABLE_READERS", "demo_npz")
    monkeypatch.delenv("EXOTASK_DISABLE_TASKS")
    assert "stance" in discover_tasks().names() and "demo_npz" not in discover_readers().names()


def test_experiments_name_a_missing_plugin_and_a_pipeline_mismatch(tmp_path, monkeypatch):
    from exotask.experiments.data_efficiency import data_efficiency

    monkeypatch.setenv("EXOTASK_DISABLE_TASKS", "terrain")
    with pytest.raises(PluginError, match="the data-efficiency experiment needs the task plugin 'terrain'"):
        data_efficiency(ExotaskConfig(), tmp_path / "e", say=quiet)
    monkeypatch.delenv("EXOTASK_DISABLE_TASKS")
    cfg = parse_config({"pipeline": {"window_seconds": [1.0]}, "data": {"synth": TINY_SYNTH}}, "exp.yaml")
    with pytest.raises(ConfigError, match=r"exp.yaml: pipeline differs.*window_seconds \[1.0\]"):
        data_efficiency(cfg, tmp_path / "e", pretrained=LEGACY, say=quiet)


def test_library_code_leaves_global_state_alone(tmp_path):
    import matplotlib

    backend = matplotlib.get_backend()
    level = logging.getLogger("lightning.pytorch").level
    filters = list(warnings.filters)
    from exotask.workflows import plots

    with quiet_lightning():
        assert logging.getLogger("lightning.pytorch").level == logging.WARNING
    plots.loss_curves({"train/loss": {0: 1.0, 1: 0.5}}, tmp_path / "l.png", "t")
    assert (tmp_path / "l.png").read_bytes()[:4] == b"\x89PNG"
    assert matplotlib.get_backend() == backend and logging.getLogger("lightning.pytorch").level == level
    assert warnings.filters == filters


def test_bands_and_tables_use_the_sample_standard_deviation():
    assert mean_std([1.0, 2.0, 3.0]) == (2.0, 1.0) and mean_std([4.0]) == (4.0, 0.0)
