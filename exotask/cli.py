"""The ``exotask`` command line (typer). Every user error is one line on stderr and a non-zero exit.

The CLI is the program's entry point, so it is the one place that decides how errors look: every command is
wrapped by :func:`_user_errors`, and :func:`main` turns usage errors (a bad option value, a missing option) into
one line too.
"""

from __future__ import annotations

import functools
import json
import logging
import sys
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterator, List, Optional

import typer
import yaml
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .errors import ConfigError, ExotaskError, Interrupted, OutputError, os_error_line

try:  # typer ≥ 0.24 carries its own copy of click
    from typer._click.exceptions import ClickException, NoArgsIsHelpError
except ImportError:  # pragma: no cover - older typer on click
    from click.exceptions import ClickException
    NoArgsIsHelpError = getattr(__import__("click.exceptions").exceptions, "NoArgsIsHelpError", ())

app = typer.Typer(
    help="Multitask recognition models for lower-limb exoskeletons: gait phase, terrain and more, "
    "on one shared 1-D CNN backbone. Tasks are plugins (see `exotask tasks`).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
data_app = typer.Typer(help="Make and inspect recording sets.", no_args_is_help=True)
app.add_typer(data_app, name="data")

#: the `--format` option every data-reading command shares
FORMAT_OPTION = typer.Option(None, "--format", help="dataset reader (csv, hugadb, ...); default: chosen from the"
                             " files (see `exotask data formats`)")
#: the `--option key=value` option every data-reading command shares (the reader's own options)
SET_OPTION = typer.Option(None, "--set", metavar="KEY=VALUE", help="a config setting (repeatable), over the"
                          " config file: dotted keys, YAML values, e.g. --set train.lr=3e-4 --set"
                          " train.augment.rotate_deg=15")
READER_OPTION = typer.Option(None, "--option", "-o", metavar="KEY=VALUE",
                             help="a reader option (repeatable), e.g. -o side=both -o rate_hz=100 -o faults.flat_s=0.5;"
                             " values are read as YAML (numbers, true/false, [lists]); see `exotask data formats`")

out_console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True)


def _fail(message: str, code: int = 2) -> None:
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def is_rank_zero() -> bool:
    """False in the other processes of data-parallel training (rank zero speaks and writes for them)."""
    if "lightning" not in sys.modules:  # nothing has started Lightning: one process
        return True
    from .workflows.rundir import is_rank_zero as rank_zero

    return rank_zero()


def _say(message: str) -> None:
    if is_rank_zero():
        out_console.print(message, highlight=False, soft_wrap=True, markup=False)


class _Messages(logging.Handler):
    """exotask's messages (loggers ``exotask.*``) on stdout, from the process that reports: INFO as they are,
    WARNING and above as ``Warning: ...``."""

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        _say(f"Warning: {message}" if record.levelno >= logging.WARNING else message)


@contextmanager
def console_messages() -> Iterator[None]:
    """Within the block, exotask's INFO messages and warnings are printed (the program, not the library, decides
    where messages go); the logger is as it was afterwards."""
    logger = logging.getLogger("exotask")
    handler, level = _Messages(), logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


ACCELERATOR_OPTION = typer.Option(None, "--accelerator", help="override train.accelerator: cpu, gpu, mps or auto")
DEVICES_OPTION = typer.Option(None, "--devices", help="override train.devices: how many devices (GPUs, or CPU"
                              " processes with --strategy ddp) to train on, or auto; the batch size is per device")
STRATEGY_OPTION = typer.Option(None, "--strategy", help="override train.strategy: auto, ddp (one process per"
                               " device) or ddp_spawn (see docs/scaling.md)")
LOGGER_OPTION = typer.Option(None, "--logger", help="an experiment tracker beside the CSV log (repeatable):"
                             " tensorboard, mlflow or wandb (its package must be installed)")
PRECISION_OPTION = typer.Option(None, "--precision", help="override train.precision: 32-true, bf16-mixed, 16-mixed"
                                " (GPU) or 64-true")


def _train_options(raw: dict, accelerator: str | None, devices: str | None, strategy: str | None,
              precision: str | None, loggers: list[str] | None = None) -> bool:
    """Put the command line's device and logger settings into ``raw["train"]``; whether any was given."""
    given = {"accelerator": accelerator, "strategy": strategy, "precision": precision, "loggers": loggers or None,
             "devices": None if devices is None else (int(devices) if devices.strip().isdigit() else devices.strip())}
    raw.setdefault("train", {}).update({k: v for k, v in given.items() if v is not None})
    return any(v is not None for v in given.values())


