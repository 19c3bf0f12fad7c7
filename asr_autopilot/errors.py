"""The project's exception hierarchy."""

from __future__ import annotations


class AsrError(Exception):
    """Base class of every error raised by asr-autopilot."""


class ConfigError(AsrError, ValueError):
    """A configuration file is missing, malformed, or holds a value out of range.

    The message always names the file, the key and, for values, the allowed range.
    """

    def __init__(self, file: str, key: str, problem: str) -> None:
        self.file = file
        self.key = key
        self.problem = problem
        super().__init__(f"{file}: {problem}" if key == "-" else f"{file}: {key}: {problem}")


class DimensionError(AsrError, ValueError):
    """An array argument has the wrong shape."""


class SettingError(AsrError, ValueError):
    """Settings that are each in range but inconsistent together.

    Raised by a settings dataclass's own checks; the config loader adds the file name
    and re-raises it as :class:`ConfigError`.
    """

    def __init__(self, key: str, problem: str) -> None:
        self.key = key
        self.problem = problem
        super().__init__(f"{key}: {problem}")


class UsageError(AsrError, ValueError):
    """A function or command called with an argument outside what it takes (a negative
    timeout, an unknown scenario name): the caller's mistake, said in one line."""


class FormatError(AsrError, ValueError):
    """Data not of its format: a number out of range for its MAVLink field, a state or
    truth file whose contents are not what was written."""
