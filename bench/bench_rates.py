"""The robot's own sampling rate: a model trained at 50 Hz, exported at 100, 200 and 500 Hz (``exotask export
--rate``), on recordings generated natively at each rate, so the test is not an interpolation the graph undoes.

    python bench/bench_rates.py [--epochs 8] [--rates 50,100,200,500] [--out results/robot-rate]

1. ``exotask fit --tasks gait_phase,terrain --config configs/joint.yaml --epochs E`` on the built-in synthetic set
   (5 people, 50 Hz);
2. per rate: three other people (synthetic seed 99) generated at that rate, the model exported at that rate, every
   window ending every 0.1 s through ``StreamPredictor.predict_windows`` (the deployed graph: the pipeline's
   resampling matrix for that rate, the backbone, the heads): gait-phase RMSE (% of the cycle, circular) against
   the generator's own event times (:func:`true_phase`) and terrain balanced accuracy against the labels, and the update latency of ``StreamPredictor.update`` (2,000
   updates after 200 of warm-up, one thread);
3. writes ``README.md`` in ``--out``: the table and the differences from the model's own rate.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def true_phase(truth, n: int, rate: float, fsp_percent: float = 40.0) -> np.ndarray:
    """Gait phase (%) at every sample from the generator's own event times (foot-off 0 %, foot-strike 40 %, linear
    between), NaN outside complete cycles: the same truth at every rate, free of the events' quantisation to the
    samples (at 50 Hz a detected event lies up to 20 ms after the true one, at 500 Hz 2 ms)."""
    t = np.arange(n) / rate
    out = np.full(n, np.nan)
    fo, fs = np.sort(truth.flp_times), np.sort(truth.fsp_times)
    for a, b in zip(fo[:-1], fo[1:]):
        strike = fs[(fs > a) & (fs < b)]
        if strike.size != 1:
            continue
        s = strike[0]
        swing, stance = (t >= a) & (t < s), (t >= s) & (t < b)
        out[swing] = fsp_percent * (t[swing] - a) / (s - a)
        out[stance] = fsp_percent + (100 - fsp_percent) * (t[stance] - s) / (b - s)
    return out


def resampled(rec, truth_phase: np.ndarray, rate: float):
    """A recording resampled to ``rate`` (polyphase, anti-aliased by scipy), with its gait phase (unwrapped, then
    interpolated) and terrain labels (nearest earlier sample) carried onto the new grid."""
    from fractions import Fraction

    from scipy.signal import resample_poly

    from exotask.recordings.recording import Recording

    ratio = Fraction(rate / rec.rate).limit_denominator(1000)
    imu = resample_poly(rec.imu.astype(np.float64), ratio.numerator, ratio.denominator, axis=0)
    n = imu.shape[0]
    t_new, t_old = np.arange(n) / rate, np.arange(rec.n_samples) / rec.rate
    ok = np.isfinite(truth_phase)
    phase = np.full(n, np.nan)
    if ok.any():
        unwrapped = np.degrees(np.unwrap(np.radians(truth_phase[ok] * 3.6))) / 3.6
        phase = np.interp(t_new, t_old[ok], unwrapped) % 100
        phase[~(np.interp(t_new, t_old, ok.astype(float)) > 0.999)] = np.nan
    nearest = np.clip(np.searchsorted(t_old, t_new, side="right") - 1, 0, rec.n_samples - 1)
    out = Recording(rate=rate, imu=imu.astype(np.float32), labels={k: v[nearest] for k, v in rec.labels.items()},
                    subject=rec.subject, recording_id=rec.recording_id, source=rec.source)
    return out, phase


def scores(onnx: Path, loaded, recs) -> dict[str, float]:
    from exotask.stream import StreamPredictor
    from exotask.workflows.predict import true_columns

    predictor = StreamPredictor(onnx)
    n = predictor.window
    tasks = list(predictor.tasks)
    errors, right, seen = [], [], []
    for rec, truth in recs:
        true = true_columns(loaded, rec, tasks)
        if isinstance(truth, np.ndarray):  # a resampled recording's own phase truth
            true["gait_phase_true"] = truth
        step = max(int(round(0.1 * rec.rate)), 1)
        ends = np.arange(n - 1, rec.n_samples, step)
        windows = np.stack([rec.imu[e - n + 1 : e + 1] for e in ends])
        outs = dict(zip(tasks, predictor.predict_windows(windows)))
        phase_true = (truth if isinstance(truth, np.ndarray) else true_phase(truth, rec.n_samples, rec.rate))[ends]
        ok = np.isfinite(phase_true)
        d = np.abs(outs["gait_phase"].reshape(-1)[ok] - phase_true[ok])
        errors.append(np.minimum(d, 100 - d))
        classes = predictor.tasks["terrain"]["class_names"]
        terr = np.asarray(true["terrain_true"], dtype=object)[ends]
        has = np.array([t is not None for t in terr])
        right.append(np.asarray(classes, dtype=object)[outs["terrain"].argmax(axis=1)][has] == terr[has])
        seen.append(terr[has])
    err, right, seen = np.concatenate(errors), np.concatenate(right), np.concatenate(seen)
    recall = [right[seen == c].mean() for c in np.unique(seen)]
    latency = []
    stream = recs[0][0].imu
    for i in range(2200):
        t0 = time.perf_counter()
        predictor.update(stream[i % stream.shape[0]])
        if i >= 200:
            latency.append(time.perf_counter() - t0)
    lat = np.array(latency) * 1e3
    return {"rmse": float(np.sqrt(np.mean(err**2))), "balanced": float(np.mean(recall)), "windows": int(err.size),
            "p50": float(np.percentile(lat, 50)), "p99": float(np.percentile(lat, 99)), "window": n}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--rates", default="50,100,200,500")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "robot-rate")
    ap.add_argument("--reuse", action="store_true", help="score the model a previous run fitted (in --out/work)")
    ap.add_argument("--hugadb-ckpt", type=Path, help="also: this HuGaDB model on --hugadb-subject's recordings, resampled")
    ap.add_argument("--hugadb", type=Path, default=ROOT.parent / "shared" / "data" / "hugadb")
    ap.add_argument("--hugadb-subject", default="09")
    a = ap.parse_args()
    rates = [float(r) for r in a.rates.split(",")]
    work = a.out / "work"
    start = time.perf_counter()
    fit = ["fit", "--tasks", "gait_phase,terrain", "--config", "configs/joint.yaml", "--epochs", str(a.epochs),
           "--out", str(work / "joint")]
    if not (a.reuse and (work / "joint" / "model.ckpt").is_file()):
        shutil.rmtree(work, ignore_errors=True)
        work.mkdir(parents=True)
        print("$ exotask " + " ".join(fit), flush=True)
        subprocess.run([sys.executable, "-m", "exotask.cli", *fit], check=True, cwd=ROOT)
    fit_seconds = time.perf_counter() - start
    from exotask.deploy.export import export_model
    from exotask.model.checkpoint import load_model
    from exotask.recordings.synth import SynthSettings, generate_with_truth

    ckpt = work / "joint" / "model.ckpt"
    loaded = load_model(ckpt)
    rows = {}
    for rate in rates:
        recs = generate_with_truth(SynthSettings(subjects=3, seconds=20.0, rate=rate, seed=99))
        onnx = work / f"model_{rate:g}hz.onnx"
        export_model(ckpt, onnx, rate=rate)
        rows[rate] = scores(onnx, loaded, recs)
        print(f"{rate:g} Hz: {rows[rate]}", flush=True)
    hugadb_table = ""
    if a.hugadb_ckpt is not None:
        from exotask.config import DataSettings
        from exotask.contracts.reader import open_data
        from exotask.workflows.evaluate import trained_reader
        from exotask.workflows.predict import true_columns

        h = load_model(a.hugadb_ckpt)
        read = trained_reader(h.meta, DataSettings(path=str(a.hugadb)))
        person = [r for r in open_data(read.path, read.format, read.options)[0] if r.subject == a.hugadb_subject]
        own = float(person[0].rate)
        hrows = {}
        for rate in [own] + [r for r in rates if r > own]:
            recs = []
            for rec in person:
                phase = np.asarray(true_columns(h, rec, ["gait_phase"])["gait_phase_true"], dtype=float)
                recs.append((rec, phase) if rate == own else resampled(rec, phase, rate))
            onnx = work / f"hugadb_{rate:g}hz.onnx"
            export_model(a.hugadb_ckpt, onnx, rate=rate)
            hrows[rate] = scores(onnx, h, recs)
            print(f"HuGaDB {rate:g} Hz: {hrows[rate]}", flush=True)
        hb = hrows[own]
        hugadb_table = "\n".join(
            f"| {r:g} | {v['window']} | {v['rmse']:.3f} | {v['rmse'] - hb['rmse']:+.3f} | {100 * v['balanced']:.2f} |"
            f" {100 * (v['balanced'] - hb['balanced']):+.2f} | {v['windows']} |" for r, v in hrows.items())
        hugadb_table = f"""

