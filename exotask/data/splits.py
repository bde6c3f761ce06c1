"""Seeded train/val/test splits over window ends: at random (the paper's 9:1), by recording, by subject.

Splits are over window *ends*, so the augmented copies (one per window length T) of a window always land on
the same side.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import DataError


@dataclass(frozen=True)
class Split:
    """Positions into a :class:`~exotask.data.windowset.WindowSet`'s ends for each part."""

    kind: str
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray

    def part(self, name: str) -> np.ndarray:
        return {"train": self.train, "val": self.val, "test": self.test}[name]


def _count(n: int, fraction: float, minimum: int) -> int:
    return max(minimum, int(round(n * fraction))) if fraction > 0 else 0


def random_split(n_ends: int, test_fraction: float, val_fraction: float, seed: int) -> Split:
    order = np.random.default_rng(seed).permutation(n_ends)
    n_test = _count(n_ends, test_fraction, 1)
    n_val = _count(n_ends - n_test, val_fraction, 1)
    if n_ends - n_test - n_val < 1:
        raise DataError(f"only {n_ends} windows: too few for a train/val/test split")
    test, val, train = order[:n_test], order[n_test : n_test + n_val], order[n_test + n_val :]
    return Split("random", np.sort(train), np.sort(val), np.sort(test))


def group_split(groups: np.ndarray, kind: str, test_fraction: float, val_fraction: float, seed: int,
                folds: int | None = None, fold: int = 0, test_groups: list[str] | None = None,
                val_groups: list[str] | None = None) -> Split:
    """Whole groups (recordings or subjects) go to one part; at least one group per non-empty part.

    With ``folds``, the groups are partitioned once (a fixed shuffle) into that many folds and fold ``fold``
    tests; the validation groups are then drawn from the rest with ``seed``. With ``test_groups`` (and
    optionally ``val_groups``) those groups are the parts, whatever else the data holds, so fits of different
    tasks on one data set test on the same people; named groups absent from the labelled windows are ignored.
    """
    if test_groups is not None:
        present = set(np.unique(groups).tolist())
        test_g, val_g = set(test_groups) & present, set(val_groups or []) & present
        if not test_g:
            raise DataError(f"split.test_groups {', '.join(test_groups)}: no such {kind} has labelled windows"
                            f" (found: {', '.join(sorted(map(str, present)))})")
        if not present - test_g - val_g:
            raise DataError(f"split.test_groups/val_groups leave no {kind} with labelled windows to train on")
        pos = np.arange(groups.size)
        is_test, is_val = np.isin(groups, list(test_g)), np.isin(groups, list(val_g))
        return Split(kind, pos[~is_test & ~is_val], pos[is_val], pos[is_test])
    names = np.unique(groups)
    need = 2 + (val_fraction > 0)
    if names.size < need:
        raise DataError(
            f"a split by {kind} needs at least {need} {kind}s with labelled windows, found {names.size}"
            f" ({', '.join(map(str, names))}); use --split random or add data"
        )
    if folds is not None:
        # every fold must leave a group to train on (and one to validate on): leave-one-out is folds = groups
        if folds > names.size or names.size - math.ceil(names.size / folds) < need - 1 or not 0 <= fold < folds:
            raise DataError(f"{folds} folds (fold {fold}) do not fit {names.size} {kind}s with labelled windows")
        parts = np.array_split(names[np.random.default_rng(0).permutation(names.size)], folds)
        test_g = set(parts[fold])
        rest = np.array([g for g in names if g not in test_g])
        rest = rest[np.random.default_rng(seed).permutation(rest.size)]
        val_g = set(rest[: min(_count(rest.size, val_fraction, 1), rest.size - 1)])
    else:
        order = names[np.random.default_rng(seed).permutation(names.size)]
        n_test = min(_count(names.size, test_fraction, 1), names.size - need + 1)
        n_val = min(_count(names.size - n_test, val_fraction, 1), names.size - n_test - 1)
        test_g, val_g = set(order[:n_test]), set(order[n_test : n_test + n_val])
    pos = np.arange(groups.size)
    is_test = np.isin(groups, list(test_g))
    is_val = np.isin(groups, list(val_g))
    return Split(kind, pos[~is_test & ~is_val], pos[is_val], pos[is_test])


def make_split(kind: str, n_ends: int, session_of_end: np.ndarray, subject_of_end: np.ndarray,
               test_fraction: float, val_fraction: float, seed: int, folds: int | None = None, fold: int = 0,
               test_groups: list[str] | None = None, val_groups: list[str] | None = None) -> Split:
    """The split ``kind`` over window ends; by recording, the groups are sessions (``Recording.session_id``),
    so recordings of one session stay on one side."""
    if kind == "random":
        return random_split(n_ends, test_fraction, val_fraction, seed)
    if kind == "recording":
        return group_split(session_of_end, "recording", test_fraction, val_fraction, seed, folds, fold)
    if kind == "subject":
        return group_split(subject_of_end, "subject", test_fraction, val_fraction, seed, folds, fold, test_groups,
                           val_groups)
    raise DataError(f"unknown split '{kind}'; allowed: random, recording, subject")
