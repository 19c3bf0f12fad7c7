#!/usr/bin/env python3
"""Print a pip constraints file pinning every dependency to the lowest version
pyproject.toml allows, for this Python (CI installs the unit layer's venv with it).

    python tools/scripts/lowest_constraints.py [--extra dev] > lowest.txt
    pip install -c lowest.txt -e '.[dev]'

Each requirement of ``[project].dependencies`` (and of the extras named) whose markers
hold here becomes ``name==floor``: the version of its ``>=`` or ``==`` clause. A
requirement without a floor is an error: a range nobody can install the bottom of is a
range nobody tested.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from packaging.requirements import Requirement

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[2]


def floors(requirements: list[str]) -> list[str]:
    """``name==floor`` for each requirement that applies to this interpreter."""
    out = []
    for text in requirements:
        req = Requirement(text)
        if req.marker is not None and not req.marker.evaluate():
            continue
        pins = [s.version for s in req.specifier if s.operator in (">=", "==", "~=")]
        if not pins:
            raise SystemExit(f"lowest_constraints: {text!r} has no floor (>=, == or ~=)")
        out.append(f"{req.name}=={max(pins, key=_version_key)}")
    return out


def _version_key(version: str) -> tuple[int, ...]:
    return tuple(int(p) for p in version.split(".") if p.isdigit())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--extra", action="append", default=[], help="also this extra's")
    args = parser.parse_args(argv)
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    requirements = list(project["dependencies"])
    for extra in args.extra:
        requirements += project["optional-dependencies"][extra]
    print("\n".join(floors(requirements)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
