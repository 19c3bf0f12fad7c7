#!/usr/bin/env python3
"""Benchmark one full MPC step against a straightforward port of the textbook method.

Both controllers solve the same QP (eqs. 10-13, same linearisation, same tolerances)
at the same states, from a closed-loop run of the paper preset on the rectangle: on
every n-th step the baseline solves the problem the fast controller just solved, right
after it, and the ratio compares the two medians over exactly those steps.

The baseline builds Psi, Theta, H and the constraint matrix with Python loops and sets
OSQP up anew every step, as a direct transcription of the textbook method does;
asr_autopilot's controller sets the QP up once and updates it in place, warm-started.
The baseline uses the library's closed-form discretisation, so only the QP
construction and set-up differ (a full textbook port would call scipy's expm as well).

    python tools/bench_mpc.py [--steps N] [--baseline-steps M] [--eps E] [--json]

prints median and p99 of the step in microseconds, the baseline's median and their
ratio; ``--json`` prints {"median_us", "p99_us", "median_same_steps_us",
"baseline_median_us", "ratio", "max_command_difference"} instead. Exit status 1 if
the two controllers' commands disagree by more than the solvers' tolerance.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
import osqp
import scipy.sparse as sp

from asr_autopilot.control.model import ModelParams, discretise, rk4_step
from asr_autopilot.control.mpc import IncrementalMpc, MpcSettings
from asr_autopilot.errors import AsrError
from asr_autopilot.guidance.scenarios import make_scenario
from asr_autopilot.settings.config import ControllerConfig, load_controller, preset_path

FloatArray = npt.NDArray[np.float64]

#: The two controllers' commands may differ by the solvers' tolerance, no more (N). At
#: eps = 1e-6 one warm-started and one cold-started solve differ by up to 1.7e-3 N
#: (0.04% of the 4 N bound); solved to 1e-10 they agree to 1e-8 N (``--eps 1e-10``).
AGREEMENT_N = 5e-3


class BaselineError(AsrError, RuntimeError):
    """The textbook baseline's solve failed (the benchmark has no result)."""


class TextbookMpc:
    """The incremental MPC transcribed loop by loop, OSQP set up anew each step."""

    def __init__(self, model: ModelParams, s: MpcSettings) -> None:
        self.model = model
        self.s = s

    def step(self, state: FloatArray, reference: FloatArray, tau_prev: FloatArray) -> FloatArray:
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
        nv = nc * nu + 1
        P = np.zeros((nv, nv))
        P[: nc * nu, : nc * nu] = 2 * H
        P[-1, -1] = 2 * s.slack_weight
        q = np.zeros(nv)
        q[: nc * nu] = 2 * Theta.T @ Q @ E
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
            (3, s.surge_min_m_s, s.surge_max_m_s),
            (4, -s.yaw_rate_max_rad_s, s.yaw_rate_max_rad_s),
        )
        for i in range(np_):  # soft speed limits at every step
            for idx, vmin, vmax in limits:
                r = np.zeros(nv)
                r[: nc * nu] = Theta[i * nx + idx]
                r[-1] = -1.0
                rows.append(r)
                lo.append(-osqp.constant("OSQP_INFTY"))
                hi.append(vmax - free[i * nx + idx])
                r = np.zeros(nv)
                r[: nc * nu] = Theta[i * nx + idx]
                r[-1] = 1.0
                rows.append(r)
                lo.append(vmin - free[i * nx + idx])
                hi.append(osqp.constant("OSQP_INFTY"))
        r = np.zeros(nv)
        r[-1] = 1.0
        rows.append(r)
        lo.append(0.0)
        hi.append(osqp.constant("OSQP_INFTY"))
        solver = osqp.OSQP()
        solver.setup(
            sp.csc_matrix(np.triu(P)),
            q,
            sp.csc_matrix(np.array(rows)),
            np.array(lo),
            np.array(hi),
            verbose=False,
            eps_abs=s.eps_abs,
            eps_rel=s.eps_rel,
            max_iter=s.max_iter,
            polishing=False,
        )
        res = solver.solve(raise_error=False)
        if res.info.status_val != osqp.SolverStatus.OSQP_SOLVED:
            raise BaselineError(f"baseline did not solve: {res.info.status}")
        tau: FloatArray = tau_prev + np.asarray(res.x[:nu])
        return tau


