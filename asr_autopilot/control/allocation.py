"""Thruster allocation: tau = L u (eq. 7) for the four water jets, with saturation.

Two halves, as in PX4's control_allocator: :func:`effectiveness_matrix` builds L from
the vehicle geometry, and :class:`Allocator` turns a wanted wrench into per-jet
thrust inside each jet's limits and reports the part of the wrench it could not
allocate.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import DimensionError
from asr_autopilot.settings.schema import param

FloatArray = npt.NDArray[np.float64]

#: Saturation is decided with this margin (N) so round-off never reads as a violation.
_LIMIT_TOL_N = 1e-12


@dataclass(frozen=True, kw_only=True)
class ThrusterSpec:
    """One water-jet thruster: where it sits, where it pushes, how hard, which channel."""

    name: str = param(unit="-", doc="label used in logs and telemetry")
    channel: int = param(unit="-", doc="RC_CHANNELS_OVERRIDE channel (1-based)", lo=1, hi=18)
    x_m: float = param(unit="m", doc="position forward of the centre", lo=-1.0, hi=1.0)
    y_m: float = param(unit="m", doc="position to starboard of the centre", lo=-1.0, hi=1.0)
    angle_deg: float = param(
        0.0,
        unit="deg",
        doc="thrust direction from forward, clockwise positive",
        lo=-180.0,
        hi=180.0,
    )
    max_forward_n: float = param(
        unit="N", doc="largest thrust along the jet direction", lo=0.0, lo_open=True, hi=100.0
    )
    max_reverse_n: float = param(
        unit="N", doc="largest thrust against the jet direction (magnitude)", lo=0.0, hi=100.0
    )
    reversed: bool = param(
        False, unit="-", doc="PWM below neutral pushes forward (wiring or propeller handedness)"
    )


def effectiveness_matrix(thrusters: Sequence[ThrusterSpec]) -> FloatArray:
    """L of eq. 7: column i maps jet i's thrust (N) to [F_u (N), F_r (N m)].

    A jet at (x, y) pushing along angle a gives F_x = cos a, F_y = sin a per newton and
    a yaw moment about the down axis N = x F_y - y F_x. Sway (F_y) is outside the
    3-DOF model (the paper neglects it), so it does not appear in L.
    """
    cols = []
    for t in thrusters:
        a = np.deg2rad(t.angle_deg)
        cols.append([np.cos(a), t.x_m * np.sin(a) - t.y_m * np.cos(a)])
    L: FloatArray = np.array(cols, dtype=np.float64).T
    return L


@dataclass(frozen=True)
class Allocation:
    """Result of one allocation: per-jet thrust and the wrench left unallocated."""

    thrust_n: FloatArray
    """Thrust of each jet along its direction, N, inside [-max_reverse, max_forward]."""
    achieved: FloatArray
    """L @ thrust_n: the wrench actually produced, [F_u N, F_r N m]."""
    unallocated: FloatArray
    """Wanted minus achieved wrench, [F_u N, F_r N m]; zero when nothing saturated."""

    @property
    def saturated(self) -> bool:
        """True when part of the wanted wrench could not be produced."""
        return bool(np.any(np.abs(self.unallocated) > 1e-9))


class Allocator:
    """Prioritised pseudo-inverse allocation with saturation.

    A wrench the jets can produce is produced exactly. Otherwise the yaw moment is
    allocated first, scaled down only if it alone exceeds the jets' limits; the surge
    force then takes whatever capacity is left, redistributed over the jets that have
    not saturated. Heading authority matters more than speed for tracking: losing
    surge slows the robot along the path, losing yaw sends it off it.
    """

    def __init__(self, thrusters: Sequence[ThrusterSpec]) -> None:
        if not thrusters:
            raise DimensionError("at least one thruster is needed")
        self.thrusters = tuple(thrusters)
        self.L = effectiveness_matrix(self.thrusters)
        self.upper_n = np.array([t.max_forward_n for t in self.thrusters])
        self.lower_n = -np.array([t.max_reverse_n for t in self.thrusters])
        self._pinv_cache: dict[bytes, FloatArray | None] = {}
        if np.linalg.matrix_rank(self.L) < 2:
            raise DimensionError("thruster geometry cannot produce both surge force and yaw moment")

    def allocate(self, tau: FloatArray) -> Allocation:
        """Per-jet thrust producing ``tau = [F_u, F_r]`` as closely as the limits allow.

        Non-finite components of ``tau`` are treated as zero: no NaN reaches a jet.
        """
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != (2,):
            raise DimensionError(f"tau must have shape (2,), got {tau.shape}")
        tau = np.where(np.isfinite(tau), tau, 0.0)
        zero = np.zeros(len(self.thrusters))
        # A wrench the jets can produce is produced exactly: both axes at once. Yaw first
        # would cut a moment beyond the pure-yaw capacity that some surge makes possible.
        thrust = self._redistribute(zero, tau, (0, 1))
        if np.any(np.abs(tau - self.L @ thrust) > 1e-9):
            thrust = self._redistribute(zero, tau, (1,))  # yaw first, then surge
            thrust = self._redistribute(thrust, tau, (0,))  # without disturbing the yaw
        thrust = np.clip(thrust, self.lower_n, self.upper_n)
        achieved = self.L @ thrust
        return Allocation(thrust_n=thrust, achieved=achieved, unallocated=tau - achieved)

    def _redistribute(
        self, thrust: FloatArray, tau: FloatArray, axes: tuple[int, ...]
    ) -> FloatArray:
        """Move ``thrust`` towards ``tau`` on ``axes``, holding the other axis, within limits.

        Redistributed pseudo-inverse: a jet that reaches a limit keeps it and the others
        share what is left. A jet already at a limit from an earlier pass stays free
        while the step moves it away from that limit.
        """
        free = np.ones(len(self.thrusters), dtype=bool)
        for _ in range(len(self.thrusters)):
            residual = np.zeros(2)
            residual[list(axes)] = (tau - self.L @ thrust)[list(axes)]
            pinv = self._free_pinv(free)
            if np.all(np.abs(residual) < 1e-12) or pinv is None:
                break
            step = np.zeros(len(self.thrusters))
            step[free] = pinv @ residual
            scale = self._max_scale(thrust, step)
            thrust = thrust + min(1.0, scale) * step
            if scale >= 1.0:
                break
            free &= ~(
                ((thrust >= self.upper_n - 1e-9) & (step > 0.0))
                | ((thrust <= self.lower_n + 1e-9) & (step < 0.0))
            )
        return thrust

    def _free_pinv(self, free: npt.NDArray[np.bool_]) -> FloatArray | None:
        """pinv of the free jets' columns of L, None when they cannot hold one axis while
        moving the other (fewer than two, or rank < 2). Cached per set of free jets: the
        two SVDs are most of an allocation's cost, and there are at most 2^n sets."""
        key = free.tobytes()
        if key not in self._pinv_cache:
            L_free = self.L[:, free]
            # (numpy < 2.3 refuses the rank of an empty matrix: count first)
            ok = np.count_nonzero(free) >= 2 and np.linalg.matrix_rank(L_free) >= 2
            self._pinv_cache[key] = (
                np.asarray(np.linalg.pinv(L_free), dtype=np.float64) if ok else None
            )
        return self._pinv_cache[key]

    def _max_scale(self, thrust: FloatArray, step: FloatArray) -> float:
        """Largest s >= 0 with lower <= thrust + s step <= upper."""
        scale = np.inf
        pos = step > _LIMIT_TOL_N
        neg = step < -_LIMIT_TOL_N
        if np.any(pos):
            scale = min(scale, float(np.min((self.upper_n[pos] - thrust[pos]) / step[pos])))
        if np.any(neg):
            scale = min(scale, float(np.min((self.lower_n[neg] - thrust[neg]) / step[neg])))
        return max(0.0, scale)

    def wrench_box_is_allocatable(
        self, tau_min: FloatArray, tau_max: FloatArray
    ) -> tuple[bool, FloatArray]:
        """Whether every corner of the box tau_min <= tau <= tau_max can be produced.

        The set of producible wrenches is convex, so checking the corners checks the
        box. Returns (ok, first corner that cannot be produced or the last corner).
        """
        corner = np.zeros(2)
        for fu in (tau_min[0], tau_max[0]):
            for fr in (tau_min[1], tau_max[1]):
                corner = np.array([fu, fr])
                if self.allocate(corner).saturated:
                    return False, corner
        return True, corner
