"""Tunable parameters as a ground station sees them through the MAVLink parameter protocol.

A :class:`ParamSpec` maps one MAVLink parameter (``param_id``, at most 16 characters)
onto one field, or one element of a tuple field, of a frozen settings dataclass held
under a *section* key ("mpc", "adaptive", "ekf", "failsafe", ...). Unit, meaning and
range are read from the field's :func:`asr_autopilot.schema.param` metadata, never
repeated here. :class:`ParamStore` holds the settings in force, validates every set
(range, kind, and the dataclass's own cross-field checks), tells listeners about
accepted changes and persists the non-default values as JSON, written atomically.

Float32. MAVLink carries every parameter value as a float32. A float parameter is
stored as the float32 nearest the value set (:func:`as_float32`), so reading it back
and setting the value read is exact; a value whose float32 equals that of the
baseline or of a range bound is taken as exactly that baseline or bound. An int, bool
or enum parameter is sent as MAV_PARAM_TYPE_INT32 *by value* (C-cast encoding: the
float equals the integer, as ArduPilot and MAVProxy expect; advertise
MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST); an int set must be integer-valued
(15.0, not 15.5), a bool 0 or 1, an enum the index of one of the field's choices.

This module is pure: no sockets, no MAVLink, no clocks.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import struct
import sys
import typing
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, TypeVar

from asr_autopilot.control.adaptive import AdaptiveSettings
from asr_autopilot.control.mpc_settings import MpcSettings
from asr_autopilot.errors import AsrError, SettingError
from asr_autopilot.estimation.settings import EkfSettings
from asr_autopilot.io.atomic import remove_stale_temps, set_aside, write_text_atomic
from asr_autopilot.io.state_file import DamagedStateError, decode_state_json, read_state_bytes
from asr_autopilot.mavlink_numbers import PARAM_ID_MAX_LEN, ParamType

T = TypeVar("T")

Kind = Literal["float", "int", "bool", "enum"]

"""MAV_PARAM_TYPE value of int, bool and enum parameters."""
"""MAV_PARAM_TYPE value of float parameters."""

"""Length of MAVLink's param_id field."""
STATUSTEXT_MAX_LEN = 50
"""Length of MAVLink's STATUSTEXT text field: the bound on :attr:`SetResult.message`."""
PERSIST_VERSION = 1
"""Version written in, and required of, the persistence file."""
PARAMS_FILE_MAX_BYTES = 1024 * 1024
"""Largest persistence file loaded, in bytes; a larger one is damaged, set aside unread.
The file holds one short line per parameter set away from its default (a few kB for
every parameter there is): 1 MiB is hundreds of times that."""

_NAME_RE = re.compile(r"[A-Z][A-Z0-9_]*")
_FLOAT_MAX_INT = int(sys.float_info.max)
"""The largest integer a float holds: beyond it float(), math.isfinite() raise OverflowError."""


class ParamSpecError(AsrError, ValueError):
    """A parameter spec is malformed or does not match its settings field (a programming error)."""


class UnknownParamError(AsrError, LookupError):
    """A parameter name or index that the store does not hold."""


class _RejectedError(AsrError):
    """A value a parameter does not accept; ``problem`` says why."""

    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem


def as_float32(value: float) -> float:
    """The float32 nearest ``value``, as a Python float (what a MAVLink param carries).

    Finite values beyond the float32 range become +-inf; NaN stays NaN.
    """
    try:
        out: float = struct.unpack("<f", struct.pack("<f", value))[0]
    except OverflowError:
        return math.copysign(math.inf, value)
    return out


def _fmt(value: float) -> str:
    return f"{value:.6g}"


