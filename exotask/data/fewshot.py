"""Few-shot training sets (the paper's TC protocol): K gait cycles per class, or S seconds per class.

Candidates are intervals of samples that lie wholly in one class: gait cycles (FLP → next FLP, from the
recording's foot contact) or, for recordings without a foot sensor, consecutive pieces of a fixed length cut
from each stretch of one class. K intervals per class are drawn at random (seeded); window ends inside them
train, the rest test. A task without classes (regression: ``class_names()`` is None) draws K intervals in
all, from every stretch that is labelled throughout. Test windows that overlap a training interval are excluded by default (they share
samples with training windows); ``keep_overlap`` keeps them, as the paper did.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from ..errors import DataError
from ..gait.contact import ContactSettings, recording_cycles
from ..recordings.recording import CONTACT
from .splits import Split

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Intervals:
    """Sample intervals ``[start, end)`` in the window set's global sample index, with the class of each."""

    start: np.ndarray
    end: np.ndarray
    cls: np.ndarray

    def __len__(self) -> int:
        return int(self.start.size)

    def take(self, idx: np.ndarray) -> Intervals:
        order = np.argsort(self.start[idx], kind="stable")
        idx = np.asarray(idx)[order]
        return Intervals(self.start[idx], self.end[idx], self.cls[idx])


def _classes(windows, task: str) -> bool:
    return windows.tasks[task].class_names() is not None


def _single_class(target: np.ndarray, valid: np.ndarray, s: int, e: int, by_class: bool = True) -> int:
    """The class of ``[s, e)`` if every sample is labelled with the same class, else -1. Without classes
    (``by_class`` False, regression targets of any shape) every fully labelled interval is class 0."""
    if e <= s or not valid[s:e].all():
        return -1
    if not by_class:
        return 0
    t = target[s:e]
    return int(t[0]) if (t == t[0]).all() else -1


def cycle_intervals(windows, task: str, contact: ContactSettings) -> Intervals:
    """Every complete gait cycle lying wholly in one class of ``task`` (without classes: labelled throughout),
    where full windows can end."""
    starts, ends, classes = [], [], []
    target, valid = windows.targets[task], windows.valid[task]
    by_class = _classes(windows, task)
    with_contact = 0
    for i, rec in enumerate(windows.recordings):
        if CONTACT not in rec.provides():
            continue
        with_contact += 1
        cyc = recording_cycles(rec, contact)
        off = windows.offsets[i]
        usable = cyc.start >= windows.pipeline.first_end(rec.rate)  # every sample can end a full window
        for s, e in zip(cyc.start[usable] + off, cyc.end[usable] + off):
            c = _single_class(target, valid, s, e, by_class)
            if c >= 0:
                starts.append(s), ends.append(e), classes.append(c)
    if with_contact == 0:
        raise DataError("no recording has foot-contact events (fsr_heel/fsr_toe or contact) to draw gait cycles from;"
                        " use --train-seconds S instead of --train-cycles K")
    return Intervals(np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64), np.array(classes, dtype=np.int64))


def piece_intervals(windows, task: str, piece_seconds: float) -> Intervals:
    """Consecutive, non-overlapping pieces of ``piece_seconds`` cut from every stretch of one class (without
    classes: from every labelled stretch)."""
    starts, ends, classes = [], [], []
    target, valid = windows.targets[task], windows.valid[task]
    by_class = _classes(windows, task)
    for i, rec in enumerate(windows.recordings):
        lo, hi = windows.offsets[i], windows.offsets[i + 1]
        n = max(int(round(piece_seconds * rec.rate)), 1)
        lab = np.where(valid[lo:hi], target[lo:hi] if by_class else 0, -1)
        lab[: windows.pipeline.first_end(rec.rate)] = -1  # no full window ends there
        change = np.flatnonzero(np.diff(lab)) + 1
        run_starts = np.concatenate(([0], change))
        run_ends = np.concatenate((change, [lab.size]))
        for s, e in zip(run_starts, run_ends):
            if lab[s] < 0:
                continue
            for p in range(s, e - n + 1, n):
                starts.append(lo + p), ends.append(lo + p + n), classes.append(int(lab[s]))
    return Intervals(np.array(starts, dtype=np.int64), np.array(ends, dtype=np.int64), np.array(classes, dtype=np.int64))


def draw(candidates: Intervals, per_class: int, class_names: list[str] | None, seed: int, unit: str) -> Intervals:
    """``per_class`` intervals of every class (without classes, ``class_names`` None: that many in all), at
    random; fewer available than asked is an error."""
    rng = np.random.default_rng(seed)
    if class_names is None:
        if len(candidates) < per_class:
            raise DataError(f"only {len(candidates)} labelled {unit} in the data; {per_class} were asked for")
        return candidates.take(rng.choice(len(candidates), size=per_class, replace=False))
    chosen = []
    for c, name in enumerate(class_names):
        pool = np.flatnonzero(candidates.cls == c)
        if pool.size < per_class:
            raise DataError(f"only {pool.size} {unit} of class '{name}' in the data; {per_class} per class were asked for")
        chosen.append(rng.choice(pool, size=per_class, replace=False))
    return candidates.take(np.concatenate(chosen))


