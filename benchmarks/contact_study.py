"""Contact study of the shipped MuJoCo plant: slip, hopping and the Coulomb ratio against friction.

    python benchmarks/contact_study.py [--quick] [--frictions 1 0.5 0.2 0.05] [--seed 0] [--model SCENE.xml]
                                       [--torque-limit 10] [--robots table1 disc] [--wheel]

For each friction level mu (floor and both wheels set to mu, so every wheel-floor pair has mu),
``MujocoPlant`` is driven open loop, from rest at the origin, by three loads:

- ``profile``: the notes' open-loop profile, (2, 2) N m for 2 s, (2, -2) N m for 1 s, coast to 5 s;
- ``turn``: a steady (3, 1) N m turn for 3 s, measured after 1 s (the creep of a rolling wheel);
- ``random``: torques uniform in +-``torque_limit`` per wheel (10 N m, the stress test of issue 14),
  a new draw every 0.2 s, 4 s per run, run k drawn from ``numpy.random.default_rng(seed + k)``
  (40 runs, ``--quick``: 4).

Each load runs on every robot of ``--robots``: Table 1's (IW = 0.1 kg m^2) and the disc-wheel
variant (``wmr_mj.params.disc_wheels``, IW = 0.0225 kg m^2). The stress test (issue 23) fails a random
run with a hopping wheel-step (a wheel off the floor that the roll moment does not explain, the
plant's ``Truth.lift``) or, if its chassis stays within ``LEVEL`` of level, a normal-force peak above
``PEAK_LOAD_FACTOR`` times the static wheel load; the failing runs are counted per friction level
and listed with what lifted them (driven again with diagnostics: the largest rise of M, the time the
caster spent off the floor), and the tip-overs (runs with tipping wheel-steps) are listed with
their peak roll and roll moment against the tipping moment. Tipping wheel-steps that only the
plant's rebound rule makes tipping (a wheel leaving the floor again within ``TIP_REBOUND_WINDOW`` of
landing from a tip, ``MujocoPlant.rebounding``) are counted apart, as "of which rebound".

Printed per load and mu (a markdown table): airborne fraction of wheel-steps (all runs, and the
worst run), peak normal force, mean and max |longitudinal slip|, mean and max |lateral slip| of M,
the fraction of wheel-steps that slide, and friction/normal (|tangent force| / normal force) over
the sliding wheel-steps. The contact settings the numbers belong to (cone, impratio, solref,
solimp, dt) are read from the compiled model and printed above the table. The shipped models are
used unless ``--model`` names another MJCF scene (with the layout ``MujocoPlant`` requires), to
compare contact settings. docs/mujoco_plant.md shows the output for the shipped models.

The tipping moment and the moments that lift a wheel are the plant's (``MujocoPlant.tipping_moment``,
``lifting_moments``, and ``tipping_thresholds``: the tipping moment with C's heave while the other wheel
and the caster carry load; all about the support line of the step's start state, through the actual
contacts of the tilted chassis); a run tips when a wheel-step is ``TIPPING``.

Last full run (2026-12-22, mujoco 4.2.0, 348 s on a shared 2-core machine at load 6-9): 0 of 320
random runs fail (worst level-chassis peak 3.8x the static load, no hopping wheel-step), 15 tip
(table1: 5 at mu 1, 3 at 0.5, 3 at 0.2; disc: 1, 1, 2); docs/mujoco_plant.md shows the output.

``--wheel`` adds the minimal reproduction of the eruption (``rig_model``, ``rig_lifts``): one sphere
wheel with the model's contact settings in raw MuJoCo (without the plant's friction-reference
cap), free to move only vertically under its share of the robot's weight, its spin prescribed so
that the contact slides at a speed ramped from 0 to v over 1 s; printed is the smallest mu x v (v on
a geometric grid) at which it leaves the floor, and for a linear solimp ramp the prediction
``1.5 w / (B dt^2)`` of docs/mujoco_plant.md (w the solimp width, B the friction rows' damping).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from wmr_mj.params import RobotParams, disc_wheels
from wmr_mj.plants.base import HOPPING, TIPPING
from wmr_mj.plants.mujoco import SETTLE_TIME, SLIP_REFERENCE_CAP, TIP_LIFT_WINDOW, MujocoPlant
from wmr_mj.plants.terrain import Terrain

ROBOTS = {"table1": RobotParams(), "disc": disc_wheels()}

FRICTIONS = (1.0, 0.5, 0.2, 0.05)
# The notes' open-loop profile (shared/notes/paper.md): straight, spin turn, coast.
PROFILE = ((2.0, (2.0, 2.0)), (1.0, (2.0, -2.0)), (2.0, (0.0, 0.0)))
TURN = ((3.0, (3.0, 1.0)),)
TURN_STEADY_AFTER = 1.0  # [s]: the turn's speed has settled by then (creep, not the start transient)
RANDOM_HOLD = 0.2  # [s] each random torque pair is held
RANDOM_DURATION = 4.0  # [s] per random run
RANDOM_RUNS, QUICK_RANDOM_RUNS = 40, 4
STRESS_TORQUE_LIMIT = 10.0  # [N m] the stress test of issue 14 (the plants' default is 5 N m)
# Acceptance of the stress test, per random run.
PEAK_LOAD_FACTOR = 5.0  # peak normal force / static wheel load, in a run whose chassis stays level
LEVEL = np.radians(5.0)  # [rad] largest |roll| and |pitch| of a level run
MAX_AIRBORNE = 0.01  # the single-wheel rig: fraction of its steps without a carrying contact
# A wheel slides when its contact point moves faster than this over the floor [m/s]: ten times the
# creep of a rolling wheel (<= 5 mm/s, docs/mujoco_plant.md), so creep never counts as sliding.
SLIDING_SPEED = 0.05
# Below this normal force [N] friction/normal is the ratio of two numbers near zero (a wheel lifting).
RATIO_MIN_NORMAL = 1.0


@dataclass(frozen=True)
class Load:
    """An open-loop torque load: one (N, 2) command array per run, statistics from ``steady_after``."""

    name: str
    runs: tuple[np.ndarray, ...]
    steady_after: float = 0.0


@dataclass
class Log:
    """Per-step records of one or more runs, one row per step (stacked over runs).

    The slips are of the state after the step; the contact (normal, tangent, contact) is the one
    that acted during the step, which MuJoCo solves at the state the step starts from, so the
    ``*_before`` slips (that state's) are the ones the step's contact force belongs to.
    """

    slip: np.ndarray  # (N, 2) longitudinal slip of each wheel [m/s]
    lateral: np.ndarray  # (N,) lateral slip of M [m/s]
    normal: np.ndarray  # (N, 2) normal force [N]
    tangent: np.ndarray  # (N, 2) |tangent force| [N]
    contact: np.ndarray  # (N, 2) 1.0 touching
    slip_before: np.ndarray  # (N, 2)
    lateral_before: np.ndarray  # (N,)
    lift: np.ndarray  # (N, 2) Truth.lift of each wheel over the step: on the floor, tipping, hopping
    rebound: np.ndarray  # (N, 2) 1.0 where the step is tipping only as a tip's rebound (MujocoPlant.rebounding)
    tilt: np.ndarray  # (N, 2) roll, pitch of the chassis after the step [rad]
    lifting_moment: np.ndarray  # (N, 2) MujocoPlant.lifting_moments over the step [N m]
    rotation_moment: np.ndarray  # (N, 2) MujocoPlant.rotation_moments over the step [N m]
    threshold: np.ndarray  # (N, 2) MujocoPlant.tipping_thresholds over the step [N m]
    # Diagnostics (NaN unless ``drive(..., diagnose=True)``):
    rise: np.ndarray  # (N,) height of M above its height at rest [m]
    caster: np.ndarray  # (N,) 1.0 while the caster touches the floor (0: a wheelie)


@dataclass(frozen=True)
class Row:
    """The statistics of one load at one friction level (slips in m/s, forces in N)."""

    robot: str
    load: str
    friction: float
    airborne_fraction: float  # of all wheel-steps of all runs
    tipping_fraction: float  # of all wheel-steps: airborne and tipping
    rebound_fraction: float  # of all wheel-steps: tipping as a tip's rebound (part of tipping_fraction)
    hopping_fraction: float  # of all wheel-steps: airborne and hopping
    worst_run_airborne: float  # of the run with the most
    peak_normal_force: float
    mean_slip: float
    max_slip: float
    mean_lateral: float
    max_lateral: float
    sliding_fraction: float
    ratio_mean: float  # friction/normal over the sliding wheel-steps (NaN if none slides)
    ratio_min: float
    ratio_max: float
    failing_runs: int  # runs over the acceptance (a hop, or a peak in a level run), of ``runs``
    tipping_runs: int  # runs with a tipping wheel-step
    runs: int


@dataclass(frozen=True)
class Verdict:
    """A random run that tipped or failed the stress test, with what lifted it."""

    robot: str
    friction: float
    seed: int
    airborne_fraction: float
    tipping_fraction: float  # of the run's wheel-steps
    rebound_fraction: float  # of the run's wheel-steps (part of tipping_fraction)
    hopping_fraction: float
    peak_load_ratio: float  # peak normal force / static wheel load
    peak_roll: float  # [rad] largest |roll| of the chassis
    peak_pitch: float  # [rad]
    moment_ratio: float  # max lifting moment (about a wheel-caster line) / tipping moment
    failed: bool
    hop_moment_ratio: float  # the classification's moment (with the rotation's part where it lifts) / its
    # threshold (the tipping moment with C's heave, tipping_thresholds): the largest over TIP_LIFT_WINDOW
    # before and during the first hopping step (NaN: no hop)
    max_rise: float = np.nan  # [m] of M above its height at rest (failing runs, driven again)
    wheelie_fraction: float = np.nan  # of the run's steps with the caster off the floor (failing runs)


def level(run: Log) -> bool:
    """Whether the chassis of ``run`` stays within ``LEVEL`` of level (roll and pitch)."""
    return bool(np.abs(run.tilt).max() <= LEVEL)


def failing(run: Log, static_load: float) -> bool:
    """Whether ``run`` is over the stress-test acceptance (issue 23)."""
    spiked = level(run) and run.normal.max() > PEAK_LOAD_FACTOR * static_load
    return bool(spiked or np.any(run.lift == HOPPING))


def airborne(log: Log) -> np.ndarray:
    """1.0 for each wheel-step without a carrying contact (no contact, or zero normal force)."""
    return ((log.contact <= 0.0) | (log.normal <= 0.0)).astype(float)


def piecewise_constant(phases, dt: float) -> np.ndarray:
    """(N, 2) commands of ``phases`` = ((duration, (tau_R, tau_L)), ...) at step ``dt``."""
    return np.concatenate([np.tile(np.asarray(torque, dtype=float), (int(round(duration / dt)), 1))
                           for duration, torque in phases])


def random_torques(seed: int, limit: float, dt: float) -> np.ndarray:
    """(N, 2) commands uniform in +-``limit``, a new pair every ``RANDOM_HOLD`` s, from ``seed``."""
    hold = int(round(RANDOM_HOLD / dt))
    draws = np.random.default_rng(seed).uniform(-limit, limit, (int(round(RANDOM_DURATION / RANDOM_HOLD)), 2))
    return np.repeat(draws, hold, axis=0)


def loads(dt: float, torque_limit: float, seed: int, random_runs: int) -> tuple[Load, ...]:
    """The three loads of the study (module docstring)."""
    return (
        Load("profile", (piecewise_constant(PROFILE, dt),)),
        Load("turn", (piecewise_constant(TURN, dt),), steady_after=TURN_STEADY_AFTER),
        Load("random", tuple(random_torques(seed + k, torque_limit, dt) for k in range(random_runs))),
    )


def drive(plant: MujocoPlant, commands: np.ndarray, steady_after: float, diagnose: bool = False) -> Log:
    """Run ``commands`` from rest at the origin; keep the steps that start at t >= ``steady_after``.

    ``diagnose`` also records the roll moment, the rise of M and the caster contact (slower: a
    contact-force query per step), for the runs that fail the stress test.
    """
    n = len(commands)
    slip, lateral = np.empty((n + 1, 2)), np.empty(n + 1)  # row k: the state after k steps
    normal, tangent, contact = (np.empty((n, 2)) for _ in range(3))  # row k: the contact of step k
    lift, rebound, tilt = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    lifting_moment, rotation_moment, threshold = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    rise, caster = np.full(n, np.nan), np.full(n, np.nan)
    data = plant.data
    caster_geom = plant.model.geom("caster").id
    obs = plant.reset(np.zeros(3))
    slip[0], lateral[0] = obs.truth.slip_longitudinal, obs.truth.slip_lateral
    height = float(data.qpos[2])
    for k in range(n):
        obs = plant.step(commands[k])
        forces = plant.wheel_contact_forces()  # (normal, tangent 1, tangent 2) of the step just taken
        slip[k + 1], lateral[k + 1] = obs.truth.slip_longitudinal, obs.truth.slip_lateral
        normal[k], contact[k] = obs.truth.normal_force, obs.truth.wheel_contact
        tangent[k] = np.hypot(forces[:, 1], forces[:, 2])
        lift[k], tilt[k], lifting_moment[k] = obs.truth.lift, obs.truth.tilt, plant.lifting_moments
        rebound[k], rotation_moment[k], threshold[k] = plant.rebounding, plant.rotation_moments, plant.tipping_thresholds
        if diagnose:
            rise[k] = data.qpos[2] - height
            caster[k] = float(any(caster_geom in (c.geom1, c.geom2) for c in data.contact))
    first = int(round(steady_after / plant.dt))
    return Log(slip=slip[first + 1:], lateral=lateral[first + 1:], normal=normal[first:], tangent=tangent[first:],
               contact=contact[first:], slip_before=slip[first:-1], lateral_before=lateral[first:-1],
               lift=lift[first:], rebound=rebound[first:], tilt=tilt[first:], lifting_moment=lifting_moment[first:],
               rotation_moment=rotation_moment[first:], threshold=threshold[first:], rise=rise[first:],
               caster=caster[first:])


def summarise(robot: str, name: str, friction: float, runs: list[Log], static_load: float) -> Row:
    """The statistics of the ``runs`` of one load, taken together (``static_load``: one wheel's, [N])."""
    log = Log(*(np.concatenate([getattr(run, f.name) for run in runs]) for f in fields(Log)))
    # The contact point of a wheel on the axle moves with the wheel's longitudinal slip along the
    # heading and with M's lateral slip across it.
    speed = np.hypot(log.slip_before, log.lateral_before[:, None])
    measurable = (log.contact > 0.0) & (log.normal > RATIO_MIN_NORMAL)
    sliding = (speed > SLIDING_SPEED) & measurable
    ratios = log.tangent[sliding] / log.normal[sliding]
    none = ratios.size == 0
    return Row(
        robot=robot, load=name, friction=friction,
        airborne_fraction=float(airborne(log).mean()),
        tipping_fraction=float(np.mean(log.lift == TIPPING)), rebound_fraction=float(log.rebound.mean()),
        hopping_fraction=float(np.mean(log.lift == HOPPING)),
        worst_run_airborne=max(float(airborne(run).mean()) for run in runs),
        peak_normal_force=float(log.normal.max()),
        mean_slip=float(np.abs(log.slip).mean()), max_slip=float(np.abs(log.slip).max()),
        mean_lateral=float(np.abs(log.lateral).mean()), max_lateral=float(np.abs(log.lateral).max()),
        sliding_fraction=float(sliding.mean()),
        ratio_mean=np.nan if none else float(ratios.mean()),
        ratio_min=np.nan if none else float(ratios.min()),
        ratio_max=np.nan if none else float(ratios.max()),
        failing_runs=sum(failing(run, static_load) for run in runs),
        tipping_runs=sum(bool(np.any(run.lift == TIPPING)) for run in runs), runs=len(runs),
    )


def study(plants: dict[tuple[str, float], MujocoPlant], seed: int, random_runs: int) -> tuple[list[Row], list[Verdict]]:
    """One ``Row`` per load, robot and friction level (``plants``: one plant per (robot, mu)), in the order
    of ``loads``, and a ``Verdict`` for each random run that tipped or failed."""
    reference = next(iter(plants.values()))
    rows, verdicts = [], []
    for load in loads(reference.dt, reference.torque_limit, seed, random_runs):
        for (robot, mu), plant in plants.items():
            static_load = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
            runs = [drive(plant, commands, load.steady_after) for commands in load.runs]
            rows.append(summarise(robot, load.name, mu, runs, static_load))
            if load.name == "random":
                verdicts += [verdict(plant, robot, mu, seed + k, commands, run, static_load)
                             for k, (commands, run) in enumerate(zip(load.runs, runs))
                             if failing(run, static_load) or np.any(run.lift == TIPPING)]
    return rows, verdicts


def hop_moment(plant: MujocoPlant, run: Log) -> float:
    """``Verdict.hop_moment_ratio`` of ``run``."""
    hops = np.argwhere(run.lift == HOPPING)
    if hops.size == 0:
        return np.nan
    step, wheel = hops[0]
    start = max(0, step - int(round(TIP_LIFT_WINDOW / plant.dt)))
    moment = run.lifting_moment[start:step + 1, wheel] + np.maximum(run.rotation_moment[start:step + 1, wheel], 0.0)
    return float((moment / run.threshold[start:step + 1, wheel]).max())


def verdict(plant: MujocoPlant, robot: str, mu: float, seed: int, commands: np.ndarray, run: Log,
            static_load: float) -> Verdict:
    """The figures of a random run that tipped or failed; a failing one is driven again with the diagnostics
    of ``drive`` (rise of M, caster contact)."""
    failed = failing(run, static_load)
    detail = drive(plant, commands, 0.0, diagnose=True) if failed else None
    peak_roll, peak_pitch = np.abs(run.tilt).max(axis=0)
    return Verdict(robot, mu, seed, float(airborne(run).mean()), float(np.mean(run.lift == TIPPING)),
                   float(run.rebound.mean()), float(np.mean(run.lift == HOPPING)), float(run.normal.max()) / static_load, float(peak_roll),
                   float(peak_pitch), float(run.lifting_moment.max()) / plant.tipping_moment, failed,
                   hop_moment(plant, run),
                   np.nan if detail is None else float(detail.rise.max()),
                   np.nan if detail is None else float(1.0 - detail.caster.mean()))


def verdict_table(verdicts: list[Verdict]) -> str:
    """``verdicts`` as a markdown table."""
    lines = ["| robot | mu | seed | fails | airborne: tipping (of which rebound) / hopping | peak F_n / static load | peak roll / pitch [deg] "
             "| max lifting moment / tipping moment | with the rotation / threshold, at the first hop | max rise of M [mm] "
             "| caster off the floor |",
             "|" + "---|" * 11]
    lines += [f"| {v.robot} | {v.friction:g} | {v.seed} | {'yes' if v.failed else 'no'} "
              f"| {100 * v.tipping_fraction:.2f} % ({100 * v.rebound_fraction:.2f} %) / {100 * v.hopping_fraction:.2f} % | {v.peak_load_ratio:.1f} "
              f"| {np.degrees(v.peak_roll):.2f} / {np.degrees(v.peak_pitch):.2f} | {v.moment_ratio:.2f} "
              f"| {'-' if np.isnan(v.hop_moment_ratio) else f'{v.hop_moment_ratio:.3f}'} "
              f"| {'-' if np.isnan(v.max_rise) else f'{1e3 * v.max_rise:.2f}'} "
              f"| {'-' if np.isnan(v.wheelie_fraction) else f'{100 * v.wheelie_fraction:.1f} %'} |" for v in verdicts]
    return "\n".join(lines)


def wheel_contact(plant: MujocoPlant) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """solref, solreffriction and solimp of the right wheel's contact: its wheel-floor pair's (models/scene.xml),
    else its geom's (priority 1 beats the floor; solreffriction (0, 0): the friction rows take solref)."""
    model = plant.model
    wheel = model.geom("wheel_right").id
    pairs = [k for k in range(model.npair) if wheel in (model.pair_geom1[k], model.pair_geom2[k])]
    if pairs:
        return model.pair_solref[pairs[0]], model.pair_solreffriction[pairs[0]], model.pair_solimp[pairs[0]]
    return model.geom_solref[wheel], np.zeros(2), model.geom_solimp[wheel]


def settings(plant: MujocoPlant) -> str:
    """The contact settings of the compiled model, as measured."""
    model = plant.model
    cone = "elliptic" if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal"
    solref, solreffriction, solimp = wheel_contact(plant)

    def numbers(values) -> str:
        return " ".join(f"{v:g}" for v in values)

    return (f"cone {cone}, impratio {model.opt.impratio:g}, noslip_iterations {model.opt.noslip_iterations}, "
            f"wheel solref {numbers(solref)}, solreffriction {numbers(solreffriction)}, solimp {numbers(solimp)}, "
            f"dt {plant.dt * 1e3:g} ms, torque limit {plant.torque_limit:g} N m, "
            f"friction reference capped at {SLIP_REFERENCE_CAP:g} m/s")


def table(rows: list[Row]) -> str:
    """``rows`` as a markdown table."""
    lines = [
        "| robot | load | mu | airborne: all (worst run) | tipping (of which rebound) / hopping | peak F_n [N] "
        "| \\|long. slip\\| mean / max [m/s] | \\|lateral slip\\| mean / max [m/s] | sliding "
        "| F_t / F_n sliding: mean (min-max) | runs tipping | runs failing |",
        "|" + "---|" * 12,
    ]
    for row in rows:
        ratio = "-" if np.isnan(row.ratio_mean) else f"{row.ratio_mean:.4f} ({row.ratio_min:.4f}-{row.ratio_max:.4f})"
        lines.append(
            f"| {row.robot} | {row.load} | {row.friction:g} "
            f"| {100 * row.airborne_fraction:.1f} % ({100 * row.worst_run_airborne:.1f} %) "
            f"| {100 * row.tipping_fraction:.2f} % ({100 * row.rebound_fraction:.3f} %) / {100 * row.hopping_fraction:.3f} % | {row.peak_normal_force:.0f} "
            f"| {row.mean_slip:.4f} / {row.max_slip:.4f} | {row.mean_lateral:.4f} / {row.max_lateral:.4f} "
            f"| {100 * row.sliding_fraction:.1f} % | {ratio} | {row.tipping_runs} / {row.runs} | {row.failing_runs} / {row.runs} |")
    return "\n".join(lines)


RIG_XML = """
<mujoco>
  <option timestep="{dt}" integrator="implicitfast" cone="{cone}" impratio="{impratio}"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="carriage" pos="0 0 {radius}">
      <joint name="height" type="slide" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{carriage_mass}" diaginertia="1 1 1"/>
      <body name="wheel">
        <joint name="spin" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="{wheel_mass}" diaginertia="{i_diameter} {i_spin} {i_diameter}"/>
        <geom name="wheel" type="sphere" size="{radius}" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <contact>
    <pair geom1="floor" geom2="wheel" condim="3" friction="{mu} {mu} 0.005 0.0001 0.0001" solref="{solref}"
          solreffriction="{solreffriction}" solimp="{solimp}"/>
  </contact>
  <sensor><contact geom1="wheel" num="1" data="found force" reduce="mindist"/></sensor>
</mujoco>
"""
RIG_RAMP = 1.0  # [s] the sliding speed ramps from 0 to v over this time, then is held
RIG_DURATION = 2.0  # [s]
RIG_SPEEDS = tuple(0.25 * 1.25**k for k in range(40))  # [m/s] geometric grid, 0.25 to ~1500


def rig_model(plant: MujocoPlant, mu: float) -> mujoco.MjModel:
    """The single-wheel rig with ``plant``'s contact settings, time step and static wheel load."""
    model = plant.model
    solref, solreffriction, solimp = wheel_contact(plant)
    params = plant.params
    load = float(plant.reset(np.zeros(3)).truth.normal_force.mean())
    gravity = float(np.linalg.norm(model.opt.gravity))
    return mujoco.MjModel.from_xml_string(RIG_XML.format(
        dt=plant.dt, cone="elliptic" if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal",
        impratio=model.opt.impratio, radius=params.wheel_radius, carriage_mass=load / gravity - params.m_wheel,
        wheel_mass=params.m_wheel, i_diameter=params.i_wheel_diameter, i_spin=params.i_wheel_spin, mu=mu,
        solref=" ".join(f"{v:.17g}" for v in solref), solreffriction=" ".join(f"{v:.17g}" for v in solreffriction),
        solimp=" ".join(f"{v:.17g}" for v in solimp)))


def rig_lifts(model: mujoco.MjModel, speed: float) -> bool:
    """Whether the rig's wheel, sliding at ``speed`` (ramped), loses the floor or exceeds the peak bound."""
    data = mujoco.MjData(model)
    dt = model.opt.timestep
    for _ in range(int(round(SETTLE_TIME / dt))):
        mujoco.mj_step(model, data)
    load = float(data.sensordata[1])
    ramp, steps = int(round(RIG_RAMP / dt)), int(round(RIG_DURATION / dt))
    radius = float(model.geom_size[model.geom("wheel").id, 0])
    lifted = 0
    for k in range(steps):
        # Prescribing the spin rate each step slides the contact at a known speed without the huge
        # tangential accelerations a stiff servo would add to the friction rows.
        data.qvel[1] = -speed / radius * min(1.0, k / ramp)
        mujoco.mj_step(model, data)
        if data.sensordata[0] <= 0.0 or data.sensordata[1] <= 0.0:
            lifted += 1
        if data.sensordata[1] > PEAK_LOAD_FACTOR * load:
            return True
    return lifted > MAX_AIRBORNE * steps


def rig_threshold(plant: MujocoPlant, mu: float) -> float:
    """Smallest mu x v of ``RIG_SPEEDS`` at which the rig lifts (inf if none does)."""
    model = rig_model(plant, mu)
    return next((mu * v for v in RIG_SPEEDS if rig_lifts(model, v)), np.inf)


def rig_prediction(plant: MujocoPlant) -> float:
    """1.5 w / (B dt^2): the mu x v at which the cone's normal push becomes an unstable spring (linear solimp)."""
    (timeconst, _), solreffriction, (dmin, dmax, width, _, power) = wheel_contact(plant)
    if timeconst <= 0.0 or np.any(solreffriction != 0.0) or dmin == dmax:
        return np.nan  # the fit is for a linear ramp with the standard solref shared by all rows
    damping = 2.0 / (dmax * timeconst)
    return 1.5 * width / (damping * plant.dt**2) if power == 1.0 else np.nan  # fitted 1.5 (docs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_RANDOM_RUNS} random run per friction level instead of {RANDOM_RUNS}")
    parser.add_argument("--frictions", type=float, nargs="+", default=FRICTIONS, help="friction levels mu")
    parser.add_argument("--seed", type=int, default=0, help="random run k uses seed + k")
    parser.add_argument("--model", type=Path, default=None, help="MJCF scene (default: the shipped models/scene.xml)")
    parser.add_argument("--torque-limit", type=float, default=STRESS_TORQUE_LIMIT,
                        help="wheel torque limit of the plants and bound of the random torques [N m]")
    parser.add_argument("--robots", nargs="+", choices=tuple(ROBOTS), default=tuple(ROBOTS),
                        help="robot variants: table1 (IW = 0.1 kg m^2) and disc (wmr_mj.params.disc_wheels)")
    parser.add_argument("--wheel", action="store_true", help="also run the single-wheel rig (minimal reproduction)")
    args = parser.parse_args()
    if not (np.isfinite(args.torque_limit) and args.torque_limit > 0.0):
        parser.error(f"--torque-limit {args.torque_limit}: expected a positive torque [N m]")
    if any(not np.isfinite(mu) or mu < 0.0 for mu in args.frictions):
        parser.error(f"--frictions {args.frictions}: expected finite friction coefficients >= 0")
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: expected a seed >= 0")
    random_runs = QUICK_RANDOM_RUNS if args.quick else RANDOM_RUNS

    start = time.perf_counter()
    plants = {(robot, mu): MujocoPlant(Terrain(floor_friction=mu, wheel_friction=(mu, mu)), params=ROBOTS[robot],
                                       torque_limit=args.torque_limit, model_path=args.model)
              for robot in dict.fromkeys(args.robots) for mu in dict.fromkeys(args.frictions)}
    rows, verdicts = study(plants, args.seed, random_runs)
    reference = next(iter(plants.values()))
    print(f"MujocoPlant, {args.model or 'shipped models'}: {settings(reference)}")
    print(f"random: {random_runs} run(s) of {RANDOM_DURATION:g} s, seeds {args.seed}-{args.seed + random_runs - 1}, "
          f"uniform in +-torque limit, held {RANDOM_HOLD:g} s; turn measured after {TURN_STEADY_AFTER:g} s; "
          f"sliding: contact point faster than {SLIDING_SPEED:g} m/s")
    print()
    print(table(rows))
    failing = sum(row.failing_runs for row in rows if row.load == "random")
    total = sum(row.runs for row in rows if row.load == "random")
    tipped = sum(row.tipping_runs for row in rows if row.load == "random")
    print(f"\nstress test: {failing} of {total} random runs with a hopping wheel-step or, with the chassis within "
          f"{np.degrees(LEVEL):g} deg of level, a normal-force peak above {PEAK_LOAD_FACTOR:g}x the static wheel load; "
          f"{tipped} runs tip (tipping moment {reference.tipping_moment:.1f} N m)"
          f"{':' if verdicts else ''}\n")
    if verdicts:
        print(verdict_table(verdicts))
    if args.wheel:
        plant = next(iter(plants.values()))
        print(f"\nsingle-wheel rig: lifts at mu x v = "
              + ", ".join(f"{rig_threshold(plant, mu):.3g} m/s (mu {mu:g})" for mu in args.frictions)
              + (f"; predicted {prediction:.3g} m/s" if np.isfinite(prediction := rig_prediction(plant)) else ""))
    print(f"\n({time.perf_counter() - start:.1f} s)")


if __name__ == "__main__":
    main()
