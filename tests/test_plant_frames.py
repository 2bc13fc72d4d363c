"""The pure-arithmetic pieces ``MujocoPlant`` and ``MujocoBatchPlant`` share (review D4): the rotation
entries, the continuous heading and the floor-frame rotation give the same bits on floats (the single
plant) and on arrays over cells (the batch), and their numbers are right."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from wmr_mj.plants.mujoco import continuous_heading, floor_rotation, into_floor_frame, rotation_entries
from wmr_mj.plants.terrain import Slope


def unit_quaternions(count: int, seed: int = 0) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=(count, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_rotation_entries_are_those_of_mujoco_s_rotation_matrix():
    for q in unit_quaternions(50):
        matrix = np.zeros(9)
        mujoco.mju_quat2Mat(matrix, q)
        r = matrix.reshape(3, 3)
        expected = (r[0, 0], r[1, 0], r[2, 0], r[2, 1], r[2, 2], r[0, 1], r[1, 1])
        assert rotation_entries(*q.tolist()) == pytest.approx(expected, abs=1e-15)


def test_rotation_entries_give_the_same_bits_on_floats_and_on_arrays():
    q = unit_quaternions(200, seed=1)
    over_cells = np.array(rotation_entries(*q.T))
    one_by_one = np.array([rotation_entries(*row.tolist()) for row in q]).T
    assert np.array_equal(over_cells, one_by_one)


def branchy_heading(angle: float, previous: float) -> float:
    """The rule as the single plant wrote it before the shared helper."""
    turn = angle - previous
    if turn > math.pi:
        turn -= 2.0 * math.pi
    elif turn < -math.pi:
        turn += 2.0 * math.pi
    return previous + turn


def test_the_continuous_heading_is_the_branchy_rule_bit_for_bit_on_floats_and_arrays():
    rng = np.random.default_rng(2)
    angles = np.concatenate([rng.uniform(-math.pi, math.pi, 300), [math.pi, -math.pi, 0.0, -0.0, 0.0, -0.0, 1.0]])
    previous = np.concatenate([rng.uniform(-20.0, 20.0, 300), [0.0, 0.0, 0.0, 0.0, -0.0, -0.0, 1.0 - math.pi]])
    expected = np.array([branchy_heading(a, p) for a, p in zip(angles.tolist(), previous.tolist())])
    one_by_one = np.array([continuous_heading(a, p) for a, p in zip(angles.tolist(), previous.tolist())])
    over_cells = continuous_heading(angles, previous)
    assert np.array_equal(np.signbit(expected), np.signbit(one_by_one)) and np.array_equal(expected, one_by_one)
    assert np.array_equal(np.signbit(expected), np.signbit(over_cells)) and np.array_equal(expected, over_cells)


def test_the_continuous_heading_follows_a_turn_across_pi_both_ways_without_a_jump():
    angles = np.concatenate([np.linspace(0.0, 1.9 * math.pi, 200), np.linspace(1.9 * math.pi, -1.9 * math.pi, 400)])
    theta, headings = 0.0, []
    for angle in angles:
        theta = continuous_heading(math.atan2(math.sin(angle), math.cos(angle)), theta)
        headings.append(theta)
    assert headings == pytest.approx(angles.tolist(), abs=1e-9)


def test_into_floor_frame_gives_the_same_bits_on_floats_and_on_arrays():
    into_floor = tuple(-v if k else v for k, v in enumerate(floor_rotation(Slope(angle=0.2, downhill_heading=0.9))))
    rng = np.random.default_rng(3)
    position, velocity, q = rng.normal(size=(3, 40)), rng.normal(size=(3, 40)), unit_quaternions(40, seed=4).T
    over_cells = into_floor_frame(into_floor, tuple(position), tuple(velocity), tuple(q))
    for i in range(40):
        one = into_floor_frame(into_floor, tuple(position[:, i].tolist()), tuple(velocity[:, i].tolist()),
                               tuple(q[:, i].tolist()))
        assert [[part[i] for part in group] for group in over_cells] == [list(group) for group in one]
