"""What only real processes show: data-parallel training on two CPU processes (ddp and ddp_spawn), and a fit killed like
a power cut that resumes to the uninterrupted result."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import torch

from exotask.config import load_config
from exotask.workflows.trainer import resume_point
from tests.helpers import console_script, leftovers, one_torch_thread, run_config

pytestmark = pytest.mark.e2e


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The uninterrupted fit of :func:`run_config` in one process, on one thread as a process started with
    OMP_NUM_THREADS=1 computes (the same float sums): its run folder."""
    from exotask.testing import run

    root = tmp_path_factory.mktemp("straight")
    with one_torch_thread():
        done = run("fit", "--config", run_config(root), "--tasks", "gait_phase", "--out", root / "run")
    assert done.returncode == 0, done.stderr
    return root / "run"


def test_ddp_on_two_cpu_processes_writes_one_run_folder_close_to_one_process(tmp_path, straight):
    path = run_config(tmp_path)
    single = json.loads((straight / "metrics.json").read_text())
    proc = console_script("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "two", "--devices",
                          "2", "--strategy", "ddp", "--accelerator", "cpu", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("Run folder:") == 1  # one process reports
    out = tmp_path / "two"
    assert {"model.ckpt", "metrics.json", "config.yaml", "loss.png"} <= {p.name for p in out.iterdir()}
    assert not (out / "last.ckpt").exists() and leftovers(tmp_path) == []
    metrics = json.loads((out / "metrics.json").read_text())
    # every test window scored once across the two processes (the unpadded shards), metrics synced
    assert metrics["windows"] == single["windows"]
    one, two = single["test"]["gait_phase/rmse"], metrics["test"]["gait_phase/rmse"]
    # the stated tolerance (docs/how-to/scaling.md): within 1 point of phase RMSE (two processes take half the optimiser
    # steps at twice the global batch; broken sharding or syncing gives tens of points)
    assert abs(two - one) <= 1.0, (one, two)
    saved = load_config(out / "config.yaml").train
    assert (saved.devices, saved.strategy) == (2, "ddp")


def test_transfer_under_ddp_spawn_trains_and_tests_every_window(tmp_path, gpr):
    from exotask.workflows.transfer import transfer

    cfg = load_config(run_config(tmp_path, transfer={"head": {"epochs": 3}, "shots": {"cycles": 3}}))
    alone = transfer(gpr, "terrain", cfg, tmp_path / "one")
    spawned = cfg.model_copy(update={"train": cfg.train.model_copy(update={"devices": 2, "strategy": "ddp_spawn"})})
    res = transfer(gpr, "terrain", spawned, tmp_path / "two")
    assert res.metrics["windows"] == alone.metrics["windows"]
    assert res.metrics["matrices"]["terrain/confusion"]  # scored in this process after the spawned fit
    total = np.sum(res.metrics["matrices"]["terrain/confusion"])
    assert total == np.sum(alone.metrics["matrices"]["terrain/confusion"]) == res.metrics["windows"]["test"]
    assert abs(res.metrics["test"]["terrain/accuracy"] - alone.metrics["test"]["terrain/accuracy"]) <= 0.25


def test_a_killed_fit_resumes_to_the_uninterrupted_result(tmp_path, cli, straight):
    path = run_config(tmp_path)
    # the uninterrupted run (straight) and the resumed one in this process, on one thread as the killed process
    # computes: the same float sums
    log = open(tmp_path / "killed.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "exotask.cli", "fit", "--config", str(path), "--tasks",
                             "gait_phase", "--out", str(tmp_path / "run")], stdout=log, stderr=subprocess.STDOUT,
                            cwd=tmp_path, env={**os.environ, "PYTHONPATH": "", "OMP_NUM_THREADS": "1"})
    last, deadline = tmp_path / "run.partial" / "last.ckpt", time.time() + 300
    # the worst moment: just after the checkpoint of epoch 2 is on disk (what the log holds must cover it)
    while not (last.is_file() and resume_point(last)[0] >= 2) and time.time() < deadline and proc.poll() is None:
        time.sleep(0.05)
    proc.kill()  # like a power cut: no clean-up runs
    proc.wait()
    assert not (tmp_path / "run").exists() and last.is_file()
    with one_torch_thread():
        resumed = cli("fit", "--resume", tmp_path / "run", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "Resuming the interrupted fit after epoch 2/4" in resumed.stdout
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["test"] == json.loads((straight / "metrics.json").read_text())["test"]  # optimiser, schedule,
    # RNG and data order all restored
    a, b = (torch.load(d / "model.ckpt", weights_only=True)["state_dict"] for d in (straight, tmp_path / "run"))
    assert all(torch.equal(a[k], b[k]) for k in a)
    # one log, as if never interrupted; no resume state left behind
    assert (tmp_path / "run" / "logs" / "metrics.csv").read_text() == (straight / "logs" / "metrics.csv").read_text()
    assert not (tmp_path / "run" / "last.ckpt").exists() and leftovers(tmp_path) == []
