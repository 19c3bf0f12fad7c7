"""Loading a sensor profile (:class:`asr_autopilot.vehicle.sensors.SensorProfile`): what
the robot's I/O board streams and how noisy each sensor is.

``config/sensors/<name>.toml`` (shipped: ``pool``, a pool with an external positioning
system that works under water; ``gps``, open water with GPS only at the surface;
``ardusub-sitl``, what ArduPilot's own ArduSub SITL streams). The SITL simulates a
profile; the autopilot reads the same file (``sensors = "<name>"`` in its config) for
the noise its estimators assume, so both sides of a run describe one board.
"""

from __future__ import annotations

from pathlib import Path

from asr_autopilot.errors import ConfigError
from asr_autopilot.schema import from_table
from asr_autopilot.settings.files import read_toml
from asr_autopilot.settings.locate import find_config
from asr_autopilot.vehicle.sensors import SensorProfile

#: Sensor profiles shipped in ``config/sensors/``, by name.
SHIPPED_PROFILES = ("pool", "gps", "ardusub-sitl")


def _is_profile_name(name_or_path: str) -> bool:
    return not any(c in name_or_path for c in "/\\.")


def profile_path(name_or_path: str, beside: Path | None = None) -> Path:
    """Where profile ``name_or_path`` lives: a bare name is ``sensors/<name>.toml`` beside
    the referring file (``beside``), then in the search order of
    :mod:`asr_autopilot.settings.locate`; anything else a path (relative to ``beside``)."""
    if _is_profile_name(name_or_path):
        return find_config(f"sensors/{name_or_path}.toml", beside=beside)
    path = Path(name_or_path)
    return beside / path if beside is not None and not path.is_absolute() else path


def load_profile(
    name_or_path: str, beside: Path | None = None, referrer: tuple[str, str] | None = None
) -> SensorProfile:
    """Read and validate a sensor profile: a shipped name (:data:`SHIPPED_PROFILES`), a
    name found in the search order, or a path to a TOML file.

    ``referrer`` = (file, key) names where the name came from, for the error.
    """
    try:
        path = profile_path(name_or_path, beside)
    except ConfigError as err:  # a name found nowhere: say which names are shipped
        file, key = referrer if referrer is not None else (f"sensors/{name_or_path}.toml", "-")
        raise ConfigError(
            file,
            key,
            f"no sensor profile {name_or_path!r}; shipped: {', '.join(SHIPPED_PROFILES)} "
            f"({err.problem})",
        ) from None
    return from_table(SensorProfile, read_toml(path), str(path), "")
