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


def test_readme_field_reference_is_the_generated_one():
    from wmr_mj.scenario import reference_table

    text = (ROOT / "README.md").read_text()
    block = text.split("<!-- schema:begin -->", 1)[1].split("<!-- schema:end -->", 1)[0]
    assert block.strip() == reference_table().strip(), "run `wmr-mj schema` and paste it into the README"


def test_readme_example_prints_what_it_claims():
    """The IRL example of the README runs and learns P within 2% of the ARE solution."""
    import contextlib
    import io

    text = (ROOT / "README.md").read_text()
    code = text.split("Learning the optimal controller of a textbook linear system:", 1)[1]
    code = code.split("```python\n", 1)[1].split("```", 1)[0]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README example", "exec"), {})
    assert out.getvalue().split() == ("[[1.9712 1.1768] [1.1768 1.0897]] "
                                      "[[1.9674 1.1806] [1.1806 1.0883]]").split()
