"""Class changes made from the training cycles: windows that start in another class, built only from samples training
already reads."""

from __future__ import annotations

import numpy as np
import pytest
from exotask_plugins.terrain import TerrainTask

from exotask.data.fewshot import fewshot_split, one_class_windows
from exotask.data.pipeline import PipelineSettings
from exotask.data.specs import FewShotSpec
from exotask.data.windowset import WindowSet


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_changes_made_from_training_cycles_start_in_another_class_and_use_only_what_training_reads(windows):
    from exotask.data.transitions import training_intervals, with_transitions

    split, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=3).split(0))
    intervals = training_intervals(windows, "terrain", split.train)
    assert np.isin(windows.ends[split.train], np.concatenate([np.arange(s, e) for s, e in
                                                              zip(intervals.start, intervals.end)])).all()
    combined, idx = with_transitions(windows, "terrain", split.train, 2, seed=0)
    n = len(windows.recordings)
    assert np.array_equal(combined.ends[: windows.ends.size], windows.ends)  # the person's windows keep their indices
    assert np.array_equal(idx[: split.train.size * windows.n_copies], windows.windows_of(split.train))
    made = np.unique(idx[split.train.size * windows.n_copies:] // combined.n_copies)
    assert (combined.end_recording[made] >= n).all()
    assert len(combined.recordings) - n == 2 * len(intervals)  # two changes into each training interval
    assert not one_class_windows(combined, "terrain", made).any()  # every window made starts in another class
    # the last window span of an A interval, then the start of a B interval: every sample is one training reads
    read = np.zeros(windows.signal.shape[0], dtype=bool)
    span = windows.spans.max()
    for e in windows.ends[split.train]:
        read[e - span + 1 : e + 1] = True
    pool = windows.signal[read]
    for rec in combined.recordings[n:]:
        assert all((np.abs(pool - row).sum(axis=1) == 0).any() for row in rec.imu[:: 7])
        label = rec.labels["terrain"]
        assert (label[:span] == "").all() and (label[span:] != "").all() and len(set(label[span:])) == 1
    again, idx2 = with_transitions(windows, "terrain", split.train, 2, seed=0)
    assert np.array_equal(idx, idx2) and np.array_equal(again.signal, combined.signal)  # seeded
