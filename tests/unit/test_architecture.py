"""The package map of DESIGN.md, checked on the imports of every module.

Pure packages (control, estimation, guidance, mission, safety) import no I/O layer, no
clock, no settings loader and no MAVLink or Rerun library, and guidance not even the wire
items or the MAVLink numbers (it flies typed commands). The folders stand on floors and
an import between folders only runs down a floor. sitl/ shares with the autopilot only
the vehicle floor, part of the I/O layer, the file loaders and the leaves, counted over
everything its imports import in turn. Only io/ imports pymavlink or rerun; no module
imports itself round a cycle; node/ holds wiring, no class over 300 lines.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = ROOT / "asr_autopilot"
PURE = ("control", "estimation", "guidance", "mission", "safety")
#: What a pure package may not import (module prefixes).
NOT_IN_PURE = (
    "asr_autopilot.io",
    "asr_autopilot.node",
    "asr_autopilot.cli",
    "asr_autopilot.gcs",
    "asr_autopilot.sim",
    "asr_autopilot.sweep",
    "asr_autopilot.settings",
    "pymavlink",
    "rerun",
    "socket",
    "time",
    "serial",
    "subprocess",
)
#: The tiny shared leaves at the top of the package: anyone may import them.
LEAVES = (
    "asr_autopilot.errors",
    "asr_autopilot.angles",
    "asr_autopilot.geodesy",
    "asr_autopilot.mavlink_numbers",
    "asr_autopilot.version",
    "asr_autopilot.exits",
    "asr_autopilot.schema",
)
#: The floors of the package's folders, lowest first. A module imports a module of
#: another folder only on a lower floor; folders on one floor never import each other
#: (control and estimation meet only in vehicle/).
FLOORS: tuple[tuple[str, ...], ...] = (
    ("vehicle",),
    ("control", "estimation", "mission", "safety"),
    ("guidance",),
    ("io",),
    ("settings",),
    ("node", "gcs"),
    ("sim",),
    ("sweep",),
    ("cli",),
)
#: What sitl/ may load of asr_autopilot besides the leaves, directly or through what
#: its imports import: the vehicle, the I/O it speaks and the loaders of its files.
SITL_CLOSURE_ALLOWED = (
    "asr_autopilot",  # the package's own __init__, loaded for any submodule
    "asr_autopilot.vehicle",
    "asr_autopilot.io",
    "asr_autopilot.settings",  # its __init__ only; the loaders are named below
    "asr_autopilot.settings.locate",
    "asr_autopilot.settings.files",
    "asr_autopilot.settings.vehicle_file",
    "asr_autopilot.settings.sensor_profile",
)
NODE_CLASS_MAX_LINES = 300


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """Absolute names of every module ``path`` imports (relative imports resolved)."""
    names: set[str] = set()
    package = module_name(path).rsplit(".", 0 if path.name == "__init__.py" else 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - node.level + 1]
                base = ".".join([*anchor, base] if base else anchor)
            names.add(base)
            # ``from asr_autopilot.io import telemetry`` imports a module too.
            names.update(f"{base}.{alias.name}" for alias in node.names)
    return names


def sources(*folders: str) -> Iterator[Path]:
    for folder in folders:
        yield from sorted((ROOT / folder).rglob("*.py"))


def within(name: str, prefixes: tuple[str, ...]) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def project_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sources("asr_autopilot", "sitl")}


@pytest.mark.parametrize("package", PURE)
def test_pure_packages_import_no_io_clock_or_mavlink(package: str) -> None:
    for path in sources(f"asr_autopilot/{package}"):
        bad = sorted(n for n in imports_of(path) if within(n, NOT_IN_PURE))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def loaded_by(name: str, modules: dict[str, Path]) -> set[str]:
    """The project modules importing ``name`` loads: its imports, theirs, and so on,
    with every package's ``__init__`` on the way."""
    seen: set[str] = set()
    todo = [name]
    while todo:
        current = todo.pop()
        if current in seen:
            continue
        seen.add(current)
        for dep in imports_of(modules[current]):
            parts = dep.split(".")
            todo.extend(
                ".".join(parts[:i])
                for i in range(1, len(parts) + 1)
                if ".".join(parts[:i]) in modules
            )
    return seen - {name}


def test_the_sitl_loads_only_the_vehicle_the_io_the_file_loaders_and_leaves() -> None:
    modules = project_modules()
    for name in sorted(n for n in modules if n.startswith("sitl")):
        used = {n for n in loaded_by(name, modules) if not n.startswith("sitl")}
        # an exact name for the package __init__s, a prefix for the folders they open
        bad = sorted(
            n
            for n in used
            if not within(n, LEAVES)
            and n not in SITL_CLOSURE_ALLOWED
            and not within(n, ("asr_autopilot.vehicle", "asr_autopilot.io"))
        )
        assert not bad, f"{name} loads {bad}"


