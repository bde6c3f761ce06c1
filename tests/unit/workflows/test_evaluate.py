"""exotask evaluate: checkpoints of 0.1 score as then; new folders are read as the model's training data was."""

from __future__ import annotations

import json
import shutil

import pytest

from exotask.config import DataSettings
from exotask.model.checkpoint import annotate_checkpoint, load_model
from exotask.workflows.evaluate import evaluate
from tests.helpers import HUGADB, LEGACY, needs_hugadb


def test_a_checkpoint_written_by_exotask_0_1_loads_and_scores_as_then():
    expected = json.loads(LEGACY.with_suffix(".json").read_text())["test"]
    loaded = load_model(LEGACY)
    assert set(loaded.module.tasks) == {"gait_phase", "terrain"}
    got = evaluate(LEGACY)["test"]
    # the synthetic set is regenerated from the checkpoint's settings; since 0.2 it uses standard gravity
    # (9.80665 instead of 9.81 m/s²), which moves these figures by < 1e-6 relative
    assert got == pytest.approx(expected, rel=1e-5)


@needs_hugadb
def test_evaluate_a_checkpoint_on_any_folder_of_hugadb_files(tmp_path, gpr, cli, private_cache):
    folder = tmp_path / "some-hugadb"
    folder.mkdir()
    for name in ("HuGaDB_v1_walking_01_00.txt.xz", "HuGaDB_v1_walking_01_01.txt.xz"):
        shutil.copy(HUGADB / name, folder / name)
    res = cli("evaluate", "--ckpt", gpr, "--data", folder, "--out", tmp_path / "eval.json")
    assert res.returncode == 0, res.stderr
    out = json.loads((tmp_path / "eval.json").read_text())
    assert out["parts"][0]["data"]["format"] == "auto" and out["parts"][0]["windows"] > 1000
    assert 0 < out["test"]["gait_phase/rmse"] < 50
    assert "level_walking" in out["parts"][0]["test_by_terrain"]


@needs_hugadb
def test_evaluate_on_a_new_folder_reads_it_as_the_model_was_trained(tmp_path, gpr, private_cache, messages):
    ckpt = tmp_path / "model.ckpt"
    shutil.copy(gpr, ckpt)
    # as if it had been trained on HuGaDB walking files
    annotate_checkpoint(ckpt, data={"kind": "path", "path": str(HUGADB), "format": "hugadb",
                                    "options": {"side": "left", "activities": ["walking"]}, "recordings": 1})
    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in ("HuGaDB_v1_walking_01_00.txt.xz", "HuGaDB_v1_various_01_00.txt.xz"):
        shutil.copy(HUGADB / name, folder / name)
    out = evaluate(ckpt, DataSettings(path=str(folder)))
    assert out["parts"][0]["data"]["recordings"] == 1  # the walking file only, as trained
    assert any("as the model's training data was read" in m and "activities=['walking']" in m for m in messages)
    out = evaluate(ckpt, DataSettings(path=str(folder), options={"activities": None}))  # the user overrides
    assert out["parts"][0]["data"]["recordings"] == 2
