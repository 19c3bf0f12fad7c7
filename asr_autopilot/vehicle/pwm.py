"""Thrust <-> PWM pulse width for the jets' speed controllers.

Shared by the autopilot (thrust to PWM) and the SITL plant (PWM to thrust), so the
two can never disagree about it. Pulse widths are integers in microseconds:
``neutral_us`` means no thrust, pulses within ``deadband_us`` of it also give none,
and beyond the deadband thrust follows a piecewise-linear curve, normalised to the
jet's maximum, up to ``max_us`` (forward) or down to ``min_us`` (reverse).

:class:`PwmMap` is the vectorised map (any number of jets, arrays in and out) and the
reference; :meth:`PwmMap.for_jet` gives a :class:`JetPwm`, the same map for one jet in
plain floats for the per-step call of the control chain, where NumPy's overhead on four
values cost tens of microseconds a step.
"""

from __future__ import annotations

import math
from bisect import bisect_right
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import SettingError
from asr_autopilot.schema import param

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True)
class PwmMap:
    """The pulse-width curve of a jet's electronic speed controller."""

    neutral_us: int = param(1500, unit="us", doc="pulse width of zero thrust", lo=1000, hi=2000)
    min_us: int = param(1100, unit="us", doc="pulse width of full reverse thrust", lo=800, hi=1500)
    max_us: int = param(1900, unit="us", doc="pulse width of full forward thrust", lo=1500, hi=2200)
    deadband_us: int = param(
        25, unit="us", doc="half-width around neutral that gives no thrust", lo=0, hi=200
    )
    curve: tuple[float, ...] = param(
        (0.0, 0.18, 0.4, 0.68, 1.0),
        unit="-",
        doc="thrust/max at evenly spaced pulse widths from the deadband edge to the end",
        lo=0.0,
        hi=1.0,
    )

    def __post_init__(self) -> None:
        if not self.min_us < self.neutral_us < self.max_us:
            raise SettingError("neutral_us", "want min_us < neutral_us < max_us")
        span = min(self.neutral_us - self.min_us, self.max_us - self.neutral_us)
        if self.deadband_us >= span:
            raise SettingError("deadband_us", f"want less than {span} us (the pulse span)")
        c = np.asarray(self.curve)
        if len(c) < 2 or c[0] != 0.0 or c[-1] != 1.0 or np.any(np.diff(c) <= 0.0):
            raise SettingError(
                "curve", "want at least 2 strictly increasing values from 0.0 to 1.0"
            )

    def _fractions(self, span_us: int) -> tuple[FloatArray, FloatArray]:
        """Curve knots as (pulse offset beyond the deadband edge in us, thrust fraction)."""
        c = np.asarray(self.curve, dtype=np.float64)
        knots_us = np.linspace(0.0, float(span_us - self.deadband_us), len(c))
        return knots_us, c

    def thrust_to_pwm(
        self,
        thrust_n: npt.ArrayLike,
        max_forward_n: npt.ArrayLike,
        max_reverse_n: npt.ArrayLike,
        reversed_: npt.ArrayLike = False,
    ) -> IntArray:
        """Pulse width (us, integer, always inside [min_us, max_us]) giving ``thrust_n``.

        Thrust beyond a jet's limit saturates at the end of the range; exactly zero
        (and any NaN) thrust gives ``neutral_us``.
        """
        thrust = np.atleast_1d(np.asarray(thrust_n, dtype=np.float64))
        fwd = np.broadcast_to(np.asarray(max_forward_n, dtype=np.float64), thrust.shape)
        rev = np.broadcast_to(np.asarray(max_reverse_n, dtype=np.float64), thrust.shape)
        flip = np.broadcast_to(np.asarray(reversed_, dtype=bool), thrust.shape)
        thrust = np.where(np.isfinite(thrust), thrust, 0.0)
        limit = np.where(thrust >= 0.0, fwd, rev)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            frac = np.where(limit > 0.0, np.abs(thrust) / limit, 0.0)
        frac = np.clip(frac, 0.0, 1.0)
        up = self._offset_us(frac, self.max_us - self.neutral_us)
        down = self._offset_us(frac, self.neutral_us - self.min_us)
        forward = (thrust > 0.0) != flip
        pwm = np.where(forward, self.neutral_us + up, self.neutral_us - down)
        pwm = np.where(frac > 0.0, pwm, self.neutral_us)
        return np.clip(np.rint(pwm), self.min_us, self.max_us).astype(np.int64)

    def for_jet(
        self, max_forward_n: float, max_reverse_n: float, reversed_: bool = False
    ) -> JetPwm:
        """This map for one jet, in plain floats (:class:`JetPwm`)."""
        return JetPwm(self, max_forward_n, max_reverse_n, reversed_)

    def _offset_us(self, frac: FloatArray, span_us: int) -> FloatArray:
        knots_us, c = self._fractions(span_us)
        return self.deadband_us + np.interp(frac, c, knots_us)

    def pwm_to_thrust(
        self,
        pwm_us: npt.ArrayLike,
        max_forward_n: npt.ArrayLike,
        max_reverse_n: npt.ArrayLike,
        reversed_: npt.ArrayLike = False,
    ) -> FloatArray:
        """Thrust (N) a jet gives at pulse width ``pwm_us``; out-of-range pulses clamp."""
        pwm = np.atleast_1d(np.asarray(pwm_us, dtype=np.float64))
        pwm = np.clip(np.where(np.isfinite(pwm), pwm, self.neutral_us), self.min_us, self.max_us)
        fwd = np.broadcast_to(np.asarray(max_forward_n, dtype=np.float64), pwm.shape)
        rev = np.broadcast_to(np.asarray(max_reverse_n, dtype=np.float64), pwm.shape)
        flip = np.broadcast_to(np.asarray(reversed_, dtype=bool), pwm.shape)
        offset = pwm - self.neutral_us
        up_knots, c = self._fractions(self.max_us - self.neutral_us)
        down_knots, _ = self._fractions(self.neutral_us - self.min_us)
        beyond = np.abs(offset) - self.deadband_us
        frac = np.where(
            offset > 0.0, np.interp(beyond, up_knots, c), np.interp(beyond, down_knots, c)
        )
        frac = np.where(beyond > 0.0, frac, 0.0)
        pushes_forward = (offset > 0.0) != flip
        return np.where(pushes_forward, frac * fwd, -frac * rev)


