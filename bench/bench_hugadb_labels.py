"""HuGaDB's stair labels checked against the signal: every stair segment's thigh rotation-rate ratio.

    python bench/bench_hugadb_labels.py [--data ../shared/data/hugadb] [--ckpt TERRAIN_MODEL] [--phase-ckpt GAIT_PHASE_MODEL]
        [--write FILE]

The files are read as published (``fix_labels: false``), left and right thigh alike (right mirrored). For every
run of ``going_up`` or ``going_down`` samples longer than 1.5 s, the ratio of the thigh's angular-rate standard
deviation about its y axis (flexion/extension) to that about its x axis (along the thigh, where gravity lies when
standing): climbing a step the thigh swings through a large flexion, going down far less, so across the shared
people the two labels fall into separate ranges.
A segment labelled ``going_down`` whose ratio is at least the ascents' lower quartile, or labelled ``going_up``
with a ratio at most the descents' upper quartile, is listed: it looks like the middle of the other label's
segments, and its label and its signal disagree.

``--phase-ckpt``: a gait-phase model that never saw those people: its RMSE per terrain on their recordings with
the labels as published and as corrected (the gait-phase labels are the same; which samples count as which
terrain moves).

``--ckpt``: a terrain model that never saw the flagged segments' people (e.g. the population head of
``bench_terrain_switching.py`` for that person): per stair recording of those people, the share of its labelled
stair samples the model calls each terrain (left thigh, ``exotask predict``'s windows).
"""

from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, hugadb_arguments, phase_error  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402

MIN_S = 1.5


def segments(recs) -> list[dict]:
    """Every stair run of every recording: its recording, label, start (s), duration (s) and rate ratio."""
    out = []
    for rec in recs:
        act = np.asarray(rec.labels["activity"])
        i = 0
        for label, run in itertools.groupby(act):
            n = sum(1 for _ in run)
            if label in ("going_up", "going_down") and n >= MIN_S * rec.rate:
                sd = rec.imu[i : i + n, 3:].std(axis=0)
                out.append({"recording": rec.recording_id, "label": str(label), "start_s": i / rec.rate,
                            "seconds": n / rec.rate, "ratio": float(sd[1] / sd[0])})
            i += n
    return out


def model_check(ckpt: Path, recs, people: set[str]) -> list[str]:
    """Per stair recording of ``people`` (left thigh): the model's terrain shares on its labelled stair samples."""
    from exotask.model.checkpoint import load_model
    from exotask.workflows.predict import predict_recording

    loaded = load_model(ckpt)
    classes = loaded.module.tasks["terrain"].class_names()
    lines = ["", f"What `{ckpt}` (a terrain model that never saw {', '.join(sorted(people))}) calls the labelled stair"
             " samples: share of each terrain %.", "",
             "| recording | label | samples | " + " | ".join(classes) + " |", "|---|---|---|" + "---|" * len(classes)]
    for rec in recs:
        if rec.subject not in people or rec.side != "left":
            continue
        terrain = np.asarray(rec.labels["terrain"])
        columns, has = predict_recording(loaded, rec, ["terrain"])
        for label in ("stair_ascent", "stair_descent"):
            m = has & (terrain == label)
            if m.any():
                pred = columns["terrain"][m]
                lines.append(f"| {rec.recording_id} | {label} | {int(m.sum())} | "
                             + " | ".join(f"{100 * np.mean(pred == c):.0f}" for c in classes) + " |")
    return lines


