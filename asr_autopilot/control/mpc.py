"""Incremental, constrained MPC (paper eqs. 10-13) as one dense QP, solved by DAQP or OSQP.

Augmented state ``xi(k) = [x(k); tau(k-1)]`` (eq. 10). The decision variable is
``z = [dU; eps]``: the wrench increments ``dU = [dtau(k) .. dtau(k+Nc-1)]`` and four
slacks ``eps = [eps_u+, eps_u-, eps_r+, eps_r-]`` (:class:`Slack`), one per soft
quantity. The cost of eq. 11, with each slack's exact L1 penalty beside its square::

    J = sum_{i=1..Np} |eta(k+i) - eta_ref(k+i)|_Q^2 + sum_{i=0..Nc-1} |dtau(k+i)|_R^2
        + sum_s (rho_1 eps_s + rho_2 eps_s^2)

is written, with the prediction ``Y = Psi xi + Theta dU + (free drift)`` (eq. 10) and the
free-response error ``E = Y_free - Y_ref``, as ``dU' H dU + 2 E' Qbar Theta dU + ...``
with ``H = Theta' Qbar Theta + Rbar`` (eqs. 12-13). Both solvers minimise
``1/2 z'Pz + q'z``, so ``P = blkdiag(2 H, 2 rho_2 I)`` and
``q = [2 Theta' Qbar E; rho_1 1]``: the quadratic halves doubled, not one.

Constraints (eq. 11 and Problem 1): simple bounds ``dtau_min <= dtau(k+i) <= dtau_max``
and ``eps >= 0``; general rows (dense, every entry kept)

* U (hard, Nc*2 rows): ``tau_min <= tau(k-1) + sum_{j<=i} dtau(k+j) <= tau_max``,
* upper speed rows: ``u(k+i) - eps_u+ <= u_max`` and ``r(k+i) - eps_r+ <= r_max``,
* lower speed rows: ``u(k+i) + eps_u- >= u_min`` and ``r(k+i) + eps_r- >= -r_max``,

each speed row softened by its own slack only, so a violation the robot cannot avoid
(a surge it cannot brake in time) loosens no other limit. With rho_1 above the limit's
multiplier the penalty is exact: a limit that can hold, holds, with its slack exactly
zero. With one model over the horizon (state linearisation, no sway) the speed rows
sit at steps 1..Nc and Np (see ``_build_qp_structure`` for why that bounds every step);
with a model per step (plan linearisation) or sway, at every step.

The default backend, DAQP (:mod:`asr_autopilot.control.qp`), is a dual active-set
method: the optimum of the active set it ends on is exact to round-off, warm-started
from the last step's. OSQP (``solver = "osqp"``) remains selectable, to eps_abs/eps_rel.
A failed solve falls back to the last plan's next move, then to a ramp to zero, and is
counted (:class:`MpcCounters`); the command is then clipped to U and dU as a guard
that the QP's own rows make idle (counted in ``clip_count`` when it acts).

Linearisation (``linearisation = "state"``, the paper's): about the current state and
the previous input, once per step, with the affine term of
:func:`asr_autopilot.control.linearise.linearise_along` (the zero-order hold of the
linearised model and one RK4 step), and held over the horizon (eq. 10 uses one
Theta). The current state is chosen over the reference because the robot starts
metres and up to pi rad away from the reference in every one of the paper's cases: a
model linearised at the reference would predict the response of a robot that is not
there, while the current-state model is exact to first order where the first move, the
only one applied, acts. With T = 0.05 s and Np = 15 the horizon is 0.75 s, short enough
for the held heading linearisation.

``linearisation = "plan"`` relinearises at every horizon step instead, about the
previous step's optimal plan shifted by one step (its predicted states and wrenches;
:mod:`asr_autopilot.control.linearise`), so Theta is built from Np different models. That keeps
a longer horizon honest through turns, where cos and sin of a heading held for 1-2 s
are far from the heading the robot will have. With no previous plan (the first step,
after a failure) it falls back to the current state.

Sway: given a :class:`~asr_autopilot.vehicle.model.SwayModel`, the prediction carries a sixth
state, the sway speed v (last, so indices 0-4 keep their meaning), with the Coriolis
coupling eq. 8 drops; the cost and the limits still act on eqs. 8-9's five states.

The arithmetic of a step (eqs. 9-13: the models, the prediction, the QP's cost and rows)
runs in the compiled loops of :mod:`asr_autopilot.control.kernels`; this class keeps
the state between steps, the solver and the checks.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from asr_autopilot.angles import wrap_pi
from asr_autopilot.control import kernels
from asr_autopilot.control.adaptive import AdaptiveSettings, adaptive_weights
from asr_autopilot.control.linearise import state_size
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.control.qp import (
    INF,
    DaqpBackend,
    OsqpBackend,
    QpBackend,
    QpOutcome,
    QpSolution,
)
from asr_autopilot.errors import DimensionError
from asr_autopilot.vehicle import kernels as model_kernels
from asr_autopilot.vehicle.model import (
    N_INPUT,
    N_STATE,
    ModelParams,
    StateIndex,
    SwayModel,
)

FloatArray = npt.NDArray[np.float64]

_SPEED_ROWS = (StateIndex.SURGE, StateIndex.YAW_RATE)
_SPEED_ROWS_LIST = tuple(int(i) for i in _SPEED_ROWS)
_INF = INF
#: A constraint whose dual is larger than this (in cost units per constraint unit) is active.
_ACTIVE_DUAL = 1e-7
#: A slack above this (m/s, rad/s) means its soft limit gave.
_ACTIVE_SLACK = 1e-6


class SolveStatus(str, enum.Enum):
    """How the command of one step was obtained."""

    SOLVED = "solved"
    FALLBACK_PLAN = "fallback_plan"
    """The QP did not solve; the next move of the last good plan was used."""
    FALLBACK_NEUTRAL = "fallback_neutral"
    """No plan left; the wrench ramps to zero within the increment limits."""


class Slack(enum.IntEnum):
    """The four slacks, one per soft quantity, after dU in the QP's variables."""

    SURGE_UPPER = 0
    SURGE_LOWER = 1
    YAW_RATE_UPPER = 2
    YAW_RATE_LOWER = 3


