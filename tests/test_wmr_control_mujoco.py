"""The same controller code on the MuJoCo plant at friction 1 (issue 4 acceptance)."""

import numpy as np

from controllers.wmr.irl_do import IrlDoSettings
from controllers.wmr.kanayama import KanayamaController
from controllers.wmr.lqr_reference import reference_controller
from controllers.wmr.tracking import NominalModel
from wmr_mj.run import metrics
from wmr_mj.disturbances import PaperSinusoid
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.run.runner import simulate
from wmr_mj.plants.terrain import Terrain
from wmr_mj.trajectories import PaperCurve

PARAMS = RobotParams()
MODEL = NominalModel.from_dynamics(PARAMS.wheel_radius, PARAMS.half_track, wheel_dynamics(PARAMS, "derived"))
PAPER_POSE = np.array([0.75, 1.0, 0.0])
# The static traction limit of a wheel: mu * 44 N (static load) * r = 6.6 N m at mu = 1.
TRACTION_LIMIT = 1.0 * 44.0 * PARAMS.wheel_radius


def mujoco_run(controller, plant_limit=10.0):
    plant = MujocoPlant(Terrain(floor_friction=1.0, wheel_friction=(1.0, 1.0)), PARAMS, torque_limit=plant_limit,
                        input_disturbance=PaperSinusoid())
    return simulate(plant, controller, PaperCurve(), PAPER_POSE, 60.0)


def test_reference_mode_on_mujoco_at_friction_one_tracks_within_two_centimetres():
    """Reference mode, paper pose, reference (38), paper tau_d: RMS over the last half <= 2 cm; the
    controller's 5 N m limit stays under the traction limit, so after the start no wheel slides."""
    settings = IrlDoSettings()
    assert settings.torque_limit < TRACTION_LIMIT
    result = mujoco_run(reference_controller(MODEL, settings))
    summary = metrics.compute(result, after=30.0)
    assert summary.status == "completed"
    assert summary.rms_error <= 0.02
    assert summary.max_torque <= settings.torque_limit
    assert summary.max_slip < 0.01                            # m/s, over the last half
    det = result.signals["kappa_det"][:-1, 0]                # no controller call at the last row
    assert det[0] > 0 > det[-1]                               # it crossed the singular line on the way


def test_baseline_on_mujoco_at_friction_one_tracks_within_two_centimetres():
    result = mujoco_run(KanayamaController(MODEL))
    assert metrics.compute(result, after=30.0).rms_error <= 0.02
