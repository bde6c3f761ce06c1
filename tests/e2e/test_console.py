"""The installed console script itself (a fresh interpreter, as a user's shell runs it): a usage error and a file
that is not a checkpoint are one line on stderr with exit 2 and no traceback. Every other error line is checked
in-process (tests/unit/cli, tests/e2e/test_bad_inputs.py), through the same entry point."""

from __future__ import annotations

import pytest

from tests.helpers import ROOT, console_script, one_line_error

pytestmark = pytest.mark.e2e


def test_the_console_script_prints_one_line_errors(tmp_path):
    usage = console_script("fit", "--tasks", "gait_phase", "--epochs", "0", cwd=tmp_path)  # before any import of torch
    assert usage.returncode == 2
    one_line_error(usage, "--epochs")
    not_a_checkpoint = console_script("evaluate", "--ckpt", ROOT / "README.md", cwd=tmp_path)  # torch loaded
    assert not_a_checkpoint.returncode == 2
    err = one_line_error(not_a_checkpoint, "not a readable checkpoint", "not a file written by torch.save")
    assert "weights_only=False" not in err and "WeightsUnpickler" not in err
    assert list(tmp_path.iterdir()) == []
