"""``exotask export`` and ``exotask stream``: a model as one ONNX file, and that file played as a controller feeds it."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import FORMAT_OPTION, READER_OPTION, app, fail, out_console, say, user_errors
from .evaluation import SMOOTH_OPTION, SWITCH_OPTION, smoothing, switching
from .overrides import pairs
from .training import task_names


@app.command("export")
@user_errors("interrupted; nothing was written")
def export_cmd(
    ckpt: list[Path] = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` or `exotask"
                                    " transfer`; repeat it (--ckpt A --ckpt B ...) for an ensemble: one ONNX graph"
                                    " that runs every checkpoint and combines each task's outputs (mean class"
                                    " probabilities, circular mean of gait phase)"),
    out: Path = typer.Option(..., "--out", help="the file to write, its format from the suffix: .onnx (the whole"
                             " graph) or .tflite (LiteRT: backbone and heads, for TFLite Micro too; needs"
                             " exotask[litert]; a C header <out>.h beside); its metadata also goes to <out>.json"),
    rate: float | None = typer.Option(None, "--rate", help="input sampling rate in Hz (default: the training rate)"),
    window_seconds: float | None = typer.Option(None, "--window-seconds", help="window length T in seconds"
                                                   " (default: the middle of the training window lengths)"),
    tasks: str | None = typer.Option(None, "--tasks", help="comma-separated tasks to export (default: all)"),
    quantize: str | None = typer.Option(None, "--quantize", help="int8 (onnxruntime static quantization,"
                                           " calibrated on the checkpoint's training data; QDQ or QOperator, whichever"
                                           " is more accurate) or fp16; for .tflite, int8 is full-integer (PT2E,"
                                           " int8 input and outputs) and the model is run by TensorFlow Lite Micro;"
                                           " the accuracy change on the checkpoint's test split is measured and"
                                           " stored in the metadata"),
) -> None:
    """Export a model as one self-contained ONNX file: input `imu` (batch, N, 6) raw samples, oldest first;
    the input pipeline, one backbone pass and every head with its decoding inside the graph. With
    `--out model.tflite`: a LiteRT flatbuffer of the backbone and heads for a small board or a microcontroller,
    the pipeline and decodings described in its metadata (run by StreamPredictor or examples/mcu). Several
    `--ckpt` (models of the same tasks, pipeline and sensor, e.g. seeds of one fit) make an ensemble: the same
    input and outputs, each member's backbone run on it."""
    from ..deploy.export import export_model

    export_model(ckpt, out, rate, window_seconds, task_names(tasks) if tasks else None, quantize)


@app.command("stream")
@user_errors("interrupted")
def stream_cmd(
    model: Path = typer.Option(..., "--model", help="an ONNX file written by `exotask export`"),
    data: str | None = typer.Option(None, "--data", help="a recording (file or folder; the first recording is"
                                       " played)"),
    source: str | None = typer.Option(None, "--source", help="instead of --data, a live sensor: lsl:NAME, an LSL"
                                         " stream of 6 IMU channels (needs pylsl: exotask[live])"),
    publish: str | None = typer.Option(None, "--publish", help="with --source: publish every prediction as an LSL"
                                          " outlet of this name (a channel per output, and window_ok)"),
    seconds: float = typer.Option(10.0, "--seconds", min=0.1, help="with --source: how long to run"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    realtime: bool = typer.Option(False, "--realtime", help="play at the recording's rate (default: as fast as possible)"),
    recording: str | None = typer.Option(None, "--recording", help="which recording of the folder to play"),
    ckpt: Path | None = typer.Option(None, "--ckpt", help="checkpoint to compare with offline prediction"
                                        " (default: the one the model was exported from, or an ensemble's"
                                        " members, if they are there)"),
    smooth: list[str] | None = SMOOTH_OPTION,
    switch: list[str] | None = SWITCH_OPTION,
) -> None:
    """Play a recording sample by sample through a StreamPredictor, showing gait phase and terrain live; then
    print the update latency percentiles and how closely the streamed outputs agree with `exotask predict`.
    With --source lsl:NAME, read a live LSL stream instead (its time stamps: lost packets are filled, another
    rate is refused) and, with --publish, send the predictions out as an LSL stream."""
    from ..config import DataSettings
    from ..workflows.streaming import Playback, play

    if (data is None) == (source is None):
        fail("give --data RECORDING or --source lsl:NAME (one of them)")
    if source is not None:
        live_cmd(model, source, publish, seconds, smoothing(smooth), switching(switch))
        return
    if publish is not None:
        fail("--publish needs --source (a live stream)")

    play(model, DataSettings(path=data, format=data_format, options=pairs(option)),
         Playback(realtime=realtime, recording=recording, ckpt=ckpt, smoothing=smoothing(smooth),
                  switching=switching(switch)), console=out_console)


def live_cmd(model: Path, source: str, publish: str | None, seconds: float, smooth: dict[str, float],
             switch: dict[str, dict[str, float]] | None = None) -> None:
    """``exotask stream --source lsl:NAME``: a live LSL stream through the predictor for ``seconds``."""
    from ..live import LslPublisher, LslSource, run_live
    from ..stream import StreamPredictor

    kind, _, name = source.partition(":")
    if kind != "lsl" or not name:
        fail(f"--source must be lsl:NAME (an LSL stream's name), got {source!r}")
    predictor = StreamPredictor(model, smoothing=smooth or None, switching=switch or None)
    inlet = LslSource(name)
    outlet = LslPublisher(publish, predictor) if publish else None
    say(f"Streaming LSL stream '{name}' ({inlet.rate:g} Hz nominal) through {model} for {seconds:g} s"
        + (f", publishing predictions as '{publish}'" if publish else ""))
    report = run_live(predictor, inlet, seconds, outlet)
    inlet.close()
    counts = ", ".join(f"{k} {v}" for k, v in report.counts.items())
    say(f"{report.samples} samples, {report.outputs} outputs, {report.published} published in {report.seconds:.1f} s;"
        f" {counts}")
    if report.latency_ms:
        say("Update latency (ms): " + ", ".join(f"{k} {v:.3f}" for k, v in report.latency_ms.items()))
