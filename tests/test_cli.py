"""End to end through the command line, on tiny data."""

import json
import os
import subprocess
import sys

import pytest
import torch
from typer.testing import CliRunner

from exotask.cli import app

from .conftest import tiny_config

runner = CliRunner()


def run_ok(*args):
    result = runner.invoke(app, [str(a) for a in args])
    assert result.exit_code == 0, result.output + repr(result.exception)
    return result


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fit")
    cfg = tiny_config(tmp)
    out = tmp / "run"
    result = run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--out", out)
    return cfg, out, result


def test_fit_writes_a_complete_run_folder(fitted):
    _, out, result = fitted
    assert "No --data given: using the built-in synthetic data" in result.output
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
    assert "gait_phase/rmse" in res.output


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


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "exotask.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, "PYTHONPATH": ""})


def assert_one_line_error(proc, *needles):
    assert proc.returncode != 0
    err = proc.stderr.strip()
    assert err.startswith("error:") and "\n" not in err and "Traceback" not in proc.stderr, proc.stderr
    for n in needles:
        assert n in err, err


def test_bad_config_missing_data_and_malformed_csv_fail_cleanly(tmp_path, console):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  epochs: 0\n")
    assert_one_line_error(cli("fit", "--tasks", "gait_phase", "--config", bad, "--out", tmp_path / "r1"),
                          "train.epochs", "greater than or equal to 1")  # the real console script, once
    assert_one_line_error(console("fit", "--tasks", "gait_phase", "--data", tmp_path / "nope", "--out", tmp_path / "r2"),
                          "does not exist")
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "a.csv").write_text("time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n0,1,2,3,4,5,x\n")
    assert_one_line_error(console("fit", "--tasks", "gait_phase", "--data", tmp_path / "csv", "--out", tmp_path / "r3"),
                          "a.csv line 2, column 'gyro_z'")
    assert_one_line_error(console("fit", "--tasks", "gait_fase", "--out", tmp_path / "r4"), "did you mean gait_phase")
    assert_one_line_error(console("evaluate", "--ckpt", bad), "not a readable checkpoint", "not a file written by torch.save")
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(("r", ".r"))]
    assert leftovers == []


def test_help_explains_commands():
    res = runner.invoke(app, ["fit", "--help"])
    assert res.exit_code == 0 and "--tasks" in res.output and "synthetic" in res.output


def test_transfer_cli_adds_terrain_and_reports_missing_classes(fitted, tmp_path):
    _, out, _ = fitted
    ckpt = out / "model.ckpt"
    # the tiny set has no stair descent: the default classes cannot be drawn
    res = runner.invoke(app, ["transfer", "--from", str(ckpt), "--task", "terrain", "--out", str(tmp_path / "no")])
    assert res.exit_code == 2 and "only 0 gait cycles of class 'stair_descent'" in res.output
    assert not (tmp_path / "no").exists()
    cfg = tiny_config(tmp_path, tasks={"terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    run_ok("transfer", "--from", ckpt, "--task", "terrain", "--config", cfg, "--train-seconds", "2",
           "--keep-overlap", "--epochs", "2", "--out", tmp_path / "tc")
    metrics = json.loads((tmp_path / "tc" / "metrics.json").read_text())
    assert metrics["protocol"]["by"] == "seconds" and metrics["protocol"]["keep_overlap"] is True
    assert metrics["protocol"]["per_class"] == 2
    res = run_ok("evaluate", "--ckpt", tmp_path / "tc" / "model.ckpt")
    assert "gait_phase/rmse" in res.output and "terrain/accuracy" in res.output
    res = runner.invoke(app, ["transfer", "--from", str(tmp_path / "tc" / "model.ckpt"), "--task", "terrain",
                              "--config", str(cfg), "--out", str(tmp_path / "again")])
    assert res.exit_code == 2 and "--replace" in res.output
    res = run_ok("transfer", "--from", tmp_path / "tc" / "model.ckpt", "--task", "terrain", "--config", cfg,
                 "--train-seconds", "2", "--set", "transfer.epochs=2", "--calibrate", "--held-back-cycles", "1",
                 "--out", tmp_path / "cal")
    assert "Calibrating the checkpoint's 'terrain' head" in res.output
    assert "Held-back cycles: lowest loss after epoch" in res.output and " of 2 (" in res.output  # --set reached it
    res = runner.invoke(app, ["transfer", "--from", str(ckpt), "--task", "terrain", "--config", str(cfg),
                              "--train-seconds", "2", "--held-back-cycles", "2", "--out", str(tmp_path / "none")])
    assert res.exit_code == 2 and "held_back_cycles 2 must be below the 2" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "none").exists()
    res = runner.invoke(app, ["transfer", "--from", str(ckpt), "--task", "terrain", "--calibrate",
                              "--out", str(tmp_path / "nothing")])
    assert res.exit_code == 2 and "no task 'terrain' to calibrate" in res.output and "Traceback" not in res.output


def test_set_overrides_config_settings_and_the_run_keeps_them(tmp_path):
    cfg = tiny_config(tmp_path)
    out = tmp_path / "run"
    run_ok("fit", "--tasks", "gait_phase", "--config", cfg, "--out", out, "--set", "train.epochs=1",
           "--set", "train.augment.rotate_deg=10")
    saved = (out / "config.yaml").read_text()
    assert "rotate_deg: 10" in saved and "epochs: 1\n" in saved
    bad = runner.invoke(app, ["fit", "--tasks", "gait_phase", "--config", str(cfg), "--out", str(tmp_path / "r2"),
                              "--set", "train.rotate=10"])
    assert bad.exit_code == 2 and "unknown field 'train.rotate'" in bad.output


def test_gait_phase_experiment_fold_out_of_range_is_one_line(tmp_path):
    bad = runner.invoke(app, ["experiment", "gait-phase", "--config", str(tiny_config(tmp_path)), "--folds", "4",
                              "--fold", "4", "--out", str(tmp_path / "gp")])
    assert bad.exit_code != 0 and "--fold 4: the folds are numbered 0 to 3 (--folds 4)" in bad.output
    assert not (tmp_path / "gp").exists()
