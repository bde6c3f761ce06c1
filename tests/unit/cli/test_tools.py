"""The commands around training: the plugin listing, data inspect, export, predict and stream, and trackers beside the
CSV log."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exotask.recordings.synth import SynthSettings, generate
from tests.helpers import RUN_TRAIN, run_config
from tests.hugadb_files import rows_with, write_hugadb


def test_a_tensorboard_log_beside_the_csv_log(tmp_path, cli):
    pytest.importorskip("tensorboard")
    path = run_config(tmp_path, train={**RUN_TRAIN, "epochs": 1})
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "run", "--logger", "tensorboard",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    events = list((tmp_path / "run" / "logs" / "tensorboard").glob("events.out.tfevents.*"))
    assert events and (tmp_path / "run" / "logs" / "metrics.csv").is_file()
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    assert {"train/loss", "val/gait_phase/rmse"} <= set(acc.Tags()["scalars"])
    assert "train.lr" in (tmp_path / "run" / "logs" / "tensorboard" / "hparams.yaml").read_text()


def test_export_predict_and_stream_from_the_command_line(exported, tmp_path, cli):
    ckpt, _, _ = exported
    from exotask.recordings.csvformat import write_folder

    write_folder(generate(SynthSettings(subjects=1, cadences=[90], terrains=["stair_ascent"], seconds=5)),
                 tmp_path / "d")
    res = cli("export", "--ckpt", ckpt, "--out", tmp_path / "m.onnx")
    assert res.returncode == 0 and "input imu (batch, 80, 6)" in res.stdout, res.stdout + res.stderr
    res = cli("stream", "--model", tmp_path / "m.onnx", "--data", tmp_path / "d")
    assert res.returncode == 0, res.stderr
    assert "Update latency over" in res.stdout and "same class 1" in res.stdout
    # a minimum dwell: the streamed decisions are compared with offline prediction under the same rule
    res = cli("stream", "--model", tmp_path / "m.onnx", "--data", tmp_path / "d", "--switch", "terrain=0.3,0.1")
    assert res.returncode == 0 and "same class 1" in res.stdout, res.stdout + res.stderr
    res = cli("stream", "--model", tmp_path / "m.onnx", "--data", tmp_path / "d", "--switch", "terrain=long")
    assert res.returncode != 0 and "--switch 'terrain=long': expected TASK=DWELL_SECONDS" in res.stderr
    assert "Traceback" not in res.stderr


def test_data_inspect_flags_a_sensor_that_sits_turned(tmp_path, private_cache, cli):
    """`exotask data inspect` on HuGaDB files: gravity while standing, per person; the turned thigh sensor is named."""
    c, s = np.cos(np.radians(49.0)), np.sin(np.radians(49.0))
    for subject in ("01", "02", "03", "04"):
        turned = {"acc_lt_x": int(16384 * c), "acc_lt_y": int(16384 * s)} if subject == "04" else {}
        write_hugadb(tmp_path / f"HuGaDB_v1_standing_{subject}_00.txt", rows_with(act=8, **turned), acts=(8,))
    result = cli("data", "inspect", tmp_path, env={"COLUMNS": "200"})
    assert result.returncode == 0, result.stderr
    assert "subject 04: gravity 49° from the others' while activity=standing (limit 20°): the sensor sits turned" in result.stdout
    assert "subject 01:" not in result.stdout


def test_cli_lists_third_party_and_broken_plugins(cli, plugin_path):
    plugin_path("demo", "broken")
    done = cli("tasks", "--json")
    assert done.returncode == 0, done.stderr
    rows = {r["name"]: r for r in json.loads(done.stdout)}
    assert rows["gait_phase"]["attach"] == "block9" and rows["gait_phase"]["metrics"] == ["rmse"]
    assert rows["stance"]["distribution"] == "exotask-demo-stance"
    assert rows["broken_task"]["status"].startswith("broken: import failed")
