"""The pure-arithmetic pieces ``MujocoPlant`` and ``MujocoBatchPlant`` share (review D4): the rotation
entries with the continuous heading, and the floor-frame rotation, give the same bits on floats (the
single plant) and on arrays over cells (the batch), and their numbers are right."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wmr_mj.plants.mujoco import floor_rotation, into_floor_frame, rotation_and_heading
from wmr_mj.plants.terrain import Slope


def unit_quaternions(count: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(count, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def yaw(theta: float) -> list[float]:
    return [math.cos(0.5 * theta), 0.0, 0.0, math.sin(0.5 * theta)]


def test_the_rotation_entries_are_those_of_mujoco_s_rotation_matrix():
    for q in unit_quaternions(50):
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, q)
        r = matrix.reshape(3, 3)
        expected = (r[0, 0], r[1, 0], r[2, 0], r[2, 1], r[2, 2], r[0, 1], r[1, 1])
        assert rotation_and_heading(*q.tolist(), 0.0, math.atan2, round)[1:] == pytest.approx(expected, abs=1e-15)


def branchy_heading(angle: float, previous: float) -> float:
    """The unwrap as the single plant wrote it before the shared helper."""
    turn = angle - previous
    if turn > math.pi:
        turn -= 2.0 * math.pi
    elif turn < -math.pi:
        turn += 2.0 * math.pi
    return previous + turn


def test_the_heading_is_the_branchy_unwrap_bit_for_bit_within_one_and_a_half_turns():
    """Where the single wrap was right (the angle within 3 pi of the previous heading) the whole-turn
    unwrap gives its bits, sign of zero included: the runs that never passed 1.5 turns are unchanged."""
    rng = np.random.default_rng(2)
    q = np.concatenate([unit_quaternions(300, seed=1), [yaw(math.pi), yaw(-math.pi), yaw(0.0), [1.0, 0.0, 0.0, -0.0]]])
    previous = np.concatenate([rng.uniform(-2.0 * math.pi, 2.0 * math.pi, 300), [0.0, 0.0, -0.0, 0.0]])
    for quaternion, before in zip(q.tolist(), previous.tolist()):
        theta, r00, r10, *_ = rotation_and_heading(*quaternion, before, math.atan2, round)
        expected = branchy_heading(math.atan2(r10, r00), before)
        assert (theta, math.copysign(1.0, theta)) == (expected, math.copysign(1.0, expected))


def test_the_heading_is_within_half_a_turn_of_the_previous_one_after_any_number_of_turns():
    """The single wrap broke past 1.5 turns (spinning in place, 9.42 became 3.14): now the heading is
    the body angle plus whole turns, within pi of the previous heading, at any heading."""
    rng = np.random.default_rng(7)
    q, previous = unit_quaternions(400, seed=8), rng.uniform(-1000.0, 1000.0, 400)
    for quaternion, before in zip(q.tolist(), previous.tolist()):
        theta, r00, r10, *_ = rotation_and_heading(*quaternion, before, math.atan2, round)
        assert abs(theta - before) <= math.pi + 1e-9
        turns = (theta - math.atan2(r10, r00)) / (2.0 * math.pi)
        assert turns == pytest.approx(round(turns), abs=1e-9)


def test_floats_and_arrays_give_the_same_bits():
    q, previous = unit_quaternions(200, seed=3), np.random.default_rng(4).uniform(-20.0, 20.0, 200)
    over_cells = np.array(rotation_and_heading(*q.T, previous, np.arctan2, np.rint))
    one_by_one = np.array([rotation_and_heading(*row, before, math.atan2, round)
                           for row, before in zip(q.tolist(), previous.tolist())]).T
    assert np.array_equal(over_cells, one_by_one) and np.array_equal(np.signbit(over_cells), np.signbit(one_by_one))


def test_the_heading_follows_five_turns_both_ways_without_a_jump():
    angles = np.concatenate([np.linspace(0.0, 10.0 * math.pi, 1000), np.linspace(10.0 * math.pi, -10.0 * math.pi, 2000)])
    theta, headings = 0.0, []
    for angle in angles.tolist():
        theta = rotation_and_heading(*yaw(angle), theta, math.atan2, round)[0]
        headings.append(theta)
    assert headings == pytest.approx(angles.tolist(), abs=1e-9)


def test_into_floor_frame_gives_the_same_bits_on_floats_and_on_arrays():
    into_floor = tuple(-v if k else v for k, v in enumerate(floor_rotation(Slope(angle=0.2, downhill_heading=0.9))))
    rng = np.random.default_rng(5)
    position, velocity, q = rng.normal(size=(3, 40)), rng.normal(size=(3, 40)), unit_quaternions(40, seed=6).T
    over_cells = into_floor_frame(into_floor, tuple(position), tuple(velocity), tuple(q))
    for i in range(40):
        one = into_floor_frame(into_floor, tuple(position[:, i].tolist()), tuple(velocity[:, i].tolist()),
                               tuple(q[:, i].tolist()))
        assert [[part[i] for part in group] for group in over_cells] == [list(group) for group in one]


def test_a_robot_spinning_in_place_keeps_a_continuous_heading_past_two_turns():
    """Opposite wheel torques spin the MuJoCo robot about M: its observed heading passes 3 pi (where the
    single wrap jumped back one turn) without a jump, on the single plant and the batch plant alike."""
    from wmr_mj.plants.mujoco import MujocoPlant
    from wmr_mj.plants.mujoco_batch import MujocoBatchPlant

    single, cells = MujocoPlant(), MujocoBatchPlant([MujocoPlant(), MujocoPlant()])
    observation = single.reset(np.zeros(3))
    values = cells.reset(np.zeros((2, 3)))
    torque = np.array([2.0, -2.0])
    headings, batched = [], []
    for _ in range(16000):
        single.step(torque)
        cells.step(np.array([torque, torque]), np.arange(2))
        headings.append(observation.values[2])
        batched.append(values[:, 2].copy())
    headings = np.array(headings)
    assert abs(headings[-1]) > 3.5 * math.pi
    assert np.abs(np.diff(headings)).max() < 0.01  # 1 ms steps of a robot turning < 10 rad/s
    assert np.array_equal(np.array(batched), np.stack([headings, headings], axis=1))
