"""The long runs of test_mpc: moved out of the unit layer to keep it fast."""

from __future__ import annotations

import dataclasses

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.model import SwayModel, rk4_step
from asr_autopilot.control.mpc import IncrementalMpc
from tests.unit.test_mpc import (
    MODEL,
    PAPER,
    _track_line_on_a_slipping_robot,
    bounded_floats,
    line_reference,
)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    st.tuples(*[bounded_floats] * 5),
    st.tuples(bounded_floats, bounded_floats),
    st.floats(min_value=-4.0, max_value=4.0),
)
def test_bounds_hold_at_every_closed_loop_step(
    state0: tuple[float, ...], tau0: tuple[float, float], offset_m: float
) -> None:
    # given a random start in closed loop with tight bounds
    s = dataclasses.replace(
        PAPER,
        tau_min=(-2.0, -0.3),
        tau_max=(3.0, 0.3),
        dtau_min=(-0.4, -0.05),
        dtau_max=(0.3, 0.05),
    )
    mpc = IncrementalMpc(MODEL, s)
    x = np.array(state0) * np.array([3.0, 3.0, np.pi, 0.4, 0.5])
    tau_prev = np.array(tau0) * np.array([2.0, 0.3])
    mpc.reset(tau_prev)
    for k in range(40):
        result = mpc.step(x, line_reference(0.05 * k, 15, east_m=offset_m))
        tau = result.tau
        # then every command is inside U and inside tau(k-1) + [dU_min, dU_max]
        assert np.all(tau >= np.array(s.tau_min) - 1e-9), tau
        assert np.all(tau <= np.array(s.tau_max) + 1e-9), tau
        step = tau - tau_prev
        assert np.all(step >= np.array(s.dtau_min) - 1e-9), (k, step)
        assert np.all(step <= np.array(s.dtau_max) + 1e-9), (k, step)
        tau_prev = tau
        x = rk4_step(MODEL, x, tau, s.dt_s)


def test_a_controller_that_predicts_the_sway_tracks_a_slipping_robot_better() -> None:
    with_sway = _track_line_on_a_slipping_robot(SwayModel())
    held_drift = _track_line_on_a_slipping_robot(None)
    # then it settles onto the line, closer than with the slip as a held drift
    assert np.max(with_sway[-200:]) < 1e-3, np.max(with_sway[-200:])
    assert np.max(with_sway[-200:]) < 0.5 * np.max(held_drift[-200:])
    assert np.max(with_sway[100:]) < np.max(held_drift[100:])