def test_the_sitl_closure_rule_catches_a_controller_import() -> None:
    """The rule above counts what imports import: io/'s telemetry module imports the
    estimator's types, so a SITL that loaded it would be refused."""
    modules = project_modules()
    assert "asr_autopilot.io.telemetry" in modules
    loaded = loaded_by("asr_autopilot.io.telemetry", modules)
    assert any(within(n, ("asr_autopilot.estimation",)) for n in loaded), loaded


def folder_of(name: str) -> str | None:
    """The folder of asr_autopilot a module stands in; None for a top-level leaf."""
    parts = name.split(".")
    if parts[0] != "asr_autopilot" or len(parts) < 3:
        return None
    return parts[1]


def floor_of(folder: str) -> int:
    for floor, folders in enumerate(FLOORS):
        if folder in folders:
            return floor
    raise AssertionError(f"asr_autopilot/{folder}/ stands on no floor: add it to FLOORS")


def test_every_folder_stands_on_a_floor() -> None:
    folders = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    listed = sorted(f for floor in FLOORS for f in floor)
    assert folders == listed, (folders, listed)


def test_no_import_runs_up_a_floor_or_across_one() -> None:
    modules = project_modules()
    bad: list[str] = []
    for name, path in sorted(modules.items()):
        mine = folder_of(name)
        if mine is None:
            continue
        for dep in sorted(imports_of(path)):
            theirs = folder_of(dep)
            if theirs is None or theirs == mine or dep not in modules:
                continue
            if floor_of(theirs) >= floor_of(mine):
                bad.append(f"{name} ({mine}, floor {floor_of(mine)}) -> {dep} ({theirs})")
    assert not bad, "\n".join(bad)


def test_the_autopilot_never_imports_sitl() -> None:
    for path in sources("asr_autopilot"):
        assert not any(n.split(".")[0] == "sitl" for n in imports_of(path)), path


@pytest.mark.parametrize("library", ["pymavlink", "rerun"])
def test_only_the_io_package_imports_pymavlink_and_rerun(library: str) -> None:
    for path in sources("asr_autopilot", "sitl"):
        uses = any(within(n, (library,)) for n in imports_of(path))
        in_io = path.is_relative_to(PACKAGE / "io")
        assert in_io or not uses, f"{path.relative_to(ROOT)} imports {library}"


def test_only_the_recording_modules_import_rerun_within_io() -> None:
    users = sorted(
        path.name
        for path in sources("asr_autopilot", "sitl")
        if any(within(n, ("rerun",)) for n in imports_of(path))
    )
    # the recording, its views and its file; the node imports only the first, and only
    # when a recording is asked for
    assert users == ["recording.py", "rerun_views.py", "rrd_file.py"], users


def test_no_import_cycles_between_project_modules() -> None:
    modules = project_modules()
    graph = {
        name: {n for n in imports_of(path) if n in modules and n != name}
        for name, path in modules.items()
    }
    # A package's __init__ imported for a submodule is not an edge back to it.
    for name, deps in graph.items():
        graph[name] = {d for d in deps if not name.startswith(d + ".")}
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(name: str) -> None:
        state[name] = 1
        stack.append(name)
        for dep in sorted(graph[name]):
            if state.get(dep) == 1:
                cycle = [*stack[stack.index(dep) :], dep]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if dep not in state:
                visit(dep)
        stack.pop()
        state[name] = 2

    for name in sorted(graph):
        if name not in state:
            visit(name)


def test_the_top_of_the_package_holds_only_the_shared_leaves() -> None:
    loose = sorted(
        f"asr_autopilot.{p.stem}" for p in PACKAGE.glob("*.py") if p.name != "__init__.py"
    )
    assert loose == sorted(LEAVES), loose
    for name in LEAVES:
        path = PACKAGE / (name.rsplit(".", 1)[1] + ".py")
        used = {
            n for n in imports_of(path) if n.startswith("asr_autopilot") and not within(n, LEAVES)
        }
        assert not used, f"a leaf imports only other leaves: {name} imports {used}"


def test_no_class_in_node_is_over_300_lines() -> None:
    for path in sources("asr_autopilot/node"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef):
                assert node.end_lineno is not None
                lines = node.end_lineno - node.lineno + 1
                assert lines <= NODE_CLASS_MAX_LINES, f"{path.name}: {node.name} is {lines} lines"


#: What guidance may not import: it flies typed commands, never MAVLink's wire form.
NOT_IN_GUIDANCE = ("asr_autopilot.mission.items", "asr_autopilot.mavlink_numbers")


def test_guidance_reads_no_wire_items_or_mavlink_numbers() -> None:
    for path in sources("asr_autopilot/guidance"):
        bad = sorted(n for n in imports_of(path) if within(n, NOT_IN_GUIDANCE))
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"
