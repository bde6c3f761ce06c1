"""The getting-started guide runs as written: every ```bash block of docs/getting-started.md, in order, in one
fresh folder, through the installed console script (the ```sh install block is what this suite's own install
did)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.helpers import ROOT

pytestmark = pytest.mark.e2e
GUIDE = ROOT / "docs" / "getting-started.md"


def commands() -> list[str]:
    blocks = re.findall(r"```bash\n(.*?)```", GUIDE.read_text(), flags=re.S)
    return [line for block in blocks for line in block.splitlines() if line.strip()]


def test_the_guide_has_the_whole_path():
    verbs = [c.split()[1] for c in commands()]
    for verb in ("data", "fit", "transfer", "calibrate", "predict", "export", "stream"):
        assert verb in verbs, verb


def test_every_command_of_the_getting_started_guide_runs_as_written(tmp_path):
    pytest.importorskip("onnxruntime", reason="the guide exports and streams: install exotask[deploy]")
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
           "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    out = ""
    for command in commands():
        done = subprocess.run(["bash", "-c", command], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"{command}\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"
        out = done.stdout
    assert (tmp_path / "runs" / "wearer" / "model.ckpt").is_file() and (tmp_path / "model.onnx").is_file()
    assert "Against `exotask predict`" in out and "terrain: samples" in out
