"""The gait-phase experiment over splits and seeds, with resume and a fixed fold."""

from __future__ import annotations


def test_gait_phase_experiment_end_to_end(tmp_path):
    from exotask.config import parse_config
    from exotask.experiments.gait_phase import gait_phase

    cfg = parse_config({"data": {"synth": {"subjects": 4, "terrains": ["level_walking", "stair_ascent"],
                                           "cadences": [100], "seconds": 6, "seed": 1}},
                        "pipeline": {"stride": 6}, "train": {"epochs": 1, "lr": 1e-3, "batch_size": 64}})
    res = gait_phase(cfg, tmp_path / "gp", ["random", "subject"], [0, 1], folds=2)
    assert set(res["summary"]) == {"random", "subject"}
    assert res["summary"]["subject"]["runs"] == 2
    subj = [r["test_subjects"] for r in res["runs"] if r["split"] == "subject"]
    assert not set(subj[0]) & set(subj[1])  # two folds, two disjoint groups of test subjects
    assert set(res["summary"]["random"]["by_terrain"]) == {"level_walking", "stair_ascent"}
    md = (tmp_path / "gp" / "results.md").read_text()
    assert "| subject |" in md and "±" in md
    again = gait_phase(cfg, tmp_path / "gp", ["random", "subject"], [0, 1], folds=2)
    assert again["runs"] == res["runs"]  # resumed from the run folders
    for r in res["runs"]:  # every run is a row of the per-run table, with its test people
        assert f"| {r['split']} | {r['seed']} | {', '.join(r['test_subjects']) or '-'} |" in md
    one = gait_phase(cfg, tmp_path / "fold1", ["subject"], [0, 1], folds=2, fold=1)
    assert [r["test_subjects"] for r in one["runs"]] == [subj[1], subj[1]]  # --fold: both seeds test fold 1
