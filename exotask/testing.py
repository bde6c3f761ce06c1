"""Helpers for the tests of exotask and of its plugins.

:func:`run` runs ``exotask ARGS`` through the console entry point in the test's own process and answers as
``subprocess.run([...], capture_output=True, text=True)`` does for the installed script: exit status, stdout and
stderr. A fresh interpreter spends seconds importing torch and Lightning; a plugin's test suite that drives the
command line a dozen times saves minutes. Keep one real subprocess where the process itself is what is tested (a
signal, a kill, data-parallel workers)::

    from exotask.testing import run

    def test_my_task_fits(tmp_path):
        done = run("fit", "--tasks", "my_task", "--out", str(tmp_path / "run"))
        assert done.returncode == 0, done.stderr
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from collections.abc import Iterator, Mapping
from pathlib import Path


@contextlib.contextmanager
def _environment(env: Mapping[str, str | None]) -> Iterator[None]:
    """``os.environ`` with ``env`` applied (a None value removes the variable), restored afterwards."""
    saved = {k: os.environ.get(k) for k in env}
    try:
        _set_environment(env)
        yield
    finally:
        _set_environment(saved)


def _set_environment(values: Mapping[str, str | None]) -> None:
    for k, v in values.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v


def run(*args: object, cwd: str | os.PathLike | None = None,
        env: Mapping[str, str | None] | None = None) -> subprocess.CompletedProcess:
    """``exotask ARGS`` in this process (:func:`exotask.cli.main`, what the console script runs), in ``cwd`` and
    with the variables ``env`` set for the call; the exit status, stdout and stderr as a
    :class:`subprocess.CompletedProcess`. The working folder, the environment and ``sys.argv`` are restored."""
    from .cli import main

    argv = ["exotask", *map(str, args)]
    out, err = io.StringIO(), io.StringIO()
    saved_argv, saved_cwd = sys.argv, Path.cwd()
    code = 0
    try:
        sys.argv = argv
        if cwd is not None:
            os.chdir(cwd)
        with _environment(env or {}), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                main()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = saved_argv
        os.chdir(saved_cwd)
    return subprocess.CompletedProcess(argv, code, out.getvalue(), err.getvalue())
