"""exotask fit, transfer and evaluate through the command line (in this process), on tiny data."""

from __future__ import annotations

import json

import pytest
import torch
import yaml

from exotask.testing import run
from tests.helpers import run_ok, tiny_config


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fit")
    cfg = tiny_config(tmp)
    out = tmp / "run"
    result = run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--out", out)
    return cfg, out, result


def test_fit_writes_a_complete_run_folder(fitted):
    _, out, result = fitted
    assert "No --data given: using the built-in synthetic data" in result.stdout
    for name in ("model.ckpt", "config.yaml", "metrics.json", "logs/metrics.csv", "loss.png", "gait_phase_trace.png"):
        assert (out / name).is_file(), name
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["split"]["kind"] == "random"
    assert 0 < metrics["test"]["gait_phase/rmse"] < 50
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".run.tmp")]


def test_checkpoint_describes_itself_and_loads_weights_only(fitted):
    _, out, _ = fitted
    ckpt = torch.load(out / "model.ckpt", map_location="cpu", weights_only=True)
    meta = ckpt["exotask"]
    assert meta["format"] == "exotask-checkpoint" and meta["format_version"] == 1
    assert meta["tasks"]["gait_phase"]["attach"] == "block9"
    assert meta["tasks"]["gait_phase"]["distribution"] == "exotask"
    assert len(meta["backbone"]["blocks"]) == 9
    assert meta["pipeline"]["window_seconds"] == [1.5, 1.6, 1.7]
    assert meta["config"]["train"]["epochs"] == 2
    assert meta["split"] == {"kind": "random", "seed": 1, "test_fraction": 0.1, "val_fraction": 0.1}


def test_evaluate_reproduces_the_test_figure(fitted, tmp_path):
    _, out, _ = fitted
    run_ok("evaluate", "--ckpt", out / "model.ckpt", "--out", tmp_path / "eval.json")
    fit_metrics = json.loads((out / "metrics.json").read_text())["test"]
    eval_metrics = json.loads((tmp_path / "eval.json").read_text())["test"]
    assert eval_metrics["gait_phase/rmse"] == pytest.approx(fit_metrics["gait_phase/rmse"], rel=1e-9)


def test_same_seed_same_metrics(fitted, tmp_path):
    cfg, out, _ = fitted
    run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--out", tmp_path / "again")
    assert (tmp_path / "again" / "metrics.json").read_text() == (out / "metrics.json").read_text()


def test_synth_then_fit_by_subject_on_csv_then_evaluate_new_data(tmp_path):
    data = tmp_path / "data"
    run_ok("data", "synth", "--out", data, "--subjects", "3", "--seconds", "6", "--seed", "4")
    assert len(list(data.glob("*.csv"))) == 3 * 12
    cfg = tiny_config(tmp_path, train={"epochs": 2, "batch_size": 64, "lr": 1e-3, "schedule": "cosine"})
    run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--data", data, "--split", "subject", "--out", tmp_path / "r")
    metrics = json.loads((tmp_path / "r" / "metrics.json").read_text())
    assert metrics["split"]["kind"] == "subject" and metrics["data"]["kind"] == "path"
    import csv

    lrs = [float(row["lr-Adam"]) for row in csv.DictReader(open(tmp_path / "r" / "logs" / "metrics.csv")) if row.get("lr-Adam")]
    assert lrs[0] == pytest.approx(1e-3, rel=0.05) and lrs[-1] < 0.6e-3  # cosine: half-way down after epoch 1 of 2
    res = run_ok("evaluate", "--ckpt", tmp_path / "r" / "model.ckpt", "--data", data)
    assert "gait_phase/rmse" in res.stdout


def test_joint_fit_with_a_third_party_task(tmp_path, plugin_path):
    plugin_path("demo")
    cfg = tiny_config(tmp_path, tasks={"gait_phase": {}, "stance": {"loss_weight": 0.5, "options": {"hidden": [16]}}})
    out = tmp_path / "joint"
    run_ok("fit", "--tasks", "gait_phase,stance", "--config", cfg, "--out", out)
    test = json.loads((out / "metrics.json").read_text())["test"]
    assert {"gait_phase/rmse", "stance/accuracy", "stance/loss"} <= set(test)
    assert test["stance/accuracy"] > 0.6
    meta = torch.load(out / "model.ckpt", weights_only=True)["exotask"]
    assert meta["tasks"]["stance"]["loss_weight"] == 0.5 and meta["tasks"]["stance"]["options"]["hidden"] == [16]
    assert meta["tasks"]["stance"]["distribution"] == "exotask-demo-stance"
    assert meta["tasks"]["stance"]["attach"] == "block3"


