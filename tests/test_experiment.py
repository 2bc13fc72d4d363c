"""One scenario on its plants: ordering, the true lumped disturbance beside d_hat, replayed slip."""

from __future__ import annotations

import numpy as np

from wmr_mj.run.experiment import plant_order, run_scenario
from wmr_mj.scenario.definition import parse


def scenario(**fields):
    return parse({"name": "t", **fields}, "test")


def test_mujoco_runs_first_when_the_analytic_plant_replays_its_slip():
    replay = scenario(slip={"type": "replay"})
    assert plant_order(replay) == ["mujoco", "analytic"]
    assert plant_order(replay, ["analytic"]) == ["mujoco", "analytic"]
    assert plant_order(scenario(plants=["analytic", "mujoco"])) == ["mujoco", "analytic"]


def test_the_true_lumped_disturbance_is_logged_and_the_observer_estimates_it():
    outcome = run_scenario(scenario(duration=6.0, plants=["analytic"], controller={"type": "reference"},
                                    trajectory={"type": "circle"}, initial_pose=[0.0, -2.0, 0.0]))
    result = outcome.results["analytic"]
    d_true, d_hat = result.signals["d_true"], result.signals["d_hat"]
    assert d_true.shape == d_hat.shape == (result.time.size, 2)
    tail = (result.time >= 3.0) & np.isfinite(d_hat[:, 0])
    error = np.sqrt(np.mean((d_hat[tail] - d_true[tail]) ** 2))
    assert error < 0.1 * np.sqrt(np.mean(d_true[tail] ** 2))


def test_a_baseline_without_a_tracking_layer_gets_no_d_true():
    outcome = run_scenario(scenario(duration=1.0, plants=["analytic"], controller={"type": "kanayama"}))
    assert "d_true" not in outcome.results["analytic"].signals


def test_replayed_slip_reproduces_the_mujoco_run_in_a_low_friction_turn():
    """Closed loop on MuJoCo at friction 0.3; the analytic plant replays its slip under the same controller."""
    common = dict(duration=3.0, terrain={"floor_friction": 0.3}, controller={"type": "kanayama"},
                  trajectory={"type": "circle", "radius": 1.0, "speed": 1.0}, initial_pose=[0.0, -1.0, 0.0],
                  disturbance={"type": "none"})
    with_slip = run_scenario(scenario(slip={"type": "replay"}, **common))
    without = run_scenario(scenario(**common))
    gap = {name: o.metrics["analytic"].gap_to_mujoco for name, o in (("replay", with_slip), ("none", without))}
    assert np.abs(with_slip.results["mujoco"].slip_longitudinal).max() > 0.5  # it really slid
    assert gap["none"] > 0.3 and gap["replay"] < 0.002, gap   # measured: 0.75 m and 0.44 mm
