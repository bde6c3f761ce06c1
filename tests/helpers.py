"""What many tests share that is not a fixture: small synthetic data sets, configs built from them, and the check
of a one-line error."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = Path(__file__).parent / "fixtures"
PLUGINS = FIXTURES / "plugins"
#: the modules of the fixture plugins under tests/fixtures/plugins (forgotten when their folder leaves the path)
FIXTURE_MODULES = ("exotask_demo", "exotask_dupe", "exotask_broken", "exotask_gls", "exotask_raising")
#: a checkpoint written by exotask 0.1 (gait phase + terrain), with the test figures it had then beside it
LEGACY = FIXTURES / "checkpoints" / "exotask-0.1.0-gait_phase+terrain.ckpt"

#: the shared data beside the repository (``$EXOTASK_SHARED`` names another place); tests that read it say when
#: it is absent
SHARED = Path(os.environ.get("EXOTASK_SHARED", ROOT.parent / "shared")) / "data"
HUGADB = SHARED / "hugadb"
needs_hugadb = pytest.mark.skipif(not HUGADB.is_dir(), reason=f"HuGaDB files not found at {HUGADB} (set EXOTASK_SHARED)")

#: three simulated people, two terrains, two cadences, 8 s each: the quickest set with every label
TINY_SYNTH = dict(subjects=3, terrains=["level_walking", "stair_ascent"], cadences=[90, 120], seconds=8.0, seed=3)
#: two people on all three terrains at one cadence, ~7 gait cycles per recording: few-shot draws of 3 per class
SYNTH3 = dict(subjects=2, cadences=[100], seconds=10.0, seed=5)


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


def small_settings(**over) -> dict[str, Any]:
    """Plain settings on :data:`SYNTH3` (one epoch of gait phase, a window every 4th sample; a new head from 3
    cycles per terrain for 3 epochs); each keyword's settings are merged over that section's, key by key."""
    from exotask.config import merge_settings

    raw: dict[str, Any] = {"seed": 2, "data": {"synth": SYNTH3}, "pipeline": {"stride": 4},
                           "train": {"epochs": 1, "batch_size": 64, "lr": 1e-3},
                           "transfer": {"head": {"epochs": 3}, "shots": {"cycles": 3}}}
    return merge_settings(raw, over)


def small_config(**over):
    """:func:`small_settings` validated."""
    from exotask.config import parse_config

    return parse_config(small_settings(**over))


def turned(recordings, m):
    """Recordings as a sensor turned by the rotation ``m`` would record them (sensor = m · model), acc and gyro alike."""
    import dataclasses

    import numpy as np

    return [dataclasses.replace(r, imu=np.concatenate([r.imu[:, :3] @ m.T, r.imu[:, 3:] @ m.T], axis=1)
                                .astype(np.float32)) for r in recordings]


def run_ok(*args):
    """``exotask ARGS`` in this process (:func:`exotask.testing.run`), which must succeed."""
    from exotask.testing import run

    done = run(*args)
    assert done.returncode == 0, done.stderr
    return done


def one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> str:
    """The error line of a failed command: a non-zero exit, one line on stderr starting ``error:``, no traceback,
    holding every needle."""
    err = proc.stderr.strip()
    assert proc.returncode != 0 and err.startswith("error:") and "\n" not in err and "Traceback" not in proc.stderr, \
        proc.stderr
    for n in needles:
        assert n in err, err
    return err


def console_script(*args, cwd=None, env=None, **kw) -> subprocess.CompletedProcess:
    """The real thing, for the tests of what only a process shows (a signal, a kill, data-parallel workers, the
    installed script): ``exotask ARGS`` in a fresh interpreter (``python -m exotask.cli``), one torch thread,
    without the caller's PYTHONPATH. Everything else runs the CLI in-process (the ``cli`` fixture)."""
    import os
    import sys

    return subprocess.run([sys.executable, "-m", "exotask.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env={**os.environ, "PYTHONPATH": "", "OMP_NUM_THREADS": "1", **(env or {})}, **kw)


#: long enough to converge on a small set of three terrains, so that one and two processes can be compared
RUN_TRAIN = {"epochs": 4, "batch_size": 32, "lr": 2e-3}
RUN_DATA = {"synth": {"subjects": 3, "cadences": [100], "seconds": 10.0, "seed": 5}}


def run_config(tmp_path: Path, **over) -> Path:
    """The config of the tests of processes, interruptions and resume: three people, four epochs, a window every
    8th sample."""
    return tiny_config(tmp_path, **{"data": RUN_DATA, "pipeline": {"stride": 8}, "train": RUN_TRAIN, **over})


def leftovers(folder: Path) -> list[str]:
    """Hidden or partial folders a command left in ``folder``."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") or p.name.endswith(".partial"))


class one_torch_thread:
    """Within the block, torch computes on one thread (as a process started with OMP_NUM_THREADS=1 does: the same
    float sums); the thread count is restored afterwards."""

    def __enter__(self):
        import torch

        self.threads = torch.get_num_threads()
        torch.set_num_threads(1)

    def __exit__(self, *exc):
        import torch

        torch.set_num_threads(self.threads)


#: how closely an exported model's outputs follow the checkpoint's: gait phase in % of the cycle, probabilities
PHASE_TOL = 0.05
PROB_TOL = 1e-4


def circular(a, b, period: float = 100.0):
    """The distance between phases (in % of the cycle), across the wrap at 100 %."""
    import numpy as np

    return np.abs((np.asarray(a) - np.asarray(b) + period / 2) % period - period / 2)
