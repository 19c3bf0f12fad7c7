"""Tests of asr_autopilot.guidance.scenarios: the paper's Section IV cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from asr_autopilot.guidance.scenarios import SCENARIO_NAMES, Scenario, make_scenario
from asr_autopilot.guidance.trajectory import EAST, HEADING, NORTH, SURGE, TrajectoryError

PI = math.pi


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_every_named_scenario_builds(name: str) -> None:
    scenario = make_scenario(name)
    assert isinstance(scenario, Scenario)
    assert scenario.name == name
    assert len(scenario.initial_state) == 5
    assert scenario.duration_s > 0.0
    assert scenario.trajectory.speed_m_s == 0.25
    assert "IV." in scenario.description


def test_scenario_names_are_the_papers_four() -> None:
    assert SCENARIO_NAMES == ("line-y3", "line-yx", "broken-line", "rectangle")


def test_line_y3_runs_north_along_y_equals_3_from_rest_at_origin() -> None:
    scenario = make_scenario("line-y3")
    trajectory = scenario.trajectory
    assert scenario.initial_state == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert scenario.duration_s == 60.0
    np.testing.assert_allclose(trajectory.at(0.0), [0.0, 3.0, 0.0, 0.25, 0.0])
    assert trajectory.path.length_m == pytest.approx(20.0)
    np.testing.assert_allclose(trajectory.at(1e6)[:3], [20.0, 3.0, 0.0])


def test_line_yx_runs_north_east_from_origin() -> None:
    scenario = make_scenario("line-yx")
    trajectory = scenario.trajectory
    assert scenario.initial_state == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert scenario.duration_s == 60.0
    np.testing.assert_allclose(trajectory.at(0.0), [0.0, 0.0, PI / 4.0, 0.25, 0.0])
    np.testing.assert_allclose(trajectory.at(1e6)[:2], [15.0, 15.0])


def test_broken_line_visits_y3_x15_y_minus_12_turning_left() -> None:
    scenario = make_scenario("broken-line", speed_m_s=0.5)
    trajectory = scenario.trajectory
    assert scenario.initial_state == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert trajectory.path.length_m == pytest.approx(45.0)
    assert scenario.duration_s == pytest.approx(45.0 / 0.5 + 20.0)
    rows = trajectory.path.sample([0.0, 15.0, 30.0, 45.0])
    np.testing.assert_allclose(
        rows[:, :2], [[0.0, 3.0], [15.0, 3.0], [15.0, -12.0], [0.0, -12.0]], atol=1e-12
    )
    # y = 3 northward, x = 15 westward, y = -12 southward: two left (negative) turns
    np.testing.assert_allclose(rows[:, 2], [0.0, -PI / 2.0, -PI, -PI])


def test_rectangle_is_the_gazebo_square_clockwise_seen_from_above() -> None:
    scenario = make_scenario("rectangle")
    trajectory = scenario.trajectory
    path = trajectory.path
    assert path.closed
    assert scenario.initial_state == (2.5, 2.0, 0.0, 0.0, 0.0)
    assert scenario.duration_s == pytest.approx(16.0 / 0.25 + 15.0)
    np.testing.assert_allclose(trajectory.at(0.0)[[NORTH, EAST, HEADING]], [2.0, 2.0, PI])
    # Signed area with east as the horizontal and north as the vertical axis (the view
    # from above, north up): negative means clockwise.
    rows = path.sample(np.linspace(0.0, path.length_m, 401))
    horizontal, vertical = rows[:, 1], rows[:, 0]
    signed_area = 0.5 * float(
        np.sum(horizontal[:-1] * vertical[1:] - horizontal[1:] * vertical[:-1])
    )
    assert signed_area == pytest.approx(-16.0)
    # and with headings clockwise-positive, a clockwise lap gains +2 pi
    assert path.lap_heading_rad == pytest.approx(2.0 * PI)
    assert np.all(np.diff(rows[:, 2]) >= 0.0)


@pytest.mark.parametrize(("name", "corners"), [("broken-line", 2), ("rectangle", 4)])
def test_corner_radius_fillets_every_corner(name: str, corners: int) -> None:
    path = make_scenario(name, corner_radius_m=1.0).trajectory.path
    arcs = [piece for piece in path.pieces if piece.curvature_1_m != 0.0]
    assert len(arcs) == corners
    assert all(abs(arc.curvature_1_m) == 1.0 for arc in arcs)
    # each 90 degree fillet of radius 1 m replaces 2 m of corner by a pi/2 m arc
    sharp = make_scenario(name).trajectory.path
    assert path.length_m == pytest.approx(sharp.length_m - corners * (2.0 - PI / 2.0))


def test_filleted_broken_line_duration_uses_the_shortened_length() -> None:
    scenario = make_scenario("broken-line", corner_radius_m=1.0)
    expected_length = 45.0 - 2.0 * (2.0 - PI / 2.0)
    assert scenario.trajectory.path.length_m == pytest.approx(expected_length)
    assert scenario.duration_s == pytest.approx(expected_length / 0.25 + 20.0)


@pytest.mark.parametrize("name", ["line-y3", "line-yx"])
def test_lines_ignore_corner_radius(name: str) -> None:
    assert make_scenario(name, corner_radius_m=2.0) == make_scenario(name)


def test_reference_moves_at_the_requested_speed() -> None:
    window = make_scenario("line-y3", speed_m_s=0.4).trajectory.window(0.0, 0.05, 15)
    np.testing.assert_allclose(window[:, SURGE], 0.4)
    np.testing.assert_allclose(window[:, NORTH], 0.02 * np.arange(1, 16))


def test_unknown_name_lists_the_valid_names() -> None:
    with pytest.raises(
        ValueError,
        match=r"unknown scenario 'square'.*line-y3, line-yx, "
        "broken-line, rectangle",
    ):
        make_scenario("square")


def test_bad_speed_is_rejected() -> None:
    with pytest.raises(TrajectoryError, match="speed_m_s"):
        make_scenario("rectangle", speed_m_s=0.0)
