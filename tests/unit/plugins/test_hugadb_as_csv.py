"""A shared HuGaDB person converted to the generic CSV format (thigh + foot IMU columns, terrain labels, no contact
column) gives the same windows and labels as the HuGaDB reader: a team's own recordings are first-class."""

import importlib.util

import numpy as np
from exotask_plugins.gait_phase import GaitPhaseTask
from exotask_plugins.terrain import TerrainTask

from exotask.contracts.reader import open_data
from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from tests.helpers import HUGADB, ROOT, needs_hugadb

_spec = importlib.util.spec_from_file_location("hugadb_csv", ROOT / "bench" / "hugadb_csv.py")
hugadb_csv = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(hugadb_csv)
SUBJECT = "09"  # walks on the three terrains; the reader masks none of its samples


@needs_hugadb
def test_a_hugadb_person_as_csv_gives_the_same_windows_and_labels(tmp_path):
    folder = hugadb_csv.convert(HUGADB, SUBJECT, tmp_path / "csv")
    as_csv, fmt = open_data(folder)
    assert fmt.name == "csv" and all(r.foot_imu is not None and r.fsr is None and r.contact is None for r in as_csv)
    original = {r.recording_id: r for r in hugadb_csv.person(HUGADB, SUBJECT)}
    assert sorted(original) == sorted(r.recording_id for r in as_csv)
    tasks = {"gait_phase": GaitPhaseTask(), "terrain": TerrainTask()}
    for rec in as_csv:
        assert rec.rate == original[rec.recording_id].rate and rec.subject == original[rec.recording_id].subject
    a = WindowSet([original[r.recording_id] for r in as_csv], tasks, PipelineSettings())
    b = WindowSet(as_csv, tasks, PipelineSettings())
    np.testing.assert_array_equal(a.ends, b.ends)  # the same windows
    for name in tasks:
        np.testing.assert_array_equal(a.valid[name], b.valid[name])  # the same samples labelled
        np.testing.assert_allclose(a.targets[name][a.valid[name]], b.targets[name][b.valid[name]], atol=1e-3)
    picked = np.arange(0, a.ends.size, max(a.ends.size // 40, 1))
    xa, xb = a.batch(a.windows_of(picked))["x"].numpy(), b.batch(b.windows_of(picked))["x"].numpy()
    np.testing.assert_allclose(xa, xb, rtol=1e-3, atol=1e-3)  # the CSV's 6 significant digits
