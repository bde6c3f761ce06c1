"""exotask's streaming predictor inside an opensourceleg soft-real-time loop, at the IMU's rate (200 Hz here).

An opensourceleg IMU (``ReplayIMU``: a subclass of the SDK's ``IMUBase`` that plays a recorded walk, one sample
per ``update()``, so it runs without hardware; swap in ``LordMicrostrainIMU`` or ``BNO055`` on the leg) feeds
``exotask.stream.StreamPredictor`` once per tick of the SDK's ``SoftRealtimeLoop``; each tick's gait phase and
terrain are what a controller would act on. At the end it reports, as JSON, the ticks, the overruns (ticks whose
work, reading the IMU and predicting, took longer than the period), the missed ticks (begun more than 1.5 periods
after the previous one), the loop's measured rate, the work's p50/p99/max and the predictor's counters::

    python exo_loop.py model_200hz.onnx walk.csv --seconds 10 --loss 0.02 --outputs out.csv

``model_200hz.onnx`` is ``exotask export --rate 200``; ``walk.csv`` has the columns ``time,acc_x,acc_y,acc_z,
gyro_x,gyro_y,gyro_z`` (m/s², rad/s, the sensor's own frame). ``--loss`` drops that fraction of the IMU's packets
at random, as a lossy bus would: the predictor puts the survivors back on its grid by their time stamps.

Runs in its own environment (opensourceleg 3.5 pins numpy < 2, exotask's training stack does not): the streaming
side of exotask needs only numpy and onnxruntime (``pip install --no-deps exotask`` or the repository on
``PYTHONPATH``); see README.md beside this file.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from opensourceleg.sensors.base import IMUBase
from opensourceleg.utilities import SoftRealtimeLoop

from exotask.stream import StreamError, StreamPredictor


class ReplayIMU(IMUBase):
    """An opensourceleg IMU that plays recorded samples: one per ``update()``, each with its time stamp; a packet
    lost on the bus (``loss``) leaves the previous sample in place and ``fresh`` False."""

    def __init__(self, tag: str, times: np.ndarray, samples: np.ndarray, loss: float = 0.0, seed: int = 0):
        super().__init__(tag=tag, offline=False)
        self._times, self._samples = times, samples
        self._lost = np.random.default_rng(seed).random(len(times)) < loss
        self._i = -1
        self._streaming = False
        self.fresh = False

    def start(self) -> None:
        self._streaming = True

    def stop(self) -> None:
        self._streaming = False

    def update(self) -> None:
        self._i += 1
        self.fresh = self._i < len(self._times) and not self._lost[self._i]

    @property
    def is_streaming(self) -> bool:
        return self._streaming

    @property
    def done(self) -> bool:
        return self._i >= len(self._times) - 1

    @property
    def data(self) -> dict[str, float]:
        return dict(zip(("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z"), self.sample.tolist()))

    @property
    def sample(self) -> np.ndarray:
        return self._samples[min(self._i, len(self._samples) - 1)]

    @property
    def timestamp(self) -> float:
        return float(self._times[min(self._i, len(self._times) - 1)])

    # the six channels the SDK's IMUBase declares, each a column of the newest sample
    acc_x = property(lambda self: float(self.sample[0]))
    acc_y = property(lambda self: float(self.sample[1]))
    acc_z = property(lambda self: float(self.sample[2]))
    gyro_x = property(lambda self: float(self.sample[3]))
    gyro_y = property(lambda self: float(self.sample[4]))
    gyro_z = property(lambda self: float(self.sample[5]))


def run(model: Path, walk: Path, seconds: float, loss: float, outputs: Path | None, seed: int = 0) -> dict:
    predictor = StreamPredictor(model)
    table = np.loadtxt(walk, delimiter=",", skiprows=1, dtype=np.float64)
    n = min(len(table), int(round(seconds * predictor.rate)))
    imu = ReplayIMU("thigh", table[:n, 0], table[:n, 1:7], loss=loss, seed=seed)
    dt = 1.0 / predictor.rate
    # the SDK's default timing (each tick dt after the previous one); its maintain_original_phase=True mode sleeps
    # twice per tick in opensourceleg 3.5 (ticks come in pairs, 2 dt apart)
    loop = SoftRealtimeLoop(dt=dt, report=False)
    work, starts, rows = [], [], []
    with imu:
        for _ in loop:
            begun = time.monotonic()
            starts.append(begun)
            imu.update()
            out = None
            if imu.fresh:
                sample = [imu.acc_x, imu.acc_y, imu.acc_z, imu.gyro_x, imu.gyro_y, imu.gyro_z]
                out = predictor.update(sample, imu.timestamp)
            work.append(time.monotonic() - begun)
            if out is not None:
                terrain = next((k for k in out if f"{k}_p" in out), None)
                rows.append((imu.timestamp, out["gait_phase"], out.get(terrain, ""), int(out["window_ok"])))
            if imu.done:
                loop.stop()
    if outputs is not None:
        outputs.write_text("time,gait_phase,terrain,window_ok\n"
                           + "".join(f"{t:.6f},{p:.6f},{c},{ok}\n" for t, p, c, ok in rows))
    work_ms, period = np.array(work) * 1e3, np.diff(starts)
    return {"rate_hz": predictor.rate, "ticks": len(work), "outputs": len(rows),
            "overruns": int((work_ms > dt * 1e3).sum()), "missed_ticks": int((period > 1.5 * dt).sum()),
            "loop_rate_hz": float(1.0 / period.mean()) if len(period) else None,
            "work_ms": {"p50": float(np.percentile(work_ms, 50)), "p99": float(np.percentile(work_ms, 99)),
                        "max": float(work_ms.max())},
            "counts": dict(predictor.counts)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", type=Path, help="an ONNX file from `exotask export` (at the IMU's rate)")
    ap.add_argument("walk", type=Path, help="CSV: time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z")
    ap.add_argument("--seconds", type=float, default=10.0, help="how long to run (at most the walk's length)")
    ap.add_argument("--loss", type=float, default=0.0, help="fraction of the IMU's packets lost on the bus")
    ap.add_argument("--seed", type=int, default=0, help="seed of the lost packets")
    ap.add_argument("--outputs", type=Path, help="write each tick's outputs here (CSV)")
    args = ap.parse_args(argv)
    try:
        report = run(args.model, args.walk, args.seconds, args.loss, args.outputs, args.seed)
    except (StreamError, OSError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
