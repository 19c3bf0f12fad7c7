"""Tests of settings.params: the MAVLink parameter registry, validation, persistence."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import pytest

from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.estimation.settings import EkfSettings
from asr_autopilot.mavlink_numbers import ParamType
from asr_autopilot.schema import param
from asr_autopilot.settings.params import (
    DEFAULT_SPECS,
    STATUSTEXT_MAX_LEN,
    ParamRef,
    ParamSpec,
    ParamSpecError,
    ParamStore,
    UnknownParamError,
    as_float32,
    specs_for,
)

SECTIONS = {"mpc": MpcSettings, "adaptive": AdaptiveSettings, "ekf": EkfSettings}


def baseline() -> dict[str, Any]:
    return {"mpc": MpcSettings(), "adaptive": AdaptiveSettings(), "ekf": EkfSettings()}


def store(path: Path | None = None) -> ParamStore:
    return ParamStore(baseline(), DEFAULT_SPECS, path)


class Recorder:
    """A change listener that records its calls."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, Any]] = []

    def __call__(self, section: str, new: Any) -> None:
        self.calls.append((section, new))


# -- the registry ------------------------------------------------------------------


def test_names_are_unique_short_and_valid() -> None:
    names = [s.name for s in DEFAULT_SPECS]
    assert len(names) == len(set(names))
    for name in names:
        assert len(name) <= 16, name
        assert re.fullmatch(r"[A-Z][A-Z0-9_]*", name), name


def test_every_spec_maps_to_a_real_field_with_its_metadata_range() -> None:
    for spec in DEFAULT_SPECS:
        fld = {f.name: f for f in dataclasses.fields(SECTIONS[spec.section])}[spec.field]
        value = getattr(SECTIONS[spec.section](), spec.field)
        if spec.index is not None:
            assert spec.index < len(value), spec.name
        if spec.kind in ("float", "int"):
            assert (spec.lo, spec.hi, spec.lo_open) == (
                fld.metadata["lo"],
                fld.metadata["hi"],
                fld.metadata["lo_open"],
            ), spec.name
        assert spec.unit == fld.metadata["unit"]
        assert spec.doc.startswith(fld.metadata["doc"])


def test_spot_checks() -> None:
    by_name = {s.name: s for s in DEFAULT_SPECS}
    np_ = by_name["MPC_NP"]
    assert (np_.section, np_.field, np_.index, np_.kind) == (
        "mpc",
        "prediction_horizon",
        None,
        "int",
    )
    assert (np_.lo, np_.hi, np_.range_text) == (1, 200, "[1, 200]")
    assert np_.mav_param_type == ParamType.INT32
    assert int(ParamType.INT32) == 6
    q_y = by_name["MPC_Q_Y"]
    assert (q_y.field, q_y.index, q_y.kind, q_y.mav_param_type) == ("q_weights", 1, "float", 9)
    assert by_name["MPC_R_FU"].range_text == "(0, 1e+06]"
    assert by_name["ADPT_ENABLE"].kind == "bool"
    assert by_name["ADPT_S_R"].field == "amplification"
    assert {"MPC_FU_MIN", "MPC_DFR_MAX", "MPC_R_MAX", "ADPT_K_X", "EKF_GATE_PROB"} <= set(by_name)


def test_every_mpc_setting_has_a_param() -> None:
    # A ground station can tune every MPC setting, each element of a tuple included.
    # dt_s is the loop's period, which the node's clock and the SITL share: not a knob.
    covered = {(s.field, s.index) for s in DEFAULT_SPECS if s.section == "mpc"}
    defaults = MpcSettings()
    for fld in dataclasses.fields(MpcSettings):
        if fld.name == "dt_s":
            continue
        value = getattr(defaults, fld.name)
        indices = range(len(value)) if isinstance(value, tuple) else [None]
        for i in indices:
            assert (fld.name, i) in covered, f"want an MPC_* param for mpc.{fld.name}[{i}]"


