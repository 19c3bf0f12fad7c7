"""Reference paths and the time-parameterised reference trajectory of the paper.

Frame: local NED, x = north (m), y = east (m), heading from north, positive clockwise
seen from above, so x' = u cos(theta), y' = u sin(theta), theta' = r (eq. 1-3).

A :class:`Path` is a chain of :class:`PathPiece` (straight segments and circular arcs)
parameterised by arc length s. On a piece with start heading h0 and curvature k the
heading is h(s) = h0 + k s and the position is the closed form

    p(s) = p0 + s * sinc(k s / 2) * [cos(h0 + k s / 2), sin(h0 + k s / 2)]

(the chord of the arc): exact for arcs, p0 + s [cos h0, sin h0] for lines (k = 0).
Headings are unwrapped along the path, so they are continuous wherever the path is
smooth and step by the shortest signed turn at a sharp corner.

:class:`ReferenceTrajectory` moves a reference point along a path at constant speed and
returns the reference states eta_ref(k+1) ... eta_ref(k+Np) of eq. 14 that the MPC
tracks, with the surge speed and yaw rate that go with them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import overload

import numpy as np
import numpy.typing as npt

from asr_autopilot.angles import wrap_pi
from asr_autopilot.errors import AsrError, DimensionError

FloatArray = npt.NDArray[np.float64]

_TWO_PI = 2.0 * math.pi
# Pieces must join within this distance (m); polyline construction joins them exactly,
# so this only absorbs rounding in hand-built or transformed pieces.
_JOIN_TOLERANCE_M = 1e-6
# A segment may be used up completely by its two fillets; allow this relative slack so
# that radii computed as "the largest that fits" are accepted despite rounding.
_FIT_RELATIVE_SLACK = 1e-9

# Columns of the reference state returned by ReferenceTrajectory.window() and .at().
NORTH, EAST, HEADING, SURGE, YAW_RATE = range(5)
"""Column indices of a reference state row: north_m, east_m, heading_rad,
surge_speed_m_s, yaw_rate_rad_s."""


class TrajectoryError(AsrError, ValueError):
    """A path or reference trajectory cannot be built from the given geometry or speed."""


@overload
def wrap_angle(angle_rad: float) -> float: ...
@overload
def wrap_angle(angle_rad: FloatArray | Sequence[float]) -> FloatArray: ...
def wrap_angle(angle_rad: float | FloatArray | Sequence[float]) -> float | FloatArray:
    """Wrap an angle (rad) to [-pi, pi); scalars give a float, arrays an array."""
    if np.ndim(angle_rad) == 0:
        return wrap_pi(float(angle_rad))  # type: ignore[arg-type]
    angles = np.asarray(angle_rad, dtype=np.float64)
    wrapped_array = np.mod(angles + math.pi, _TWO_PI) - math.pi
    return np.where(wrapped_array >= math.pi, wrapped_array - _TWO_PI, wrapped_array)


@overload
def angle_diff(a_rad: float, b_rad: float) -> float: ...
@overload
def angle_diff(
    a_rad: FloatArray | Sequence[float], b_rad: FloatArray | Sequence[float] | float
) -> FloatArray: ...
@overload
def angle_diff(a_rad: float, b_rad: FloatArray | Sequence[float]) -> FloatArray: ...
def angle_diff(
    a_rad: FloatArray | Sequence[float] | float, b_rad: FloatArray | Sequence[float] | float
) -> float | FloatArray:
    """Shortest signed difference a - b (rad), in [-pi, pi); positive when a is clockwise of b."""
    if np.ndim(a_rad) == 0 and np.ndim(b_rad) == 0:
        return wrap_angle(float(a_rad) - float(b_rad))  # type: ignore[arg-type]
    return wrap_angle(np.asarray(a_rad, dtype=np.float64) - np.asarray(b_rad, dtype=np.float64))


def _right_normal(heading_rad: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Unit vector to starboard of heading: (north, east) = (-sin h, cos h)."""
    return -np.sin(heading_rad), np.cos(heading_rad)


