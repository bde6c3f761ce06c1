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
from gait_events_data import Foot, data_root, people, trials  # noqa: E402
from report import command, emit, phase_error  # noqa: E402

from exotask.gait.contact import ContactSettings, gait_cycles, phase_labels, recording_cycles  # noqa: E402
from exotask.gait.foot_imu import FootEventSettings, detect  # noqa: E402
from exotask.recordings.recording import Recording  # noqa: E402


def pairing(true: np.ndarray, found: np.ndarray, tol: float) -> tuple[list[float], np.ndarray, np.ndarray]:
    """Greedy nearest matching of the annotations (in time order) to the detections, each detection matched once:
    the errors (detection − annotation) of the matched ones, the positions in ``true`` of the annotations left
    unmatched, and which detections matched (in ``found``'s order)."""
    true = np.asarray(true, dtype=float)
    found = np.asarray(found, dtype=float)
    order = np.argsort(found)
    ordered = found[order]
    used = np.zeros(found.size, dtype=bool)
    errors, missed = [], []
    for i in np.argsort(true, kind="stable"):
        t = true[i]
        if found.size == 0:
            missed.append(i)
            continue
        d = np.abs(ordered - t)
        d[used] = np.inf
        k = int(np.argmin(d))
        if d[k] <= tol:
            used[k] = True
            errors.append(ordered[k] - t)
        else:
            missed.append(i)
    matched = np.zeros(found.size, dtype=bool)
    matched[order] = used
    return errors, np.array(missed, dtype=np.int64), matched


def match(true: np.ndarray, found: np.ndarray, tol: float, scored: np.ndarray | None = None):
    """Greedy nearest matching (:func:`pairing`); returns errors of matched events, #missed, #false.

    ``scored`` marks the detections that lie in the scored stretch: only those can be false. A detection just
    outside it (an event at the walk's first or last sample detected a few ms earlier or later) may still match.
    """
    errors, missed, matched = pairing(true, found, tol)
    scored = np.ones(matched.size, dtype=bool) if scored is None else np.asarray(scored, dtype=bool)
    return errors, len(missed), int((~matched & scored).sum())


