"""sitl.truth.override_figures: the overrides' rate and longest gap from the truth's
``overrides`` column (the flood's figures in tools/benchmarks/system/bench_flood.py and
its stress test)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.truth import override_figures


def _truth(arrivals_s: list[float], end_s: float = 2.0) -> dict[str, np.ndarray]:
    t = np.arange(0.0, end_s + 1e-9, 0.005)  # 200 Hz physics
    count = np.array([sum(a <= x for a in arrivals_s) for x in t], dtype=np.float64)
    return {"t_s": t, "overrides": count}


def test_a_steady_20_hz_with_one_late_override_gives_its_rate_and_the_gap() -> None:
    arrivals = [k * 0.05 for k in range(1, 40) if k != 20]  # one missing at 1.0 s
    rate_hz, gap_s = override_figures(_truth(arrivals), 0.0, 2.0)
    assert rate_hz == pytest.approx(38 / 2.0)
    assert gap_s == pytest.approx(0.10, abs=0.006)  # 0.95 s to 1.05 s


def test_fewer_than_two_overrides_in_the_window_is_no_rate_and_an_endless_gap() -> None:
    assert override_figures(_truth([0.5]), 0.0, 2.0) == (0.0, math.inf)
