"""The golden outputs (bench/golden.py): a fit, a transfer, a calibration and the data-efficiency experiment's
Models 1 and 2 give, on the same small synthetic set, the confusion matrices and the scalars (at the precision the
CLI prints) that the commit named in tests/e2e/golden/outputs.json gave."""

import importlib.util
import json
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[2] / "bench" / "golden.py"
_spec = importlib.util.spec_from_file_location("golden_bench", BENCH)
golden = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(golden)

pytestmark = pytest.mark.e2e


def test_the_commands_reproduce_their_golden_outputs():
    stored = json.loads(golden.OUTPUTS.read_text())
    now = golden.produce()
    assert set(now) == set(stored["outputs"]) == {"fit", "transfer", "calibration", "data-efficiency"}
    assert golden.differences(stored["outputs"], now) == [], f"golden outputs of {stored['commit']} moved"


def test_a_moved_number_or_a_changed_matrix_is_a_difference():
    base = {"test": {"terrain/accuracy": 0.53998}, "matrices": {"c": [[1, 2], [3, 4]]}}
    assert golden.differences(base, {"test": {"terrain/accuracy": 0.539981}, "matrices": {"c": [[1, 2], [3, 4]]}}) == []
    moved = golden.differences(base, {"test": {"terrain/accuracy": 0.5401}, "matrices": {"c": [[1, 2], [4, 3]]}})
    assert len(moved) == 2 and "0.5401 != golden 0.54" in moved[0] and "matrices.c" in moved[1]
    assert golden.differences(base, {"matrices": {"c": [[1, 2], [3, 4]]}}) == ["test.terrain/accuracy: missing (golden 0.53998)"]
