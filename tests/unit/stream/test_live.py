"""Live input end to end over loopback: a test outlet streams a synthetic walk over LSL, `exotask stream --source
lsl:NAME --publish OUT` predicts from it in another process, and the test reads the predictions back; LSL's
discovery is kept on this machine (tests/fixtures/lsl/lsl_api.cfg: ResolveScope = machine, KnownPeers =
{127.0.0.1})."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from tests.helpers import ROOT

CONFIG = ROOT / "tests" / "fixtures" / "lsl" / "lsl_api.cfg"
os.environ["LSLAPICFG"] = str(CONFIG)  # before liblsl loads: discovery on this machine only
pylsl = pytest.importorskip("pylsl", reason="live input needs pylsl: pip install 'exotask[live]'")
pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")

from exotask.live import output_channels  # noqa: E402
from exotask.recordings.synth import SynthSettings, generate  # noqa: E402
from exotask.stream import StreamPredictor  # noqa: E402


def test_an_lsl_stream_in_predictions_out(exported):
    _, onnx_path, _ = exported
    name = f"exotask-test-imu-{os.getpid()}"
    walk = generate(SynthSettings(subjects=1, terrains=["stair_ascent"], cadences=[100], seconds=10.0, seed=3))[0]
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "IMU", 6, walk.rate, pylsl.cf_float32, name))
    stop = threading.Event()

    def send():  # the sensor: 50 Hz in real time, stamped on LSL's clock
        t0 = pylsl.local_clock()
        for i in range(walk.n_samples):
            if stop.is_set():
                return
            outlet.push_sample(walk.imu[i].tolist(), t0 + i / walk.rate)
            time.sleep(max(t0 + (i + 1) / walk.rate - pylsl.local_clock(), 0))

    sender = threading.Thread(target=send, daemon=True)
    sender.start()
    env = {**os.environ, "LSLAPICFG": str(CONFIG), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "exotask.cli", "stream", "--model", str(onnx_path), "--source",
                             f"lsl:{name}", "--publish", f"{name}-out", "--seconds", "6"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        found = pylsl.resolve_byprop("name", f"{name}-out", 1, 60.0)
        assert found, proc.stderr.read() if proc.poll() is not None else "no prediction stream"
        inlet = pylsl.StreamInlet(found[0])
        got = []
        deadline = time.time() + 60
        while proc.poll() is None and time.time() < deadline:
            chunk, _ = inlet.pull_chunk(timeout=0.2)
            got += chunk
        out, err = proc.communicate(timeout=60)
    finally:
        stop.set()
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    channels = output_channels(StreamPredictor(onnx_path))
    assert found[0].channel_count() == len(channels) and len(got) > 50, (len(got), out)
    values = np.array(got)
    assert np.isfinite(values).all() and set(np.unique(values[:, -1])) <= {0.0, 1.0}
    p = values[:, channels.index("terrain_p_level_walking"):channels.index("terrain_p_stair_descent") + 1]
    np.testing.assert_allclose(p.sum(axis=1), 1.0, atol=1e-4)
    assert "published" in out and "dropped 0" in out, out
