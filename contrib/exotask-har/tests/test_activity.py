"""The activity plugin, through exotask's public API and CLI only: labels at known samples, merging, options,
discovery, and a joint fit, evaluate and transfer end to end on synthetic recordings with activity labels.

The command line runs in this process (:func:`exotask.testing.run`); the listing of ``exotask tasks`` runs the
installed console script once, to show that the entry point is found by a fresh interpreter."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from exotask_har import HUGADB_ACTIVITIES, ActivityTask

from exotask.api import Recording, contract_violations
from exotask.testing import run

ACTIVITY_OF_TERRAIN = {"level_walking": "walking", "stair_ascent": "going_up", "stair_descent": "going_down"}


def _recording(activity: list[str]) -> Recording:
    n = len(activity)
    return Recording(rate=50.0, imu=np.zeros((n, 6), np.float32), labels={"activity": np.array(activity)},
                     subject="s1", recording_id="r1", source="test")


def test_labels_follow_the_activity_column_and_mask_the_rest():
    task = ActivityTask({"classes": ["walking", "sitting"]})
    labels = task.labels(_recording(["walking", "sitting", "", "running", "walking"]))
    assert labels.target.dtype == np.int64
    assert labels.valid.tolist() == [True, True, False, False, True]
    assert labels.target[labels.valid].tolist() == [0, 1, 0]


def test_merged_classes_share_one_index():
    task = ActivityTask({"classes": ["walking", "elevator"],
                         "merge": {"elevator": ["up_by_elevator", "down_by_elevator"]}})
    labels = task.labels(_recording(["up_by_elevator", "down_by_elevator", "walking", "elevator"]))
    # the merged class's own name is not a recorded activity unless listed among its sources
    assert labels.valid.tolist() == [True, True, True, False]
    assert labels.target[:3].tolist() == [1, 1, 0]
    assert task.class_names() == ["walking", "elevator"]


@pytest.mark.parametrize("options, words", [
    ({"merge": {"lift": ["up_by_elevator"]}}, "not in classes"),
    ({"classes": ["a", "b", "c"], "merge": {"a": ["x"], "b": ["x"]}}, "merged into both"),
    ({"classes": ["a", "a"]}, "distinct"),
    ({"colour": "red"}, "colour"),
])
def test_bad_options_are_refused(options, words):
    with pytest.raises(Exception, match=words):
        ActivityTask(options)


def test_contract_and_defaults():
    assert contract_violations(ActivityTask, "activity") == []
    task = ActivityTask()
    assert task.class_names() == HUGADB_ACTIVITIES
    head = task.build_head((32, 25))
    out = head(torch.zeros(4, 32, 25))
    assert out.shape == (4, len(HUGADB_ACTIVITIES))
    assert task.loss(out, torch.zeros(4, dtype=torch.int64)).shape == (4,)
    probs = task.export_decode(out)
    assert torch.allclose(probs.sum(dim=1), torch.ones(4))
    m = task.metrics()
    assert set(m) == {"accuracy", "balanced_accuracy", "macro_f1", "confusion"}


def test_balanced_accuracy_ignores_absent_classes():
    m = ActivityTask({"classes": ["a", "b", "c"]}).metrics()["balanced_accuracy"]
    m.update(torch.tensor([[9.0, 0, 0], [0, 9.0, 0], [9.0, 0, 0], [0, 9.0, 0]]), torch.tensor([0, 1, 1, 1]))
    assert m.compute().item() == pytest.approx((1 + 2 / 3) / 2)  # class c absent: not counted as recall 0


#: the console script pip installed beside this interpreter
EXOTASK = str(Path(sys.executable).with_name("exotask"))


def _exotask(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    """``exotask ARGS`` in this process, in ``cwd``, with the variables ``env`` set."""
    return run(*args, cwd=cwd, env=env)


def test_exotask_tasks_lists_it_beside_the_built_in_tasks(tmp_path):
    done = subprocess.run([EXOTASK, "tasks", "--json"], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    rows = {r["name"]: r for r in json.loads(done.stdout)}
    assert rows["activity"]["distribution"] == "exotask-har" and rows["activity"]["status"] == "ok"
    assert rows["activity"]["attach"] == "block4" and "balanced_accuracy" in rows["activity"]["metrics"]
    assert {"gait_phase", "terrain"} <= set(rows)


def test_registered_under_exotask_tasks():
    from importlib.metadata import entry_points

    (ep,) = [e for e in entry_points(group="exotask.tasks") if e.name == "activity"]
    assert ep.load() is ActivityTask
    assert ep.dist.metadata["Name"] == "exotask-har"


@pytest.fixture(scope="module")
def activity_data(tmp_path_factory) -> Path:
    """Synthetic CSV recordings (exotask data synth) with a label_activity column: each file's terrain as an
    activity, and its first 3.5 s as standing."""
    root = tmp_path_factory.mktemp("har")
    data = root / "data"
    done = _exotask("data", "synth", "--out", str(data), "--subjects", "3", "--seconds", "8", cwd=root)
    assert done.returncode == 0, done.stderr
    for f in sorted(data.glob("*.csv")):
        lines = f.read_text().splitlines(keepends=True)
        comments = [line for line in lines if line.startswith("#")]  # "# rate_hz: 50" and the like
        rows = list(csv.reader(line for line in lines if not line.startswith("#")))
        head, body = rows[0], rows[1:]
        t, terrain = head.index("time"), head.index("label_terrain")
        activity = ["standing" if float(r[t]) < 3.5 else ACTIVITY_OF_TERRAIN[r[terrain]] for r in body]
        with open(f, "w", newline="") as fh:
            fh.writelines(comments)
            w = csv.writer(fh)
            w.writerow(head + ["label_activity"])
            w.writerows(r + [a] for r, a in zip(body, activity))
    return root


def test_joint_fit_evaluate_and_transfer_end_to_end(activity_data):
    root = activity_data
    cfg = {"seed": 0, "data": {"path": "data"}, "pipeline": {"stride": 12},
           "tasks": {"activity": {"options": {"classes": ["walking", "going_up", "going_down", "standing"]}}},
           "split": {"kind": "subject", "test_fraction": 0.34, "val_fraction": 0.0},
           "train": {"epochs": 2, "lr": 1e-3, "weighting": "uncertainty", "balance": "activity"}}
    (root / "joint.yaml").write_text(yaml.safe_dump(cfg))
    done = _exotask("fit", "--tasks", "gait_phase,activity", "--config", "joint.yaml", "--out", "joint", cwd=root)
    assert done.returncode == 0, done.stderr
    assert "Task 'activity'" in done.stdout and "balanced over the classes of 'activity'" in done.stdout
    metrics = json.loads((root / "joint" / "metrics.json").read_text())
    assert 0.0 <= metrics["test"]["activity/balanced_accuracy"] <= 1.0
    assert np.array(metrics["matrices"]["activity/confusion"]).shape == (4, 4)
    assert (root / "joint" / "activity_confusion.png").is_file()

    done = _exotask("evaluate", "--ckpt", "joint/model.ckpt", cwd=root)
    assert done.returncode == 0, done.stderr
    assert "activity/balanced_accuracy" in done.stdout

    # activities without gait cycles (standing) train from seconds, not cycles
    transfer_cfg = {"tasks": {"activity": {"options": {"classes": ["walking", "going_up", "going_down", "standing"]}}},
                    "transfer": {"head": {"epochs": 2}}}
    (root / "transfer.yaml").write_text(yaml.safe_dump(transfer_cfg))
    done = _exotask("transfer", "--from", "joint/model.ckpt", "--task", "activity", "--replace", "--config",
                    "transfer.yaml", "--data", "data", "--train-seconds", "2", "--out", "har", cwd=root)
    assert done.returncode == 0, done.stderr
    metrics = json.loads((root / "har" / "metrics.json").read_text())
    assert "activity/balanced_accuracy" in metrics["test"]

    done = _exotask("predict", "--ckpt", "har/model.ckpt", "--data", "data", "--out", "predicted-ok", cwd=root)
    assert done.returncode == 0, done.stderr
    first = sorted((root / "predicted-ok").glob("*.csv"))[0].read_text().splitlines()
    header = next(line for line in first if not line.startswith("#"))
    assert "activity" in header and "gait_phase" in header

    # the third-party head exports and quantizes like the built-in ones
    done = _exotask("export", "--ckpt", "har/model.ckpt", "--out", "har_int8.onnx", "--quantize", "int8", cwd=root)
    assert done.returncode == 0, done.stderr
    precision = json.loads((root / "har_int8.json").read_text())["precision"]
    assert precision["precision"] == "int8" and "activity/balanced_accuracy" in precision["change"]
    # and converts to a full-integer LiteRT model that TensorFlow Lite Micro runs (with exotask[litert])
    import importlib.util

    if importlib.util.find_spec("litert_torch") and importlib.util.find_spec("tflite_micro"):
        done = _exotask("export", "--ckpt", "har/model.ckpt", "--out", "har.tflite", "--quantize", "int8", cwd=root)
        assert done.returncode == 0, done.stderr
        lite = json.loads((root / "har.json").read_text())
        assert lite["litert"]["tasks"]["activity"]["decoding"] == "softmax"
        assert "activity/same_class" in lite["precision"]["parity"] and (root / "har.h").is_file()

    # without the plugin, the checkpoint names the distribution to install, in one line, without a traceback
    env = {"EXOTASK_DISABLE_TASKS": "activity"}
    for command in (["evaluate", "--ckpt", "har/model.ckpt"],
                    ["predict", "--ckpt", "har/model.ckpt", "--data", "data", "--out", "predicted"]):
        done = _exotask(*command, cwd=root, env=env)
        assert done.returncode != 0, command
        assert "pip install exotask-har" in done.stderr and "Traceback" not in done.stderr, command
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (root / "predicted").exists()


@pytest.mark.parametrize("target, reason", [
    ("exotask_har_missing_module:ActivityTask", "import failed"),      # an import error
    ("exotask_har:HUGADB_ACTIVITIES", "subclass of exotask.api.Task"),   # a contract breach
])
def test_a_broken_copy_is_reported_and_the_built_in_tasks_keep_working(monkeypatch, target, reason):
    from importlib.metadata import EntryPoint, entry_points

    import exotask.contracts.registry as registry

    def broken_copy(group):
        found = [e for e in entry_points(group=group) if not (group == "exotask.tasks" and e.name == "activity")]
        if group == "exotask.tasks":
            found.append(EntryPoint("activity", target, group))
        return found

    monkeypatch.setattr(registry, "entry_points", broken_copy)
    tasks = registry.discover_tasks()
    assert {"gait_phase", "terrain"} <= set(tasks.names()) and "activity" not in tasks.names()
    (entry,) = [e for e in tasks.broken if e.name == "activity"]
    assert reason in entry.error
    listing = run("tasks")
    assert listing.returncode == 0
    assert "broken" in listing.stdout and "gait_phase" in listing.stdout
