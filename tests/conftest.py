"""The test layers: each test is marked by the folder it lives in.

``tests/unit`` (pure and fast: no sockets, no subprocesses, under a minute),
``tests/long`` (pure, but minutes: closed-loop runs, Monte Carlo, large property
searches), ``tests/process`` (real processes and sockets on 127.0.0.1), ``tests/stress``
(fuzzing, link faults, kill -9, the soak). So ``pytest tests/unit`` runs the fast layer
and ``pytest -m "not stress"`` all but the stress layer; plain ``pytest`` runs
everything, as CI does.
"""

from __future__ import annotations

from pathlib import Path

import pytest

LAYERS = ("unit", "long", "process", "stress")
HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        parts = Path(item.fspath).resolve().relative_to(HERE).parts
        layer = parts[0] if parts and parts[0] in LAYERS else None
        if layer is None:
            raise pytest.UsageError(f"{item.nodeid}: a test lives in one of tests/{LAYERS}")
        item.add_marker(getattr(pytest.mark, layer))