def test_the_solver_is_a_choice_param() -> None:
    by_name = {s.name: s for s in DEFAULT_SPECS}
    solver = by_name["MPC_SOLVER"]
    assert (solver.field, solver.kind, solver.choices) == ("solver", "enum", ("daqp", "osqp"))
    s = store()
    assert s.get("MPC_SOLVER") == 0.0  # daqp
    assert s.set("MPC_SOLVER", 1.0).accepted
    assert s.settings("mpc").solver == "osqp"
    assert by_name["MPC_RHO_LIN"].field == "slack_linear_weight"
    assert by_name["MPC_RHO"].field == "slack_weight"


def test_bad_specs_are_refused() -> None:
    with pytest.raises(ParamSpecError, match="want 1-16"):
        ParamSpec.of("MPC_PREDICTION_HORIZON", MpcSettings, "mpc", "prediction_horizon")
    with pytest.raises(ParamSpecError, match="want 1-16"):
        ParamSpec.of("mpc_np", MpcSettings, "mpc", "prediction_horizon")
    with pytest.raises(ParamSpecError, match="no field"):
        ParamSpec.of("MPC_X", MpcSettings, "mpc", "nonexistent")
    with pytest.raises(ParamSpecError, match="give an index"):
        ParamSpec.of("MPC_Q", MpcSettings, "mpc", "q_weights")
    with pytest.raises(ParamSpecError, match="outside"):
        ParamSpec.of("MPC_Q9", MpcSettings, "mpc", "q_weights", 5)
    with pytest.raises(ParamSpecError, match="duplicate"):
        ParamStore(baseline(), (*DEFAULT_SPECS, DEFAULT_SPECS[0]))
    with pytest.raises(ParamSpecError, match="no settings section"):
        ParamStore({"mpc": MpcSettings()}, DEFAULT_SPECS)
    widened = dataclasses.replace(DEFAULT_SPECS[0], hi=1e9)
    with pytest.raises(ParamSpecError, match="range differs"):
        ParamStore(baseline(), (widened,))


def test_index_order_is_stable_and_complete() -> None:
    s = store()
    assert s.names() == [spec.name for spec in DEFAULT_SPECS]
    assert len(s) == len(DEFAULT_SPECS)
    for i, name in enumerate(s.names()):
        got_name, value, mav_type = s.get_by_index(i)
        assert (got_name, value, s.index(name)) == (name, s.get(name), i)
        assert mav_type in (ParamType.INT32, ParamType.REAL32)
    with pytest.raises(UnknownParamError):
        s.get_by_index(len(s))
    with pytest.raises(UnknownParamError):
        s.get("NO_SUCH")


# -- get / set -----------------------------------------------------------------------


def test_set_then_get_and_settings_rebuilt() -> None:
    s = store()
    result = s.set("MPC_Q_Y", 25.0)
    assert result.accepted and result.message == ""
    assert s.get("MPC_Q_Y") == result.value == 25.0
    assert s.settings("mpc").q_weights == (1.0, 25.0, 1.0, 1.0, 1.0)
    assert s.set("MPC_NP", 30.0).accepted
    assert s.settings_as("mpc", MpcSettings).prediction_horizon == 30
    assert s.get_by_index(s.index("MPC_NP")) == ("MPC_NP", 30.0, ParamType.INT32)


def test_out_of_range_keeps_old_value_and_names_range() -> None:
    s = store()
    before = s.settings("mpc")
    result = s.set("MPC_NP", 250.0)
    assert not result.accepted
    assert result.value == 15.0 == s.get("MPC_NP")
    assert "MPC_NP" in result.message and "[1, 200]" in result.message
    assert s.settings("mpc") is before
    result = s.set("MPC_R_FU", 0.0)  # the lower bound is open
    assert not result.accepted and "(0, 1e+06]" in result.message


