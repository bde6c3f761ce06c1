"""The generic CSV format: round trips, the rate from the header, one-line errors naming file, line and column, lost
samples filled or masked."""

import numpy as np
import pytest
from exotask_plugins.gait_phase import GaitPhaseTask

from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.errors import DataError
from exotask.recordings.csvformat import read_folder, read_recording, write_folder

HEADER = "time,acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,fsr_heel,fsr_toe"


def rows(n, start=0.0, rate=50.0):
    return [f"{start + i / rate:.4f},0.1,0.2,9.8,0.01,0.02,0.03,{(i % 50) * 10},{(i % 50) * 5}" for i in range(n)]


def write(tmp_path, lines, name="rec.csv"):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_round_trip_through_the_generic_format(tmp_path, tiny_recordings):
    out = write_folder(tiny_recordings, tmp_path / "set")
    back = {r.recording_id: r for r in read_folder(out)}
    assert len(back) == len(tiny_recordings)
    for rec in tiny_recordings:
        b = back[rec.recording_id]
        assert b.rate == rec.rate and b.subject == rec.subject
        np.testing.assert_allclose(b.imu, rec.imu, rtol=1e-5, atol=1e-4)
        np.testing.assert_allclose(b.fsr, rec.fsr, rtol=1e-5, atol=1e-3)
        np.testing.assert_array_equal(b.labels["terrain"], rec.labels["terrain"])


def test_rate_from_header_without_time_column(tmp_path):
    lines = ["# rate_hz: 100", "# subject: P7", "acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z,contact"]
    lines += ["0,0,9.8,0,0,0,1"] * 5
    rec = read_recording(write(tmp_path, lines))
    assert rec.rate == 100 and rec.subject == "P7" and rec.contact.tolist() == [1] * 5


@pytest.mark.parametrize("mutate, message", [
    (lambda L: [L[0].replace(",gyro_z", "")] + [r.rsplit(",", 3)[0] + "," + ",".join(r.rsplit(",", 2)[1:]) for r in L[1:]],
     "missing column 'gyro_z'"),
    (lambda L: L[:5] + [L[5].replace("0.1,", "abc,", 1)] + L[6:], "line 6, column 'acc_x': expected a number, got 'abc'"),
    (lambda L: L[:3] + [L[3].replace(",9.8,", ",nan,")] + L[4:], "line 4, column 'acc_z': expected a finite number"),
    (lambda L: L[:4] + [L[2]] + L[5:], "line 5, column 'time': time goes back, 0.0200 after 0.0400"),
    (lambda L: L[:7] + [L[7] + ",1"] + L[8:], "line 8: expected 9 cells"),
    (lambda L: L[:1], "no data rows"),
    (lambda L: [L[0]] + [r.replace(r.split(",")[0], "0.5", 1) for r in L[1:]], "every sample has the same time"),
])
def test_malformed_csv_gives_one_line_error_naming_file_line_and_column(tmp_path, mutate, message):
    lines = mutate([HEADER] + rows(100))
    path = write(tmp_path, lines)
    with pytest.raises(DataError) as exc:
        read_recording(path)
    assert str(path) in str(exc.value) and message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_missing_folder_and_empty_folder(tmp_path):
    with pytest.raises(DataError, match="does not exist"):
        read_folder(tmp_path / "nope")
    with pytest.raises(DataError, match="no \\*.csv recordings"):
        read_folder(tmp_path)


def test_recording_too_short_for_one_window(tmp_path):
    rec = read_recording(write(tmp_path, [HEADER] + rows(40)))
    with pytest.raises(DataError, match=r"40 samples \(0.80 s\) is shorter than one window \(1.7 s\)"):
        WindowSet([rec], {"gait_phase": GaitPhaseTask()}, PipelineSettings())


def test_task_without_its_required_input_is_reported(tmp_path):
    lines = ["# rate_hz: 50", "acc_x,acc_y,acc_z,gyro_x,gyro_y,gyro_z"] + ["0,0,9.8,0,0,0"] * 200
    rec = read_recording(write(tmp_path, lines))
    with pytest.raises(DataError, match="task 'gait_phase' has no labelled samples.*no recording provides contact"):
        WindowSet([rec], {"gait_phase": GaitPhaseTask()}, PipelineSettings())


