"""The HuGaDB reader: units, sides and mirroring, compressed files, the parse cache, sensor faults listed or found, its
one-line errors, activities without gait, and the real files."""

from __future__ import annotations

import gzip
import lzma
import os

import numpy as np
import pytest
from exotask_plugins.datasets import hugadb
from exotask_plugins.datasets.hugadb import COLUMNS, HugadbReader

from exotask.contracts.reader import open_data, read_data
from exotask.errors import DataError
from exotask.gait.contact import ContactSettings, recording_cycles
from exotask.recordings.recording import Recording
from tests.helpers import HUGADB, needs_hugadb
from tests.hugadb_files import rows_with, write_hugadb
from tests.signals import synthetic_foot

pytestmark = pytest.mark.usefixtures("private_cache")


def test_header_columns_units_side_and_activity_mapping(tmp_path):
    rows = rows_with(acc_lt_x=16384, gyro_lt_z=1638, acc_rt_x=-16384)  # 1638 raw = 100 °/s
    rows[:100, COLUMNS.index("act")] = 3
    rows[100:200, COLUMNS.index("act")] = 8
    write_hugadb(tmp_path / "HuGaDB_v1_various_07_03.txt", rows, acts=(3, 8, 1))
    (left,) = HugadbReader({"side": "left"}).read(tmp_path)
    assert (left.subject, left.recording_id, left.rate) == ("07", "HuGaDB_v1_various_07_03", 58.8)
    np.testing.assert_allclose(left.imu[:, 0], 9.80665, atol=0.02)  # raw/16384 g → m/s²
    np.testing.assert_allclose(np.median(left.imu[:, 5]), np.deg2rad(1638 / 16.384), rtol=2e-3)  # raw/16.384 °/s → rad/s
    assert left.foot_imu.shape == (300, 6)
    assert left.labels["terrain"][0] == "stair_ascent" and left.labels["terrain"][150] == ""  # standing: masked
    assert left.labels["terrain"][250] == "level_walking" and left.labels["activity"][150] == "standing"
    (right,) = HugadbReader({"side": "right", "rate_hz": 100}).read(tmp_path)
    np.testing.assert_allclose(right.imu[:, 0], -9.80665, atol=0.02)
    assert right.rate == 100


def test_the_known_mislabelled_stairs_are_read_as_ascents_unless_asked_for_as_published(tmp_path):
    rows = rows_with(act=4)
    rows[:100, COLUMNS.index("act")] = 1
    write_hugadb(tmp_path / "HuGaDB_v1_various_03_05.txt", rows, acts=(1, 4))
    write_hugadb(tmp_path / "HuGaDB_v1_various_03_02.txt", rows, acts=(1, 4))  # not listed: as published
    other, fixed = HugadbReader({"side": "left"}).read(tmp_path)
    assert (other.recording_id, fixed.recording_id) == ("HuGaDB_v1_various_03_02", "HuGaDB_v1_various_03_05")
    assert set(fixed.labels["terrain"][100:]) == {"stair_ascent"} and set(fixed.labels["activity"][100:]) == {"going_up"}
    assert fixed.labels["terrain"][0] == "level_walking"
    assert any("200 samples' activity read as corrected (going_down → going_up" in n for n in fixed.notes)
    assert set(other.labels["terrain"][100:]) == {"stair_descent"} and not other.notes
    _, published = HugadbReader({"side": "left", "fix_labels": False}).read(tmp_path)
    assert set(published.labels["terrain"][100:]) == {"stair_descent"} and not published.notes
    assert set(hugadb.LABEL_FIXES) == {"HuGaDB_v1_various_03_05", "HuGaDB_v1_various_03_06", "HuGaDB_v1_various_02_00"}


def test_a_fix_of_some_rows_relabels_only_those_rows_of_that_activity(tmp_path, monkeypatch):
    rows = rows_with(act=1)
    rows[250:, COLUMNS.index("act")] = 8  # standing
    write_hugadb(tmp_path / "HuGaDB_v1_various_02_00.txt", rows, acts=(1, 8))
    monkeypatch.setitem(hugadb.LABEL_FIXES, "HuGaDB_v1_various_02_00",
                        (hugadb.LabelFix(1, 3, (100, 150)), hugadb.LabelFix(1, 3, (240, 260))))
    (rec,) = HugadbReader({"side": "left"}).read(tmp_path)
    act = rec.labels["activity"]
    assert set(act[100:150]) == set(act[240:250]) == {"going_up"} and set(act[250:260]) == {"standing"}
    assert set(act[:100]) == set(act[150:240]) == {"walking"}
    assert set(rec.labels["terrain"][100:150]) == {"stair_ascent"}
    assert rec.notes == ("60 samples' activity read as corrected (walking → going_up; fix_labels: false reads them as"
                         " published)",)
    (published,) = HugadbReader({"side": "left", "fix_labels": False}).read(tmp_path)
    assert set(published.labels["activity"][:250]) == {"walking"} and not published.notes


