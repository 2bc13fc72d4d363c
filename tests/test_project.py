"""The project's own wiring: the CI script runs exactly what the README tells a user to run."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_test_command() -> str:
    text = (ROOT / "README.md").read_text()
    match = re.search(r"Install and run the tests.*?```sh\n(.+?)\n```", text, re.S)
    assert match, "README has no test command block after 'Install and run the tests'"
    return match.group(1).strip()


def test_ci_runs_the_readme_test_command():
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert readme_test_command() in ci_lines


def test_controllers_never_import_the_simulator():
    pattern = re.compile(r"^\s*(import|from)\s+(mujoco|wmr_mj)\b", re.M)
    offenders = [p.name for p in (ROOT / "controllers").rglob("*.py") if pattern.search(p.read_text())]
    assert offenders == []