N_SLACK = len(Slack)


def _no_slacks() -> FloatArray:
    return np.zeros(N_SLACK)


@dataclass(frozen=True)
class MpcResult:
    """One MPC step: the command and what went into it."""

    tau: FloatArray
    """Wrench to apply now, [F_u N, F_r N m]; always inside U and dU bounds."""
    status: SolveStatus
    solver_status: str
    """The solver's own status text (OSQP's or DAQP's), or why the step fell back."""
    iterations: int
    solve_time_s: float
    """The solver's own run time (setup excluded) of this step."""
    slack: float
    """The largest of :attr:`slacks`: no predicted speed exceeds its limit by more."""
    q_weights: FloatArray
    """Output weights used this step (adaptive or fixed)."""
    predicted_states: FloatArray
    """(Np, 5) predicted states x(k+1..k+Np) under the optimal plan."""
    delta_plan: FloatArray
    """(Nc, 2) optimal increments."""
    active_input_bound: bool
    """A U or dU bound is active in the solution."""
    active_soft_limit: bool = field(default=False)
    """A soft speed limit needed its slack."""
    slacks: FloatArray = field(default_factory=_no_slacks)
    """(4,) the slacks in :class:`Slack` order: m/s over u_max, under u_min, rad/s over
    r_max, under -r_max, each the largest over the horizon."""
    solver: str = field(default="")
    """The backend that solved this step ("daqp", "osqp"; empty when none ran)."""
    clipped: bool = field(default=False)
    """The guard after the solve had to move the command into U and dU (by more than
    :data:`CLIP_TOLERANCE`): the QP's own solution broke a hard bound."""

    @property
    def constrained(self) -> bool:
        """Any constraint shaped the solution this step."""
        return self.active_input_bound or self.active_soft_limit


