"""Terrain for a new user: what limits per-user calibration, one change at a time, over every person.

    python bench/bench_terrain_calibration.py [--variants paper,lr,...] [--seeds 0,1,2,3,4] [--write FILE]

Each variant is ``results/hugadb-tc-calibration/config.yaml`` with a few settings changed, run by the data-efficiency
experiment itself (``exotask.experiments.data_efficiency``: per-user calibration, leave-one-fold-out backbones
shared in ``experiment.pretrain_dir``), Model 1 only, K = 5 gait cycles per terrain of each person, and tested on
every other terrain-labelled window of that person at the deployed window length (1.6 s), minus the windows
that overlap a training cycle. Finished runs are kept under ``--out``, so the script resumes. The table gives
balanced accuracy as mean ± std over the people (each person: the mean over seeds), the worst person, and the
mean recall per terrain.
"""

from __future__ import annotations

import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.config import load_config, merge_settings, parse_config  # noqa: E402
from exotask.experiments.data_efficiency import calibration_folds, data_efficiency  # noqa: E402
from exotask.experiments.settings import experiment_settings  # noqa: E402

BASE = Path(__file__).resolve().parents[1] / "results" / "hugadb-tc-calibration" / "config.yaml"
SHORT = {"population": "no calibration", "population_calibrated": "then calibrated on the person's cycles"}
BEST = {"transfer": {"head": {"lr": 1e-3, "epochs": 40}}, "pipeline": {"stride": 1}}

VARIANTS: dict[str, tuple[str, dict]] = {
    "paper": ("paper's head training: lr 1e-4, 10 epochs, a window every 4th sample, block 2",
              {"transfer": {"head": {"lr": 1e-4, "epochs": 10}}, "pipeline": {"stride": 4},
               "tasks": {"terrain": {"attach": "block2"}}}),
    "lr": ("lr 1e-3 (10 epochs, every 4th sample, block 2)",
           {"transfer": {"head": {"lr": 1e-3, "epochs": 10}}, "pipeline": {"stride": 4},
            "tasks": {"terrain": {"attach": "block2"}}}),
    "epochs": ("lr 1e-3, 40 epochs (every 4th sample, block 2)",
               {"transfer": {"head": {"lr": 1e-3, "epochs": 40}}, "pipeline": {"stride": 4},
                "tasks": {"terrain": {"attach": "block2"}}}),
    **{f"block{b}": (f"lr 1e-3, 40 epochs, a window at every sample, block {b}",
                     merge_settings(BEST, {"tasks": {"terrain": {"attach": f"block{b}"}}})) for b in range(1, 10)},
    "scale": ("block 9 + the window's per-channel min and max at the head (window_scale)",
              merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9", "window_scale": True}}})),
    "one_class": ("block 9, training windows only those lying wholly in one terrain",
                  merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9"}}, "transfer": {"shots": {"windows": "one_class"}}})),
    "population": ("head from the other people's windows, block 9",
                   merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9"}},
                                         "experiment": {"models": ["population", "population_calibrated"]}})),
    **{f"population_block{b}": (f"head from the other people's windows, block {b}",
                                merge_settings(BEST, {"tasks": {"terrain": {"attach": f"block{b}"}},
                                                      "experiment": {"models": ["population", "population_calibrated"]}}))
       for b in range(1, 9)},  # block 9: the variant "population"
    "population_gentle": ("head from the other people's windows, block 9, lr 1e-4 when calibrating",
                          merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9"}}, "transfer": {"head": {"lr": 1e-4}},
                                                "experiment": {"models": ["population_calibrated"]}})),
    "population_scale": ("head from the other people's windows, block 9, window_scale",
                         merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9", "window_scale": True}},
                                               "experiment": {"models": ["population", "population_calibrated"]}})),
    "held_back": ("block 4, epochs chosen on one held-back calibration cycle per terrain (up to 40), then all 5 train",
                  merge_settings(BEST, {"tasks": {"terrain": {"attach": "block4"}}, "transfer": {"shots": {"held_back": 1}}})),
    "population_held_back": ("head from the other people's windows, block 4, epochs chosen on one held-back"
                             " calibration cycle per terrain (up to 40)",
                             merge_settings(BEST, {"tasks": {"terrain": {"attach": "block4"}},
                                                   "transfer": {"shots": {"held_back": 1}},
                                                   "experiment": {"models": ["population_calibrated"]}})),
    "scale_one_class": ("block 9, window_scale, one-terrain training windows",
                        merge_settings(BEST, {"tasks": {"terrain": {"attach": "block9", "window_scale": True}},
                                              "transfer": {"shots": {"windows": "one_class"}}})),
}

#: variants that calibrate another variant's population heads (the same heads; only the calibration differs)
REUSES = {"population_gentle": "population", "population_held_back": "population_block4"}


def variant_config(name: str, seeds: list[int], data: Path | None):
    raw = load_config(BASE).model_dump(mode="json")
    over = merge_settings({"experiment": {"models": ["pretrained"], "cycles": [5], "seeds": seeds,
                                          "test_lengths": "deployed", "curve_windows": 100}}, VARIANTS[name][1])
    if data is not None:
        over = merge_settings(over, {"data": {"path": str(data)}})
    merged = merge_settings(raw, over)
    merged["experiment"]["models_at"] = {}  # every model of a variant runs at its one K
    return parse_config(merged, f"{BASE} + variant {name}")


