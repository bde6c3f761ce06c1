"""Gait phase for a new lab: a model trained on one definition of the gait events, calibrated on K cycles drawn
from a whole folder of another lab's recordings (its own definition), against a model trained on that definition.

    python bench/bench_lab_calibration.py --runs OURS --reference THEIRS --event foot_strike_shift_s=0.08
        [--event foot_off_shift_s=0.08] [--cycles 2,5,10,20] [--seeds 0,1,2] [--variants head,...]
        [--draw cycles|terrain] [--out WORK] [--json FILE] [--write FILE]

``--runs`` and ``--reference``: run folders of two leave-subjects-out gait-phase experiments over the same folds
of people (``exotask experiment gait-phase --splits subject --folds N``), the first trained on HuGaDB's events as
exotask finds them, the second on the other lab's definition (the same with ``--set
tasks.gait_phase.options.contact.<event>=...``). For each fold, the "new lab" is the folder of the fold's test
people, labelled with the other definition (``--event``: contact settings, e.g. the foot strike found 80 ms
later, as at foot-flat rather than at the heel's contact). K cycles are drawn at random from the whole folder (the
first K of max(K) drawn, seeded; ``--draw terrain``: spread evenly over the terrains), the rest of the folder tests (windows overlapping none of the max(K) cycles,
1.6 s, one end in ``--test-stride``): the model as it is (``none``), calibrated with each recipe of
``bench_phase_calibration.VARIANTS`` (the head trained further, what ``exotask calibrate --task gait_phase`` runs),
and the reference model trained on that definition, on the same windows. ``lead``: the mean circular signed error
(prediction minus label, % of the cycle), what a constant offset between two definitions gives.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_phase_calibration import Person, circular_mean, one_run, same_settings, signed_errors  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.fileio import atomic_write_text  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402


def folds_of(runs: Path) -> dict[tuple[str, ...], Path]:
    """Test people → checkpoint, of each finished run folder under ``runs``."""
    out = {}
    for d in sorted(runs.glob("seed*")):
        if (d / "metrics.json").is_file():
            out[tuple(json.loads((d / "metrics.json").read_text())["test_subjects"])] = d / "model.ckpt"
    if not out:
        raise SystemExit(f"no finished run folders (seed*/metrics.json) under {runs}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="run folders trained on our definition of the events")
    ap.add_argument("--reference", type=Path, required=True, help="run folders trained on the other lab's definition")
    ap.add_argument("--event", action="append", default=[], help="the other lab's definition: KEY=SECONDS (contact"
                    " settings foot_strike_shift_s, foot_off_shift_s)")
    ap.add_argument("--data", type=Path, default=None)
    ap.add_argument("--cycles", default="2,5,10,20")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--variants", default="head,head_slow,head_held")
    ap.add_argument("--draw", choices=["cycles", "terrain"], default="cycles", help="cycles: drawn at random from the"
                    " folder's cycles; terrain: spread evenly over the three terrains (`exotask calibrate"
                    " --spread-over terrain`)")
    ap.add_argument("--test-stride", type=int, default=16)
    ap.add_argument("--out", type=Path, default=Path("results/lab-calibration/work/runs"))
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    events = {}
    for e in args.event:
        key, _, value = e.partition("=")
        if key not in ("foot_strike_shift_s", "foot_off_shift_s"):
            raise SystemExit(f"--event {e}: give foot_strike_shift_s=S or foot_off_shift_s=S")
        events[key] = float(value)
    cycles = sorted(int(k) for k in args.cycles.split(","))
    seeds = [int(s) for s in args.seeds.split(",")]
    variants = [v for v in args.variants.split(",") if v]
    ours, theirs = folds_of(args.runs), folds_of(args.reference)
    if set(ours) != set(theirs):
        raise SystemExit(f"--runs tests {sorted(ours)}, --reference {sorted(theirs)}: give the same folds")
    same_settings(args.out, {"events": events, "cycles": cycles, "test_stride": args.test_stride,  # rows by variant
                             **({"draw": args.draw} if args.draw != "cycles" else {})})
    start = time.perf_counter()
    rows = []
    for people, ckpt in ours.items():
        p = Person(list(people), ckpt, args.data, events)
        ref = copy.copy(p)
        ref.loaded = load_model(theirs[people])
        for seed in seeds:
            train, test, terrain = p.draws(seed, cycles, args.test_stride, by_terrain=args.draw == "terrain")
            key = {"folder": "+".join(people), "seed": seed}
            path = args.out / key["folder"] / f"seed{seed}.json"
            found = json.loads(path.read_text()) if path.is_file() else []  # the rows a run before finished
            done = {(r["model"], r["cycles"]) for r in found}
            for name, who, variant, k in ([("none", p, None, 0), ("trained on their definition", ref, None, 0)]
                                          + [(v, p, v, k) for v in variants for k in cycles]):
                if (name, k) in done:
                    continue
                kept: list = []
                row = {**key, "model": name, "cycles": k,
                       **one_run(who, seed, variant, train.get(k), test, terrain, keep=kept)}
                row["lead"] = circular_mean(signed_errors(kept[0], p.windows, test)[0])
                found.append(row)
                print(f"[{key['folder']} seed {seed}] {name} K={k}: {row['rmse']:.3f} %, lead {row['lead']:+.2f}",
                      flush=True)
                path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(path, json.dumps(found, indent=1) + "\n")
            rows += [r for r in found if r["model"] in {"none", "trained on their definition", *variants}]
    folders = sorted({r["folder"] for r in rows})

    def cell(model, k, key="rmse"):
        per = [np.mean([r[key] for r in rows if r["folder"] == f and r["model"] == model and r["cycles"] == k])
               for f in folders]
        return float(np.mean(per)), per

    ref_mean, ref_per = cell("trained on their definition", 0)
    lines = ["# Gait phase for a new lab: calibrated on K cycles of the lab's folder, against a model trained on its"
             " definition", "",
             f"`{command()}` ({(time.perf_counter() - start) / 60:.1f} min). The other lab's definition: "
             + ", ".join(f"{k} = {v:+g} s" for k, v in events.items()) + ". Folds (the new lab's folder each time):"
             f" {'; '.join(folders)}; seeds {', '.join(map(str, seeds))} (which cycles, the order of batches)"
             + ("; the K cycles spread evenly over the three terrains" if args.draw == "terrain" else "") + "."
             " RMSE and lead in % of the gait cycle against the other definition's labels, the mean over folds of"
             " each fold's mean over seeds (per fold in brackets).", "",
             "| model | K | RMSE | lead | RMSE minus the model trained on their definition |", "|---|---|---|---|---|"]
    for name, k in [("none", 0), ("trained on their definition", 0)] + [(v, k) for v in variants for k in cycles]:
        m, per = cell(name, k)
        ld, _ = cell(name, k, "lead")
        lines.append(f"| {name} | {k} | {m:.2f} ({', '.join(f'{x:.2f}' for x in per)}) | {ld:+.2f} |"
                     f" {m - ref_mean:+.2f} |")
    if args.json:
        atomic_write_text(args.json, json.dumps({"command": command(), "events": events, "rows": rows}, indent=1) + "\n")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