@dataclass
class MpcCounters:
    """What happened over the controller's life (kept across :meth:`IncrementalMpc.reset`).

    A benchmark or the node reads them; nothing in the control law depends on them.
    """

    steps: int = 0
    solved: int = 0
    fallbacks: int = 0
    """Steps whose command came from a fallback (a failed solve or a non-finite input)."""
    fallback_plan: int = 0
    fallback_neutral: int = 0
    max_iter_hits: int = 0
    """Solves ended by the iteration limit (OSQP max_iter, DAQP iter_limit)."""
    inaccurate: int = 0
    """OSQP "solved inaccurate" solves (not used)."""
    solver_failures: int = 0
    """Any other failed solve: infeasible, non-convex, cycling, a non-finite point."""
    non_finite_inputs: int = 0
    clip_count: int = 0
    """Commands the guard after the solve had to move into U and dU."""
    failure_statuses: dict[str, int] = field(default_factory=dict)
    """Failed solves by the solver's own status text (e.g. DAQP's "iteration_limit",
    OSQP's "maximum iterations reached")."""

    def as_dict(self) -> dict[str, int]:
        """The counts by name (for JSON; :attr:`failure_statuses` apart)."""
        return {k: v for k, v in self.__dict__.items() if isinstance(v, int)}


@dataclass(frozen=True)
class StepParts:
    """Where one solved step's time went, by the clock its caller gave the MPC (s)."""

    prediction_s: float = 0.0
    """Linearisation and eq. 10's prediction (what :meth:`IncrementalMpc.prepare` left)."""
    qp_build_s: float = 0.0
    """P, q, the constraint rows and bounds of eqs. 11-13."""
    solve_s: float = 0.0
    """The backend's call, its data transfer included."""
    rest_s: float = 0.0
    """The plan, the warm start, the result."""


#: A command the guard moves by more than this (N, N m) counts as clipped: the QP's
#: solution broke a U or dU bound by more than any solver tolerance could.
CLIP_TOLERANCE = 1e-6


@dataclass(frozen=True)
class _Along:
    """Eq. 10's models along one set of operating points, and the Theta they give."""

    A: FloatArray
    """(K, nx, nx): A_d of each step (K = Np), or of the one model held (K = 1)."""
    B: FloatArray
    """(K, nx, 2)"""
    c: FloatArray
    """(K, nx): the affine terms."""
    theta: FloatArray
    """(Np*nx, Nc*2)"""
    heading_rad: float
    """Heading of the first operating point (the frame the models were built in)."""


