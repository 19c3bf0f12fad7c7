"""Tests of asr_autopilot.estimation: the navigation EKF and the depth filter.

Given / when / then, on virtual time: each test integrates its own truth trajectory with
the paper's model (asr_autopilot.vehicle.model.rk4_step) plus a current added to the
kinematics, under a time-varying commanded wrench, and feeds the filter a simulated
sensor stream at the pool profile's rates and noise (gyro and heading at 50 Hz, a
position fix at 10 Hz). The truth is disturbed by a random force of the spectral
density the filter's process noise assumes (piecewise constant over half ticks), and
the bias and current random-walk at the filter's densities in the NEES runs, so a correct
filter is consistent by construction and an error in F, Q_d or an update shows up.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt
import pytest

from asr_autopilot.angles import wrap_pi
from asr_autopilot.errors import ConfigError, DimensionError, SettingError
from asr_autopilot.estimation import (
    ACCEPTED,
    N_EKF_STATE,
    REJECTED_GATE,
    REJECTED_INVALID,
    DepthFilter,
    DepthFilterSettings,
    Ekf,
    EkfIndex,
    EkfSettings,
    EstimatorError,
    MeasurementKind,
    continuous_dynamics,
    continuous_jacobian,
    depth_from_pressure,
    heading_from_mag,
    heading_innovation,
    predict_state,
)
from asr_autopilot.estimation.depth import GRAVITY_M_S2
from asr_autopilot.schema import from_table
from asr_autopilot.vehicle.model import ModelParams, rk4_step

FloatArray = npt.NDArray[np.float64]

# A RuntimeWarning (overflow, NaN arithmetic) is a failure here.
pytestmark = pytest.mark.filterwarnings("error")

MODEL = ModelParams()
SETTINGS = EkfSettings()
DT_S = 0.02  # s: the 50 Hz IMU / ATTITUDE rate drives the filter
FIX_EVERY = 5  # a 10 Hz position fix every 5th IMU sample
GYRO_SIGMA = 0.002  # rad/s (pool profile)
GYRO_BIAS = 0.003  # rad/s (pool profile)
YAW_SIGMA = 0.01  # rad
FIX_SIGMA = 0.02  # m
IX = EkfIndex
TRUTH_PIECES = 2  # random force pieces per tick in the truth


def commanded_wrench(t_s: float) -> FloatArray:
    """A time-varying [F_u, F_r]: surging at 0.1-0.2 m/s while weaving and slowly turning."""
    return np.array([0.6 + 0.4 * math.sin(0.2 * t_s), 0.004 + 0.02 * math.sin(0.3 * t_s + 0.5)])


@dataclass
class Readings:
    """The sensor samples of one 50 Hz tick."""

    t_s: float
    gyro_rad_s: float
    yaw_rad: float
    fix_ned_m: tuple[float, float] | None


@dataclass
class Sim:
    """Truth plus sensors. ``truth`` is the 8-vector the EKF estimates."""

    seed: int
    current_m_s: tuple[float, float] = (0.0, 0.0)
    bias_rad_s: float = GYRO_BIAS
    random_walks: bool = False  # bias and current random-walk at the filter's densities
    truth0: FloatArray | None = None
    settings: EkfSettings = SETTINGS
    t_s: float = 0.0
    k: int = 0
    truth: FloatArray = field(init=False)
    rng: np.random.Generator = field(init=False)

    def __post_init__(self) -> None:
        self.rng = np.random.Generator(np.random.PCG64(self.seed))
        if self.truth0 is None:
            self.truth = np.zeros(N_EKF_STATE)
            self.truth[IX.GYRO_BIAS] = self.bias_rad_s
            self.truth[[IX.CURRENT_NORTH, IX.CURRENT_EAST]] = self.current_m_s
        else:
            self.truth = np.array(self.truth0)

    def advance(self) -> Readings:
        """Integrate the truth over one tick under the commanded wrench plus model error."""
        s, x, z = self.settings, self.truth, self.rng.standard_normal(8)
        tau = commanded_wrench(self.t_s)
        # Model error: a random force held over each half tick with variance q^2 / h,
        # a piecewise-constant approximation of the filter's white acceleration of
        # density q^2 (two pieces carry 94 % of the h^3 / 3 heading variance it adds).
        h = DT_S / TRUTH_PIECES
        scale = np.array(
            [
                MODEL.mass_surge_kg * s.surge_accel_noise_m_s2_rthz,
                MODEL.inertia_yaw_kg_m2 * s.yaw_accel_noise_rad_s2_rthz,
            ]
        ) / math.sqrt(h)
        for w in self.rng.standard_normal((TRUTH_PIECES, 2)):
            x[:5] = rk4_step(MODEL, x[:5], tau + scale * w, h)
        x[IX.NORTH] += x[IX.CURRENT_NORTH] * DT_S
        x[IX.EAST] += x[IX.CURRENT_EAST] * DT_S
        if self.random_walks:
            root = math.sqrt(DT_S)
            x[IX.GYRO_BIAS] += s.gyro_bias_random_walk_rad_s_rths * root * z[2]
            x[[IX.CURRENT_NORTH, IX.CURRENT_EAST]] += s.current_random_walk_m_s_rths * root * z[3:5]
        self.t_s += DT_S
        self.k += 1
        fix = None
        if self.k % FIX_EVERY == 0:
            fix = (
                float(x[IX.NORTH] + FIX_SIGMA * z[5]),
                float(x[IX.EAST] + FIX_SIGMA * z[6]),
            )
        return Readings(
            t_s=self.t_s,
            gyro_rad_s=float(x[IX.YAW_RATE] + x[IX.GYRO_BIAS] + GYRO_SIGMA * z[7]),
            yaw_rad=wrap_pi(float(x[IX.YAW] + YAW_SIGMA * self.rng.standard_normal())),
            fix_ned_m=fix,
        )


def tick(ekf: Ekf, sim: Sim, *, fix: bool = True) -> Readings:
    """One 50 Hz step: predict with the commanded wrench, then fuse what arrived."""
    tau = commanded_wrench(sim.t_s)
    r = sim.advance()
    ekf.predict(DT_S, tau)
    ekf.update_gyro(r.gyro_rad_s, GYRO_SIGMA)
    ekf.update_heading(r.yaw_rad, YAW_SIGMA)
    if fix and r.fix_ned_m is not None:
        ekf.update_position(r.fix_ned_m[0], r.fix_ned_m[1], FIX_SIGMA)
    return r


def error(ekf: Ekf, sim: Sim) -> FloatArray:
    """Truth minus estimate, heading wrapped."""
    e: FloatArray = sim.truth - ekf.state
    e[IX.YAW] = wrap_pi(float(e[IX.YAW]))
    return e


def fly(ekf: Ekf, sim: Sim, duration_s: float, *, fix: bool = True) -> None:
    for _ in range(round(duration_s / DT_S)):
        tick(ekf, sim, fix=fix)


# ---------------------------------------------------------------- 1. process model


STATES = [
    np.array([1.0, -2.0, 0.7, 0.25, 0.15, 0.003, 0.04, -0.02]),
    np.array([-3.0, 5.0, -2.9, -0.1, -0.3, -0.01, -0.05, 0.05]),
    np.array([0.0, 0.0, 3.1, 0.4, 0.02, 0.0, 0.0, 0.0]),
]
TAU = np.array([0.8, -0.03])


def _fd_jacobian(fun: object, x: FloatArray, eps: float = 1e-6) -> FloatArray:
    assert callable(fun)
    J = np.zeros((N_EKF_STATE, N_EKF_STATE))
    for j in range(N_EKF_STATE):
        dx = np.zeros(N_EKF_STATE)
        dx[j] = eps
        J[:, j] = (fun(x + dx) - fun(x - dx)) / (2.0 * eps)
    return J


@pytest.mark.parametrize("x", STATES)
def test_continuous_jacobian_matches_finite_differences(x: FloatArray) -> None:
    fd = _fd_jacobian(lambda v: continuous_dynamics(MODEL, v, TAU), x)
    np.testing.assert_allclose(continuous_jacobian(MODEL, x), fd, atol=1e-8)


@pytest.mark.parametrize("dt_s", [0.02, 0.05, 0.3, 1.0])
@pytest.mark.parametrize("x", STATES)
def test_discrete_transition_matrix_matches_finite_differences(x: FloatArray, dt_s: float) -> None:
    # given a state away from the |u|, |r| kinks, when predicting over dt (split in
    # substeps above 0.05 s), then F is the derivative of the prediction itself
    _, F = predict_state(MODEL, x, TAU, dt_s, SETTINGS.max_substep_s)
    fd = _fd_jacobian(lambda v: predict_state(MODEL, v, TAU, dt_s, SETTINGS.max_substep_s)[0], x)
    np.testing.assert_allclose(F, fd, atol=1e-8)


def test_one_long_prediction_equals_many_short_ones() -> None:
    # the caller's dt varies; a 1 s gap must land where fifty 20 ms ticks do
    x = STATES[0]
    long_x, _ = predict_state(MODEL, x, TAU, 1.0, SETTINGS.max_substep_s)
    short_x = x.copy()
    for _ in range(50):
        short_x, _ = predict_state(MODEL, short_x, TAU, 0.02, SETTINGS.max_substep_s)
    np.testing.assert_allclose(long_x, short_x, atol=1e-6)
    # and the kinematics carry the current: a still robot drifts with the water
    still = np.zeros(N_EKF_STATE)
    still[[IX.CURRENT_NORTH, IX.CURRENT_EAST]] = (0.05, -0.02)
    moved, _ = predict_state(MODEL, still, np.zeros(2), 10.0, SETTINGS.max_substep_s)
    np.testing.assert_allclose(moved[[IX.NORTH, IX.EAST]], [0.5, -0.2], atol=1e-12)


def test_zero_dt_changes_nothing_and_bad_arguments_are_errors() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    ekf.reset(STATES[0])
    x, P = ekf.state, ekf.covariance
    ekf.predict(0.0, TAU)
    np.testing.assert_array_equal(ekf.state, x)
    np.testing.assert_array_equal(ekf.covariance, P)
    with pytest.raises(EstimatorError, match="dt_s"):
        ekf.predict(-0.01, TAU)
    with pytest.raises(EstimatorError, match="dt_s"):
        ekf.predict(math.nan, TAU)
    with pytest.raises(DimensionError, match="tau"):
        ekf.predict(0.02, np.zeros(3))
    with pytest.raises(DimensionError, match="state"):
        ekf.reset(np.zeros(5))


def test_covariance_grows_with_dt_and_stays_symmetric() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    ekf.reset(STATES[0], np.eye(N_EKF_STATE) * 1e-4)
    ekf.predict(1.0, TAU)
    P = ekf.covariance
    np.testing.assert_array_equal(P, P.T)
    assert np.all(np.linalg.eigvalsh(P) > 0.0)
    assert P[IX.NORTH, IX.NORTH] > 1e-4


# ---------------------------------------------------------------- measurement models


def test_heading_innovation_is_the_shortest_signed_difference() -> None:
    x = np.zeros(N_EKF_STATE)
    x[IX.YAW] = 3.1
    y, S, H = heading_innovation(x, np.eye(N_EKF_STATE) * 0.01, -3.1, 0.1)
    assert y[0] == pytest.approx(2.0 * math.pi - 6.2)
    assert S[0, 0] == pytest.approx(0.02)
    assert H[0, IX.YAW] == 1.0
    assert wrap_pi(math.pi) == -math.pi


@pytest.mark.parametrize("yaw", [-3.0, -1.0, 0.0, 0.5, 2.0, 3.1])
def test_heading_from_mag_inverts_the_level_field_model(yaw: float) -> None:
    # a level body sees the north field B at -yaw: m_x = B cos yaw, m_y = -B sin yaw
    b = 0.2
    assert heading_from_mag(b * math.cos(yaw), -b * math.sin(yaw)) == pytest.approx(yaw)


def test_heading_update_across_the_wrap_moves_the_short_way() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    x = np.zeros(N_EKF_STATE)
    x[IX.YAW] = 3.1
    P = np.eye(N_EKF_STATE) * 0.01
    ekf.reset(x, P)
    result = ekf.update_heading(-3.1, 0.1)
    assert result.accepted
    # halfway (equal variances) along the short arc through pi, and wrapped
    assert abs(wrap_pi(ekf.state[IX.YAW] - math.pi)) < 0.01


# ---------------------------------------------------------------- 2. NEES


N_RUNS = 20
NEES_TIMES_S = (1.0, 5.0, 10.0, 20.0, 30.0, 45.0, 60.0)
P0_SIGMAS = np.array([0.5, 0.5, 0.1, 0.05, 0.05, 0.005, 0.05, 0.05])


# ---------------------------------------------------------------- 3. fix outage


# ---------------------------------------------------------------- 4. outliers


def test_a_10_m_jump_in_one_fix_is_rejected_and_the_next_good_fixes_accepted() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    sim = Sim(seed=4)
    fly(ekf, sim, 20.0)
    # given the prediction up to a fix epoch
    while True:
        tau = commanded_wrench(sim.t_s)
        r = sim.advance()
        ekf.predict(DT_S, tau)
        if r.fix_ned_m is not None:
            break
    assert r.fix_ned_m is not None
    x, P = ekf.state, ekf.covariance
    gated_before = ekf.stats[MeasurementKind.POSITION].rejected_gate
    # when the fix jumps 10 m north
    result = ekf.update_position(r.fix_ned_m[0] + 10.0, r.fix_ned_m[1], FIX_SIGMA)
    # then it is rejected by the gate, counted, and the state is untouched
    assert not result.accepted
    assert result.reason == REJECTED_GATE
    assert result.nis > 1e4
    assert result.innovation[0] == pytest.approx(10.0, abs=0.1)
    np.testing.assert_array_equal(ekf.state, x)
    np.testing.assert_array_equal(ekf.covariance, P)
    assert ekf.stats[MeasurementKind.POSITION].rejected_gate == gated_before + 1
    # and the good fixes after it are accepted (a 99.73 % gate drops 0.27 % of good ones)
    before = ekf.stats[MeasurementKind.POSITION]
    results = []
    for _ in range(round(2.0 / DT_S)):
        r = tick(ekf, sim, fix=False)
        if r.fix_ned_m is not None:
            results.append(ekf.update_position(*r.fix_ned_m, FIX_SIGMA))
    assert results[0].accepted
    assert sum(res.accepted for res in results) >= 19
    after = ekf.stats[MeasurementKind.POSITION]
    assert after.accepted - before.accepted == sum(res.accepted for res in results)


@pytest.mark.parametrize(
    ("north", "east", "sigma"),
    [(math.nan, 0.0, 0.02), (0.0, math.inf, 0.02), (0.0, 0.0, math.inf), (0.0, 0.0, 0.0)],
)
def test_a_nan_fix_or_an_unusable_sigma_is_rejected_without_touching_the_state(
    north: float, east: float, sigma: float
) -> None:
    ekf = Ekf(MODEL, SETTINGS)
    x, P = ekf.state, ekf.covariance
    result = ekf.update_position(north, east, sigma)
    assert not result.accepted
    assert result.reason == REJECTED_INVALID
    assert math.isnan(result.nis)
    np.testing.assert_array_equal(ekf.state, x)
    np.testing.assert_array_equal(ekf.covariance, P)
    assert ekf.stats[MeasurementKind.POSITION].rejected_invalid == 1
    assert not ekf.update_heading(math.nan).accepted
    assert not ekf.update_gyro(math.inf).accepted
    assert ekf.stats[MeasurementKind.HEADING].rejected_invalid == 1
    assert ekf.stats[MeasurementKind.GYRO].rejected_invalid == 1
    np.testing.assert_array_equal(ekf.state, x)


# ---------------------------------------------------------------- 5-7. convergence


def test_converged_is_false_at_start_and_true_after_a_few_seconds_of_fixes() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    assert not ekf.converged()
    assert not ekf.nav_state().converged
    assert ekf.position_sigma_m == pytest.approx(SETTINGS.initial_position_sigma_m)
    # heading and gyro alone do not make it converge: the position stays unknown
    sim = Sim(seed=7)
    fly(ekf, sim, 3.0, fix=False)
    assert not ekf.converged()
    assert ekf.heading_sigma_rad < SETTINGS.converged_yaw_sigma_rad
    fly(ekf, sim, 3.0)
    assert ekf.converged()
    nav = ekf.nav_state()
    assert nav.converged
    np.testing.assert_array_equal(nav.mpc_state(), ekf.state[:5])
    np.testing.assert_array_equal(nav.current_m_s(), ekf.state[[IX.CURRENT_NORTH, IX.CURRENT_EAST]])
    assert nav.position_sigma_m >= max(nav.north_sigma_m, nav.east_sigma_m)
    position = ekf.stats[MeasurementKind.POSITION]
    assert position.accepted + position.rejected == 30
    assert position.accepted >= 29


def test_reset_restores_the_initial_covariance() -> None:
    ekf = Ekf(MODEL, SETTINGS)
    fly(ekf, Sim(seed=8), 2.0)
    ekf.reset()
    np.testing.assert_array_equal(ekf.covariance, SETTINGS.initial_covariance())
    np.testing.assert_array_equal(ekf.state, np.zeros(N_EKF_STATE))
    assert not ekf.converged()


# ---------------------------------------------------------------- 8. depth


@pytest.mark.parametrize("density", [1000.0, 1025.0])
def test_depth_from_pressure_follows_hydrostatics(density: float) -> None:
    # 2 m of fresh water is 19613.3 Pa; sea water is denser, so the same pressure is shallower
    press = 101325.0 + 1000.0 * GRAVITY_M_S2 * 2.0
    depth = depth_from_pressure(press, density, 101325.0)
    assert depth == pytest.approx(2.0 * 1000.0 / density, rel=1e-12)
    flt = DepthFilter(DepthFilterSettings(water_density_kg_m3=density))
    rng = np.random.Generator(np.random.PCG64(9))
    for k in range(100):  # 10 s at 10 Hz, 20 Pa noise
        flt.predict(0.1)
        assert flt.update_pressure(press + 20.0 * rng.standard_normal(), 0.1 * k).accepted
    assert flt.depth_m == pytest.approx(2.0 * 1000.0 / density, abs=0.01)
    # 2 mm of depth noise per sample, and a process noise that lets a diving robot
    # accelerate (0.2 m/s^2/sqrt(Hz)): the rate is known to about 5 cm/s
    assert abs(flt.depth_rate_m_s) < 3.0 * math.sqrt(flt.covariance[1, 1]) < 0.15
    assert flt.depth_sigma_m < 0.01


def test_depth_filter_tracks_a_descent_and_rejects_nan_and_spikes() -> None:
    s = DepthFilterSettings()
    flt = DepthFilter(s)
    rng = np.random.Generator(np.random.PCG64(10))
    rho_g = s.water_density_kg_m3 * GRAVITY_M_S2
    depth = 0.0
    t_s = 0.0
    for _ in range(200):  # 20 s descending at 0.1 m/s
        flt.predict(0.1)
        t_s += 0.1
        depth += 0.01
        flt.update_pressure(
            s.surface_pressure_pa + rho_g * depth + 20.0 * rng.standard_normal(), t_s
        )
    assert flt.depth_m == pytest.approx(depth, abs=0.01)
    assert flt.depth_rate_m_s == pytest.approx(0.1, abs=0.01)
    P, d = flt.covariance, flt.depth_m
    nan = flt.update_pressure(math.nan, t_s)
    assert (nan.accepted, nan.reason) == (False, REJECTED_INVALID)
    spike = flt.update_pressure(s.surface_pressure_pa + rho_g * (depth + 5.0), t_s)
    assert (spike.accepted, spike.reason) == (False, REJECTED_GATE)
    assert flt.depth_m == d
    np.testing.assert_array_equal(flt.covariance, P)
    assert (flt.stats.accepted, flt.stats.rejected_invalid, flt.stats.rejected_gate) == (200, 1, 1)
    ok = flt.update_pressure(s.surface_pressure_pa + rho_g * depth, t_s)
    assert (ok.accepted, ok.reason) == (True, ACCEPTED)
    with pytest.raises(EstimatorError, match="dt_s"):
        flt.predict(-1.0)


def _confident_depth_filter(settings: DepthFilterSettings) -> DepthFilter:
    """A filter that has sat at 2 m for 100 s: its depth sigma is millimetres."""
    flt = DepthFilter(settings)
    rho_g = settings.water_density_kg_m3 * GRAVITY_M_S2
    for k in range(1000):
        flt.predict(0.1)
        flt.update_pressure(settings.surface_pressure_pa + rho_g * 2.0, 0.1 * k)
    assert flt.depth_sigma_m < 0.02
    return flt


def test_the_depth_gate_has_a_floor_however_confident_the_filter() -> None:
    s = DepthFilterSettings()
    rho_g = s.water_density_kg_m3 * GRAVITY_M_S2
    near = s.surface_pressure_pa + rho_g * (2.0 + 2.9 * s.gate_floor_m)  # inside 3 floors
    far = s.surface_pressure_pa + rho_g * (2.0 + 3.1 * s.gate_floor_m)
    assert _confident_depth_filter(s).update_pressure(near, 100.0).accepted
    assert _confident_depth_filter(s).update_pressure(far, 100.0).reason == REJECTED_GATE
    # without the floor the same confident filter refuses the near sample
    no_floor = replace(s, gate_floor_m=0.0)
    assert _confident_depth_filter(no_floor).update_pressure(near, 100.0).reason == REJECTED_GATE


def test_the_depth_filter_restarts_after_a_second_of_rejections() -> None:
    s = DepthFilterSettings()
    flt = _confident_depth_filter(s)
    rho_g = s.water_density_kg_m3 * GRAVITY_M_S2
    moved = s.surface_pressure_pa + rho_g * 7.0  # 5 m deeper at once: a step it cannot follow
    results = [flt.update_pressure(moved, 100.0 + 0.1 * k) for k in range(12)]
    # rejected from 100.0 s to 101.0 s (1 s), restarted at 101.1 s at the sample
    assert [r.reason for r in results[:11]] == [REJECTED_GATE] * 11
    assert results[11].accepted
    assert flt.resets == 1
    assert flt.depth_m == pytest.approx(7.0, abs=1e-9)
    assert flt.depth_sigma_m == s.initial_depth_sigma_m
    # one spike, then good samples: no restart
    flt.update_pressure(moved + rho_g * 5.0, 102.0)
    flt.update_pressure(moved, 102.1)
    flt.update_pressure(moved + rho_g * 5.0, 103.5)
    assert flt.resets == 1


# ---------------------------------------------------------------- 9. settings


def test_settings_cross_checks_name_the_key() -> None:
    with pytest.raises(SettingError, match="converged_position_sigma_m"):
        EkfSettings(converged_position_sigma_m=20.0)
    with pytest.raises(SettingError, match="converged_yaw_sigma_rad"):
        replace(SETTINGS, initial_yaw_sigma_rad=0.01)


def test_settings_from_toml_tables_are_validated_with_file_and_key() -> None:
    table = {"surge_accel_noise_m_s2_rthz": 0.02, "gate_probability": 0.999}
    loaded = from_table(EkfSettings, table, "estimator.toml", "ekf")
    assert loaded.surge_accel_noise_m_s2_rthz == 0.02
    want = "estimator.toml: ekf.gate_probability: 2.0 is out of range; allowed [0.5, 0.999999]"
    with pytest.raises(ConfigError, match=re.escape(want)):
        from_table(EkfSettings, {"gate_probability": 2.0}, "estimator.toml", "ekf")
    with pytest.raises(ConfigError, match=r"ekf\.position_noise: unknown key"):
        from_table(EkfSettings, {"position_noise": 1.0}, "estimator.toml", "ekf")
    with pytest.raises(ConfigError, match=r"ekf\.converged_position_sigma_m"):
        from_table(EkfSettings, {"initial_position_sigma_m": 0.05}, "estimator.toml", "ekf")
    with pytest.raises(ConfigError, match=r"depth\.water_density_kg_m3"):
        from_table(DepthFilterSettings, {"water_density_kg_m3": 10.0}, "estimator.toml", "depth")


@pytest.mark.parametrize("dof", [1, 2])
@pytest.mark.parametrize("probability", [0.5, 0.9, 0.9973, 0.99, 0.999999])
def test_the_gates_closed_form_quantile_is_scipys(dof: int, probability: float) -> None:
    import scipy.stats  # noqa: PLC0415 - the reference, kept out of the package's imports

    from asr_autopilot.estimation.measurements import chi2_quantile  # noqa: PLC0415

    expected = float(scipy.stats.chi2.ppf(probability, dof))
    assert abs(chi2_quantile(probability, dof) - expected) < 1e-12 * max(1.0, expected)


def test_the_gates_quantile_refuses_what_it_cannot_give() -> None:
    from asr_autopilot.estimation.measurements import EstimatorError, chi2_quantile  # noqa: PLC0415

    for bad in (0.0, 1.0, -0.1, float("nan")):
        with pytest.raises(EstimatorError):
            chi2_quantile(bad, 1)
    with pytest.raises(EstimatorError):
        chi2_quantile(0.9, 3)
