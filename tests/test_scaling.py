"""Beyond one process (issue 13): data-parallel training with Lightning's DDP on CPU processes, the loaders'
sharding and seeded epoch order, and fits that resume after an interruption to the uninterrupted result."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest
import torch
from torch.utils.data import DistributedSampler, RandomSampler

from exotask.config import load_config
from exotask.data.loaders import EpochSampler, ShardSampler, _order
from exotask.errors import Interrupted
from exotask.workflows import trainer as trainer_module
from exotask.workflows.fit import fit

from .conftest import tiny_config



def quiet(*_):  # a module-level function: ddp_spawn pickles the callbacks that call it
    pass


#: long enough to converge on a small set of three terrains, so that one and two processes can be compared
TRAIN = {"epochs": 4, "batch_size": 32, "lr": 2e-3}
DATA = {"synth": {"subjects": 3, "cadences": [100], "seconds": 10.0, "seed": 5}}
PIPELINE = {"stride": 8}


def small_config(tmp_path, **over):
    return tiny_config(tmp_path, data=DATA, pipeline=PIPELINE, **{"train": TRAIN, **over})


def cli(*args, cwd=None, **kw):
    return subprocess.run([sys.executable, "-m", "exotask.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, "PYTHONPATH": "", "OMP_NUM_THREADS": "1"}, **kw)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") or p.name.endswith(".partial"))


# -- sharding and epoch order -------------------------------------------------------------------------------

def test_one_process_draws_exactly_what_a_seeded_random_sampler_draws_epoch_after_epoch():
    data = list(range(50))
    plain = RandomSampler(data, generator=torch.Generator().manual_seed(7))
    ours = EpochSampler(lambda g: RandomSampler(data, generator=g), 7)
    for epoch in range(3):
        ours.set_epoch(epoch)  # what Lightning calls before every epoch
        assert list(ours) == list(plain)


def test_a_resumed_epoch_sampler_replays_the_order_of_the_epoch_it_resumes_at():
    data = list(range(40))
    straight = EpochSampler(lambda g: RandomSampler(data, generator=g), 3)
    orders = [list(straight) for _ in range(4)]
    resumed = EpochSampler(lambda g: RandomSampler(data, generator=g), 3)
    resumed.set_epoch(2)  # a fit resumed after two finished epochs
    assert list(resumed) == orders[2]
    resumed.set_epoch(3)
    assert list(resumed) == orders[3]


@pytest.mark.parametrize("n", [10, 11])
def test_processes_share_the_windows(n):
    data = list(range(n))
    train = [list(_order(data, True, 0, rank, 2)) for rank in (0, 1)]
    assert all(isinstance(_order(data, True, 0, r, 2), DistributedSampler) for r in (0, 1))
    assert len(train[0]) == len(train[1])  # the same number of steps on every process (DDP needs it)
    assert set(train[0]) | set(train[1]) == set(data)
    evaluation = [list(_order(data, False, 0, rank, 2)) for rank in (0, 1)]
    assert sorted(evaluation[0] + evaluation[1]) == data  # every window scored exactly once, no padding
    assert isinstance(_order(data, False, 0, 1, 2), ShardSampler)


# -- DDP on two CPU processes ---------------------------------------------------------------------------------

def test_ddp_on_two_cpu_processes_writes_one_run_folder_close_to_one_process(tmp_path):
    path = small_config(tmp_path)
    single = fit(load_config(path), ["gait_phase"], tmp_path / "one", say=quiet)
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "two", "--devices", "2",
               "--strategy", "ddp", "--accelerator", "cpu", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.count("Run folder:") == 1  # one process reports
    out = tmp_path / "two"
    assert {"model.ckpt", "metrics.json", "config.yaml", "loss.png"} <= {p.name for p in out.iterdir()}
    assert not (out / "last.ckpt").exists() and leftovers(tmp_path) == []
    metrics = json.loads((out / "metrics.json").read_text())
    # every test window scored once across the two processes (the unpadded shards), metrics synced
    assert metrics["windows"] == single.metrics["windows"]
    one, two = single.metrics["test"]["gait_phase/rmse"], metrics["test"]["gait_phase/rmse"]
    # the stated tolerance (docs/scaling.md): within 1 point of phase RMSE (two processes take half the optimiser
    # steps at twice the global batch; broken sharding or syncing gives tens of points)
    assert abs(two - one) <= 1.0, (one, two)
    saved = load_config(out / "config.yaml").train
    assert (saved.devices, saved.strategy) == (2, "ddp")


def test_transfer_under_ddp_spawn_trains_and_tests_every_window(tmp_path):
    from exotask.workflows.transfer import transfer

    path = small_config(tmp_path, transfer={"epochs": 3, "train_cycles": 3})
    gpr = fit(load_config(path), ["gait_phase"], tmp_path / "gpr", say=quiet).out / "model.ckpt"
    cfg = load_config(path)
    alone = transfer(gpr, "terrain", cfg, None, tmp_path / "one", say=quiet)
    spawned = cfg.model_copy(update={"train": cfg.train.model_copy(update={"devices": 2, "strategy": "ddp_spawn"})})
    res = transfer(gpr, "terrain", spawned, None, tmp_path / "two", say=quiet)
    assert res.metrics["windows"] == alone.metrics["windows"]
    assert res.metrics["matrices"]["terrain/confusion"]  # scored in this process after the spawned fit
    total = np.sum(res.metrics["matrices"]["terrain/confusion"])
    assert total == np.sum(alone.metrics["matrices"]["terrain/confusion"]) == res.metrics["windows"]["test"]
    assert abs(res.metrics["test"]["terrain/accuracy"] - alone.metrics["test"]["terrain/accuracy"]) <= 0.25


def test_device_settings_are_validated_in_one_line(tmp_path, console):
    path = tiny_config(tmp_path)
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "x", "--strategy", "fsdp",
               cwd=tmp_path)
    assert proc.returncode == 2 and "train.strategy" in proc.stderr and "Traceback" not in proc.stderr
    assert proc.stderr.strip().count("\n") == 0
    proc = console("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "x", "--devices", "0")
    assert proc.returncode == 2 and "devices must be at least 1" in proc.stderr
    assert not (tmp_path / "x").exists() and leftovers(tmp_path) == []


# -- resume ---------------------------------------------------------------------------------------------------

def test_a_killed_fit_resumes_to_the_uninterrupted_result(tmp_path):
    path = small_config(tmp_path)
    # the uninterrupted run as a command too: the same thread count, so the same float sums
    assert cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "straight").returncode == 0
    log = open(tmp_path / "killed.log", "w")
    proc = subprocess.Popen([sys.executable, "-m", "exotask.cli", "fit", "--config", str(path), "--tasks",
                             "gait_phase", "--out", str(tmp_path / "run")], stdout=log, stderr=subprocess.STDOUT,
                            cwd=tmp_path, env={**os.environ, "PYTHONPATH": "", "OMP_NUM_THREADS": "1"})
    deadline = time.time() + 300
    while "epoch 2/4" not in (tmp_path / "killed.log").read_text() and time.time() < deadline:
        time.sleep(0.1)
    proc.kill()  # like a power cut: no clean-up runs
    proc.wait()
    assert not (tmp_path / "run").exists() and (tmp_path / "run.partial" / "last.ckpt").is_file()
    resumed = cli("fit", "--resume", tmp_path / "run", cwd=tmp_path)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "Resuming the interrupted fit after epoch" in resumed.stdout
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    straight = json.loads((tmp_path / "straight" / "metrics.json").read_text())
    assert metrics["test"] == straight["test"]  # optimiser, schedule, RNG and data order all restored
    a, b = (torch.load(tmp_path / n / "model.ckpt", weights_only=True)["state_dict"] for n in ("straight", "run"))
    assert all(torch.equal(a[k], b[k]) for k in a)
    # one log, as if never interrupted; no resume state left behind
    assert (tmp_path / "run" / "logs" / "metrics.csv").read_text() == \
        (tmp_path / "straight" / "logs" / "metrics.csv").read_text()
    assert not (tmp_path / "run" / "last.ckpt").exists() and leftovers(tmp_path) == []


def test_ctrl_c_keeps_a_resumable_fit_and_the_same_command_resumes_it(tmp_path, monkeypatch):
    path = small_config(tmp_path, train={**TRAIN, "epochs": 3})
    straight = fit(load_config(path), ["gait_phase"], tmp_path / "straight", say=quiet)
    def ctrl_c_in_epoch_3(self, trainer, pl_module, batch, batch_idx):
        if trainer.current_epoch == 2 and batch_idx == 3:
            raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module.EpochLine, "on_train_batch_start", ctrl_c_in_epoch_3, raising=False)
    with pytest.raises(Interrupted, match=r"interrupted; the fit resumes after epoch 2 with `exotask fit --resume"):
        fit(load_config(path), ["gait_phase"], tmp_path / "run", say=quiet)
    assert not (tmp_path / "run").exists() and (tmp_path / "run.partial").is_dir()
    monkeypatch.delattr(trainer_module.EpochLine, "on_train_batch_start")
    # another command for the same --out is refused, naming the kept fit
    from exotask.errors import ConfigError

    with pytest.raises(ConfigError, match="holds an interrupted fit of other tasks or settings"):
        fit(load_config(path), ["gait_phase", "terrain"], tmp_path / "run", say=quiet)
    said = []
    again = fit(load_config(path), ["gait_phase"], tmp_path / "run", say=said.append)
    assert any("Resuming the interrupted fit after epoch 2/3" in s for s in said)
    assert again.metrics["test"] == straight.metrics["test"] and leftovers(tmp_path) == []


def test_ctrl_c_before_the_first_epoch_ends_leaves_nothing(tmp_path, monkeypatch):
    path = small_config(tmp_path)

    def ctrl_c(self, trainer, pl_module, batch, batch_idx):
        raise KeyboardInterrupt

    monkeypatch.setattr(trainer_module.EpochLine, "on_train_batch_start", ctrl_c, raising=False)
    with pytest.raises(KeyboardInterrupt):
        fit(load_config(path), ["gait_phase"], tmp_path / "run", say=quiet)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny.yaml"]


def test_resume_without_an_interrupted_fit_is_one_line(tmp_path, console):
    proc = cli("fit", "--resume", tmp_path / "nothing", cwd=tmp_path)
    assert proc.returncode == 2 and "no interrupted fit there" in proc.stderr and "Traceback" not in proc.stderr
    proc = console("fit", "--resume", tmp_path / "nothing", "--epochs", "3")
    assert proc.returncode == 2 and "drop --epochs" in proc.stderr


# -- experiment trackers --------------------------------------------------------------------------------------

def test_a_tensorboard_log_beside_the_csv_log(tmp_path):
    pytest.importorskip("tensorboard")
    path = small_config(tmp_path, train={**TRAIN, "epochs": 1})
    proc = cli("fit", "--config", path, "--tasks", "gait_phase", "--out", tmp_path / "run", "--logger", "tensorboard",
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    events = list((tmp_path / "run" / "logs" / "tensorboard").glob("events.out.tfevents.*"))
    assert events and (tmp_path / "run" / "logs" / "metrics.csv").is_file()
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    assert {"train/loss", "val/gait_phase/rmse"} <= set(acc.Tags()["scalars"])
    assert "train.lr" in (tmp_path / "run" / "logs" / "tensorboard" / "hparams.yaml").read_text()


def test_a_tracker_that_is_not_installed_is_one_line_before_any_data(tmp_path, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "mlflow" else real(name, *a))
    from exotask.errors import ConfigError

    with pytest.raises(ConfigError, match=r"train.loggers: 'mlflow' needs the mlflow package.*pip install mlflow"):
        fit(load_config(small_config(tmp_path, train={**TRAIN, "loggers": ["mlflow"]})), ["gait_phase"],
            tmp_path / "run", say=quiet)
    assert not (tmp_path / "run").exists() and leftovers(tmp_path) == []
