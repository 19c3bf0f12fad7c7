"""sitl/ shares only the vehicle description with the autopilot (DESIGN.md)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
#: What sitl/ may use of asr_autopilot: settings machinery, the vehicle description and
#: the MAVLink endpoint (I/O, not control).
ALLOWED = {
    "asr_autopilot.schema",
    "asr_autopilot.errors",
    "asr_autopilot.config",
    "asr_autopilot.pwm",
    "asr_autopilot.allocation",
    "asr_autopilot.mavlink_io",
    "asr_autopilot.signing",  # the link's signing key file: I/O
    "asr_autopilot.angles",
    "asr_autopilot.truth_file",  # the truth file format: I/O, shared with its readers
}


def imports_of(path: Path) -> set[str]:
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_sitl_never_imports_controller_estimator_or_guidance() -> None:
    for path in sorted((ROOT / "sitl").glob("*.py")):
        used = {n for n in imports_of(path) if n.startswith("asr_autopilot")}
        assert used <= ALLOWED, f"{path.name} imports {sorted(used - ALLOWED)}"


def test_the_autopilot_never_imports_sitl() -> None:
    for path in sorted((ROOT / "asr_autopilot").rglob("*.py")):
        assert not any(n.split(".")[0] == "sitl" for n in imports_of(path)), path


def test_only_the_mavlink_io_module_imports_pymavlink() -> None:
    for path in sorted([*(ROOT / "sitl").glob("*.py"), *(ROOT / "asr_autopilot").rglob("*.py")]):
        uses = any(n.startswith("pymavlink") for n in imports_of(path))
        assert uses == (path.name == "mavlink_io.py"), path
