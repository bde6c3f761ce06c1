"""Self-describing checkpoints: everything needed to rebuild, evaluate, transfer or export a model.

A checkpoint is a Lightning checkpoint (written by ``ModelCheckpoint``) with an ``"exotask"`` entry holding
plain types only (see :func:`describe`), so it loads with ``torch.load(..., weights_only=True)``.
"""

from __future__ import annotations

import logging
import os
import pickle
import warnings
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import __version__
from ..contracts.registry import PluginRegistry, discover_tasks
from ..contracts.task import Task
from ..data.pipeline import PipelineSettings, build_inputs
from ..errors import CheckpointError, ConfigError, PluginError
from ..fileio import atomic_path
from ..recordings.frame import SensorFrame, split_frame
from .backbone import BackboneSpec
from .module import MultiTaskModule
from .specs import OptimSettings
from .weighting import weighting_of_record

log = logging.getLogger(__name__)

FORMAT = "exotask-checkpoint"
FORMAT_VERSION = 1


def describe(config: dict[str, Any], tasks: dict[str, dict[str, Any]], data: dict[str, Any],
             split: dict[str, Any], weighting: dict[str, Any] | None = None) -> dict[str, Any]:
    """The ``"exotask"`` entry of a checkpoint (plain JSON-like types only) of a run of ``config`` (the run's
    whole configuration, as plain data); ``weighting``: the loss-weighting strategy's record
    (:func:`exotask.model.weighting.build_weighting`)."""
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "exotask_version": __version__,
        "backbone": config["backbone"],
        "pipeline": config["pipeline"],
        "tasks": tasks,
        "config": config,
        "data": data,
        "split": split,
        "weighting": weighting,
    }


@dataclass
class LoadedModel:
    module: MultiTaskModule
    meta: dict[str, Any]
    path: Path

    @property
    def pipeline(self) -> PipelineSettings:
        return PipelineSettings.model_validate(self.meta["pipeline"])

    def tasks_named(self, tasks: Sequence[str] | None) -> list[str]:
        """The model's tasks (all, or those named, in that order); a name the model lacks is a one-line error."""
        have = list(self.module.tasks)
        if not tasks:
            return have
        missing = [t for t in tasks if t not in have]
        if missing:
            raise ConfigError(f"--tasks: the model {self.path} has no task '{missing[0]}'; it has {', '.join(have)}")
        return list(dict.fromkeys(tasks))


def training_rate(meta: dict[str, Any]) -> float | None:
    """The sampling rate the checkpoint's model was trained at (None when its description does not say)."""
    data = meta.get("data", {})
    rates = data.get("rates")
    if rates and len(set(rates)) == 1:
        return float(rates[0])
    if data.get("kind") == "synthetic":
        return float(data["synth"]["rate"])
    rate = data.get("options", {}).get("rate_hz")
    return float(rate) if rate else None


def deployed_frame(meta: dict[str, Any]) -> SensorFrame:
    """The sensor frame of the data the model's newest head was trained on (a per-user calibration's, when the
    model was calibrated; else the fit's): the reader options ``axes``, ``mirror``, ``acc_unit``, ... that
    brought those recordings into the model's frame. The robot's samples come from that sensor."""
    history = [h.get("transfer") for h in meta.get("history", []) if h.get("transfer") in meta.get("tasks", {})]
    data = meta["tasks"][history[-1]].get("data", meta.get("data", {})) if history else meta.get("data", {})
    frame, _ = split_frame(dict(data.get("options") or {}) if data.get("kind") == "path" else {})
    return SensorFrame.model_validate(frame)


#: the pipeline settings that make a deployed window (the training stride does not): an ensemble's members share them
DEPLOYED_PIPELINE = ("window_seconds", "length", "smoothing")


