"""The 3-DOF model's arithmetic as compiled loops: eq. 8's slopes, one RK4 step and the
Jacobian df/dx, for the MPC's kernels (:mod:`asr_autopilot.control.kernels`) and any
estimator that wants them without importing the controller.

Compiled by numba (``cache=True``: once per install, loaded from the cache by later
processes). Their NumPy twins are :func:`asr_autopilot.vehicle.model.dynamics`,
:func:`~asr_autopilot.vehicle.model.jacobians` and the batch forms in
:mod:`asr_autopilot.control.linearise`, against which ``tests/unit/test_kernels.py``
holds them. Model parameters travel as flat arrays (:func:`model_vector`,
:func:`sway_vector`): numba compiles plain arrays, not dataclasses.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TypeVar, cast

import numba
import numpy as np
import numpy.typing as npt

from asr_autopilot.vehicle.model import ModelParams, SwayModel

FloatArray = npt.NDArray[np.float64]

_F = TypeVar("_F", bound=Callable[..., object])


def compiled(function: _F) -> _F:
    """numba's nopython compilation, cached on disk, releasing the GIL."""
    return cast(_F, numba.njit(cache=True, nogil=True)(function))


def model_vector(p: ModelParams) -> FloatArray:
    """[M_u, M_r, d11, X_u, d22, N_r] of eq. 7, the order the kernels read."""
    return np.array(
        [
            p.mass_surge_kg,
            p.inertia_yaw_kg_m2,
            p.damping_surge_lin_n_s_m,
            p.damping_surge_quad_n_s2_m2,
            p.damping_yaw_lin_n_m_s,
            p.damping_yaw_quad_n_m_s2,
        ]
    )


def sway_vector(sway: SwayModel | None) -> FloatArray:
    """[k_v, k_u, a, b] of :class:`SwayModel` (zeros without sway: the kernels then use
    the state's size, 5, to leave it out)."""
    if sway is None:
        return np.zeros(4)
    return np.array(
        [sway.coupling, sway.surge_coupling, sway.damping_per_s, sway.quad_damping_per_m]
    )


@compiled
def slopes_into(
    par: FloatArray, sw: FloatArray, n: int, x: FloatArray, f_u: float, f_r: float, out: FloatArray
) -> None:
    """f(x, tau) of eq. 8 (with the sway when n = 6) into ``out``."""
    theta, u, r = x[2], x[3], x[4]
    c, s = math.cos(theta), math.sin(theta)
    out[0] = u * c
    out[1] = u * s
    out[2] = r
    out[3] = (f_u - (par[2] + par[3] * abs(u)) * u) / par[0]
    out[4] = (f_r - (par[4] + par[5] * abs(r)) * r) / par[1]
    if n == 6:
        v = x[5]
        out[0] -= v * s
        out[1] += v * c
        out[3] += sw[1] * v * r
        out[5] = -sw[0] * u * r - (sw[2] + sw[3] * abs(v)) * v


@compiled
def rk4_into(
    par: FloatArray,
    sw: FloatArray,
    x: FloatArray,
    tau: FloatArray,
    dt_s: float,
    k: FloatArray,
    stage: FloatArray,
    out: FloatArray,
) -> None:
    """One classic RK4 step of eq. 8 from ``x`` with ``tau`` held, into ``out``
    (``k`` (4, n) and ``stage`` (n) are work space)."""
    n = x.shape[0]
    slopes_into(par, sw, n, x, tau[0], tau[1], k[0])
    for i in range(n):
        stage[i] = x[i] + 0.5 * dt_s * k[0, i]
    slopes_into(par, sw, n, stage, tau[0], tau[1], k[1])
    for i in range(n):
        stage[i] = x[i] + 0.5 * dt_s * k[1, i]
    slopes_into(par, sw, n, stage, tau[0], tau[1], k[2])
    for i in range(n):
        stage[i] = x[i] + dt_s * k[2, i]
    slopes_into(par, sw, n, stage, tau[0], tau[1], k[3])
    for i in range(n):
        out[i] = x[i] + (dt_s / 6.0) * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


@compiled
def rk4_point(
    par: FloatArray, sw: FloatArray, x: FloatArray, tau: FloatArray, dt_s: float
) -> FloatArray:
    """One classic RK4 step of eq. 8 from ``x`` with ``tau`` held."""
    n = x.shape[0]
    out = np.empty(n)
    rk4_into(par, sw, x, tau, dt_s, np.empty((4, n)), np.empty(n), out)
    return out


@compiled
def jacobian_into(par: FloatArray, sw: FloatArray, x: FloatArray, a: FloatArray) -> None:
    """df/dx of eq. 8 at ``x`` into ``a`` (n x n, zeroed here)."""
    n = x.shape[0]
    a[:, :] = 0.0
    theta, u, r = x[2], x[3], x[4]
    c, s = math.cos(theta), math.sin(theta)
    a[0, 2] = -u * s
    a[0, 3] = c
    a[1, 2] = u * c
    a[1, 3] = s
    a[2, 4] = 1.0
    a[3, 3] = -(par[2] + 2.0 * par[3] * abs(u)) / par[0]
    a[4, 4] = -(par[4] + 2.0 * par[5] * abs(r)) / par[1]
    if n == 6:
        v = x[5]
        a[0, 2] -= v * c
        a[1, 2] -= v * s
        a[0, 5] = -s
        a[1, 5] = c
        a[3, 4] = sw[1] * v
        a[3, 5] = sw[1] * r
        a[5, 3] = -sw[0] * r
        a[5, 4] = -sw[0] * u
        a[5, 5] = -(sw[2] + 2.0 * sw[3] * abs(v))