def summarise(res: dict, model: str) -> dict:
    runs = [r for r in res["runs"] if r["model"] == model]
    people = sorted({r["subject"] for r in runs})
    per = {p: np.mean([r["balanced_accuracy"] for r in runs if r["subject"] == p]) for p in people}
    vals = np.array(list(per.values()))
    worst = min(per, key=per.get)
    recall = {c: np.mean([np.mean([r["recall"][c] for r in runs if r["subject"] == p]) for p in people])
              for c in res["class_names"]}
    span = {g: np.mean([np.mean([r["by_window_span"][g]["terrain/balanced_accuracy"] for r in runs
                                 if r["subject"] == p and g in r["by_window_span"]]) for p in people])
            for g in ("one terrain", "terrain change")}
    return {"mean": vals.mean(), "std": vals.std(ddof=1) if vals.size > 1 else 0.0, "worst": (worst, per[worst]),
            "accuracy": np.mean([np.mean([r["accuracy"] for r in runs if r["subject"] == p]) for p in people]),
            "macro_f1": np.mean([np.mean([r["macro_f1"] for r in runs if r["subject"] == p]) for p in people]),
            "recall": recall, "span": span, "people": len(people), "runs": len(runs), "per": per}


def nested_choice(rows, folds: list[list[str]]) -> tuple[float, list[str]]:
    """Choosing the setting by cross-validation over people: for each fold, the row with the best mean balanced
    accuracy over the *other* folds' people, scored on the fold's people. Returns the mean over people of those
    held-out scores and the row chosen for each fold."""
    scores, chosen = [], []
    for fold in folds:
        def outside(s):
            return np.mean([v for p, v in s["per"].items() if p not in fold])  # noqa: B023 (used in this iteration)
        title, s, _ = max(rows, key=lambda row: outside(row[1]))
        chosen.append(title)
        scores += [s["per"][p] for p in fold if p in s["per"]]
    return float(np.mean(scores)), chosen


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", default=",".join(VARIANTS), help=f"comma-separated, from {', '.join(VARIANTS)}")
    ap.add_argument("--seeds", default="0,1,2,3,4")
    ap.add_argument("--data", type=Path, default=None, help="the HuGaDB folder (default: the config's)")
    ap.add_argument("--out", type=Path, default=Path("results/hugadb-tc-calibration-variants"))
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--table-only", action="store_true", help="only tabulate the variants' finished results.json")
    args = ap.parse_args()
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        raise SystemExit(f"unknown variant {unknown[0]}; choose from {', '.join(VARIANTS)}")
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    for name in names:
        cfg = variant_config(name, seeds, args.data)
        if not Path(cfg.data.path).is_dir():
            raise SystemExit(f"HuGaDB not found at {cfg.data.path}; pass --data")
        start = time.perf_counter()
        if args.table_only:
            path = args.out / name / "results.json"
            if not path.is_file():
                raise SystemExit(f"{path} is missing: run the variant first")
            res = json.loads(path.read_text())
            for model in experiment_settings(cfg).models:
                title = VARIANTS[name][0] if model == "pretrained" else f"{VARIANTS[name][0]}: {SHORT[model]}"
                rows.append((title, summarise(res, model), 0.0))
            continue
        if name in REUSES:  # the same population heads; only the calibration differs
            source = args.out / REUSES[name] / "population"
            if not source.is_dir():
                raise SystemExit(f"run the variant '{REUSES[name]}' first: {name} calibrates its heads")
            shutil.copytree(source, args.out / name / "population", dirs_exist_ok=True)
        res = data_efficiency(cfg, args.out / name)
        for model in experiment_settings(cfg).models:
            s = summarise(res, model)
            title = VARIANTS[name][0] if model == "pretrained" else f"{VARIANTS[name][0]}: {SHORT[model]}"
            rows.append((title, s, time.perf_counter() - start))
            print(f"{name} {model}: {100 * s['mean']:.1f} ± {100 * s['std']:.1f} (worst {s['worst'][0]}"
                  f" {100 * s['worst'][1]:.1f}) {time.perf_counter() - start:.0f} s", flush=True)
    classes = list(rows[0][1]["recall"]) if rows else []
    lines = [f"Command: `{command()}`. Per-user calibration, Model 1 unless named, K = 5 gait cycles per terrain of each person"
             f" (seeds {args.seeds}); balanced accuracy % as mean ± std over people, each person the mean over seeds;"
             " recall per terrain and the balanced accuracy on windows lying in one terrain / spanning a change are"
             " means over people.", "",
             "| variant | balanced accuracy % | worst person | accuracy % | macro-F1 % | "
             + " | ".join(f"recall {c} %" for c in classes) + " | one terrain / change, balanced % |",
             "|---|---|---|---|---|" + "---|" * len(classes) + "---|"]
    for title, s, _ in rows:
        lines.append(f"| {title} | {100 * s['mean']:.1f} ± {100 * s['std']:.1f} | {s['worst'][0]}"
                     f" ({100 * s['worst'][1]:.1f}) | {100 * s['accuracy']:.1f} | {100 * s['macro_f1']:.1f} | "
                     + " | ".join(f"{100 * s['recall'][c]:.1f}" for c in classes)
                     + f" | {100 * s['span']['one terrain']:.1f} / {100 * s['span']['terrain change']:.1f} |")
    if len(rows) > 1:
        cfg = variant_config(names[0], seeds, args.data)
        exp = experiment_settings(cfg)
        folds = calibration_folds(exp.calibration_subjects, exp.calibration_folds)
        score, chosen = nested_choice(rows, folds)
        lines += ["", f"Choosing the row by cross-validation over people (for each fold of people, the row best on"
                  f" the other folds, scored on that fold): **{100 * score:.1f} %** balanced accuracy over people; rows"
                  " chosen: " + "; ".join(f"{'+'.join(f)}: {c}" for f, c in zip(folds, chosen)) + "."]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
