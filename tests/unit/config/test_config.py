"""Validated configs: the shipped presets, errors that name the file and every bad field, YAML errors, round trips."""

import re
import warnings

import pytest

from exotask._compat import ExotaskDeprecationWarning
from exotask.config import ExotaskConfig, load_config, merge_settings, parse_config, stored_config
from exotask.data.specs import FewShotSpec
from exotask.errors import ConfigError
from exotask.experiments.settings import experiment_settings
from exotask.workflows.fit import fit
from tests.helpers import ROOT, tiny_config


def test_shipped_gait_phase_config_has_the_papers_settings():
    cfg = load_config("configs/gait_phase.yaml")
    assert (cfg.train.optimizer, cfg.train.lr, cfg.train.batch_size, cfg.train.epochs) == ("adam", 1e-4, 128, 20)
    assert cfg.tasks["gait_phase"].attach == "block9"
    assert cfg.pipeline.window_seconds == [1.5, 1.6, 1.7] and cfg.pipeline.length == 200


PRESETS = sorted((ROOT / "configs").glob("*.yaml"))


def test_the_presets_are_few_each_says_what_it_is_for_and_the_readme_lists_them():
    assert 0 < len(PRESETS) <= 8
    readme = (ROOT / "configs" / "README.md").read_text()
    for path in PRESETS:
        head = path.read_text().splitlines()
        assert head[0].startswith("# ") and any("exotask " in line for line in head if line.startswith("#")), path
        assert f"`{path.name}`" in readme, f"{path.name} is not in configs/README.md"
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # current keys only
            load_config(path)


def test_the_readmes_own_config_over_a_preset_loads_and_names_no_reader_option(tmp_path):
    example = re.search(r"```yaml\n(.*?)```", (ROOT / "configs" / "README.md").read_text(), re.S).group(1)
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "my_run.yaml").write_text(example)
    cfg = load_config(tmp_path / "mine" / "my_run.yaml")
    assert (cfg.data.path, cfg.data.format, cfg.data.options, cfg.train.epochs) == ("/data/our-lab", "csv", {}, 12)
    assert cfg.tasks == load_config(ROOT / "configs" / "gait_phase.yaml").tasks  # the rest is the base's


#: the repository's config files the documented commands name: `--config configs/...` or `--config results/...` in
#: the docs, the READMEs and the results
DOCUMENTED = sorted({m for doc in [ROOT / "README.md", *(ROOT / "docs").rglob("*.md"), *(ROOT / "configs").glob("*.md"),
                                   *(ROOT / "results").rglob("*.md"),
                                   *(p for p in (ROOT / "results").rglob("*.yaml") if "\nbase: " in p.read_text())]
                     for m in re.findall(r"--config[ =]((?:configs|results)/[\w./+-]+\.yaml)", doc.read_text())})


def test_every_config_a_documented_command_names_exists_and_loads():
    assert len(DOCUMENTED) >= 10
    for name in DOCUMENTED:
        path = ROOT / name
        assert path.is_file(), f"a documented command names {name}, which does not exist"
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            load_config(path)


def test_every_study_variant_loads_in_todays_keys():
    """Study variants: a ``base:`` over a preset, beside their results (``results/<study>/*.yaml``)."""
    variants = [p for p in (ROOT / "results").rglob("*.yaml") if "\nbase: " in p.read_text()]
    assert len(variants) >= 10
    for path in variants:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            load_config(path)


