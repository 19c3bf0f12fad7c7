"""Tests of sitl.plant: the simulated robot's physics against closed-form answers.

Given a plant built from the shipped ``config/sitl.toml`` with some settings changed,
when it is stepped with constant pulses, then its steady states, time constants and
drifts are those the equations in sitl/plant.py's docstring give in closed form.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.errors import ConfigError, DimensionError, SettingError
from asr_autopilot.sim.offline import PlantMismatch
from asr_autopilot.vehicle.model import ModelParams
from sitl.plant import Plant, PlantState
from sitl.settings import (
    BatterySettings,
    OverrideSettings,
    PhysicsSettings,
    PlantSettings,
    SitlConfig,
    load_sitl,
    with_battery_cells,
)

# A RuntimeWarning (overflow, NaN arithmetic) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

CONFIG = Path(__file__).resolve().parents[2] / "config"
SITL = load_sitl(CONFIG / "sitl.toml")

NEUTRAL = (1500, 1500, 1500, 1500)


def _config(rate_hz: int = 200, symmetric_jets: bool = False, **plant: Any) -> SitlConfig:
    """The shipped SITL config with an ideal plant and ``plant`` settings replaced.

    ``symmetric_jets`` gives every jet as much reverse as forward thrust, so pulses
    symmetric about neutral give thrusts of equal magnitude.
    """
    vehicle = SITL.vehicle
    if symmetric_jets:
        jets = tuple(
            dataclasses.replace(t, max_reverse_n=t.max_forward_n) for t in vehicle.thrusters
        )
        vehicle = dataclasses.replace(vehicle, thrusters=jets)
    return dataclasses.replace(
        SITL,
        vehicle=vehicle,
        # the class defaults: no plant/controller mismatch, so closed forms apply
        plant=dataclasses.replace(PlantSettings(), **plant),
        physics=dataclasses.replace(SITL.physics, rate_hz=rate_hz),
    )


def _run(plant: Plant, pwm_us: tuple[int, ...], duration_s: float) -> PlantState:
    for _ in range(round(duration_s * plant.config.physics.rate_hz)):
        plant.step(pwm_us)
    return plant.state


def _terminal(force: float, lin: float, quad: float) -> float:
    """The speed s with lin s + quad s|s| = force."""
    mag = abs(force)
    speed = (
        mag / lin if quad == 0.0 else (-lin + math.sqrt(lin * lin + 4.0 * quad * mag)) / (2 * quad)
    )
    return math.copysign(speed, force)


def _jet_thrust(config: SitlConfig, pwm_us: int) -> float:
    """Thrust of jet 0 at ``pwm_us`` from the shared PWM map, reverse factor applied."""
    jet = config.vehicle.thrusters[0]
    thrust = float(
        config.vehicle.pwm.pwm_to_thrust(
            pwm_us, jet.max_forward_n, jet.max_reverse_n, jet.reversed
        )[0]
    )
    return thrust * config.plant.reverse_thrust_factor if thrust < 0.0 else thrust


# ---------------------------------------------------------------- surge and yaw


@settings(derandomize=True, max_examples=8, deadline=None)
@given(
    pwm=st.integers(1600, 1900),
    damping_factor=st.floats(0.5, 3.0),
    mass_factor=st.floats(0.5, 2.0),
)
def test_terminal_surge_speed_matches_the_closed_form(
    pwm: int, damping_factor: float, mass_factor: float
) -> None:
    # given equal pulses on all four jets: F_u = 4 T, no yaw moment, no side force
    config = _config(damping_factor=damping_factor, mass_factor=mass_factor)
    model = config.vehicle.model
    force = 4.0 * _jet_thrust(config, pwm)
    # when the robot has run long enough to settle
    state = _run(Plant(config), (pwm,) * 4, 40.0)
    # then d11 u + X_u u|u| = F_u with the plant's damping factor
    want = _terminal(
        force,
        model.damping_surge_lin_n_s_m * damping_factor,
        model.damping_surge_quad_n_s2_m2 * damping_factor,
    )
    assert abs(state.surge_m_s - want) < 0.005 * want, f"want u = {want}, got {state.surge_m_s}"
    assert state.sway_m_s == 0.0
    assert state.yaw_rate_rad_s == 0.0
    assert state.east_m == 0.0


def _steps_to_fraction(
    plant: Plant, pwm_us: tuple[int, ...], target: float, fraction: float
) -> int:
    """Steps until the surge speed first reaches ``fraction`` of ``target``."""
    for k in range(1, 100_000):
        plant.step(pwm_us)
        if plant.state.surge_m_s >= fraction * target:
            return k
    raise AssertionError(f"surge speed never reached {fraction} of {target}")


def test_doubling_the_mass_doubles_the_surge_time_constant() -> None:
    # given no thruster lag, M_u u' = F - D(u) u: doubling M_u stretches time by two
    pwm = (1800,) * 4
    light, heavy = _config(thruster_lag_s=0.0), _config(thruster_lag_s=0.0, mass_factor=2.0)
    model = SITL.vehicle.model
    u_end = _terminal(
        4.0 * _jet_thrust(light, 1800),
        model.damping_surge_lin_n_s_m,
        model.damping_surge_quad_n_s2_m2,
    )
    # when each accelerates from rest to 63.2 % of the terminal speed
    frac = 1.0 - math.exp(-1.0)
    k_light = _steps_to_fraction(Plant(light), pwm, u_end, frac)
    k_heavy = _steps_to_fraction(Plant(heavy), pwm, u_end, frac)
    # then the heavy one takes twice as long, to the step
    assert abs(k_heavy - 2 * k_light) <= 2, f"want {2 * k_light} steps, got {k_heavy}"


def test_a_pure_yaw_command_turns_in_place_at_the_closed_form_rate() -> None:
    # given port jets forward and starboard jets reverse with equal magnitude
    config = _config(symmetric_jets=True, damping_factor=1.3, inertia_factor=1.5)
    thrust = _jet_thrust(config, 1800)
    assert _jet_thrust(config, 1200) == pytest.approx(-thrust, rel=1e-12)
    plant = Plant(config)
    # when it runs for 10 s
    state = _run(plant, (1800, 1800, 1200, 1200), 10.0)
    # then it has not moved and turns at d22 r + N_r r|r| = F_r
    drift = math.hypot(state.north_m, state.east_m)
    assert drift < 0.01, f"want < 1 cm of drift, got {drift} m"
    f_u, f_r = plant.wrench()
    assert f_u == pytest.approx(0.0, abs=1e-12)
    assert f_r == pytest.approx(4 * 0.1 * thrust, rel=1e-9)  # four jets at 0.1 m arms
    model = config.vehicle.model
    want = _terminal(f_r, model.damping_yaw_lin_n_m_s * 1.3, model.damping_yaw_quad_n_m_s2 * 1.3)
    assert abs(state.yaw_rate_rad_s - want) < 0.005 * want, (
        f"want r = {want}, got {state.yaw_rate_rad_s}"
    )
    assert state.heading_rad > 0.0  # port pushing forward turns clockwise (to starboard)


# ---------------------------------------------------------------- the jets


@pytest.mark.parametrize("lag_s", [0.02, 0.08, 0.3])
def test_thrust_reaches_63_percent_of_a_step_in_one_lag_time_constant(lag_s: float) -> None:
    # given a plant at rest with a thruster lag
    config = _config(thruster_lag_s=lag_s)
    plant = Plant(config)
    target = _jet_thrust(config, 1900)
    # when all jets step to full forward
    k = 0
    while plant.state.thrust_n[0] < (1.0 - math.exp(-1.0)) * target:
        plant.step((1900,) * 4)
        k += 1
    # then 63.2 % is reached after lag_s, to within one physics step
    dt = 1.0 / config.physics.rate_hz
    assert abs(k * dt - lag_s) <= dt + 1e-12, f"want {lag_s} s, got {k * dt} s"
    assert all(t == plant.state.thrust_n[0] for t in plant.state.thrust_n)


def test_without_lag_thrust_follows_the_pulse_in_one_step() -> None:
    config = _config(thruster_lag_s=0.0)
    plant = Plant(config)
    plant.step((1900, 1100, 1500, 1700))
    want = tuple(_jet_thrust(config, p) for p in (1900, 1100, 1500, 1700))
    assert plant.state.thrust_n == pytest.approx(want, rel=1e-12)
    assert plant.pwm_us == (1900, 1100, 1500, 1700)


def test_reverse_thrust_factor_halves_reverse_thrust_only() -> None:
    # given the same pulses on a plant with full and with half reverse thrust
    pwm = (1100, 1100, 1900, 1900)
    full = Plant(_config(thruster_lag_s=0.0))
    half = Plant(_config(thruster_lag_s=0.0, reverse_thrust_factor=0.5))
    # when one step is taken
    full.step(pwm)
    half.step(pwm)
    # then reverse jets push half as hard and forward jets as hard as before
    rev = SITL.vehicle.thrusters[0].max_reverse_n
    fwd = SITL.vehicle.thrusters[2].max_forward_n
    assert full.state.thrust_n == pytest.approx((-rev, -rev, fwd, fwd), rel=1e-12)
    assert half.state.thrust_n == pytest.approx((-rev / 2, -rev / 2, fwd, fwd), rel=1e-12)
    assert half.total_abs_thrust_n() == pytest.approx(rev + 2 * fwd, rel=1e-12)


def test_pulses_beyond_the_pwm_range_act_as_its_ends() -> None:
    plant = Plant(_config(thruster_lag_s=0.0))
    plant.step((2500, 500, 1500, 1500))
    rev = SITL.vehicle.thrusters[0].max_reverse_n
    assert plant.state.thrust_n == pytest.approx((1.0, -rev, 0.0, 0.0), rel=1e-12)


def test_a_wrong_number_of_pulses_is_refused() -> None:
    with pytest.raises(DimensionError, match="want 4 pulse widths, got 3"):
        Plant(SITL).step((1500, 1500, 1500))


# ---------------------------------------------------------------- current, sway, heave


def test_a_current_drifts_the_robot_without_moving_it_through_the_water() -> None:
    # given a 0.1 m/s current to the north and no thrust
    plant = Plant(_config(current_north_m_s=0.1))
    # when 10 s pass
    state = _run(plant, NEUTRAL, 10.0)
    # then the robot is 1 m north, and still in the water around it
    assert state.north_m == pytest.approx(1.0, abs=1e-9)
    assert state.east_m == pytest.approx(0.0, abs=1e-12)
    assert (state.surge_m_s, state.sway_m_s, state.yaw_rate_rad_s) == (0.0, 0.0, 0.0)
    assert state.velocity_north_m_s == pytest.approx(0.1, abs=1e-12)


TURNING = (1900, 1900, 1700, 1700)  # port harder: forward and turning to starboard


def test_sway_coupling_makes_a_turning_robot_slip_outwards() -> None:
    # given a robot moving forward and turning to starboard, with the Coriolis coupling
    plant = Plant(_config(sway_coupling=1.0))
    # when it has settled into the turn
    s = _run(plant, TURNING, 20.0)
    # then it slips to port (out of the turn): M_v v' = -M_u u r pushes v < 0 for u, r > 0
    assert s.surge_m_s > 0.0
    assert s.yaw_rate_rad_s > 0.0
    assert s.sway_m_s < -1e-3, f"want a clear port slip, got v = {s.sway_m_s}"
    # and in the steady turn the sway damping balances the Coriolis force
    p = plant.config.plant
    damping = (
        p.sway_damping_lin_n_s_m + p.sway_damping_quad_n_s2_m2 * abs(s.sway_m_s)
    ) * s.sway_m_s
    coriolis = -SITL.vehicle.model.mass_surge_kg * s.surge_m_s * s.yaw_rate_rad_s
    assert damping == pytest.approx(coriolis, rel=1e-3)


def test_without_sway_coupling_there_is_exactly_no_sway() -> None:
    s = _run(Plant(_config(sway_coupling=0.0)), TURNING, 20.0)
    assert s.yaw_rate_rad_s > 0.0
    assert s.sway_m_s == 0.0


def test_neutral_buoyancy_keeps_the_depth() -> None:
    s = _run(Plant(_config(buoyancy_n=0.0, initial_depth_m=0.5)), TURNING, 10.0)
    assert s.depth_m == 0.5
    assert s.heave_m_s == 0.0


def test_positive_buoyancy_rises_to_the_surface_and_stops_there() -> None:
    # given a buoyant robot at 0.5 m
    plant = Plant(_config(buoyancy_n=2.0, initial_depth_m=0.5))
    depths = []
    # when it floats for 20 s
    for _ in range(20 * 200):
        plant.step(NEUTRAL)
        depths.append(plant.state.depth_m)
    # then it rose monotonically and sits at the surface, not above it
    assert all(b <= a for a, b in itertools.pairwise(depths))
    assert min(depths) == 0.0
    assert depths[-1] == 0.0
    assert plant.state.heave_m_s >= 0.0
    assert plant.accel_body_mps2()[2] == 0.0


def test_negative_buoyancy_sinks_at_the_closed_form_heave_speed() -> None:
    config = _config(buoyancy_n=-1.5)
    s = _run(Plant(config), NEUTRAL, 20.0)
    p = config.plant
    want = _terminal(1.5, p.heave_damping_lin_n_s_m, p.heave_damping_quad_n_s2_m2)
    assert s.heave_m_s == pytest.approx(want, rel=1e-4)
    assert s.depth_m > 0.5


# ---------------------------------------------------------------- integration


def test_rk4_at_200_hz_agrees_with_1000_hz() -> None:
    # given the same manoeuvre (lag, sway, heave, current, a reversal) at two rates
    extra: dict[str, Any] = {
        "sway_coupling": 1.0,
        "buoyancy_n": -0.3,
        "current_north_m_s": 0.05,
        "current_east_m_s": -0.03,
        "initial_heading_rad": 0.4,
    }
    ends = []
    for rate in (200, 1000):
        plant = Plant(_config(rate_hz=rate, **extra))
        _run(plant, (1900, 1850, 1700, 1650), 5.0)
        ends.append(_run(plant, (1300, 1300, 1800, 1800), 5.0))
        assert plant.t_s == pytest.approx(10.0, abs=1e-12)
    coarse, fine = ends
    # then after 10 s the positions agree to a micrometre
    for name in ("north_m", "east_m", "depth_m"):
        gap = abs(getattr(coarse, name) - getattr(fine, name))
        assert gap < 1e-6, f"{name}: want < 1e-6 m between 200 and 1000 Hz, got {gap}"
    assert coarse.heading_rad == pytest.approx(fine.heading_rad, abs=1e-6)


def test_body_acceleration_in_a_steady_turn_is_centripetal() -> None:
    plant = Plant(_config())
    assert plant.accel_body_mps2() == (0.0, 0.0, 0.0)
    s = _run(plant, TURNING, 30.0)
    a_x, a_y, a_z = plant.accel_body_mps2()
    assert a_x == pytest.approx(0.0, abs=1e-9)
    assert a_y == pytest.approx(s.surge_m_s * s.yaw_rate_rad_s, rel=1e-9)
    assert a_z == 0.0


def test_the_initial_pose_comes_from_the_settings() -> None:
    plant = Plant(_config(initial_north_m=3.0, initial_east_m=-2.0, initial_heading_rad=1.0))
    s = plant.state
    assert (s.north_m, s.east_m, s.heading_rad, s.depth_m) == (3.0, -2.0, 1.0, 0.2)
    assert plant.t_s == 0.0
    assert plant.pwm_us == NEUTRAL
    assert plant.wrench() == (0.0, 0.0)


def test_the_truth_row_has_one_value_per_column() -> None:
    plant = Plant(SITL)
    _run(plant, TURNING, 1.0)
    row = plant.truth_row()
    names = [name for name, _unit in plant.truth_columns]
    assert len(row) == len(plant.truth_columns)
    assert len(set(names)) == len(names)
    assert all(unit for _name, unit in plant.truth_columns)
    values = dict(zip(names, row, strict=True))
    s = plant.state
    assert values["t_s"] == pytest.approx(1.0)
    for name in (
        "north_m",
        "east_m",
        "depth_m",
        "heading_rad",
        "surge_m_s",
        "sway_m_s",
        "heave_m_s",
        "yaw_rate_rad_s",
    ):
        assert values[name] == getattr(s, name), name
    for jet, thrust, pwm in zip(SITL.vehicle.thrusters, s.thrust_n, TURNING, strict=True):
        assert values[f"thrust_{jet.name}_n"] == thrust
        assert values[f"pwm_{jet.name}_us"] == pwm


def test_step_cost() -> None:
    # measured and printed (run with -s to see it), not asserted: machines differ
    plant = Plant(SITL)
    pulses = [(1900, 1850, 1700, 1650), (1300, 1300, 1800, 1800)]
    n = 20_000
    start = time.perf_counter()
    for k in range(n):
        plant.step(pulses[(k // 10) % 2])  # a new command every 10 steps (20 Hz)
    cost_us = (time.perf_counter() - start) / n * 1e6
    print(f"\nPlant.step: {cost_us:.2f} us per physics step")
    assert math.isfinite(plant.state.north_m)


# ---------------------------------------------------------------- config/sitl.toml

SITL_TOML = (CONFIG / "sitl.toml").read_text(encoding="utf-8")
VEHICLE_TOML = (CONFIG / "vehicle.toml").read_text(encoding="utf-8")


def _sitl_file(tmp_path: Path, text: str) -> Path:
    (tmp_path / "vehicle.toml").write_text(VEHICLE_TOML, encoding="utf-8")
    path = tmp_path / "sitl.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _edit(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, f"want exactly one {old!r} in the template"
    return text.replace(old, new)


def test_the_shipped_sitl_file_loads_with_its_documented_values() -> None:
    assert SITL.source == str(CONFIG / "sitl.toml")
    # the preset's neighbour comes by the search order (the presets, through the
    # package's presets link): the same file
    assert Path(SITL.vehicle.source).resolve() == (CONFIG / "vehicle.toml").resolve()
    # the shipped file switches the mismatch on; everything else is the defaults
    assert SITL.plant == PlantSettings(
        mass_factor=1.1,
        inertia_factor=1.15,
        damping_factor=0.9,
        reverse_thrust_factor=0.85,
        sway_coupling=1.0,
    )
    assert SITL.physics == PhysicsSettings(rate_hz=200)
    assert SITL.override == OverrideSettings(
        timeout_s=1.0, plausible_min_us=800, plausible_max_us=2200
    )
    assert SITL.battery == BatterySettings()
    assert SITL.plant.thruster_lag_s == 0.08 and SITL.plant.initial_depth_m == 0.2


def test_an_empty_sitl_file_takes_every_default(tmp_path: Path) -> None:
    config = load_sitl(_sitl_file(tmp_path, ""))
    assert config.plant == PlantSettings()
    assert config.vehicle.source == str(tmp_path / "vehicle.toml")


@pytest.mark.parametrize("cls", [PlantSettings, PhysicsSettings, OverrideSettings, BatterySettings])
def test_every_sitl_setting_has_a_unit_and_a_meaning(cls: type) -> None:
    for field in dataclasses.fields(cls):
        assert field.metadata.get("unit"), f"{cls.__name__}.{field.name}: want a unit"
        assert field.metadata.get("doc"), f"{cls.__name__}.{field.name}: want a doc line"


@pytest.mark.parametrize(
    ("old", "new", "key", "want"),
    [
        (
            'vehicle = "vehicle.toml"',
            'vehicle = "vehicle.toml"\nverbose = true',
            "verbose",
            "unknown key; known keys are battery, lockstep, override, physics, plant, vehicle",
        ),
        ("[physics]", "[wind]\nspeed_m_s = 1.0\n\n[physics]", "wind", "unknown key"),
        ("mass_factor = 1.1", "mass_factr = 1.0", "plant.mass_factr", "unknown key"),
        (
            "mass_factor = 1.1",
            "mass_factor = 0.0",
            "plant.mass_factor",
            "0.0 is out of range; allowed (0, 10]",
        ),
        (
            "reverse_thrust_factor = 0.85",
            "reverse_thrust_factor = 1.5",
            "plant.reverse_thrust_factor",
            "allowed [0, 1]",
        ),
        ("sway_coupling = 1.0", "sway_coupling = 2.5", "plant.sway_coupling", "allowed [0, 2]"),
        ("rate_hz = 200", "rate_hz = 50", "physics.rate_hz", "allowed [100, 2000] Hz"),
        (
            "rate_hz = 200",
            "rate_hz = 200.5",
            "physics.rate_hz",
            "want an integer in [100, 2000] Hz",
        ),
        (
            "buoyancy_n = 0.0",
            'buoyancy_n = "none"',
            "plant.buoyancy_n",
            "want a number in [-100, 100] N",
        ),
        ("timeout_s = 1.0", "timeout_s = true", "override.timeout_s", "want a number in (0, 60] s"),
        ("timeout_s = 1.0", "timeout_s = 0.0", "override.timeout_s", "allowed (0, 60] s"),
        (
            "plausible_min_us = 800",
            "plausible_min_us = 1600",
            "override.plausible_min_us",
            "allowed [0, 1500] us",
        ),
        (
            "empty_cell_voltage_v = 3.3",
            "empty_cell_voltage_v = 4.3",
            "battery.empty_cell_voltage_v",
            "want empty_cell_voltage_v < full_cell_voltage_v",
        ),
        ("capacity_ah = 5.0", "capacity_ah = -5.0", "battery.capacity_ah", "allowed (0, 1000] A h"),
        ('vehicle = "vehicle.toml"', "vehicle = 3", "vehicle", "want a file name"),
        (
            'vehicle = "vehicle.toml"',
            'vehicle = "robot.toml"',
            "vehicle",
            "robot.toml not found; looked in",
        ),
    ],
)
def test_a_bad_sitl_value_names_the_file_the_key_and_the_range(
    tmp_path: Path, old: str, new: str, key: str, want: str
) -> None:
    path = _sitl_file(tmp_path, _edit(SITL_TOML, old, new))
    with pytest.raises(ConfigError) as info:
        load_sitl(path)
    err = info.value
    assert (err.file, err.key) == (str(path), key)
    assert str(err).startswith(f"{path}: {key}: ")
    assert want in str(err), f"want {want!r} in {err}"


def test_settings_that_contradict_each_other_are_refused() -> None:
    with pytest.raises(SettingError, match="plausible_min_us < plausible_max_us"):
        OverrideSettings(plausible_min_us=1500, plausible_max_us=1500)
    with pytest.raises(SettingError, match="empty_cell_voltage_v < full_cell_voltage_v"):
        BatterySettings(full_cell_voltage_v=3.7, empty_cell_voltage_v=3.7)


def test_a_missing_sitl_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load_sitl(tmp_path / "nope.toml")


def test_the_mass_mismatch_keeps_the_sphere_free_of_a_munk_moment() -> None:
    # given the shipped mass mismatch, a robot driven ahead and turned, with and without
    # the Coriolis coupling that makes it slip sideways
    def yaw_rates(coupling: float) -> list[float]:
        plant = Plant(_config(mass_factor=1.1, sway_coupling=coupling))
        rates = []
        for k in range(600):
            plant.step((1750, 1750, 1650, 1650) if k < 300 else (1500,) * 4)
            rates.append(plant.state.yaw_rate_rad_s)
        assert coupling == 0.0 or abs(plant.state.sway_m_s) > 0.01  # it really slipped
        return rates

    # then the yaw rate is the same: for a sphere (M_u = M_v) the Coriolis terms put
    # no moment on it, however wrong the mass is
    with_slip, without = yaw_rates(1.0), yaw_rates(0.0)
    assert max(abs(a - b) for a, b in zip(with_slip, without, strict=True)) < 1e-12


@pytest.mark.parametrize(("cells", "full_v", "empty_v"), [(3, 12.6, 9.9), (4, 16.8, 13.2)])
def test_the_sitl_simulates_a_3s_or_a_4s_pack(cells: int, full_v: float, empty_v: float) -> None:
    battery = with_battery_cells(SITL, cells).battery
    assert battery.full_voltage_v == pytest.approx(full_v)
    assert battery.empty_voltage_v == pytest.approx(empty_v)
    assert SITL.battery.cells == 4  # the shipped pack


def test_a_cell_count_out_of_range_names_the_option() -> None:
    with pytest.raises(ConfigError) as info:
        with_battery_cells(SITL, 0)
    assert (info.value.file, info.value.key) == ("--battery-cells", "battery.cells")


def test_the_sitl_and_asr_sim_apply_the_mismatch_factors_alike() -> None:
    """One function applies the factors: asr-sitl's [plant] and asr-sim's mismatch give
    the same surge-yaw model, each term scaled by its own factor."""
    model = ModelParams()
    plant = PlantSettings(mass_factor=1.1, inertia_factor=1.15, damping_factor=0.9)
    sim = PlantMismatch(mass_factor=1.1, inertia_factor=1.15, damping_factor=0.9)
    got = plant.plant_model(model)
    assert got == sim.plant_model(model)
    assert got.mass_surge_kg == model.mass_surge_kg * 1.1
    assert got.inertia_yaw_kg_m2 == model.inertia_yaw_kg_m2 * 1.15
    assert got.damping_surge_quad_n_s2_m2 == model.damping_surge_quad_n_s2_m2 * 0.9
    assert got.damping_yaw_lin_n_m_s == model.damping_yaw_lin_n_m_s * 0.9
