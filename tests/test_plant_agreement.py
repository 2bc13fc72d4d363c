"""Both plants are the same robot: mass matrix, open-loop drift, slope, interface, and whether the
paper's slip model (derived form) explains MuJoCo's sliding motion."""

import dataclasses
import math

import numpy as np
import pytest

from wmr_mj import resources
from wmr_mj.audit import audit_report, open_loop_positions, open_loop_torques, projected_inertia
from wmr_mj.audit import main as audit_main
from wmr_mj.disturbances import ConstantDisturbance
from wmr_mj.params import RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.base import Observation
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.slip import ReplayedSlip
from wmr_mj.plants.terrain import Slope, Terrain

HEADINGS = (0.0, 0.4, 1.9, -2.6, math.pi)


def relative_error(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize(
    "params",
    [RobotParams(), RobotParams(m_platform=12.0, i_platform=3.0, m_wheel=1.5, i_wheel_spin=0.08,
                                i_wheel_diameter=0.04, half_track=0.25, com_offset=0.1, wheel_radius=0.12)],
    ids=["table1", "overridden"],
)
def test_projected_mass_matrix_equals_the_derived_inertia(params):
    model = MujocoPlant(params=params).model
    derived = wheel_dynamics(params).inertia
    for heading in HEADINGS:
        assert relative_error(projected_inertia(model, params, heading), derived) < 1e-6


@pytest.fixture(scope="module")
def report():
    return audit_report()


def test_open_loop_profile_stays_within_a_centimetre_of_mujoco():
    torques = open_loop_torques(0.001)
    mujoco = open_loop_positions(MujocoPlant(torque_limit=math.inf), torques)
    derived = open_loop_positions(AnalyticPlant(torque_limit=math.inf), torques)
    assert len(torques) * 0.001 == pytest.approx(5.0)
    assert np.hypot(*(derived[-1] - mujoco[-1])) < 0.01
    assert np.hypot(*mujoco[-1]) > 5.0  # the profile went somewhere


def test_audit_passes_derived_and_reports_printed_as_off(report):
    assert report.ok and report.variant_ok["derived"]
    assert not report.variant_ok["printed"]
    text = report.format()
    assert "OFF" in text and "printed" in text and "Result: OK" in text


def test_audit_fails_when_the_model_is_not_the_robot(tmp_path, capsys):
    # A 2 kg payload body bolted to the base: MuJoCo's robot is then not Table 1's.
    wmr = resources.model_path("wmr.xml").read_text()
    anchor = '<geom name="caster" class="caster"'
    assert wmr.count(anchor) == 1
    payload = '<body name="payload" pos="-0.1 0 0.05"><inertial pos="0 0 0" mass="2" diaginertia="0.01 0.01 0.01"/></body>\n'
    (tmp_path / "wmr.xml").write_text(wmr.replace(anchor, payload + anchor))
    (tmp_path / "scene.xml").write_text(resources.model_path("scene.xml").read_text())
    loaded = audit_report(model_path=tmp_path / "scene.xml")
    assert not loaded.ok
    assert loaded.inertia_error["derived"] > 1e-3
    assert audit_main(["--model", str(tmp_path / "scene.xml")]) == 1
    assert "Result: FAIL" in capsys.readouterr().out


def test_audit_main_exits_zero_on_the_shipped_model(capsys):
    assert audit_main([]) == 0
    assert "Result: OK" in capsys.readouterr().out


def roll(plant, heading: float, duration: float = 2.0) -> np.ndarray:
    obs = plant.reset(np.array([0.0, 0.0, heading]))
    for _ in range(round(duration / plant.dt)):
        obs = plant.step(np.zeros(2))
    return obs.sensed.pose.copy()


@pytest.mark.parametrize("angle, downhill, heading", [(0.05, 0.7, 0.7), (0.1, -2.0, -2.0 + math.pi)],
                         ids=["facing-downhill", "backing-downhill"])
def test_slope_rolls_both_plants_downhill_at_the_same_rate(angle, downhill, heading):
    slope = Slope(angle=angle, downhill_heading=downhill)
    direction = np.array([math.cos(downhill), math.sin(downhill)])
    mujoco = roll(MujocoPlant(Terrain(slope=slope)), heading)[:2] @ direction
    analytic = roll(AnalyticPlant(slope=slope), heading)[:2] @ direction
    assert analytic > 0.5  # downhill, and far enough to measure a rate
    assert mujoco == pytest.approx(analytic, rel=0.05)


def test_slope_across_the_heading_turns_both_plants_alike():
    slope = Slope(angle=0.05, downhill_heading=0.7)
    heading = 0.7 + math.pi / 2
    mujoco, analytic = roll(MujocoPlant(Terrain(slope=slope)), heading), roll(AnalyticPlant(slope=slope), heading)
    assert analytic[2] < heading - 0.2  # the front swings downhill
    assert mujoco[2] - heading == pytest.approx(analytic[2] - heading, rel=0.05)


def structure(obs: Observation) -> dict:
    """Names, types and shapes of every field, sensed and truth."""
    out = {}
    for part in ("sensed", "truth"):
        section = getattr(obs, part)
        out[part] = type(section)
        for f in dataclasses.fields(section):
            value = getattr(section, f.name)
            out[f"{part}.{f.name}"] = (type(value), np.shape(value), getattr(value, "dtype", None))
    return out


def test_both_plants_share_one_interface_driven_by_one_loop():
    plants = [MujocoPlant(input_disturbance=ConstantDisturbance((0.3, -0.2))),
              AnalyticPlant(input_disturbance=ConstantDisturbance((0.3, -0.2)))]
    torques = np.random.default_rng(7).uniform(-3.0, 3.0, size=(400, 2))
    first, last = {}, {}
    for plant in plants:
        assert isinstance(plant.name, str) and plant.dt == 0.001 and plant.torque_limit > 0
        first[plant.name] = plant.reset(np.array([0.5, -0.5, 0.2]))
        for torque in torques:
            last[plant.name] = plant.step(torque)
        assert last[plant.name] is first[plant.name]  # one object, updated in place
    mujoco, analytic = last["mujoco"], last["analytic"]
    assert type(mujoco) is type(analytic) is Observation
    assert structure(mujoco) == structure(analytic)
    assert mujoco.sensed.time == analytic.sensed.time == 0.4
    np.testing.assert_array_equal(mujoco.sensed.applied_torque, analytic.sensed.applied_torque)
    np.testing.assert_allclose(mujoco.sensed.pose, analytic.sensed.pose, atol=2e-3)
    np.testing.assert_allclose(mujoco.sensed.wheel_rate, analytic.sensed.wheel_rate, rtol=0.02, atol=0.05)


def test_input_disturbance_has_the_same_sign_in_both_plants():
    distances = {}
    for plant in (MujocoPlant(input_disturbance=ConstantDisturbance((1.0, 1.0))),
                  AnalyticPlant(input_disturbance=ConstantDisturbance((1.0, 1.0)))):
        distances[plant.name] = roll(plant, 0.0, duration=1.0)[0]
    assert distances["analytic"] < -0.1  # pushed backwards
    assert distances["mujoco"] == pytest.approx(distances["analytic"], rel=0.02)


def turn_torque(t: float) -> tuple[float, float]:
    """Straight for 1 s, then a hard turn: at friction 0.2 the outer wheel spins out."""
    return (2.0, 2.0) if t < 1.0 else (3.0, -1.0)


def test_replayed_mujoco_slip_explains_mujocos_motion_in_a_low_friction_turn():
    dt, steps = 0.001, 3000
    mujoco = MujocoPlant(Terrain(floor_friction=0.2))
    obs = mujoco.reset(np.zeros(3))
    recorded = [obs.copy()]
    for k in range(steps):
        recorded.append(mujoco.step(np.array(turn_torque(k * dt))).copy())
    time = np.array([o.sensed.time for o in recorded])
    longitudinal = np.array([o.truth.slip_longitudinal for o in recorded])
    lateral = np.array([o.truth.slip_lateral for o in recorded])
    assert np.max(np.abs(longitudinal)) > 0.1  # it does slide
    target = recorded[-1].sensed.pose

    def end_error(variant: str, slip) -> float:
        plant = AnalyticPlant(variant=variant, slip=slip)
        plant.reset(np.zeros(3))
        for k in range(steps):
            obs = plant.step(np.array(turn_torque(k * dt)))
        return float(np.hypot(*(obs.sensed.pose[:2] - target[:2])))

    replay = ReplayedSlip(time, longitudinal, lateral)
    rolling, replayed = end_error("derived", None), end_error("derived", replay)
    assert rolling > 0.1
    assert replayed < 0.01 and replayed < 0.1 * rolling
    # The printed slip terms (C sign and mass, Q, no slip Coriolis, eq (1) row 1) do not explain it.
    assert end_error("printed", replay) > 0.1
