"""The paper's four cases in offline closed loop (section IV), fixed and adaptive Q.

The plant is the controller's own nonlinear model (as in the paper's MATLAB runs), so
the thresholds below are about the control law, not about model mismatch:

* the robot starts at rest at the origin heading north; on line y = 3 it is 3 m off.
  At the 0.6 m/s surge limit a 3 m lateral offset with a 90 deg turn takes > 5 s, and
  the paper's Q and R converge in about 11 s: 15 s leaves room, not slack.
* on a straight leg a perfect model leaves no steady error, so the error on the legs,
  away from the corners, must shrink to millimetres.
* the sharp 90 deg corners of the broken line and the rectangle are heading steps in
  the reference; with Np = 15 (0.75 s) the robot sees a corner only 19 cm before it
  and overshoots outward after it: the whole-lap bounds there are what a 0.25 m/s
  robot can do with the paper's settings, measured once and kept with a margin of
  about 1.3x.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.settings.config import ControllerConfig, load_controller, preset_path
from asr_autopilot.sim.metrics import cross_track_m
from asr_autopilot.sim.offline import SimResult, simulate


@cache
def paper() -> ControllerConfig:
    return load_controller(preset_path("paper"))


@cache
def run(name: str, adaptive: bool) -> SimResult:
    config = paper().with_adaptive(adaptive)
    return simulate(config, make_scenario(name, speed_m_s=config.guidance.cruise_speed_m_s))


def max_error_between(result: SimResult, s_from_m: float, s_to_m: float) -> float:
    """Largest |cross-track| while the nearest path point is between two arc lengths."""
    path = result.scenario.trajectory.path
    state = result.log.state
    s = np.array([path.nearest(float(n), float(e)).s_m for n, e in state[:, :2]])
    xte = cross_track_m(path, state[:, 0], state[:, 1])
    inside = (s > s_from_m) & (s < s_to_m)
    assert inside.any(), f"the robot never passed s in ({s_from_m}, {s_to_m})"
    return float(np.max(np.abs(xte[inside])))


@pytest.mark.parametrize("adaptive", [False, True])
def test_line_y3_converges_and_holds_the_line(adaptive: bool) -> None:
    result = run("line-y3", adaptive)
    m = result.metrics
    assert m["solver_failures"] == 0
    assert m["converge_time_s"] is not None and m["converge_time_s"] < 15.0, m
    xte = cross_track_m(
        result.scenario.trajectory.path, result.log.state[:, 0], result.log.state[:, 1]
    )
    last_20_s = np.abs(xte[-400:])
    assert last_20_s.max() < 1e-3, f"want < 1 mm steady error, got {last_20_s.max():.4f} m"
    assert m["cross_track_max_converged_m"] is not None
    assert m["cross_track_max_converged_m"] < 0.06, m


@pytest.mark.parametrize("adaptive", [False, True])
def test_line_yx_error_decays(adaptive: bool) -> None:
    # The robot starts on the line but heading north, 45 deg off: it drifts off, then
    # returns. The paper's heading weight makes the lateral mode slow with Np = 15.
    result = run("line-yx", adaptive)
    xte = np.abs(
        cross_track_m(
            result.scenario.trajectory.path, result.log.state[:, 0], result.log.state[:, 1]
        )
    )
    peak = xte.max()
    assert peak < 0.25, peak
    assert xte[-1] < 0.2 * peak, f"want decay to < 20% of {peak:.3f} m, got {xte[-1]:.3f} m"
    assert np.all(np.diff(xte[np.argmax(xte) :]) < 1e-4), "error must shrink after its peak"


@pytest.mark.parametrize("adaptive", [False, True])
def test_broken_line_tracks_every_leg(adaptive: bool) -> None:
    result = run("broken-line", adaptive)
    m = result.metrics
    assert m["solver_failures"] == 0
    assert m["converge_time_s"] is not None and m["converge_time_s"] < 15.0, m
    assert m["cross_track_max_converged_m"] is not None
    assert m["cross_track_max_converged_m"] < 0.6, m  # the two corners
    # Legs (arc length): y = 3 over 0-15 m, x = 15 over 15-30 m, y = -12 over 30-45 m.
    # Q weighs the global y error 10x the x error, so on the first and last legs the
    # cross-track error (along y) is weighted 10 and dies out before the leg ends ...
    for end_m in (15.0, 45.0):
        err = max_error_between(result, end_m - 5.0, end_m - 0.5)
        assert err < 0.02, f"want < 2 cm before s = {end_m} m, got {err:.3f} m"
    # ... while on the middle leg it lies along x, weighted 1: it decays, but slowly.
    after_corner = max_error_between(result, 15.0, 18.0)
    leg_end = max_error_between(result, 25.0, 29.5)
    assert leg_end < 0.6 * after_corner, (after_corner, leg_end)


@pytest.mark.parametrize("adaptive", [False, True])
def test_rectangle_lap(adaptive: bool) -> None:
    result = run("rectangle", adaptive)
    m = result.metrics
    assert m["solver_failures"] == 0
    assert m["converge_time_s"] is not None and m["converge_time_s"] < 10.0, m
    assert m["cross_track_rms_converged_m"] is not None
    assert m["cross_track_rms_converged_m"] < 0.36, m
    whole_max = m["cross_track_max_m"]
    assert whole_max is not None and whole_max < 0.65, m


@pytest.mark.parametrize("name", ["line-y3", "line-yx", "broken-line", "rectangle"])
def test_adaptive_q_tracks_better_than_fixed(name: str) -> None:
    # The paper's Fig. 10 claim, checked in every case.
    fixed = run(name, False).metrics["cross_track_rms_converged_m"]
    adaptive = run(name, True).metrics["cross_track_rms_converged_m"]
    assert fixed is not None and adaptive is not None
    assert adaptive < fixed, f"adaptive {adaptive:.4f} m vs fixed {fixed:.4f} m"


def test_thruster_actuator_respects_the_jets() -> None:
    # With the real vehicle's settings the wrench goes through allocation and PWM.
    config = load_controller(preset_path("asr"))
    scenario = make_scenario(
        "rectangle",
        speed_m_s=config.guidance.cruise_speed_m_s,
        corner_radius_m=config.guidance.corner_radius_m,
    )
    result = simulate(config, scenario, duration_s=30.0)
    tau = result.log.tau
    assert np.all(tau >= np.array(config.mpc.tau_min) - 1e-9)
    assert np.all(tau <= np.array(config.mpc.tau_max) + 1e-9)
    assert result.metrics["solver_failures"] == 0
    assert result.metrics["converge_time_s"] is not None
