"""The simulated robot's rigid-body physics: 4-DOF (surge, sway, heave, yaw), RK4.

The controller's model is the paper's 3-DOF one (eqs. 3-7): ``M v' + D(v) v = tau``
with ``M = diag(M_u, M_r)``, ``D(v) = diag(d11, d22) + diag(X_u|u|, N_r|r|)`` and
``tau = [F_u, F_r] = L u``. The plant keeps those equations and adds what the paper
neglects, so the controller meets a robot that is not exactly its model:

* sway ``v`` and the Coriolis terms of eq. 5's ``C(v)`` for a diagonal mass matrix,
  scaled by ``c = sway_coupling`` (0 gives the paper's model exactly)::

      M_u u' = F_u - (d11 + X_u|u|) u + c M_v v r
      M_v v' = F_v - (d_v + Y_v|v|) v - c M_u u r
      M_r r' = F_r - (d22 + N_r|r|) r + c (M_u - M_v) u v

  The last term is the Munk moment that makes the three Coriolis terms do no work
  (``u X_c + v Y_c + r N_c = 0``); it vanishes for a sphere, where ``M_u = M_v``.
  ``F_v = sum_i T_i sin(angle_i)`` is the jets' side force (zero for the H layout).
* heave ``w`` (positive down) under the net buoyancy ``B`` (positive up), eq. 5's
  ``g(eta)``: ``M_w w' = -B - (d_w + Z_w|w|) w``. The surface is a hard stop: depth
  never goes below 0 and the robot does not leave the water (``w >= 0`` there).
* a constant water current: hydrodynamics act on the water-relative velocities
  ``u, v, w``; the ground velocity is eq. 3's ``R(psi) [u, v]`` (with sway) plus the
  current: ``north' = u cos psi - v sin psi + c_n``, ``east' = u sin psi + v cos psi + c_e``.
* jets: each jet's thrust follows its PWM command (through the shared PWM map, with
  reverse thrust weakened by ``reverse_thrust_factor``) with a first-order lag
  ``tau_j T' = T_cmd - T``, integrated exactly.

Body frame forward-starboard-down, NED world, the robot level (roll = pitch = 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from asr_autopilot.errors import DimensionError
from asr_autopilot.vehicle.thrusters import effectiveness_matrix
from sitl.settings import SitlConfig


@dataclass(frozen=True)
class PlantState:
    """The simulated robot's true state (SI units, NED world, body forward-starboard-down)."""

    north_m: float
    """Position north of home, m."""
    east_m: float
    """Position east of home, m."""
    depth_m: float
    """Depth below the surface, m (positive down, 0 = at the surface)."""
    heading_rad: float
    """Heading from north, clockwise, rad (not wrapped)."""
    surge_m_s: float
    """u: forward speed through the water, m/s."""
    sway_m_s: float
    """v: starboard speed through the water, m/s."""
    heave_m_s: float
    """w: downward speed through the water, m/s."""
    yaw_rate_rad_s: float
    """r: yaw rate, rad/s (clockwise seen from above)."""
    thrust_n: tuple[float, ...]
    """Actual (lagged) thrust of each jet along its direction, N, in vehicle order."""
    current_north_m_s: float = 0.0
    """Water current at the robot, north component, m/s."""
    current_east_m_s: float = 0.0
    """Water current at the robot, east component, m/s."""

    @property
    def velocity_north_m_s(self) -> float:
        """Ground velocity, north component, m/s: eq. 3 with sway, plus the current."""
        return (
            self.surge_m_s * math.cos(self.heading_rad)
            - self.sway_m_s * math.sin(self.heading_rad)
            + self.current_north_m_s
        )

    @property
    def velocity_east_m_s(self) -> float:
        """Ground velocity, east component, m/s."""
        return (
            self.surge_m_s * math.sin(self.heading_rad)
            + self.sway_m_s * math.cos(self.heading_rad)
            + self.current_east_m_s
        )


