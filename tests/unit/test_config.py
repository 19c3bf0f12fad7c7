"""Tests of settings.config and settings.schema: loading and validating the TOML.

The shipped files are read, never written; malformed variants are written to tmp_path.
Every error must name the file, the key and (for values) the allowed range.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.errors import ConfigError, SettingError
from asr_autopilot.guidance.settings import GuidanceSettings
from asr_autopilot.schema import describe_range, from_table, to_table
from asr_autopilot.settings.config import ControllerConfig, config_dir, load_controller, preset_path
from asr_autopilot.settings.locate import CONFIG_DIR_ENV
from asr_autopilot.settings.vehicle_file import load_vehicle
from asr_autopilot.vehicle.model import ModelParams
from asr_autopilot.vehicle.plant import SimSettings
from asr_autopilot.vehicle.pwm import PwmMap
from asr_autopilot.vehicle.thrusters import ThrusterSpec

CONFIG = Path(__file__).resolve().parents[2] / "config"
VEHICLE_TOML = (CONFIG / "vehicle.toml").read_text(encoding="utf-8")
PAPER_TOML = (CONFIG / "paper.toml").read_text(encoding="utf-8")

SETTINGS_CLASSES: list[type] = [
    ModelParams,
    ThrusterSpec,
    PwmMap,
    MpcSettings,
    AdaptiveSettings,
    GuidanceSettings,
    SimSettings,
]


def _edit(text: str, old: str, new: str) -> str:
    """``text`` with the single occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, f"want exactly one {old!r} in the template"
    return text.replace(old, new)


def _vehicle(tmp_path: Path, text: str = VEHICLE_TOML) -> Path:
    path = tmp_path / "vehicle.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _controller(tmp_path: Path, text: str = PAPER_TOML, vehicle_text: str = VEHICLE_TOML) -> Path:
    """A controller file in tmp_path beside a copy of the vehicle file it names."""
    _vehicle(tmp_path, vehicle_text)
    path = tmp_path / "controller.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _controller_error(tmp_path: Path, text: str, match: str) -> ConfigError:
    path = _controller(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_controller(path)
    assert info.value.file == str(path), f"want the error to name {path}, got {info.value.file}"
    return info.value


def _vehicle_error(tmp_path: Path, text: str, match: str) -> ConfigError:
    path = _vehicle(tmp_path, text)
    with pytest.raises(ConfigError, match=match) as info:
        load_vehicle(path)
    assert info.value.file == str(path), f"want the error to name {path}, got {info.value.file}"
    return info.value


# ---------------------------------------------------------------- the shipped files


def test_paper_preset_loads_with_the_papers_settings() -> None:
    config = load_controller(CONFIG / "paper.toml")
    mpc = config.mpc
    # section IV.A: T = 0.05 s, Np = 15, Nc = 8, inputs in [-4, 4], Q = diag(1, 10, 1, 1, 1)
    assert mpc.dt_s == 0.05
    assert (mpc.prediction_horizon, mpc.control_horizon) == (15, 8)
    assert mpc.tau_min == (-4.0, -4.0)
    assert mpc.tau_max == (4.0, 4.0)
    assert mpc.q_weights == (1.0, 10.0, 1.0, 1.0, 1.0)
    assert mpc.output == "full"
    assert mpc.output_indices == (0, 1, 2, 3, 4)
    # section IV.C: adaptive S_2 = 10, eq. 17's 2.5
    assert config.adaptive.amplification[1] == 10.0
    assert config.adaptive.offset == 2.5
    assert config.adaptive.enabled is False
    assert config.sim.actuator == "ideal"
    assert config.source == str(CONFIG / "paper.toml")
    # the preset's neighbour comes by the search order (the presets, through the
    # package's presets link): the same file
    assert Path(config.vehicle.source).resolve() == (CONFIG / "vehicle.toml").resolve()


def test_vehicle_file_loads_with_the_documented_estimates() -> None:
    vehicle = load_vehicle(CONFIG / "vehicle.toml")
    assert vehicle.model == ModelParams(
        mass_surge_kg=10.0,
        inertia_yaw_kg_m2=0.08,
        damping_surge_lin_n_s_m=2.0,
        damping_surge_quad_n_s2_m2=18.0,
        damping_yaw_lin_n_m_s=0.08,
        damping_yaw_quad_n_m_s2=0.02,
    )
    assert [t.channel for t in vehicle.thrusters] == [1, 2, 3, 4]
    assert [t.y_m for t in vehicle.thrusters] == [-0.1, -0.1, 0.1, 0.1]
    assert all(t.max_forward_n == 1.0 and t.max_reverse_n == 0.8 for t in vehicle.thrusters)
    assert all(t.angle_deg == 0.0 and not t.reversed for t in vehicle.thrusters)
    assert vehicle.pwm == PwmMap(1500, 1100, 1900, 25, (0.0, 0.18, 0.4, 0.68, 1.0))


def test_preset_path_finds_the_shipped_folder_or_the_environment_override(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.delenv(CONFIG_DIR_ENV, raising=False)
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "no-user-config"))
    assert config_dir().resolve() == CONFIG.resolve()
    assert preset_path("paper") == config_dir() / "paper.toml"
    monkeypatch.setenv(CONFIG_DIR_ENV, str(tmp_path))
    assert preset_path("asr") == config_dir() / "asr.toml"  # not in $ASR_CONFIG_DIR
    (tmp_path / "asr.toml").write_text("# mine\n")
    assert preset_path("asr") == tmp_path / "asr.toml"