def test_lost_samples_are_filled_or_masked_and_reported(tmp_path):
    lines = [HEADER + ",label_terrain"] + [r + ",level_walking" for r in rows(100)]
    short = lines[:41] + lines[44:]  # 3 samples (60 ms) lost: interpolated
    rec = read_recording(write(tmp_path, short, "short.csv"))
    assert rec.n_samples == 100 and rec.input_valid.all()
    np.testing.assert_allclose(rec.imu[40:43, 2], 9.8, atol=1e-5)
    assert "3 lost samples" in rec.notes[0] and "0 gap(s) longer" in rec.notes[0]
    long = lines[:31] + lines[61:]  # 30 samples (0.6 s) lost: masked, time axis kept
    rec = read_recording(write(tmp_path, long, "long.csv"))
    assert rec.n_samples == 100
    assert not rec.input_valid[30:60].any() and rec.input_valid[:30].all() and rec.input_valid[60:].all()
    assert "1 gap(s) longer than the fill limit masked" in rec.notes[0]
    assert rec.labels["terrain"][45] == "level_walking"
    longer = [HEADER] + rows(400)
    rec = read_recording(write(tmp_path, longer[:201] + longer[231:], "longer.csv"))
    ws = WindowSet([rec], {"gait_phase": GaitPhaseTask()}, PipelineSettings(window_seconds=[0.3]))
    span = int(ws.spans.max())
    assert ws.ends.size > 0
    assert not ((ws.ends >= 200) & (ws.ends - span + 1 < 230)).any()  # no window touches the masked gap


def test_repeated_times_are_retransmissions_dropped_and_counted(tmp_path):
    lines = [HEADER] + rows(100)
    lines = lines[:11] + [lines[10]] + lines[11:60] + [lines[59], lines[59]] + lines[60:]  # 3 retransmitted rows
    rec = read_recording(write(tmp_path, lines))
    assert rec.n_samples == 100 and rec.rate == pytest.approx(50.0)
    assert any("3 sample(s) repeating the previous time" in n for n in rec.notes)
    np.testing.assert_allclose(rec.fsr[:, 0], [(i % 50) * 10 for i in range(100)])


def test_a_jittery_host_clock_is_resampled_by_time_with_a_note(tmp_path):
    rng = np.random.default_rng(0)
    t = np.arange(200) / 50.0 + rng.uniform(-0.004, 0.004, 200)  # ±20 % of an interval
    t[0] = 0.0
    lines = [HEADER] + [f"{ti:.5f},0.1,0.2,9.8,{np.sin(ti):.6f},0.02,0.03,{(i % 50) * 10},{(i % 50) * 5}"
                        for i, ti in enumerate(t)]
    rec = read_recording(write(tmp_path, lines))
    assert rec.rate == pytest.approx(50.0, rel=0.01)
    assert any("resampled by time" in n for n in rec.notes)
    grid = np.arange(rec.n_samples) / rec.rate
    np.testing.assert_allclose(rec.imu[:, 3], np.sin(grid), atol=2e-3)  # the signal at the grid's own times


def test_a_spreadsheet_byte_order_mark_is_read_and_utf16_is_named(tmp_path):
    text = "\n".join([HEADER] + rows(100)) + "\n"
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert read_recording(bom).n_samples == 100
    wide = tmp_path / "wide.csv"
    wide.write_bytes(text.encode("utf-16"))
    with pytest.raises(DataError, match="wide.csv: the file is UTF-16 encoded; save it as UTF-8"):
        read_recording(wide)


def test_foot_imu_columns_round_trip_and_give_the_gait_events(tmp_path, tiny_recordings):
    import dataclasses

    from exotask.gait.contact import ContactSettings, recording_contact

    rec = tiny_recordings[0]
    foot = np.concatenate([rec.imu[:, :3] * 0.5, rec.imu[:, 3:] * 2.0], axis=1)
    with_foot = dataclasses.replace(rec, foot_imu=foot, fsr=None, contact=None)
    out = write_folder([with_foot], tmp_path / "set")
    back = read_folder(out)[0]
    np.testing.assert_allclose(back.foot_imu, foot, rtol=1e-5, atol=1e-4)
    assert back.fsr is None and back.contact is None and "contact" in back.provides()
    np.testing.assert_array_equal(recording_contact(back, ContactSettings()),
                                  recording_contact(with_foot, ContactSettings()))
    lines = (out / f"{rec.recording_id}.csv").read_text().splitlines()
    header = lines[3].split(",")
    cut = header.index("foot_gyro_z")
    clipped = [",".join(c for k, c in enumerate(line.split(",")) if k != cut) for line in lines[3:]]
    path = write(tmp_path, lines[:3] + clipped)
    with pytest.raises(DataError, match="column 'foot_gyro_z' is missing; a foot IMU needs all of foot_acc_x"):
        read_recording(path)


def test_a_repeated_packet_counter_is_a_retransmission_dropped_and_counted():
    from exotask.recordings.gaps import regrid

    counter = np.array([10, 11, 12, 12, 13, 15, 16, 16, 16, 17])
    values = np.arange(counter.size, dtype=float)[:, None]
    out, report = regrid(counter, values, max_fill=5, source="walk")
    assert report.repeated == 3 and report.lost == 1 and out.shape == (8, 1)
    np.testing.assert_allclose(out[:, 0], [0, 1, 2, 4, 4.5, 5, 6, 9])  # the first of each repeat is kept
    assert "3 repeated sample(s)" in report.note(100.0)
    with pytest.raises(DataError, match="walk: packet counter goes back at row 3"):
        regrid(np.array([1, 2, 1]), np.zeros((3, 1)), 5, "walk")