@pytest.mark.parametrize(
    ("name", "value"),
    [("MPC_NC", 16.0), ("MPC_FU_MIN", 0.5), ("MPC_DFR_MAX", 0.0), ("EKF_CONV_POS_SD", 20.0)],
)
def test_combinations_the_dataclass_refuses_change_nothing(name: str, value: float) -> None:
    s = store()
    rec = Recorder()
    s.on_change(rec)
    before = {sec: s.settings(sec) for sec in SECTIONS}
    old = s.get(name)
    result = s.set(name, value)
    assert not result.accepted
    assert result.value == old == s.get(name)
    assert result.message.startswith(name)
    assert len(result.message) <= STATUSTEXT_MAX_LEN
    assert {sec: s.settings(sec) for sec in SECTIONS} == before
    assert rec.calls == []


def test_nc_above_np_refused_but_fine_after_raising_np() -> None:
    s = store()
    assert not s.set("MPC_NC", 20.0).accepted
    assert "exceeds prediction_horizon" in s.set("MPC_NC", 20.0).detail
    assert s.set("MPC_NP", 20.0).accepted
    assert s.set("MPC_NC", 20.0).accepted


def test_int_kind() -> None:
    s = store()
    assert s.set("MPC_NP", 17.0).accepted
    result = s.set("MPC_NP", 15.5)
    assert not result.accepted and "integer" in result.message and result.value == 17.0
    assert s.spec("MPC_NP").mav_param_type == ParamType.INT32


def test_bool_kind() -> None:
    s = store()
    assert s.get("ADPT_ENABLE") == 0.0
    assert s.set("ADPT_ENABLE", 1.0).accepted
    assert s.settings("adaptive").enabled is True
    assert s.get("ADPT_ENABLE") == 1.0
    for bad in (2.0, 0.5, -1.0):
        result = s.set("ADPT_ENABLE", bad)
        assert not result.accepted and "0 or 1" in result.message and result.value == 1.0
    assert s.settings("adaptive").enabled is True


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e39])
def test_non_finite_rejected(bad: float) -> None:
    s = store()
    for name in ("MPC_Q_X", "MPC_NP", "ADPT_ENABLE"):
        old = s.get(name)
        result = s.set(name, bad)
        assert not result.accepted and result.value == old == s.get(name), name
        assert name in result.message


def test_unknown_name_rejected() -> None:
    s = store()
    result = s.set("NO_SUCH_PARAM", 1.0)
    assert not result.accepted and "unknown" in result.message and math.isnan(result.value)
    assert "NO_SUCH_PARAM" not in s


def test_every_rejection_message_fits_a_statustext() -> None:
    s = store()
    for spec in DEFAULT_SPECS:
        for bad in (math.nan, -1e7, 1e7, 0.5):
            result = s.set(spec.name, bad)
            assert len(result.message) <= STATUSTEXT_MAX_LEN, result.message


# -- listeners -----------------------------------------------------------------------


def test_listeners_called_once_per_accepted_change() -> None:
    s = store()
    rec = Recorder()
    s.on_change(rec)
    assert s.set("MPC_Q_X", 3.0).accepted
    assert not s.set("MPC_Q_X", -3.0).accepted
    assert s.set("EKF_GATE_PROB", 0.99).accepted
    assert [sec for sec, _ in rec.calls] == ["mpc", "ekf"]
    assert rec.calls[0][1] == s.settings("mpc")
    assert rec.calls[0][1].q_weights[0] == 3.0
    assert rec.calls[1][1].gate_probability == as_float32(0.99)
    assert s.set("MPC_Q_X", 3.0).accepted  # already in force: nothing to rebuild
    assert len(rec.calls) == 2


# -- float32 ---------------------------------------------------------------------------


def test_download_and_reupload_of_all_params_is_a_no_op() -> None:
    s = store()
    rec = Recorder()
    s.on_change(rec)
    for name in s.names():
        assert s.set(name, s.get(name)).accepted, name
    assert rec.calls == []
    assert {sec: s.settings(sec) for sec in SECTIONS} == baseline()


