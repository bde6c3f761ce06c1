"""What the command line does with bad input: one line on stderr, a non-zero exit, nothing written."""

from __future__ import annotations

import pytest

from exotask.cli import reader_options
from exotask.errors import ConfigError
from tests.helpers import leftovers, one_line_error, tiny_config


def test_bad_config_missing_data_and_malformed_csv_fail_cleanly(tmp_path, cli):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train:\n  epochs: 0\n")
    one_line_error(cli("fit", "--tasks", "gait_phase", "--config", bad, "--out", tmp_path / "r1"),
                   "train.epochs", "greater than or equal to 1")
    one_line_error(cli("fit", "--tasks", "gait_phase", "--data", tmp_path / "nope", "--out", tmp_path / "r2"),
                   "does not exist")
    (tmp_path / "csv").mkdir()
    (tmp_path / "csv" / "a.csv").write_text("time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n0,1,2,3,4,5,x\n")
    one_line_error(cli("fit", "--tasks", "gait_phase", "--data", tmp_path / "csv", "--out", tmp_path / "r3"),
                   "a.csv line 2, column 'gyro_z'")
    one_line_error(cli("fit", "--tasks", "gait_fase", "--out", tmp_path / "r4"), "did you mean gait_phase")
    one_line_error(cli("evaluate", "--ckpt", bad), "not a readable checkpoint", "not a file written by torch.save")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(("r", ".r"))] == []


def test_gait_phase_experiment_fold_out_of_range_is_one_line(tmp_path, cli):
    bad = cli("experiment", "gait-phase", "--config", tiny_config(tmp_path), "--folds", "4", "--fold", "4",
              "--out", tmp_path / "gp")
    one_line_error(bad, "--fold 4: the folds are numbered 0 to 3 (--folds 4)")
    assert not (tmp_path / "gp").exists()


def test_usage_errors_are_one_line(tmp_path, cli):
    one_line_error(cli("fit", "--tasks", "gait_phase", "--epochs", "0"), "--epochs")
    one_line_error(cli("transfer", "--from", "x.ckpt", "--task", "terrain", "--train-cycles", "0"), "--train-cycles")
    one_line_error(cli("fit"), "give --tasks")
    one_line_error(cli("fit", "--tasks", "gait_phase", "--option", "novalue"), "expected KEY=VALUE")


def test_reader_options_from_the_command_line():
    assert reader_options(["side=both", "rate_hz=100", "faults.flat_s=0.5", "activities=[walking, various]"]) == {
        "side": "both", "rate_hz": 100, "faults": {"flat_s": 0.5}, "activities": ["walking", "various"]}
    with pytest.raises(ConfigError, match="both as a value and as a group"):
        reader_options(["faults=1", "faults.flat_s=2"])


def test_device_settings_are_validated_in_one_line(tmp_path, cli):
    path = tiny_config(tmp_path)
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "x", "--strategy", "fsdp",
               cwd=tmp_path)
    assert proc.returncode == 2 and "train.strategy" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "x", "--devices", "0")
    assert proc.returncode == 2 and "devices must be at least 1" in proc.stderr
    assert not (tmp_path / "x").exists() and leftovers(tmp_path) == []


def test_resume_without_an_interrupted_fit_is_one_line(tmp_path, cli):
    proc = cli("fit", "--resume", tmp_path / "nothing", cwd=tmp_path)
    assert proc.returncode == 2 and "no interrupted fit there" in proc.stderr and "Traceback" not in proc.stderr
    proc = cli("fit", "--resume", tmp_path / "nothing", "--epochs", "3")
    assert proc.returncode == 2 and "drop --epochs" in proc.stderr
