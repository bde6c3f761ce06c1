"""exotask predict as a library call: one CSV per recording, empty cells before the first full window, labels beside."""

from __future__ import annotations

import pytest

from exotask.config import DataSettings
from exotask.recordings.synth import SynthSettings, generate
from exotask.workflows.predict import PredictOptions, predict


def test_predict_writes_one_csv_per_recording_with_empty_cells_before_the_first_window(exported, tmp_path):
    ckpt, _, meta = exported
    from exotask.recordings.csvformat import write_folder

    recs = generate(SynthSettings(subjects=1, cadences=[100], seconds=6, seed=9))
    raw = [r.__class__(rate=r.rate, imu=r.imu, subject=r.subject, recording_id=r.recording_id) for r in recs]
    write_folder(raw[:1], tmp_path / "raw")  # a new user's raw thigh IMU: no labels, no contact
    write_folder(recs, tmp_path / "labelled")
    predict(ckpt, DataSettings(path=str(tmp_path / "raw")), tmp_path / "p1")
    predict(ckpt, DataSettings(path=str(tmp_path / "labelled")), tmp_path / "p2", PredictOptions(tasks=["terrain"], plot=True))
    import csv

    rows = list(csv.DictReader(open(next((tmp_path / "p1").glob("*.csv")))))
    n = meta["input"]["window_samples"]
    assert list(rows[0]) == ["t", "sample", "gait_phase", "terrain", "terrain_p_level_walking",
                             "terrain_p_stair_ascent", "terrain_p_stair_descent"]
    assert all(r["gait_phase"] == "" and r["terrain"] == "" for r in rows[: n - 1])
    assert all(r["gait_phase"] != "" for r in rows[n - 1 :]) and len(rows) == recs[0].n_samples
    assert float(rows[10]["t"]) == pytest.approx(10 / 50)
    rows = list(csv.DictReader(open(tmp_path / "p2" / f"{recs[0].recording_id}.csv")))
    assert "terrain_true" in rows[0] and "gait_phase" not in rows[0] and rows[0]["terrain_true"] == "level_walking"
    assert len(list((tmp_path / "p2").glob("*.png"))) == len(recs)
