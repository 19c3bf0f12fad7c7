"""Settings of the incremental MPC (eqs. 10-13): horizons, weights, bounds, the soft
limits and the QP backend.

Apart from :mod:`asr_autopilot.control.mpc` so that the configuration loaders (and the
SITL, which reads the presets) import the settings without the controller and its
compiled kernels.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from asr_autopilot.errors import SettingError
from asr_autopilot.schema import param


class Output(str, enum.Enum):
    """Which part of the state the cost tracks (eq. 11's eta)."""

    FULL = "full"
    """eta = [x, y, theta, u, r]: the paper's five-entry Q; u_ref and r_ref from the path."""
    POSE = "pose"
    """eta = [x, y, theta] of eq. 9."""


@dataclass(frozen=True)
class MpcSettings:
    """Settings of the incremental MPC. Defaults are the ``paper`` preset (section IV.A)."""

    dt_s: float = param(0.05, unit="s", doc="T: control period", lo=0.001, hi=1.0)
    prediction_horizon: int = param(15, unit="steps", doc="Np: prediction horizon", lo=1, hi=200)
    control_horizon: int = param(8, unit="steps", doc="Nc: number of free moves", lo=1, hi=200)
    linearisation: str = param(
        "state",
        unit="-",
        doc="where the prediction model is linearised: state = once, about the current "
        "state (eq. 10); plan = at every step, along the previous plan",
        choices=("state", "plan"),
    )
    output: str = param(
        "full",
        unit="-",
        doc="tracked output: full = [x,y,theta,u,r], pose = [x,y,theta]",
        choices=("full", "pose"),
    )
    q_weights: tuple[float, ...] = param(
        (1.0, 10.0, 1.0, 1.0, 1.0),
        unit="1/unit^2",
        length=5,
        lo=0.0,
        hi=1e6,
        doc="Q: output-error weights on x, y, theta, u, r (u, r ignored for pose output)",
    )
    r_weights: tuple[float, ...] = param(
        (0.01, 0.01),
        unit="1/N^2, 1/(N m)^2",
        length=2,
        lo=0.0,
        lo_open=True,
        hi=1e6,
        doc="R: weights on the increments of F_u and F_r",
    )
    slack_linear_weight: float = param(
        1e4,
        unit="1/(m/s), 1/(rad/s)",
        doc="rho_1: weight of each slack itself (the exact L1 penalty): above the largest "
        "multiplier of a speed limit a limit gives only where it must",
        lo=0.0,
        hi=1e10,
    )
    slack_weight: float = param(
        1e4,
        unit="1/(m/s)^2, 1/(rad/s)^2",
        doc="rho_2 (rho): weight of each squared slack, the small quadratic term beside "
        "slack_linear_weight",
        lo=0.0,
        lo_open=True,
        hi=1e10,
    )
    tau_min: tuple[float, ...] = param(
        (-4.0, -4.0), unit="N, N m", length=2, lo=-1e3, hi=1e3, doc="U_min: lowest F_u and F_r"
    )
    tau_max: tuple[float, ...] = param(
        (4.0, 4.0), unit="N, N m", length=2, lo=-1e3, hi=1e3, doc="U_max: highest F_u and F_r"
    )
    dtau_min: tuple[float, ...] = param(
        (-1.0, -1.0),
        unit="N, N m per step",
        length=2,
        lo=-1e3,
        hi=0.0,
        doc="dU_min: most negative change of F_u and F_r in one step",
    )
    dtau_max: tuple[float, ...] = param(
        (1.0, 1.0),
        unit="N, N m per step",
        length=2,
        lo=0.0,
        hi=1e3,
        doc="dU_max: most positive change of F_u and F_r in one step",
    )
    surge_min_m_s: float = param(
        -0.3, unit="m/s", doc="soft lower limit on surge speed u (Problem 1)", lo=-10.0, hi=0.0
    )
    surge_max_m_s: float = param(
        0.6, unit="m/s", doc="soft upper limit on surge speed u (Problem 1)", lo=0.0, hi=10.0
    )
    yaw_rate_max_rad_s: float = param(
        1.5,
        unit="rad/s",
        doc="soft limit on |yaw rate r| (Problem 1)",
        lo=0.0,
        lo_open=True,
        hi=50.0,
    )
    solver: str = param(
        "daqp",
        unit="-",
        doc="QP solver: daqp = dual active set, exact (default); osqp = ADMM to eps_abs/eps_rel",
        choices=("daqp", "osqp"),
    )
    eps_abs: float = param(
        1e-6, unit="-", doc="OSQP absolute tolerance", lo=0.0, lo_open=True, hi=1e-1
    )
    eps_rel: float = param(
        1e-6, unit="-", doc="OSQP relative tolerance", lo=0.0, lo_open=True, hi=1e-1
    )
    max_iter: int = param(
        4000,
        unit="iterations",
        doc="iteration limit of a solve (OSQP: ADMM iterations; DAQP: active-set changes)",
        lo=10,
        hi=100000,
    )
    polishing: bool = param(
        False,
        unit="-",
        doc="OSQP solution polishing; off: it prints on every solve without an active set "
        "(osqp issue 785) and can accept a worse point (osqp issue 790)",
    )

    def __post_init__(self) -> None:
        if self.control_horizon > self.prediction_horizon:
            raise SettingError(
                "control_horizon",
                f"{self.control_horizon} exceeds prediction_horizon {self.prediction_horizon}",
            )
        for i, name in enumerate(("F_u", "F_r")):
            if not self.tau_min[i] < self.tau_max[i]:
                raise SettingError("tau_min", f"want tau_min < tau_max for {name}")
            # The fallback ramps to zero wrench: zero must be a command the box allows,
            # and the wrench must be able to move both ways.
            if not self.tau_min[i] <= 0.0 <= self.tau_max[i]:
                raise SettingError("tau_min", f"want tau_min <= 0 <= tau_max for {name}")
            if not self.dtau_min[i] < 0.0 < self.dtau_max[i]:
                raise SettingError("dtau_min", f"want dtau_min < 0 < dtau_max for {name}")
        if not self.surge_min_m_s < self.surge_max_m_s:
            raise SettingError("surge_min_m_s", "want surge_min_m_s < surge_max_m_s")

    @property
    def output_indices(self) -> tuple[int, ...]:
        """State indices of the tracked output eta."""
        return (0, 1, 2, 3, 4) if self.output == Output.FULL.value else (0, 1, 2)
