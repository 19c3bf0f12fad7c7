"""Thruster allocation: tau = L u (eq. 7) for the four water jets, with saturation.

Two halves, as in PX4's control_allocator:
:func:`asr_autopilot.vehicle.thrusters.effectiveness_matrix` builds L from the vehicle
geometry, and :class:`Allocator` turns a wanted wrench into per-jet
thrust inside each jet's limits and reports the part of the wrench it could not
allocate.

:meth:`Allocator.allocate` is the vectorised reference (arrays in and out);
:meth:`Allocator.allocate_floats` is the same algorithm, operation for operation, on
plain floats for the per-step call of the control chain, where NumPy's overhead on two
or four values was nearly all of the cost.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import DimensionError
from asr_autopilot.vehicle.thrusters import ThrusterSpec, checked_effectiveness

FloatArray = npt.NDArray[np.float64]

#: Saturation is decided with this margin (N) so round-off never reads as a violation.
_LIMIT_TOL_N = 1e-12
#: A wanted component beyond this (N, N m) is far past any jet's reach: the allocation is
#: computed on it clamped here, so no product of the pseudo-inverse overflows (NumPy 2.0
#: warns on an overflowing matmul); the remainder is still against the wrench wanted.
WRENCH_COMPUTE_MAX = 1e12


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


class FloatAllocation(NamedTuple):
    """:class:`Allocation` in plain floats: the result of :meth:`Allocator.allocate_floats`."""

    thrust_n: tuple[float, ...]
    """Thrust of each jet along its direction, N, inside [-max_reverse, max_forward]."""
    achieved: tuple[float, float]
    """L thrust_n: the wrench actually produced, (F_u N, F_r N m)."""
    unallocated: tuple[float, float]
    """Wanted minus achieved wrench, (F_u N, F_r N m); zero when nothing saturated."""

    @property
    def saturated(self) -> bool:
        """True when part of the wanted wrench could not be produced."""
        return abs(self.unallocated[0]) > 1e-9 or abs(self.unallocated[1]) > 1e-9


#: The free jets' rows of pinv in floats, with their limits:
#: (jet index, d thrust / d F_u, d thrust / d F_r, upper N, lower N).
_PinvRows = tuple[tuple[int, float, float, float, float], ...]


class Allocator:
    """Prioritised pseudo-inverse allocation with saturation.

    A wrench the jets can produce is produced exactly. Otherwise the yaw moment is
    allocated first, scaled down only if it alone exceeds the jets' limits; the surge
    force then takes whatever capacity is left, redistributed over the jets that have
    not saturated. Heading authority matters more than speed for tracking: losing
    surge slows the robot along the path, losing yaw sends it off it.
    """

    def __init__(self, thrusters: Sequence[ThrusterSpec]) -> None:
        self.thrusters = tuple(thrusters)
        self.L = checked_effectiveness(self.thrusters)
        self.upper_n = np.array([t.max_forward_n for t in self.thrusters])
        self.lower_n = -np.array([t.max_reverse_n for t in self.thrusters])
        self._pinv_cache: dict[bytes, FloatArray | None] = {}
        # The float path's copies: rows of L, the limits, and the pinv per set of free
        # jets (a bit mask), each taken from the arrays above so the numbers are the same.
        self._l_u = tuple(float(v) for v in self.L[0])
        self._l_r = tuple(float(v) for v in self.L[1])
        self._upper = tuple(float(v) for v in self.upper_n)
        self._lower = tuple(float(v) for v in self.lower_n)
        self._n_jets = len(self.thrusters)
        self._all_free = (1 << self._n_jets) - 1
        self._pinv_rows: dict[int, _PinvRows] = {}
        # All jets free, in jet order, with L's column: the first step from rest.
        self._rest_rows = tuple(
            (p_u, p_r, hi, lo, self._l_u[i], self._l_r[i])
            for i, p_u, p_r, hi, lo in self._free_pinv_rows(self._all_free)
        )

    def allocate(self, tau: FloatArray) -> Allocation:
        """Per-jet thrust producing ``tau = [F_u, F_r]`` as closely as the limits allow.

        Non-finite components of ``tau`` are treated as zero: no NaN reaches a jet.
        """
        tau = np.asarray(tau, dtype=np.float64)
        if tau.shape != (2,):
            raise DimensionError(f"tau must have shape (2,), got {tau.shape}")
        tau = np.where(np.isfinite(tau), tau, 0.0)
        work = np.clip(tau, -WRENCH_COMPUTE_MAX, WRENCH_COMPUTE_MAX)
        zero = np.zeros(len(self.thrusters))
        # A wrench the jets can produce is produced exactly: both axes at once. Yaw first
        # would cut a moment beyond the pure-yaw capacity that some surge makes possible.
        thrust = self._redistribute(zero, work, (0, 1))
        if np.any(np.abs(work - self.L @ thrust) > 1e-9):
            thrust = self._redistribute(zero, work, (1,))  # yaw first, then surge
            thrust = self._redistribute(thrust, work, (0,))  # without disturbing the yaw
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

    def allocate_floats(self, surge_force_n: float, yaw_moment_n_m: float) -> FloatAllocation:
        """:meth:`allocate` of ``tau = [surge_force_n, yaw_moment_n_m]`` on plain floats.

        The same steps in the same order (eq. 7: both axes at once, else yaw first and
        then surge), each array operation written out per jet with the same comparisons
        (``np.clip``, ``min`` and ``max`` as conditionals: the builtins cost more than
        the arithmetic), and the same pseudo-inverses (from :meth:`_free_pinv`). The
        elementwise operations give identical floats; the sums over jets (``L @ thrust``,
        ``pinv @ residual``) may round differently from the BLAS kernel NumPy calls, by
        an ulp, far below every threshold here: tests/unit/test_allocation.py holds the
        two paths to 1e-12 and the pulses they give to the same integers.
        """
        f_u = surge_force_n if math.isfinite(surge_force_n) else 0.0
        f_r = yaw_moment_n_m if math.isfinite(yaw_moment_n_m) else 0.0
        big = WRENCH_COMPUTE_MAX  # the clamp of allocate(), as np.clip does it
        w_u = -big if f_u < -big else (big if f_u > big else f_u)
        w_r = -big if f_r < -big else (big if f_r > big else f_r)
        thrust, a_u, a_r = self._both_axes_from_rest(w_u, w_r)
        if abs(w_u - a_u) > 1e-9 or abs(w_r - a_r) > 1e-9:
            n = self._n_jets
            thrust, a_u, a_r = self._redistribute_floats(
                [0.0] * n, 0.0, 0.0, w_u, w_r, False, True, self._all_free, n
            )
            thrust, a_u, a_r = self._redistribute_floats(
                thrust, a_u, a_r, w_u, w_r, True, False, self._all_free, n
            )
        # np.clip(t, lo, hi), which is minimum(maximum(t, lo), hi); the wrench is L @ the
        # clipped thrust, the one above when the clip changed nothing.
        clipped = [
            lo if t < lo else (hi if t > hi else t)
            for t, lo, hi in zip(thrust, self._lower, self._upper, strict=True)
        ]
        if clipped != thrust:
            a_u, a_r = self._wrench_floats(clipped)
        return FloatAllocation(tuple(clipped), (a_u, a_r), (f_u - a_u, f_r - a_r))

    def _wrench_floats(self, thrust: list[float]) -> tuple[float, float]:
        """L @ thrust (eq. 7) in floats, summed jet by jet: (F_u N, F_r N m)."""
        f_u = f_r = 0.0
        for t, lu, lr in zip(thrust, self._l_u, self._l_r, strict=True):
            f_u += lu * t
            f_r += lr * t
        return f_u, f_r

    def _both_axes_from_rest(self, f_u: float, f_r: float) -> tuple[list[float], float, float]:
        """``_redistribute_floats`` from rest on both axes, its first step in one pass.

        That step is the whole allocation of every wrench the jets can produce (all the
        flown ones with the shipped presets), so it gets one loop: from rest the
        residual is ``(f_u, f_r)`` itself (L @ 0 = 0), and the thrust and its wrench are
        summed as if the scale were 1 (thrust 0 + 1 d = 0 + d), then kept if it is.
        """
        n = self._n_jets
        rows = self._rest_rows
        if (abs(f_u) < 1e-12 and abs(f_r) < 1e-12) or not rows:
            return [0.0] * n, 0.0, 0.0
        step = []
        moved = []
        scale = math.inf
        a_u = a_r = 0.0
        for p_u, p_r, hi, lo, lu, lr in rows:
            d = p_u * f_u + p_r * f_r
            step.append(d)
            m = 0.0 + d
            moved.append(m)
            a_u += lu * m
            a_r += lr * m
            if d > _LIMIT_TOL_N:
                ratio = hi / d  # (hi - 0) / d
            elif d < -_LIMIT_TOL_N:
                ratio = lo / d
            else:
                continue
            if ratio < scale:  # noqa: PLR1730
                scale = ratio
        if scale >= 1.0:
            return moved, a_u, a_r
        s = scale if scale > 0.0 else 0.0
        moved = [0.0 + s * d for d in step]
        free = self._all_free
        for i, (d, (_, _, hi, lo, _, _)) in enumerate(zip(step, rows, strict=True)):
            t = moved[i]
            if (t >= hi - 1e-9 and d > 0.0) or (t <= lo + 1e-9 and d < 0.0):
                free &= ~(1 << i)
        a_u, a_r = self._wrench_floats(moved)
        return self._redistribute_floats(moved, a_u, a_r, f_u, f_r, True, True, free, n - 1)

    def _redistribute_floats(
        self,
        thrust: list[float],
        a_u: float,
        a_r: float,
        f_u: float,
        f_r: float,
        surge: bool,
        yaw: bool,
        free: int,
        passes: int,
    ) -> tuple[list[float], float, float]:
        """:meth:`_redistribute` on floats: the thrust and L @ it, from ``thrust`` and
        ``(a_u, a_r)`` = L @ ``thrust``; ``surge`` and ``yaw`` say which axes move,
        ``free`` (a bit mask) which jets may, ``passes`` how many steps are left.

        The wrench of each new thrust is summed in the loop that makes it, in the order
        of :meth:`_wrench_floats`, so it is the same number without another pass.
        """
        for _ in range(passes):
            r_u = f_u - a_u if surge else 0.0
            r_r = f_r - a_r if yaw else 0.0
            rows = self._pinv_rows.get(free)
            if rows is None:
                rows = self._free_pinv_rows(free)
            if (abs(r_u) < 1e-12 and abs(r_r) < 1e-12) or not rows:
                break
            step, scale = self._step_floats(rows, thrust, r_u, r_r)
            s = scale if scale < 1.0 else 1.0  # min(1.0, scale)
            moved = []
            a_u = a_r = 0.0
            for t, d, lu, lr in zip(thrust, step, self._l_u, self._l_r, strict=True):
                m = t + s * d
                moved.append(m)
                a_u += lu * m
                a_r += lr * m
            thrust = moved
            if scale >= 1.0:
                break
            for i, _, _, hi, lo in rows:
                t, d = thrust[i], step[i]
                if (t >= hi - 1e-9 and d > 0.0) or (t <= lo + 1e-9 and d < 0.0):
                    free &= ~(1 << i)
        return thrust, a_u, a_r

    def _step_floats(
        self, rows: _PinvRows, thrust: list[float], r_u: float, r_r: float
    ) -> tuple[list[float], float]:
        """pinv @ residual on the free jets (zero on the held ones) and :meth:`_max_scale`
        of that step, in one pass.

        The scale is a running minimum (the builtin ``min`` costs more than the
        division, and a minimum does not depend on the order), then ``max(0.0, scale)``.
        """
        step = [0.0] * self._n_jets
        scale = math.inf
        for i, p_u, p_r, hi, lo in rows:
            d = p_u * r_u + p_r * r_r
            step[i] = d
            if d > _LIMIT_TOL_N:
                ratio = (hi - thrust[i]) / d
            elif d < -_LIMIT_TOL_N:
                ratio = (lo - thrust[i]) / d
            else:
                continue
            if ratio < scale:  # noqa: PLR1730
                scale = ratio
        return step, (scale if scale > 0.0 else 0.0)

    def _free_pinv_rows(self, free: int) -> _PinvRows:
        """:meth:`_free_pinv` of the jets whose bits are set in ``free``, as float rows
        (with each jet's limits); empty where that gives None. Cached per mask."""
        mask = np.array([bool(free >> i & 1) for i in range(self._n_jets)])
        pinv = self._free_pinv(mask)
        rows: _PinvRows = ()
        if pinv is not None:
            jets = np.flatnonzero(mask).tolist()
            rows = tuple(
                (i, float(p[0]), float(p[1]), self._upper[i], self._lower[i])
                for i, p in zip(jets, pinv, strict=True)
            )
        self._pinv_rows[free] = rows
        return rows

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
