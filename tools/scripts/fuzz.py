"""The longer fuzz run: the CI fuzz tests with bigger budgets and more wire seeds.

    python tools/scripts/fuzz.py [--examples N] [--seeds K] [--first-seed S] [-- PYTEST ARGS]

``tests/stress/test_fuzz_handlers.py`` (hypothesis, in process) runs with
``ASR_FUZZ_EXAMPLES=N`` (the CI budgets are written for 100; 5000 runs 50 times as
many examples), then ``tests/stress/test_fuzz_wire.py`` (the real processes over UDP) once per
seed S .. S+K-1 with ``ASR_FUZZ_SEED`` and the same scale for its datagram count.
Exit status 0 when every run passed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _pytest(files: list[str], env: dict[str, str], extra: list[str]) -> int:
    cmd = [sys.executable, "-m", "pytest", *files, "-q", "-p", "no:cacheprovider", *extra]
    return subprocess.run(cmd, cwd=ROOT, env=env, check=False).returncode


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="fuzz.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--examples", type=int, default=5000, help="ASR_FUZZ_EXAMPLES (CI: 100)")
    p.add_argument("--seeds", type=int, default=5, help="wire fuzz runs, one seed each")
    p.add_argument("--first-seed", type=int, default=1, help="seed of the first wire run")
    p.add_argument("pytest_args", nargs="*", help="passed to pytest (after --)")
    args = p.parse_args(argv)
    env = {**os.environ, "ASR_FUZZ_EXAMPLES": str(args.examples)}
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    failed: list[str] = []
    start = time.monotonic()
    if _pytest(["tests/stress/test_fuzz_handlers.py"], env, args.pytest_args) != 0:
        failed.append("handlers")
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        wire_env = {**env, "ASR_FUZZ_SEED": str(seed)}
        if _pytest(["tests/stress/test_fuzz_wire.py", "-s"], wire_env, args.pytest_args) != 0:
            failed.append(f"wire seed {seed}")
    took = time.monotonic() - start
    print(
        f"fuzz: {args.examples} examples scale, {args.seeds} wire seeds, {took:.0f} s: "
        + ("all passed" if not failed else "FAILED: " + ", ".join(failed))
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
