"""How the simulated robot differs from the vehicle file: asr-sitl's ``[plant]`` table
(:mod:`sitl.settings`), here so that asr-sweep checks a sweep's plant values against the
same ranges without importing the SITL."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from asr_autopilot.schema import param
from asr_autopilot.vehicle.model import ModelParams


def mismatched_model(
    model: ModelParams, *, mass_factor: float, inertia_factor: float, damping_factor: float
) -> ModelParams:
    """The 3-DOF model (eq. 7) of a robot that differs from ``model`` by the factors:
    M_u times ``mass_factor``, M_r times ``inertia_factor``, every damping term (linear
    and quadratic, surge and yaw) times ``damping_factor``. The one place the factors
    are applied, for asr-sitl's plant and asr-sim's."""
    d = damping_factor
    return replace(
        model,
        mass_surge_kg=model.mass_surge_kg * mass_factor,
        inertia_yaw_kg_m2=model.inertia_yaw_kg_m2 * inertia_factor,
        damping_surge_lin_n_s_m=model.damping_surge_lin_n_s_m * d,
        damping_surge_quad_n_s2_m2=model.damping_surge_quad_n_s2_m2 * d,
        damping_yaw_lin_n_m_s=model.damping_yaw_lin_n_m_s * d,
        damping_yaw_quad_n_m_s2=model.damping_yaw_quad_n_m_s2 * d,
    )


@dataclass(frozen=True)
class PlantSettings:
    """How the simulated robot differs from the vehicle file, and what the paper leaves out.

    The factors create a deliberate plant/controller mismatch; sway, heave, current
    and the jets' lag are physics the controller's 3-DOF model (eqs. 6-7) neglects.
    """

    mass_factor: float = param(
        1.0,
        unit="-",
        doc="multiplies the vehicle's M_u and mass_sway_kg",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    inertia_factor: float = param(
        1.0, unit="-", doc="multiplies the vehicle's M_r", lo=0.0, lo_open=True, hi=10.0
    )
    damping_factor: float = param(
        1.0,
        unit="-",
        doc="multiplies every damping term (surge, yaw, sway, heave)",
        lo=0.0,
        lo_open=True,
        hi=10.0,
    )
    thruster_lag_s: float = param(
        0.08,
        unit="s",
        doc="first-order lag time constant of each jet's thrust (0 = none)",
        lo=0.0,
        hi=5.0,
    )
    reverse_thrust_factor: float = param(
        1.0,
        unit="-",
        doc="multiplies the reverse thrust of every jet on top of the PWM map",
        lo=0.0,
        hi=1.0,
    )
    current_north_m_s: float = param(
        0.0, unit="m/s", doc="constant water current, north component", lo=-5.0, hi=5.0
    )
    current_east_m_s: float = param(
        0.0, unit="m/s", doc="constant water current, east component", lo=-5.0, hi=5.0
    )
    sway_coupling: float = param(
        0.0,
        unit="-",
        doc="factor on the Coriolis terms coupling surge, sway and yaw (0 = no side-slip)",
        lo=0.0,
        hi=2.0,
    )
    mass_sway_kg: float = param(
        10.0, unit="kg", doc="M_v: mass plus sway added mass", lo=0.0, lo_open=True, hi=1e3
    )
    sway_damping_lin_n_s_m: float = param(
        4.0, unit="N s/m", doc="d_v: linear sway damping", lo=0.0, hi=1e3
    )
    sway_damping_quad_n_s2_m2: float = param(
        18.0, unit="N s^2/m^2", doc="Y_v: quadratic sway damping", lo=0.0, hi=1e4
    )
    buoyancy_n: float = param(
        0.0,
        unit="N",
        doc="net upward force, buoyancy minus weight (0 = neutral, > 0 floats up)",
        lo=-100.0,
        hi=100.0,
    )
    mass_heave_kg: float = param(
        10.0, unit="kg", doc="M_w: mass plus heave added mass", lo=0.0, lo_open=True, hi=1e3
    )
    heave_damping_lin_n_s_m: float = param(
        2.0, unit="N s/m", doc="d_w: linear heave damping", lo=0.0, hi=1e3
    )
    heave_damping_quad_n_s2_m2: float = param(
        18.0, unit="N s^2/m^2", doc="Z_w: quadratic heave damping", lo=0.0, hi=1e4
    )
    initial_depth_m: float = param(
        0.2, unit="m", doc="depth at t = 0 (positive down, 0 = surface)", lo=0.0, hi=1e3
    )
    initial_north_m: float = param(0.0, unit="m", doc="north of home at t = 0", lo=-1e6, hi=1e6)
    initial_east_m: float = param(0.0, unit="m", doc="east of home at t = 0", lo=-1e6, hi=1e6)
    initial_heading_rad: float = param(
        0.0,
        unit="rad",
        doc="heading at t = 0, from north, clockwise",
        lo=-2.0 * math.pi,
        hi=2.0 * math.pi,
    )

    def plant_model(self, model: ModelParams) -> ModelParams:
        """The simulated robot's surge-yaw model: ``model`` with the factors applied
        (sway and heave, which the vehicle file does not hold, are scaled where the
        plant reads them)."""
        return mismatched_model(
            model,
            mass_factor=self.mass_factor,
            inertia_factor=self.inertia_factor,
            damping_factor=self.damping_factor,
        )


@dataclass(frozen=True)
class SimSettings:
    """The offline closed-loop simulation (asr-sim)."""

    actuator: str = param(
        "ideal",
        unit="-",
        choices=("ideal", "thrusters"),
        doc="ideal: the MPC's wrench acts directly, as in the paper's MATLAB runs; "
        "thrusters: through allocation, saturation and the PWM map",
    )
    rk4_substeps: int = param(
        5, unit="-", doc="RK4 steps per control period for the plant", lo=1, hi=1000
    )
