"""sim/stack.py's Ports.pick: the SITL's and the ground station's ports are never one
port, although each probe's socket is closed before the next is opened."""

from __future__ import annotations

import pytest

from asr_autopilot.sim import stack


def test_a_port_handed_out_twice_is_drawn_again(monkeypatch: pytest.MonkeyPatch) -> None:
    handed = iter([47000, 47000, 47000, 47001])
    monkeypatch.setattr(stack, "free_udp_port", lambda: next(handed))
    ports = stack.Ports.pick()
    assert (ports.sitl, ports.gcs) == (47000, 47001)
    assert (ports.autopilot_vehicle, ports.autopilot_gcs) == (47000, 47001)
