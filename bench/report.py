"""What every benchmark script does with its result: name the command that measured it, print it, and write it
atomically to ``--write`` when given."""

from __future__ import annotations

import sys
from pathlib import Path

from exotask.csvformat import atomic_write_text


def command() -> str:
    """The command line that ran this script, as it would be typed from the repository root."""
    return " ".join(["python", f"bench/{Path(sys.argv[0]).name}", *sys.argv[1:]])


def emit(lines: list[str], write: Path | None) -> str:
    report = "\n".join(lines) + "\n"
    print(report)
    if write:
        atomic_write_text(write, report)
    return report
