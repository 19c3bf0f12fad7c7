"""A geofence as the fence mission type carries it: checked, placed about home, tested.

The items (MAV_MISSION_TYPE_FENCE; MAV_CMD 5000-5004 of common.xml), each at a latitude
and longitude (x, y in degE7, a global frame):

* NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION: one item per vertex, the vertices of
  one polygon sent one after the other, each with param1 = the polygon's vertex count
  (at least 3). The polygon must not cross itself.
* NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION: param1 = the radius, m.
* NAV_FENCE_RETURN_POINT: kept (a download gives it back), not used: a breach does what
  ``[failsafe] geofence_action`` says (hold, surface, disarm), not a return.

An inclusion zone's param2 is its *inclusion group* (common.xml: "Vehicle must be inside
ALL inclusion zones in a single group, vehicle must be inside at least one group"); the
same on every vertex of a polygon, NaN meaning 0. So a fence is breached when the
position is

    inside any exclusion zone, or
    (there is an inclusion zone and) in every inclusion group outside one of its zones.

With every zone in group 0, as QGroundControl and MAVSDK upload them, that is
ArduPilot's default (AC_PolyFence_loader::breached: outside any inclusion zone is a
breach); PX4 (Geofence::checkPolygons) and ArduPilot with FENCE_OPTIONS bit 1
(INCLUSION_UNION) take the union instead: put the zones in groups 0, 1, 2, ... for that.

:func:`check_fence` says what is wrong with a fence as the MAV_MISSION_RESULT a vehicle
answers it with (the codes ArduPilot's MissionItemProtocol_Fence uses: UNSUPPORTED_FRAME
for a frame that is not global, INVALID_PARAM1 for a vertex count it cannot take).
:meth:`Fence.about` places the zones on home's tangent plane (local NED, the
:mod:`asr_autopilot.geodesy` transform), where :meth:`LocalFence.breached` tests a
point: a polygon by the crossing number (a horizontal ray from the point crosses its
edges an odd number of times when inside), a circle by the distance to its centre (its
rim counts as inside, as ArduPilot's ``diff_cm > radius`` test has it).
:meth:`LocalFence.clearance_m` is how far inside the fence a point is (negative: how
far outside), which the geofence failsafe triggers and clears on; :func:`within_geofence`
is whether a point may be flown to (a reposition's check: the radius and the fence).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from asr_autopilot.geodesy import geodetic_to_ned
from asr_autopilot.mavlink_numbers import FenceCommand, MissionResult
from asr_autopilot.mission.items import MAX_ITEMS, MissionItem, MissionItemError
from asr_autopilot.mission.wire import LAT_LIMIT_E7, LON_LIMIT_E7, is_global

FloatArray = npt.NDArray[np.float64]

#: Largest circle radius accepted, m (beyond it the tangent plane about home bends away).
MAX_RADIUS_M = 100_000.0
#: Largest inclusion group accepted (param2).
MAX_GROUP = 255
#: Narrowest a polygon may be, m: its area over its longest edge. Thinner, its vertices
#: are on one line but for degE7's rounding (1e-7 deg is 1.1 cm of latitude).
MIN_WIDTH_M = 0.02

_POLYGON_COMMANDS = frozenset(
    {
        FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        FenceCommand.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    }
)
_INCLUSION_COMMANDS = frozenset(
    {FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION, FenceCommand.NAV_FENCE_CIRCLE_INCLUSION}
)


@dataclass(frozen=True)
class Polygon:
    """A polygon zone: its vertices in order, (lat_deg, lon_deg)."""

    inclusion: bool
    group: int
    """Inclusion group (0 for an exclusion zone)."""
    vertices_deg: tuple[tuple[float, float], ...]
    seq: int
    """Seq of its first vertex item."""


@dataclass(frozen=True)
class Circle:
    """A circle zone about ``center_deg`` (lat_deg, lon_deg)."""

    inclusion: bool
    group: int
    center_deg: tuple[float, float]
    radius_m: float
    seq: int


Zone = Polygon | Circle


@dataclass(frozen=True)
class Fence:
    """The zones of a checked fence, in the order of their items."""

    zones: tuple[Zone, ...] = ()
    return_point_deg: tuple[float, float] | None = None
    """The NAV_FENCE_RETURN_POINT, if any (carried, not used)."""

    @classmethod
    def from_items(cls, items: Sequence[MissionItem]) -> Fence:
        """The fence ``items`` describe (raises :class:`MissionItemError`)."""
        return _build(items)

    def about(self, home_lat_deg: float, home_lon_deg: float) -> LocalFence:
        """The zones in local NED about home (north, east on home's tangent plane)."""
        zones: list[LocalZone] = []
        for zone in self.zones:
            if isinstance(zone, Polygon):
                ned = [geodetic_to_ned(*v, home_lat_deg, home_lon_deg) for v in zone.vertices_deg]
                zones.append(
                    LocalPolygon(zone.inclusion, zone.group, np.array(ned, dtype=np.float64))
                )
            else:
                north_m, east_m = geodetic_to_ned(*zone.center_deg, home_lat_deg, home_lon_deg)
                zones.append(
                    LocalCircle(zone.inclusion, zone.group, north_m, east_m, zone.radius_m)
                )
        return LocalFence(tuple(zones))


@dataclass(frozen=True)
class LocalPolygon:
    """A polygon zone in local NED about home."""

    inclusion: bool
    group: int
    ne_m: FloatArray
    """Vertices as rows (north_m, east_m)."""

    def contains(self, north_m: float, east_m: float) -> bool:
        """Crossing number of a ray from the point towards +east: odd is inside."""
        n_i, e_i = self.ne_m[:, 0], self.ne_m[:, 1]
        n_j, e_j = np.roll(n_i, 1), np.roll(e_i, 1)
        straddles = (n_i > north_m) != (n_j > north_m)
        # East of the edge where it crosses the point's north (only where it does cross).
        dn = np.where(straddles, n_j - n_i, 1.0)
        e_cross = e_i + (e_j - e_i) * (north_m - n_i) / dn
        return bool(np.count_nonzero(straddles & (east_m < e_cross)) % 2 == 1)

    def clearance_m(self, north_m: float, east_m: float) -> float:
        """How far the point is on the allowed side of the boundary, m (negative: on the
        forbidden side): the distance to the nearest edge, signed by :meth:`contains`."""
        a = self.ne_m
        ab = np.roll(a, -1, axis=0) - a
        p = np.array([north_m, east_m])
        length2 = np.einsum("ij,ij->i", ab, ab)
        # The nearest point of each edge a + t ab, t in [0, 1].
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(length2 > 0, length2, 1.0), 0, 1)
        gap = p - (a + t[:, None] * ab)
        distance_m = float(np.min(np.hypot(gap[:, 0], gap[:, 1])))
        inside = self.contains(north_m, east_m)
        return distance_m if inside == self.inclusion else -distance_m


