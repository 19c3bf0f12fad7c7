"""Self-documenting, validated settings: frozen dataclasses filled from TOML tables.

Every setting is declared with :func:`param`, which records its unit, a one-line
meaning and its allowed range next to the declaration (the ArduPilot habit).
:func:`from_table` turns one TOML table into such a dataclass and raises
:class:`~asr_autopilot.errors.ConfigError` naming the file, the key and the allowed
range for an unknown key, a wrong type or a value out of range.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Mapping, Sequence
from typing import Any, TypeVar

from asr_autopilot.errors import ConfigError, SettingError

T = TypeVar("T")

_MISSING = dataclasses.MISSING


def param(
    default: Any = _MISSING,
    *,
    unit: str,
    doc: str,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    choices: Sequence[str] | None = None,
    length: int | None = None,
) -> Any:
    """Declare one setting of a settings dataclass.

    ``lo``/``hi`` are inclusive bounds (``lo_open`` makes the lower one strict);
    for tuple settings they bound every element and ``length`` fixes the count.
    """
    meta = {
        "unit": unit,
        "doc": doc,
        "lo": lo,
        "hi": hi,
        "lo_open": lo_open,
        "choices": tuple(choices) if choices is not None else None,
        "length": length,
    }
    if default is _MISSING:
        return dataclasses.field(metadata=meta)
    if isinstance(default, list):
        default = tuple(default)
    return dataclasses.field(default=default, metadata=meta)


def describe_range(meta: Mapping[str, Any]) -> str:
    """Human-readable allowed range of a setting, e.g. ``(0, 10] kg``."""
    if meta.get("choices"):
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    lo, hi = meta.get("lo"), meta.get("hi")
    left = "(" if (lo is None or meta.get("lo_open")) else "["
    right = ")" if hi is None else "]"
    lo_s = "-inf" if lo is None else _bound(lo)
    hi_s = "inf" if hi is None else _bound(hi)
    text = f"{left}{lo_s}, {hi_s}{right}"
    unit = meta.get("unit") or ""
    if unit and unit != "-":
        text += f" {unit}"
    if meta.get("length") is not None:
        text = f"{meta['length']} values, each in {text}"
    return text


def _bound(x: float) -> str:
    """A bound as a reader types it: integers in full, floats in their short form."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def is_number(value: Any) -> bool:
    """A finite int or float, and not a bool (TOML's true is no number)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_number(
    value: Any,
    file: str,
    key: str,
    *,
    lo: float | None = None,
    hi: float | None = None,
    lo_open: bool = False,
    unit: str = "-",
) -> float:
    """``value`` as a float when it is a finite number in the range, else a ConfigError
    naming ``file``, ``key`` and the allowed range: the check every setting gets, for a
    value read outside a settings dataclass."""
    meta = {"lo": lo, "hi": hi, "lo_open": lo_open, "unit": unit}
    return _check_number(value, False, file, key, meta)


def check_integer(
    value: Any, file: str, key: str, *, lo: int | None = None, hi: int | None = None
) -> int:
    """``value`` when it is an integer in [lo, hi], else a ConfigError as above."""
    meta = {"lo": lo, "hi": hi, "lo_open": False, "unit": "-"}
    return int(_check_number(value, True, file, key, meta))


def _describe(hint: Any, meta: Mapping[str, Any]) -> str:
    """What a setting of type ``hint`` accepts: its range, or the kind for text and flags."""
    if hint is bool:
        return "true or false"
    if hint is str and not meta.get("choices"):
        return "a string"
    return describe_range(meta)


def _check_number(
    value: Any, want_int: bool, file: str, key: str, meta: Mapping[str, Any]
) -> float:
    allowed = describe_range(meta)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        kind = "an integer" if want_int else "a number"
        raise ConfigError(file, key, f"want {kind} in {allowed}, got {value!r}")
    if want_int and not isinstance(value, int):
        raise ConfigError(file, key, f"want an integer in {allowed}, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(file, key, f"want a finite value in {allowed}, got {value!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    below = lo is not None and (value <= lo if meta.get("lo_open") else value < lo)
    above = hi is not None and value > hi
    if below or above:
        raise ConfigError(file, key, f"{value!r} is out of range; allowed {allowed}")
    return float(value)


def _convert(value: Any, hint: Any, file: str, key: str, meta: Mapping[str, Any]) -> Any:
    origin = typing.get_origin(hint)
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(file, key, f"want true or false, got {value!r}")
        return value
    if hint is int:
        return int(_check_number(value, True, file, key, meta))
    if hint is float:
        return _check_number(value, False, file, key, meta)
    if hint is str:
        if not isinstance(value, str):
            want = f"a string ({describe_range(meta)})" if meta.get("choices") else "a string"
            raise ConfigError(file, key, f"want {want}, got {value!r}")
        choices = meta.get("choices")
        if choices and value not in choices:
            raise ConfigError(file, key, f"{value!r} is not allowed; want {describe_range(meta)}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(file, key, f"want an array of {describe_range(meta)}, got {value!r}")
        length = meta.get("length")
        if length is not None and len(value) != length:
            raise ConfigError(
                file, key, f"want {length} values, got {len(value)}; allowed {describe_range(meta)}"
            )
        (elem_hint, *_rest) = typing.get_args(hint)
        return tuple(_convert(v, elem_hint, file, f"{key}[{i}]", meta) for i, v in enumerate(value))
    raise TypeError(f"unsupported settings type {hint!r} for {key}")  # a programming error


def from_table(cls: type[T], table: Mapping[str, Any], file: str, section: str) -> T:
    """Build settings dataclass ``cls`` from TOML ``table`` found at ``section`` of ``file``.

    Keys missing from the table take the declared default; a key without a default
    must be present.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(file, section, f"want a table, got {table!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    prefix = f"{section}." if section else ""
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise ConfigError(
            file,
            prefix + unknown[0],
            "unknown key; known keys are " + ", ".join(sorted(fields)),
        )
    kwargs: dict[str, Any] = {}
    for name, fld in fields.items():
        if not fld.init:
            continue
        if name in table:
            kwargs[name] = _convert(table[name], hints[name], file, prefix + name, fld.metadata)
        elif fld.default is _MISSING and fld.default_factory is _MISSING:
            raise ConfigError(
                file, prefix + name, f"missing; want {_describe(hints[name], fld.metadata)}"
            )
    try:
        return cls(**kwargs)
    except SettingError as err:
        raise ConfigError(file, prefix + err.key, err.problem) from err


def to_table(obj: Any) -> dict[str, Any]:
    """The settings dataclass ``obj`` as a plain dict (tuples as lists), for JSON and TOML."""
    out: dict[str, Any] = {}
    for fld in dataclasses.fields(obj):
        value = getattr(obj, fld.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out[fld.name] = to_table(value)
        elif isinstance(value, tuple):
            out[fld.name] = [to_table(v) if dataclasses.is_dataclass(v) else v for v in value]
        else:
            out[fld.name] = value
    return out
