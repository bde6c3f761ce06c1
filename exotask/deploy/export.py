"""``exotask export``: one self-contained ONNX file with the input pipeline, one backbone pass, every head and
its decoding, plus the metadata that says how to feed it (in the ONNX model's metadata and a ``.json`` beside)."""

from __future__ import annotations

import contextlib
import io
import json
import logging
import os
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .. import __version__
from ..errors import CheckpointError, ConfigError
from ..fileio import atomic_path, atomic_write_text
from ..model.checkpoint import LoadedModel, checkpoint_paths, deployed_frame, load_members, training_rate
from ..recordings.recording import IMU_CHANNELS
from .costs import describe_costs, measured_costs
from .format import FORMAT, METADATA_KEY, flat_metadata
from .graph import DeployGraph, EnsembleGraph
from .quantize import check_precision

FORMAT_VERSION = 1
UNITS = ("m/s^2",) * 3 + ("rad/s",) * 3

log = logging.getLogger(__name__)


def checkpoint_metrics(loaded: LoadedModel) -> dict[str, float]:
    """The test metrics a checkpoint carries (``exotask fit``/``transfer`` store them), or those of the
    ``metrics.json`` beside it (checkpoints of exotask 0.1)."""
    if "test" in loaded.meta:
        return dict(loaded.meta["test"])
    beside = loaded.path.parent / "metrics.json"
    if beside.is_file():
        try:
            return dict(json.loads(beside.read_text()).get("test", {}))
        except (ValueError, OSError):
            return {}
    return {}


def output_names(tasks: Sequence[str]) -> list[str]:
    return [n for t in tasks for n in (t, f"{t}_raw")]


def describe_export(loaded: LoadedModel, tasks: Sequence[str], rate: float, seconds: float, n: int) -> dict[str, Any]:
    """The metadata of an exported model (plain JSON)."""
    meta = loaded.meta
    frame = deployed_frame(meta)
    acc, gyro = frame.matrices()
    described = {}
    for t in tasks:
        task, rec = loaded.module.tasks[t], meta["tasks"][t]
        names = task.class_names()
        described[t] = {
            "outputs": {"decoded": t, "raw": f"{t}_raw"},
            "kind": "classification" if names is not None else "regression",
            "class_names": list(names) if names is not None else None,
            "decoded": ("class probabilities in class_names order" if names is not None else task.outputs),
            "attach": rec["attach"], "distribution": rec["distribution"], "version": rec["version"],
            "class": rec["class"],
        }
    return {
        "format": FORMAT, "format_version": FORMAT_VERSION, "exotask_version": __version__,
        "input": {"name": "imu", "shape": ["batch", n, len(IMU_CHANNELS)], "dtype": "float32",
                  "rate_hz": rate, "window_samples": n, "window_seconds": seconds, "order": "oldest sample first",
                  "channels": list(IMU_CHANNELS), "units": list(UNITS),
                  # the sensor's samples, in its own axes and units, are mapped into the model's frame by these
                  # (acc' = acc_matrix · acc, gyro' = gyro_matrix · gyro; the streaming predictor applies them)
                  "frame": {"options": frame.options(), "acc_matrix": acc.tolist(), "gyro_matrix": gyro.tolist()}},
        "precision": {"precision": "fp32"},
        "training_rate_hz": training_rate(meta),
        "frame_reference": meta.get("frame_reference"),
        "pipeline": meta["pipeline"],
        "tasks": described,
        "outputs": output_names(tasks),
        "plugins": sorted({f"{d['distribution']} {d['version']}" for d in described.values()}),
        "data": meta.get("data"),
        "test": checkpoint_metrics(loaded),
        "checkpoint": str(loaded.path.resolve()),
    }


def describe_ensemble(members: Sequence[LoadedModel]) -> dict[str, Any]:
    """The ``ensemble`` section of an export's metadata: each member's checkpoint and its own test metrics."""
    return {"members": [{"checkpoint": str(m.path.resolve()), "test": checkpoint_metrics(m),
                         "attach": {t: m.meta["tasks"][t]["attach"] for t in m.meta["tasks"]}} for m in members],
            "average": "per task, the task plugin's average() of the members' raw outputs, then its decoding"}


