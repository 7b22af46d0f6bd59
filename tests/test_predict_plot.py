"""Prediction plots: a time axis in seconds when the log has timestamps."""

from __future__ import annotations

import numpy as np
import pandas as pd

from cvatool.ident.predict_plot import prediction_figure, time_axis


def test_seconds_from_a_monotonic_clock():
    t = np.array([5_000_000_000, 5_100_000_000, 5_300_000_000], np.int64)
    values, label = time_axis(t)
    np.testing.assert_allclose(values, [0.0, 0.1, 0.3])
    assert label == "time (s)"


def test_episodes_restarting_their_clock_are_laid_end_to_end():
    # two episodes of 0.1 s steps, each starting at 0: the second starts 0.1 s after the first ends
    t = np.array([0, 100, 200, 0, 100], np.int64) * 1_000_000
    ep = np.array([0, 0, 0, 1, 1])
    values, label = time_axis(t, ep)
    np.testing.assert_allclose(values, [0.0, 0.1, 0.2, 0.3, 0.4])
    assert label.startswith("time (s")
    assert np.all(np.diff(values) > 0)


def test_steps_without_timestamps():
    values, label = time_axis(None, rows=3)
    assert values.tolist() == [0.0, 1.0, 2.0] and label == "step"


def test_prediction_figure_uses_seconds():
    n = 20
    table = pd.DataFrame(
        {
            "timestamp": np.arange(n, dtype=np.int64) * 33_000_000,
            "episode": np.zeros(n, np.int64),
            "y.a.f": np.sin(np.arange(n)),
            "pred.a.f": np.sin(np.arange(n)) + 0.1,
            "err.a.f": np.full(n, -0.1),
        }
    )
    fig = prediction_figure(table, ["y.a.f"])
    ax = fig.axes[-1]
    assert ax.get_xlabel() == "time (s)"
    x = ax.lines[0].get_xdata()
    np.testing.assert_allclose(x, np.arange(n) * 0.033)
    no_clock = prediction_figure(table.drop(columns="timestamp"), ["y.a.f"])
    assert no_clock.axes[-1].get_xlabel() == "step"