def kind_matching(f, k: int, found, factor: int, tol_s: float, margin_s: float = 0.2):
    """One event kind (``k``: 0 foot-off, 1 foot-strike) of one foot recording, scored as every table here scores
    it: the scored annotated steps (indices into ``f.events``), the detections ``found`` (samples at 1/``factor``
    of the rate) in PacketCounter units, the matched errors (PacketCounter units), the steps whose annotation is
    unmatched, and which detections matched."""
    steps = np.flatnonzero(f.scored(f.events[:, k], margin_s))
    det = np.asarray(found, dtype=float) * factor + f.first  # detected sample → PacketCounter units
    errors, lost, matched = pairing(f.events[steps, k].astype(float), det, tol_s * f.rate)
    return steps, det, errors, steps[lost], matched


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
    signal at 1/``factor`` of its rate), whatever detected them; the U-turn is widened by ``margin_s``. Only
    detections in the scored stretch can be false; one just outside it may still match."""
    out = {}
    for k, (col, found) in enumerate(zip(EVENTS, (foot_off, foot_strike))):
        steps, det, errors, lost, matched = kind_matching(f, k, found, factor, tol_s, margin_s)
        false = int((~matched & f.scored(det, margin_s)).sum())
        out[col] = ([e * 1000 / f.rate for e in errors], int(lost.size), false, int(steps.size))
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
        _, det, _, lost, matched = kind_matching(f, k, found, factor, tol_s, margin_s)
        out += [(col, "missed", place_of(f, t, margin_s)) for t in f.events[lost, k]]
        out += [(col, "false", place_of(f, x, margin_s)) for x in det[~matched & f.scored(det, margin_s)]]
    return out


STILL_SWING = 0.5  # an annotated swing the foot spends more than half of still does not match the signal


def swing_samples(f, factor: int = 1) -> np.ndarray:
    """Each annotated step's swing, foot-off to foot-strike, as (first, last) sample indices of the foot's signal
    at 1/``factor`` of its rate."""
    return np.round((f.events - f.first) / factor).astype(np.int64)


def swing_stillness(f, ev, factor: int = 1) -> np.ndarray:
    """Per annotated step of ``f``: the share of its annotated swing (foot-off to foot-strike, both included)
    during which the detector's stillness test holds the foot still; NaN for a swing outside the signal or
    not after its foot-off. ``ev``: the detection at 1/``factor`` of the recorded rate (it carries the stillness of
    every sample)."""
    out = []
    for a, b in swing_samples(f, factor):
        a, b = max(int(a), 0), min(int(b) + 1, ev.still.size)
        out.append(float(ev.still[a:b].mean()) if b - a >= 2 else np.nan)
    return np.array(out)


def scored_steps(f) -> np.ndarray:
    """Which annotated steps of ``f`` are scored: their foot-off or foot-strike lies in the scored stretch."""
    return f.scored(f.events[:, 0]) | f.scored(f.events[:, 1])


def still_swings(feet, detected) -> list[tuple[Foot, int, float]]:
    """(foot, step index, still share) of every scored annotated swing the foot spends more than
    ``STILL_SWING`` of still (:func:`swing_stillness`, at the recorded rate): a swing annotated where the signal
    shows none."""
    out = []
    for f, ev in zip(feet, detected):
        share = np.nan_to_num(swing_stillness(f, ev), nan=0.0)
        out += [(f, int(j), float(share[j])) for j in np.flatnonzero(scored_steps(f) & (share > STILL_SWING))]
    return out


MISS_KINDS = ("annotated where the foot is still", "the swing is found, the event placed elsewhere",
              "no swing peak, the foot turns", "no swing peak, the foot barely moves")


def miss_kind(still: float, sagittal: float, total: float, floor: float) -> str:
    """The kind (``MISS_KINDS``) of a missed event, from its annotated swing: the first that holds of: the foot
    is still for more than ``STILL_SWING`` of it; its low-passed sagittal peak clears the recording's mid-swing
    peak floor (the step is found, the event placed more than the tolerance away); its total angular rate (every
    axis) reaches twice the floor (the foot turns); else it barely moves."""
    if still > STILL_SWING:
        return MISS_KINDS[0]
    if sagittal >= floor:
        return MISS_KINDS[1]
    return MISS_KINDS[2] if total >= 2 * floor else MISS_KINDS[3]


def missed(f, ev, tol_s: float, factor: int = 1) -> list[dict]:
    """Every scored annotated event of ``f`` the detection ``ev`` (at 1/``factor`` of the recorded rate) misses:
    where it lies, its swing's length (ms) and still share (%), the swing's low-passed sagittal and total
    angular-rate peaks (rad/s) against the mid-swing peak floor, how far (ms) the nearest unmatched detection of
    that kind lies (within 1 s; None: none there), and its :func:`miss_kind`."""
    out = []
    share = swing_stillness(f, ev, factor)
    norm = ev.total_rate
    swings = swing_samples(f, factor)
    for k, (col, found) in enumerate(zip(EVENTS, (ev.foot_off, ev.foot_strike))):
        _, det, _, lost, matched = kind_matching(f, k, found, factor, tol_s)
        free = det[~matched]
        for j in lost:
            t = float(f.events[j, k])
            a, b = max(int(swings[j, 0]), 0), min(int(swings[j, 1]) + 1, norm.size)
            near = free[np.abs(free - t) <= 1.0 * f.rate]
            off = 1000 * (near[np.argmin(np.abs(near - t))] - t) / f.rate if near.size else None
            total = float(norm[a:b].max()) if b > a else np.nan
            sagittal = float(ev.lowpassed[a:b].max()) if b > a else np.nan
            out.append(dict(trial=f.trial, side=f.side, event=col, place=place_of(f, t),
                            swing_ms=1000 * (swings[j, 1] - swings[j, 0]) * factor / f.rate, still=100 * share[j],
                            sagittal=sagittal, floor=ev.peak_floor, total=total, nearest_ms=off,
                            kind=miss_kind(share[j], sagittal, total, ev.peak_floor)))
    return out


def missed_rows(misses: list[dict]) -> list[str]:
    """:func:`missed`'s records as rows of the report's table."""
    return [f"| {m['trial']} | {m['side']} | {m['event'].replace('_', '-')} | {m['place']} | {m['swing_ms']:.0f} |"
            f" {m['still']:.0f} | {m['sagittal']:.2f} / {m['floor']:.2f} | {m['total']:.1f} |"
            f" {'none' if m['nearest_ms'] is None else format(m['nearest_ms'], '+.0f')} | {m['kind']} |"
            for m in misses]


def foot_key(f) -> tuple[str, str]:
    """A foot recording's identity: its trial and side."""
    return f.trial, f.side