def check_ensemble(members: Sequence[LoadedModel], tasks: Sequence[str]) -> None:
    """That models can run as one ensemble of ``tasks``: each has them, from the same task plugin with the same
    classes, and the deployed input pipeline, training rate and sensor frame of the first; and each task's plugin can combine the members' outputs (its
    :meth:`~exotask.contracts.task.Task.average`, tried on one window). Anything else is a one-line error naming
    the checkpoint or the task and why."""
    first = members[0]
    rate, frame = training_rate(first.meta), deployed_frame(first.meta).matrices()
    seen: dict[Path, Path] = {}
    for m in members:
        if m.path.resolve() in seen:
            raise ConfigError(f"--ckpt {m.path}: the same checkpoint as {seen[m.path.resolve()]}; an ensemble's"
                              " members are given once each")
        seen[m.path.resolve()] = m.path
    for m in members[1:]:
        missing = [t for t in tasks if t not in m.module.tasks]
        why = f"no task {missing[0]}" if missing else None
        if why is None and any(m.meta["pipeline"].get(k) != first.meta["pipeline"].get(k) for k in DEPLOYED_PIPELINE):
            why = "another input pipeline (" + ", ".join(
                f"{k} {m.meta['pipeline'].get(k)}" for k in DEPLOYED_PIPELINE) + ")"
        for t in tasks:
            if why is not None:
                break
            ours, theirs = first.meta["tasks"][t].get("class"), m.meta["tasks"][t].get("class")
            if ours != theirs:
                why = f"{t} from another plugin ({theirs}, not {ours})"
            elif m.module.tasks[t].class_names() != first.module.tasks[t].class_names():
                why = f"other classes of {t} ({', '.join(m.module.tasks[t].class_names() or [])})"
        if why is None and training_rate(m.meta) != rate:
            why = f"another training rate ({training_rate(m.meta)} Hz, not {rate} Hz)"
        if why is None and not all(np.allclose(a, b) for a, b in zip(deployed_frame(m.meta).matrices(), frame)):
            why = "another sensor frame (reader options axes, mirror or units)"
        if why:
            raise ConfigError(f"--ckpt {m.path}: cannot join an ensemble with {first.path}: it has {why}")
    pipeline = first.pipeline
    span = pipeline.window_samples(50.0)
    x, scale = build_inputs(np.zeros((span, 6), np.float32), np.array([span - 1]), np.array([span]), pipeline)
    with torch.no_grad():
        raws = [m.module.eval()(torch.from_numpy(x), list(tasks), torch.from_numpy(scale)) for m in members]
        for t in tasks:
            task = first.module.tasks[t]
            if task.class_names() is not None and type(task).average is Task.average:
                raise ConfigError(f"task '{t}' ({type(task).__name__}) has classes but its plugin does not say how"
                                  " to combine them (Task.average would average logits): it cannot join an ensemble")
            try:
                task.average(torch.stack([r[t] for r in raws]))
            except NotImplementedError as exc:
                raise ConfigError(f"task '{t}' cannot be combined into an ensemble: {exc}") from None
            except RuntimeError:
                shapes = ", ".join(str(tuple(r[t].shape[1:])) for r in raws)
                raise ConfigError(f"task '{t}': the members' outputs differ in shape ({shapes}); they cannot be"
                                  " combined") from None


def checkpoint_paths(ckpt: str | os.PathLike | Sequence[str | os.PathLike]) -> list[Path]:
    """One checkpoint or several (an ensemble) as a list of paths; none is a one-line error."""
    paths = [Path(ckpt)] if isinstance(ckpt, (str, os.PathLike)) else [Path(p) for p in ckpt]
    if not paths:
        raise ConfigError("give a checkpoint (--ckpt)")
    return paths


def load_members(paths: Sequence[Path], tasks: Sequence[str] | None = None) -> tuple[list[LoadedModel], list[str]]:
    """The models at ``paths`` and the tasks to run (``tasks``, or all of the first model's); several are checked as
    one ensemble of those tasks (:func:`check_ensemble`) and said so."""
    members = [load_model(p) for p in paths]
    names = members[0].tasks_named(tasks)
    if len(members) > 1:
        check_ensemble(members, names)
        log.info(f"An ensemble of {len(members)} checkpoints: {', '.join(str(m.path) for m in members)}")
    return members, names


