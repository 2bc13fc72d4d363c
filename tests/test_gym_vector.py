"""The vector environment: each sub-environment is the single ``TrackingEnv`` bit for bit, on the batch.

Needs the extra ``[gym]``.
"""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode  # noqa: E402

import wmr_mj.gym.vector as gym_vector  # noqa: E402
from wmr_mj.gym import ENV_ID, TrackingEnv  # noqa: E402
from wmr_mj.gym.vector import TrackingVectorEnv  # noqa: E402

# Noise disturbances draw from the seed
OVERRIDES = {"duration": 0.6, "expect": {"after": 0.1}, "disturbance": {"type": "noise"}}


def actions_of(steps: int, n: int) -> np.ndarray:
    """Random torques; cell 2's turn NaN at its 40th step (it terminates, "non_finite")."""
    actions = np.random.default_rng(11).uniform(-1.5, 1.5, size=(steps, n, 2))
    actions[39:, 2] = np.nan
    return actions


def single_episode(env: TrackingEnv, seed: int | None, actions: np.ndarray) -> list:
    """(observation, reward, terminated, truncated, info) per step until the episode ends, the reset first."""
    obs, info = env.reset(seed=seed)
    steps = [(obs, None, False, False, info)]
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        steps.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            break
    return steps


def assert_info_equal(vector_info: dict, i: int, info: dict) -> None:
    assert set(vector_info) == set(info) | {"_" + name for name in info}
    for name, value in info.items():
        np.testing.assert_array_equal(vector_info[name][i], value, err_msg=name)
        assert vector_info["_" + name][i]


@pytest.mark.parametrize("plant, vectorised, period", [("mujoco", False, 1), ("mujoco", True, 3), ("analytic", False, 2)])
def test_each_sub_environment_is_the_single_environment_bit_for_bit(plant, vectorised, period, monkeypatch):
    """Two episodes (seeded, then seeds drawn by each sub-environment's generator), one cell ending
    early (then ended: its observation and info kept, reward 0); the batch's buffer is handed over every few control periods (CHUNK_ROWS) to show the
    rows of a step survive it. MuJoCo both ways: each cell's own per-step code (MujocoCells) and
    the code elementwise over cells (MujocoBatchPlant, used from VECTORISED_FROM cells)."""
    import wmr_mj.plants.mujoco_batch as mujoco_batch

    monkeypatch.setattr(mujoco_batch, "VECTORISED_FROM", 1 if vectorised else 1000)
    monkeypatch.setattr(gym_vector, "CHUNK_ROWS", 7)
    n, overrides = 3, {**OVERRIDES, "control_period": period}
    vector = TrackingVectorEnv(n, "circle", plant=plant, overrides=overrides)
    assert isinstance(vector._plant, mujoco_batch.MujocoBatchPlant) == vectorised
    singles = [TrackingEnv("circle", plant=plant, overrides=overrides) for _ in range(n)]
    steps = int(round(0.6 / 0.001 / period))
    actions = actions_of(steps, n)
    for seeds in ([5, 6, 7], None):
        expected = [single_episode(env, None if seeds is None else seeds[i], actions[:, i])
                    for i, env in enumerate(singles)]
        obs, info = vector.reset(seed=seeds)
        for i in range(n):
            np.testing.assert_array_equal(obs[i], expected[i][0][0])
            assert_info_equal(info, i, expected[i][0][4])
        for step in range(1, steps + 1):
            obs, rewards, terminated, truncated, info = vector.step(actions[step - 1])
            for i in range(n):
                at = min(step, len(expected[i]) - 1)
                single_obs, reward, single_terminated, single_truncated, single_info = expected[i][at]
                np.testing.assert_array_equal(obs[i], single_obs)
                assert rewards[i] == (reward if step == at else 0.0), (i, step)
                assert (terminated[i], truncated[i]) == (single_terminated, single_truncated), (i, step)
                assert_info_equal(info, i, single_info)
            if (terminated | truncated).all():
                break
        assert truncated[:2].all() and terminated[2] and info["cause"][2] == "non_finite"
        assert len(expected[2]) == 41 and len(expected[0]) == steps + 1
    assert vector._cell_seeds != [5, 6, 7]  # the second episode's seeds were drawn


