"""Offline closed-loop simulation of the paper's cases (no MAVLink), like its MATLAB runs.

The nonlinear model of eq. 8 is integrated with RK4 between control steps, the
command held over each period. With ``sim.actuator = "thrusters"`` the wrench goes
through the allocator, the jets' limits and the integer PWM map before it acts, as it
will on the robot; with ``"ideal"`` it acts directly, as in the paper.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.allocation import Allocator
from asr_autopilot.control.model import rk4_step
from asr_autopilot.control.mpc import IncrementalMpc, SolveStatus
from asr_autopilot.guidance.scenarios import Scenario
from asr_autopilot.settings.config import ControllerConfig
from asr_autopilot.sim.metrics import RunLog, compute_metrics

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class SimResult:
    """A finished run: its log and its metrics."""

    scenario: Scenario
    config: ControllerConfig
    log: RunLog
    metrics: dict[str, float | int | None]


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
    config: ControllerConfig, scenario: Scenario, duration_s: float | None = None
) -> SimResult:
    """Run ``scenario`` in closed loop for ``duration_s`` (default: the scenario's)."""
    dt = config.mpc.dt_s
    steps = round((scenario.duration_s if duration_s is None else duration_s) / dt)
    model = config.vehicle.model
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

    x = np.asarray(scenario.initial_state, dtype=np.float64)
    for k in range(steps):
        t = float(t_s[k])
        window = traj.window(t, dt, n_pred)
        t0 = time.perf_counter()
        result = mpc.step(x, window)
        step_time[k] = time.perf_counter() - t0
        states[k] = x
        taus[k] = result.tau
        refs[k] = traj.at(t)
        constrained[k] = result.constrained
        solved[k] = result.status is SolveStatus.SOLVED
        q_log[k] = result.q_weights
        x = rk4_step(model, x, actuator(result.tau), dt, config.sim.rk4_substeps)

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
    return SimResult(scenario=scenario, config=config, log=log, metrics=metrics)
