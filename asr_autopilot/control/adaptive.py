"""Output-error adaptive weight matrix (paper eqs. 14-17).

For each tracked output i, over the prediction horizon::

    V(i) = (1/Np) sum_j |Y_i(j) - Y_ref,i(j)|          (eq. 15, see below)
    Q(i) = K_i V(i)                                    (eq. 16)
    Q_normal(i) = S_i / (1 + exp(-Q(i) + 2.5))         (eq. 17)

Eq. 15 as printed sums signed errors. We use absolute errors (``signed = false``,
the default): with signed errors an output that overshoots (negative mean error)
gets a weight near zero however large the error, and an error that changes sign
inside the horizon (a corner, an S-turn) averages out to "no error", which is the
opposite of what the weight is for. ``signed = true`` reproduces the printed formula.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.settings.schema import param

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class AdaptiveSettings:
    """Settings of eqs. 15-17, one entry per state output [x, y, theta, u, r]."""

    enabled: bool = param(False, unit="-", doc="adapt Q from the predicted output error")
    gain: tuple[float, ...] = param(
        (5.0, 5.0, 2.5, 2.5, 2.5),
        unit="1/unit",
        length=5,
        lo=0.0,
        hi=1e6,
        doc="K of eq. 16 per output (1/m, 1/m, 1/rad, s/m, s/rad)",
    )
    amplification: tuple[float, ...] = param(
        (1.0, 10.0, 1.0, 1.0, 1.0),
        unit="1/unit^2",
        length=5,
        lo=0.0,
        hi=1e6,
        doc="S of eq. 17 per output: the largest weight (the paper sets S_2 = 10)",
    )
    offset: float = param(
        2.5, unit="-", doc="constant of eq. 17's logistic (the paper's 2.5)", lo=-100.0, hi=100.0
    )
    signed: bool = param(
        False, unit="-", doc="sum signed errors as eq. 15 is printed (default: absolute)"
    )


def adaptive_weights(
    output_error: FloatArray, settings: AdaptiveSettings, output_indices: npt.ArrayLike
) -> FloatArray:
    """Q_normal of eq. 17 from the predicted output errors (Np, ny) over the horizon.

    ``output_indices`` picks the entries of the per-state settings that belong to the
    tracked outputs (all five, or x, y, theta).
    """
    idx = np.asarray(output_indices, dtype=np.intp)
    err = np.asarray(output_error, dtype=np.float64)
    with np.errstate(over="ignore"):  # a huge error may overflow to inf: it saturates below
        V = err.mean(axis=0) if settings.signed else np.abs(err).mean(axis=0)  # eq. 15
        Q = np.asarray(settings.gain, dtype=np.float64)[idx] * V  # eq. 16
    S = np.asarray(settings.amplification, dtype=np.float64)[idx]
    # eq. 17; the exponent is clipped so a huge signed error cannot overflow to inf.
    weights: FloatArray = S / (1.0 + np.exp(np.clip(-Q + settings.offset, -700.0, 700.0)))
    return weights
