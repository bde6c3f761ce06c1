"""Where in the gait cycle unseen-subject gait-phase errors lie, per terrain: from the runs of a leave-one-subject-out
experiment, each run's model on its own test person.

    python bench/bench_phase_errors.py --runs results/hugadb-gait-phase-loso/subject [--data ../shared/data/hugadb]
        [--detector toe_prominence=0 ...] [--write FILE.md]

For every run folder (``seed*/`` with ``model.ckpt`` and ``metrics.json`` naming its test subjects), every labelled
sample of the test person's left-leg `walking` and `various` recordings is predicted (one window per sample).
Errors (model − label, circular, % of the cycle) are pooled over people per terrain and per tenth of the cycle
(by the label): RMSE and bias (mean signed error); RMSE per person tested too. Also per terrain: the median cycle
duration and stance fraction of the labels, the share of each person's error in its worst cycles (and the worst
descent cycles), the share of the training people's labelled samples (of the first run), and the RMSE of
the same predictions against labels that run linearly from foot-off to foot-off (no foot-strike anchor at 40 %):
if the error falls there, it is the foot-strike's place in the cycle the model cannot follow. ``--detector NAME=VALUE``
labels with a foot-event detector setting changed (``FootEventSettings``; e.g. ``toe_prominence=0``, the detector
before its toe-first landing rule), for every model.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from bench_gait_events import detector_settings  # noqa: E402
from report import command, emit  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.gait.contact import ContactSettings, recording_cycles  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.workflows.predict import predict_recording, true_columns  # noqa: E402

TERRAINS = ("level_walking", "stair_ascent", "stair_descent")


class Cycle(NamedTuple):
    """One labelled cycle of a test person within one terrain, and its squared error."""

    subject: str
    terrain: str
    recording: str
    start: int
    seconds: float
    stance: float
    sse: float
    samples: int


def worst_cycles(cycles: list[Cycle], top: int = 8) -> list[str]:
    """Report lines: per person and terrain, the share of its squared error in its worst cycle and in its worst
    tenth of cycles (an error made of a few cycles points at their labels); then the worst cycles of stair descent."""
    groups: dict[tuple[str, str], list[Cycle]] = defaultdict(list)
    for c in cycles:
        groups[(c.subject, c.terrain)].append(c)
    people = sorted({p for p, _ in groups})
    lines = ["", "Share of a person's squared error on a terrain in its worst cycle / its worst tenth of cycles"
             " (cycles wholly on the terrain):", "",
             "| terrain | " + " | ".join(people) + " |", "|---|" + "---|" * len(people)]
    for t in TERRAINS:
        cells = []
        for p in people:
            g = sorted(groups.get((p, t), []), key=lambda c: -c.sse)
            total = sum(c.sse for c in g)
            tenth = sum(c.sse for c in g[: max(1, len(g) // 10)])
            cells.append(f"{100 * g[0].sse / total:.0f} / {100 * tenth / total:.0f} %" if total > 0 else "-")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    descent = sorted((c for c in cycles if c.terrain == "stair_descent"), key=lambda c: -c.sse)[:top]
    lines += ["", "The worst cycles of stair descent:", "",
              "| person | recording | first sample | duration s | stance | RMSE % | share of the person's descent error |",
              "|---|---|---|---|---|---|---|"]
    for c in descent:
        total = sum(x.sse for x in groups[(c.subject, c.terrain)])
        lines.append(f"| {c.subject} | {c.recording} | {c.start} | {c.seconds:.2f} | {c.stance:.2f} |"
                     f" {np.sqrt(c.sse / c.samples):.1f} | {100 * c.sse / total:.0f} % |")
    return lines


def relabelled(loaded, contact: ContactSettings, changed: list[str]):
    """The model with its gait-phase labels made by ``contact``'s foot-event detector, when settings were changed."""
    if changed:
        task = loaded.module.tasks["gait_phase"]
        task.options = task.options.model_copy(update={"contact": task.options.contact.model_copy(update={"foot": contact.foot})})
    return loaded


