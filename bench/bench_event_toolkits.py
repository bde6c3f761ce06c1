"""exotask's foot-IMU gait-event detector beside the methods of a maintained gait-event toolkit (gaitmap: Rampp,
FilteredRampp and Herzer event detection on BarthDtw strides) on the annotated walks of the gait-events set, with
the same scorer, per person, event kind and rate; exotask's detector with its defaults and with its walk-edge
rule (``edge_fraction``).

    python bench/bench_event_toolkits.py [--data ../shared/data/gait-events] [--toolkit-python PATH]
        [--write FILE.md]

The toolkit runs in an environment of its own (its pins differ from exotask's): ``--toolkit-python`` (default
``.venv-toolkits/bin/python``) is a Python with ``bench/toolkits/requirements.txt`` installed. This script puts
every foot recording on its uniform counter grid (as ``bench_gait_events.py`` does; gaps longer than 0.2 s, which
that grid leaves NaN, are linearly interpolated for the toolkit, which cannot take NaN), resamples it to 50 Hz as
well, hands both to ``bench/toolkits/gaitmap_events.py`` and scores what comes back with
``bench_gait_events.event_counts``: an annotated event is found when a detection of the same kind lies within
±150 ms (each detection matches once); unmatched detections inside the walk and outside the U-turn widened by
0.2 s are false. Per person: found % and false per 100 of each event kind, and the worst person.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_gait_events import EVENTS, event_counts, resampled  # noqa: E402
from gait_events_data import data_root, trials  # noqa: E402
from gait_events_data import people as people_of  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.gait.foot_imu import FootEventSettings, detect  # noqa: E402

RATES = ((1, "100 Hz"), (2, "50 Hz"))
ROOT = Path(__file__).resolve().parents[1]
EDGE = 0.1  # exotask's detector is also scored with its walk-edge rule (off by default) at this fraction


def filled(x: np.ndarray) -> np.ndarray:
    """NaN rows linearly interpolated from their neighbours, per column (ends: nearest value)."""
    x = np.array(x, dtype=float)
    for c in range(x.shape[1]):
        bad = ~np.isfinite(x[:, c])
        if bad.any() and (~bad).any():
            x[bad, c] = np.interp(np.flatnonzero(bad), np.flatnonzero(~bad), x[~bad, c])
    return x


def toolkit_events(feet, python: Path) -> tuple[dict, dict, float]:
    """Per method: ``(foot index, factor) → (foot_off, foot_strike)`` in samples; per method the failures; the
    toolkit's strides per ``(foot index, factor)``; seconds."""
    arrays = {}
    for i, f in enumerate(feet):
        for factor, _ in RATES:
            acc, gyro, rate = resampled(f, factor)
            key = f"{i}_{factor}"
            arrays[f"{key}/acc"], arrays[f"{key}/gyro"] = filled(acc), filled(gyro)
            arrays[f"{key}/rate"], arrays[f"{key}/side"] = np.array(rate), np.array(f.side)
    with tempfile.TemporaryDirectory() as tmp:
        src, out = Path(tmp) / "feet.npz", Path(tmp) / "events.json"
        np.savez(src, **arrays)
        t = time.perf_counter()
        run = subprocess.run([str(python), str(ROOT / "bench" / "toolkits" / "gaitmap_events.py"), str(src), str(out)],
                             capture_output=True, text=True)
        seconds = time.perf_counter() - t
        if run.returncode != 0:
            last = (run.stderr.strip().splitlines() or ["no output"])[-1]
            raise SystemExit(f"{python}: the toolkit run failed: {last}")
        got = json.loads(out.read_text())
    events = {m: {tuple(int(x) for x in k.split("_")): (v["foot_off"], v["foot_strike"]) for k, v in per.items()}
              for m, per in got["events"].items()}
    strides = {tuple(int(x) for x in k.split("_")): v for k, v in got.get("strides", {}).items()}
    return events, got["failed"], strides, seconds