def test_with_adaptive_switches_only_the_adaptive_flag() -> None:
    config = load_controller(CONFIG / "paper.toml")
    on = config.with_adaptive(True)
    assert isinstance(on, ControllerConfig)
    assert on.adaptive.enabled is True
    assert config.adaptive.enabled is False  # frozen: the original is untouched
    assert dataclasses.replace(on.adaptive, enabled=False) == config.adaptive
    assert on.mpc == config.mpc


def test_an_empty_controller_file_takes_every_default(tmp_path: Path) -> None:
    config = load_controller(_controller(tmp_path, ""))
    assert config.mpc == MpcSettings()
    assert config.adaptive == AdaptiveSettings()
    assert config.sim == SimSettings()


@pytest.mark.parametrize("cls", SETTINGS_CLASSES)
def test_every_setting_has_a_unit_and_a_meaning(cls: type) -> None:
    for field in dataclasses.fields(cls):
        assert field.metadata.get("unit"), f"{cls.__name__}.{field.name}: want a unit"
        assert field.metadata.get("doc"), f"{cls.__name__}.{field.name}: want a doc line"


def test_settings_survive_a_round_trip_through_a_table() -> None:
    config = load_controller(CONFIG / "paper.toml")
    for obj, section in ((config.mpc, "mpc"), (config.adaptive, "adaptive")):
        table = to_table(obj)
        assert all(not isinstance(v, tuple) for v in table.values())
        assert from_table(type(obj), table, "x.toml", section) == obj


# ---------------------------------------------------------------- unknown keys


def test_unknown_top_level_key(tmp_path: Path) -> None:
    err = _controller_error(tmp_path, "verbose = true\n" + PAPER_TOML, "unknown key")
    assert err.key == "verbose"
    assert "adaptive, guidance, mpc, sim, vehicle" in str(err)


def test_unknown_top_level_key_in_the_vehicle_file(tmp_path: Path) -> None:
    err = _vehicle_error(tmp_path, "[battery]\ncells = 4\n" + VEHICLE_TOML, "unknown key")
    assert err.key == "battery"


def test_unknown_key_in_mpc(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, "control_horizon = 8\n", "control_horizon = 8\nhorizon = 3\n")
    err = _controller_error(tmp_path, text, r"mpc\.horizon: unknown key")
    assert err.key == "mpc.horizon"
    assert "prediction_horizon" in str(err)  # the known keys are listed


