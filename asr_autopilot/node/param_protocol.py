"""The parameter protocol on the GCS link: PARAM_REQUEST_LIST, PARAM_REQUEST_READ and
PARAM_SET, answered from the node's :class:`~asr_autopilot.settings.params.ParamStore`.

A list request is not answered at once but streamed a few values at a time by
:class:`~.param_stream.ParamStream` (the loop's :meth:`GcsSide.poll` sends what is due);
a read or a set is answered with the PARAM_VALUE at once, and a refused set with a
STATUSTEXT saying why too.
"""

from __future__ import annotations

from collections.abc import Callable

from asr_autopilot.io import telemetry
from asr_autopilot.io.mavlink_io import Incoming
from asr_autopilot.io.telemetry import Message
from asr_autopilot.io.vehicle_messages import number
from asr_autopilot.mavlink_numbers import Severity
from asr_autopilot.node.param_stream import ParamStream
from asr_autopilot.settings.params import ParamStore, UnknownParamError


class ParamProtocol:
    """The parameter messages of the GCS link, by message type."""

    def __init__(self, params: ParamStore) -> None:
        self.params = params
        self.param_list = ParamStream(lambda: len(self.params), self._value)
        """The parameter list being sent (see :mod:`.param_stream`)."""
        self.ignored = 0
        """Reads of a parameter we do not have."""
        self.handlers: dict[str, Callable[[Incoming], list[Message]]] = {
            "PARAM_REQUEST_LIST": self._param_list,
            "PARAM_REQUEST_READ": self._param_read,
            "PARAM_SET": self._param_set,
        }
        """The answer to each message type served."""

    def _value(self, index: int) -> Message:
        name, value, kind = self.params.get_by_index(index)
        return telemetry.param_value(name, value, kind, len(self.params), index)

    def _param_list(self, _msg: Incoming) -> list[Message]:
        """PARAM_REQUEST_LIST: streamed by :attr:`param_list`, not sent at once."""
        self.param_list.request()
        return []

    def _param_read(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        index = int(f.get("param_index", -1))
        try:
            if index < 0:
                index = self.params.index(str(f.get("param_id", "")))
            return [self._value(index)]
        except UnknownParamError:
            self.ignored += 1
            return []

    def _param_set(self, msg: Incoming) -> list[Message]:
        f = msg.fields
        name = str(f.get("param_id", ""))
        result = self.params.set(name, number(f.get("param_value")))
        if name not in self.params:
            return [telemetry.statustext(Severity.WARNING, result.message)]
        out = [self._value(self.params.index(name))]
        if not result.accepted:
            out.append(telemetry.statustext(Severity.WARNING, result.message))
        return out