@dataclass(frozen=True)
class PathPiece:
    """One piece of a :class:`Path`: a straight segment (curvature 0) or a circular arc.

    It starts at (start_north_m, start_east_m) with heading start_heading_rad and its
    heading changes by curvature_1_m per metre of arc length (positive = turning
    clockwise, to starboard; the radius is 1 / |curvature_1_m|).
    """

    start_north_m: float
    start_east_m: float
    start_heading_rad: float
    curvature_1_m: float
    length_m: float

    def __post_init__(self) -> None:
        values = (
            self.start_north_m,
            self.start_east_m,
            self.start_heading_rad,
            self.curvature_1_m,
            self.length_m,
        )
        if not all(math.isfinite(v) for v in values):
            raise TrajectoryError(f"path piece has a non-finite value: {self}")
        if self.length_m <= 0.0:
            raise TrajectoryError(f"path piece has non-positive length {self.length_m} m")

    @property
    def end_heading_rad(self) -> float:
        """Heading (rad, unwrapped) at the end of the piece."""
        return self.start_heading_rad + self.curvature_1_m * self.length_m

    def point_at(self, s_local_m: float) -> tuple[float, float]:
        """(north_m, east_m) at arc length s_local_m from the start of this piece."""
        half_turn = 0.5 * self.curvature_1_m * s_local_m
        if self.curvature_1_m == 0.0:
            chord = s_local_m
        else:
            chord = 2.0 * math.sin(half_turn) / self.curvature_1_m
        mid_heading = self.start_heading_rad + half_turn
        return (
            self.start_north_m + chord * math.cos(mid_heading),
            self.start_east_m + chord * math.sin(mid_heading),
        )


@dataclass(frozen=True)
class Projection:
    """The point of a path nearest to a query point.

    cross_track_m is the signed distance from the query point to that nearest point,
    positive when the query point lies to starboard (right) of the path direction.
    heading_rad is the path heading there, as :meth:`Path.sample` gives it at s_m.
    """

    s_m: float
    cross_track_m: float
    heading_rad: float
    north_m: float
    east_m: float


@dataclass(frozen=True, eq=False)
class _PieceTable:
    """The pieces of a path packed into arrays for vectorised sampling and projection."""

    # (7, m) rows: start arc length, start north, start east, start heading, curvature,
    # 1 for a line else 0, 1/curvature for an arc else 0; one take() gathers every
    # per-sample parameter at once (the hot path).
    params: FloatArray
    breaks_m: FloatArray  # start arc lengths of pieces 1..m-1, for searchsorted
    length_m: FloatArray  # (m,) piece lengths
    start_normal: tuple[FloatArray, FloatArray]  # side test at a piece's start point
    end_normal: tuple[FloatArray, FloatArray]  # side test at a piece's end point
    total_length_m: float
    lap_heading_rad: float  # heading gained per lap of a closed path (2 pi * winding)


