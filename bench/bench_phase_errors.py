"""Where in the gait cycle unseen-subject gait-phase errors lie, per terrain: from the runs of a leave-one-subject-out
experiment, each run's model on its own test person.

    python bench/bench_phase_errors.py --runs results/hugadb-gait-phase-loso/subject [--runs MORE ...]
        [--data ../shared/data/hugadb] [--detector toe_prominence=0 ...] [--write FILE.md]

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

``--runs`` may be given more than once (e.g. the folds of extra seeds). When several runs test the same person (the
same fold with other seeds), the per-person figures pool their samples, and a last table gives each run's RMSE per
person, their mean and spread, and the RMSE of the runs' ensemble (the circular mean of their predictions).
``--exported`` also exports each such person's runs as one ONNX graph (``exotask export --ckpt A --ckpt B ...``, the
ensemble as the robot runs it) and scores that graph's output on the same samples (the recordings must be in the
models' sensor frame, as HuGaDB's are).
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
from report import circular_mean, command, emit, phase_error  # noqa: E402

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
    run: str = ""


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
              "| person | run | recording | first sample | duration s | stance | RMSE % | share of the person's descent"
              " error |", "|---|---|---|---|---|---|---|---|"]
    for c in descent:  # a person tested by several runs: its error pooled over them, each cycle once per run
        total = sum(x.sse for x in groups[(c.subject, c.terrain)])
        lines.append(f"| {c.subject} | {c.run} | {c.recording} | {c.start} | {c.seconds:.2f} | {c.stance:.2f} |"
                     f" {np.sqrt(c.sse / c.samples):.1f} | {100 * c.sse / total:.0f} % |")
    return lines


def seed_table(by_run: dict[tuple[str, str, str], list[np.ndarray]],
               ensemble: dict[tuple[str, str], list[np.ndarray]],
               graph: dict[tuple[str, str], list[np.ndarray]] | None = None) -> list[str]:
    """Report lines: per person tested by several runs, each run's RMSE (per sample) on every terrain, their mean ±
    std over runs and the RMSE of the runs' ensemble (and of the exported ensemble graph, ``graph``); nothing when
    every person has one run."""
    runs: dict[str, list[str]] = defaultdict(list)
    for subject, run, _ in by_run:
        if run not in runs[subject]:
            runs[subject].append(run)
    several = sorted(p for p, r in runs.items() if len(r) > 1)
    if not several:
        return []

    def rmse(parts: list[np.ndarray]) -> float:
        e = np.concatenate(parts) if parts else np.zeros(0)
        return float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")

    lines = ["", "Per person tested by several runs (seeds of its fold), RMSE % per sample: each run, their mean ± std"
             " over runs (sample std), and the runs' ensemble (the circular mean of their predictions):", "",
             "| person | terrain | runs | each run | mean ± std | ensemble |" + (" exported graph |" if graph else ""),
             "|---|---|---|---|---|---|" + ("---|" if graph else "")]
    for p in several:
        for t in ("all",) + TERRAINS:
            each = [rmse(by_run.get((p, r, t), [])) for r in runs[p]]
            if all(np.isnan(each)):
                continue
            lines.append(f"| {p} | {t} | {', '.join(r.removeprefix('seed') for r in runs[p])} |"
                         f" {' / '.join(f'{x:.2f}' for x in each)} | {np.nanmean(each):.2f} ± {np.nanstd(each, ddof=1):.2f} |"
                         f" {rmse(ensemble.get((p, t), [])):.2f} |"
                         + (f" {rmse(graph.get((p, t), [])):.2f} |" if graph else ""))
    return lines


def exported_ensembles(testers: dict[str, list[Path]], scored: dict[str, tuple], recs: dict[str, object],
                       ensemble_pred: dict[str, np.ndarray]) -> tuple[dict[tuple[str, str], list[np.ndarray]], float]:
    """Per person tested by several runs: their checkpoints exported as one ONNX graph and run on the window that
    ends at every sample of the person's recordings; its errors where the runs' ensemble has a prediction (per
    person and terrain), and the largest difference from that ensemble's phase (%, circular)."""
    import tempfile

    from exotask.deploy.export import export_model
    from exotask.stream import StreamPredictor

    errors: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    largest = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for subject, runs in sorted(testers.items()):
            if len(runs) < 2:
                continue
            path = Path(tmp) / f"{subject}.onnx"
            export_model([r / "model.ckpt" for r in runs], path)
            predictor = StreamPredictor(path, threads=2)
            n = predictor.window
            phase_at = list(predictor.tasks).index("gait_phase")
            for source, (who, true, terrain) in scored.items():
                if who != subject:
                    continue
                rec = recs[source]
                windows = np.lib.stride_tricks.sliding_window_view(rec.imu.astype(np.float32), (n, 6))[:, 0]
                pred = np.full(rec.n_samples, np.nan)
                for at in range(0, len(windows), 4096):
                    pred[n - 1 + at : n - 1 + at + 4096] = predictor.predict_windows(windows[at : at + 4096])[phase_at]
                have = ~np.isnan(ensemble_pred[source]) & ~np.isnan(true)
                if not have.any():
                    continue
                err = np.where(have, phase_error(pred, true), np.nan)
                largest = max(largest, float(np.nanmax(np.abs(phase_error(pred[have], ensemble_pred[source][have])))))
                errors[(subject, "all")].append(err[have])
                for t in TERRAINS:
                    errors[(subject, t)].append(err[have & (terrain == t)])
    return errors, largest


