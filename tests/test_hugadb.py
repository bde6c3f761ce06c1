"""Dataset readers, the HuGaDB reader, sensor faults and gait events from a foot IMU."""

import gzip
import lzma
import os
from pathlib import Path

import numpy as np
import pytest

from exotask.contracts.reader import choose_format, open_data, read_data
from exotask.contracts.registry import discover_readers
from exotask.errors import DataError, PluginError
from exotask.gait.contact import ContactSettings, recording_cycles
from exotask.gait.foot_imu import FootEventSettings, detect
from exotask.recordings.recording import Recording
from exotask_plugins.datasets import hugadb
from exotask_plugins.datasets.hugadb import COLUMNS, HugadbReader

SHARED = Path(os.environ.get("EXOTASK_SHARED", Path(__file__).resolve().parents[2] / "shared")) / "data" / "hugadb"
needs_shared = pytest.mark.skipif(not SHARED.is_dir(), reason=f"HuGaDB files not found at {SHARED} (set EXOTASK_SHARED)")


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("EXOTASK_CACHE_DIR", str(tmp_path / "cache"))


def write_hugadb(path: Path, rows: np.ndarray, acts=(1,), text_rows=None, opener=open):
    head = ["#Activity\t" + " ".join(hugadb.ACTIVITIES[a] for a in acts), "#ActivityID\t" + " ".join(map(str, acts)),
            "#Date\t10-26-17-47", "\t".join(COLUMNS)]
    body = text_rows if text_rows is not None else ["\t".join(str(int(v)) for v in r) for r in rows]
    with opener(path, "wt") as f:
        f.write("\n".join(head + body) + "\n")
    return path


def rows_with(n=300, act=1, **channels):
    """Raw rows: quiet sensors at 1 g along x, with given columns (name → value or array) set."""
    r = np.zeros((n, len(COLUMNS)), dtype=np.int64)
    for s in hugadb.SENSORS:
        r[:, COLUMNS.index(f"acc_{s}_x")] = 16384
    for name, value in channels.items():
        r[:, COLUMNS.index(name)] = value
    noise = np.random.default_rng(0).integers(-20, 20, size=r.shape)
    noise[:, [COLUMNS.index(c) for c in channels if np.ndim(channels[c]) > 0]] = 0  # given signals stay exact
    r += noise
    r[:, COLUMNS.index("act")] = act
    return r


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
    from exotask.data.windowset import WindowSet
    from exotask.data.pipeline import PipelineSettings
    from exotask_plugins.gait_phase import GaitPhaseTask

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
    np.savez(sub / "walk.imu.npz", rate=100.0, imu=np.zeros((300, 6)), contact=np.zeros(300, dtype=np.int8))
    recs, fmt = read_data(tmp_path / "npz")
    assert fmt == "demo_npz" and recs[0].subject == "P1"


def test_folder_without_readable_recordings(tmp_path):
    f = write_hugadb(tmp_path / "HuGaDB_v1_walking_09_00.txt", rows_with())
    (tmp_path / "corrupted_gyro.csv").write_text(
        "file,right_foot,left_foot,right_shin,left_shin,right_thigh,left_thigh\nHuGaDB_v1_walking_09_00.txt,OK,Corrupted,OK,OK,OK,OK\n")
    with pytest.raises(DataError, match="no readable hugadb recordings.*all 1 were excluded"):
        read_data(f.parent, "hugadb")


def synthetic_foot(rate: float, seed: int = 0, first_peak: float = 6.0):
    """A foot IMU walking at ~1.1 s strides with known events, in a random mounting orientation.

    The sagittal rate per stride: still stance (0) → push-off trough (−6 rad/s) → mid-swing peak (+6) →
    strike trough (−3) → still. Foot-off is where the rate recovers to ``fo_fraction`` of the push-off trough
    and foot-strike where it falls to ``fs_fraction`` of the strike trough: the events are known by
    construction. The first step (gait initiation) swings with ``first_peak``; the last one lands flat (no strike
    trough), so its foot-strike is where the rate falls to ``fs_end_fraction`` of the peak.
    """
    s = FootEventSettings()
    rng = np.random.default_rng(seed)
    fo_true, fs_true, knots_t, knots_v = [], [], [], []
    t = 0.5
    steps = 12
    for i in range(steps):
        stride = 1.1 * (1 + 0.03 * rng.standard_normal())
        peak = first_peak if i == 0 else 6.0
        trough = -min(6.0, 2 * peak)
        tr = t + 0.6 * stride  # push-off trough
        # rising line trough → +peak over 0.1 s: where it reaches fo_fraction × trough
        fo = tr + 0.1 * (1 - s.fo_fraction) * -trough / (peak - trough)
        pk, st = tr + 0.2, tr + 0.38
        if i < steps - 1:
            fs = st - 0.06 + 0.06 * s.fs_fraction  # falling line 0 → −3 over 0.06 s
            knots_t += [tr - 0.12, tr, tr + 0.1, pk, st - 0.06, st, st + 0.1]
            knots_v += [0, -6 if i else trough, peak, peak, 0, -3, 0]
        else:  # flat landing: peak → 0 over 0.06 s and still
            fs = st - 0.06 + 0.06 * (1 - s.fs_end_fraction)
            knots_t += [tr - 0.12, tr, tr + 0.1, st - 0.06, st, st + 0.1]
            knots_v += [0, trough, peak, peak, 0, 0]
        fo_true.append(fo), fs_true.append(fs)
        t += stride
    acc, gyro = mounted_foot(knots_t, knots_v, t + 0.5, rate, rng)
    return acc, gyro, np.array(fo_true) * rate, np.array(fs_true) * rate