class _Side(NamedTuple):
    """How a jet's pulse moves for thrust of one sign (a :class:`JetPwm` has two)."""

    limit_n: float
    """The jet's limit that way (max_forward_n or max_reverse_n), N."""
    up: bool
    """The pulse goes above neutral (thrust along the jet direction, unless reversed)."""
    c: tuple[float, ...]
    """The curve: thrust/limit at the knots (np.interp's xp)."""
    knots_us: tuple[float, ...]
    """Pulse offset beyond the deadband edge at the knots, us (np.interp's fp)."""
    slopes_us: tuple[float, ...]
    """Per segment (fp[j+1] - fp[j]) / (xp[j+1] - xp[j]), as np.interp computes it."""


class JetPwm:
    """One jet's :class:`PwmMap` in plain floats: the same pulses, without NumPy.

    :meth:`pulse_us` repeats :meth:`PwmMap.thrust_to_pwm` operation for operation on one
    float (elementwise IEEE arithmetic is the same in Python, and ``np.interp`` is
    written out as numpy/_core/src/multiarray/compiled_base.c computes it: the knot at
    or below x, that knot's own value on a knot, else slope (x - xp[j]) + fp[j]), so the
    pulse is the same integer. The inverse, :meth:`thrust_n`, is a table of
    :meth:`PwmMap.pwm_to_thrust` at every integer pulse, built once. Both are compared
    with the vectorised map in tests/unit/test_pwm.py.
    """

    __slots__ = ("_deadband_us", "_max_us", "_min_us", "_neg", "_neutral_us", "_pos", "_table_n")

    def __init__(
        self, pwm: PwmMap, max_forward_n: float, max_reverse_n: float, reversed_: bool = False
    ) -> None:
        self._neutral_us = pwm.neutral_us
        self._min_us = pwm.min_us
        self._max_us = pwm.max_us
        self._deadband_us = float(pwm.deadband_us)
        self._pos = _side(pwm, float(max_forward_n), not reversed_)
        self._neg = _side(pwm, float(max_reverse_n), bool(reversed_))
        pulses = np.arange(pwm.min_us, pwm.max_us + 1)
        thrust = pwm.pwm_to_thrust(pulses, max_forward_n, max_reverse_n, reversed_)
        self._table_n: tuple[float, ...] = tuple(float(v) for v in thrust)

    def pulse_us(self, thrust_n: float) -> int:
        """Pulse width (us, inside [min_us, max_us]) for ``thrust_n``, as
        :meth:`PwmMap.thrust_to_pwm` gives it (NaN and inf give neutral)."""
        # thrust_to_pwm: limit = fwd if thrust >= 0 else rev, frac = |thrust| / limit
        # where limit > 0 (else 0), clipped to [0, 1]; frac = 0 is neutral exactly.
        if thrust_n > 0.0:
            limit_n, up, c, knots_us, slopes_us = self._pos
            frac = thrust_n
        elif thrust_n < 0.0:
            limit_n, up, c, knots_us, slopes_us = self._neg
            frac = -thrust_n
        else:  # zero or NaN
            return self._neutral_us
        if frac == math.inf or not limit_n > 0.0:
            return self._neutral_us
        frac = frac / limit_n
        if frac > 1.0:
            frac = 1.0
        elif frac <= 0.0:  # an underflow
            return self._neutral_us
        j = bisect_right(c, frac) - 1  # c[j] <= frac < c[j + 1], or the last knot at 1
        offset_us = knots_us[j] if c[j] == frac else slopes_us[j] * (frac - c[j]) + knots_us[j]
        if up:
            pulse = self._neutral_us + (self._deadband_us + offset_us)
        else:
            pulse = self._neutral_us - (self._deadband_us + offset_us)
        # np.rint is round-half-even, as round(); np.clip with conditionals (the builtin
        # min and max cost more than the rest of this method)
        p = round(pulse)
        lo, hi = self._min_us, self._max_us
        return lo if p < lo else (hi if p > hi else p)

    def thrust_n(self, pulse_us: int) -> float:
        """Thrust (N) at the integer ``pulse_us`` (clamped to the range), as
        :meth:`PwmMap.pwm_to_thrust` gives it."""
        lo, hi = self._min_us, self._max_us
        return self._table_n[(lo if pulse_us < lo else (hi if pulse_us > hi else pulse_us)) - lo]


def _side(pwm: PwmMap, limit_n: float, up: bool) -> _Side:
    """One side of a :class:`JetPwm`, its knots exactly as the vectorised map makes them."""
    knots, c = pwm._fractions(pwm.max_us - pwm.neutral_us if up else pwm.neutral_us - pwm.min_us)
    xp, fp = c.tolist(), knots.tolist()
    slopes = tuple((fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j]) for j in range(len(xp) - 1))
    return _Side(limit_n, up, tuple(xp), tuple(fp), slopes)