def interval_values(windows, intervals: Intervals, label: str) -> np.ndarray:
    """Per interval: the value of the recordings' per-sample ``label`` (e.g. terrain) when every sample of the
    interval has it, else "" (the interval spans a change, or the label is unknown there)."""
    column = windows.label_column(label)
    changes = np.concatenate(([0], np.cumsum(column[1:] != column[:-1])))  # a run of one value: one number
    one = changes[intervals.start] == changes[intervals.end - 1]
    return np.where(one, column[intervals.start], "")


def deal_evenly(values: np.ndarray, n: int, seed: int, unit: str = "intervals") -> np.ndarray:
    """``n`` indices of ``values`` (one per interval; "" never drawn) spread as evenly over the values as they go,
    in the order they were dealt (round the values, each value's own in a seeded order; which values get one more
    is seeded too), so that the first k of them are as evenly spread for every k. Fewer than ``n`` is an error."""
    names = sorted(set(values.tolist()) - {""})
    rng = np.random.default_rng([seed, 8])
    dealt = [list(rng.permutation(np.flatnonzero(values == v))) for v in rng.permutation(names)]
    out: list[int] = []
    while len(out) < n:
        if not any(dealt):
            raise DataError(f"only {len(out)} {unit} lie wholly in one value of the label spread over; {n} were"
                            " asked for")
        out += [int(d.pop()) for d in dealt if d][: n - len(out)]
    return np.asarray(out, dtype=np.int64)


def one_class_windows(windows, task: str, end_positions: np.ndarray) -> np.ndarray:
    """Per end position: True when its whole (longest) window lies in one class of ``task``, labelled
    throughout; False when it starts in another class or in unlabelled data (it spans a change)."""
    end_positions = np.asarray(end_positions, dtype=np.int64)
    target, valid = windows.targets[task], windows.valid[task]
    ends = windows.ends[end_positions]
    starts = ends - windows.spans.max(axis=1)[windows.end_recording[end_positions]] + 1
    if target.ndim > 1:  # regression: only "labelled throughout" can be asked
        changes = np.zeros(target.shape[0] + 1, dtype=np.int64)
    else:
        changes = np.concatenate(([0], np.cumsum((np.diff(target) != 0) | (np.diff(valid.astype(np.int8)) != 0))))
    unlabelled = np.concatenate(([0], np.cumsum(~valid)))
    return (changes[ends] == changes[starts]) & (unlabelled[ends + 1] == unlabelled[starts])


def _inside(windows, intervals: Intervals) -> tuple[np.ndarray, np.ndarray]:
    """Per window end: whether it lies inside one of ``intervals`` (disjoint, sorted), and whether its (longest)
    window overlaps one."""
    ends = windows.ends
    k = np.searchsorted(intervals.start, ends, side="right") - 1
    has = k >= 0
    kk = np.maximum(k, 0)
    span = windows.spans.max(axis=1)[windows.end_recording]
    # intervals are disjoint and sorted, so the last one starting at or before the end is the only candidate
    return has & (ends < intervals.end[kk]), has & (intervals.end[kk] > ends - span + 1)


def hold_back(chosen: Intervals, per_class: int, seed: int) -> tuple[Intervals, Intervals]:
    """``per_class`` of the chosen intervals of every class, drawn at random (seeded), set apart: (the rest, the
    held-back ones). The held-back intervals choose how long a head trains; fewer than one left is an error."""
    rng = np.random.default_rng([seed, 1])
    held = []
    for c in np.unique(chosen.cls):
        pool = np.flatnonzero(chosen.cls == c)
        if pool.size <= per_class:
            raise DataError(f"{per_class} of the {pool.size} training intervals of class {int(c)} held back would leave"
                            " none to train; hold back fewer (transfer.shots.held_back) or draw more")
        held.append(rng.choice(pool, size=per_class, replace=False))
    held_idx = np.sort(np.concatenate(held))
    rest = np.setdiff1d(np.arange(len(chosen)), held_idx)
    return chosen.take(rest), chosen.take(held_idx)