def relabelled(loaded, contact: ContactSettings, changed: list[str]):
    """The model with its gait-phase labels made by ``contact``'s foot-event detector, when settings were changed."""
    if changed:
        task = loaded.module.tasks["gait_phase"]
        task.options = task.options.model_copy(update={"contact": task.options.contact.model_copy(update={"foot": contact.foot})})
    return loaded


def main() -> None:
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "hugadb"
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, action="append", required=True,
                    help="folder of seed*/ run folders; repeatable")
    ap.add_argument("--data", type=Path, default=shared)
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--detector", action="append", default=[], metavar="NAME=VALUE",
                    help="a foot-event detector setting to label with (FootEventSettings); repeatable")
    ap.add_argument("--exported", action="store_true",
                    help="also export each person's runs as one ensemble ONNX graph and score it on the same samples")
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
    # each run once, however it is reached (a folder of links to other folders' runs, or the same folder twice)
    runs = sorted({p.resolve(): p for folder in args.runs for p in folder.glob("seed*")
                   if (p / "model.ckpt").is_file()}.values())
    names = [r.name for r in runs]
    label = {r: r.name if names.count(r.name) == 1 else str(r) for r in runs}  # seed0 of two experiments: their paths
    if not runs:
        raise SystemExit(f"no run folders with model.ckpt under {', '.join(map(str, args.runs))}")
    by_run: dict[tuple[str, str, str], list[np.ndarray]] = defaultdict(list)
    predicted: dict[str, list[np.ndarray]] = defaultdict(list)  # recording -> every run's predictions of it
    scored: dict[str, tuple[str, np.ndarray, np.ndarray]] = {}  # recording -> subject, labels, terrain
    tested_by_run = []  # every run's test people, for the note on people tested more than once
    testers: dict[str, list[Path]] = defaultdict(list)  # person -> the runs that test them
    for run in runs:
        tested = json.loads((run / "metrics.json").read_text()).get("test_subjects", [])
        tested_by_run += tested
        for subject in tested:
            testers[subject].append(run)
        loaded = relabelled(load_model(run / "model.ckpt"), contact, args.detector)
        for rec in (r for r in recs if r.subject in tested):
            true = true_columns(loaded, rec, ["gait_phase"]).get("gait_phase_true")
            if true is None:
                continue
            pred = predict_recording(loaded, rec, ["gait_phase"])[0]["gait_phase"]
            true = true.astype(float)
            terrain = rec.labels.get("terrain", np.full(rec.n_samples, ""))
            m = ~np.isnan(pred) & ~np.isnan(true)
            err = phase_error(pred, true)  # circular, % of the cycle (NaN where either is)
            for t in TERRAINS:
                k = m & (terrain == t)
                errors[t].append(err[k])
                phases[t].append(true[k])
                person[(rec.subject, t)].append(err[k])
                by_run[(rec.subject, label[run], t)].append(err[k])
            person[(rec.subject, "all")].append(err[m])
            by_run[(rec.subject, label[run], "all")].append(err[m])
            predicted[str(rec.source)].append(pred)
            if str(rec.source) in scored and not np.array_equal(scored[str(rec.source)][1], true, equal_nan=True):
                raise SystemExit(f"{rec.source}: the runs label it differently; an ensemble needs the same labels")
            scored[str(rec.source)] = (rec.subject, true, terrain)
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
                                           (e - f) / (e - s), float(np.sum(c ** 2)), int(c.size), label[run]))
            for t in TERRAINS:
                k = m & (terrain == t) & ~np.isnan(straight)
                linear[t].append(phase_error(pred[k], straight[k]))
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
    again = (" People tested by several runs count once per run in the tables above the last."
             if len(set(tested_by_run)) < len(tested_by_run) else "")
    lines = [f"Measured with `{command()}` ({len(runs)} runs).{again}", "",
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
    lines += ["", "RMSE % per person tested (every labelled sample of the person, its fold's model; pooled over the"
              " fold's runs when several test it):", "",
              "| terrain | " + " | ".join(people) + " |", "|---|" + "---|" * len(people)]
    for t in ("all",) + TERRAINS:
        cells = []
        for p in people:
            e = np.concatenate(person[(p, t)]) if person.get((p, t)) else np.zeros(0)
            cells.append(f"{np.sqrt(np.mean(e ** 2)):.2f}" if e.size else "-")
        lines.append(f"| {t} | " + " | ".join(cells) + " |")
    lines += worst_cycles(worst)
    ensemble: dict[tuple[str, str], list[np.ndarray]] = defaultdict(list)
    ensemble_pred: dict[str, np.ndarray] = {}
    for source, preds in predicted.items():
        subject, true, terrain = scored[source]
        ensemble_pred[source] = circular_mean(np.stack(preds), axis=0) % 100.0  # the runs' ensemble
        err = phase_error(ensemble_pred[source], true)
        m = ~np.isnan(err)
        ensemble[(subject, "all")].append(err[m])
        for t in TERRAINS:
            ensemble[(subject, t)].append(err[m & (terrain == t)])
    graph = None
    if args.exported:
        graph, largest = exported_ensembles(testers, scored, {str(r.source): r for r in recs}, ensemble_pred)
        if graph:
            print(f"The exported graphs against the runs' ensemble: at most {largest:.3g} % apart (circular)")
    lines += seed_table(by_run, ensemble, graph)
    if graph:
        lines += ["", f"Exported graph: each person's runs as one ONNX file (`exotask export --ckpt` of every run),"
                  f" run on the window ending at every sample; at most {largest:.2g} % from the runs' ensemble"
                  " on the same samples."]
    emit(lines, args.write)


if __name__ == "__main__":
    main()