def test_unknown_key_in_a_thrusters_table(tmp_path: Path) -> None:
    text = _edit(VEHICLE_TOML, 'name = "stbd_fwd"\n', 'name = "stbd_fwd"\nthrust_n = 1.0\n')
    err = _vehicle_error(tmp_path, text, r"thrusters\[2\]\.thrust_n: unknown key")
    assert err.key == "thrusters[2].thrust_n"
    assert "max_forward_n" in str(err)


# ---------------------------------------------------------------- wrong types


@pytest.mark.parametrize(
    ("old", "new", "key", "match"),
    [
        # a string for a number
        (
            "dt_s = 0.05",
            'dt_s = "0.05"',
            "mpc.dt_s",
            r"want a number in \[0\.001, 1\] s, got '0\.05'",
        ),
        # a float for an integer
        (
            "prediction_horizon = 15",
            "prediction_horizon = 15.0",
            "mpc.prediction_horizon",
            r"want an integer in \[1, 200\] steps, got 15\.0",
        ),
        # a bool for a number (bool is an int in Python: it must still be refused)
        ("dt_s = 0.05", "dt_s = true", "mpc.dt_s", r"want a number in .*, got True"),
        ("max_iter = 4000", "max_iter = false", "mpc.max_iter", r"want an integer in .*got False"),
        # a number for a bool
        ("enabled = false", "enabled = 0", "adaptive.enabled", r"want true or false, got 0"),
        # a number for a string, a string for an array, a string inside an array
        ('output = "full"', "output = 1", "mpc.output", r"want a string \(one of 'full', 'pose'\)"),
        ("q_weights = [1.0, 10.0, 1.0, 1.0, 1.0]", 'q_weights = "1"', "mpc.q_weights", "array"),
        (
            "q_weights = [1.0, 10.0, 1.0, 1.0, 1.0]",
            'q_weights = [1.0, "10", 1.0, 1.0, 1.0]',
            "mpc.q_weights[1]",
            r"want a number in 5 values, each in \[0, 1e\+06\]",
        ),
    ],
)
def test_wrong_types_name_the_key_and_the_allowed_range(
    tmp_path: Path, old: str, new: str, key: str, match: str
) -> None:
    err = _controller_error(tmp_path, _edit(PAPER_TOML, old, new), match)
    assert err.key == key


def test_a_value_where_a_table_belongs(tmp_path: Path) -> None:
    text = "guidance = 3\n" + _edit(PAPER_TOML, "[guidance]\n", "[guidance_removed]\n")
    text = _edit(text, "[guidance_removed]\ncruise_speed_m_s = 0.25\ncorner_radius_m = 0.0\n", "")
    err = _controller_error(tmp_path, text, "want a table, got 3")
    assert err.key == "guidance"


def test_a_value_where_the_vehicle_table_list_belongs(tmp_path: Path) -> None:
    err = _vehicle_error(tmp_path, "thrusters = 3\n", r"want an array of \[\[thrusters\]\]")
    assert err.key == "thrusters"


def test_vehicle_reference_must_be_a_string(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, 'vehicle = "vehicle.toml"', "vehicle = 3")
    err = _controller_error(tmp_path, text, "want a file name, got 3")
    assert err.key == "vehicle"


# ---------------------------------------------------------------- out of range