@dataclass(frozen=True)
class ParamSpec:
    """One MAVLink parameter: where it lives in the settings and what it accepts.

    Build it with :meth:`of`, which reads kind, unit, meaning and range from the
    settings field; ``lo``/``hi`` are inclusive (``lo_open`` makes ``lo`` strict),
    ``None`` meaning unbounded. ``choices`` lists an enum's values (index = value).
    """

    name: str
    """MAVLink param_id: 1-16 characters of A-Z, 0-9 and _, starting with a letter."""
    section: str
    """Key of the settings dataclass in the store, e.g. "mpc"."""
    field: str
    """Field of that dataclass."""
    index: int | None
    """Element of a tuple field, or None for a scalar field."""
    kind: Kind
    unit: str
    doc: str
    lo: float | None
    hi: float | None
    lo_open: bool = False
    choices: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if len(self.name) > PARAM_ID_MAX_LEN or not _NAME_RE.fullmatch(self.name):
            raise ParamSpecError(
                f"parameter name {self.name!r}: want 1-{PARAM_ID_MAX_LEN} characters "
                "of A-Z, 0-9, _ starting with a letter"
            )
        if self.kind not in typing.get_args(Kind):
            raise ParamSpecError(f"{self.name}: unknown kind {self.kind!r}")
        if self.index is not None and self.index < 0:
            raise ParamSpecError(f"{self.name}: negative tuple index {self.index}")
        if (self.kind == "enum") != bool(self.choices):
            raise ParamSpecError(f"{self.name}: choices go with, and only with, kind enum")

    @classmethod
    def of(
        cls,
        name: str,
        settings_type: type,
        section: str,
        field: str,
        index: int | None = None,
        label: str = "",
    ) -> ParamSpec:
        """The spec of ``settings_type.field`` (element ``index`` of a tuple field).

        ``label`` names the element in the doc, e.g. "y" for q_weights[1].
        """
        fld, hint = _field_and_hint(name, settings_type, field)
        meta = fld.metadata
        if "unit" not in meta or "doc" not in meta:
            raise ParamSpecError(f"{name}: {settings_type.__name__}.{field} is not a param()")
        if typing.get_origin(hint) is tuple:
            if index is None:
                raise ParamSpecError(f"{name}: {field} is a tuple; give an index")
            length = meta.get("length")
            if length is not None and not 0 <= index < length:
                raise ParamSpecError(f"{name}: index {index} outside {field}'s {length} values")
            (hint, *_rest) = typing.get_args(hint)
        elif index is not None:
            raise ParamSpecError(f"{name}: {field} is not a tuple; index must be None")
        choices: tuple[str, ...] = ()
        lo: float | None = meta.get("lo")
        hi: float | None = meta.get("hi")
        lo_open = bool(meta.get("lo_open"))
        kind: Kind
        if hint is bool:
            kind, lo, hi, lo_open = "bool", 0, 1, False
        elif hint is int:
            kind = "int"
        elif hint is float:
            kind = "float"
        elif hint is str and meta.get("choices"):
            kind, choices = "enum", tuple(meta["choices"])
            lo, hi, lo_open = 0, len(choices) - 1, False
        else:
            raise ParamSpecError(f"{name}: {field} of type {hint!r} cannot be a MAVLink param")
        doc = str(meta["doc"])
        if label:
            doc += f" [{label}]"
        if choices:
            doc += " (" + ", ".join(f"{i}={c}" for i, c in enumerate(choices)) + ")"
        return cls(
            name=name,
            section=section,
            field=field,
            index=index,
            kind=kind,
            unit=str(meta["unit"]),
            doc=doc,
            lo=lo,
            hi=hi,
            lo_open=lo_open,
            choices=choices,
        )

    @property
    def mav_param_type(self) -> int:
        """MAV_PARAM_TYPE of the value: REAL32 (9) for float, INT32 (6) otherwise."""
        return ParamType.REAL32 if self.kind == "float" else ParamType.INT32

    @property
    def range_text(self) -> str:
        """The allowed range, e.g. ``[1, 200]`` or ``(0, 1e+06]``."""
        left = "(" if (self.lo is None or self.lo_open) else "["
        right = ")" if self.hi is None else "]"
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        return f"{left}{lo}, {hi}{right}"

    def in_range(self, value: float) -> bool:
        """Whether ``value`` lies in [lo, hi] (or (lo, hi])."""
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            return False
        return self.hi is None or value <= self.hi


