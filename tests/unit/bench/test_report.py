"""The helpers every benchmark scores phases with (bench/report.py): the circular error and the circular mean, across
the wrap at 100 %, against the model layer's own circular difference."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))
from report import circular_mean, phase_error  # noqa: E402

from exotask.model.metrics import circular_difference  # noqa: E402


def test_the_phase_error_is_circular_and_the_model_layers():
    pred = np.array([1.0, 99.0, 50.0, 10.0, np.nan])
    true = np.array([99.0, 1.0, 0.0, 10.0, 3.0])
    err = phase_error(pred, true)
    assert np.allclose(err[:4], [2.0, -2.0, -50.0, 0.0]) and np.isnan(err[4])
    rng = np.random.default_rng(0)
    a, b = rng.uniform(0, 100, 1000), rng.uniform(0, 100, 1000)
    theirs = circular_difference(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    assert np.abs(phase_error(a, b) - theirs).max() < 1e-9


def test_the_circular_mean_across_the_wrap():
    phases = np.array([[98.0, 2.0], [97.0, 1.0], [99.0, 3.0]])  # three runs, two samples
    got = circular_mean(phases, axis=0) % 100
    assert np.allclose(got, [98.0, 2.0], atol=1e-3)
    assert np.isnan(circular_mean(np.array([[10.0, np.nan]]), axis=1)[0])
    assert abs(abs(circular_mean(np.array([25.0, 75.0, 50.0]))) - 50.0) < 1e-9  # half a cycle: ±50 %


def test_writing_a_report_keeps_a_results_files_hand_written_part(tmp_path, capsys):
    from report import OWN_OUTPUT, emit

    plain = tmp_path / "plain.md"
    plain.write_text("an old report\n")
    emit(["new", "report"], plain)
    assert plain.read_text() == "new\nreport\n"  # no hand-written part: the whole file is the report
    study = tmp_path / "study.md"
    study.write_text(f"# Question\n\nWhy?\n\n## Full output\n\n{OWN_OUTPUT}; rerunning keeps the above.\n\nold table\n")
    emit(["new table"], study)
    assert study.read_text() == (f"# Question\n\nWhy?\n\n## Full output\n\n{OWN_OUTPUT}; rerunning keeps the above.\n\n"
                                 "new table\n")
    emit(["newer table"], study)  # again: still one copy of the hand-written part
    assert study.read_text().count("# Question") == 1 and study.read_text().endswith("\nnewer table\n")
    assert "new table" in capsys.readouterr().out
