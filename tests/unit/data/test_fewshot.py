"""Few-shot splits: K gait cycles or S seconds per class, seeded; overlapping test windows excluded; windows in one
class; held-back cycles; their records."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from exotask_plugins.terrain import TerrainTask

from exotask.config import ExotaskConfig, parse_config
from exotask.data.fewshot import (
    Intervals,
    cycle_intervals,
    deal_evenly,
    fewshot_split,
    fold_intervals,
    interval_values,
    one_class_windows,
    piece_intervals,
)
from exotask.data.pipeline import PipelineSettings
from exotask.data.specs import AllWindows, FewShotSpec, FewShotSplit, GroupSplit, RandomSplit, parse_split
from exotask.data.windowset import WindowSet
from exotask.errors import CheckpointError, ConfigError, DataError
from exotask.gait.contact import ContactSettings
from exotask.recordings.recording import Recording
from tests.helpers import small_config as config


@pytest.fixture(scope="module")
def windows(recordings):
    return WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def _record(k, seed, keep=False):
    return FewShotSpec(cycles=k, keep_overlap=keep).split(seed)


def test_k_cycles_exactly_k_per_class_and_seeded(windows):
    cand = cycle_intervals(windows, "terrain", ContactSettings())
    split_a, _ = fewshot_split(windows, "terrain", _record(3, seed=1))
    split_b, _ = fewshot_split(windows, "terrain", _record(3, seed=1))
    split_c, _ = fewshot_split(windows, "terrain", _record(3, seed=2))
    np.testing.assert_array_equal(split_a.train, split_b.train)
    assert not np.array_equal(split_a.train, split_c.train)
    # which cycles hold the training ends: exactly 3 per class
    ends = windows.ends[split_a.train]
    k = np.searchsorted(cand.start, ends, side="right") - 1
    chosen = np.unique(k)
    assert np.all(ends < cand.end[k])
    np.testing.assert_array_equal(np.bincount(cand.cls[chosen], minlength=3), [3, 3, 3])
    assert not set(split_a.train) & set(split_a.test)


def test_overlapping_test_windows_are_excluded_unless_kept(windows):
    strict, excluded = fewshot_split(windows, "terrain", _record(3, seed=4))
    kept, excluded_kept = fewshot_split(windows, "terrain", _record(3, seed=4, keep=True))
    assert excluded > 0 and excluded == excluded_kept
    assert kept.test.size == strict.test.size + excluded
    cand = cycle_intervals(windows, "terrain", ContactSettings())
    train_ends = windows.ends[strict.train]
    k = np.unique(np.searchsorted(cand.start, train_ends, side="right") - 1)
    span = int(windows.spans.max())
    for e in windows.ends[strict.test]:
        assert not np.any((cand.start[k] <= e) & (cand.end[k] > e - span + 1))


def test_seconds_per_class_without_contact(recordings):
    no_contact = [Recording(rate=r.rate, imu=r.imu, subject=r.subject, recording_id=r.recording_id, labels=r.labels)
                  for r in recordings]
    ws = WindowSet(no_contact, {"terrain": TerrainTask()}, PipelineSettings(stride=2))
    with pytest.raises(DataError, match="use --train-seconds"):
        cycle_intervals(ws, "terrain", ContactSettings())
    rec = FewShotSpec(seconds=3.0).split(0)
    split, _ = fewshot_split(ws, "terrain", rec)
    pieces = piece_intervals(ws, "terrain", 1.0)
    ends = ws.ends[split.train]
    k = np.unique(np.searchsorted(pieces.start, ends, side="right") - 1)
    np.testing.assert_array_equal(np.bincount(pieces.cls[k], minlength=3), [3, 3, 3])  # 3 s = three 1-s stretches


def test_test_windows_straddling_a_terrain_change_are_told_apart(recordings):
    import dataclasses

    from exotask.data.fewshot import one_class_windows

    rec = recordings[0]
    half = rec.n_samples // 2
    terrain = np.where(np.arange(rec.n_samples) < half, "level_walking", "stair_ascent")
    terrain[half + 300 : half + 310] = ""  # a short unlabelled activity
    rec = dataclasses.replace(rec, labels={"terrain": terrain})
    ws = WindowSet([rec], {"terrain": TerrainTask()}, PipelineSettings(stride=1))
    kind = np.where(one_class_windows(ws, "terrain", np.arange(ws.ends.size)), "one terrain", "terrain change")
    span = int(ws.spans.max())
    start = ws.ends - span + 1
    crosses = (start < half) & (ws.ends >= half) | ((start < half + 310) & (ws.ends >= half + 300))
    labelled = np.isin(ws.ends, np.flatnonzero(terrain != ""))
    np.testing.assert_array_equal(kind[labelled] == "terrain change", crosses[labelled])


@pytest.fixture(scope="module")
def mixed(recordings):
    """The recordings relabelled level (first half), ascent, descent (a quarter each): windows after each change
    span two terrains."""
    import dataclasses

    out = []
    for rec in recordings:
        third = np.searchsorted([0.5, 0.75], np.arange(rec.n_samples) / rec.n_samples, side="right")
        out.append(dataclasses.replace(rec, labels={"terrain": np.array(TerrainTask().class_names())[third]}))
    return WindowSet(out, {"terrain": TerrainTask()}, PipelineSettings(stride=2))


def test_one_class_training_windows_never_start_on_another_terrain(mixed):
    windows = mixed
    spec = FewShotSpec(cycles=3, windows="one_class").split(0)
    pure, _ = fewshot_split(windows, "terrain", spec)
    every, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=3).split(0))
    assert one_class_windows(windows, "terrain", pure.train).all()
    assert not one_class_windows(windows, "terrain", every.train).all()  # some cycles follow a change
    assert set(pure.train) < set(every.train)
    np.testing.assert_array_equal(pure.test, every.test)  # what tests does not change
    assert spec.record()["train_windows"] == "one_class" and "train_windows" not in FewShotSpec(
        cycles=3).split(0).record()  # the 0.1 record is unchanged


def test_calibration_never_tests_a_training_cycle_or_a_window_overlapping_one(windows):
    for seed in range(3):
        split, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=2).split(seed))
        cand = cycle_intervals(windows, "terrain", ContactSettings())
        k = np.unique(np.searchsorted(cand.start, windows.ends[split.train], side="right") - 1)
        starts = windows.ends[split.test] - windows.spans.max() + 1
        for s, e in zip(cand.start[k], cand.end[k]):  # no test window shares a sample with a training cycle
            assert not np.any((windows.ends[split.test] >= s) & (starts < e))


def test_held_back_cycles_are_drawn_from_the_same_k_and_neither_train_nor_test(windows):
    cand = cycle_intervals(windows, "terrain", ContactSettings())

    def cycles_of(ends):  # the candidate cycle each window end lies in
        return set(np.unique(np.searchsorted(cand.start, windows.ends[ends], side="right") - 1).tolist())

    for seed in range(3):
        full, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=3).split(seed))
        held, _ = fewshot_split(windows, "terrain", FewShotSpec(cycles=3, held_back=1).split(seed))
        assert held.val.size and not set(held.val) & set(held.train)
        # the same K cycles per terrain: train + held back = the plain split's training windows, and the same test
        np.testing.assert_array_equal(np.union1d(held.train, held.val), full.train)
        np.testing.assert_array_equal(held.test, full.test)
        train_cls = windows.targets["terrain"][windows.ends[held.train]]
        val_cls = windows.targets["terrain"][windows.ends[held.val]]
        assert set(val_cls.tolist()) == {0, 1, 2} == set(train_cls.tolist())
        assert len(cycles_of(held.val)) == 3 and len(cycles_of(held.train)) == 6  # one cycle per terrain held back
        starts = windows.ends[held.test] - windows.spans.max() + 1
        for c in cycles_of(held.val):  # no test window shares a sample with a held-back cycle
            assert not np.any((windows.ends[held.test] >= cand.start[c]) & (starts < cand.end[c]))
    with pytest.raises(ValueError, match="leaves none to train"):  # a record read back (a checkpoint's) is checked too
        FewShotSplit(by="cycles", per_class=3, held_back=3)
    with pytest.raises(ValueError, match="held_back 3 must be below the 3"):
        FewShotSpec(cycles=3, held_back=3)
    with pytest.raises(ConfigError, match="held_back 3 must be below the 3"):
        config(transfer={"shots": {"held_back": 3}})


def test_folds_deal_every_chosen_cycle_into_one_part_with_every_class_in_each():
    cls = np.array([0] * 5 + [1] * 4 + [2] * 3)
    chosen = Intervals(np.arange(12) * 100, np.arange(12) * 100 + 90, cls)
    parts = fold_intervals(chosen, 3, seed=0)
    starts = np.concatenate([p.start for p in parts])
    assert sorted(starts) == list(chosen.start)  # each cycle held back exactly once
    assert all(set(p.cls) == {0, 1, 2} for p in parts)  # every part holds some of every class, leaves some to train
    assert sorted(len(p) for p in parts) == [4, 4, 4]  # the odd ones of each class go to different parts
    assert [list(p.start) for p in fold_intervals(chosen, 3, seed=0)] == [list(p.start) for p in parts]  # seeded
    assert [list(p.start) for p in fold_intervals(chosen, 3, seed=1)] != [list(p.start) for p in parts]
    with pytest.raises(DataError, match="4 folds need at least 4 training intervals of every class; class 2 has 3"):
        fold_intervals(chosen, 4, seed=0)


def test_a_task_without_classes_spreads_its_k_cycles_over_a_label_of_the_recordings(recordings):
    from exotask_plugins.gait_phase import GaitPhaseTask

    phase = WindowSet(recordings, {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=2))
    cand = cycle_intervals(phase, "gait_phase", ContactSettings())
    terrain = interval_values(phase, cand, "terrain")
    assert set(terrain) >= {"level_walking", "stair_ascent", "stair_descent"}

    def drawn(spec):  # the terrain of each drawn cycle
        split, _ = fewshot_split(phase, "gait_phase", spec)
        k = np.unique(np.searchsorted(cand.start, phase.ends[split.train], side="right") - 1)
        return sorted(terrain[k].tolist())

    for seed in range(3):
        spread = drawn(FewShotSpec(cycles=7, spread_over="terrain").split(seed))
        counts = sorted(spread.count(t) for t in ("level_walking", "stair_ascent", "stair_descent"))
        assert counts == [2, 2, 3] and "" not in spread  # as even as 7 goes; none spanning a change
    # dealt in order: the first k of a larger draw are the k-cycle draw, so K = 2 ⊂ 5 ⊂ 10 as in the benchmark
    order = deal_evenly(terrain, 9, seed=4)
    assert set(order[:6]) == set(deal_evenly(terrain, 6, seed=4)) and len(set(terrain[order[:3]])) == 3
    split = FewShotSpec(cycles=4, spread_over="terrain").split(0)
    assert split.record()["spread_over"] == "terrain" and parse_split(split.record()) == split
    assert "spread over terrain" in split.describe(classes=False)
    assert "spread_over" not in FewShotSpec(cycles=4).split(0).record()  # older records stay as they were
    with pytest.raises(DataError, match="none of the gait cycles lies wholly in one value of the recordings' 'surface'"):
        fewshot_split(phase, "gait_phase", FewShotSpec(cycles=4, spread_over="surface").split(0))
    with pytest.raises(DataError, match="task 'terrain' has classes"):
        fewshot_split(WindowSet(recordings, {"terrain": TerrainTask()}, PipelineSettings(stride=2)), "terrain",
                      FewShotSpec(cycles=2, spread_over="terrain").split(0))
    with pytest.raises(DataError, match="only 1 intervals lie wholly in one value"):
        deal_evenly(np.array(["a", "", ""]), 2, seed=0)
    with pytest.raises(ValueError, match="spread_over needs by: cycles or seconds"):
        FewShotSpec(by="balanced", spread_over="terrain")
    # a cycle that leaves its terrain and comes back is not one terrain's
    rec = recordings[0]
    ws = WindowSet([rec], {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=2))
    one = cycle_intervals(ws, "gait_phase", ContactSettings())
    glitch = rec.labels["terrain"].copy()
    middle = (one.start[0] + one.end[0]) // 2
    glitch[middle] = "stair_ascent" if glitch[middle] != "stair_ascent" else "level_walking"
    relabelled = WindowSet([dataclasses.replace(rec, labels={**rec.labels, "terrain": glitch})],
                           {"gait_phase": GaitPhaseTask()}, PipelineSettings(stride=2))
    assert interval_values(ws, one, "terrain")[0] != "" and interval_values(relabelled, one, "terrain")[0] == ""


def test_split_specs_dump_to_the_json_of_0_1_and_read_back():
    cfg = ExotaskConfig()
    assert cfg.split.spec(1).record() == {"kind": "random", "seed": 1, "test_fraction": 0.1, "val_fraction": 0.1}
    grouped = parse_config({"split": {"kind": "subject", "folds": 5, "fold": 2}}).split.spec(0).record()
    assert grouped == {"kind": "subject", "seed": 0, "test_fraction": 0.1, "val_fraction": 0.1, "folds": 5, "fold": 2}
    few = FewShotSpec(cycles=5).split(3).record()
    assert list(few) == ["kind", "by", "per_class", "seed", "keep_overlap", "contact"]
    secs = FewShotSpec(seconds=2.5, keep_overlap=True).split(0).record()
    assert secs == {"kind": "few-shot", "by": "seconds", "seconds": 2.5, "piece_seconds": 1.0, "per_class": 3,
                    "seed": 0, "keep_overlap": True}
    for rec, cls in ((grouped, GroupSplit), (few, FewShotSplit), (secs, FewShotSplit), ({"kind": "all"}, AllWindows),
                     (cfg.split.spec(1).record(), RandomSplit)):
        spec = parse_split(rec)
        assert isinstance(spec, cls) and spec.record() == rec
    with pytest.raises(CheckpointError, match="split"):
        parse_split({"kind": "sideways"})
