"""`exotask calibrate`: a new wearer in one verb, from the recipe stored beside the head; a sensor frame found
offline travels with the model into its export and the streaming predictor."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from exotask.config import DataSettings
from exotask.model.checkpoint import read_checkpoint
from exotask.recordings.csvformat import read_folder, write_folder
from exotask.recordings.frame import axis_matrix
from exotask.recordings.synth import SynthSettings, generate
from exotask.testing import run
from exotask.workflows.calibrate import calibration_settings
from tests.helpers import run_ok, turned

MAP = ["-x", "z", "y"]  # how the wearer's sensor axes map into the model's


@pytest.fixture(scope="module")
def wearer(tmp_path_factory):
    """A new synthetic wearer with a foot IMU (CSV), recorded by a sensor whose axes are turned: read with
    ``-o axes=[-x,z,y]`` it is in the model's frame."""
    root = tmp_path_factory.mktemp("wearer")
    recs = generate(SynthSettings(subjects=1, cadences=[100], seconds=10.0, seed=9, contact="foot_imu"))
    sensor = axis_matrix(MAP).T
    write_folder(turned(recs, sensor), root / "csv")
    return root / "csv", recs


@pytest.fixture(scope="module")
def calibrated(two_task_ckpt, wearer, tmp_path_factory):
    out = tmp_path_factory.mktemp("calibrated") / "run"
    done = run_ok("calibrate", "--from", two_task_ckpt, "--data", wearer[0], "-o", "axes=[-x,z,y]", "--cycles", "2",
                  "--out", out)
    return out, done


def test_calibrate_trains_the_newest_head_with_its_stored_recipe(calibrated, two_task_ckpt):
    out, done = calibrated
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["protocol"]["per_class"] == 2 and "2 gait cycles per class" in done.stdout
    meta = read_checkpoint(out / "model.ckpt")["exotask"]
    before = read_checkpoint(two_task_ckpt)["exotask"]
    last = meta["history"][-1]
    assert last["transfer"] == "terrain" and last["calibrated"] is True
    # the recipe stored by the transfer that made the head (2 epochs there), not a config's defaults
    assert before["tasks"]["terrain"]["recipe"]["epochs"] == 2 and last["epochs"] == 2
    assert meta["tasks"]["terrain"]["data"]["options"] == {"axes": MAP}
    assert 0 <= metrics["test"]["terrain/balanced_accuracy"] <= 1 and metrics["windows"]["test"] > 0
    # the head as it came, on the same test windows, printed before the calibrated head's figures
    before = metrics["before_calibration"]["terrain/balanced_accuracy"]
    assert 0 <= before <= 1 and done.stdout.index("Before calibration:") < done.stdout.index("Test (")


def test_a_fit_stores_each_heads_recipe_and_calibrate_finds_the_task(gpr, two_task_ckpt, wearer):
    record = read_checkpoint(gpr)["exotask"]["tasks"]["gait_phase"]
    assert record["recipe"]["made_by"] == "fit" and record["recipe"]["attach"] == record["attach"]
    raw, task = calibration_settings(gpr, None, DataSettings(path=str(wearer[0])))
    assert task == "gait_phase" and raw["transfer"]["calibrate"] is True
    assert raw["data"]["format"] is None and raw["data"]["options"] == {}  # CSV: its own reader's defaults
    assert calibration_settings(two_task_ckpt, None, DataSettings(path=str(wearer[0])))[1] == "terrain"
    done = run("calibrate", "--from", two_task_ckpt, "--data", wearer[0], "--task", "activity")
    assert done.returncode == 2 and "has no task 'activity' to calibrate" in done.stderr


