"""Where a parameter change goes: the MPC, the modes, the estimator or the supervisor.

A PARAM_SET that the store accepted calls this with the section changed and its new
settings; each part is rebuilt from the store's settings at its next step.
"""

from __future__ import annotations

import logging
from typing import Any

from asr_autopilot.control.chain import ControlChain
from asr_autopilot.estimation.navigator import Navigator
from asr_autopilot.guidance.modes import ModeContext
from asr_autopilot.safety.supervisor import Supervisor
from asr_autopilot.settings.params import ParamStore

log = logging.getLogger("asr_autopilot")


class ParamWiring:
    """The store's change callback (:meth:`ParamStore.on_change`) for one node."""

    def __init__(
        self,
        params: ParamStore,
        chain: ControlChain,
        modes: ModeContext,
        nav: Navigator,
        supervisor: Supervisor,
    ) -> None:
        self.params = params
        self.chain = chain
        self.modes = modes
        self.nav = nav
        self.supervisor = supervisor

    def __call__(self, section: str, settings: Any) -> None:
        p = self.params
        if section in ("mpc", "adaptive"):
            self.chain.reconfigure(p.settings("mpc"), p.settings("adaptive"))
        if section in ("mpc", "guidance", "track"):
            self.modes.reconfigure(
                p.settings("guidance"), p.settings("track"), p.settings("mpc").prediction_horizon
            )
        if section == "ekf":
            self.nav.reconfigure_ekf(settings)
        if section == "failsafe":
            self.supervisor.reconfigure(settings)
        log.info("parameters of %s changed", section)
