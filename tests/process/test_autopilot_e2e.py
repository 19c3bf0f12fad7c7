"""End to end: asr-sitl in lockstep <-> asr-autopilot <-> a ground station, real processes
on 127.0.0.1, the true track read back from the SITL's truth file."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np

from asr_autopilot.gcs.groundstation import MODES
from asr_autopilot.mavlink_numbers import MavAutopilot, MavResult, MavType
from asr_autopilot.sim.stack import SitlOptions, udpin
from sitl.truth import read_truth
from tests.harness.stack import rms, running_stack, sitl_config, truth_xte

MAV_RESULT_TEMPORARILY_REJECTED = 1
CAP_MAVLINK2 = 8192
CAP_PARAM_C_CAST = 131072
CAP_MISSION_INT = 4
NEUTRAL_US = 1500
OVERRIDE_TIMEOUT_S = 1.0  # config/sitl.toml [override]


def _tail_rms(ts: np.ndarray, xte: np.ndarray, last_s: float) -> float:
    return rms(xte[ts >= ts[-1] - last_s])


def test_the_vehicle_announces_itself_and_answers_commands(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "30"]) as stack:
        gcs = stack.gcs
        hb = gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        assert hb.src_component == 1
        assert int(hb.fields["type"]) == MavType.SUBMARINE
        assert int(hb.fields["autopilot"]) != MavAutopilot.INVALID
        assert gcs.command(512, 148.0) == MavResult.ACCEPTED  # REQUEST_MESSAGE
        version = gcs.wait_for("AUTOPILOT_VERSION", 5.0, since=0)
        caps = int(version.fields["capabilities"])
        assert caps & CAP_MAVLINK2 and caps & CAP_PARAM_C_CAST
        assert caps & CAP_MISSION_INT  # the mission protocol with MISSION_ITEM_INT
        # Streams: the configured ones arrive; SET_MESSAGE_INTERVAL can stop one.
        for kind in ("ATTITUDE", "LOCAL_POSITION_NED", "NAV_CONTROLLER_OUTPUT", "SYS_STATUS"):
            gcs.wait_for(kind, 10.0)
        gcs.wait_for("GLOBAL_POSITION_INT", 10.0)
        assert gcs.command(511, 30.0, -1.0) == MavResult.ACCEPTED  # ATTITUDE off
        gcs.spin(0.5)
        before = len(gcs.heard.of("ATTITUDE"))
        gcs.spin(1.0)
        assert len(gcs.heard.of("ATTITUDE")) == before
        assert gcs.command(511, 9999.0, 1e5) == MavResult.DENIED  # not a stream of ours
        homes = len(gcs.heard.of("HOME_POSITION"))
        assert gcs.command(512, 242.0) == MavResult.ACCEPTED  # HOME_POSITION
        home = gcs.wait_for("HOME_POSITION", 5.0, since=homes)
        assert abs(int(home.fields["latitude"]) * 1e-7 - 39.96) < 1e-6  # pool profile home
        assert gcs.command(31000) == MavResult.UNSUPPORTED
        # Modes: MISSION needs a mission; an unknown mode is refused; HOLD is fine.
        assert gcs.set_mode("mission") == MavResult.DENIED
        assert gcs.command(176, 1.0, 42.0) == MavResult.DENIED
        assert gcs.set_mode("hold") == MavResult.ACCEPTED
        gcs.until(lambda: gcs.heartbeat_state() == (False, MODES["hold"]), 5.0, what="HOLD")


def test_arming_is_refused_until_the_ekf_has_converged(tmp_path: Path) -> None:
    # Submerged at 1 m with the gps profile: no fix below 0.3 m, so the EKF cannot converge.
    config = sitl_config(tmp_path, initial_depth_m=1.0)
    args = ["--profile", "gps", "--config", str(config), "--duration", "60"]
    with running_stack(tmp_path, args) as stack:
        gcs = stack.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        gcs.wait_for("ATTITUDE", 10.0)  # the vehicle link is up and sensors flow
        assert gcs.arm() == MAV_RESULT_TEMPORARILY_REJECTED
        gcs.until(
            lambda: "Arming refused: EKF not converged" in gcs.heard.texts(), 5.0, what="reason"
        )
        assert gcs.heartbeat_state() is not None
        assert gcs.heartbeat_state() == (False, MODES["standby"])


def _line_run(tmp_path: Path, *sitl_args: str) -> tuple[np.ndarray, np.ndarray]:
    with running_stack(tmp_path, ["--duration", "90", *sitl_args]) as stack:
        stack.engage("line-y3")
        stack.wait_sitl()
        assert stack.autopilot.poll() is None, stack.stderr()
    return truth_xte(stack.truth, "line-y3")


def test_track_line_y3_converges_and_holds_the_line_even_in_a_cross_current(
    tmp_path: Path,
) -> None:
    ts, xte = _line_run(tmp_path / "calm")
    inside = np.nonzero(np.abs(xte) < 0.05)[0]
    assert len(inside) and ts[inside[0]] < 30.0  # reached the line
    calm = _tail_rms(ts, xte, 20.0)
    assert calm < 0.05, calm
    # 0.05 m/s across the line: the EKF estimates it and the MPC predicts with it.
    config = sitl_config(tmp_path, current_east_m_s=0.05)
    ts_c, xte_c = _line_run(tmp_path / "current", "--config", str(config))
    windy = _tail_rms(ts_c, xte_c, 20.0)
    assert windy < 2.0 * max(calm, 0.01), (windy, calm)


def test_track_rectangle_goes_round_the_lap(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "110"]) as stack:
        stack.engage("rectangle")
        stack.wait_sitl()
        xtrack = [
            float(m.fields["xtrack_error"]) for m in stack.gcs.heard.of("NAV_CONTROLLER_OUTPUT")
        ]
    ts, xte = truth_xte(stack.truth, "rectangle")
    t = read_truth(stack.truth)
    # It went round: north and east both spanned the 4 m square.
    assert np.ptp(t["north_m"]) > 3.5 and np.ptp(t["east_m"]) > 3.5
    lap = ts >= ts[-1] - 80.0  # 16 m at 0.2 m/s
    assert rms(xte[lap]) < 0.5, rms(xte[lap])
    # What the ground station is told agrees with the truth in size.
    assert abs(rms(np.array(xtrack[-800:])) - rms(xte[lap])) < 0.1


def test_kill_9_of_the_autopilot_leaves_the_thrusters_neutral_within_the_timeout(
    tmp_path: Path,
) -> None:
    # The SITL runs on in real time once the autopilot is gone: 20 s of vehicle time
    # leave about 10 s after the kill to see the override time out and the jets stay put.
    duration_s = 20.0
    with running_stack(tmp_path, ["--duration", f"{duration_s:g}"]) as stack:
        stack.engage("line-y3")
        stack.gcs.until(
            lambda: any(
                float(m.fields["time_boot_ms"]) > 8000 for m in stack.gcs.heard.of("ATTITUDE")[-3:]
            ),
            60.0,
            what="8 s of TRACK",
        )
        killed_at_s = max(
            float(m.fields["time_boot_ms"]) / 1e3 for m in stack.gcs.heard.of("ATTITUDE")
        )
        os.kill(stack.autopilot.pid, signal.SIGKILL)
        stack.autopilot.wait(timeout=10)
        assert killed_at_s < duration_s - 5.0, f"killed at {killed_at_s} s: too late to see"
        # The vehicle time of the last step the autopilot reported: its last override
        # went out at that time or up to one telemetry period (0.1 s) later.
        reported_s = max(
            float(m.fields["time_boot_ms"]) / 1e3
            for kind in ("ATTITUDE", "LOCAL_POSITION_NED")
            for m in stack.gcs.heard.of(kind)
            if m.src_system == 1
        )
        stack.wait_sitl(timeout_s=120.0)  # lockstep gives up after 2 s, then real time
    t = read_truth(stack.truth)
    pwm = np.column_stack([t[k] for k in t if k.startswith("pwm_")])
    ts = t["t_s"]
    moving = np.nonzero(np.any(pwm != NEUTRAL_US, axis=1))[0]
    assert len(moving) > 0
    last_moving = moving[-1]
    assert np.all(pwm[last_moving + 1 :] == NEUTRAL_US)  # neutral to the end
    # The last override came no earlier than the last pulse change, nor than the last
    # step reported (saturated jets can hold one pulse for a while): neutral within the
    # override timeout of it, give or take the telemetry period the report is late by.
    changes = np.nonzero(np.any(np.diff(pwm[: last_moving + 1], axis=0) != 0, axis=1))[0]
    last_override_t = max(ts[changes[-1] + 1], reported_s)
    assert ts[last_moving + 1] - last_override_t <= OVERRIDE_TIMEOUT_S + 0.06 + 0.1
    assert ts[-1] > ts[last_moving + 1]  # and it stayed so for the rest of the run


def test_losing_the_ground_station_triggers_the_configured_action(tmp_path: Path) -> None:
    # 600 simulated s: a passing run is at 133 s when it ends (lockstep flies ~17x real
    # time); at 200 s a slow ground-station side once found the SITL gone, and the
    # vehicle-time telemetry with it, before the last SERVO_OUTPUT_RAW
    with running_stack(tmp_path, ["--duration", "600"]) as stack:
        gcs = stack.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        assert gcs.param_set("FS_GCS_TMO", 3.0) == 3.0  # 3 missed 1 Hz heartbeats
        assert gcs.param_set("FS_GCS_ACT", 2.0) == 2.0  # disarm
        stack.engage("line-y3")
        gcs.until(lambda: gcs.heartbeat_state() == (True, MODES["track"]), 10.0, what="TRACK")
        gcs.send_heartbeats = False
        gcs.until(lambda: "Failsafe GCS lost: DISARM" in gcs.heard.texts(), 10.0, what="failsafe")
        # Disarmed; like every configurable failsafe it also left TRACK for HOLD.
        gcs.until(lambda: gcs.heartbeat_state() == (False, MODES["hold"]), 5.0, what="disarmed")
        # The thrusters went neutral with it: the commanded pulses say so.
        gcs.wait_for(
            "SERVO_OUTPUT_RAW",
            5.0,
            lambda m: all(int(m.fields[f"servo{i}_raw"]) == NEUTRAL_US for i in range(1, 5)),
        )


def test_parameters_are_listed_checked_and_persist_across_a_restart(tmp_path: Path) -> None:
    with running_stack(tmp_path, ["--duration", "120"]) as stack:
        gcs = stack.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        table = gcs.param_list()
        for name in ("MPC_Q_X", "MPC_NP", "ADPT_ENABLE", "EKF_POS_SD", "FS_GCS_TMO", "TRK_PATH"):
            assert name in table
        assert sorted(index for _v, _t, index in table.values()) == list(range(len(table)))
        assert gcs.param_set("MPC_Q_X", 20.0) == 20.0
        old_np = table["MPC_NP"][0]
        assert gcs.param_set("MPC_NP", 1e6) == old_np  # out of range: the old value back
        gcs.until(lambda: any("MPC_NP" in t for t in gcs.heard.texts()), 5.0, what="reason")
        assert gcs.param_set("MPC_NP", 20.0) == 20.0  # a longer horizon, live
        stack.autopilot.send_signal(signal.SIGINT)
        assert stack.autopilot.wait(timeout=20) == 0
        assert stack.params.is_file()
    with running_stack(tmp_path, ["--duration", "60"]) as stack:
        gcs = stack.gcs
        gcs.wait_for("HEARTBEAT", 30.0, lambda m: m.src_system == 1)
        assert gcs.param_get("MPC_Q_X") == 20.0
        assert gcs.param_get("MPC_NP") == 20.0


def test_the_autopilot_picks_the_vehicle_up_again_after_the_sitl_restarts(tmp_path: Path) -> None:
    lost_text, back_text = "Failsafe vehicle link lost: SURFACE", "Failsafe cleared: vehicle link"

    def count(text: str) -> int:
        return stack.gcs.heard.texts().count(text)

    with running_stack(tmp_path, ["--duration", "600"]) as stack:
        gcs = stack.gcs
        gcs.until(lambda: count(back_text) >= 1, 30.0, what="vehicle link up")
        gcs.wait_for("ATTITUDE", 10.0)
        lost, back = count(lost_text), count(back_text)
        stack.sitl.terminate()
        stack.sitl.wait(timeout=10)
        gcs.until(lambda: count(lost_text) > lost, 10.0, what="link loss noticed")
        # The same SITL again on the same port, without the first one's truth file.
        stack.restart_sitl(
            SitlOptions(lockstep=True, duration_s=600).command(udpin(stack.sitl_port))
        )
        gcs.until(lambda: count(back_text) > back, 30.0, what="link back")
        # Vehicle time restarted with the new SITL and runs on.
        first = gcs.wait_for("ATTITUDE", 10.0)
        start_ms = float(first.fields["time_boot_ms"])
        gcs.wait_for("ATTITUDE", 10.0, lambda m: float(m.fields["time_boot_ms"]) > start_ms + 2000)
