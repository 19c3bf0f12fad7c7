"""One control step's chain: MPC (+ adaptive Q) -> allocation -> PWM, and neutral.

:class:`ControlChain` turns the robot's state (:class:`ChainInput`, which the node fills
from the estimate: control never reads the estimator's types) and the reference window
into thruster pulses
and says which wrench those pulses really produce (through the integer PWM map and
the jets' limits), which is what the estimator predicts with. Pulses are always inside
the PWM map's [min_us, max_us]; neutral is the map's neutral on every jet. Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.allocation import Allocator
from asr_autopilot.control.mpc import IncrementalMpc, MpcResult, SolveStatus
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.vehicle.config import VehicleConfig
from asr_autopilot.vehicle.model import SwayModel, drift_velocity
from asr_autopilot.vehicle.pwm import JetPwm

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ChainInput:
    """The robot's state as the control step needs it."""

    state: FloatArray
    """The MPC's state [north m, east m, heading rad, surge m/s, yaw rate rad/s] (eq. 8)."""
    current_m_s: FloatArray
    """The water current [north, east], m/s."""
    sway_m_s: float
    """Sway speed through the water (positive to starboard), m/s."""

    def drift_m_s(self) -> FloatArray:
        """The current plus the sway, R(psi) [0, v]: [north, east] m/s
        (:func:`asr_autopilot.vehicle.model.drift_velocity`)."""
        north, east = float(self.current_m_s[0]), float(self.current_m_s[1])
        return drift_velocity(float(self.state[2]), north, east, self.sway_m_s)


@dataclass(frozen=True)
class Command:
    """What goes to the thrusters in one step."""

    pulses_us: tuple[int, ...]
    """One pulse per thruster, in vehicle-file order."""
    tau_command: FloatArray
    """The wrench asked for [F_u N, F_r N m] (zero at neutral)."""
    tau_applied: FloatArray
    """The wrench the pulses produce by the vehicle file's maps."""
    mpc: MpcResult | None
    """The MPC step behind it (None at neutral)."""


