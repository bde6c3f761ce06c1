"""Self-describing checkpoints: unreadable, foreign and unsafe files are named in one line without torch's text."""

from __future__ import annotations

import os
import pickle

import pytest
import torch

from exotask.errors import CheckpointError
from exotask.model.checkpoint import read_checkpoint
from tests.helpers import LEGACY, ROOT, one_line_error


def test_unreadable_checkpoints_are_named_without_torchs_text(tmp_path, cli):
    readme = ROOT / "README.md"
    err = one_line_error(cli("evaluate", "--ckpt", readme), "not a readable checkpoint", "not a file written by torch.save")
    assert "weights_only=False" not in err and "WeightsUnpickler" not in err

    class Payload:
        def __reduce__(self):
            return (os.system, (f"touch {tmp_path / 'pwned'}",))

    evil = tmp_path / "evil.ckpt"
    torch.save({"exotask": {}, "x": Payload()}, evil)
    err = one_line_error(cli("evaluate", "--ckpt", evil), "could run code")
    assert "weights_only=False" not in err and not (tmp_path / "pwned").exists()
    bare = tmp_path / "bare.ckpt"
    bare.write_bytes(pickle.dumps({"a": 1}))
    one_line_error(cli("evaluate", "--ckpt", bare), "bare pickle")
    cut = tmp_path / "cut.ckpt"
    cut.write_bytes(LEGACY.read_bytes()[:5000])
    with pytest.raises(CheckpointError, match="truncated or damaged"):
        read_checkpoint(cut)