def tally(feet, found_events: dict) -> dict:
    """Per rate label, person and event kind: [errors ms, missed, false, annotated]; a foot a method gave nothing
    for counts every annotated event missed."""
    out: dict = {}
    for i, f in enumerate(feet):
        person = f.person
        for factor, label in RATES:
            fo, fs = found_events.get((i, factor), ([], []))
            for col, (errors, missed, false, n) in event_counts(f, factor, 0.15, fo, fs).items():
                o = out.setdefault(label, {}).setdefault(person, {}).setdefault(col, [[], 0, 0, 0])
                o[0] += errors
                o[1] += missed
                o[2] += false
                o[3] += n
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--toolkit-python", type=Path, default=ROOT / ".venv-toolkits" / "bin" / "python")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    if not args.toolkit_python.exists():
        raise SystemExit(f"{args.toolkit_python} does not exist; make the toolkit's environment:"
                         " python -m venv .venv-toolkits && .venv-toolkits/bin/pip install -r"
                         " bench/toolkits/requirements.txt (or pass --toolkit-python)")
    t0 = time.perf_counter()
    feet = list(trials(data_root(args.data)))
    ours, seconds = {}, {}
    for name, s in (("exotask", FootEventSettings()),
                    (f"exotask, walk-edge rule (edge_fraction {EDGE:g})", FootEventSettings(edge_fraction=EDGE))):
        t = time.perf_counter()
        mine = {}
        for i, f in enumerate(feet):
            for factor, _ in RATES:
                ev = detect(*resampled(f, factor), s)
                mine[(i, factor)] = (ev.foot_off, ev.foot_strike)
        ours[name], seconds[name] = mine, time.perf_counter() - t
    theirs, failed, strides, seconds["gaitmap (all three, with alignment and BarthDtw)"] = toolkit_events(
        feet, args.toolkit_python)
    methods = {**ours, **theirs}
    tallies = {m: tally(feet, ev) for m, ev in methods.items()}
    people = people_of(feet)
    lines = [f"Measured with `{command()}` on {len(feet)} foot recordings ({len({f.trial for f in feet})} trials of"
             f" {len(people)} people: {', '.join(people)}); match tolerance ±150 ms; U-turns (widened by 0.2 s)"
             f" excluded; {time.perf_counter() - t0:.0f} s.", "",
             "All people pooled:", "",
             "| method | rate | event | annotated | found % | false per 100 | median abs error ms | p95 abs error ms |"
             " bias ms | worst person: found % / false per 100 |", "|---|---|---|---|---|---|---|---|---|---|"]
    for m in methods:
        for _, label in RATES:
            for col in EVENTS:
                per = tallies[m][label]
                errs = np.concatenate([np.array(per[p][col][0], dtype=float) for p in per])
                missed = sum(per[p][col][1] for p in per)
                false = sum(per[p][col][2] for p in per)
                n = sum(per[p][col][3] for p in per)
                worst = min(per, key=lambda p: (100 * (per[p][col][3] - per[p][col][1]) / per[p][col][3]
                                                - 100 * per[p][col][2] / per[p][col][3]))
                w = per[worst][col]
                timing = (f"{np.median(np.abs(errs)):.1f} | {np.percentile(np.abs(errs), 95):.1f} |"
                          f" {np.median(errs):+.1f}") if errs.size else "- | - | -"
                lines.append(f"| {m} | {label} | {col.replace('_', '-')} | {n} | {100 * (n - missed) / n:.2f} |"
                             f" {100 * false / n:.2f} | {timing} | {worst}: {100 * (w[3] - w[1]) / w[3]:.2f} /"
                             f" {100 * w[2] / w[3]:.2f} |")
    lines += ["", "Per person (found % / false per 100; foot-off, then foot-strike):", "",
              "| method | rate | " + " | ".join(people) + " |", "|---|---|" + "---|" * len(people)]
    for m in methods:
        for _, label in RATES:
            per = tallies[m][label]
            cells = []
            for p in people:
                cells.append(" · ".join(f"{100 * (per[p][c][3] - per[p][c][1]) / per[p][c][3]:.1f}/"
                                        f"{100 * per[p][c][2] / per[p][c][3]:.1f}" for c in EVENTS))
            lines.append(f"| {m} | {label} | " + " | ".join(cells) + " |")
    lines += ["", "The toolkit's methods time events within the strides BarthDtw segments; annotated steps inside the scored"
              " stretch that lie within one of those strides (from its start to its end):", ""]
    for factor, label in RATES:
        inside = total = 0
        for i, f in enumerate(feet):
            fo = f.events[:, 0].astype(float)
            fo = fo[f.scored(fo)]
            spans = np.array(strides.get((i, factor), []), dtype=float).reshape(-1, 2) * factor + f.first
            total += fo.size
            inside += int(sum(((spans[:, 0] <= t) & (t <= spans[:, 1])).any() for t in fo))
        lines.append(f"- {label}: {inside} of {total} foot-offs ({100 * inside / max(total, 1):.1f} %)")
    fails = {m: v for m, v in failed.items() if v}
    if fails:
        lines += ["", "Foot recordings a toolkit method returned nothing for (scored as every event missed): " + "; ".join(
            f"{m}: {len(v)} ({next(iter(v.values()))[:120]})" for m, v in fails.items()) + "."]
    lines += ["", "Time (s, all recordings at both rates): " + ", ".join(f"{k} {v:.1f}" for k, v in seconds.items())
              + "."]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
