"""Validated configs: the shipped presets, errors that name the file and every bad field, YAML errors, round trips."""

from pathlib import Path

import pytest

from exotask.config import ExotaskConfig, load_config, parse_config
from exotask.errors import ConfigError
from exotask.experiments.settings import experiment_settings
from exotask.workflows.fit import fit
from tests.helpers import tiny_config


def test_shipped_gait_phase_config_has_the_papers_settings():
    cfg = load_config("configs/gait_phase.yaml")
    assert (cfg.train.optimizer, cfg.train.lr, cfg.train.batch_size, cfg.train.epochs) == ("adam", 1e-4, 128, 20)
    assert cfg.tasks["gait_phase"].attach == "block9"
    assert cfg.pipeline.window_seconds == [1.5, 1.6, 1.7] and cfg.pipeline.length == 200


def test_every_shipped_config_is_valid():
    paths = sorted(Path("configs").glob("*.yaml"))
    assert len(paths) > 10
    for path in paths:
        load_config(path)


def test_the_users_terrain_backbone_config_is_what_the_calibration_experiment_measured():
    user, exp = load_config("configs/hugadb_gpr_tc.yaml"), load_config("configs/hugadb_tc_calibration.yaml")
    study = experiment_settings(exp)
    assert set(user.tasks) == set(study.pretrain_tasks) == {"gait_phase", "terrain"}
    assert all(user.tasks[name] == exp.tasks[name] for name in user.tasks)  # attach blocks and options
    assert user.data == exp.data and user.train.augment == exp.train.augment and user.train.augment.rotate_deg == 25
    assert (user.train.epochs, user.pipeline.stride) == (study.pretrain_epochs, study.pretrain_stride)
    assert user.pipeline.model_copy(update={"stride": 1}) == exp.pipeline  # the experiment calibrates at stride 1
    assert user.transfer.shots == exp.transfer.shots  # the cycles drawn, held back, the windows that train
    assert user.transfer.head.model_copy(update={"stride": None}) == exp.transfer.head and user.transfer.head.stride == 1


@pytest.mark.parametrize("data, message", [
    ({"train": {"lrr": 1}}, "unknown field 'train.lrr'; allowed: accelerator, augment, balance, batch_size"),
    ({"tasks": {"gait_phase": {"atach": "block2"}}}, "unknown field 'tasks.gait_phase.atach'; allowed: attach, loss_weight, options"),
    ({"train": {"lr": -1}}, "train.lr: Input should be greater than 0 (got -1)"),
    ({"split": {"kind": "by_day"}}, "split.kind: Input should be 'random', 'recording' or 'subject'"),
    ({"data": {"synth": {"terrains": ["ice"]}}}, "unknown terrain 'ice'"),
    ({"backbone": {"blocks": [{"channels": 3, "kernel": 2, "x": 1}]}}, "unknown field 'backbone.blocks.0.x'; allowed: channels, kernel, pool"),
])
def test_invalid_fields_are_named(data, message):
    with pytest.raises(ConfigError) as exc:
        parse_config(data, "my.yaml")
    assert str(exc.value).startswith("my.yaml: ")
    assert message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_yaml_errors_and_missing_files(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("train: {lr: [1,\n")
    with pytest.raises(ConfigError, match="bad.yaml line .*not valid YAML"):
        load_config(bad)
    with pytest.raises(ConfigError, match="does not exist"):
        load_config(tmp_path / "nope.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n")
    with pytest.raises(ConfigError, match="expected a mapping"):
        load_config(tmp_path / "list.yaml")


def test_round_trip_of_a_written_config(tmp_path):
    cfg = load_config(tiny_config(tmp_path))
    assert parse_config(cfg.model_dump(mode="json")) == cfg
    assert ExotaskConfig().tasks == {}  # a task not named in the config: the plugin's defaults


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
        fit(load_config(opt), ["gait_phase"], tmp_path / "r")


def test_shipped_configs_parse():
    from exotask.config import load_config

    joint = load_config("configs/joint.yaml")
    assert set(joint.tasks) == {"gait_phase", "terrain"} and joint.tasks["terrain"].attach == "block2"
    tc = load_config("configs/paper_tc.yaml")
    assert (tc.transfer.head.epochs, tc.transfer.shots.cycles, tc.train.lr, tc.train.batch_size) == (10, 5, 1e-4, 128)
    assert experiment_settings(tc).seeds == [0, 1, 2, 3, 4]
    with pytest.raises(ConfigError, match="unknown field 'transfer.freze'"):
        parse_config({"transfer": {"freze": "all"}})
