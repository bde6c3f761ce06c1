"""The opensourceleg example (examples/opensourceleg/exo_loop.py): the SDK's IMU class (a replayed walk, no
hardware) feeds StreamPredictor in the SDK's soft-real-time loop at 200 Hz, with lost packets; it reports ticks,
overruns and the predictor's counters, and its outputs are the predictor's on the same received samples.

The example runs in an environment of its own (opensourceleg 3.5 pins numpy < 2): ``examples/opensourceleg/.venv``,
made from its requirements.txt on first use (from the package registry; the test skips, saying so, when it
cannot be made)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")

from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402

ROOT = Path(__file__).parents[2]
EXAMPLE = ROOT / "examples" / "opensourceleg"
RATE = 200.0


@pytest.fixture(scope="module")
def example_python() -> Path:
    env = EXAMPLE / ".venv"
    python = env / "bin" / "python"
    if not python.is_file():
        made = subprocess.run([sys.executable, "-m", "venv", str(env)], capture_output=True, text=True)
        if made.returncode == 0:
            made = subprocess.run([str(python), "-m", "pip", "install", "-q", "-r", str(EXAMPLE / "requirements.txt")],
                                  capture_output=True, text=True, timeout=600)
        if made.returncode != 0:
            import shutil

            shutil.rmtree(env, ignore_errors=True)
            pytest.skip(f"the example's environment could not be made: {made.stderr.strip().splitlines()[-1:]}")
    return python


@pytest.fixture(scope="module")
def model_200hz(two_task_ckpt, tmp_path_factory) -> Path:
    from exotask.deploy.export import export_model

    out = tmp_path_factory.mktemp("osl") / "model_200hz.onnx"
    export_model(two_task_ckpt, out, rate=RATE)
    return out


def test_the_sdks_loop_feeds_the_predictor_at_200_hz_and_reports_its_overruns(example_python, model_200hz,
                                                                             tmp_path):
    walk = generate(SynthSettings(subjects=1, terrains=["level_walking"], cadences=[100], seconds=6.0, seed=4,
                                  rate=RATE))[0]
    table = np.column_stack([np.arange(walk.n_samples) / RATE, walk.imu])
    np.savetxt(tmp_path / "walk.csv", table, delimiter=",", fmt="%.7g", comments="",
               header="time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z")
    table = np.loadtxt(tmp_path / "walk.csv", delimiter=",", skiprows=1)
    seconds, loss, seed = 4.0, 0.05, 3
    done = subprocess.run([str(example_python), str(EXAMPLE / "exo_loop.py"), str(model_200hz),
                           str(tmp_path / "walk.csv"), "--seconds", str(seconds), "--loss", str(loss), "--seed",
                           str(seed), "--outputs", str(tmp_path / "out.csv")],
                          capture_output=True, text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    ticks = int(seconds * RATE)
    assert report["rate_hz"] == RATE and report["ticks"] == ticks
    assert 0 <= report["overruns"] <= ticks and 0 <= report["missed_ticks"] < ticks
    assert report["work_ms"]["p50"] > 0 and 100 < report["loop_rate_hz"] < 250

    # the same received samples (the example's lost packets: its seeded draw) through the predictor here
    lost = np.random.default_rng(seed).random(ticks) < loss
    counts = report["counts"]
    assert counts["received"] == int((~lost).sum()) and counts["dropped"] == 0
    assert counts["lost"] == counts["filled"] + counts["masked"] > 0
    predictor = StreamPredictor(model_200hz)
    expected = []
    for i in np.flatnonzero(~lost):
        out = predictor.update(table[i, 1:], float(table[i, 0]))
        if out is not None:
            expected.append((out["gait_phase"], out["terrain"], int(out["window_ok"])))
    got = np.genfromtxt(tmp_path / "out.csv", delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert len(got) == len(expected) == report["outputs"] > 0
    d = np.abs(got["gait_phase"] - np.array([e[0] for e in expected]))
    assert np.minimum(d, 100 - d).max() < 1e-3
    assert list(got["terrain"]) == [e[1] for e in expected]
    assert list(got["window_ok"]) == [e[2] for e in expected]