class Plant:
    """The robot's physics, stepped one RK4 step of ``1 / physics.rate_hz`` at a time.

    Pure: no clock, no I/O. Simulated time ``t_s`` advances only in :meth:`step`.
    """

    truth_columns: tuple[tuple[str, str], ...]
    """(name, unit) of every column of :meth:`truth_row`, in order."""

    def __init__(self, config: SitlConfig) -> None:
        vehicle = config.vehicle
        plant = config.plant
        model = vehicle.model
        thrusters = vehicle.thrusters
        self.config = config
        self.dt_s = 1.0 / config.physics.rate_hz
        self._n_jets = len(thrusters)
        self._names = tuple(t.name for t in thrusters)

        # Model constants (plant/controller mismatch factors applied).
        k_d = plant.damping_factor
        surge_yaw = plant.plant_model(model)
        self._m_u = surge_yaw.mass_surge_kg
        self._m_r = surge_yaw.inertia_yaw_kg_m2
        # The sphere's added mass is the same in every direction, so the mismatch factor
        # scales M_v with M_u: M_u = M_v keeps the Munk moment zero, as it is for a sphere.
        self._m_v = plant.mass_sway_kg * plant.mass_factor
        self._m_w = plant.mass_heave_kg
        self._d_u = surge_yaw.damping_surge_lin_n_s_m
        self._q_u = surge_yaw.damping_surge_quad_n_s2_m2
        self._d_r = surge_yaw.damping_yaw_lin_n_m_s
        self._q_r = surge_yaw.damping_yaw_quad_n_m_s2
        self._d_v = plant.sway_damping_lin_n_s_m * k_d
        self._q_v = plant.sway_damping_quad_n_s2_m2 * k_d
        self._d_w = plant.heave_damping_lin_n_s_m * k_d
        self._q_w = plant.heave_damping_quad_n_s2_m2 * k_d
        self._coupling = plant.sway_coupling
        self._buoyancy = plant.buoyancy_n
        self._cur_n = plant.current_north_m_s
        self._cur_e = plant.current_east_m_s

        # Per-jet wrench coefficients: [F_u, F_r] = L T (eq. 7), F_v = sum T sin(angle).
        L = effectiveness_matrix(thrusters)
        self._l_u = tuple(float(v) for v in L[0])
        self._l_r = tuple(float(v) for v in L[1])
        self._l_v = tuple(math.sin(math.radians(t.angle_deg)) for t in thrusters)

        # Pulses are integers, so the PWM map is tabulated once per jet: the hot path
        # looks thrust up instead of calling numpy.
        pwm = vehicle.pwm
        self._pwm_lo = pwm.min_us
        self._pwm_hi = pwm.max_us
        pulses = np.arange(pwm.min_us, pwm.max_us + 1)
        tables = []
        for t in thrusters:
            thrust = pwm.pwm_to_thrust(pulses, t.max_forward_n, t.max_reverse_n, t.reversed)
            thrust = np.where(thrust < 0.0, thrust * plant.reverse_thrust_factor, thrust)
            tables.append(tuple(float(v) for v in thrust))
        self._tables = tuple(tables)

        # Exact first-order lag over a whole and a half step: T(t) = Tc + (T0 - Tc) a(t).
        lag = plant.thruster_lag_s
        self._lag_full = math.exp(-self.dt_s / lag) if lag > 0.0 else 0.0
        self._lag_half = math.exp(-0.5 * self.dt_s / lag) if lag > 0.0 else 0.0

        # State.
        self._rate_hz = config.physics.rate_hz
        self._steps = 0
        self._x = [
            plant.initial_north_m,
            plant.initial_east_m,
            plant.initial_depth_m,
            plant.initial_heading_rad,
            0.0,  # u
            0.0,  # v
            0.0,  # w
            0.0,  # r
        ]
        self._pwm: tuple[int, ...] = (pwm.neutral_us,) * self._n_jets
        self._cmd = [0.0] * self._n_jets  # commanded thrust per jet, N
        self._cmd_wrench = (0.0, 0.0, 0.0)  # F_u, F_r, F_v of the commanded thrust
        self._set_command(self._pwm)
        self._thrust = list(self._cmd)  # actual thrust per jet, N (no thrust at t = 0)
        self._wrench = self._wrench_of(self._thrust)

        self.truth_columns = (
            ("t_s", "s"),
            ("north_m", "m"),
            ("east_m", "m"),
            ("depth_m", "m"),
            ("heading_rad", "rad"),
            ("surge_m_s", "m/s"),
            ("sway_m_s", "m/s"),
            ("heave_m_s", "m/s"),
            ("yaw_rate_rad_s", "rad/s"),
            *((f"thrust_{name}_n", "N") for name in self._names),
            *((f"pwm_{name}_us", "us") for name in self._names),
        )

    # ------------------------------------------------------------------ inputs

    def _wrench_of(self, thrust: Sequence[float]) -> tuple[float, float, float]:
        f_u = f_r = f_v = 0.0
        for t, lu, lr, lv in zip(thrust, self._l_u, self._l_r, self._l_v, strict=True):
            f_u += lu * t
            f_r += lr * t
            f_v += lv * t
        return f_u, f_r, f_v

    def _set_command(self, pwm_us: tuple[int, ...]) -> None:
        lo, hi = self._pwm_lo, self._pwm_hi
        self._cmd = [
            table[min(max(int(p), lo), hi) - lo]
            for table, p in zip(self._tables, pwm_us, strict=True)
        ]
        self._cmd_wrench = self._wrench_of(self._cmd)
        self._pwm = pwm_us

    # ------------------------------------------------------------------ dynamics

    def _deriv(
        self,
        psi: float,
        u: float,
        v: float,
        w: float,
        r: float,
        f_u: float,
        f_r: float,
        f_v: float,
    ) -> tuple[float, float, float, float, float, float, float, float]:
        """d/dt of (north, east, depth, psi, u, v, w, r) under the wrench (f_u, f_r, f_v)."""
        c = self._coupling
        m_u = self._m_u
        m_v = self._m_v
        cos_p = math.cos(psi)
        sin_p = math.sin(psi)
        return (
            u * cos_p - v * sin_p + self._cur_n,
            u * sin_p + v * cos_p + self._cur_e,
            w,
            r,
            (f_u - (self._d_u + self._q_u * abs(u)) * u + c * m_v * v * r) / m_u,
            (f_v - (self._d_v + self._q_v * abs(v)) * v - c * m_u * u * r) / m_v,
            (-self._buoyancy - (self._d_w + self._q_w * abs(w)) * w) / self._m_w,
            (f_r - (self._d_r + self._q_r * abs(r)) * r + c * (m_u - m_v) * u * v) / self._m_r,
        )

    def step(self, pwm_us: Sequence[int]) -> None:
        """Advance one physics step of ``1 / rate_hz`` s with these pulses (us, vehicle order).

        Pulses beyond the PWM map's [min_us, max_us] act as the end of the range.
        """
        if len(pwm_us) != self._n_jets:
            raise DimensionError(f"want {self._n_jets} pulse widths, got {len(pwm_us)}")
        pulses = tuple(pwm_us)
        if pulses != self._pwm:
            self._set_command(pulses)
        cu, cr, cv = self._cmd_wrench
        if self._lag_full == 0.0:
            self._thrust = list(self._cmd)
            self._wrench = self._cmd_wrench
        fu0, fr0, fv0 = self._wrench
        a_h = self._lag_half
        a_f = self._lag_full
        # The lagged wrench is known in closed form over the step; RK4 samples it exactly.
        fu_h, fr_h, fv_h = cu + (fu0 - cu) * a_h, cr + (fr0 - cr) * a_h, cv + (fv0 - cv) * a_h
        fu_f, fr_f, fv_f = cu + (fu0 - cu) * a_f, cr + (fr0 - cr) * a_f, cv + (fv0 - cv) * a_f

        h = self.dt_s
        hh = 0.5 * h
        n, e, d, psi, u, v, w, r = self._x
        deriv = self._deriv
        k1 = deriv(psi, u, v, w, r, fu0, fr0, fv0)
        k2 = deriv(
            psi + hh * k1[3],
            u + hh * k1[4],
            v + hh * k1[5],
            w + hh * k1[6],
            r + hh * k1[7],
            fu_h,
            fr_h,
            fv_h,
        )
        k3 = deriv(
            psi + hh * k2[3],
            u + hh * k2[4],
            v + hh * k2[5],
            w + hh * k2[6],
            r + hh * k2[7],
            fu_h,
            fr_h,
            fv_h,
        )
        k4 = deriv(
            psi + h * k3[3],
            u + h * k3[4],
            v + h * k3[5],
            w + h * k3[6],
            r + h * k3[7],
            fu_f,
            fr_f,
            fv_f,
        )
        s = h / 6.0
        d += s * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
        w += s * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
        if d <= 0.0:  # the surface: float there, do not fly
            d = 0.0
            w = max(w, 0.0)
        self._x = [
            n + s * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            e + s * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            d,
            psi + s * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            u + s * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            v + s * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            w,
            r + s * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
        ]
        if a_f != 0.0:
            self._thrust = [c + (t - c) * a_f for t, c in zip(self._thrust, self._cmd, strict=True)]
            self._wrench = (fu_f, fr_f, fv_f)
        self._steps += 1

    # ------------------------------------------------------------------ outputs

    @property
    def t_s(self) -> float:
        """Simulated time, s: the number of steps taken over the physics rate."""
        return self._steps / self._rate_hz

    @property
    def state(self) -> PlantState:
        """The true state now."""
        n, e, d, psi, u, v, w, r = self._x
        return PlantState(
            north_m=n,
            east_m=e,
            depth_m=d,
            heading_rad=psi,
            surge_m_s=u,
            sway_m_s=v,
            heave_m_s=w,
            yaw_rate_rad_s=r,
            thrust_n=tuple(self._thrust),
            current_north_m_s=self._cur_n,
            current_east_m_s=self._cur_e,
        )

    @property
    def pwm_us(self) -> tuple[int, ...]:
        """The pulse widths given to the last step (neutral before the first), vehicle order."""
        return self._pwm

    def wrench(self) -> tuple[float, float]:
        """[F_u (N), F_r (N m)] of the jets' actual thrust now (eq. 7's tau = L u)."""
        return self._wrench[0], self._wrench[1]

    def accel_body_mps2(self) -> tuple[float, float, float]:
        """Kinematic acceleration in the body frame, m/s^2, for the IMU (gravity excluded).

        ``a_x = u' - v r``, ``a_y = v' + u r``, ``a_z = w'``: the body-frame components
        of the ground acceleration (the current is constant, so it adds nothing).
        """
        _n, _e, d, psi, u, v, w, r = self._x
        k = self._deriv(psi, u, v, w, r, *self._wrench)
        a_z = k[6]
        if d <= 0.0 and w <= 0.0 and a_z < 0.0:  # held at the surface
            a_z = 0.0
        return k[4] - v * r, k[5] + u * r, a_z

    def total_abs_thrust_n(self) -> float:
        """Sum over the jets of |actual thrust|, N: what the battery pays for."""
        return sum(abs(t) for t in self._thrust)

    def truth_row(self) -> tuple[float, ...]:
        """The truth now, one value per column of :attr:`truth_columns`."""
        return (self.t_s, *self._x, *self._thrust, *map(float, self._pwm))
