"""The lazy window set: batches with targets and masks, and the random, recording and subject splits of its window ends."""

from __future__ import annotations

import numpy as np
import pytest
from exotask_plugins.gait_phase import GaitPhaseTask

from exotask.data.pipeline import PipelineSettings
from exotask.data.windowset import WindowSet
from exotask.errors import DataError
from exotask.recordings.synth import SynthSettings, generate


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