def test_bound_that_float32_cannot_hold_is_accepted() -> None:
    s = store()
    assert as_float32(0.1) > 0.1  # MPC_EPS_ABS's upper bound
    result = s.set("MPC_EPS_ABS", as_float32(0.1))
    assert result.accepted and s.settings("mpc").eps_abs == 0.1


def test_as_float32() -> None:
    assert as_float32(0.1) == 0.10000000149011612
    assert as_float32(15.0) == 15.0
    assert as_float32(1e39) == math.inf
    assert math.isnan(as_float32(math.nan))


# -- persistence -----------------------------------------------------------------------


def read_params(path: Path) -> dict[str, Any]:
    doc = json.loads(path.read_text(encoding="utf-8"))
    assert doc["version"] == 1
    params: dict[str, Any] = doc["params"]
    return params


def test_values_survive_a_restart(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    assert s.load_warnings == []
    assert s.set("MPC_Q_Y", 0.3).accepted
    assert s.set("MPC_NP", 40.0).accepted
    assert s.set("ADPT_ENABLE", 1.0).accepted
    again = store(path)
    assert again.load_warnings == []
    for name in s.names():
        assert again.get(name) == s.get(name), name
    assert again.settings("mpc") == s.settings("mpc")
    assert again.settings("adaptive").enabled is True


def test_file_written_atomically_with_only_non_defaults(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    assert not path.exists()
    assert s.set("MPC_Q_X", 2.0).accepted
    assert s.set("MPC_NC", 5.0).accepted
    assert s.set("EKF_GATE_PROB", 0.999).accepted
    assert os.listdir(tmp_path) == ["params.json"]  # no temp file left
    assert read_params(path) == {
        "MPC_Q_X": 2.0,
        "MPC_NC": 5,
        "EKF_GATE_PROB": as_float32(0.999),
    }
    assert s.set("MPC_Q_X", 1.0).accepted  # back to the baseline: dropped from the file
    assert read_params(path) == {"MPC_NC": 5, "EKF_GATE_PROB": as_float32(0.999)}
    assert not s.set("MPC_NC", 99.0).accepted  # rejected: the file keeps the last good state
    assert read_params(path) == {"MPC_NC": 5, "EKF_GATE_PROB": as_float32(0.999)}


def test_failed_write_rejects_the_set_and_leaves_the_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "params.json"
    s = store(path)
    assert s.set("MPC_Q_X", 2.0).accepted
    rec = Recorder()
    s.on_change(rec)

    def disk_full(fd: int) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", disk_full)  # a full disk cannot be made here
    result = s.set("MPC_Q_X", 3.0)
    assert not result.accepted and "not saved" in result.message and result.value == 2.0
    assert s.get("MPC_Q_X") == 2.0 and rec.calls == []
    assert os.listdir(tmp_path) == ["params.json"]
    assert read_params(path) == {"MPC_Q_X": 2.0}


@pytest.mark.parametrize(
    "content",
    [
        b'{"version": 1, "params": {"MPC_Q_X": 2.',  # truncated mid-write
        b"\x00\x00\x00\x00",
        b"garbage, not json",
        b"[1, 2, 3]",
        b'{"version": 7, "params": {}}',
        b"",
    ],
)
def test_corrupt_file_gives_defaults_and_is_kept_aside(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "params.json"
    path.write_bytes(content)
    s = store(path)
    assert len(s.load_warnings) == 1 and "params.json.corrupt" in s.load_warnings[0]
    assert {sec: s.settings(sec) for sec in SECTIONS} == baseline()
    aside = tmp_path / "params.json.corrupt"
    assert aside.read_bytes() == content
    assert not path.exists()
    assert s.set("MPC_Q_X", 2.0).accepted
    assert aside.read_bytes() == content  # a new save does not touch the kept copy
    assert read_params(path) == {"MPC_Q_X": 2.0}


def test_stored_values_that_became_invalid_are_skipped(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    stored = {
        "MPC_Q_X": 2.0,  # fine
        "MPC_NP": 500,  # out of range now
        "MPC_NC": 7.5,  # not an integer
        "OLD_PARAM": 1.0,  # no longer exists
        "ADPT_ENABLE": "yes",  # not a number
        "MPC_FU_MIN": 1.0,  # in range, refused by MpcSettings
    }
    path.write_text(json.dumps({"version": 1, "params": stored}), encoding="utf-8")
    s = store(path)
    assert s.get("MPC_Q_X") == 2.0
    assert s.settings("mpc") == dataclasses.replace(
        MpcSettings(), q_weights=(2.0, 10.0, 1.0, 1.0, 1.0)
    )
    assert s.settings("adaptive") == AdaptiveSettings()
    warned = " ".join(s.load_warnings)
    assert len(s.load_warnings) == 5
    for name in ("MPC_NP", "MPC_NC", "OLD_PARAM", "ADPT_ENABLE", "MPC_FU_MIN"):
        assert name in warned
    assert not (tmp_path / "params.json.corrupt").exists()


def test_stored_combination_loads_whatever_the_order(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    # Nc = 3 with Np = 5: valid together, but Np = 5 alone is refused over Nc = 8.
    path.write_text(
        json.dumps({"version": 1, "params": {"MPC_NP": 5, "MPC_NC": 3}}), encoding="utf-8"
    )
    s = store(path)
    assert s.load_warnings == []
    assert (s.get("MPC_NP"), s.get("MPC_NC")) == (5.0, 3.0)


def test_stored_values_apply_one_by_one_when_the_whole_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "params.json"
    stored = {"MPC_NP": 5, "MPC_NC": 3, "MPC_FU_MAX": -1.0}
    path.write_text(json.dumps({"version": 1, "params": stored}), encoding="utf-8")
    s = store(path)
    assert (s.get("MPC_NP"), s.get("MPC_NC"), s.get("MPC_FU_MAX")) == (5.0, 3.0, 4.0)
    assert len(s.load_warnings) == 1 and "MPC_FU_MAX" in s.load_warnings[0]


# -- extra sections (how the failsafe parameters plug in) ------------------------------


@dataclasses.dataclass(frozen=True)
class DemoFailsafe:
    """A stand-in for the failsafe settings, with an enum-like action."""

    gcs_timeout_s: float = param(5.0, unit="s", doc="GCS heartbeat timeout", lo=0.5, hi=60.0)
    gcs_action: str = param(
        "hold", unit="-", doc="action on GCS loss", choices=("hold", "surface", "disarm")
    )


def test_extra_section_and_enum_kind(tmp_path: Path) -> None:
    refs = (
        ParamRef("FS_GCS_TMO", "failsafe", "gcs_timeout_s"),
        ParamRef("FS_GCS_ACT", "failsafe", "gcs_action"),
    )
    extra = specs_for({"failsafe": DemoFailsafe}, refs)
    path = tmp_path / "params.json"
    s = ParamStore({**baseline(), "failsafe": DemoFailsafe()}, (*DEFAULT_SPECS, *extra), path)
    assert s.names()[-2:] == ["FS_GCS_TMO", "FS_GCS_ACT"]
    act = s.spec("FS_GCS_ACT")
    assert (act.kind, act.mav_param_type, act.range_text) == ("enum", 6, "[0, 2]")
    assert "0=hold, 1=surface, 2=disarm" in act.doc
    assert s.get("FS_GCS_ACT") == 0.0
    assert s.set("FS_GCS_ACT", 2.0).accepted
    assert s.settings("failsafe").gcs_action == "disarm"
    assert not s.set("FS_GCS_ACT", 3.0).accepted
    assert not s.set("FS_GCS_TMO", 0.1).accepted
    assert read_params(path) == {"FS_GCS_ACT": 2}
    reloaded = ParamStore(
        {**baseline(), "failsafe": DemoFailsafe()}, (*DEFAULT_SPECS, *extra), path
    )
    assert reloaded.settings("failsafe").gcs_action == "disarm"
