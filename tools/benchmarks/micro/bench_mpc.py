#!/usr/bin/env python3
"""Benchmark the MPC's step on the paper preset or on what the robot flies.

``--preset paper`` (default): a closed-loop run of the paper preset on the rectangle
(1500 steps). On every n-th step a straightforward port of the textbook method solves
the problem the controller just solved, right after it, and the ratio compares the two
medians over exactly those steps. The port builds Psi, Theta, H and the constraint
matrix with Python loops (speed rows at every step, every bound a general row) and sets
its solver up anew every step (the same backend and settings as the controller's); the
controller sets the QP up once and updates it in place, warm-started. The port uses the
library's closed-form discretisation, so only the QP construction and set-up differ.

``--preset flown``: autopilot.toml's [mpc] over asr.toml (Np = 50, plan linearisation,
the sway model) on line-y3 and the rectangle, 1200 steps each, the plant the MPC's own
model with sway. The baseline there is a shadow controller on the other backend,
stepping on the same states (its commands unused); its command may differ from ours
once either has fallen back, since each then linearises along its own plan.

    python tools/benchmarks/micro/bench_mpc.py [--preset paper|flown] [--solver daqp|osqp]
        [--steps N] [--baseline-steps M] [--eps E] [--agree N] [--json]

Times are of step() + prepare() (the computing of one control period), medians and
p99 in microseconds, with the medians of its parts (prepare, prediction, QP build,
solve, rest) from a clock the bench hands the MPC. ``--json`` prints one object: preset,
solver, steps, median_us, p99_us, step_median_us, step_p99_us, parts_median_us,
fallbacks, max_iter_hits, clip_count, counters, failure_statuses, baseline, median_same_steps_us,
baseline_median_us, ratio, baseline_failures, max_command_difference. Exit status 1
if, on the paper preset, the two commands disagree by more than ``--agree`` N.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from typing import Any

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.linearise import rk4
from asr_autopilot.control.mpc import (
    IncrementalMpc,
    MpcCounters,
    MpcResult,
    SolveStatus,
    StepParts,
)
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.control.qp import INF, DaqpBackend, OsqpBackend, QpBackend, QpOutcome
from asr_autopilot.guidance.scenarios import Scenario, make_scenario
from asr_autopilot.settings.autopilot import AutopilotConfig, load_autopilot
from asr_autopilot.settings.config import (
    ControllerConfig,
    config_dir,
    load_controller,
    preset_path,
)
from asr_autopilot.vehicle.model import ModelParams, discretise, rk4_step

FloatArray = npt.NDArray[np.float64]

#: The two controllers' commands may differ by the solvers' tolerance, no more (N). At
#: eps = 1e-6 one warm-started and one cold-started solve differ by up to 1.7e-3 N
#: (0.04% of the 4 N bound); solved to 1e-10 they agree to 1e-8 N (``--eps 1e-10``).
AGREEMENT_N = 5e-3


class TextbookMpc:
    """The incremental MPC transcribed loop by loop, its solver set up anew each step."""

    def __init__(self, model: ModelParams, s: MpcSettings) -> None:
        self.model = model
        self.s = s

    def step(
        self, state: FloatArray, reference: FloatArray, tau_prev: FloatArray
    ) -> FloatArray | None:
        """The command, or None when the solver does not solve (counted by the caller)."""
        s = self.s
        nx, nu, np_, nc = 5, 2, s.prediction_horizon, s.control_horizon
        x0 = state.copy()
        d = x0[2] - reference[0, 2]
        x0[2] = reference[0, 2] + (d + math.pi) % (2 * math.pi) - math.pi
        dm = discretise(self.model, x0, tau_prev, s.dt_s)
        n = nx + nu
        At = np.zeros((n, n))
        Bt = np.zeros((n, nu))
        for i in range(nx):
            for j in range(nx):
                At[i, j] = dm.A_d[i, j]
            for j in range(nu):
                At[i, nx + j] = dm.B_d[i, j]
                Bt[i, j] = dm.B_d[i, j]
        for j in range(nu):
            At[nx + j, nx + j] = 1.0
            Bt[nx + j, j] = 1.0
        ct = np.concatenate([dm.c_d, np.zeros(nu)])
        C = np.zeros((nx, n))
        for i in range(nx):
            C[i, i] = 1.0
        xi = np.concatenate([x0, tau_prev])
        # Psi xi + drift and Theta of eq. 10, block by block.
        free = np.zeros(np_ * nx)
        Theta = np.zeros((np_ * nx, nc * nu))
        for i in range(np_):
            Ai = np.linalg.matrix_power(At, i + 1)
            drift = np.zeros(n)
            for k in range(i + 1):
                drift += np.linalg.matrix_power(At, k) @ ct
            free[i * nx : (i + 1) * nx] = C @ (Ai @ xi + drift)
            for j in range(nc):
                if j <= i:
                    blk = C @ np.linalg.matrix_power(At, i - j) @ Bt
                    for a in range(nx):
                        for b in range(nu):
                            Theta[i * nx + a, j * nu + b] = blk[a, b]
        Q = np.zeros((np_ * nx, np_ * nx))
        for i in range(np_):
            for a in range(nx):
                Q[i * nx + a, i * nx + a] = s.q_weights[a]
        R = np.zeros((nc * nu, nc * nu))
        for j in range(nc):
            for b in range(nu):
                R[j * nu + b, j * nu + b] = s.r_weights[b]
        E = free - reference.ravel()
        H = Theta.T @ Q @ Theta + R
        # z = [dU; eps_u_over, eps_u_under, eps_r_over, eps_r_under], each slack costing
        # rho_1 eps + rho_2 eps^2
        nv = nc * nu + 4
        P = np.zeros((nv, nv))
        P[: nc * nu, : nc * nu] = 2 * H
        q = np.zeros(nv)
        q[: nc * nu] = 2 * Theta.T @ Q @ E
        for k in range(4):
            P[nc * nu + k, nc * nu + k] = 2 * s.slack_weight
            q[nc * nu + k] = s.slack_linear_weight
        rows: list[FloatArray] = []
        lo: list[float] = []
        hi: list[float] = []
        for j in range(nc):  # dU bounds
            for b in range(nu):
                r = np.zeros(nv)
                r[j * nu + b] = 1.0
                rows.append(r)
                lo.append(s.dtau_min[b])
                hi.append(s.dtau_max[b])
        for j in range(nc):  # U bounds
            for b in range(nu):
                r = np.zeros(nv)
                for k in range(j + 1):
                    r[k * nu + b] = 1.0
                rows.append(r)
                lo.append(s.tau_min[b] - tau_prev[b])
                hi.append(s.tau_max[b] - tau_prev[b])
        limits = (
            (3, s.surge_min_m_s, s.surge_max_m_s, nc * nu, nc * nu + 1),
            (4, -s.yaw_rate_max_rad_s, s.yaw_rate_max_rad_s, nc * nu + 2, nc * nu + 3),
        )
        for i in range(np_):  # soft speed limits at every step, each with its own slacks
            for idx, vmin, vmax, over, under in limits:
                r = np.zeros(nv)
                r[: nc * nu] = Theta[i * nx + idx]
                r[over] = -1.0
                rows.append(r)
                lo.append(-INF)
                hi.append(vmax - free[i * nx + idx])
                r = np.zeros(nv)
                r[: nc * nu] = Theta[i * nx + idx]
                r[under] = 1.0
                rows.append(r)
                lo.append(vmin - free[i * nx + idx])
                hi.append(INF)
        for k in range(4):
            r = np.zeros(nv)
            r[nc * nu + k] = 1.0
            rows.append(r)
            lo.append(0.0)
            hi.append(INF)
        # The same solver as the controller's, with its settings, but set up anew on
        # this step's matrices (every row general, every variable bound absent).
        G = np.array(rows)
        free_z = np.full(nv, INF)
        backend: QpBackend
        if s.solver == "daqp":
            backend = DaqpBackend(nv, len(rows), s.max_iter)
        else:
            scale = np.ones(nv)
            scale[nc * nu :] = min(1.0, 1.0 / math.sqrt(max(s.slack_linear_weight, 1.0)))
            backend = OsqpBackend(P, G, s.eps_abs, s.eps_rel, s.max_iter, False, scale)
        res = backend.solve(P, q, G, -free_z, free_z, np.array(lo), np.array(hi), np.zeros(nv))
        if res.outcome is not QpOutcome.SOLVED:
            return None
        tau: FloatArray = tau_prev + res.z[:nu]
        return tau


@dataclass
class Run:
    """Per-step times (s) of one controller over closed-loop runs, and what it counted."""

    step_s: list[float] = field(default_factory=list)
    """step() + prepare(): the computing of one control period."""
    step_only_s: list[float] = field(default_factory=list)
    prepare_s: list[float] = field(default_factory=list)
    parts: list[StepParts] = field(default_factory=list)
    counters: dict[str, int] = field(default_factory=dict)
    failure_statuses: dict[str, int] = field(default_factory=dict)

    def timed_step(self, mpc: IncrementalMpc, solve: Callable[[], MpcResult]) -> MpcResult:
        """``solve()`` (one ``mpc.step``) and the next step's ``mpc.prepare()``, each timed
        and kept with the step's parts."""
        t0 = time.perf_counter()
        result = solve()
        t1 = time.perf_counter()
        mpc.prepare()
        t2 = time.perf_counter()
        self.step_s.append(t2 - t0)
        self.step_only_s.append(t1 - t0)
        self.prepare_s.append(t2 - t1)
        self.parts.append(mpc.last_parts_s)
        return result

    def add_counters(self, counters: MpcCounters) -> None:
        for key, value in counters.as_dict().items():
            self.counters[key] = self.counters.get(key, 0) + value
        for status, count in counters.failure_statuses.items():
            self.failure_statuses[status] = self.failure_statuses.get(status, 0) + count