def _require_deploy_extra() -> None:
    import importlib.util

    missing = [m for m in ("onnx", "onnxscript", "onnxruntime") if importlib.util.find_spec(m) is None]
    if missing:
        raise ConfigError(f"exporting needs {', '.join(missing)}: pip install 'exotask[deploy]'")


@contextlib.contextmanager
def _quiet_exporter():
    """torch.onnx prints its progress and warns about optional packages: not the user's business."""
    loggers = [logging.getLogger(n) for n in ("torch.onnx", "torch.export", "torch._export", "onnxscript")]
    levels = [lg.level for lg in loggers]
    try:
        for lg in loggers:
            lg.setLevel(logging.ERROR)
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            yield
    finally:
        for lg, level in zip(loggers, levels):
            lg.setLevel(level)


def to_onnx(module: torch.nn.Module, example: torch.Tensor, path: Path,
            outputs: Sequence[str] | None = None) -> Path:
    """``module`` written to ``path`` as ``exotask export`` writes its graph: torch's dynamo exporter, the input
    named ``imu`` with a dynamic batch axis, weights inside the file (no metadata: :func:`export_model` adds it)."""
    with _quiet_exporter(), torch.no_grad():
        program = torch.onnx.export(module, (example,), input_names=["imu"],
                                    output_names=list(outputs) if outputs is not None else None,
                                    dynamic_shapes=({0: torch.export.Dim("batch")},), dynamo=True,
                                    verbose=False)
    program.save(str(path), external_data=False)
    return path


def _save(model, meta: dict[str, Any], path: Path) -> None:
    import onnx

    del model.metadata_props[:]
    props = {METADATA_KEY: json.dumps(meta), "exotask_format": FORMAT, "exotask_version": __version__,
             **flat_metadata(meta)}
    for key, value in props.items():
        model.metadata_props.add(key=key, value=value)
    onnx.checker.check_model(model)
    onnx.save_model(model, str(path))


def cost_line(costs: dict[str, Any]) -> str:
    """One line of what the exported model costs."""
    macs, params = costs["macs_per_update"], costs["parameters"]
    parts = [f"{params['total']:,} parameters", f"{macs['total']:,} MACs per update (resampling {macs['resampling']:,},"
             f" backbone {macs.get('backbone', 0):,})", f"file {costs.get('file_bytes', 0) / 1024:.0f} KiB"]
    if costs.get("peak_memory_kib") is not None:
        parts.append(f"runtime peak memory {costs['peak_memory_kib'] / 1024:.1f} MiB")
    if costs.get("latency_ms"):
        parts.append(f"update p50 {costs['latency_ms']['p50']:.3f} ms, p99 {costs['latency_ms']['p99']:.3f} ms")
    return "Costs: " + "; ".join(parts)


