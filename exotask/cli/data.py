"""``exotask data``: make and inspect recording sets."""

from __future__ import annotations

import json
from pathlib import Path

import typer

from ..errors import ConfigError
from . import render
from .app import FORMAT_OPTION, READER_OPTION, data_app, say, user_errors
from .overrides import pairs


@data_app.command("synth")
@user_errors()
def synth_cmd(
    out: Path = typer.Option(..., "--out", help="folder to write the CSV recordings into (must not exist)"),
    subjects: int | None = typer.Option(None, help="number of simulated subjects"),
    seconds: float | None = typer.Option(None, help="duration of each recording in seconds"),
    rate: float | None = typer.Option(None, help="sampling rate in Hz"),
    seed: int | None = typer.Option(None, help="random seed (same seed, same data)"),
    foot_imu: bool = typer.Option(False, "--foot-imu", help="simulate an IMU on the foot of the same leg instead of"
                                  " heel/toe FSR (columns foot_acc_x … foot_gyro_z; gait events from the foot-IMU"
                                  " event detector)"),
) -> None:
    """Write the built-in synthetic data set (thigh IMU + heel/toe FSR or a foot IMU, 3 terrains × 4 cadences per
    subject) as CSV recordings (docs/reference/data-format.md)."""
    from pydantic import ValidationError

    from ..errors import format_validation_error
    from ..recordings.csvformat import write_folder
    from ..recordings.synth import SynthSettings, generate

    given = {k: v for k, v in dict(subjects=subjects, seconds=seconds, rate=rate, seed=seed,
                                   contact="foot_imu" if foot_imu else None).items() if v is not None}
    try:
        settings = SynthSettings(**given)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, "options", SynthSettings)) from None
    recs = generate(settings)
    write_folder(recs, out)
    sensor = "a foot IMU" if settings.contact == "foot_imu" else "heel/toe FSR"
    say(f"Wrote {len(recs)} recordings ({settings.subjects} subjects, {settings.seconds:g} s each at"
        f" {settings.rate:g} Hz, thigh IMU and {sensor}, seed {settings.seed}) to {out}")


@data_app.command("formats")
def formats_cmd() -> None:
    """List the dataset readers found in the `exotask.datasets` entry-point group, with their options."""
    from ..contracts.registry import discover_readers

    render.reader_formats(discover_readers())


@data_app.command("inspect")
@user_errors()
def inspect_cmd(
    path: str = typer.Argument(..., help="folder (or file) of recordings"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    by: str | None = typer.Option(None, "--by", help="label column to count cycles and stance per (default: the"
                                     " recordings' first label column, e.g. terrain)"),
    plot: str | None = typer.Option(None, "--plot", help="write a PNG of this recording's foot signal, events and labels"),
    out: Path | None = typer.Option(None, "--out", help="where --plot writes (default <recording>.png); with no"
                                       " --plot: write the whole report as JSON here"),
    posture: str = typer.Option("activity=standing", "--posture", help="LABEL=VALUE: the known posture in which"
                                " each person's sensor mounting is estimated (gravity in the sensor frame)"),
    limit: float = typer.Option(20.0, "--mounting-limit", help="degrees: flag a person whose gravity direction in"
                                " the posture lies further than this from the other people's"),
    against: str | None = typer.Option(None, "--against", help="a model (model.ckpt, model.onnx or its .json):"
                                          " estimate the rotation from this data's sensor frame to the model's (gravity"
                                          " while still, the thigh's swing axis while walking) and print the -o axes=..."
                                          " map that brings the data into it, or say they agree"),
) -> None:
    """Per subject and recording: duration, rate, samples per label value (terrain, activity, ...), gait cycles
    and stance fraction per value of one label (--by), and every sensor fault found with the action taken.
    Then per person: how the input sensor sits (gravity in its frame while standing; the swing axis and the
    angular-rate scale while walking) against the other people, with outliers flagged."""
    from ..config import DataSettings
    from ..fileio import atomic_write_text
    from ..workflows.inspect import MountingCheck, inspect, plot_recording

    data = DataSettings(path=path, format=data_format, options=pairs(option))
    if plot is not None:
        written = plot_recording(data, plot, out or Path(f"{plot}.png"))
        say(f"Wrote {written}")
        return
    report = inspect(data, by, MountingCheck(posture=posture, limit_deg=limit, against=against))
    if out is not None:
        atomic_write_text(out, json.dumps(report, indent=1) + "\n")
    render.inspect_report(report)