@dataclass(frozen=True)
class LocalCircle:
    """A circle zone in local NED about home."""

    inclusion: bool
    group: int
    north_m: float
    east_m: float
    radius_m: float

    def contains(self, north_m: float, east_m: float) -> bool:
        """Within the radius of the centre (the rim included)."""
        return math.hypot(north_m - self.north_m, east_m - self.east_m) <= self.radius_m

    def clearance_m(self, north_m: float, east_m: float) -> float:
        """How far the point is on the allowed side of the rim, m (negative: forbidden)."""
        inside_m = self.radius_m - math.hypot(north_m - self.north_m, east_m - self.east_m)
        return inside_m if self.inclusion else -inside_m


LocalZone = LocalPolygon | LocalCircle


@dataclass(frozen=True)
class LocalFence:
    """A fence placed about home: what the failsafe tests each step."""

    zones: tuple[LocalZone, ...] = ()
    _groups: tuple[tuple[LocalZone, ...], ...] = field(init=False, repr=False, compare=False)
    """The inclusion zones by group."""

    def __post_init__(self) -> None:
        groups: dict[int, list[LocalZone]] = {}
        for zone in self.zones:
            if zone.inclusion:
                groups.setdefault(zone.group, []).append(zone)
        object.__setattr__(self, "_groups", tuple(tuple(g) for g in groups.values()))

    @property
    def empty(self) -> bool:
        """No zone at all: nothing can be breached."""
        return not self.zones

    def clearance_m(self, north_m: float, east_m: float) -> float:
        """How far inside the fence the point (local NED about home) is, m; negative:
        how far outside; inf with no zone, NaN for a position that is not a number.

        The distance to the nearest boundary that counts: each zone's signed distance
        (positive on its allowed side), the least of a group's inclusion zones, the
        greatest over the groups, and the least of that and every exclusion zone's.
        Its sign is :meth:`breached`'s answer; its size lets the failsafe clear only
        once the robot is back inside by a margin.
        """
        if not (math.isfinite(north_m) and math.isfinite(east_m)):
            return math.nan if self.zones else math.inf
        excluded_m = min(
            (z.clearance_m(north_m, east_m) for z in self.zones if not z.inclusion),
            default=math.inf,
        )
        included_m = max(
            (min(z.clearance_m(north_m, east_m) for z in group) for group in self._groups),
            default=math.inf,
        )
        return min(excluded_m, included_m)

    def breached(self, north_m: float, east_m: float) -> bool:
        """Whether the point (local NED about home, m) is outside the fence.

        Inside an exclusion zone, or outside one zone of every inclusion group (see the
        module's docstring); a boundary itself is inside. A position that is not a
        number is a breach (unless the fence is empty): the failsafe takes a NaN reading
        as bad.
        """
        return not self.clearance_m(north_m, east_m) >= 0.0

    def contains(self, north_m: float, east_m: float) -> bool:
        """Whether the point is inside the fence (not :meth:`breached`)."""
        return not self.breached(north_m, east_m)