def _user_errors(interrupted: str = "interrupted; nothing was written") -> Callable:
    """Wrap a command: an :class:`ExotaskError` is one line on stderr and exit 2; Ctrl-C is one line (saying what
    was kept) and exit 130."""

    def wrap(command: Callable) -> Callable:
        @functools.wraps(command)
        def run(*args, **kwargs):
            try:
                return command(*args, **kwargs)
            except Interrupted as exc:
                _fail(str(exc), 130)
            except OutputError as exc:
                _fail(str(exc), 74)
            except ExotaskError as exc:
                _fail(str(exc))
            except OSError as exc:  # the file system said no: permission, a full disk, a read-only mount
                _fail(f"{os_error_line(exc)}; nothing was written", 74)  # EX_IOERR
            except KeyboardInterrupt:
                _fail(interrupted.format(**kwargs), 130)

        return run

    return wrap


def reader_options(pairs: list[str] | None, flag: str = "--option", example: str = "side=both") -> dict[str, Any]:
    """``["side=both", "faults.flat_s=0.5"]`` → ``{"side": "both", "faults": {"flat_s": 0.5}}`` (YAML values)."""
    options: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} {pair!r}: expected KEY=VALUE, e.g. {flag} {example}")
        try:
            value = yaml.safe_load(text) if text.strip() else ""
        except yaml.YAMLError:
            value = text
        *parents, leaf = [k.strip() for k in key.split(".")]
        node = options
        for k in parents:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{flag} {pair!r}: '{k}' is given both as a value and as a group")
        node[leaf] = value
    return options


def _raw_config(config: Path | None, data: str | None, data_format: str | None,
                options: list[str] | None = None, settings: list[str] | None = None) -> tuple[dict, str]:
    """A config file's settings as plain data with ``--set`` / ``--data`` / ``--format`` / ``--option`` applied,
    and the source that errors name (the file, or ``command-line options``)."""
    from .config import load_config, merge_settings

    raw = load_config(config).model_dump(mode="json")
    if settings:
        raw = merge_settings(raw, reader_options(settings, "--set", "train.augment.rotate_deg=15"))
    if data is not None:
        raw["data"]["path"] = data
    if data_format is not None:
        raw["data"]["format"] = data_format
    if options:
        raw["data"]["options"] = merge_settings(raw["data"]["options"], reader_options(options))
    return raw, str(config) if config is not None else "command-line options"


def _report_run(result, protocol: str) -> None:
    """The last lines of a training command: test metrics with the split named, and the run folder (from the
    process that wrote it: the command returns before this on the other ranks of data-parallel training)."""
    test = "  ".join(f"{k} {v:.4g}" for k, v in result.metrics["test"].items())
    _say(f"Test ({protocol}): {test}")
    for key, groups in result.metrics.items():
        if key.startswith("test_by_") and groups:
            cells = ["  ".join(f"{k} {v:.4g}" for k, v in row.items() if k != "windows") for row in groups.values()]
            _say(f"  by {key.removeprefix('test_by_')}: " + "; ".join(f"{g}: {c}" for g, c in zip(groups, cells)))
    _say(f"Run folder: {result.out} ({result.seconds:.0f} s)")


def _progress() -> bool:
    return sys.stderr.isatty()


@app.command("tasks")
def tasks_cmd(as_json: bool = typer.Option(False, "--json", help="print machine-readable JSON")) -> None:
    """List every task plugin found in the `exotask.tasks` entry-point group, and any broken ones; then the
    dataset readers of `exotask.readers` and the loss weightings of `exotask.weightings`."""
    from .contracts.registry import discover_readers, discover_tasks, discover_weightings

    reg = discover_tasks()
    rows = []
    for name in reg.names():
        e = reg.entries[name]
        cls = e.cls
        t = cls()
        rows.append({"name": name, "distribution": e.distribution, "version": e.version, "attach": cls.attach,
                     "outputs": cls.outputs, "metrics": sorted(t.metrics()), "requires": sorted(cls.requires),
                     "description": cls.description, "status": "ok"})
    for name, owners in reg.conflicts.items():
        rows.append({"name": name, "distribution": " & ".join(o.distribution for o in owners),
                     "version": " & ".join(o.version for o in owners), "status": "conflict: claimed by several distributions"})
    for e in reg.broken:
        rows.append({"name": e.name, "distribution": e.distribution, "version": e.version,
                     "status": f"broken: {e.error}"})
    if as_json:
        typer.echo(json.dumps(rows, indent=2))
        return
    table = Table(title="exotask tasks", show_lines=False)
    for col in ("name", "distribution", "version", "attach", "outputs", "metrics", "status"):
        table.add_column(col, overflow="fold")
    for r in rows:
        table.add_row(r["name"], r["distribution"], r["version"], r.get("attach", "-"), r.get("outputs", "-"),
                      ", ".join(r.get("metrics", [])) or "-", r["status"])
    out_console.print(table)
    for r in rows:
        if r["status"] == "ok":
            _say(f"  {r['name']}: {r['description']} (needs: {', '.join(r['requires']) or 'imu only'})")
    _list_group("Dataset readers (data.format / --format, entry-point group exotask.readers; options: `exotask data"
                " formats`):", discover_readers())
    _list_group("Loss weightings (train.weighting, entry-point group exotask.weightings):", discover_weightings())