def _field_and_hint(name: str, settings_type: type, field: str) -> tuple[Any, Any]:
    if not dataclasses.is_dataclass(settings_type):
        raise ParamSpecError(f"{name}: {settings_type!r} is not a dataclass")
    fields = {f.name: f for f in dataclasses.fields(settings_type)}
    if field not in fields:
        raise ParamSpecError(f"{name}: {settings_type.__name__} has no field {field!r}")
    return fields[field], typing.get_type_hints(settings_type)[field]


@dataclass(frozen=True)
class ParamRef:
    """A parameter's name and the settings field it maps to; :func:`specs_for` adds the rest."""

    name: str
    section: str
    field: str
    index: int | None = None
    label: str = ""


_XYZUR = ("x", "y", "yaw", "u", "r")

DEFAULT_REFS: tuple[ParamRef, ...] = (
    *(ParamRef(f"MPC_Q_{s.upper()}", "mpc", "q_weights", i, s) for i, s in enumerate(_XYZUR)),
    ParamRef("MPC_R_FU", "mpc", "r_weights", 0, "F_u"),
    ParamRef("MPC_R_FR", "mpc", "r_weights", 1, "F_r"),
    ParamRef("MPC_RHO", "mpc", "slack_weight"),
    ParamRef("MPC_RHO_LIN", "mpc", "slack_linear_weight"),
    ParamRef("MPC_NP", "mpc", "prediction_horizon"),
    ParamRef("MPC_NC", "mpc", "control_horizon"),
    ParamRef("MPC_FU_MIN", "mpc", "tau_min", 0, "F_u"),
    ParamRef("MPC_FU_MAX", "mpc", "tau_max", 0, "F_u"),
    ParamRef("MPC_FR_MIN", "mpc", "tau_min", 1, "F_r"),
    ParamRef("MPC_FR_MAX", "mpc", "tau_max", 1, "F_r"),
    ParamRef("MPC_DFU_MIN", "mpc", "dtau_min", 0, "F_u"),
    ParamRef("MPC_DFU_MAX", "mpc", "dtau_max", 0, "F_u"),
    ParamRef("MPC_DFR_MIN", "mpc", "dtau_min", 1, "F_r"),
    ParamRef("MPC_DFR_MAX", "mpc", "dtau_max", 1, "F_r"),
    ParamRef("MPC_U_MIN", "mpc", "surge_min_m_s"),
    ParamRef("MPC_U_MAX", "mpc", "surge_max_m_s"),
    ParamRef("MPC_R_MAX", "mpc", "yaw_rate_max_rad_s"),
    ParamRef("MPC_EPS_ABS", "mpc", "eps_abs"),
    ParamRef("MPC_EPS_REL", "mpc", "eps_rel"),
    ParamRef("MPC_MAX_ITER", "mpc", "max_iter"),
    ParamRef("MPC_POLISH", "mpc", "polishing"),
    ParamRef("MPC_SOLVER", "mpc", "solver"),
    ParamRef("MPC_LIN", "mpc", "linearisation"),
    ParamRef("MPC_OUTPUT", "mpc", "output"),
    ParamRef("ADPT_ENABLE", "adaptive", "enabled"),
    ParamRef("ADPT_LAW", "adaptive", "law"),
    *(ParamRef(f"ADPT_K_{s.upper()}", "adaptive", "gain", i, s) for i, s in enumerate(_XYZUR)),
    *(
        ParamRef(f"ADPT_S_{s.upper()}", "adaptive", "amplification", i, s)
        for i, s in enumerate(_XYZUR)
    ),
    *(
        ParamRef(f"ADPT_M_{s.upper()}", "adaptive", "max_multiple", i, s)
        for i, s in enumerate(_XYZUR)
    ),
    ParamRef("ADPT_OFFSET", "adaptive", "offset"),
    ParamRef("ADPT_SIGNED", "adaptive", "signed"),
    ParamRef("ADPT_POS_ERR", "adaptive", "position_error"),
    ParamRef("EKF_ACC_NSE_U", "ekf", "surge_accel_noise_m_s2_rthz"),
    ParamRef("EKF_ACC_NSE_R", "ekf", "yaw_accel_noise_rad_s2_rthz"),
    ParamRef("EKF_POS_NSE", "ekf", "position_noise_m_s_rthz"),
    ParamRef("EKF_GBIAS_RW", "ekf", "gyro_bias_random_walk_rad_s_rths"),
    ParamRef("EKF_CUR_RW", "ekf", "current_random_walk_m_s_rths"),
    ParamRef("EKF_POS_SD", "ekf", "position_sigma_m"),
    ParamRef("EKF_YAW_SD", "ekf", "yaw_sigma_rad"),
    ParamRef("EKF_GYR_SD", "ekf", "gyro_sigma_rad_s"),
    ParamRef("EKF_GATE_PROB", "ekf", "gate_probability"),
    ParamRef("EKF_CONV_POS_SD", "ekf", "converged_position_sigma_m"),
    ParamRef("EKF_CONV_FIX_R", "ekf", "converged_fix_ratio"),
    ParamRef("EKF_CONV_YAW_SD", "ekf", "converged_yaw_sigma_rad"),
)
"""Names of the MPC, adaptive-Q and EKF parameters (failsafe ones are added by the caller)."""

