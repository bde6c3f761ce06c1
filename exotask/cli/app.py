"""The typer applications and what every command shares: the consoles, the one place that decides how errors and
messages look (:func:`user_errors`, :func:`console_messages`, :func:`main`), and the options several commands take.

Every user error is one line on stderr and a non-zero exit: 2 for a bad input or setting, 74 when the file system
refuses an output, 130 when interrupted. exotask's messages (logging, loggers ``exotask.*``) are printed on stdout
while a command runs.
"""

from __future__ import annotations

import functools
import inspect
import logging
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import typer
from rich.console import Console
from rich.markup import escape

from .._compat import ExotaskDeprecationWarning
from ..errors import ExotaskError, Interrupted, OutputError, os_error_line
from ..workflows.ranks import is_rank_zero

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
experiment_app = typer.Typer(help="Reproduce the paper's experiments.", no_args_is_help=True)

out_console = Console(width=None if sys.stdout.isatty() else 160)
err_console = Console(stderr=True)

#: options several commands share
FORMAT_OPTION = typer.Option(None, "--format", help="dataset reader (csv, hugadb, ...); default: chosen from the"
                             " files (see `exotask data formats`)")
SET_OPTION = typer.Option(None, "--set", metavar="KEY=VALUE", help="a config setting (repeatable), over the"
                          " config file: dotted keys, YAML values, e.g. --set train.lr=3e-4 --set"
                          " train.augment.rotate_deg=15")
READER_OPTION = typer.Option(None, "--option", "-o", metavar="KEY=VALUE",
                             help="a reader option (repeatable), e.g. -o side=both -o rate_hz=100 -o faults.flat_s=0.5;"
                             " values are read as YAML (numbers, true/false, [lists]); see `exotask data formats`")
ACCELERATOR_OPTION = typer.Option(None, "--accelerator", help="override train.accelerator: cpu, gpu, mps or auto")
DEVICES_OPTION = typer.Option(None, "--devices", help="override train.devices: how many devices (GPUs, or CPU"
                              " processes with --strategy ddp) to train on, or auto; the batch size is per device")
STRATEGY_OPTION = typer.Option(None, "--strategy", help="override train.strategy: auto, ddp (one process per"
                               " device) or ddp_spawn (see docs/how-to/scaling.md)")
LOGGER_OPTION = typer.Option(None, "--logger", help="an experiment tracker beside the CSV log (repeatable):"
                             " tensorboard, mlflow or wandb (its package must be installed)")
PRECISION_OPTION = typer.Option(None, "--precision", help="override train.precision: 32-true, bf16-mixed, 16-mixed"
                                " (GPU) or 64-true")
#: the options of a training command that choose where it runs and what tracks it: name → (type, option)
HARDWARE_OPTIONS = {"accelerator": (str | None, ACCELERATOR_OPTION), "devices": (str | None, DEVICES_OPTION),
                    "strategy": (str | None, STRATEGY_OPTION), "precision": (str | None, PRECISION_OPTION),
                    "logger": (list[str] | None, LOGGER_OPTION)}


def hardware_options(command: Callable) -> Callable:
    """Give a training command the :data:`HARDWARE_OPTIONS` (after its own options); it receives their values as one
    dict, its parameter ``hardware``, which typer does not see."""
    signature = inspect.signature(command)
    own = [p for p in signature.parameters.values() if p.name != "hardware"]
    added = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=option, annotation=kind)
             for name, (kind, option) in HARDWARE_OPTIONS.items()]

    @functools.wraps(command)
    def with_hardware(**given):
        hardware = {name: given.pop(name) for name in HARDWARE_OPTIONS}
        return command(**given, hardware=hardware)

    with_hardware.__signature__ = signature.replace(parameters=own + added)
    return with_hardware


def fail(message: str, code: int = 2) -> None:
    """End the command with one line on stderr and exit ``code``."""
    err_console.print(f"[bold red]error:[/] {escape(message)}", highlight=False, soft_wrap=True)
    raise typer.Exit(code)


def say(message: str) -> None:
    """A line on stdout, from the process that reports (rank zero of data-parallel training)."""
    if is_rank_zero():
        out_console.print(message, highlight=False, soft_wrap=True, markup=False)


def progress() -> bool:
    """Whether progress bars are shown (an interactive terminal)."""
    return sys.stderr.isatty()


class _Messages(logging.Handler):
    """exotask's messages (loggers ``exotask.*``) on stdout, from the process that reports: INFO as they are,
    WARNING and above as ``Warning: ...``."""

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        say(f"Warning: {message}" if record.levelno >= logging.WARNING else message)


@contextmanager
def console_messages() -> Iterator[None]:
    """Within the block, exotask's INFO messages, warnings and deprecations are printed, one line each (the program,
    not the library, decides where messages go), and only here: a handler another library put on the root logger
    (LiteRT's converter does) does not print them again; the logger and the warning filters are as they were
    afterwards."""
    logger = logging.getLogger("exotask")
    handler, level, propagate = _Messages(), logger.level, logger.propagate
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    logger.propagate = False
    shown = warnings.showwarning

    def show(message, category, filename, lineno, file=None, line=None):
        if issubclass(category, ExotaskDeprecationWarning):
            say(f"Warning: {message}")
        else:
            shown(message, category, filename, lineno, file, line)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default", ExotaskDeprecationWarning)
            warnings.showwarning = show
            yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)
        logger.propagate = propagate


def user_errors(interrupted: str = "interrupted; nothing was written") -> Callable:
    """Wrap a command: an :class:`ExotaskError` is one line on stderr and exit 2; Ctrl-C is one line (saying what
    was kept) and exit 130."""

    def wrap(command: Callable) -> Callable:
        @functools.wraps(command)
        def run(*args, **kwargs):
            try:
                return command(*args, **kwargs)
            except Interrupted as exc:
                fail(str(exc), 130)
            except OutputError as exc:
                fail(str(exc), 74)
            except ExotaskError as exc:
                fail(str(exc))
            except OSError as exc:  # the file system said no: permission, a full disk, a read-only mount
                fail(f"{os_error_line(exc)}; nothing was written", 74)  # EX_IOERR
            except KeyboardInterrupt:
                fail(interrupted.format(**kwargs), 130)

        return run

    return wrap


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
