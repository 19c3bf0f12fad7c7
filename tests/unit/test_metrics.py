"""The metrics of a run, on hand-made logs with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from asr_autopilot.guidance.trajectory import Path
from asr_autopilot.sim.metrics import RunLog, compute_metrics, format_table


def log_with_east(east_m: list[float]) -> RunLog:
    n = len(east_m)
    state = np.zeros((n, 5))
    state[:, 0] = np.arange(n) * 0.1  # moving north along the line east = 0
    state[:, 1] = east_m
    return RunLog(
        t_s=np.arange(n, dtype=np.float64),
        state=state,
        tau=np.ones((n, 2)),
        reference=np.zeros((n, 5)),
        step_time_s=np.full(n, 1e-4),
        constrained=np.array([True] + [False] * (n - 1)),
        solved=np.array([True] * (n - 1) + [False]),
        q_weights=np.ones((n, 5)),
    )


LINE = Path.line((0.0, 0.0), (100.0, 0.0))


def test_convergence_settling_and_errors() -> None:
    # east error (m) per 1 s step: converges at t = 2, leaves at t = 4, settles at t = 5
    m = compute_metrics(log_with_east([1.0, 0.5, 0.01, 0.02, 0.2, 0.0, -0.01]), LINE, 1.0)
    assert m["converge_time_s"] == 2.0
    assert m["settle_time_s"] == 5.0
    assert m["cross_track_max_m"] == pytest.approx(1.0)
    assert m["cross_track_max_converged_m"] == pytest.approx(0.2)
    want = np.sqrt(np.mean(np.square([0.01, 0.02, 0.2, 0.0, 0.01])))
    assert m["cross_track_rms_converged_m"] == pytest.approx(want)
    assert m["constrained_steps"] == 1 and m["solver_failures"] == 1
    assert m["effort_integral_n2_s"] == pytest.approx(7 * 2.0)


def test_never_converging_and_never_settling_are_none() -> None:
    m = compute_metrics(log_with_east([1.0, 0.9, 0.8]), LINE, 1.0)
    assert m["converge_time_s"] is None and m["settle_time_s"] is None
    assert "never" in format_table(m, "title")
    # inside the band at the last step only: converged, but not shown to stay
    m = compute_metrics(log_with_east([1.0, 0.9, 0.0]), LINE, 1.0)
    assert m["converge_time_s"] == 2.0


def test_starting_on_the_path_settles_at_zero() -> None:
    m = compute_metrics(log_with_east([0.0, 0.01, -0.02]), LINE, 1.0)
    assert m["converge_time_s"] == 0.0 and m["settle_time_s"] == 0.0
