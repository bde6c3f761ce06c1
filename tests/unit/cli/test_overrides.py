"""The one override path of the commands: the config file, then --set, then --option, then each command's flags
(tables of dotted keys), each merged over the last."""

from __future__ import annotations

import pytest
import yaml

from exotask._compat import ExotaskDeprecationWarning
from exotask.cli.overrides import FIT, TRANSFER, Overrides, raw_settings
from exotask.config import parse_config


def settings(config=None, table=TRANSFER, flags=None, sets=None, options=None):
    raw, source = raw_settings(config, Overrides(table, flags or {}, sets, options))
    return parse_config(raw, source)


def test_each_flag_reaches_its_config_key():
    fit = settings(table=FIT, flags={"data": "recs", "data_format": "csv", "epochs": 3, "seed": 4, "split": "subject",
                                     "accelerator": "cpu", "devices": "2", "strategy": "ddp", "precision": "64-true",
                                     "logger": ["tensorboard"]})
    assert (fit.data.path, fit.data.format, fit.train.epochs, fit.seed, fit.split.kind) == ("recs", "csv", 3, 4, "subject")
    assert (fit.train.accelerator, fit.train.devices, fit.train.strategy, fit.train.precision) == ("cpu", 2, "ddp",
                                                                                                   "64-true")
    assert fit.train.loggers == ["tensorboard"]
    tc = settings(flags={"train_seconds": 2.5, "freeze": "2", "update_bn_stats": True, "keep_overlap": True,
                         "calibrate": True, "epochs": 6, "held_back": 1})
    assert (tc.transfer.shots.by, tc.transfer.shots.seconds, tc.transfer.shots.keep_overlap) == ("seconds", 2.5, True)
    assert (tc.transfer.head.freeze, tc.transfer.head.bn_fixed, tc.transfer.head.epochs) == ("2", False, 6)
    assert tc.transfer.calibrate and tc.transfer.shots.held_back == 1
    assert settings(flags={"update_bn_stats": False}).transfer.head.bn_fixed  # a flag not given changes nothing


def test_later_layers_win_key_by_key(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"transfer": {"head": {"epochs": 2, "lr": 0.01}, "shots": {"by": "seconds",
                                                                                               "seconds": 3.0}},
                                    "data": {"options": {"a": 1, "b": 1}}}))
    cfg = settings(path, sets=["transfer.head.epochs=4", "data.options.b=2"], options=["b=3"],
                   flags={"train_cycles": 5})
    assert (cfg.transfer.head.epochs, cfg.transfer.head.lr) == (4, 0.01)  # --set over the file, lr kept
    assert cfg.data.options == {"a": 1, "b": 3}  # --option over --set
    assert (cfg.transfer.shots.by, cfg.transfer.shots.cycles, cfg.transfer.shots.seconds) == ("cycles", 5, None)
    assert settings(path, sets=["transfer.head.epochs=4"], flags={"epochs": 8}).transfer.head.epochs == 8


def test_a_flag_wins_over_an_old_flat_key_given_with_set():
    with pytest.warns(ExotaskDeprecationWarning, match="^--set: .*transfer.epochs -> transfer.head.epochs"):
        cfg = settings(flags={"epochs": 7}, sets=["transfer.epochs=3"])
    assert cfg.transfer.head.epochs == 7


def test_transfer_data_is_read_with_the_configs_reader_options_but_not_its_format_or_subject_filters(tmp_path):
    path = tmp_path / "person07.yaml"
    path.write_text(yaml.safe_dump({"data": {"path": "hugadb", "format": "hugadb", "options": {"side": "left"},
                                             "subjects": ["07"], "exclude_subjects": ["01"]}}))
    own = settings(path).data
    assert (own.path, own.format, own.subjects, own.exclude_subjects) == ("hugadb", "hugadb", ["07"], ["01"])
    other = settings(path, flags={"data": "wearer"}).data
    assert (other.path, other.format, other.subjects, other.exclude_subjects) == ("wearer", None, None, [])
    assert other.options == {"side": "left"}
    assert settings(path, flags={"data": "wearer", "data_format": "csv"}).data.format == "csv"
    # a fit's --data keeps the config's filters; its format, like transfer's, is found from the folder's files
    fit = settings(path, table=FIT, flags={"data": "more"}).data
    assert (fit.path, fit.format, fit.subjects) == ("more", None, ["07"])