def within_geofence(
    north_m: float, east_m: float, radius_m: float, fence: LocalFence | None
) -> bool:
    """Whether a point (local NED about home, m) may be flown to: finite, short of the
    geofence radius from home (``[failsafe] geofence_radius_m``; 0 = off) and inside the
    fence (None: no fence). The same limits as the geofence failsafe, which triggers at
    the radius itself."""
    if not (math.isfinite(north_m) and math.isfinite(east_m)):
        return False
    if radius_m > 0.0 and math.hypot(north_m, east_m) >= radius_m:
        return False
    return fence is None or fence.contains(north_m, east_m)


# ------------------------------------------------------------------ checks


def check_fence_item(item: MissionItem) -> None:
    """Raise :class:`MissionItemError` if ``item`` cannot be a fence item on its own."""
    seq = item.seq
    try:
        command = FenceCommand(item.command)
    except ValueError:
        raise MissionItemError(
            MissionResult.UNSUPPORTED, seq, f"command {item.command} is not a fence item"
        ) from None
    if not is_global(item.frame):
        raise MissionItemError(
            MissionResult.UNSUPPORTED_FRAME,
            seq,
            f"frame {item.frame}: a fence item needs a global frame (lat/lon)",
        )
    params = (item.param1, item.param2, item.param3, item.param4)
    for i, value in enumerate(params):
        if math.isinf(value):
            raise MissionItemError(
                MissionResult(MissionResult.INVALID_PARAM1 + i), seq, f"param{i + 1} is {value}"
            )
    _check_lat_lon(item)
    if command in _POLYGON_COMMANDS:
        count = item.param1
        if not (math.isfinite(count) and count == int(count) and 3 <= count <= MAX_ITEMS):
            raise MissionItemError(
                MissionResult.INVALID_PARAM1,
                seq,
                f"vertex count {count:g}, want a whole number in [3, {MAX_ITEMS}]",
            )
    elif command is not FenceCommand.NAV_FENCE_RETURN_POINT:
        radius = item.param1
        if not (math.isfinite(radius) and 0.0 < radius <= MAX_RADIUS_M):
            raise MissionItemError(
                MissionResult.INVALID_PARAM1,
                seq,
                f"radius {radius:g} m, want (0, {MAX_RADIUS_M:g}]",
            )
    if command in _INCLUSION_COMMANDS:
        _group(item)


def check_fence(items: Sequence[MissionItem]) -> None:
    """Check every item and how they make zones (raises :class:`MissionItemError`)."""
    _build(items)


def _check_lat_lon(item: MissionItem) -> None:
    seq = item.seq
    if not -LAT_LIMIT_E7 <= item.x <= LAT_LIMIT_E7:
        raise MissionItemError(MissionResult.INVALID_PARAM5_X, seq, f"latitude {item.lat_deg} deg")
    if not -LON_LIMIT_E7 <= item.y <= LON_LIMIT_E7:
        raise MissionItemError(MissionResult.INVALID_PARAM6_Y, seq, f"longitude {item.lon_deg} deg")
    if item.x == 0 and item.y == 0:
        raise MissionItemError(
            MissionResult.INVALID_PARAM5_X, seq, "position 0, 0 (lat/lon not set)"
        )


def _group(item: MissionItem) -> int:
    """An inclusion zone's group from param2 (NaN: 0)."""
    group = item.param2
    if math.isnan(group):
        return 0
    if not (group == int(group) and 0 <= group <= MAX_GROUP):
        raise MissionItemError(
            MissionResult.INVALID_PARAM2,
            item.seq,
            f"inclusion group {group:g}, want a whole number in [0, {MAX_GROUP}]",
        )
    return int(group)


