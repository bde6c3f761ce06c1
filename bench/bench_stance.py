"""Stance fraction of the labelled gait cycles per terrain and per person on HuGaDB: how the gait-event detector's
foot-strike sits in each cycle, with its defaults and with settings changed (by default the toe-first landing
rule off).

    python bench/bench_stance.py [--data ../shared/data/hugadb] [--against toe_prominence=0 ...] [--write FILE.md]

Every left-leg `walking` and `various` recording; a cycle counts for a terrain when all its samples carry that
terrain label. Stance fraction = (next foot-off − foot-strike) / (next foot-off − foot-off), of the cycles that
pass the plausibility mask (stance 0.35–0.85, duration within 1.6× the recording's median). A foot-strike that
lands at foot-flat instead of contact shortens stance; two such modes in one terrain show as two humps.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_gait_events import detector_settings  # noqa: E402
from report import command, emit, hugadb_arguments  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.gait.contact import ContactSettings, recording_cycles  # noqa: E402

TERRAINS = ("level_walking", "stair_ascent", "stair_descent")
BINS = np.arange(0.35, 0.851, 0.05)


def stances(recs, settings: ContactSettings) -> dict[tuple[str, str], list[float]]:
    """Stance fractions per (terrain, subject)."""
    out: dict[tuple[str, str], list[float]] = defaultdict(list)
    for rec in recs:
        terrain = rec.labels.get("terrain")
        if terrain is None:
            continue
        cyc = recording_cycles(rec, settings)
        for s, f, e in zip(cyc.start, cyc.strike, cyc.end):
            t = terrain[s:e]
            if t[0] in TERRAINS and (t == t[0]).all():
                out[(t[0], rec.subject)].append((e - f) / (e - s))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", action="append", default=None, metavar="NAME=VALUE",
                    help="detector settings (FootEventSettings) of the compared row; default toe_prominence=0")
    args = hugadb_arguments(__doc__, ap)
    against = args.against or ["toe_prominence=0"]
    t0 = time.perf_counter()
    recs, _ = open_data(args.data, "hugadb", {"side": "left", "activities": ["walking", "various"]})
    rows = {"defaults": stances(recs, ContactSettings()),
            ", ".join(against): stances(recs, ContactSettings(foot=detector_settings(against)))}
    lines = [f"Measured with `{command()}` ({len(recs)} recordings).", "",
             "| detector | terrain | cycles | stance 10 / 25 / 50 / 75 / 90 % quantiles | below 0.55 % |"
             " cycles per stance bin " + ", ".join(f"{b:.2f}" for b in BINS[:-1]) + " (+0.05) |",
             "|---|---|---|---|---|---|"]
    for name, st in rows.items():
        for terrain in TERRAINS:
            v = np.array([x for (t, _), xs in st.items() if t == terrain for x in xs])
            if v.size == 0:
                continue
            q = " / ".join(f"{x:.3f}" for x in np.percentile(v, [10, 25, 50, 75, 90]))
            hist = " ".join(str(int(c)) for c in np.histogram(v, bins=BINS)[0])
            lines.append(f"| {name} | {terrain} | {v.size} | {q} | {100 * np.mean(v < 0.55):.1f} | {hist} |")
    subjects = sorted({s for st in rows.values() for (_, s) in st})
    lines += ["", "Median stance per person (cycles; of them below a stance of 0.55):", "",
              "| detector | terrain | " + " | ".join(subjects) + " |", "|---|---|" + "---|" * len(subjects)]
    for name, st in rows.items():
        for terrain in TERRAINS:
            cells = [f"{np.median(st[(terrain, s)]):.3f} ({len(st[(terrain, s)])}; {int(np.sum(np.array(st[(terrain, s)]) < 0.55))})"
                     if st.get((terrain, s)) else "-" for s in subjects]
            lines.append(f"| {name} | {terrain} | " + " | ".join(cells) + " |")
    lines += ["", f"({time.perf_counter() - t0:.0f} s)"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
