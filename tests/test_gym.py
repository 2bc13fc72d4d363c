"""The Gymnasium environment: API conformance, determinism, the runner's physics, vector use.

Needs the extra ``[gym]``; .ci/run fails if any test here is skipped.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from wmr_mj.gym import ENV_ID, TrackingEnv  # noqa: E402
from wmr_mj.plants.base import Sensed  # noqa: E402
from wmr_mj.run.experiment import run_scenario  # noqa: E402
from wmr_mj.compose import build  # noqa: E402
from wmr_mj.scenario.definition import load  # noqa: E402

SHORT = {"duration": 1.0, "expect": {"after": 0.5}}
SENSED = ["time", "pose", "velocity", "wheel_angle", "wheel_rate", "applied_torque"]


def episode(env, actions, seed):
    observations = [env.reset(seed=seed)[0]]
    for action in actions:
        observations.append(env.step(action)[0])
    return np.array(observations)


@pytest.mark.parametrize("plant", ["mujoco", "analytic"])
def test_gymnasium_env_checker_passes(plant):
    with warnings.catch_warnings():
        # Expected advice, not failures: torques are not normalised to [-1, 1]; poses are unbounded.
        warnings.filterwarnings("ignore", message=".*(symmetric and normalized|infinity|spec).*")
        check_env(TrackingEnv("circle", plant=plant, overrides=SHORT), skip_render_check=True)


def test_the_observation_is_what_a_controller_reads_plus_the_reference():
    env = TrackingEnv("circle", plant="analytic", overrides=SHORT)
    layout = env.observation_layout
    assert list(layout) == SENSED + ["reference.position", "reference.velocity", "reference.acceleration"]
    assert env.observation_space.shape == (19,) and env.action_space.high.tolist() == [5.0, 5.0]
    obs, info = env.reset(seed=0)
    np.testing.assert_array_equal(obs[layout["pose"]], env.scenario.initial_pose)
    np.testing.assert_array_equal(obs[layout["reference.position"]], env.scenario.trajectory.params.sample(0.0)[0])
    assert {"slip_longitudinal", "slip_lateral", "wheel_contact", "disturbance"} <= set(info)


def test_the_layout_follows_the_object_the_runner_hands_a_controller(monkeypatch):
    """A plant whose controllers read more (e.g. a gyro) gets a longer observation, with no change here."""

    @dataclasses.dataclass
    class WithGyro(Sensed):
        gyro: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.25]))
        source: str = "odometry"  # not a number: not observed
        _scratch: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(5))  # private: not observed

    made = build.plant

    def plant_with_gyro(scenario, name, mujoco_result=None):
        plant = made(scenario, name, mujoco_result)
        reset = plant.reset

        def reset_with_gyro(pose):
            observation = reset(pose)
            s = observation.sensed
            observation.sensed = WithGyro(s.time, s.pose, s.velocity, s.wheel_angle, s.wheel_rate, s.applied_torque)
            return observation

        plant.reset = reset_with_gyro
        return plant

    monkeypatch.setattr(build, "plant", plant_with_gyro)
    env = TrackingEnv("circle", plant="analytic", overrides=SHORT)
    assert list(env.observation_layout) == SENSED + ["gyro", "reference.position", "reference.velocity",
                                                     "reference.acceleration"]
    assert env.reset(seed=0)[0][env.observation_layout["gyro"]].tolist() == [0.25]


def test_same_seed_and_actions_give_identical_episodes_and_the_seed_draws_every_stream():
    env = TrackingEnv("circle", overrides={**SHORT, "disturbance": {"type": "noise"}})
    actions = np.random.default_rng(3).uniform(-2.0, 2.0, size=(300, 2))
    first, again = episode(env, actions, seed=7), episode(env, actions, seed=7)
    np.testing.assert_array_equal(first, again)
    other = episode(env, actions, seed=8)  # only the noise disturbance depends on the seed
    assert np.abs(other - first).max() > 1e-6
    np.testing.assert_array_equal(episode(TrackingEnv("circle", overrides={**SHORT, "disturbance": {"type": "noise"}}),
                                          actions, seed=7), first)


@pytest.mark.parametrize("plant", ["mujoco", "analytic"])
def test_a_thousand_random_steps_give_finite_observations(plant):
    env = TrackingEnv("circle", plant=plant, overrides=SHORT)  # 1000 steps of 1 ms
    env.action_space.seed(0)
    env.reset(seed=0)
    for step in range(1, 1001):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(reward) and not terminated, (step, info)
    assert truncated and info["status"] == "completed"


@pytest.mark.parametrize("plant", ["mujoco", "analytic"])
def test_replaying_the_reference_controllers_torques_gives_the_runs_trajectory(plant):
    scenario = load("circle", {"duration": 3.0, "control_period": 2, "expect": {"after": 1.0}})
    # Replaying needs the torque of every control instant: the run keeps every step (its rows
    # equal the full-rate rows its metrics see, whatever the stride: tests/test_recording.py)
    scenario = load("circle", {"duration": 3.0, "control_period": 2, "expect": {"after": 1.0},
                               "recording.series_rate": 1.0 / scenario.dt})
    run = run_scenario(scenario, plants=[plant]).results[plant]
    assert run.stride == 1
    env = TrackingEnv(scenario, plant=plant)
    obs, _ = env.reset(seed=scenario.seed)
    pose = env.observation_layout["pose"]
    for k in range(0, run.time.size - 1, scenario.control_period):
        obs, _, terminated, truncated, _ = env.step(run.commanded[k])
        row = min(k + scenario.control_period, run.time.size - 1)
        assert np.abs(obs[pose] - run.states[row, :3]).max() <= 1e-12
    assert truncated and not terminated
    replay = env.episode_result()
    assert np.abs(replay.states - run.states).max() <= 1e-12
    assert np.abs(replay.inputs[:-1] - run.inputs[:-1]).max() <= 1e-12


def test_reward_is_minus_the_integral_of_the_error_and_torque_cost_and_can_be_replaced():
    env = TrackingEnv("circle", plant="analytic", overrides={**SHORT, "control_period": 4})
    env.reset(seed=0)
    rewards = [env.step(np.array([0.3 * i, -0.2]))[1] for i in range(5)]
    result = env.episode_result()
    error = np.sum((result.reference[:21, :2] - result.tracked_point[:21]) ** 2, axis=1)
    torque = np.sum(result.inputs[:20] ** 2, axis=1)
    steps = 0.5 * (error[:-1] + error[1:]) + 0.01 * torque
    expected = [-np.sum(steps[4 * i:4 * i + 4]) * 0.001 for i in range(5)]
    np.testing.assert_allclose(rewards, expected, rtol=1e-12)
    np.testing.assert_array_equal(result.signals["reward"][:20, 0], np.repeat(rewards, 4))
    custom = TrackingEnv("circle", plant="analytic", overrides=SHORT,
                         reward=lambda segment: -float(np.abs(segment.applied_torque).sum()))
    custom.reset(seed=0)
    assert custom.step(np.array([1.0, -2.0]))[1] == -3.0


def test_termination_on_divergence_and_truncation_at_the_duration(tmp_path):
    from wmr_mj.outputs.recording.reader import read_series

    env = TrackingEnv("circle", plant="analytic",
                      overrides={"duration": 5.0, "expect": {"after": 0.5}, "limits": {"max_position_error": 0.7},
                                 "initial_pose": [0.0, -2.0, 3.14], "disturbance": {"type": "none"}})
    env.reset(seed=0)
    for steps in range(1, 5001):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["cause"] == "position_error" and 500 < steps < 1000
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    path = env.write_recording(tmp_path / "episode.rrd")
    times, errors = read_series(path, "/analytic/tracking/position_error")
    assert times.size == steps + 1 and errors[-1, 0] > 0.7 > errors[-2, 0]


def test_actions_that_are_not_two_real_torques_and_seeds_outside_the_scenario_range_are_refused():
    """A complex action would lose its imaginary part silently (refused as a wrong shape is); seeds
    stop where a scenario's do, 2^32 - 1. The episode goes on after a refused action."""
    env = TrackingEnv("circle", plant="analytic", overrides=SHORT)
    env.reset(seed=0)
    for action, words in (([0.3 + 1j, 0.3], "a complex torque"), (np.zeros(3), "shape (3,)"), (None, "None")):
        with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
            env.step(action)
    assert env.step(np.zeros(2))[4]["time"] > 0
    for seed in (2**70, 2**32, -1, 1.5, True):
        with pytest.raises(ValueError, match=r"seed = .*expected a whole number in \[0, 4294967295\]"):
            env.reset(seed=seed)
    assert env.reset(seed=2**32 - 1)[1]["time"] == 0.0


def test_registered_and_vectorised():
    env = gymnasium.make(ENV_ID, scenario="circle", plant="analytic", overrides={"duration": 0.01, "expect": {"after": 0.0}})
    assert env.unwrapped.plant_name == "analytic"
    vector = gymnasium.vector.SyncVectorEnv(
        [lambda: TrackingEnv("circle", overrides={"duration": 0.01, "expect": {"after": 0.0}}) for _ in range(4)])
    obs, _ = vector.reset(seed=[0, 1, 2, 3])
    assert obs.shape == (4, 19)
    truncations = 0
    for _ in range(25):
        obs, rewards, terminated, truncated, _ = vector.step(np.full((4, 2), 0.5))
        truncations += int(truncated.sum())
        assert obs.shape == (4, 19) and np.all(np.isfinite(obs)) and not terminated.any()
    assert truncations == 8  # 10 steps an episode, then one autoreset step, for each of the 4
    vector.close()
