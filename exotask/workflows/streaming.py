"""``exotask stream``: a recording played sample by sample through :class:`exotask.stream.StreamPredictor`,
as a controller would feed it, with the outputs shown live, the update latency measured and the streamed
outputs compared with offline prediction (``exotask predict``) at the same samples."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..config import DataSettings
from ..contracts.reader import open_data
from ..errors import DataError
from ..stream import StreamPredictor

log = logging.getLogger(__name__)


def _line(t: float, out: dict[str, Any] | None) -> str:
    if out is None:
        return f"t {t:7.2f} s  (filling the window)"
    parts = []
    for k, v in out.items():
        if k == "window_ok" or k.endswith("_p"):
            continue
        if isinstance(v, str):
            p = out.get(f"{k}_p", {}).get(v)
            parts.append(f"{k} {v}" + (f" ({p:.2f})" if p is not None else ""))
        elif isinstance(v, float):
            parts.append(f"{k} {v:6.1f}")
    flag = "" if out.get("window_ok", True) else "  [window holds repaired samples]"
    return f"t {t:7.2f} s  " + "  ".join(parts) + flag


def stream_recording(predictor: StreamPredictor, imu: np.ndarray, rate: float | None = None,
                     show: Callable[[int, dict | None], None] | None = None) -> tuple[list, np.ndarray]:
    """Every sample of ``imu`` through ``predictor``; returns the outputs per sample and each update's latency
    in seconds. With ``rate``: paced in real time."""
    outputs: list = []
    latency = np.zeros(len(imu))
    start = time.perf_counter()
    for i, sample in enumerate(imu):
        if rate is not None:
            wait = start + i / rate - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
        t0 = time.perf_counter()
        out = predictor.update(sample)
        latency[i] = time.perf_counter() - t0
        outputs.append(out)
        if show is not None:
            show(i, out)
    return outputs, latency


def agreement(predictor: StreamPredictor, outputs: list, offline: dict[str, np.ndarray]) -> dict[str, dict]:
    """Per task: how the streamed outputs compare with offline prediction's columns at the same samples."""
    idx = np.array([i for i, o in enumerate(outputs) if o is not None and i < len(next(iter(offline.values())))])
    result: dict[str, dict] = {}
    for name, spec in predictor.tasks.items():
        if name not in offline or idx.size == 0:
            continue
        have = np.array([offline[name][i] is not None and offline[name][i] == offline[name][i] for i in idx])
        sel = idx[have]
        if spec["class_names"] is not None:
            same = np.mean([outputs[i][name] == offline[name][i] for i in sel])
            dp = max(abs(outputs[i][f"{name}_p"][c] - offline[f"{name}_p_{c}"][i]) for i in sel for c in spec["class_names"])
            result[name] = {"samples": int(sel.size), "same_class": float(same), "max_probability_difference": float(dp)}
        else:
            d = np.abs(np.array([outputs[i][name] for i in sel], dtype=float) - offline[name][sel].astype(float))
            result[name] = {"samples": int(sel.size), "median_abs_difference": float(np.median(d)),
                            "p99_abs_difference": float(np.percentile(d, 99))}
    return result


@dataclass(frozen=True)
class Playback:
    """How ``exotask stream`` plays a recording: at its own rate (``realtime``) or as fast as possible; which
    ``recording`` of the folder (None: the first); the checkpoint to compare with offline prediction (``ckpt``;
    None: the one the model was exported from, or an ensemble's members, if they are there); per classification task the time constant (s) of
    its causal probability average (``smoothing``) and the minimum dwell before its decision changes
    (``switching``, as ``StreamPredictor(switching=)``)."""

    realtime: bool = False
    recording: str | None = None
    ckpt: Path | None = None
    smoothing: dict[str, float] = field(default_factory=dict)
    switching: dict[str, Any] = field(default_factory=dict)