def test_both_sides_give_two_recordings_with_the_right_side_mirrored(tmp_path):
    wave = np.random.default_rng(2).integers(-3000, 3000, (300, 6)) + [16384, 0, 0, 0, 0, 0]  # acc x: ~1 g
    left_raw = {f"{k}_lt_{a}": wave[:, i] for i, (k, a) in enumerate((k, a) for k in ("acc", "gyro") for a in "xyz")}
    right_raw = {name.replace("_lt_", "_rt_"): v * (-1 if name in ("acc_lt_y", "gyro_lt_x", "gyro_lt_z") else 1)
                 for name, v in left_raw.items()}  # the mirror image of the left thigh
    rows = rows_with(**left_raw, **right_raw)
    write_hugadb(tmp_path / "HuGaDB_v1_walking_05_00.txt", rows)
    write_hugadb(tmp_path / "HuGaDB_v1_walking_05_01.txt", rows)
    recs = HugadbReader({"side": "both"}).read(tmp_path)
    assert [r.recording_id for r in recs] == ["HuGaDB_v1_walking_05_00:left", "HuGaDB_v1_walking_05_00:right",
                                              "HuGaDB_v1_walking_05_01:left", "HuGaDB_v1_walking_05_01:right"]
    left, right = recs[:2]
    assert left.session == right.session == "HuGaDB_v1_walking_05_00" and (left.side, right.side) == ("left", "right")
    np.testing.assert_allclose(right.imu, left.imu, atol=1e-6)  # reflected into the left side's frame
    (plain,) = HugadbReader({"side": "right", "mirror_right": False}).read(tmp_path / "HuGaDB_v1_walking_05_00.txt")
    np.testing.assert_allclose(plain.imu[:, [1, 3, 5]], -left.imu[:, [1, 3, 5]], atol=1e-6)
    np.testing.assert_allclose(plain.imu[:, [0, 2, 4]], left.imu[:, [0, 2, 4]], atol=1e-6)


def test_recording_split_keeps_both_sides_of_a_walk_together():
    from exotask_plugins.gait_phase import GaitPhaseTask

    from exotask.data.pipeline import PipelineSettings
    from exotask.data.windowset import WindowSet

    acc, gyro, _, _ = synthetic_foot(58.8, seed=1)
    foot = np.concatenate([acc, gyro], axis=1).astype(np.float32)
    recs = [Recording(rate=58.8, imu=foot.copy(), foot_imu=foot, subject=f"{i // 4:02d}", recording_id=f"w{i // 2}:{side}",
                      session=f"w{i // 2}", side=side) for i, side in zip(range(12), ["left", "right"] * 6)]
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=8))
    split = ws.split("recording", 0.2, 0.2, seed=0)
    session_of_end = np.array([r.session for r in recs])[ws.end_recording]
    parts = [set(session_of_end[split.part(p)]) for p in ("train", "val", "test")]
    assert all(parts) and not (parts[0] & parts[1] or parts[0] & parts[2] or parts[1] & parts[2])
    side_of_end = np.array([r.side for r in recs])[ws.end_recording]
    assert set(side_of_end[split.part("test")]) == {"left", "right"}


@pytest.mark.parametrize("suffix, opener", [(".txt.xz", lzma.open), (".txt.gz", gzip.open)])
def test_compressed_files_read_the_same(tmp_path, suffix, opener):
    rows = rows_with()
    write_hugadb(tmp_path / "HuGaDB_v1_walking_01_00.txt", rows)
    (plain,) = HugadbReader().read(tmp_path / "HuGaDB_v1_walking_01_00.txt")
    comp = write_hugadb(tmp_path / f"HuGaDB_v1_walking_01_01{suffix}", rows, opener=opener)
    (packed,) = HugadbReader().read(comp)
    np.testing.assert_array_equal(plain.imu, packed.imu)


def test_cache_hit_and_invalidation(tmp_path, monkeypatch):
    f = write_hugadb(tmp_path / "HuGaDB_v1_walking_02_00.txt", rows_with())
    calls = []
    real = hugadb.parse_file
    monkeypatch.setattr(hugadb, "parse_file", lambda p: calls.append(p) or real(p))
    HugadbReader().read(f)
    HugadbReader().read(f)
    assert len(calls) == 1  # the second read came from the cache
    write_hugadb(f, rows_with(n=280))
    os.utime(f, ns=(f.stat().st_atime_ns, f.stat().st_mtime_ns + 10**9))
    (rec,) = HugadbReader().read(f)
    assert len(calls) == 2 and rec.n_samples == 280


