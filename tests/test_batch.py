"""Closed loops on a batch axis (issue 20): a cell of a batch is the run it would be alone.

``run_batch`` steps many scenarios together (``wmr_mj.run.batch``, the MuJoCo cells on
``mujoco.batch``); a single run keeps its own loop (``wmr_mj.run.runner``, faster for one robot:
docs/speed.md), and these tests hold the two equal: bit for bit against a single run of the same
code, in any batch size, and against the summaries of the code before the batch axis
(``tests/fixtures/batch_summaries.json``, made by ``tests/fixtures/make_batch_summaries.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from wmr_mj.resources import scenario_dir
from wmr_mj.run.experiment import run_batch, run_scenario
from wmr_mj.scenario.definition import load
from wmr_mj.scenario.registry import CONTROLLERS

FIXTURE = Path(__file__).parent / "fixtures" / "batch_summaries.json"
SERIES = ("time", "states", "inputs", "commanded", "velocity", "reference", "reference_acceleration",
          "slip_longitudinal", "slip_lateral", "normal_force", "wheel_contact", "disturbance", "tilt", "lift")
SHIPPED = sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def differences(a, b) -> list[str]:
    """What differs between two Results, bit for bit (NaN equal to NaN)."""
    found = [f"{name}: {getattr(a, name)!r} != {getattr(b, name)!r}" for name in
             ("status", "cause", "end_time", "error", "plant", "controller", "torque_limit", "stride")
             if getattr(a, name) != getattr(b, name)]
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
            found.append(name)
    if set(a.signals) != set(b.signals):
        found.append(f"signals {sorted(a.signals)} != {sorted(b.signals)}")
    found += [f"signals.{k}" for k in a.signals if k in b.signals
              and not np.array_equal(a.signals[k], b.signals[k], equal_nan=True)]
    return found


def outcome_differences(a, b) -> list[str]:
    found = [] if set(a.results) == set(b.results) else [f"plants {sorted(a.results)} != {sorted(b.results)}"]
    for plant in a.results:
        if plant in b.results:
            found += [f"{plant}: {d}" for d in differences(a.results[plant], b.results[plant])]
            if repr(a.metrics[plant]) != repr(b.metrics[plant]):  # repr: NaN fields compare equal
                found.append(f"{plant}: metrics")
            if [c.passed for c in a.checks[plant]] != [c.passed for c in b.checks[plant]]:
                found.append(f"{plant}: verdicts")
    return found


def short(name: str, seconds: float = 1.0, **overrides):
    return load(name, {"duration": seconds, "expect": {}, **overrides})


def mixed(name: str, count: int, companion_duration: float | None = None, **overrides) -> list:
    """``name`` and ``count - 1`` cells that differ from it in seed, start and tyre friction (one batch),
    lasting ``companion_duration`` (default: as long as ``name``)."""
    base = load(name, overrides or None)
    x, y, theta = base.initial_pose
    right, left = base.terrain.wheel_friction
    shorter = {} if companion_duration is None else {"duration": companion_duration, "expect": {}}
    cells = [base]
    for k in range(1, count):
        cells.append(load(name, {**overrides, "seed": base.seed + k, "initial_pose": [x, y + 0.002 * k, theta],
                                 "terrain.wheel_friction": [right * (1.0 - 0.01 * (k % 7)), left], **shorter}))
    return cells


# ---- a batch of one is the single run, on every kind of cell ---------------------------------------

@pytest.mark.parametrize("name, overrides", [
    ("ice_patch", {"terrain.patches[0].x_range": [0.0, 2.0]}),   # patches from the start: sliding, capped
    ("payload_step", {"payload.time": 0.5}),
    ("lumped_disturbance", {}),
    ("slip_replay", {}),                                          # the analytic plant replays MuJoCo's slip
    ("odometry_ice_patch", {}),                                   # sensing and estimation per cell
    ("learning_friction_05", {}),
])
def test_a_batch_of_one_is_the_single_run_bit_for_bit(name, overrides):
    scenario = short(name, 1.0, **overrides)
    assert outcome_differences(run_scenario(scenario), run_batch([scenario])[0]) == []


@pytest.mark.parametrize("name, overrides", [
    ("ice_patch", {"terrain.patches[0].x_range": [0.0, 2.0]}),
    ("payload_step", {"payload.time": 0.5}),
    ("lumped_disturbance", {}),
    ("asymmetric_friction", {}),
])
def test_the_plant_code_elementwise_over_cells_is_the_plant_s_own_bit_for_bit(name, overrides, monkeypatch):
    """``MujocoBatchPlant`` (the per-step code written over cells, for large batches) against
    ``MujocoCells`` (each cell's ``MujocoPlant`` code), here for a batch of one."""
    import wmr_mj.plants.mujoco_batch as mujoco_batch

    scenario = short(name, 1.0, plants=["mujoco"], **overrides)
    alone = run_batch([scenario])[0]
    monkeypatch.setattr(mujoco_batch, "VECTORISED_FROM", 1)
    assert outcome_differences(alone, run_batch([scenario])[0]) == []


def test_a_cell_is_the_same_in_batches_of_1_7_and_64():
    # a batch of 1 runs each cell's MujocoPlant code (MujocoCells), 64 the code over cells (MujocoBatchPlant),
    # 7 either (MujocoBatchPlant where compiled kernels are on: mujoco_batch.VECTORISED_FROM)
    cells = mixed("ice_patch", 64, **{"terrain.patches[0].x_range": [0.0, 2.0], "duration": 0.6, "expect": {},
                                      "plants": ["mujoco"]})
    alone = run_batch(cells[:1])[0].results["mujoco"]
    for size in (7, 64):
        outcome = run_batch(cells[:size])
        assert differences(alone, outcome[0].results["mujoco"]) == [], size
    # the cells differ (the test would pass for copies of one cell otherwise)
    assert not np.array_equal(outcome[0].results["mujoco"].states, outcome[5].results["mujoco"].states)
    assert outcome[0].results["mujoco"].status == "completed"


def test_cells_that_diverge_stop_alone_at_their_own_step_with_their_own_cause():
    cells = [short("paper_curve", 1.0, **{"limits.max_position_error": 0.05}),  # starts 0.35 m off: at t = 0
             short("paper_curve", 1.0, **{"limits.max_saturation_time": 0.02}),
             short("paper_curve", 1.0, seed=3)]
    batched = run_batch(cells)
    alone = [run_scenario(c) for c in cells]
    causes = [o.results["mujoco"].cause for o in batched]
    assert causes[:2] == ["position_error", "saturation"] and batched[2].results["mujoco"].status == "completed"
    assert batched[0].results["mujoco"].end_time == 0.0 < batched[1].results["mujoco"].end_time < 1.0
    for b, a in zip(batched, alone):
        assert outcome_differences(a, b) == []


LATE = """
import sys
import numpy as np

class Late:
    name, tracking_offset, signal_sizes, fault = "late", 0.0, {"calls": 1}, None
    def __init__(self, kind): self.kind, self.calls = kind, 0
    def reset(self, seed):
        self.calls = 0
    def __call__(self, t, sensed, reference):
        self.calls += 1
        if t < 0.05 or self.kind == "fine":
            return np.array([0.2, 0.1])
        if self.kind == "exit":
            sys.exit(3)
        if self.kind == "raise":
            raise RuntimeError("lost the encoder")
        return None
    def write_signals(self, out): out[0] = self.calls

def make(context):
    return Late(context.params["kind"])
"""


def test_a_plug_in_that_raises_exits_or_returns_no_torque_fails_its_cell_only(tmp_path):
    (tmp_path / "late.py").write_text(LATE)
    cells = []
    for kind in ("fine", "raise", "exit", "none", "fine"):
        path = tmp_path / f"late_{kind}.yaml"
        path.write_text(f"name: late_{kind}\nduration: 0.3\nplants: [mujoco]\n"
                        f"controller: {{type: python, factory: late.py:make, params: {{kind: {kind}}}}}\n")
        cells.append(load(str(path)))
    batched = run_batch(cells)
    for scenario, outcome in zip(cells, batched):
        alone = run_scenario(scenario)
        assert outcome_differences(alone, outcome) == []
        assert bool(outcome.results["mujoco"].traceback) == bool(alone.results["mujoco"].traceback)
    status = [(o.results["mujoco"].status, o.results["mujoco"].end_time) for o in batched]
    assert status == [("completed", 0.3), ("failed", 0.05), ("failed", 0.05), ("failed", 0.05), ("completed", 0.3)]
    assert "RuntimeError: lost the encoder" in batched[1].results["mujoco"].error
    assert "RuntimeError: lost the encoder" in batched[1].results["mujoco"].traceback
    assert batched[2].results["mujoco"].error.startswith("SystemExit: 3")
    assert batched[3].results["mujoco"].error.startswith("returned None")


def test_a_registered_batch_factory_takes_the_whole_batch(monkeypatch):
    """A type's ``batch_factory`` gets the cells' contexts and its ``BatchController`` drives them all."""
    import dataclasses

    from wmr_mj.run.batch import per_cell
    from wmr_mj.scenario import registry

    made = []

    def factory(contexts):
        made.append(len(contexts))
        return per_cell([registry.CONTROLLERS.entry("kanayama").factory(c) for c in contexts])

    entry = registry.CONTROLLERS.entry("kanayama")
    monkeypatch.setitem(registry.CONTROLLERS._types, "kanayama", dataclasses.replace(entry, batch_factory=factory))
    cells = [short("baseline_curve", 0.3, seed=seed, plants=["mujoco"]) for seed in range(3)]
    batched = run_batch(cells)
    monkeypatch.setitem(registry.CONTROLLERS._types, "kanayama", entry)
    assert made == [3]
    for scenario, outcome in zip(cells, batched):
        assert outcome_differences(run_scenario(scenario), outcome) == []


def test_mixed_cells_with_the_batched_built_in_controllers_are_the_runs_alone(tmp_path, monkeypatch):
    """Reference, frozen and learning IRL+DO and Kanayama cells run on their vectorised batches
    (controllers.wmr.batch), the others (sensing on, initial weights from a learning stage, a plug-in)
    cell by cell, all in one ``run_batch``: every cell is its single run bit for bit, a cell that
    diverges and one that fails included."""
    import dataclasses

    from controllers.batch import PerCellBatch
    from wmr_mj.scenario import registry

    used = []
    for name in ("reference", "irl_do", "kanayama"):
        entry = registry.CONTROLLERS.entry(name)

        def spy(contexts, make=entry.batch_factory):
            batch = make(contexts)
            used.append((type(batch).__name__, len(contexts)))
            return batch
        monkeypatch.setitem(registry.CONTROLLERS._types, name, dataclasses.replace(entry, batch_factory=spy))
    (tmp_path / "late.py").write_text(LATE)
    (tmp_path / "late_raise.yaml").write_text("name: late_raise\nduration: 0.3\nplants: [mujoco]\n"
                                              "controller: {type: python, factory: late.py:make, params: {kind: raise}}\n")
    mujoco = {"plants": ["mujoco"]}
    cells = [short("paper_curve_lookahead", 0.4, **mujoco), short("paper_curve_lookahead", 0.4, seed=4, **mujoco),
             short("paper_curve_lookahead", 0.4, **{"limits.max_saturation_time": 0.02}, **mujoco),  # diverges
             short("ice_patch", 0.4, **{"terrain.patches[0].x_range": [0.0, 2.0]}, **mujoco),
             short("paper_curve_learning_frozen", 0.4, **mujoco),                               # its stage learns
             short("baseline_curve", 0.4, **mujoco), short("baseline_curve", 0.4, seed=2, **mujoco),
             short("odometry_curve", 0.4, **mujoco),                                            # sensing: per cell
             short("learning_friction_05", 0.4, **mujoco),                                      # learning
             load(str(tmp_path / "late_raise.yaml"))]                                           # fails at 0.05 s
    batched = run_batch(cells)
    # ice_patch (a patch: another compiled model) batches apart; paper_curve_learning_frozen's learning
    # stage (paper_curve_learning) and learning_friction_05 (another learner structure) learn batched,
    # and the first then runs per cell (its initial weights are the stage's)
    assert sorted(used) == [("FrozenIrlDoBatch", 1), ("FrozenIrlDoBatch", 3), ("KanayamaBatch", 2),
                            ("LearningIrlDoBatch", 1), ("LearningIrlDoBatch", 1)]
    monkeypatch.undo()
    for scenario, outcome in zip(cells, batched):
        assert outcome_differences(run_scenario(scenario), outcome) == [], scenario.name
    ends = [(o.results["mujoco"].status, o.results["mujoco"].cause) for o in batched]
    assert ends[2] == ("diverged", "saturation") and ends[-1] == ("failed", "controller_error")
    assert [status for status, _ in ends].count("completed") == len(cells) - 2
    assert "RuntimeError: lost the encoder" in batched[-1].results["mujoco"].error
    assert PerCellBatch is not None  # the cell-by-cell adapter is the library's (no runner twin)


def test_cells_of_different_controllers_share_one_batch_and_are_their_runs_alone(tmp_path, monkeypatch):
    """Reference, Kanayama, learning IRL+DO and plug-in cells on one compiled model share one batch plant
    and one loop, the controllers in one sub-batch per kind (``wmr_mj.run.sub_batches``): every cell is
    its single run bit for bit, its summary ``==``, whatever the other kinds do (a Kanayama cell
    saturates, a plug-in raises at 0.05 s; its kind's sub-batch is no longer called once every cell of
    it has ended)."""
    from wmr_mj.outputs.summary import summary_dict
    from wmr_mj.plants import batching
    from wmr_mj.run import sub_batches

    (tmp_path / "late.py").write_text(LATE)
    late = {"type": "python", "factory": f"{tmp_path / 'late.py'}:make", "params": {"kind": "raise"}}
    kinds = [({"type": "kanayama"}, {}), ({"type": "irl_do"}, {}), ({"type": "reference"}, {}),
             ({"type": "kanayama"}, {"limits.max_saturation_time": 0.02}), ({"type": "irl_do"}, {"seed": 3}),
             (late, {}), ({"type": "reference"}, {"seed": 2, "terrain.floor_friction": 0.5})]
    cells = [short("paper_curve_lookahead", 0.4, plants=["mujoco"], controller=controller, **more)
             for controller, more in kinds]
    plants, parts = [], []
    build_plant, build_parts = batching.batch_plant, sub_batches.SubBatches.__init__

    def plant_spy(cell_plants, nthread=1):
        plants.append(len(cell_plants))
        return build_plant(cell_plants, nthread)

    def parts_spy(self, made):
        parts.append([(type(part).__name__, part.size) for part in made])
        build_parts(self, made)
    monkeypatch.setattr(batching, "batch_plant", plant_spy)
    monkeypatch.setattr(sub_batches.SubBatches, "__init__", parts_spy)
    batched = run_batch(cells)
    monkeypatch.undo()
    assert plants == [7]
    assert parts == [[("KanayamaBatch", 2), ("LearningIrlDoBatch", 2), ("FrozenIrlDoBatch", 2), ("PerCellBatch", 1)]]
    ends = [(o.results["mujoco"].status, o.results["mujoco"].cause) for o in batched]
    assert ends[3] == ("diverged", "saturation") and ends[5] == ("failed", "controller_error")
    for scenario, outcome in zip(cells, batched):
        alone = run_scenario(scenario)
        assert outcome_differences(alone, outcome) == [], scenario.controller.type
        summaries = [summary_dict(o) for o in (outcome, alone)]
        for summary in summaries:  # a failed cell's traceback names the loop it ran in
            assert bool(summary["runs"]["mujoco"].pop("traceback", None)) == (scenario.controller.type == "python")
        assert summaries[0] == summaries[1]


def test_the_built_in_types_register_their_batch_factory():
    """The built-in types batch their cells (``controllers.wmr.batch.batch_factory``)."""
    assert all(CONTROLLERS.entry(name).batch_factory is not None for name in ("irl_do", "reference", "kanayama"))
    assert CONTROLLERS.entry("python").batch_factory is None


# ---- against the code before the batch axis ----------------------------------------------------------

def _fixture_script():
    """The script that made the fixture (its flattening of Metrics is the one compared here)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_batch_summaries", FIXTURE.with_name("make_batch_summaries.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_fixture_covers_every_shipped_scenario_and_names_the_chaotic_ones():
    table = json.loads(FIXTURE.read_text())
    assert sorted(table) == SHIPPED
    chaotic = sorted(name for name, entry in table.items() if any(entry["chaotic"].values()))
    assert 0 < len(chaotic) < len(SHIPPED)


# CI's slow run takes these (about 3 min: reference, completed and learning IRL+DO, patches, payload, a
# replayed slip); the other scenarios are marked exhaustive (all 31 take ~15 min on 2 cores):
# ``python -m pytest -m slow`` runs every one, ``.ci/run`` deselects ``exhaustive``.
IN_CI = ("circle", "paper_curve_lookahead", "ice_patch", "paper_curve_learning", "payload_step", "slip_replay")


@pytest.mark.slow
@pytest.mark.parametrize("name", [name if name in IN_CI else pytest.param(name, marks=pytest.mark.exhaustive)
                                  for name in SHIPPED])
def test_a_shipped_scenario_in_a_batch_of_7_mixed_cells_gives_the_summaries_of_before(name):
    """Metrics to 1e-9 relative where the scenario is not chaotic (its metrics move < 1e-6 relative
    when the start moves by 1e-9 m, fixture's ``chaotic``), check verdicts equal everywhere. The six
    other cells of the batch last 1 s (they end, masked, while the scenario's cell goes on)."""
    script = _fixture_script()
    entry = json.loads(FIXTURE.read_text())[name]
    outcome = run_batch(mixed(name, 7, companion_duration=1.0), batch_size=7)[0]
    assert sorted(outcome.metrics) == sorted(entry["plants"])
    worst = {}
    for plant, before in entry["plants"].items():
        assert [c.passed for c in outcome.checks[plant]] == before["verdicts"], plant
        now = script.flat_metrics(outcome.metrics[plant])
        assert sorted(now) == sorted(before["metrics"])
        worst[plant] = max(script.relative(now[key], value) for key, value in before["metrics"].items())
        if not entry["chaotic"][plant]:
            assert worst[plant] <= 1e-9, (plant, worst[plant])


# ---- sweeps in batches ------------------------------------------------------------------------------

def test_a_sweep_in_batches_writes_the_table_of_the_sweep_cell_by_cell_and_resumes_per_cell(tmp_path, inline_executor):
    from wmr_mj.sweep.sweep import load_sweep
    from wmr_mj.sweep.sweep_job import run_sweep

    path = tmp_path / "s.yaml"
    path.write_text("name: s\nbase: circle\nset: {duration: 0.25, plants: [mujoco, analytic], expect: {after: 0.1}}\n"
                    "product:\n  terrain.floor_friction: [1.0, 0.4, 0.1]\n"
                    "  controller: [{type: reference}, {type: kanayama}]\n  seed: [0, 1]\n")
    alone, batched = inline_executor(workers=2), inline_executor(workers=2)
    run_sweep(load_sweep(path), tmp_path / "one", alone, progress=None, batch=1)
    run_sweep(load_sweep(path), tmp_path / "many", batched, progress=None, batch=4)
    assert alone.batch_sizes == [1] * 12
    assert sorted(batched.batch_sizes) == [4, 4, 4]  # one group (the controller types share it) of 12, split for 2 workers
    assert (tmp_path / "one" / "results.csv").read_text() == (tmp_path / "many" / "results.csv").read_text()
    cells = sorted((tmp_path / "many" / "cells").glob("*.json"))
    cells[0].unlink()
    again = inline_executor(workers=2)
    report = run_sweep(load_sweep(path), tmp_path / "many", again, progress=None, batch=4)
    assert (report.skipped, report.ran, again.batch_sizes) == (11, 1, [1])
    assert (tmp_path / "one" / "results.csv").read_text() == (tmp_path / "many" / "results.csv").read_text()


def test_a_group_s_batches_keep_each_controller_kind_in_as_few_batches_as_their_sizes_allow():
    """``cell.batches``: a group of 3 kinds x 8 cells for 2 workers in batches of 12 is 2 batches of 12,
    one kind split between them (4 batch-kinds, not the 6 of dealing every cell out in turn), the split
    kind's cells alternating in the sweep's order; cells of another group never share a batch."""
    from wmr_mj.sweep.cell import batches

    kinds = ("irl_do", "reference", "kanayama")
    cells = [{"dt": 0.001, "controller": {"type": kinds[(i // 2) % 3]}, "terrain": {"floor_friction": i}}
             for i in range(24)]  # kind by kind in pairs, as a product of friction x controller x seed
    other = [{"dt": 0.002, "controller": {"type": "reference"}} for _ in range(3)]
    out = batches(cells + other, 12, 2)
    assert [len(b) for b in out] == [12, 12, 1, 2]
    first, second = ([cells[i]["controller"]["type"] for i in b] for b in out[:2])
    assert (first.count("irl_do"), first.count("reference"), second.count("reference"), second.count("kanayama")) \
        == (8, 4, 4, 8)
    split = [i for i in range(24) if cells[i]["controller"]["type"] == "reference"]
    assert [i in out[0] for i in split] == [True, False] * 4
    assert sorted(i for b in out for i in b) == list(range(27)) and set(out[2] + out[3]) == {24, 25, 26}
    assert sorted(batches(cells, 1, 2)) == [[i] for i in range(24)]


def test_a_sweep_worker_without_recordings_does_not_import_rerun():
    """A batch of cells run as a sweep worker runs it, with no recording asked for, leaves Rerun
    unimported (its import is 0.8 s of each worker's CPU: ``scenario_outputs`` makes it for a recording only)."""
    import subprocess
    import sys

    code = ("import sys\n"
            "from wmr_mj.outputs.summary import json_safe\n"
            "from wmr_mj.scenario.definition import load\n"
            "from wmr_mj.sweep.cell import run_cell\n"
            "plain = json_safe(load('circle', {'duration': 0.05, 'plants': ['analytic'], 'expect': {}}).to_dict())\n"
            "answer = run_cell({'scenarios': [plain, plain], 'nthread': 1})\n"
            "assert all(cell['error'] is None for cell in answer['cells']), answer\n"
            "print('rerun' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False"]


# ---- learning cells on the batched learner ----------------------------------------------------------

def _written(outcome, folder: Path) -> tuple[dict, dict]:
    """The summary and the weights files ``outcome`` writes (``scenario_outputs``) into ``folder``."""
    from controllers.weights_io import load_weights
    from wmr_mj.outputs.summary import scenario_outputs, summary_dict
    from wmr_mj.run.experiment import weights_paths

    folder.mkdir()
    paths = {plant: folder / path.name for plant, path in weights_paths(outcome.scenario).items()}
    with scenario_outputs(outcome.scenario, None, folder / "summary.json", paths) as outputs:
        outputs.summarise(outcome)
    files = {plant: load_weights(path) for plant, path in paths.items()}
    return summary_dict(outcome), {plant: (w.critic.tolist(), w.actor.tolist(), w.labels, w.metadata)
                                   for plant, w in files.items()}


def _assert_learning_cells_are_their_runs_alone(cells, tmp_path: Path, monkeypatch) -> list:
    """``run_batch(cells)`` against each cell's ``run_scenario``: the Results bit for bit, the summaries,
    the final weights and the weights files equal; returns the batched outcomes."""
    from controllers.batch import PerCellBatch
    from wmr_mj.run import experiment

    built = []
    original = experiment._batch_controller

    def spy(group):
        batch = original(group)
        built.append(type(batch).__name__)
        return batch
    monkeypatch.setattr(experiment, "_batch_controller", spy)
    batched = run_batch(cells)
    monkeypatch.undo()
    assert PerCellBatch.__name__ not in built and "LearningIrlDoBatch" in built
    for k, (scenario, outcome) in enumerate(zip(cells, batched)):
        alone = run_scenario(scenario)
        assert outcome_differences(alone, outcome) == [], scenario.name
        assert set(outcome.weights) == set(alone.weights) == set(scenario.plants) - {
            p for p, r in alone.results.items() if r.status == "failed"}
        for plant, weights in alone.weights.items():
            assert np.array_equal(outcome.weights[plant].critic, weights.critic), (k, plant)
            assert np.array_equal(outcome.weights[plant].actor, weights.actor), (k, plant)
        assert _written(outcome, tmp_path / f"batch{k}") == _written(alone, tmp_path / f"alone{k}"), k
    return batched


def test_learning_cells_learn_on_the_batched_learner_with_the_weights_of_their_runs_alone(tmp_path, monkeypatch):
    """Learning IRL+DO cells run on ``LearningIrlDoBatch`` in ``run_batch`` (least squares with the
    behaviour input and the supervisor, least squares direct, the gradient law), cells ending at their
    own steps (shorter runs, a divergence), both plants: each cell's summary, final weights and weights
    file are its run's alone."""
    saved = {"controller.save_weights": str(tmp_path / "w.npz")}
    cells = [short("paper_curve_learning", 1.5, **saved), short("paper_curve_learning", 0.9, seed=3, **saved),
             short("paper_curve_learning", 1.5, **{"limits.max_saturation_time": 0.05}, **saved),   # diverges
             short("learning_friction_05", 1.2, seed=2, **saved),
             short("paper_curve_learning_gradient", 1.2, **saved),
             short("paper_curve_learning_gradient", 0.7, seed=5, **saved)]
    batched = _assert_learning_cells_are_their_runs_alone(cells, tmp_path, monkeypatch)
    ends = [(o.results["mujoco"].status, o.results["mujoco"].end_time) for o in batched]
    assert ends[2][0] == "diverged" and ends[2][1] < 0.9 and ends[1] == ("completed", 0.9)
    moved = [not np.array_equal(o.weights["mujoco"].actor, batched[0].weights["mujoco"].actor) for o in batched[4:]]
    assert all(moved)    # the gradient law moved the weights (their seeds' W2(0) differ as well)


@pytest.mark.slow
def test_a_learning_run_to_its_fixed_point_in_a_batch_concludes_as_alone(tmp_path, monkeypatch):
    """paper_curve_learning, 60 s on both plants, in a batch with a shorter seed: the fixed-point metrics
    (``least_squares_fixed_point`` of the handed-back Gram) are defined and those of the runs alone."""
    saved = {"controller.save_weights": str(tmp_path / "w.npz")}
    cells = [load("paper_curve_learning", saved),
             load("paper_curve_learning", {"seed": 1, "duration": 40.0, **saved})]
    batched = _assert_learning_cells_are_their_runs_alone(cells, tmp_path, monkeypatch)
    assert np.isfinite(batched[0].metrics["mujoco"].fixed_point_distance)
    assert np.isfinite(batched[0].metrics["analytic"].weight_distance_to_fixed_point)


# ---- the plant code over cells on what the tests above leave out ------------------------------------

def test_the_plant_code_over_cells_is_each_cell_s_own_on_a_slope_with_cells_that_end_apart(monkeypatch):
    """``MujocoBatchPlant`` against ``MujocoCells`` on an inclined floor (the floor-frame rotation of
    every state), with cells that end at different steps (the steps of some cells, not all) and one
    that diverges: every cell bit for bit."""
    import wmr_mj.plants.mujoco_batch as mujoco_batch

    slope = {"plants": ["mujoco"], "terrain.slope": {"angle": 0.08, "downhill_heading": 0.6}}
    cells = [short("paper_curve", 0.5, **slope), short("paper_curve", 0.2, seed=1, **slope),
             short("paper_curve", 0.5, **{"limits.max_saturation_time": 0.02}, **slope),  # diverges
             short("paper_curve", 0.35, seed=2, **{"initial_pose": [0.76, 0.98, 0.05]}, **slope)]
    monkeypatch.setattr(mujoco_batch, "VECTORISED_FROM", 1000)
    each = run_batch(cells)  # each cell's MujocoPlant code
    monkeypatch.setattr(mujoco_batch, "VECTORISED_FROM", 1)
    over_cells = run_batch(cells)
    ends = [(o.results["mujoco"].status, o.results["mujoco"].end_time) for o in over_cells]
    assert [status for status, _ in ends] == ["completed", "completed", "diverged", "completed"]
    assert [end for _, end in ends] == pytest.approx([0.5, 0.2, 0.025, 0.35])
    for a, b in zip(each, over_cells):
        assert outcome_differences(a, b) == []