@dataclass
class Baseline:
    """The other controller, timed on some of the same steps, right after ours."""

    name: str
    ours_s: list[float] = field(default_factory=list)
    theirs_s: list[float] = field(default_factory=list)
    failures: int = 0
    max_difference_n: float = 0.0


def _scenario(config: ControllerConfig, name: str) -> Scenario:
    return make_scenario(
        name,
        speed_m_s=config.guidance.cruise_speed_m_s,
        corner_radius_m=config.guidance.corner_radius_m,
    )


def run_paper(config: ControllerConfig, steps: int, every: int) -> tuple[Run, Baseline]:
    """The paper preset in closed loop on the rectangle; every ``every``-th step the textbook
    port solves the same problem right after it, so both are timed under the same machine
    conditions (a shared VM's speed drifts over seconds)."""
    scenario = _scenario(config, "rectangle")
    model, s = config.vehicle.model, config.mpc
    mpc = IncrementalMpc(model, s, config.adaptive, clock=time.perf_counter)
    textbook = TextbookMpc(model, s)
    run, base = Run(), Baseline(name=f"textbook port (loops, {s.solver} set up every step)")
    x = np.asarray(scenario.initial_state, dtype=np.float64)
    for k in range(steps):
        ref = scenario.trajectory.window(k * s.dt_s, s.dt_s, s.prediction_horizon)
        prev = mpc.tau_prev.copy()
        result = run.timed_step(mpc, partial(mpc.step, x, ref))
        if k % every == 0:
            base.ours_s.append(run.step_s[-1])
            t0 = time.perf_counter()
            tau = textbook.step(x, ref, prev)
            base.theirs_s.append(time.perf_counter() - t0)
            if tau is None:
                base.failures += 1
            else:
                diff = float(np.max(np.abs(tau - result.tau)))
                base.max_difference_n = max(base.max_difference_n, diff)
        x = rk4_step(model, x, result.tau, s.dt_s, config.sim.rk4_substeps)
    run.add_counters(mpc.counters)
    return run, base