def test_listed_corrupted_gyro_is_excluded(tmp_path):
    write_hugadb(tmp_path / "HuGaDB_v1_walking_03_00.txt", rows_with())
    write_hugadb(tmp_path / "HuGaDB_v1_walking_03_01.txt", rows_with())
    (tmp_path / "corrupted_gyro.csv").write_text(
        "file,right_foot,left_foot,right_shin,left_shin,right_thigh,left_thigh\r\n"
        "HuGaDB_v1_walking_03_00.txt,OK,OK,OK,OK,OK,Corrupted\r\n"
        "HuGaDB_v1_walking_03_01.txt,Corrupted,OK,,OK,OK,OK\r\n")
    recs, reader = open_data(tmp_path, "hugadb")
    assert [r.recording_id for r in recs] == ["HuGaDB_v1_walking_03_01"]  # right-side faults do not matter for left
    assert "lt gyroscope listed as corrupted" in reader.excluded["HuGaDB_v1_walking_03_00"]
    recs_right, reader_r = open_data(tmp_path, "hugadb", {"side": "right"})
    assert "rf gyroscope listed as corrupted" in reader_r.excluded["HuGaDB_v1_walking_03_01"]


def test_foot_optional_keeps_thigh_only_recordings_for_thigh_tasks(tmp_path):
    write_hugadb(tmp_path / "HuGaDB_v1_walking_03_00.txt", rows_with())                      # foot listed
    write_hugadb(tmp_path / "HuGaDB_v1_walking_03_01.txt", rows_with(gyro_lf_x=np.full(300, 17)))  # foot dead
    write_hugadb(tmp_path / "HuGaDB_v1_walking_03_02.txt", rows_with())                      # thigh listed
    (tmp_path / "corrupted_gyro.csv").write_text(
        "file,right_foot,left_foot,right_shin,left_shin,right_thigh,left_thigh\r\n"
        "HuGaDB_v1_walking_03_00.txt,OK,Corrupted,OK,OK,OK,OK\r\n"
        "HuGaDB_v1_walking_03_02.txt,OK,OK,OK,OK,OK,Corrupted\r\n")
    with pytest.raises(DataError, match="all 3 were excluded"):  # the default: gait events need the foot
        open_data(tmp_path, "hugadb")
    recs, reader = open_data(tmp_path, "hugadb", {"foot_required": False})
    by_id = {r.recording_id: r for r in recs}
    assert sorted(by_id) == ["HuGaDB_v1_walking_03_00", "HuGaDB_v1_walking_03_01"]
    assert all(r.foot_imu is None and "contact" not in r.provides() and "label:activity" in r.provides() for r in recs)
    assert "lf gyroscope listed as corrupted" in by_id["HuGaDB_v1_walking_03_00"].notes[0]
    assert "foot gyro_x is dead" in by_id["HuGaDB_v1_walking_03_01"].notes[0]
    assert "lt gyroscope listed as corrupted" in reader.excluded["HuGaDB_v1_walking_03_02"]  # the input still counts


def test_clipped_and_flat_channels_are_found_from_the_signal(tmp_path):
    gyro = np.random.default_rng(1).integers(-3000, 3000, 600)
    gyro[200:212] = 32767  # a gyro pinned at the rail for 12 samples
    write_hugadb(tmp_path / "HuGaDB_v1_walking_04_00.txt", rows_with(n=600, gyro_lt_y=gyro))
    (rec,) = HugadbReader().read(tmp_path)
    assert not rec.input_valid[200:212].any() and rec.input_valid[:150].all()
    assert any("gyro_y: gyro at rail, 12 samples" in n for n in rec.notes)
    dead = write_hugadb(tmp_path / "HuGaDB_v1_walking_04_01.txt", rows_with(n=600, gyro_lf_x=np.full(600, 17)))
    reader = HugadbReader()
    assert reader.read(dead) == []
    assert "foot gyro_x is dead" in reader.excluded["HuGaDB_v1_walking_04_01"]
    railed = np.where(np.arange(600) % 5 == 0, -32768, gyro)  # 20 % at the rail: an amplified gyroscope
    write_hugadb(tmp_path / "HuGaDB_v1_walking_04_02.txt", rows_with(n=600, gyro_lt_x=railed))
    reader = HugadbReader()
    reader.read(tmp_path / "HuGaDB_v1_walking_04_02.txt")
    assert "thigh gyro_x at the rails in" in reader.excluded["HuGaDB_v1_walking_04_02"]


