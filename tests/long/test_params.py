"""The long runs of test_params: moved out of the unit layer to keep it fast."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from asr_autopilot.settings.params import as_float32
from tests.unit.test_params import store


@settings(derandomize=True, max_examples=200, deadline=None)
@given(st.floats(min_value=1e-9, max_value=1e6, allow_nan=False))
def test_float32_round_trip_exact(value: float) -> None:
    s = store()
    result = s.set("MPC_Q_Y", value)
    assert result.accepted
    shown = s.get("MPC_Q_Y")
    assert shown == as_float32(shown) == result.value  # a float32, as the GCS gets it
    assert abs(shown - value) <= 1e-7 * value
    again = s.set("MPC_Q_Y", shown)  # what a GCS sends back after a download
    assert again.accepted and s.get("MPC_Q_Y") == shown