@dataclass
class Timings:
    """Step times (s) of both controllers and how far their commands differ."""

    ours_s: list[float] = field(default_factory=list)
    ours_on_baseline_steps_s: list[float] = field(default_factory=list)
    baseline_s: list[float] = field(default_factory=list)
    max_difference_n: float = 0.0


def run_closed_loop(config: ControllerConfig, steps: int, baseline_every: int) -> Timings:
    """The fast MPC in closed loop on the rectangle; every ``baseline_every``-th step the
    textbook port solves the same problem right after it, so both are timed under the
    same machine conditions (a shared VM's speed drifts over seconds)."""
    scenario = make_scenario(
        "rectangle",
        speed_m_s=config.guidance.cruise_speed_m_s,
        corner_radius_m=config.guidance.corner_radius_m,
    )
    model, s = config.vehicle.model, config.mpc
    mpc = IncrementalMpc(model, s, config.adaptive)
    baseline = TextbookMpc(model, s)
    x = np.asarray(scenario.initial_state, dtype=np.float64)
    out = Timings()
    for k in range(steps):
        ref = scenario.trajectory.window(k * s.dt_s, s.dt_s, s.prediction_horizon)
        prev = mpc.tau_prev.copy()
        t0 = time.perf_counter()
        result = mpc.step(x, ref)
        out.ours_s.append(time.perf_counter() - t0)
        if k % baseline_every == 0:
            out.ours_on_baseline_steps_s.append(out.ours_s[-1])
            t0 = time.perf_counter()
            tau = baseline.step(x, ref, prev)
            out.baseline_s.append(time.perf_counter() - t0)
            out.max_difference_n = max(
                out.max_difference_n, float(np.max(np.abs(tau - result.tau)))
            )
        x = rk4_step(model, x, result.tau, s.dt_s, config.sim.rk4_substeps)
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point; see the module docstring."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--steps", type=int, default=1500, help="closed-loop steps to time")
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
    config = load_controller(preset_path("paper"))
    if args.eps is not None:
        mpc = dataclasses.replace(
            config.mpc, eps_abs=args.eps, eps_rel=args.eps, max_iter=1_000_000
        )
        config = dataclasses.replace(config, mpc=mpc)
    every = max(1, args.steps // max(1, args.baseline_steps))
    timings = run_closed_loop(config, args.steps, every)
    worst = timings.max_difference_n
    us = np.array(timings.ours_s) * 1e6
    same_us = np.array(timings.ours_on_baseline_steps_s) * 1e6
    base_us = np.array(timings.baseline_s) * 1e6
    report = {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "median_same_steps_us": float(np.median(same_us)),
        "baseline_median_us": float(np.median(base_us)),
        "ratio": float(np.median(base_us) / np.median(same_us)),
        "max_command_difference": worst,
    }
    if args.json:
        print(json.dumps(report))
    else:
        print(
            f"MPC step, Np = {config.mpc.prediction_horizon}, Nc = {config.mpc.control_horizon}"
            f", {len(us)} closed-loop steps of the rectangle (paper preset)"
        )
        print(
            f"  asr_autopilot IncrementalMpc: median {report['median_us']:8.0f} us,"
            f" p99 {report['p99_us']:8.0f} us"
        )
        print(
            f"  the same on the {len(base_us)} steps the baseline ran:"
            f" median {report['median_same_steps_us']:8.0f} us"
        )
        print(
            f"  textbook port (loops, setup every step): median "
            f"{report['baseline_median_us']:8.0f} us on those steps"
        )
        print(f"  ratio (baseline / ours, medians on the same steps): {report['ratio']:.1f}x")
        print(f"  largest difference of the two commands: {worst:.2e} N")
    if worst > args.agree:
        print(f"the controllers disagree by {worst:.3g} > {args.agree} N", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
