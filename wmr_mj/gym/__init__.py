"""A Gymnasium environment of any scenario: an agent in the controller's seat (extra ``[gym]``).

``TrackingEnv(scenario="circle", plant="mujoco")``, registered as ``wmr_mj/Tracking-v0`` when this
module is imported (``gymnasium.make("wmr_mj.gym:wmr_mj/Tracking-v0")`` imports it; pass
``scenario=`` for another), with a vector entry point: ``gymnasium.make_vec(ENV_ID, num_envs=N,
vectorization_mode="vector_entry_point")`` makes N of these on one batch plant
(``wmr_mj.gym.vector.TrackingVectorEnv``). The default, ``DEFAULT_SCENARIO``, is the shipped ``circle``: a 2 m
circle at 0.5 m/s for 60 s, starting on it, so an untrained agent starts with a small error. The
physics is the runner's own stepping code (``wmr_mj.run.runner.ClosedLoop``), so an episode is a run
of the scenario in which the agent's action is the torque: the same plant, reference, disturbance,
seeds, divergence criteria and record (``episode_result()``, ``write_recording(path)``).

Step = one control period (``control_period`` physics steps, the action held over it).

Observation (float64 ``Box``): what the runner hands a controller, flattened in this order: every
field of the sensed object (``controllers.interface.SensedSignals`` today: time, pose (3),
velocity (3), wheel_angle (2), wheel_rate (2), applied_torque (2)), then the reference sample
(position, velocity, acceleration of the target, 2 each): 19 numbers, ``observation_layout`` names
the slices. The layout is read from the objects the loop hands a controller, so a change of what
controllers read (e.g. sensing and estimation) changes the observation with it; truth is never in
it, only in ``info``: ``slip_longitudinal`` (2), ``slip_lateral``, ``wheel_contact`` (2),
``disturbance`` (2), ``normal_force`` (2, where the plant models it: MuJoCo), ``tracking_error`` of
P [m], ``time``, ``status`` and ``cause``.

Action: the two wheel torques (right, left) [N m], a ``Box`` within +-``torque_limit``.

Reward: minus the integral over the control step of e^T e + rho tau^T tau, e = p_T - p_P the error
of the point P a distance L = ``gym.look_ahead`` ahead of M, tau the applied torque, rho =
``gym.torque_weight`` (scenario fields): the trapezoid rule over the physics steps for e^T e, exact
for the torque held over each step. Pass ``reward=f`` to replace it: ``f(segment)`` with a
``Segment`` of the record rows of the step.

``terminated``: the run diverged (the runner's criteria: non-finite state or action, the error of P
beyond ``limits.max_position_error``, the torque at its limit longer than
``limits.max_saturation_time``); ``info["cause"]`` says which. ``truncated``: the scenario's
duration is reached. ``reset(seed=s)`` rebuilds the plant from the scenario with ``seed: s``, so
every random stream of the scenario (noise disturbances, sensors) is drawn from ``s``;
``reset()`` without a seed uses the scenario's seed first, then seeds drawn from ``np_random``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

try:
    import gymnasium
    from gymnasium import spaces
except ImportError as err:  # pragma: no cover - the message is the point
    raise ImportError("wmr_mj.gym needs gymnasium: pip install 'wmr-mj[gym]'") from err

from controllers.interface import ReferenceSample, SensedSignals
from wmr_mj.plants.base import LAYOUT
from wmr_mj.run.result import COMPLETED, DIVERGED, INTERRUPTED, Result
from wmr_mj.run.runner import ClosedLoop, torque_problem
from wmr_mj.compose import build
from wmr_mj.scenario.definition import Scenario, load
from wmr_mj.checks.limits import range_of

ENV_ID = "wmr_mj/Tracking-v0"
DEFAULT_SCENARIO = "circle"
_POSE, _APPLIED = LAYOUT["pose"].start, LAYOUT["applied_torque"].start


@dataclass(frozen=True)
class Segment:
    """The record rows of one environment step (row 0: its start; the action acted between rows).

    Attributes
    ----------
    time : (n,) [s]; pose : (n, 3) x, y, theta of M; reference : (n, 6) target position, velocity,
        acceleration; applied_torque : (n - 1, 2) torque that acted from row i to row i + 1 [N m];
    look_ahead, torque_weight, dt : L [m], rho and the physics step [s] of the scenario.
    """

    time: np.ndarray
    pose: np.ndarray
    reference: np.ndarray
    applied_torque: np.ndarray
    look_ahead: float
    torque_weight: float
    dt: float


def resolved_scenario(scenario: Scenario | str | Path, plant: str, overrides: dict[str, Any] | None) -> Scenario:
    """The ``Scenario`` an environment runs (``TrackingEnv``'s parameters), checked for ``plant``."""
    if not isinstance(scenario, Scenario):
        scenario = load(str(scenario), overrides, "overrides")
    elif overrides:
        raise ValueError("overrides: apply them when loading (expected a scenario file or name with overrides)")
    if plant not in scenario.plants:
        raise ValueError(f"plant = {plant!r}: expected one of the scenario's plants {list(scenario.plants)}")
    if plant == "analytic" and scenario.slip.type == "replay":
        raise ValueError("plant = 'analytic': the scenario replays MuJoCo's slip (expected slip: none or prescribed)")
    return scenario


def check_seed(seed) -> None:
    """ValueError unless ``seed`` is None or a whole number in the range of a scenario's ``seed``."""
    low, high = range_of("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or not low <= seed <= high):
        raise ValueError(f"seed = {seed!r}: expected a whole number in [{low}, {high}] (the seeds of a scenario)")


def next_episode_seed(seed: int | None, scenario: Scenario, episodes: int, rng: np.random.Generator) -> int:
    """The scenario seed of an episode: ``seed`` if given, else the scenario's first, then drawn from ``rng``."""
    if seed is not None:
        return int(seed)
    return scenario.seed if episodes == 0 else int(rng.integers(2**31 - 1))


def observation_layout(sensed: Any, reference: Any) -> list[tuple[bool, str, slice]]:
    """(is a reference field, field name, slice of the observation) of each observed field, in order:
    the numeric fields of ``sensed`` (as ``SensedSignals``), then of ``reference`` (``ReferenceSample``)."""
    parts, width = [], 0
    for is_reference, obj, protocol in ((False, sensed, SensedSignals), (True, reference, ReferenceSample)):
        for name in _fields(obj, protocol):
            size = int(np.size(getattr(obj, name)))
            parts.append((is_reference, name, slice(width, width + size)))
            width += size
    return parts


def _fields(obj: Any, protocol: type) -> list[str]:
    """The public numeric fields of ``obj`` (a dataclass or named tuple), else those of ``protocol``, in order."""
    if dataclasses.is_dataclass(obj):
        names = [f.name for f in dataclasses.fields(obj)]
    elif hasattr(obj, "_fields"):
        names = list(obj._fields)
    else:
        names = list(protocol.__annotations__)
    return [name for name in names if not name.startswith("_")
            and np.issubdtype(np.asarray(getattr(obj, name)).dtype, np.number)]


class TrackingEnv(gymnasium.Env):
    """One scenario on one plant with the agent's action as the wheel torques (module docstring).

    Parameters
    ----------
    scenario : a ``Scenario``, a scenario file or the name of a shipped scenario (default
        ``DEFAULT_SCENARIO``, "circle").
    plant : "mujoco" or "analytic" (one of the scenario's plants; not an analytic plant replaying
        MuJoCo's slip, which needs a MuJoCo run first).
    reward : ``f(segment) -> float`` replacing the default reward, or None.
    overrides : dotted field paths to values (as ``--set``) when ``scenario`` is a file or a name.
    """

    metadata = {"render_modes": []}

    def __init__(self, scenario: Scenario | str | Path = DEFAULT_SCENARIO, plant: str = "mujoco",
                 reward: Callable[[Segment], float] | None = None, overrides: dict[str, Any] | None = None):
        scenario = resolved_scenario(scenario, plant, overrides)
        self.scenario, self.plant_name, self._reward_function = scenario, plant, reward
        self.look_ahead, self.torque_weight = scenario.gym.look_ahead, scenario.gym.torque_weight
        self._trajectory = build.trajectory(scenario)
        self._seed = scenario.seed
        self._plant = build.plant(scenario, plant)
        self._episodes = 0
        limit = scenario.torque_limit
        self.action_space = spaces.Box(-limit, limit, shape=(2,), dtype=np.float64)
        self._start()
        # A plant that does not model normal forces reports NaN: left out of info (NaN != NaN).
        self._normal_forces = bool(np.all(np.isfinite(self._loop.observation.truth.normal_force)))
        self._parts = observation_layout(self._loop.sensed, self._loop.reference)
        self.observation_layout = {("reference." if is_reference else "") + name: part
                                   for is_reference, name, part in self._parts}
        width = self._parts[-1][2].stop
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(width,), dtype=np.float64)
        self._done = True

    # ------------------------------------------------------------------ gymnasium API

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        """Start an episode at the scenario's initial pose; ``seed`` reseeds every random stream
        (a whole number in the range of a scenario's ``seed``, else ValueError)."""
        check_seed(seed)
        super().reset(seed=seed)
        episode_seed = next_episode_seed(seed, self.scenario, self._episodes, self.np_random)
        if episode_seed != self._seed:
            self._plant = build.plant(dataclasses.replace(self.scenario, seed=episode_seed), self.plant_name)
            self._seed = episode_seed
        self._episodes += 1
        self._start()
        self._done = False
        return self._observation(), self._info()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        """Hold ``action`` (right, left wheel torque [N m]) over one control period."""
        if self._done:
            raise RuntimeError("TrackingEnv.step: the episode has ended (expected reset() first)")
        first = self._k
        problem = torque_problem(action)
        if problem:  # a complex action would lose its imaginary part silently
            raise ValueError(f"action = {action!r}: got {problem}")
        torque = np.array(action, dtype=float)
        try:
            self._k = self._send(torque)
            stopped = False
        except StopIteration:
            stopped = True
            self._k = self._loop.last_row
        if stopped and self._loop.status == INTERRUPTED:
            raise KeyboardInterrupt
        reward = self._reward(first, self._k)
        self._loop.signals[first:self._k, 0] = reward
        self._done = stopped
        terminated = stopped and self._loop.status == DIVERGED
        truncated = stopped and self._loop.status == COMPLETED
        return self._observation(), reward, terminated, truncated, self._info()

    # ------------------------------------------------------------------ records

    def episode_result(self) -> Result:
        """The record of the current (or last) episode, as a run's ``Result`` (controller "agent";
        signal ``reward``: the reward of the step each row belongs to; status "interrupted" while running)."""
        return self._loop.result(self._k)

    def write_recording(self, path: str | Path) -> Path:
        """Write the episode to a Rerun recording like a run's (``wmr_mj.outputs.recording.writer``)."""
        from wmr_mj.outputs.recording.writer import write_recording

        return write_recording(path, [self.episode_result()], params=self.scenario.robot.table1,
                               terrain=self.scenario.terrain)

    # ------------------------------------------------------------------ internals

    def _start(self) -> None:
        scenario = self.scenario
        self._loop = ClosedLoop(self._plant, self._trajectory, scenario.initial_pose, scenario.duration,
                                scenario.control_period, self.look_ahead, scenario.limits, {"reward": 1},
                                controller_name="agent", chunk_steps=None)  # rewards go into rows already taken
        self._steps = self._loop.steps()
        self._send = self._steps.send
        self._record = memoryview(self._loop.record)
        self._reference_column = self._loop.slices["reference"].start
        try:
            self._k = next(self._steps)
        except StopIteration:  # diverged at t = 0 (e.g. the error already beyond its limit)
            self._k = 0
        self._error_squared = self._squared_error(0)

    def _observation(self) -> np.ndarray:
        out = np.empty(self.observation_space.shape[0])
        sensed, reference = self._loop.sensed, self._loop.reference
        for is_reference, name, part in self._parts:
            out[part] = getattr(reference if is_reference else sensed, name)
        return out

    def _info(self) -> dict[str, Any]:
        truth = self._loop.observation.truth
        info = {"time": self._k * self._plant.dt, "slip_longitudinal": truth.slip_longitudinal.copy(),
                "slip_lateral": truth.slip_lateral, "wheel_contact": truth.wheel_contact.copy(),
                "disturbance": truth.disturbance.copy(), "tracking_error": math.sqrt(self._error_squared),
                "status": self._loop.status if self._done else "running", "cause": self._loop.cause if self._done else ""}
        if self._normal_forces:
            info["normal_force"] = truth.normal_force.copy()
        return info

    def _squared_error(self, row: int) -> float:
        record, ref, offset = self._record, self._reference_column, self.look_ahead
        theta = record[row, _POSE + 2]
        ex = record[row, ref] - record[row, _POSE] - offset * math.cos(theta)
        ey = record[row, ref + 1] - record[row, _POSE + 1] - offset * math.sin(theta)
        return ex * ex + ey * ey

    def _reward(self, first: int, last: int) -> float:
        if self._reward_function is not None:
            self._error_squared = self._squared_error(last)
            return float(self._reward_function(self._segment(first, last)))
        record, rho, applied = self._record, self.torque_weight, _APPLIED
        total, previous = 0.0, self._error_squared
        for row in range(first + 1, last + 1):
            current = self._squared_error(row)
            tau_r, tau_l = record[row, applied], record[row, applied + 1]  # what acted over the step to row
            total += 0.5 * (previous + current) + rho * (tau_r * tau_r + tau_l * tau_l)
            previous = current
        self._error_squared = previous
        return -total * self._plant.dt

    def _segment(self, first: int, last: int) -> Segment:
        rows = self._loop.record[first:last + 1]
        ref = self._loop.slices["reference"]
        return Segment(time=np.arange(first, last + 1) * self._plant.dt, pose=rows[:, LAYOUT["pose"]].copy(),
                       reference=rows[:, ref].copy(), applied_torque=rows[1:, LAYOUT["applied_torque"]].copy(),
                       look_ahead=self.look_ahead, torque_weight=self.torque_weight, dt=self._plant.dt)


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="wmr_mj.gym:TrackingEnv",
                       vector_entry_point="wmr_mj.gym.vector:TrackingVectorEnv")
