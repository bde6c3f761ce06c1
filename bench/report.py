"""What every benchmark script does with its result: name the command that measured it, print it, and write it
atomically to ``--write`` when given."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from exotask.fileio import atomic_write_text


def command() -> str:
    """The command line that ran this script, as it would be typed from the repository root."""
    return " ".join(["python", f"bench/{Path(sys.argv[0]).name}", *sys.argv[1:]])


def phase_error(pred, true) -> np.ndarray:
    """``pred − true`` on the gait cycle's circle, in % of the cycle, within [−50, 50) (NaN where either is): the
    numpy twin of :func:`exotask.model.metrics.circular_difference`, for every benchmark that scores a phase."""
    return (np.asarray(pred, dtype=float) - true + 50.0) % 100.0 - 50.0


def circular_mean(phases, axis: int | None = None):
    """The circular mean of phases or phase errors in % of the cycle, within [−50, 50] (a phase: take it
    ``% 100``), over ``axis`` (all values when None; NaN where any averaged value is)."""
    a = np.asarray(phases, dtype=float) * (2 * np.pi / 100.0)
    return np.arctan2(np.sin(a).mean(axis=axis), np.cos(a).mean(axis=axis)) * (100.0 / (2 * np.pi))


OWN_OUTPUT = "The section below is the bench's own output"  # a results file's hand-written part ends at this line


def emit(lines: list[str], write: Path | None) -> str:
    """Print the report and write it to ``write``. A file there whose hand-written part (the question, command and
    conclusion of a study) ends at a line starting with ``OWN_OUTPUT`` keeps that part: only what follows it is
    the report, rewritten."""
    report = "\n".join(lines) + "\n"
    print(report)
    if write:
        kept = ""
        if Path(write).is_file():
            old = Path(write).read_text().splitlines(keepends=True)
            mark = next((i for i, line in enumerate(old) if line.startswith(OWN_OUTPUT)), None)
            if mark is not None:
                kept = "".join(old[: mark + 1]) + "\n"
        atomic_write_text(write, kept + report)
    return report


def hugadb_arguments(doc: str, parser: argparse.ArgumentParser | None = None) -> argparse.Namespace:
    """``--data`` (default: ``$EXOTASK_SHARED/data/hugadb``, else ``../shared/data/hugadb``) and ``--write``, added
    to ``parser`` when a script has arguments of its own; a missing folder ends the script with a one-line message."""
    shared = Path(os.environ.get("EXOTASK_SHARED", Path(__file__).resolve().parents[2] / "shared"))
    ap = parser or argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--data", type=Path, default=shared / "data" / "hugadb", help="the HuGaDB folder")
    ap.add_argument("--write", type=Path, default=None, help="also write the report to this file")
    args = ap.parse_args()
    if not args.data.is_dir():
        raise SystemExit(f"HuGaDB not found at {args.data}; pass --data or set EXOTASK_SHARED")
    return args
