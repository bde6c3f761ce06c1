"""exotask fit as a library call: the saved config, joint training on partly labelled data, reproducibility, loss
weightings and balanced draws in the checkpoint, interruptions and resume, trackers."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import torch
import yaml
from exotask_plugins.terrain import TerrainTask

from exotask.config import load_config, parse_config
from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.errors import ConfigError, Interrupted
from exotask.model.checkpoint import load_model
from exotask.recordings.recording import Recording
from exotask.workflows import trainer as trainer_module
from exotask.workflows.fit import fit
from tests.helpers import RUN_TRAIN, leftovers, run_config, tiny_config
from tests.helpers import small_config as config


def test_fit_of_another_task_saves_the_config_of_that_run_and_reports_terrain_per_group(tmp_path):
    cfg = parse_config({**yaml.safe_load(tiny_config(tmp_path).read_text()),
                        "tasks": {"terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}}},
                       "tiny.yaml")
    res = fit(cfg, ["terrain"], tmp_path / "tc")
    saved = load_config(tmp_path / "tc" / "config.yaml")
    assert list(saved.tasks) == ["terrain"] and saved.tasks["terrain"].attach == "block4"
    meta = torch.load(tmp_path / "tc" / "model.ckpt", weights_only=True)["exotask"]
    assert list(meta["config"]["tasks"]) == ["terrain"]
    for group in res.metrics["test_by_terrain"].values():  # one class per group: balanced = accuracy
        assert group["terrain/balanced_accuracy"] == pytest.approx(group["terrain/accuracy"])
    assert (tmp_path / "tc" / "terrain_confusion.png").is_file() and res.metrics["matrices"]["terrain/confusion"]


def test_an_existing_out_is_reported_before_any_data_is_read(tmp_path):
    out = tmp_path / "taken"
    out.mkdir()
    (out / "x").write_text("mine")
    cfg = parse_config({"data": {"path": str(tmp_path / "does-not-exist")}})
    with pytest.raises(ConfigError, match="already exists"):  # not "data folder ... does not exist"
        fit(cfg, ["gait_phase"], out)
    assert (out / "x").read_text() == "mine"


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
    res = fit(cfg, ["gait_phase", "terrain"], tmp_path / "joint")
    assert {"gait_phase/rmse", "terrain/accuracy", "terrain/macro_f1"} <= set(res.metrics["test"])
    assert np.array(res.metrics["matrices"]["terrain/confusion"]).shape == (3, 3)
    assert (tmp_path / "joint" / "terrain_confusion.png").is_file()
    meta = torch.load(tmp_path / "joint" / "model.ckpt", weights_only=True)["exotask"]
    assert meta["tasks"]["terrain"]["loss_weight"] == 2.0


def test_two_fits_with_one_seed_agree_exactly(tmp_path):
    path = tiny_config(tmp_path, pipeline={"stride": 8}, train={"epochs": 2, "batch_size": 64, "lr": 1e-3, "weighting": "dwa"},
                       tasks={"gait_phase": {}, "terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    for name in ("a", "b"):
        fit(load_config(path), ["gait_phase", "terrain"], tmp_path / name)
    a, b = (json.loads((tmp_path / n / "metrics.json").read_text()) for n in ("a", "b"))
    assert a["test"] == b["test"] and a["matrices"] == b["matrices"]
    wa, wb = (torch.load(tmp_path / n / "model.ckpt", weights_only=True)["state_dict"] for n in ("a", "b"))
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)

TASKS = ["gait_phase", "terrain"]


@pytest.mark.parametrize("strategy", ["uncertainty", "dwa"])
def test_a_fit_keeps_the_strategy_state_in_the_checkpoint(tmp_path, strategy):
    from exotask.workflows.fit import fit

    path = tiny_config(tmp_path, train={"epochs": 2, "batch_size": 64, "lr": 1e-2, "weighting": strategy},
                       tasks={"gait_phase": {}, "terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    fit(load_config(path), TASKS, tmp_path / "run")
    loaded = load_model(tmp_path / "run" / "model.ckpt")
    w = loaded.module.weighting
    assert type(w).name == strategy and w.task_names == TASKS
    assert loaded.meta["weighting"]["name"] == strategy
    log = (tmp_path / "run" / "logs" / "metrics.csv").read_text()
    assert "train/terrain/weight" in log
    if strategy == "uncertainty":
        assert not torch.allclose(w.log_variance, torch.zeros(2))  # trained by the optimiser with the model
    else:
        assert int(w.epochs) == 2 and not torch.allclose(w.lam, torch.ones(2))  # its history came back too


def test_balance_by_a_label_column_of_the_data(tmp_path, messages):
    """train.balance may name a label column (terrain) when no terrain task is fitted: each terrain is drawn as
    often; a name that is neither a task nor a column is one line naming both."""
    from exotask_plugins.gait_phase import GaitPhaseTask

    from exotask.data.pipeline import PipelineSettings
    from exotask.data.windowset import WindowSet
    from exotask.recordings.synth import SynthSettings, generate
    from exotask.workflows.fit import fit

    recs = generate(SynthSettings(subjects=1, cadences=[100], seconds=6, seed=0))
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=4))
    idx = np.arange(len(ws))
    codes = ws.class_codes("terrain", idx)
    terrain = ws.label_at_ends("terrain", idx // ws.n_copies)
    assert sorted(set(codes.tolist())) == [0, 1, 2] and len(set(zip(codes, terrain))) == 3  # one code per terrain
    cfg = load_config(tiny_config(tmp_path, train={"epochs": 1, "batch_size": 64, "balance": "terrain"}))
    fit(cfg, ["gait_phase"], tmp_path / "run")
    assert any("balanced over the classes of 'terrain'" in s for s in messages)
    bad = load_config(tiny_config(tmp_path, train={"epochs": 1, "balance": "surface"}))
    with pytest.raises(ConfigError, match="'surface', which is neither a classification task of this fit .* nor a label"
                                          " column of the data \\(columns: terrain\\)"):
        fit(bad, ["gait_phase"], tmp_path / "run2")


def test_ctrl_c_keeps_a_resumable_fit_and_the_same_command_resumes_it(tmp_path, monkeypatch, messages):
    path = run_config(tmp_path, train={**RUN_TRAIN, "epochs": 3}, pipeline={"stride": 16})
    seen = []

    def on_disk_when_an_epoch_starts(self, trainer, pl_module):  # what a fit killed now would resume from
        folder = tmp_path / "straight.partial"
        if (folder / "last.ckpt").is_file():
            done = trainer_module.resume_point(folder / "last.ckpt")[0]
            with open(folder / "logs" / "metrics.csv", newline="") as f:
                logged = {int(r["epoch"]) for r in csv.DictReader(f) if r.get("train/loss")}
            seen.append((trainer.current_epoch, done, set(range(done)) <= logged))

    monkeypatch.setattr(trainer_module.EpochLine, "on_train_epoch_start", on_disk_when_an_epoch_starts, raising=False)
    straight = fit(load_config(path), ["gait_phase"], tmp_path / "straight")
    monkeypatch.delattr(trainer_module.EpochLine, "on_train_epoch_start")
    # an epoch's checkpoint is put in place only once its log lines are written (Lightning logs an epoch's training
    # loss after saving its checkpoint): at the third epoch's start, the first epoch's, whose lines are on disk
    assert seen == [(2, 1, True)]
    def ctrl_c_in_epoch_3(self, trainer, pl_module, batch, batch_idx):
        if trainer.current_epoch == 2 and batch_idx == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module.EpochLine, "on_train_batch_start", ctrl_c_in_epoch_3, raising=False)
    with pytest.raises(Interrupted, match=r"interrupted; the fit resumes after epoch 2 with `exotask fit --resume"):
        fit(load_config(path), ["gait_phase"], tmp_path / "run")
    assert not (tmp_path / "run").exists() and (tmp_path / "run.partial").is_dir()
    monkeypatch.delattr(trainer_module.EpochLine, "on_train_batch_start")
    # another command for the same --out is refused, naming the kept fit
    from exotask.errors import ConfigError

    with pytest.raises(ConfigError, match="holds an interrupted fit of other tasks or settings"):
        fit(load_config(path), ["gait_phase", "terrain"], tmp_path / "run")
    messages.clear()
    again = fit(load_config(path), ["gait_phase"], tmp_path / "run")
    assert any("Resuming the interrupted fit after epoch 2/3" in s for s in messages)
    assert again.metrics["test"] == straight.metrics["test"] and leftovers(tmp_path) == []


def test_ctrl_c_before_the_first_epoch_ends_leaves_nothing(tmp_path, monkeypatch):
    path = run_config(tmp_path)

    def ctrl_c(self, trainer, pl_module, batch, batch_idx):
        raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module.EpochLine, "on_train_batch_start", ctrl_c, raising=False)
    with pytest.raises(KeyboardInterrupt):
        fit(load_config(path), ["gait_phase"], tmp_path / "run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_a_tracker_that_is_not_installed_is_one_line_before_any_data(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mlflow" else real(name, *a))
    from exotask.errors import ConfigError

    with pytest.raises(ConfigError, match=r"train.loggers: 'mlflow' needs the mlflow package.*pip install mlflow"):
        fit(load_config(run_config(tmp_path, train={**RUN_TRAIN, "loggers": ["mlflow"]})), ["gait_phase"],
            tmp_path / "run")
    assert not (tmp_path / "run").exists() and leftovers(tmp_path) == []
