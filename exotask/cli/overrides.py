"""The one override path of the command line: a command's settings are its config file (over the file's ``base:``),
then every ``--set KEY=VALUE``, then every ``--option KEY=VALUE`` (under ``data.options``), then its own flags,
each merged over the last exactly as :func:`exotask.config.merge_settings` merges. A flag is one row of the
command's table below: the dotted config key it sets and how its value becomes the key's value, so ``--epochs 3``
is ``--set train.epochs=3`` for ``exotask fit`` and ``--set transfer.head.epochs=3`` for ``exotask transfer``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError

log = logging.getLogger(__name__)


def pairs(items: list[str] | None, flag: str = "--option", example: str = "side=both") -> dict[str, Any]:
    """``["side=both", "faults.flat_s=0.5"]`` → ``{"side": "both", "faults": {"flat_s": 0.5}}`` (YAML values)."""
    options: dict[str, Any] = {}
    for pair in items or []:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} {pair!r}: expected KEY=VALUE, e.g. {flag} {example}")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError:
            value = text
        *parents, leaf = [k.strip() for k in key.split(".")]
        node = options
        for k in parents:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{flag} {pair!r}: '{k}' is given both as a value and as a group")
        node[leaf] = value
    return options


def nested(key: str, value: Any) -> dict[str, Any]:
    """``("train.epochs", 3)`` → ``{"train": {"epochs": 3}}``."""
    *parents, leaf = key.split(".")
    out: dict[str, Any] = {leaf: value}
    for k in reversed(parents):
        out = {k: out}
    return out


def names(text: str) -> list[str]:
    """``"06, 07"`` → ``["06", "07"]``."""
    return [t.strip() for t in text.split(",") if t.strip()]


def whole_numbers(option: str) -> Callable[[str], list[int]]:
    """The converter of an option taking comma-separated whole numbers (``--seeds 0,1,2``)."""

    def convert(text: str) -> list[int]:
        try:
            values = [int(v) for v in text.split(",") if v.strip()]
        except ValueError:
            raise ConfigError(f"{option} expects comma-separated whole numbers, got {text!r}") from None
        if not values:
            raise ConfigError(f"{option} is empty")
        return values

    return convert


def _devices(text: str) -> int | str:
    return int(text) if text.strip().isdigit() else text.strip()


@dataclass(frozen=True)
class Flag:
    """A command-line option that sets a config key: ``key`` (dotted) gets ``value(the option's value)``; ``also``:
    more keys it sets at the same time (``--train-seconds`` also says ``transfer.shots.by: seconds``)."""

    key: str
    value: Callable[[Any], Any] = lambda v: v
    also: Mapping[str, Any] = field(default_factory=dict)


#: flags every command that reads recordings shares
#: (``--data`` of another folder: its format is found from its files, not taken from the config's own folder)
DATA = {"data": Flag("data.path", also={"data.format": None}), "data_format": Flag("data.format")}
#: flags of the commands that train
HARDWARE = {"accelerator": Flag("train.accelerator"), "devices": Flag("train.devices", _devices),
            "strategy": Flag("train.strategy"), "precision": Flag("train.precision"),
            "logger": Flag("train.loggers"), "seed": Flag("seed")}

FIT = {**DATA, **HARDWARE, "epochs": Flag("train.epochs"), "split": Flag("split.kind")}
#: which windows train a head: the flags ``transfer`` and ``calibrate`` share (``calibrate`` names them shorter)
SHOTS = {
    "cycles": Flag("transfer.shots.cycles", also={"transfer.shots.by": "cycles", "transfer.shots.seconds": None}),
    "seconds": Flag("transfer.shots.seconds", also={"transfer.shots.by": "seconds"}),
    "balanced": Flag("transfer.shots.by", lambda on: "balanced", also={"transfer.shots.seconds": None}),
    "keep_overlap": Flag("transfer.shots.keep_overlap"),
    "spread_over": Flag("transfer.shots.spread_over"),
}
TRANSFER = {
    **DATA, **HARDWARE,
    # another folder than the config's: read with the config's reader options, not its format or subject filters
    "data": Flag("data.path", also={"data.format": None, "data.subjects": None, "data.exclude_subjects": []}),
    "epochs": Flag("transfer.head.epochs"),
    "freeze": Flag("transfer.head.freeze"),
    "update_bn_stats": Flag("transfer.head.bn_fixed", lambda on: not on),
    "train_cycles": SHOTS["cycles"],
    "train_seconds": SHOTS["seconds"],
    "held_back": Flag("transfer.shots.held_back"),
    "keep_overlap": SHOTS["keep_overlap"],
    "spread_over": SHOTS["spread_over"],
    "balanced": SHOTS["balanced"],
    "calibrate": Flag("transfer.calibrate"),
}
#: ``exotask calibrate``: the checkpoint's settings come first (workflows/calibrate.py), its data already chosen
CALIBRATE = {**HARDWARE, "epochs": TRANSFER["epochs"], "method": Flag("transfer.head.method"),
             "held_back": TRANSFER["held_back"], **SHOTS}
DATA_EFFICIENCY = {
    **DATA,
    "epochs": Flag("transfer.head.epochs"),
    "cycles": Flag("experiment.cycles", whole_numbers("--cycles")),
    "seeds": Flag("experiment.seeds", whole_numbers("--seeds")),
    "models": Flag("experiment.models", names),
    "subjects": Flag("experiment.calibration_subjects", names),
}
GAIT_PHASE = dict(DATA)


def flag_settings(table: Mapping[str, Flag], given: Mapping[str, Any]) -> dict[str, Any]:
    """The settings the flags ``given`` (option name → value; None, False or an empty list: not given) set."""
    from ..config import merge_settings

    unknown = set(given) - set(table)
    if unknown:
        raise KeyError(f"flags not in the table: {sorted(unknown)}")
    out: dict[str, Any] = {}
    for name, flag in table.items():  # in the table's order: --format after the --data that clears it
        value = given.get(name)
        if value is None or value is False or value == []:
            continue
        for key, v in {flag.key: flag.value(value), **flag.also}.items():
            out = merge_settings(out, nested(key, v))
    return out


@dataclass(frozen=True)
class Overrides:
    """What the command line says over a config file: ``--set`` pairs, ``--option`` pairs and the command's flags
    (read through ``table``)."""

    table: Mapping[str, Flag]
    flags: Mapping[str, Any] = field(default_factory=dict)
    settings: list[str] | None = None
    options: list[str] | None = None


def raw_settings(config: Path | None, overrides: Overrides) -> tuple[dict[str, Any], str]:
    """The settings of a command as plain data, and the source its errors name (the file, or ``command-line
    options``): the config file, ``--set``, ``--option``, the flags, in that order, each merged over the last."""
    from ..config import load_config

    raw = load_config(config).model_dump(mode="json")
    if overrides.flags.get("data"):
        raw = _own_format_options(raw, overrides.flags["data"], overrides.flags.get("data_format"), config)
    return layered(raw, overrides), str(config) if config is not None else "command-line options"


def layered(raw: dict[str, Any], overrides: Overrides) -> dict[str, Any]:
    """``raw`` settings with ``--set``, then ``--option``, then the command's flags merged over them."""
    from ..config import merge_settings, upgrade_settings

    raw = merge_settings(raw, upgrade_settings(pairs(overrides.settings, "--set", "train.augment.rotate_deg=15"), "--set"))
    raw = merge_settings(raw, {"data": {"options": pairs(overrides.options)}})
    return merge_settings(raw, flag_settings(overrides.table, overrides.flags))


def _own_format_options(raw: dict[str, Any], folder: str, fmt: str | None, config: Path | None) -> dict[str, Any]:
    """A config's reader options are its own format's: ``--data`` of another format leaves them out (the config's
    HuGaDB options never reach the CSV reader of a team's folder)."""
    from ..contracts.reader import choose_format
    from ..contracts.registry import discover_readers

    data = raw.get("data") or {}
    if not data.get("options"):
        return raw
    readers = discover_readers()
    theirs = data.get("format")
    if theirs is None and data.get("path") and Path(data["path"]).expanduser().exists():
        theirs = choose_format(Path(data["path"]).expanduser(), readers)
    ours = fmt or (choose_format(Path(folder).expanduser(), readers) if Path(folder).expanduser().exists() else None)
    if theirs is None or ours is None or theirs == ours:
        return raw
    log.info(f"{folder} holds {ours} recordings: {config}'s {theirs} reader options"
             f" ({', '.join(sorted(data['options']))}) are left out; pass --option KEY=VALUE for the {ours} reader")
    return {**raw, "data": {**data, "options": {}}}