def test_the_frame_travels_into_the_export_and_the_stream(calibrated, exported, wearer, tmp_path):
    pytest.importorskip("onnxruntime")
    from exotask.deploy.export import export_model
    from exotask.stream import StreamPredictor

    out, _ = calibrated
    meta = export_model(out / "model.ckpt", tmp_path / "model.onnx")
    frame = meta["input"]["frame"]
    assert frame["options"] == {"axes": MAP}
    np.testing.assert_allclose(frame["acc_matrix"], axis_matrix(MAP))
    np.testing.assert_allclose(frame["gyro_matrix"], axis_matrix(MAP))  # a rotation: the rate turns alike
    assert meta["frame_reference"] is not None
    # the sensor's own samples, streamed into the calibrated model, give the gait phase the original model gives on
    # samples in its frame (the gait-phase head and its blocks stayed frozen)
    raw = read_folder(wearer[0])[0].imu
    model_frame = {r.recording_id: r for r in wearer[1]}[read_folder(wearer[0])[0].recording_id].imu
    n = meta["input"]["window_samples"]
    raw_windows = np.stack([raw[i : i + n] for i in range(0, 200, 20)])
    ref_windows = np.stack([model_frame[i : i + n] for i in range(0, 200, 20)])
    mine = StreamPredictor(tmp_path / "model.onnx").predict_windows(raw_windows)[0]
    theirs = StreamPredictor(exported[1]).predict_windows(ref_windows)[0]
    np.testing.assert_allclose(mine, theirs, atol=2e-3)
    stream = StreamPredictor(tmp_path / "model.onnx")
    for row in raw[:n]:
        last = stream.update(row)
    np.testing.assert_allclose(last["gait_phase"], mine[0], atol=1e-4)


def test_a_configs_reader_options_never_reach_another_formats_reader(tmp_path, wearer):
    from exotask.cli.overrides import TRANSFER, Overrides, raw_settings

    cfg = tmp_path / "hugadb.yaml"
    hugadb = tmp_path / "hugadb"
    hugadb.mkdir()
    (hugadb / "HuGaDB_v1_walking_01_00.txt").write_text("")
    cfg.write_text(f"data: {{path: {hugadb}, options: {{side: both, rate_hz: 58.8}}}}\n")
    raw, _ = raw_settings(cfg, Overrides(TRANSFER, {"data": str(wearer[0])}, options=["axes=[-x,z,y]"]))
    assert raw["data"]["path"] == str(wearer[0]) and raw["data"]["options"] == {"axes": MAP}
    same, _ = raw_settings(cfg, Overrides(TRANSFER, {"data": str(hugadb)}))
    assert same["data"]["options"] == {"side": "both", "rate_hz": 58.8}


def test_transfer_balanced_trains_on_every_labelled_window(gpr, tmp_path):
    out = tmp_path / "run"
    done = run_ok("transfer", "--from", gpr, "--task", "terrain", "--balanced", "--epochs", "1", "--out", out,
                  "--set", "data.synth={subjects: 2, cadences: [100], seconds: 10.0, seed: 5}")
    assert "every labelled window" in done.stdout and "no test windows left: test it on other recordings" in done.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["protocol"]["by"] == "balanced" and metrics["windows"]["train"] > 0
    assert run("transfer", "--from", gpr, "--task", "terrain", "--balanced", "--train-cycles", "2").returncode == 2


def test_calibrate_method_offset_turns_only_the_gait_phase_output(two_task_ckpt, wearer, tmp_path):
    import torch

    from exotask.model.checkpoint import load_model

    out = tmp_path / "run"
    done = run_ok("calibrate", "--from", two_task_ckpt, "--data", wearer[0], "-o", "axes=[-x,z,y]", "--task",
                  "gait_phase", "--method", "offset", "--cycles", "3", "--spread-over", "terrain", "--out", out)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["protocol"]["spread_over"] == "terrain" and "3 gait cycles in all, spread over terrain" in done.stdout
    lead = metrics["offset"]["lead_pct"]
    assert f"removed lead_pct {lead:+.4g}" in done.stdout and "Before calibration:" in done.stdout
    record = read_checkpoint(out / "model.ckpt")["exotask"]["tasks"]["gait_phase"]
    assert record["recipe"]["method"] == "offset" and record["recipe"]["epochs_trained"] == 0
    assert record["recipe"]["offset"] == metrics["offset"]
    # the run's log (and every tracker beside it) has what was removed and the test metrics; no loss curve
    with open(out / "logs" / "metrics.csv", newline="") as f:
        logged = {k: float(v) for row in csv.DictReader(f) for k, v in row.items() if v not in ("", None)}
    assert logged["offset/gait_phase/lead_pct"] == pytest.approx(lead)
    assert logged["test/gait_phase/rmse"] == pytest.approx(metrics["test"]["gait_phase/rmse"])
    assert not (out / "loss.png").exists()
    before, after = load_model(two_task_ckpt).module, load_model(out / "model.ckpt").module
    changed = {k for k, v in before.state_dict().items() if not torch.equal(v, after.state_dict()[k])}
    assert changed and all(k.startswith("heads.gait_phase.") for k in changed)  # the terrain head, every block: as they were
    x = torch.randn(4, 6, 200)
    with torch.no_grad():
        a, b = before(x, ["gait_phase"])["gait_phase"], after(x, ["gait_phase"])["gait_phase"]
    task = before.tasks["gait_phase"]
    moved = (task.decode(a) - task.decode(b) + 50) % 100 - 50
    np.testing.assert_allclose(moved, lead, atol=1e-3)  # every phase moved by the lead it removed
    # the next calibration of the result trains as this one started from, not with this run's --method
    raw, _ = calibration_settings(out / "model.ckpt", "gait_phase", DataSettings(path=str(wearer[0])))
    assert raw["transfer"]["head"]["method"] == "train"