def mounted_foot(knots_t: list[float], knots_v: list[float], seconds: float, rate: float, rng):
    """acc and gyro of a foot whose sagittal rate runs linearly through the knots, in a random mounting, with noise."""
    n = int(seconds * rate)
    w = np.interp(np.arange(n) / rate, knots_t, knots_v)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))  # random mounting
    gyro = np.stack([np.zeros(n), np.zeros(n), w], axis=1) @ q.T + rng.normal(0, 0.02, (n, 3))
    acc = np.tile(q @ np.array([0, 9.81, 0]), (n, 1)) + rng.normal(0, 0.05, (n, 3))
    return acc, gyro


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_foot_imu_events_at_known_times_any_orientation(rate):
    acc, gyro, fo, fs = synthetic_foot(rate, seed=int(rate))
    ev = detect(acc, gyro, rate)
    assert ev.foot_off.size == fo.size and ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_off, fo, atol=0.02 * rate)  # within 20 ms
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # within 30 ms (the strike is low-passed)
    mirrored = detect(acc, -gyro, rate)  # the sign comes from the swing, not the mounting
    np.testing.assert_allclose(mirrored.foot_off, ev.foot_off)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_gait_initiation_step_with_a_small_swing_is_found(rate):
    acc, gyro, fo, fs = synthetic_foot(rate, seed=3, first_peak=1.3)  # a hesitant first step
    ev = detect(acc, gyro, rate)
    assert ev.foot_off.size == fo.size and ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_off[0], fo[0], atol=0.03 * rate)
    np.testing.assert_allclose(ev.foot_strike[-1], fs[-1], atol=0.03 * rate)  # the flat last landing


def landing_foot(rate: float, landing: str, seed: int = 0):
    """A foot IMU whose strides land ``toe`` first (stair descent) or swing with a ``notch``, with known strikes.

    ``toe``: push-off trough (−6 rad/s) → the swing's peak (+4.5) → a 40-ms dip at −0.3 where the toes land → the heel
    dropping onto the step (+6, taller than the swing) → still, no loading trough: foot-strike is at the dip.
    ``notch``: a swing with two humps (+6, a notch at +3.5, +5.5) that then falls through zero into the loading
    trough (−3) like any heel strike: foot-strike is where the rate crosses ``fs_fraction`` of that trough."""
    s = FootEventSettings()
    rng = np.random.default_rng(seed)
    strikes, knots_t, knots_v, t = [], [], [], 0.5
    for _ in range(10):
        stride = 1.1 * (1 + 0.03 * rng.standard_normal())
        tr = t + 0.6 * stride  # push-off trough
        if landing == "toe":
            knots_t += [tr - 0.12, tr, tr + 0.1, tr + 0.24, tr + 0.28, tr + 0.38, tr + 0.5]
            knots_v += [0, -6, 4.5, -0.3, -0.3, 6, 0]
            strikes.append(tr + 0.26)
        else:
            st = tr + 0.38
            knots_t += [tr - 0.12, tr, tr + 0.1, tr + 0.18, tr + 0.26, st - 0.06, st, st + 0.1]
            knots_v += [0, -6, 6, 3.5, 5.5, 0, -3, 0]
            strikes.append(st - 0.06 + 0.06 * s.fs_fraction)
        t += stride
    acc, gyro = mounted_foot(knots_t, knots_v, t + 0.5, rate, rng)
    return acc, gyro, np.array(strikes) * rate


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_toe_first_landing_strikes_at_the_dip_not_at_foot_flat(rate):
    acc, gyro, fs = landing_foot(rate, "toe", seed=int(rate))
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # within 30 ms of the dip
    off = detect(acc, gyro, rate, FootEventSettings(toe_prominence=0))  # the rule off: the heel drop's end
    assert off.foot_strike.size == fs.size and np.all(off.foot_strike - fs > 0.08 * rate)


@pytest.mark.parametrize("rate", [50.0, 100.0])
def test_a_notched_swing_is_not_a_toe_landing(rate):
    acc, gyro, fs = landing_foot(rate, "notch", seed=int(rate) + 1)
    ev = detect(acc, gyro, rate)
    assert ev.foot_strike.size == fs.size
    np.testing.assert_allclose(ev.foot_strike, fs, atol=0.03 * rate)  # at the loading trough, as any heel strike
    np.testing.assert_allclose(ev.foot_strike, detect(acc, gyro, rate, FootEventSettings(toe_prominence=0)).foot_strike)