DEFAULT_SECTIONS: Mapping[str, type] = {
    "mpc": MpcSettings,
    "adaptive": AdaptiveSettings,
    "ekf": EkfSettings,
}
"""Settings type of each section that :data:`DEFAULT_SPECS` covers."""


def specs_for(
    sections: Mapping[str, type], refs: Iterable[ParamRef] = DEFAULT_REFS
) -> tuple[ParamSpec, ...]:
    """Specs of those ``refs`` whose section is in ``sections`` (section -> settings type).

    E.g. ``specs_for({"failsafe": FailsafeSettings}, [ParamRef("FS_GCS_TMO_S",
    "failsafe", "gcs_timeout_s")])``.
    """
    return tuple(
        ParamSpec.of(r.name, sections[r.section], r.section, r.field, r.index, r.label)
        for r in refs
        if r.section in sections
    )


DEFAULT_SPECS: tuple[ParamSpec, ...] = specs_for(DEFAULT_SECTIONS)
"""The MPC (MPC_*), adaptive-Q (ADPT_*) and EKF noise/gate (EKF_*) parameters."""


@dataclass(frozen=True)
class SetResult:
    """Outcome of :meth:`ParamStore.set`."""

    accepted: bool
    name: str
    value: float
    """The value now in force as a MAVLink param value: the new one, or the old one when
    rejected (NaN for an unknown name)."""
    message: str
    """Why it was rejected, naming the parameter (<= 50 characters, fits a STATUSTEXT);
    empty when accepted."""
    detail: str = ""
    """The full reason when ``message`` had to be shortened (for the log)."""


def _short(text: str) -> str:
    if len(text) <= STATUSTEXT_MAX_LEN:
        return text
    return text[: STATUSTEXT_MAX_LEN - 2] + ".."


Listener = Callable[[str, Any], None]