def test_calibrate_method_offset_shifts_only_the_terrain_heads_output_bias(two_task_ckpt, wearer, tmp_path):
    import torch

    from exotask.model.checkpoint import load_model

    out = tmp_path / "run"
    done = run_ok("calibrate", "--from", two_task_ckpt, "--data", wearer[0], "-o", "axes=[-x,z,y]", "--task", "terrain",
                  "--method", "offset", "--cycles", "2", "--out", out)
    shifts = json.loads((out / "metrics.json").read_text())["offset"]
    assert set(shifts) == {"logit_shift/level_walking", "logit_shift/stair_ascent", "logit_shift/stair_descent"}
    assert "removed logit_shift/level_walking" in done.stdout
    before, after = load_model(two_task_ckpt).module.state_dict(), load_model(out / "model.ckpt").module.state_dict()
    changed = [k for k, v in before.items() if not torch.equal(v, after[k])]
    assert len(changed) == 1 and changed[0].startswith("heads.terrain.") and changed[0].endswith(".bias")


def test_a_task_without_an_offset_calibration_says_so_before_reading_data(two_task_ckpt, plugin_path, tmp_path):
    from exotask.config import parse_config
    from exotask.errors import ConfigError
    from exotask.workflows.transfer import transfer

    plugin_path("cadence")  # a regression plugin without Task.remove_offset
    transfer(two_task_ckpt, "cadence", parse_config({"transfer": {"head": {"epochs": 1}, "shots": {"cycles": 3}}}),
             tmp_path / "cad")
    calibrate = parse_config({"data": {"path": str(tmp_path / "absent")}, "transfer": {"head": {"method": "offset"},
                                                                                       "calibrate": True}})
    with pytest.raises(ConfigError, match="task 'cadence' offers no offset calibration"):  # the data is never read
        transfer(tmp_path / "cad" / "model.ckpt", "cadence", calibrate, tmp_path / "run")
    assert not (tmp_path / "run").exists()
    done = run("transfer", "--from", two_task_ckpt, "--task", "activity", "--set", "transfer.head.method=offset",
               "--out", tmp_path / "run")
    assert done.returncode == 2 and "a new head must train" in done.stderr and "Traceback" not in done.stderr


def test_a_heads_calibration_recipe_is_the_one_its_fit_or_transfer_set(gpr, tmp_path):
    from exotask.workflows.fit import fit
    from tests.helpers import small_config

    fit(small_config(tasks={"gait_phase": {"calibration": {"lr": 1e-4, "method": "offset"}}}), ["gait_phase"],
        tmp_path / "fit")
    raw, _ = calibration_settings(tmp_path / "fit" / "model.ckpt", None, DataSettings(path=None))
    assert raw["transfer"]["head"]["lr"] == 1e-4 and raw["transfer"]["head"]["method"] == "offset"
    run_ok("transfer", "--from", gpr, "--task", "terrain", "--epochs", "1", "--out", tmp_path / "tc",
           "--set", "tasks.terrain.calibration={epochs: 7, lr: 3.0e-4}",
           "--set", "data.synth={subjects: 2, cadences: [100], seconds: 10.0, seed: 5}")
    record = read_checkpoint(tmp_path / "tc" / "model.ckpt")["exotask"]["tasks"]["terrain"]
    assert record["recipe"]["epochs"] == 1 and record["calibration"]["epochs"] == 7  # trained with 1, calibrates with 7
    raw, task = calibration_settings(tmp_path / "tc" / "model.ckpt", None, DataSettings(path=None))
    assert task == "terrain" and raw["transfer"]["head"]["epochs"] == 7 and raw["transfer"]["head"]["lr"] == 3e-4