**HuGaDB.** `python bench/bench_rates.py --hugadb-ckpt {a.hugadb_ckpt} --hugadb-subject {a.hugadb_subject}`: that
model on person {a.hugadb_subject}'s recordings (read as its training data was, {own:g} Hz), resampled to each rate
with scipy's polyphase filter (anti-aliased), the gait-phase labels of the original recordings carried onto the new
grid (unwrapped and interpolated), terrain labels of the nearest earlier sample:

| rate (Hz) | window (samples) | gait-phase RMSE (%) | Δ | terrain balanced accuracy (%) | Δ | windows |
|---|---|---|---|---|---|---|
{hugadb_table}
"""
    base = rows[rates[0]]
    table = "\n".join(
        f"| {r:g} | {v['window']} | {v['rmse']:.3f} | {v['rmse'] - base['rmse']:+.3f} | {100 * v['balanced']:.2f} |"
        f" {100 * (v['balanced'] - base['balanced']):+.2f} | {v['windows']} | {v['p50']:.3f} | {v['p99']:.3f} |"
        for r, v in rows.items())
    worst_phase = max(abs(v["rmse"] - base["rmse"]) for v in rows.values())
    worst_terrain = max(abs(100 * (v["balanced"] - base["balanced"])) for v in rows.values())
    verdict = ("within the bar (gait-phase RMSE Δ ≤ 0.2 points, terrain balanced accuracy Δ ≤ 1 point)"
               if worst_phase <= 0.2 and worst_terrain <= 1.0 else "outside the bar (gait-phase RMSE Δ ≤ 0.2 points,"
               " terrain balanced accuracy Δ ≤ 1 point)")
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "README.md").write_text(f"""# The robot's own sampling rate