def test_made_by_make_vec_on_the_batch_with_autoreset_disabled():
    vector = gymnasium.make_vec(ENV_ID, num_envs=4, vectorization_mode="vector_entry_point", scenario="circle",
                                plant="analytic", overrides={"duration": 0.01, "expect": {"after": 0.0}})
    env = vector.unwrapped if hasattr(vector, "unwrapped") else vector
    assert isinstance(env, TrackingVectorEnv) and env.num_envs == 4
    assert vector.metadata["autoreset_mode"] == AutoresetMode.DISABLED
    assert vector.single_observation_space.shape == (19,) and vector.observation_space.shape == (4, 19)
    assert vector.action_space.shape == (4, 2) and env.observation_layout == TrackingEnv(
        "circle", plant="analytic", overrides={"duration": 0.01, "expect": {"after": 0.0}}).observation_layout
    obs, _ = vector.reset(seed=0)
    for step in range(1, 11):
        obs, rewards, terminated, truncated, info = vector.step(np.full((4, 2), 0.5))
        assert np.all(np.isfinite(obs)) and not terminated.any()
    assert truncated.all() and list(info["status"]) == ["completed"] * 4
    # Ended sub-environments stay ended until the whole batch is reset
    again = vector.step(np.full((4, 2), 0.5))
    np.testing.assert_array_equal(again[0], obs)
    assert again[1].tolist() == [0.0] * 4 and again[3].all()
    with pytest.raises(ValueError, match=r"reset_mask.*restart together"):
        vector.reset(options={"reset_mask": np.array([True, False, True, True])})
    assert vector.reset(options={"reset_mask": np.ones(4, dtype=bool)})[1]["time"].tolist() == [0.0] * 4


def test_wrong_actions_seeds_and_steps_before_reset_are_refused():
    vector = TrackingVectorEnv(2, "circle", plant="analytic", overrides={"duration": 0.01, "expect": {"after": 0.0}})
    with pytest.raises(RuntimeError, match="reset"):
        vector.step(np.zeros((2, 2)))
    vector.reset(seed=[1, 2])
    for actions, words in ((np.zeros((3, 2)), r"shape \(2, 2\), got shape \(3, 2\)"),
                           (np.zeros((2, 2), dtype=complex), "dtype complex")):
        with pytest.raises(ValueError, match=words):
            vector.step(actions)
    with pytest.raises(ValueError, match="expected 2 seeds"):
        vector.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match=r"seed = -1: expected a whole number"):
        vector.reset(seed=[1, -1])
    with pytest.raises(ValueError, match="num_envs = 0"):
        TrackingVectorEnv(0, "circle", plant="analytic")


def test_an_episode_that_ends_at_its_start_ends_at_the_first_step_as_the_single_one():
    """The tracked point starts 0.3 m (L) from the target: beyond a 0.25 m limit at t = 0."""
    overrides = {"duration": 0.1, "expect": {"after": 0.0}, "limits": {"max_position_error": 0.25}}
    vector = TrackingVectorEnv(2, "circle", plant="analytic", overrides=overrides)
    single = TrackingEnv("circle", plant="analytic", overrides=overrides)
    expected = single_episode(single, 3, np.zeros((5, 2)))
    assert len(expected) == 2 and expected[1][2] and expected[0][4]["status"] == "running"
    obs, info = vector.reset(seed=3)
    np.testing.assert_array_equal(obs[0], expected[0][0])
    assert_info_equal(info, 0, expected[0][4])
    obs, rewards, terminated, truncated, info = vector.step(np.zeros((2, 2)))
    np.testing.assert_array_equal(obs[0], expected[1][0])
    assert rewards[0] == expected[1][1] and terminated.all() and not truncated.any()
    assert_info_equal(info, 0, expected[1][4])
