"""Streaming inference for an exoskeleton's control loop: one sample in, every task's decoded output out.

``StreamPredictor(path)`` runs a model written by ``exotask export`` with onnxruntime; this module imports
only numpy and onnxruntime (no torch, no Lightning), so it runs on a small embedded computer::

    from exotask.stream import StreamPredictor

    predictor = StreamPredictor("model.onnx")
    for sample in imu_samples():                  # (6,): acc x/y/z m/s², gyro x/y/z rad/s, sensor frame
        out = predictor.update(sample)            # None until a full window has arrived
        if out is not None:
            phase, terrain = out["gait_phase"], out["terrain"]

The window is kept in a ring buffer allocated once (each sample is written twice, so the newest window is
always one contiguous slice: no copy, no allocation per sample). ``update`` also takes a block ``(k, 6)`` of
samples and answers for the newest one (one model run per call).

Time: ``update(sample, t)`` takes the sample's time stamp (seconds, any origin). Lost samples are then put back on
the model's grid as the offline reader does (``exotask predict`` on the recorded file): a gap up to ``MAX_FILL_S``
(0.2 s) is filled by linear interpolation; a longer one is filled too, but no output is ``window_ok`` until a
full clean window has passed. A time stamp that repeats or goes back is dropped and counted, never an exception
inside a control loop. A stream whose rate differs from the model's by more than ``RATE_TOLERANCE`` (5 %) is
refused at its first window, unless the predictor was made with ``resample=True``: then samples are resampled
by time onto the model's grid. ``predictor.counts`` says how many samples were received, lost, filled, masked
(in long gaps) and dropped.

Non-finite input: a NaN or infinite value never reaches the model. The channel's last finite value is held
in its place (0 before any finite value), and ``out["window_ok"]`` is False for as long as a held value lies
inside the window (the next ``window_samples`` updates), so a controller can fall back to a safe behaviour;
outputs stay finite and recover by themselves once the window is clean again.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .deploy import window as lite_window
from .deploy.format import FORMAT, LITERT_FORMAT, LITERT_METADATA, METADATA_KEY
from .errors import ExotaskError


class StreamError(ExotaskError):
    """A model file or a sample that a stream predictor cannot use."""


#: gaps up to this long are filled by interpolation (as the offline CSV reader does); longer ones are masked
MAX_FILL_S = 0.2
#: a stream's rate (from its time stamps) may differ from the model's by this fraction
RATE_TOLERANCE = 0.05


class _Clock:
    """Time stamps → the samples to push on the model's grid (a rate of ``rate`` Hz from the first stamp), with
    the counters of what was received, lost, filled, masked and dropped."""

    def __init__(self, rate: float, check_after: int, resample: bool):
        self.rate, self.check_after, self.resample = rate, check_after, resample
        self.max_fill = int(round(MAX_FILL_S * rate))
        self.counts = {"received": 0, "lost": 0, "filled": 0, "masked": 0, "dropped": 0}
        self.reset()

    def reset(self) -> None:
        self.t0: float | None = None
        self.t_last: float | None = None
        self.k_last = -1
        self.x_last: np.ndarray | None = None
        self.stamps: list[float] = []
        self.checked = False
        for k in self.counts:
            self.counts[k] = 0

    def step(self, x: np.ndarray, t: float) -> tuple[list[np.ndarray], int | None]:
        """The samples to push for sample ``x`` at time ``t`` (oldest first) and, when they close a gap too long to
        fill, how many of them come after it (None: no such gap)."""
        if not np.isfinite(t) or (self.t_last is not None and t <= self.t_last):
            self.counts["dropped"] += 1
            return [], None
        self.counts["received"] += 1
        if not (self.checked or self.resample):  # kept only until the first window's rate check
            self.stamps.append(float(t))
        if self.t0 is None:
            self.t0, self.t_last, self.k_last, self.x_last = float(t), float(t), 0, x.copy()
            return [x], None
        if self.resample:
            return self._resampled(x, float(t))
        k = int(round((t - self.t0) * self.rate))
        if k <= self.k_last:  # a second sample for one grid slot
            self.counts["dropped"] += 1
            return [], None
        gap = k - self.k_last - 1
        out = self._between(x, gap)
        masked = gap > self.max_fill
        self.counts["lost"] += gap
        self.counts["masked" if masked else "filled"] += gap
        self.t_last, self.k_last, self.x_last = float(t), k, x.copy()
        return out, (1 if masked else None)  # the sample itself is real, the gap before it is not

    def _between(self, x: np.ndarray, gap: int) -> list[np.ndarray]:
        """``gap`` samples interpolated between the last sample and ``x``, then ``x`` (at most a window's worth of
        a long gap: older ones would leave the ring anyway)."""
        if gap <= 0:
            return [x]
        first = max(1, gap + 1 - self.check_after)
        w = np.arange(first, gap + 1, dtype=np.float64) / (gap + 1)
        filled = (self.x_last[None, :] * (1 - w[:, None]) + x[None, :] * w[:, None]).astype(np.float32)
        return [*filled, x]

    def _resampled(self, x: np.ndarray, t: float) -> tuple[list[np.ndarray], int | None]:
        k_new = int(np.floor((t - self.t0) * self.rate + 1e-9))
        out = []
        for k in range(max(self.k_last + 1, k_new - self.check_after), k_new + 1):
            g = self.t0 + k / self.rate
            w = (g - self.t_last) / (t - self.t_last)
            out.append((self.x_last * (1 - w) + x * w).astype(np.float32))
        masked = t - self.t_last > MAX_FILL_S
        if masked:
            self.counts["masked"] += len(out)
        if out:
            self.k_last = k_new
        self.t_last, self.x_last = t, x.copy()
        return out, (0 if masked and out else None)  # every grid sample lies in the gap

    def check_rate(self) -> None:
        """At the first window: the stream's rate (its median interval) against the model's."""
        if self.checked or self.resample or len(self.stamps) < 3:
            return
        self.checked = True
        dt = np.diff(np.array(self.stamps))
        measured = 1.0 / float(np.median(dt[dt > 0]))
        if abs(measured / self.rate - 1) > RATE_TOLERANCE:
            raise StreamError(f"the stream's time stamps come at {measured:.4g} Hz, the model runs at {self.rate:g} Hz;"
                              " export it at the stream's rate (exotask export --rate HZ) or make the predictor with"
                              " resample=True")


def _onnxruntime():
    try:
        import onnxruntime
    except ImportError:
        raise StreamError("streaming needs onnxruntime: pip install onnxruntime (or 'exotask[deploy]')") from None
    return onnxruntime


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """The description ``exotask export`` stored in an ONNX or LiteRT file (one-line error for any other file)."""
    p = Path(path)
    if not p.is_file():
        raise StreamError(f"model file {p} does not exist")
    if p.suffix == ".tflite":
        return _litert_metadata(p.read_bytes(), p)
    ort = _onnxruntime()
    try:
        props = ort.InferenceSession(str(p), providers=["CPUExecutionProvider"]).get_modelmeta().custom_metadata_map
    except Exception as exc:  # not ONNX at all
        raise StreamError(f"{p}: not an ONNX model ({type(exc).__name__})") from None
    return _metadata(props, p)


def _litert_metadata(data: bytes, p: Path) -> dict[str, Any]:
    """The ``exotask`` metadata entry of a LiteRT flatbuffer (read with LiteRT's own schema)."""
    try:
        from ai_edge_litert import schema_py_generated as fb
    except ImportError:
        raise StreamError("a .tflite model needs LiteRT: pip install ai-edge-litert") from None
    try:
        if data[4:8] != b"TFL3":
            raise ValueError("no TFL3 identifier")
        model = fb.Model.GetRootAs(data, 0)
        entries = {model.Metadata(i).Name(): model.Metadata(i).Buffer() for i in range(model.MetadataLength())}
        buffer = entries.get(LITERT_METADATA.encode())
        if buffer is None:
            raise StreamError(f"{p}: a LiteRT model that exotask did not write (no '{LITERT_METADATA}' metadata);"
                              " export one with `exotask export --out model.tflite`")
        meta = json.loads(model.Buffers(buffer).DataAsNumpy().tobytes())
    except StreamError:
        raise
    except Exception as exc:  # noqa: BLE001 - not a flatbuffer, or a truncated one
        raise StreamError(f"{p}: not a LiteRT model ({type(exc).__name__})") from None
    if meta.get("format") != LITERT_FORMAT:
        raise StreamError(f"{p}: metadata format {meta.get('format')!r} is not {LITERT_FORMAT!r}")
    return meta


class _LiteModel:
    """A ``.tflite`` written by ``exotask export``, run by LiteRT's interpreter with the input pipeline and the
    decodings of :mod:`exotask.deploy.window` around it (the flatbuffer holds the backbone and heads)."""

    def __init__(self, p: Path, threads: int):
        data = p.read_bytes()
        self.meta = _litert_metadata(data, p)
        from ai_edge_litert.interpreter import Interpreter

        try:
            self.interpreter = Interpreter(model_content=data, num_threads=threads)
            self.interpreter.allocate_tensors()
        except Exception as exc:  # noqa: BLE001
            raise StreamError(f"{p}: not a LiteRT model LiteRT can run ({type(exc).__name__})") from None
        self.io = lite_window.LiteIO(self.meta["litert"], list(self.meta["tasks"]))
        self.inputs = [d["index"] for d in self.interpreter.get_input_details()]
        self.outputs = [d["index"] for d in self.interpreter.get_output_details()]

    def run(self, window: np.ndarray) -> list[np.ndarray]:
        """Each task's decoded output ``(1, ...)`` for one raw window ``(n, 6)``, in the model's frame."""
        for index, tensor in zip(self.inputs, self.io.tensors(window)):
            self.interpreter.set_tensor(index, tensor)
        self.interpreter.invoke()
        return self.io.decoded([self.interpreter.get_tensor(index) for index in self.outputs])


def _metadata(props: dict[str, str], p: Path) -> dict[str, Any]:
    try:
        meta = json.loads(props[METADATA_KEY])
    except (KeyError, ValueError):
        raise StreamError(f"{p}: an ONNX model that exotask did not write (no '{METADATA_KEY}' metadata);"
                          " export one with `exotask export`") from None
    if meta.get("format") != FORMAT:
        raise StreamError(f"{p}: metadata format {meta.get('format')!r} is not {FORMAT!r}")
    return meta


class ProbabilitySmoother:
    """Causal exponential average of one classification task's class probabilities, sample by sample.

    ``p̄[t] = p̄[t-1] + α (p[t] - p̄[t-1])`` with ``α = 1 - exp(-1 / (τ · rate))``: a time constant of ``tau``
    seconds; the decision is the class of the largest ``p̄``. It looks at no future sample, and streaming
    (:class:`StreamPredictor`) and offline prediction (``exotask predict --smooth``) run this same code, so they
    agree. ``tau`` 0 passes the probabilities through unchanged.
    """

    def __init__(self, tau: float, rate: float, n_classes: int):
        if not (np.isfinite(tau) and tau >= 0):
            raise StreamError(f"smoothing time constant must be ≥ 0 s, got {tau!r}")
        self.alpha = 1.0 if tau == 0 else float(1.0 - np.exp(-1.0 / (tau * rate)))
        self.state = np.zeros(n_classes)
        self.reset()

    def reset(self) -> None:
        self.state[:] = 0.0
        self.started = False

    def step(self, p) -> np.ndarray:
        """The smoothed probabilities after the newest sample's probabilities ``p``."""
        if not self.started:
            self.state[:] = p
            self.started = True
        else:
            self.state += self.alpha * (np.asarray(p) - self.state)
        return self.state


class SwitchRule:
    """A classification task's decision that changes only when a new class has held the lead long enough: a
    minimum dwell, with an optional probability margin (hysteresis), sample by sample and causal.

    The decided class stays as it is until another class has been the most probable one, ahead of the decided
    class's probability by at least ``margin``, at every update for ``dwell_s`` seconds: it becomes the decision at
    the update ``dwell_s · rate`` updates after the first one it led at. The first decision is the first update's
    most probable class. A controller then sees fewer brief false switches at the cost of ``dwell_s`` of delay at a
    real change. ``dwell_s`` 0 and ``margin`` 0 decide as the plain argmax does. ``dwell_s`` may also be one dwell
    per class (by class index): the dwell before switching *into* that class, so that a switch a model makes early
    (onto stairs, say) waits longer than one it makes late (back to level walking). It counts updates, so feed single
    samples (a block of k samples per update makes the dwell k times as long). Probabilities that are not all finite
    keep the decision as it is and restart the count.
    """

    def __init__(self, dwell_s: float | Sequence[float], rate: float, margin: float = 0.0):
        dwells = np.atleast_1d(np.asarray(dwell_s, dtype=float))
        if dwells.ndim != 1 or dwells.size == 0 or not (np.isfinite(dwells).all() and (dwells >= 0).all()):
            raise StreamError(f"switching: minimum dwell must be ≥ 0 s, got {dwell_s!r}")
        if not (np.isfinite(margin) and 0 <= margin < 1):
            raise StreamError(f"switching: probability margin must lie in [0, 1), got {margin!r}")
        #: updates a new class must lead before the decision becomes it: one number, or one per class
        self.need = [int(round(d * rate)) for d in dwells]
        self.margin = float(margin)
        self.reset()

    def reset(self) -> None:
        self.decided: int | None = None
        self.candidate: int | None = None
        self.held = 0  # updates the candidate has led in a row

    def step(self, p) -> int:
        """The decided class index after the newest probabilities ``p``."""
        p = np.asarray(p)
        if not np.isfinite(p).all():  # no evidence: hold the decision (none yet: the first class)
            self.candidate, self.held = None, 0
            return 0 if self.decided is None else self.decided
        best = int(np.argmax(p))
        if self.decided is None:
            if len(self.need) > 1 and len(self.need) != p.size:
                raise StreamError(f"switching: {len(self.need)} dwells, one per class, for {p.size} classes")
            self.decided = best
            return best
        if best == self.decided or p[best] - p[self.decided] < self.margin:
            self.candidate, self.held = None, 0
            return self.decided
        self.held = self.held + 1 if best == self.candidate else 1
        self.candidate = best
        if self.held > self.need[best if len(self.need) > 1 else 0]:  # led dwell_s · rate updates after the first
            self.decided, self.candidate, self.held = best, None, 0
        return self.decided


def switch_rules(spec: dict[str, Any] | None, tasks: dict[str, Any], rate: float, where: str) -> dict[str, SwitchRule]:
    """A :class:`SwitchRule` per classification task of ``spec`` (task → dwell seconds, or ``{"dwell_s": …,
    "margin": …, "dwell_into": {class: seconds}}``, where ``dwell_into`` sets the dwell before switching into the
    classes it names, ``dwell_s`` staying that of the others); a task without classes, or a class the task does not
    have, is a one-line error naming ``where``."""
    rules = {}
    for task, value in (spec or {}).items():
        if task not in tasks or tasks[task]["class_names"] is None:
            known = [t for t, s in tasks.items() if s["class_names"] is not None]
            raise StreamError(f"switching: '{task}' is not a classification task of {where}; those are"
                              f" {', '.join(known) or 'none'}")
        settings = value if isinstance(value, dict) else {"dwell_s": value}
        unknown = set(settings) - {"dwell_s", "margin", "dwell_into"}
        if unknown:
            raise StreamError(f"switching: '{task}' has unknown setting(s) {', '.join(sorted(unknown))};"
                              " give dwell_s, margin and dwell_into")
        names = list(tasks[task]["class_names"])
        into = settings.get("dwell_into") or {}
        if not isinstance(into, dict):
            raise StreamError(f"switching: '{task}' dwell_into must map class names to seconds, got {into!r}")
        strange = [c for c in into if c not in names]
        if strange:
            raise StreamError(f"switching: '{task}' has no class {', '.join(map(repr, strange))} (dwell_into); its"
                              f" classes are {', '.join(names)}")
        try:
            dwell, margin = float(settings.get("dwell_s", 0.0)), float(settings.get("margin", 0.0))
            dwells = [float(into.get(c, dwell)) for c in names] if into else dwell
        except (TypeError, ValueError):
            raise StreamError(f"switching: '{task}' needs numbers for dwell_s, margin and dwell_into, got"
                              f" {value!r}") from None
        rules[task] = SwitchRule(dwells, rate, margin)
    return rules


class StreamPredictor:
    """Decoded outputs per task for the newest sample of a stream (see the module's documentation).

    Samples come in the sensor's own axes and units, as the recordings the model's newest head was trained on
    were (their reader options ``axes``, ``mirror``, ``acc_unit``, ``gyro_unit``): the export's metadata carries
    the matrices that map them into the model's frame (``meta["input"]["frame"]``), applied to every sample.

    Args:
        path: an ``.onnx`` file written by ``exotask export``, or an exotask checkpoint (exported in memory
            first, which needs exotask's training stack).
        threads: onnxruntime intra-op threads (1: predictable latency beside a control loop).
        smoothing: per classification task, a time constant in seconds for a causal exponential average of its
            class probabilities (:class:`ProbabilitySmoother`), e.g. ``{"terrain": 0.5}``; the task's decision and
            ``<task>_p`` are then the smoothed ones. It steps once per :meth:`update` (feed single samples for
            the per-sample average ``exotask predict --smooth`` computes). Measured on HuGaDB it costs more in
            delay than it gains (docs/results/hugadb.md), so it is off by default.
        switching: per classification task, a minimum dwell in seconds before its decision changes, or
            ``{"dwell_s": s, "margin": m}`` with a probability margin too, and ``"dwell_into": {class: s}`` for
            the classes whose dwell differs (the dwell before switching into them) (:class:`SwitchRule`; after
            smoothing, when both are given), e.g. ``{"terrain": 0.3}``: the task's decision (not ``<task>_p``)
            then holds until a new class has led for that long. Off by default.
        resample: resample a stream whose time stamps come at another rate onto the model's grid.
    """

    def __init__(self, path: str | os.PathLike, threads: int = 1, smoothing: dict[str, float] | None = None,
                 resample: bool = False, switching: dict[str, Any] | None = None):
        p = Path(path)
        model: Any = str(p)
        self._lite: _LiteModel | None = None
        if not p.is_file():
            raise StreamError(f"model file {p} does not exist")
        if p.suffix == ".tflite":  # LiteRT's interpreter, no onnxruntime
            self._lite = _LiteModel(p, threads)
            self.meta = self._lite.meta
        else:
            if p.suffix != ".onnx" and _is_checkpoint(p):
                model = _export_in_memory(p)
            ort = _onnxruntime()
            opts = ort.SessionOptions()
            opts.intra_op_num_threads = threads
            opts.inter_op_num_threads = 1
            opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            try:
                self.session = ort.InferenceSession(model, sess_options=opts, providers=["CPUExecutionProvider"])
            except Exception as exc:
                raise StreamError(f"{p}: not an ONNX model ({type(exc).__name__})") from None
            self.meta = _metadata(self.session.get_modelmeta().custom_metadata_map, p)
        inp = self.meta["input"]
        self.rate = float(inp["rate_hz"])
        self.window = int(inp["window_samples"])
        self.channels = len(inp["channels"])
        # the sensor's own axes and units → the model's frame (the reader options the model was trained with)
        frame = inp.get("frame")
        self._frame = None
        if frame is not None and not (np.allclose(frame["acc_matrix"], np.eye(3))
                                      and np.allclose(frame["gyro_matrix"], np.eye(3))):
            # row samples: acc @ A.T, gyro @ G.T (apart: a NaN of the accelerometer must not reach the gyro's values)
            self._frame = (np.asarray(frame["acc_matrix"], dtype=np.float32).T,
                           np.asarray(frame["gyro_matrix"], dtype=np.float32).T)
        self.tasks = dict(self.meta["tasks"])
        self._names = [self.tasks[t]["outputs"]["decoded"] for t in self.tasks]
        self._decoders = [(t, spec["class_names"]) for t, spec in self.tasks.items()]
        self.smoothers: dict[str, ProbabilitySmoother] = {}
        for task, tau in (smoothing or {}).items():
            if task not in self.tasks or self.tasks[task]["class_names"] is None:
                known = [t for t, spec in self.tasks.items() if spec["class_names"] is not None]
                raise StreamError(f"smoothing: '{task}' is not a classification task of {p}; those are"
                                  f" {', '.join(known) or 'none'}")
            self.smoothers[task] = ProbabilitySmoother(tau, self.rate, len(self.tasks[task]["class_names"]))
        self.switches = switch_rules(switching, self.tasks, self.rate, str(p))
        self._clock = _Clock(self.rate, self.window, resample)
        #: samples received, lost (missing time stamps), filled (short gaps), masked (long gaps), dropped
        self.counts = self._clock.counts
        self._last_out: dict[str, Any] | None = None
        self._last = np.zeros(self.channels, dtype=np.float32)
        self._buffer = np.zeros((2 * self.window, self.channels), dtype=np.float32)
        if self._lite is not None:
            self.reset()
            return
        # outputs of one window are written into numpy arrays allocated once, bound to the session (onnxruntime's
        # I/O binding): read in place after each run, no copy out of the runtime
        self._binding = self.session.io_binding()
        self._outputs = []
        self._values = []
        shapes = {o.name: o.shape for o in self.session.get_outputs()}
        for name in self._names:
            shape = [1] + [d if isinstance(d, int) else 1 for d in shapes[name][1:]]
            array = np.zeros(shape, dtype=np.float32)
            value = ort.OrtValue.ortvalue_from_numpy(array)
            self._binding.bind_ortvalue_output(name, value)
            self._outputs.append(value)  # keeps the binding's values alive
            self._values.append(array)
        # one input value per ring position, each a view of the buffer (no copy): binding is then a pointer swap
        self._inputs = [ort.OrtValue.ortvalue_from_numpy(self._buffer[p : p + self.window][None])
                        for p in range(self.window)]
        self.reset()

    def reset(self) -> None:
        """Forget every sample: the next output comes after a full window again."""
        self._buffer[:] = 0.0
        self._last[:] = 0.0
        for smoother in self.smoothers.values():
            smoother.reset()
        for rule in self.switches.values():
            rule.reset()
        self._pos = 0  # where the next sample goes (0 … window-1)
        self.seen = 0  # samples since the start (or reset)
        self._since_bad = self.window  # samples since the last non-finite one (≥ window: the window is clean)
        self._clock.reset()
        self._last_out = None

    def _push(self, sample: np.ndarray, finite: bool) -> None:
        if finite:
            self._since_bad += 1
        else:
            bad = ~np.isfinite(sample)
            if bad.any():
                sample = np.where(bad, self._last, sample)
                self._since_bad = 0
            else:
                self._since_bad += 1
        self._last[:] = sample
        self._buffer[self._pos] = sample
        self._buffer[self._pos + self.window] = sample
        self._pos = (self._pos + 1) % self.window
        self.seen += 1

    def update(self, sample, t=None) -> dict[str, Any] | None:
        """Push one sample ``(6,)`` or a block ``(k, 6)``, with its time stamp ``t`` in seconds (a block: ``k``
        of them) or none (then each sample is the next one of the model's grid); the decoded outputs for the
        newest sample, or None until the buffer holds a full window."""
        try:
            x = np.asarray(sample, dtype=np.float32)
        except (TypeError, ValueError):
            raise StreamError(f"a sample must be {self.channels} numbers, got {type(sample).__name__}"
                              f" {str(sample)[:40]}") from None
        if self._frame is not None and x.shape[-1:] == (6,):
            x = self._turned(x)
        if t is not None:
            return self._timed(x, t, sample)
        if x.shape == (self.channels,):
            self._push(x, bool(np.isfinite(x).all()))
        elif x.ndim == 2 and x.shape[1] == self.channels:
            finite = bool(np.isfinite(x).all())  # the common case: one check for the whole block
            for row in x:
                self._push(row, finite)
        else:
            raise StreamError(f"a sample must have {self.channels} values ({', '.join(self.meta['input']['channels'])}),"
                              f" got shape {tuple(np.shape(sample))}")
        return self._run()

    def _turned(self, x: np.ndarray) -> np.ndarray:
        """Samples ``(..., 6)`` in the sensor's frame → the model's."""
        acc, gyro = self._frame
        with np.errstate(invalid="ignore"):  # a NaN stays a NaN (held and flagged by _push), no warning
            return np.concatenate([x[..., :3] @ acc, x[..., 3:] @ gyro], axis=-1)

    def _run(self) -> dict[str, Any] | None:
        if self.seen < self.window:
            return None
        if self._lite is not None:
            self._last_out = self._decode(self._lite.run(self._buffer[self._pos : self._pos + self.window]), 0)
            return self._last_out
        # the window starting at _pos, oldest first: a contiguous view of the buffer, bound without a copy
        self._binding.bind_ortvalue_input("imu", self._inputs[self._pos])
        self.session.run_with_iobinding(self._binding)
        self._last_out = self._decode(self._values, 0)
        return self._last_out

    def _timed(self, x: np.ndarray, t, sample) -> dict[str, Any] | None:
        times = np.atleast_1d(np.asarray(t, dtype=np.float64))
        rows = x[None] if x.shape == (self.channels,) else x
        if rows.ndim != 2 or rows.shape[1] != self.channels or times.shape != (rows.shape[0],):
            raise StreamError(f"a sample must have {self.channels} values and one time stamp (a block: one per row),"
                              f" got shape {tuple(np.shape(sample))} with {times.size} time stamp(s)")
        pushed = False
        for row, ti in zip(rows, times):
            samples, after_gap = self._clock.step(row, float(ti))
            for s in samples:
                self._push(s, bool(np.isfinite(s).all()))
            if after_gap is not None:  # no window holding the unfillable gap is window_ok
                self._since_bad = min(self._since_bad, after_gap)
            pushed |= bool(samples)
            if self.seen >= self.window:
                self._clock.check_rate()
        if not pushed:
            return self._last_out
        return self._run()

    def _decode(self, results: list[np.ndarray], i: int) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for (name, classes), value in zip(self._decoders, results):
            v = value[i].tolist()
            if name in self.smoothers:
                v = self.smoothers[name].step(v).tolist()
            if classes is not None:
                out[name] = classes[self.switches[name].step(v) if name in self.switches else v.index(max(v))]
                out[f"{name}_p"] = dict(zip(classes, v))
            else:
                out[name] = v
        out["window_ok"] = self._since_bad >= self.window
        return out

    def predict_windows(self, windows: np.ndarray) -> list[np.ndarray]:
        """The decoded outputs (one array per task, in :attr:`tasks` order) for a batch of raw windows
        ``(batch, window_samples, 6)``: offline use of the same graph."""
        windows = np.asarray(windows, dtype=np.float32)
        if self._frame is not None:
            windows = self._turned(windows)
        if self._lite is not None:
            runs = [self._lite.run(w) for w in windows]
            return [np.concatenate([r[k] for r in runs]) for k in range(len(self._names))]
        return self.session.run(self._names, {"imu": np.ascontiguousarray(windows, dtype=np.float32)})


def _is_checkpoint(p: Path) -> bool:
    with open(p, "rb") as f:
        return f.read(2) == b"PK"


def _export_in_memory(p: Path) -> bytes:
    """An exotask checkpoint as ONNX bytes (imports the training stack: torch, exotask.deploy)."""
    import logging
    import tempfile

    from .deploy.export import export_model

    logger = logging.getLogger("exotask.deploy")
    level = logger.level
    logger.setLevel(logging.WARNING)  # the export to a temporary file is not news to the caller
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "model.onnx"
            export_model(p, out)
            return out.read_bytes()
    finally:
        logger.setLevel(level)
