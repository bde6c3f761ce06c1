"""Frozen-backbone transfer: add a new task's head to a trained model and train only what is not frozen.

The result is one checkpoint serving every task it now has. Frozen blocks keep their weights and (by default)
their BatchNorm statistics, and the old heads are frozen too, so the old tasks' outputs stay bit-identical as
long as every block they depend on is frozen (the run warns otherwise).
"""

from __future__ import annotations

import copy
import logging
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import lightning as L
import numpy as np
from lightning.pytorch.callbacks import Callback
from torch import nn

from ..config import DataSettings, ExotaskConfig, TaskSettings, head_optim
from ..contracts.registry import discover_tasks
from ..data.augment import AugmentSettings
from ..data.loaders import IndexDataModule
from ..data.specs import FewShotSplit
from ..data.transitions import with_transitions
from ..data.windowset import WindowSet
from ..errors import CheckpointError, ConfigError
from ..model.backbone import Backbone
from ..model.checkpoint import annotate_checkpoint, load_model
from ..model.module import MultiTaskModule
from .recordings import describe_data, load_recordings, recordings_from_desc
from .reports import report_labels
from .rundir import RunFolder, RunResult, is_rank_zero
from .tasks import resolve_task
from .trainer import TrainerOptions, check_loggers, fit_or_interrupt, make_trainer, quiet_lightning, test_phase

log = logging.getLogger(__name__)


def parse_freeze(spec: str, backbone: Backbone) -> list[str]:
    """Blocks named by a freeze spec: ``all``, ``none``, ``N`` (blocks 1..N) or ``block1,block2``."""
    spec = spec.strip()
    if spec == "all":
        return list(backbone.names)
    if spec == "none":
        return []
    if spec.isdigit():
        n = int(spec)
        if not 0 <= n <= len(backbone.names):
            raise ConfigError(f"--freeze {spec}: the backbone has {len(backbone.names)} blocks")
        return backbone.names[:n]
    names = [s.strip() for s in spec.split(",") if s.strip()]
    bad = [n for n in names if n not in backbone.names]
    if bad:
        raise ConfigError(f"--freeze: unknown block '{bad[0]}'; use all, none, a number or names from "
                          f"{backbone.names[0]}…{backbone.names[-1]}")
    return names


class KeepFrozenInEval(Callback):
    """Keeps frozen modules in eval mode while the rest trains: BatchNorm statistics and dropout stay fixed."""

    def __init__(self, modules: list[nn.Module]):
        self.modules = modules

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx) -> None:
        for m in self.modules:
            m.eval()


def freeze(module: MultiTaskModule, blocks: list[str], bn_fixed: bool, old_tasks: list[str]) -> list[nn.Module]:
    """Freeze the given blocks and the old tasks' heads; return the modules to keep in eval mode."""
    keep_eval: list[nn.Module] = []
    for name in blocks:
        block = module.backbone.blocks[module.backbone.names.index(name)]
        block.requires_grad_(False)
        if bn_fixed:
            keep_eval.append(block)
    for name in old_tasks:
        module.heads[name].requires_grad_(False)
        keep_eval.append(module.heads[name])
    if module.weighting is not None:  # the joint fit's loss weights stay as trained (the new head trains alone)
        module.weighting.requires_grad_(False)
        keep_eval.append(module.weighting)
    return keep_eval


class EpochCurve(Callback):
    """The validation accuracy and loss of ``task`` after every training epoch (``epochs``, one dict each)."""

    def __init__(self, task: str):
        self.task = task
        self.epochs: list[dict[str, float]] = []

    def on_train_epoch_end(self, trainer, pl_module) -> None:  # runs after the epoch's validation
        m = trainer.callback_metrics
        keys = {k: f"val/{self.task}/{k}" for k in ("accuracy", "loss")}
        self.epochs.append({k: float(m[v]) for k, v in keys.items() if v in m})


def held_back_epochs(train: Callable[[Callback], None], task: str) -> tuple[int, list[float]]:
    """How many epochs a head should train, from held-back windows: ``train(callback)`` trains a copy of the
    head on the other training windows, validating on the held-back ones after every epoch. Returns the epoch
    count of the lowest held-back loss (the first, on ties) and the loss after every epoch."""
    curve = EpochCurve(task)
    train(curve)
    losses = [e["loss"] for e in curve.epochs if "loss" in e]
    if not losses:
        raise ValueError(f"no validation loss of '{task}' was logged: the held-back windows were not scored")
    return int(np.argmin(losses)) + 1, losses


