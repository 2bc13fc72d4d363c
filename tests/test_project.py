"""The project's own wiring: the CI script runs exactly what the README tells a user to run."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_test_command() -> str:
    text = (ROOT / "README.md").read_text()
    match = re.search(r"Install and run the tests.*?```sh\n(.+?)\n```", text, re.S)
    assert match, "README has no test command block after 'Install and run the tests'"
    return match.group(1).strip()


def readme_quickstart_command() -> str:
    text = (ROOT / "README.md").read_text()
    match = re.search(r"Install and run the main job.*?```sh\n(.+?)\n```", text, re.S)
    assert match, "README has no quickstart block after 'Install and run the main job'"
    return match.group(1).strip()


def test_ci_runs_the_readme_test_command():
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert readme_test_command() in ci_lines


def test_ci_runs_the_readme_quickstart():
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert readme_quickstart_command() in ci_lines


def test_controllers_never_import_the_simulator():
    """Importing every controllers module loads neither mujoco nor wmr_mj (whatever the import spelling)."""
    modules = sorted("controllers." + ".".join(p.relative_to(ROOT / "controllers").with_suffix("").parts)
                     for p in (ROOT / "controllers").rglob("*.py") if p.stem != "__init__")
    code = ("import importlib, sys\n"
            f"for name in {modules!r}: importlib.import_module(name)\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('mujoco', 'wmr_mj')))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "[]"


def test_scenario_reference_is_the_generated_one():
    from wmr_mj.scenario.definition import reference_table

    text = (ROOT / "docs" / "scenario_reference.md").read_text()
    block = text.split("<!-- schema:begin -->", 1)[1].split("<!-- schema:end -->", 1)[0]
    assert block.strip() == reference_table().strip(), "run `wmr-mj schema` and paste it into docs/scenario_reference.md"


def test_readme_stays_an_entry_point():
    """At most ~250 lines; every docs/ file it names exists; the paper is cited by title, not by a path."""
    text = (ROOT / "README.md").read_text()
    assert text.count("\n") <= 250
    for name in set(re.findall(r"docs/[\w/.-]+\.(?:md|png|py)", text)):
        assert (ROOT / name).is_file(), f"README names {name}, which does not exist"
    assert "shared/paper" not in text
    assert "Trajectory Tracking Control for\n> Wheeled Mobile Robot System" in text


def test_controllers_doc_example_prints_what_it_claims():
    """The IRL example of docs/controllers.md runs and learns P within 2% of the ARE solution."""
    import contextlib
    import io

    text = (ROOT / "docs" / "controllers.md").read_text()
    code = text.split("Learning the optimal controller of a textbook linear system:", 1)[1]
    code = code.split("```python\n", 1)[1].split("```", 1)[0]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README example", "exec"), {})
    assert out.getvalue().split() == ("[[1.9712 1.1768] [1.1768 1.0897]] "
                                      "[[1.9674 1.1806] [1.1806 1.0883]]").split()
