"""exotask's gait-phase model beside the field's own estimators, on the same unseen people and the same samples:
the phase estimators installed under ``exotask.estimators`` (contrib/exotask-baselines: an adaptive oscillator
on the thigh, the time since the last strike from the foot IMU or the thigh gyro) and a causal TCN trained on the
same windows (bench/peer_tcn.py).

    python bench/bench_peers.py --runs results/peers/work/exotask/subject [--data ../shared/data/hugadb]
        [--variant NAME=DIR ...] [--estimators NAME,...|none] [--no-tcn] [--tcn-epochs N] [--no-tune]
        [--json FILE] [--write FILE.md]

``--variant NAME=DIR``: another exotask recipe's leave-one-subject-out runs (the same people as folds), scored
beside the first as method NAME; ``NAME=DIR,DIR2,...`` (folders of other seeds of the same folds): where several
runs test the same person, their ensemble (``exotask predict --ckpt A --ckpt B ...``, each task's outputs combined
as the exported ensemble graph combines them). ``--runs``: the run folders (``seed*/`` with ``model.ckpt`` and ``metrics.json``) of a leave-one-subject-out
``exotask experiment gait-phase``; each fold's split is the one its exotask model was trained on. Per fold, every
estimator is fit on that fold's training people only (with the model's own gait-phase labels); with tuning (the
default) its main settings are picked from a small grid (``GRID``) by its RMSE on those training people (nothing is
chosen on the person it is tested on). The TCN trains on that fold's training recordings and labels with the exotask
run's seed, sensor-rotation augmentation and learning rate (its own chunks, batch and epochs: bench/peer_tcn.py).

Scored: every labelled sample of the test person's recordings (as ``bench/bench_phase_errors.py``: one window per
sample) at which **every** method has an output. A method without an output at a labelled sample (an oscillator
warming up, a timer before its second strike or after a pause, no full window yet) is counted per method, and
those samples are left out for all. RMSE is circular, in % of the gait cycle; per person, then mean ± std over
people, per terrain; each method's ratio to exotask's model is its RMSE over exotask's on the same person.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from peer_tcn import TCNSettings, parameter_count, predict_tcn, train_tcn  # noqa: E402
from report import command, emit, phase_error  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.contracts.registry import discover_estimators  # noqa: E402
from exotask.data.augment import AugmentSettings  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.workflows.predict import predict_recording, true_columns  # noqa: E402

TERRAINS = ("level_walking", "stair_ascent", "stair_descent")
EXOTASK, TCN = "exotask", "causal_tcn"
#: the candidate settings of each estimator, one chosen per fold on that fold's training people
GRID = {
    "adaptive_oscillator": [{"nu_phi": g, "nu_omega": g} for g in (2.5, 5.0, 10.0, 20.0)],
    "strike_timer_foot": [{"peak_fraction": f} for f in (0.2, 0.3, 0.4, 0.5)],
    "strike_timer_thigh": [{"peak_fraction": f} for f in (0.3, 0.4, 0.5, 0.6)],
}


def rmse(pred: np.ndarray, true: np.ndarray) -> float:
    e = phase_error(pred, true)
    return float(np.sqrt(np.mean(e ** 2))) if e.size else float("nan")


def fit_estimator(registry, name: str, train, phases, tune: bool):
    """The estimator ``name`` fit on the training recordings; with ``tune``, its GRID setting chosen by the RMSE on
    those recordings. Returns (estimator, chosen options, seconds)."""
    t0 = time.perf_counter()
    grid = GRID.get(name, [{}]) if tune else [{}]
    best = None
    for options in grid:
        est = registry.build(name, options, "bench_peers")
        est.fit(train, phases)
        if len(grid) == 1:
            best = (0.0, est, options)
            break
        errs = []
        for rec, ph in zip(train, phases):
            p = est.run(rec)
            k = np.isfinite(p) & np.isfinite(ph)
            errs.append(phase_error(p[k], ph[k]))
        e = np.concatenate(errs)
        score = float(np.sqrt(np.mean(e ** 2))) if e.size else float("inf")
        if best is None or score < best[0]:
            best = (score, est, options)
    return best[1], best[2], time.perf_counter() - t0


def main() -> None:
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "hugadb"
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=Path, required=True, help="folder of seed*/ run folders (one per fold)")
    ap.add_argument("--data", type=Path, default=shared, help="the HuGaDB folder")
    ap.add_argument("--estimators", default="", help="comma-separated estimator names (default: every one installed)")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=DIR",
                    help="another exotask experiment's run folders (the same folds) scored as method NAME; repeatable")
    ap.add_argument("--no-tcn", action="store_true", help="leave the TCN peer out")
    ap.add_argument("--tcn-epochs", type=int, default=None, help="the TCN's passes over the training samples"
                    " (default: TCNSettings.epochs)")
    ap.add_argument("--no-tune", action="store_true", help="every estimator with its default settings")
    ap.add_argument("--json", type=Path, default=None, help="also write every figure as JSON")
    ap.add_argument("--write", type=Path, default=None, help="also write the report to this file")
    args = ap.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"HuGaDB not found at {args.data}; pass --data")
    runs = sorted(p for p in args.runs.glob("seed*") if (p / "model.ckpt").is_file())
    if not runs:
        raise SystemExit(f"no run folders with model.ckpt under {args.runs}")
    registry = discover_estimators()
    names = [] if args.estimators == "none" else [n for n in args.estimators.split(",") if n] or registry.names()
    variants = {}
    for pair in args.variant:
        vname, sep, vdir = pair.partition("=")
        if not sep or not vname:
            raise SystemExit(f"--variant {pair!r}: expected NAME=DIR")
        found: dict[tuple, list[Path]] = defaultdict(list)
        for folder in vdir.split(","):
            for run in sorted(Path(folder).glob("seed*")):
                if (run / "model.ckpt").is_file() and run.resolve() not in {r.resolve() for rs in found.values() for r in rs}:
                    found[tuple(json.loads((run / "metrics.json").read_text()).get("test_subjects", []))].append(run)
        if not found:
            raise SystemExit(f"--variant {vname}: no run folders with model.ckpt under {vdir}")
        variants[vname] = found
    for n in names:
        registry.get(n)  # an unknown name: one line
    started = time.perf_counter()
    first = load_model(runs[0] / "model.ckpt")
    data_cfg = first.meta["config"]["data"]
    recs, _ = open_data(args.data, data_cfg["format"], data_cfg["options"])
    labels: dict[str, np.ndarray] = {}
    for rec in recs:  # the models' own labels (one label function for every fold: checked below)
        true = true_columns(first, rec, ["gait_phase"]).get("gait_phase_true")
        if true is not None:
            labels[rec.recording_id] = true.astype(float)
    labelled = [r for r in recs if r.recording_id in labels and np.isfinite(labels[r.recording_id]).any()]
    methods = [EXOTASK, *variants, *([] if args.no_tcn else [TCN]), *names]
    # per person: per method the predictions on every test recording; plus labels and terrains
    folds, per_sample = [], defaultdict(lambda: defaultdict(list))
    for run in runs:
        metrics = json.loads((run / "metrics.json").read_text())
        tested = metrics.get("test_subjects", [])
        loaded = load_model(run / "model.ckpt")
        if loaded.meta["tasks"]["gait_phase"] != first.meta["tasks"]["gait_phase"]:
            raise SystemExit(f"{run}: its gait-phase task is not the first run's; the runs must share labels")
        train = [r for r in labelled if r.subject not in tested]
        test = [r for r in labelled if r.subject in tested]
        fold = {"run": run.name, "test_subjects": tested, "train_subjects": sorted({r.subject for r in train}),
                "seconds": {}, "options": {}}
        preds: dict[str, list[np.ndarray]] = defaultdict(list)
        t0 = time.perf_counter()
        for rec in test:
            preds[EXOTASK].append(predict_recording(loaded, rec, ["gait_phase"])[0]["gait_phase"].astype(float))
        fold["seconds"][EXOTASK] = {"predict": time.perf_counter() - t0}
        for vname, found in variants.items():
            if tuple(tested) not in found:
                raise SystemExit(f"--variant {vname}: no run tested on {'+'.join(tested)}")
            other = [load_model(r / "model.ckpt") for r in found[tuple(tested)]]  # several: their ensemble
            fold.setdefault("variant_runs", {})[vname] = [str(r) for r in found[tuple(tested)]]
            t0 = time.perf_counter()
            for rec in test:
                preds[vname].append(predict_recording(other, rec, ["gait_phase"])[0]["gait_phase"].astype(float))
            fold["seconds"][vname] = {"predict": time.perf_counter() - t0}
        if not args.no_tcn:
            cfg = loaded.meta["config"]["train"]
            s = TCNSettings(epochs=args.tcn_epochs or TCNSettings.epochs, lr=cfg["lr"])
            t0 = time.perf_counter()
            net = train_tcn(train, [labels[r.recording_id] for r in train],
                            AugmentSettings.model_validate(cfg.get("augment") or {}),
                            seed=int(metrics["split"]["seed"]), s=s)
            t1 = time.perf_counter()
            for rec in test:
                preds[TCN].append(predict_tcn(net, rec))
            fold["seconds"][TCN] = {"fit": t1 - t0, "predict": time.perf_counter() - t1}
            fold["tcn"] = {"parameters": parameter_count(net), "receptive_field": net.receptive_field,
                           "epochs": s.epochs, "chunk": s.chunk, "batch_size": s.batch_size}
        for name in names:
            needs = registry.plugin_class(name).needs
            usable = [r for r in train if all(getattr(r, s, None) is not None for s in needs)]
            est, options, fit_s = fit_estimator(registry, name, usable, [labels[r.recording_id] for r in usable],
                                                not args.no_tune)
            t0 = time.perf_counter()
            samples = 0
            for rec in test:
                preds[name].append(est.run(rec))
                samples += rec.n_samples
            fold["seconds"][name] = {"fit": fit_s, "predict": time.perf_counter() - t0,
                                     "us_per_sample": 1e6 * (time.perf_counter() - t0) / max(samples, 1)}
            fold["options"][name] = options
        person = "+".join(tested)
        for i, rec in enumerate(test):
            true = labels[rec.recording_id]
            terrain = rec.labels.get("terrain", np.full(rec.n_samples, ""))
            has = np.isfinite(true)
            common = has.copy()
            for m in methods:
                common &= np.isfinite(preds[m][i])
            d = per_sample[person]
            d["true"].append(true[common])
            d["terrain"].append(terrain[common])
            d["warm"].append(np.arange(rec.n_samples)[common] / rec.rate)
            d["labelled"].append(np.array([has.sum()]))
            for m in methods:
                d[m].append(preds[m][i][common])
                d["missing:" + m].append(np.array([int((has & ~np.isfinite(preds[m][i])).sum())]))
        folds.append(fold)
        print(f"{run.name}: person {person} done ({time.perf_counter() - started:.0f} s)", flush=True)
    report, lines = build_report(per_sample, methods, folds, runs, args, time.perf_counter() - started)
    emit(lines, args.write)
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")


def build_report(per_sample, methods, folds, runs, args, seconds):
    people = sorted(per_sample)
    joined = {p: {k: np.concatenate(v) for k, v in per_sample[p].items()} for p in people}
    table: dict[str, dict[str, dict[str, float]]] = {}  # person → terrain ("all" too) → method → RMSE
    counts: dict[str, dict[str, int]] = {}
    for p in people:
        d = joined[p]
        table[p], counts[p] = {}, {"scored": int(d["true"].size), "labelled": int(d["labelled"].sum())}
        for m in methods:
            counts[p]["missing:" + m] = int(d["missing:" + m].sum())
        for t in ("all", *TERRAINS):
            k = np.ones(d["true"].size, bool) if t == "all" else d["terrain"] == t
            if k.sum() < 50:  # fewer than ~1 s of a terrain: no figure
                continue
            table[p][t] = {m: rmse(d[m][k], d["true"][k]) for m in methods}
            counts[p][t] = int(k.sum())
    pooled = {}
    for t in ("all", *TERRAINS):
        keep = [(joined[p]["terrain"] == t) | (t == "all") for p in people]
        pooled[t] = {m: rmse(np.concatenate([joined[p][m][k] for p, k in zip(people, keep)]),
                             np.concatenate([joined[p]["true"][k] for p, k in zip(people, keep)])) for m in methods}
    report = {"command": command(), "runs": [str(r) for r in runs], "methods": methods, "per_person": table,
              "counts": counts, "pooled_per_sample": pooled, "folds": folds, "seconds": seconds}

    def mean_std(values):
        v = np.array([x for x in values if np.isfinite(x)])
        return (f"{v.mean():.2f} ± {v.std(ddof=1):.2f}" if v.size > 1 else f"{v.mean():.2f}") if v.size else "-"

    lines = [f"Measured with `{command()}`: {len(runs)} folds (leave one subject out), {seconds / 60:.1f} min.", "",
             "RMSE in % of the gait cycle on the same samples for every method (per person; then mean ± std over"
             " people, and each method's RMSE over exotask's on the same person, mean ± std).", ""]
    for t in ("all", *TERRAINS):
        have = [p for p in people if t in table[p]]
        if not have:
            continue
        lines += [f"**{t.replace('_', ' ') if t != 'all' else 'all terrains'}**", "",
                  "| person | samples | " + " | ".join(methods) + " |", "|---|---|" + "---|" * len(methods)]
        for p in have:
            lines.append(f"| {p} | {counts[p][t]} | " + " | ".join(f"{table[p][t][m]:.2f}" for m in methods) + " |")
        lines.append("| mean ± std | | " + " | ".join(mean_std([table[p][t][m] for p in have]) for m in methods)
                     + " |")
        lines.append("| ratio to exotask | | " + " | ".join(
            mean_std([table[p][t][m] / table[p][t][EXOTASK] for p in have]) for m in methods) + " |")
        lines.append("| pooled over samples | | " + " | ".join(f"{pooled[t][m]:.2f}" for m in methods) + " |")
        lines.append("")
    lines += ["Labelled samples each method has no output for (left out for every method):", "",
              "| person | labelled | scored | " + " | ".join(methods) + " |", "|---|---|---|" + "---|" * len(methods)]
    for p in people:
        c = counts[p]
        lines.append(f"| {p} | {c['labelled']} | {c['scored']} | " + " | ".join(
            f"{c['missing:' + m]} ({100 * c['missing:' + m] / max(c['labelled'], 1):.1f} %)" for m in methods) + " |")
    lines += ["", "Time per fold (s; fit on the training people, predict the test person; estimators: µs per sample):",
              "", "| run | person | " + " | ".join(methods) + " |", "|---|---|" + "---|" * len(methods)]
    for f in folds:
        cells = []
        for m in methods:
            s = f["seconds"].get(m, {})
            cell = f"fit {s['fit']:.0f}, " if "fit" in s else ""
            cell += f"predict {s['predict']:.1f}" if "predict" in s else "-"
            if "us_per_sample" in s:
                cell += f" ({s['us_per_sample']:.0f} µs/sample)"
            cells.append(cell)
        lines.append(f"| {f['run']} | {'+'.join(f['test_subjects'])} | " + " | ".join(cells) + " |")
    tuned = sorted({n for f in folds for n, o in f["options"].items() if o})
    if tuned:
        lines += ["", "Settings chosen on each fold's training people (among the candidates; columns: the fold's test person):", "",
                  "| estimator | candidates | " + " | ".join("+".join(f["test_subjects"]) for f in folds) + " |",
                  "|---|---|" + "---|" * len(folds)]
        for n in tuned:
            cands = "; ".join(", ".join(f"{k} {v:g}" for k, v in o.items()) for o in GRID.get(n, []))
            lines.append(f"| {n} | {cands} | " + " | ".join(
                ", ".join(f"{v:g}" for v in f["options"].get(n, {}).values()) for f in folds) + " |")
    several = sorted({v for f in folds for v, rs in f.get("variant_runs", {}).items() if len(rs) > 1})
    if several:
        lines += ["", "Variants of several runs per fold, scored as their ensemble (each task's outputs combined as"
                  " `exotask export --ckpt A --ckpt B ...` combines them): " + "; ".join(
                      f"{v}: " + ", ".join(f"{'+'.join(f['test_subjects'])} {len(f['variant_runs'][v])} runs"
                                           for f in folds if v in f.get("variant_runs", {})) for v in several) + "."]
    if folds and "tcn" in folds[0]:
        t = folds[0]["tcn"]
        lines += ["", f"TCN: {t['parameters']} parameters, receptive field {t['receptive_field']} samples,"
                  f" {t['epochs']} epochs of chunks of {t['chunk']} samples, {t['batch_size']} per batch."]
    return report, lines


if __name__ == "__main__":
    main()
