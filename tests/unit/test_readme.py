"""The README's first two commands are the ones CI runs and a user types."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def readme_commands() -> list[str]:
    lines = (ROOT / "README.md").read_text().splitlines()
    block = lines.index("```sh")
    end = lines.index("```", block + 1)
    return [line for line in lines[block + 1 : end] if line and not line.startswith("#")]


def test_readme_starts_with_the_two_fresh_machine_commands() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert lines.index("```sh") < 6, "the commands must be at the top of the README"
    main_job, tests = readme_commands()[:2]
    assert "pip install" in main_job and main_job.rstrip().endswith("asr-demo")
    assert "pip install" in tests and "pytest" in tests


def test_ci_runs_the_readme_test_command_verbatim() -> None:
    ci = (ROOT / ".ci" / "run").read_text()
    tests = readme_commands()[1]
    assert tests in ci.splitlines(), f"want .ci/run to run the README's test command {tests!r}"
