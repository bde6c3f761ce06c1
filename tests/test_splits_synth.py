import numpy as np
import pytest

from exotask.data.windowset import WindowSet
from exotask.errors import DataError
from exotask.gait.contact import ContactSettings, recording_cycles
from exotask.recordings.synth import SynthSettings, generate
from exotask.data.pipeline import PipelineSettings
from exotask_plugins.gait_phase import GaitPhaseTask


@pytest.fixture
def windows(tiny_recordings):
    return WindowSet(tiny_recordings, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=4))


@pytest.mark.parametrize("kind", ["random", "recording", "subject"])
def test_splits_are_disjoint_complete_and_seeded(windows, kind):
    a = windows.split(kind, 0.2, 0.2, seed=5)
    b = windows.split(kind, 0.2, 0.2, seed=5)
    parts = [a.train, a.val, a.test]
    assert sum(p.size for p in parts) == windows.ends.size
    assert np.unique(np.concatenate(parts)).size == windows.ends.size
    for p, q in zip(parts, [b.train, b.val, b.test]):
        np.testing.assert_array_equal(p, q)
    if kind != "random":
        key = windows.end_recording if kind == "recording" else windows.subjects_of_ends
        assert not set(key[a.train]) & set(key[a.test])
        assert not set(key[a.val]) & set(key[a.test])


def test_window_copies_stay_on_one_side(windows):
    s = windows.split("random", 0.1, 0.1, seed=0)
    w = windows.windows_of(s.test)
    assert w.size == 3 * s.test.size
    np.testing.assert_array_equal(np.unique(w // 3), s.test)


def test_subject_split_needs_enough_subjects(tiny_recordings):
    two = [r for r in tiny_recordings if r.subject in ("S01", "S02")]
    ws = WindowSet(two, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=4))
    with pytest.raises(DataError, match="a split by subject needs at least 3 subjects"):
        ws.split("subject", 0.1, 0.1, seed=0)


def test_batch_holds_windows_targets_and_masks(windows):
    b = windows.batch(np.arange(10))
    assert tuple(b["x"].shape) == (10, 6, 200)
    assert tuple(b["target"]["gait_phase"].shape) == (10, 2)
    assert b["valid"]["gait_phase"].dtype.is_floating_point is False


def test_synthetic_set_is_deterministic_and_physical():
    s = SynthSettings(subjects=2, seconds=10, seed=11)
    a, b = generate(s), generate(s)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.imu, y.imu)
    assert not np.array_equal(generate(SynthSettings(subjects=2, seconds=10, seed=12))[0].imu, a[0].imu)
    assert len(a) == 2 * 3 * 4
    by_id = {r.recording_id: r for r in a}
    level, stairs = by_id["S01_level_walking_90"], by_id["S01_stair_ascent_90"]
    # gravity along the thigh when upright-ish: mean specific force ≈ 1 g
    assert 8.5 < np.linalg.norm(level.imu[:, :3], axis=1).mean() < 11
    # stair ascent swings the thigh through a larger angle: sagittal rate integrated over each cycle
    def rom(rec):
        c = recording_cycles(rec, ContactSettings())
        return np.median([np.ptp(np.cumsum(rec.imu[s:e, 5]) / rec.rate) for s, e in zip(c.start, c.end)])
    assert rom(stairs) > 1.3 * rom(level)
    assert 20 < np.degrees(rom(level)) < 50
    for rec in a:
        cyc = recording_cycles(rec, ContactSettings())
        stance = (cyc.end - cyc.strike) / (cyc.end - cyc.start)
        assert 0.55 < np.median(stance) < 0.7, rec.recording_id
        cadence = 120 * rec.rate / np.median(cyc.end - cyc.start)
        assert abs(cadence - float(rec.recording_id.rsplit("_", 1)[1])) < 5


