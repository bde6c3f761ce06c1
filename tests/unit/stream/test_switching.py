"""The switching rule of a streamed classification: a minimum dwell and a probability margin, causal, off by default
(the plain argmax), and in the stream predictor the same rule as applied to its own probabilities."""

from __future__ import annotations

import numpy as np
import pytest

from exotask.stream import StreamError, SwitchRule

RATE = 50.0


def decisions(p: np.ndarray, dwell_s: float, margin: float = 0.0) -> np.ndarray:
    rule = SwitchRule(dwell_s, RATE, margin)
    return np.array([rule.step(row) for row in p])


def test_without_dwell_or_margin_it_decides_as_the_argmax():
    p = np.random.default_rng(0).dirichlet(np.ones(3), size=300)
    np.testing.assert_array_equal(decisions(p, 0.0), p.argmax(1))


def test_a_new_class_must_lead_for_the_dwell_before_the_decision_changes():
    p = np.tile([0.8, 0.1, 0.1], (100, 1))
    p[20:24] = [0.1, 0.8, 0.1]  # a blip of 4 updates (80 ms): no switch with a dwell of 0.1 s
    p[50:] = [0.1, 0.1, 0.8]  # a real change at update 50
    d = decisions(p, 0.1)
    assert (d[:50] == 0).all()
    need = int(round(0.1 * RATE))
    first = int(np.flatnonzero(d == 2)[0])
    assert first == 50 + need  # led for more than `need` updates: the change arrives dwell_s late
    assert (d[first:] == 2).all()
    plain = decisions(p, 0.0)
    assert (plain[20:24] == 1).all() and plain[50] == 2  # the argmax switches at the blip and at the change


def test_a_lead_below_the_margin_never_switches():
    p = np.tile([0.5, 0.3, 0.2], (60, 1))
    p[10:] = [0.4, 0.45, 0.15]  # class 1 leads by 0.05 only
    assert (decisions(p, 0.0, margin=0.1) == 0).all()
    assert (decisions(p, 0.0, margin=0.0)[10:] == 1).all()
    p[30:] = [0.2, 0.7, 0.1]  # then by 0.5
    d = decisions(p, 0.0, margin=0.1)
    assert (d[:30] == 0).all() and (d[30:] == 1).all()


def test_the_rule_is_causal():
    rng = np.random.default_rng(1)
    p = rng.dirichlet(np.ones(3) * 0.3, size=400)
    q = p.copy()
    q[250:] = rng.dirichlet(np.ones(3) * 0.3, size=150)  # another future
    a, b = decisions(p, 0.2, 0.1), decisions(q, 0.2, 0.1)
    np.testing.assert_array_equal(a[:250], b[:250])


def test_non_finite_probabilities_hold_the_decision():
    p = np.tile([0.1, 0.8, 0.1], (20, 1))
    p[5:9] = np.nan  # a faulty window's output: no evidence for any class
    p[12:] = [0.8, 0.1, 0.1]
    d = decisions(p, 0.0)
    assert (d[:12] == 1).all() and (d[12:] == 0).all()


def test_a_dwell_per_class_waits_as_long_as_the_class_switched_into_asks():
    p = np.tile([0.8, 0.1, 0.1], (200, 1))
    p[20:40] = [0.1, 0.8, 0.1]  # 20 updates (0.4 s) of class 1: under its 0.5-s dwell, no switch
    p[60:120] = [0.1, 0.8, 0.1]  # 60 updates of class 1: a switch 25 updates (0.5 s) after the first
    p[120:] = [0.8, 0.1, 0.1]  # back to class 0, whose dwell is 0.1 s
    d = np.array([r for r in map(SwitchRule([0.1, 0.5, 0.5], RATE).step, p)])
    assert (d[:85] == 0).all() and (d[85:125] == 1).all() and (d[125:] == 0).all()
    symmetric = decisions(p, 0.5)  # one dwell for all: the way back waits 0.5 s too
    assert (symmetric[85:145] == 1).all() and symmetric[145] == 0


def test_dwell_into_names_the_classes_whose_dwell_differs():
    from exotask.stream import switch_rules

    tasks = {"terrain": {"class_names": ["level_walking", "stair_ascent", "stair_descent"]}}
    rule = switch_rules({"terrain": {"dwell_s": 0.5, "dwell_into": {"level_walking": 0.1}}}, tasks, RATE, "m")
    assert rule["terrain"].need == [5, 25, 25]
    assert switch_rules({"terrain": 0.2}, tasks, RATE, "m")["terrain"].need == [10]
    with pytest.raises(StreamError, match="no class 'stairs'.*level_walking, stair_ascent"):
        switch_rules({"terrain": {"dwell_into": {"stairs": 0.5}}}, tasks, RATE, "m")
    with pytest.raises(StreamError, match="needs numbers"):
        switch_rules({"terrain": {"dwell_into": {"stair_ascent": "long"}}}, tasks, RATE, "m")
    with pytest.raises(StreamError, match="2 dwells, one per class, for 3 classes"):
        SwitchRule([0.1, 0.2], RATE).step([0.2, 0.3, 0.5])


