"""node/build.py's control_parts, the one factory of the chain and the modes' settings
(the node, tools/benchmarks/micro and these tests build them with it), and the exact
estimate the benchmarks and tests fly it from."""

from __future__ import annotations

import numpy as np
import pytest

from asr_autopilot.estimation import known_nav_state
from asr_autopilot.guidance.scenarios import SCENARIO_NAMES
from asr_autopilot.node.build import control_parts
from asr_autopilot.settings.autopilot import load_autopilot
from asr_autopilot.settings.config import config_dir
from asr_autopilot.settings.param_table import make_store

CONFIG = load_autopilot(config_dir() / "autopilot.toml")


def test_the_control_parts_are_built_from_the_parameters_in_force() -> None:
    # given a store whose horizon, slack weight, speed and path a ground station changed
    params = make_store(CONFIG, None)
    file_np = CONFIG.controller.mpc.prediction_horizon
    new_np = file_np + 5
    path = "broken-line" if CONFIG.track.path != "broken-line" else "rectangle"
    for name, value in (
        ("MPC_NP", new_np),
        ("MPC_RHO", 123.0),
        ("TRK_SPEED", 0.15),
        ("TRK_PATH", SCENARIO_NAMES.index(path)),
    ):
        assert params.set(name, value).accepted, name
    # when the parts are built
    parts = control_parts(CONFIG, params)
    # then the chain's MPC and every mode read the new values, not the file's
    assert parts.chain.mpc.settings.prediction_horizon == new_np
    assert parts.chain.mpc.settings.slack_weight == 123.0
    assert parts.modes.horizon == new_np
    assert parts.modes.guidance.cruise_speed_m_s == pytest.approx(0.15)
    assert parts.modes.track.path == path
    assert parts.modes.dt_s == CONFIG.controller.mpc.dt_s
    # and the sway model is the EKF parameters' (None when the config has none)
    assert (parts.chain.sway is None) == (params.settings("ekf").sway_model() is None)


def test_an_exact_estimate_holds_the_mpc_state_and_nothing_else() -> None:
    x = np.array([1.5, -2.0, 0.3, 0.2, -0.05])
    nav = known_nav_state(x, north_sigma_m=0.2)
    np.testing.assert_array_equal(nav.mpc_state(), x)
    assert nav.converged
    assert nav.north_sigma_m == 0.2
    assert nav.east_sigma_m == 0.0 and nav.current_north_m_s == 0.0 and nav.sway_m_s == 0.0
    assert known_nav_state(yaw_rad=1.0).mpc_state().tolist() == [0.0, 0.0, 1.0, 0.0, 0.0]


def test_an_exact_estimate_refuses_a_field_nav_state_does_not_have() -> None:
    with pytest.raises(TypeError, match="no field north_sigma"):
        known_nav_state(north_sigma=0.2)
    with pytest.raises(ValueError):
        known_nav_state(np.zeros(4))  # not the five of eq. 8
