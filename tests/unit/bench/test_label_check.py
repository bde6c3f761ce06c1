"""The feet's check of terrain labels (bench/bench_hugadb_labels.py): a run of stair swings under a level label is
listed with the other foot's agreement, a fitting swing ends it, and level strides that drift up are not stairs."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from bench_hugadb_labels import contradicted, contradiction, swing_kind, swing_rows  # noqa: E402

from tests.helpers import HUGADB, needs_hugadb  # noqa: E402


def swing(side: str, start: int, label: str, rise: float, relative: float) -> dict:
    return {"recording": "r", "person": "02", "side": side, "rate": 100.0, "start": start, "stop": start + 80,
            "rise": rise, "travel": relative, "relative": relative, "label": label, "kind": swing_kind(rise, relative)}


def test_a_level_stride_drifting_up_is_not_a_stair_but_a_short_one_climbing_is():
    assert swing_kind(0.25, 1.0) == "up" and contradiction("level_walking", "up") == ""
    assert swing_kind(0.25, 0.5) == "up-short" and contradiction("level_walking", "up-short") == "rising"
    assert contradiction("stair_descent", swing_kind(0.4, 0.9)) == "rising"  # a descent climbing, whatever the travel
    assert contradiction("stair_ascent", swing_kind(0.05, 1.0)) == "level"
    assert contradiction("stair_ascent", swing_kind(0.3, 0.5)) == ""


def test_runs_of_contradicting_swings_are_listed_and_a_fitting_swing_ends_them():
    left = [swing("left", 0, "level_walking", 0.02, 1.0)]
    left += [swing("left", 100 * i, "level_walking", 0.3, 0.5) for i in range(1, 4)]  # a flight labelled level
    left += [swing("left", 400, "level_walking", 0.1, 0.8)]  # neither: the run goes on
    left += [swing("left", 500, "level_walking", 0.3, 0.5)]
    left += [swing("left", 600, "level_walking", 0.0, 1.0)]  # a level stride: the run ends
    left += [swing("left", 700 + 100 * i, "level_walking", 0.3, 0.5) for i in range(2)]  # two: too few
    right = [swing("right", 150 + 100 * i, "level_walking", 0.3, 0.5) for i in range(3)]
    found = contradicted(left + right)
    assert [(s["side"], s["start"], s["stop"], s["swings"], s["kind"], s["both_feet"]) for s in found] == [
        ("left", 100, 580, 4, "rising", "yes"), ("right", 150, 430, 3, "rising", "yes")]
    alone = contradicted(left)
    assert [s["both_feet"] for s in alone] == ["not recorded"]
    stairs = [swing("left", 100 * i, "stair_ascent", 0.3, 0.5) for i in range(5)]
    assert contradicted(stairs) == []


def test_more_than_two_unclear_swings_in_a_row_end_a_stretch():
    kinds = [(0.3, 0.5), (0.1, 0.8), (0.1, 0.8), (0.3, 0.5), (0.3, 0.5),  # two unclear: one stretch of 3
             (0.1, 0.8), (0.1, 0.8), (0.1, 0.8), (0.3, 0.5), (0.3, 0.5)]  # three: the next has only 2
    found = contradicted([swing("left", 100 * i, "level_walking", r, t) for i, (r, t) in enumerate(kinds)])
    assert [(s["start"], s["swings"]) for s in found] == [(0, 3)]


@needs_hugadb
def test_the_fixed_rows_of_02_00_are_the_flights_both_feet_climb(tmp_path):
    from exotask_plugins.datasets.hugadb import LABEL_FIXES

    from exotask.contracts.reader import open_data

    name = "HuGaDB_v1_various_02_00"
    for f in [*HUGADB.glob("HuGaDB_v1_walking_02_*"), *HUGADB.glob("HuGaDB_v1_various_02_*"),  # 02's level strides
              HUGADB / "corrupted_gyro.csv"]:
        (tmp_path / f.name).symlink_to(f.resolve())
    recs = []
    for side in ("left", "right"):
        recs += open_data(tmp_path, "hugadb", {"side": side, "fix_labels": False})[0]
    flagged = [s for s in contradicted(swing_rows(recs)) if s["both_feet"] == "yes" and s["recording"] == name]
    assert {(s["side"], s["kind"], s["label"]) for s in flagged} == {(side, "rising", "level_walking")
                                                                     for side in ("left", "right")}
    flights = sorted((s["start"], s["stop"]) for s in flagged)
    merged = [list(flights[0])]
    for a, b in flights[1:]:
        if a < merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], b)
        else:
            merged.append([a, b])
    assert [fix.rows for fix in LABEL_FIXES[name]] == [(a, b + 1) for a, b in merged]
