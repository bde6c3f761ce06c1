"""Where a gait-phase model fails on one person: RMSE per labelled gait cycle, and a figure of the foot signal, the
labels and the model's output over the person's recording.

    python bench/bench_person_cycles.py --ckpt RUN/model.ckpt --subject 05 [--data ../shared/data/hugadb]
        [--write FILE.md] [--plot FILE.png]

Every labelled sample of the person's left-leg `walking` and `various` recordings is predicted (one window per
sample, as `exotask predict` does). Per cycle (foot-off to foot-off): its duration against the person's median,
its stance fraction and the circular RMSE of the model against the cycle's labels.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from report import command, emit, phase_error  # noqa: E402

from exotask.contracts.reader import open_data  # noqa: E402
from exotask.gait.contact import ContactSettings, recording_cycles  # noqa: E402
from exotask.gait.foot_imu import detect  # noqa: E402
from exotask.model.checkpoint import load_model  # noqa: E402
from exotask.workflows import plots  # noqa: E402
from exotask.workflows.predict import predict_recording, true_columns  # noqa: E402


def main() -> None:
    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "hugadb"
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ckpt", type=Path, required=True)
    ap.add_argument("--subject", required=True)
    ap.add_argument("--data", type=Path, default=shared)
    ap.add_argument("--write", type=Path, default=None)
    ap.add_argument("--plot", type=Path, default=None)
    args = ap.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"HuGaDB not found at {args.data}; pass --data")
    loaded = load_model(args.ckpt)
    recs, _ = open_data(args.data, "hugadb", {"side": "left", "activities": ["walking", "various"]})
    mine = [r for r in recs if r.subject == args.subject]
    lines = [f"Measured with `{command()}`.", "",
             "| recording | cycle (s) | duration s | × median | stance | RMSE % |", "|---|---|---|---|---|---|"]
    shown = None
    for rec in mine:
        cols, _ = predict_recording(loaded, rec, ["gait_phase"])
        pred = cols["gait_phase"]
        true = true_columns(loaded, rec, ["gait_phase"]).get("gait_phase_true")
        if true is None:
            continue
        true = true.astype(float)
        cyc = recording_cycles(rec, ContactSettings())
        if not len(cyc):
            continue
        median = np.median(cyc.end - cyc.start)
        for s, f, e in zip(cyc.start, cyc.strike, cyc.end):
            m = np.zeros(rec.n_samples, dtype=bool)
            m[s:e] = True
            m &= ~np.isnan(pred) & ~np.isnan(true)
            if not m.any():
                continue
            err = phase_error(pred[m], true[m])
            lines.append(f"| {rec.recording_id} | {s / rec.rate:.2f}–{e / rec.rate:.2f} | {(e - s) / rec.rate:.2f} |"
                         f" {(e - s) / median:.2f} | {(e - f) / (e - s):.2f} | {np.sqrt(np.mean(err ** 2)):.1f} |")
        shown = shown or (rec, pred, true, cyc)
    emit(lines, args.write)
    if args.plot and shown is not None:
        rec, pred, true, cyc = shown
        t = np.arange(rec.n_samples) / rec.rate
        lo, hi = max(cyc.start[0] - int(rec.rate), 0), min(cyc.end[-1] + int(rec.rate), rec.n_samples)
        fig, (ax1, ax2) = plots.new_figure(11, 6, nrows=2, sharex=True)
        ev = detect(rec.foot_imu[:, :3], rec.foot_imu[:, 3:], rec.rate)
        ax1.plot(t[lo:hi], ev.sagittal[lo:hi], color="k", lw=1, label="foot sagittal angular rate (rad/s)")
        for s in cyc.start:
            ax1.axvline(s / rec.rate, color="tab:red", lw=0.8)
        ax1.plot([], [], color="tab:red", label="foot-off (cycle start)")
        ax1.legend(fontsize=8, loc="upper right")
        ax1.set_title(f"{rec.recording_id}: subject {rec.subject}, model {args.ckpt.parent.name}", fontsize=10)
        ax2.plot(t[lo:hi], true[lo:hi], color="k", lw=1.5, label="label (foot-IMU events)")
        ax2.plot(t[lo:hi], pred[lo:hi], color="tab:purple", lw=1, label="model")
        ax2.set_ylabel("gait phase (%)")
        ax2.set_xlabel("time (s)")
        ax2.legend(fontsize=8, loc="upper right")
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
        plots.save(fig, args.plot)
        print(f"Wrote {args.plot}")


if __name__ == "__main__":
    main()