def train_only(module: MultiTaskModule, windows: WindowSet, train_idx, epochs: int, batch_size: int, seed: int,
               callbacks: list[Callback] = (), curve_idx=None, accelerator: str = "cpu", root: Path | None = None,
               progress: bool = False, hardware: Mapping[str, Any] | None = None,
               data: IndexDataModule | None = None, loggers: Sequence[str] = (), run_name: str = "",
               augment: AugmentSettings | None = None) -> L.Trainer:
    """Train ``module`` on ``train_idx`` windows, optionally scoring ``curve_idx`` after every epoch as validation
    (``hardware``: Lightning's devices and strategy, :meth:`exotask.config.TrainSettings.hardware`; ``data``: the
    loaders to use instead, e.g. with a test part; ``loggers``: trackers beside the CSV log in ``root``, the run
    named ``run_name`` there; ``augment``: the training windows' sensor-frame augmentation, when ``data`` is not
    given)."""
    L.seed_everything(seed, workers=True, verbose=False)
    trainer, _ = make_trainer(root, epochs, TrainerOptions(
        hardware={"accelerator": accelerator, **(hardware or {})}, progress=progress, loggers=loggers,
        run_name=run_name, callbacks=list(callbacks)))
    fit_or_interrupt(trainer, module, datamodule=data or IndexDataModule(windows, train_idx, curve_idx, None,
                                                                         batch_size, seed, augment=augment))
    return trainer


def train_and_test(module: MultiTaskModule, windows: WindowSet, train_idx, test_idx, epochs: int, batch_size: int,
                   seed: int, root: Path | None, progress: bool, callbacks: list[Callback] = (),
                   curve_idx=None, accelerator: str = "cpu", hardware: Mapping[str, Any] | None = None,
                   loggers: Sequence[str] = (), run_name: str = "",
                   augment: AugmentSettings | None = None) -> tuple[dict[str, float], dict[str, list]]:
    """:func:`train_only`, then test on ``test_idx``; returns the scalar test metrics and the matrices
    (``augment``: the training windows' sensor-frame augmentation; tests never see it)."""
    data = IndexDataModule(windows, train_idx, curve_idx, test_idx, batch_size, seed, augment=augment)
    trainer = train_only(module, windows, train_idx, epochs, batch_size, seed, callbacks, curve_idx, accelerator,
                         root, progress, hardware, data, loggers, run_name)
    return test_phase(trainer, module, data, spawned=(hardware or {}).get("strategy") == "ddp_spawn")