def export_model(ckpt: str | os.PathLike | Sequence[str | os.PathLike], out: str | os.PathLike,
                 rate: float | None = None, window_seconds: float | None = None, tasks: Sequence[str] | None = None,
                 quantize: str | None = None) -> dict[str, Any]:
    """Write ``out`` (ONNX, weights inside) and ``out`` with suffix ``.json`` (the same metadata); returns it.

    ``ckpt`` is one checkpoint, or several: an ensemble, one graph that runs every member on the same input and
    combines each task's outputs by the task's own rule (:meth:`~exotask.contracts.task.Task.average`: the mean
    of class probabilities, the circular mean of gait phase). Its members must share tasks, classes, input
    pipeline, rate and sensor frame; an ensemble is exported as ONNX in fp32 (not quantized, not LiteRT)."""
    if rate is not None and not (np.isfinite(rate) and rate > 0):
        raise ConfigError(f"--rate must be a positive number of Hz, got {rate:g}")
    if window_seconds is not None and not (np.isfinite(window_seconds) and window_seconds > 0):
        raise ConfigError(f"--window-seconds must be a positive number of seconds, got {window_seconds:g}")
    out = Path(out)
    paths = checkpoint_paths(ckpt)
    if len(paths) > 1 and out.suffix == ".tflite":
        raise ConfigError(f"--out {out}: an ensemble of {len(paths)} checkpoints is exported as ONNX (.onnx), not"
                          " LiteRT")
    if len(paths) > 1 and quantize is not None:
        raise ConfigError(f"--quantize takes one checkpoint, not an ensemble of {len(paths)}")
    _require_deploy_extra()
    members, names = load_members(paths, tasks)
    loaded = members[0]
    trained_at = training_rate(loaded.meta)
    rate = rate or trained_at
    if rate is None:
        raise CheckpointError(f"{loaded.path}: the checkpoint does not say its sampling rate; pass --rate HZ")
    if quantize is not None:
        check_precision(quantize)
    if quantize is not None and trained_at is not None and abs(rate - trained_at) > 1e-9:
        raise ConfigError(f"--quantize calibrates and measures on the checkpoint's own data, at its rate"
                          f" ({trained_at:g} Hz): export at that rate, not {rate:g} Hz")
    seconds = window_seconds or loaded.pipeline.deployed_seconds()
    n = loaded.pipeline.window_samples(rate, seconds)
    graphs = [DeployGraph(m.module, m.pipeline, n, names).eval() for m in members]
    graph = graphs[0] if len(graphs) == 1 else EnsembleGraph(graphs).eval()
    meta = describe_export(loaded, names, float(rate), float(seconds), n)
    if len(members) > 1:  # no test of its own: each member's is in the ensemble section
        meta.update(ensemble=describe_ensemble(members), test={}, checkpoint=None)
    meta["costs"] = describe_costs(graph)
    if out.suffix == ".tflite":  # the backbone and heads as a LiteRT flatbuffer (the litert extra)
        from .litert import export_litert

        meta = export_litert(loaded, graph, meta, out, n, quantize)
        atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")
        log.info(cost_line(meta["costs"]))
        log.info(f"Exported {', '.join(names)} to {out} ({meta['precision']['precision']}, LiteRT): input"
                 f" (1, 6, {meta['litert']['pipeline_band']['length']}) after the pipeline of"
                 f" {n} raw samples at {rate:g} Hz; TFLM arena {meta['litert']['arena_bytes']} bytes; C header"
                 f" {out.with_suffix('.h')}; metadata also in {out.with_suffix('.json')}")
        return meta
    import onnx

    with atomic_path(out, suffix=".onnx") as tmp:
        to_onnx(graph, torch.zeros(2, n, len(IMU_CHANNELS)), tmp, output_names(names))
        model = onnx.load(str(tmp))
        model.doc_string = f"exotask {__version__}: tasks {', '.join(names)}; input imu (batch, {n}, 6) at {rate:g} Hz"
        _save(model, meta, tmp)
        if quantize is not None:
            import shutil
            import tempfile

            from .quantize import quantize as quantized

            with tempfile.TemporaryDirectory() as work:
                fp32 = Path(work) / "fp32.onnx"
                shutil.copyfile(tmp, fp32)
                record = quantized(fp32, tmp, loaded, quantize, n)
                fp32_costs = measured_costs(fp32)
                record["fp32_costs"] = {"file_bytes": fp32.stat().st_size, **fp32_costs}
            meta["precision"] = record
            model = onnx.load(str(tmp))
            model.doc_string = f"exotask {__version__}: tasks {', '.join(names)}; input imu (batch, {n}, 6) at" \
                               f" {rate:g} Hz; {quantize}"
            _save(model, meta, tmp)
        meta["costs"].update(measured_costs(tmp))
        for _ in range(4):  # the file's size, its own metadata included: a fixed point within a pass or two
            meta["costs"]["file_bytes"] = tmp.stat().st_size
            _save(model, meta, tmp)
            if tmp.stat().st_size == meta["costs"]["file_bytes"]:
                break
    atomic_write_text(out.with_suffix(".json"), json.dumps(meta, indent=2) + "\n")
    log.info(cost_line(meta["costs"]))
    note = f" (trained at {trained_at:g} Hz)" if trained_at and abs(trained_at - rate) > 1e-9 else ""
    log.info(f"Exported {', '.join(names)} to {out}: input imu (batch, {n}, 6) = {seconds:g} s at {rate:g} Hz{note};"
             f" outputs {', '.join(output_names(names))}; metadata also in {out.with_suffix('.json')}")
    return meta
