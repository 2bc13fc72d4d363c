"""The closed loop: timing conventions, divergence detection, interruption, determinism."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

from controllers.interface import ReferenceSample
from wmr_mj.disturbances import PaperSinusoid
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.run.runner import simulate
from wmr_mj.scenario.run_sections import DivergenceLimits
from wmr_mj.trajectories import Line


class ScriptedController:
    """Open-loop torque from a function of time; counts its calls; may fault or raise at a time."""

    name = "scripted"
    tracking_offset = 0.0

    def __init__(self, torque_of_time, fault_at=None, interrupt_at=None):
        self.torque_of_time = torque_of_time
        self.fault_at, self.interrupt_at = fault_at, interrupt_at
        self.signal_sizes = OrderedDict((("time_seen", 1), ("calls", 1)))
        self.fault = None
        self.calls = 0
        self.last_t = 0.0

    def reset(self, seed):
        self.calls, self.fault = 0, None

    def __call__(self, t, sensed, reference: ReferenceSample):
        self.calls += 1
        self.last_t = t
        if self.fault_at is not None and t >= self.fault_at:
            self.fault = "singular"
        if self.interrupt_at is not None and t >= self.interrupt_at:
            raise KeyboardInterrupt
        return np.asarray(self.torque_of_time(t), dtype=float)

    def write_signals(self, out):
        out[0] = self.last_t
        out[1] = self.calls


def run(controller, duration=0.5, period=1, plant=None, limits=DivergenceLimits(), trajectory=Line(speed=0.0)):
    plant = plant or AnalyticPlant()
    return simulate(plant, controller, trajectory, np.zeros(3), duration, control_period=period, limits=limits)


def test_rows_count_steps_and_inputs_are_the_torque_held_over_each_step():
    result = run(ScriptedController(lambda t: (1.0 if t < 0.2 else -1.0, 0.5 + t)), duration=0.5,
                 trajectory=Line(speed=0.3))
    assert result.status == "completed"
    assert result.time.shape == (501,)
    np.testing.assert_allclose(np.diff(result.time), 1e-3, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(result.states[0, :3], np.zeros(3))
    # inputs[k] is what acted from time[k] to time[k+1]: the switch lands on row 200 exactly.
    assert result.inputs[199, 0] == 1.0 and result.inputs[200, 0] == -1.0
    np.testing.assert_array_equal(result.inputs[:-1], result.commanded[:-1])
    assert np.all(np.isnan(result.inputs[-1])) and np.all(np.isnan(result.commanded[-1]))
    # Replaying the recorded inputs open loop through a fresh plant reproduces every state.
    plant = AnalyticPlant()
    states = [plant.reset(np.zeros(3)).copy()]
    for torque in result.inputs[:-1]:
        states.append(plant.step(torque).copy())
    replay = np.array([np.r_[o.sensed.pose, o.sensed.wheel_angle, o.sensed.wheel_rate] for o in states])
    np.testing.assert_array_equal(replay, result.states)
    np.testing.assert_allclose(result.reference[:, 0], 0.3 * result.time, atol=1e-15)


def test_the_disturbance_column_is_the_one_acting_over_each_step():
    disturbance = PaperSinusoid(amplitude=3.0, frequency=20.0)
    result = run(ScriptedController(lambda t: (0.0, 0.0)), duration=0.2,
                 plant=AnalyticPlant(input_disturbance=disturbance))
    expected = np.array([disturbance(t).copy() for t in result.time[:-1]])
    np.testing.assert_array_equal(result.disturbance[:-1], expected)


def test_control_period_holds_the_torque_between_calls():
    controller = ScriptedController(lambda t: (t, 0.0))
    result = run(controller, duration=0.1, period=5)
    assert controller.calls == 20  # rows 0, 5, ..., 95; none at the final instant
    held = result.commanded[:, 0]
    np.testing.assert_array_equal(held[0:5], held[0])
    assert held[5] == pytest.approx(0.005)


def test_saturation_is_recorded_and_a_long_one_ends_the_run():
    result = run(ScriptedController(lambda t: (50.0, 50.0)), duration=2.0,
                 limits=DivergenceLimits(max_saturation_time=0.3), trajectory=Line(speed=2.0))
    assert result.status == "diverged" and result.cause == "saturation"
    assert result.end_time == pytest.approx(0.3, abs=2e-3)
    assert np.all(result.inputs[:-1] == result.torque_limit) and np.all(result.commanded[:-1] == 50.0)


def test_saturation_exactly_at_the_limit_counts():
    result = run(ScriptedController(lambda t: (10.0, -10.0)), duration=1.0, plant=AnalyticPlant(torque_limit=10.0),
                 limits=DivergenceLimits(max_saturation_time=0.2))
    assert (result.status, result.cause) == ("diverged", "saturation")
    assert result.end_time == pytest.approx(0.201, abs=1e-9)  # the first step past 0.2 s at the limit
    assert result.torque_limit == 10.0


def test_runaway_error_ends_the_run_with_its_time():
    result = run(ScriptedController(lambda t: (-3.0, -3.0)), duration=5.0,
                 limits=DivergenceLimits(max_position_error=1.0))
    assert result.status == "diverged" and result.cause == "position_error"
    assert result.position_error[-1] > 1.0 and result.position_error[-2] <= 1.0


def test_non_finite_torque_stops_before_it_reaches_the_plant():
    result = run(ScriptedController(lambda t: (np.nan if t > 0.1 else 0.0, 0.0)))
    assert result.status == "diverged" and result.cause == "non_finite"
    assert result.end_time == pytest.approx(0.101)  # the first call after t = 0.1
    assert np.isnan(result.commanded[-1, 0]) and np.all(np.isfinite(result.commanded[:-1]))
    assert np.all(np.isfinite(result.states))


def test_controller_fault_names_the_cause():
    result = run(ScriptedController(lambda t: (0.0, 0.0), fault_at=0.25))
    assert (result.status, result.cause) == ("diverged", "singular")
    assert result.end_time == pytest.approx(0.25)


def test_ctrl_c_keeps_what_was_recorded():
    result = run(ScriptedController(lambda t: (1.0, 1.0), interrupt_at=0.3))
    assert result.status == "interrupted"
    assert result.end_time == pytest.approx(0.299)  # the last row whose command was given
    assert np.all(np.isfinite(result.states)) and np.all(np.isfinite(result.commanded))
    assert np.all(np.isnan(result.inputs[-1])) and np.all(np.isfinite(result.inputs[:-1]))


def test_bad_arguments():
    with pytest.raises(ValueError, match="control_period"):
        run(ScriptedController(lambda t: (0, 0)), period=0)
    with pytest.raises(ValueError, match="duration"):
        run(ScriptedController(lambda t: (0, 0)), duration=0.0)
    with pytest.raises(ValueError, match="whole multiple"):
        run(ScriptedController(lambda t: (0, 0)), duration=0.0105)
    with pytest.raises(ValueError, match="max_position_error"):
        DivergenceLimits(max_position_error=-1.0)
