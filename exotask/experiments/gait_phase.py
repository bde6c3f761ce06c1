"""Gait phase over splits: test RMSE over seeds for a random split (the paper's 9:1 over windows), by
recording and by subject (leave-subjects-out folds), per terrain and per leg. Needs the ``gait_phase`` plugin."""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path
from typing import Any

from ..config import ExotaskConfig, parse_config
from ..contracts.registry import discover_tasks
from ..fileio import atomic_write_text
from ..workflows.fit import fit
from ..workflows.tasks import require_tasks
from ..workflows.trainer import quiet_lightning, quiet_messages
from .report import mean_std

log = logging.getLogger(__name__)

#: the task plugin this experiment studies, and its headline metric
TASK = "gait_phase"
METRIC = "gait_phase/rmse"


def gait_phase(config: ExotaskConfig, out: Path, splits: list[str], seeds: list[int], folds: int,
               fold: int | None = None) -> dict[str, Any]:
    """Gait-phase RMSE over seeds for each split kind: ``random`` (the paper's 9:1 over windows), ``recording``
    and ``subject`` (leave-subjects-out: seed i tests fold i mod ``folds`` of a fixed partition of the
    subjects, or fold ``fold`` for every seed). Every run is a full ``fit`` run folder under
    ``out/<split>/seed<i>``; finished runs are reused."""
    require_tasks([TASK], discover_tasks(), "the gait-phase experiment")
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
                raw["split"]["fold"] = (i % folds if fold is None else fold) if kind != "random" else 0
                if run_dir.exists():  # an interrupted run leaves no metrics: start it again
                    shutil.rmtree(run_dir)
                with quiet_lightning(), quiet_messages():
                    fit(parse_config(raw, config.source), [TASK], run_dir)
            m = json.loads((run_dir / "metrics.json").read_text())
            row = {"split": kind, "seed": seed, "rmse": m["test"][METRIC],
                   "by_terrain": {t: v.get(METRIC) for t, v in m.get("test_by_terrain", {}).items()},
                   "by_side": {t: v.get(METRIC) for t, v in m.get("test_by_side", {}).items()},
                   "test_subjects": m.get("test_subjects", []), "test_windows": m["windows"]["test"]}
            runs.append(row)
            log.info(f"[{kind}, seed {seed}] test RMSE {row['rmse']:.3f} % (test subjects {', '.join(row['test_subjects'])})")
    terrains = sorted({t for r in runs for t in r["by_terrain"]})
    sides = sorted({t for r in runs for t in r.get("by_side", {})})
    summary: dict[str, Any] = {}
    for kind in splits:
        sel = [r for r in runs if r["split"] == kind]
        mean, std = mean_std([r["rmse"] for r in sel])
        entry = {"rmse": {"mean": mean, "std": std}, "runs": len(sel), "by_terrain": {}, "by_side": {}}
        for group, values in (("by_terrain", terrains), ("by_side", sides)):
            for t in values:
                vals = [r[group][t] for r in sel if r.get(group, {}).get(t) is not None]
                if vals:
                    tm, ts = mean_std(vals)
                    entry[group][t] = {"mean": tm, "std": ts}
        summary[kind] = entry
    results = {"summary": summary, "runs": runs, "folds": folds, "fold": fold, "seeds": seeds,
               "pipeline": config.pipeline.model_dump(mode="json"), "epochs": config.train.epochs}
    atomic_write_text(out / "results.json", json.dumps(results, indent=1) + "\n")
    lines = ["# Gait phase: test RMSE (% of the gait cycle, circular)", "",
             f"{len(seeds)} runs per split (seeds {', '.join(map(str, seeds))}); {config.train.epochs} epochs; a window"
             f" every {config.pipeline.stride} samples; subject and recording splits test fold"
             f" {'(run mod ' + str(folds) + ')' if fold is None else fold} of {folds}.", "",
             "| split | all terrains | " + " | ".join(terrains + [f"{s} leg" for s in sides]) + " |",
             "|---|---|" + "---|" * (len(terrains) + len(sides))]
    for kind, e in summary.items():
        cells = [f"{e[g][t]['mean']:.2f} ± {e[g][t]['std']:.2f}" if t in e[g] else "-"
                 for g, values in (("by_terrain", terrains), ("by_side", sides)) for t in values]
        lines.append(f"| {kind} | {e['rmse']['mean']:.2f} ± {e['rmse']['std']:.2f} | " + " | ".join(cells) + " |")
    lines += ["", "Per run (the people each run tests, its RMSE and its RMSE per terrain):", "",
              "| split | seed | test subjects | test windows | RMSE | " + " | ".join(terrains) + " |",
              "|---|---|---|---|---|" + "---|" * len(terrains)]
    for r in runs:
        cells = [f"{r['by_terrain'][t]:.2f}" if r["by_terrain"].get(t) is not None else "-" for t in terrains]
        lines.append(f"| {r['split']} | {r['seed']} | {', '.join(r['test_subjects']) or '-'} | {r['test_windows']} |"
                     f" {r['rmse']:.2f} | " + " | ".join(cells) + " |")
    atomic_write_text(out / "results.md", "\n".join(lines) + "\n")
    return results
