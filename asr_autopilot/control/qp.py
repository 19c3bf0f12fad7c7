"""The two solver backends of the MPC's dense QP (eqs. 12-13): DAQP and OSQP.

Both take one problem form, built once by :class:`~asr_autopilot.control.mpc.IncrementalMpc`
and refreshed in place every step::

    minimise  1/2 z' P z + q' z
    subject to  lb <= z <= ub          (simple bounds: the dU box and eps >= 0)
                gl <= G z <= gu        (general rows: U, and the soft speed limits)

with P dense and symmetric (the condensed QP has no sparsity worth keeping: 20
variables, every entry of Theta' Q Theta is non-zero) and G dense. A bound at or
beyond :data:`INF` is absent.

* :class:`DaqpBackend` (the default) is a dual active-set method: it ends on the exact
  optimum of the active set it finds (to round-off), in a few active-set changes
  warm-started from the last step's active set. On these QPs (cond(P) ~ 1e5) it needs
  tens of microseconds where OSQP's ADMM needed hundreds of iterations to reach 1e-6,
  sometimes thousands, and sometimes did not.
* :class:`OsqpBackend` is ADMM on the sparse form ``l <= [I; G] z <= u``, kept as the
  alternative (``[mpc] solver = "osqp"``): set up once, ``update``-d and warm-started
  each step, tolerances from the settings.

Each ``solve`` returns a :class:`QpSolution` with the primal and the dual (OSQP's sign
convention for both: ``P z + q + [I; G]' y = 0``, y > 0 on an active upper bound) and a
:class:`QpOutcome` saying whether the point may be used. The run time is the solver's
own report: this package reads no clock.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import daqp
import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    import scipy.sparse as sp

FloatArray = npt.NDArray[np.float64]

#: The infinity of both solvers: a bound at or beyond it is absent.
INF = 1e30

#: DAQP's exit flags (daqp/include/constants.h): > 0 is an optimum.
_DAQP_EXIT = {
    1: "optimal",
    2: "soft_optimal",
    -1: "infeasible",
    -2: "cycling",
    -3: "unbounded",
    -4: "iteration_limit",
    -5: "nonconvex",
    -6: "overdetermined_initial_active_set",
    -7: "time_limit",
}
_DAQP_ITERATION_LIMIT = -4
#: Primal feasibility tolerance of DAQP (its default is 1e-6): a row violated by less
#: is not added to the active set. The U and dU rows are in N, the speed rows in m/s and
#: rad/s; 1e-9 keeps the plan inside the bounds to well below anything that matters,
#: and below the 1e-6 N at which the MPC counts a clip of the command.
_DAQP_PRIMAL_TOL = 1e-9
#: OSQP settings measured on the paper preset's QPs of tests/unit/test_mpc.py and
#: test_mpc_qp.py (the tight-bound cases and the cases on a speed limit, 50 QPs, with
#: the slacks scaled as the MPC does): one Ruiz iteration instead of ten and the
#: termination check every 5th iteration, not every 25th, solve all 50 in 4000
#: iterations (median 580 and 295) where the defaults left 1 at max_iter (1300 and 815)
#: and ended 3e-4 N from the exact solution; no scaling at all left 5 unsolved.
_OSQP_SCALING = 1
_OSQP_CHECK_TERMINATION = 5


class QpOutcome(str, enum.Enum):
    """What a solve ended with, in the terms the MPC's fallbacks and counters need."""

    SOLVED = "solved"
    MAX_ITER = "max_iter"
    """The iteration limit ended the solve first (OSQP max_iter, DAQP iter_limit)."""
    INACCURATE = "inaccurate"
    """OSQP's "solved inaccurate": not to the tolerances asked for; not used."""
    FAILED = "failed"
    """Anything else: infeasible, non-convex, cycling, a non-finite point."""


@dataclass(frozen=True)
class QpSolution:
    """One solve's result (the point is meaningful only when ``outcome`` is SOLVED)."""

    z: FloatArray
    y: FloatArray
    """Duals of [simple bounds; general rows], OSQP's sign convention."""
    outcome: QpOutcome
    status: str
    """The solver's own status text (e.g. "solved", "optimal", "maximum iterations reached")."""
    iterations: int
    solve_time_s: float
    """The solver's own run time of this solve (set-up excluded)."""