def main() -> None:
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "hugadb"
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="folder of seed*/ run folders")
    ap.add_argument("--data", type=Path, default=shared)
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--detector", action="append", default=[], metavar="NAME=VALUE",
                    help="a foot-event detector setting to label with (FootEventSettings); repeatable")
    args = ap.parse_args()
    contact = ContactSettings(foot=detector_settings(args.detector))
    if not args.data.is_dir():
        raise SystemExit(f"HuGaDB not found at {args.data}; pass --data")
    recs, _ = open_data(args.data, "hugadb", {"side": "left", "activities": ["walking", "various"]})
    errors: dict[str, list[np.ndarray]] = defaultdict(list)
    linear: dict[str, list[np.ndarray]] = defaultdict(list)
    phases: dict[str, list[np.ndarray]] = defaultdict(list)
    cycles: dict[str, list[tuple[float, float]]] = defaultdict(list)
    samples: dict[str, int] = defaultdict(int)
    person: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    worst: list[Cycle] = []
    runs = sorted(p for p in args.runs.glob("seed*") if (p / "model.ckpt").is_file())
    if not runs:
        raise SystemExit(f"no run folders with model.ckpt under {args.runs}")
    for run in runs:
        tested = json.loads((run / "metrics.json").read_text()).get("test_subjects", [])
        loaded = relabelled(load_model(run / "model.ckpt"), contact, args.detector)
        for rec in (r for r in recs if r.subject in tested):
            true = true_columns(loaded, rec, ["gait_phase"]).get("gait_phase_true")
            if true is None:
                continue
            pred = predict_recording(loaded, rec, ["gait_phase"])[0]["gait_phase"]
            true = true.astype(float)
            terrain = rec.labels.get("terrain", np.full(rec.n_samples, ""))
            m = ~np.isnan(pred) & ~np.isnan(true)
            err = (pred - true + 50.0) % 100.0 - 50.0  # circular, % of the cycle (NaN where either is)
            for t in TERRAINS:
                k = m & (terrain == t)
                errors[t].append(err[k])
                phases[t].append(true[k])
                person[(rec.subject, t)].append(err[k])
            person[(rec.subject, "all")].append(err[m])
            cyc = recording_cycles(rec, contact)
            straight = np.full(rec.n_samples, np.nan)
            for s, f, e in zip(cyc.start, cyc.strike, cyc.end):
                straight[s:e] = 100.0 * np.arange(e - s) / (e - s)
                t = terrain[s:e]
                if (t == t[0]).all() and t[0] in TERRAINS:
                    cycles[t[0]].append(((e - s) / rec.rate, (e - f) / (e - s)))
                    c = err[s:e][m[s:e]]
                    if c.size:
                        worst.append(Cycle(rec.subject, t[0], Path(str(rec.source)).name, int(s), (e - s) / rec.rate,
                                           (e - f) / (e - s), float(np.sum(c ** 2)), int(c.size)))
            for t in TERRAINS:
                k = m & (terrain == t) & ~np.isnan(straight)
                linear[t].append((pred[k] - straight[k] + 50.0) % 100.0 - 50.0)
    first = json.loads((runs[0] / "metrics.json").read_text()).get("test_subjects", [])
    labeller = relabelled(load_model(runs[0] / "model.ckpt"), contact, args.detector)  # its task's label function: loaded once, not per recording
    for rec in (r for r in recs if r.subject not in first):
        true = true_columns(labeller, rec, ["gait_phase"]).get("gait_phase_true")
        if true is None:
            continue
        terrain = rec.labels.get("terrain", np.full(rec.n_samples, ""))
        for t in TERRAINS:
            samples[t] += int((~np.isnan(true.astype(float)) & (terrain == t)).sum())
    total = sum(samples.values()) or 1
    lines = [f"Measured with `{command()}` ({len(runs)} runs).", "",
             "| terrain | test samples | RMSE % | bias % | RMSE against foot-off-to-foot-off labels % | cycles |"
             " median duration s | median stance | share of training samples (first run) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for t in TERRAINS:
        e = np.concatenate(errors[t]) if errors[t] else np.zeros(0)
        c = np.array(cycles[t]) if cycles[t] else np.zeros((0, 2))
        if e.size == 0:
            continue
        lin = np.concatenate(linear[t])
        lines.append(f"| {t} | {e.size} | {np.sqrt(np.mean(e ** 2)):.2f} | {e.mean():+.2f} |"
                     f" {np.sqrt(np.mean(lin ** 2)):.2f} | {len(c)} |"
                     f" {np.median(c[:, 0]):.2f} | {np.median(c[:, 1]):.3f} | {100 * samples[t] / total:.1f} % |")
    lines += ["", "RMSE (bias) per tenth of the cycle, by the label's phase (foot-off 0 %, foot-strike 40 %):", "",
              "| terrain | " + " | ".join(f"{10 * i}–{10 * i + 10} %" for i in range(10)) + " |",
              "|---|" + "---|" * 10]
    for t in TERRAINS:
        if not errors[t]:
            continue
        e, p = np.concatenate(errors[t]), np.concatenate(phases[t])
        cells = []
        for i in range(10):
            k = (p >= 10 * i) & (p < 10 * i + 10)
            cells.append(f"{np.sqrt(np.mean(e[k] ** 2)):.1f} ({e[k].mean():+.1f})" if k.any() else "-")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    people = sorted({p for p, _ in person})
    lines += ["", "RMSE % per person tested (every labelled sample of the person, its fold's model):", "",
              "| terrain | " + " | ".join(people) + " |", "|---|" + "---|" * len(people)]
    for t in ("all",) + TERRAINS:
        cells = []
        for p in people:
            e = np.concatenate(person[(p, t)]) if person.get((p, t)) else np.zeros(0)
            cells.append(f"{np.sqrt(np.mean(e ** 2)):.2f}" if e.size else "-")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    lines += worst_cycles(worst)
    emit(lines, args.write)


if __name__ == "__main__":
    main()
