"""The ground station's services, routed by message type: commands, modes, parameters.

:class:`GcsProtocol` hands each message a ground station sends to the service that
answers it: COMMAND_LONG / COMMAND_INT to :class:`~.commands.CommandService`, SET_MODE to
:class:`~.modes.ModeService`, PARAM_REQUEST_LIST / READ and PARAM_SET to
:class:`~.param_protocol.ParamProtocol`, once it is known to be for this vehicle
(:func:`addressed_to`); the mission protocol is :mod:`.mission_transfer`'s. It returns
what to send back.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.node.commands import CommandService, Vehicle
from asr_autopilot.node.modes import ModeService
from asr_autopilot.node.param_protocol import ParamProtocol
from asr_autopilot.node.param_stream import ParamStream
from asr_autopilot.node.streams import Streams
from asr_autopilot.safety.supervisor import Supervisor
from asr_autopilot.settings.params import ParamStore


def addressed_to(fields: dict[str, Any], system_id: int, component_id: int) -> bool:
    """A message with these target fields is for (system_id, component_id): it names it,
    or broadcasts (0); a message without targets is for everyone."""
    system = fields.get("target_system", 0)
    component = fields.get("target_component", 0)
    return system in (0, system_id) and component in (0, component_id)


class GcsProtocol:
    """Commands, modes and parameters from the ground station."""

    def __init__(
        self,
        supervisor: Supervisor,
        params: ParamStore,
        streams: Streams,
        vehicle: Vehicle,
        system_id: int,
        component_id: int,
        uid: int,
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self.modes = ModeService(supervisor, vehicle)
        self.commands = CommandService(supervisor, self.modes, streams, vehicle, uid)
        self.parameters = ParamProtocol(params)
        self._ignored = 0
        self._handlers: dict[str, Callable[[Incoming], list[Message]]] = {
            **self.commands.handlers,
            "SET_MODE": self.modes.set_mode_message,
            **self.parameters.handlers,
        }

    @property
    def ignored(self) -> int:
        """Messages not for us or not understood."""
        return self._ignored + self.parameters.ignored

    @property
    def param_list(self) -> ParamStream:
        """The parameter list being sent (see :mod:`.param_stream`)."""
        return self.parameters.param_list

    def handle(self, msg: Incoming) -> list[Message]:
        """The answer to ``msg`` (possibly nothing)."""
        handler = self._handlers.get(msg.type)
        if handler is None:
            return []
        if not addressed_to(msg.fields, self.system_id, self.component_id):
            self._ignored += 1
            return []
        return handler(msg)
