"""The paper's data-efficiency experiment: a task (terrain by default) from K gait cycles per class, three models.

- Model 1 ``pretrained``: blocks 1–2 of a gait-phase backbone (pretrained once per seed, or a given
  checkpoint), frozen, + the TC head on block 2;
- Model 2 ``scratch``: the same structure (blocks 1–2 + TC head), trained from random weights;
- Model 3 ``mlp``: the TC head alone on the raw 6 × 200 window.

For every seed and K, all models train on the same K-cycle training set and are tested on the same test set.
Each finished (seed, K, model) is stored as it completes, so an interrupted run resumes where it stopped.

The experiment needs two task plugins, named in its config (``experiment.task``, default ``terrain``, a
classification task; ``experiment.pretrain_task``, default ``gait_phase``, or a list of tasks trained jointly);
a missing one is a one-line error before anything runs.
"""

from __future__ import annotations

import copy
import json
import logging
import math
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from ..config import ExotaskConfig, TaskSettings, head_optim
from ..contracts.registry import discover_tasks
from ..data.specs import FewShotSplit
from ..data.fewshot import balanced_ends, one_class_windows
from ..data.transitions import with_transitions
from ..data.windowset import WindowSet
from ..errors import ConfigError, DataError
from ..fileio import atomic_path, atomic_write_text
from ..model.backbone import TABLE1, BackboneSpec
from ..model.checkpoint import load_model
from ..model.module import MultiTaskModule
from ..workflows import plots
from ..workflows.fit import fit
from ..workflows.recordings import describe_data, load_recordings
from ..workflows.reports import class_summary
from ..workflows.tasks import require_tasks, resolve_task
from ..workflows.trainer import quiet_lightning, quiet_messages
from ..workflows.transfer import EpochCurve, KeepFrozenInEval, freeze, held_back_epochs, train_only
from .frozen import frozen_for, train_head_on_features
from .summary import mean_std

log = logging.getLogger(__name__)

MODEL_TITLES = {
    "pretrained": "Model 1: frozen pretrained blocks + head at the attach block",
    "pretrained_bn": "Model 1, BatchNorm statistics adapting to the new task's data",
    "finetuned": "pretrained blocks fine-tuned with the head",
    "scratch": "Model 2: the same blocks + head from scratch",
    "mlp": "Model 3: MLP on the raw input",
    "population": "Model 1's structure, head trained on the other people only (no calibration)",
    "population_calibrated": "Model 1's structure, head trained on the other people, then on the person's cycles",
    "joint_head": "the backbone's own head of the task, pretrained jointly with it on the other people (no calibration)",
    "joint_head_calibrated": "the backbone's own head of the task, pretrained jointly with it, then on the person's cycles",
}
POPULATION = ("population", "population_calibrated")
JOINT = ("joint_head", "joint_head_calibrated")  # the task is one of experiment.pretrain_task: its head exists
SHORT_TITLES = {"pretrained": "Model 1", "scratch": "Model 2", "mlp": "Model 3", "population": "population head",
                "population_calibrated": "population head calibrated", "joint_head": "joint head",
                "joint_head_calibrated": "joint head calibrated"}


