"""Output-error adaptive weight matrix (paper eqs. 14-17), and a law relative to the base Q.

For each tracked output i, over the prediction horizon (Y, Y_ref of eq. 14)::

    V(i) = (1/Np) sum_j |Y_i(j) - Y_ref,i(j)|          (eq. 15, see below)
    Q(i) = K_i V(i)                                    (eq. 16)

then one of two laws (``law``):

``"paper"``, eq. 17 as printed::

    Q_normal(i) = S_i / (1 + exp(-Q(i) + c))           (c = offset, the paper's 2.5)

It ignores the configured Q: a weight runs from S_i / (1 + e^c) = 0.076 S_i at zero
error up to S_i. With a base Q above S (the real-vehicle presets weigh x and y by 10
and 30) it *lowers* the weights it is meant to raise, and with S_i = 1 it divides the
heading and speed weights by 13 whatever the error; on the paper preset that, not the
adaptation, is most of what it gains (issue 14; README, "Adaptive Q, measured").

``"relative"``, the default::

    s_i = (sigma(Q(i) - c) - sigma(-c)) / (1 - sigma(-c))   sigma(z) = 1 / (1 + e^-z)
    w_i = q_i (1 + (m_i - 1) s_i)

the same logistic of eq. 17, shifted and scaled so that zero error gives s_i = 0
exactly and a large error s_i -> 1: each weight moves from its base value q_i (the
configured Q, what fixed Q uses) up to m_i q_i (``max_multiple``). It is never below
the base, never above the bound and never lower for a larger error; m_i = 1 keeps an
output's fixed weight, so "adaptive" can only add emphasis where the error is.

Eq. 15 as printed sums signed errors. We use absolute errors (``signed = false``,
the default): with signed errors an output that overshoots (negative mean error)
gets a weight near zero however large the error, and an error that changes sign
inside the horizon (a corner, an S-turn) averages out to "no error", which is the
opposite of what the weight is for. ``signed = true`` reproduces the printed formula
(the relative law then keeps the base weight for a negative mean error).

``position_error = "cross-track"`` (the default) takes V of x and y from the part of
the predicted position error that lies off the path (across the reference heading),
split onto the x and y axes: Q is diagonal in the global frame, so raising the x
weight because the robot lags its reference along a north-going leg makes it trade
cross-track error for catching up. ``"output"`` is eq. 15 on x and y as they are.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.errors import DimensionError
from asr_autopilot.schema import param

FloatArray = npt.NDArray[np.float64]

LAWS = ("relative", "paper")
"""The adaptive laws: relative to the base Q (default), or eq. 17 as printed."""

POSITION_ERRORS = ("cross-track", "output")
"""What eq. 15 averages for x and y: the error off the path (default), or their own."""

_EXP_CLIP = 700.0
"""Bound on exp() arguments: e^700 is finite in float64, so no error overflows to inf."""


@dataclass(frozen=True)
class AdaptiveSettings:
    """Settings of eqs. 15-17 and of the relative law, one entry per output [x, y, theta, u, r]."""

    enabled: bool = param(False, unit="-", doc="adapt Q from the predicted output error")
    law: str = param(
        "relative",
        unit="-",
        choices=LAWS,
        doc="relative: from base Q up to max_multiple x base; paper: eq. 17 (S, ignores Q)",
    )
    gain: tuple[float, ...] = param(
        (5.0, 5.0, 2.5, 2.5, 2.5),
        unit="1/unit",
        length=5,
        lo=0.0,
        hi=1e6,
        doc="K of eq. 16 per output (1/m, 1/m, 1/rad, s/m, s/rad), both laws",
    )
    amplification: tuple[float, ...] = param(
        (1.0, 10.0, 1.0, 1.0, 1.0),
        unit="1/unit^2",
        length=5,
        lo=0.0,
        hi=1e6,
        doc="S of eq. 17 per output, paper law: its largest weight (the paper: S_2 = 10)",
    )
    max_multiple: tuple[float, ...] = param(
        (4.0, 4.0, 1.0, 1.0, 1.0),
        unit="-",
        length=5,
        lo=1.0,
        hi=1000.0,
        doc="relative law: largest weight per output as a multiple of its base Q (1: fixed)",
    )
    offset: float = param(
        2.5, unit="-", doc="constant c of eq. 17's logistic (the paper's 2.5)", lo=-100.0, hi=100.0
    )
    signed: bool = param(
        False, unit="-", doc="sum signed errors as eq. 15 is printed (default: absolute)"
    )
    position_error: str = param(
        "cross-track",
        unit="-",
        choices=POSITION_ERRORS,
        doc="V of x, y: cross-track (the error off the path) or output (eq. 15 as is)",
    )


def output_error_measure(
    output_error: FloatArray,
    settings: AdaptiveSettings,
    reference_heading_rad: npt.ArrayLike | None = None,
) -> FloatArray:
    """V of eq. 15 per output from the predicted errors (Np, ny) over the horizon.

    The mean absolute error (signed with ``settings.signed``); with ``position_error =
    "cross-track"`` the x and y columns first keep only the error across the reference
    heading of each step (``reference_heading_rad``, (Np,)), on the path's normal
    (-sin theta, cos theta) in NED.
    """
    err = np.array(output_error, dtype=np.float64)
    if err.ndim != 2 or err.shape[1] < 2:
        raise DimensionError(f"output errors of shape {err.shape}, want (Np, ny >= 2)")
    if settings.position_error == "cross-track":
        if reference_heading_rad is None:
            raise DimensionError("position_error = 'cross-track' needs the reference heading")
        heading = np.asarray(reference_heading_rad, dtype=np.float64)
        if heading.shape != err.shape[:1]:
            raise DimensionError(
                f"reference heading of shape {heading.shape}, want ({err.shape[0]},)"
            )
        normal_x, normal_y = -np.sin(heading), np.cos(heading)
        with np.errstate(over="ignore", invalid="ignore"):
            across = normal_x * err[:, 0] + normal_y * err[:, 1]
            err[:, 0] = normal_x * across
            err[:, 1] = normal_y * across
    with np.errstate(over="ignore", invalid="ignore"):  # inf saturates the logistic later
        v: FloatArray = err.mean(axis=0) if settings.signed else np.abs(err).mean(axis=0)
    return v


def relative_fraction(kv: npt.ArrayLike, offset: float) -> FloatArray:
    """s of the relative law: 0 at K V = 0, rising with K V towards 1.

    The normalised logistic (sigma(KV - c) - sigma(-c)) / (1 - sigma(-c)) rearranged to
    1 - (1 + e^-c) / (1 + e^(KV - c)): exactly 0 at zero error, no division by a tiny
    1 - sigma(-c) when c is very negative, and no overflow (exponents clipped). Clipped
    to [0, 1], so a negative signed V keeps the base weight; a NaN error counts as large.
    """
    c = float(offset)
    z = np.asarray(kv, dtype=np.float64) - c
    z = np.clip(np.where(np.isnan(z), _EXP_CLIP, z), -_EXP_CLIP, _EXP_CLIP)
    ratio = (1.0 + np.exp(np.clip(-c, -_EXP_CLIP, _EXP_CLIP))) / (1.0 + np.exp(z))
    s: FloatArray = np.clip(1.0 - ratio, 0.0, 1.0)
    return s


def adaptive_weights(
    output_error: FloatArray,
    settings: AdaptiveSettings,
    output_indices: npt.ArrayLike,
    base_weights: npt.ArrayLike | None = None,
    reference_heading_rad: npt.ArrayLike | None = None,
) -> FloatArray:
    """The output weights of this step from the predicted output errors (Np, ny).

    ``output_indices`` picks the entries of the per-state settings that belong to the
    tracked outputs (all five, or x, y, theta; x and y first). ``base_weights`` (ny,) is
    the configured Q of those outputs, what fixed Q uses: the relative law scales it,
    the paper law ignores it. ``reference_heading_rad`` (Np,) is the reference's
    heading over the horizon, for ``position_error = "cross-track"``. A missing input a
    setting needs is a programming error (:class:`DimensionError`).
    """
    idx = np.asarray(output_indices, dtype=np.intp)
    V = output_error_measure(output_error, settings, reference_heading_rad)  # eq. 15
    with np.errstate(over="ignore", invalid="ignore"):
        Q = np.asarray(settings.gain, dtype=np.float64)[idx] * V  # eq. 16
    if settings.law == "paper":
        S = np.asarray(settings.amplification, dtype=np.float64)[idx]
        # eq. 17; the exponent is clipped so a huge signed error cannot overflow to inf.
        exponent = np.clip(-Q + settings.offset, -_EXP_CLIP, _EXP_CLIP)
        weights: FloatArray = S / (1.0 + np.exp(exponent))
        return weights
    if base_weights is None:
        raise DimensionError("the relative adaptive law needs the base Q of the outputs")
    base = np.asarray(base_weights, dtype=np.float64)
    if base.shape != idx.shape:
        raise DimensionError(f"base Q of shape {base.shape}, want {idx.shape} (one per output)")
    m = np.asarray(settings.max_multiple, dtype=np.float64)[idx]
    relative: FloatArray = base * (1.0 + (m - 1.0) * relative_fraction(Q, settings.offset))
    return relative
