"""Gait phase for a new wearer: the gait-phase head calibrated on K of the wearer's cycles reads only those cycles'
windows, tests on windows that hold no sample of them, reports the head before and after on the same windows,
and leaves every other head and every frozen block bit-identical; its offset calibration removes the head's lead on
those windows and changes nothing but the head's output layer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from exotask.config import DataSettings, HeadRecipe, parse_config
from exotask.data.specs import FewShotSpec
from exotask.data.windowset import WindowSet
from exotask.model.checkpoint import load_model
from exotask.workflows.calibrate import calibration_settings
from exotask.workflows.transfer import HeadModel, HeadRun, HeadWindows, train_head, transfer

TASK = "gait_phase"


def trained_samples(windows: WindowSet, ends: np.ndarray) -> np.ndarray:
    """Every sample (global index) some window of the given ends reads."""
    read = np.zeros(int(windows.offsets[-1]), dtype=bool)
    span = windows.spans.max(axis=1)[windows.end_recording[ends]]
    for e, s in zip(windows.ends[ends], span):
        read[e - s + 1 : e + 1] = True
    return read


@pytest.mark.parametrize("recipe", [HeadRecipe(epochs=2, lr=1e-3), HeadRecipe(method="offset")], ids=["train", "offset"])
def test_calibration_reads_only_its_cycles_and_tests_on_windows_apart_from_them(gpr, recordings, recipe):
    loaded = load_model(gpr)
    task = loaded.module.tasks[TASK]
    windows = WindowSet(recordings, {TASK: task}, loaded.pipeline.model_copy(update={"stride": 1}))
    split, _ = FewShotSpec(cycles=3).split(seed=4).make(windows, TASK)
    read = trained_samples(windows, split.train)
    cycles = np.zeros_like(read)
    cycles[windows.ends[split.train]] = True  # the training cycles' samples: every one ends a training window
    assert split.test.size and not (trained_samples(windows, split.test) & cycles).any()  # no test window holds one

    def calibrated(recs) -> dict[str, torch.Tensor]:
        ws = WindowSet(recs, {TASK: task}, windows.pipeline)
        module = load_model(gpr).module
        model = HeadModel.own(module, TASK, list(module.backbone.names), True)
        train_head(model, HeadWindows(ws, split.train), recipe, HeadRun(32, seed=0))
        return {k: v.clone() for k, v in module.heads[TASK].state_dict().items()}

    # the wearer's other samples replaced by noise: the calibrated head is the same, bit for bit
    noisy, rng = [], np.random.default_rng(0)
    for i, rec in enumerate(recordings):
        mine = read[windows.offsets[i] : windows.offsets[i + 1]]
        imu = rec.imu.copy()
        imu[~mine] = rng.normal(size=imu[~mine].shape).astype(imu.dtype)
        noisy.append(dataclasses.replace(rec, imu=imu))
    a, b = calibrated(recordings), calibrated(noisy)
    assert all(torch.equal(a[k], b[k]) for k in a)
    original = load_model(gpr).module.heads[TASK].state_dict()
    assert any(not torch.equal(a[k], original[k]) for k in a)  # and it did train


def test_calibrate_gait_phase_keeps_the_other_heads_and_reports_before_and_after(two_task_ckpt, tmp_path):
    raw, name = calibration_settings(two_task_ckpt, TASK, DataSettings(path=None))
    assert name == TASK and raw["transfer"]["calibrate"] is True
    raw["data"] = {"synth": {"subjects": 1, "cadences": [110], "seconds": 12.0, "seed": 21}}  # a new wearer
    raw["transfer"]["shots"] = {"cycles": 4}
    raw["transfer"]["head"].update({"epochs": 3, "stride": 1})
    result = transfer(two_task_ckpt, TASK, parse_config(raw, "test"), tmp_path / "run")
    before, after = load_model(two_task_ckpt).module, load_model(tmp_path / "run" / "model.ckpt").module
    changed = [k for k, v in before.state_dict().items() if not k.startswith(("val_metrics", "test_metrics"))
               and not torch.equal(v, after.state_dict()[k])]
    assert changed and all(k.startswith(f"heads.{TASK}.") for k in changed)  # only the gait-phase head moved
    metrics = result.metrics
    assert metrics["protocol"]["per_class"] == 4 and metrics["windows"]["test"] > 0
    assert set(metrics["before_calibration"]) == set(metrics["test"])  # the same metrics, the same windows
    assert metrics["before_calibration"]["gait_phase/rmse"] != metrics["test"]["gait_phase/rmse"]


def phase_errors(module, windows: WindowSet, idx: np.ndarray) -> np.ndarray:
    """Signed circular errors (prediction − label, % of the cycle) of the gait-phase head on windows ``idx``."""
    module.eval()
    with torch.no_grad():
        b = windows.batch(idx)
        ok = b["valid"][TASK]
        out, target = module(b["x"], [TASK], b["scale"])[TASK][ok], b["target"][TASK][ok]
    d = torch.atan2(out[:, 1], out[:, 0]) - torch.atan2(target[:, 1], target[:, 0])
    return (torch.remainder(d + np.pi, 2 * np.pi) - np.pi).numpy() * 100 / (2 * np.pi)


def circular_mean(errors: np.ndarray) -> float:
    a = errors * 2 * np.pi / 100
    return float(np.arctan2(np.sin(a).mean(), np.cos(a).mean()) * 100 / (2 * np.pi))


def test_offset_calibration_removes_another_definitions_lead_and_touches_only_the_output_layer(two_task_ckpt,
                                                                                                 recordings):
    module = load_model(two_task_ckpt).module
    task = module.tasks[TASK]
    windows = WindowSet(recordings, {TASK: task}, load_model(two_task_ckpt).pipeline.model_copy(update={"stride": 2}))
    theta = np.arctan2(windows.targets[TASK][:, 1], windows.targets[TASK][:, 0]) - 7 * 2 * np.pi / 100
    windows.targets[TASK] = np.stack([np.cos(theta), np.sin(theta)], -1).astype(np.float32)  # labels 7 % earlier
    split, _ = FewShotSpec(cycles=4).split(seed=1).make(windows, TASK)
    train, test = windows.windows_of(split.train), windows.windows_of(split.test)
    lead = circular_mean(phase_errors(module, windows, train))
    before_test = phase_errors(module, windows, test)
    assert lead > 4  # the head leads labels placed 7 % earlier

    original = {k: v.clone() for k, v in module.state_dict().items()}
    model = HeadModel.own(module, TASK, list(module.backbone.names), True)
    held = np.zeros(split.train.size, dtype=bool)
    held[::3] = True  # held-back cycles' windows count as the others: nothing here chooses epochs
    data = HeadWindows(windows, split.train[~held], split.train[held], test=test)
    result = train_head(model, data, HeadRecipe(method="offset"), HeadRun(64, seed=0))
    assert result.epochs == 0 and result.train_windows == train.size
    assert abs(result.offset["lead_pct"] - lead) < 1e-3  # the circular mean error of the training windows
    assert abs(circular_mean(phase_errors(module, windows, train))) < 1e-3  # gone there
    after_test = phase_errors(module, windows, test)
    # every test window's phase moved by the same amount, and the error fell
    np.testing.assert_allclose((before_test - after_test + 50) % 100 - 50, lead, atol=1e-3)
    assert np.sqrt((after_test ** 2).mean()) < np.sqrt((before_test ** 2).mean()) - 2
    assert abs(result.test["gait_phase/rmse"] - np.sqrt((after_test ** 2).mean())) < 1e-3
    changed = {k for k, v in module.state_dict().items() if not torch.equal(v, original[k])}
    last = [n for n, m in module.heads[TASK].named_modules() if isinstance(m, torch.nn.Linear)][-1]
    assert changed == {f"heads.{TASK}.{last}.weight", f"heads.{TASK}.{last}.bias"}


def test_a_calibration_that_does_worse_on_the_held_back_cycle_keeps_the_head_as_it_came(gpr, recordings):
    loaded = load_model(gpr)
    windows = WindowSet(recordings, {TASK: loaded.module.tasks[TASK]}, loaded.pipeline.model_copy(update={"stride": 2}))
    split, _ = FewShotSpec(cycles=4, held_back=1).split(seed=3).make(windows, TASK)
    test = windows.windows_of(split.test)

    def calibrated(lr: float):
        module = load_model(gpr).module
        model = HeadModel.own(module, TASK, list(module.backbone.names), True)
        result = train_head(model, HeadWindows(windows, split.train, split.val, test=test),
                            HeadRecipe(epochs=3, lr=lr), HeadRun(64, seed=0))
        return result, module.heads[TASK].state_dict()

    kept, head = calibrated(lr=50.0)  # a rate that wrecks the head: every epoch is worse on the held-back cycle
    original = load_model(gpr).module.heads[TASK].state_dict()
    assert kept.epochs == 0 and kept.held_back_start < min(kept.held_back_losses)
    assert all(torch.equal(head[k], original[k]) for k in original)
    trained, head = calibrated(lr=1e-3)  # the synthetic wearer is the training set's kind: training pays there
    assert trained.epochs > 0 and min(trained.held_back_losses) < trained.held_back_start
    assert any(not torch.equal(head[k], original[k]) for k in original)


def test_folds_choose_the_epochs_on_their_window_weighted_losses_and_then_all_cycles_train(gpr, recordings):
    loaded = load_model(gpr)
    windows = WindowSet(recordings, {TASK: loaded.module.tasks[TASK]}, loaded.pipeline.model_copy(update={"stride": 2}))
    split, _ = FewShotSpec(cycles=4).split(seed=3).make(windows, TASK)
    ends = split.train
    a, b = ends[: ends.size // 2], ends[ends.size // 2 :]  # two folds
    recipe = HeadRecipe(epochs=3, lr=1e-3)

    def calibrated(data: HeadWindows):
        module = load_model(gpr).module
        result = train_head(HeadModel.own(module, TASK, list(module.backbone.names), True), data, recipe,
                            HeadRun(64, seed=0))
        return result, module.heads[TASK].state_dict()

    one_a, _ = calibrated(HeadWindows(windows, np.setdiff1d(ends, a), a))  # fold a, the held-back way
    same_a, _ = calibrated(HeadWindows(windows, ends, folds=[a]))
    assert same_a.held_back_losses == pytest.approx(one_a.held_back_losses)
    assert same_a.held_back_start == pytest.approx(one_a.held_back_start)
    one_b, _ = calibrated(HeadWindows(windows, ends, folds=[b]))
    both, _ = calibrated(HeadWindows(windows, ends, folds=[a, b]))
    w = windows.windows_of(a).size / windows.windows_of(ends).size
    assert both.held_back_losses == pytest.approx(w * np.array(one_a.held_back_losses)
                                                  + (1 - w) * np.array(one_b.held_back_losses))
    assert both.held_back_start == pytest.approx(w * one_a.held_back_start + (1 - w) * one_b.held_back_start)
    best = int(np.argmin(both.held_back_losses)) + 1 if min(both.held_back_losses) < both.held_back_start else 0
    assert both.epochs == best
    assert both.train_windows == (windows.windows_of(ends).size if best else 0)  # then every fold's windows train
    with pytest.raises(ValueError, match="held_back or folds"):
        HeadWindows(windows, ends, a, folds=[b])
    with pytest.raises(ValueError, match="leaves some to train"):
        HeadWindows(windows, ends, folds=[ends])


def test_an_offset_calibration_without_test_windows_still_logs_what_it_removed(gpr, recordings, tmp_path):
    import csv

    loaded = load_model(gpr)
    windows = WindowSet(recordings, {TASK: loaded.module.tasks[TASK]}, loaded.pipeline.model_copy(update={"stride": 4}))
    split, _ = FewShotSpec(cycles=3).split(seed=0).make(windows, TASK)
    module = loaded.module
    result = train_head(HeadModel.own(module, TASK, list(module.backbone.names), True), HeadWindows(windows, split.train),
                        HeadRecipe(method="offset"), HeadRun(32, seed=0, root=tmp_path))
    with open(tmp_path / "logs" / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[0][f"offset/{TASK}/lead_pct"]) == pytest.approx(result.offset["lead_pct"])
    assert result.test == {} and (tmp_path / "model.ckpt").is_file()
