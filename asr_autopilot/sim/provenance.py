"""Which code a measurement came from: the checked-out commit, for tables that say so."""

from __future__ import annotations

import subprocess
from pathlib import Path


def source_commit(root: Path) -> str:
    """The commit checked out at ``root``, with ``-dirty`` when tracked files have
    uncommitted changes; ``unknown`` outside a git checkout (an installed package)."""
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "--short=10", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("-dirty" if dirty else "")