@dataclass(frozen=True)
class Path:
    """A planar path: a chain of straight segments and circular arcs, optionally closed.

    Arc length s runs from 0 to length_m. Build one with :meth:`polyline` or
    :meth:`line`, or from pieces that join end to start (headings unwrapped: each piece
    starts within pi of where the previous one ended).
    """

    pieces: tuple[PathPiece, ...]
    closed: bool = False
    _table: _PieceTable = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        pieces = tuple(self.pieces)
        if not pieces:
            raise TrajectoryError("a path needs at least one piece")
        joins = list(itertools.pairwise(pieces))
        if self.closed:
            joins.append((pieces[-1], pieces[0]))
        for index, (before, after) in enumerate(joins):
            end_n, end_e = before.point_at(before.length_m)
            gap = math.hypot(after.start_north_m - end_n, after.start_east_m - end_e)
            if gap > _JOIN_TOLERANCE_M:
                raise TrajectoryError(
                    f"path pieces {index} and {index + 1} do not join: gap {gap} m"
                )
            if index < len(pieces) - 1:
                step = after.start_heading_rad - before.end_heading_rad
                if abs(step) > math.pi + 1e-9:
                    raise TrajectoryError(
                        f"path piece {index + 1} heading is not unwrapped: it starts "
                        f"{step} rad from where piece {index} ends (want |step| <= pi)"
                    )
        object.__setattr__(self, "pieces", pieces)
        object.__setattr__(self, "_table", _build_table(pieces, self.closed))

    @classmethod
    def polyline(
        cls,
        points: Sequence[tuple[float, float]],
        corner_radius_m: float = 0.0,
        closed: bool = False,
    ) -> Path:
        """Straight segments through (north_m, east_m) points, corners filleted at a radius.

        With corner_radius_m > 0 each interior corner (every corner of a closed path) is
        replaced by the tangent circular arc of that radius; with 0 corners are sharp.
        A closed path joins the last point back to the first (repeating the first point
        at the end is accepted); with fillets it starts where the first segment leaves
        the fillet at points[0], and ends with that fillet.
        """
        vertices = _polyline_vertices(points, closed)
        if not math.isfinite(corner_radius_m) or corner_radius_m < 0.0:
            raise TrajectoryError(f"corner_radius_m must be finite and >= 0, got {corner_radius_m}")
        ends = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
        starts = vertices if closed else vertices[:-1]
        deltas = ends - starts
        seg_lengths = np.hypot(deltas[:, 0], deltas[:, 1])
        zero_length = np.flatnonzero(seg_lengths == 0.0)
        if zero_length.size:
            i = int(zero_length[0])
            raise TrajectoryError(
                f"segment {i} from {tuple(starts[i].tolist())} to {tuple(ends[i].tolist())} "
                "has zero length"
            )
        seg_headings = np.arctan2(deltas[:, 1], deltas[:, 0])
        # turns[j] is the corner at the start of segment j (from segment j-1 into j);
        # an open path has no corner at its first point.
        turns = angle_diff(seg_headings, np.roll(seg_headings, 1))
        if not closed:
            turns[0] = 0.0
        tangent_m, trim_end = _fillet_trims(
            starts, ends, seg_lengths, turns, corner_radius_m, closed=closed
        )
        pieces: list[PathPiece] = []
        heading = float(seg_headings[0])
        for i in range(len(seg_lengths)):
            if i > 0:
                heading += float(turns[i])
            direction = deltas[i] / seg_lengths[i]
            line_start = starts[i] + tangent_m[i] * direction
            line_length = float(seg_lengths[i] - tangent_m[i] - trim_end[i])
            if line_length > _FIT_RELATIVE_SLACK * float(seg_lengths[i]):
                pieces.append(
                    PathPiece(float(line_start[0]), float(line_start[1]), heading, 0.0, line_length)
                )
            # turns[0] is 0 for an open path, so its last segment gets no fillet.
            corner_turn = float(turns[(i + 1) % len(seg_lengths)])
            if corner_radius_m > 0.0 and corner_turn != 0.0:
                arc_start = ends[i] - trim_end[i] * direction
                pieces.append(
                    PathPiece(
                        float(arc_start[0]),
                        float(arc_start[1]),
                        heading,
                        math.copysign(1.0 / corner_radius_m, corner_turn),
                        corner_radius_m * abs(corner_turn),
                    )
                )
        return cls(tuple(pieces), closed=closed)

    @classmethod
    def line(cls, start: tuple[float, float], end: tuple[float, float]) -> Path:
        """The straight segment from start to end, both (north_m, east_m)."""
        return cls.polyline([start, end])

    @property
    def length_m(self) -> float:
        """Total arc length (m); one lap for a closed path."""
        return self._table.total_length_m

    @property
    def lap_heading_rad(self) -> float:
        """Heading gained per lap of a closed path (+2 pi clockwise, -2 pi anticlockwise)."""
        return self._table.lap_heading_rad

    def sample(self, s_m: npt.ArrayLike) -> FloatArray:
        """Path state at arc lengths s_m: shape (n, 4) of north_m, east_m, heading_rad,
        curvature_1_m.

        A scalar gives one row. An open path clamps s to [0, length_m]; a closed path
        takes s modulo its length and adds lap_heading_rad per lap, so heading stays
        continuous lap after lap. At a sharp corner s gets the next segment's heading.
        """
        s = np.atleast_1d(np.asarray(s_m, dtype=np.float64))
        if s.ndim != 1:
            raise DimensionError(f"s_m must be a scalar or 1-D, got shape {s.shape}")
        if not np.all(np.isfinite(s)):
            raise TrajectoryError("s_m must be finite")
        north, east, heading, curvature = self._sample_columns(s)
        return np.stack((north, east, heading, curvature), axis=1)

    def _sample_columns(
        self, s: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Unchecked vectorised sampler behind sample() and the reference window."""
        table = self._table
        if self.closed:
            laps = np.floor(s * (1.0 / table.total_length_m))
            s = s - laps * table.total_length_m
        else:
            s = np.minimum(np.maximum(s, 0.0), table.total_length_m)
        index = np.searchsorted(table.breaks_m, s, side="right")
        s0, north0, east0, heading0, curvature, line_flag, inv_curvature = table.params.take(
            index, axis=1
        )
        s_local = s - s0
        half_turn = 0.5 * curvature * s_local
        # The chord formula without np.sinc (slow): s for a line, 2 sin(k s / 2) / k for
        # an arc, selected by the per-piece flags rather than a branch.
        chord = s_local * line_flag + 2.0 * np.sin(half_turn) * inv_curvature
        mid_heading = heading0 + half_turn
        heading = mid_heading + half_turn
        if self.closed:
            heading += laps * table.lap_heading_rad
        return (
            north0 + chord * np.cos(mid_heading),
            east0 + chord * np.sin(mid_heading),
            heading,
            curvature,
        )

    def nearest(self, north_m: float, east_m: float) -> Projection:
        """Project a point onto the path: the nearest point, its s and the signed distance.

        Every piece is searched (vectorised), arcs exactly; ties go to the smaller s.
        Beyond the ends of an open path the nearest point is the end point itself.
        """
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            raise TrajectoryError(f"point must be finite, got ({north_m}, {east_m})")
        table = self._table
        s0, north0, east0, heading0, curvature, line_flag, inv_curvature = table.params
        lengths = table.length_m
        # Straight pieces: clamp the projection onto the segment.
        along_line = np.clip(
            (north_m - north0) * np.cos(heading0) + (east_m - east0) * np.sin(heading0),
            0.0,
            lengths,
        )
        # Arcs: the circle point in the query point's direction from the centre, if it
        # lies within the arc's angular span; otherwise the angularly nearer end.
        is_arc = curvature != 0.0
        k = np.where(is_arc, curvature, 1.0)
        radius = 1.0 / np.abs(k)
        normal_n, normal_e = _right_normal(heading0)
        centre_n = north0 + normal_n / k
        centre_e = east0 + normal_e / k
        v_n = north_m - centre_n
        v_e = east_m - centre_e
        closest_heading = np.where(k > 0.0, np.arctan2(v_n, -v_e), np.arctan2(-v_n, v_e))
        span = lengths / radius
        offset = np.mod((closest_heading - heading0) * np.sign(k), _TWO_PI)
        beyond = np.where(offset - span < _TWO_PI - offset, lengths, 0.0)
        along_arc = np.where(offset <= span, offset * radius, beyond)
        s_local = np.where(is_arc, along_arc, along_line)

        half_turn = 0.5 * curvature * s_local
        chord = s_local * line_flag + 2.0 * np.sin(half_turn) * inv_curvature
        mid_heading = heading0 + half_turn
        q_n = north0 + chord * np.cos(mid_heading)
        q_e = east0 + chord * np.sin(mid_heading)
        distance = np.hypot(north_m - q_n, east_m - q_e)
        best = int(np.argmin(distance))

        u = float(s_local[best])
        if u <= 0.0:
            side_n, side_e = table.start_normal[0][best], table.start_normal[1][best]
        elif u >= float(lengths[best]):
            side_n, side_e = table.end_normal[0][best], table.end_normal[1][best]
        else:
            h = float(heading0[best] + 2.0 * half_turn[best])
            side_n, side_e = -math.sin(h), math.cos(h)
        point_n, point_e = float(q_n[best]), float(q_e[best])
        side = (north_m - point_n) * side_n + (east_m - point_e) * side_e
        s_m = float(s0[best]) + u
        if self.closed and s_m >= table.total_length_m:
            s_m -= table.total_length_m
        heading = float(self._sample_columns(np.array([s_m]))[2][0])
        return Projection(
            s_m=s_m,
            cross_track_m=math.copysign(float(distance[best]), 1.0 if side >= 0.0 else -1.0),
            heading_rad=heading,
            north_m=point_n,
            east_m=point_e,
        )


def _polyline_vertices(points: Sequence[tuple[float, float]], closed: bool) -> FloatArray:
    """Validated (m, 2) vertex array; a closed path's repeated first point is dropped."""
    try:
        vertices = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise DimensionError(f"points must be (north_m, east_m) pairs: {exc}") from exc
    if vertices.ndim != 2 or vertices.shape[1] != 2:
        raise DimensionError(
            f"points must have shape (n, 2) of (north_m, east_m), got {vertices.shape}"
        )
    if not np.all(np.isfinite(vertices)):
        raise TrajectoryError("points must be finite")
    if closed and len(vertices) > 1 and np.array_equal(vertices[0], vertices[-1]):
        vertices = vertices[:-1]
    min_points = 3 if closed else 2
    if len(vertices) < min_points:
        kind = "closed" if closed else "open"
        raise TrajectoryError(
            f"an {kind} path needs at least {min_points} distinct points, got {len(vertices)}"
        )
    return vertices


def _fillet_trims(
    starts: FloatArray,
    ends: FloatArray,
    seg_lengths: FloatArray,
    turns: FloatArray,
    corner_radius_m: float,
    *,
    closed: bool,
) -> tuple[FloatArray, FloatArray]:
    """Length (m) each fillet takes off the start and the end of every segment.

    A fillet of radius R at a corner turning by delta touches both segments
    R tan(|delta| / 2) from the vertex; the two fillets of a segment must fit in it.
    """
    tangent_m = np.zeros_like(turns)
    if corner_radius_m > 0.0:
        reversal = np.flatnonzero(np.abs(turns) >= math.pi - 1e-12)
        if reversal.size:
            corner_point = tuple(starts[int(reversal[0])].tolist())
            raise TrajectoryError(
                f"cannot fillet the corner at {corner_point}: the path reverses there"
            )
        tangent_m = corner_radius_m * np.tan(0.5 * np.abs(turns))
    # tangent_m[j] shortens segment j at its start and segment j-1 at its end.
    trim_end = np.roll(tangent_m, -1) if closed else np.append(tangent_m[1:], 0.0)
    needed = tangent_m + trim_end
    too_long = np.flatnonzero(needed > seg_lengths * (1.0 + _FIT_RELATIVE_SLACK))
    if too_long.size:
        fit = np.divide(
            seg_lengths * corner_radius_m,
            needed,
            out=np.full_like(needed, np.inf),
            where=needed > 0.0,
        )
        i = int(too_long[0])
        raise TrajectoryError(
            f"corner radius {corner_radius_m} m too large: segment {i} from "
            f"{tuple(starts[i].tolist())} to {tuple(ends[i].tolist())} is "
            f"{seg_lengths[i]:.6g} m long but its fillets need {needed[i]:.6g} m; "
            f"the largest radius that fits is {float(np.min(fit)):.6g} m"
        )
    return tangent_m, trim_end


def _build_table(pieces: tuple[PathPiece, ...], closed: bool) -> _PieceTable:
    """Pack pieces into arrays and precompute what sampling and projection need."""
    lengths = np.array([p.length_m for p in pieces])
    starts_m = np.concatenate(([0.0], np.cumsum(lengths)[:-1]))
    params = np.array(
        [
            (
                s0,
                p.start_north_m,
                p.start_east_m,
                p.start_heading_rad,
                p.curvature_1_m,
                1.0 if p.curvature_1_m == 0.0 else 0.0,
                0.0 if p.curvature_1_m == 0.0 else 1.0 / p.curvature_1_m,
            )
            for s0, p in zip(starts_m, pieces, strict=True)
        ],
        dtype=np.float64,
    ).T.copy()
    start_h = params[3]
    end_h = np.array([p.end_heading_rad for p in pieces])
    total = float(np.sum(lengths))
    lap_heading = 0.0
    if closed:
        closing_turn = angle_diff(float(start_h[0]), float(end_h[-1]))
        # The sum of turns round a closed path is a whole number of turns; round away
        # the accumulated float error so laps stay exactly 2 pi apart.
        raw = float(end_h[-1]) + closing_turn - float(start_h[0])
        lap_heading = _TWO_PI * round(raw / _TWO_PI)
    # Side test at a junction: at a sharp corner the nearest point can be the vertex
    # itself, where neither segment's normal alone decides the side (a point on the
    # extension of one segment), so use the sum of the normals on both sides.
    prev_end_h = np.roll(end_h, 1)
    next_start_h = np.roll(start_h, -1)
    if not closed:
        prev_end_h[0] = start_h[0]
        next_start_h[-1] = end_h[-1]
    sn, se = _right_normal(start_h)
    pn, pe = _right_normal(prev_end_h)
    en, ee = _right_normal(end_h)
    nn, ne = _right_normal(next_start_h)
    return _PieceTable(
        params=params,
        breaks_m=starts_m[1:].copy(),
        length_m=lengths,
        start_normal=(sn + pn, se + pe),
        end_normal=(en + nn, ee + ne),
        total_length_m=total,
        lap_heading_rad=lap_heading,
    )


@dataclass(frozen=True)
class ReferenceTrajectory:
    """A reference point moving along a path at constant speed (the paper's trajectory).

    s(t) = speed_m_s * (t - start_time_s), held at 0 before the start. An open path's
    reference stops at the end and holds there with zero speed; a closed path loops
    forever. The reference moves (surge = speed_m_s) for start_time_s <= t < end, and
    is at rest (surge 0, yaw rate 0) before the start and after an open path's end.
    """

    path: Path
    speed_m_s: float
    start_time_s: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.path, Path):
            raise TypeError(f"path must be a Path, got {type(self.path).__name__}")
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s > 0.0):
            raise TrajectoryError(f"speed_m_s must be positive and finite, got {self.speed_m_s}")
        if not math.isfinite(self.start_time_s):
            raise TrajectoryError(f"start_time_s must be finite, got {self.start_time_s}")

    @property
    def duration_s(self) -> float:
        """Time (s) to run the path once: to the end of an open path, one lap if closed."""
        return self.path.length_m / self.speed_m_s

    def finished(self, t_s: float) -> bool:
        """True once the reference of an open path has reached its end (never if closed)."""
        return (not self.path.closed) and self.speed_m_s * (
            t_s - self.start_time_s
        ) >= self.path.length_m

    def window(self, t_s: float, dt_s: float, n: int) -> FloatArray:
        """Reference states at t_s + dt_s, ..., t_s + n dt_s (eta_ref(k+1..k+Np), eq. 14).

        Shape (n, 5); columns north_m, east_m, heading_rad (unwrapped), surge_speed_m_s,
        yaw_rate_rad_s (speed * curvature; 0 at sharp corners and at rest).
        """
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            raise TrajectoryError(f"dt_s must be positive and finite, got {dt_s}")
        if n < 1:
            raise TrajectoryError(f"n must be at least 1, got {n}")
        if not math.isfinite(t_s):
            raise TrajectoryError(f"t_s must be finite, got {t_s}")
        offsets = np.arange(1.0, n + 1.0)
        s_raw = (self.speed_m_s * dt_s) * offsets + self.speed_m_s * (t_s - self.start_time_s)
        return self._states(s_raw)

    def at(self, t_s: float) -> FloatArray:
        """Reference state at t_s exactly, shape (5,), columns as in :meth:`window`."""
        if not math.isfinite(t_s):
            raise TrajectoryError(f"t_s must be finite, got {t_s}")
        row: FloatArray = self._states(np.array([self.speed_m_s * (t_s - self.start_time_s)]))[0]
        return row

    def _states(self, s_raw: FloatArray) -> FloatArray:
        """Reference rows for raw (unclamped) arc lengths s = speed * (t - start)."""
        path = self.path
        started = s_raw >= 0.0
        moving = started if path.closed else started & (s_raw < path.length_m)
        north, east, heading, curvature = path._sample_columns(np.maximum(s_raw, 0.0))
        out = np.empty((s_raw.shape[0], 5))
        out[:, NORTH] = north
        out[:, EAST] = east
        out[:, HEADING] = heading
        speed = moving * self.speed_m_s
        out[:, SURGE] = speed
        out[:, YAW_RATE] = speed * curvature
        return out