def _build(items: Sequence[MissionItem]) -> Fence:
    if len(items) > MAX_ITEMS:
        raise MissionItemError(
            MissionResult.NO_SPACE, len(items) - 1, f"more than {MAX_ITEMS} fence items"
        )
    zones: list[Zone] = []
    return_point: tuple[float, float] | None = None
    vertices: list[MissionItem] = []  # the polygon being read
    for i, item in enumerate(items):
        if item.seq != i:
            raise MissionItemError(
                MissionResult.INVALID_SEQUENCE, item.seq, f"seq {item.seq} at {i}"
            )
        check_fence_item(item)
        if vertices and item.command != vertices[0].command:
            _cut_short(vertices, item)
        if item.command in _POLYGON_COMMANDS:
            if vertices:
                _check_next_vertex(vertices[0], item)
            vertices.append(item)
            if len(vertices) == int(item.param1):
                zones.append(_polygon(vertices))
                vertices = []
        elif item.command == FenceCommand.NAV_FENCE_RETURN_POINT:
            return_point = (item.lat_deg, item.lon_deg)
        else:
            inclusion = item.command == FenceCommand.NAV_FENCE_CIRCLE_INCLUSION
            group = _group(item) if inclusion else 0
            zones.append(Circle(inclusion, group, (item.lat_deg, item.lon_deg), item.param1, i))
    if vertices:
        _cut_short(vertices, None)
    return Fence(tuple(zones), return_point)


def _cut_short(vertices: list[MissionItem], by: MissionItem | None) -> None:
    """A polygon whose vertex items end before its vertex count: refused."""
    first = vertices[0]
    want = int(first.param1)
    after = "the end of the fence" if by is None else f"item {by.seq}"
    raise MissionItemError(
        MissionResult.INVALID_PARAM1,
        first.seq,
        f"polygon from item {first.seq} has {len(vertices)} of its {want} vertices before {after}",
    )


def _check_next_vertex(first: MissionItem, item: MissionItem) -> None:
    """A vertex after ``first`` of the same polygon: the same count, the same group."""
    if item.param1 != first.param1:
        raise MissionItemError(
            MissionResult.INVALID_PARAM1,
            item.seq,
            f"vertex count {item.param1:g}, but the polygon from item {first.seq} "
            f"has {first.param1:g}",
        )
    inclusion = first.command == FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION
    if inclusion and _group(item) != _group(first):
        raise MissionItemError(
            MissionResult.INVALID_PARAM2,
            item.seq,
            f"inclusion group {_group(item)}, but the polygon from item {first.seq} "
            f"is in group {_group(first)}",
        )


def _polygon(vertices: list[MissionItem]) -> Polygon:
    """The polygon of ``vertices`` (one command, one count, one group), its shape checked."""
    first = vertices[0]
    inclusion = first.command == FenceCommand.NAV_FENCE_POLYGON_VERTEX_INCLUSION
    group = _group(first) if inclusion else 0
    points = tuple((v.lat_deg, v.lon_deg) for v in vertices)
    _check_shape(points, first.seq)
    return Polygon(inclusion, group, points, first.seq)


def _check_shape(points: tuple[tuple[float, float], ...], seq: int) -> None:
    """No two of the polygon's edges cross (common.xml: "the polygon must not be
    self-intersecting") and it encloses an area."""
    ne = [geodetic_to_ned(lat, lon, *points[0]) for lat, lon in points]
    n = len(ne)
    for i in range(n):
        for j in range(i + 1, n):
            if j == i + 1 or (i == 0 and j == n - 1):
                continue  # neighbours share a vertex
            if _segments_cross(ne[i], ne[(i + 1) % n], ne[j], ne[(j + 1) % n]):
                raise MissionItemError(
                    MissionResult.INVALID,
                    seq,
                    f"polygon from item {seq} crosses itself (edges from its vertices {i} and {j})",
                )

    # Shoelace formula: twice the signed area is sum(n_i e_{i+1} - n_{i+1} e_i).
    twice_area = sum(
        ne[i][0] * ne[(i + 1) % n][1] - ne[(i + 1) % n][0] * ne[i][1] for i in range(n)
    )
    longest_m = max(math.dist(ne[i], ne[(i + 1) % n]) for i in range(n))
    if abs(twice_area) / 2.0 < MIN_WIDTH_M * longest_m:
        raise MissionItemError(
            MissionResult.INVALID,
            seq,
            f"polygon from item {seq} encloses no area (its vertices are on one line)",
        )


Point = tuple[float, float]


def _segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    """Whether segments ab and cd share a point (touching counts)."""

    def orient(p: Point, q: Point, r: Point) -> float:
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on(p: Point, q: Point, r: Point) -> bool:
        """r, collinear with pq, lies within its bounding box."""
        return min(p[0], q[0]) <= r[0] <= max(p[0], q[0]) and min(p[1], q[1]) <= r[1] <= max(
            p[1], q[1]
        )

    d1, d2 = orient(c, d, a), orient(c, d, b)
    d3, d4 = orient(a, b, c), orient(a, b, d)
    if ((d1 > 0) != (d2 > 0)) and ((d3 > 0) != (d4 > 0)) and 0 not in (d1, d2, d3, d4):
        return True
    return (
        (d1 == 0 and on(c, d, a))
        or (d2 == 0 and on(c, d, b))
        or (d3 == 0 and on(a, b, c))
        or (d4 == 0 and on(a, b, d))
    )