**Question.** A model trained at 50 Hz, exported at the rate the robot reads its IMU (`exotask export --rate HZ`):
how accurate is it on recordings made at that rate, against its own rate?

**Command.** `python bench/bench_rates.py --epochs {a.epochs} --rates {a.rates}` (the fit {fit_seconds / 60:.1f} min
{"(reused from the previous run: `--reuse`)" if a.reuse else ""}, the scoring {(time.perf_counter() - start - fit_seconds) / 60:.1f} min on this machine's 2 CPU cores, {time.strftime('%Y-%m-%d')}). It fits `exotask fit --tasks gait_phase,terrain --config
configs/joint.yaml --epochs {a.epochs}` on the built-in synthetic set (5 people at 50 Hz, seed 0), then for each rate
generates three other people (synthetic seed 99, 20 s per terrain and cadence) natively at that rate, exports the
model at that rate and scores every window ending every 0.1 s through `StreamPredictor.predict_windows`, the gait
phase against the generator's own event times (the same truth at every rate: events detected from the foot
sensor are quantised to the samples, up to 20 ms late at 50 Hz and 2 ms at 500 Hz, which alone made the error
grow by 0.25 points from 50 to 500 Hz when the detected events were the truth), the terrain against its labels. Latency:
`StreamPredictor.update`, one onnxruntime thread, 2,000 updates after 200 of warm-up.

| rate (Hz) | window (samples) | gait-phase RMSE (%) | Δ | terrain balanced accuracy (%) | Δ | windows | update p50 (ms) | p99 (ms) |
|---|---|---|---|---|---|---|---|---|
{table}

**Conclusion.** The largest differences from the model's own rate are {worst_phase:.3f} points of gait-phase RMSE
and {worst_terrain:.2f} points of terrain balanced accuracy: {verdict}. The deployed graph resamples each window
to the pipeline's fixed length with one constant matrix (low-passed by a box of 5 samples inside the window before
the 500 Hz window's 4-fold decimation, anti-aliasing), so the latency grows only a little with the window's
samples.{hugadb_table}""")
    print(f"Wrote {a.out / 'README.md'}")


if __name__ == "__main__":
    main()