def test_a_config_is_written_over_its_base_as_set_would_change_it(tmp_path):
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "base.yaml").write_text("seed: 3\ntrain: {lr: 0.01, epochs: 5, augment: {rotate_deg: 10}}\n"
                                                    "data: {options: {side: left, rate_hz: 58.8}}\n")
    study = tmp_path / "study"
    study.mkdir()
    (study / "mid.yaml").write_text("base: ../presets/base.yaml\ntrain: {epochs: 7}\n")
    (study / "run.yaml").write_text("# a study variant\nbase: mid.yaml\ntrain: {augment: {gain: 0.1}}\n"
                                    "data: {options: {side: both}}\n")
    cfg = load_config(study / "run.yaml")
    over = parse_config(merge_settings(load_config(tmp_path / "presets" / "base.yaml").model_dump(mode="json"),
                                       {"train": {"epochs": 7, "augment": {"gain": 0.1}}, "data": {"options": {"side": "both"}}}))
    assert cfg == over  # key by key, nested, as --set train.epochs=7 --set train.augment.gain=0.1 ...
    assert (cfg.seed, cfg.train.lr, cfg.train.epochs, cfg.train.augment.rotate_deg, cfg.train.augment.gain) == (3, 0.01, 7, 10, 0.1)
    assert cfg.data.options == {"side": "both", "rate_hz": 58.8}
    assert cfg.source == str(study / "run.yaml")


def test_a_missing_or_circular_base_is_one_line(tmp_path):
    (tmp_path / "a.yaml").write_text("base: nowhere.yaml\n")
    with pytest.raises(ConfigError, match=rf"^{tmp_path / 'a.yaml'}: base: {tmp_path / 'nowhere.yaml'} does not exist$"):
        load_config(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("base: c.yaml\n")
    (tmp_path / "c.yaml").write_text("base: b.yaml\n")
    with pytest.raises(ConfigError) as exc:
        load_config(tmp_path / "b.yaml")
    assert str(exc.value) == f"{tmp_path / 'b.yaml'}: circular base: {tmp_path / 'b.yaml'} -> {tmp_path / 'c.yaml'} -> {tmp_path / 'b.yaml'}"
    (tmp_path / "d.yaml").write_text("base: [x.yaml]\n")
    with pytest.raises(ConfigError, match="d.yaml: base: expected the path of the config file"):
        load_config(tmp_path / "d.yaml")


def test_the_flat_transfer_keys_of_0_2_still_work_with_a_warning_naming_the_new_ones():
    with pytest.warns(ExotaskDeprecationWarning, match="transfer.train_cycles -> transfer.shots.cycles"):
        old = parse_config({"transfer": {"epochs": 4, "train_cycles": 3, "held_back_cycles": 1, "lr": 1e-3}}, "old.yaml")
    new = parse_config({"transfer": {"head": {"epochs": 4, "lr": 1e-3}, "shots": {"cycles": 3, "held_back": 1}}})
    assert old.transfer == new.transfer
    with pytest.warns(ExotaskDeprecationWarning):
        seconds = parse_config({"transfer": {"train_seconds": 2.5, "train_cycles": 5}})
    assert (seconds.transfer.shots.by, seconds.transfer.shots.seconds) == ("seconds", 2.5)  # seconds win, as in 0.2
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # what exotask wrote itself (a checkpoint's config) is read quietly
        assert stored_config({"transfer": {"epochs": 4}}).transfer.head.epochs == 4
        # 0.2 wrote every flat key, null where not given (train_cycles beside train_seconds)
        written = stored_config({"transfer": {"train_cycles": None, "train_seconds": 2.0, "lr": None,
                                               "held_back_cycles": 0}})
        assert (written.transfer.shots.by, written.transfer.shots.seconds) == ("seconds", 2.0)
        assert written.transfer.head.lr is None and written.transfer.shots.cycles == FewShotSpec().cycles


def test_a_config_file_in_the_new_layout_wins_over_its_base_in_the_old_one(tmp_path):
    (tmp_path / "old.yaml").write_text("transfer: {epochs: 3, train_cycles: 4}\n")
    (tmp_path / "new.yaml").write_text("base: old.yaml\ntransfer: {head: {epochs: 9}}\n")
    with pytest.warns(ExotaskDeprecationWarning, match="old.yaml: the transfer settings are grouped"):
        cfg = load_config(tmp_path / "new.yaml")
    assert (cfg.transfer.head.epochs, cfg.transfer.shots.cycles) == (9, 4)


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
    ({"tasks": {"gait_phase": {"atach": "block2"}}}, "unknown field 'tasks.gait_phase.atach'; allowed: attach, calibration, loss_weight, options"),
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