def phase_check(ckpt: Path, data: Path, people: set[str]) -> list[str]:
    """A gait-phase model's circular RMSE per terrain on the recordings of ``people``, with the labels as published
    and as corrected."""
    from exotask.model.checkpoint import load_model
    from exotask.workflows.predict import predict_recording, true_columns

    loaded = load_model(ckpt)
    options = dict(loaded.meta["data"]["options"])
    terrains = ("level_walking", "stair_ascent", "stair_descent")
    lines = ["", f"`{ckpt}` (a gait-phase model that never saw {', '.join(sorted(people))}): RMSE % of the cycle per"
             " terrain on their recordings (samples).", "",
             "| labels | " + " | ".join(terrains) + " |", "|---|" + "---|" * len(terrains)]
    for fix in (False, True):
        recs, _ = open_data(data, "hugadb", {**options, "fix_labels": fix})
        errors: dict[str, list[np.ndarray]] = {t: [] for t in terrains}
        for rec in recs:
            if rec.subject not in people:
                continue
            columns, has = predict_recording(loaded, rec, ["gait_phase"])
            true = true_columns(loaded, rec, ["gait_phase"])["gait_phase_true"].astype(float)
            pred = columns["gait_phase"].astype(float)
            m = has & np.isfinite(true) & np.isfinite(pred)
            e = phase_error(pred[m], true[m])
            terrain = np.asarray(rec.labels["terrain"])[m]
            for t in terrains:
                errors[t].append(e[terrain == t])
        cells = []
        for t in terrains:
            e = np.concatenate(errors[t]) if errors[t] else np.zeros(0)
            cells.append(f"{np.sqrt(np.mean(e ** 2)):.2f} ({e.size})" if e.size else "-")
        lines.append(f"| {'corrected' if fix else 'as published'} | " + " | ".join(cells) + " |")
    return lines


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, default=None, help="a terrain model that never saw the flagged people")
    ap.add_argument("--phase-ckpt", type=Path, default=None, help="a gait-phase model that never saw them")
    args = hugadb_arguments(__doc__, ap)
    start = time.perf_counter()
    recs = []
    for side in ("left", "right"):
        got, _ = open_data(args.data, "hugadb", {"side": side, "fix_labels": False,
                                                "activities": ["walking", "various"]})
        recs += got
    segs = segments(recs)
    by = {k: np.array([s["ratio"] for s in segs if s["label"] == k]) for k in ("going_up", "going_down")}
    up_q1, down_q3 = float(np.percentile(by["going_up"], 25)), float(np.percentile(by["going_down"], 75))
    odd = [s for s in segs if (s["label"] == "going_down" and s["ratio"] >= up_q1)
           or (s["label"] == "going_up" and s["ratio"] <= down_q3)]
    lines = ["# HuGaDB's stair labels against the thigh's rotation", "",
             f"Measured with `{command()}` ({{seconds}} s): {len(segs)} stair segments of at"
             f" least {MIN_S} s in {len(recs)} thigh recordings (left and right, as published).", "",
             "| label | segments | ratio 5th / 50th / 95th percentile |", "|---|---|---|"]
    for k, v in by.items():
        p = np.percentile(v, [5, 50, 95])
        lines.append(f"| {k} | {v.size} | {p[0]:.2f} / {p[1]:.2f} / {p[2]:.2f} |")
    lines += ["", f"Segments that look like the other label's: going_down with a ratio ≥ {up_q1:.2f} (the ascents' lower"
              f" quartile), going_up with one ≤ {down_q3:.2f} (the descents' upper quartile):", "",
              "| recording | label | start s | seconds | ratio |", "|---|---|---|---|---|"]
    lines += [f"| {s['recording']} | {s['label']} | {s['start_s']:.1f} | {s['seconds']:.1f} | {s['ratio']:.2f} |"
              for s in odd] or ["| none | | | | |"]
    people = {r.subject for r in recs if r.recording_id in {s["recording"] for s in odd}}  # of the flagged segments
    if args.ckpt is not None and people:
        lines += model_check(args.ckpt, recs, people)
    if args.phase_ckpt is not None and people:
        lines += phase_check(args.phase_ckpt, args.data, people)
    lines[2] = lines[2].replace("{seconds}", f"{time.perf_counter() - start:.0f}")
    emit(lines, args.write)


if __name__ == "__main__":
    main()