def run_flown(
    flown: AutopilotConfig, steps: int, every: int, other_solver: str
) -> tuple[Run, Baseline]:
    """What the robot flies on line-y3 and the rectangle, each ``steps`` long, the plant the
    MPC's own model with sway (the wrench acting directly). A shadow controller with the
    other backend steps on the same states (its commands unused, so it keeps its own warm
    start) and is timed every ``every``-th step right after ours."""
    config, sway = flown.controller, flown.ekf.sway_model()
    model, s = config.vehicle.model, config.mpc
    run = Run()
    base = Baseline(name=f"the same controller on {other_solver}")
    for path in ("line-y3", "rectangle"):
        scenario = _scenario(config, path)
        mpc = IncrementalMpc(model, s, config.adaptive, sway, clock=time.perf_counter)
        shadow_s = dataclasses.replace(s, solver=other_solver)
        shadow = IncrementalMpc(model, shadow_s, config.adaptive, sway)
        x = np.append(np.asarray(scenario.initial_state, dtype=np.float64), 0.0)[None, :]
        for k in range(steps):
            ref = scenario.trajectory.window(k * s.dt_s, s.dt_s, s.prediction_horizon)
            state, v = x[0, :5], float(x[0, 5])
            prev = mpc.tau_prev.copy()
            result = run.timed_step(mpc, partial(mpc.step, state, ref, sway_m_s=v))
            t0 = time.perf_counter()
            other = shadow.step(state, ref, tau_prev=prev, sway_m_s=v)
            shadow.prepare()
            t_other = time.perf_counter() - t0
            if k % every == 0:
                base.ours_s.append(run.step_s[-1])
                base.theirs_s.append(t_other)
            if other.status is not SolveStatus.SOLVED:
                base.failures += 1
            elif result.status is SolveStatus.SOLVED:
                diff = float(np.max(np.abs(other.tau - result.tau)))
                base.max_difference_n = max(base.max_difference_n, diff)
            x = rk4(model, sway, x, result.tau[None, :], s.dt_s)
        run.add_counters(mpc.counters)
    return run, base