def _build(model: str, config: ExotaskConfig, pretrained: Path | None, name: str, task, attach: str,
           backbone: BackboneSpec, head_state: dict | None = None):
    optim = head_optim(config.train, config.transfer)  # every model trains what it trains with the head's settings
    scaled = (config.tasks.get(name) or TaskSettings()).window_scale  # every model gets the same inputs
    if model in ("pretrained", "pretrained_bn", "finetuned", *POPULATION, *JOINT):
        loaded = load_model(pretrained)
        module = loaded.module.train()  # Lightning keeps module modes; frozen parts go back to eval per batch
        blocks = [] if model == "finetuned" else list(module.backbone.names)
        if model in JOINT:  # the head pretrained with the backbone is the one that trains
            if name not in module.tasks or module.attach[name] != attach:
                raise ConfigError(f"{config.source}: model {model} needs the backbone {pretrained} pretrained with a"
                                  f" head of '{name}' at {attach}; it has {dict(module.attach)}")
        elif name in module.tasks:  # pretrained jointly with the task: Model 1 learns a new head of it
            module.remove_task(name)
        old = [t for t in module.tasks if t != name]
        bn_fixed = model in ("pretrained", *POPULATION, *JOINT) and config.transfer.bn_fixed
        keep_eval = freeze(module, blocks, bn_fixed, old)
        if model not in JOINT:
            module.add_task(name, task, attach, window_scale=scaled)
            if head_state is not None:
                module.heads[name].load_state_dict(head_state)
        module.optim = optim
        return module, [KeepFrozenInEval(keep_eval)]
    if model == "scratch":  # Model 1's structure up to the attach block, from random weights
        depth = int(attach.removeprefix("block"))
        spec = BackboneSpec(blocks=list(backbone.blocks[:depth]))
        return MultiTaskModule(spec, {name: task}, {name: attach}, optim=optim, window_scale={name} if scaled else set()), []
    spec = BackboneSpec(blocks=[TABLE1[0]])  # unused by the head, which reads the input itself
    return MultiTaskModule(spec, {name: task}, {name: "input"}, optim=optim, window_scale={name} if scaled else set()), []


def _check_against(config: ExotaskConfig, pretrained: Path) -> BackboneSpec:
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


def data_efficiency(config: ExotaskConfig, out: Path, pretrained: Path | None = None,
                    progress: bool = False) -> dict[str, Any]:
    """Run (or resume) the experiment into ``out``; returns the summary written to ``results.json``."""
    exp, ts = config.experiment, config.transfer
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
    backbone = _check_against(config, pretrained) if pretrained is not None else config.backbone
    recordings, data_desc = load_recordings(config.data, config.source)
    log.info(f"Data-efficiency experiment on {describe_data(data_desc)}; seeds {exp.seeds}, cycles per class {exp.cycles},"
        f" models {', '.join(exp.models)}")
    out.mkdir(parents=True, exist_ok=True)
    pretrain_dir = Path(exp.pretrain_dir) if exp.pretrain_dir else out / "pretrain"
    needs_pretrain = bool({"pretrained", "pretrained_bn", "finetuned", *POPULATION, *JOINT} & set(exp.models)) and pretrained is None
    folds: list[list[str]] = []
    if exp.protocol == "per_subject":
        people = exp.calibration_subjects or sorted({r.subject for r in recordings})
        missing = sorted(set(people) - {r.subject for r in recordings})
        if missing:
            raise ConfigError(f"{config.source}: experiment.calibration_subjects: no recordings of {', '.join(missing)}")
        folds = calibration_folds(people, exp.calibration_folds)
        groups = [(p, _person_windows(config, recordings, p, task_name, task)) for p in people]
        pretrains = len(folds) if needs_pretrain else 0
    else:
        groups = [(None, WindowSet(recordings, {task_name: task}, config.pipeline))]
        pretrains = len(exp.seeds) if needs_pretrain else 0
    names = list(task.class_names())
    total = len(groups) * len(exp.seeds) * sum(exp.runs_at(m, k) for m in exp.models for k in exp.cycles) + pretrains
    runs: list[dict[str, Any]] = []
    with quiet_lightning(), Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                     TimeElapsedColumn(), disable=not progress, transient=False) as bar:
        job = bar.add_task("data-efficiency", total=total)
        backbones: dict[str, Path] = {}
        heads: dict[str, dict] = {}
        for person, windows in groups:
            ckpt, population = pretrained, None
            fold = next((f for f in folds if person in f), None)  # per_subject: the person's fold of people
            key = "+".join(fold or [])
            if needs_pretrain and fold is not None:  # one backbone per fold of people, from everyone else
                if key not in backbones:
                    backbones[key] = _pretrain(config, exp.seeds[0], pretrain_dir / _fold_dir(fold), exclude=fold)
                    bar.advance(job)
                    log.info(f"[{key}] {'+'.join(exp.pretrain_tasks)} backbone without {', '.join(fold)}: {backbones[key]}")
                ckpt = backbones[key]
            if fold is not None and set(POPULATION) & set(exp.models):
                if key not in heads:
                    heads[key] = _population_head(config, recordings, fold, ckpt, task_name, task, attach, backbone,
                                                  out / "population" / f"{_fold_dir(fold)}.pt")
                    log.info(f"[{key}] {task_name} head of everyone but {', '.join(fold)}:"
                        f" {out / 'population' / (_fold_dir(fold) + '.pt')}")
                population = heads[key]
            for seed in exp.seeds:
                if needs_pretrain and person is None:
                    ckpt = _pretrain(config, seed, pretrain_dir / f"seed{seed}")
                    bar.advance(job)
                    log.info(f"[seed {seed}] {'+'.join(exp.pretrain_tasks)} backbone: {ckpt}")
                for k in exp.cycles:
                    runs += _run_models(config, windows, task_name, task, attach, backbone, ckpt, seed, k, person,
                                        out, names, bar, job, population)
    protocol = FewShotSplit.of(exp.cycles[0], None, ts.piece_seconds, exp.seeds[0], ts.keep_overlap, ts.contact,
                               ts.train_windows, min(ts.held_back_cycles, exp.cycles[0] - 1))
    summary = _summarise(runs, exp.cycles, exp.models, task_name)
    results = {
        "task": task_name,
        "calibration": exp.protocol,
        **({"per_subject": _per_subject(runs, exp.cycles, exp.models)} if exp.protocol == "per_subject" else {}),
        "data": data_desc,
        "protocol": {**protocol.record(), "seed": "per run", "description": protocol.describe().replace(
            f"(seed {exp.seeds[0]})", f"(seeds {', '.join(map(str, exp.seeds))})")},
        "pretrained_from": str(pretrained) if pretrained else (
            _fold_description(folds, pretrain_dir, exp.pretrain_tasks) if exp.protocol == "per_subject"
            else f"one gait-phase model per seed ({pretrain_dir}/seed*/)"),
        **({"folds": folds} if folds else {}),
        "class_names": names,
        "summary": summary,
        "runs": runs,
    }
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    atomic_write_text(out / "results.md", _markdown(results, exp.models, exp.cycles))
    _figures(out, runs, exp.models, exp.cycles, names, task_name)
    return results


