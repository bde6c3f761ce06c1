"""Golden outputs of four commands on a small synthetic set: a fit, a transfer, a per-user calibration and the
data-efficiency experiment's Models 1 and 2, run through the console entry point as a user types them.

``python bench/golden.py --write`` runs them and stores every number they report (test scalars, per-group
scalars, confusion matrices, window counts; the experiment's runs) in ``tests/e2e/golden/outputs.json``, with the
commit it ran at. ``python bench/golden.py`` (and ``tests/e2e/test_golden.py``) runs them again and checks that
every confusion matrix is identical and every scalar equal at the precision the CLI prints (4 significant digits).
A change that means to move these numbers rewrites the file and says why in its commit.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
GOLDEN = ROOT / "tests" / "e2e" / "golden"
OUTPUTS = GOLDEN / "outputs.json"
CONFIG = GOLDEN / "small.yaml"  # the data, pipeline and training settings every command below shares
#: torch's thread count when the outputs were written (float sums, and so the last digits, depend on it)
THREADS = 2


def commands(tmp: Path) -> list[tuple[str, list[str], Path]]:
    """(name, arguments, the file whose numbers are golden) of each command, in the order they run."""
    c = str(CONFIG)
    return [
        ("fit", ["fit", "--tasks", "gait_phase", "--config", c, "--out", str(tmp / "gpr")], tmp / "gpr" / "metrics.json"),
        ("transfer", ["transfer", "--from", str(tmp / "gpr" / "model.ckpt"), "--task", "terrain", "--config", c,
                      "--train-cycles", "3", "--epochs", "3", "--out", str(tmp / "tc")], tmp / "tc" / "metrics.json"),
        ("calibration", ["transfer", "--from", str(tmp / "tc" / "model.ckpt"), "--task", "terrain", "--calibrate",
                         "--config", c, "--data", str(tmp / "person"), "--train-cycles", "3", "--epochs", "3",
                         "--held-back-cycles", "1", "--seed", "4", "--out", str(tmp / "cal")],
         tmp / "cal" / "metrics.json"),
        ("data-efficiency", ["experiment", "data-efficiency", "--config", c, "--from", str(tmp / "gpr" / "model.ckpt"),
                             "--models", "pretrained,scratch", "--cycles", "2", "--seeds", "0", "--epochs", "2",
                             "--out", str(tmp / "de")], tmp / "de" / "results.json"),
    ]


def person_folder(tmp: Path) -> None:
    """One new person's recordings as CSV files (the calibration's --data): another synthetic seed."""
    run(["data", "synth", "--out", str(tmp / "person"), "--subjects", "1", "--seconds", "10", "--seed", "11"])


def run(args: list[str]) -> None:
    """``exotask ARGS`` in this process, through the console entry point; a failure ends the script with its
    stderr."""
    from exotask.cli import main

    argv, sys.argv = sys.argv, ["exotask", *args]
    err = io.StringIO()
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
            try:
                main()
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.argv = argv
    if code != 0:
        raise SystemExit(f"exotask {' '.join(args)} failed ({code}): {err.getvalue().strip()}")


#: the parts of each output file that hold what the command measured
KEPT = {"fit": ("test", "test_by_terrain", "matrices", "windows", "labels"),
        "transfer": ("test", "matrices", "windows", "excluded_overlapping_windows"),
        "calibration": ("test", "matrices", "windows", "excluded_overlapping_windows"),
        "data-efficiency": ("runs", "summary")}


def measured(name: str, path: Path) -> dict[str, Any]:
    data = json.loads(path.read_text())
    return {k: data[k] for k in KEPT[name] if k in data}


def produce() -> dict[str, Any]:
    """What the commands measure now, computed on :data:`THREADS` threads (restored afterwards)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(THREADS)
    try:
        with tempfile.TemporaryDirectory(prefix="exotask-golden-") as tmp:
            root = Path(tmp)
            person_folder(root)
            out = {}
            for name, args, result in commands(root):
                run(args)
                out[name] = measured(name, result)
            return out
    finally:
        torch.set_num_threads(threads)


def leaves(value: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    """(dotted path, value) of every number and every matrix (a list of lists) in ``value``."""
    if isinstance(value, dict):
        for k, v in value.items():
            yield from leaves(v, f"{path}.{k}" if path else str(k))
    elif isinstance(value, list) and value and all(isinstance(r, list) for r in value):
        yield path, value
    elif isinstance(value, list):
        for i, v in enumerate(value):
            yield from leaves(v, f"{path}[{i}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, value


def printed(x: float) -> str:
    return f"{x:.4g}"


def differences(golden: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """Where ``now`` departs from ``golden``: a matrix not identical, a number not equal at 4 significant digits
    (values equal to 1e-6 relative count as equal, so that a rounding boundary between them is no difference), or a
    number missing."""
    have = dict(leaves(now))
    out = []
    for path, want in leaves(golden):
        if path not in have:
            out.append(f"{path}: missing (golden {want})")
            continue
        got = have[path]
        if isinstance(want, list):
            if got != want:
                out.append(f"{path}: {got} != golden {want}")
        elif printed(got) != printed(want) and not math.isclose(got, want, rel_tol=1e-6, abs_tol=1e-12):
            out.append(f"{path}: {printed(got)} != golden {printed(want)}")
    return out


def commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"store the outputs as the golden ones ({OUTPUTS})")
    args = ap.parse_args()
    now = produce()
    if args.write:
        OUTPUTS.write_text(json.dumps({"commit": commit(), "outputs": now}, indent=1) + "\n")
        print(f"wrote {OUTPUTS}")
        return
    golden = json.loads(OUTPUTS.read_text())
    diff = differences(golden["outputs"], now)
    n = sum(1 for _ in leaves(golden["outputs"]))
    if diff:
        raise SystemExit(f"{len(diff)} of {n} golden values differ from those of {golden['commit']}:\n" + "\n".join(diff))
    print(f"all {n} golden values of {golden['commit']} reproduced")


if __name__ == "__main__":
    main()
