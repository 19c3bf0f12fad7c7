"""The long runs of test_trajectory: moved out of the unit layer to keep it fast."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings

from asr_autopilot.guidance.trajectory import Path
from tests.unit.test_trajectory import _coordinate, _polylines


@settings(max_examples=150, deadline=None)
@given(_polylines())
def test_sampled_points_are_on_the_path_and_move_at_most_ds(path: Path) -> None:
    s = np.linspace(0.0, path.length_m, 157)
    rows = path.sample(s)
    ds = s[1] - s[0]
    step = np.hypot(np.diff(rows[:, 0]), np.diff(rows[:, 1]))
    assert np.all(step <= ds * (1.0 + 1e-9) + 1e-12)
    for north, east in rows[:, :2]:
        projection = path.nearest(float(north), float(east))
        assert projection.cross_track_m == pytest.approx(0.0, abs=1e-9)
        assert (projection.north_m, projection.east_m) == pytest.approx((north, east), abs=1e-9)


@settings(max_examples=150, deadline=None)
@given(_polylines(), _coordinate, _coordinate)
def test_nearest_is_no_farther_than_any_sampled_point(
    path: Path, north: float, east: float
) -> None:
    projection = path.nearest(north, east)
    s = np.linspace(0.0, path.length_m, 20001)
    rows = path.sample(s)
    brute = float(np.min(np.hypot(rows[:, 0] - north, rows[:, 1] - east)))
    distance = abs(projection.cross_track_m)
    assert distance <= brute + 1e-9
    assert brute <= distance + (s[1] - s[0])
    # the reported point is on the path at the reported s
    on_path = path.sample(projection.s_m)[0]
    assert (on_path[0], on_path[1]) == pytest.approx(
        (projection.north_m, projection.east_m), abs=1e-9
    )
    assert math.hypot(north - projection.north_m, east - projection.east_m) == pytest.approx(
        distance, abs=1e-12
    )
