"""The data-efficiency experiment: Models 1/2/3 over seeds and K with resume, per-user calibration with people folds and
shared backbones, population and joint heads, its settings and its one-line errors."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from exotask_plugins.terrain import TerrainTask

from exotask.config import ExotaskConfig, merge_settings, parse_config
from exotask.contracts.registry import discover_tasks
from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.errors import ConfigError, PluginError
from exotask.experiments.data_efficiency import calibration_folds, data_efficiency, person_windows, scored_windows
from exotask.experiments.models import Build, build
from exotask.experiments.report import mean_std
from exotask.experiments.settings import experiment_settings, narrow_models_at
from exotask.model.checkpoint import load_model
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.tasks import resolve_task
from tests.helpers import LEGACY, SYNTH3, TINY_SYNTH
from tests.helpers import small_config as config


def test_data_efficiency_end_to_end_with_two_seeds_and_resume(tmp_path):
    cfg = config(experiment={"seeds": [0, 1], "cycles": [2, 3], "pretrain_epochs": 1, "pretrain_stride": 8,
                             "curve_windows": 200}, transfer={"head": {"epochs": 2}}, pipeline={"stride": 4})
    out = tmp_path / "de"
    res = data_efficiency(cfg, out)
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
    again = data_efficiency(cfg, out)  # resumes: nothing is retrained
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").rglob("*.json")} == stamp
    assert again["summary"] == res["summary"]


def test_per_user_calibration_protocol_pretrains_without_each_person(tmp_path):
    cfg = parse_config({
        "seed": 0, "data": {"synth": {"subjects": 3, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3},
        "transfer": {"head": {"epochs": 1}}, "tasks": {"terrain": {}},
        "experiment": {"protocol": "per_subject", "calibration_subjects": ["S01", "S02"], "seeds": [0], "cycles": [2],
                       "pretrain_epochs": 1, "pretrain_stride": 8, "models": ["pretrained", "scratch"],
                       "curve_windows": 100}})
    out = tmp_path / "cal"
    res = data_efficiency(cfg, out)
    for person in ("S01", "S02"):  # each backbone never saw the person it calibrates for
        meta = torch.load(out / "pretrain" / f"subject{person}" / "model.ckpt", weights_only=True)["exotask"]
        assert person in meta["data"]["exclude_subjects"]
    assert {r["subject"] for r in res["runs"]} == {"S01", "S02"} and len(res["runs"]) == 4
    block = res["per_subject"]["2"]
    assert block["pretrained"]["people"] == 2 and set(block["pretrained"]["by_subject"]) == {"S01", "S02"}
    assert block["model1_minus_model2"]["pairs"] == 2
    assert "Per-user calibration" in (out / "results.md").read_text()
    with pytest.raises(ConfigError, match="no recordings of S09"):
        data_efficiency(cfg.model_copy(update={"experiment": {**cfg.experiment, "calibration_subjects": ["S09"]}}),
                        tmp_path / "bad")


def test_deployed_test_lengths_keep_the_middle_window_only(windows):
    ends = np.array([3, 10, 11])
    np.testing.assert_array_equal(scored_windows(windows, ends, "deployed"), ends * 3 + 1)  # 1.6 s of 1.5/1.6/1.7
    np.testing.assert_array_equal(scored_windows(windows, ends, "all"), windows.windows_of(ends))


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_people_folds_are_consecutive_and_cover_everyone_once():
    people = ["01", "02", "03", "06", "07", "09", "11"]
    assert calibration_folds(people, 4) == [["01", "02"], ["03", "06"], ["07", "09"], ["11"]]
    assert calibration_folds(people, None) == [[p] for p in people]
    assert calibration_folds(people, 10) == [[p] for p in people]
    assert calibration_folds(people, 1) == [people]


def test_the_experiment_pretrains_one_backbone_per_fold_in_a_shared_folder(tmp_path):
    shared = tmp_path / "backbones"
    raw = {
        "seed": 0, "data": {"synth": {"subjects": 3, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3}, "transfer": {"head": {"epochs": 1}},
        "tasks": {"terrain": {"window_scale": True}},
        "experiment": {"protocol": "per_subject", "calibration_subjects": ["S01", "S02", "S03"],
                       "calibration_folds": 2, "pretrain_dir": str(shared), "seeds": [0], "cycles": [2],
                       "pretrain_epochs": 1, "pretrain_stride": 8, "curve_windows": 100, "test_lengths": "deployed",
                       "models": ["pretrained", "mlp", "population", "population_calibrated"],
                       "population_stride": 8, "population_epochs": 1}}
    res = data_efficiency(parse_config(raw), tmp_path / "cal")
    assert sorted(p.name for p in shared.iterdir()) == ["subjectS03", "subjectsS01+S02"]
    meta = torch.load(shared / "subjectsS01+S02" / "model.ckpt", weights_only=True)["exotask"]
    assert {"S01", "S02"} <= set(meta["data"]["exclude_subjects"])
    assert res["folds"] == [["S01", "S02"], ["S03"]]
    runs = res["runs"]
    assert {r["subject"] for r in runs} == {"S01", "S02", "S03"}
    assert all(set(r["recall"]) == {"level_walking", "stair_ascent", "stair_descent"} for r in runs)
    assert "fold" in res["pretrained_from"]
    # one population head per fold, trained on the people outside it, reused by the calibrated model
    assert sorted(p.name for p in (tmp_path / "cal" / "population").iterdir()) == ["subjectS03.pt", "subjectsS01+S02.pt"]
    by = {(r["subject"], r["model"]): r for r in runs}
    assert by[("S01", "population")]["train_windows"] == by[("S01", "population_calibrated")]["train_windows"]
    assert by[("S01", "population")]["cross_entropy"] != by[("S01", "population_calibrated")]["cross_entropy"]
    # held-back cycles (same backbones, people and draws): each calibrated run picks its epoch count, then all K train
    held = parse_config(merge_settings(raw, {"experiment": {"models": ["pretrained", "population", "population_calibrated"]},
                                             "transfer": {"shots": {"held_back": 1}, "head": {"epochs": 3}}}))
    again = {(r["subject"], r["model"]): r for r in data_efficiency(held, tmp_path / "held")["runs"]}
    for key, run in again.items():
        assert run["train_windows"] == by[key]["train_windows"]
        if key[1] == "population":  # trained on the other people only: nothing to choose
            assert "held_back_loss" not in run
        else:
            assert len(run["held_back_loss"]) == 3 and run["epochs"] == int(np.argmin(run["held_back_loss"])) + 1

    # the head's training windows through a turned sensor: the same windows train, the head is another;
    # with changes made from the training cycles: more windows train, the same ones test
    for name, change in (("turned", {"augment": {"rotate_deg": 40}}), ("changes", {"transitions": 1})):
        variant = parse_config(merge_settings(raw, {"experiment": {"models": ["pretrained"]},
                                                    "transfer": {"head": change}}))
        for run in data_efficiency(variant, tmp_path / name)["runs"]:
            plain = by[(run["subject"], "pretrained")]
            assert run["test_windows"] == plain["test_windows"] and run["cross_entropy"] != plain["cross_entropy"]
            assert (run["train_windows"] > plain["train_windows"]) == (name == "changes")


def test_a_person_without_every_class_cannot_be_calibrated(tmp_path):
    cfg = config()
    recs = [dataclasses.replace(r, labels={"terrain": np.where(r.labels["terrain"] == "stair_descent", "",
                                                               r.labels["terrain"])}) for r in generate(SynthSettings(**SYNTH3))]
    with pytest.raises(ConfigError, match="subject S01 has no samples of stair_descent"):
        person_windows(cfg, recs, "S01", resolve_task(cfg, "terrain", discover_tasks()))


def test_an_offset_recipe_calibrates_trained_heads_only(tmp_path):
    cfg = config(experiment={"models": ["joint_head_calibrated", "pretrained"], "pretrain_task": ["gait_phase", "terrain"]},
                 transfer={"head": {"method": "offset"}})
    with pytest.raises(ConfigError, match="offset', which calibrates a head trained on other people; pretrained train"
                                          " new heads"):
        data_efficiency(cfg, tmp_path / "de")
    assert not (tmp_path / "de").exists()  # refused before anything is read or written


def settings(experiment: dict):
    return experiment_settings(parse_config({"experiment": experiment}, "exp.yaml"))


def test_models_at_limits_a_model_to_some_k_and_is_validated():
    exp = settings({"cycles": [1, 5], "models": ["pretrained", "scratch"], "models_at": {"scratch": [5]}})
    assert [k for k in exp.cycles if exp.runs_at("scratch", k)] == [5]
    assert [k for k in exp.cycles if exp.runs_at("pretrained", k)] == [1, 5]
    with pytest.raises(ConfigError, match="models_at.scratch: \\[2\\] not in experiment.cycles"):
        settings({"cycles": [1, 5], "models": ["scratch"], "models_at": {"scratch": [2]}})
    with pytest.raises(ConfigError, match="models_at names mlp"):
        settings({"models": ["scratch"], "models_at": {"mlp": [5]}})
    with pytest.raises(ConfigError, match="population heads need protocol: per_subject"):
        settings({"models": ["pretrained", "population"]})
    with pytest.raises(ConfigError, match="^exp.yaml: experiment.models.*unknown model 'pretrianed'.*did you mean pretrained"):
        settings({"models": ["pretrianed"]})
    # fit and transfer given a config with an experiment section do not read it
    assert parse_config({"experiment": {"models": ["pretrianed"]}}).experiment == {"models": ["pretrianed"]}


def test_command_line_sweep_narrows_the_configs_models_at():
    config = {"models": ["pretrained", "scratch", "mlp", "population"], "cycles": [1, 5, 20],
              "models_at": {"pretrained": [5], "scratch": [5, 20], "mlp": [5], "population": [5]}}
    # --models scratch,mlp --cycles 20: the entries of models not run go, scratch keeps 20, mlp (no K left) runs at 20
    narrowed = narrow_models_at({**config, "models": ["scratch", "mlp"], "cycles": [20]})
    assert narrowed["models_at"] == {"scratch": [20]}
    exp = settings(narrowed)
    assert exp.runs_at("scratch", 20) and exp.runs_at("mlp", 20)
    assert narrow_models_at(config)["models_at"] == {"pretrained": [5], "scratch": [5, 20], "mlp": [5],
                                                     "population": [5]}
    assert narrow_models_at({"models": ["mlp"]}) == {"models": ["mlp"]}  # nothing to narrow


def test_a_backbone_pretrained_jointly_with_the_task_gets_a_new_head_of_it(tmp_path):
    shared = tmp_path / "backbones"
    cfg = parse_config({
        "seed": 0, "data": {"synth": {"subjects": 2, "cadences": [100], "seconds": 12.0, "seed": 5}},
        "pipeline": {"stride": 4}, "train": {"batch_size": 64, "lr": 1e-3}, "transfer": {"head": {"epochs": 1}},
        "experiment": {"protocol": "per_subject", "pretrain_task": ["gait_phase", "terrain"],
                       "pretrain_dir": str(shared), "seeds": [0], "cycles": [2], "pretrain_epochs": 1,
                       "pretrain_stride": 8, "curve_windows": 100, "test_lengths": "deployed",
                       "models": ["pretrained", "population_calibrated"], "population_stride": 8,
                       "population_epochs": 1}})
    assert experiment_settings(cfg).pretrain_tasks == ["gait_phase", "terrain"]
    res = data_efficiency(cfg, tmp_path / "cal")
    ckpt = shared / "subjectS01" / "model.ckpt"
    loaded = load_model(ckpt)
    assert set(loaded.module.tasks) == {"gait_phase", "terrain"}  # both trained with the backbone
    assert {(r["subject"], r["model"]) for r in res["runs"]} == {
        (s, m) for s in ("S01", "S02") for m in ("pretrained", "population_calibrated")}
    # Model 1 replaces the pretrained terrain head by a freshly initialised one at the attach block
    head = resolve_task(cfg, "terrain", discover_tasks())
    assert head.attach == "block4"
    module = build("pretrained", Build(cfg, head, ckpt, cfg.backbone)).module
    old, new = loaded.module.heads["terrain"].state_dict(), module.heads["terrain"].state_dict()
    assert old.keys() == new.keys() and any(not torch.equal(old[k], new[k]) for k in old)
    assert set(module.tasks) == {"gait_phase", "terrain"}
    assert [p.requires_grad for p in module.heads["gait_phase"].parameters()] == [False] * len(
        list(module.heads["gait_phase"].parameters()))
    # joint_head*: the pretrained terrain head itself trains, every block and the other head frozen
    joint = build("joint_head_calibrated", Build(cfg, head, ckpt, cfg.backbone)).module
    kept = joint.heads["terrain"].state_dict()
    assert old.keys() == kept.keys() and all(torch.equal(old[k], kept[k]) for k in old)
    assert all(p.requires_grad for p in joint.heads["terrain"].parameters())
    assert not any(p.requires_grad for p in joint.backbone.parameters())
    assert not any(p.requires_grad for p in joint.heads["gait_phase"].parameters())
    with pytest.raises(ConfigError, match="pretrained with a head of 'terrain' at block3"):
        build("joint_head", Build(cfg, dataclasses.replace(head, attach="block3"), ckpt, cfg.backbone))
    with pytest.raises(ConfigError, match="pretrain_task must include it"):
        settings({"models": ["joint_head"], "pretrain_task": "gait_phase"})
    # a string is one task
    assert settings({"pretrain_task": "gait_phase"}).pretrain_tasks == ["gait_phase"]


def test_experiments_name_a_missing_plugin_and_a_pipeline_mismatch(tmp_path, monkeypatch):
    monkeypatch.setenv("EXOTASK_DISABLE_TASKS", "terrain")
    with pytest.raises(PluginError, match="the data-efficiency experiment needs the task plugin 'terrain'"):
        data_efficiency(ExotaskConfig(), tmp_path / "e")
    monkeypatch.delenv("EXOTASK_DISABLE_TASKS")
    cfg = parse_config({"pipeline": {"window_seconds": [1.0]}, "data": {"synth": TINY_SYNTH}}, "exp.yaml")
    with pytest.raises(ConfigError, match=r"exp.yaml: pipeline differs.*window_seconds \[1.0\]"):
        data_efficiency(cfg, tmp_path / "e", pretrained=LEGACY)


def test_bands_and_tables_use_the_sample_standard_deviation():
    assert mean_std([1.0, 2.0, 3.0]) == (2.0, 1.0) and mean_std([4.0]) == (4.0, 0.0)