def _list_group(title: str, registry) -> None:
    """One line per plugin of an entry-point group (its description, distribution and version), then its broken
    entries."""
    _say(title)
    for name in registry.names():
        e = registry.entries[name]
        _say(f"  {name}: {e.cls.description} ({e.distribution} {e.version})")
    for e in registry.broken:
        _say(f"  {e.name}: broken: {e.error} ({e.distribution} {e.version})")


@data_app.command("synth")
@_user_errors()
def synth_cmd(
    out: Path = typer.Option(..., "--out", help="folder to write the CSV recordings into (must not exist)"),
    subjects: Optional[int] = typer.Option(None, help="number of simulated subjects"),
    seconds: Optional[float] = typer.Option(None, help="duration of each recording in seconds"),
    rate: Optional[float] = typer.Option(None, help="sampling rate in Hz"),
    seed: Optional[int] = typer.Option(None, help="random seed (same seed, same data)"),
) -> None:
    """Write the built-in synthetic data set (thigh IMU + heel/toe FSR, 3 terrains × 4 cadences per subject)."""
    from pydantic import ValidationError

    from .errors import format_validation_error
    from .recordings.csvformat import write_folder
    from .recordings.synth import SynthSettings, generate

    given = {k: v for k, v in dict(subjects=subjects, seconds=seconds, rate=rate, seed=seed).items() if v is not None}
    try:
        settings = SynthSettings(**given)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, "options", SynthSettings)) from None
    recs = generate(settings)
    write_folder(recs, out)
    _say(f"Wrote {len(recs)} recordings ({settings.subjects} subjects, {settings.seconds:g} s each at"
         f" {settings.rate:g} Hz, seed {settings.seed}) to {out}")


@data_app.command("formats")
def formats_cmd() -> None:
    """List the dataset readers found in the `exotask.datasets` entry-point group."""
    from .contracts.registry import discover_readers

    reg = discover_readers()
    for name in reg.names():
        e = reg.entries[name]
        _say(f"{name} ({e.distribution} {e.version}): {e.cls.description}; files {', '.join(e.cls.patterns)}")
        for field, info in e.cls.Options.model_fields.items():
            default = info.get_default(call_default_factory=True)
            shown = default.model_dump(mode="json") if hasattr(default, "model_dump") else default
            _say(f"    --option {field}=...  (default {shown!r}){': ' + info.description if info.description else ''}")
    for e in reg.broken:
        _say(f"{e.name} ({e.distribution} {e.version}): broken: {e.error}")


