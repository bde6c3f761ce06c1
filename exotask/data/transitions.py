"""Class changes made from a few-shot training set (``transfer.head.transitions``): windows that start in one class
and end in another, built from the training intervals alone.

A head trained on K gait cycles per terrain sees a window that spans a terrain change only when a drawn cycle
happens to follow one; yet about a fifth of a walk's windows span a change, and their label is the terrain at
their end (what the controller must output then). Here each training interval of class B is put behind the
last window span of a training interval of another class A, both from the training set: cycles are cut at
the same gait event, so the join lies where one cycle of the walk ends and the next begins. Every window ending
in the B part starts in the A part and is labelled B. No sample that a training window does not already read
is used: the A part is exactly the span of the window ending at the last sample of its interval.
"""

from __future__ import annotations

import numpy as np

from ..recordings.recording import Recording
from .fewshot import Intervals
from .windowset import WindowSet


def training_intervals(windows: WindowSet, task: str, end_positions: np.ndarray) -> Intervals:
    """The runs of consecutive training window ends (one recording, one class) as sample intervals
    ``[first end, last end + 1)``: the drawn cycles, adjacent ones merged."""
    pos = np.unique(np.asarray(end_positions, dtype=np.int64))
    if pos.size == 0:
        return Intervals(*(np.zeros(0, dtype=np.int64),) * 3)
    ends, rec = windows.ends[pos], windows.end_recording[pos]
    cls = windows.targets[task][ends]
    cut = np.flatnonzero((np.diff(pos) != 1) | (np.diff(rec) != 0) | (np.diff(cls) != 0)) + 1
    first, last = np.concatenate(([0], cut)), np.concatenate((cut - 1, [pos.size - 1]))
    return Intervals(ends[first], ends[last] + 1, cls[first].astype(np.int64))


def _piece(rec: Recording, lo: int, hi: int, blank: bool) -> dict:
    """Samples ``[lo, hi)`` of ``rec`` (local indices): IMU, label columns ("" where ``blank``), input validity."""
    labels = {k: (np.full(hi - lo, "", dtype=v.dtype) if blank else v[lo:hi]) for k, v in rec.labels.items()}
    valid = rec.input_valid[lo:hi] if rec.input_valid is not None else np.ones(hi - lo, dtype=bool)
    return {"imu": rec.imu[lo:hi], "labels": labels, "valid": valid}


def transition_recordings(windows: WindowSet, task: str, train_ends: np.ndarray, per_interval: int,
                          seed: int) -> list[Recording]:
    """For every training interval of class B: ``per_interval`` recordings, each from another class A drawn at
    random, then one of A's training intervals (seeded), holding the last window span of the A interval, its labels
    blanked so that no window ends there, then the B interval (at most a window span less one sample of it) with
    its own labels. Only windows ending in the B part are labelled, each of the longest starting in A."""
    intervals = training_intervals(windows, task, train_ends)
    rng = np.random.default_rng([seed, 3])
    rec_of = np.searchsorted(windows.offsets, intervals.start, side="right") - 1
    span = windows.spans.max(axis=1)
    usable = [a for a in range(len(intervals))  # a full window span before its end
              if intervals.end[a] - span[rec_of[a]] >= windows.offsets[rec_of[a]]]
    out: list[Recording] = []
    for b in range(len(intervals)):
        rb, ob = windows.recordings[rec_of[b]], windows.offsets[rec_of[b]]
        pools = {}
        for a in usable:
            if intervals.cls[a] != intervals.cls[b] and windows.recordings[rec_of[a]].rate == rb.rate:
                pools.setdefault(int(intervals.cls[a]), []).append(a)
        if not pools:
            continue
        classes = sorted(pools)
        for _ in range(per_interval):  # the class it changes from, then one of its cycles, at random
            a = int(rng.choice(pools[classes[rng.integers(len(classes))]]))
            ra, oa = windows.recordings[rec_of[a]], windows.offsets[rec_of[a]]
            end_a = int(intervals.end[a] - oa)
            before = _piece(ra, end_a - int(span[rec_of[b]]), end_a, blank=True)
            start_b = int(intervals.start[b] - ob)  # only as far as windows reach back into A
            after = _piece(rb, start_b, min(int(intervals.end[b] - ob), start_b + int(span[rec_of[b]]) - 1),
                           blank=False)
            columns = set(before["labels"]) & set(after["labels"])
            out.append(Recording(
                rate=rb.rate, imu=np.concatenate([before["imu"], after["imu"]]), subject=rb.subject,
                recording_id=f"{ra.recording_id}@{end_a}>{rb.recording_id}@{start_b}",
                labels={k: np.concatenate([before["labels"][k], after["labels"][k]]) for k in columns},
                source=f"a change from {ra.recording_id} to {rb.recording_id} made from training cycles",
                input_valid=np.concatenate([before["valid"], after["valid"]]), side=rb.side))
    return out


def with_transitions(windows: WindowSet, task: str, train_ends: np.ndarray, per_interval: int,
                     seed: int) -> tuple[WindowSet, np.ndarray]:
    """``windows`` with the :func:`transition_recordings` of its training ends appended, and the training window
    indices in it: the original training windows (same indices: the new recordings come last) and every window
    of the new recordings."""
    extra = transition_recordings(windows, task, train_ends, per_interval, seed)
    real = windows.windows_of(np.asarray(train_ends, dtype=np.int64))
    if not extra:
        return windows, real
    combined = WindowSet(windows.recordings + extra, windows.tasks, windows.pipeline)
    made = np.flatnonzero(combined.end_recording >= len(windows.recordings))
    return combined, np.concatenate([real, combined.windows_of(made)])
