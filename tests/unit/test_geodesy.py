"""Tests of asr_autopilot.geodesy against closed forms and the simulator's own functions."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.geodesy import EARTH_RADIUS_M, geodetic_to_ned, ned_to_geodetic
from sitl import sensors

pytestmark = pytest.mark.filterwarnings("error")

HOME_LAT, HOME_LON = 39.96, 116.30  # the pool profile's home (Beijing)
METRES_PER_DEG = EARTH_RADIUS_M * math.pi / 180.0  # 111319.49 m of arc per degree

LAT = st.floats(-80.0, 80.0)
LON = st.floats(-179.0, 179.0)
OFFSET_M = st.floats(-2000.0, 2000.0)


def test_home_is_the_origin() -> None:
    assert geodetic_to_ned(HOME_LAT, HOME_LON, HOME_LAT, HOME_LON) == (0.0, 0.0)
    assert ned_to_geodetic(0.0, 0.0, HOME_LAT, HOME_LON) == (HOME_LAT, HOME_LON)


def test_one_millidegree_north_on_the_equator_is_the_arc_length() -> None:
    # given home on the equator, when 0.001 deg north and east, then R * 0.001 * pi / 180
    north, east = geodetic_to_ned(0.001, 0.001, 0.0, 0.0)
    assert north == pytest.approx(0.001 * METRES_PER_DEG, abs=1e-9)
    assert east == pytest.approx(0.001 * METRES_PER_DEG, abs=1e-9)
    assert north == pytest.approx(111.31949079327357, abs=1e-9)


def test_east_is_scaled_by_the_cosine_of_the_home_latitude() -> None:
    # at 60 deg the meridians are half as far apart as on the equator
    _, east = geodetic_to_ned(60.0, 0.001, 60.0, 0.0)
    assert east == pytest.approx(0.5 * 0.001 * METRES_PER_DEG, abs=1e-9)
    lat, lon = ned_to_geodetic(0.0, 0.5 * 0.001 * METRES_PER_DEG, 60.0, 0.0)
    assert lat == 60.0
    assert lon == pytest.approx(0.001, abs=1e-15)


def test_south_west_is_negative() -> None:
    north, east = geodetic_to_ned(HOME_LAT - 1e-4, HOME_LON - 1e-4, HOME_LAT, HOME_LON)
    assert north < 0.0
    assert east < 0.0


@settings(max_examples=200, deadline=None)
@given(north=OFFSET_M, east=OFFSET_M, lat0=LAT, lon0=LON)
def test_round_trip_is_exact_to_a_micrometre(
    north: float, east: float, lat0: float, lon0: float
) -> None:
    lat, lon = ned_to_geodetic(north, east, lat0, lon0)
    back = geodetic_to_ned(lat, lon, lat0, lon0)
    assert back[0] == pytest.approx(north, abs=1e-6)
    assert back[1] == pytest.approx(east, abs=1e-6)


@settings(max_examples=200, deadline=None)
@given(north=OFFSET_M, east=OFFSET_M, lat0=LAT, lon0=LON)
def test_agrees_with_the_simulator_to_a_nanometre(
    north: float, east: float, lat0: float, lon0: float
) -> None:
    # the autopilot reads back the simulator's fixes: both halves must be the same map
    ours = ned_to_geodetic(north, east, lat0, lon0)
    theirs = sensors.ned_to_geodetic(north, east, lat0, lon0)
    assert ours[0] == pytest.approx(theirs[0], abs=1e-9 / METRES_PER_DEG)
    assert ours[1] == pytest.approx(theirs[1], abs=1e-9 / METRES_PER_DEG)
    ours_ned = geodetic_to_ned(theirs[0], theirs[1], lat0, lon0)
    theirs_ned = sensors.geodetic_to_ned(theirs[0], theirs[1], lat0, lon0)
    assert ours_ned[0] == pytest.approx(theirs_ned[0], abs=1e-9)
    assert ours_ned[1] == pytest.approx(theirs_ned[1], abs=1e-9)
    assert EARTH_RADIUS_M == sensors.EARTH_RADIUS_M