@pytest.mark.parametrize(
    ("old", "new", "key", "allowed"),
    [
        (
            "prediction_horizon = 15",
            "prediction_horizon = 500",
            "mpc.prediction_horizon",
            "[1, 200]",
        ),
        ("prediction_horizon = 15", "prediction_horizon = 0", "mpc.prediction_horizon", "[1, 200]"),
        ("dt_s = 0.05", "dt_s = 2.5", "mpc.dt_s", "[0.001, 1] s"),
        ("slack_weight = 1e4", "slack_weight = 0.0", "mpc.slack_weight", "(0, 1e+10]"),
        ("eps_abs = 1e-6", "eps_abs = -1e-6", "mpc.eps_abs", "(0, 0.1]"),
        ("dtau_max = [1.0, 1.0]", "dtau_max = [1.0, -1.0]", "mpc.dtau_max[1]", "[0, 1000]"),
        ("offset = 2.5", "offset = 1000.0", "adaptive.offset", "[-100, 100]"),
        ("rk4_substeps = 5", "rk4_substeps = 0", "sim.rk4_substeps", "[1, 1000]"),
        ('actuator = "ideal"', 'actuator = "jets"', "sim.actuator", "one of 'ideal', 'thrusters'"),
        ('output = "full"', 'output = "xy"', "mpc.output", "one of 'full', 'pose'"),
        ("dt_s = 0.05", "dt_s = nan", "mpc.dt_s", "[0.001, 1] s"),
        ("dt_s = 0.05", "dt_s = inf", "mpc.dt_s", "[0.001, 1] s"),
    ],
)
def test_out_of_range_values_name_the_key_and_the_range(
    tmp_path: Path, old: str, new: str, key: str, allowed: str
) -> None:
    err = _controller_error(tmp_path, _edit(PAPER_TOML, old, new), re.escape(allowed))
    assert err.key == key
    assert f": {key}: " in str(err)


@pytest.mark.parametrize(
    ("old", "new", "key", "allowed"),
    [
        ("mass_surge_kg = 10.0", "mass_surge_kg = 0.0", "model.mass_surge_kg", "(0, 1000] kg"),
        (
            "damping_yaw_lin_n_m_s = 0.08",
            "damping_yaw_lin_n_m_s = -0.08",
            "model.damping_yaw_lin_n_m_s",
            "[0, 100] N m s",
        ),
        ("channel = 4", "channel = 19", "thrusters[3].channel", "[1, 18]"),
        ("x_m = 0.06\ny_m = -0.1", "x_m = 1.5\ny_m = -0.1", "thrusters[0].x_m", "[-1, 1] m"),
        ("deadband_us = 25", "deadband_us = -1", "pwm.deadband_us", "[0, 200] us"),
        ("curve = [0.0, 0.18, 0.4, 0.68, 1.0]", "curve = [0.0, 1.5]", "pwm.curve[1]", "[0, 1]"),
    ],
)
def test_out_of_range_vehicle_values(
    tmp_path: Path, old: str, new: str, key: str, allowed: str
) -> None:
    text = VEHICLE_TOML.replace(old, new, 1)
    assert text != VEHICLE_TOML
    err = _vehicle_error(tmp_path, text, re.escape(allowed))
    assert err.key == key


def test_wrong_array_length(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, "q_weights = [1.0, 10.0, 1.0, 1.0, 1.0]", "q_weights = [1.0, 10.0]")
    err = _controller_error(tmp_path, text, r"want 5 values, got 2")
    assert err.key == "mpc.q_weights"
    assert "each in [0, 1e+06]" in str(err)


# ---------------------------------------------------------------- thrusters


def test_missing_required_thruster_key(tmp_path: Path) -> None:
    text = _edit(
        VEHICLE_TOML,
        'name = "port_aft"\nchannel = 2\nx_m = -0.06\n',
        'name = "port_aft"\nchannel = 2\n',
    )
    err = _vehicle_error(tmp_path, text, r"thrusters\[1\]\.x_m: missing; want \[-1, 1\] m")
    assert err.key == "thrusters[1].x_m"


def test_missing_or_mistyped_thruster_name_asks_for_a_string(tmp_path: Path) -> None:
    # a free-text setting has no numeric range to quote
    text = _edit(VEHICLE_TOML, 'name = "port_fwd"\n', "")
    err = _vehicle_error(tmp_path, text, r"thrusters\[0\]\.name: missing; want a string$")
    assert err.key == "thrusters[0].name"
    text = _edit(VEHICLE_TOML, 'name = "port_fwd"', "name = 7")
    err = _vehicle_error(tmp_path, text, r"thrusters\[0\]\.name: want a string, got 7$")
    assert "inf" not in str(err)


