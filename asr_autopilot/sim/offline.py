"""Offline closed-loop simulation of the paper's cases (no MAVLink), like its MATLAB runs.

The nonlinear model of eq. 8 is integrated with RK4 between control steps, the
command held over each period. With ``sim.actuator = "thrusters"`` the wrench goes
through the allocator, the jets' limits and the integer PWM map before it acts, as it
will on the robot; with ``"ideal"`` it acts directly, as in the paper.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.allocation import Allocator
from asr_autopilot.control.mpc import IncrementalMpc, SolveStatus
from asr_autopilot.guidance.scenarios import Scenario
from asr_autopilot.settings.config import ControllerConfig
from asr_autopilot.sim.metrics import RunLog, compute_metrics
from asr_autopilot.vehicle.model import ModelParams, rk4_step
from asr_autopilot.vehicle.plant import mismatched_model

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimResult:
    """A finished run: its log and its metrics."""

    scenario: Scenario
    config: ControllerConfig
    log: RunLog
    metrics: dict[str, float | int | None]
    counters: dict[str, int] = field(default_factory=dict)
    """The MPC's counters at the end (:class:`asr_autopilot.control.mpc.MpcCounters`)."""


@dataclass(frozen=True)
class PlantMismatch:
    """How the simulated robot differs from the controller's model, for asr-sweep: the
    factors asr-sitl's ``[plant]`` applies to the model (eq. 7), a constant current,
    and a seeded start offset and measurement noise. The default is the model itself."""

    mass_factor: float = 1.0
    """Multiplies M_u."""
    inertia_factor: float = 1.0
    """Multiplies M_r."""
    damping_factor: float = 1.0
    """Multiplies every damping term (linear and quadratic, surge and yaw)."""
    current_north_m_s: float = 0.0
    current_east_m_s: float = 0.0
    """A constant, uniform water current: it carries the robot without changing its
    motion through the water (eq. 8 is in the water's frame)."""
    initial_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Added to the scenario's start: north m, east m, heading rad."""
    position_noise_m: float = 0.0
    heading_noise_rad: float = 0.0
    """1-sigma of white noise on the position (each axis) and heading the controller
    is given; the metrics are of the true state."""
    seed: int = 0
    """Seeds the measurement noise."""

    def plant_model(self, model: ModelParams) -> ModelParams:
        """``model`` with the factors applied (:func:`mismatched_model`, as asr-sitl)."""
        return mismatched_model(
            model,
            mass_factor=self.mass_factor,
            inertia_factor=self.inertia_factor,
            damping_factor=self.damping_factor,
        )


class _Actuator:
    """Wrench command -> wrench acting on the plant."""

    def __init__(self, config: ControllerConfig) -> None:
        self.ideal = config.sim.actuator == "ideal"
        vehicle = config.vehicle
        self.allocator = Allocator(vehicle.thrusters)
        self.pwm = vehicle.pwm
        self.fwd = np.array([t.max_forward_n for t in vehicle.thrusters])
        self.rev = np.array([t.max_reverse_n for t in vehicle.thrusters])
        self.flip = np.array([t.reversed for t in vehicle.thrusters])

    def __call__(self, tau: FloatArray) -> FloatArray:
        if self.ideal:
            return tau
        thrust = self.allocator.allocate(tau).thrust_n
        pwm_us = self.pwm.thrust_to_pwm(thrust, self.fwd, self.rev, self.flip)
        applied = self.pwm.pwm_to_thrust(pwm_us, self.fwd, self.rev, self.flip)
        return self.allocator.L @ applied


def simulate(
    config: ControllerConfig,
    scenario: Scenario,
    duration_s: float | None = None,
    mismatch: PlantMismatch | None = None,
) -> SimResult:
    """Run ``scenario`` in closed loop for ``duration_s`` (default: the scenario's), the
    plant being the controller's model or, with ``mismatch``, that model changed."""
    dt = config.mpc.dt_s
    steps = round((scenario.duration_s if duration_s is None else duration_s) / dt)
    model = config.vehicle.model
    mismatch = mismatch or PlantMismatch()
    plant = mismatch.plant_model(model)
    drift = np.array([mismatch.current_north_m_s, mismatch.current_east_m_s]) * dt
    rng = np.random.default_rng(mismatch.seed)
    sigma = np.array(
        [mismatch.position_noise_m, mismatch.position_noise_m, mismatch.heading_noise_rad]
    )
    mpc = IncrementalMpc(model, config.mpc, config.adaptive)
    actuator = _Actuator(config)
    traj = scenario.trajectory
    n_pred = config.mpc.prediction_horizon

    t_s: FloatArray = np.arange(steps, dtype=np.float64) * dt
    states = np.empty((steps, 5))
    taus = np.empty((steps, 2))
    refs = np.empty((steps, 5))
    step_time = np.empty(steps)
    constrained = np.zeros(steps, dtype=bool)
    solved = np.zeros(steps, dtype=bool)
    q_log = np.empty((steps, len(config.mpc.output_indices)))

    x = np.array(scenario.initial_state, dtype=np.float64)
    x[:3] += mismatch.initial_offset
    noisy = bool(np.any(sigma > 0.0))
    for k in range(steps):
        t = float(t_s[k])
        window = traj.window(t, dt, n_pred)
        seen = x
        if noisy:
            seen = x.copy()
            seen[:3] += sigma * rng.standard_normal(3)
        t0 = time.perf_counter()
        result = mpc.step(seen, window)
        step_time[k] = time.perf_counter() - t0
        states[k] = x
        taus[k] = result.tau
        refs[k] = traj.at(t)
        constrained[k] = result.constrained
        solved[k] = result.status is SolveStatus.SOLVED
        q_log[k] = result.q_weights
        x = rk4_step(plant, x, actuator(result.tau), dt, config.sim.rk4_substeps)
        x[:2] += drift

    log = RunLog(
        t_s=t_s,
        state=states,
        tau=taus,
        reference=refs,
        step_time_s=step_time,
        constrained=constrained,
        solved=solved,
        q_weights=q_log,
    )
    metrics = compute_metrics(log, traj.path, dt)
    return SimResult(
        scenario=scenario,
        config=config,
        log=log,
        metrics=metrics,
        counters=mpc.counters.as_dict(),
    )
