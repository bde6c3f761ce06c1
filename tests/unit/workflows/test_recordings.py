"""The recordings a config names: subject filters that travel with the checkpoint."""

from __future__ import annotations

import pytest

from exotask.errors import DataError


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
