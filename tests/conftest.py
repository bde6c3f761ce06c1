"""Shared fixtures: small deterministic data sets and helpers to expose fixture plugin distributions."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from exotask.recordings.synth import SynthSettings, generate

FIXTURES = Path(__file__).parent / "fixtures"
PLUGINS = FIXTURES / "plugins"

TINY_SYNTH = dict(subjects=3, terrains=["level_walking", "stair_ascent"], cadences=[90, 120], seconds=8.0, seed=3)


@pytest.fixture
def tiny_recordings():
    return generate(SynthSettings(**TINY_SYNTH))


@pytest.fixture
def console(capsys, monkeypatch):
    """The console entry point (``exotask.cli.main``, what the ``exotask`` script runs) in this process: the
    arguments in, the exit status, stdout and stderr out as a ``subprocess.CompletedProcess``, without the seconds
    a fresh interpreter spends importing torch and Lightning. Each test that checks error lines this way keeps one
    real subprocess too."""

    def run(*args) -> subprocess.CompletedProcess:
        from exotask.cli import main

        monkeypatch.setattr(sys, "argv", ["exotask", *map(str, args)])
        code = 0
        try:
            main()
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        out = capsys.readouterr()
        return subprocess.CompletedProcess(["exotask", *map(str, args)], code, out.out, out.err)

    return run


#: the modules of the fixture plugins under tests/fixtures/plugins (forgotten when their folder leaves the path)
FIXTURE_MODULES = ("exotask_demo", "exotask_dupe", "exotask_broken", "exotask_gls", "exotask_raising")


@pytest.fixture
def plugin_path(monkeypatch):
    """Put fixture plugin folders (demo, broken, dupe) on sys.path so their *.dist-info metadata is found."""

    def add(*names: str) -> None:
        for name in names:
            monkeypatch.syspath_prepend(str(PLUGINS / name))
        for mod in [m for m in sys.modules if m.startswith(FIXTURE_MODULES)]:
            monkeypatch.delitem(sys.modules, mod)

    return add


def tiny_config(tmp_path: Path, **overrides) -> Path:
    """A YAML config for quick end-to-end runs on a tiny synthetic set."""
    import yaml

    cfg = {
        "seed": 1,
        "data": {"synth": TINY_SYNTH},
        "pipeline": {"stride": 4},
        "split": {"kind": "random"},
        "train": {"epochs": 2, "batch_size": 64, "lr": 1e-3},
    }
    for key, value in overrides.items():
        cfg[key] = value
    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path
