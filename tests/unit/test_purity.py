"""The unit layer's purity guard itself: a socket or a child process here is refused."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from tests.harness.purity import ImpureTestError


def test_a_socket_is_refused() -> None:
    with pytest.raises(ImpureTestError, match="no sockets"):
        socket.socket(socket.AF_INET, socket.SOCK_DGRAM)


def test_a_child_process_is_refused() -> None:
    with pytest.raises(ImpureTestError, match="no subprocesses"):
        subprocess.run([sys.executable, "-c", "pass"], check=False)


def test_every_test_is_marked_with_its_layer(request: pytest.FixtureRequest) -> None:
    assert request.node.get_closest_marker("unit") is not None
