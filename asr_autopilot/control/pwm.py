"""Thrust <-> PWM pulse width for the jets' speed controllers.

Shared by the autopilot (thrust to PWM) and the SITL plant (PWM to thrust), so the
two can never disagree about it. Pulse widths are integers in microseconds:
``neutral_us`` means no thrust, pulses within ``deadband_us`` of it also give none,
and beyond the deadband thrust follows a piecewise-linear curve, normalised to the
jet's maximum, up to ``max_us`` (forward) or down to ``min_us`` (reverse).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import SettingError
from asr_autopilot.settings.schema import param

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
