"""wmr-mj validate: the verdict rule, claims.json against its runs and the catalogue, the README's block, the page."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest

from wmr_mj.outputs.report import ReportError
from wmr_mj.resources import scenario_dir
from wmr_mj.scenario.definition import load
from wmr_mj.validate import claims, document, evidence, figures, page
from wmr_mj.validate.claims import (AUDIT, CLAIMS, DOES_NOT_HOLD, HOLDS, HOLDS_CHANGED, UNTESTABLE, VERDICTS, Change,
                                    Claim, Run, Criterion, verdict)

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "validation" / "claims.json"
PRINTED_RUN, CHANGED_RUN = Run("paper_curve"), Run("paper_curve_lookahead", seeds=True)
TOY = Claim("toy", "eq (0)", "it tracks", (Criterion(PRINTED_RUN, "rms_error", "<=", 0.01),),
            (Change("the look-ahead", (Criterion(CHANGED_RUN, "rms_error", "<=", 0.01, share=0.5),)),))


def test_a_verdict_follows_from_the_values_and_never_says_holds_on_a_miss():
    def judged(printed, changed):
        return verdict(TOY, "mujoco", {(PRINTED_RUN.key, "rms_error"): printed, (CHANGED_RUN.key, "rms_error"): changed})

    assert judged([0.005], [0.5]) == claims.Verdict(HOLDS)
    assert judged([0.02], [0.005, 0.5]) == claims.Verdict(HOLDS_CHANGED, change="the look-ahead")  # 1 of 2 seeds: share 0.5
    assert judged([0.02], [0.5, 0.005, 0.5]).verdict == DOES_NOT_HOLD  # 1 of 3 < 0.5
    assert judged([math.nan], [math.nan]).verdict == DOES_NOT_HOLD  # a run that ended first never passes
    assert verdict(TOY, "mujoco", {}).verdict == DOES_NOT_HOLD  # nothing measured is not a pass
    untestable = Claim("u", "x", "y", (), (), {"analytic": "no slip"})
    assert verdict(untestable, "analytic", {}) == claims.Verdict(UNTESTABLE, reason="no slip")
    assert verdict(untestable, "mujoco", {}).verdict == UNTESTABLE


def test_the_catalogue_names_shipped_scenarios_known_metrics_and_every_plant():
    assert VERDICTS == (HOLDS, HOLDS_CHANGED, DOES_NOT_HOLD, UNTESTABLE)
    assert len({c.id for c in CLAIMS}) == len(CLAIMS)
    shipped = {path.stem for path in scenario_dir().glob("*.yaml")}
    for run in claims.runs(CLAIMS):
        if run.scenario == AUDIT:
            continue
        assert run.scenario in shipped, run.key
        load(run.scenario, dict(run.overrides))  # the overrides are fields the schema accepts
    for claim in CLAIMS:
        assert claim.where and claim.quote
        for test in claim.tests():
            known = evidence.AUDIT_METRICS if test.run.scenario == AUDIT else evidence.METRICS
            assert test.metric in known and test.op in ("<=", ">="), (claim.id, test)
        for plant in claims.PLANTS:  # each plant is tested, or the claim says why it cannot be
            assert claim.tests() or plant in claim.untestable, claim.id


def _measured_from(values: dict) -> evidence.Measured:
    """A Measured whose every run gave ``values[metric]`` on both plants (one seed)."""
    measured = evidence.Measured()
    for run in claims.runs(CLAIMS):
        measured.seeds[run.key] = [None]
        for claim in CLAIMS:
            for test in claim.tests():
                if test.run.key == run.key:
                    measured.values[(run.key, test.metric)] = {p: [values[test.metric]] for p in claims.PLANTS}
    return measured


def test_the_audit_finds_a_holds_whose_metric_misses_and_a_changed_threshold():
    passing = {"completed": 1.0, "rms_error": 0.001, "max_error": 0.001, "weight_distance": 0.01,
               "observer_error": 0.01, "weight_settling": 0.0, "weight_travel": 1.0, "printed_model_drift": 0.001,
               "derived_model_drift": 0.001}
    passing_with_off = _measured_from(passing)
    off = claims.WITHOUT_OBSERVER.key  # the run that must miss by 10 cm to show the compensation works
    passing_with_off.values[(off, "rms_error")] = {p: [1.0] for p in claims.PLANTS}
    built = document.build_document(passing_with_off, claims.PLANTS, 1, True, {})
    assert document.audit_document(built) == []
    assert built["claims"][0]["plants"]["mujoco"]["verdict"] == HOLDS
    tampered = json.loads(json.dumps(built))
    row = tampered["claims"][0]["plants"]["mujoco"]["evidence"][0]
    row["values"] = [5.0]  # misses: the recorded verdict "holds" no longer follows
    problems = document.audit_document(tampered)
    assert any("'passed' says True" in p for p in problems) and any("verdict 'holds'" in p for p in problems)
    loosened = json.loads(json.dumps(built))
    loosened["claims"][0]["plants"]["mujoco"]["evidence"][0]["threshold"] = 10.0
    assert any("the catalogue's" in p for p in document.audit_document(loosened))
    shortened = json.loads(json.dumps(built))
    del shortened["claims"][-1]
    assert any("missing" in p for p in document.audit_document(shortened))


def test_a_real_run_judged_the_printed_controller_diverges_on_both_plants(tmp_path, monkeypatch):
    """paper_curve, cut at 5 s as in the reduced form: singular at about 2 s on both plants."""
    claim = next(c for c in CLAIMS if c.id == "state_model")
    subset = Claim(claim.id, claim.where, claim.quote, claim.as_printed)
    measured = evidence.collect([claims.PRINTED], lambda run: {"completed", "weight_travel", "weight_settling"},
                                list(claims.PLANTS), seeds=1, reduced=True, keep=[claims.PRINTED.key])
    assert measured.values[(claims.PRINTED.key, "completed")] == {"mujoco": [0.0], "analytic": [0.0]}
    for plant in claims.PLANTS:
        result = measured.results[claims.PRINTED.key][plant]
        assert result.status == "diverged" and 1.5 < result.end_time < 2.5
        assert math.isnan(measured.values[(claims.PRINTED.key, "weight_settling")][plant][0])  # no steady state
        assert math.isfinite(measured.values[(claims.PRINTED.key, "weight_travel")][plant][0])
    built = document.build_document(measured, claims.PLANTS, 1, True, {}, claims=[subset])
    assert document.audit_document(built, claims=[subset]) == []
    assert {p: v["verdict"] for p, v in built["claims"][0]["plants"].items()} == {"mujoco": DOES_NOT_HOLD,
                                                                                "analytic": DOES_NOT_HOLD}

    def no_matplotlib():
        raise ReportError(["wmr-mj report: needs matplotlib (test); install it with pip install 'wmr-mj[report]'"])

    monkeypatch.setattr(figures, "require_matplotlib", no_matplotlib)
    written, note = page.write_validation(built, measured.results, tmp_path)
    assert note.startswith("figures left out") and not list(tmp_path.glob("*.png"))
    assert json.loads((tmp_path / page.CLAIMS_NAME).read_text()) == built
    html = (tmp_path / page.PAGE_NAME).read_text()
    assert "figures left out" in html and 'href="scenarios/paper_curve.yaml"' in html
    assert (tmp_path / "scenarios" / "paper_curve.yaml").read_text() == (scenario_dir() / "paper_curve.yaml").read_text()


@pytest.mark.skipif(not os.environ.get("WMR_MJ_CLAIMS"), reason="set WMR_MJ_CLAIMS to a claims.json (CI does)")
def test_a_claims_json_of_a_validate_run_agrees_with_its_values_and_the_catalogue():
    built = json.loads(Path(os.environ["WMR_MJ_CLAIMS"]).read_text())
    assert document.audit_document(built) == []
    for entry in built["claims"]:
        for plant in claims.PLANTS:
            judged = entry["plants"][plant]
            assert judged["verdict"] in VERDICTS
            assert judged["evidence"] or judged["reason"], (entry["id"], plant)


def test_the_committed_claims_json_is_consistent_and_the_readme_block_is_generated_from_it():
    built = json.loads(COMMITTED.read_text())
    assert document.audit_document(built) == []
    assert not built["reduced"] and set(built["plants"]) == set(claims.PLANTS)
    readme = (ROOT / "README.md").read_text()
    start, end = readme.index(document.README_BEGIN), readme.index(document.README_END) + len(document.README_END)
    assert readme[start:end] == document.readme_block(built), (
        "README.md: the claims block differs from docs/validation/claims.json; regenerate with "
        "wmr-mj validate --out-dir docs/validation --readme README.md")


def test_bad_input_is_refused_before_any_run(tmp_path, capsys):
    from wmr_mj import cli

    assert cli.main(["validate", "--seeds", "0", "--out-dir", str(tmp_path / "v")]) == cli.EXIT_BAD_INPUT
    plain = tmp_path / "README.md"
    plain.write_text("# no generated block\n")
    assert cli.main(["validate", "--readme", str(plain), "--out-dir", str(tmp_path / "v")]) == cli.EXIT_BAD_INPUT
    err = capsys.readouterr().err.splitlines()
    assert err[0] == "--seeds 0: expected a whole number >= 1"
    assert err[1].startswith(f"--readme {plain}: no generated block")
    assert not (tmp_path / "v").exists()


def test_an_interrupted_validation_writes_nothing(tmp_path, monkeypatch):
    from wmr_mj import cli

    def interrupted(*args, **kwargs):
        raise evidence.Interrupted("paper_curve")

    monkeypatch.setattr(evidence, "collect", interrupted)
    assert cli.main(["validate", "--out-dir", str(tmp_path / "v")]) == cli.EXIT_INTERRUPTED
    assert not (tmp_path / "v" / page.CLAIMS_NAME).exists()