@pytest.mark.parametrize("lines, message", [
    (None, "empty file"),
    (["1\t2"], "line 5: truncated row: expected 39 cells, got 2"),
    (["\t".join(["0"] * 38)] * 2, "line 5: wrong number of cells: expected 39 cells, got 38"),
    (["\t".join(["0"] * 20 + ["x"] + ["0"] * 18)], "line 5, column 'acc_lf_z': expected a whole number, got 'x'"),
])
def test_bad_files_give_one_line_errors(tmp_path, lines, message):
    f = tmp_path / "HuGaDB_v1_walking_05_00.txt"
    if lines is None:
        f.write_text("")
    else:
        good = ["\t".join(map(str, r)) for r in rows_with(n=3)]
        write_hugadb(f, None, text_rows=good + lines if "truncated" in message else lines)
    with pytest.raises(DataError) as exc:
        HugadbReader().read(f)
    assert str(f) in str(exc.value) and message.replace("line 5", "line 8" if "truncated" in message else "line 5") in str(exc.value)
    assert "\n" not in str(exc.value)


def test_wrong_header_columns(tmp_path):
    f = tmp_path / "HuGaDB_v1_walking_05_01.txt"
    f.write_text("#Activity\twalking\n#ActivityID\t1\n#Date\tx\n" + "\t".join(COLUMNS[:-1]) + "\n")
    with pytest.raises(DataError, match="line 4: expected the 39 HuGaDB columns, got 38"):
        HugadbReader().read(f)


def test_folder_without_readable_recordings(tmp_path):
    f = write_hugadb(tmp_path / "HuGaDB_v1_walking_09_00.txt", rows_with())
    (tmp_path / "corrupted_gyro.csv").write_text(
        "file,right_foot,left_foot,right_shin,left_shin,right_thigh,left_thigh\nHuGaDB_v1_walking_09_00.txt,OK,Corrupted,OK,OK,OK,OK\n")
    with pytest.raises(DataError, match="no readable hugadb recordings.*all 1 were excluded"):
        read_data(f.parent, "hugadb")


@needs_hugadb
def test_real_hugadb_files_units_faults_and_events():
    recs, reader = open_data(HUGADB, "hugadb", {"activities": ["walking", "standing", "running"]})
    by_id = {r.recording_id: r for r in recs}
    walk, stand = by_id["HuGaDB_v1_walking_01_00"], by_id["HuGaDB_v1_standing_01_00"]
    assert 9.3 < np.median(np.linalg.norm(stand.imu[:, :3], axis=1)) < 10.3  # standing: about 1 g in m/s²
    assert np.abs(np.median(stand.imu[:, 3:], axis=0)).max() < 0.2  # rad/s, not raw counts
    import csv

    listed = [row["file"].removesuffix(".txt") for row in csv.DictReader(open(HUGADB / "corrupted_gyro.csv"))
              if "Corrupted" in (row["left_thigh"].strip(), row["left_foot"].strip())
              and row["file"].split("_")[2] in ("walking", "standing", "running")]
    assert listed and all(f not in by_id and "listed as corrupted" in reader.excluded[f] for f in listed)
    cycles = recording_cycles(walk, ContactSettings())
    stance = (cycles.end - cycles.strike) / (cycles.end - cycles.start)
    assert len(cycles) > 10 and 0.55 < np.median(stance) < 0.68
    assert any("listed as corrupted" in why for why in reader.excluded.values())


def test_feet_moving_while_people_sit_give_no_gait_phase_labels(tmp_path):
    """Steps found in samples of a no-gait activity (here: sitting) make no gait cycles; the same steps while
    walking do. Subject 15's only usable HuGaDB recording is all sitting and standing up: its 'steps' were labelled."""
    acc, gyro, fo, fs = synthetic_foot(58.8, seed=1)
    raw = {f"acc_lf_{a}": np.round(acc[:, i] / hugadb.ACC_SCALE) for i, a in enumerate("xyz")}
    raw |= {f"gyro_lf_{a}": np.round(gyro[:, i] / hugadb.GYRO_SCALE) for i, a in enumerate("xyz")}
    rows = rows_with(n=acc.shape[0], **raw)
    half = acc.shape[0] // 2
    rows[half:, COLUMNS.index("act")] = 5  # sitting
    write_hugadb(tmp_path / "HuGaDB_v1_various_15_10.txt", rows, acts=(1, 5))
    (rec,) = HugadbReader({}).read(tmp_path)
    assert not rec.contact_valid[half:].any() and rec.contact_valid[:half].all()
    cycles = recording_cycles(rec, ContactSettings())
    assert len(cycles) >= 3 and cycles.end.max() <= half  # walking half: cycles; sitting half: none
    (everywhere,) = HugadbReader({"no_gait_activities": []}).read(tmp_path)
    assert len(recording_cycles(everywhere, ContactSettings())) > len(cycles) + 2
    with pytest.raises(ValueError, match="unknown activity 'sleeping'"):
        HugadbReader({"no_gait_activities": ["sleeping"]})
