"""State estimation: the planar navigation EKF and the depth filter.

:mod:`.ekf` holds the EKF over x = [n, e, psi, u, r, b_g, c_n, c_e] (local NED about
home), :mod:`.settings` its settings, :mod:`.measurements` its state layout and pure
measurement models, and :mod:`.depth` the 2-state depth filter fed by the pressure
sensor.
"""

from __future__ import annotations

from asr_autopilot.estimation.depth import (
    DepthFilter,
    DepthFilterSettings,
    depth_from_pressure,
)
from asr_autopilot.estimation.ekf import (
    Ekf,
    NavState,
    continuous_dynamics,
    continuous_jacobian,
    known_nav_state,
    predict_state,
)
from asr_autopilot.estimation.measurements import (
    ACCEPTED,
    N_EKF_STATE,
    REJECTED_GATE,
    REJECTED_INVALID,
    EkfIndex,
    EstimatorError,
    Innovation,
    KindStats,
    MeasurementKind,
    UpdateResult,
    gyro_innovation,
    heading_from_mag,
    heading_innovation,
    position_innovation,
)
from asr_autopilot.estimation.settings import EkfSettings

__all__ = [
    "ACCEPTED",
    "N_EKF_STATE",
    "REJECTED_GATE",
    "REJECTED_INVALID",
    "DepthFilter",
    "DepthFilterSettings",
    "Ekf",
    "EkfIndex",
    "EkfSettings",
    "EstimatorError",
    "Innovation",
    "KindStats",
    "MeasurementKind",
    "NavState",
    "UpdateResult",
    "continuous_dynamics",
    "continuous_jacobian",
    "depth_from_pressure",
    "gyro_innovation",
    "heading_from_mag",
    "heading_innovation",
    "known_nav_state",
    "position_innovation",
    "predict_state",
]
