"""Training a head on a trained model's frozen (or partly frozen) blocks: the one head-training API.

Everything that trains one task's head on a trained backbone goes through :func:`train_head`: ``exotask
transfer`` (a new task's head, or ``--calibrate``: the model's own head of the task trained further on a new
wearer) and every model of the data-efficiency experiment. It takes settings objects and gives a result:

- :class:`HeadModel`: the module with the head in place and what stays frozen (:meth:`HeadModel.new`: a new head
  on frozen blocks, from random weights or given ones; :meth:`HeadModel.own`: the module's own head of the task);
- :class:`HeadWindows`: which windows train it, choose its epoch count (held back) and test it;
- :class:`~exotask.config.HeadRecipe`: how it trains (epochs, learning rate, schedule, turned windows, class
  changes made from the training cycles; the blocks frozen are the model's part);
- :class:`HeadRun`: where (batch size, seed, hardware, a run folder for logs and the checkpoint, trackers);
- :class:`HeadResult`: the epochs trained, the held-back losses, the test metrics and matrices (through the
  module's own test step), the metrics per group of test windows and a curve per epoch.

The result of :func:`transfer` is one checkpoint serving every task it now has. Frozen blocks keep their weights
and (by default) their BatchNorm statistics, and the old heads are frozen too, so the old tasks' outputs stay
bit-identical as long as every block they depend on is frozen (the run warns otherwise).
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import lightning as L
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback
from torch import nn

from ..config import ExotaskConfig, HeadRecipe, TaskSettings
from ..contracts.checks import plugin_call
from ..contracts.registry import discover_tasks
from ..contracts.task import Task
from ..data.loaders import IndexDataModule
from ..data.transitions import with_transitions
from ..data.windowset import WindowSet
from ..errors import CheckpointError, ConfigError, DataError
from ..model.backbone import Backbone
from ..model.checkpoint import annotate_checkpoint, load_model
from ..model.module import MultiTaskModule
from ..model.specs import OptimSettings
from .calibrate import stored_recipe
from .frozen import FeatureFit, blocks_read, frozen_for, train_head_on_features
from .ranks import is_rank_zero
from .recordings import describe_data, load_recordings, recordings_from_desc
from .reports import metrics_of_windows, report_labels
from .rundir import RunFolder, RunResult
from .tasks import ResolvedTask, resolve_task
from .trainer import (
    TrainerOptions,
    check_loggers,
    fit_or_interrupt,
    make_trainer,
    quiet_lightning,
    quiet_messages,
    save_module,
    test_phase,
)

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


@dataclass
class HeadModel:
    """A module ready to train the head of ``task``: every other weight that must not change is frozen, and
    ``keep_eval`` lists the modules that stay in eval mode while it trains (frozen blocks with fixed BatchNorm
    statistics, the other heads)."""

    module: MultiTaskModule
    task: str
    keep_eval: list[nn.Module] = field(default_factory=list)
    #: the head starts trained (the module's own, or given weights): with held-back cycles, it competes as it came
    trained: bool = False

    @classmethod
    def new(cls, module: MultiTaskModule, head: ResolvedTask, frozen: Sequence[str], bn_fixed: bool,
            state: Mapping[str, Any] | None = None) -> HeadModel:
        """A new head of ``head`` (its attach block, loss weight, window scale) on ``module``, whose blocks
        ``frozen`` and every existing head are frozen; from random weights (drawn now, from the global seed) or
        from ``state`` (a head's weights, e.g. one trained on other people). The module must not have the task."""
        keep_eval = freeze(module, list(frozen), bn_fixed, list(module.tasks))
        module.add_task(head.name, head.task, head.attach, head.loss_weight, head.window_scale)
        if state is not None:
            module.heads[head.name].load_state_dict(dict(state))
        return cls(module, head.name, keep_eval, trained=state is not None)

    @classmethod
    def own(cls, module: MultiTaskModule, task: str, frozen: Sequence[str], bn_fixed: bool) -> HeadModel:
        """The module's own head of ``task`` (trained with its backbone), the blocks ``frozen`` and the other heads
        frozen."""
        keep_eval = freeze(module, list(frozen), bn_fixed, [t for t in module.tasks if t != task])
        return cls(module, task, keep_eval, trained=True)

    def reads_fixed_features(self) -> bool:
        """Whether what the head reads cannot change while it trains: every block it depends on is frozen and
        stays in eval mode (then :func:`train_head` may compute the features once)."""
        keep = {id(m) for m in self.keep_eval}
        return frozen_for(self.module, self.task) and all(id(b) in keep for b in blocks_read(self.module, self.task))


@dataclass(frozen=True)
class HeadWindows:
    """The windows a head sees, of ``windows``: ``train`` and ``held_back`` are window *end* positions (every
    window length of an end; the held-back ones choose the epoch count, then train too); ``folds``, instead of
    ``held_back``: several held-back sets of end positions, each a part of ``train``, whose losses (window-weighted)
    choose the epoch count together (a cross-validation over the training cycles); ``test`` and ``curve``
    are window indices (the test set; the windows scored after every epoch for a learning curve); ``groups``:
    per test window, its group under each grouping (metrics per group; "" = in no group)."""

    windows: WindowSet
    train: np.ndarray
    held_back: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    test: np.ndarray | None = None
    curve: np.ndarray | None = None
    groups: Mapping[str, np.ndarray] | None = None
    folds: Sequence[np.ndarray] = ()

    def __post_init__(self) -> None:
        if self.folds and self.held_back.size:
            raise ValueError("HeadWindows takes held_back or folds, not both")
        for fold in self.folds:
            if not np.isin(fold, self.train).all() or fold.size == 0 or fold.size == np.unique(self.train).size:
                raise ValueError("every fold holds back some of the training ends, and leaves some to train")

    def probes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(training ends, held-back ends) of each trial that chooses the epoch count: one per fold, or the one
        of ``held_back``; none without either."""
        if self.folds:
            return [(np.setdiff1d(self.train, fold), np.asarray(fold)) for fold in self.folds]
        return [(self.train, self.held_back)] if self.held_back.size else []

    @classmethod
    def of_split(cls, windows: WindowSet, split) -> HeadWindows:
        """A few-shot split's windows: its train and val (held-back) ends, every window of its test ends."""
        test = windows.windows_of(split.test) if split.test.size else None
        return cls(windows, split.train, split.val, test)


@dataclass(frozen=True)
class HeadRun:
    """Where and how a head's training runs: the ``batch_size``, the ``seed`` (order of batches, draws of turned
    windows and made class changes), the optimiser settings ``optim`` that the recipe's own learning rate,
    schedule and weight decay override (a fit's ``train`` section), Lightning's ``hardware`` (``TrainSettings.hardware()``; the held-back probe
    always runs on one device), a run folder ``root`` for the CSV log and the checkpoint (None: neither), ``loggers``
    beside the CSV log, the ``run_name`` they show, a ``progress`` bar, and ``cache_features``: when what the head
    reads cannot change (:meth:`HeadModel.reads_fixed_features`, no turned windows), compute it once instead of in
    every epoch (the same head, at the cost of one pass)."""

    batch_size: int
    seed: int
    optim: OptimSettings = field(default_factory=OptimSettings)
    hardware: Mapping[str, Any] = field(default_factory=lambda: {"accelerator": "cpu"})
    root: Path | None = None
    loggers: Sequence[str] = ()
    run_name: str = ""
    progress: bool = False
    cache_features: bool = False


@dataclass
class HeadResult:
    """What a head's training gave: the ``epochs`` it trained (chosen from held-back windows when there were
    some, whose loss after each epoch is ``held_back_losses``), the scalar ``test`` metrics and the ``matrices``
    of the module's own test step (empty without test windows), the metrics per group of the test windows
    (``by_group``: grouping → value → row), the test accuracy and loss after every epoch on the curve windows
    (``curve``), how many windows trained (``train_windows``), and with the recipe's ``method: offset`` what
    :meth:`~exotask.contracts.task.Task.remove_offset` removed (``offset``; no epochs, no curve). A head that
    started trained has its held-back loss as it came in ``held_back_start`` (0 epochs when it was the lowest)."""

    epochs: int
    held_back_losses: list[float] | None
    test: dict[str, float]
    matrices: dict[str, list]
    by_group: dict[str, dict[str, dict[str, float]]]
    curve: list[dict[str, float]]
    train_windows: int
    offset: dict[str, float] | None = None
    held_back_start: float | None = None


class EpochCurve(Callback):
    """The validation accuracy and loss of ``task`` after every training epoch (``epochs``, one dict each)."""

    def __init__(self, task: str):
        self.task = task
        self.epochs: list[dict[str, float]] = []

    def on_train_epoch_end(self, trainer, pl_module) -> None:  # runs after the epoch's validation
        m = trainer.callback_metrics
        keys = {k: f"val/{self.task}/{k}" for k in ("accuracy", "loss")}
        self.epochs.append({k: float(m[v]) for k, v in keys.items() if v in m})


def held_back_losses(train: Callable[[Callback], None], task: str) -> list[float]:
    """The held-back loss after every epoch: ``train(callback)`` trains a copy of the head on the other training
    windows, validating on the held-back ones after every epoch."""
    curve = EpochCurve(task)
    train(curve)
    losses = [e["loss"] for e in curve.epochs if "loss" in e]
    if not losses:
        raise ValueError(f"no validation loss of '{task}' was logged: the held-back windows were not scored")
    return losses


def lowest_epoch(losses: Sequence[float], start: float | None = None) -> int:
    """How many epochs a head should train, from its held-back loss after every epoch (:func:`held_back_losses`):
    the epoch count of the lowest (the first, on ties). ``start``: the held-back loss of a head that came trained,
    before any epoch: 0 epochs when no epoch beats it (or ties)."""
    if start is not None and start <= min(losses):
        return 0
    return int(np.argmin(losses)) + 1


def train_head(model: HeadModel, data: HeadWindows, recipe: HeadRecipe, run: HeadRun) -> HeadResult:
    """Train ``model``'s head as ``recipe`` says on ``data``'s training windows, then test it.

    With held-back windows, a copy trains first on the other training windows for up to ``recipe.epochs``,
    scored on the held-back ones after every epoch; the epoch count of the lowest held-back loss is kept, and the
    head then trains on all of them (held-back included) for that many epochs; with ``data.folds``, a copy per fold,
    the epoch count that of the lowest of their losses weighted by their windows. With ``recipe.transitions``, class
    changes made from the training cycles train too (:mod:`exotask.data.transitions`); with ``recipe.augment``,
    the training windows are seen through a turned sensor (never the held-back or test ones). The test metrics come
    from the module's own test step (``trainer.test``), so they are those ``exotask evaluate`` gives.

    With ``recipe.method`` "offset" nothing trains: the task's :meth:`~exotask.contracts.task.Task.remove_offset`
    folds the head's constant error on the training (and held-back) windows into it (:func:`remove_offset`)."""
    if recipe.method == "offset":
        return remove_offset(model, data, run)
    model.module.optim = recipe.optim(run.optim)
    epochs, held_losses = recipe.epochs, None
    windows, task = data.windows, model.task
    start = None
    if probes := data.probes():  # copies train on the rest; the epoch of lowest held-back loss sets the count
        start, held_losses = _held_back(model, windows, probes, recipe, run)
        epochs = lowest_epoch(held_losses, start)
        held_in = "Held-back cycles" + (f" ({len(probes)} folds, their losses weighted by windows)"
                                        if len(probes) > 1 else "")
        if epochs == 0:
            log.info(f"{held_in}: the head as it came has the lowest loss ({start:.4f}; after training"
                     f" {min(held_losses):.4f}): it is kept unchanged")
            kept = {f"held_back/{task}/loss_as_it_came": start, f"held_back/{task}/loss_trained": min(held_losses)}
            return dataclasses.replace(_untrained(model, data, run, kept), held_back_losses=held_losses,
                                       held_back_start=start)
        log.info(f"{held_in}: lowest loss after epoch {epochs} of {recipe.epochs} ({min(held_losses):.4f}"
                 + (f"; {start:.4f} as the head came" if start is not None else "") + f"); the head trains on all"
                 f" {data.train.size + data.held_back.size} training window ends for {epochs} epochs")
    trained_on, train_idx = training_windows(data, task, recipe, run.seed)
    if recipe.transitions:
        log.info(f"Class changes made from the training cycles: {len(trained_on.recordings) - len(windows.recordings)}"
                 f" ({train_idx.size} training windows in all)")
    curve = EpochCurve(task)
    with quiet_lightning():
        test, matrices = _fit(model, trained_on, _Parts(train_idx, data.curve, data.test), _Plan(epochs, recipe, run),
                              [curve])
    return HeadResult(epochs, held_losses, test, matrices, _by_group(model, data), curve.epochs, int(train_idx.size),
                      held_back_start=start)


def _held_back(model: HeadModel, windows: WindowSet, probes: list[tuple[np.ndarray, np.ndarray]],
               recipe: HeadRecipe, run: HeadRun) -> tuple[float | None, list[float]]:
    """Over ``probes`` (training ends, held-back ends), weighted by the held-back windows: the held-back loss of the
    head as it came (None unless it came trained) and after every epoch of a copy trained on the training ends."""
    probe_run = HeadRun(run.batch_size, run.seed, run.optim, {"accelerator": run.hardware.get("accelerator", "cpu")},
                        cache_features=run.cache_features)
    starts, curves, weights = [], [], []
    with quiet_lightning(), quiet_messages("exotask.workflows.trainer"):  # the trials' epochs are not shown
        for train_ends, held_ends in probes:
            held = windows.windows_of(held_ends)
            if model.trained:  # the head as it came competes as epoch 0: a calibration that does not pay is not kept
                starts.append(_test(model, windows, held, probe_run)[0][f"{model.task}/loss"])
            parts = _Parts(windows.windows_of(train_ends), held, None)
            curves.append(held_back_losses(lambda curve, probe=copy.deepcopy(model), parts=parts: _fit(
                probe, windows, parts, _Plan(recipe.epochs, recipe, probe_run), [curve]), model.task))
            weights.append(held.size)
    w = np.asarray(weights, dtype=float) / sum(weights)
    losses = [float(x) for x in w @ np.asarray(curves)]
    return (float(w @ np.asarray(starts)) if starts else None), losses


def score_head(model: HeadModel, data: HeadWindows, run: HeadRun) -> HeadResult:
    """Score ``model``'s head as it is, untrained here (e.g. one trained on other people), on ``data``'s test
    windows, as :func:`train_head` scores a head it trained (no epochs, no curve, no training windows)."""
    return _scored(model, data, run)


def _scored(model: HeadModel, data: HeadWindows, run: HeadRun, logged_in_run: bool = False,
            logged: Mapping[str, float] | None = None) -> HeadResult:
    """:func:`score_head`; ``logged_in_run``: the test metrics (and ``logged``) go to ``run.root``'s CSV log and
    trackers, as a trained head's test step sends them."""
    with quiet_lightning():
        test, matrices = _test(model, data.windows, data.test, run, logged_in_run, logged)
    return HeadResult(0, None, test, matrices, _by_group(model, data), [], 0)


def remove_offset(model: HeadModel, data: HeadWindows, run: HeadRun) -> HeadResult:
    """Remove ``model``'s head's constant error on ``data``'s training and held-back windows (every window length of
    their ends, labelled ones only) with the task's :meth:`~exotask.contracts.task.Task.remove_offset`, which changes
    the head's parameters in place; nothing trains. Then score it on the test windows, as :func:`score_head` does."""
    name = model.task
    task = model.module.tasks[name]
    idx = data.windows.windows_of(np.union1d(data.train, data.held_back))
    output, target = head_outputs(model.module, name, data.windows, idx, run.batch_size)
    if not len(output):
        raise DataError(f"no labelled window of '{name}' among the {idx.size} training windows: nothing to calibrate on")
    check_offers_offset(task, name)
    with plugin_call(task, name, "remove_offset"):  # what a plugin raises, or returns wrongly, is one line naming it
        removed = {str(k): float(v) for k, v in dict(task.remove_offset(model.module.heads[name], output, target)).items()}
    log.info(f"Offset calibration of '{name}' on {len(output)} training windows: removed "
             + ", ".join(f"{k} {v:+.4g}" for k, v in removed.items()))
    return dataclasses.replace(_untrained(model, data, run, {f"offset/{name}/{k}": v for k, v in removed.items()}),
                               train_windows=int(idx.size), offset=removed)


def _untrained(model: HeadModel, data: HeadWindows, run: HeadRun, logged: Mapping[str, float] | None = None
               ) -> HeadResult:
    """A head :func:`train_head` does not train (changed in place, or kept as it came): scored as
    :func:`score_head` does; with ``run.root`` its checkpoint written there as training would have, and its test
    metrics (and ``logged``: e.g. what a calibration removed) sent to the run's CSV log and trackers, as a
    trained head's test step sends them."""
    result = _scored(model, data, run, run.root is not None, logged)
    if run.root is not None:
        save_module(model.module, run.root / "model.ckpt")
    return result


def check_offers_offset(task: Task, name: str) -> None:
    """One line when the plugin of task ``name`` offers no offset calibration (it inherits Task.remove_offset)."""
    if type(task).remove_offset is Task.remove_offset:
        raise ConfigError(f"task '{name}' offers no offset calibration (its plugin does not implement"
                          " Task.remove_offset); calibrate with method: train")


def head_outputs(module: MultiTaskModule, task: str, windows: WindowSet, idx: np.ndarray,
                 batch_size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``task``'s raw head outputs and targets on the labelled windows of ``idx`` (window indices), in eval mode."""
    was_training = module.training
    module.eval()
    outputs, targets = [], []
    with torch.no_grad():
        for i in range(0, idx.size, batch_size):
            b = windows.batch(idx[i : i + batch_size])
            ok = b["valid"][task]
            outputs.append(module(b["x"], [task], b["scale"])[task][ok])
            targets.append(b["target"][task][ok])
    module.train(was_training)
    return torch.cat(outputs), torch.cat(targets)


def training_windows(data: HeadWindows, task: str, recipe: HeadRecipe, seed: int) -> tuple[WindowSet, np.ndarray]:
    """The windows a head trains on: every window of the training and held-back ends of ``data`` and, with
    ``recipe.transitions``, the class changes made from them (:func:`exotask.data.transitions.with_transitions`:
    a window set holding ``data.windows`` first, at the same indices, and the made recordings after them)."""
    train_ends = np.union1d(data.train, data.held_back)  # the held-back cycles train too
    if recipe.transitions:
        return with_transitions(data.windows, task, train_ends, recipe.transitions, seed)
    return data.windows, data.windows.windows_of(train_ends)


def _by_group(model: HeadModel, data: HeadWindows) -> dict[str, dict[str, dict[str, float]]]:
    if data.groups and data.test is not None and is_rank_zero():
        return metrics_of_windows(model.module, data.windows, data.test, data.groups)
    return {}


def _test(model: HeadModel, windows: WindowSet, test_idx: np.ndarray | None, run: HeadRun,
          logged_in_run: bool = False, logged: Mapping[str, float] | None = None
          ) -> tuple[dict[str, float], dict[str, list]]:
    """The module's own test step on ``test_idx`` (nothing without test windows), on one device; with
    ``logged_in_run``, logged in ``run.root``'s CSV log and ``run.loggers``, ``logged`` first (also without test
    windows)."""
    if test_idx is None and not logged_in_run:
        return {}, {}
    trainer, _ = make_trainer(run.root if logged_in_run else None, 1, TrainerOptions(  # no root: no loggers
        hardware={"accelerator": run.hardware.get("accelerator", "cpu")}, loggers=run.loggers, run_name=run.run_name))
    for logger in trainer.loggers if logged else ():  # before the test step, which finalizes them
        logger.log_metrics(dict(logged), step=0)
    if test_idx is None:  # no test step to finalize them
        for logger in trainer.loggers:
            logger.finalize("success")
        return {}, {}
    return test_phase(trainer, model.module, IndexDataModule(windows, None, None, test_idx, run.batch_size, run.seed))


class _Parts(NamedTuple):
    """Window indices of :func:`_fit`: the training windows, those scored after every epoch, the test windows."""

    train: np.ndarray
    curve: np.ndarray | None
    test: np.ndarray | None


class _Plan(NamedTuple):
    """How :func:`_fit` trains: for ``epochs``, as ``recipe`` says, as ``run`` says."""

    epochs: int
    recipe: HeadRecipe
    run: HeadRun


def _fit(model: HeadModel, windows: WindowSet, parts: _Parts, plan: _Plan,
         callbacks: list[Callback]) -> tuple[dict[str, float], dict[str, list]]:
    """Train ``model`` on ``parts.train`` for ``plan``, scoring ``parts.curve`` after every epoch; then test on
    ``parts.test`` (nothing without test windows)."""
    (train_idx, curve_idx, test_idx), (epochs, recipe, run) = parts, plan
    keep = [KeepFrozenInEval(model.keep_eval)]
    if run.cache_features and not recipe.augment.active and model.reads_fixed_features():
        # what the head reads cannot change while it trains: computed once per window, not once per epoch
        fit = FeatureFit(epochs, run.batch_size, run.seed, TrainerOptions(hardware=dict(run.hardware),
                                                                          callbacks=callbacks))
        train_head_on_features(model.module, model.task, windows, train_idx, fit, curve_idx)
        return _test(model, windows, test_idx, run)
    L.seed_everything(run.seed, workers=True, verbose=False)
    trainer, _ = make_trainer(run.root, epochs, TrainerOptions(
        hardware=dict(run.hardware), progress=run.progress, loggers=run.loggers, run_name=run.run_name,
        callbacks=[*keep, *callbacks]))
    data = IndexDataModule(windows, train_idx, curve_idx, test_idx, run.batch_size, run.seed, augment=recipe.augment)
    fit_or_interrupt(trainer, model.module, datamodule=data)
    if test_idx is None:
        return {}, {}
    return test_phase(trainer, model.module, data, spawned=run.hardware.get("strategy") == "ddp_spawn")


def transfer(ckpt: Path, task_name: str, config: ExotaskConfig, out: Path, replace: bool = False,
             progress: bool = False) -> RunResult:
    """Add ``task_name`` to the model in ``ckpt`` by frozen-backbone transfer (or, with ``transfer.calibrate``,
    train its own head of the task further) and write the run folder ``out``. The recordings are
    ``config.data``'s when it names a path, else the checkpoint's own."""
    start = time.perf_counter()
    run = RunFolder(out)  # an existing --out is an error before anything is loaded
    ts = config.transfer
    check_loggers(config.train.loggers, config.source)
    loaded = load_model(ckpt)
    module, meta = loaded.module.train(), copy.deepcopy(loaded.meta)  # frozen parts are kept in eval per batch
    if ts.head.method == "offset" and not ts.calibrate:
        raise ConfigError(f"{config.source}: transfer.head.method is 'offset', which removes a trained head's constant"
                          " error; a new head must train (method: train), or calibrate the checkpoint's own head"
                          " (transfer.calibrate, `exotask calibrate`)")
    head_state, user = None, config
    if ts.calibrate:  # the checkpoint's head, with its own settings, is where training starts
        if task_name not in module.tasks:
            raise CheckpointError(f"{ckpt} has no task '{task_name}' to calibrate (it has: {', '.join(module.tasks) or 'none'});"
                                  " train one first, e.g. with `exotask transfer` on other people's recordings")
        head_state = {k: v.detach().clone() for k, v in module.heads[task_name].state_dict().items()}
        user = config.model_copy(update={"tasks": {**config.tasks,
                                                   task_name: TaskSettings.of_record(meta["tasks"][task_name])}})
    new = resolve_task(user, task_name, discover_tasks())
    if ts.head.method == "offset":
        check_offers_offset(new.task, task_name)  # before any data is read
    old_record = None
    if task_name in module.tasks:
        if not (replace or ts.calibrate):
            raise CheckpointError(f"{ckpt} already has task '{task_name}'; pass --replace to train it again"
                                  " (or --calibrate to train its head further)")
        module.remove_task(task_name)
        old_record = meta["tasks"].pop(task_name)
    module.backbone.check_attach(new.attach, f"task '{task_name}'")
    frozen = parse_freeze(ts.head.freeze, module.backbone)

    if config.data.path is not None:
        recordings, data_desc = load_recordings(config.data, config.source)
    else:
        data_desc = meta["data"]
        recordings = recordings_from_desc(data_desc)
    log.info(f"{'Calibration' if ts.calibrate else 'Transfer'} of '{task_name}' onto {ckpt} (tasks:"
             f" {', '.join(loaded.meta['tasks']) or 'none'}); data: {describe_data(data_desc)}")
    pipeline = loaded.pipeline if ts.head.stride is None else loaded.pipeline.model_copy(update={"stride": ts.head.stride})
    windows = WindowSet(recordings, {task_name: new.task}, pipeline)
    report_labels(windows)
    spec = ts.shots.split(config.seed)
    split, excluded = spec.make(windows, task_name)
    protocol = spec.describe(new.task.class_names() is not None)
    held = f" (+ {split.val.size} held back)" if split.val.size else ""
    log.info(f"Few-shot split: {protocol}: {split.train.size} training{held} / {split.test.size} test window"
             f" ends (× {windows.n_copies}); {excluded} overlapping test ends "
             f"{'kept' if ts.shots.keep_overlap else 'excluded'}")
    trains = ts.head.method == "train"  # an offset changes the head's output layer only
    for name in module.tasks if trains else ():
        changed = [b for b in module.backbone.depends_on(module.attach[name]) if b not in frozen]
        if changed:
            log.warning(f"{', '.join(changed)} will train, so the outputs of task '{name}' will change")
    if trains and not ts.head.bn_fixed and frozen and module.tasks:
        log.warning("BatchNorm statistics of frozen blocks will adapt to the new data; old tasks' outputs will change")
    L.seed_everything(config.seed, workers=True, verbose=False)  # the new head's initial weights come from the seed
    model = HeadModel.new(module, new, frozen, ts.head.bn_fixed, head_state)
    if head_state is not None:
        log.info(f"Calibrating the checkpoint's '{task_name}' head (attach {new.attach}) on these recordings")
    optim = ts.head.optim(config.train)
    recipe = {**ts.head.model_dump(mode="json"), "attach": new.attach, "frozen": frozen, "calibrated": ts.calibrate,
              "optim": optim}
    record = {**new.record(), "data": data_desc, "split": spec.record(), "recipe": recipe}
    if ts.calibrate and old_record is not None and "calibration" not in record:
        # the next `exotask calibrate` trains as this one started from, not with this run's own flags
        record["calibration"] = stored_recipe(old_record).model_dump(mode="json")
    meta["tasks"][task_name] = record
    # the saved configs (the checkpoint's and the run's config.yaml) list every task the resulting model serves
    served = {n: TaskSettings.of_record(r) for n, r in meta["tasks"].items()}
    meta["config"]["tasks"] = {n: t.model_dump(mode="json") for n, t in served.items()}
    module.description = meta
    saved = user.model_copy(update={"tasks": served})

    head_windows = HeadWindows.of_split(windows, split)
    before = None
    if ts.calibrate and head_windows.test is not None and is_rank_zero():
        # the head as it came, on the same test windows: what calibrating it changed
        with quiet_lightning():
            before = score_head(copy.deepcopy(model), head_windows, HeadRun(
                config.train.batch_size, config.seed, hardware=config.train.hardware())).test
    with quiet_lightning(), run.writing() as tmp:
        result = train_head(model, head_windows, ts.head, HeadRun(
            config.train.batch_size, config.seed, config.train, config.train.hardware(), root=tmp,
            loggers=config.train.loggers, run_name=Path(out).name, progress=progress))
        if not is_rank_zero():  # the other processes of data-parallel training: rank zero writes the run folder
            return RunResult(out, {"test": result.test}, time.perf_counter() - start)
        recipe["epochs_trained"] = result.epochs
        if result.offset is not None:
            recipe["offset"] = result.offset
        history = {"transfer": task_name, "from": str(ckpt), "frozen": frozen, "bn_fixed": ts.head.bn_fixed,
                   "epochs": result.epochs, "train": config.train.model_dump(mode="json"), "optim": optim,
                   "calibrated": ts.calibrate, **({"offset": result.offset} if result.offset is not None else {}),
                   **({"held_back": {"cycles_per_class": ts.shots.held_back, "max_epochs": ts.head.epochs,
                                     "loss_per_epoch": result.held_back_losses,
                                     **({"loss_before": result.held_back_start}
                                        if result.held_back_start is not None else {})}}
                      if result.held_back_losses else {})}
        metrics = {
            "protocol": {**spec.record(), "description": protocol},
            "excluded_overlapping_windows": excluded * windows.n_copies if not ts.shots.keep_overlap else 0,
            "data": data_desc,
            "frozen": frozen,
            "windows": {"train": result.train_windows,
                        "test": int(split.test.size * windows.n_copies)},
            "test": result.test,
            "matrices": result.matrices,
            **({"before_calibration": before} if before is not None else {}),
            **({"offset": result.offset} if result.offset is not None else {}),
        }
        annotate_checkpoint(tmp / "model.ckpt", tasks=meta["tasks"],
                            history=[*meta.get("history", []), history],
                            test={k: v for k, v in {**meta.get("test", {}), **result.test}.items()
                                  if k != "loss"})  # "loss" would mix two runs
        RunFolder.complete(tmp, metrics, saved, module, windows, split)
    return RunResult(out, metrics, time.perf_counter() - start)
