"""Accuracy of exotask's foot-IMU gait-event detector against hand-annotated foot-off / foot-strike times.

    python bench/bench_gait_events.py [--data ../shared/data/gait-events] [--write results/gait-events-bench.md]
        [--set toe_prominence=0 ...]

``--set NAME=VALUE`` scores the detector with one of its settings (``FootEventSettings``) changed.

Scored inside each trial's walk boundaries, excluding the U-turn; an annotated event counts as found when a
detected event of the same kind lies within ±``--tolerance`` s of it (each detection matched once); unmatched
detections inside the scored stretch are false events. Timing errors (detected − annotated) in ms: median and 95th percentile of
|error|, and the bias (median signed error). At 100 Hz (as recorded) and resampled to 50 Hz.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.signal import resample_poly

sys.path.insert(0, str(Path(__file__).parent))
from gait_events_data import data_root, people, trials  # noqa: E402
from report import command, emit, phase_error  # noqa: E402

from exotask.gait.contact import ContactSettings, gait_cycles, phase_labels, recording_cycles  # noqa: E402
from exotask.gait.foot_imu import FootEventSettings, detect  # noqa: E402
from exotask.recordings.recording import Recording  # noqa: E402


def pairing(true: np.ndarray, found: np.ndarray, tol: float) -> tuple[list[float], list[float], np.ndarray]:
    """Greedy nearest matching of the annotations (in time order) to the detections, each detection matched once:
    the errors (detection − annotation) of the matched ones, the annotations left unmatched, and which
    detections matched (in ``found``'s order)."""
    found = np.asarray(found, dtype=float)
    order = np.argsort(found)
    ordered = found[order]
    used = np.zeros(found.size, dtype=bool)
    errors, missed = [], []
    for t in np.sort(true):
        if found.size == 0:
            missed.append(t)
            continue
        d = np.abs(ordered - t)
        d[used] = np.inf
        k = int(np.argmin(d))
        if d[k] <= tol:
            used[k] = True
            errors.append(ordered[k] - t)
        else:
            missed.append(t)
    matched = np.zeros(found.size, dtype=bool)
    matched[order] = used
    return errors, missed, matched


def match(true: np.ndarray, found: np.ndarray, tol: float, scored: np.ndarray | None = None):
    """Greedy nearest matching (:func:`pairing`); returns errors of matched events, #missed, #false.

    ``scored`` marks the detections that lie in the scored stretch: only those can be false. A detection just
    outside it (an event at the walk's first or last sample detected a few ms earlier or later) may still match.
    """
    errors, missed, matched = pairing(true, found, tol)
    scored = np.ones(matched.size, dtype=bool) if scored is None else np.asarray(scored, dtype=bool)
    return errors, len(missed), int((~matched & scored).sum())


def resampled(f, factor: int) -> tuple[np.ndarray, np.ndarray, float]:
    """One foot recording's acc and gyro at 1/``factor`` of its rate, and that rate."""
    if factor == 1:
        return f.acc, f.gyro, f.rate
    return resample_poly(f.acc, 1, factor, axis=0), resample_poly(f.gyro, 1, factor, axis=0), f.rate / factor


def label_agreement(feet, factor: int, settings=None, raw: bool = False) -> dict:
    """Gait-phase labels (FLP 0 %, FSP 40 %) from detected events against labels from the annotated ones, on
    the scored stretch: circular RMSE in % of the cycle where both label a sample, and the share of
    annotation-labelled samples that the detected events label too (their cycles pass the plausibility mask).
    ``raw``: return the per-sample errors and the counts behind the share, for pooling over people."""
    errors, annotated = [], 0
    contact = ContactSettings() if settings is None else ContactSettings(foot=settings)
    for f in feet:
        acc, gyro, rate = resampled(f, factor)
        n = acc.shape[0]
        foot = np.concatenate([acc, gyro], axis=1).astype(np.float32)
        # the training labels' own path: foot-IMU events → contact → plausible cycles
        detected = recording_cycles(Recording(rate=rate, imu=foot, foot_imu=foot, subject=f.trial, recording_id=f.trial), contact)
        ann = np.round((f.events - f.first) / factor).astype(np.int64)
        truth = gait_cycles(ann[:, 0], ann[:, 1], rate, contact.max_cycle_s)
        p_det, v_det = phase_labels(n, detected)
        p_ann, v_ann = phase_labels(n, truth)
        counter = np.arange(n) * factor + f.first
        lo, hi = f.walk
        u0, u1 = f.uturn
        scored = (counter >= lo) & (counter <= hi) & ~((counter >= u0 - 20) & (counter <= u1 + 20)) & v_ann
        m = scored & v_det
        errors.append(phase_error(p_det[m], p_ann[m]))
        annotated += int(scored.sum())
    e = np.concatenate(errors)
    if raw:
        return {"errors": e, "labelled": int(e.size), "annotated": annotated}
    gross = np.abs(e) > 10.0
    return {"rmse": float(np.sqrt(np.mean(e ** 2))), "median": float(np.median(np.abs(e))),
            "gross": 100.0 * float(gross.mean()), "rmse_rest": float(np.sqrt(np.mean(e[~gross] ** 2))),
            "coverage": 100.0 * e.size / max(annotated, 1)}


EVENTS = ("foot_off", "foot_strike")


def trial_counts(f, factor: int, tol_s: float, settings: FootEventSettings,
                 margin_s: float = 0.2) -> dict[str, tuple[list, int, int, int]]:
    """(timing errors in ms, missed, false, annotated) per event kind for one foot recording, with exotask's
    detector; the U-turn is widened by ``margin_s`` on each side."""
    ev = detect(*resampled(f, factor), settings)
    return event_counts(f, factor, tol_s, ev.foot_off, ev.foot_strike, margin_s)


def event_counts(f, factor: int, tol_s: float, foot_off, foot_strike,
                 margin_s: float = 0.2) -> dict[str, tuple[list, int, int, int]]:
    """(timing errors in ms, missed, false, annotated) per event kind of detected events (samples of the foot's
    signal at 1/``factor`` of its rate), whatever detected them; the U-turn is widened by ``margin_s``."""
    out = {}
    for k, (col, found) in enumerate(zip(EVENTS, (foot_off, foot_strike))):
        true = f.events[:, k].astype(float)
        true = true[f.scored(true, margin_s)]
        det = np.asarray(found, dtype=float) * factor + f.first  # detected sample → PacketCounter units
        errors, missed, false = match(true, det, tol_s * f.rate, scored=f.scored(det, margin_s))
        out[col] = ([e * 1000 / f.rate for e in errors], missed, false, int(true.size))
    return out


PLACES = ("first step", "last step", "last before the U-turn", "first after the U-turn", "mid-walk")


def place_of(f, t: float, margin_s: float = 0.2) -> str:
    """Where in its walk the annotated step nearest to ``t`` (PacketCounter units) lies: the walk's first or last
    step, the last before or the first after the U-turn, or mid-walk."""
    fo = f.events[:, 0].astype(float)
    steps = np.flatnonzero(f.scored(fo, margin_s))
    if steps.size == 0:
        return "mid-walk"
    j = steps[np.argmin(np.abs(f.events[steps].mean(axis=1) - t))]
    before, after = steps[fo[steps] < f.uturn[0]], steps[fo[steps] > f.uturn[1]]
    if j == steps[0]:
        return PLACES[0]
    if j == steps[-1]:
        return PLACES[1]
    if before.size and j == before[-1]:
        return PLACES[2]
    if after.size and j == after[0]:
        return PLACES[3]
    return PLACES[4]


def misplaced(f, factor: int, tol_s: float, foot_off, foot_strike, margin_s: float = 0.2) -> list[tuple[str, str, str]]:
    """(event kind, "missed" or "false", :func:`place_of`) of every scoring error of one foot recording's
    detections, as :func:`event_counts` counts them."""
    out = []
    for k, (col, found) in enumerate(zip(EVENTS, (foot_off, foot_strike))):
        true = f.events[:, k].astype(float)
        true = true[f.scored(true, margin_s)]
        det = np.asarray(found, dtype=float) * factor + f.first
        _, missed, matched = pairing(true, det, tol_s * f.rate)
        out += [(col, "missed", place_of(f, t, margin_s)) for t in missed]
        out += [(col, "false", place_of(f, x, margin_s)) for x in det[~matched & f.scored(det, margin_s)]]
    return out


def score(feet, factor: int, tol_s: float, detected) -> dict:
    """Pooled figures per event kind of ``detected`` (one :class:`FootEvents` per foot of ``feet``)."""
    out = {e: [[], 0, 0, 0] for e in EVENTS}
    for f, ev in zip(feet, detected):
        for col, (errors, missed, false, n) in event_counts(f, factor, tol_s, ev.foot_off, ev.foot_strike).items():
            o = out[col]
            o[0] += errors
            o[1] += missed
            o[2] += false
            o[3] += n
    rows = {}
    for col, (errors, missed, false, n) in out.items():
        e = np.array(errors)
        rows[col] = dict(n=n, found=100 * (n - missed) / n, false=100 * false / n, median=np.median(np.abs(e)),
                         p95=np.percentile(np.abs(e), 95), bias=np.median(e))
    return rows


def detector_settings(pairs: list[str]) -> FootEventSettings:
    """``FootEventSettings`` with ``NAME=VALUE`` pairs changed; a bad name or value ends with a one-line message."""
    changed = {}
    for pair in pairs:
        name, sep, value = pair.partition("=")
        if not sep or name not in FootEventSettings.model_fields:
            raise SystemExit(f"--set {pair!r}: expected NAME=VALUE with NAME one of {', '.join(FootEventSettings.model_fields)}")
        changed[name] = float(value)
    try:
        return FootEventSettings(**changed)
    except ValueError as e:
        raise SystemExit(f"--set: {e.errors()[0]['loc'][0]}: {e.errors()[0]['msg']}") from None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=None)
    ap.add_argument("--tolerance", type=float, default=0.15, help="s; a detection this close to an annotation matches")
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="a detector setting (FootEventSettings) to change; repeatable")
    args = ap.parse_args()
    settings = detector_settings(args.set)
    t = time.perf_counter()
    feet = list(trials(data_root(args.data)))
    who = people(feet)
    lines = [f"Measured with `{command()}`" + f" on {len(feet)} foot"
             f" recordings ({len({f.trial for f in feet})} trials of {len(who)} people: {', '.join(who)};"
             " U-turns excluded;"
             f" match tolerance ±{1000 * args.tolerance:.0f} ms).", "",
             "| rate | event | annotated | found % | false per 100 | median abs error ms | p95 abs error ms | bias ms |",
             "|---|---|---|---|---|---|---|---|"]
    detected = {factor: [detect(*resampled(f, factor), settings) for f in feet] for factor in (1, 2)}
    for factor, label in ((1, "100 Hz"), (2, "50 Hz")):
        for col, r in score(feet, factor, args.tolerance, detected[factor]).items():
            lines.append(f"| {label} | {col.replace('_', '-')} | {r['n']} | {r['found']:.2f} | {r['false']:.2f} |"
                         f" {r['median']:.1f} | {r['p95']:.1f} | {r['bias']:+.1f} |")
    lines += ["", "Where the missed and false events lie (the annotated step nearest to each, counted at 100 / 50 Hz):",
              "", "| event | error | " + " | ".join(PLACES) + " |", "|---|---|" + "---|" * len(PLACES)]
    where = {}
    for factor, _ in ((1, "100 Hz"), (2, "50 Hz")):
        for f, ev in zip(feet, detected[factor]):
            for key in misplaced(f, factor, args.tolerance, ev.foot_off, ev.foot_strike):
                where.setdefault(key, [0, 0])[factor - 1] += 1
    for col in EVENTS:
        for err in ("missed", "false"):
            lines.append(f"| {col.replace('_', '-')} | {err} | " + " | ".join(
                "{} / {}".format(*where.get((col, err, pl), [0, 0])) for pl in PLACES) + " |")
    lines += ["", "Gait-phase labels (FLP 0 %, FSP 40 %) from the detected events against labels from the annotated"
              " events, where both label a sample: the label noise a model trained on foot-IMU labels inherits.", "",
              "| rate | RMSE, % of the cycle | median abs error % | samples off by > 10 % | RMSE of the rest % |"
              " annotation-labelled samples also labelled % |", "|---|---|---|---|---|---|"]
    for factor, label in ((1, "100 Hz"), (2, "50 Hz")):
        a = label_agreement(feet, factor, settings)
        lines.append(f"| {label} | {a['rmse']:.2f} | {a['median']:.2f} | {a['gross']:.2f} % | {a['rmse_rest']:.2f} |"
                     f" {a['coverage']:.1f} |")
    lines += ["", f"({time.perf_counter() - t:.0f} s)"]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
