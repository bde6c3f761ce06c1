"""The paper's data-efficiency experiment: terrain from K gait cycles per class, three models.

- Model 1 ``pretrained``: blocks 1–2 of a gait-phase backbone (pretrained once per seed, or a given
  checkpoint), frozen, + the TC head on block 2;
- Model 2 ``scratch``: the same structure (blocks 1–2 + TC head), trained from random weights;
- Model 3 ``mlp``: the TC head alone on the raw 6 × 200 window.

For every seed and K, all models train on the same K-cycle training set and are tested on the same test set.
Each finished (seed, K, model) is stored as it completes, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
from lightning.pytorch.callbacks import Callback
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from . import plots
from .backbone import TABLE1, BackboneSpec
from .checkpoint import instantiate_task, load_model
from .config import ExotaskConfig
from .csvformat import atomic_write_text
from .data import WindowSet
from .errors import ConfigError
from .fewshot import describe_protocol, fewshot_record, fewshot_split
from .module import MultiTaskModule
from .registry import discover
from .runs import Say, describe_data, fit, load_recordings, metrics_by_group, quiet_lightning
from .transfer import KeepFrozenInEval, freeze, train_and_test

TASK = "terrain"
MODEL_TITLES = {
    "pretrained": "Model 1: frozen pretrained blocks 1-2 + TC head",
    "pretrained_bn": "Model 1, BatchNorm statistics adapting to the TC data",
    "finetuned": "pretrained blocks 1-2 fine-tuned with the TC head",
    "scratch": "Model 2: blocks 1-2 + TC head from scratch",
    "mlp": "Model 3: MLP on the raw input",
}


class CurveRecorder(Callback):
    """Test-subset accuracy and loss after every epoch (logged as validation)."""

    def __init__(self):
        self.epochs: list[dict[str, float]] = []

    def on_train_epoch_end(self, trainer, pl_module) -> None:  # runs after the epoch's validation
        m = trainer.callback_metrics
        self.epochs.append({k: float(m[f"val/{TASK}/{k}"]) for k in ("accuracy", "loss") if f"val/{TASK}/{k}" in m})


def _build(model: str, config: ExotaskConfig, pretrained: Path | None, task, attach: str):
    optim = config.train.optim()
    if model in ("pretrained", "pretrained_bn", "finetuned"):
        loaded = load_model(pretrained)
        module = loaded.module.train()  # Lightning keeps module modes; frozen parts go back to eval per batch
        blocks = [] if model == "finetuned" else list(module.backbone.names)
        old = list(module.tasks)
        keep_eval = freeze(module, blocks, model == "pretrained" and config.transfer.bn_fixed, old)
        module.add_task(TASK, task, attach)
        module.optim = optim
        return module, [KeepFrozenInEval(keep_eval)]
    if model == "scratch":
        depth = int(attach.removeprefix("block"))
        spec = BackboneSpec(blocks=list(config.backbone.blocks[:depth]))
        return MultiTaskModule(spec, {TASK: task}, {TASK: attach}, optim=optim), []
    spec = BackboneSpec(blocks=[TABLE1[0]])  # unused by the head, which reads the input itself
    return MultiTaskModule(spec, {TASK: task}, {TASK: "input"}, optim=optim), []


def data_efficiency(config: ExotaskConfig, out: Path, pretrained: Path | None = None, progress: bool = False,
                    say: Say = print) -> dict[str, Any]:
    """Run (or resume) the experiment into ``out``; returns the summary written to ``results.json``."""
    quiet_lightning()
    exp, ts = config.experiment, config.transfer
    registry = discover()
    settings = config.tasks.get(TASK)
    task = instantiate_task(registry, TASK, settings.options if settings else {}, "config")
    attach = settings.attach if settings and settings.attach else registry.task_class(TASK).attach
    if not attach.startswith("block"):
        raise ConfigError(f"tasks.{TASK}.attach must be a backbone block for Models 1-2, got '{attach}'")
    recordings, data_desc = load_recordings(config.data)
    say(f"Data-efficiency experiment on {describe_data(data_desc)}; seeds {exp.seeds}, cycles per class {exp.cycles},"
        f" models {', '.join(exp.models)}")
    out.mkdir(parents=True, exist_ok=True)
    windows = WindowSet(recordings, {TASK: task}, config.pipeline)
    names = list(task.class_names())

    units = [(s, k, m) for s in exp.seeds for k in exp.cycles for m in exp.models]
    needs_pretrain = bool({"pretrained", "pretrained_bn", "finetuned"} & set(exp.models)) and pretrained is None
    total = len(units) + (len(exp.seeds) if needs_pretrain else 0)
    runs: list[dict[str, Any]] = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  disable=not progress, transient=False) as bar:
        job = bar.add_task("data-efficiency", total=total)
        quiet = lambda msg: None  # noqa: E731  (per-epoch lines would drown the sweep's own progress)
        for seed in exp.seeds:
            ckpt = pretrained
            if needs_pretrain:
                ckpt = _pretrain(config, seed, out / "pretrain" / f"seed{seed}", quiet)
                bar.advance(job)
                say(f"[seed {seed}] gait-phase backbone: {ckpt}")
            for k in exp.cycles:
                record = fewshot_record(k, None, ts.piece_seconds, seed, ts.keep_overlap, _contact(config))
                split, _ = fewshot_split(windows, TASK, names, record)
                train_idx, test_idx = windows.windows_of(split.train), windows.windows_of(split.test)
                rng = np.random.default_rng(seed)
                curve_idx = np.sort(rng.choice(test_idx, size=min(exp.curve_windows, test_idx.size), replace=False))
                spans = _span_kind(windows, split.test)
                counts = np.bincount(windows.targets[TASK][windows.ends[split.test]], minlength=len(names))
                majority = float(counts.max() / counts.sum())
                for model in exp.models:
                    path = out / "runs" / f"seed{seed}" / f"cycles{k}" / f"{model}.json"
                    if path.is_file():
                        runs.append(json.loads(path.read_text()))
                        bar.advance(job)
                        continue
                    L.seed_everything(seed, workers=True, verbose=False)
                    module, callbacks = _build(model, config, ckpt, copy.deepcopy(task), attach)
                    curve = CurveRecorder()
                    res = train_and_test(module, windows, train_idx, test_idx, ts.epochs, config.train.batch_size,
                                         seed, None, False, quiet, [*callbacks, curve], curve_idx,
                                         config.train.accelerator)
                    run = {
                        "seed": seed, "cycles": k, "model": model,
                        "accuracy": res[f"test/{TASK}/accuracy"], "balanced_accuracy": res[f"test/{TASK}/balanced_accuracy"],
                        "macro_f1": res[f"test/{TASK}/macro_f1"], "cross_entropy": res[f"test/{TASK}/loss"],
                        "majority_baseline": majority, "train_windows": int(train_idx.size), "test_windows": int(test_idx.size),
                        "curve": curve.epochs, "confusion": module.matrices.get(f"test/{TASK}/confusion"),
                        "by_window_span": metrics_by_group(module, windows, split.test, {"span": spans})["span"],
                    }
                    atomic_write_text(path, json.dumps(run, indent=1) + "\n")
                    runs.append(run)
                    bar.advance(job)
                    say(f"[seed {seed}, {k} cycles] {model}: accuracy {run['accuracy']:.4f}, "
                        f"balanced {run['balanced_accuracy']:.4f}, cross-entropy {run['cross_entropy']:.4f}")
    protocol = fewshot_record(exp.cycles[0], None, ts.piece_seconds, exp.seeds[0], ts.keep_overlap, _contact(config))
    summary = _summarise(runs, exp.cycles, exp.models)
    results = {
        "data": data_desc,
        "protocol": {**protocol, "seed": "per run", "description": describe_protocol(protocol).replace(
            f"(seed {exp.seeds[0]})", f"(seeds {', '.join(map(str, exp.seeds))})")},
        "pretrained_from": str(pretrained) if pretrained else "one gait-phase model per seed (pretrain/seed*/)",
        "class_names": names,
        "summary": summary,
        "runs": runs,
    }
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    atomic_write_text(out / "results.md", _markdown(results, exp.models, exp.cycles))
    _figures(out, runs, exp.models, exp.cycles, names)
    return results


def _span_kind(windows: WindowSet, end_positions: np.ndarray) -> np.ndarray:
    """Per test end: ``one terrain`` when its whole (longest) window lies in one class, else ``terrain change``
    (the window starts in another class or in an unlabelled activity)."""
    target, valid = windows.targets[TASK], windows.valid[TASK]
    ends = windows.ends[np.asarray(end_positions, dtype=np.int64)]
    starts = ends - windows.spans.max(axis=1)[windows.end_recording[end_positions]] + 1
    changes = np.concatenate(([0], np.cumsum((np.diff(target) != 0) | (np.diff(valid.astype(np.int8)) != 0))))
    unlabelled = np.concatenate(([0], np.cumsum(~valid)))
    pure = (changes[ends] == changes[starts]) & (unlabelled[ends + 1] == unlabelled[starts])
    return np.where(pure, "one terrain", "terrain change")


def _contact(config: ExotaskConfig):
    from .events import ContactSettings

    gp = config.tasks.get("gait_phase")
    return ContactSettings.model_validate((gp.options if gp else {}).get("contact", {}))


def _pretrain(config: ExotaskConfig, seed: int, out: Path, say: Say) -> Path:
    ckpt = out / "model.ckpt"
    if ckpt.is_file():
        return ckpt
    raw = config.model_dump(mode="json")
    raw["seed"] = seed
    raw["tasks"] = {"gait_phase": raw["tasks"].get("gait_phase", {})}
    raw["train"]["epochs"] = config.experiment.pretrain_epochs
    raw["pipeline"]["stride"] = config.experiment.pretrain_stride
    raw["split"] = {"kind": "random", "test_fraction": 0.1, "val_fraction": 0.1}
    if config.experiment.pretrain_exclude_subjects:  # pretrain on everyone else, not on the TC subjects
        raw["data"]["subjects"] = None
    raw["data"]["exclude_subjects"] = sorted(set(raw["data"]["exclude_subjects"]) | set(config.experiment.pretrain_exclude_subjects))
    fit(ExotaskConfig.model_validate(raw), ["gait_phase"], out, progress=False, say=say)
    return ckpt


def _mean_std(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def _summarise(runs, cycles, models) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k in cycles:
        for m in models:
            sel = [r for r in runs if r["cycles"] == k and r["model"] == m]
            if not sel:
                continue
            entry = {"seeds": len(sel)}
            for key in ("accuracy", "balanced_accuracy", "macro_f1", "cross_entropy", "majority_baseline"):
                mean, std = _mean_std([r[key] for r in sel])
                entry[key] = {"mean": mean, "std": std}
            spans = sorted({g for r in sel for g in r.get("by_window_span", {})})
            for g in spans:
                vals = [r["by_window_span"][g] for r in sel if g in r.get("by_window_span", {})]
                entry.setdefault("by_window_span", {})[g] = {
                    "windows": float(np.mean([v["windows"] for v in vals])),
                    **{key: dict(zip(("mean", "std"), _mean_std([v[f"{TASK}/{key}"] for v in vals])))
                       for key in ("accuracy", "balanced_accuracy")}}
            out.setdefault(str(k), {})[m] = entry
    return out


def _markdown(results, models, cycles) -> str:
    lines = ["# Data-efficiency experiment (terrain)", "",
             f"Data: {describe_data(results['data'])}.  ",
             f"Protocol: {results['protocol']['description']}.  ",
             f"Backbone for Model 1: {results['pretrained_from']}.", ""]
    for k in cycles:
        block = results["summary"].get(str(k), {})
        lines += [f"## {k} gait cycles per terrain", "",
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
    own = results["pretrained_from"].startswith("one gait-phase model per seed")
    lines.append("Mean ± sample standard deviation over seeds; each seed draws its own training cycles"
                 + (" and, for Model 1, pretrains its own gait-phase backbone." if own else
                    "; Model 1 reuses the one backbone named above."))
    return "\n".join(lines) + "\n"


def _figures(out: Path, runs, models, cycles, names) -> None:
    import matplotlib.pyplot as plt

    k = 5 if 5 in cycles else cycles[0]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for m in models:
        sel = [r["curve"] for r in runs if r["cycles"] == k and r["model"] == m and r["curve"]]
        if not sel:
            continue
        n = min(len(c) for c in sel)
        for ax, key in zip(axes, ("accuracy", "loss")):
            arr = np.array([[c[i][key] for i in range(n)] for c in sel])
            mean, std = arr.mean(axis=0), arr.std(axis=0)
            ep = np.arange(1, n + 1)
            ax.plot(ep, mean, marker="o", ms=3, label=MODEL_TITLES[m])
            ax.fill_between(ep, mean - std, mean + std, alpha=0.2)
    axes[0].set_ylabel("test accuracy")
    axes[1].set_ylabel("test cross-entropy")
    for ax in axes:
        ax.set_xlabel("epoch")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"terrain, {k} gait cycles per class: test curves (mean ± std over seeds)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / f"curves_cycles{k}.png", dpi=110)
    plt.close(fig)

    conf = [np.array(r["confusion"]) for r in runs if r["cycles"] == k and r["model"] == "pretrained" and r["confusion"]]
    if conf:
        plots.confusion(sum(conf), names, out / f"confusion_model1_cycles{k}.png",
                        f"Model 1, {k} cycles per class, all seeds")
    if len(cycles) > 1:
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for m in models:
            means, stds = [], []
            for c in cycles:
                vals = [r["accuracy"] for r in runs if r["cycles"] == c and r["model"] == m]
                means.append(np.mean(vals) if vals else math.nan)
                stds.append(np.std(vals) if vals else math.nan)
            means, stds = np.array(means), np.array(stds)
            ax.plot(cycles, 100 * means, marker="o", label=MODEL_TITLES[m])
            ax.fill_between(cycles, 100 * (means - stds), 100 * (means + stds), alpha=0.2)
        ax.set_xscale("log")
        ax.set_xticks(cycles, [str(c) for c in cycles])
        ax.set_xlabel("training gait cycles per terrain")
        ax.set_ylabel("test accuracy (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("data efficiency (mean ± std over seeds)", fontsize=10)
        fig.tight_layout()
        fig.savefig(out / "data_efficiency.png", dpi=110)
        plt.close(fig)


def gait_phase(config: ExotaskConfig, out: Path, splits: list[str], seeds: list[int], folds: int,
               say: Say = print) -> dict[str, Any]:
    """Gait-phase RMSE over seeds for each split kind: ``random`` (the paper's 9:1 over windows), ``recording``
    and ``subject`` (leave-subjects-out: seed i tests fold i mod ``folds`` of a fixed partition of the
    subjects). Every run is a full ``fit`` run folder under ``out/<split>/seed<i>``; finished runs are reused."""
    quiet_lightning()
    out.mkdir(parents=True, exist_ok=True)
    runs: list[dict[str, Any]] = []
    for kind in splits:
        for i, seed in enumerate(seeds):
            run_dir = out / kind / f"seed{seed}"
            if not (run_dir / "metrics.json").is_file():
                raw = config.model_dump(mode="json")
                raw["seed"] = seed
                raw["split"]["kind"] = kind
                raw["split"]["folds"] = folds if kind != "random" else None
                raw["split"]["fold"] = i % folds if kind != "random" else 0
                if run_dir.exists():  # an interrupted run leaves no metrics: start it again
                    import shutil

                    shutil.rmtree(run_dir)
                fit(ExotaskConfig.model_validate(raw), ["gait_phase"], run_dir, say=lambda m: None)
            m = json.loads((run_dir / "metrics.json").read_text())
            row = {"split": kind, "seed": seed, "rmse": m["test"]["gait_phase/rmse"],
                   "by_terrain": {t: v.get("gait_phase/rmse") for t, v in m.get("test_by_terrain", {}).items()},
                   "by_side": {t: v.get("gait_phase/rmse") for t, v in m.get("test_by_side", {}).items()},
                   "test_subjects": m.get("test_subjects", []), "test_windows": m["windows"]["test"]}
            runs.append(row)
            say(f"[{kind}, seed {seed}] test RMSE {row['rmse']:.3f} % (test subjects {', '.join(row['test_subjects'])})")
    terrains = sorted({t for r in runs for t in r["by_terrain"]})
    sides = sorted({t for r in runs for t in r.get("by_side", {})})
    summary: dict[str, Any] = {}
    for kind in splits:
        sel = [r for r in runs if r["split"] == kind]
        mean, std = _mean_std([r["rmse"] for r in sel])
        entry = {"rmse": {"mean": mean, "std": std}, "runs": len(sel), "by_terrain": {}, "by_side": {}}
        for group, values in (("by_terrain", terrains), ("by_side", sides)):
            for t in values:
                vals = [r[group][t] for r in sel if r.get(group, {}).get(t) is not None]
                if vals:
                    tm, ts = _mean_std(vals)
                    entry[group][t] = {"mean": tm, "std": ts}
        summary[kind] = entry
    results = {"summary": summary, "runs": runs, "folds": folds, "seeds": seeds,
               "pipeline": config.pipeline.model_dump(mode="json"), "epochs": config.train.epochs}
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    lines = ["# Gait phase: test RMSE (% of the gait cycle, circular)", "",
             f"{len(seeds)} runs per split (seeds {', '.join(map(str, seeds))}); {config.train.epochs} epochs; a window"
             f" every {config.pipeline.stride} samples; subject and recording splits test fold (run mod {folds}) of"
             f" {folds}.", "",
             "| split | all terrains | " + " | ".join(terrains + [f"{s} leg" for s in sides]) + " |",
             "|---|---|" + "---|" * (len(terrains) + len(sides))]
    for kind, e in summary.items():
        cells = [f"{e[g][t]['mean']:.2f} ± {e[g][t]['std']:.2f}" if t in e[g] else "-"
                 for g, values in (("by_terrain", terrains), ("by_side", sides)) for t in values]
        lines.append(f"| {kind} | {e['rmse']['mean']:.2f} ± {e['rmse']['std']:.2f} | " + " | ".join(cells) + " |")
    atomic_write_text(out / "results.md", "\n".join(lines) + "\n")
    return results
