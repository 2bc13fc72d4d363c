"""Contact study of the shipped MuJoCo plant: slip, hopping and the Coulomb ratio against friction.

    python benchmarks/contact_study.py [--quick] [--frictions 1 0.5 0.2 0.05] [--seed 0] [--model SCENE.xml]

For each friction level mu (floor and both wheels set to mu, so every wheel-floor pair has mu),
``MujocoPlant`` is driven open loop, from rest at the origin, by three loads:

- ``profile``: the notes' open-loop profile, (2, 2) N m for 2 s, (2, -2) N m for 1 s, coast to 5 s;
- ``turn``: a steady (3, 1) N m turn for 3 s, measured after 1 s (the creep of a rolling wheel);
- ``random``: torques uniform in +-``torque_limit`` per wheel, a new draw every 0.2 s, 4 s per run,
  run k drawn from ``numpy.random.default_rng(seed + k)`` (10 runs, ``--quick``: 1).

Printed per load and mu (a markdown table): airborne fraction of wheel-steps (all runs, and the
worst run), peak normal force, mean and max |longitudinal slip|, mean and max |lateral slip| of M,
the fraction of wheel-steps that slide, and friction/normal (|tangent force| / normal force) over
the sliding wheel-steps. The contact settings the numbers belong to (cone, impratio, solref,
solimp, dt) are read from the compiled model and printed above the table. The shipped models are
used unless ``--model`` names another MJCF scene (with the layout ``MujocoPlant`` requires), to
compare contact settings. docs/mujoco_plant.md shows the output for the shipped models.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass, fields
from pathlib import Path

import mujoco
import numpy as np

from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.terrain import Terrain

FRICTIONS = (1.0, 0.5, 0.2, 0.05)
# The notes' open-loop profile (shared/notes/paper.md): straight, spin turn, coast.
PROFILE = ((2.0, (2.0, 2.0)), (1.0, (2.0, -2.0)), (2.0, (0.0, 0.0)))
TURN = ((3.0, (3.0, 1.0)),)
TURN_STEADY_AFTER = 1.0  # [s]: the turn's speed has settled by then (creep, not the start transient)
RANDOM_HOLD = 0.2  # [s] each random torque pair is held
RANDOM_DURATION = 4.0  # [s] per random run
RANDOM_RUNS, QUICK_RANDOM_RUNS = 10, 1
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


@dataclass(frozen=True)
class Row:
    """The statistics of one load at one friction level (slips in m/s, forces in N)."""

    load: str
    friction: float
    airborne_fraction: float  # of all wheel-steps of all runs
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


def drive(plant: MujocoPlant, commands: np.ndarray, steady_after: float) -> Log:
    """Run ``commands`` from rest at the origin; keep the steps that start at t >= ``steady_after``."""
    n = len(commands)
    slip, lateral = np.empty((n + 1, 2)), np.empty(n + 1)  # row k: the state after k steps
    normal, tangent, contact = (np.empty((n, 2)) for _ in range(3))  # row k: the contact of step k
    obs = plant.reset(np.zeros(3))
    slip[0], lateral[0] = obs.truth.slip_longitudinal, obs.truth.slip_lateral
    for k in range(n):
        obs = plant.step(commands[k])
        forces = plant.wheel_contact_forces()  # (normal, tangent 1, tangent 2) of the step just taken
        slip[k + 1], lateral[k + 1] = obs.truth.slip_longitudinal, obs.truth.slip_lateral
        normal[k], contact[k] = obs.truth.normal_force, obs.truth.wheel_contact
        tangent[k] = np.hypot(forces[:, 1], forces[:, 2])
    first = int(round(steady_after / plant.dt))
    return Log(slip=slip[first + 1:], lateral=lateral[first + 1:], normal=normal[first:], tangent=tangent[first:],
               contact=contact[first:], slip_before=slip[first:-1], lateral_before=lateral[first:-1])


def summarise(name: str, friction: float, runs: list[Log]) -> Row:
    """The statistics of the ``runs`` of one load, taken together."""
    log = Log(*(np.concatenate([getattr(run, f.name) for run in runs]) for f in fields(Log)))
    # The contact point of a wheel on the axle moves with the wheel's longitudinal slip along the
    # heading and with M's lateral slip across it.
    speed = np.hypot(log.slip_before, log.lateral_before[:, None])
    measurable = (log.contact > 0.0) & (log.normal > RATIO_MIN_NORMAL)
    sliding = (speed > SLIDING_SPEED) & measurable
    ratios = log.tangent[sliding] / log.normal[sliding]
    none = ratios.size == 0
    return Row(
        load=name, friction=friction,
        airborne_fraction=float(1.0 - log.contact.mean()),
        worst_run_airborne=max(float(1.0 - run.contact.mean()) for run in runs),
        peak_normal_force=float(log.normal.max()),
        mean_slip=float(np.abs(log.slip).mean()), max_slip=float(np.abs(log.slip).max()),
        mean_lateral=float(np.abs(log.lateral).mean()), max_lateral=float(np.abs(log.lateral).max()),
        sliding_fraction=float(sliding.mean()),
        ratio_mean=np.nan if none else float(ratios.mean()),
        ratio_min=np.nan if none else float(ratios.min()),
        ratio_max=np.nan if none else float(ratios.max()),
    )


def study(plants: dict[float, MujocoPlant], seed: int, random_runs: int) -> list[Row]:
    """One ``Row`` per load and friction level (``plants``: one plant per mu), in the order of ``loads``."""
    reference = next(iter(plants.values()))
    rows = []
    for load in loads(reference.dt, reference.torque_limit, seed, random_runs):
        for mu, plant in plants.items():
            rows.append(summarise(load.name, mu, [drive(plant, commands, load.steady_after) for commands in load.runs]))
    return rows


def settings(plant: MujocoPlant) -> str:
    """The contact settings of the compiled model, as measured (wheel geoms set the contact: priority 1)."""
    model = plant.model
    wheel = model.geom("wheel_right").id
    cone = "elliptic" if model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal"

    def numbers(values) -> str:
        return " ".join(f"{v:g}" for v in values)

    return (f"cone {cone}, impratio {model.opt.impratio:g}, noslip_iterations {model.opt.noslip_iterations}, "
            f"wheel solref {numbers(model.geom_solref[wheel])}, solimp {numbers(model.geom_solimp[wheel])}, "
            f"dt {plant.dt * 1e3:g} ms, torque limit {plant.torque_limit:g} N m")


def table(rows: list[Row]) -> str:
    """``rows`` as a markdown table."""
    lines = [
        "| load | mu | airborne: all (worst run) | peak F_n [N] | \\|long. slip\\| mean / max [m/s] "
        "| \\|lateral slip\\| mean / max [m/s] | sliding | F_t / F_n sliding: mean (min-max) |",
        "|" + "---|" * 8,
    ]
    for row in rows:
        ratio = "-" if np.isnan(row.ratio_mean) else f"{row.ratio_mean:.4f} ({row.ratio_min:.4f}-{row.ratio_max:.4f})"
        lines.append(
            f"| {row.load} | {row.friction:g} "
            f"| {100 * row.airborne_fraction:.1f} % ({100 * row.worst_run_airborne:.1f} %) | {row.peak_normal_force:.0f} | {row.mean_slip:.4f} / {row.max_slip:.4f} "
            f"| {row.mean_lateral:.4f} / {row.max_lateral:.4f} | {100 * row.sliding_fraction:.1f} % | {ratio} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help=f"{QUICK_RANDOM_RUNS} random run per friction level instead of {RANDOM_RUNS}")
    parser.add_argument("--frictions", type=float, nargs="+", default=FRICTIONS, help="friction levels mu")
    parser.add_argument("--seed", type=int, default=0, help="random run k uses seed + k")
    parser.add_argument("--model", type=Path, default=None, help="MJCF scene (default: the shipped models/scene.xml)")
    args = parser.parse_args()
    if any(not np.isfinite(mu) or mu < 0.0 for mu in args.frictions):
        parser.error(f"--frictions {args.frictions}: expected finite friction coefficients >= 0")
    if args.seed < 0:
        parser.error(f"--seed {args.seed}: expected a seed >= 0")
    random_runs = QUICK_RANDOM_RUNS if args.quick else RANDOM_RUNS

    start = time.perf_counter()
    plants = {mu: MujocoPlant(Terrain(floor_friction=mu, wheel_friction=(mu, mu)), model_path=args.model)
              for mu in dict.fromkeys(args.frictions)}
    rows = study(plants, args.seed, random_runs)
    elapsed = time.perf_counter() - start
    print(f"MujocoPlant, {args.model or 'shipped models'}: {settings(next(iter(plants.values())))}")
    print(f"random: {random_runs} run(s) of {RANDOM_DURATION:g} s, seeds {args.seed}-{args.seed + random_runs - 1}, "
          f"uniform in +-torque limit, held {RANDOM_HOLD:g} s; turn measured after {TURN_STEADY_AFTER:g} s; "
          f"sliding: contact point faster than {SLIDING_SPEED:g} m/s")
    print()
    print(table(rows))
    print(f"\n({elapsed:.1f} s)")


if __name__ == "__main__":
    main()
