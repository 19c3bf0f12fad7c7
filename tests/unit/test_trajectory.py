"""Tests of asr_autopilot.guidance.trajectory against closed-form answers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from asr_autopilot.errors import DimensionError
from asr_autopilot.guidance.trajectory import (
    EAST,
    HEADING,
    NORTH,
    SURGE,
    YAW_RATE,
    Path,
    PathPiece,
    Projection,
    ReferenceTrajectory,
    TrajectoryError,
    angle_diff,
    wrap_angle,
)

PI = math.pi
SQRT2 = math.sqrt(2.0)

# ---------------------------------------------------------------- wrap_angle / angle_diff


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (0.0, 0.0),
        (PI, -PI),
        (-PI, -PI),
        (3.0 * PI, -PI),
        (2.0 * PI, 0.0),
        (-2.0 * PI, 0.0),
        (PI / 2.0, PI / 2.0),
        (-PI / 2.0 - 2.0 * PI, -PI / 2.0),
        (7.0, 7.0 - 2.0 * PI),
    ],
)
def test_wrap_angle_maps_into_half_open_interval(angle: float, wrapped: float) -> None:
    # given an angle, when wrapped, then it lands in [-pi, pi) on the same direction
    assert wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)
    assert wrap_angle(np.array([angle]))[0] == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_never_returns_plus_pi_even_after_rounding() -> None:
    # given angles just below -pi whose modulo rounds to exactly 2 pi
    tiny = np.array([-PI - 1e-16, -1e-17, -3.0 * PI - 1e-15])
    # then the result is still inside [-pi, pi)
    for value in [*tiny.tolist(), *wrap_angle(tiny).tolist()]:
        wrapped = wrap_angle(value)
        assert -PI <= wrapped < PI
    assert np.all(wrap_angle(tiny) < PI)


def test_wrap_angle_scalar_is_float_and_sequence_is_array() -> None:
    assert isinstance(wrap_angle(1.0), float)
    out = wrap_angle([0.0, 4.0])
    assert isinstance(out, np.ndarray)
    np.testing.assert_allclose(out, [0.0, 4.0 - 2.0 * PI])


@pytest.mark.parametrize(
    ("a", "b", "diff"),
    [
        (0.1, 2.0 * PI - 0.1, 0.2),
        (-3.0 * PI / 4.0, 3.0 * PI / 4.0, PI / 2.0),
        (3.0 * PI / 4.0, -3.0 * PI / 4.0, -PI / 2.0),
        (PI / 2.0, -PI / 2.0, -PI),
        (5.0 * PI, 0.0, -PI),
        (1.0, 1.0, 0.0),
    ],
)
def test_angle_diff_is_shortest_signed_turn(a: float, b: float, diff: float) -> None:
    # positive means a is clockwise of b
    assert angle_diff(a, b) == pytest.approx(diff, abs=1e-12)
    np.testing.assert_allclose(angle_diff(np.array([a]), np.array([b])), [diff], atol=1e-12)


@given(st.floats(-100.0, 100.0, allow_nan=False), st.floats(-100.0, 100.0, allow_nan=False))
def test_angle_diff_differs_from_plain_difference_by_whole_turns(a: float, b: float) -> None:
    diff = angle_diff(a, b)
    assert -PI <= diff < PI
    turns = (a - b - diff) / (2.0 * PI)
    assert turns == pytest.approx(round(turns), abs=1e-9)


# ---------------------------------------------------------------- straight line


def test_line_samples_positions_heading_and_zero_curvature() -> None:
    # given the line y = x from the origin
    path = Path.line((0.0, 0.0), (15.0, 15.0))
    # when sampled at s = 0, 5 sqrt 2 and the end
    rows = path.sample([0.0, 5.0 * SQRT2, 15.0 * SQRT2])
    # then the points lie on y = x, heading north-east (pi/4), curvature 0
    np.testing.assert_allclose(rows[:, 0], [0.0, 5.0, 15.0], atol=1e-12)
    np.testing.assert_allclose(rows[:, 1], [0.0, 5.0, 15.0], atol=1e-12)
    np.testing.assert_allclose(rows[:, 2], PI / 4.0)
    np.testing.assert_allclose(rows[:, 3], 0.0)
    assert path.length_m == pytest.approx(15.0 * SQRT2)


def test_open_path_sample_clamps_to_its_ends() -> None:
    path = Path.line((0.0, 3.0), (20.0, 3.0))
    rows = path.sample([-5.0, 25.0])
    np.testing.assert_allclose(rows[:, :3], [[0.0, 3.0, 0.0], [20.0, 3.0, 0.0]])


def test_sample_of_scalar_gives_one_row() -> None:
    rows = Path.line((0.0, 3.0), (20.0, 3.0)).sample(4.0)
    assert rows.shape == (1, 4)
    np.testing.assert_allclose(rows[0], [4.0, 3.0, 0.0, 0.0])


def test_window_on_line_gives_eta_ref_k_plus_1_to_k_plus_np() -> None:
    # given the line y = 3 followed north at 0.25 m/s
    trajectory = ReferenceTrajectory(Path.line((0.0, 3.0), (20.0, 3.0)), 0.25)
    # when the window is taken at t = 4 s with T = 0.05 s, Np = 15
    window = trajectory.window(4.0, 0.05, 15)
    # then row j holds the reference at t + (j + 1) T: s = 1 + 0.0125 (j + 1)
    k = np.arange(1, 16)
    assert window.shape == (15, 5)
    np.testing.assert_allclose(window[:, NORTH], 1.0 + 0.0125 * k, atol=1e-12)
    np.testing.assert_allclose(window[:, EAST], 3.0)
    np.testing.assert_allclose(window[:, HEADING], 0.0)
    np.testing.assert_allclose(window[:, SURGE], 0.25)
    np.testing.assert_allclose(window[:, YAW_RATE], 0.0)
    np.testing.assert_allclose(trajectory.at(4.0), [1.0, 3.0, 0.0, 0.25, 0.0])


def test_reference_holds_at_start_before_start_time() -> None:
    # given a reference that starts at t = 10 s
    trajectory = ReferenceTrajectory(Path.line((0.0, 3.0), (20.0, 3.0)), 0.5, start_time_s=10.0)
    # then before the start it holds at the first point, at rest
    np.testing.assert_allclose(trajectory.at(5.0), [0.0, 3.0, 0.0, 0.0, 0.0])
    # and from the start it moves
    np.testing.assert_allclose(trajectory.at(10.0), [0.0, 3.0, 0.0, 0.5, 0.0])
    np.testing.assert_allclose(trajectory.at(12.0), [1.0, 3.0, 0.0, 0.5, 0.0])
    window = trajectory.window(9.9, 0.05, 4)
    np.testing.assert_allclose(window[:, NORTH], [0.0, 0.0, 0.025, 0.05], atol=1e-12)
    np.testing.assert_allclose(window[:, SURGE], [0.0, 0.5, 0.5, 0.5])


def test_open_reference_stops_at_the_end_with_zero_speed() -> None:
    # given a 20 m line at 0.25 m/s: it ends at t = 80 s
    trajectory = ReferenceTrajectory(Path.line((0.0, 3.0), (20.0, 3.0)), 0.25)
    assert trajectory.duration_s == pytest.approx(80.0)
    # when the window straddles the end
    window = trajectory.window(79.9, 0.05, 4)
    # then the point holds at the end and the reference speed drops to 0
    np.testing.assert_allclose(window[:, NORTH], [19.9875, 20.0, 20.0, 20.0], atol=1e-9)
    np.testing.assert_allclose(window[:, SURGE], [0.25, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(trajectory.at(500.0), [20.0, 3.0, 0.0, 0.0, 0.0])
    assert not trajectory.finished(79.9)
    assert trajectory.finished(80.0)
    assert trajectory.finished(1e6)


# ---------------------------------------------------------------- sharp corners


@pytest.mark.parametrize(
    ("points", "headings"),
    [
        # north then east: a right (clockwise) turn, heading +pi/2
        ([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], (0.0, PI / 2.0)),
        # north then west: a left turn, heading -pi/2
        ([(0.0, 0.0), (10.0, 0.0), (10.0, -10.0)], (0.0, -PI / 2.0)),
        # south then west: across the +-pi seam, still the short way (+pi/2)
        ([(0.0, 0.0), (-10.0, 0.0), (-10.0, -10.0)], (PI, 3.0 * PI / 2.0)),
    ],
)
def test_sharp_corner_steps_heading_by_shortest_signed_turn(
    points: list[tuple[float, float]], headings: tuple[float, float]
) -> None:
    path = Path.polyline(points)
    rows = path.sample([5.0, 10.0 - 1e-9, 10.0, 15.0])
    np.testing.assert_allclose(rows[:, 2], [headings[0], headings[0], headings[1], headings[1]])
    # the corner is a vertex, not an arc: curvature is 0 everywhere
    np.testing.assert_allclose(rows[:, 3], 0.0)
    np.testing.assert_allclose(rows[2, :2], points[1], atol=1e-12)


def test_sharp_corner_reference_has_zero_yaw_rate() -> None:
    trajectory = ReferenceTrajectory(Path.polyline([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)]), 1.0)
    window = trajectory.window(9.5, 0.1, 10)
    np.testing.assert_allclose(window[:, YAW_RATE], 0.0)
    assert window[0, HEADING] == 0.0
    assert window[-1, HEADING] == pytest.approx(PI / 2.0)


@pytest.mark.parametrize(
    ("point", "s_m", "cross_track_m"),
    [
        ((5.0, 2.0), 5.0, 2.0),  # east of a north-going line: starboard, positive
        ((5.0, -2.0), 5.0, -2.0),  # west: port, negative
        ((5.0, 0.0), 5.0, 0.0),
        ((-3.0, 4.0), 0.0, 5.0),  # before the start: distance to the start point
        ((13.0, -4.0), 10.0, -5.0),  # beyond the end
    ],
)
def test_nearest_on_north_line_signs_cross_track_positive_to_starboard(
    point: tuple[float, float], s_m: float, cross_track_m: float
) -> None:
    projection = Path.line((0.0, 0.0), (10.0, 0.0)).nearest(*point)
    assert projection.s_m == pytest.approx(s_m)
    assert projection.cross_track_m == pytest.approx(cross_track_m)
    assert projection.heading_rad == 0.0


def test_nearest_on_east_going_line_starboard_is_south() -> None:
    projection = Path.line((0.0, 0.0), (0.0, 10.0)).nearest(-1.0, 5.0)
    assert projection == Projection(
        s_m=pytest.approx(5.0),  # type: ignore[arg-type]
        cross_track_m=pytest.approx(1.0),  # type: ignore[arg-type]
        heading_rad=pytest.approx(PI / 2.0),  # type: ignore[arg-type]
        north_m=pytest.approx(0.0, abs=1e-12),  # type: ignore[arg-type]
        east_m=pytest.approx(5.0),  # type: ignore[arg-type]
    )


@pytest.mark.parametrize(
    ("point", "s_m", "cross_track_m", "nearest_point"),
    [
        # outside a right turn the vertex is nearest and the point is to port
        ((12.0, -1.0), 10.0, -math.sqrt(5.0), (10.0, 0.0)),
        # on the extension of the first segment: still outside, still port
        ((11.0, 0.0), 10.0, -1.0, (10.0, 0.0)),
        # on the extension of the second segment backwards: outside, port
        ((10.0, -2.0), 10.0, -2.0, (10.0, 0.0)),
        # inside the corner, nearer the first segment
        ((8.0, 1.0), 8.0, 1.0, (8.0, 0.0)),
        # inside the corner, nearer the second segment (east-going: starboard is south)
        ((9.5, 3.0), 13.0, 0.5, (10.0, 3.0)),
    ],
)
def test_nearest_around_a_sharp_corner(
    point: tuple[float, float],
    s_m: float,
    cross_track_m: float,
    nearest_point: tuple[float, float],
) -> None:
    # given north 10 m then east 10 m (a right turn at (10, 0))
    path = Path.polyline([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)])
    projection = path.nearest(*point)
    assert projection.s_m == pytest.approx(s_m)
    assert projection.cross_track_m == pytest.approx(cross_track_m)
    assert (projection.north_m, projection.east_m) == pytest.approx(nearest_point)


# ---------------------------------------------------------------- fillets


def _right_turn_with_fillet(radius_m: float = 2.0) -> Path:
    return Path.polyline([(0.0, 0.0), (10.0, 0.0), (10.0, 10.0)], corner_radius_m=radius_m)


def test_fillet_length_is_shortened_segments_plus_arc() -> None:
    # a 90 degree corner with R = 2 trims R tan(45 deg) = 2 m from each segment
    path = _right_turn_with_fillet(2.0)
    assert path.length_m == pytest.approx(8.0 + 8.0 + 2.0 * PI / 2.0)
    assert [p.curvature_1_m for p in path.pieces] == [0.0, 0.5, 0.0]


def test_fillet_arc_geometry_is_exact() -> None:
    path = _right_turn_with_fillet(2.0)
    # the arc's centre is (8, 2); half way round it heads north-east
    rows = path.sample([8.0, 8.0 + PI / 2.0, 8.0 + PI])
    np.testing.assert_allclose(rows[0], [8.0, 0.0, 0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(rows[1], [8.0 + SQRT2, 2.0 - SQRT2, PI / 4.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(rows[2, :3], [10.0, 2.0, PI / 2.0], atol=1e-12)


def test_fillet_heading_is_continuous_and_curvature_is_one_over_r() -> None:
    path = _right_turn_with_fillet(2.0)
    s = np.linspace(0.0, path.length_m, 4001)
    rows = path.sample(s)
    ds = s[1] - s[0]
    # heading changes at most |kappa| ds per step: no steps anywhere
    assert np.max(np.abs(np.diff(rows[:, 2]))) <= 0.5 * ds + 1e-12
    on_arc = (s > 8.0) & (s < 8.0 + PI)
    np.testing.assert_allclose(np.abs(rows[on_arc, 3]), 0.5)
    np.testing.assert_allclose(rows[~on_arc & (s != 8.0), 3], 0.0)


@pytest.mark.parametrize(
    ("end", "sign"),
    [((10.0, 10.0), 1.0), ((10.0, -10.0), -1.0)],  # right (clockwise) turn positive
)
def test_fillet_yaw_rate_in_window_is_speed_over_radius(
    end: tuple[float, float], sign: float
) -> None:
    path = Path.polyline([(0.0, 0.0), (10.0, 0.0), end], corner_radius_m=2.0)
    trajectory = ReferenceTrajectory(path, 0.25)
    # the arc spans s in (8, 8 + pi): t in (32, 32 + 4 pi) s
    window = trajectory.window(33.0, 0.05, 15)
    np.testing.assert_allclose(window[:, YAW_RATE], sign * 0.25 / 2.0)
    np.testing.assert_allclose(np.diff(window[:, HEADING]), sign * 0.25 * 0.05 / 2.0)


@pytest.mark.parametrize(
    ("radius_from_centre", "cross_track_m"),
    [(1.0, 1.0), (3.0, -1.0), (2.0, 0.0)],  # the centre of a right turn is to starboard
)
def test_nearest_on_arc_is_radial(radius_from_centre: float, cross_track_m: float) -> None:
    path = _right_turn_with_fillet(2.0)
    direction = (math.sin(PI / 4.0), -math.cos(PI / 4.0))
    point = (
        8.0 + radius_from_centre * direction[0],
        2.0 + radius_from_centre * direction[1],
    )
    projection = path.nearest(*point)
    assert projection.s_m == pytest.approx(8.0 + PI / 2.0)
    assert projection.cross_track_m == pytest.approx(cross_track_m, abs=1e-12)
    assert projection.heading_rad == pytest.approx(PI / 4.0)
    assert (projection.north_m, projection.east_m) == pytest.approx((8.0 + SQRT2, 2.0 - SQRT2))


def test_largest_fitting_radius_is_accepted_and_leaves_only_the_arc() -> None:
    path = _right_turn_with_fillet(10.0)
    assert len(path.pieces) == 1
    assert path.length_m == pytest.approx(10.0 * PI / 2.0)


def test_collinear_point_gets_no_fillet() -> None:
    path = Path.polyline([(0.0, 0.0), (5.0, 0.0), (10.0, 0.0)], corner_radius_m=1.0)
    assert path.length_m == pytest.approx(10.0)
    np.testing.assert_allclose(path.sample(np.linspace(0, 10, 11))[:, 2:], 0.0)


# ---------------------------------------------------------------- closed rectangle

_CLOCKWISE_SQUARE = [(2.0, 2.0), (-2.0, 2.0), (-2.0, -2.0), (2.0, -2.0)]


@pytest.mark.parametrize("radius_m", [0.0, 0.5])
def test_closed_square_heading_unwrapped_and_increasing_over_two_laps(radius_m: float) -> None:
    # given the clockwise square (north up, east right)
    path = Path.polyline(_CLOCKWISE_SQUARE, corner_radius_m=radius_m, closed=True)
    assert path.lap_heading_rad == pytest.approx(2.0 * PI)
    # when sampled over two laps
    s = np.linspace(0.0, 2.0 * path.length_m, 2001)
    rows = path.sample(s)
    # then heading never decreases, gains 2 pi per lap and positions are continuous
    assert np.all(np.diff(rows[:, 2]) >= -1e-12)
    lap_later = path.sample(s[:1001] + path.length_m)
    np.testing.assert_allclose(lap_later[:, :2], rows[:1001, :2], atol=1e-9)
    np.testing.assert_allclose(lap_later[:, 2], rows[:1001, 2] + 2.0 * PI, atol=1e-9)
    step = np.hypot(np.diff(rows[:, 0]), np.diff(rows[:, 1]))
    assert np.max(step) <= (s[1] - s[0]) * (1.0 + 1e-9)


def test_closed_square_sharp_corner_headings() -> None:
    path = Path.polyline(_CLOCKWISE_SQUARE, closed=True)
    assert path.length_m == pytest.approx(16.0)
    rows = path.sample([0.0, 4.0, 8.0, 12.0, 15.999, 16.0, 20.0])
    np.testing.assert_allclose(
        rows[:, 2], PI + np.array([0.0, 0.5, 1.0, 1.5, 1.5, 2.0, 2.5]) * PI, atol=1e-12
    )
    np.testing.assert_allclose(rows[[0, 5], :2], [[2.0, 2.0], [2.0, 2.0]], atol=1e-12)


def test_filleted_closed_path_starts_after_the_first_corner_fillet() -> None:
    path = Path.polyline(_CLOCKWISE_SQUARE, corner_radius_m=0.5, closed=True)
    np.testing.assert_allclose(path.sample(0.0)[0, :3], [1.5, 2.0, PI])
    assert path.length_m == pytest.approx(16.0 - 8 * 0.5 + 2.0 * PI * 0.5)


def test_closed_reference_loops_forever_with_continuous_heading() -> None:
    path = Path.polyline(_CLOCKWISE_SQUARE, corner_radius_m=0.5, closed=True)
    trajectory = ReferenceTrajectory(path, 0.25)
    assert trajectory.duration_s == pytest.approx(path.length_m / 0.25)
    lap = trajectory.duration_s
    window = trajectory.window(lap - 0.4, 0.05, 15)
    np.testing.assert_allclose(window[:, SURGE], 0.25)
    assert np.all(np.diff(window[:, HEADING]) >= 0.0)
    # across the lap boundary the reference moves 0.25 * 0.05 m per step, no jump
    steps = np.hypot(np.diff(window[:, NORTH]), np.diff(window[:, EAST]))
    assert np.max(steps) <= 0.0125 + 1e-12
    np.testing.assert_allclose(trajectory.at(3.0 * lap)[:2], trajectory.at(0.0)[:2], atol=1e-9)
    assert trajectory.at(3.0 * lap)[HEADING] == pytest.approx(PI + 3.0 * 2.0 * PI)
    assert not trajectory.finished(100.0 * lap)


def test_closing_point_repeated_is_accepted() -> None:
    repeated = Path.polyline([*_CLOCKWISE_SQUARE, _CLOCKWISE_SQUARE[0]], closed=True)
    assert repeated == Path.polyline(_CLOCKWISE_SQUARE, closed=True)


def test_anticlockwise_closed_path_loses_two_pi_per_lap() -> None:
    path = Path.polyline(list(reversed(_CLOCKWISE_SQUARE)), closed=True, corner_radius_m=1.0)
    assert path.lap_heading_rad == pytest.approx(-2.0 * PI)
    projection = path.nearest(0.0, 0.0)
    # the inside of an anticlockwise loop is to port
    assert projection.cross_track_m == pytest.approx(-2.0)


# ---------------------------------------------------------------- hand-built pieces


def test_path_from_pieces_line_then_arc() -> None:
    line = PathPiece(0.0, 0.0, 0.0, 0.0, 5.0)
    arc = PathPiece(5.0, 0.0, 0.0, -1.0, PI)  # radius 1, turning to port
    path = Path((line, arc))
    np.testing.assert_allclose(path.sample(5.0 + PI)[0], [5.0, -2.0, -PI, -1.0], atol=1e-12)


# ---------------------------------------------------------------- properties

_coordinate = st.floats(-20.0, 20.0, allow_nan=False, allow_infinity=False)


@st.composite
def _polylines(draw: st.DrawFn) -> Path:
    closed = draw(st.booleans())
    points = draw(
        st.lists(st.tuples(_coordinate, _coordinate), min_size=3 if closed else 2, max_size=7)
    )
    radius = draw(st.sampled_from([0.0, 0.0, 0.1, 0.5, 1.0]))
    ring = [*points, points[0]] if closed else points
    assume(all(math.dist(a, b) > 0.5 for a, b in itertools.pairwise(ring)))
    try:
        return Path.polyline(points, corner_radius_m=radius, closed=closed)
    except TrajectoryError:
        assume(False)
        raise


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("points", "kwargs", "match"),
    [
        ([(0.0, 0.0)], {}, "at least 2 distinct points"),
        ([(0.0, 0.0), (1.0, 0.0)], {"closed": True}, "at least 3 distinct points"),
        ([(0.0, 0.0), (0.0, 0.0), (1.0, 1.0)], {}, "segment 0 .* has zero length"),
        ([(0.0, 0.0), (1.0, 0.0), (1.0, 1.0)], {"corner_radius_m": 5.0}, "too large"),
        (
            [(0.0, 3.0), (15.0, 3.0), (15.0, -12.0), (0.0, -12.0)],
            {"corner_radius_m": 7.6},
            "largest radius that fits is 7.5 m",
        ),
        ([(0.0, 0.0), (10.0, 0.0), (0.0, 0.0)], {"corner_radius_m": 1.0}, "reverses"),
        ([(0.0, 0.0), (1.0, 0.0)], {"corner_radius_m": -1.0}, "corner_radius_m"),
        ([(0.0, 0.0), (math.nan, 0.0)], {}, "finite"),
    ],
)
def test_bad_geometry_raises(
    points: list[tuple[float, float]], kwargs: dict[str, float], match: str
) -> None:
    with pytest.raises(TrajectoryError, match=match):
        Path.polyline(points, **kwargs)  # type: ignore[arg-type]


def test_geometry_errors_are_value_errors() -> None:
    with pytest.raises(ValueError, match="at least 2"):
        Path.polyline([(0.0, 0.0)])


@pytest.mark.parametrize(
    "points",
    [[(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)], [0.0, 1.0], [[(0.0, 0.0)]], [(0.0, 0.0), (1.0,)]],
)
def test_badly_shaped_points_raise_dimension_error(points: object) -> None:
    with pytest.raises(DimensionError, match="points"):
        Path.polyline(points)  # type: ignore[arg-type]


def test_sample_of_2d_array_raises_dimension_error() -> None:
    with pytest.raises(DimensionError, match="1-D"):
        Path.line((0.0, 0.0), (1.0, 0.0)).sample(np.zeros((2, 2)))


@pytest.mark.parametrize("speed", [0.0, -0.25, math.nan, math.inf])
def test_non_positive_speed_raises(speed: float) -> None:
    with pytest.raises(TrajectoryError, match="speed_m_s must be positive"):
        ReferenceTrajectory(Path.line((0.0, 0.0), (1.0, 0.0)), speed)


@pytest.mark.parametrize(
    ("dt_s", "n", "match"), [(0.0, 15, "dt_s"), (-0.05, 15, "dt_s"), (0.05, 0, "n must")]
)
def test_bad_window_arguments_raise(dt_s: float, n: int, match: str) -> None:
    trajectory = ReferenceTrajectory(Path.line((0.0, 0.0), (1.0, 0.0)), 1.0)
    with pytest.raises(ValueError, match=match):
        trajectory.window(0.0, dt_s, n)


def test_pieces_that_do_not_join_raise() -> None:
    with pytest.raises(TrajectoryError, match="do not join"):
        Path((PathPiece(0.0, 0.0, 0.0, 0.0, 1.0), PathPiece(5.0, 0.0, 0.0, 0.0, 1.0)))


def test_zero_length_piece_raises() -> None:
    with pytest.raises(TrajectoryError, match="non-positive length"):
        PathPiece(0.0, 0.0, 0.0, 0.0, 0.0)
