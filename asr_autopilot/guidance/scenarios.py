"""The paper's test cases (Section IV) as ready-made reference trajectories.

Coordinates are the paper's (x, y) read as local NED (x north, y east), with the
robot's state x = [x, y, theta, u, r] (Section IV.A).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType

from asr_autopilot.errors import UsageError
from asr_autopilot.guidance.trajectory import Path, ReferenceTrajectory

SCENARIO_NAMES = ("line-y3", "line-yx", "broken-line", "rectangle")
"""Names accepted by :func:`make_scenario`, in the paper's order."""

_AT_REST_AT_ORIGIN = (0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A reference trajectory with the robot's initial state and a simulation length.

    initial_state is [north_m, east_m, heading_rad, surge_m_s, yaw_rate_rad_s];
    duration_s is the default simulated time (s).
    """

    name: str
    trajectory: ReferenceTrajectory
    initial_state: tuple[float, float, float, float, float]
    duration_s: float
    description: str


def _line_y3(speed_m_s: float, corner_radius_m: float) -> Scenario:
    """Section IV.A, Fig. 5: the line y = 3, followed north from (0, 3) for 20 m."""
    del corner_radius_m  # a straight line has no corners
    return Scenario(
        name="line-y3",
        trajectory=ReferenceTrajectory(Path.line((0.0, 3.0), (20.0, 3.0)), speed_m_s),
        initial_state=_AT_REST_AT_ORIGIN,
        duration_s=60.0,
        description="Sec. IV.A (Fig. 5): straight line y = 3 from (0, 3) heading north, "
        "robot at rest at the origin",
    )


def _line_yx(speed_m_s: float, corner_radius_m: float) -> Scenario:
    """Section IV.A, Fig. 6: the line y = x from (0, 0) towards (15, 15)."""
    del corner_radius_m  # a straight line has no corners
    return Scenario(
        name="line-yx",
        trajectory=ReferenceTrajectory(Path.line((0.0, 0.0), (15.0, 15.0)), speed_m_s),
        initial_state=_AT_REST_AT_ORIGIN,
        duration_s=60.0,
        description="Sec. IV.A (Fig. 6): straight line y = x from (0, 0) towards (15, 15), "
        "robot at rest at the origin heading north",
    )


def _broken_line(speed_m_s: float, corner_radius_m: float) -> Scenario:
    """Section IV.B, Fig. 7: the broken line y = 3, x = 15, y = -12 (two left turns)."""
    path = Path.polyline(
        [(0.0, 3.0), (15.0, 3.0), (15.0, -12.0), (0.0, -12.0)], corner_radius_m=corner_radius_m
    )
    trajectory = ReferenceTrajectory(path, speed_m_s)
    return Scenario(
        name="broken-line",
        trajectory=trajectory,
        initial_state=_AT_REST_AT_ORIGIN,
        duration_s=trajectory.duration_s + 20.0,
        description="Sec. IV.B (Fig. 7): broken line y = 3, x = 15, y = -12 through "
        "(0, 3), (15, 3), (15, -12), (0, -12), robot at rest at the origin",
    )


def _rectangle(speed_m_s: float, corner_radius_m: float) -> Scenario:
    """Section IV.C, Fig. 9: the Gazebo rectangle, clockwise, vertices (+-2, +-2)."""
    path = Path.polyline(
        [(2.0, 2.0), (-2.0, 2.0), (-2.0, -2.0), (2.0, -2.0)],
        corner_radius_m=corner_radius_m,
        closed=True,
    )
    trajectory = ReferenceTrajectory(path, speed_m_s)
    return Scenario(
        name="rectangle",
        trajectory=trajectory,
        initial_state=(2.5, 2.0, 0.0, 0.0, 0.0),
        duration_s=trajectory.duration_s + 15.0,
        description="Sec. IV.C (Fig. 9): clockwise closed rectangle (2, 2), (-2, 2), "
        "(-2, -2), (2, -2), robot starting at rest at (2.5, 2) heading north",
    )


_BUILDERS: MappingProxyType[str, Callable[[float, float], Scenario]] = MappingProxyType(
    {
        "line-y3": _line_y3,
        "line-yx": _line_yx,
        "broken-line": _broken_line,
        "rectangle": _rectangle,
    }
)


def make_scenario(name: str, speed_m_s: float = 0.25, corner_radius_m: float = 0.0) -> Scenario:
    """The paper's scenario `name` (one of SCENARIO_NAMES) at reference speed speed_m_s.

    corner_radius_m > 0 fillets the corners of the broken line and the rectangle (the
    straight lines ignore it); 0 keeps them sharp as in the paper.
    """
    builder = _BUILDERS.get(name)
    if builder is None:
        raise UsageError(f"unknown scenario {name!r}; valid names: {', '.join(SCENARIO_NAMES)}")
    return builder(speed_m_s, corner_radius_m)
