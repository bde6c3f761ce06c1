"""What the data-efficiency experiment reports from its runs: the statistics (mean ± sample standard deviation
over seeds and people, paired differences on the same cycles), ``results.md`` and the figures."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..workflows import plots
from ..workflows.recordings import describe_data
from .models import MODELS


def mean_std(values: Sequence[float]) -> tuple[float, float]:
    """Mean and *sample* standard deviation (ddof 1; 0 for a single value), as every table and band reports."""
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def title(model: str) -> str:
    """A model's row name in tables and figures."""
    return MODELS[model].title


def short(model: str) -> str:
    """A model's short name in paired differences."""
    return MODELS[model].short if model in MODELS else model


#: the closing sentence of results.md, by how Model 1's backbones were made (``results["backbones"]``)
CLOSING = {"per_seed": " and, for Model 1, pretrains its own gait-phase backbone.",
           "per_person": "; Model 1 uses each person's backbone (pretrained without them) for every seed.",
           "given": "; Model 1 reuses the one backbone named above."}


#: paired differences the per-user report gives (same person, seed and cycles): Model 1 − 2, Model 2 − 3, and what
#: starting from a head trained on other people adds
PAIRED = [("pretrained", "scratch"), ("scratch", "mlp"), ("population_calibrated", "pretrained"),
          ("population_calibrated", "population"), ("joint_head_calibrated", "joint_head"),
          ("joint_head_calibrated", "population_calibrated"), ("joint_head_calibrated", "pretrained")]


def paired(runs, k: int, a: str, b: str) -> dict[str, Any] | None:
    """Mean ± std of ``a − b`` balanced accuracy over (person, seed) pairs trained on the same cycles."""
    first = {(r["subject"], r["seed"]): r["balanced_accuracy"] for r in runs if r["cycles"] == k and r["model"] == a}
    diffs = [first[(r["subject"], r["seed"])] - r["balanced_accuracy"] for r in runs
             if r["cycles"] == k and r["model"] == b and (r["subject"], r["seed"]) in first]
    if not diffs:
        return None
    mean, std = mean_std(diffs)
    return {"mean": mean, "std": std, "pairs": len(diffs)}


def per_subject(runs, cycles, models) -> dict[str, Any]:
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
                d = paired(runs, k, a, b)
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


def summarise(runs, cycles, models, task: str) -> dict[str, Any]:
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


def markdown(results, models, cycles) -> str:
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
            pct = lambda key: f"{100 * e[key]['mean']:.2f} ± {100 * e[key]['std']:.2f}"  # noqa: E731, B023 (used at once)
            lines.append(f"| {title(m)} | {pct('accuracy')} | {pct('balanced_accuracy')} | {pct('macro_f1')} |"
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
                        lines.append(f"| {title(m)} | " + " | ".join(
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
                lines.append(f"| {title(m)} | " + " | ".join(
                    f"{100 * e['by_subject'][p]:.1f}" if p in e["by_subject"] else "-" for p in people) +
                    f" | {100 * e['balanced_accuracy']['mean']:.1f} ± {100 * e['balanced_accuracy']['std']:.1f} |"
                    f" {e['worst']['subject']} ({100 * e['worst']['balanced_accuracy']:.1f}) | "
                    + " | ".join(f"{100 * rec[c]:.1f}" if c in rec else "-" for c in classes) + " |")
        if block.get("paired"):
            lines += ["", "Paired on the same cycles (balanced accuracy points, mean ± std over (person, seed) pairs):", ""]
            for key, d in block["paired"].items():
                a, b = key.split(" - ")
                lines.append(f"- {short(a)} − {short(b)}: {100 * d['mean']:+.1f} ±"
                             f" {100 * d['std']:.1f} ({d['pairs']} pairs)")
        lines.append("")
    lines.append("Mean ± sample standard deviation over seeds; each seed draws its own training cycles"
                 + CLOSING[results["backbones"]])
    return "\n".join(lines) + "\n"


def figures(out: Path, results: dict[str, Any], models: list[str], cycles: list[int]) -> None:
    """Test curves per epoch, Model 1's summed confusion matrix and (several K) the data-efficiency curve; every
    band is ± the sample standard deviation over seeds, as in the tables."""
    runs, names, task = results["runs"], results["class_names"], results["task"]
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
            ax.plot(ep, mean, marker="o", ms=3, label=title(m))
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
            ax.plot(cycles, 100 * means, marker="o", label=title(m))
            ax.fill_between(cycles, 100 * (means - stds), 100 * (means + stds), alpha=0.2)
        ax.set_xscale("log")
        ax.set_xticks(cycles, [str(c) for c in cycles])
        ax.set_xlabel("training gait cycles per class")
        ax.set_ylabel("test accuracy (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        ax.set_title("data efficiency (mean ± std over seeds)", fontsize=10)
        plots.save(fig, out / "data_efficiency.png")
