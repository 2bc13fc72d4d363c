"""The classical baseline: Kanayama kinematic tracking with a computed-torque PI wheel-rate loop."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from controllers.interface import ReferenceSample
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.tracking import NominalModel
from wmr_mj.run import metrics
from wmr_mj.disturbances import ConstantDisturbance, PaperSinusoid
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.run.runner import simulate
from wmr_mj.trajectories import Circle, PaperCurve

PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))




def test_baseline_tracks_the_paper_curve_within_two_centimetres():
    """Issue 4 acceptance: paper pose, reference (38), paper tau_d, 60 s: RMS over the last half <= 2 cm."""
    controller = KanayamaController(MODEL)
    plant = AnalyticPlant(PARAMS, "derived", torque_limit=math.inf, input_disturbance=PaperSinusoid())
    result = simulate(plant, controller, PaperCurve(), np.array([0.75, 1.0, 0.0]), 60.0)
    summary = metrics.compute(result, after=30.0)
    assert summary.status == "completed"
    assert summary.rms_error <= 0.02
    assert summary.max_torque <= controller.torque_limit


def test_integral_action_removes_the_offset_of_a_constant_disturbance():
    circle = Circle(radius=2.0, speed=0.5)
    start = circle.sample(0.0)
    pose = np.array([start.position[0], start.position[1], math.atan2(start.velocity[1], start.velocity[0])])
    errors = {}
    for k_i in (0.0, 100.0):
        plant = AnalyticPlant(PARAMS, "derived", torque_limit=math.inf,
                              input_disturbance=ConstantDisturbance((1.5, -1.0)))
        result = simulate(plant, KanayamaController(MODEL, k_i=k_i), circle, pose, 20.0)
        errors[k_i] = metrics.compute(result, after=10.0).rms_error
    assert errors[100.0] < 0.2 * errors[0.0]


def test_reference_at_rest_keeps_a_finite_command():
    controller = KanayamaController(MODEL)
    sensed = SimpleNamespace(time=0.0, pose=np.array([0.0, 0.0, 0.4]), velocity=np.zeros(3), wheel_angle=np.zeros(2),
                             wheel_rate=np.zeros(2), applied_torque=np.zeros(2))
    reference = ReferenceSample(np.array([0.1, 0.0]), np.zeros(2), np.zeros(2))
    tau = controller(0.0, sensed, reference)
    assert np.all(np.isfinite(tau))
    out = np.empty(sum(controller.signal_sizes.values()))
    controller.write_signals(out)
    assert out[2] == pytest.approx(0.0)          # heading error: the robot's own heading is kept


@pytest.mark.parametrize("kwargs, word", [({"k_x": 0.0}, "k_x"), ({"k_i": -1.0}, "k_i"),
                                          ({"torque_limit": 0.0}, "torque_limit")])
def test_bad_gains_raise_value_error(kwargs, word):
    with pytest.raises(ValueError, match=word):
        KanayamaController(MODEL, **kwargs)
