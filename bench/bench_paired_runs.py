"""Paired differences between two per-user calibration runs of the data-efficiency experiment, across folders.

    python bench/bench_paired_runs.py A_FOLDER:MODEL B_FOLDER:MODEL [MORE_A:MODEL MORE_B:MODEL ...] [--cycles 5] [--write FILE]

Each argument pair is one comparison: the runs of MODEL in folder A (``runs/subject*/seed*/cycles{K}/MODEL.json``,
or where those are absent, as on a clean checkout, the ``runs`` list of the folder's ``results.json``)
against those of MODEL in folder B, paired by (person, seed), i.e. on the same calibration cycles, with the same
test windows (checked: a pair whose test-window counts differ is an error). The experiment's own report pairs
models inside one folder; this compares settings that live in different folders (another backbone, another
calibration). Prints the mean ± std of A − B balanced accuracy (points) over the pairs, how many pairs are above
zero, and the mean difference per person.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402


def runs(folder: Path, model: str, k: int) -> dict[tuple[str, int], dict]:
    """The runs of ``model`` at ``k``: the per-run files under ``folder/runs`` (kept where the experiment ran), or
    else the ``runs`` list of ``folder/results.json`` (what a clean checkout holds)."""
    found = {}
    for path in sorted(folder.glob(f"runs/subject*/seed*/cycles{k}/{model}.json")):
        run = json.loads(path.read_text())
        found[(run["subject"], run["seed"])] = run
    if not found and (folder / "results.json").is_file():
        for run in json.loads((folder / "results.json").read_text()).get("runs", []):
            if run["model"] == model and run["cycles"] == k:
                found[(run["subject"], run["seed"])] = run
    if not found:
        raise SystemExit(f"no runs of {model} at K = {k} under {folder}/runs or in {folder}/results.json")
    return found


def paired(a: dict, b: dict, what: str) -> str:
    keys = sorted(set(a) & set(b))
    if not keys:
        raise SystemExit(f"{what}: no (person, seed) in common")
    for key in keys:
        if a[key]["test_windows"] != b[key]["test_windows"]:
            raise SystemExit(f"{what}: subject {key[0]} seed {key[1]} was tested on {a[key]['test_windows']} and"
                             f" {b[key]['test_windows']} windows; not the same protocol")
    d = 100 * np.array([a[k]["balanced_accuracy"] - b[k]["balanced_accuracy"] for k in keys])
    people = sorted({k[0] for k in keys})
    per = {p: float(np.mean([d[i] for i, k in enumerate(keys) if k[0] == p])) for p in people}
    std = d.std(ddof=1) if d.size > 1 else 0.0
    return (f"| {what} | {d.mean():+.1f} ± {std:.1f} | {int((d > 0).sum())} of {d.size} | "
            + " ".join(f"{p} {v:+.1f}" for p, v in per.items()) + " |")


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("pairs", nargs="+", help="FOLDER:MODEL, two per comparison (A then B)")
    ap.add_argument("--cycles", type=int, default=5, help="K, the calibration cycles per terrain")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    if len(args.pairs) % 2:
        raise SystemExit("give FOLDER:MODEL arguments in pairs (A then B)")
    specs = []
    for spec in args.pairs:
        folder, sep, model = spec.rpartition(":")
        if not sep or not folder:
            raise SystemExit(f"{spec}: expected FOLDER:MODEL, e.g. results/hugadb-tc-calibration:pretrained")
        specs.append((Path(folder), model))
    lines = [f"Command: `{command()}`. Balanced accuracy, A − B in points, paired by (person, seed) at K ="
             f" {args.cycles} (the same calibration cycles and test windows).", "",
             "| A − B | mean ± std | pairs above 0 | per person |", "|---|---|---|---|"]
    for (fa, ma), (fb, mb) in zip(specs[::2], specs[1::2]):
        lines.append(paired(runs(fa, ma, args.cycles), runs(fb, mb, args.cycles), f"{fa.name}:{ma} − {fb.name}:{mb}"))
    emit(lines, args.write)


if __name__ == "__main__":
    main()
