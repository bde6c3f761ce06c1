"""The input pipeline and the decodings outside a model graph, in numpy: what runs beside a LiteRT model (on a
Raspberry Pi through :class:`exotask.stream.StreamPredictor`, on a microcontroller in C) whose graph holds only the
backbone and heads. No torch here: the robot side imports it.

The pipeline's resampling and smoothing of one window is one constant matrix ``(length, n)``
(:func:`exotask.data.pipeline.linear_map`); each of its rows has non-zero weights on a short run of consecutive
samples only, so it is stored **banded**: for each record its first sample and ``width`` weights
(:func:`banded`). At 500 Hz that is 200 × 23 numbers where the matrix has 200 × 800. Min-max scaling then maps each
channel of the window to [0, 1] (a constant channel to zeros), exactly as training does.

Decodings: a classification head's raw output gives probabilities by softmax; a regression head's raw output is
its value (``identity``), or, for a cyclic variable such as gait phase, a unit vector whose angle is the value in %
of the cycle (``angle``: ``((atan2(y, x) + 2π) mod 2π) · 100 / 2π``). :data:`DECODINGS` is the whole list a board
has to implement; an export checks that a task's own decoding is one of them.
"""

from __future__ import annotations

import math

import numpy as np

#: what a board computes from a head's raw output (see the module's documentation)
DECODINGS = ("identity", "softmax", "angle")


def banded(matrix: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """``(starts (length,), weights (length, width))`` with ``matrix[r, starts[r] + k] == weights[r, k]``: the
    smallest band that holds every weight of every row larger than ``tol`` times the largest (the matrix, computed
    by running the pipeline on impulses, has round-off residues of 1e-17 outside the band; float32 cannot hold
    them in a sum anyway)."""
    m = np.asarray(matrix, dtype=np.float64)
    nz = np.abs(m) > tol * np.abs(m).max()
    first = np.where(nz.any(axis=1), nz.argmax(axis=1), 0)
    last = np.where(nz.any(axis=1), m.shape[1] - 1 - nz[:, ::-1].argmax(axis=1), 0)
    width = int((last - first).max()) + 1
    starts = np.minimum(first, m.shape[1] - width).astype(np.int32)
    idx = starts[:, None] + np.arange(width)[None, :]
    return starts, np.take_along_axis(m, idx, axis=1).astype(np.float32)


def resample(window: np.ndarray, starts: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Raw samples ``(n, 6)`` → records channels first ``(6, length)``, through the banded map."""
    idx = starts[:, None] + np.arange(weights.shape[1])[None, :]
    return np.einsum("rk,rkc->cr", weights, window[idx], dtype=np.float32, casting="unsafe")


def prepare(window: np.ndarray, starts: np.ndarray, weights: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The backbone's input ``(6, length)`` in [0, 1] and the window's scale ``(12,)`` (each channel's minimum, then
    each channel's maximum), as :func:`exotask.data.pipeline.build_inputs` and the exported graph compute them."""
    w = resample(np.asarray(window, dtype=np.float32), starts, weights)
    lo, hi = w.min(axis=1, keepdims=True), w.max(axis=1, keepdims=True)
    rng = hi - lo
    flat = rng <= eps * np.maximum(np.abs(lo), 1.0)
    scale = np.where(flat, np.float32(0.0), np.float32(1.0) / np.where(flat, np.float32(1.0), rng))
    return ((w - lo) * scale).astype(np.float32), np.concatenate([lo[:, 0], hi[:, 0]]).astype(np.float32)


def quantize(x: np.ndarray, scale: float, zero_point: int) -> np.ndarray:
    """Float → int8 with a tensor's quantization parameters (round to nearest, saturating)."""
    return np.clip(np.round(x / scale) + zero_point, -128, 127).astype(np.int8)


def dequantize(q: np.ndarray, scale: float, zero_point: int) -> np.ndarray:
    return ((q.astype(np.float32) - zero_point) * np.float32(scale)).astype(np.float32)


def decode(kind: str, raw: np.ndarray) -> np.ndarray:
    """A head's raw output ``(..., k)`` → its decoded value (:data:`DECODINGS`)."""
    raw = np.asarray(raw, dtype=np.float64)
    if kind == "softmax":
        e = np.exp(raw - raw.max(axis=-1, keepdims=True))
        return (e / e.sum(axis=-1, keepdims=True)).astype(np.float32)
    if kind == "angle":
        theta = np.arctan2(raw[..., 1], raw[..., 0])
        return (np.remainder(theta + 2 * math.pi, 2 * math.pi) * (100.0 / (2 * math.pi))).astype(np.float32)
    if kind == "identity":
        return raw.astype(np.float32)
    raise ValueError(f"unknown decoding {kind!r}; known: {', '.join(DECODINGS)}")


class LiteIO:
    """What runs around a LiteRT model written by ``exotask export``, from its metadata's ``litert`` section: a
    raw window in, its input tensors; its output tensors in, every task's decoded output. LiteRT's interpreter
    (:class:`exotask.stream.StreamPredictor`) and TFLM's (the export's parity check) both use it."""

    def __init__(self, lite: dict, tasks: list[str]):
        band = lite["pipeline_band"]
        self.starts = np.asarray(band["starts"], dtype=np.int32)
        self.weights = np.asarray(band["weights"], dtype=np.float32)
        self.eps = float(lite["minmax_eps"])
        self.inputs, self.outputs = lite["inputs"], lite["outputs"]
        self.decodings = [lite["tasks"][t]["decoding"] for t in tasks]

    def tensors(self, window: np.ndarray) -> list[np.ndarray]:
        """The input tensors for one raw window ``(n, 6)`` in the model's frame: the pipeline's output
        ``(1, 6, length)`` and, when the model takes it, the window's scale ``(1, 12)``, each quantized when int8."""
        x, scale = prepare(window, self.starts, self.weights, self.eps)
        return [as_tensor(v[None], spec) for v, spec in zip((x, scale), self.inputs)]

    def decoded(self, raws: list[np.ndarray]) -> list[np.ndarray]:
        """Each task's decoded output ``(1, ...)`` from the output tensors (dequantized when int8)."""
        out = []
        for raw, spec, kind in zip(raws, self.outputs, self.decodings):
            if spec["dtype"] == "int8":
                raw = dequantize(raw, spec["scale"], spec["zero_point"])
            out.append(decode(kind, np.asarray(raw).reshape(1, -1)))
        return out


def as_tensor(value: np.ndarray, spec: dict) -> np.ndarray:
    """A float32 value as the tensor ``spec`` (an entry of the metadata's ``litert.inputs``) wants it."""
    value = np.asarray(value, dtype=np.float32)
    return quantize(value, spec["scale"], spec["zero_point"]) if spec["dtype"] == "int8" else value
