"""The violation trace of a model test: the ring buffer, its CSV and the summary's medians."""

import math

import numpy as np
import pytest

from bresa_agent.training.violation_trace import ViolationTrace, read_trace, summarize


def test_the_trace_keeps_the_last_ticks_and_the_summary_reads_them(tmp_path):
    paths = []
    for episode, scale in enumerate((1.0, 3.0)):
        trace = ViolationTrace(ticks=60)
        for t in range(100):  # risk rises to the violation at t = 99; a_hat is 2 mm until t = 80, then 0
            state = np.zeros(12)
            state[6] = scale * t / 10.0  # |F|
            trace(state, np.array([0.002 if t < 80 else 0.0, 0.0, 500.0, 500.0]), t / 100.0)
        assert len(trace) == 60
        paths.append(tmp_path / f"episode_{episode}.csv")
        trace.write(paths[-1])
    back = read_trace(paths[0])
    assert list(back["ticks_before"][[0, -1]]) == [59, 0] and back["state"].shape == (60, 12)
    assert back["risk"][-1] == pytest.approx(0.99) and back["risk"][0] == pytest.approx(0.40)  # t = 40 .. 99
    assert back["a_hat"][0, 0] == pytest.approx(0.002) and back["a_hat"][-1, 0] == 0.0
    s = summarize(paths, ticks_before=(0, 10, 59, 60))
    assert s["violations_traced"] == 2
    assert s["ticks_before"]["0"]["risk"] == pytest.approx(0.99)
    assert s["ticks_before"]["0"]["force"] == pytest.approx((9.9 + 29.7) / 2)
    assert s["ticks_before"]["10"]["a_hat_mm"] == pytest.approx(0.0)
    assert s["ticks_before"]["59"]["a_hat_mm"] == pytest.approx(2.0)
    assert s["ticks_before"]["60"]["risk"] is None  # no trace reaches that far back
    assert s["max_risk_last_50"] == pytest.approx(0.99) and s["stopped_last_20"] == 1.0
    assert summarize([]) == {"violations_traced": 0}


def test_a_baseline_trace_has_no_risk_and_a_nav_state_no_force(tmp_path):
    trace = ViolationTrace(ticks=5)
    for t in range(3):
        trace(np.array([1.0, 2.0]), np.array([0.1, 0.0]), math.nan)
    trace.write(tmp_path / "e.csv")
    s = summarize([tmp_path / "e.csv"])
    assert s["ticks_before"]["0"] == {"risk": None, "a_hat_mm": pytest.approx(100.0)}
    assert s["max_risk_last_50"] is None
    with pytest.raises(ValueError):
        ViolationTrace(ticks=5).write(tmp_path / "empty.csv")