class ParamStore:
    """The settings in force, read and written by MAVLink parameter name or index.

    ``settings`` maps each section to its frozen dataclass instance: the baseline
    ("default") values, normally from the TOML config. ``specs`` lists the parameters;
    their order is the protocol's param_index. With ``persist_path``, every accepted
    set rewrites that file with all values that differ from the baseline, and the
    constructor applies the values found there (problems land in :attr:`load_warnings`;
    the file itself is only rewritten by the next accepted set). Not thread-safe: use it
    from the one loop that handles the GCS link.
    """

    def __init__(
        self,
        settings: Mapping[str, Any],
        specs: Sequence[ParamSpec] = DEFAULT_SPECS,
        persist_path: Path | None = None,
    ) -> None:
        for section, obj in settings.items():
            if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
                raise ParamSpecError(f"section {section!r}: want a dataclass instance")
        self._baseline: dict[str, Any] = dict(settings)
        self._current: dict[str, Any] = dict(settings)
        self._specs: tuple[ParamSpec, ...] = tuple(specs)
        self._index: dict[str, int] = {}
        for i, spec in enumerate(self._specs):
            if spec.name in self._index:
                raise ParamSpecError(f"duplicate parameter name {spec.name}")
            self._check_spec(spec)
            self._index[spec.name] = i
        self._listeners: list[Listener] = []
        self._path = persist_path
        self.load_warnings: list[str] = []
        """What was skipped when loading the persistence file (empty when all applied)."""
        if persist_path is not None:
            self._load(persist_path)

    def _check_spec(self, spec: ParamSpec) -> None:
        if spec.section not in self._baseline:
            raise ParamSpecError(f"{spec.name}: no settings section {spec.section!r}")
        want = ParamSpec.of(
            spec.name, type(self._baseline[spec.section]), spec.section, spec.field, spec.index
        )
        got = (spec.kind, spec.lo, spec.hi, spec.lo_open, spec.choices)
        if got != (want.kind, want.lo, want.hi, want.lo_open, want.choices):
            raise ParamSpecError(f"{spec.name}: kind or range differs from the field's param()")
        if spec.index is not None and spec.index >= len(
            getattr(self._baseline[spec.section], spec.field)
        ):
            raise ParamSpecError(f"{spec.name}: index {spec.index} beyond {spec.field}")

    # -- reading -------------------------------------------------------------------

    def names(self) -> list[str]:
        """All parameter names; a name's position is its param_index."""
        return [s.name for s in self._specs]

    def __len__(self) -> int:
        """param_count."""
        return len(self._specs)

    def __contains__(self, name: object) -> bool:
        return name in self._index

    @property
    def specs(self) -> tuple[ParamSpec, ...]:
        """The specs in param_index order."""
        return self._specs

    def spec(self, name: str) -> ParamSpec:
        """The spec of ``name``; :class:`UnknownParamError` if there is none."""
        return self._specs[self.index(name)]

    def index(self, name: str) -> int:
        """param_index of ``name``; :class:`UnknownParamError` if there is none."""
        try:
            return self._index[name]
        except KeyError:
            raise UnknownParamError(f"unknown parameter {name!r}") from None

    def get(self, name: str) -> float:
        """The value of ``name`` as a MAVLink param value (a float32; ints by value)."""
        spec = self.spec(name)
        return self._as_param(spec, self._field_value(self._current, spec))

    def get_by_index(self, i: int) -> tuple[str, float, int]:
        """(name, value, MAV_PARAM_TYPE) of param_index ``i``."""
        if not 0 <= i < len(self._specs):
            raise UnknownParamError(f"no parameter at index {i} of {len(self._specs)}")
        spec = self._specs[i]
        return spec.name, self.get(spec.name), spec.mav_param_type

    def default(self, name: str) -> float:
        """The baseline value of ``name`` as a MAVLink param value."""
        spec = self.spec(name)
        return self._as_param(spec, self._field_value(self._baseline, spec))

    def settings(self, section: str) -> Any:
        """The frozen settings dataclass of ``section`` now in force."""
        return self._current[section]

    def settings_as(self, section: str, cls: type[T]) -> T:
        """:meth:`settings` checked to be a ``cls`` (for typed callers)."""
        obj = self._current[section]
        if not isinstance(obj, cls):
            raise TypeError(f"section {section!r} holds {type(obj).__name__}, not {cls.__name__}")
        return obj

    def on_change(self, callback: Listener) -> None:
        """Call ``callback(section, new_settings)`` after each accepted set that changes a value.

        A set that leaves the value as it was is accepted without calling listeners.
        An exception from a listener propagates out of :meth:`set`, after the value has
        been committed and saved.
        """
        self._listeners.append(callback)

    # -- writing -------------------------------------------------------------------

    def set(self, name: str, value: float) -> SetResult:
        """Validate and apply ``value``; on any rejection nothing changes.

        Rejected: unknown names, NaN/inf, values out of range, non-integers for int
        params, anything but 0/1 for bool, combinations the settings dataclass refuses
        (:class:`SettingError`), and a failure to write the persistence file.
        """
        if name not in self._index:
            return SetResult(False, name, math.nan, _short(f"{name[:16]}: unknown parameter"))
        spec = self.spec(name)
        old = self.get(name)
        try:
            raw = self._validate(spec, value)
        except _RejectedError as err:
            return SetResult(False, name, old, _short(err.problem), err.problem)
        section = spec.section
        try:
            new_settings = self._replaced(self._current[section], spec, raw)
        except SettingError as err:
            problem = f"{name}={_fmt(value)}: {err.problem}"
            return SetResult(False, name, old, _short(problem), problem)
        changed = new_settings != self._current[section]
        candidate = {**self._current, section: new_settings}
        if self._path is not None:
            try:
                self._save(self._path, candidate)
            except OSError as err:
                problem = f"{name}: not saved: {err.strerror or err}"
                return SetResult(False, name, old, _short(problem), f"{name}: not saved: {err}")
        self._current = candidate
        if changed:
            for listener in list(self._listeners):
                listener(section, new_settings)
        return SetResult(True, name, self.get(name), "")

    # -- internals -----------------------------------------------------------------

    @staticmethod
    def _field_value(source: Mapping[str, Any], spec: ParamSpec) -> Any:
        value = getattr(source[spec.section], spec.field)
        return value if spec.index is None else value[spec.index]

    @staticmethod
    def _as_param(spec: ParamSpec, raw: Any) -> float:
        if spec.kind == "float":
            return as_float32(float(raw))
        if spec.kind == "enum":
            return float(spec.choices.index(raw))
        return float(int(raw))

    def _validate(self, spec: ParamSpec, value: object) -> Any:
        """The settings value that ``value`` stands for; :class:`_RejectedError` if unacceptable."""
        name, rng = spec.name, spec.range_text
        if isinstance(value, bool):
            value = float(value)
        if not isinstance(value, (int, float)):
            raise _RejectedError(f"{name}: {value!r} is not a number")
        if isinstance(value, int) and abs(value) > _FLOAT_MAX_INT:  # float() would raise
            raise _RejectedError(f"{name}: an integer of {value.bit_length()} bits not in {rng}")
        if not math.isfinite(value):
            raise _RejectedError(f"{name}: {_fmt(value)} not in {rng}")
        if spec.kind == "float":
            raw = self._snap(spec, float(value))
            if not math.isfinite(raw) or not spec.in_range(raw):
                raise _RejectedError(f"{name}: {_fmt(value)} not in {rng}")
            return raw
        if value != math.floor(value):
            want = "0 or 1" if spec.kind == "bool" else f"an integer in {rng}"
            raise _RejectedError(f"{name}: {_fmt(value)} not {want}")
        whole = int(value)
        if spec.kind == "bool":
            if whole not in (0, 1):
                raise _RejectedError(f"{name}: {whole} not 0 or 1")
            return bool(whole)
        if not spec.in_range(whole):
            raise _RejectedError(f"{name}: {whole} not in {rng}")
        return spec.choices[whole] if spec.kind == "enum" else whole

    def _snap(self, spec: ParamSpec, value: float) -> float:
        """The float32 of ``value``, or the exact baseline/bound with the same float32."""
        v32 = as_float32(value)
        exact = [float(self._field_value(self._baseline, spec))]
        exact += [b for b in (spec.lo, spec.hi) if b is not None]
        for candidate in exact:
            if as_float32(candidate) == v32:
                return float(candidate)
        return v32

    @staticmethod
    def _replaced(obj: Any, spec: ParamSpec, raw: Any) -> Any:
        """``obj`` with the spec's field (element) set to ``raw``; may raise SettingError."""
        if spec.index is None:
            return dataclasses.replace(obj, **{spec.field: raw})
        items = list(getattr(obj, spec.field))
        items[spec.index] = raw
        return dataclasses.replace(obj, **{spec.field: tuple(items)})

    def _non_defaults(self, current: Mapping[str, Any]) -> dict[str, float | int]:
        """Name -> value of every parameter that differs from the baseline (for the file)."""
        out: dict[str, float | int] = {}
        for spec in self._specs:
            now = self._field_value(current, spec)
            if now != self._field_value(self._baseline, spec):
                out[spec.name] = (
                    float(now) if spec.kind == "float" else int(self._as_param(spec, now))
                )
        return out

    def _save(self, path: Path, current: Mapping[str, Any]) -> None:
        """Write the non-default values atomically: temp file, fsync, replace, fsync dir."""
        text = json.dumps(
            {"version": PERSIST_VERSION, "params": self._non_defaults(current)},
            indent=1,
            sort_keys=True,
        )
        write_text_atomic(path, text + "\n")

    def _load(self, path: Path) -> None:
        """Apply the stored values; never raises for a bad file, only warns.

        A file that cannot be read or decoded (whatever its bytes; too large, a directory
        in its place) or is not a version-1 table is set aside as ``<name>.corrupt`` and
        the defaults stay; a value the parameter does not accept is skipped.
        """
        remove_stale_temps(path)  # left by a kill -9 mid-save
        try:
            data = read_state_bytes(path, PARAMS_FILE_MAX_BYTES)
            if data is None:  # no file: nothing set yet
                return
            params: dict[str, Any] | str = _parse(decode_state_json(data))
        except DamagedStateError as err:
            params = _damage(err)
        if isinstance(params, str):
            kept = set_aside(path)
            self.load_warnings.append(f"{path}: {params}; using defaults, {kept}")
            return
        pending: dict[str, list[tuple[ParamSpec, Any]]] = {}
        for name, value in params.items():
            if name not in self._index:
                self.load_warnings.append(f"{path}: {name}: unknown parameter, skipped")
                continue
            spec = self.spec(name)
            try:
                raw = self._validate(spec, value)
            except _RejectedError as err:
                self.load_warnings.append(f"{path}: skipped {err.problem}")
                continue
            pending.setdefault(spec.section, []).append((spec, raw))
        for section, items in pending.items():
            self._current[section] = self._apply_all(path, self._current[section], items)

    def _apply_all(self, path: Path, obj: Any, items: list[tuple[ParamSpec, Any]]) -> Any:
        """Apply ``items`` together; if the dataclass refuses, one at a time until stuck.

        Together first, so a stored combination that is only valid as a whole (Np = 5
        with Nc = 3 over a baseline Nc = 8) loads regardless of order.
        """
        changes: dict[str, Any] = {}
        for spec, raw in items:
            if spec.index is None:
                changes[spec.field] = raw
            else:
                elems = list(changes.get(spec.field, getattr(obj, spec.field)))
                elems[spec.index] = raw
                changes[spec.field] = tuple(elems)
        try:
            return dataclasses.replace(obj, **changes)
        except SettingError:
            pass
        left = list(items)
        progress = True
        while left and progress:
            progress = False
            for item in list(left):
                try:
                    obj = self._replaced(obj, *item)
                except SettingError:
                    continue
                left.remove(item)
                progress = True
        for spec, raw in left:
            try:
                self._replaced(obj, spec, raw)
            except SettingError as err:
                self.load_warnings.append(f"{path}: skipped {spec.name}={raw!r}: {err.problem}")
        return obj


def _damage(err: DamagedStateError) -> str:
    """What is wrong with a persistence file that could not be read or decoded."""
    if err.stage == "read":
        return err.reason  # unreadable (...), too large (...)
    if isinstance(err.decode_error, (UnicodeDecodeError, json.JSONDecodeError)):
        return f"corrupt ({type(err.decode_error).__name__})"
    return f"corrupt ({err.reason})"


def _parse(doc: object) -> dict[str, Any] | str:
    """The "params" table of a decoded persistence file, or what is wrong with the file."""
    if not isinstance(doc, dict) or not isinstance(doc.get("params"), dict):
        return "corrupt (no params table)"
    if doc.get("version") != PERSIST_VERSION:
        return f"unsupported version {doc.get('version')!r}"
    params: dict[str, Any] = doc["params"]
    return params
