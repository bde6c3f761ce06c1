"""``exotask fit`` and ``exotask transfer``: training commands, each a run folder."""

from __future__ import annotations

import time
from enum import Enum
from pathlib import Path

import typer

from ..workflows.ranks import is_rank_zero
from . import render
from .app import FORMAT_OPTION, READER_OPTION, SET_OPTION, app, fail, hardware_options, progress, user_errors
from .overrides import CALIBRATE, FIT, TRANSFER, Overrides, layered, pairs, raw_settings


class Method(str, Enum):
    """How ``exotask calibrate`` changes the head (a head recipe's ``method``)."""

    train = "train"
    offset = "offset"


def task_names(tasks: str) -> list[str]:
    """``--tasks gait_phase,terrain`` → the names, each once (a name given twice is a one-line error)."""
    names = [t.strip() for t in tasks.split(",") if t.strip()]
    if len(set(names)) != len(names):
        fail(f"--tasks names a task twice: {tasks}")
    return names


@app.command("fit")
@user_errors()
@hardware_options
def fit_cmd(
    tasks: str | None = typer.Option(None, "--tasks", help="comma-separated task names, trained jointly (see"
                                        " `exotask tasks`)"),
    config: Path | None = typer.Option(None, "--config", help="YAML config (configs/*.yaml, configs/README.md);"
                                          " defaults otherwise"),
    data: str | None = typer.Option(None, "--data", help="folder of recordings; default: built-in synthetic data"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    settings: list[str] | None = SET_OPTION,
    out: Path | None = typer.Option(None, "--out", help="run folder to create (default runs/<tasks>-<time>)"),
    epochs: int | None = typer.Option(None, "--epochs", min=1, help="override train.epochs"),
    seed: int | None = typer.Option(None, "--seed", help="override the seed (splits, init, shuffling)"),
    split: str | None = typer.Option(None, "--split", help="override split.kind: random, recording or subject"),
    resume: Path | None = typer.Option(None, "--resume", help="continue the interrupted fit whose --out was"
                                          " this folder, from its last finished epoch, with its own tasks and"
                                          " settings (running the same command again does the same)"),
    hardware: dict | None = None,
) -> None:
    """Train a model for the given tasks and write a run folder: model.ckpt, config.yaml, metrics.json,
    logs/metrics.csv and PNG plots. While it trains, the folder is <out>.partial; an interrupted fit (Ctrl-C,
    an error, a kill) keeps it there after its first epoch, and resumes with --resume <out>."""
    from ..config import parse_config, stored_config
    from ..workflows.fit import fit

    flags = dict(data=data, data_format=data_format, epochs=epochs, seed=seed, split=split, **hardware)
    if resume is not None:
        given = [f"--{n}" for n, v in (("tasks", tasks), ("config", config), ("data", data), ("format", data_format),
                                       ("option", option), ("set", settings), ("out", out), ("epochs", epochs),
                                       ("seed", seed), ("split", split), *hardware.items()) if v]
        if given:
            fail(f"--resume continues a fit with its own settings; drop {', '.join(given)}")
        from ..workflows.rundir import RESUME_STATE, RunFolder

        run = RunFolder(resume)
        state = run.interrupted_fit()
        if state is None:
            fail(f"--resume {resume}: no interrupted fit there ({run.partial} does not exist or holds no"
                 " resume state); a fit keeps one once its first epoch has finished")
        result = fit(stored_config(state["config"], str(run.partial / RESUME_STATE)), state["tasks"], resume,
                     progress=progress())
        if is_rank_zero():
            render.run_report(result, f"{result.metrics['split']['kind']} split")
        return
    if tasks is None:
        fail("give --tasks (e.g. --tasks gait_phase), or --resume RUNDIR to continue an interrupted fit")
    names = task_names(tasks)
    raw, source = raw_settings(config, Overrides(FIT, flags, settings, option))
    cfg = parse_config(raw, source)
    out = out or Path("runs") / f"{'+'.join(names)}-{time.strftime('%Y%m%d-%H%M%S')}"
    result = fit(cfg, names, out, progress=progress())
    if not is_rank_zero():  # data-parallel training: rank zero wrote the run folder and reports it
        return
    render.run_report(result, f"{result.metrics['split']['kind']} split")


@app.command("transfer")
@user_errors()
@hardware_options
def transfer_cmd(
    from_ckpt: Path = typer.Option(..., "--from", help="checkpoint written by `exotask fit` (any task set)"),
    task: str = typer.Option(..., "--task", help="the new task to add (see `exotask tasks`)"),
    config: Path | None = typer.Option(None, "--config", help="YAML config (e.g. configs/paper_tc.yaml): the"
                                          " task's options, training and transfer settings"),
    data: str | None = typer.Option(None, "--data", help="recordings with labels for the task, read with the"
                                       " config's reader options (its format and subject filters are its data.path's);"
                                       " default: the config's data.path, else the checkpoint's own data"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    out: Path | None = typer.Option(None, "--out", help="run folder to create (default runs/<task>-transfer-<time>)"),
    train_cycles: int | None = typer.Option(None, "--train-cycles", min=1, help="K gait cycles per class train"
                                               " (transfer.shots.cycles, default 5; needs foot contact)"),
    train_seconds: float | None = typer.Option(None, "--train-seconds", min=0.01, help="instead: S seconds per class"
                                                  " train, in contiguous stretches (transfer.shots.seconds; no foot"
                                                  " sensor needed)"),
    freeze: str | None = typer.Option(None, "--freeze", help="blocks kept fixed: all (default), none, N, or"
                                         " block1,block2 (transfer.head.freeze)"),
    update_bn_stats: bool = typer.Option(False, "--update-bn-stats", help="let BatchNorm statistics of frozen blocks"
                                         " adapt (transfer.head.bn_fixed false; changes the old tasks' outputs)"),
    keep_overlap: bool = typer.Option(False, "--keep-overlap", help="keep test windows that overlap a training"
                                      " cycle (the paper's protocol); excluded by default"),
    spread_over: str | None = typer.Option(None, "--spread-over", help="a task without classes: draw its K cycles"
                                              " as evenly over this label of the recordings as they go, e.g."
                                              " terrain (transfer.shots.spread_over)"),
    replace: bool = typer.Option(False, "--replace", help="retrain the task if the checkpoint already has it"),
    balanced: bool = typer.Option(False, "--balanced", help="instead: every labelled window trains, each class drawn"
                                  " as often as the rarest (transfer.shots.by balanced: a population head trained on"
                                  " whole recordings; test on other data)"),
    calibrate: bool = typer.Option(False, "--calibrate", help="per-user calibration: train the checkpoint's own head"
                                   " of --task further on these recordings (e.g. one trained on other people), with"
                                   " its attach block and options, instead of a new head"),
    epochs: int | None = typer.Option(None, "--epochs", min=1, help="override transfer.head.epochs"),
    settings: list[str] | None = SET_OPTION,
    held_back: int | None = typer.Option(None, "--held-back-cycles", min=0, help="hold this many of the K cycles"
                                            " per class back to choose the epoch count (up to --epochs), then train on"
                                            " all K for it (transfer.shots.held_back; default 0: --epochs)"),
    seed: int | None = typer.Option(None, "--seed", help="override the seed (which cycles train, init, order)"),
    hardware: dict | None = None,
) -> None:
    """Add a task to a trained model by frozen-backbone transfer, from a few labelled gait cycles per class.
    The new checkpoint serves every task it now has; the old heads are left untouched."""
    from ..config import parse_config
    from ..workflows.transfer import transfer

    if sum(v is not None and v is not False for v in (train_cycles, train_seconds, balanced)) > 1:
        fail("give one of --train-cycles, --train-seconds and --balanced")
    flags = dict(data=data, data_format=data_format, train_cycles=train_cycles, train_seconds=train_seconds,
                 balanced=balanced,
                 freeze=freeze, update_bn_stats=update_bn_stats, keep_overlap=keep_overlap, spread_over=spread_over,
                 calibrate=calibrate,
                 epochs=epochs, held_back=held_back, seed=seed, **hardware)
    raw, source = raw_settings(config, Overrides(TRANSFER, flags, settings, option))
    cfg = parse_config(raw, source)
    out = out or Path("runs") / f"{task}-transfer-{time.strftime('%Y%m%d-%H%M%S')}"
    result = transfer(from_ckpt, task, cfg, out, replace=replace, progress=progress())
    if not is_rank_zero():
        return
    render.run_report(result, result.metrics["protocol"]["description"])


@app.command("calibrate")
@user_errors()
@hardware_options
def calibrate_cmd(
    from_ckpt: Path = typer.Option(..., "--from", help="a model with a head of the task (from `exotask fit` or"
                                   " `exotask transfer`), e.g. a terrain head trained on other people"),
    data: str = typer.Option(..., "--data", help="the new wearer's labelled recordings (a folder or one file), any"
                             " format: a folder of the head's training-data format is read with the checkpoint's"
                             " reader options, another format with its own defaults; --option over either"),
    task: str | None = typer.Option(None, "--task", help="the task whose head to calibrate; default: the"
                                       " checkpoint's newest transferred head, or its only task"),
    cycles: int | None = typer.Option(None, "--cycles", min=1, help="K gait cycles per class train (default 5;"
                                         " a task without classes, e.g. gait_phase: K in all; needs foot contact:"
                                         " FSR, a contact column or a foot IMU)"),
    seconds: float | None = typer.Option(None, "--seconds", min=0.01, help="instead: S seconds per class train,"
                                            " in contiguous stretches (no foot sensor needed)"),
    balanced: bool = typer.Option(False, "--balanced", help="instead: every labelled window trains, classes"
                                  " balanced (test on other recordings with `exotask evaluate --data`)"),
    data_format: str | None = FORMAT_OPTION,
    option: list[str] | None = READER_OPTION,
    settings: list[str] | None = SET_OPTION,
    method: Method | None = typer.Option(None, "--method", help="train: the head trains further as its recipe says;"
                                         " offset: nothing trains, the head's constant error on the K cycles is"
                                         " removed (gait phase: its lead, e.g. another lab's event definition;"
                                         " a classifier: one shift per class logit); default: the recipe's"),
    epochs: int | None = typer.Option(None, "--epochs", min=1, help="override the head's recipe's epochs"),
    held_back: int | None = typer.Option(None, "--held-back-cycles", min=1, help="hold this many of the K cycles"
                                            " (per class) back: they choose the epoch count up to --epochs, 0"
                                            " included (the head kept as it came when no epoch beats it on them),"
                                            " then train too"),
    keep_overlap: bool = typer.Option(False, "--keep-overlap", help="keep test windows that overlap a training"
                                      " cycle (excluded by default)"),
    spread_over: str | None = typer.Option(None, "--spread-over", help="a task without classes (gait_phase): draw"
                                              " its K cycles as evenly over this label of the recordings as they go,"
                                              " e.g. terrain: a calibration walk that covers each (measured on HuGaDB:"
                                              " docs/results/personalisation.md)"),
    seed: int | None = typer.Option(None, "--seed", help="override the seed (which cycles train, order)"),
    out: Path | None = typer.Option(None, "--out", help="run folder to create (default runs/<task>-calibrate-<time>)"),
    hardware: dict | None = None,
) -> None:
    """Calibrate a model for a new wearer: train its head of a task further on K gait cycles per class of the
    wearer's recordings (the rest of them test), with the recipe stored beside the head (attach block, learning
    rate, epochs, stride, frozen blocks): no config needed. Prints the head's test metrics before and after, on the
    same windows. Writes a run folder whose model.ckpt serves every task."""
    from ..config import DataSettings, parse_config
    from ..workflows.calibrate import calibration_settings
    from ..workflows.transfer import transfer

    if sum(v is not None and v is not False for v in (cycles, seconds, balanced)) > 1:
        fail("give one of --cycles, --seconds and --balanced")
    new = DataSettings(path=data, format=data_format, options=pairs(option))
    base, name = calibration_settings(from_ckpt, task, new)
    flags = dict(cycles=cycles, seconds=seconds, balanced=balanced, method=method.value if method else None, epochs=epochs,
                 held_back=held_back, keep_overlap=keep_overlap, spread_over=spread_over, seed=seed, **hardware)
    source = f"calibration of {from_ckpt}"
    cfg = parse_config(layered(base, Overrides(CALIBRATE, flags, settings)), source)
    out = out or Path("runs") / f"{name}-calibrate-{time.strftime('%Y%m%d-%H%M%S')}"
    result = transfer(from_ckpt, name, cfg, out, progress=progress())
    if not is_rank_zero():
        return
    render.run_report(result, result.metrics["protocol"]["description"])
