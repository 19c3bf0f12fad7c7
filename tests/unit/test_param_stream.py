"""PARAM_REQUEST_LIST streamed (asr_autopilot.node.param_stream): every value once, at
its rate from the request on, and a request during a list coalesced into it."""

from __future__ import annotations

from asr_autopilot.node.param_stream import PARAM_STREAM_HZ, ParamStream


def _stream(count: int) -> ParamStream:
    return ParamStream(lambda: count, lambda i: ("param_value", {"param_index": i}))


def _indices(messages: list[tuple[str, dict[str, int]]]) -> list[int]:
    return [fields["param_index"] for _, fields in messages]


def test_a_list_goes_out_at_its_rate_every_value_once_in_order() -> None:
    s = _stream(10)
    assert s.due(0.0) == [] and not s.streaming
    s.request()
    got = _indices(s.due(100.0))
    assert got == [0]  # the first at once
    step = 1.0 / PARAM_STREAM_HZ
    got += _indices(s.due(100.0 + 3.5 * step))
    assert got == [0, 1, 2, 3]
    got += _indices(s.due(200.0))
    assert got == list(range(10)) and not s.streaming


def test_a_request_during_a_list_is_coalesced_yet_gets_every_value_a_later_one_restarts() -> None:
    s = _stream(3)
    s.request()
    s.due(0.0)
    s.request()
    assert s.coalesced == 1
    assert _indices(s.due(1.0)) == [1, 2, 0]  # on, then round to where it came
    s.request()
    assert _indices(s.due(2.0)) == [0]