def test_duplicate_channels(tmp_path: Path) -> None:
    text = _edit(VEHICLE_TOML, "channel = 3", "channel = 1")
    err = _vehicle_error(tmp_path, text, r"channels must differ, got \[1, 2, 1, 4\]")
    assert err.key == "thrusters.channel"


def test_no_thrusters(tmp_path: Path) -> None:
    err = _vehicle_error(tmp_path, "[model]\n", "at least one")
    assert err.key == "thrusters"


def test_jets_that_cannot_yaw_are_refused(tmp_path: Path) -> None:
    text = VEHICLE_TOML.replace("y_m = -0.1", "y_m = 0.0").replace("y_m = 0.1", "y_m = 0.0")
    err = _vehicle_error(tmp_path, text, "cannot produce both surge force and yaw moment")
    assert err.key == "thrusters"


def test_inconsistent_pwm_map_is_reported_with_the_file(tmp_path: Path) -> None:
    # each value in range, together inconsistent: SettingError re-raised as ConfigError
    text = _edit(VEHICLE_TOML, "min_us = 1100", "min_us = 1490")
    err = _vehicle_error(tmp_path, text, r"pwm\.deadband_us: want less than 10 us")
    assert err.key == "pwm.deadband_us"
    assert isinstance(err.__cause__, SettingError)


# ---------------------------------------------------------------- settings consistency


def test_control_horizon_longer_than_prediction_horizon(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, "control_horizon = 8", "control_horizon = 20")
    err = _controller_error(tmp_path, text, "20 exceeds prediction_horizon 15")
    assert err.key == "mpc.control_horizon"


@pytest.mark.parametrize(
    ("tau_min", "tau_max", "axis"),
    [("[4.0, -4.0]", "[4.0, 4.0]", "F_u"), ("[-4.0, 5.0]", "[4.0, 4.0]", "F_r")],
)
def test_tau_min_not_below_tau_max(tmp_path: Path, tau_min: str, tau_max: str, axis: str) -> None:
    text = _edit(PAPER_TOML, "tau_min = [-4.0, -4.0]", f"tau_min = {tau_min}")
    text = _edit(text, "tau_max = [4.0, 4.0]", f"tau_max = {tau_max}")
    err = _controller_error(tmp_path, text, f"want tau_min < tau_max for {axis}")
    assert err.key == "mpc.tau_min"


# ---------------------------------------------------------------- files


def test_malformed_toml(tmp_path: Path) -> None:
    err = _controller_error(tmp_path, "[mpc\ndt_s = 0.05\n", "not valid TOML")
    assert err.key == "-"


def test_a_file_that_is_not_utf8_is_malformed_toml(tmp_path: Path) -> None:
    path = tmp_path / "vehicle.toml"
    path.write_bytes(b"\xff\xfe[model]\n")
    with pytest.raises(ConfigError, match="not valid TOML") as info:
        load_vehicle(path)
    assert info.value.file == str(path)


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    for load in (load_controller, load_vehicle):
        with pytest.raises(ConfigError, match="file not found") as info:
            load(path)
        assert (info.value.file, info.value.key) == (str(path), "-")


def test_a_folder_is_not_a_config_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot be read") as info:
        load_vehicle(tmp_path)
    assert info.value.file == str(tmp_path)


@pytest.mark.parametrize("reference", ["missing.toml", "sub/vehicle.toml"])
def test_vehicle_reference_that_does_not_exist(tmp_path: Path, reference: str) -> None:
    # the error names the controller file and its `vehicle` key, and every path it tried
    text = _edit(PAPER_TOML, 'vehicle = "vehicle.toml"', f'vehicle = "{reference}"')
    err = _controller_error(tmp_path, text, "not found; looked in")
    assert err.key == "vehicle"
    assert str(tmp_path / reference) in str(err)
    assert str(config_dir() / reference) in str(err)


def test_an_empty_vehicle_reference_is_refused(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, 'vehicle = "vehicle.toml"', 'vehicle = ""')
    err = _controller_error(tmp_path, text, "want a file name")
    assert err.key == "vehicle"