@needs_shared
def test_real_hugadb_files_units_faults_and_events():
    recs, reader = open_data(SHARED, "hugadb", {"activities": ["walking", "standing", "running"]})
    by_id = {r.recording_id: r for r in recs}
    walk, stand = by_id["HuGaDB_v1_walking_01_00"], by_id["HuGaDB_v1_standing_01_00"]
    assert 9.3 < np.median(np.linalg.norm(stand.imu[:, :3], axis=1)) < 10.3  # standing: about 1 g in m/s²
    assert np.abs(np.median(stand.imu[:, 3:], axis=0)).max() < 0.2  # rad/s, not raw counts
    import csv

    listed = [row["file"].removesuffix(".txt") for row in csv.DictReader(open(SHARED / "corrupted_gyro.csv"))
              if "Corrupted" in (row["left_thigh"].strip(), row["left_foot"].strip())
              and row["file"].split("_")[2] in ("walking", "standing", "running")]
    assert listed and all(f not in by_id and "listed as corrupted" in reader.excluded[f] for f in listed)
    cycles = recording_cycles(walk, ContactSettings())
    stance = (cycles.end - cycles.strike) / (cycles.end - cycles.start)
    assert len(cycles) > 10 and 0.55 < np.median(stance) < 0.68
    assert any("listed as corrupted" in why for why in reader.excluded.values())


@needs_shared
def test_evaluate_a_checkpoint_on_any_folder_of_hugadb_files(tmp_path):
    import json
    import shutil

    from typer.testing import CliRunner

    from exotask.cli import app

    from .conftest import tiny_config

    run = CliRunner().invoke(app, ["fit", "--tasks", "gait_phase", "--config", str(tiny_config(tmp_path)),
                                   "--epochs", "1", "--out", str(tmp_path / "run")])
    assert run.exit_code == 0, run.output
    folder = tmp_path / "some-hugadb"
    folder.mkdir()
    for name in ("HuGaDB_v1_walking_01_00.txt.xz", "HuGaDB_v1_walking_01_01.txt.xz"):
        shutil.copy(SHARED / name, folder / name)
    res = CliRunner().invoke(app, ["evaluate", "--ckpt", str(tmp_path / "run" / "model.ckpt"), "--data", str(folder),
                                   "--out", str(tmp_path / "eval.json")])
    assert res.exit_code == 0, res.output
    out = json.loads((tmp_path / "eval.json").read_text())
    assert out["parts"][0]["data"]["format"] == "auto" and out["parts"][0]["windows"] > 1000
    assert 0 < out["test"]["gait_phase/rmse"] < 50
    assert "level_walking" in out["parts"][0]["test_by_terrain"]


@needs_shared
def test_evaluate_on_a_new_folder_reads_it_as_the_model_was_trained(tmp_path):
    import shutil

    from exotask.config import load_config
    from exotask.model.checkpoint import annotate_checkpoint
    from exotask.workflows.evaluate import evaluate
    from exotask.workflows.fit import fit

    from .conftest import tiny_config

    fit(load_config(tiny_config(tmp_path)), ["gait_phase"], tmp_path / "run", say=lambda m: None)
    ckpt = tmp_path / "run" / "model.ckpt"
    # as if it had been trained on HuGaDB walking files
    annotate_checkpoint(ckpt, data={"kind": "path", "path": str(SHARED), "format": "hugadb",
                                    "options": {"side": "left", "activities": ["walking"]}, "recordings": 1})
    folder = tmp_path / "mixed"
    folder.mkdir()
    for name in ("HuGaDB_v1_walking_01_00.txt.xz", "HuGaDB_v1_various_01_00.txt.xz"):
        shutil.copy(SHARED / name, folder / name)
    said = []
    out = evaluate(ckpt, str(folder), say=said.append)
    assert out["parts"][0]["data"]["recordings"] == 1  # the walking file only, as trained
    assert any("as the model's training data was read" in m and "activities=['walking']" in m for m in said)
    out = evaluate(ckpt, str(folder), say=said.append, data_options={"activities": None})  # the user overrides
    assert out["parts"][0]["data"]["recordings"] == 2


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


def test_data_inspect_flags_a_sensor_that_sits_turned(tmp_path):
    """`exotask data inspect` on HuGaDB files: gravity while standing, per person; the turned thigh sensor is named."""
    from typer.testing import CliRunner

    from exotask.cli import app

    c, s = np.cos(np.radians(49.0)), np.sin(np.radians(49.0))
    for i, subject in enumerate(("01", "02", "03", "04")):
        turned = {"acc_lt_x": int(16384 * c), "acc_lt_y": int(16384 * s)} if subject == "04" else {}
        write_hugadb(tmp_path / f"HuGaDB_v1_standing_{subject}_00.txt", rows_with(act=8, **turned), acts=(8,))
    result = CliRunner().invoke(app, ["data", "inspect", str(tmp_path)], env={"COLUMNS": "200"})
    assert result.exit_code == 0, result.output
    assert "subject 04: gravity 49° from the others' while activity=standing (limit 20°): the sensor sits turned" in result.output
    assert "subject 01:" not in result.output