def test_help_explains_commands():
    res = run("fit", "--help")
    assert res.returncode == 0 and "--tasks" in res.stdout and "synthetic" in res.stdout


def test_transfer_cli_adds_terrain_and_reports_missing_classes(fitted, tmp_path):
    _, out, _ = fitted
    ckpt = out / "model.ckpt"
    # the tiny set has no stair descent: the default classes cannot be drawn
    res = run("transfer", "--from", ckpt, "--task", "terrain", "--out", tmp_path / "no")
    assert res.returncode == 2 and "only 0 gait cycles of class 'stair_descent'" in res.stderr
    assert not (tmp_path / "no").exists()
    cfg = tiny_config(tmp_path, tasks={"terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    run_ok("transfer", "--from", ckpt, "--task", "terrain", "--config", cfg, "--train-seconds", "2",
           "--keep-overlap", "--epochs", "2", "--out", tmp_path / "tc")
    metrics = json.loads((tmp_path / "tc" / "metrics.json").read_text())
    assert metrics["protocol"]["by"] == "seconds" and metrics["protocol"]["keep_overlap"] is True
    assert metrics["protocol"]["per_class"] == 2
    res = run_ok("evaluate", "--ckpt", tmp_path / "tc" / "model.ckpt")
    assert "gait_phase/rmse" in res.stdout and "terrain/accuracy" in res.stdout
    res = run("transfer", "--from", tmp_path / "tc" / "model.ckpt", "--task", "terrain",
                              "--config", cfg, "--out", tmp_path / "again")
    assert res.returncode == 2 and "--replace" in res.stderr
    res = run_ok("transfer", "--from", tmp_path / "tc" / "model.ckpt", "--task", "terrain", "--config", cfg,
                 "--train-seconds", "2", "--set", "transfer.head.epochs=2", "--calibrate", "--held-back-cycles", "1",
                 "--out", tmp_path / "cal")
    assert "Calibrating the checkpoint's 'terrain' head" in res.stdout
    assert "Held-back cycles: lowest loss after epoch" in res.stdout and " of 2 (" in res.stdout  # --set reached it
    res = run("transfer", "--from", ckpt, "--task", "terrain", "--config", cfg,
                              "--train-seconds", "2", "--held-back-cycles", "2", "--out", tmp_path / "none")
    assert res.returncode == 2 and "transfer.shots: Value error, held_back 2 must be below the 2" in res.stderr
    assert "Traceback" not in res.stderr and not (tmp_path / "none").exists()
    res = run("transfer", "--from", ckpt, "--task", "terrain", "--calibrate",
                              "--out", tmp_path / "nothing")
    assert res.returncode == 2 and "no task 'terrain' to calibrate" in res.stderr and "Traceback" not in res.stderr


def test_set_overrides_config_settings_and_the_run_keeps_them(tmp_path):
    cfg = tiny_config(tmp_path)
    out = tmp_path / "run"
    run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--out", out, "--set", "train.epochs=1",
           "--set", "train.augment.rotate_deg=10")
    saved = (out / "config.yaml").read_text()
    assert "rotate_deg: 10" in saved and "epochs: 1\n" in saved
    bad = run("fit", "--tasks", "gait_phase", "--config", cfg, "--out", tmp_path / "r2",
                              "--set", "train.rotate=10")
    assert bad.returncode == 2 and "unknown field 'train.rotate'" in bad.stderr


def test_fit_and_transfer_run_from_a_study_config_whose_experiment_section_the_core_leaves_alone(tmp_path):
    study = {"models": ["pretrained", "scratch"], "seeds": [0], "cycles": [3]}
    cfg = tiny_config(tmp_path, experiment=study,
                      tasks={"terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    out = tmp_path / "run"
    run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--epochs", "1", "--out", out)
    assert yaml.safe_load((out / "config.yaml").read_text())["experiment"] == study
    run_ok("transfer", "--from", out / "model.ckpt", "--task", "terrain", "--config", cfg, "--train-seconds", "2",
           "--epochs", "1", "--out", tmp_path / "tc")
    assert yaml.safe_load((tmp_path / "tc" / "config.yaml").read_text())["experiment"] == study
    # the experiments layer validates it: an unknown model is one line there, not in fit
    bad = tiny_config(tmp_path, experiment={"models": ["pretrained", "bogus"]})
    res = run("experiment", "data-efficiency", "--config", bad, "--from", out / "model.ckpt", "--out", tmp_path / "x")
    assert res.returncode == 2 and "bogus" in res.stderr and "Traceback" not in res.stderr
    assert not (tmp_path / "x").exists()