def person_counts(feet, factor: int, tol_s: float, detected, skip=frozenset()) -> dict[str, list[int]]:
    """Per person: [missed, false, annotated], both event kinds pooled, the foot recordings whose
    :func:`foot_key` is in ``skip`` left out (a person with none left is absent)."""
    out: dict[str, list[int]] = {}
    for f, ev in zip(feet, detected):
        if foot_key(f) in skip:
            continue
        o = out.setdefault(f.person, [0, 0, 0])
        for _, lost, false, n in event_counts(f, factor, tol_s, ev.foot_off, ev.foot_strike).values():
            o[0] += lost
            o[1] += false
            o[2] += n
    return out


def draw_swings(swings, detected_by_foot, path: Path) -> None:
    """A figure of each still swing's foot recording around it: the low-passed sagittal rate, the total angular
    rate, the stillness, the annotated and the detected events (``detected_by_foot``: the detection at the
    recorded rate by :func:`foot_key`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(swings), 1, figsize=(10, 3.0 * len(swings)), squeeze=False)
    for ax, (f, j, share) in zip(axes[:, 0], swings):
        ev = detected_by_foot[foot_key(f)]
        fo, fs = f.events[j] - f.first
        lo, hi = max(int(fo - 2.5 * f.rate), 0), min(int(fs + 1.0 * f.rate), ev.still.size)
        t = (np.arange(lo, hi) - fo) / f.rate
        ax.plot(t, ev.lowpassed[lo:hi], label="sagittal rate, low-passed (rad/s)")
        ax.plot(t, ev.total_rate[lo:hi], alpha=0.6, label="total angular rate (rad/s)")
        ax.fill_between(t, -1.0, -0.5, where=ev.still[lo:hi], color="0.6", label="still (the detector's test)")
        for k, (color, name) in enumerate((("tab:green", "foot-off"), ("tab:red", "foot-strike"))):
            ann = (f.events[:, k] - f.first - fo) / f.rate
            ax.vlines(ann[(ann >= t[0]) & (ann <= t[-1])], -6, 8, colors=color, linestyles="--", label=f"annotated {name}")
            det = ((ev.foot_off, ev.foot_strike)[k] - fo) / f.rate
            det = det[(det >= t[0]) & (det <= t[-1])]
            ax.plot(det, np.zeros_like(det), "^v"[k], color=color, ms=9, label=f"detected {name}")
        ax.set_ylim(-6, 8)
        ax.set_xlabel("s from the annotated foot-off")
        ax.set_title(f"trial {f.trial}, {f.side} foot: annotated swing {1000 * (fs - fo) / f.rate:.0f} ms, still for"
                     f" {100 * share:.0f} % of it")
    axes[0, 0].legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
    ap.add_argument("--figure", type=Path, default=None,
                    help="draw the annotated swings the foot spends mostly still into this image (PNG)")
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
    lines += audit(feet, detected, args.tolerance, args.figure)
    lines += ["", f"({time.perf_counter() - t:.0f} s)"]
    emit(lines, args.write)


def audit(feet, detected, tol_s: float, figure: Path | None) -> list[str]:
    """The report's sections on which steps fail: every missed event, the annotated swings the signal does not
    show (drawn into ``figure``), and each person's figures with and without the recordings that hold one."""
    misses = {factor: [m for f, ev in zip(feet, detected[factor]) for m in missed(f, ev, tol_s, factor)]
              for factor in (1, 2)}
    swings = still_swings(feet, detected[1])
    lines = missed_section(misses) + still_section(feet, swings)
    lines += person_section(feet, detected, tol_s, frozenset(foot_key(f) for f, _, _ in swings))
    if figure is not None and swings:
        draw_swings(swings, {foot_key(f): ev for f, ev in zip(feet, detected[1])}, figure)
        lines += ["", f"The still swings are drawn in `{figure}`."]
    return lines


