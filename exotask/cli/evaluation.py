"""``exotask evaluate`` and ``exotask predict``: a trained model on its own test split or on new recordings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import typer

from ..errors import ConfigError
from .app import FORMAT_OPTION, READER_OPTION, app, progress, say, user_errors
from .overrides import pairs
from .training import task_names


def smoothing(items: list[str] | None) -> dict[str, float]:
    """``--smooth terrain=0.5`` → ``{"terrain": 0.5}`` (seconds)."""
    out = {}
    for pair in items or []:
        task, sep, value = pair.partition("=")
        try:
            out[task.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not task.strip():
            raise ConfigError(f"--smooth {pair!r}: expected TASK=SECONDS, e.g. --smooth terrain=0.5")
    return out


SMOOTH_OPTION = typer.Option(None, "--smooth", metavar="TASK=SECONDS", help="causal exponential average of a"
                             " classification task's probabilities, e.g. terrain=0.5")


def switching(items: list[str] | None) -> dict[str, dict[str, Any]]:
    """``--switch terrain=0.2`` → ``{"terrain": {"dwell_s": 0.2}}``; ``terrain=0.2,0.1`` adds a margin of 0.1;
    ``terrain=0.5/level_walking:0.1`` waits 0.5 s before switching into any class but level walking, 0.1 s
    before switching into it (``dwell_into``)."""
    out: dict[str, dict[str, Any]] = {}
    for pair in items or []:
        task, sep, value = pair.partition("=")
        parts = value.split(",")
        dwell, *classes = parts[0].split("/")
        try:
            numbers = [float(dwell)] + [float(x) for x in parts[1:]]
            into = {c.strip(): float(v) for c, _, v in (x.partition(":") for x in classes)}
        except ValueError:
            sep = ""
        if not sep or not task.strip() or len(parts) > 2 or any(not c.partition(":")[0].strip() for c in classes):
            raise ConfigError(f"--switch {pair!r}: expected TASK=DWELL_SECONDS[,MARGIN], the dwell optionally"
                              " followed by /CLASS:SECONDS for the classes it differs for, e.g. --switch"
                              " terrain=0.2 or --switch terrain=0.5/level_walking:0.1")
        out[task.strip()] = dict(zip(("dwell_s", "margin"), numbers))
        if into:
            out[task.strip()]["dwell_into"] = into
    return out


SWITCH_OPTION = typer.Option(None, "--switch", metavar="TASK=DWELL[/CLASS:DWELL…][,MARGIN]", help="a classification"
                             " task's decision changes only once a new class has led for DWELL seconds (and by"
                             " MARGIN in probability), e.g. terrain=0.2; /CLASS:DWELL sets the dwell before"
                             " switching into that class, e.g. terrain=0.5/level_walking:0.1; causal, after --smooth")


@app.command("evaluate")
@user_errors()
def evaluate_cmd(
    ckpt: list[Path] = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` (model.ckpt); repeat"
                                    " it for an ensemble (each task's outputs averaged, as `exotask export --ckpt A"
                                    " --ckpt B` averages them; needs --data)"),
    data: str | None = typer.Option(None, "--data", help="evaluate on every window of this data instead of"
                                       " the checkpoint's own test split"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    out: Path | None = typer.Option(None, "--out", help="also write the metrics as JSON to this file"),
) -> None:
    """Report every task's test metrics of a checkpoint (or of an ensemble of several, on --data)."""
    from ..config import DataSettings
    from ..fileio import atomic_write_text
    from ..workflows.evaluate import evaluate

    new = DataSettings(path=data, format=data_format, options=pairs(option)) if data is not None else None
    result = evaluate(ckpt, new, progress=progress())
    if out is not None:
        atomic_write_text(out, json.dumps(result, indent=2) + "\n")
    for k, v in result["test"].items():
        say(f"{k}: {v:.6g}")


@app.command("predict")
@user_errors()
def predict_cmd(
    ckpt: list[Path] = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` or `exotask"
                                    " transfer`; repeat it for an ensemble (each task's outputs combined, as"
                                    " `exotask export --ckpt A --ckpt B` combines them)"),
    data: str = typer.Option(..., "--data", help="recordings to run the model on (labels and foot contact optional)"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    out: Path = typer.Option(..., "--out", help="folder to create: one <recording>.csv (and .png) per recording"),
    tasks: str | None = typer.Option(None, "--tasks", help="comma-separated tasks to predict (default: all)"),
    plot: bool = typer.Option(False, "--plot", help="also draw predicted (and true) outputs over time per recording"),
    smooth: list[str] | None = SMOOTH_OPTION,
    switch: list[str] | None = SWITCH_OPTION,
) -> None:
    """Run a trained model on recordings: per sample, every task's decoded output (gait phase in %, terrain
    class and its probabilities, ...), with the recording's labels beside where it has them. Samples before
    the first full window have empty cells."""
    from ..config import DataSettings
    from ..workflows.predict import PredictOptions, predict

    predict(ckpt, DataSettings(path=data, format=data_format, options=pairs(option)), out,
            PredictOptions(tasks=task_names(tasks) if tasks else None, plot=plot, smoothing=smoothing(smooth),
                           switching=switching(switch)))
    say(f"Predictions: {out}")