def test_bad_settings_are_one_line_errors():
    with pytest.raises(StreamError, match="dwell"):
        SwitchRule(-1.0, RATE)
    with pytest.raises(StreamError, match="margin"):
        SwitchRule(0.1, RATE, margin=1.5)


def test_the_predictor_switches_as_the_rule_does_on_its_own_probabilities(exported, synthetic_set):
    pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
    from exotask.stream import StreamPredictor

    _, onnx_path, _ = exported
    rec = synthetic_set[11]
    plain = StreamPredictor(onnx_path)
    ruled = StreamPredictor(onnx_path, switching={"terrain": {"dwell_s": 0.3, "margin": 0.1}})
    names = plain.tasks["terrain"]["class_names"]
    rule = SwitchRule(0.3, plain.rate, 0.1)
    seen = []
    for sample in rec.imu:
        a, b = plain.update(sample), ruled.update(sample)
        if a is None:
            assert b is None
            continue
        p = [a["terrain_p"][c] for c in names]
        assert b["terrain_p"] == a["terrain_p"]  # the probabilities are the model's; only the decision holds
        assert a["terrain"] == names[int(np.argmax(p))]
        assert b["terrain"] == names[rule.step(p)]
        seen.append(b["terrain"])
    assert seen
    ruled.reset()
    assert ruled.switches["terrain"].decided is None
    with pytest.raises(StreamError, match="not a classification task"):
        StreamPredictor(onnx_path, switching={"gait_phase": 0.3})
    with pytest.raises(StreamError, match="unknown setting"):
        StreamPredictor(onnx_path, switching={"terrain": {"dwell": 0.3}})
    with pytest.raises(StreamError, match="needs numbers"):
        StreamPredictor(onnx_path, switching={"terrain": "long"})


def test_offline_prediction_switches_as_the_stream_does(exported, synthetic_set):
    """``exotask predict --switch`` runs the predictor's rule over the same probabilities, sample by sample."""
    pytest.importorskip("onnxruntime", reason="install exotask[deploy] for the deployment tests")
    from exotask.model.checkpoint import load_model
    from exotask.stream import StreamPredictor
    from exotask.workflows.predict import predict_recording

    ckpt, onnx_path, _ = exported
    loaded, rec = load_model(ckpt), synthetic_set[11]
    spec = {"terrain": {"dwell_s": 0.3, "margin": 0.1}}
    plain, _ = predict_recording(loaded, rec, ["terrain"])
    ruled, has = predict_recording(loaded, rec, ["terrain"], switching=spec)
    names = StreamPredictor(onnx_path).tasks["terrain"]["class_names"]
    for c in names:  # the probabilities stay the model's
        np.testing.assert_array_equal(ruled[f"terrain_p_{c}"], plain[f"terrain_p_{c}"])
    rule = SwitchRule(0.3, rec.rate, 0.1)
    p = np.stack([plain[f"terrain_p_{c}"][has] for c in names], axis=1)
    expected = np.asarray(names, dtype=object)[[rule.step(row) for row in p]]
    np.testing.assert_array_equal(ruled["terrain"][has], expected)
    streamed = StreamPredictor(onnx_path, switching=spec)
    for i, sample in enumerate(rec.imu):
        out = streamed.update(sample)
        if out is not None:
            assert out["terrain"] == ruled["terrain"][i]
    with pytest.raises(StreamError, match="not a classification task"):
        predict_recording(loaded, rec, ["gait_phase"], switching={"gait_phase": 0.2})


def test_the_command_line_reads_a_dwell_per_class():
    from exotask.cli.evaluation import switching
    from exotask.errors import ConfigError

    assert switching(["terrain=0.2"]) == {"terrain": {"dwell_s": 0.2}}
    assert switching(["terrain=0.5/level_walking:0.1,0.1"]) == {
        "terrain": {"dwell_s": 0.5, "margin": 0.1, "dwell_into": {"level_walking": 0.1}}}
    for bad in ("terrain=long", "terrain=0.5/level_walking", "terrain=0.5/:0.1", "=0.2", "terrain=0.1,0.1,0.1"):
        with pytest.raises(ConfigError, match="expected TASK=DWELL_SECONDS"):
            switching([bad])
