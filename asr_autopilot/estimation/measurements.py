"""The EKF's state layout and its measurement models, as pure functions.

Each model returns an :class:`Innovation`: the innovation y = z - h(x), its covariance
S = H P H^T + R and the Jacobian H = dh/dx, for the state x and covariance P given.
Heading innovations are the shortest signed difference, wrapped to [-pi, pi).
Also here: what an update reports (:class:`UpdateResult`, :class:`KindStats`), shared
by the EKF and the depth filter.
"""

from __future__ import annotations

import enum
import math
import statistics
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from asr_autopilot.angles import wrap_pi
from asr_autopilot.errors import AsrError

FloatArray = npt.NDArray[np.float64]

#: ``UpdateResult.reason`` of an accepted measurement.
ACCEPTED = "accepted"
#: ``UpdateResult.reason`` of a NaN/inf measurement or a non-positive/non-finite sigma.
REJECTED_INVALID = "invalid"
#: ``UpdateResult.reason`` of a measurement whose NIS exceeds the chi-square gate.
REJECTED_GATE = "gate"


class EstimatorError(AsrError, ValueError):
    """An estimator was called with an argument it cannot use (e.g. a negative dt)."""


def chi2_quantile(probability: float, dof: int) -> float:
    """The chi-square quantile of the NIS gates, for 1 or 2 degrees of freedom.

    In closed form (scipy.stats gives the same to 1e-12, tests/unit/test_ekf.py; its
    import alone took 1.5 s of each autopilot start): with 1 dof the NIS is the square
    of one standard normal, so the quantile is Phi^-1((1 - p) / 2)^2 (the lower tail:
    (1 + p) / 2 rounds away the digits of a p near 1); with 2 dof its
    CDF is 1 - exp(-x / 2), so the quantile is -2 ln(1 - p).
    """
    if not 0.0 < probability < 1.0:
        raise EstimatorError(f"gate probability must be in (0, 1), got {probability}")
    if dof == 1:
        return statistics.NormalDist().inv_cdf(0.5 * (1.0 - probability)) ** 2
    if dof == 2:
        return -2.0 * math.log1p(-probability)
    raise EstimatorError(f"the gates have 1 or 2 degrees of freedom, not {dof}")


class EkfIndex(enum.IntEnum):
    """Named positions in the EKF state x = [n, e, psi, u, r, b_g, c_n, c_e]."""

    NORTH = 0
    """North position about home, m."""
    EAST = 1
    """East position about home, m."""
    YAW = 2
    """Heading from north, clockwise, rad, wrapped to [-pi, pi)."""
    SURGE = 3
    """Surge speed through the water, m/s."""
    YAW_RATE = 4
    """Yaw rate, rad/s."""
    GYRO_BIAS = 5
    """Bias of the z gyro, rad/s: the gyro reads r + b_g."""
    CURRENT_NORTH = 6
    """Water current over ground, north component, m/s."""
    CURRENT_EAST = 7
    """Water current over ground, east component, m/s."""


N_EKF_STATE = len(EkfIndex)


class MeasurementKind(str, enum.Enum):
    """The kinds of measurement the filters take; statistics are kept per kind."""

    POSITION = "position"
    HEADING = "heading"
    GYRO = "gyro"
    PRESSURE = "pressure"


class Innovation(NamedTuple):
    """What a measurement model returns: y = z - h(x), S = H P H^T + R, H = dh/dx."""

    innovation: FloatArray
    covariance: FloatArray
    jacobian: FloatArray


def heading_from_mag(mag_x_gauss: float, mag_y_gauss: float) -> float:
    """Magnetic heading of a level vehicle from body-frame (forward, starboard) field, rad.

    psi = atan2(-m_y, m_x): the field points north, so seen from a vehicle turned by psi
    it lies at -psi in the body frame. No declination is applied.
    """
    return math.atan2(-mag_y_gauss, mag_x_gauss)


def _row(index: EkfIndex) -> FloatArray:
    H = np.zeros((1, N_EKF_STATE))
    H[0, index] = 1.0
    return H


def position_innovation(
    state: FloatArray, covariance: FloatArray, north_m: float, east_m: float, sigma_m: float
) -> Innovation:
    """Position fix z = [n, e] + v, v ~ N(0, sigma_m^2 I): h(x) = [x_n, x_e]."""
    H = np.zeros((2, N_EKF_STATE))
    H[0, EkfIndex.NORTH] = 1.0
    H[1, EkfIndex.EAST] = 1.0
    y = np.array([north_m - state[EkfIndex.NORTH], east_m - state[EkfIndex.EAST]])
    S = H @ covariance @ H.T + (sigma_m * sigma_m) * np.eye(2)
    return Innovation(y, S, H)


def heading_innovation(
    state: FloatArray, covariance: FloatArray, yaw_rad: float, sigma_rad: float
) -> Innovation:
    """Heading z = psi + v: h(x) = x_psi, innovation wrap(z - psi) in [-pi, pi)."""
    H = _row(EkfIndex.YAW)
    y = np.array([wrap_pi(yaw_rad - float(state[EkfIndex.YAW]))])
    S = H @ covariance @ H.T + sigma_rad * sigma_rad
    return Innovation(y, S, H)


def gyro_innovation(
    state: FloatArray, covariance: FloatArray, yaw_rate_rad_s: float, sigma_rad_s: float
) -> Innovation:
    """Z gyro z = r + b_g + v: h(x) = x_r + x_b."""
    H = np.zeros((1, N_EKF_STATE))
    H[0, EkfIndex.YAW_RATE] = 1.0
    H[0, EkfIndex.GYRO_BIAS] = 1.0
    y = np.array(
        [yaw_rate_rad_s - float(state[EkfIndex.YAW_RATE]) - float(state[EkfIndex.GYRO_BIAS])]
    )
    S = H @ covariance @ H.T + sigma_rad_s * sigma_rad_s
    return Innovation(y, S, H)


@dataclass(frozen=True)
class UpdateResult:
    """Outcome of one measurement update."""

    accepted: bool
    reason: str
    """:data:`ACCEPTED`, :data:`REJECTED_INVALID` or :data:`REJECTED_GATE`."""
    innovation: FloatArray
    """z - h(x) before the update (NaN for an invalid measurement)."""
    nis: float
    """Normalised innovation squared y^T S^-1 y (NaN for an invalid measurement)."""


@dataclass(frozen=True)
class KindStats:
    """Counts of one measurement kind since construction."""

    accepted: int = 0
    rejected_invalid: int = 0
    rejected_gate: int = 0

    @property
    def rejected(self) -> int:
        """All rejections, invalid and gated."""
        return self.rejected_invalid + self.rejected_gate
