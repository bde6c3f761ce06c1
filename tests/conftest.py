"""Fixtures every layer's tests share: small deterministic data, the command line in this process, fixture plugin
distributions on the path, and small trained checkpoints made once per session."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest


def _threads_per_worker() -> None:
    """Under pytest-xdist (``-n``), each worker computes on its share of the cores (torch's default is every core,
    so two workers on two cores would start four threads and slow each other down); the processes tests start
    inherit it. Set before any test module imports torch."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "0"))
    if workers:
        os.environ.setdefault("OMP_NUM_THREADS", str(max(1, (os.cpu_count() or 1) // workers)))
        if "torch" in sys.modules:
            sys.modules["torch"].set_num_threads(int(os.environ["OMP_NUM_THREADS"]))


_threads_per_worker()

from exotask.recordings.synth import SynthSettings, generate

from .helpers import FIXTURE_MODULES, PLUGINS, TINY_SYNTH, small_config


@pytest.fixture
def tiny_recordings():
    return generate(SynthSettings(**TINY_SYNTH))


@pytest.fixture
def cli():
    """``cli(*args, cwd=None, env=None)``: ``exotask ARGS`` through the console entry point, in this process
    (:func:`exotask.testing.run`): exit status, stdout and stderr as a ``subprocess.CompletedProcess``. The e2e
    tests run the installed script itself where the process is what they test."""
    from exotask.testing import run

    return run


@pytest.fixture
def plugin_path(monkeypatch):
    """Put fixture plugin folders (demo, broken, dupe) on sys.path so their *.dist-info metadata is found."""

    def add(*names: str) -> None:
        for name in names:
            monkeypatch.syspath_prepend(str(PLUGINS / name))
        for mod in [m for m in sys.modules if m.startswith(FIXTURE_MODULES)]:
            monkeypatch.delitem(sys.modules, mod)

    return add


@pytest.fixture(scope="session")
def gpr(tmp_path_factory) -> Path:
    """A gait-phase model of the small three-terrain set (one epoch): the checkpoint every test that needs a
    trained backbone starts from. Tests that change a checkpoint change a copy."""
    from exotask.workflows.fit import fit

    out = tmp_path_factory.mktemp("gpr") / "run"
    fit(small_config(), ["gait_phase"], out)
    return out / "model.ckpt"


@pytest.fixture(scope="session")
def two_task_ckpt(gpr, tmp_path_factory) -> Path:
    """:func:`gpr` with a terrain head transferred onto it (3 cycles per terrain, 2 epochs): one checkpoint,
    two tasks."""
    from exotask.workflows.transfer import transfer

    out = tmp_path_factory.mktemp("two-tasks") / "run"
    transfer(gpr, "terrain", small_config(transfer={"head": {"epochs": 2}}), out)
    return out / "model.ckpt"


@pytest.fixture
def private_cache(tmp_path, monkeypatch):
    """The parse cache of recordings in this test's own folder (never the user's ``~/.cache/exotask``)."""
    monkeypatch.setenv("EXOTASK_CACHE_DIR", str(tmp_path / "cache"))


@pytest.fixture(scope="session")
def exported(two_task_ckpt, tmp_path_factory):
    """:func:`two_task_ckpt` exported to ONNX: (checkpoint, ONNX file, its metadata). Needs the deploy extra."""
    pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
    from exotask.deploy.export import export_model

    onnx_path = tmp_path_factory.mktemp("export") / "model.onnx"
    meta = export_model(two_task_ckpt, onnx_path)
    return two_task_ckpt, onnx_path, meta


@pytest.fixture(scope="module")
def recordings():
    """The recordings of :data:`tests.helpers.SYNTH3`: two people on three terrains."""
    from .helpers import SYNTH3

    return generate(SynthSettings(**SYNTH3))


@pytest.fixture(scope="module")
def synthetic_set():
    """The built-in synthetic set with its default settings (what `exotask fit` reads without --data)."""
    return generate(SynthSettings())


@pytest.fixture
def messages(caplog):
    """What exotask said during the test (its INFO messages and warnings, loggers ``exotask.*``), read when
    iterated; ``clear()`` forgets what was said so far (to check what one call says)."""
    import logging

    caplog.set_level(logging.INFO, logger="exotask")

    class Messages:
        def __iter__(self):
            return iter([r.getMessage() for r in caplog.records if r.name.startswith("exotask")])

        def clear(self):
            caplog.clear()

    return Messages()