def read_checkpoint(path: str | os.PathLike) -> dict[str, Any]:
    """The raw checkpoint dict, loaded safely; errors name the file and the cause."""
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"checkpoint {p} does not exist")
    try:
        with warnings.catch_warnings():  # torch's own warnings (pickle protocol, ...) are not the user's business
            warnings.simplefilter("ignore")
            ckpt = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # any failure to read a foreign file is a bad checkpoint, not a crash
        raise CheckpointError(f"{p}: not a readable checkpoint ({_why_unreadable(p, exc)})") from None
    meta = ckpt.get("exotask") if isinstance(ckpt, dict) else None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise CheckpointError(f"{p}: not an exotask checkpoint (no 'exotask' description; made by `exotask fit`?)")
    version = meta.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise CheckpointError(
            f"{p}: checkpoint format version {version!r} is newer than this exotask ({__version__}) reads"
            f" (≤ {FORMAT_VERSION}); upgrade exotask"
        )
    if "state_dict" not in ckpt:
        raise CheckpointError(f"{p}: checkpoint has no weights (state_dict)")
    return ckpt


def annotate_checkpoint(path: str | os.PathLike, **entries: Any) -> None:
    """Add plain-data ``entries`` to a written checkpoint's description (e.g. its test metrics), atomically."""
    ckpt = read_checkpoint(path)
    ckpt["exotask"].update(entries)
    with atomic_path(path) as tmp:
        torch.save(ckpt, tmp)


def _why_unreadable(path: Path, exc: Exception) -> str:
    """What is wrong with a file ``torch.load(weights_only=True)`` refused, in exotask's words (torch's own
    text suggests an unsafe load, which exotask never does)."""
    with open(path, "rb") as f:
        head = f.read(4)
    text = str(exc)
    if head.startswith(b"PK"):
        if "Weights only load failed" in text or isinstance(exc, pickle.UnpicklingError):
            return ("it holds Python objects that are not plain data and could run code when loaded; exotask only"
                    " loads checkpoints as plain data (weights_only)")
        try:
            zipfile.ZipFile(path).testzip()
        except (zipfile.BadZipFile, OSError):
            return "truncated or damaged file"
        return "not a file written by torch.save"
    if head[:1] == b"\x80":
        return ("a bare pickle, not a torch.save archive; pickles can run code when loaded, so exotask does not read"
                " them")
    return "not a file written by torch.save (exotask checkpoints are written by `exotask fit` and `exotask transfer`)"


def build_module(meta: dict[str, Any], registry: PluginRegistry | None = None, source: str = "checkpoint") -> MultiTaskModule:
    """A module with the architecture a description names (weights not loaded)."""
    registry = registry or discover_tasks()
    tasks, attach, weights = {}, {}, {}
    for name, rec in meta["tasks"].items():
        try:
            tasks[name] = registry.build(name, rec["options"], source, prefix=f"tasks.{name}.options.")
        except PluginError as exc:
            raise CheckpointError(
                f"{source} needs task '{name}' from the distribution {rec['distribution']} {rec['version']}"
                f" (pip install {rec['distribution']}), which is not usable here: {exc}"
            ) from None
        attach[name] = rec["attach"]
        weights[name] = rec["loss_weight"]
    return MultiTaskModule(
        BackboneSpec.model_validate(meta["backbone"]), tasks, attach, weights,
        optim=_stored_optim(meta["config"]["train"]), description=meta,
        window_scale={n for n, rec in meta["tasks"].items() if rec.get("window_scale", False)},
        weighting=weighting_of_record(meta.get("weighting"), source),
    )


def _stored_optim(train: dict[str, Any]) -> dict[str, Any]:
    """The optimiser settings of a stored config's ``train`` section (its other settings are not the model's)."""
    return OptimSettings.model_validate({k: train[k] for k in OptimSettings.model_fields if k in train}).optim()


def load_model(path: str | os.PathLike, registry: PluginRegistry | None = None) -> LoadedModel:
    """Rebuild the model a checkpoint describes and load its weights (eval mode)."""
    ckpt = read_checkpoint(path)
    module = build_module(ckpt["exotask"], registry, str(path))
    try:
        module.load_state_dict(ckpt["state_dict"], strict=True)
    except RuntimeError as exc:
        raise CheckpointError(f"{path}: weights do not fit the described model ({str(exc).splitlines()[0]})") from None
    module.eval()
    return LoadedModel(module, ckpt["exotask"], Path(path))
