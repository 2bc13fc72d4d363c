"""The shipped scenarios' expectations hold for starts a hair apart (slow: every scenario, both plants).

Sliding wheels make some runs chaotic: a last-bit change (another BLAS, CPU or numpy) moves their
outcome. An expectation that only the exact bits satisfy would fail CI for no reason, so each is
also checked with the initial pose moved by 1e-9 m.
"""

from __future__ import annotations

import pytest

from wmr_mj.run.experiment import run_scenario
from wmr_mj.resources import scenario_dir
from wmr_mj.scenario.definition import load

SHIPPED = sorted(p.stem for p in scenario_dir().glob("*.yaml"))


@pytest.mark.slow
@pytest.mark.parametrize("name", SHIPPED)
def test_expectations_hold_for_a_start_moved_by_a_nanometre(name):
    pose = list(load(name).initial_pose)
    pose[0] += 1e-9
    outcome = run_scenario(load(name, {"initial_pose": pose}))  # paper_curve_learning_frozen learns first
    failed = [f"{plant}: {row.metric} {row.bound}, measured {row.measured}"
              for plant, rows in outcome.checks.items() for row in rows if not row.passed]
    assert failed == []