class IncrementalMpc:
    """The MPC of eqs. 10-13, set up once and updated every step.

    ``step`` relinearises, refreshes the QP data in place (dimensions fixed at
    construction), warm-starts the solver, solves and checks the status. It never
    raises on a solver failure: it falls back to the previous plan, then to a ramp to
    zero, reports which and counts it in :attr:`counters`.
    """

    def __init__(
        self,
        model: ModelParams,
        settings: MpcSettings,
        adaptive: AdaptiveSettings | None = None,
        sway: SwayModel | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.model = model
        self.settings = settings
        self.sway = sway
        # The caller's clock, for a benchmark's breakdown of a step (this package reads
        # none): with one, each solved step leaves its parts in ``last_parts_s``.
        self._clock = clock
        self.last_parts_s = StepParts()
        self.nx = state_size(sway)
        self._per_step = settings.linearisation == "plan" or sway is not None
        self.adaptive = adaptive if adaptive is not None else AdaptiveSettings()
        s = settings
        self.np_ = s.prediction_horizon
        self.nc = s.control_horizon
        self.out_idx = np.array(s.output_indices)
        self.ny = len(self.out_idx)
        self.n_du = self.nc * N_INPUT
        self.n_var = self.n_du + N_SLACK
        self.q_fixed = np.asarray(s.q_weights, dtype=np.float64)[self.out_idx]
        self._q_fixed_bar2 = np.tile(2.0 * self.q_fixed, self.np_)
        self.r_bar = np.tile(np.asarray(s.r_weights, dtype=np.float64), self.nc)
        self._r_diag2 = np.diag(2.0 * self.r_bar)
        self.tau_min = np.asarray(s.tau_min, dtype=np.float64)
        self.tau_max = np.asarray(s.tau_max, dtype=np.float64)
        self.dtau_min = np.asarray(s.dtau_min, dtype=np.float64)
        self.dtau_max = np.asarray(s.dtau_max, dtype=np.float64)
        self.speed_max = np.array([s.surge_max_m_s, s.yaw_rate_max_rad_s])
        self.speed_min = np.array([s.surge_min_m_s, -s.yaw_rate_max_rad_s])

        self._steps_t = np.arange(1, self.np_ + 1, dtype=np.float64) * s.dt_s
        self._par = model_kernels.model_vector(model)
        self._sw = model_kernels.sway_vector(sway)
        self._out_idx64 = self.out_idx.astype(np.int64)
        self._tau_bounds = np.empty((2, N_INPUT))
        kernels.warm_up()
        self._build_qp_structure()
        self._backend = self._make_backend()
        self.counters = MpcCounters()
        self.reset()

    # ------------------------------------------------------------------ set-up
    def _build_qp_structure(self) -> None:
        """The parts of the QP that never change, and the buffers the steps refresh.

        Variables z = [dU (Nc*2); eps (4, :class:`Slack` order)]. Simple bounds: the dU
        box and eps >= 0. General rows G: the U rows (tau(k-1) + the running sum of the
        moves), then one upper row per (speed step, quantity), then one lower row each.
        """
        nc, np_, n_du, s = self.nc, self.np_, self.n_du, self.settings
        # Which steps carry speed rows. With one model held over the horizon (state
        # linearisation, no sway) u and r are each a first-order lag of one input
        # (eq. 7) with the input held after the last move, so from step Nc on each
        # moves monotonically and its extremes over Nc..Np are at the two ends: rows at
        # steps 1..Nc and Np bound every step. With a model per step (plan
        # linearisation) or with sway (u and r coupled through v) that argument fails,
        # and every step gets its rows.
        steps = list(range(np_)) if self._per_step else sorted(set(range(nc)) | {np_ - 1})
        self._speed_steps = np.array(steps)
        n_speed = len(steps) * len(_SPEED_ROWS)
        self.n_speed = n_speed
        self.n_rows = n_du + 2 * n_speed
        G = np.zeros((self.n_rows, self.n_var))
        G[:n_du, :n_du] = np.kron(np.tril(np.ones((nc, nc))), np.eye(N_INPUT))  # U
        self._row_speed_hi = slice(n_du, n_du + n_speed)
        self._row_speed_lo = slice(n_du + n_speed, n_du + 2 * n_speed)
        # Each quantity's rows soften with that quantity's own slack only.
        hi_cols = np.tile([Slack.SURGE_UPPER, Slack.YAW_RATE_UPPER], len(steps)) + n_du
        lo_cols = np.tile([Slack.SURGE_LOWER, Slack.YAW_RATE_LOWER], len(steps)) + n_du
        G[np.arange(n_du, n_du + n_speed), hi_cols] = -1.0  # u - eps_hi <= u_max
        G[np.arange(n_du + n_speed, self.n_rows), lo_cols] = 1.0  # u + eps_lo >= u_min
        self._G = G
        self._lb = np.concatenate([np.tile(self.dtau_min, nc), np.zeros(N_SLACK)])
        self._ub = np.concatenate([np.tile(self.dtau_max, nc), np.full(N_SLACK, _INF)])
        self._gl = np.full(self.n_rows, -_INF)
        self._gu = np.full(self.n_rows, _INF)
        self._speed_max_bar = np.tile(self.speed_max, len(steps))
        self._speed_min_bar = np.tile(self.speed_min, len(steps))
        # Flat positions of the speed rows' entries inside theta_full and x_free.
        st, sr = np.meshgrid(self._speed_steps, np.array(_SPEED_ROWS_LIST), indexing="ij")
        self._speed_state_rows = (st * self.nx + sr).ravel().astype(np.int64)
        # Cost: P = blkdiag(2 H, 2 rho_2 I), q = [2 Theta' Qbar E; rho_1 1] (eqs. 12-13).
        self._P = np.zeros((self.n_var, self.n_var))
        self._P[n_du:, n_du:] = 2.0 * s.slack_weight * np.eye(N_SLACK)
        self._q_lin = np.zeros(self.n_var)
        self._q_lin[n_du:] = s.slack_linear_weight

    def _make_backend(self) -> QpBackend:
        s = self.settings
        if s.solver == "osqp":
            P0 = self._P.copy()
            P0[: self.n_du, : self.n_du] = np.eye(self.n_du)  # any PD placeholder
            scale = np.ones(self.n_var)
            # Slacks in units of 1/sqrt(rho_1): measured with rho_1 = 1e4 (units of 0.01)
            # on 50 of the paper preset's QPs, OSQP solves all in 4000 iterations, where
            # 2-7 hit max_iter with the slacks unscaled (see qp._OSQP_SCALING).
            scale[self.n_du :] = min(1.0, 1.0 / math.sqrt(max(s.slack_linear_weight, 1.0)))
            return OsqpBackend(
                P0, self._G, s.eps_abs, s.eps_rel, s.max_iter, s.polishing, column_scale=scale
            )
        return DaqpBackend(self.n_var, self.n_rows, s.max_iter)

    def reset(self, tau_prev: FloatArray | None = None) -> None:
        """Forget the plan; ``tau_prev`` is the wrench now applied (default zero)."""
        self.tau_prev = np.zeros(N_INPUT) if tau_prev is None else np.asarray(tau_prev, float)
        self._plan = np.zeros((self.nc, N_INPUT))
        self._plan_next = self.nc  # no usable plan
        self._z_warm = np.zeros(self.n_var)
        self._q_lin[: self.n_du] = 0.0
        self._last_z = np.zeros(self.n_var)
        self._q_last = self.q_fixed
        self._last_y = np.zeros(self.n_var + self.n_rows)
        self._plan_states: FloatArray | None = None  # (Np, nx) of the last solved plan
        self._plan_taus = np.zeros((self.np_, N_INPUT))
        self._prepared: _Along | None = None

    # --------------------------------------------------------------- one step
    def prediction(
        self,
        state: FloatArray,
        tau_prev: FloatArray,
        current_m_s: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Free response and Theta of eq. 10 for the full state.

        Returns ``(x_free, theta_full)``: x_free (Np, nx) is the state predicted with all
        increments zero; theta_full (Np*nx, Nc*2) maps dU to the change of the stacked
        states x(k+1..k+Np). ``state`` has nx entries: 5, or 6 (sway last) when the
        controller has a sway model. ``current_m_s`` = [c_n, c_e] is a water current (the
        estimator's): it carries the robot with it, adding c T per step to north and
        east. Nothing else depends on the position, so it changes x_free only.
        """
        if self._per_step:
            x_free, theta_full = self._prediction_per_step(state, tau_prev)
        else:
            x_free, theta_full = self._prediction_held(state, tau_prev)
        if current_m_s is not None:
            x_free[:, :2] += np.outer(self._steps_t, np.asarray(current_m_s, dtype=np.float64))
        return x_free, theta_full

    def _prediction_held(
        self, state: FloatArray, tau_prev: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Eq. 10 with one model, linearised about ``state`` and held over the horizon."""
        A, B, c = kernels.linearise_points(
            self._par, self._sw, state[None, :], tau_prev[None, :], self.settings.dt_s
        )
        theta_full = kernels.theta_along(A, B, self.np_, self.nc)
        return kernels.free_along(A, B, c, self.np_, state, tau_prev), theta_full

    def prepare(self) -> None:
        """Do now what the next step needs that does not depend on its state.

        With ``linearisation = "plan"`` every horizon step of the next step is linearised
        along this step's plan, and Theta, the state-transition products and the free
        drift follow from those models alone: call this while waiting for the next
        sample (the autopilot does, after the command has gone out) and the next
        :meth:`step` only multiplies them with its state. Without it, :meth:`step` does
        it itself; the result is the same.
        """
        if self._prepared is None and self._along_plan():
            self._prepared = self._models_along(*self._plan_points())

    def _along_plan(self) -> bool:
        return self.settings.linearisation == "plan" and self._plan_states is not None

    def _plan_points(self) -> tuple[FloatArray, FloatArray]:
        """The last plan shifted by one step: x(k+j) and tau(k+j), j = 0..Np-1, of the
        next step (the last move held)."""
        assert self._plan_states is not None
        taus = np.empty((self.np_, N_INPUT))
        taus[:-1] = self._plan_taus[1:]
        taus[-1] = self._plan_taus[-1]
        return self._plan_states, taus

    def _models_along(self, points: FloatArray, taus: FloatArray) -> _Along:
        """Eq. 10 with a model per step, x(j+1) = A_j x(j) + B_j tau(j) + c_j, linearised
        at ``points``/``taus``, and the Theta of eq. 10 through them
        (:func:`asr_autopilot.control.kernels.theta_along`); neither depends on x(k)
        or tau(k-1), which enter only the free response.
        """
        A, B, c = kernels.linearise_points(self._par, self._sw, points, taus, self.settings.dt_s)
        return _Along(
            A=A,
            B=B,
            c=c,
            theta=kernels.theta_along(A, B, self.np_, self.nc),
            heading_rad=float(points[0, StateIndex.HEADING]),
        )

    def _prediction_per_step(
        self, state: FloatArray, tau_prev: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Free response and Theta from one model per horizon step (see :meth:`prepare`).

        Along the last plan when there is one (its x(k) as the first point: the
        prediction is first-order exact about the plan the state is close to), else
        about the state now at every step.
        """
        along, self._prepared = self._prepared, None
        if along is None:
            if self._along_plan():
                along = self._models_along(*self._plan_points())
            else:  # one model, the state's, at every step
                along = self._models_along(state[None, :], tau_prev[None, :])
        # The plan's headings may differ from this step's frame (aligned with the
        # reference) by whole turns: run the models in the plan's frame, then shift back.
        turns = 2.0 * math.pi * round((float(state[2]) - along.heading_rad) / (2.0 * math.pi))
        x0 = state.copy()
        x0[StateIndex.HEADING] -= turns
        x_free = kernels.free_along(along.A, along.B, along.c, self.np_, x0, tau_prev)
        x_free[:, StateIndex.HEADING] += turns
        return x_free, along.theta

    def step(
        self,
        state: FloatArray,
        reference: FloatArray,
        tau_prev: FloatArray | None = None,
        current_m_s: FloatArray | None = None,
        sway_m_s: float = 0.0,
    ) -> MpcResult:
        """Compute the wrench for this step.

        ``state`` is x(k) (5,); ``reference`` is eta_ref(k+1..k+Np) as full states
        (Np, 5), heading unwrapped along the path; ``tau_prev`` is tau(k-1), by default
        the last command this controller returned; ``current_m_s`` the estimated water
        current [c_n, c_e] the prediction carries the robot with (default none);
        ``sway_m_s`` the sway speed now, used when the controller has a sway model.

        The step: the inputs checked (:meth:`_inputs`), the free response along the
        previous plan (:meth:`prediction`, eqs. 9-11), the output weights (eqs. 14-17),
        the QP (eqs. 12-13, :meth:`_fill_qp`), solved, and its first move taken
        (:meth:`_take`) or, when the solver fails, the fallback (:meth:`_fallback`).
        """
        state, reference, current = self._inputs(state, reference, current_m_s)
        if tau_prev is not None:
            self.tau_prev = np.asarray(tau_prev, dtype=np.float64)
        # tau(k-1) outside U would make the QP infeasible; the wrench is clipped anyway.
        tau0 = np.minimum(np.maximum(self.tau_prev, self.tau_min), self.tau_max)
        # One sum is non-finite exactly when some element is NaN or infinite.
        extra = 0.0 if current is None else float(current.sum())
        extra += float(sway_m_s)
        total = float(tau0.sum()) + float(state.sum()) + float(reference.sum()) + extra
        if not math.isfinite(total):
            self.counters.non_finite_inputs += 1
            return self._fallback(np.where(np.isfinite(tau0), tau0, 0.0), "non-finite input", 0.0)

        x0 = self._start_state(state, reference, sway_m_s)
        clock = self._clock
        t_start = clock() if clock is not None else 0.0
        x_free, theta_full = self.prediction(x0, tau0, current)
        t_predicted = clock() if clock is not None else 0.0
        theta_out, err_free = kernels.output_errors(theta_full, x_free, reference, self._out_idx64)
        q, q_bar2 = self._output_weights(theta_out, err_free, reference)
        self._fill_qp(theta_full, x_free, theta_out, err_free, q_bar2, tau0)
        t_built = clock() if clock is not None else 0.0
        sol = self._backend.solve(
            self._P, self._q_lin, self._G, self._lb, self._ub, self._gl, self._gu, self._z_warm
        )
        t_solved = clock() if clock is not None else 0.0
        self.counters.steps += 1
        if sol.outcome is not QpOutcome.SOLVED:
            self._count_failure(sol.outcome, sol.status)
            return self._fallback(tau0, sol.status, sol.solve_time_s, sol.iterations)
        self.counters.solved += 1
        result = self._take(sol, tau0, x_free, theta_full, q)
        if clock is not None:
            self.last_parts_s = StepParts(
                prediction_s=t_predicted - t_start,
                qp_build_s=t_built - t_predicted,
                solve_s=t_solved - t_built,
                rest_s=clock() - t_solved,
            )
        return result

    def _inputs(
        self, state: FloatArray, reference: FloatArray, current_m_s: FloatArray | None
    ) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        """The step's arrays as float64, their shapes checked (a DimensionError names
        the one that is wrong)."""
        state = np.asarray(state, dtype=np.float64)
        reference = np.ascontiguousarray(reference, dtype=np.float64)
        if state.shape != (N_STATE,):
            raise DimensionError(f"state must have shape ({N_STATE},), got {state.shape}")
        if reference.shape != (self.np_, N_STATE):
            raise DimensionError(
                f"reference must have shape ({self.np_}, {N_STATE}), got {reference.shape}"
            )
        current = None if current_m_s is None else np.asarray(current_m_s, dtype=np.float64)
        if current is not None and current.shape != (2,):
            raise DimensionError(f"current_m_s must have shape (2,), got {current.shape}")
        return state, reference, current

    def _start_state(self, state: FloatArray, reference: FloatArray, sway_m_s: float) -> FloatArray:
        """x(k) for the prediction (with the sway speed when the model has sway), its
        heading continuous with the reference, so the error is the shortest turn."""
        x0 = state.copy() if self.sway is None else np.append(state, float(sway_m_s))
        ref_heading = float(reference[0, StateIndex.HEADING])
        x0[StateIndex.HEADING] = ref_heading + wrap_pi(
            float(state[StateIndex.HEADING]) - ref_heading
        )
        return x0

    def _output_weights(
        self, theta_out: FloatArray, err_free: FloatArray, reference: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """Q of this step and 2 Qbar's diagonal: the adaptive weights (eqs. 14-17) from
        the error predicted along the warm-started plan, or the fixed Q."""
        if not self.adaptive.enabled:
            return self.q_fixed, self._q_fixed_bar2
        err_pred = (err_free + theta_out @ self._z_warm[: self.n_du]).reshape(self.np_, self.ny)
        q = adaptive_weights(
            err_pred,
            self.adaptive,
            self.out_idx,
            self.q_fixed,
            reference[:, StateIndex.HEADING],
        )
        return q, np.tile(2.0 * q, self.np_)

    def _fill_qp(
        self,
        theta_full: FloatArray,
        x_free: FloatArray,
        theta_out: FloatArray,
        err_free: FloatArray,
        q_bar2: FloatArray,
        tau0: FloatArray,
    ) -> None:
        """Eqs. 12-13 in the 1/2 z'Pz + q'z form (P = 2 H, q = 2 Theta' Qbar E), into
        the preallocated P, q, G and its bounds: the U rows' bounds about tau(k-1) and
        the speed rows from the prediction."""
        bounds = self._tau_bounds
        np.subtract(self.tau_min, tau0, out=bounds[0])
        np.subtract(self.tau_max, tau0, out=bounds[1])
        kernels.fill_qp(
            theta_full,
            x_free,
            theta_out,
            err_free,
            q_bar2,
            self._r_diag2,
            self._speed_state_rows,
            self._speed_max_bar,
            self._speed_min_bar,
            bounds,
            self._P,
            self._q_lin,
            self._G,
            self._gl,
            self._gu,
        )

    def _take(
        self,
        sol: QpSolution,
        tau0: FloatArray,
        x_free: FloatArray,
        theta_full: FloatArray,
        q: FloatArray,
    ) -> MpcResult:
        """The first move of a solved plan (eq. 13's receding horizon), and the state
        the next step starts from: the plan to linearise along and the warm start."""
        n_du = self.n_du
        z, y = np.ascontiguousarray(sol.z), sol.y
        plan = z[:n_du].reshape(self.nc, N_INPUT)
        raw = tau0 + plan[0]
        tau = self._clip_command(raw, tau0)
        # The QP's own rows keep its plan inside U and dU; the clip is a guard, counted
        # when it has to act beyond the solvers' precision.
        clipped = bool(np.abs(tau - raw).max() > CLIP_TOLERANCE)
        self.counters.clip_count += clipped
        self._last_z, self._last_y = z, y
        self._q_last = q
        n_var = self.n_var
        active_input = bool(
            max(np.abs(y[:n_du]).max(), np.abs(y[n_var : n_var + n_du]).max()) > _ACTIVE_DUAL
        )
        # The plan's states and wrenches (the next step linearises along them) and the
        # next warm start: this plan shifted by one move, the last held.
        predicted, self._plan_taus = kernels.plan_of_solution(
            z, x_free, theta_full, tau0, self._z_warm
        )
        slacks = self._z_warm[n_du:].copy()
        slack = float(slacks.max())
        self._plan_states = predicted
        self._prepared = None
        self._plan = plan
        self._plan_next = 1
        self.tau_prev = tau
        return MpcResult(
            tau=tau,
            status=SolveStatus.SOLVED,
            solver_status=sol.status,
            iterations=sol.iterations,
            solve_time_s=sol.solve_time_s,
            slack=slack,
            q_weights=q,
            predicted_states=predicted[:, :N_STATE],
            delta_plan=plan,
            active_input_bound=active_input,
            active_soft_limit=slack > _ACTIVE_SLACK,
            slacks=slacks,
            solver=self._backend.name,
            clipped=clipped,
        )

    def last_qp(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
        """The QP of the last step as dense (P, q, A, l, u), for checks and tests.

        P is the full symmetric matrix of ``1/2 z'Pz + q'z`` and ``l <= Az <= u`` with
        A = [I; G]: the simple bounds first, then the U rows, the upper speed rows and the
        lower speed rows (OSQP's form; DAQP gets the same numbers as bounds plus G).
        """
        A = np.vstack([np.eye(self.n_var), self._G])
        lo = np.concatenate([self._lb, self._gl])
        hi = np.concatenate([self._ub, self._gu])
        return self._P.copy(), self._q_lin.copy(), A, lo, hi

    def last_solution(self) -> tuple[FloatArray, FloatArray]:
        """Primal [dU; eps] and dual (one per row of ``last_qp``'s A) of the last solved QP."""
        return self._last_z.copy(), self._last_y.copy()

    def speed_rows(self) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The horizon steps (0-based) carrying speed rows, and the rows' dU part as
        (upper rows, lower rows) of ``last_qp``'s G, for checks against the prediction."""
        n_du = self.n_du
        return (
            self._speed_steps.copy(),
            self._G[self._row_speed_hi, :n_du].copy(),
            self._G[self._row_speed_lo, :n_du].copy(),
        )

    def set_iteration_limit(self, iterations: int) -> None:
        """Change the solver's iteration limit now (tests use it to force failures)."""
        self._backend.set_iteration_limit(iterations)

    def _count_failure(self, outcome: QpOutcome, status: str) -> None:
        c = self.counters
        c.failure_statuses[status] = c.failure_statuses.get(status, 0) + 1
        if outcome is QpOutcome.MAX_ITER:
            c.max_iter_hits += 1
        elif outcome is QpOutcome.INACCURATE:
            c.inaccurate += 1
        else:
            c.solver_failures += 1

    def _clip_command(self, tau: FloatArray, tau0: FloatArray) -> FloatArray:
        """Keep the command inside U and inside tau(k-1) + [dU_min, dU_max]."""
        lo = np.maximum(self.tau_min, tau0 + self.dtau_min)
        hi = np.minimum(self.tau_max, tau0 + self.dtau_max)
        return np.minimum(np.maximum(tau, lo), hi)

    def _fallback(
        self, tau0: FloatArray, why: str, wall_s: float, iterations: int = 0
    ) -> MpcResult:
        self.counters.fallbacks += 1
        if self._plan_next < self.nc:
            tau = self._clip_command(tau0 + self._plan[self._plan_next], tau0)
            self._plan_next += 1
            status = SolveStatus.FALLBACK_PLAN
            self.counters.fallback_plan += 1
        else:
            tau = self._clip_command(np.zeros(N_INPUT), tau0)  # ramp to zero
            status = SolveStatus.FALLBACK_NEUTRAL
            self.counters.fallback_neutral += 1
        self._z_warm = np.zeros(self.n_var)
        self._plan_states = None
        self._prepared = None
        self.tau_prev = tau
        return MpcResult(
            tau=tau,
            status=status,
            solver_status=why,
            iterations=iterations,
            solve_time_s=wall_s,
            slack=0.0,
            q_weights=self._q_last,
            predicted_states=np.full((self.np_, N_STATE), np.nan),
            delta_plan=np.zeros((self.nc, N_INPUT)),
            active_input_bound=False,
            solver=self._backend.name,
        )
