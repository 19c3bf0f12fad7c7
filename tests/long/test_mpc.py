"""The long runs of test_mpc: moved out of the unit layer to keep it fast."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.linearise import rk4
from asr_autopilot.control.mpc import IncrementalMpc, SolveStatus
from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.vehicle.model import SwayModel, rk4_step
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
        # and the QP's own plan is inside them: the guard after the solve never acts
        plan = result.delta_plan
        assert np.all(plan >= np.array(s.dtau_min) - 1e-9), (k, plan)
        assert np.all(plan <= np.array(s.dtau_max) + 1e-9), (k, plan)
        assert not result.clipped, (k, result)
        tau_prev = tau
        x = rk4_step(MODEL, x, tau, s.dt_s)
    assert mpc.counters.clip_count == 0
    assert mpc.counters.fallbacks == 0


def test_a_controller_that_predicts_the_sway_tracks_a_slipping_robot_better() -> None:
    with_sway = _track_line_on_a_slipping_robot(SwayModel())
    held_drift = _track_line_on_a_slipping_robot(None)
    # then it settles onto the line, closer than with the slip as a held drift
    assert np.max(with_sway[-200:]) < 1e-3, np.max(with_sway[-200:])
    assert np.max(with_sway[-200:]) < 0.5 * np.max(held_drift[-200:])
    assert np.max(with_sway[100:]) < np.max(held_drift[100:])


@pytest.mark.parametrize("path", ["line-y3", "rectangle"])
def test_the_flown_controller_solves_every_step_of_a_closed_loop(path: str) -> None:
    # given what the robot flies (autopilot.toml's [mpc] over asr.toml: Np = 50, plan
    # linearisation, the sway model) on a plant that slips as its model says
    flown = load_autopilot(config_dir() / "autopilot.toml")
    config, sway = flown.controller, flown.ekf.sway_model()
    s = config.mpc
    assert (s.prediction_horizon, s.linearisation, sway is not None) == (50, "plan", True)
    scenario = make_scenario(
        path,
        speed_m_s=config.guidance.cruise_speed_m_s,
        corner_radius_m=config.guidance.corner_radius_m,
    )
    mpc = IncrementalMpc(config.vehicle.model, s, config.adaptive, sway)
    x = np.append(np.asarray(scenario.initial_state, dtype=np.float64), 0.0)[None, :]
    surge = []
    for k in range(1200):  # 60 s
        ref = scenario.trajectory.window(k * s.dt_s, s.dt_s, s.prediction_horizon)
        result = mpc.step(x[0, :5], ref, sway_m_s=float(x[0, 5]))
        assert result.status is SolveStatus.SOLVED, (k, result.solver_status)
        mpc.prepare()
        x = rk4(config.vehicle.model, sway, x, result.tau[None, :], s.dt_s)
        surge.append(float(x[0, 3]))
    # then every step solved (100%), within the iteration limit, and the guard never acted
    c = mpc.counters
    assert (c.solved, c.fallbacks, c.max_iter_hits, c.clip_count) == (1200, 0, 0, 0), c
    # and the plant, being the model, keeps the surge limits the QP keeps exactly
    assert s.surge_min_m_s - 1e-3 <= min(surge) and max(surge) <= s.surge_max_m_s + 1e-3
