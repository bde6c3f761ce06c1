"""The paper's data-efficiency experiment: a task (terrain by default) from K gait cycles per class, three models.

- Model 1 ``pretrained``: blocks 1–2 of a gait-phase backbone (pretrained once per seed, or a given
  checkpoint), frozen, + the TC head on block 2;
- Model 2 ``scratch``: the same structure (blocks 1–2 + TC head), trained from random weights;
- Model 3 ``mlp``: the TC head alone on the raw 6 × 200 window;

and the other registered models (:mod:`.models`). For every seed and K, all models train on the same K-cycle
training set through :func:`exotask.workflows.transfer.train_head` and are tested on the same test set by the
module's own test step. Each finished (seed, K, model) is stored as it completes, so an interrupted run resumes
where it stopped. Statistics, ``results.md`` and figures: :mod:`.report`.

The experiment needs two task plugins, named in its config (``experiment.task``, default ``terrain``, a
classification task; ``experiment.pretrain_task``, default ``gait_phase``, or a list of tasks trained jointly);
a missing one is a one-line error before anything runs.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from ..config import ExotaskConfig
from ..contracts.registry import discover_tasks
from ..data.augment import AugmentSettings
from ..data.fewshot import one_class_windows
from ..data.specs import FewShotSpec
from ..data.windowset import WindowSet
from ..errors import ConfigError, DataError
from ..fileio import atomic_path, atomic_write_text
from ..model.checkpoint import load_model
from ..model.specs import BackboneSpec
from ..workflows.fit import fit
from ..workflows.recordings import describe_data, load_recordings
from ..workflows.reports import class_summary
from ..workflows.tasks import ResolvedTask, require_tasks, resolve_task
from ..workflows.trainer import quiet_lightning, quiet_messages
from ..workflows.transfer import HeadRun, HeadWindows, score_head, train_head, training_windows
from . import report
from .models import MODELS, Build, build, on_backbone
from .settings import ExperimentSettings, experiment_settings

log = logging.getLogger(__name__)


def check_against(config: ExotaskConfig, pretrained: Path) -> BackboneSpec:
    """Model 1's windows must be built as its backbone's training windows were: the ``--from`` checkpoint's
    pipeline (all but the stride) must be the config's. Returns the checkpoint's backbone (Model 2 copies it)."""
    loaded = load_model(pretrained)
    theirs = loaded.pipeline.model_dump(exclude={"stride"})
    ours = config.pipeline.model_dump(exclude={"stride"})
    diff = [f"{k} {ours[k]} (checkpoint: {theirs[k]})" for k in ours if ours[k] != theirs[k]]
    if diff:
        raise ConfigError(f"{config.source}: pipeline differs from the one {pretrained} was trained with: "
                          f"{'; '.join(diff)}; Model 1 needs windows like its backbone's, so set them in the config")
    return BackboneSpec.model_validate(loaded.meta["backbone"])


@dataclass(frozen=True)
class _Sweep:
    """What every run of one experiment shares."""

    config: ExotaskConfig
    exp: ExperimentSettings
    head: ResolvedTask
    spec: BackboneSpec
    out: Path
    bar: Progress
    job: Any


@dataclass(frozen=True)
class _Group:
    """The windows one set of runs trains and tests on (pooled: everyone's; per-user calibration: one person's),
    its backbone checkpoint and the head trained on the other people."""

    person: str | None
    windows: WindowSet
    ckpt: Path | None
    population: dict | None = None


def data_efficiency(config: ExotaskConfig, out: Path, pretrained: Path | None = None,
                    progress: bool = False) -> dict[str, Any]:
    """Run (or resume) the experiment of ``config`` (its ``experiment:`` section) into ``out``, Model 1 on the
    backbone ``pretrained`` or on backbones pretrained here; returns the summary written to ``results.json``."""
    exp = experiment_settings(config)
    registry = discover_tasks()
    require_tasks([exp.task, *exp.pretrain_tasks], registry, "the data-efficiency experiment")
    task_name = exp.task
    resolved = resolve_task(config, task_name, registry)
    task, attach = resolved.task, resolved.attach
    if task.class_names() is None:
        raise ConfigError(f"{config.source}: experiment.task '{task_name}' has no classes; the data-efficiency experiment"
                          " draws K cycles per class of a classification task")
    if not attach.startswith("block"):
        raise ConfigError(f"{config.source}: tasks.{task_name}.attach must be a backbone block for Models 1-2, got '{attach}'")
    if config.transfer.head.method == "offset":  # it removes a trained head's constant error: no new head can take it
        new = [m for m in exp.models if MODELS[m].trains and not (MODELS[m].joint or MODELS[m].population_head)]
        if new:
            raise ConfigError(f"{config.source}: transfer.head.method is 'offset', which calibrates a head trained"
                              f" on other people; {', '.join(new)} train new heads: leave them out of"
                              " experiment.models or use method: train")
    spec = check_against(config, pretrained) if pretrained is not None else config.backbone
    recordings, data_desc = load_recordings(config.data, config.source)
    log.info(f"Data-efficiency experiment on {describe_data(data_desc)}; seeds {exp.seeds}, cycles per class"
             f" {exp.cycles}, models {', '.join(exp.models)}")
    out.mkdir(parents=True, exist_ok=True)
    pretrain_dir = Path(exp.pretrain_dir) if exp.pretrain_dir else out / "pretrain"
    needs_pretrain = any(MODELS[m].backbone for m in exp.models) and pretrained is None
    folds: list[list[str]] = []
    if exp.protocol == "per_subject":
        people = exp.calibration_subjects or sorted({r.subject for r in recordings})
        missing = sorted(set(people) - {r.subject for r in recordings})
        if missing:
            raise ConfigError(f"{config.source}: experiment.calibration_subjects: no recordings of {', '.join(missing)}")
        folds = calibration_folds(people, exp.calibration_folds)
        groups = [(p, person_windows(config, recordings, p, resolved)) for p in people]
        pretrains = len(folds) if needs_pretrain else 0
    else:
        groups = [(None, WindowSet(recordings, {task_name: task}, config.pipeline))]
        pretrains = len(exp.seeds) if needs_pretrain else 0
    total = len(groups) * len(exp.seeds) * sum(exp.runs_at(m, k) for m in exp.models for k in exp.cycles) + pretrains
    runs: list[dict[str, Any]] = []
    with quiet_lightning(), Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), disable=not progress, transient=False) as bar:
        sweep = _Sweep(config, exp, resolved, spec, out, bar, bar.add_task("data-efficiency", total=total))
        backbones: dict[str, Path] = {}
        heads: dict[str, dict] = {}
        for person, windows in groups:
            ckpt, population = pretrained, None
            fold = next((f for f in folds if person in f), None)  # per_subject: the person's fold of people
            key = "+".join(fold or [])
            if needs_pretrain and fold is not None:  # one backbone per fold of people, from everyone else
                if key not in backbones:
                    backbones[key] = _pretrain(config, exp.seeds[0], pretrain_dir / fold_folder(fold), exclude=fold)
                    bar.advance(sweep.job)
                    log.info(f"[{key}] {'+'.join(exp.pretrain_tasks)} backbone without {', '.join(fold)}:"
                             f" {backbones[key]}")
                ckpt = backbones[key]
            if fold is not None and any(MODELS[m].population_head for m in exp.models):
                where = out / "population" / f"{fold_folder(fold)}.pt"
                if key not in heads:
                    heads[key] = _population_head(sweep, recordings, fold, ckpt, where)
                    log.info(f"[{key}] {task_name} head of everyone but {', '.join(fold)}: {where}")
                population = heads[key]
            for seed in exp.seeds:
                if needs_pretrain and person is None:
                    ckpt = _pretrain(config, seed, pretrain_dir / f"seed{seed}")
                    bar.advance(sweep.job)
                    log.info(f"[seed {seed}] {'+'.join(exp.pretrain_tasks)} backbone: {ckpt}")
                for k in exp.cycles:
                    runs += _run_models(sweep, _Group(person, windows, ckpt, population), seed, k)
    protocol = _cycles(config, exp.cycles[0]).split(exp.seeds[0], held_back=min(config.transfer.shots.held_back,
                                                                                   exp.cycles[0] - 1))
    names = list(task.class_names())
    results = {
        "task": task_name,
        "calibration": exp.protocol,
        **({"per_subject": report.per_subject(runs, exp.cycles, exp.models)} if exp.protocol == "per_subject" else {}),
        "data": data_desc,
        "protocol": {**protocol.record(), "seed": "per run",
                     "description": protocol.describe(seeds=", ".join(map(str, exp.seeds)))
                     + ("; the trained heads calibrated by an offset (transfer.head.method offset), nothing trained"
                        if config.transfer.head.method == "offset" else "")},
        "head_recipe": config.transfer.head.model_dump(mode="json"),
        "pretrained_from": str(pretrained) if pretrained else (
            _fold_description(folds, pretrain_dir, exp.pretrain_tasks) if exp.protocol == "per_subject"
            else f"one gait-phase model per seed ({pretrain_dir}/seed*/)"),
        "backbones": ("per_seed" if pretrained is None and exp.protocol == "pooled" else
                      "per_person" if exp.protocol == "per_subject" else "given"),
        **({"folds": folds} if folds else {}),
        "class_names": names,
        "summary": report.summarise(runs, exp.cycles, exp.models, task_name),
        "runs": runs,
    }
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    atomic_write_text(out / "results.md", report.markdown(results, exp.models, exp.cycles))
    report.figures(out, results, exp.models, exp.cycles)
    return results


def _cycles(config: ExotaskConfig, k: int) -> FewShotSpec:
    """The transfer's few-shot spec drawing ``k`` gait cycles per class (what the experiment sweeps)."""
    return config.transfer.shots.model_copy(update={"by": "cycles", "cycles": k})