def fold_intervals(chosen: Intervals, folds: int, seed: int) -> list[Intervals]:
    """The chosen intervals dealt into ``folds`` disjoint parts, every class spread over them (seeded): each part
    is held back once while the others train, for a cross-validation over the training cycles. Needs at least
    ``folds`` intervals of every class, so that each part holds back some of every class and leaves some to
    train."""
    if folds < 2:
        raise ValueError(f"folds {folds}: a cross-validation needs at least two parts")
    rng = np.random.default_rng([seed, 2])
    parts: list[list[int]] = [[] for _ in range(folds)]
    dealt = 0  # dealing goes on across classes, so that no part gets the odd ones of every class
    for c in np.unique(chosen.cls):
        pool = np.flatnonzero(chosen.cls == c)
        if pool.size < folds:
            of = f" of every class; class {int(c)} has" if np.unique(chosen.cls).size > 1 else "; there are"
            raise DataError(f"{folds} folds need at least {folds} training intervals{of} {pool.size}: use fewer folds"
                            " or draw more")
        for idx in rng.permutation(pool):
            parts[dealt % folds].append(int(idx))
            dealt += 1
    return [chosen.take(np.sort(np.asarray(part))) for part in parts]


def split_by_intervals(windows, task: str, chosen: Intervals, keep_overlap: bool,
                       train_windows: str = "all", held: Intervals | None = None) -> tuple[Split, int]:
    """Train = window ends inside a chosen interval; val = those inside a ``held`` (held-back) interval; test =
    the other labelled ends (minus those overlapping a training or held-back interval).
    ``train_windows="one_class"`` trains (and validates) only on the windows that lie wholly in their end's class (a
    window that starts on the previous terrain is left out of training; it is not tested either).

    Returns the split and how many test windows were excluded for overlapping a training interval.
    """
    ends = windows.ends
    inside, overlaps = _inside(windows, chosen)
    held_inside = np.zeros_like(inside)
    if held is not None and len(held):
        held_inside, held_overlaps = _inside(windows, held)
        overlaps = overlaps | held_overlaps
    labelled = windows.valid[task][ends]
    test = labelled & ~inside & ~held_inside
    excluded = int((test & overlaps).sum())
    if not keep_overlap:
        test &= ~overlaps
    pos = np.arange(ends.size)
    train, val = pos[inside & labelled], pos[held_inside & labelled]
    if train_windows == "one_class":
        train, val = train[one_class_windows(windows, task, train)], val[one_class_windows(windows, task, val)]
    if train.size == 0:
        raise DataError("no window ends inside the chosen training intervals; recordings too short for the windows?")
    return Split("few-shot", train, val, pos[test]), excluded


def fewshot_split(windows, task: str, spec) -> tuple[Split, int]:
    """The split a :class:`~exotask.data.specs.FewShotSplit` describes; deterministic for its seed."""
    if spec.by == "balanced":  # a population's head: every class as often, nothing of this data tests
        if windows.tasks[task].class_names() is None:
            raise DataError(f"transfer.shots.by: balanced draws as many windows of every class, and task '{task}'"
                            " has no classes; use cycles or seconds")
        none = np.zeros(0, dtype=np.int64)
        return Split("few-shot", balanced_ends(windows, task, spec.seed), none, none), 0
    if spec.by == "cycles":
        candidates = cycle_intervals(windows, task, spec.contact)
        unit = "gait cycles"
    else:
        candidates = piece_intervals(windows, task, spec.piece_seconds)
        unit = f"{spec.piece_seconds:g}-s pieces"
    if spread := getattr(spec, "spread_over", None):  # a calibration walk covering every value of the label
        if _classes(windows, task):
            raise DataError(f"transfer.shots.spread_over: task '{task}' has classes, and K {unit} of every class"
                            " are drawn already; spread_over is for a task without classes")
        values = interval_values(windows, candidates, spread)
        if not (values != "").any():
            raise DataError(f"transfer.shots.spread_over: none of the {unit} lies wholly in one value of the recordings'"
                            f" '{spread}' label (is it in the data? `exotask inspect` lists the label columns)")
        dealt = deal_evenly(values, spec.per_class, spec.seed, unit)
        chosen = candidates.take(dealt)
        names, counts = np.unique(values[dealt], return_counts=True)
        log.info(f"{spec.per_class} {unit} spread over '{spread}': " + ", ".join(
            f"{n} {c}" for n, c in zip(names, counts)) + f" (of {int((values != '').sum())} lying wholly in one value)")
    else:
        chosen = draw(candidates, spec.per_class, windows.tasks[task].class_names(), spec.seed, unit)
    held = None
    if spec.held_back:  # the same K intervals are drawn; some of them choose the epochs instead of training
        chosen, held = hold_back(chosen, spec.held_back, spec.seed)
    return split_by_intervals(windows, task, chosen, spec.keep_overlap, spec.train_windows or "all", held)


def balanced_ends(windows, task: str, seed: int) -> np.ndarray:
    """Positions of as many labelled window ends of every class of ``task`` as its rarest class has, drawn at
    random (seeded): a training set with balanced classes, like K cycles per class."""
    rng = np.random.default_rng(seed)
    valid = windows.valid[task][windows.ends]
    target = windows.targets[task][windows.ends]
    pools = [np.flatnonzero(valid & (target == c)) for c in np.unique(target[valid])]
    n = min(p.size for p in pools)
    return np.sort(np.concatenate([rng.choice(p, size=n, replace=False) for p in pools]))
