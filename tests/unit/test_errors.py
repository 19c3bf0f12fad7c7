"""One exception hierarchy: every error the project defines derives from AsrError, and
project code raises no bare ValueError or RuntimeError for a domain error."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from asr_autopilot.errors import AsrError, ConfigError, FormatError, UsageError

ROOT = Path(__file__).resolve().parents[2]
#: Built-in exceptions that say "the caller's value is wrong" or "something failed":
#: project code raises its own subclass of AsrError (which may also derive from these).
BARE = {"ValueError", "RuntimeError", "Exception"}


def project_sources() -> list[Path]:
    return sorted(p for d in ("asr_autopilot", "sitl", "tools") for p in (ROOT / d).rglob("*.py"))


def _name(node: ast.expr) -> str:
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Attribute):
        return node.attr
    return node.id if isinstance(node, ast.Name) else ""


def test_no_bare_value_or_runtime_error_is_raised() -> None:
    found = []
    for path in project_sources():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Raise) and node.exc is not None and _name(node.exc) in BARE:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not found, f"raise an AsrError subclass instead: {found}"


def test_every_exception_class_derives_from_asr_error() -> None:
    classes: dict[str, tuple[str, list[str]]] = {}
    for path in project_sources():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef):
                bases = [_name(b) for b in node.bases]
                classes[node.name] = (f"{path.relative_to(ROOT)}:{node.lineno}", bases)

    def is_exception(name: str, seen: frozenset[str] = frozenset()) -> bool:
        if name in seen:
            return False
        if name in classes:
            return any(is_exception(b, seen | {name}) for b in classes[name][1])
        return name.endswith(("Error", "Exception")) or name == "BaseException"

    def from_asr(name: str) -> bool:
        if name == "AsrError":
            return True
        return name in classes and any(from_asr(b) for b in classes[name][1])

    bad = [
        f"{where} {name}"
        for name, (where, _) in classes.items()
        if name != "AsrError" and is_exception(name) and not from_asr(name)
    ]
    assert not bad, bad


@pytest.mark.parametrize("cls", [ConfigError, UsageError, FormatError])
def test_the_shared_errors_are_asr_errors_and_value_errors(cls: type[Exception]) -> None:
    assert issubclass(cls, AsrError) and issubclass(cls, ValueError)
