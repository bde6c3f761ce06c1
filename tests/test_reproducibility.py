"""The same command with the same seed gives the same model and figures on CPU (issue 13, item 3)."""

from __future__ import annotations

import json

import torch

from exotask.config import load_config
from exotask.workflows.fit import fit

from .conftest import tiny_config


def test_two_fits_with_one_seed_agree_exactly(tmp_path):
    path = tiny_config(tmp_path, train={"epochs": 2, "batch_size": 64, "lr": 1e-3, "weighting": "dwa"},
                       tasks={"gait_phase": {}, "terrain": {"options": {"classes": ["level_walking", "stair_ascent"]}}})
    for name in ("a", "b"):
        fit(load_config(path), ["gait_phase", "terrain"], tmp_path / name, say=lambda *_: None)
    a, b = (json.loads((tmp_path / n / "metrics.json").read_text()) for n in ("a", "b"))
    assert a["test"] == b["test"] and a["matrices"] == b["matrices"]
    wa, wb = (torch.load(tmp_path / n / "model.ckpt", weights_only=True)["state_dict"] for n in ("a", "b"))
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)
