"""Where estimation meets control in the node: the estimate as the control step's input."""

from __future__ import annotations

from asr_autopilot.control.chain import ChainInput
from asr_autopilot.estimation import NavState


def control_input(nav: NavState) -> ChainInput:
    """The control chain's input from the navigator's estimate."""
    return ChainInput(state=nav.mpc_state(), current_m_s=nav.current_m_s(), sway_m_s=nav.sway_m_s)