class QpBackend(Protocol):
    """A solver of the QP above with fixed dimensions, refreshed and solved every step."""

    name: str

    def solve(
        self,
        P: FloatArray,
        q: FloatArray,
        G: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        gl: FloatArray,
        gu: FloatArray,
        z_warm: FloatArray,
    ) -> QpSolution:
        """Solve with this step's data; ``z_warm`` is a guess of the solution."""
        ...

    def set_iteration_limit(self, iterations: int) -> None:
        """Change the iteration limit (tests use it to force a failure)."""
        ...


class DaqpBackend:
    """DAQP's dual active-set method on the dense QP, one workspace reused every step.

    After the first solve, :meth:`daqp.Model.update` keeps the previous solve's active
    set as the starting guess: consecutive MPC steps differ by one shift of the
    horizon, so most steps need a handful of active-set changes.
    """

    name = "daqp"

    def __init__(self, n_var: int, n_rows: int, iteration_limit: int) -> None:
        self._n_var = n_var
        self._n_rows = n_rows
        self._model = daqp.Model()
        self._set_up = False
        self._iteration_limit = iteration_limit
        self._upper = np.empty(n_var + n_rows)
        self._lower = np.empty(n_var + n_rows)
        self._sense = np.zeros(n_var + n_rows, dtype=np.int32)

    def _settings(self) -> None:
        self._model.settings = {
            "iter_limit": self._iteration_limit,
            "primal_tol": _DAQP_PRIMAL_TOL,
            "eps_prox": 0.0,  # P is positive definite (R > 0, rho > 0): no regularisation
        }

    def set_iteration_limit(self, iterations: int) -> None:
        """Change DAQP's iter_limit (active-set changes per solve)."""
        self._iteration_limit = iterations
        if self._set_up:
            self._settings()

    def reset(self) -> None:
        """Forget the active set: the next solve starts from none active."""
        self._set_up = False
        self._model = daqp.Model()

    def solve(
        self,
        P: FloatArray,
        q: FloatArray,
        G: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        gl: FloatArray,
        gu: FloatArray,
        z_warm: FloatArray,
    ) -> QpSolution:
        """Solve; DAQP takes the simple bounds as the first entries of its bound vectors."""
        n = self._n_var
        upper, lower = self._upper, self._lower
        upper[:n] = ub
        upper[n:] = gu
        lower[:n] = lb
        lower[n:] = gl
        if self._set_up:
            flag = int(self._model.update(H=P, f=q, A=G, bupper=upper, blower=lower))
        else:
            flag, _ = self._model.setup(P, q, G, upper, lower, self._sense)
            flag = int(flag)
            self._settings()
            self._set_up = flag >= 0
        if flag < 0:
            self._set_up = False
            self._model = daqp.Model()
            return QpSolution(
                z=np.full(n, np.nan),
                y=np.zeros(n + self._n_rows),
                outcome=QpOutcome.FAILED,
                status=f"setup failed ({flag})",
                iterations=0,
                solve_time_s=0.0,
            )
        x, _fval, exitflag, info = self._model.solve()
        exitflag = int(exitflag)
        z = np.asarray(x, dtype=np.float64)
        status = _DAQP_EXIT.get(exitflag, f"exitflag {exitflag}")
        if exitflag > 0 and np.isfinite(z).all():
            outcome = QpOutcome.SOLVED
        elif exitflag == _DAQP_ITERATION_LIMIT:
            outcome = QpOutcome.MAX_ITER
        else:
            outcome = QpOutcome.FAILED
        if outcome is not QpOutcome.SOLVED:
            # A failed solve leaves a working set that may not be a good start.
            self.reset()
        return QpSolution(
            z=z,
            y=np.asarray(info["lam"], dtype=np.float64),
            outcome=outcome,
            status=status,
            iterations=int(info["iterations"]),
            solve_time_s=float(info["solve_time"]),
        )