def missed_section(misses: dict[int, list[dict]]) -> list[str]:
    """Every missed event at 100 Hz (``misses[1]``), then the count of each kind at both rates."""
    lines = ["", "Every missed event at 100 Hz: the annotated swing (foot-off to foot-strike) it belongs to, the share"
             " of that swing the foot is still by the detector's own stillness test, the swing's low-passed sagittal"
             " peak against the mid-swing peak floor of that recording, its total angular-rate peak (all axes), and"
             " the nearest detection of that kind no annotation matched (within 1 s; `none`: no detection there).", "",
             "| trial | foot | event | place | swing ms | still % | sagittal peak / floor rad/s | total rate peak rad/s |"
             " nearest unmatched detection ms | kind |", "|---|---|---|---|---|---|---|---|---|---|"]
    lines += missed_rows(misses[1])
    lines += ["", "The missed events by kind (the first that holds of: the annotated swing is more than"
              f" {100 * STILL_SWING:.0f} % still; its low-passed sagittal peak clears the recording's floor, so the"
              " step is found and the event placed more than the tolerance away; no swing peak cleared the floor while"
              " the total angular rate reaches twice the floor, or not):", "",
              "| kind | 100 Hz | 50 Hz |", "|---|---|---|"]
    lines += [f"| {kind} | {sum(m['kind'] == kind for m in misses[1])} | {sum(m['kind'] == kind for m in misses[2])} |"
              for kind in MISS_KINDS]
    return lines


def still_section(feet, swings) -> list[str]:
    """The annotated swings the foot spends mostly still (:func:`still_swings`), listed."""
    lines = ["", f"Annotated swings the foot spends more than {100 * STILL_SWING:.0f} % of still (the detector's"
             f" stillness test): {len(swings)} of {sum(int(scored_steps(f).sum()) for f in feet)} scored swings."]
    return lines + [f"- trial {f.trial}, {f.side} foot, swing {int(f.events[j, 0])}–{int(f.events[j, 1])}"
                    f" (PacketCounter): still {100 * share:.0f} % of it" for f, j, share in swings]


def person_section(feet, detected, tol_s: float, skip: frozenset) -> list[str]:
    """Each person's found % and false per 100 at both rates, as annotated and without the foot recordings in
    ``skip`` (``-`` where none is left)."""
    lines = ["", "Per person (both event kinds pooled): as annotated, and with the foot recordings that hold such a"
             " swing left out.", "", "| person | rate | annotated | found % | false per 100 | without those recordings:"
             " annotated | found % | false per 100 |", "|---|---|---|---|---|---|---|---|"]

    def figures(counts: list[int]) -> str:
        lost, false, n = counts
        return f"{n} | {100 * (n - lost) / n:.2f} | {100 * false / n:.2f}" if n else "0 | - | -"

    for factor, label in ((1, "100 Hz"), (2, "50 Hz")):
        every = person_counts(feet, factor, tol_s, detected[factor])
        kept = person_counts(feet, factor, tol_s, detected[factor], skip)
        lines += [f"| {person} | {label} | {figures(every[person])} | {figures(kept.get(person, [0, 0, 0]))} |"
                  for person in people(feet)]
    return lines


if __name__ == "__main__":
    main()