def _population_head(config: ExotaskConfig, recordings, fold: list[str], ckpt: Path, task_name: str, task,
                     attach: str, backbone: BackboneSpec, path: Path) -> dict:
    """The head of Model 1's structure trained on every labelled window of the people outside ``fold`` (a window
    every ``experiment.population_stride`` samples, as many of each class as the rarest has), on the fold's
    backbone; stored at ``path`` (weights only) so that a rerun reuses it."""
    if path.is_file():
        return torch.load(path, map_location="cpu", weights_only=True)
    exp = config.experiment
    others = [r for r in recordings if r.subject not in fold and set(task.requires) <= r.provides()]
    windows = WindowSet(others, {task_name: task}, config.pipeline.model_copy(update={"stride": exp.population_stride}))
    L.seed_everything(config.seed, workers=True, verbose=False)
    module, _ = _build("pretrained", config, ckpt, task_name, copy.deepcopy(task), attach, backbone)
    train = windows.windows_of(balanced_ends(windows, task_name, config.seed))
    train_head_on_features(module, task_name, windows, train, exp.population_epochs, config.train.batch_size,
                           config.seed, accelerator=config.train.accelerator)
    state = {k: v.detach().clone() for k, v in module.heads[task_name].state_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return state


def _person_windows(config: ExotaskConfig, recordings, person: str, task_name: str, task) -> WindowSet:
    """One person's windows; a person without labels of every class cannot be calibrated (one line naming them)."""
    mine = [r for r in recordings if r.subject == person]
    try:
        windows = WindowSet(mine, {task_name: task}, config.pipeline)
        have = set(np.unique(windows.targets[task_name][windows.valid[task_name]]).tolist())
    except DataError:  # no labelled sample of the task at all
        windows, have = None, set()
    lacking = [n for i, n in enumerate(task.class_names()) if i not in have]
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


def _fold_dir(fold: list[str]) -> str:
    return f"subject{fold[0]}" if len(fold) == 1 else "subjects" + "+".join(fold)


def _fold_description(folds: list[list[str]], where: Path, tasks: list[str]) -> str:
    what = "gait-phase" if tasks == ["gait_phase"] else "+".join(tasks)
    if all(len(f) == 1 for f in folds):
        return f"one {what} model per person, trained without that person ({where}/subject*/)"
    return (f"one {what} model per fold of people ({'; '.join(', '.join(f) for f in folds)}), trained without"
            f" that fold's people ({where}/subjects*/)")


def _run_models(config: ExotaskConfig, windows: WindowSet, task_name: str, task, attach: str, backbone: BackboneSpec,
                ckpt: Path | None, seed: int, k: int, person: str | None, out: Path, names: list[str], bar, job,
                population: dict | None = None) -> list[dict[str, Any]]:
    """Every model on one K-cycle training set (seed ``seed``; of ``person`` only, when calibrating per user);
    ``population``: the weights of the head trained on the other people (models ``population*``)."""
    exp, ts = config.experiment, config.transfer
    # held-back cycles need one left to train: at K = 1 the head trains for transfer.epochs
    spec = FewShotSplit.of(k, None, ts.piece_seconds, seed, ts.keep_overlap, ts.contact, ts.train_windows,
                           min(ts.held_back_cycles, k - 1))
    split, _ = spec.make(windows, task_name)
    train_ends = np.union1d(split.train, split.val)
    train_idx, test_idx = windows.windows_of(train_ends), scored_windows(windows, split.test, exp.test_lengths)
    trained_on = windows  # with transitions: the person's windows and, after them, the changes made from the cycles
    if ts.transitions:
        trained_on, train_idx = with_transitions(windows, task_name, train_ends, ts.transitions, seed)
    rng = np.random.default_rng(seed)
    curve_idx = np.sort(rng.choice(test_idx, size=min(exp.curve_windows, test_idx.size), replace=False))
    spans = np.where(one_class_windows(windows, task_name, test_idx // windows.n_copies), "one terrain", "terrain change")
    counts = np.bincount(windows.targets[task_name][windows.ends[split.test]], minlength=len(names))
    majority = float(counts.max() / counts.sum())
    where = out / "runs" / (f"subject{person}" if person is not None else "") / f"seed{seed}" / f"cycles{k}"
    runs = []
    for model in (m for m in exp.models if exp.runs_at(m, k)):
        path = where / f"{model}.json"
        if path.is_file():
            runs.append(json.loads(path.read_text()))
            bar.advance(job)
            continue
        def built():
            L.seed_everything(seed, workers=True, verbose=False)
            return _build(model, config, ckpt, task_name, copy.deepcopy(task), attach, backbone,
                          population if model in POPULATION else None)

        def train(module, callbacks, idx, epochs, curve, scored, on=windows):
            if (not ts.augment.active and (model in ("mlp", "population_calibrated", "joint_head_calibrated")
                                           or (model == "pretrained" and ts.bn_fixed)) and frozen_for(module, task_name)):
                # what the head reads cannot change while it trains: computed once per window, not once per epoch
                train_head_on_features(module, task_name, on, idx, epochs, config.train.batch_size, seed,
                                       [curve], scored, config.train.accelerator)
            else:
                train_only(module, on, idx, epochs, config.train.batch_size, seed, [*callbacks, curve],
                           scored, config.train.accelerator, augment=ts.augment)

        module, callbacks = built()
        curve, epochs, held_losses = EpochCurve(task_name), ts.epochs, None
        if model not in ("population", "joint_head"):  # those train on the other people only
            if split.val.size:  # the epoch count from held-back cycles, then a fresh head on all K
                epochs, held_losses = held_back_epochs(lambda c: train(
                    module, callbacks, windows.windows_of(split.train), ts.epochs, c, windows.windows_of(split.val)),
                    task_name)
                module, callbacks = built()
            train(module, callbacks, train_idx, epochs, curve, curve_idx, trained_on)
        scores = score_windows(module, task_name, windows, test_idx, {"span": spans})
        run = {
            "seed": seed, "cycles": k, "model": model, **({"subject": person} if person is not None else {}),
            **{key: scores.get(key) for key in ("accuracy", "balanced_accuracy", "macro_f1", "cross_entropy", "recall")},
            "majority_baseline": majority, "train_windows": int(train_idx.size), "test_windows": int(test_idx.size),
            "curve": curve.epochs, "confusion": scores["confusion"], "by_window_span": scores["by"]["span"],
            **({"epochs": epochs, "held_back_loss": held_losses} if held_losses else {}),
        }
        atomic_write_text(path, json.dumps(run, indent=1) + "\n")
        runs.append(run)
        bar.advance(job)
        who = f"subject {person}, " if person is not None else ""
        log.info(f"[{who}seed {seed}, {k} cycles] {model}: accuracy {run['accuracy']:.4f}, "
            f"balanced {run['balanced_accuracy']:.4f}, cross-entropy {run['cross_entropy']:.4f}")
    return runs


def scored_windows(windows: WindowSet, end_positions: np.ndarray, lengths: str) -> np.ndarray:
    """Window indices that test: every window length of each end (``all``), or only the one a deployed model
    uses (``deployed``: :meth:`PipelineSettings.deployed_seconds`)."""
    if lengths == "all":
        return windows.windows_of(end_positions)
    copy = windows.pipeline.window_seconds.index(windows.pipeline.deployed_seconds())
    return np.asarray(end_positions, dtype=np.int64) * windows.n_copies + copy


def score_windows(module: MultiTaskModule, name: str, windows: WindowSet, idx: np.ndarray,
                  groupings: dict[str, np.ndarray] | None = None, batch_size: int = 1024) -> dict[str, Any]:
    """One prediction pass over windows ``idx`` (all labelled for classification task ``name``): the task's own
    scalar metrics, the mean cross-entropy (the task's loss), the confusion matrix, recall per class, and per
    group of each grouping (one value per window) accuracy, balanced accuracy and recall per class present."""
    task = module.tasks[name]
    classes = list(task.class_names())
    k = len(classes)
    metrics = {m: v for m, v in task.metrics().items()}
    groups = {g: (np.unique(v), v) for g, v in (groupings or {}).items()}
    conf = {g: np.zeros((len(vals), k, k), dtype=np.int64) for g, (vals, _) in groups.items()}
    matrix = np.zeros((k, k), dtype=np.int64)
    loss_sum = 0.0
    module.eval()
    with torch.no_grad():
        for i in range(0, idx.size, batch_size):
            b = windows.batch(idx[i : i + batch_size])
            out = module(b["x"], [name], b["scale"])[name]
            target = b["target"][name]
            for m in metrics.values():
                m.update(out, target)
            loss_sum += float(task.loss(out, target).sum())
            pred, true = out.argmax(dim=-1).numpy(), target.numpy()
            np.add.at(matrix, (true, pred), 1)
            for g, (vals, per_window) in groups.items():
                gi = np.searchsorted(vals, per_window[i : i + batch_size])
                np.add.at(conf[g], (gi, true, pred), 1)
    scalars = {m: float(v) for m, v in ((m, v.compute()) for m, v in metrics.items()) if v.numel() == 1}
    summary = class_summary(matrix, classes)
    return {
        **scalars, "cross_entropy": loss_sum / max(idx.size, 1),
        "recall": {c[len("recall/"):]: v for c, v in summary.items() if c.startswith("recall/")},
        "confusion": matrix.tolist(),
        "by": {g: {str(v): {"windows": int(conf[g][j].sum()),
                            **{f"{name}/{key}": val for key, val in class_summary(conf[g][j], classes).items()}}
                   for j, v in enumerate(vals)} for g, (vals, _) in groups.items()},
    }


#: paired differences the per-user report gives (same person, seed and cycles): Model 1 − 2, Model 2 − 3, and what
#: starting from a head trained on other people adds
PAIRED = [("pretrained", "scratch"), ("scratch", "mlp"), ("population_calibrated", "pretrained"),
          ("population_calibrated", "population"), ("joint_head_calibrated", "joint_head"),
          ("joint_head_calibrated", "population_calibrated"), ("joint_head_calibrated", "pretrained")]


def _paired(runs, k: int, a: str, b: str) -> dict[str, Any] | None:
    """Mean ± std of ``a − b`` balanced accuracy over (person, seed) pairs trained on the same cycles."""
    first = {(r["subject"], r["seed"]): r["balanced_accuracy"] for r in runs if r["cycles"] == k and r["model"] == a}
    diffs = [first[(r["subject"], r["seed"])] - r["balanced_accuracy"] for r in runs
             if r["cycles"] == k and r["model"] == b and (r["subject"], r["seed"]) in first]
    if not diffs:
        return None
    mean, std = mean_std(diffs)
    return {"mean": mean, "std": std, "pairs": len(diffs)}


def _per_subject(runs, cycles, models) -> dict[str, Any]:
    """Per-user calibration: each person's mean balanced accuracy over seeds, the mean ± std over people, the
    worst person, per-terrain recall is in the runs; and Model 1 − Model 2 paired on the same cycles."""
    out: dict[str, Any] = {}
    for k in cycles:
        block: dict[str, Any] = {}
        for m in models:
            people = sorted({r["subject"] for r in runs if r["cycles"] == k and r["model"] == m})
            means = {p: mean_std([r["balanced_accuracy"] for r in runs if r["cycles"] == k and r["model"] == m
                                  and r["subject"] == p])[0] for p in people}
            if means:
                mean, std = mean_std(list(means.values()))
                worst = min(means, key=means.get)
                block[m] = {"people": len(means), "balanced_accuracy": {"mean": mean, "std": std},
                            "worst": {"subject": worst, "balanced_accuracy": means[worst]}, "by_subject": means}
        for a, b in PAIRED:
            if {a, b} <= set(block):
                d = _paired(runs, k, a, b)
                if d:
                    block.setdefault("paired", {})[f"{a} - {b}"] = d
                    if (a, b) == ("pretrained", "scratch"):
                        block["model1_minus_model2"] = d
        for m in models:
            if m in block:
                recalls = [r["recall"] for r in runs if r["cycles"] == k and r["model"] == m and r.get("recall")]
                people = sorted({r["subject"] for r in runs if r["cycles"] == k and r["model"] == m})
                if recalls:  # per terrain: each person's mean over seeds, then the mean over people
                    block[m]["recall"] = {c: float(np.mean([np.mean([r["recall"][c] for r in runs if r["cycles"] == k
                                                                      and r["model"] == m and r["subject"] == p])
                                                            for p in people])) for c in recalls[0]}
        out[str(k)] = block
    return out


def _pretrain(config: ExotaskConfig, seed: int, out: Path, exclude: list[str] | None = None) -> Path:
    """A backbone pretrained on ``experiment.pretrain_task`` (one task or several, jointly) from the config's data (its reader options updated with
    ``experiment.pretrain_data_options``), without ``experiment.pretrain_exclude_subjects`` and ``exclude``
    (per-user calibration: the person calibrated)."""
    ckpt = out / "model.ckpt"
    if ckpt.is_file():
        return ckpt
    raw = config.model_dump(mode="json")
    raw["seed"] = seed
    pretrain = config.experiment.pretrain_tasks
    raw["tasks"] = {name: raw["tasks"].get(name, {}) for name in pretrain}
    raw["train"]["epochs"] = config.experiment.pretrain_epochs
    raw["pipeline"]["stride"] = config.experiment.pretrain_stride
    raw["data"]["options"] = {**raw["data"].get("options", {}), **config.experiment.pretrain_data_options}
    raw["split"] = {"kind": "random", "test_fraction": 0.1, "val_fraction": 0.1}
    left_out = set(config.experiment.pretrain_exclude_subjects) | set(exclude or [])
    if left_out:  # pretrain on everyone else, not on the TC subjects
        raw["data"]["subjects"] = None
    raw["data"]["exclude_subjects"] = sorted(set(raw["data"]["exclude_subjects"]) | left_out)
    with quiet_messages():  # per-epoch lines would drown the sweep's own progress
        fit(ExotaskConfig.model_validate(raw), pretrain, out, progress=False)
    return ckpt


def _summarise(runs, cycles, models, task: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in cycles:
        for m in models:
            sel = [r for r in runs if r["cycles"] == k and r["model"] == m]
            if not sel:
                continue
            entry = {"seeds": len(sel)}
            for key in ("accuracy", "balanced_accuracy", "macro_f1", "cross_entropy", "majority_baseline"):
                mean, std = mean_std([r[key] for r in sel])
                entry[key] = {"mean": mean, "std": std}
            spans = sorted({g for r in sel for g in r.get("by_window_span", {})})
            for g in spans:
                vals = [r["by_window_span"][g] for r in sel if g in r.get("by_window_span", {})]
                entry.setdefault("by_window_span", {})[g] = {
                    "windows": float(np.mean([v["windows"] for v in vals])),
                    **{key: dict(zip(("mean", "std"), mean_std([v[f"{task}/{key}"] for v in vals])))
                       for key in ("accuracy", "balanced_accuracy")}}
            out.setdefault(str(k), {})[m] = entry
    return out


def _markdown(results, models, cycles) -> str:
    lines = [f"# Data-efficiency experiment ({results['task']})", "",
             f"Data: {describe_data(results['data'])}.  ",
             f"Protocol: {results['protocol']['description']}.  ",
             f"Backbone for Model 1: {results['pretrained_from']}.", ""]
    for k in cycles:
        block = results["summary"].get(str(k), {})
        lines += [f"## {k} gait cycles per class", "",
                  "| model | accuracy % | balanced accuracy % | macro-F1 % | cross-entropy | seeds |",
                  "|---|---|---|---|---|---|"]
        for m in models:
            if m not in block:
                continue
            e = block[m]
            pct = lambda key: f"{100 * e[key]['mean']:.2f} ± {100 * e[key]['std']:.2f}"  # noqa: E731
            lines.append(f"| {MODEL_TITLES[m]} | {pct('accuracy')} | {pct('balanced_accuracy')} | {pct('macro_f1')} |"
                         f" {e['cross_entropy']['mean']:.4f} ± {e['cross_entropy']['std']:.4f} | {e['seeds']} |")
        if block:
            base = next(iter(block.values()))["majority_baseline"]
            lines += ["", f"Always answering the most frequent test class: {100 * base['mean']:.2f} % accuracy.", ""]
            spans = sorted({g for e in block.values() for g in e.get("by_window_span", {})})
            if spans:
                lines += ["By test window: whole window in one terrain, or spanning a change of terrain or activity"
                          " (balanced accuracy %, mean windows per seed):", "",
                          "| model | " + " | ".join(spans) + " |", "|---|" + "---|" * len(spans)]
                for m in models:
                    if m in block and "by_window_span" in block[m]:
                        w = block[m]["by_window_span"]
                        lines.append(f"| {MODEL_TITLES[m]} | " + " | ".join(
                            f"{100 * w[g]['balanced_accuracy']['mean']:.2f} ± {100 * w[g]['balanced_accuracy']['std']:.2f}"
                            f" ({w[g]['windows']:.0f})" if g in w else "-" for g in spans) + " |")
                lines.append("")
    for k, block in results.get("per_subject", {}).items():
        people = sorted({p for m in models if m in block for p in block[m]["by_subject"]})
        classes = results["class_names"]
        lines += [f"## Per-user calibration, {k} gait cycles per class of each person", "",
                  "Balanced accuracy % per person (mean over seeds), the mean ± std over people, the worst person and"
                  " the recall per class (mean over people):", "",
                  "| model | " + " | ".join(people) + " | mean ± std | worst | " + " | ".join(f"recall {c}" for c in classes)
                  + " |", "|---|" + "---|" * (len(people) + 2 + len(classes))]
        for m in models:
            if m in block:
                e = block[m]
                rec = e.get("recall", {})
                lines.append(f"| {MODEL_TITLES[m]} | " + " | ".join(
                    f"{100 * e['by_subject'][p]:.1f}" if p in e["by_subject"] else "-" for p in people) +
                    f" | {100 * e['balanced_accuracy']['mean']:.1f} ± {100 * e['balanced_accuracy']['std']:.1f} |"
                    f" {e['worst']['subject']} ({100 * e['worst']['balanced_accuracy']:.1f}) | "
                    + " | ".join(f"{100 * rec[c]:.1f}" if c in rec else "-" for c in classes) + " |")
        if block.get("paired"):
            lines += ["", "Paired on the same cycles (balanced accuracy points, mean ± std over (person, seed) pairs):", ""]
            for key, d in block["paired"].items():
                a, b = key.split(" - ")
                lines.append(f"- {SHORT_TITLES.get(a, a)} − {SHORT_TITLES.get(b, b)}: {100 * d['mean']:+.1f} ±"
                             f" {100 * d['std']:.1f} ({d['pairs']} pairs)")
        lines.append("")
    own = results["pretrained_from"].startswith("one gait-phase model per seed")
    per_person = results.get("calibration") == "per_subject"
    lines.append("Mean ± sample standard deviation over seeds; each seed draws its own training cycles"
                 + (" and, for Model 1, pretrains its own gait-phase backbone." if own else
                    "; Model 1 uses each person's backbone (pretrained without them) for every seed." if per_person
                    else "; Model 1 reuses the one backbone named above."))
    return "\n".join(lines) + "\n"


def _figures(out: Path, runs, models, cycles, names, task: str) -> None:
    """Test curves per epoch, Model 1's summed confusion matrix and (several K) the data-efficiency curve; every
    band is ± the sample standard deviation over seeds, as in the tables."""
    k = 5 if 5 in cycles else cycles[0]
    fig, axes = plots.new_figure(11, 4, ncols=2)
    for m in models:
        sel = [r["curve"] for r in runs if r["cycles"] == k and r["model"] == m and r["curve"]]
        if not sel:
            continue
        n = min(len(c) for c in sel)
        for ax, key in zip(axes, ("accuracy", "loss")):
            stats = [mean_std([c[i][key] for c in sel]) for i in range(n)]
            mean, std = np.array([s[0] for s in stats]), np.array([s[1] for s in stats])
            ep = np.arange(1, n + 1)
            ax.plot(ep, mean, marker="o", ms=3, label=MODEL_TITLES[m])
            ax.fill_between(ep, mean - std, mean + std, alpha=0.2)
    axes[0].set_ylabel("test accuracy")
    axes[1].set_ylabel("test cross-entropy")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{task}, {k} gait cycles per class: test curves (mean ± std over seeds)", fontsize=10)
    plots.save(fig, out / f"curves_cycles{k}.png")

    conf = [np.array(r["confusion"]) for r in runs if r["cycles"] == k and r["model"] == "pretrained" and r["confusion"]]
    if conf:
        plots.confusion(sum(conf), names, out / f"confusion_model1_cycles{k}.png",
                        f"Model 1, {k} cycles per class, all seeds")
    if len(cycles) > 1:
        fig, ax = plots.new_figure(7, 4.2)
        for m in models:
            stats = [mean_std([r["accuracy"] for r in runs if r["cycles"] == c and r["model"] == m]) if any(
                r["cycles"] == c and r["model"] == m for r in runs) else (math.nan, math.nan) for c in cycles]
            means, stds = np.array([s[0] for s in stats]), np.array([s[1] for s in stats])
            ax.plot(cycles, 100 * means, marker="o", label=MODEL_TITLES[m])
            ax.fill_between(cycles, 100 * (means - stds), 100 * (means + stds), alpha=0.2)
        ax.set_xscale("log")
        ax.set_xticks(cycles, [str(c) for c in cycles])
        ax.set_xlabel("training gait cycles per class")
        ax.set_ylabel("test accuracy (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("data efficiency (mean ± std over seeds)", fontsize=10)
        plots.save(fig, out / "data_efficiency.png")
