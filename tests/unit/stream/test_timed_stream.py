"""Time-aware streaming: a stream with lost packets, streamed with its time stamps, agrees with `exotask predict` on
the recorded file (which regrids); repeated or backward stamps are dropped and counted; a stream at another rate
is refused at its first window unless the predictor resamples."""

from __future__ import annotations

import numpy as np
import pytest

from exotask.model.checkpoint import load_model
from exotask.recordings.csvformat import read_recording
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.predict import predict_recording

pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
from exotask.stream import StreamError, StreamPredictor  # noqa: E402

RATE = 50.0


@pytest.fixture(scope="module")
def walk():
    """A 40-s synthetic walk of a person the model never saw."""
    return generate(SynthSettings(subjects=1, terrains=["level_walking"], cadences=[100], seconds=40.0, seed=11))[0]


def with_losses(walk, kind: str, fraction: float, seed: int):
    """The walk's kept sample indices after random or bursty packet loss (sample 0 kept), one long gap too."""
    rng = np.random.default_rng(seed)
    n = walk.n_samples
    keep = np.ones(n, dtype=bool)
    if kind == "random":
        keep[rng.random(n) < fraction] = False
    else:  # bursts of 2-8 packets
        lost = 0
        while lost < fraction * n:
            start, size = int(rng.integers(1, n - 10)), int(rng.integers(2, 9))
            keep[start : start + size] = False
            lost = int((~keep).sum())
    keep[1200:1215] = False  # 0.3 s: longer than the 0.2 s the reader fills
    keep[0] = keep[-1] = True
    return np.flatnonzero(keep)


def as_csv(walk, kept, path):
    rows = [f"{i / RATE:.6f}," + ",".join(f"{v:.6g}" for v in walk.imu[i]) for i in kept]
    path.write_text("time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n" + "\n".join(rows) + "\n")
    return np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64)


@pytest.mark.parametrize("kind, fraction", [("random", 0.01), ("random", 0.2), ("bursty", 0.05), ("bursty", 0.2)])
def test_a_lossy_stream_with_time_stamps_agrees_with_predict_on_the_file(exported, walk, tmp_path, kind, fraction):
    ckpt, onnx_path, _ = exported
    kept = with_losses(walk, kind, fraction, seed=int(fraction * 100))
    table = as_csv(walk, kept, tmp_path / "walk.csv")
    rec = read_recording(tmp_path / "walk.csv")  # the offline reader regrids
    assert rec.n_samples == walk.n_samples
    columns, has = predict_recording(load_model(ckpt), rec, ["gait_phase", "terrain"])
    stream = StreamPredictor(onnx_path)
    agree = 0
    for t, x in zip(table[:, 0], table[:, 1:]):
        k = int(round(t * RATE))
        out = stream.update(x, t)
        if out is None:
            agree += not has[k]
            continue
        d = abs(out["gait_phase"] - columns["gait_phase"][k]) if has[k] else 0.0
        same = (out["window_ok"] == has[k]) and (not has[k] or (min(d, 100 - d) <= 0.05
                                                                 and out["terrain"] == columns["terrain"][k]))
        agree += same
    assert agree >= 0.999 * len(kept), (agree, len(kept))
    counts = stream.counts
    assert counts["received"] == len(kept) and counts["lost"] == walk.n_samples - len(kept)
    assert counts["filled"] + counts["masked"] == counts["lost"] and counts["masked"] >= 15 and counts["dropped"] == 0


def test_repeated_and_backward_time_stamps_are_dropped_and_counted(exported, walk):
    stream = StreamPredictor(exported[1])
    t = np.arange(200) / RATE
    for i in range(200):
        out = stream.update(walk.imu[i], t[i])
        if i in (150, 160):
            again = stream.update(walk.imu[i] * 100, t[i])  # a retransmission: the same time again
            back = stream.update(walk.imu[i], t[i] - 0.5)  # a clock that jumped back
            assert again == out and back == out  # the last output, unchanged
    stream.update(walk.imu[0], float("nan"))
    assert stream.counts["dropped"] == 5 and stream.counts["received"] == 200


def test_another_rate_is_refused_at_the_first_window_unless_resampled(exported, walk):
    fast = StreamPredictor(exported[1])
    window = fast.window
    with pytest.raises(StreamError, match="time stamps come at 100 Hz, the model runs at 50 Hz"):
        for i in range(3 * window):
            fast.update(walk.imu[i // 2], i / 100.0)
    resampling = StreamPredictor(exported[1], resample=True)
    outs = [resampling.update(walk.imu[i // 2], i / 100.0) for i in range(3 * window)]
    assert outs[-1] is not None and outs[-1]["window_ok"] and resampling.seen == int(np.floor((3 * window - 1) / 2)) + 1


def test_the_stream_fills_gaps_up_to_the_same_length_as_the_offline_reader():
    from exotask import stream
    from exotask.recordings import csvformat

    assert stream.MAX_FILL_S == csvformat.MAX_FILL_S  # parity with `exotask predict` rests on it