def transfer(ckpt: Path, task_name: str, config: ExotaskConfig | None, data_path: str | None, out: Path,
             replace: bool = False, progress: bool = False, data_format: str | None = None) -> RunResult:
    """Add ``task_name`` to the model in ``ckpt`` by frozen-backbone transfer; write the run folder ``out``."""
    start = time.perf_counter()
    run = RunFolder(out)  # an existing --out is an error before anything is loaded
    user = config or ExotaskConfig()
    ts = user.transfer
    if ts.train_cycles is None and ts.train_seconds is None:
        raise ConfigError("transfer needs train_cycles (--train-cycles K) or train_seconds (--train-seconds S)")
    check_loggers(user.train.loggers, user.source)
    loaded = load_model(ckpt)
    module, meta = loaded.module.train(), copy.deepcopy(loaded.meta)  # frozen parts are kept in eval per batch
    registry = discover_tasks()
    head_state = None
    if ts.calibrate:  # the checkpoint's head, with its own settings, is where training starts
        if task_name not in module.tasks:
            raise CheckpointError(f"{ckpt} has no task '{task_name}' to calibrate (it has: {', '.join(module.tasks) or 'none'});"
                                  " train one first, e.g. with `exotask transfer` on other people's recordings")
        rec = meta["tasks"][task_name]
        head_state = {k: v.detach().clone() for k, v in module.heads[task_name].state_dict().items()}
        user = user.model_copy(update={"tasks": {**user.tasks, task_name: TaskSettings.of_record(rec)}})
    new = resolve_task(user, task_name, registry)
    if task_name in module.tasks:
        if not (replace or ts.calibrate):
            raise CheckpointError(f"{ckpt} already has task '{task_name}'; pass --replace to train it again"
                                  " (or --calibrate to train its head further)")
        module.remove_task(task_name)
        meta["tasks"].pop(task_name)
    module.backbone.check_attach(new.attach, f"task '{task_name}'")
    frozen = parse_freeze(ts.freeze, module.backbone)

    if data_path is not None:
        opts = config.data.options if config is not None else {}
        recordings, data_desc = load_recordings(DataSettings(path=data_path, format=data_format, options=opts),
                                                user.source)
    elif config is not None and config.data.path is not None:
        recordings, data_desc = load_recordings(config.data, user.source)
    else:
        data_desc = meta["data"]
        recordings = recordings_from_desc(data_desc)
    log.info(f"Transfer of '{task_name}' onto {ckpt} (tasks: {', '.join(module.tasks) or 'none'}); data: {describe_data(data_desc)}")
    pipeline = loaded.pipeline if ts.stride is None else loaded.pipeline.model_copy(update={"stride": ts.stride})
    windows = WindowSet(recordings, {task_name: new.task}, pipeline)
    report_labels(windows)
    spec = FewShotSplit.of(ts.train_cycles if ts.train_seconds is None else None, ts.train_seconds, ts.piece_seconds,
                           user.seed, ts.keep_overlap, ts.contact, ts.train_windows, ts.held_back_cycles)
    split, excluded = spec.make(windows, task_name)
    protocol = spec.describe(new.task.class_names() is not None)
    held = f" (+ {split.val.size} held back)" if split.val.size else ""
    log.info(f"Few-shot split: {protocol}: {split.train.size} training{held} / {split.test.size} test window"
        f" ends (× {windows.n_copies}); {excluded} overlapping test ends "
        f"{'kept' if ts.keep_overlap else 'excluded'}")

    old = list(module.tasks)
    for name in old:
        changed = [b for b in module.backbone.depends_on(module.attach[name]) if b not in frozen]
        if changed:
            log.warning(f"{', '.join(changed)} will train, so the outputs of task '{name}' will change")
    if not ts.bn_fixed and frozen and old:
        log.warning("BatchNorm statistics of frozen blocks will adapt to the new data; old tasks' outputs will change")
    keep_eval = freeze(module, frozen, ts.bn_fixed, old)
    L.seed_everything(user.seed, workers=True, verbose=False)  # the new head's initial weights come from the seed
    module.add_task(task_name, new.task, new.attach, new.loss_weight, new.window_scale)
    if head_state is not None:
        module.heads[task_name].load_state_dict(head_state)
        log.info(f"Calibrating the checkpoint's '{task_name}' head (attach {new.attach}) on these recordings")
    module.optim = head_optim(user.train, user.transfer)
    epochs, held_losses = ts.epochs, None
    if split.val.size:  # a copy trains on the rest; the epoch of lowest held-back loss sets the count
        probe, probe_eval = copy.deepcopy((module, keep_eval))
        with quiet_lightning():
            epochs, held_losses = held_back_epochs(lambda curve: train_only(
                probe, windows, windows.windows_of(split.train), ts.epochs, user.train.batch_size, user.seed,
                [KeepFrozenInEval(probe_eval), curve], windows.windows_of(split.val), user.train.accelerator,
                augment=ts.augment), task_name)
        log.info(f"Held-back cycles: lowest loss after epoch {epochs} of {ts.epochs} ({min(held_losses):.4f});"
            f" the head trains on all {split.train.size + split.val.size} training window ends for {epochs} epochs")
    meta["tasks"][task_name] = {**new.record(), "data": data_desc, "split": spec.record()}
    meta.setdefault("history", []).append({
        "transfer": task_name, "from": str(ckpt), "frozen": frozen, "bn_fixed": ts.bn_fixed,
        "epochs": epochs, "train": user.train.model_dump(mode="json"), "optim": dict(module.optim),
        "calibrated": ts.calibrate,
        **({"held_back": {"cycles_per_class": ts.held_back_cycles, "max_epochs": ts.epochs,
                          "loss_per_epoch": held_losses}} if held_losses else {}),
    })
    # the saved configs (the checkpoint's and the run's config.yaml) list every task the resulting model serves
    served = {n: TaskSettings.of_record(r) for n, r in meta["tasks"].items()}
    meta["config"]["tasks"] = {n: t.model_dump(mode="json") for n, t in served.items()}
    module.description = meta
    saved = user.model_copy(update={"tasks": served})

    with quiet_lightning(), run.writing() as tmp:
        train_ends = np.union1d(split.train, split.val)  # the held-back cycles train too
        train_idx = windows.windows_of(train_ends)
        test_idx = windows.windows_of(split.test)
        trained_on = windows  # with transitions: these windows, then the class changes made from the cycles
        if ts.transitions:
            trained_on, train_idx = with_transitions(windows, task_name, train_ends, ts.transitions, user.seed)
            log.info(f"Class changes made from the training cycles: {len(trained_on.recordings) - len(windows.recordings)}"
                f" ({train_idx.size} training windows in all)")
        test, matrices = train_and_test(module, trained_on, train_idx, test_idx, epochs, user.train.batch_size,
                                        user.seed, tmp, progress, [KeepFrozenInEval(keep_eval)],
                                        accelerator=user.train.accelerator, hardware=user.train.hardware(),
                                        loggers=user.train.loggers, run_name=Path(out).name, augment=ts.augment)
        if not is_rank_zero():  # the other processes of data-parallel training: rank zero writes the run folder
            return RunResult(out, {"test": test}, time.perf_counter() - start)
        metrics = {
            "protocol": {**spec.record(), "description": protocol},
            "excluded_overlapping_windows": excluded * windows.n_copies if not ts.keep_overlap else 0,
            "data": data_desc,
            "frozen": frozen,
            "windows": {"train": int(train_idx.size), "test": int(test_idx.size)},
            "test": test,
            "matrices": matrices,
        }
        annotate_checkpoint(tmp / "model.ckpt", test={k: v for k, v in {**meta.get("test", {}), **test}.items()
                                                     if k != "loss"})  # "loss" would mix two runs
        RunFolder.complete(tmp, metrics, saved, module, windows, split, {task_name: new.task})
    return RunResult(out, metrics, time.perf_counter() - start)