class OsqpBackend:
    """OSQP on ``l <= [I; G] z <= u``, set up once with the full pattern of G.

    The pattern is every entry of G's rows (and the upper triangle of P), stored even
    where a step's value is zero, so ``update`` never meets an entry the set-up left
    out (a pattern taken from one step's numbers dropped entries with the sway model).
    """

    name = "osqp"

    def __init__(
        self,
        P0: FloatArray,
        G0: FloatArray,
        eps_abs: float,
        eps_rel: float,
        max_iter: int,
        polishing: bool,
        column_scale: FloatArray | None = None,
    ) -> None:
        n = P0.shape[0]
        m = G0.shape[0]
        self._n_var = n
        # OSQP solves for z' = z / d: a variable whose linear cost dwarfs its quadratic
        # one (the slacks' exact penalty) slows ADMM by 2-5x, and Ruiz scaling, which
        # looks at P and A only, does not see it.
        self._d = np.ones(n) if column_scale is None else np.asarray(column_scale, float)
        self._A = np.vstack([np.eye(n), G0])
        mask_a = np.ones_like(self._A, dtype=bool)
        mask_a[:n] = np.eye(n, dtype=bool)
        mask_p = np.triu(np.ones((n, n), dtype=bool))
        self._A_order = _csc_order(mask_a)
        self._P_order = _csc_order(mask_p)
        self._l = np.full(n + m, -INF)
        self._u = np.full(n + m, INF)
        # Imported here: osqp and scipy.sparse cost a quarter of a second of every start
        # of a process whose controller never uses them (the default is DAQP).
        import osqp  # noqa: PLC0415

        self._osqp: Any = osqp
        self._solver = osqp.OSQP()
        self._solver.setup(
            _csc(P0, mask_p),
            np.zeros(n),
            _csc(self._A, mask_a),
            self._l,
            self._u,
            verbose=False,
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            max_iter=max_iter,
            polishing=polishing,
            warm_starting=True,
            polish_refine_iter=5,
            scaling=_OSQP_SCALING,
            check_termination=_OSQP_CHECK_TERMINATION,
        )

    def set_iteration_limit(self, iterations: int) -> None:
        """Change OSQP's max_iter."""
        self._solver.update_settings(max_iter=iterations)

    def solve(
        self,
        P: FloatArray,
        q: FloatArray,
        G: FloatArray,
        lb: FloatArray,
        ub: FloatArray,
        gl: FloatArray,
        gu: FloatArray,
        z_warm: FloatArray,
    ) -> QpSolution:
        """Update P, A, q, l, u in place, warm-start from ``z_warm`` and solve."""
        n, d = self._n_var, self._d
        A = self._A
        np.multiply(G, d, out=A[n:])
        # The simple-bound rows stay the identity: their bounds carry the scale instead.
        np.divide(lb, d, out=self._l[:n])
        np.maximum(self._l[:n], -INF, out=self._l[:n])
        self._l[n:] = gl
        np.divide(ub, d, out=self._u[:n])
        np.minimum(self._u[:n], INF, out=self._u[:n])
        self._u[n:] = gu
        self._solver.update(
            Px=(P * d * d[:, None]).take(self._P_order),
            Ax=A.take(self._A_order),
            q=q * d,
            l=self._l,
            u=self._u,
        )
        self._solver.warm_start(x=z_warm / d)
        res = self._solver.solve(raise_error=False)
        info = res.info
        z = np.asarray(res.x, dtype=np.float64) * d
        y = np.asarray(res.y, dtype=np.float64)
        y[:n] /= d
        status_val = info.status_val
        if status_val == self._osqp.SolverStatus.OSQP_SOLVED and np.isfinite(z).all():
            outcome = QpOutcome.SOLVED
        elif status_val == self._osqp.SolverStatus.OSQP_MAX_ITER_REACHED:
            outcome = QpOutcome.MAX_ITER
        elif status_val == self._osqp.SolverStatus.OSQP_SOLVED_INACCURATE:
            outcome = QpOutcome.INACCURATE
        else:
            outcome = QpOutcome.FAILED
        return QpSolution(
            z=z,
            y=y,
            outcome=outcome,
            status=str(info.status),
            iterations=int(info.iter),
            solve_time_s=float(info.solve_time) + float(info.polish_time),
        )


def _csc_order(mask: npt.NDArray[np.bool_]) -> npt.NDArray[np.intp]:
    """Flat (row-major) positions of the pattern's entries in CSC order: column by column,
    rows ascending, which is the order OSQP stores Px and Ax in."""
    cols, rows = np.nonzero(mask.T)
    order: npt.NDArray[np.intp] = rows * mask.shape[1] + cols
    return order


def _csc(dense: FloatArray, mask: npt.NDArray[np.bool_]) -> sp.csc_matrix:
    rows, cols = np.nonzero(mask)
    # Explicit entries (even zeros) so the pattern never changes between updates.
    import scipy.sparse  # noqa: PLC0415 - see OsqpBackend.__init__

    mat: sp.csc_matrix = scipy.sparse.csc_matrix(
        (dense[rows, cols], (rows, cols)), shape=dense.shape
    )
    mat.sort_indices()
    if mat.nnz != int(mask.sum()):
        raise AssertionError("QP sparsity pattern lost entries")  # a programming error
    return mat