def test_leave_subjects_out_folds_partition_the_subjects():
    recs = generate(SynthSettings(subjects=5, terrains=["level_walking"], cadences=[100], seconds=6, seed=2))
    ws = WindowSet(recs, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=6))
    subjects = ws.subjects_of_ends
    tested = []
    for fold in range(3):
        s = ws.split("subject", 0.1, 0.1, seed=fold, folds=3, fold=fold)
        test_subj = set(subjects[s.test])
        assert not test_subj & set(subjects[s.train]) and not test_subj & set(subjects[s.val])
        tested += sorted(test_subj)
    assert sorted(tested) == sorted(set(subjects))  # every subject is tested exactly once over the folds
    with pytest.raises(DataError, match="6 folds"):
        ws.split("subject", 0.1, 0.1, seed=0, folds=6, fold=0)
    loso = [ws.split("subject", 0.1, 0.1, seed=f, folds=5, fold=f) for f in range(5)]  # leave one subject out
    assert sorted(s for sp in loso for s in set(subjects[sp.test])) == sorted(set(subjects))
    assert all(len(set(subjects[sp.test])) == 1 and len(set(subjects[sp.val])) == 1 for sp in loso)


def test_gait_phase_experiment_end_to_end(tmp_path):
    from exotask.config import parse_config
    from exotask.experiments.gait_phase import gait_phase

    cfg = parse_config({"data": {"synth": {"subjects": 4, "terrains": ["level_walking", "stair_ascent"],
                                           "cadences": [100], "seconds": 6, "seed": 1}},
                        "pipeline": {"stride": 6}, "train": {"epochs": 1, "lr": 1e-3, "batch_size": 64}})
    res = gait_phase(cfg, tmp_path / "gp", ["random", "subject"], [0, 1], folds=2, say=lambda m: None)
    assert set(res["summary"]) == {"random", "subject"}
    assert res["summary"]["subject"]["runs"] == 2
    subj = [r["test_subjects"] for r in res["runs"] if r["split"] == "subject"]
    assert not set(subj[0]) & set(subj[1])  # two folds, two disjoint groups of test subjects
    assert set(res["summary"]["random"]["by_terrain"]) == {"level_walking", "stair_ascent"}
    md = (tmp_path / "gp" / "results.md").read_text()
    assert "| subject |" in md and "±" in md
    again = gait_phase(cfg, tmp_path / "gp", ["random", "subject"], [0, 1], folds=2, say=lambda m: None)
    assert again["runs"] == res["runs"]  # resumed from the run folders
    for r in res["runs"]:  # every run is a row of the per-run table, with its test people
        assert f"| {r['split']} | {r['seed']} | {', '.join(r['test_subjects']) or '-'} |" in md
    one = gait_phase(cfg, tmp_path / "fold1", ["subject"], [0, 1], folds=2, say=lambda m: None, fold=1)
    assert [r["test_subjects"] for r in one["runs"]] == [subj[1], subj[1]]  # --fold: both seeds test fold 1


def test_subject_filters_on_data_settings():
    from exotask.config import DataSettings
    from exotask.workflows.recordings import load_recordings, recordings_from_desc

    synth = {"subjects": 3, "cadences": [100], "seconds": 4, "seed": 1}
    recs, desc = load_recordings(DataSettings(synth=synth, subjects=["S01", "S03"]))
    assert {r.subject for r in recs} == {"S01", "S03"} and desc["recordings"] == len(recs)
    assert {r.subject for r in recordings_from_desc(desc)} == {"S01", "S03"}  # the filter travels with the checkpoint
    recs, _ = load_recordings(DataSettings(synth=synth, exclude_subjects=["S02"]))
    assert "S02" not in {r.subject for r in recs}
    with pytest.raises(DataError, match="no recordings left after the subject filter; subjects in the data: S01, S02, S03"):
        load_recordings(DataSettings(synth=synth, subjects=["P9"]))


def test_named_test_subjects_are_the_test_part_whatever_else_is_there(windows):
    from exotask.config import SplitSettings

    subjects = windows.subjects_of_ends
    names = sorted(set(subjects.tolist()))
    spec = SplitSettings(kind="subject", test_subjects=[names[0], "nobody"], val_subjects=[names[1]]).spec(7)
    split, _ = spec.make(windows)
    assert set(subjects[split.test].tolist()) == {names[0]}  # "nobody" has no windows: ignored
    assert set(subjects[split.val].tolist()) == {names[1]}
    assert set(subjects[split.train].tolist()) == set(names[2:])
    assert spec.record()["test_subjects"] == [names[0], "nobody"] and "test subjects" in spec.describe()
    with pytest.raises(DataError, match="no such subject has labelled windows"):
        SplitSettings(kind="subject", test_subjects=["nobody"]).spec(0).make(windows)
    with pytest.raises(ValueError, match="need kind: subject"):
        SplitSettings(kind="random", test_subjects=[names[0]])
