"""Dataset readers as plugins: the registry of formats, choosing a folder's format, and its one-line errors."""

from __future__ import annotations

import numpy as np
import pytest

from exotask.contracts.reader import choose_format, read_data
from exotask.contracts.registry import discover_readers
from exotask.errors import DataError, PluginError
from tests.hugadb_files import rows_with, write_hugadb


def test_reader_registry_formats_and_errors(tmp_path, plugin_path):
    reg = discover_readers()
    assert {"csv", "hugadb"} <= set(reg.names())
    assert reg.get("hugadb").distribution == "exotask"
    with pytest.raises(PluginError, match="unknown data format 'hugdb'.*did you mean hugadb"):
        read_data(tmp_path, "hugdb")
    with pytest.raises(DataError, match="no recordings of a known format; formats: csv"):
        choose_format(tmp_path, reg)
    write_hugadb(tmp_path / "HuGaDB_v1_walking_06_00.txt", rows_with())
    (tmp_path / "corrupted_gyro.csv").write_text("file,right_foot\n")  # a CSV that is not a recording
    assert choose_format(tmp_path, reg) == "hugadb"
    (tmp_path / "rec.csv").write_text("# rate_hz: 50\nacc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z\n" + "0,0,9.8,0,0,0\n" * 100)
    with pytest.raises(DataError, match=r"ambiguous folder.*csv \(1 files\), hugadb \(1 files\); pass --format"):
        choose_format(tmp_path, reg)
    plugin_path("reader")
    sub = tmp_path / "npz" / "P1"
    sub.mkdir(parents=True)
    still = np.zeros((300, 6))
    still[:, 2] = 9.81  # a still thigh reads gravity
    np.savez(sub / "walk.imu.npz", rate=100.0, imu=still, contact=np.zeros(300, dtype=np.int8))
    recs, fmt = read_data(tmp_path / "npz")
    assert fmt == "demo_npz" and recs[0].subject == "P1"