class ControlChain:
    """MPC, allocator and PWM map of one vehicle."""

    def __init__(
        self,
        vehicle: VehicleConfig,
        mpc: MpcSettings,
        adaptive: AdaptiveSettings,
        sway: SwayModel | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.sway = sway
        self.allocator = Allocator(vehicle.thrusters)
        jets = vehicle.thrusters
        self.channels = tuple(j.channel for j in jets)
        # The per-step path: each jet's PWM map in plain floats.
        self._jet_pwm: tuple[JetPwm, ...] = tuple(
            vehicle.pwm.for_jet(j.max_forward_n, j.max_reverse_n, j.reversed) for j in jets
        )
        # The vectorised path, kept as the reference (reference_command).
        self._fwd = np.array([j.max_forward_n for j in jets])
        self._rev = np.array([j.max_reverse_n for j in jets])
        self._flip = np.array([j.reversed for j in jets])
        self._thrust_at_pulse = _pulse_tables(vehicle)
        self._jet_index = np.arange(len(jets))
        self.mpc = IncrementalMpc(vehicle.model, mpc, adaptive, sway)
        self.consecutive_failures = 0
        self._active = False
        neutral = vehicle.pwm.neutral_us
        self._neutral = Command(
            pulses_us=(neutral,) * len(jets),
            tau_command=np.zeros(2),
            tau_applied=np.zeros(2),
            mpc=None,
        )

    def reconfigure(self, mpc: MpcSettings, adaptive: AdaptiveSettings) -> None:
        """Rebuild the MPC with new settings, continuing from the wrench now commanded."""
        tau_prev = self.mpc.tau_prev
        self.mpc = IncrementalMpc(self.vehicle.model, mpc, adaptive, self.sway)
        self.mpc.reset(tau_prev if self._active else None)

    def prepare(self) -> None:
        """The state-free part of the next MPC step, done now (:meth:`IncrementalMpc.prepare`)."""
        if self._active:
            self.mpc.prepare()

    def neutral(self) -> Command:
        """Every jet at neutral; the MPC restarts from rest next time."""
        if self._active:
            self.mpc.reset()
            self._active = False
        self.consecutive_failures = 0
        return self._neutral

    def step(self, now: ChainInput, window: FloatArray) -> Command:
        """The MPC's wrench for the state ``now`` and the reference ``window``, as pulses.

        The prediction carries the robot with the current; the sway too, as a state of
        the MPC's model when it has a sway model, else as a drift held over the horizon
        (R(psi) [0, v], :meth:`ChainInput.drift_m_s`).
        """
        self._active = True
        if self.sway is None:
            result = self.mpc.step(now.state, window, current_m_s=now.drift_m_s())
        else:
            result = self.mpc.step(
                now.state, window, current_m_s=now.current_m_s, sway_m_s=now.sway_m_s
            )
        if result.status is SolveStatus.SOLVED:
            self.consecutive_failures = 0
        else:
            self.consecutive_failures += 1
        return self.command(result)

    def command(self, result: MpcResult) -> Command:
        """The pulses for the MPC's wrench and the wrench they produce: the step after the solve.

        Allocation (eq. 7) and the PWM map on plain floats
        (:meth:`Allocator.allocate_floats`, :class:`JetPwm`): for four jets the vectorised
        calls cost ~150 us of NumPy overhead a step, this a few us
        (tools/benchmarks/micro/bench_chain.py), for the same pulses as
        :meth:`reference_command` (tests/unit/test_node_parts.py).
        The applied wrench stays a NumPy product, so it is bit for bit ``L @`` the thrust
        the map gives for the pulses, as the estimator and the tests compute it.
        """
        return self._pulses(result.tau, result)

    def wrench(self, tau: FloatArray) -> Command:
        """The pulses for a wrench asked for directly (MANUAL's joystick), by the same
        allocation and PWM map as the MPC's; the MPC restarts from rest next time."""
        if self._active:
            self.mpc.reset()
            self._active = False
        self.consecutive_failures = 0
        return self._pulses(np.asarray(tau, dtype=np.float64), None)

    def _pulses(self, tau: FloatArray, result: MpcResult | None) -> Command:
        f_u, f_r = tau.tolist()
        thrust = self.allocator.allocate_floats(f_u, f_r).thrust_n
        jets = self._jet_pwm
        pulses = tuple([jet.pulse_us(t) for jet, t in zip(jets, thrust, strict=True)])
        applied = [jet.thrust_n(p) for jet, p in zip(jets, pulses, strict=True)]
        return Command(
            pulses_us=pulses,
            tau_command=tau,
            tau_applied=self.allocator.L @ np.array(applied),
            mpc=result,
        )

    def reference_command(self, result: MpcResult) -> Command:
        """:meth:`command` by the vectorised calls (:meth:`Allocator.allocate`,
        :meth:`PwmMap.thrust_to_pwm`): the chain as it was before the float path, kept as
        the reference that path is tested and benchmarked against."""
        thrust = self.allocator.allocate(result.tau).thrust_n
        pwm = self.vehicle.pwm
        pulses = pwm.thrust_to_pwm(thrust, self._fwd, self._rev, self._flip)
        applied_thrust = self._thrust_at_pulse[self._jet_index, pulses - pwm.min_us]
        applied = self.allocator.L @ applied_thrust
        return Command(
            pulses_us=tuple(int(p) for p in pulses),
            tau_command=result.tau,
            tau_applied=applied,
            mpc=result,
        )


def _pulse_tables(vehicle: VehicleConfig) -> FloatArray:
    """Thrust of each jet (rows) at every pulse width from min_us to max_us (columns), N.

    Pulses are integers inside the PWM map's range, so ``pwm_to_thrust`` of a step's
    pulses is a look-up in this table: the same numbers (the map is elementwise),
    without its numpy calls in every step.
    """
    pwm = vehicle.pwm
    pulses = np.arange(pwm.min_us, pwm.max_us + 1)
    rows = [
        pwm.pwm_to_thrust(pulses, j.max_forward_n, j.max_reverse_n, j.reversed)
        for j in vehicle.thrusters
    ]
    table: FloatArray = np.array(rows, dtype=np.float64)
    return table
