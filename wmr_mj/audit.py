"""Audit: is the MuJoCo model the robot of the analytic model? (``wmr-mj audit``)

Three comparisons, for the MuJoCo model as loaded and the eq (4) terms of ``params``:

1. Mass matrix. MuJoCo's joint-space mass matrix projected to wheel coordinates through the no-slip
   map qvel = J(theta) nu (base velocity from eqs 1-3 with zero slip, wheel hinges = nu):
   M_w = J^T M_mj J, at several headings, beside the derived and printed M.
2. Coriolis coefficient. With qacc = J nu' + J' nu, projecting MuJoCo's equations of motion with J^T
   removes the (workless) rolling-contact forces and leaves B(w) nu = J^T (M_mj J' nu + c(q, qvel)),
   c = qfrc_bias without gravity. c_B is the least-squares fit of c_B w (nu_L, -nu_R) over states
   with yaw rate.
3. Drift. Each analytic variant and MuJoCo run the same open-loop torque profile at friction 1
   (``OPEN_LOOP_PROFILE``); the distance between the two positions of M, at the end and its maximum.
4. Friction-limited slip (``slip: friction``, ``wmr_mj.plants.friction``) against MuJoCo under the
   same profile where the wheels slide: floor friction 0.2, and the ice band of ``ice_patch``
   (friction 0.02, x = 36..42 m, start at x = 35.5 m); the gap between the two positions of M after
   5 s, with load transfer and with static loads (the difference is the load-transfer effect).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from wmr_mj import resources
from wmr_mj.params import MODEL_VARIANTS, RobotParams, wheel_dynamics
from wmr_mj.plants.analytic import AnalyticPlant
from wmr_mj.plants.base import Plant
from wmr_mj.plants.friction import FrictionPlant
from wmr_mj.plants.mujoco import MujocoPlant
from wmr_mj.plants.terrain import FrictionPatch, Terrain

# Relative error allowed between MuJoCo's projected mass matrix (and identified c_B) and the
# derived terms. The projection is exact algebra on the model's own inertias (measured 1e-16 on
# models/wmr.xml), so anything above round-off means an inertia in the MJCF differs from Table 1.
INERTIA_TOLERANCE = 1e-6
CORIOLIS_TOLERANCE = 1e-6
# Position drift allowed after the open-loop profile, end and peak [m]. MuJoCo's soft contact
# (solref 0.004 s) sinks the wheels ~mm and creeps sideways in turns: shared/notes/mujoco.md
# measures 3 mm over 5 s from that alone. A centimetre is beyond any contact effect and below what
# any misprinted term of eq (4) produces (the printed model is metres off).
DRIFT_TOLERANCE = 0.01

# (duration [s], (right, left) torque [N m]) segments: forward, turn, coast (shared/notes/paper.md).
OPEN_LOOP_PROFILE: tuple[tuple[float, tuple[float, float]], ...] = (
    (2.0, (2.0, 2.0)),
    (1.0, (2.0, -2.0)),
    (2.0, (0.0, 0.0)),
)
AUDIT_HEADINGS: tuple[float, ...] = (0.0, 0.7, 2.1, -2.8)
# Sliding cases of the friction-slip comparison: name -> (terrain, start pose). The ice band is
# that of scenarios/ice_patch.yaml; the profile's forward part carries M onto it.
FRICTION_CASES: dict[str, tuple[Terrain, tuple[float, float, float]]] = {
    "floor friction 0.2": (Terrain(floor_friction=0.2, wheel_friction=(0.2, 0.2)), (0.0, 0.0, 0.0)),
    "ice band 0.02": (Terrain(patches=(FrictionPatch((36.0, 42.0), (-100.0, 100.0), 0.02),)), (35.5, 0.0, 0.0)),
}
# Aim of issue 14 for the gap after the profile's 5 s [m] (reported, not a verdict of the audit).
FRICTION_GAP_AIM = 0.05
# Wheel-rate pairs (nu_R, nu_L) [rad/s] at which c_B is identified: each has a yaw rate.
CORIOLIS_PROBES: tuple[tuple[float, float], ...] = ((3.0, -1.0), (-2.0, 5.0), (4.0, 1.0))


def open_loop_torques(dt: float) -> np.ndarray:
    """The ``OPEN_LOOP_PROFILE`` sampled at every step of ``dt``, (N, 2) [N m]."""
    blocks = [np.tile(torque, (round(duration / dt), 1)) for duration, torque in OPEN_LOOP_PROFILE]
    return np.concatenate(blocks).astype(float)


@dataclass(frozen=True)
class Drift:
    """Distance between the analytic and the MuJoCo position of M over the profile [m]."""

    final: float
    peak: float


@dataclass(frozen=True)
class AuditReport:
    """The audit's numbers and verdict.

    Attributes
    ----------
    model_path : MJCF file audited.
    headings : headings [rad] of the mass-matrix comparison.
    mujoco_inertia : (H, 2, 2) MuJoCo's projected mass matrix at each heading [kg m^2].
    inertia : variant -> (2, 2) analytic M [kg m^2].
    inertia_error : variant -> max over headings of max|M_mj - M| / max|M|.
    mujoco_coriolis : c_B identified from MuJoCo [kg m^2].
    coriolis_fit_residual : relative residual of the skew fit (0 when MuJoCo's velocity-product
        forces are exactly of the form B(w) nu).
    coriolis : variant -> analytic c_B [kg m^2].
    coriolis_error : variant -> |c_B,mj - c_B| / |c_B,mj|.
    drift : variant -> drift under ``OPEN_LOOP_PROFILE``.
    friction_gap : case of ``FRICTION_CASES`` -> (gap with load transfer, gap with static loads)
        between the friction-slip plant and MuJoCo after the profile [m].
    variant_ok : variant -> whether that variant agrees with MuJoCo within every tolerance.
    ok : whether ``derived`` agrees with MuJoCo (the exit status of ``wmr-mj audit``).
    """

    model_path: str
    headings: tuple[float, ...]
    mujoco_inertia: np.ndarray
    inertia: dict[str, np.ndarray]
    inertia_error: dict[str, float]
    mujoco_coriolis: float
    coriolis_fit_residual: float
    coriolis: dict[str, float]
    coriolis_error: dict[str, float]
    drift: dict[str, Drift]
    variant_ok: dict[str, bool]
    ok: bool
    friction_gap: dict[str, tuple[float, float]]

    def format(self) -> str:
        """A plain-text table of the audit."""
        lines = [f"wmr-mj audit of {self.model_path}", "", "Mass matrix in wheel coordinates [kg m^2] (m11 m12 / m21 m22)"]
        for heading, m in zip(self.headings, self.mujoco_inertia):
            lines.append(f"  {'mujoco @ ' + format(heading, '+.2f') + ' rad':<22}{_matrix(m)}")
        for variant in MODEL_VARIANTS:
            lines.append(f"  {variant:<22}{_matrix(self.inertia[variant])}   rel. error {self.inertia_error[variant]:.2e}")
        lines += ["", "Coriolis coefficient c_B of B(w) = c_B w [[0, 1], [-1, 0]] [kg m^2]",
                  f"  {'mujoco (identified)':<22}{self.mujoco_coriolis:10.6f}   skew-fit residual {self.coriolis_fit_residual:.1e}"]
        for variant in MODEL_VARIANTS:
            lines.append(f"  {variant:<22}{self.coriolis[variant]:10.6f}   rel. error {self.coriolis_error[variant]:.2e}")
        profile = ", ".join(f"({t[0]:g}, {t[1]:g}) N m for {d:g} s" for d, t in OPEN_LOOP_PROFILE)
        lines += ["", f"Drift from MuJoCo at friction 1, open loop: {profile}",
                  f"  {'variant':<22}{'final [m]':>10}{'peak [m]':>10}   verdict"]
        for variant in MODEL_VARIANTS:
            d = self.drift[variant]
            verdict = "agrees" if self.variant_ok[variant] else "OFF"
            lines.append(f"  {variant:<22}{d.final:10.4f}{d.peak:10.4f}   {verdict}")
        lines += ["", "Friction-limited slip (slip: friction) against MuJoCo, same profile, gap of M after it",
                  f"  {'case':<22}{'load transfer [m]':>18}{'static loads [m]':>18}   aim {FRICTION_GAP_AIM} m"]
        for case, (transfer, static) in self.friction_gap.items():
            lines.append(f"  {case:<22}{transfer:18.4f}{static:18.4f}   {'within' if transfer <= FRICTION_GAP_AIM else 'over'}")
        lines += ["", f"Tolerances: mass matrix and c_B {INERTIA_TOLERANCE:.0e} relative, drift {DRIFT_TOLERANCE} m.",
                  "Result: " + ("OK, MuJoCo and the derived model are the same robot" if self.ok
                                else "FAIL, MuJoCo and the derived model disagree")]
        return "\n".join(lines)


def _matrix(m: np.ndarray) -> str:
    return f"{m[0, 0]:9.6f} {m[0, 1]:9.6f} / {m[1, 0]:9.6f} {m[1, 1]:9.6f}"


def _no_slip_map(model: mujoco.MjModel, params: RobotParams, theta: float) -> tuple[np.ndarray, np.ndarray]:
    """J (nv, 2) with qvel = J nu, and dJ/dtheta, for the free base and the two wheel hinges."""
    r, b = params.wheel_radius, params.half_track
    root, right, left = (model.joint(name).dofadr[0] for name in ("root", "wheel_right", "wheel_left"))
    c, s = math.cos(theta), math.sin(theta)
    j = np.zeros((model.nv, 2))
    dj = np.zeros((model.nv, 2))
    # Free joint: world linear velocity of the body origin M, then body-frame angular velocity.
    j[root + 0] = (c * r / 2, c * r / 2)
    j[root + 1] = (s * r / 2, s * r / 2)
    j[root + 5] = (r / (2 * b), -r / (2 * b))
    j[right, 0] = j[left, 1] = 1.0
    dj[root + 0] = (-s * r / 2, -s * r / 2)
    dj[root + 1] = (c * r / 2, c * r / 2)
    return j, dj


def _place(model: mujoco.MjModel, data: mujoco.MjData, theta: float) -> None:
    """Base level at wheel height, heading ``theta``, wheels at angle 0."""
    mujoco.mj_resetData(model, data)
    root = model.joint("root").qposadr[0]
    data.qpos[root:root + 7] = (0.0, 0.0, model.body("base").pos[2], math.cos(theta / 2), 0.0, 0.0, math.sin(theta / 2))


def projected_inertia(model: mujoco.MjModel, params: RobotParams, theta: float) -> np.ndarray:
    """J^T M_mj J at heading ``theta`` [kg m^2]."""
    data = mujoco.MjData(model)
    _place(model, data, theta)
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    j, _ = _no_slip_map(model, params, theta)
    return j.T @ full @ j


def identified_coriolis(model: mujoco.MjModel, params: RobotParams, theta: float = 0.7) -> tuple[float, float]:
    """c_B fitted to J^T (M_mj J' nu + c) over ``CORIOLIS_PROBES``, and the relative fit residual."""
    data = mujoco.MjData(model)
    r, b = params.wheel_radius, params.half_track
    j, dj = _no_slip_map(model, params, theta)
    full = np.zeros((model.nv, model.nv))
    _place(model, data, theta)
    mujoco.mj_forward(model, data)
    mujoco.mj_fullM(model, data, full)
    gravity_only = data.qfrc_bias.copy()  # bias at zero velocity: gravity, removed below
    forces, patterns = [], []
    for nu in map(np.array, CORIOLIS_PROBES):
        yaw_rate = r * (nu[0] - nu[1]) / (2 * b)
        data.qvel[:] = j @ nu
        mujoco.mj_forward(model, data)
        forces.append(j.T @ (full @ (dj @ nu) * yaw_rate + data.qfrc_bias - gravity_only))
        patterns.append(yaw_rate * np.array([nu[1], -nu[0]]))
    y, p = np.concatenate(forces), np.concatenate(patterns)
    coefficient = float(y @ p / (p @ p))
    return coefficient, float(np.linalg.norm(y - coefficient * p) / np.linalg.norm(y))


def open_loop_positions(plant: Plant, torques: np.ndarray, start: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Position of M after each step of ``torques`` from rest at ``start`` (default the origin), (N, 2) [m]."""
    plant.reset(np.asarray(start, dtype=float))
    out = np.empty((len(torques), 2))
    for k, torque in enumerate(torques):
        out[k] = plant.step(torque).sensed.pose[:2]
    return out


def audit_report(params: RobotParams = RobotParams(), model_path: str | Path | None = None) -> AuditReport:
    """Compare the MuJoCo model at ``model_path`` (default: the shipped scene) with eq (4) of ``params``.

    Raises
    ------
    ValueError
        If ``params`` is not a ``RobotParams``.
    """
    if not isinstance(params, RobotParams):
        raise ValueError(f"audit_report: params = {params!r}: expected a RobotParams")
    path = Path(model_path) if model_path is not None else resources.model_path()
    # Friction 1 everywhere (Terrain's default): the profile's 2 N m stays far inside traction.
    mj_plant = MujocoPlant(Terrain(), params=params, torque_limit=math.inf, model_path=path)
    model = mj_plant.model  # the model as loaded, with params written in
    mj_inertia = np.array([projected_inertia(model, params, theta) for theta in AUDIT_HEADINGS])
    mj_coriolis, residual = identified_coriolis(model, params)
    torques = open_loop_torques(mj_plant.dt)
    mj_positions = open_loop_positions(mj_plant, torques)
    inertia, inertia_error, coriolis, coriolis_error, drift, variant_ok = {}, {}, {}, {}, {}, {}
    for variant in MODEL_VARIANTS:
        dyn = wheel_dynamics(params, variant)
        inertia[variant] = dyn.inertia
        inertia_error[variant] = float(np.max(np.abs(mj_inertia - dyn.inertia)) / np.max(np.abs(dyn.inertia)))
        coriolis[variant] = dyn.coriolis_coefficient
        coriolis_error[variant] = abs(mj_coriolis - dyn.coriolis_coefficient) / abs(mj_coriolis)
        plant = AnalyticPlant(params=params, variant=variant, dt=mj_plant.dt, torque_limit=math.inf)
        distance = np.hypot(*(open_loop_positions(plant, torques) - mj_positions).T)
        drift[variant] = Drift(final=float(distance[-1]), peak=float(distance.max()))
        variant_ok[variant] = (inertia_error[variant] <= INERTIA_TOLERANCE and coriolis_error[variant] <= CORIOLIS_TOLERANCE
                               and drift[variant].final <= DRIFT_TOLERANCE and drift[variant].peak <= DRIFT_TOLERANCE)
    return AuditReport(
        model_path=str(path), headings=AUDIT_HEADINGS, mujoco_inertia=mj_inertia, inertia=inertia,
        inertia_error=inertia_error, mujoco_coriolis=mj_coriolis, coriolis_fit_residual=residual,
        coriolis=coriolis, coriolis_error=coriolis_error, drift=drift, variant_ok=variant_ok,
        ok=variant_ok["derived"], friction_gap=friction_gaps(params, path, torques),
    )


def friction_gaps(params: RobotParams, model_path: Path, torques: np.ndarray) -> dict[str, tuple[float, float]]:
    """Gap of M after ``torques`` between MuJoCo and the friction-slip plant (with, without load transfer)."""
    gaps = {}
    for case, (terrain, start) in FRICTION_CASES.items():
        mujoco_end = open_loop_positions(MujocoPlant(terrain, params=params, torque_limit=math.inf,
                                                     model_path=model_path), torques, start)[-1]
        gaps[case] = tuple(
            float(np.hypot(*(open_loop_positions(FrictionPlant(terrain, params=params, torque_limit=math.inf,
                                                                load_transfer=transfer), torques, start)[-1]
                             - mujoco_end)))
            for transfer in (True, False))
    return gaps


def main(argv: Sequence[str] | None = None) -> int:
    """Print the audit; 0 when MuJoCo and the derived model agree, 1 otherwise."""
    parser = argparse.ArgumentParser(prog="wmr-mj audit", description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, help="MJCF file to audit (default: the shipped scene)")
    args = parser.parse_args(argv)
    report = audit_report(model_path=args.model)
    print(report.format())
    return 0 if report.ok else 1
