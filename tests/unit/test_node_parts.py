"""The autopilot node's pure parts: MAVLink <-> SI conversion, streams, guidance, navigation,
the control chain, and the MPC's drift."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.control.chain import ControlChain
from asr_autopilot.control.mpc import IncrementalMpc
from asr_autopilot.errors import ConfigError
from asr_autopilot.estimation import DepthFilterSettings, EkfSettings, known_nav_state
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.estimation.samples import AttitudeSample, BatterySample, FixSample
from asr_autopilot.estimation.settings import HomeSettings, VehicleIoSettings
from asr_autopilot.geodesy import geodetic_to_ned, ned_to_geodetic
from asr_autopilot.guidance.modes import ModeContext, TrackMode
from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.guidance.settings import TrackSettings
from asr_autopilot.guidance.targets import crabbed
from asr_autopilot.guidance.trajectory import ReferenceTrajectory
from asr_autopilot.io import vehicle_messages
from asr_autopilot.node.control_input import control_input
from asr_autopilot.node.stream_requests import StreamRequests
from asr_autopilot.node.streams import Streams
from asr_autopilot.settings.autopilot import TelemetrySettings, load_autopilot
from asr_autopilot.settings.config import config_dir, load_controller, preset_path
from asr_autopilot.vehicle.model import SwayModel

CONTROLLER = load_controller(preset_path("asr"))
HOME = (39.96, 116.30)


# ---------------------------------------------------------------- vehicle_io
def test_sensor_messages_are_converted_to_si_units() -> None:
    imu = vehicle_messages.imu({"time_boot_ms": 1500, "zgyro": 250, "xmag": 200, "ymag": -100})
    assert (imu.t_s, imu.gyro_z_rad_s, imu.mag_x_gauss, imu.mag_y_gauss) == (1.5, 0.25, 0.2, -0.1)
    fix = vehicle_messages.fix(
        {"time_usec": 2_000_000, "fix_type": 3, "lat": 399600000, "lon": 1163000000, "h_acc": 20},
        min_fix_type=3,
    )
    assert fix is not None
    assert (fix.t_s, fix.lat_deg, fix.lon_deg, fix.h_acc_m) == (2.0, 39.96, 116.3, 0.02)
    assert vehicle_messages.fix({"time_usec": 0, "fix_type": 1, "lat": 0, "lon": 0}, 3) is None
    utc = vehicle_messages.fix(
        {"time_usec": 1_781_000_000_000_000, "fix_type": 3, "lat": 1, "lon": 1}, 3
    )
    assert utc is not None and math.isnan(utc.t_s)  # UNIX time: not the vehicle's clock
    unknown = vehicle_messages.fix(
        {"time_usec": 0, "fix_type": 3, "lat": 1, "lon": 1, "h_acc": 0}, 3
    )
    assert unknown is not None and math.isnan(unknown.h_acc_m)
    assert (
        vehicle_messages.pressure({"time_boot_ms": 0, "press_abs": 1013.25}).press_abs_pa
        == 101325.0
    )
    assert vehicle_messages.battery({"voltage_battery": 65535, "battery_remaining": -1}) == (
        BatterySample(None, None)
    )
    assert vehicle_messages.battery(
        {"voltage_battery": 15200, "battery_remaining": 80}
    ).voltage_v == pytest.approx(15.2)
    odd = vehicle_messages.imu({"time_boot_ms": "x", "zgyro": None})  # garbage becomes NaN
    assert math.isnan(odd.t_s) and math.isnan(odd.gyro_z_rad_s)


def test_overrides_set_only_the_thruster_channels() -> None:
    f = vehicle_messages.override_fields(1, (1, 2, 3, 10), (1600, 1500, 1400, 1550))
    assert [f[f"chan{i}_raw"] for i in (1, 2, 3, 10)] == [1600, 1500, 1400, 1550]
    assert all(f[f"chan{i}_raw"] == 65535 for i in (4, 5, 6, 7, 8))  # 1..8: ignore
    assert all(f[f"chan{i}_raw"] == 0 for i in (9, 11, 18))  # 9..18: ignore
    assert f["target_system"] == 1


# ------------------------------------------------------------------- streams
def test_streams_run_at_their_rates_on_vehicle_time_and_obey_set_interval() -> None:
    streams = Streams(TelemetrySettings(), min_interval_s=0.05)
    counts: dict[str, int] = {}
    for k in range(200):  # 10 s of 50 ms steps
        for name in streams.due(k * 0.05):
            counts[name] = counts.get(name, 0) + 1
    assert counts["attitude"] == 100 and counts["sys_status"] == 10
    assert counts["home_position"] == 2
    assert streams.set_interval_us("attitude", -1) and streams.interval_s("attitude") == 0.0
    assert streams.set_interval_us("attitude", 1e3) and streams.interval_s("attitude") == 0.05
    assert streams.set_interval_us("attitude", 0) and streams.interval_s("attitude") == 0.1
    assert not streams.set_interval_us("attitude", -5)
    assert streams.name_of(33) == "global_position_int" and streams.name_of(33.5) is None


# ------------------------------------------------------------------ guidance
@settings(max_examples=50, deadline=None)
@given(
    heading=st.floats(-math.pi, math.pi),
    speed=st.floats(0.15, 0.5),
    drift=st.tuples(st.floats(-0.1, 0.1), st.floats(-0.1, 0.1)),
)
def test_a_crabbed_reference_makes_good_the_path_over_ground(
    heading: float, speed: float, drift: tuple[float, float]
) -> None:
    row = np.array([[0.0, 0.0, heading, speed, 0.0]])
    out = crabbed(row, np.array(drift))[0]
    ground = out[3] * np.array([math.cos(out[2]), math.sin(out[2])]) + np.array(drift)
    np.testing.assert_allclose(
        ground, speed * np.array([math.cos(heading), math.sin(heading)]), atol=1e-12
    )
    assert abs(out[2] - heading) < math.pi / 2  # the short way round, unwrapped near the path


def test_the_track_target_reports_its_reference_point_and_the_cross_track_error() -> None:
    track, guidance = TrackSettings(path="rectangle"), CONTROLLER.guidance
    g = TrackMode(ModeContext(guidance, track, 0.05, 10))
    nav = known_nav_state(
        north_m=0.4, east_m=2.1, yaw_rad=0.3, current_north_m_s=0.02, sway_m_s=0.01
    )
    g.start(10.0, nav)
    target = g.target(23.0, nav)
    assert target is not None
    base = make_scenario("rectangle", guidance.cruise_speed_m_s, guidance.corner_radius_m)
    want = ReferenceTrajectory(base.trajectory.path, base.trajectory.speed_m_s, 10.0)
    drift = nav.drift_m_s()
    assert np.array_equal(target.window, crabbed(want.window(23.0, 0.05, 10), drift))
    now = crabbed(want.at(23.0)[None, :], drift)[0]
    assert np.array_equal(target.now, now)
    assert target.cross_track_m == want.path.nearest(0.4, 2.1).cross_track_m
    dn, de = now[0] - 0.4, now[1] - 2.1
    assert target.distance_m == pytest.approx(math.hypot(dn, de))
    assert target.bearing_rad == pytest.approx(math.atan2(de, dn))


def test_a_row_at_rest_or_slower_than_the_drift_is_left_alone() -> None:
    rows = np.array([[1.0, 2.0, 0.3, 0.0, 0.0], [1.0, 2.0, 0.3, 0.05, 0.0]])
    np.testing.assert_array_equal(crabbed(rows, np.array([0.0, 0.1])), rows)


# ---------------------------------------------------------------- navigation
def _navigator(**io: float) -> Navigator:
    return Navigator(
        CONTROLLER.vehicle.model,
        EkfSettings(),
        DepthFilterSettings(),
        VehicleIoSettings(**io),  # type: ignore[arg-type]
        HomeSettings(fix_count=4),
    )


def _fix(t_s: float, north_m: float, east_m: float) -> FixSample:
    lat, lon = ned_to_geodetic(north_m, east_m, *HOME)
    return FixSample(t_s, lat, lon, 0.02, 3)


def _att(t_s: float) -> AttitudeSample:
    return AttitudeSample(t_s, 0.0, 0.0, 0.0, 0.0)


def test_home_is_fitted_to_the_first_fixes_and_positions_are_about_it() -> None:
    nav = _navigator()
    for k, east in enumerate((0.01, -0.01, -0.01, 0.01)):  # noise with no mean, no trend
        nav.add_fix(_fix(0.1 * k, 0.0, east))
        assert (nav.home is None) == (k < 3)
    assert nav.home is not None
    assert abs(nav.home.lat_deg - HOME[0]) < 1e-9 and abs(nav.home.lon_deg - HOME[1]) < 1e-9
    for k in range(50):
        t = 0.4 + 0.1 * k
        nav.add_attitude(_att(t))
        nav.add_fix(_fix(t, 1.0, 2.0))
    state = nav.nav_state()
    assert abs(state.north_m - 1.0) < 0.05 and abs(state.east_m - 2.0) < 0.05


def test_home_is_where_a_drifting_robot_was_at_its_first_fix() -> None:
    # given 5 s of noisy fixes of a robot the current carries east at 0.05 m/s
    rng = np.random.default_rng(5)
    nav = _navigator()
    nav.home_settings = HomeSettings(fix_count=50)
    for k in range(50):
        t = 0.1 * k
        nav.add_fix(_fix(t, rng.normal(0.0, 0.02), 0.05 * t + rng.normal(0.0, 0.02)))
    # then home is where it was at the first fix, not where it was half-way (12 cm east)
    assert nav.home is not None
    north_m, east_m = geodetic_to_ned(nav.home.lat_deg, nav.home.lon_deg, *HOME)
    assert abs(north_m) < 0.02 and abs(east_m) < 0.02, (north_m, east_m)


def test_home_of_a_still_robot_on_a_noisy_gps_is_the_mean_of_its_fixes() -> None:
    # given 50 fixes of a 1.5 m GPS on a robot that does not move, over 200 seeded runs
    seed = 16
    rng = np.random.default_rng(seed)
    errors = []
    for _ in range(200):
        nav = _navigator()
        nav.home_settings = HomeSettings(fix_count=50)
        fixes = rng.normal(0.0, 1.5, size=(50, 2))
        for k, (north, east) in enumerate(fixes):
            nav.add_fix(_fix(0.2 * k, float(north), float(east)))
        assert nav.home is not None
        errors.append(geodetic_to_ned(nav.home.lat_deg, nav.home.lon_deg, *HOME))
    # then home is as good as the fixes' mean, 1.5 / sqrt(50) = 0.21 m per axis, not the
    # 0.42 m of a fitted line's end: the drift fitted to them is noise, and is dropped
    spread = np.std(np.array(errors), axis=0)
    assert np.all(spread < 0.26), f"seed {seed}: {spread}"


def _seconds_to_converge(nav: Navigator, fix_sigma_m: float, rate_hz: float) -> float | None:
    """Feed a still robot's seeded fixes (with their h_acc) and ATTITUDE for 3 minutes;
    the fix time the estimate first counts as converged, or None."""
    rng = np.random.default_rng(1616)
    for k in range(round(180.0 * rate_hz)):
        t = k / rate_hz
        nav.add_attitude(_att(t))
        north, east = rng.normal(0.0, fix_sigma_m, 2)
        lat, lon = ned_to_geodetic(float(north), float(east), *HOME)
        nav.add_fix(FixSample(t, lat, lon, fix_sigma_m, 3))
        if nav.home is not None and nav.nav_state().converged:
            return t
    return None


@pytest.mark.parametrize(
    ("fix_sigma_m", "rate_hz"), [(0.3, 10.0), (1.5, 5.0), (3.0, 5.0)], ids=["0.3m", "1.5m", "3m"]
)
def test_convergence_follows_the_fixes_own_accuracy(fix_sigma_m: float, rate_hz: float) -> None:
    # a still robot converges within 5 s of its home being set, whatever its fixes' sigma
    nav = _navigator()
    nav.home_settings = HomeSettings(fix_count=50)
    converged_at = _seconds_to_converge(nav, fix_sigma_m, rate_hz)
    assert converged_at is not None and converged_at < 50 / rate_hz + 5.0, converged_at


def test_a_surface_gps_never_converged_on_the_first_versions_fixed_limit() -> None:
    # 0.1 m whatever the fix: a 1.5 m GPS never got there, and the robot never armed
    old = _navigator()
    old.home_settings = HomeSettings(fix_count=50)
    old.reconfigure_ekf(dataclasses.replace(EkfSettings(), converged_fix_ratio=0.0))
    assert _seconds_to_converge(old, 1.5, 5.0) is None


def test_one_wild_fix_is_rejected_but_a_position_that_stays_wrong_resets_the_estimate() -> None:
    nav = _navigator(fix_reset_count=5)
    t = 0.0
    for _ in range(60):
        t += 0.1
        nav.add_attitude(_att(t))
        nav.add_fix(_fix(t, 0.0, 0.0))
    t += 0.1
    nav.add_fix(_fix(t, 10.0, 0.0))  # one 10 m jump: gated
    assert abs(nav.nav_state().north_m) < 0.05
    assert nav.counters.position_resets == 0
    for _ in range(5):  # the fixes stay there: the estimate, not the fixes, is wrong
        t += 0.1
        nav.add_attitude(_att(t))
        nav.add_fix(_fix(t, 10.0, 0.0))
    assert nav.counters.position_resets == 1
    assert abs(nav.nav_state().north_m - 10.0) < 0.05


def test_a_heading_that_stays_outside_the_gate_restarts_from_the_sensor() -> None:
    # given a settled heading estimate of 0 rad
    nav = _navigator(turn_reset_count=10)
    t = 0.0
    for _ in range(100):
        t += 0.02
        nav.add_attitude(AttitudeSample(t, 0.0, 0.0, 0.0, 0.0))
    # when the AHRS reports 1.5 rad (the robot turned while the model said it did not)
    for k in range(9):
        t += 0.02
        nav.add_attitude(AttitudeSample(t, 0.0, 0.0, 1.5, 0.0))
        # then the first readings are gated out as outliers
        assert abs(nav.nav_state().yaw_rad) < 0.05, k
    assert nav.counters.heading_resets == 0
    t += 0.02
    nav.add_attitude(AttitudeSample(t, 0.0, 0.0, 1.5, 0.0))
    # and once they have stayed there, the heading restarts from the sensor
    assert nav.counters.heading_resets == 1
    assert abs(nav.nav_state().yaw_rad - 1.5) < 1e-9
    for _ in range(20):  # and is fused normally again
        t += 0.02
        nav.add_attitude(AttitudeSample(t, 0.0, 0.0, 1.5, 0.0))
    assert abs(nav.nav_state().yaw_rad - 1.5) < 0.01
    assert nav.counters.heading_resets == 1


def test_samples_out_of_order_or_from_before_a_reboot_are_handled() -> None:
    nav = _navigator(late_sample_s=0.1)
    nav.add_attitude(_att(5.0))
    nav.add_attitude(_att(4.95))  # a slower stream, a little late: fused
    nav.add_attitude(_att(4.5))  # too old: dropped
    assert nav.counters.late_dropped == 1
    nav.add_attitude(_att(0.5))  # the board rebooted
    assert nav.counters.reboots == 1 and nav.t_s == 0.5


# ------------------------------------------------------------- control chain
@settings(max_examples=40, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    offset=st.floats(-50.0, 50.0),
    surge=st.floats(-1.0, 1.0),
    sway=st.floats(-0.5, 0.5),
    with_sway=st.booleans(),
)
def test_pulses_always_stay_inside_the_pwm_range(
    yaw: float, offset: float, surge: float, sway: float, with_sway: bool
) -> None:
    chain = ControlChain(
        CONTROLLER.vehicle, CONTROLLER.mpc, CONTROLLER.adaptive, SwayModel() if with_sway else None
    )
    window = np.tile([offset, -offset, 0.0, 0.2, 0.0], (CONTROLLER.mpc.prediction_horizon, 1))
    pwm = CONTROLLER.vehicle.pwm
    jets = CONTROLLER.vehicle.thrusters
    limits = ([j.max_forward_n for j in jets], [j.max_reverse_n for j in jets])
    nav = known_nav_state(
        yaw_rad=yaw,
        surge_m_s=surge,
        sway_m_s=sway,
        current_north_m_s=0.05,
        current_east_m_s=-0.05,
    )
    for _ in range(3):
        cmd = chain.step(control_input(nav), window)
        assert all(pwm.min_us <= p <= pwm.max_us for p in cmd.pulses_us)
        # and the wrench it reports is exactly what the PWM map gives for those pulses
        thrust = pwm.pwm_to_thrust(cmd.pulses_us, *limits, [j.reversed for j in jets])
        assert np.array_equal(cmd.tau_applied, chain.allocator.L @ thrust)
    neutral = chain.neutral()
    assert neutral.pulses_us == (pwm.neutral_us,) * 4
    assert not np.any(neutral.tau_applied)


@pytest.mark.parametrize(
    ("seed", "reversed_jets"), [(1460, ()), (1461, (1, 2)), (1462, (0, 1, 2, 3))]
)
def test_the_chains_float_path_gives_the_reference_pulses_and_wrench(
    seed: int, reversed_jets: tuple[int, ...]
) -> None:
    # given the shipped vehicle (some jets wired reversed) and one real MPC step
    vehicle = CONTROLLER.vehicle
    jets = tuple(
        dataclasses.replace(j, reversed=i in reversed_jets) for i, j in enumerate(vehicle.thrusters)
    )
    vehicle = dataclasses.replace(vehicle, thrusters=jets)
    chain = ControlChain(vehicle, CONTROLLER.mpc, CONTROLLER.adaptive)
    window = np.tile([1.0, -1.0, 0.0, 0.2, 0.0], (CONTROLLER.mpc.prediction_horizon, 1))
    result = chain.step(control_input(known_nav_state(surge_m_s=0.1)), window).mpc
    assert result is not None
    # when its wrench is replaced by 1500 seeded ones: producible, saturating on either
    # axis or both, huge, tiny and non-finite
    rng = np.random.default_rng(seed)
    taus = rng.uniform([-6.0, -0.6], [6.0, 0.6], size=(1500, 2))
    taus[::5] *= 1e-11
    taus[1::7] = rng.uniform([-1e6, -1e6], [1e6, 1e6], size=taus[1::7].shape)
    taus[2::11, int(rng.integers(2))] = np.nan
    taus[3::13] = [[np.inf, -np.inf]]
    for k, tau in enumerate(taus):
        step = dataclasses.replace(result, tau=tau)
        fast, ref = chain.command(step), chain.reference_command(step)
        where = f"seed {seed}, wrench {k}: tau = {tau.tolist()!r}"
        # then the pulses are the same integers and the applied wrench the same floats
        assert fast.pulses_us == ref.pulses_us, where
        assert all(type(p) is int for p in fast.pulses_us), where
        assert np.array_equal(fast.tau_applied, ref.tau_applied), where
        assert fast.tau_command is tau and fast.mpc is step


def test_the_mpc_prediction_carries_the_robot_with_the_current() -> None:
    mpc = IncrementalMpc(CONTROLLER.vehicle.model, CONTROLLER.mpc)
    x = np.array([1.0, 2.0, 0.4, 0.2, 0.05])
    tau = np.array([1.0, 0.01])
    still, theta = mpc.prediction(x, tau)
    drift, theta_d = mpc.prediction(x, tau, np.array([0.1, -0.05]))
    steps = np.arange(1, CONTROLLER.mpc.prediction_horizon + 1) * CONTROLLER.mpc.dt_s
    np.testing.assert_allclose(drift[:, 0] - still[:, 0], 0.1 * steps, atol=1e-12)
    np.testing.assert_allclose(drift[:, 1] - still[:, 1], -0.05 * steps, atol=1e-12)
    np.testing.assert_array_equal(drift[:, 2:], still[:, 2:])
    np.testing.assert_array_equal(theta, theta_d)
    with pytest.raises(ValueError, match="current_m_s"):
        mpc.step(x, np.tile(x, (CONTROLLER.mpc.prediction_horizon, 1)), current_m_s=np.zeros(3))


# ------------------------------------------------------------- autopilot.toml
def _autopilot_file(tmp_path: Path, mpc_table: str) -> Path:
    text = (config_dir() / "autopilot.toml").read_text(encoding="utf-8")
    text = text.replace('controller = "asr.toml"', f'controller = "{config_dir() / "asr.toml"}"')
    head, rest = text.split("[mpc]", 1)
    rest = rest.split("\n[", 1)[1]  # drop the shipped [mpc] table
    path = tmp_path / "autopilot.toml"
    path.write_text(f"{head}[mpc]\n{mpc_table}\n[{rest}", encoding="utf-8")
    return path


def test_the_shipped_autopilot_flies_a_sway_aware_long_horizon_mpc() -> None:
    cfg = load_autopilot(config_dir() / "autopilot.toml")
    preset = load_controller(preset_path("asr"))
    assert cfg.controller.mpc.linearisation == "plan"
    assert cfg.controller.mpc.prediction_horizon > preset.mpc.prediction_horizon
    # the keys the [mpc] table does not name are the preset's
    assert cfg.controller.mpc.r_weights == preset.mpc.r_weights
    assert cfg.ekf.sway_model() is not None


def test_the_mpc_table_of_the_autopilot_file_is_checked_like_the_preset(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        load_autopilot(_autopilot_file(tmp_path, "prediction_horizon = 0"))
    assert "autopilot.toml" in str(err.value) and "mpc.prediction_horizon" in str(err.value)
    with pytest.raises(ConfigError) as err:
        load_autopilot(_autopilot_file(tmp_path, "tau_max = [30.0, 5.0]"))
    assert "mpc.tau_min/tau_max" in str(err.value) and "cannot produce" in str(err.value)
    with pytest.raises(ConfigError) as err:
        load_autopilot(_autopilot_file(tmp_path, "horizon = 3"))
    assert "mpc.horizon" in str(err.value) and "unknown key" in str(err.value)
    ok = load_autopilot(_autopilot_file(tmp_path, "prediction_horizon = 20"))
    assert ok.controller.mpc.prediction_horizon == 20
    assert ok.controller.mpc.linearisation == "state"  # the preset's, no longer replaced


def test_the_sensor_profile_sets_the_estimators_noise_and_the_file_still_wins(
    tmp_path: Path,
) -> None:
    path = tmp_path / "autopilot.toml"
    path.write_text('sensors = "gps"\n', encoding="utf-8")
    gps = load_autopilot(path)
    assert gps.sensors is not None and gps.sensors.fix_sigma_m == 1.5
    assert gps.ekf.position_sigma_m == 1.5
    assert gps.depth.pressure_sigma_pa == gps.sensors.pressure_noise_pa
    path.write_text('sensors = "gps"\n[depth]\npressure_sigma_pa = 50.0\n', encoding="utf-8")
    assert load_autopilot(path).depth.pressure_sigma_pa == 50.0
    # a profile beside the file is found first (as /etc/asr-autopilot/sensors/ is)
    (tmp_path / "sensors").mkdir()
    (tmp_path / "sensors" / "board.toml").write_text("pressure_noise_pa = 0.0\n")
    path.write_text('sensors = "board"\n', encoding="utf-8")
    assert load_autopilot(path).depth.pressure_sigma_pa == 1.0  # a floor: never perfect
    assert load_autopilot(config_dir() / "autopilot.toml").ekf.position_sigma_m == 0.02


@pytest.mark.parametrize(
    ("value", "problem"), [('"sea"', "no sensor profile 'sea'"), ("3", "want a sensor profile")]
)
def test_a_bad_sensor_profile_names_the_file_and_key(
    tmp_path: Path, value: str, problem: str
) -> None:
    path = tmp_path / "autopilot.toml"
    path.write_text(f"sensors = {value}\n", encoding="utf-8")
    with pytest.raises(ConfigError) as err:
        load_autopilot(path)
    assert (err.value.file, err.value.key) == (str(path), "sensors")
    assert problem in str(err.value)


# ------------------------------------------------------------- stream requests
def test_streams_missing_or_off_their_rate_are_asked_for_again() -> None:
    req = StreamRequests({"ATTITUDE": 25.0, "SCALED_IMU": 50.0, "SYS_STATUS": 0.0}, period_s=2.0)
    # nothing heard yet: ask for all that are wanted at all
    assert req.due(0.0) == [("ATTITUDE", 25.0), ("SCALED_IMU", 50.0)]
    assert req.due(1.0) == []  # not again within the period
    t = 0.0
    while t < 10.0:  # the board sends both at 50 Hz whatever we asked
        t = round(t + 0.02, 6)
        req.heard("ATTITUDE", t)
        req.heard("SCALED_IMU", t)
        if t in (3.0, 5.0, 7.0, 9.0):
            due = req.due(t)
            # ATTITUDE at twice its rate is asked for again, every other period;
            # SCALED_IMU at its rate never
            assert due == ([("ATTITUDE", 25.0)] if t in (5.0, 9.0) else []), (t, due)
    assert req.rate_hz("ATTITUDE", 10.0) == pytest.approx(50.0, rel=0.02)
    # a stream that stops is asked for again after a period
    assert req.due(12.5) == [("ATTITUDE", 25.0), ("SCALED_IMU", 50.0)]
