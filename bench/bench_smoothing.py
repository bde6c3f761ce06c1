"""Terrain decisions over time: what a causal exponential average of the terrain
probabilities gains in accuracy and costs in delay at terrain changes, on one person the model never saw.

    python bench/bench_smoothing.py --ckpt runs/hugadb_tc_user07/model.ckpt --subject 07 [--write FILE]
    python bench/bench_smoothing.py --ckpt A.ckpt --subject 01 --ckpt B.ckpt --subject 02 ...   # several people

``--ckpt``: a gait-phase + terrain model whose terrain head was calibrated on that person (see
bench/bench_calibration.py). Every recording of the person is predicted sample by sample (one window per
sample, as streaming), the probabilities pass through ``ProbabilitySmoother`` with each time constant, and
the decisions are scored on the terrain-labelled samples that did **not** train the head. The delay at a change
between two labelled terrains is the time from the labelled change to the first sample decided as the new
terrain (changes whose new terrain is never reached within 3 s count as missed).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.data.fewshot import cycle_intervals, draw  # noqa: E402
from exotask.data.specs import parse_split  # noqa: E402
from exotask.data.windowset import WindowSet  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.workflows.predict import predict_recording, smooth_probabilities  # noqa: E402
from exotask.workflows.reports import class_summary  # noqa: E402

TAUS = [0.0, 0.25, 0.5, 1.0, 2.0]


def score_person(ckpt: Path, subject: str) -> tuple[list[str], dict]:
    """Every recording of ``subject`` predicted sample by sample by ``ckpt``, its terrain probabilities smoothed
    with each time constant of ``TAUS``: the terrain names, and per time constant the confusion matrix over the
    scored samples and the delay at every change between two labelled terrains."""
    loaded = load_model(ckpt)
    rec_meta = loaded.meta["tasks"]["terrain"]
    desc = rec_meta["data"]
    recs, _ = open_data(desc["path"], desc["format"], desc["options"])
    recs = [r for r in recs if r.subject == subject]
    if not recs:
        raise SystemExit(f"{ckpt}: no recordings of subject {subject} in {desc['path']}")
    task = loaded.module.tasks["terrain"]
    names = task.class_names()
    # the samples whose windows trained the head or overlap a training cycle: the transfer's own draw, rebuilt
    # from the checkpoint's split record (the draw does not depend on the window stride)
    ws = WindowSet(recs, {"terrain": task}, loaded.pipeline.model_copy(update={"stride": 1}))
    spec = parse_split(rec_meta["split"])
    chosen = draw(cycle_intervals(ws, "terrain", spec.contact), spec.per_class, names, spec.seed, "gait cycles")
    span = int(ws.spans.max())
    unscored = np.zeros(int(ws.offsets[-1]), dtype=bool)
    for s0, e0 in zip(chosen.start, chosen.end):
        unscored[s0 : e0 + span - 1] = True  # window ends inside a training cycle or overlapping one
    offset = {r.recording_id: int(ws.offsets[i]) for i, r in enumerate(ws.recordings)}
    results = {tau: {"conf": np.zeros((len(names), len(names))), "delays": [], "missed": 0} for tau in TAUS}
    for rec in recs:
        cols, has = predict_recording(loaded, rec, ["terrain"])
        probs = np.stack([cols[f"terrain_p_{c}"] for c in names], 1)
        labels = task.labels(rec)
        idx = np.flatnonzero(has)
        runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)  # stretches of consecutive predictions
        for tau in TAUS:
            decided = np.full(rec.n_samples, -1)
            for run in runs:
                if run.size:
                    decided[run] = smooth_probabilities(probs[run], tau, rec.rate).argmax(1)
            score = labels.valid & (decided >= 0)
            score &= ~unscored[offset[rec.recording_id] : offset[rec.recording_id] + rec.n_samples]
            np.add.at(results[tau]["conf"], (labels.target[score], decided[score]), 1)
            lab = np.where(labels.valid, labels.target, -1)
            changes = np.flatnonzero((lab[1:] != lab[:-1]) & (lab[1:] >= 0) & (lab[:-1] >= 0)) + 1
            for c in changes:
                new = lab[c]
                ahead = decided[c : c + int(3 * rec.rate)]
                hit = np.flatnonzero(ahead == new)
                if hit.size:
                    results[tau]["delays"].append(1000 * hit[0] / rec.rate)
                else:
                    results[tau]["missed"] += 1
    return names, results


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, action="append", required=True,
                    help="a calibrated checkpoint (repeat it, one per --subject, for several people)")
    ap.add_argument("--subject", action="append", default=None, help="the person it was calibrated on (default 07)")
    ap.add_argument("--write", type=Path, default=None)
    args = ap.parse_args()
    subjects = args.subject or ["07"]
    if len(subjects) != len(args.ckpt):
        raise SystemExit(f"{len(args.ckpt)} --ckpt and {len(subjects)} --subject: give one subject per checkpoint")
    start = time.perf_counter()
    people = {subject: score_person(ckpt, subject) for ckpt, subject in zip(args.ckpt, subjects)}
    who = (f"Subject {subjects[0]}, model `{args.ckpt[0]}`" if len(people) == 1 else
           f"Subjects {', '.join(subjects)}, one model each")
    lines = [f"Command: `{command()}` ({time.perf_counter() - start:.0f} s). {who} (terrain head calibrated on that"
             " person; its training cycles and the windows overlapping them are not scored). Balanced accuracy and"
             " accuracy: the mean over people of each person's figure; delays: every terrain change of every person.", "",
             "| time constant s | balanced accuracy % | accuracy % | delay at a terrain change, median ms |"
             " p90 ms | changes missed (3 s) |"
             + ("" if len(people) == 1 else " balanced accuracy per person % |"),
             "|---|---|---|---|---|---|" + ("" if len(people) == 1 else "---|")]
    for tau in TAUS:
        summary = {p: class_summary(r[tau]["conf"], names) for p, (names, r) in people.items()}
        per = {p: v["balanced_accuracy"] for p, v in summary.items()}
        acc = np.mean([v["accuracy"] for v in summary.values()])
        delays = [d for _, r in people.values() for d in r[tau]["delays"]]
        missed = sum(r[tau]["missed"] for _, r in people.values())
        d = np.array(delays) if delays else np.array([np.nan])
        lines.append(f"| {tau:g} | {100 * np.mean(list(per.values())):.1f} | {100 * acc:.1f} |"
                     f" {np.median(d):.0f} | {np.percentile(d, 90):.0f} | {missed} of {len(delays) + missed} |"
                     + ("" if len(people) == 1 else " " + " ".join(f"{p} {100 * v:.1f}" for p, v in per.items()) + " |"))
    emit(lines, args.write)


if __name__ == "__main__":
    main()
