"""``exotask evaluate``: every task of a checkpoint on its own recorded test split, or on new data; several
checkpoints as one ensemble on new data."""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ..config import DataSettings, merge_settings, stored_config
from ..contracts.reader import choose_format
from ..contracts.registry import discover_readers
from ..data.loaders import batch_loader
from ..data.specs import AllWindows, parse_split
from ..data.windowset import WindowSet
from ..errors import ConfigError, DataError
from ..model.checkpoint import checkpoint_paths, load_members
from ..model.ensemble import EnsembleModule
from ..recordings.recording import Recording
from .recordings import describe_data, load_recordings, recordings_from_desc
from .reports import grouped_test_metrics, test_results
from .trainer import TrainerOptions, make_trainer, quiet_lightning

log = logging.getLogger(__name__)


def trained_reader(meta: dict[str, Any], data: DataSettings) -> DataSettings:
    """New data is read as the model's training data was: when the folder is of the checkpoint's format, the
    checkpoint's reader options apply (e.g. HuGaDB's side, rate and activities), under the user's own."""
    trained = meta.get("data", {})
    if trained.get("kind") != "path" or not trained.get("options"):
        return data
    fmt = data.format or choose_format(Path(data.path).expanduser(), discover_readers())
    if fmt != trained.get("format"):
        return data
    shown = ", ".join(f"{k}={v}" for k, v in trained["options"].items() if k not in data.options)
    log.info(f"Reading {data.path} as the model's training data was read ({fmt}: {shown or 'no other options'});"
             " override with --option KEY=VALUE")
    return data.model_copy(update={"format": fmt, "options": merge_settings(trained["options"], data.options)})


def evaluate(ckpt_path: Path | Sequence[Path], new: DataSettings | None = None,
             progress: bool = False) -> dict[str, Any]:
    """Test metrics of every task of a checkpoint: each on its own test split and data (no ``new`` data: the split
    recorded for it, e.g. the random split of fit or the few-shot split of transfer), or every task on every
    window of the recordings ``new`` names (its path, format and reader options). Several checkpoints: their
    ensemble (each task's outputs averaged by the task's ``average``, as the exported ensemble graph does), on
    ``new`` data only (each member was tested on a split of its own); its metrics without the losses (a loss of
    averaged outputs is not a member's loss)."""
    paths = checkpoint_paths(ckpt_path)
    if len(paths) > 1 and new is None:
        raise ConfigError(f"an ensemble of {len(paths)} checkpoints is evaluated on new data: give --data (each"
                          " member's own test split is its own, and the others may have trained on it)")
    members, _ = load_members(paths)
    loaded = members[0]
    meta = loaded.meta
    module = loaded.module if len(members) == 1 else EnsembleModule([m.module for m in members])
    ckpt_path = paths[0]
    config = stored_config(meta["config"], f"{ckpt_path}: the stored config")
    data_path = new.path if new is not None else None
    if new is not None:
        new = trained_reader(meta, new)
        data_format, data_options = new.format, new.options
    groups: dict[str, tuple[dict, dict, list[str]]] = {}
    for name, rec in meta["tasks"].items():
        if data_path is None:
            data, split = rec.get("data", meta["data"]), rec.get("split", meta["split"])
        else:
            data, split = {"kind": "path", "path": data_path}, AllWindows().record()
        key = json.dumps([data, split], sort_keys=True)
        groups.setdefault(key, (data, split, []))[2].append(name)
    results: dict[str, float] = {}
    parts = []
    cache: dict[str, list[Recording]] = {}
    with quiet_lightning():
        for data, split, names in groups.values():
            dkey = json.dumps(data, sort_keys=True)
            if dkey not in cache:
                cache[dkey] = (recordings_from_desc(data) if data_path is None else load_recordings(
                    DataSettings(path=data_path, format=data_format, options=data_options or {}))[0])
            recordings = cache[dkey]
            desc = data if data_path is None else {"kind": "path", "path": str(Path(data_path).resolve()),
                                                   "format": data_format or "auto", "options": data_options or {},
                                                   "recordings": len(recordings)}
            usable = [n for n in names if any(set(module.tasks[n].requires) <= r.provides() for r in recordings)]
            for n in sorted(set(names) - set(usable)):
                log.info(f"Skipping task '{n}': no recording provides {', '.join(sorted(module.tasks[n].requires))}")
            if not usable:
                continue
            names = usable
            windows = WindowSet(recordings, {n: module.tasks[n] for n in names}, loaded.pipeline)
            spec = parse_split(split, str(ckpt_path))
            ends = spec.make(windows, names[0])[0].test
            log.info(f"Evaluating {', '.join(names)} on {describe_data(desc)}: {split['kind']} split,"
                     f" {ends.size * windows.n_copies} windows")
            loader = batch_loader(windows, windows.windows_of(ends), config.train.batch_size, False, config.seed)
            trainer, _ = make_trainer(None, 1, TrainerOptions(hardware={"accelerator": config.train.accelerator},
                                                              progress=progress))
            logged = trainer.test(module, loader, verbose=False)[0]
            test, matrices = test_results(module, logged)
            results.update({k: v for k, v in test.items() if k.split("/")[0] in names})
            parts.append({"tasks": names, "data": desc, "split": split, "windows": int(ends.size * windows.n_copies),
                          "matrices": matrices,
                          **grouped_test_metrics(module, windows, ends, config.report.group_by)})
    if not parts:
        raise DataError("none of the checkpoint's tasks can be evaluated on this data: "
                        + "; ".join(f"'{n}' needs {', '.join(sorted(t.requires))}" for n, t in module.tasks.items()))
    if len(members) > 1:  # a loss of averaged outputs (a gait-phase vector shorter than 1) is no member's loss
        results = {k: v for k, v in results.items() if k != "loss" and not k.endswith("/loss")}
    out = {"checkpoint": str(ckpt_path), "parts": parts, "test": dict(sorted(results.items()))}
    if len(members) > 1:
        out.update(checkpoint=None, ensemble=[str(p) for p in paths])
    return out