def play(model: Path, data: DataSettings, playback: Playback = Playback(), console=None) -> dict[str, Any]:
    """Stream the first recording of ``data`` (or ``playback.recording``) through the exported ``model``; the
    latency percentiles and the agreement with offline prediction. ``console``: a rich console to show the
    outputs live on (when it is a terminal)."""
    realtime, smoothing, switching = playback.realtime, playback.smoothing or None, playback.switching or None
    predictor = StreamPredictor(model, smoothing=smoothing, switching=switching)
    recs, _ = open_data(data.path, data.format, data.options)
    if playback.recording is not None:
        recs = [r for r in recs if r.recording_id == playback.recording]
        if not recs:
            raise DataError(f"no recording '{playback.recording}' in {data.path}")
    rec = recs[0]
    if abs(rec.rate - predictor.rate) > 1e-6 * predictor.rate:
        log.info(f"Note: {rec.recording_id} is sampled at {rec.rate:g} Hz, the model expects {predictor.rate:g} Hz")
    log.info(f"Streaming {rec.recording_id} ({rec.n_samples} samples, {rec.duration:.1f} s at {rec.rate:g} Hz) through"
             f" {model} (window {predictor.window} samples){' in real time' if realtime else ''}")
    if console is not None and console.is_terminal:
        from rich.live import Live

        every = max(int(rec.rate / 10), 1)
        with Live("", console=console, refresh_per_second=10, transient=False) as live:
            outputs, latency = stream_recording(
                predictor, rec.imu, rec.rate if realtime else None,
                lambda i, o: live.update(_line(i / rec.rate, o)) if i % every == 0 else None)
    else:
        outputs, latency = stream_recording(predictor, rec.imu, rec.rate if realtime else None)
        last = next((o for o in reversed(outputs) if o is not None), None)
        log.info(_line((rec.n_samples - 1) / rec.rate, last))
    used = latency[predictor.window - 1:] if len(latency) >= predictor.window else latency
    pct = {f"p{q}": float(np.percentile(used, q) * 1e3) for q in (50, 90, 99)} if used.size else {}
    pct["max"] = float(used.max() * 1e3) if used.size else float("nan")
    log.info(f"Update latency over {used.size} updates (ms): " + ", ".join(f"{k} {v:.3f}" for k, v in pct.items()))
    report: dict[str, Any] = {"recording": rec.recording_id, "updates": int(used.size), "latency_ms": pct}
    # offline prediction by the checkpoint(s) the model was exported from: one, or an ensemble's members
    members = [Path(m["checkpoint"]) for m in (predictor.meta.get("ensemble") or {}).get("members", [])]
    ckpts = [playback.ckpt] if playback.ckpt else members or [Path(predictor.meta.get("checkpoint") or "")]
    if all(c.is_file() for c in ckpts):
        from ..model.checkpoint import load_model
        from .predict import predict_recording

        loaded = [load_model(c) for c in ckpts]
        named = str(ckpts[0]) if len(ckpts) == 1 else f"the ensemble of {len(ckpts)} checkpoints"
        if abs(rec.rate - predictor.rate) <= 1e-6 * predictor.rate:
            offline, _ = predict_recording(loaded, rec, list(predictor.tasks), smoothing=smoothing,
                                           switching=switching)
            report["agreement"] = agreement(predictor, outputs, offline)
            for name, a in report["agreement"].items():
                log.info(f"Against `exotask predict` ({named}), {name}: " + ", ".join(
                    f"{k.replace('_', ' ')} {v:.4g}" for k, v in a.items()))
        else:
            log.info("Not compared with offline prediction: the recording's rate differs from the model's")
    elif members:
        log.info(f"Not compared with offline prediction: the ensemble's checkpoints are not all there"
                 f" ({', '.join(str(c) for c in members if not c.is_file())})")
    else:
        log.info("Not compared with offline prediction: pass --ckpt (the checkpoint the model was exported from)")
    return report