@data_app.command("inspect")
@_user_errors()
def inspect_cmd(
    path: str = typer.Argument(..., help="folder (or file) of recordings"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    by: Optional[str] = typer.Option(None, "--by", help="label column to count cycles and stance per (default: the"
                                     " recordings' first label column, e.g. terrain)"),
    plot: Optional[str] = typer.Option(None, "--plot", help="write a PNG of this recording's foot signal, events and labels"),
    out: Optional[Path] = typer.Option(None, "--out", help="where --plot writes (default <recording>.png); with no"
                                       " --plot: write the whole report as JSON here"),
    posture: str = typer.Option("activity=standing", "--posture", help="LABEL=VALUE: the known posture in which"
                                " each person's sensor mounting is estimated (gravity in the sensor frame)"),
    limit: float = typer.Option(20.0, "--mounting-limit", help="degrees: flag a person whose gravity direction in"
                                " the posture lies further than this from the other people's"),
) -> None:
    """Per subject and recording: duration, rate, samples per label value (terrain, activity, ...), gait cycles
    and stance fraction per value of one label (--by), and every sensor fault found with the action taken.
    Then per person: how the input sensor sits (gravity in its frame while standing; the swing axis and the
    angular-rate scale while walking) against the other people, with outliers flagged."""
    from .config import DataSettings
    from .fileio import atomic_write_text
    from .workflows.inspect import MountingCheck, inspect, plot_recording

    data = DataSettings(path=path, format=data_format, options=reader_options(option))
    if plot is not None:
        written = plot_recording(data, plot, out or Path(f"{plot}.png"))
        _say(f"Wrote {written}")
        return
    report = inspect(data, by, MountingCheck(posture=posture, limit_deg=limit))
    by = report["group_by"]
    if out is not None:
        atomic_write_text(out, json.dumps(report, indent=1) + "\n")
    by_subject: dict[str, list[dict]] = {}
    for r in report["recordings"]:
        by_subject.setdefault(r["subject"], []).append(r)
    _say(f"{report['path']} ({report['format']}): {len(report['recordings'])} recordings of {len(by_subject)} subjects,"
         f" {len(report['excluded'])} excluded")
    for subject, rows in sorted(by_subject.items()):
        table = Table(title=f"subject {subject}", title_justify="left")
        for col in ("recording", "s", "Hz", f"samples per {by}", f"cycles per {by}", "stance median [min, max]",
                    "faults / actions"):
            table.add_column(col, overflow="fold")
        for r in rows:
            terr = ", ".join(f"{k} {v}" for k, v in r["samples_per_label"].get(by, {}).items()) or "-"
            cyc = ", ".join(f"{k} {v}" for k, v in r.get("cycles_per_group", {}).items()) or "-"
            stance = ", ".join(f"{k} {m:.2f} [{lo:.2f}, {hi:.2f}]" for k, (m, lo, hi) in r.get("stance_fraction", {}).items()) or "-"
            masked = f"; {r['masked_cycles']} implausible cycles masked" if r.get("masked_cycles") else ""
            table.add_row(r["recording"], f"{r['seconds']:.0f}", f"{r['rate_hz']:g}", terr, cyc, stance,
                          ("; ".join(r["faults"]) or "none") + masked)
        out_console.print(table)
    _print_mounting(report["mounting"])
    if report["excluded"]:
        table = Table(title="excluded recordings", title_justify="left")
        table.add_column("recording")
        table.add_column("why", overflow="fold")
        for rid, why in report["excluded"].items():
            table.add_row(rid, why)
        out_console.print(table)


def _print_mounting(report: dict) -> None:
    """The per-person mounting table of ``data inspect`` and one line per flag."""
    rows = report["subjects"]
    table = Table(title=f"sensor mounting per person (gravity while {report['posture']}; angular rate in gait"
                  " cycles)", title_justify="left")
    for col in ("subject", "posture samples", "gravity in sensor frame", "° from the others'", "swing axis ° from"
                " the others'", "rate spread rad/s", "× the others'", "flag"):
        table.add_column(col, overflow="fold")
    for m in rows:
        g = "-" if m["gravity"] is None else "(" + ", ".join(f"{v:+.2f}" for v in m["gravity"]) + ")"
        table.add_row(m["subject"], str(m["posture_samples"]), g, "-" if m["angle_deg"] is None else f"{m['angle_deg']:.1f}",
                      "-" if m.get("axis_deg") is None else f"{m['axis_deg']:.1f}",
                      "-" if m["rate_spread"] is None else f"{m['rate_spread']:.2f}",
                      "-" if m["rate_ratio"] is None else f"{m['rate_ratio']:.2f}", "; ".join(m["flags"]) or "ok")
    out_console.print(table)
    if not any(m["gravity"] is not None for m in rows):
        _say(f"No still samples labelled {report['posture']}: mounting not estimated (--posture LABEL=VALUE names the"
             " calibration posture)")
    for m in rows:
        for flag in m["flags"]:
            _say(f"subject {m['subject']}: {flag}")


def _smoothing(pairs: list[str] | None) -> dict[str, float]:
    """``["terrain=0.5"]`` → ``{"terrain": 0.5}`` (seconds)."""
    out = {}
    for pair in pairs or []:
        task, sep, value = pair.partition("=")
        try:
            out[task.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep or not task.strip():
            raise ConfigError(f"--smooth {pair!r}: expected TASK=SECONDS, e.g. --smooth terrain=0.5")
    return out


def _split_tasks(tasks: str) -> list[str]:
    names = [t.strip() for t in tasks.split(",") if t.strip()]
    if len(set(names)) != len(names):
        _fail(f"--tasks names a task twice: {tasks}")
    return names


@app.command("fit")
@_user_errors()
def fit_cmd(
    tasks: Optional[str] = typer.Option(None, "--tasks", help="comma-separated task names, trained jointly (see"
                                        " `exotask tasks`)"),
    config: Optional[Path] = typer.Option(None, "--config", help="YAML config (configs/*.yaml); defaults otherwise"),
    data: Optional[str] = typer.Option(None, "--data", help="folder of recordings; default: built-in synthetic data"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    settings: Optional[List[str]] = SET_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", help="run folder to create (default runs/<tasks>-<time>)"),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="override train.epochs"),
    seed: Optional[int] = typer.Option(None, "--seed", help="override the seed (splits, init, shuffling)"),
    split: Optional[str] = typer.Option(None, "--split", help="override split.kind: random, recording or subject"),
    accelerator: Optional[str] = ACCELERATOR_OPTION,
    devices: Optional[str] = DEVICES_OPTION,
    strategy: Optional[str] = STRATEGY_OPTION,
    precision: Optional[str] = PRECISION_OPTION,
    logger: Optional[List[str]] = LOGGER_OPTION,
    resume: Optional[Path] = typer.Option(None, "--resume", help="continue the interrupted fit whose --out was"
                                          " this folder, from its last finished epoch, with its own tasks and"
                                          " settings (running the same command again does the same)"),
) -> None:
    """Train a model for the given tasks and write a run folder: model.ckpt, config.yaml, metrics.json,
    logs/metrics.csv and PNG plots. While it trains, the folder is <out>.partial; an interrupted fit (Ctrl-C,
    an error, a kill) keeps it there after its first epoch, and resumes with --resume <out>."""
    from .config import parse_config
    from .workflows.fit import fit

    if resume is not None:
        given = [f"--{n}" for n, v in (("tasks", tasks), ("config", config), ("data", data), ("format", data_format),
                                       ("option", option), ("out", out), ("epochs", epochs), ("seed", seed),
                                       ("split", split), ("accelerator", accelerator), ("devices", devices),
                                       ("strategy", strategy), ("precision", precision), ("logger", logger)) if v]
        if given:
            _fail(f"--resume continues a fit with its own settings; drop {', '.join(given)}")
        from .workflows.rundir import RESUME_STATE, RunFolder

        run = RunFolder(resume)
        state = run.interrupted_fit()
        if state is None:
            _fail(f"--resume {resume}: no interrupted fit there ({run.partial} does not exist or holds no"
                  " resume state); a fit keeps one once its first epoch has finished")
        result = fit(parse_config(state["config"], str(run.partial / RESUME_STATE)), state["tasks"], resume,
                     progress=_progress())
        if is_rank_zero():
            _report_run(result, f"{result.metrics['split']['kind']} split")
        return
    if tasks is None:
        _fail("give --tasks (e.g. --tasks gait_phase), or --resume RUNDIR to continue an interrupted fit")
    names = _split_tasks(tasks)
    raw, source = _raw_config(config, data, data_format, option, settings)
    if epochs is not None:
        raw["train"]["epochs"] = epochs
    if seed is not None:
        raw["seed"] = seed
    if split is not None:
        raw["split"]["kind"] = split
    _train_options(raw, accelerator, devices, strategy, precision, logger)
    cfg = parse_config(raw, source)
    out = out or Path("runs") / f"{'+'.join(names)}-{time.strftime('%Y%m%d-%H%M%S')}"
    result = fit(cfg, names, out, progress=_progress())
    if not is_rank_zero():  # data-parallel training: rank zero wrote the run folder and reports it
        return
    _report_run(result, f"{result.metrics['split']['kind']} split")


@app.command("transfer")
@_user_errors()
def transfer_cmd(
    from_ckpt: Path = typer.Option(..., "--from", help="checkpoint written by `exotask fit` (any task set)"),
    task: str = typer.Option(..., "--task", help="the new task to add (see `exotask tasks`)"),
    config: Optional[Path] = typer.Option(None, "--config", help="YAML config (e.g. configs/paper_tc.yaml): the"
                                          " task's options, training and transfer settings"),
    data: Optional[str] = typer.Option(None, "--data", help="recordings with labels for the task; default: the"
                                       " checkpoint's own data"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", help="run folder to create (default runs/<task>-transfer-<time>)"),
    train_cycles: Optional[int] = typer.Option(None, "--train-cycles", min=1, help="K gait cycles per class train"
                                               " (default 5; needs foot contact)"),
    train_seconds: Optional[float] = typer.Option(None, "--train-seconds", min=0.01, help="instead: S seconds per class"
                                                  " train, in contiguous stretches (no foot sensor needed)"),
    freeze: Optional[str] = typer.Option(None, "--freeze", help="blocks kept fixed: all (default), none, N, or"
                                         " block1,block2"),
    update_bn_stats: bool = typer.Option(False, "--update-bn-stats", help="let BatchNorm statistics of frozen blocks"
                                         " adapt (changes the old tasks' outputs)"),
    keep_overlap: bool = typer.Option(False, "--keep-overlap", help="keep test windows that overlap a training"
                                      " cycle (the paper's protocol); excluded by default"),
    replace: bool = typer.Option(False, "--replace", help="retrain the task if the checkpoint already has it"),
    calibrate: bool = typer.Option(False, "--calibrate", help="per-user calibration: train the checkpoint's own head"
                                   " of --task further on these recordings (e.g. one trained on other people), with"
                                   " its attach block and options, instead of a new head"),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="override transfer.epochs"),
    settings: Optional[List[str]] = SET_OPTION,
    held_back: Optional[int] = typer.Option(None, "--held-back-cycles", min=0, help="hold this many of the K cycles"
                                            " per class back to choose the epoch count (up to --epochs), then train on"
                                            " all K for it (transfer.held_back_cycles; default 0: --epochs)"),
    seed: Optional[int] = typer.Option(None, "--seed", help="override the seed (which cycles train, init, order)"),
    accelerator: Optional[str] = ACCELERATOR_OPTION,
    devices: Optional[str] = DEVICES_OPTION,
    strategy: Optional[str] = STRATEGY_OPTION,
    precision: Optional[str] = PRECISION_OPTION,
    logger: Optional[List[str]] = LOGGER_OPTION,
) -> None:
    """Add a task to a trained model by frozen-backbone transfer, from a few labelled gait cycles per class.
    The new checkpoint serves every task it now has; the old heads are left untouched."""
    from .config import parse_config
    from .workflows.transfer import transfer

    # the settings: the config file's, with the command line's on top
    raw, source = _raw_config(config, data, data_format, option, settings)
    t = raw["transfer"]
    if train_seconds is not None:
        t["shots"].update(by="seconds", seconds=train_seconds)
    if train_cycles is not None:
        if train_seconds is not None:
            _fail("give --train-cycles or --train-seconds, not both")
        t["shots"].update(by="cycles", cycles=train_cycles, seconds=None)
    for key, value in (("freeze", freeze), ("epochs", epochs)):
        if value is not None:
            t["head"][key] = value
    if held_back is not None:
        t["shots"]["held_back"] = held_back
    if update_bn_stats:
        t["head"]["bn_fixed"] = False
    if keep_overlap:
        t["shots"]["keep_overlap"] = True
    if calibrate:
        t["calibrate"] = True
    if seed is not None:
        raw["seed"] = seed
    _train_options(raw, accelerator, devices, strategy, precision, logger)
    cfg = parse_config(raw, source)
    out = out or Path("runs") / f"{task}-transfer-{time.strftime('%Y%m%d-%H%M%S')}"
    result = transfer(from_ckpt, task, cfg, out, replace=replace, progress=_progress())
    if not is_rank_zero():
        return
    _report_run(result, result.metrics["protocol"]["description"])


@app.command("evaluate")
@_user_errors()
def evaluate_cmd(
    ckpt: Path = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` (model.ckpt)"),
    data: Optional[str] = typer.Option(None, "--data", help="evaluate on every window of this data instead of"
                                       " the checkpoint's own test split"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    out: Optional[Path] = typer.Option(None, "--out", help="also write the metrics as JSON to this file"),
) -> None:
    """Report every task's test metrics of a checkpoint."""
    from .fileio import atomic_write_text
    from .workflows.evaluate import evaluate

    result = evaluate(ckpt, data, progress=_progress(), data_format=data_format, data_options=reader_options(option))
    if out is not None:
        atomic_write_text(out, json.dumps(result, indent=2) + "\n")
    for k, v in result["test"].items():
        _say(f"{k}: {v:.6g}")


@app.command("predict")
@_user_errors()
def predict_cmd(
    ckpt: Path = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` or `exotask transfer`"),
    data: str = typer.Option(..., "--data", help="recordings to run the model on (labels and foot contact optional)"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    out: Path = typer.Option(..., "--out", help="folder to create: one <recording>.csv (and .png) per recording"),
    tasks: Optional[str] = typer.Option(None, "--tasks", help="comma-separated tasks to predict (default: all)"),
    plot: bool = typer.Option(False, "--plot", help="also draw predicted (and true) outputs over time per recording"),
    smooth: Optional[List[str]] = typer.Option(None, "--smooth", metavar="TASK=SECONDS", help="causal exponential"
                                               " average of a classification task's probabilities, e.g. terrain=0.5"),
) -> None:
    """Run a trained model on recordings: per sample, every task's decoded output (gait phase in %, terrain
    class and its probabilities, ...), with the recording's labels beside where it has them. Samples before
    the first full window have empty cells."""
    from .config import DataSettings
    from .workflows.predict import PredictOptions, predict

    predict(ckpt, DataSettings(path=data, format=data_format, options=reader_options(option)), out,
            PredictOptions(tasks=_split_tasks(tasks) if tasks else None, plot=plot, smoothing=_smoothing(smooth)))
    _say(f"Predictions: {out}")


@app.command("export")
@_user_errors("interrupted; nothing was written")
def export_cmd(
    ckpt: Path = typer.Option(..., "--ckpt", help="checkpoint written by `exotask fit` or `exotask transfer`"),
    out: Path = typer.Option(..., "--out", help="the ONNX file to write (its metadata also goes to <out>.json)"),
    rate: Optional[float] = typer.Option(None, "--rate", help="input sampling rate in Hz (default: the training rate)"),
    window_seconds: Optional[float] = typer.Option(None, "--window-seconds", help="window length T in seconds"
                                                   " (default: the middle of the training window lengths)"),
    tasks: Optional[str] = typer.Option(None, "--tasks", help="comma-separated tasks to export (default: all)"),
) -> None:
    """Export a model as one self-contained ONNX file: input `imu` (batch, N, 6) raw samples, oldest first;
    the input pipeline, one backbone pass and every head with its decoding inside the graph."""
    from .deploy.export import export_model

    export_model(ckpt, out, rate, window_seconds, _split_tasks(tasks) if tasks else None)


@app.command("stream")
@_user_errors("interrupted")
def stream_cmd(
    model: Path = typer.Option(..., "--model", help="an ONNX file written by `exotask export`"),
    data: str = typer.Option(..., "--data", help="a recording (file or folder; the first recording is played)"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    realtime: bool = typer.Option(False, "--realtime", help="play at the recording's rate (default: as fast as possible)"),
    recording: Optional[str] = typer.Option(None, "--recording", help="which recording of the folder to play"),
    ckpt: Optional[Path] = typer.Option(None, "--ckpt", help="checkpoint to compare with offline prediction"
                                        " (default: the one the model was exported from, if it is there)"),
    smooth: Optional[List[str]] = typer.Option(None, "--smooth", metavar="TASK=SECONDS", help="causal exponential"
                                               " average of a classification task's probabilities, e.g. terrain=0.5"),
) -> None:
    """Play a recording sample by sample through a StreamPredictor, showing gait phase and terrain live; then
    print the update latency percentiles and how closely the streamed outputs agree with `exotask predict`."""
    from .config import DataSettings
    from .workflows.streaming import Playback, play

    play(model, DataSettings(path=data, format=data_format, options=reader_options(option)),
         Playback(realtime=realtime, recording=recording, ckpt=ckpt, smoothing=_smoothing(smooth)), console=out_console)


experiment_app = typer.Typer(help="Reproduce the paper's experiments.", no_args_is_help=True)
app.add_typer(experiment_app, name="experiment")


def _int_list(text: str | None, option: str) -> list[int] | None:
    if text is None:
        return None
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        _fail(f"{option} expects comma-separated whole numbers, got {text!r}")
    if not values:
        _fail(f"{option} is empty")
    return values


@experiment_app.command("data-efficiency")
@_user_errors("interrupted; finished runs are kept in {out}, rerun the same command to resume")
def data_efficiency_cmd(
    config: Path = typer.Option(Path("configs/paper_tc.yaml"), "--config", help="experiment config"),
    data: Optional[str] = typer.Option(None, "--data", help="recordings with terrain labels and foot contact;"
                                       " default: the config's (the built-in synthetic set)"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    settings: Optional[List[str]] = SET_OPTION,
    from_ckpt: Optional[Path] = typer.Option(None, "--from", help="reuse this gait-phase checkpoint for Model 1"
                                             " instead of pretraining one per seed"),
    out: Path = typer.Option(Path("results/data-efficiency"), "--out", help="results folder (rerun to resume)"),
    cycles: Optional[str] = typer.Option(None, "--cycles", help="training cycles per terrain, e.g. 1,2,5,10,20"
                                         " (--cycles and --models narrow the config's experiment.models_at to the"
                                         " K and models given)"),
    seeds: Optional[str] = typer.Option(None, "--seeds", help="seeds, e.g. 0,1,2,3,4"),
    models: Optional[str] = typer.Option(None, "--models", help="models to run: pretrained (Model 1), scratch"
                                         " (Model 2), mlp (Model 3); per-user calibration also population,"
                                         " population_calibrated (a head trained on the other people), joint_head,"
                                         " joint_head_calibrated (the backbone's own head, with experiment."
                                         "pretrain_task naming the task); the diagnostics finetuned, pretrained_bn"),
    epochs: Optional[int] = typer.Option(None, "--epochs", min=1, help="override transfer.epochs (each model's training)"),
    subjects: Optional[str] = typer.Option(None, "--subjects", help="per-user calibration (experiment.protocol"
                                           " per_subject): the people to calibrate, e.g. 06,07"),
) -> None:
    """Models 1/2/3 (frozen pretrained blocks up to the task's attach block + a new head, the same from scratch,
    a raw-input MLP) on K gait cycles per terrain, over seeds: results.json, results.md, curves, confusion matrix,
    data-efficiency curve. experiment.protocol per_subject: per-user calibration of each person."""
    from .config import parse_config
    from .experiments.data_efficiency import data_efficiency
    from .experiments.settings import narrow_models_at

    raw, source = _raw_config(config, data, data_format, option, settings)
    for key, value in (("cycles", _int_list(cycles, "--cycles")), ("seeds", _int_list(seeds, "--seeds"))):
        if value is not None:
            raw["experiment"][key] = value
    if models is not None:
        raw["experiment"]["models"] = [m.strip() for m in models.split(",") if m.strip()]
    if models is not None or cycles is not None:  # the sweep named here: the config's limits follow it
        raw["experiment"] = narrow_models_at(raw["experiment"])
    if epochs is not None:
        raw["transfer"]["head"]["epochs"] = epochs
    if subjects is not None:
        raw["experiment"]["calibration_subjects"] = [p.strip() for p in subjects.split(",") if p.strip()]
    data_efficiency(parse_config(raw, source), out, from_ckpt, progress=_progress())
    _say((out / "results.md").read_text())
    _say(f"Results: {out}/results.json, results.md and PNG figures")


@experiment_app.command("gait-phase")
@_user_errors("interrupted; finished runs are kept in {out}, rerun the same command to resume")
def gait_phase_cmd(
    config: Path = typer.Option(Path("configs/hugadb_gpr_experiment.yaml"), "--config", help="fit config of each run"),
    data: Optional[str] = typer.Option(None, "--data", help="recordings; default: the config's"),
    data_format: Optional[str] = FORMAT_OPTION,
    option: Optional[List[str]] = READER_OPTION,
    settings: Optional[List[str]] = SET_OPTION,
    splits: str = typer.Option("random,recording,subject", "--splits", help="split kinds to run"),
    seeds: str = typer.Option("0,1,2,3,4", "--seeds", help="one run per seed and split"),
    folds: int = typer.Option(5, "--folds", min=2, help="recording/subject splits: leave-groups-out folds (run i tests"
                              " fold i mod N); as many folds as people: leave one subject out"),
    fold: Optional[int] = typer.Option(None, "--fold", min=0, help="recording/subject splits: every seed tests this"
                                       " fold (the spread over seeds of one fold)"),
    out: Path = typer.Option(Path("results/gait-phase"), "--out", help="results folder (rerun to resume)"),
) -> None:
    """Gait-phase RMSE, mean ± std over runs, per split (random 9:1 over windows, by recording, by subject) and
    per terrain, and per run (its test people): results.json and results.md."""
    from .config import parse_config
    from .experiments.gait_phase import gait_phase

    raw, source = _raw_config(config, data, data_format, option, settings)
    kinds = [k.strip() for k in splits.split(",") if k.strip()]
    bad = [k for k in kinds if k not in ("random", "recording", "subject")]
    if bad:
        _fail(f"--splits: unknown split '{bad[0]}'; allowed: random, recording, subject")
    if fold is not None and fold >= folds:
        _fail(f"--fold {fold}: the folds are numbered 0 to {folds - 1} (--folds {folds})")
    gait_phase(parse_config(raw, source), out, kinds, _int_list(seeds, "--seeds"), folds, fold=fold)
    _say((out / "results.md").read_text())


def main() -> None:
    """The console entry point: usage errors (an option out of range, a missing option, an unknown command)
    are one line on stderr with exit 2, like every other user error."""
    try:
        with console_messages():
            code = app(standalone_mode=False, prog_name="exotask")
    except NoArgsIsHelpError as exc:  # `exotask` alone, `exotask data`: the help, not an error
        exc.show()
        sys.exit(exc.exit_code)
    except ClickException as exc:
        ctx = getattr(exc, "ctx", None)
        hint = f" (see `{ctx.command_path} --help`)" if ctx is not None else ""
        message = " ".join(exc.format_message().split())
        err_console.print(f"[bold red]error:[/] {escape(message)}{hint}", highlight=False, soft_wrap=True)
        sys.exit(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("[bold red]error:[/] interrupted", highlight=False)
        sys.exit(130)
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    main()
