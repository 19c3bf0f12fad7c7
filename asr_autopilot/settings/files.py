"""Reading a settings file: TOML in, every failure a ConfigError naming the file, and the
check that a table holds only the keys it may."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from asr_autopilot.errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised only on Python 3.10
    import tomli as tomllib


def read_toml(path: Path) -> dict[str, Any]:
    """The TOML document at ``path``; any failure is a ConfigError naming the file."""
    try:
        with path.open("rb") as fh:
            doc: dict[str, Any] = tomllib.load(fh)
            return doc
    except FileNotFoundError:
        raise ConfigError(str(path), "-", "file not found") from None
    except OSError as err:  # a folder, no permission, ...
        raise ConfigError(str(path), "-", f"cannot be read: {err.strerror or err}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(str(path), "-", f"not valid TOML: {err}") from None


def check_keys(table: Mapping[str, Any], allowed: set[str], file: str, prefix: str = "") -> None:
    """Refuse a key of ``table`` outside ``allowed``, naming the file and the key."""
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            file, prefix + unknown[0], "unknown key; known keys are " + ", ".join(sorted(allowed))
        )
