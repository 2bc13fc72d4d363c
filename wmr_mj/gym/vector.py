"""N tracking environments stepped together on one batch plant: the vector form of ``wmr_mj.gym`` (extra ``[gym]``).

``gymnasium.make_vec("wmr_mj/Tracking-v0", num_envs=N, vectorization_mode="vector_entry_point")``
(after ``import wmr_mj.gym``, which registers both) makes a ``TrackingVectorEnv``: N sub-environments
of one scenario whose robots are the cells of one batch plant (``wmr_mj.plants.batching.batch_plant``:
MuJoCo on ``mujoco.batch``, the analytic plant cell by cell), stepped in lockstep by the batched
loop (``wmr_mj.run.batch.BatchLoop.steps``) instead of N closed loops. Sub-environment i is
``TrackingEnv`` under the same seeds and actions, bit for bit: observation, reward, terminated,
truncated and info (``tests/test_gym_vector.py``); the spaces are its ``single_*`` spaces.

Autoreset: ``AutoresetMode.DISABLED`` (``metadata["autoreset_mode"]``). The cells of a batch run in
lockstep from one reset of the whole batch, so a sub-environment that ends is not restarted alone:
it stays ended (its observation and info as at its end, reward 0, its ``terminated`` or
``truncated`` repeated) until ``reset()`` restarts every sub-environment; a ``reset_mask`` that
leaves one out is refused. Episodes of a scenario's duration that do not diverge all end together
(``truncated`` at the same step).

Seeds: ``reset(seed=s)`` gives sub-environment i the seed s + i (a list: one each), as Gymnasium's
vector environments do; each draws its later seeds from its own generator, as ``TrackingEnv``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
import gymnasium
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from wmr_mj.compose import build
from wmr_mj.gym import DEFAULT_SCENARIO, Segment, check_seed, next_episode_seed, observation_layout, resolved_scenario
from wmr_mj.plants.base import LAYOUT
from wmr_mj.plants.batching import batch_plant
from wmr_mj.run.batch import BatchLoop
from wmr_mj.run.result import COMPLETED, DIVERGED, INTERRUPTED
from wmr_mj.scenario.definition import Scenario

_POSE, _APPLIED = LAYOUT["pose"], LAYOUT["applied_torque"]
_TRUTH = ("slip_longitudinal", "slip_lateral", "wheel_contact", "disturbance")
# Rows per hand-over of the batch's buffer (rounded up to whole control periods): its memory is
# N x CHUNK_ROWS rows, not N episodes
CHUNK_ROWS = 1000


class TrackingVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` ``TrackingEnv`` s of one scenario on one batch plant (module docstring).

    Parameters
    ----------
    num_envs : N, the number of sub-environments (>= 1).
    scenario, plant, reward, overrides : as ``TrackingEnv``'s (one for all sub-environments).
    nthread : threads of the MuJoCo batch.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.DISABLED}

    def __init__(self, num_envs: int = 1, scenario: Scenario | str | Path = DEFAULT_SCENARIO, plant: str = "mujoco",
                 reward: Callable[[Segment], float] | None = None, overrides: dict[str, Any] | None = None,
                 nthread: int = 1):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs = {num_envs!r}: expected a whole number >= 1")
        scenario = resolved_scenario(scenario, plant, overrides)
        self.scenario, self.plant_name, self.num_envs, self._nthread = scenario, plant, int(num_envs), nthread
        self._reward_function = reward
        self.look_ahead, self.torque_weight = scenario.gym.look_ahead, scenario.gym.torque_weight
        self._trajectory = build.trajectory(scenario)
        n = self.num_envs
        self._cell_seeds = [scenario.seed] * n
        self._cell_plants = [build.plant(scenario, plant) for _ in range(n)]
        self._plant = None
        self._episodes = 0
        self._generators: list[np.random.Generator | None] = [None] * n
        # Flushes of the batch's buffer fall 2 steps after a control instant (BatchLoop's buffer
        # rule), so the rows of the control step just taken are always in the buffer
        period = scenario.control_period
        self._chunk_steps = period * max(1, math.ceil(CHUNK_ROWS / period))
        self._start()
        sensed = self._plant.observations.cells[0].sensed
        self._parts = observation_layout(sensed, self._loop.reference.cell(0))
        self.observation_layout = {("reference." if is_reference else "") + name: part
                                   for is_reference, name, part in self._parts}
        width = self._parts[-1][2].stop
        limit = scenario.torque_limit
        self.single_action_space = gymnasium.spaces.Box(-limit, limit, shape=(2,), dtype=np.float64)
        self.single_observation_space = gymnasium.spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float64)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        # A plant that does not model normal forces reports NaN: left out of info, as TrackingEnv
        self._normal_forces = bool(np.all(np.isfinite(self._plant.observations.values[:, LAYOUT["normal_force"]])))
        self._ready = False

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode of every sub-environment; ``seed``: int s (s + i each), a list, or None."""
        n = self.num_envs
        mask = None if options is None else options.get("reset_mask")
        if mask is not None and not np.all(mask):
            raise ValueError("options['reset_mask']: the sub-environments of a batch restart together "
                             "(expected every entry True; AutoresetMode.DISABLED)")
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed: expected {n} seeds (one per sub-environment), got {len(seeds)}")
        for s in seeds:
            check_seed(s)
        changed = False
        for i, s in enumerate(seeds):
            if s is not None:
                self._generators[i], _ = seeding.np_random(s)
            elif self._generators[i] is None:
                self._generators[i], _ = seeding.np_random()
            episode_seed = next_episode_seed(s, self.scenario, self._episodes, self._generators[i])
            if episode_seed != self._cell_seeds[i]:
                self._cell_plants[i] = build.plant(dataclasses.replace(self.scenario, seed=episode_seed), self.plant_name)
                self._cell_seeds[i] = episode_seed
                changed = True
        if changed:
            self._plant = None
        self._episodes += 1
        self._start()
        self._ready = True
        return self._observation(self._last_rows), self._info(self._last_rows)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        """Hold ``actions`` (N, 2) (right, left wheel torque [N m] of each sub-environment) over one
        control period; an ended sub-environment's row is not read."""
        if not self._ready:
            raise RuntimeError("TrackingVectorEnv.step: expected reset() first")
        n = self.num_envs
        array = np.asarray(actions)
        if array.shape != (n, 2) or array.dtype.kind not in "fiu":
            raise ValueError(f"actions: expected real torques of shape ({n}, 2), got shape {array.shape} "
                             f"of dtype {array.dtype}")
        loop, first = self._loop, self._k
        stepping = ~self._done  # an end at t = 0 shows at the first step, as in TrackingEnv
        if self._steps is not None and loop.active.size:
            try:
                self._k = self._send(array.astype(float))
            except StopIteration:
                self._steps = None
        running = np.zeros(n, dtype=bool)
        running[loop.active] = True
        status = np.array(loop.status, dtype=object)
        if (status[~running] == INTERRUPTED).any():
            raise KeyboardInterrupt
        ends = np.where(running, self._k, loop.last_row)  # each cell's run row now
        rows = self._rows(ends, stepping)
        rewards = np.zeros(n)
        self._rewards_into(rewards, first, ends, stepping)
        self._done = ~running
        self._time = np.where(stepping, ends * loop.dt, self._time)
        terminated, truncated = self._done & (status == DIVERGED), self._done & (status == COMPLETED)
        return self._observation(rows), rewards, terminated, truncated, self._info(rows)

    # ------------------------------------------------------------------ internals

    def _start(self) -> None:
        """A new batch episode: the batch plant (rebuilt when a cell's plant changed) and its loop at k = 0."""
        scenario, n = self.scenario, self.num_envs
        if self._plant is None:
            self._plant = batch_plant(self._cell_plants, self._nthread)
        steps = int(round(scenario.duration / scenario.dt)) + 1
        self._loop = BatchLoop(self._plant, [self._trajectory] * n, np.array([scenario.initial_pose] * n),
                               [scenario.duration] * n, scenario.control_period, np.full(n, self.look_ahead),
                               [scenario.limits] * n, {}, controller_name="agent", record_strides=[steps] * n,
                               chunk_steps=self._chunk_steps)
        self._steps = self._loop.steps()
        self._send = self._steps.send
        try:
            self._k = next(self._steps)
        except StopIteration:  # every cell diverged at t = 0
            self._steps, self._k = None, 0
        self._done = np.zeros(n, dtype=bool)
        self._time = np.zeros(n)  # info["time"]: k dt of each cell's row
        self._last_rows = np.empty((n, self._loop.record.shape[2]))
        rows = self._rows(np.zeros(n, dtype=np.int64), ~self._done)
        self._error_squared = self._squared_error(rows)

    def _rows(self, ends: np.ndarray, stepping: np.ndarray) -> np.ndarray:
        """(N, columns): each stepping cell's buffer row of run row ``ends[i]``, the others' last
        (rows of cells that ended earlier leave the buffer at its hand-overs)."""
        local, record = ends - self._loop.base, self._loop.record
        if stepping.all() and (local == local[0]).all():
            self._last_rows[:] = record[:, int(local[0])]
        else:
            cells = np.flatnonzero(stepping)
            self._last_rows[cells] = record[cells, local[cells]]
        return self._last_rows

    def _squared_error(self, rows: np.ndarray) -> np.ndarray:
        """e^T e of P a distance L ahead of M in each row (``TrackingEnv._squared_error``, elementwise)."""
        reference = self._loop.slices["reference"].start
        offset = self.look_ahead
        with np.errstate(all="ignore"):
            theta = rows[:, _POSE.start + 2]
            ex = rows[:, reference] - rows[:, _POSE.start] - offset * np.cos(theta)
            ey = rows[:, reference + 1] - rows[:, _POSE.start + 1] - offset * np.sin(theta)
            return ex * ex + ey * ey

    def _rewards_into(self, rewards: np.ndarray, first: int, ends: np.ndarray, stepping: np.ndarray) -> None:
        """Each stepping cell's reward over its rows ``first`` .. ``ends[i]`` (``TrackingEnv._reward``,
        the same operations in the same order, elementwise over the cells)."""
        loop = self._loop
        if self._reward_function is not None:
            for i in np.flatnonzero(stepping).tolist():
                rows = loop.record[i, first - loop.base:int(ends[i]) - loop.base + 1]
                segment = Segment(time=np.arange(first, int(ends[i]) + 1) * loop.dt, pose=rows[:, _POSE].copy(),
                                  reference=rows[:, loop.slices["reference"]].copy(),
                                  applied_torque=rows[1:, _APPLIED].copy(), look_ahead=self.look_ahead,
                                  torque_weight=self.torque_weight, dt=loop.dt)
                rewards[i] = float(self._reward_function(segment))
                self._error_squared[i] = self._squared_error(rows[-1:])[0]
            return
        rho = self.torque_weight
        total, previous = np.zeros(self.num_envs), self._error_squared.copy()
        for row in range(first + 1, int(ends[stepping].max(initial=first)) + 1):
            taking = stepping & (row <= ends)
            values = loop.record[:, row - loop.base]
            current = self._squared_error(values)
            tau_r, tau_l = values[:, _APPLIED.start], values[:, _APPLIED.start + 1]
            with np.errstate(all="ignore"):
                term = 0.5 * (previous + current) + rho * (tau_r * tau_r + tau_l * tau_l)
            total = np.where(taking, total + term, total)
            previous = np.where(taking, current, previous)
        self._error_squared = previous
        rewards[stepping] = -total[stepping] * loop.dt

    def _observation(self, rows: np.ndarray) -> np.ndarray:
        out = np.empty((self.num_envs, self.single_observation_space.shape[0]))
        reference = self._loop.slices["reference"].start
        cells = self._plant.observations.cells
        for is_reference, name, part in self._parts:
            if is_reference:
                start = reference + 2 * ("position", "velocity", "acceleration").index(name)
                out[:, part] = rows[:, start:start + 2]
            elif name == "time":
                out[:, part] = np.array([cell.sensed.time for cell in cells])[:, None]
            elif name in LAYOUT:
                out[:, part] = rows[:, LAYOUT[name]]
            else:  # a field of the plant's sensed object outside the observation values
                out[:, part] = np.array([np.reshape(getattr(cell.sensed, name), -1) for cell in cells])
        return out

    def _info(self, rows: np.ndarray) -> dict[str, Any]:
        """``TrackingEnv``'s info of each sub-environment as arrays (Gymnasium's vector form, with masks)."""
        n, loop = self.num_envs, self._loop
        info: dict[str, Any] = {"time": self._time.copy()}
        for name in _TRUTH:
            columns = LAYOUT[name]
            info[name] = rows[:, columns.start] if columns.stop - columns.start == 1 else rows[:, columns].copy()
        info["tracking_error"] = np.sqrt(self._error_squared)
        info["status"] = np.array([loop.status[i] if self._done[i] else "running" for i in range(n)], dtype=object)
        info["cause"] = np.array([loop.cause[i] if self._done[i] else "" for i in range(n)], dtype=object)
        if self._normal_forces:
            info["normal_force"] = rows[:, LAYOUT["normal_force"]].copy()
        every = np.ones(n, dtype=bool)
        return {**info, **{"_" + name: every for name in list(info)}}