def test_vehicle_reference_is_relative_to_the_controller_file(tmp_path: Path) -> None:
    sub = tmp_path / "robots"
    sub.mkdir()
    (sub / "asr.toml").write_text(VEHICLE_TOML, encoding="utf-8")
    path = tmp_path / "controller.toml"
    path.write_text(_edit(PAPER_TOML, '"vehicle.toml"', '"robots/asr.toml"'), encoding="utf-8")
    assert load_controller(path).vehicle.source == str(sub / "asr.toml")


def test_errors_inside_the_vehicle_file_name_the_vehicle_file(tmp_path: Path) -> None:
    bad_vehicle = _edit(VEHICLE_TOML, "mass_surge_kg = 10.0", "mass_surge_kg = -1.0")
    path = _controller(tmp_path, vehicle_text=bad_vehicle)
    with pytest.raises(ConfigError, match=r"\(0, 1000\] kg") as info:
        load_controller(path)
    assert info.value.file == str(tmp_path / "vehicle.toml")
    assert info.value.key == "model.mass_surge_kg"


# ---------------------------------------------------------------- actuator box check


def test_thruster_actuator_refuses_an_input_box_the_jets_cannot_produce(tmp_path: Path) -> None:
    # given the paper's +-4 box (far beyond the jets' 0.36 N m) with real thrusters
    text = _edit(PAPER_TOML, 'actuator = "ideal"', 'actuator = "thrusters"')
    err = _controller_error(tmp_path, text, "cannot produce the corner")
    assert err.key == "mpc.tau_min/tau_max"
    assert "F_u = -4 N, F_r = -4 N m" in str(err)
    assert str(tmp_path / "vehicle.toml") in str(err)


def test_thruster_actuator_accepts_a_box_the_jets_can_produce(tmp_path: Path) -> None:
    text = _edit(PAPER_TOML, 'actuator = "ideal"', 'actuator = "thrusters"')
    text = _edit(text, "tau_min = [-4.0, -4.0]", "tau_min = [-2.0, -0.1]")
    text = _edit(text, "tau_max = [4.0, 4.0]", "tau_max = [3.0, 0.1]")
    config = load_controller(_controller(tmp_path, text))
    assert config.sim.actuator == "thrusters"
    np.testing.assert_array_equal(config.mpc.tau_max, [3.0, 0.1])


# ---------------------------------------------------------------- schema helpers


def test_describe_range_texts() -> None:
    assert describe_range({"lo": 1, "hi": 200, "unit": "steps"}) == "[1, 200] steps"
    assert describe_range({"lo": 0.0, "hi": 1e3, "lo_open": True, "unit": "kg"}) == "(0, 1000] kg"
    assert describe_range({"lo": None, "hi": 5.0, "unit": "-"}) == "(-inf, 5]"
    assert describe_range({"lo": 0.0, "hi": None, "unit": ""}) == "[0, inf)"
    assert describe_range({"choices": ("a", "b")}) == "one of 'a', 'b'"
    assert (
        describe_range({"lo": 0, "hi": 1, "unit": "-", "length": 3}) == "3 values, each in [0, 1]"
    )


def test_ints_are_accepted_for_floats_and_stored_as_floats() -> None:
    settings = from_table(MpcSettings, {"dt_s": 1, "q_weights": [1, 2, 3, 4, 5]}, "f.toml", "mpc")
    assert settings.dt_s == 1.0 and isinstance(settings.dt_s, float)
    assert settings.q_weights == (1.0, 2.0, 3.0, 4.0, 5.0)


def test_config_error_is_a_value_error_carrying_its_parts() -> None:
    err = ConfigError("a.toml", "mpc.dt_s", "2.5 is out of range; allowed [0.001, 1] s")
    assert isinstance(err, ValueError)
    assert (err.file, err.key, err.problem) == ("a.toml", "mpc.dt_s", err.problem)
    assert str(err) == "a.toml: mpc.dt_s: 2.5 is out of range; allowed [0.001, 1] s"