def _head_run(config: ExotaskConfig, seed: int) -> HeadRun:
    """How the experiment's heads train: one device, nothing logged, frozen features computed once."""
    return HeadRun(config.train.batch_size, seed, config.train, {"accelerator": config.train.accelerator},
                   cache_features=True)


def _population_head(sweep: _Sweep, recordings, fold: list[str], ckpt: Path, path: Path) -> dict:
    """The head of Model 1's structure trained on every labelled window of the people outside ``fold`` (a window
    every ``experiment.population_stride`` samples, as many of each class as the rarest has), on the fold's
    backbone; stored at ``path`` (weights only) so that a rerun reuses it."""
    if path.is_file():
        return torch.load(path, map_location="cpu", weights_only=True)
    config, exp, head = sweep.config, sweep.exp, sweep.head
    others = [r for r in recordings if r.subject not in fold and set(head.task.requires) <= r.provides()]
    windows = WindowSet(others, {head.name: head.task},
                        config.pipeline.model_copy(update={"stride": exp.population_stride}))
    L.seed_everything(config.seed, workers=True, verbose=False)
    # on the frozen backbone's fixed features (BatchNorm statistics fixed, whatever transfer.head.bn_fixed says)
    model = on_backbone(Build(config, head, ckpt, sweep.spec), bn_fixed=True)
    split, _ = FewShotSpec(by="balanced").split(config.seed).make(windows, head.name)
    recipe = config.transfer.head.model_copy(update={"epochs": exp.population_epochs, "transitions": 0,
                                                     "augment": AugmentSettings(), "method": "train"})
    with quiet_messages("exotask.workflows"):
        train_head(model, HeadWindows(windows, split.train), recipe, _head_run(config, config.seed))
    state = {k: v.detach().clone() for k, v in model.module.heads[head.name].state_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return state


def person_windows(config: ExotaskConfig, recordings, person: str, head: ResolvedTask) -> WindowSet:
    """One person's windows of ``head``'s task; a person without labels of every class cannot be calibrated (one
    line naming them)."""
    mine = [r for r in recordings if r.subject == person]
    try:
        windows = WindowSet(mine, {head.name: head.task}, config.pipeline)
        have = set(np.unique(windows.targets[head.name][windows.valid[head.name]]).tolist())
    except DataError:  # no labelled sample of the task at all
        windows, have = None, set()
    lacking = [n for i, n in enumerate(head.task.class_names()) if i not in have]
    if lacking:
        raise ConfigError(f"{config.source}: experiment.calibration_subjects: subject {person} has no samples of"
                          f" {', '.join(lacking)} in the data ({len(mine)} recordings); every class is calibrated")
    return windows


def calibration_folds(people: list[str], n_folds: int | None) -> list[list[str]]:
    """The people in ``n_folds`` consecutive groups of their listed order, sizes differing by at most one (None:
    one group per person); each group's backbone is pretrained without the group's people."""
    if n_folds is None or n_folds >= len(people):
        return [[p] for p in people]
    sizes = [len(people) // n_folds + (i < len(people) % n_folds) for i in range(n_folds)]
    bounds = np.concatenate(([0], np.cumsum(sizes)))
    return [list(people[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]


def fold_folder(fold: list[str]) -> str:
    """The folder name of a fold's backbone and population head: ``subject07``, ``subjects07+09``."""
    return f"subject{fold[0]}" if len(fold) == 1 else "subjects" + "+".join(fold)


def _run_models(sweep: _Sweep, group: _Group, seed: int, k: int) -> list[dict[str, Any]]:
    """Every model on one K-cycle training set (seed ``seed``; of ``group.person`` only, when calibrating per
    user), each tested on the same windows."""
    config, exp, name = sweep.config, sweep.exp, sweep.head.name
    windows = group.windows
    # held-back cycles need one left to train: at K = 1 the head trains for transfer.head.epochs
    spec = _cycles(config, k).split(seed, held_back=min(config.transfer.shots.held_back, k - 1))
    split, _ = spec.make(windows, name)
    test_idx = scored_windows(windows, split.test, exp.test_lengths)
    rng = np.random.default_rng(seed)
    curve_idx = np.sort(rng.choice(test_idx, size=min(exp.curve_windows, test_idx.size), replace=False))
    spans = np.where(one_class_windows(windows, name, test_idx // windows.n_copies), "one terrain", "terrain change")
    data = HeadWindows(windows, split.train, split.val, test_idx, curve_idx, {"span": spans})
    train_windows = int(training_windows(data, name, config.transfer.head, seed)[1].size)
    counts = np.bincount(windows.targets[name][windows.ends[split.test]], minlength=len(sweep.head.task.class_names()))
    majority = float(counts.max() / counts.sum())
    where = sweep.out / "runs" / (f"subject{group.person}" if group.person is not None else "") / f"seed{seed}" / f"cycles{k}"
    runs = []
    for model in (m for m in exp.models if exp.runs_at(m, k)):
        path = where / f"{model}.json"
        variant = MODELS[model]
        method = config.transfer.head.method if variant.trains else None
        if path.is_file():
            done = json.loads(path.read_text())
            if done.get("method", "train" if variant.trains else None) != method:
                raise ConfigError(f"{path}: a run of method {done.get('method', 'train')}, this experiment's"
                                  f" transfer.head.method is {method}; give another --out")
            runs.append(done)
            sweep.bar.advance(sweep.job)
            continue
        L.seed_everything(seed, workers=True, verbose=False)
        head = build(model, Build(config, sweep.head, group.ckpt, sweep.spec,
                                  group.population if variant.population_head else None))
        with quiet_messages("exotask.workflows"):
            result = (train_head(head, data, config.transfer.head, _head_run(config, seed)) if variant.trains
                      else score_head(head, data, _head_run(config, seed)))
        confusion = result.matrices[f"{name}/confusion"]
        summary = class_summary(np.array(confusion), list(sweep.head.task.class_names()))
        run = {
            "seed": seed, "cycles": k, "model": model, **({"subject": group.person} if group.person is not None else {}),
            **({"method": method} if method is not None else {}),
            **{key: result.test.get(f"{name}/{key}") for key in ("accuracy", "balanced_accuracy", "macro_f1")},
            "cross_entropy": result.test.get(f"{name}/loss"),
            "recall": {c[len("recall/"):]: v for c, v in summary.items() if c.startswith("recall/")},
            "majority_baseline": majority, "train_windows": train_windows, "test_windows": int(test_idx.size),
            "curve": result.curve, "confusion": confusion, "by_window_span": result.by_group["span"],
            **({"epochs": result.epochs, "held_back_loss": result.held_back_losses} if result.held_back_losses else {}),
        }
        atomic_write_text(path, json.dumps(run, indent=1) + "\n")
        runs.append(run)
        sweep.bar.advance(sweep.job)
        who = f"subject {group.person}, " if group.person is not None else ""
        log.info(f"[{who}seed {seed}, {k} cycles] {model}: accuracy {run['accuracy']:.4f}, "
                 f"balanced {run['balanced_accuracy']:.4f}, cross-entropy {run['cross_entropy']:.4f}")
    return runs


def _fold_description(folds: list[list[str]], where: Path, tasks: list[str]) -> str:
    what = "gait-phase" if tasks == ["gait_phase"] else "+".join(tasks)
    if all(len(f) == 1 for f in folds):
        return f"one {what} model per person, trained without that person ({where}/subject*/)"
    return (f"one {what} model per fold of people ({'; '.join(', '.join(f) for f in folds)}), trained without"
            f" that fold's people ({where}/subjects*/)")


def scored_windows(windows: WindowSet, end_positions: np.ndarray, lengths: str) -> np.ndarray:
    """Window indices that test: every window length of each end (``all``), or only the one a deployed model
    uses (``deployed``: :meth:`PipelineSettings.deployed_seconds`)."""
    if lengths == "all":
        return windows.windows_of(end_positions)
    copy = windows.pipeline.window_seconds.index(windows.pipeline.deployed_seconds())
    return np.asarray(end_positions, dtype=np.int64) * windows.n_copies + copy


def _pretrain(config: ExotaskConfig, seed: int, out: Path, exclude: list[str] | None = None) -> Path:
    """A backbone pretrained on ``experiment.pretrain_task`` (one task or several, jointly) from the config's data (its reader options updated with
    ``experiment.pretrain_data_options``), without ``experiment.pretrain_exclude_subjects`` and ``exclude``
    (per-user calibration: the person calibrated)."""
    ckpt = out / "model.ckpt"
    if ckpt.is_file():
        return ckpt
    raw = config.model_dump(mode="json")
    raw["seed"] = seed
    exp = experiment_settings(config)
    pretrain = exp.pretrain_tasks
    raw["tasks"] = {name: raw["tasks"].get(name, {}) for name in pretrain}
    raw["train"]["epochs"] = exp.pretrain_epochs
    raw["pipeline"]["stride"] = exp.pretrain_stride
    raw["data"]["options"] = {**raw["data"].get("options", {}), **exp.pretrain_data_options}
    raw["split"] = {"kind": "random", "test_fraction": 0.1, "val_fraction": 0.1}
    left_out = set(exp.pretrain_exclude_subjects) | set(exclude or [])
    if left_out:  # pretrain on everyone else, not on the TC subjects
        raw["data"]["subjects"] = None
    raw["data"]["exclude_subjects"] = sorted(set(raw["data"]["exclude_subjects"]) | left_out)
    with quiet_messages():  # per-epoch lines would drown the sweep's own progress
        fit(ExotaskConfig.model_validate(raw), pretrain, out, progress=False)
    return ckpt
