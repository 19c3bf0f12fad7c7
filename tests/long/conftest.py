"""tests/long is pure: no sockets, no subprocesses (see tests/harness/purity.py)."""

from tests.harness.purity import pure

__all__ = ["pure"]
