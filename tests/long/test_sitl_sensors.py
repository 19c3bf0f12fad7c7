"""The long runs of test_sitl_sensors: moved out of the unit layer to keep it fast."""

from __future__ import annotations

import math

import numpy as np

from asr_autopilot.angles import wrap_pi
from sitl.sensors import GRAVITY_M_S2, SensorSuite
from tests.unit.test_sitl_sensors import HEADING, POOL, N, _assert_mean, _assert_sigma, _still


def test_pressure_gives_the_depth_back_within_its_noise() -> None:
    # given a robot at 2.5 m and the pool profile's fresh water
    suite = SensorSuite(POOL, seed=4)
    depth = 2.5
    readings = [suite.pressure(_still(depth_m=depth)) for _ in range(N)]
    press = np.array([r.press_abs_pa for r in readings])
    # when pressure is turned back into depth with the same density
    rho_g = POOL.water_density_kg_m3 * GRAVITY_M_S2
    depths = (press - POOL.surface_pressure_pa) / rho_g
    # then it is the depth, with the profile's noise
    _assert_sigma(press, POOL.pressure_noise_pa, "pressure")
    _assert_mean(depths, depth, POOL.pressure_noise_pa / rho_g, "depth from pressure")
    assert np.max(np.abs(depths - depth)) < 5.0 * POOL.pressure_noise_pa / rho_g
    assert all(r.temperature_c == POOL.temperature_c for r in readings)


def test_the_noisy_magnetometer_heading_is_within_its_noise() -> None:
    suite = SensorSuite(POOL, seed=5)
    errs = []
    for _ in range(500):
        m_x, m_y, _ = suite.imu(_still(), (0.0, 0.0, 0.0)).mag_gauss
        errs.append(wrap_pi(math.atan2(-m_y, m_x) - HEADING))
    sigma = POOL.mag_noise_gauss / POOL.mag_north_gauss  # small-angle, horizontal field
    assert max(abs(e) for e in errs) < 5.0 * sigma
