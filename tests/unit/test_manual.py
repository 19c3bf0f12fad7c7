"""MANUAL: the joystick's wrench, its deadman, who may fly, and what the supervisor
lets through; GUIDED and RTL's go-to-and-hold reference."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from asr_autopilot.control.chain import ControlChain
from asr_autopilot.estimation import NavState, known_nav_state
from asr_autopilot.guidance.modes import GuidedMode, ModeContext
from asr_autopilot.mavlink_numbers import MavResult
from asr_autopilot.node.manual import AXIS_UNUSED, ManualControl
from asr_autopilot.safety.supervisor import FailsafeSettings, Health, Mode, Supervisor
from asr_autopilot.settings.autopilot import ManualSettings, load_autopilot
from asr_autopilot.settings.config import config_dir

CONFIG = load_autopilot(config_dir() / "autopilot.toml")
MPC = CONFIG.controller.mpc
GCS_SYSTEM = 255


def _manual() -> ManualControl:
    return ManualControl(ManualSettings(), MPC.tau_min, MPC.tau_max, system_id=1)


def _stick(x: int = 0, r: int = 0, target: int = 1) -> dict[str, int]:
    return {"target": target, "x": x, "y": 0, "z": 500, "r": r, "buttons": 0}


def test_full_stick_is_the_controllers_input_box_and_half_is_half() -> None:
    manual = _manual()
    manual.accept(_stick(x=1000, r=-1000), GCS_SYSTEM, GCS_SYSTEM, 0.0)
    tau, _ = manual.wrench(0.1)
    np.testing.assert_allclose(tau, [MPC.tau_max[0], MPC.tau_min[1]])
    manual.accept(_stick(x=-500, r=500), GCS_SYSTEM, GCS_SYSTEM, 0.2)
    tau, _ = manual.wrench(0.3)
    np.testing.assert_allclose(tau, [0.5 * MPC.tau_min[0], 0.5 * MPC.tau_max[1]])


def test_out_of_range_and_unused_axes_are_clamped_or_zero() -> None:
    manual = _manual()
    manual.accept(_stick(x=30000, r=AXIS_UNUSED), GCS_SYSTEM, GCS_SYSTEM, 0.0)
    tau, _ = manual.wrench(0.0)
    np.testing.assert_allclose(tau, [MPC.tau_max[0], 0.0])


def test_the_deadman_stops_the_jets_and_says_so_once() -> None:
    manual = _manual()
    assert manual.accept(_stick(x=1000), GCS_SYSTEM, GCS_SYSTEM, 0.0) is not None  # heard
    tau, text = manual.wrench(0.5)  # within timeout_s (0.5 s)
    assert tau[0] > 0.0 and text is None
    tau, text = manual.wrench(0.51)
    np.testing.assert_array_equal(tau, [0.0, 0.0])
    assert text == "Manual control lost: jets neutral"
    tau, text = manual.wrench(5.0)
    assert text is None  # said once
    np.testing.assert_array_equal(tau, [0.0, 0.0])
    # the stream comes back: heard again, and the stick counts at once
    assert manual.accept(_stick(r=1000), GCS_SYSTEM, GCS_SYSTEM, 6.0) is not None
    assert manual.wrench(6.1)[0][1] == pytest.approx(MPC.tau_max[1])


@pytest.mark.parametrize(
    ("src", "pilot", "target"),
    [(42, GCS_SYSTEM, 1), (GCS_SYSTEM, None, 1), (GCS_SYSTEM, GCS_SYSTEM, 2)],
    ids=["stranger", "no-gcs-heard", "for-another-vehicle"],
)
def test_a_stranger_or_a_message_for_another_vehicle_moves_nothing(
    src: int, pilot: int | None, target: int
) -> None:
    manual = _manual()
    text = manual.accept(_stick(x=1000, target=target), src, pilot, 0.0)
    np.testing.assert_array_equal(manual.wrench(0.1)[0], [0.0, 0.0])
    assert manual.refused == 1
    assert text is not None and "ignored" in text
    # told once in STRANGER_REPORT_S, counted every time
    assert manual.accept(_stick(x=1000, target=target), src, pilot, 1.0) is None
    assert manual.refused == 2


def test_the_wrench_goes_through_the_same_allocation_and_pwm() -> None:
    chain = ControlChain(CONFIG.controller.vehicle, MPC, CONFIG.controller.adaptive)
    forward = chain.wrench(np.array([MPC.tau_max[0], 0.0]))
    assert forward.mpc is None
    pwm = CONFIG.controller.vehicle.pwm
    assert all(pwm.min_us <= p <= pwm.max_us for p in forward.pulses_us)
    assert all(p > pwm.neutral_us for p in forward.pulses_us)  # all four jets push ahead
    np.testing.assert_allclose(forward.tau_applied[0], MPC.tau_max[0], rtol=0.02)
    turn = chain.wrench(np.array([0.0, MPC.tau_max[1]]))
    assert turn.tau_applied[1] == pytest.approx(MPC.tau_max[1], rel=0.02)


# ------------------------------------------------------------- the supervisor
def _health(**changes: object) -> Health:
    base = Health(
        t_s=1.0,
        ekf_converged=False,  # nothing estimated: MANUAL does not need it
        position_sigma_m=10.0,
        last_sensor_t_s=1.0,
        vehicle_link_alive=True,
        gcs_heartbeat_age_s=0.1,
        consecutive_solver_failures=0,
        distance_from_home_m=0.0,
        depth_m=0.0,
        battery_v=16.0,
        battery_cells=4,
    )
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]


def test_manual_arms_on_the_vehicle_link_alone_and_flies_through_a_position_failsafe() -> None:
    sup = Supervisor(FailsafeSettings())
    decision = sup.update(_health())
    assert "position" in decision.active
    assert sup.arm(_health()).result is MavResult.TEMPORARILY_REJECTED  # STANDBY: the EKF
    assert sup.set_mode(Mode.MANUAL, _health(), False).result is MavResult.ACCEPTED
    assert sup.arm(_health()).result is MavResult.ACCEPTED
    decision = sup.update(_health(t_s=1.05))
    assert decision.control_allowed and decision.mode is Mode.MANUAL


def test_manual_stops_when_the_vehicle_link_is_lost_or_a_failsafe_disarms() -> None:
    sup = Supervisor(FailsafeSettings(battery_action="disarm"))
    sup.update(_health())
    sup.set_mode(Mode.MANUAL, _health(), False)
    sup.arm(_health())
    assert not sup.update(_health(t_s=1.05, vehicle_link_alive=False)).control_allowed
    sup2 = Supervisor(FailsafeSettings(battery_action="disarm"))
    sup2.update(_health())
    sup2.set_mode(Mode.MANUAL, _health(), False)
    sup2.arm(_health())
    low = sup2.update(_health(t_s=1.05, battery_v=12.0))
    assert not low.control_allowed and not low.armed
    refused = sup2.arm(_health(vehicle_link_alive=False))
    assert refused.result is MavResult.TEMPORARILY_REJECTED


# ------------------------------------------------------------ GUIDED and RTL
def _nav_state(north: float, east: float, yaw: float) -> NavState:
    return known_nav_state(north_m=north, east_m=east, yaw_rad=yaw)


def test_go_to_flies_the_straight_line_and_holds_at_the_point() -> None:
    g = CONFIG.controller.guidance
    guided = GuidedMode(ModeContext(g, CONFIG.track, 0.05, MPC.prediction_horizon))
    here = _nav_state(1.0, 2.0, 0.0)
    guided.go_to(4.0, 6.0)  # 5 m away
    guided.start(100.0, here)
    target = guided.target(100.0, here)
    assert target is not None
    row = target.now
    assert row[2] == pytest.approx(math.atan2(4.0, 3.0))  # heading along the line
    later = guided.target(100.0 + 5.0 / g.cruise_speed_m_s + 10.0, here)
    assert later is not None
    np.testing.assert_allclose(later.now[:2], [4.0, 6.0], atol=1e-9)
    assert later.now[3] == 0.0  # at rest at the end


def test_a_point_where_the_robot_is_is_held_there() -> None:
    context = ModeContext(CONFIG.controller.guidance, CONFIG.track, 0.05, MPC.prediction_horizon)
    guided = GuidedMode(context)
    here = _nav_state(1.0, 2.0, 0.3)
    guided.go_to(1.01, 2.0)
    guided.start(0.0, here)
    target = guided.target(0.0, here)
    assert target is not None
    np.testing.assert_allclose(target.now[:3], [1.0, 2.0, 0.3])