def _median_us(values: list[float]) -> float:
    return float(np.median(np.array(values))) * 1e6 if values else 0.0


def report_of(preset: str, solver: str, run: Run, base: Baseline) -> dict[str, Any]:
    """The JSON object (times in microseconds; medians unless named p99)."""
    us = np.array(run.step_s) * 1e6
    parts = {
        "prepare_us": _median_us(run.prepare_s),
        "prediction_us": _median_us([p.prediction_s for p in run.parts]),
        "qp_build_us": _median_us([p.qp_build_s for p in run.parts]),
        "solve_us": _median_us([p.solve_s for p in run.parts]),
        "rest_us": _median_us([p.rest_s for p in run.parts]),
    }
    same = _median_us(base.ours_s)
    theirs = _median_us(base.theirs_s)
    return {
        "preset": preset,
        "solver": solver,
        "steps": len(run.step_s),
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "step_median_us": _median_us(run.step_only_s),
        "step_p99_us": float(np.percentile(np.array(run.step_only_s) * 1e6, 99)),
        "parts_median_us": parts,
        "fallbacks": run.counters.get("fallbacks", 0),
        "max_iter_hits": run.counters.get("max_iter_hits", 0),
        "clip_count": run.counters.get("clip_count", 0),
        "counters": run.counters,
        "failure_statuses": run.failure_statuses,
        "baseline": base.name,
        "median_same_steps_us": same,
        "baseline_median_us": theirs,
        "ratio": theirs / same if same > 0 else None,
        "baseline_failures": base.failures,
        "max_command_difference": base.max_difference_n,
    }


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--preset", choices=("paper", "flown"), default="paper")
    parser.add_argument(
        "--solver", choices=("daqp", "osqp"), default=None, help="QP backend (default: preset's)"
    )
    parser.add_argument(
        "--steps",
        type=int,
        default=None,
        help="closed-loop steps to time (paper: 1500 of the rectangle; flown: 1200 of each path)",
    )
    parser.add_argument(
        "--baseline-steps",
        type=int,
        default=300,
        help="steps of the same run, evenly spread over it, to time the baseline on",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--eps",
        type=float,
        default=None,
        help="OSQP eps_abs = eps_rel for both controllers (default: preset)",
    )
    parser.add_argument(
        "--agree",
        type=float,
        default=AGREEMENT_N,
        metavar="N",
        help=f"largest allowed command difference (default {AGREEMENT_N} N)",
    )
    args = parser.parse_args(argv)
    flown = load_autopilot(config_dir() / "autopilot.toml")
    config = load_controller(preset_path("paper")) if args.preset == "paper" else flown.controller
    mpc_s = config.mpc
    if args.solver is not None:
        mpc_s = dataclasses.replace(mpc_s, solver=args.solver)
    if args.eps is not None:
        mpc_s = dataclasses.replace(mpc_s, eps_abs=args.eps, eps_rel=args.eps, max_iter=1_000_000)
    config = dataclasses.replace(config, mpc=mpc_s)
    if args.preset == "paper":
        steps = 1500 if args.steps is None else args.steps
        every = max(1, steps // max(1, args.baseline_steps))
        run, base = run_paper(config, steps, every)
    else:
        steps = 1200 if args.steps is None else args.steps
        every = max(1, 2 * steps // max(1, args.baseline_steps))
        other = "osqp" if mpc_s.solver == "daqp" else "daqp"
        flown = dataclasses.replace(flown, controller=config)
        run, base = run_flown(flown, steps, every, other)
    report = report_of(args.preset, mpc_s.solver, run, base)
    if args.json:
        print(json.dumps(report))
    else:
        _print(report, config)
    worst = base.max_difference_n
    # Only the textbook port solves exactly our QP; the flown shadow linearises along its
    # own plan.
    if args.preset == "paper" and worst > args.agree:
        print(f"the controllers disagree by {worst:.3g} > {args.agree} N", file=sys.stderr)
        return 1
    return 0


def _print(report: dict[str, Any], config: ControllerConfig) -> None:
    s = config.mpc
    parts = report["parts_median_us"]
    print(
        f"MPC step, {report['preset']} preset, {report['solver']}: Np = {s.prediction_horizon},"
        f" Nc = {s.control_horizon}, linearisation {s.linearisation},"
        f" {report['steps']} closed-loop steps"
    )
    print(
        f"  step + prepare: median {report['median_us']:8.0f} us, p99 {report['p99_us']:8.0f} us"
        f"  (step alone: median {report['step_median_us']:.0f} us)"
    )
    print(
        "  parts (medians, us): "
        + ", ".join(f"{k.removesuffix('_us')} {v:.0f}" for k, v in parts.items())
    )
    print(
        f"  fallbacks {report['fallbacks']}, max_iter hits {report['max_iter_hits']},"
        f" clips {report['clip_count']}"
    )
    print(
        f"  {report['baseline']}: median {report['baseline_median_us']:.0f} us against ours"
        f" {report['median_same_steps_us']:.0f} us on the same steps:"
        f" ratio {report['ratio']:.1f}x ({report['baseline_failures']} baseline failures)"
    )
    print(f"  largest difference of the two commands: {report['max_command_difference']:.2e} N")


if __name__ == "__main__":
    sys.exit(main())
