"""The input pipeline (Kim et al., four steps): causal windows of the last T seconds, resampled to a fixed
number of records, smoothed by a moving average, min–max scaled per window and channel. Beside the scaled window, each window's
per-channel minimum and maximum (its *scale*) are kept for the heads that ask for them (``window_scale``).

Everything here works on a batch of window *ends* at once (vectorised gather + interpolation), so a data set
never materialises all its windows: :class:`exotask.data.windowset.WindowSet` calls :func:`build_inputs` per batch.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator
from scipy.ndimage import uniform_filter1d


class PipelineSettings(BaseModel):
    """How a window is cut from a recording and prepared for the backbone."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    window_seconds: list[float] = Field(
        default=[1.5, 1.6, 1.7],
        description="window lengths T in seconds; each T gives one (augmented) copy of every window",
        min_length=1,
    )
    length: int = Field(default=200, ge=8, description="records per window after resampling")
    smoothing: int = Field(default=5, ge=1, description="moving-average width in records (1 = no smoothing)")
    stride: int = Field(default=1, ge=1, description="samples between consecutive window ends")

    @field_validator("window_seconds")
    @classmethod
    def _positive(cls, v: list[float]) -> list[float]:
        if any(t <= 0 for t in v):
            raise ValueError(f"every window length must be > 0 s, got {v}")
        return v

    def source_samples(self, rate: float) -> np.ndarray:
        """Samples each window copy spans at ``rate`` Hz (at least 2)."""
        return np.maximum(np.round(np.asarray(self.window_seconds) * rate).astype(np.int64), 2)

    def first_end(self, rate: float) -> int:
        """The first sample that can end a window of every length (windows are causal)."""
        return int(self.source_samples(rate).max() - 1)

    def deployed_seconds(self) -> float:
        """The one window length a deployed model uses: the middle of ``window_seconds``."""
        return float(sorted(self.window_seconds)[len(self.window_seconds) // 2])

    def window_samples(self, rate: float, seconds: float | None = None) -> int:
        """Raw samples of a window of ``seconds`` (default :meth:`deployed_seconds`) at ``rate`` Hz (≥ 2)."""
        seconds = self.deployed_seconds() if seconds is None else seconds
        return max(int(round(seconds * rate)), 2)


def antialias_width(span: int, length: int) -> int:
    """The odd width of the box filter that keeps a window of ``span`` raw samples from aliasing when it is
    resampled to ``length`` records: 1 (none) unless the window is decimated by 2 or more (a sensor read at more
    than twice the pipeline's own rate, e.g. 500 Hz into 200 records of 1.6 s)."""
    ratio = (span - 1) / max(length - 1, 1)
    return 2 * int(ratio // 2) + 1 if ratio >= 2 else 1


def resample_windows(signal: np.ndarray, ends: np.ndarray, spans: np.ndarray, length: int) -> np.ndarray:
    """Cut ``signal[end - span + 1 : end + 1]`` for each window and resample it linearly to ``length`` records.

    The last record of every window is ``signal[end]`` (causal alignment). A window decimated by 2 or more is first
    low-passed by a centred box of :func:`antialias_width` samples inside the window (clipped at its edges, so
    nothing outside the window is read): anti-aliasing, so that the records do not fold the sensor's noise and
    vibration above the records' rate into the band the model reads. Returns ``(B, length, C)``.
    """
    ends = np.asarray(ends, dtype=np.int64)[:, None]
    spans = np.asarray(spans, dtype=np.int64)[:, None]
    pos = (ends - (spans - 1)) + np.linspace(0.0, 1.0, length)[None, :] * (spans - 1)
    lo = np.floor(pos).astype(np.int64)
    np.minimum(lo, ends, out=lo)
    hi = np.minimum(lo + 1, ends)
    frac = (pos - lo).astype(signal.dtype)[..., None]
    widths = {antialias_width(int(s), length) for s in np.unique(spans)}
    if widths == {1}:
        a = signal[lo]
        return a + (signal[hi] - a) * frac
    half = (np.array([antialias_width(int(s), length) for s in spans[:, 0]], dtype=np.int64) // 2)[:, None, None]
    starts = (ends - (spans - 1))[..., None]

    def boxed(idx: np.ndarray) -> np.ndarray:
        offsets = np.arange(-int(half.max()), int(half.max()) + 1)[None, None, :]
        taps = idx[..., None] + offsets
        inside = (np.abs(offsets) <= half) & (taps >= starts) & (taps <= ends[..., None])
        taps = np.clip(taps, starts, ends[..., None])
        weights = inside / inside.sum(axis=2, keepdims=True)
        return np.einsum("blk,blkc->blc", weights.astype(signal.dtype), signal[taps])

    a = boxed(lo)
    return a + (boxed(hi) - a) * frac


def smooth(windows: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average of width ``width`` along the records axis (edges repeat the end values)."""
    if width <= 1:
        return windows
    return uniform_filter1d(windows, size=width, axis=1, mode="nearest")


#: channels whose range is at most this (relative to max(1, |min|)) count as constant in :func:`minmax`
MINMAX_EPS = 1e-6


def minmax(windows: np.ndarray, eps: float = MINMAX_EPS) -> np.ndarray:
    """Scale each window's channels to [0, 1]; a constant channel (range ≤ eps) becomes zeros, never NaN."""
    lo = windows.min(axis=1, keepdims=True)
    rng = windows.max(axis=1, keepdims=True) - lo
    flat = rng <= eps * np.maximum(1.0, np.abs(lo))
    out = (windows - lo) / np.where(flat, 1.0, rng)
    out[np.broadcast_to(flat, out.shape)] = 0.0
    return out


def clean_ends(input_valid: np.ndarray | None, ends: np.ndarray, span: int) -> np.ndarray:
    """Per window end of ``ends``: the ``span`` samples ending there (those from the recording's start, when fewer)
    touch no faulty input sample (``input_valid`` False; None: every sample is valid)."""
    ends = np.asarray(ends, dtype=np.int64)
    if input_valid is None:
        return np.ones(ends.size, dtype=bool)
    bad = np.concatenate(([0], np.cumsum(~np.asarray(input_valid, dtype=bool))))
    return (bad[ends + 1] - bad[np.maximum(ends + 1 - span, 0)]) == 0


def build_inputs(signal: np.ndarray, ends: np.ndarray, spans: np.ndarray, settings: PipelineSettings,
                 augment: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The whole pipeline for a batch of window ends: float32 windows ``(B, C, length)`` ready for the backbone,
    and each window's **scale** ``(B, 2C)``: the per-channel minimum then maximum of the smoothed window before
    min–max scaling (the offset and range the scaling removes; heads with ``window_scale`` read it).
    ``augment``: applied to the resampled raw windows ``(B, length, C)`` first (training only,
    :mod:`exotask.data.augment`)."""
    w = resample_windows(np.asarray(signal, dtype=np.float32), ends, spans, settings.length)
    if augment is not None:
        w = augment(w)
    w = smooth(w, settings.smoothing)
    scale = np.concatenate([w.min(axis=1), w.max(axis=1)], axis=1)
    x = np.ascontiguousarray(minmax(w).transpose(0, 2, 1), dtype=np.float32)
    return x, np.ascontiguousarray(scale, dtype=np.float32)


def build_windows(signal: np.ndarray, ends: np.ndarray, spans: np.ndarray, settings: PipelineSettings) -> np.ndarray:
    """The backbone's input alone (:func:`build_inputs` without the scale): float32 ``(B, C, length)``."""
    return build_inputs(signal, ends, spans, settings)[0]


def linear_map(n_samples: int, settings: PipelineSettings) -> np.ndarray:
    """The resampling and smoothing of one window of ``n_samples`` raw samples as one matrix ``(length,
    n_samples)``: ``smooth(resample(x)) == linear_map(n, settings) @ x`` for every channel of ``x``.

    Both steps are linear, so the matrix is what they do to unit impulses: it is computed by running
    :func:`resample_windows` and :func:`smooth` themselves on the identity (one code path for training and
    for the graph an exported model runs on the robot).
    """
    impulses = np.eye(n_samples, dtype=np.float64)
    w = resample_windows(impulses, np.array([n_samples - 1]), np.array([n_samples]), settings.length)
    return smooth(w, settings.smoothing)[0]
