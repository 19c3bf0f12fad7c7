"""One version: pyproject.toml's, read from the installed metadata everywhere."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import pytest

import asr_autopilot
from asr_autopilot.cli import autopilot, demo, figures, mission, sim
from asr_autopilot.io import telemetry
from asr_autopilot.mavlink_numbers import FirmwareVersionType
from asr_autopilot.version import DISTRIBUTION, UNKNOWN, __version__, flight_sw_version
from sitl import cli as sitl_cli

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]


def test_the_installed_version_is_pyprojects() -> None:
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert __version__ == declared, "reinstall (pip install -e .) after changing the version"


def test_the_package_attribute_is_the_same_version() -> None:
    assert asr_autopilot.__version__ == __version__


@pytest.mark.parametrize(
    ("version", "expected"),
    [
        ("0.5.0", (0, 5, 0, FirmwareVersionType.OFFICIAL)),
        ("1.2.3rc1", (1, 2, 3, FirmwareVersionType.RC)),
        ("1.2.3b2", (1, 2, 3, FirmwareVersionType.BETA)),
        ("1.2.3a1", (1, 2, 3, FirmwareVersionType.ALPHA)),
        ("1.2.3.dev4", (1, 2, 3, FirmwareVersionType.DEV)),
        ("2.1", (2, 1, 0, FirmwareVersionType.OFFICIAL)),
        ("1.2.3.4+local", (1, 2, 3, FirmwareVersionType.OFFICIAL)),
        ("300.1.1", (255, 1, 1, FirmwareVersionType.OFFICIAL)),
    ],
)
def test_flight_sw_version_packs_major_minor_patch_and_type(
    version: str, expected: tuple[int, int, int, int]
) -> None:
    major, minor, patch, kind = expected
    assert flight_sw_version(version) == (major << 24) | (minor << 16) | (patch << 8) | kind


def test_a_version_that_is_not_pep_440_reports_zero() -> None:
    assert flight_sw_version(UNKNOWN) == flight_sw_version("nonsense") == 0


def test_autopilot_version_reports_the_package_version() -> None:
    _, fields = telemetry.autopilot_version(uid=7)
    assert fields["flight_sw_version"] == flight_sw_version(__version__) != 0


@pytest.mark.parametrize(
    ("name", "main"),
    [
        ("asr-autopilot", autopilot.main),
        ("asr-demo", demo.main),
        ("asr-figures", figures.main),
        ("asr-mission", mission.main),
        ("asr-sim", sim.main),
        ("asr-sitl", sitl_cli.main),
    ],
)
def test_every_cli_prints_its_version(
    name: str, main: Callable[[list[str]], int], capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"{name} {__version__} ({DISTRIBUTION})"
