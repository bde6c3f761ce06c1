"""The gait-event detector's settings chosen by cross-validation over people, and its figures on people it was not tuned on.

    python bench/bench_gait_events_cv.py [--data ../shared/data/gait-events] [--candidates 200]
        [--set NAME=VALUE ...] [--write FILE]

The detector's defaults (``exotask.gait.foot_imu.FootEventSettings``) were chosen on all nine people of the
gait-events set, so the figures of ``bench_gait_events.py`` are in-sample. Here, for each person in turn
(leave-one-subject-out, 9 folds), the settings are chosen among ``--candidates`` candidates (the defaults plus a
seeded random draw over the detector's detection and timing settings) on the other eight people only, and scored
on the person left out. The held-out figures pool the nine left-out people.

Scoring is ``bench_gait_events.py``'s: inside each trial's annotated walk (``TrialBoundaries``), outside the
U-turn (``UTurnBoundaries`` widened by ``--uturn-margin``, default 0.2 s, on each side); an annotated event is found when a
detection of the same kind lies within ±150 ms (each detection matches once); **a detection is false when it is
unmatched and lies inside the walk and outside the widened U-turn** (``--uturn-margin 0``: outside the
annotated U-turn itself) (detections before the walk starts, after it
ends, or in the U-turn are not counted either way). Both feet of every trial, at 100 Hz and resampled to 50 Hz.

Choice rule (on the eight tuning people): among candidates whose timing meets the targets **for each rate and
each event kind** (p95 ≤ 30 ms and median ≤ 10 ms, as the targets are stated), the fewest missed + false events
per 100 annotated events (both rates and event kinds pooled); ties by the pooled p95. ``--pooled-timing`` applies
the timing limits to both rates and event kinds pooled instead (the rule before: it let a candidate whose
foot-strike p95 alone exceeded 30 ms through on the strength of foot-off's). Label noise: the gait-phase labels
of the detected events against the labels of the annotated events, on the left-out person, with the settings
chosen without them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_gait_events import EVENTS, detector_settings, foot_key, label_agreement, still_swings, trial_counts  # noqa: E402
from gait_events_data import data_root, trials  # noqa: E402
from gait_events_data import people as people_of  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.gait.foot_imu import FootEventSettings, detect  # noqa: E402

RATES = ((1, "100 Hz"), (2, "50 Hz"))

# what each candidate draws from: the settings that decide which peaks are steps, and where the events fall
SPACE = {
    "peak_fraction": (0.1, 0.15, 0.2, 0.25, 0.3),
    "min_peak": (0.5, 0.75, 1.0, 1.5, 2.0),
    "min_stride_s": (0.4, 0.5, 0.6),
    "lowpass_hz": (6.0, 8.0, 10.0, 12.0, 15.0),
    "search_s": (0.4, 0.5, 0.6),
    "fo_fraction": (0.5, 0.6, 0.7, 0.8),
    "fs_fraction": (0.5, 0.6, 0.7, 0.8),
    "fs_min_trough": (0.25, 0.5, 1.0),
    "fs_end_fraction": (0.05, 0.1, 0.2),
}


def candidates(n: int, seed: int, base: FootEventSettings | None = None) -> list[FootEventSettings]:
    """The defaults (``base``: settings outside ``SPACE`` changed), then ``n - 1`` distinct random draws from
    ``SPACE`` on top of ``base``."""
    rng = np.random.default_rng(seed)
    base = base or FootEventSettings()
    out, seen = [base], {tuple(base.model_dump().items())}
    while len(out) < n:
        s = base.model_copy(update={k: v[rng.integers(len(v))] for k, v in SPACE.items()})
        key = tuple(s.model_dump().items())
        if key not in seen:
            seen.add(key)
            out.append(s)
    return out


def pooled(parts) -> dict[str, float]:
    """Figures of pooled (errors, missed, false, annotated) tuples."""
    errors = np.concatenate([np.asarray(p[0], dtype=float) for p in parts]) if parts else np.zeros(0)
    missed, false, n = (sum(p[i] for p in parts) for i in (1, 2, 3))
    a = np.abs(errors)
    return {"n": n, "found": 100 * (n - missed) / max(n, 1), "false": 100 * false / max(n, 1),
            "wrong": 100 * (missed + false) / max(n, 1),
            "median": float(np.median(a)) if a.size else float("nan"),
            "p95": float(np.percentile(a, 95)) if a.size else float("nan")}


def timing_ok(fig: dict[str, float]) -> bool:
    return fig["p95"] <= 30.0 and fig["median"] <= 10.0


def choose(table, people: list[str], n_cand: int, pooled_timing: bool = False) -> int:
    """The candidate the choice rule picks on ``people`` (see the module docstring)."""
    best, best_key = 0, None
    for c in range(n_cand):
        parts = [table[c][p][r][e] for p in people for r, _ in RATES for e in EVENTS]
        fig = pooled([x for part in parts for x in part])
        if pooled_timing:
            ok = timing_ok(fig)
        else:
            ok = all(timing_ok(pooled([x for p in people for x in table[c][p][r][e]]))
                     for r, _ in RATES for e in EVENTS)
        key = (not ok, fig["wrong"], fig["p95"])
        if best_key is None or key < best_key:
            best, best_key = c, key
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--candidates", type=int, default=200, help="settings tried (the defaults + random draws)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the random draws")
    ap.add_argument("--tolerance", type=float, default=0.15, help="s; a detection this close to an annotation matches")
    ap.add_argument("--uturn-margin", type=float, default=0.2, help="s the U-turn is widened by on each side")
    ap.add_argument("--pooled-timing", action="store_true",
                    help="apply the p95/median limits to both rates and events pooled (the earlier rule)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a detector setting outside the searched space, for every candidate (e.g. edge_fraction=0.1)")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    base = detector_settings(args.set)
    clash = [k for k in SPACE if k in {p.partition("=")[0] for p in args.set}]
    if clash:
        raise SystemExit(f"--set {clash[0]}: that setting is searched; --set takes the others")
    t0 = time.perf_counter()
    feet = list(trials(data_root(args.data)))
    people = people_of(feet)
    cands = candidates(args.candidates, args.seed, base)
    # table[candidate][person][factor][event] = list of per-foot (errors, missed, false, annotated)
    table = [{p: {r: {e: [] for e in EVENTS} for r, _ in RATES} for p in people} for _ in cands]
    for c, s in enumerate(cands):
        for f in feet:
            for r, _ in RATES:
                for e, counts in trial_counts(f, r, args.tolerance, s, args.uturn_margin).items():
                    table[c][f.person][r][e].append(counts)
        if c % 20 == 19:
            print(f"{c + 1}/{len(cands)} candidates ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)

    chosen = {p: choose(table, [q for q in people if q != p], len(cands), args.pooled_timing) for p in people}
    everyone = choose(table, people, len(cands), args.pooled_timing)

    def rows(pick) -> dict[tuple[int, str], dict[str, float]]:
        return {(r, e): pooled([x for p in people for x in table[pick(p)][p][r][e]]) for r, _ in RATES for e in EVENTS}

    in_sample = rows(lambda p: 0)
    held_out = rows(lambda p: chosen[p])
    best_all = rows(lambda p: everyone)
    lines = [f"Measured with `{command()}` on {len(feet)} foot recordings ({len({f.trial for f in feet})} trials,"
             f" {len(people)} people); {len(cands)} candidate settings (the defaults + {len(cands) - 1} seeded random"
             f" draws); match tolerance ±{1000 * args.tolerance:.0f} ms. Timing limits of the choice rule:"
             f" {'both rates and events pooled' if args.pooled_timing else 'for each rate and event kind'}."
             " False events: unmatched detections inside"
             " the annotated walk and outside the U-turn widened by"
             f" {args.uturn_margin:g} s on each side.", "",
             "| settings | scored on | rate | event | annotated | found % | false per 100 | median abs error ms |"
             " p95 abs error ms |", "|---|---|---|---|---|---|---|---|---|"]
    for title, where, res in (("defaults (tuned on all 9)", "the same 9 (in-sample)", in_sample),
                              ("chosen on the other 8, per person", "the person left out (held-out)", held_out),
                              ("chosen on all 9 by the rule", "the same 9 (in-sample)", best_all)):
        for (r, e), x in res.items():
            lines.append(f"| {title} | {where} | {dict(RATES)[r]} | {e.replace('_', '-')} | {x['n']} |"
                         f" {x['found']:.2f} | {x['false']:.2f} | {x['median']:.1f} | {x['p95']:.1f} |")
    # foot recordings holding an annotated swing the foot spends mostly still (bench_gait_events.py's audit)
    flagged = {foot_key(f) for f, _, _ in still_swings(feet, [detect(f.acc, f.gyro, f.rate, cands[0]) for f in feet])}
    lines += ["", "Per person left out (both rates and events pooled): the figures of the defaults and of the"
              " settings chosen without that person; the last column leaves out the foot recordings that hold an"
              " annotated swing the foot spends more than half of still (`bench_gait_events.py`'s audit:"
              f" {len(flagged)} recording{'' if len(flagged) == 1 else 's'}).", "",
              "| person | annotated | defaults: found % / false per 100 | held-out: found % / false per 100 |"
              " held-out p95 ms | chosen candidate | held-out without those recordings: annotated, found % / false"
              " per 100 |", "|---|---|---|---|---|---|---|"]
    for p in people:
        d = pooled([x for r, _ in RATES for e in EVENTS for x in table[0][p][r][e]])
        h = pooled([x for r, _ in RATES for e in EVENTS for x in table[chosen[p]][p][r][e]])
        keep = [i for i, f in enumerate(f for f in feet if f.person == p) if foot_key(f) not in flagged]
        k = pooled([table[chosen[p]][p][r][e][i] for r, _ in RATES for e in EVENTS for i in keep])
        lines.append(f"| {p} | {d['n']} | {d['found']:.2f} / {d['false']:.2f} | {h['found']:.2f} / {h['false']:.2f} |"
                     f" {h['p95']:.1f} | {chosen[p]}{' (defaults)' if chosen[p] == 0 else ''} |"
                     f" {k['n']}, {k['found']:.2f} / {k['false']:.2f} |")
    lines += ["", "Settings chosen (candidate: the settings that differ from the defaults):", ""]
    base = cands[0].model_dump()
    if args.set:
        lines.append(f"Every candidate with {', '.join(args.set)} (the defaults otherwise).")
    for c in sorted(set(chosen.values()) | {everyone}):
        diff = {k: v for k, v in cands[c].model_dump().items() if v != base[k]}
        who = [p for p in people if chosen[p] == c]
        lines.append(f"- {c}: {diff or 'the defaults'} (chosen without {', '.join(who) or '-'}"
                     f"{'; the rule on all 9' if c == everyone else ''})")
    lines += ["", "Label noise on the person left out (gait-phase labels, FLP 0 %, FSP 40 %, from detected against"
              " annotated events, where both label a sample; the settings chosen without that person):", "",
              "| rate | settings | RMSE, % of the cycle | median abs error % | samples off by > 10 % |"
              " annotation-labelled samples also labelled % |", "|---|---|---|---|---|---|"]
    for r, label in RATES:
        for title, pick in (("defaults (in-sample)", lambda p: 0), ("chosen without the person (held-out)",
                                                                    lambda p: chosen[p])):
            errs = []
            for p in people:
                mine = [f for f in feet if f.person == p]
                errs.append((label_agreement(mine, r, cands[pick(p)], raw=True), p))
            e = np.concatenate([x[0]["errors"] for x in errs])
            cover = 100 * sum(x[0]["labelled"] for x in errs) / max(sum(x[0]["annotated"] for x in errs), 1)
            lines.append(f"| {label} | {title} | {np.sqrt(np.mean(e ** 2)):.2f} | {np.median(np.abs(e)):.2f} |"
                         f" {100 * np.mean(np.abs(e) > 10):.2f} % | {cover:.1f} |")
    lines += ["", f"({time.perf_counter() - t0:.0f} s)"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
