"""Three tasks on one backbone: gait phase, terrain and activity each trained alone, and jointly under
each loss weighting, on the same data; then activity by transfer from the gait-phase backbone.

    python bench/bench_joint.py [--splits subject,random] [--weightings sum,uncertainty,dwa] [--epochs 6]
        [--stride 32] [--fit-seeds 0,1] [--random-fit-seeds 0] [--seconds 5,10,30] [--seeds 0,1,2] [--runs runs/bench-joint] [--write FILE]

Needs ``pip install -e contrib/exotask-har``. Every fit is ``configs/hugadb_joint.yaml`` with ``--epochs`` and
``--stride``, keeping the last epoch (``train.checkpoint: last``: the one validation person of the split is too
few to choose epochs by, and the strategies are compared on what their training made), once per ``--fit-seeds``
(initialisation and window draws; the split is the same for every seed) (the data: HuGaDB walking, various, running, standing and sitting files, left leg, thigh-only
recordings kept for terrain and activity). Splits: ``subject`` holds the config's test people (07, 09, 13, 17;
03 validates) out of every fit; ``random`` draws 10 % of each fit's own labelled window ends (seed 0) as test
and 10 % of the rest for validation, so the alone and joint fits test on windows drawn alike from the same
recordings, not on identical windows (a task trained alone has windows only where it has labels).
Activity alone and the joint fits draw training windows balanced over the activities (``train.balance``); gait
phase and terrain alone draw uniformly. Transfer: the activity head on the frozen backbone of the gait-phase-alone
fit of the subject split, trained on S seconds per activity of the test people (1-s stretches, ``--seeds``), tested
on the rest of their windows (a window every 4 samples, minus those overlapping a training stretch). Run folders are kept under ``--runs`` and
reused, so a rerun resumes.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, hugadb_arguments  # noqa: E402

from exotask.config import load_config, parse_config  # noqa: E402
from exotask.errors import DataError  # noqa: E402
from exotask.workflows.fit import fit  # noqa: E402
from exotask.workflows.reports import class_summary  # noqa: E402
from exotask.workflows.trainer import quiet_lightning  # noqa: E402
from exotask.workflows.transfer import transfer  # noqa: E402

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hugadb_joint.yaml"
TASKS = ["gait_phase", "terrain", "activity"]
HEADLINE = {"gait_phase": ("gait_phase/rmse", "gait-phase RMSE %"),
            "terrain": ("terrain/balanced_accuracy", "terrain balanced acc. %"),
            "activity": ("activity/balanced_accuracy", "activity balanced acc. %")}


def _config(args, split: str, tasks: list[str], weighting: str, seed: int) -> dict:
    raw = load_config(CONFIG).model_dump(mode="json")
    raw["data"]["path"] = str(args.data)
    raw["tasks"] = {t: raw["tasks"][t] for t in tasks}
    raw["pipeline"]["stride"] = args.stride
    raw["train"]["epochs"] = args.epochs
    raw["train"]["weighting"] = {"name": weighting, "options": {}}
    raw["train"]["balance"] = "activity" if "activity" in tasks else None
    raw["train"]["checkpoint"] = "last"
    raw["seed"] = seed
    if split == "random":
        raw["split"] = {"kind": "random", "test_fraction": 0.1, "val_fraction": 0.1}
    return raw


def _run(args, name: str, raw: dict, tasks: list[str]) -> dict:
    out = args.runs / name
    if not (out / "metrics.json").is_file():
        start = time.perf_counter()
        with quiet_lightning():
            fit(parse_config(raw, f"{CONFIG} ({name})"), tasks, out)
        (out / "seconds.txt").write_text(f"{time.perf_counter() - start:.0f}\n")
        print(f"{name}: {time.perf_counter() - start:.0f} s", flush=True)
    metrics = json.loads((out / "metrics.json").read_text())
    metrics["seconds"] = float((out / "seconds.txt").read_text()) if (out / "seconds.txt").is_file() else None
    return metrics


def _values(runs: list[dict], key) -> list[float]:
    out = []
    for m in runs:
        v = key(m) if callable(key) else m["test"].get(key)
        if v is not None:
            out.append(v)
    return out


def _cell(runs: list[dict], key, percent: bool = True) -> str:
    """Mean ± std over the fit seeds (the value alone for one seed); percentages with 1 decimal, RMSE with 2."""
    v = np.array(_values(runs, key), dtype=float) * (100 if percent else 1)
    if v.size == 0:
        return "–"
    d = 1 if percent else 2
    return f"{v.mean():.{d}f}" + (f" ± {v.std():.{d}f}" if v.size > 1 else "")


def _descent(m: dict):
    return m.get("test_by_terrain", {}).get("stair_descent", {}).get("gait_phase/rmse")


def main() -> None:
    import argparse

    extra = argparse.ArgumentParser(add_help=False)
    extra.add_argument("--splits", default="subject,random")
    extra.add_argument("--weightings", default="sum,uncertainty,dwa")
    extra.add_argument("--epochs", type=int, default=6)
    extra.add_argument("--fit-seeds", default="0,1")
    extra.add_argument("--random-fit-seeds", default=None, help="fit seeds of the random split (default: --fit-seeds)")
    extra.add_argument("--stride", type=int, default=32)
    extra.add_argument("--seconds", default="5,10,30")
    extra.add_argument("--seeds", default="0,1,2")
    extra.add_argument("--runs", type=Path, default=Path("runs/bench-joint"))
    mine, rest = extra.parse_known_args()
    sys.argv = [sys.argv[0], *rest]
    args = hugadb_arguments(__doc__)
    for k, v in vars(mine).items():
        setattr(args, k, v)
    started = time.perf_counter()
    splits = args.splits.split(",")
    weightings = args.weightings.split(",")
    classes = load_config(CONFIG).tasks["activity"].options["classes"]
    lines = [f"# Three tasks on one backbone: alone and joint (`{command()}`)", "",
             f"configs/hugadb_joint.yaml with {args.epochs} epochs, a window every {args.stride} samples, the last epoch kept;"
             " test figures.", ""]
    results: dict = {}
    subject_seeds = [int(x) for x in args.fit_seeds.split(",")]
    random_seeds = [int(x) for x in (args.random_fit_seeds or args.fit_seeds).split(",")]
    for split in splits:
        fit_seeds = random_seeds if split == "random" else subject_seeds
        rows = []
        for task in TASKS:
            rows.append((f"{task} alone", [_run(args, f"{split}-alone-{task}-seed{s}",
                                                _config(args, split, [task], "sum", s), [task]) for s in fit_seeds]))
        for w in weightings:
            rows.append((f"joint, {w}", [_run(args, f"{split}-joint-{w}-seed{s}", _config(args, split, TASKS, w, s), TASKS)
                                         for s in fit_seeds]))
        results[split] = rows
        people = rows[-1][1][0].get("test_subjects", [])
        where = (f"test people {', '.join(people)} (never trained on)" if split == "subject"
                 else "10 % of each fit's window ends at random")
        lines += [f"## Split by {split}: {where}", "",
                  f"Mean ± std over fit seeds {', '.join(map(str, fit_seeds))}.", "",
                  "| model | gait-phase RMSE % | of it, stair descent | terrain balanced acc. % | activity balanced acc. % |"
                  " activity macro-F1 % | time per fit |", "|---|---|---|---|---|---|---|"]
        for label, runs in rows:
            secs = [m["seconds"] for m in runs if m.get("seconds")]
            t = f"{np.mean(secs) / 60:.1f} min" if secs else "–"
            lines.append(f"| {label} | {_cell(runs, 'gait_phase/rmse', False)} | {_cell(runs, _descent, False)}"
                         f" | {_cell(runs, 'terrain/balanced_accuracy')} | {_cell(runs, 'activity/balanced_accuracy')}"
                         f" | {_cell(runs, 'activity/macro_f1')} | {t} |")
        counts = rows[-1][1][0].get("labels", {})
        if counts:
            lines += ["", "Labelled samples per task (joint fits): " + "; ".join(
                f"{t} {c['samples']:,} of {c['of_samples']:,} (train/val/test window ends {c['train_ends']:,} /"
                f" {c['val_ends']:,} / {c['test_ends']:,})" for t, c in counts.items())]
        lines.append("")
    fit_seeds = subject_seeds
    if "subject" in results:
        lines += [f"## Activity recall per class on unseen people (split by subject, fit seed {fit_seeds[0]})", "",
                  "| model | " + " | ".join(classes) + " |", "|---|" + "---|" * len(classes)]
        for label, runs in results["subject"]:
            m = runs[0]
            if "activity/confusion" in m.get("matrices", {}):
                r = class_summary(np.array(m["matrices"]["activity/confusion"]), classes)  # recall/<class>, present ones
                lines.append(f"| {label} | " + " | ".join(f"{100 * r[f'recall/{c}']:.0f}" if f"recall/{c}" in r else "–"
                                                          for c in classes) + " |")
        lines.append("")
        backbone = args.runs / f"subject-alone-gait_phase-seed{fit_seeds[0]}" / "model.ckpt"
        test_people = load_config(CONFIG).split.test_subjects
        lines += [f"## Activity by transfer from the gait-phase backbone ({backbone}, frozen)", "",
                  f"S seconds per activity of the test people {', '.join(test_people)} train the activity head;"
                  " the rest of their windows test. Balanced accuracy %, mean ± std over seeds.", "",
                  "| S | balanced acc. % | macro-F1 % | seeds | activities with less than S s (not trained or tested) |",
                  "|---|---|---|---|---|"]
        dropped: list[str] = []  # activities with fewer than S seconds among the test people (masked from then on)
        for s in [float(x) for x in args.seconds.split(",")]:
            bal, f1 = [], []
            for seed in [int(x) for x in args.seeds.split(",")]:
                out = args.runs / f"transfer-{s:g}s-seed{seed}"
                while not (out / "metrics.json").is_file():
                    raw = load_config(CONFIG).model_dump(mode="json")
                    raw["data"] = {**raw["data"], "path": str(args.data), "subjects": test_people}
                    options = raw["tasks"]["activity"]["options"]
                    options["classes"] = [c for c in options["classes"] if c not in dropped]
                    options["merge"] = {k: v for k, v in options["merge"].items() if k not in dropped}
                    raw["tasks"] = {"activity": raw["tasks"]["activity"]}
                    raw["seed"] = seed
                    raw["transfer"] = {**raw["transfer"], "shots": {**raw["transfer"]["shots"], "by": "seconds",
                                                                    "seconds": s},
                                       "head": {**raw["transfer"]["head"], "epochs": 40, "lr": 1e-3,
                                                "schedule": "constant", "stride": 4}}
                    try:
                        with quiet_lightning():
                            transfer(backbone, "activity", parse_config(raw, f"{CONFIG} (transfer)"), out)
                    except DataError as exc:  # "only 19 1-s pieces of class 'sitting_down' in the data; ..."
                        short = str(exc).split("of class '")[1].split("'")[0] if "of class '" in str(exc) else None
                        if short is None or short in dropped:
                            raise
                        dropped.append(short)
                # the classes the run used (a reused run says which were dropped, as a new one found them)
                used = yaml.safe_load((out / "config.yaml").read_text())["tasks"]["activity"]["options"]["classes"]
                dropped = [c for c in classes if c not in used]
                test = json.loads((out / "metrics.json").read_text())["test"]
                bal.append(100 * test["activity/balanced_accuracy"])
                f1.append(100 * test["activity/macro_f1"])
            lines.append(f"| {s:g} | {np.mean(bal):.1f} ± {np.std(bal):.1f} | {np.mean(f1):.1f} ± {np.std(f1):.1f} |"
                         f" {len(bal)} | {', '.join(dropped) or '–'} |")
        lines.append("")
    lines.append(f"Total {(time.perf_counter() - started) / 60:.0f} min on this machine (fits reused from {args.runs}"
                 " count 0).")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
