"""Live sensor input: an IMU streamed over Lab Streaming Layer (LSL) into a :class:`~exotask.stream.StreamPredictor`,
and its predictions published as an LSL outlet, the way labs wire sensors and controllers together.

Needs ``pylsl`` (``pip install 'exotask[live]'``; its wheel carries liblsl); imports numpy, pylsl and the streaming
predictor only. The source's LSL time stamps go to ``StreamPredictor.update(sample, t)``, so lost packets and a
stream at another rate are handled as in :mod:`exotask.stream`. ``exotask stream --model M --source lsl:NAME
[--publish NAME] [--seconds S]`` runs it from the command line.

An LSL stream of IMU samples has 6 float channels in the model's input order (acc x, y, z in m/s², gyro x, y, z
in rad/s, or the units and axes the model's export says: ``meta["input"]["frame"]``). The published stream has one
channel per output: each regression value (``gait_phase``), each class probability (``terrain_p_<class>``) and
``window_ok`` (1 or 0), stamped with the time of the sample it answers for.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .stream import StreamError, StreamPredictor


def _pylsl():
    try:
        import pylsl
    except ImportError:
        raise StreamError("live input needs pylsl: pip install pylsl (or 'exotask[live]')") from None
    return pylsl


class LslSource:
    """The first LSL stream named ``name`` (6 channels), resolved within ``timeout`` seconds."""

    def __init__(self, name: str, timeout: float = 5.0):
        pylsl = _pylsl()
        found = pylsl.resolve_byprop("name", name, 1, timeout)
        if not found:
            raise StreamError(f"no LSL stream named '{name}' found within {timeout:g} s (is its outlet running, on a"
                              " network LSL can see? see LSLAPICFG)")
        info = found[0]
        if info.channel_count() != 6:
            raise StreamError(f"LSL stream '{name}' has {info.channel_count()} channels; an IMU stream has 6 (acc x, y,"
                              " z, gyro x, y, z)")
        self.name, self.rate = name, float(info.nominal_srate())
        self.inlet = pylsl.StreamInlet(info, max_buflen=10)
        self.inlet.open_stream(timeout=timeout)

    def pull(self, timeout: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
        """The samples that arrived (``(k, 6)``) and their LSL time stamps (``(k,)``); k may be 0."""
        chunk, stamps = self.inlet.pull_chunk(timeout=timeout)
        if not stamps:
            return np.zeros((0, 6), dtype=np.float32), np.zeros(0)
        return np.asarray(chunk, dtype=np.float32), np.asarray(stamps, dtype=np.float64)

    def close(self) -> None:
        self.inlet.close_stream()


def output_channels(predictor: StreamPredictor) -> list[str]:
    """The channels a published prediction stream has, in order."""
    names = []
    for task, spec in predictor.tasks.items():
        classes = spec["class_names"]
        names += [f"{task}_p_{c}" for c in classes] if classes is not None else [task]
    return names + ["window_ok"]


class LslPublisher:
    """An LSL outlet named ``name`` publishing every output of ``predictor`` (:func:`output_channels`)."""

    def __init__(self, name: str, predictor: StreamPredictor):
        pylsl = _pylsl()
        self.channels = output_channels(predictor)
        self.tasks = predictor.tasks
        info = pylsl.StreamInfo(name, "exotask-predictions", len(self.channels), predictor.rate, pylsl.cf_float32,
                                f"exotask-{name}")
        labels = info.desc().append_child("channels")
        for c in self.channels:
            labels.append_child("channel").append_child_value("label", c)
        self.outlet = pylsl.StreamOutlet(info)

    def push(self, out: dict[str, Any], stamp: float) -> None:
        values: list[float] = []
        for task, spec in self.tasks.items():
            if spec["class_names"] is not None:
                values += [float(out[f"{task}_p"][c]) for c in spec["class_names"]]
            else:
                values.append(float(np.ravel(out[task])[0]))
        values.append(1.0 if out["window_ok"] else 0.0)
        self.outlet.push_sample(values, stamp)


@dataclass
class LiveReport:
    """What a live run did: samples received, outputs made and published, the predictor's counters, the update
    latency percentiles (ms) and how long it ran."""

    samples: int = 0
    outputs: int = 0
    published: int = 0
    seconds: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    latency_ms: dict[str, float] = field(default_factory=dict)


def run_live(predictor: StreamPredictor, source: LslSource, seconds: float, publisher: LslPublisher | None = None,
             on_output: Callable[[float, dict[str, Any]], None] | None = None) -> LiveReport:
    """Feed ``source``'s samples, with their time stamps, to ``predictor`` one by one for ``seconds``; publish every
    output (``publisher``) and hand it to ``on_output(stamp, out)``."""
    report, latency = LiveReport(), []
    start = time.perf_counter()
    while time.perf_counter() - start < seconds:
        samples, stamps = source.pull(timeout=min(0.1, max(seconds - (time.perf_counter() - start), 0.0)))
        for x, t in zip(samples, stamps):
            t0 = time.perf_counter()
            out = predictor.update(x, float(t))
            latency.append(time.perf_counter() - t0)
            report.samples += 1
            if out is None:
                continue
            report.outputs += 1
            if publisher is not None:
                publisher.push(out, float(t))
                report.published += 1
            if on_output is not None:
                on_output(float(t), out)
    report.seconds = time.perf_counter() - start
    report.counts = dict(predictor.counts)
    if latency:
        ms = np.array(latency) * 1e3
        report.latency_ms = {q: float(np.percentile(ms, int(q[1:]))) for q in ("p50", "p90", "p99")}
    return report
