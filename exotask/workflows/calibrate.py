"""``exotask calibrate``: a model's head of a task trained further on a new wearer's recordings, in one verb.

Everything it needs is in the checkpoint: the head's recipe (how it trains: epochs, learning rate, stride,
frozen blocks; stored by the fit or transfer that made the head, beside its attach block), the config the model
was trained with, and how its training data was read. The new wearer's folder is read as the head's training
data was when it is of that data's format (the checkpoint's reader options, e.g. HuGaDB's side and rate), else
with its own format's defaults; ``--option`` goes over either, and a config's reader options never reach another
format's reader. K gait cycles (or S seconds, or every labelled window, balanced) per class train; the rest of
the wearer's labelled data tests. The training itself is :func:`~exotask.workflows.transfer.transfer` with
``transfer.calibrate``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..config import DataSettings, HeadRecipe, stored_config
from ..errors import CheckpointError
from ..model.checkpoint import read_checkpoint
from .evaluate import trained_reader


def calibrated_task(meta: dict[str, Any], task: str | None, ckpt: Path) -> str:
    """The task to calibrate: ``task``, or the checkpoint's newest transferred head when there is one, or its only
    task."""
    tasks = meta.get("tasks", {})
    if task is not None:
        if task not in tasks:
            raise CheckpointError(f"{ckpt} has no task '{task}' to calibrate (it has: {', '.join(tasks) or 'none'})")
        return task
    transferred = [h["transfer"] for h in meta.get("history", []) if h.get("transfer") in tasks]
    if transferred:
        return transferred[-1]
    if len(tasks) == 1:
        return next(iter(tasks))
    raise CheckpointError(f"{ckpt} has several tasks ({', '.join(tasks)}); say which to calibrate with --task")


def stored_recipe(record: dict[str, Any]) -> HeadRecipe:
    """The recipe a task's head calibrates with: the one its training set for it (``tasks.<name>.calibration``),
    else the one it was trained with (a head of a checkpoint older than recipes: the defaults)."""
    return HeadRecipe.of_record(record.get("calibration") or record.get("recipe"))


def calibration_settings(ckpt: Path, task: str | None, data: DataSettings) -> tuple[dict[str, Any], str]:
    """The settings (plain data, before the command's own flags) and the task of a calibration of ``ckpt``'s head
    on the recordings ``data`` names: the checkpoint's config with the head's recipe as ``transfer.head``,
    ``transfer.calibrate`` on, and ``data`` read as the head's training data was (when of its format)."""
    meta = read_checkpoint(ckpt)["exotask"]
    name = calibrated_task(meta, task, ckpt)
    record = meta["tasks"][name]
    config = stored_config(meta["config"], f"{ckpt}: the stored config")
    read = trained_reader({"data": record.get("data", meta.get("data", {}))}, data)
    raw = config.model_dump(mode="json")
    raw.pop("experiment", None)
    raw["data"] = DataSettings(path=read.path, format=read.format, options=read.options).model_dump(mode="json")
    raw["transfer"] = {"head": stored_recipe(record).model_dump(mode="json"), "shots": {}, "calibrate": True}
    return raw, name
