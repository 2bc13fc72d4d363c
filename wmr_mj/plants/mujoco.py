"""The MuJoCo plant: the Table 1 robot of ``models/`` on a ``Terrain``, behind the ``Plant`` interface.

Physics choices (measured in ``docs/mujoco_plant.md``):

- Friction: one floor plane; each wheel touches it through an explicit contact pair of
  ``models/scene.xml`` (a tyre-like normal law with friction rows of their own, issue 23), whose
  friction is the contact's (a model without pairs: the wheel geom's, by its higher ``priority``).
  Before every step the plant sets it to
  ``terrain.pair_friction(wheel, ground point)`` (the smaller of wheel and surface), the ground
  point being the wheel centre projected on the floor at the state the step starts from, which is
  the state MuJoCo's collision detection uses. A wheel crossing a patch edge therefore has exactly
  one contact whose friction switches at one step. Patches are drawn as visual-only boxes.
- Slope: the floor plane is inclined by ``Slope.angle`` (steepest descent along
  ``Slope.downhill_heading`` of the floor frame), gravity stays vertical, and the patches lie on the
  plane. The plant reports poses and velocities in the floor frame (x, y on the plane, z its
  normal): it rotates qpos/qvel into it each step (only when inclined), so the in-plane gravity is
  ``Slope.downhill_acceleration()``, what the analytic plant applies.
- Input disturbance tau_d of eq (4) (M nu' + ... + tau_d = tau) enters as the generalized force
  -tau_d(t) on the two wheel joints, t the time at the start of the step.

Timing of the observation after ``step``: pose, velocities, wheel states and slip describe the
new state (read from qpos/qvel); normal force and contact describe the contact that acted during
the step just taken (MuJoCo computes contact forces at the state the step starts from).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from controllers import compiled
from wmr_mj.params import RobotParams
from wmr_mj.plants.base import DEFAULT_TORQUE_LIMIT, HOPPING, ON_FLOOR, SIZE, TIPPING, Observation
from wmr_mj.plants.payload import Payload, combined_platform
from wmr_mj.resources import model_path as shipped_model_path
from wmr_mj.plants.terrain import Slope, Terrain

WHEELS = ("wheel_right", "wheel_left")  # body, joint and collision geom names, in (right, left) order
MOTORS = ("right", "left")
CONTACT_SENSORS = ("wheel_right_contact", "wheel_left_contact")
CONTACT_SENSOR_SIZE = 4  # found, normal force, tangent force 1, tangent force 2

# Roll and pitch inertia of the platform as fractions of its yaw inertia IG (not in Table 1: the
# plate of models/wmr.xml, Ixx + Iyy = Izz); kept when IG is overridden.
PLATFORM_ROLL_FRACTION = 0.4
PLATFORM_PITCH_FRACTION = 0.6

# Settling time at construction: the contact time constant is 4 ms, so 0.3 s is ~75 of them.
SETTLE_TIME = 0.3

# Slip speed [m/s] above which the friction rows of a wheel's contact see this speed instead of the
# true one (same direction), through the wheel geom's surface velocity. In MuJoCo's elliptic cone a
# sliding contact's normal force grows with mu times its friction reference B v (the "middle zone"
# of mj_constraintUpdate); uncapped, that push erupts into hopping once mu v passes ~1 m/s
# (docs/mujoco_plant.md). 0.5 m/s is ~20x the creep of a rolling wheel at its friction limit, so a
# contact above it still slides at exactly mu N, opposite its slip.
SLIP_REFERENCE_CAP = 0.5

# A wheel that leaves the floor within this time [s] after the roll moment lifting it reached the
# tipping moment is tipping, and so is a wheel leaving it within this time after the caster landed
# (the chassis pitching about the caster after a wheelie lifts the axle): the chassis needs
# that long to turn a wheel's sag off the floor (docs/mujoco_plant.md, "Tips and hops"). A lift
# neither explains is a hop.
TIP_LIFT_WINDOW = 0.05

# A wheel that leaves the floor within this time [s] after it landed from a tipping lift is the tip's
# rebound, still tipping: one damped period 2 pi / (omega sqrt(1 - zeta^2)) of the wheel-floor pairs'
# tyre (models/scene.xml: solref -9000 -95, omega = 95 rad/s, zeta = 0.50), after which the landing's
# oscillation is down to exp(-2 pi zeta / sqrt(1 - zeta^2)) = 2.7 % of its first swing. A free
# landing on that tyre leaves it after 2 pi / (3 omega_d) = 25 ms (docs/mujoco_plant.md, "Tips and hops").
TIP_REBOUND_WINDOW = 0.076

_RIGHT_DOF, _LEFT_DOF = 6, 7  # wheel joints in qvel / qfrc_applied (checked at construction)
_TWO_PI = 2.0 * math.pi
_CAP_SQUARED = SLIP_REFERENCE_CAP * SLIP_REFERENCE_CAP
_STATE_FIELDS = ("qpos", "qvel", "act", "ctrl", "qfrc_applied", "qacc_warmstart", "sensordata")
_INF = math.inf


def floor_rotation(slope: Slope) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of the floor frame in the world: a rotation by ``slope.angle`` about
    the floor axis across the downhill heading h, (-sin h, cos h, 0), which tips (cos h, sin h, 0)
    downwards."""
    half = 0.5 * slope.angle
    h = slope.downhill_heading
    return (math.cos(half), -math.sin(h) * math.sin(half), math.cos(h) * math.sin(half), 0.0)


@compiled.shared
def _rotate(q, v) -> tuple[float, float, float]:
    """The vector ``v`` rotated by the unit quaternion ``q`` (w, x, y, z)."""
    w, x, y, z = q
    vx, vy, vz = v
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


def _conjugate(q) -> tuple[float, float, float, float]:
    return (q[0], -q[1], -q[2], -q[3])


def _yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * theta), 0.0, 0.0, math.sin(0.5 * theta))


@compiled.shared
def _quaternion_product(p, q) -> tuple[float, float, float, float]:
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


@compiled.shared
def into_floor_frame(into_floor, position, velocity, orientation):
    """Position, velocity and orientation quaternion of the base rotated by ``into_floor`` (the floor
    frame's conjugate) into the floor frame; the angular velocity, body-frame, needs no rotation.
    Pure arithmetic: floats (``MujocoPlant``), (N,) arrays over cells (``MujocoBatchPlant``'s numpy code)
    or floats in a kernel (``compiled.shared``: ``mujoco_batch_kernel``)."""
    return (_rotate(into_floor, position), _rotate(into_floor, velocity),
            _quaternion_product(into_floor, orientation))


@compiled.shared
def rotation_and_heading(qw, qx, qy, qz, previous, atan2, nearest):
    """The heading theta and the entries (r00, r10, r20, r21, r22, r01, r11) of the base rotation R
    (columns x_b, y_b, z_b) of the unit quaternion (w, x, y, z), those the observation reads.

    Theta is the angle ``atan2`` of the body x axis projected on the floor plus the whole turns that
    bring it within pi of ``previous`` (kept continuous over any number of turns). Pure arithmetic, as
    ``into_floor_frame``: floats with ``math.atan2`` and ``round``, or arrays with ``np.arctan2`` and
    ``np.rint`` (both round half to even), the same bits; in a kernel with ``math.atan2`` and ``np.rint``.
    """
    xy, wz, xz, wy = qx * qy, qw * qz, qx * qz, qw * qy
    yz, wx, xx, yy, zz = qy * qz, qw * qx, qx * qx, qy * qy, qz * qz
    # 2 s as s + s: the same double (both exact), and on arrays an add costs half a product by a scalar
    s00, s10, s20, s21 = yy + zz, xy + wz, xz - wy, yz + wx
    s22, s01, s11 = xx + yy, xy - wz, xx + zz
    r00, r10 = 1.0 - (s00 + s00), s10 + s10
    turn = atan2(r10, r00) - previous
    # Less the whole turns nearest to it: previous holds every turn made so far, so past 1.5 turns the
    # angle is more than one turn from it (one +-2 pi made 3 pi + e into pi + e). 0.0 - k: exactly the
    # single wrap's +-2 pi and +0 within [-pi, pi] (turn + 0 is turn but for -0, which previous absorbs).
    theta = previous + (turn + _TWO_PI * (0.0 - nearest(turn / _TWO_PI)))
    return theta, r00, r10, s20 + s20, s21 + s21, 1.0 - (s22 + s22), s01 + s01, 1.0 - (s11 + s11)


def _apply_params(spec: mujoco.MjSpec, params: RobotParams) -> float:
    """Write Table 1 (with overrides) into ``spec``; return the caster's distance ahead of M.

    Raises
    ------
    ValueError
        If the centre of mass is not strictly inside the wheel-wheel-caster support triangle, or
        the wheel inertias are not those of a rigid body.
    """
    r, b = params.wheel_radius, params.half_track
    if 2.0 * params.i_wheel_diameter < params.i_wheel_spin:
        # Any rigid body: two principal moments sum to at least the third (thin disc: equality).
        raise ValueError(
            f"params.i_wheel_diameter = {params.i_wheel_diameter!r}: expected 2 ID >= IW of a rigid wheel "
            f"(IW = {params.i_wheel_spin!r})"
        )
    missing = [name for name in ("base", *WHEELS) if spec.body(name) is None]
    if missing:
        raise ValueError(f"model_path: no body {', '.join(missing)} (expected the layout of models/wmr.xml)")
    base = spec.body("base")
    base.pos = [0.0, 0.0, r]
    base.mass = params.m_platform
    base.ipos = [params.com_offset, 0.0, 0.0]
    base.inertia = [
        PLATFORM_ROLL_FRACTION * params.i_platform,
        PLATFORM_PITCH_FRACTION * params.i_platform,
        params.i_platform,
    ]
    for side, name in zip((-1.0, 1.0), WHEELS):
        wheel = spec.body(name)
        wheel.pos = [0.0, side * b, 0.0]
        wheel.mass = params.m_wheel
        wheel.inertia = [params.i_wheel_diameter, params.i_wheel_spin, params.i_wheel_diameter]
        spec.geom(name).size = [r, 0.0, 0.0]
        visual = spec.geom(f"{name}_visual")
        visual.size = [r, visual.size[1], 0.0]
    # The caster keeps its place ahead of M and touches the floor whatever r is.
    caster_ahead = 0.0
    for name in ("caster", "caster_visual"):
        caster = spec.geom(name)
        caster_ahead = caster.pos[0]
        caster.pos = [caster_ahead, 0.0, caster.size[0] - r]
    com_ahead = params.m_platform * params.com_offset / params.total_mass
    if not 0.0 < com_ahead < caster_ahead:
        raise ValueError(
            f"params.com_offset = {params.com_offset!r}: expected the centre of mass ({com_ahead:.3f} m ahead "
            f"of M) strictly between the axle and the caster ({caster_ahead:.3f} m ahead of M)"
        )
    return caster_ahead


def _add_patch_visuals(spec: mujoco.MjSpec, terrain: Terrain, floor: tuple[float, float, float, float]) -> None:
    """Thin visual-only boxes for the friction patches, lying on the floor of orientation ``floor``
    (contype 0: they never collide)."""
    for i, patch in enumerate(terrain.patches):
        (x0, x1), (y0, y1) = patch.x_range, patch.y_range
        shade = min(patch.friction, 1.0)  # low friction drawn pale blue, like ice
        geom = spec.worldbody.add_geom()
        geom.name = f"friction_patch_{i}"
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        # Later patches drawn slightly lower: the first listed wins where they overlap (Terrain rule).
        thickness = 1e-4 * (len(terrain.patches) - i)
        geom.size = [max(0.5 * (x1 - x0), 1e-6), max(0.5 * (y1 - y0), 1e-6), thickness]
        geom.pos = list(_rotate(floor, (0.5 * (x0 + x1), 0.5 * (y0 + y1), thickness)))
        geom.quat = list(floor)
        geom.contype = 0
        geom.conaffinity = 0
        geom.group = 1
        geom.rgba = [0.55 + 0.35 * shade, 0.75 + 0.1 * shade, 0.95 - 0.5 * shade, 0.6]


def _contact_time_constant(model: mujoco.MjModel) -> float:
    """Smallest positive solref time constant of the geoms that can collide and of the explicit contact
    pairs (their solref and solreffriction) [s]; direct-form (negative) solrefs have none."""
    collides = (model.geom_contype != 0) | (model.geom_conaffinity != 0)
    time_constants = np.concatenate([model.geom_solref[collides, 0], model.pair_solref[:, 0],
                                     model.pair_solreffriction[:, 0]])
    positive = time_constants[time_constants > 0.0]
    return float(positive.min()) if positive.size else _INF


def _wheel_pairs(model: mujoco.MjModel, wheel_geoms: tuple[int, ...]) -> tuple[int, ...]:
    """The explicit contact pair of each wheel geom (models/scene.xml: wheel and floor), -1 where a
    wheel has none (its geom's own friction then sets the contact's)."""
    pairs = []
    for geom in wheel_geoms:
        found = [k for k in range(model.npair) if geom in (model.pair_geom1[k], model.pair_geom2[k])]
        if len(found) > 1:
            raise ValueError(f"model: {len(found)} contact pairs for the wheel geom "
                             f"{mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom)!r} (expected one, with the floor)")
        pairs.append(found[0] if found else -1)
    return tuple(pairs)


def _robot_bodies(model: mujoco.MjModel, base: int) -> tuple[mujoco.MjData, list[int], np.ndarray, np.ndarray]:
    """The data at ``model``'s qpos0, the robot's bodies (``base`` and those under it), their masses and
    the robot's centre of mass (world frame)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    bodies = [b for b in range(model.nbody) if model.body_rootid[b] == model.body_rootid[base]]
    masses = model.body_mass[bodies]
    return data, bodies, masses, masses @ data.xipos[bodies] / masses.sum()


def _robot_centre(model: mujoco.MjModel, base: int) -> tuple[float, float, float]:
    """The whole robot's centre of mass C in the base frame [m], at ``model``'s qpos0: fixed in the base,
    since each wheel's centre of mass is on its spin axis."""
    data, _, _, centre = _robot_bodies(model, base)
    offset = data.xmat[base].reshape(3, 3).T @ (centre - data.xpos[base])
    return tuple(float(v) for v in offset)


@compiled.shared
def centre_rise_rate(vz, bx, by, bz, r20, r21, r22, centre):
    """Floor-normal velocity [m/s] of the robot's centre of mass C, at ``centre`` = (cx, cy, cz) in the base
    frame: the free joint's linear velocity (``vz`` its floor-normal part) is that of the base origin M,
    not of C, so v_C = v_M + R (w x c), w = (bx, by, bz) the body-frame rate and (r20, r21, r22) the
    floor-normal row of R. Pure arithmetic: floats (``MujocoPlant``), (N,) arrays (``MujocoBatchPlant``)
    or floats in a kernel (``compiled.shared``)."""
    cx, cy, cz = centre
    return vz + r20 * (by * cz - bz * cy) + r21 * (bz * cx - bx * cz) + r22 * (bx * cy - by * cx)


@compiled.shared
def support_lines(qw, qx, qy, qz, r00, r10, r20, r01, r11, r21, r22, pz, shape, sqrt):
    """The lines a lifting wheel turns about, at the state (floor frame) of quaternion (w, x, y, z), rotation
    entries r.. (``rotation_and_heading``) and M's height ``pz``: for the right wheel, then the left, the
    line from the other wheel's contact to the caster's, as the lifting axis f (the line's unit direction in
    the floor plane, oriented so that a moment along +f lifts the wheel) in the floor plane (fx, fy) and in
    the base frame (x, y, z), the distance d [m] of the robot's centre of mass C from the line in the floor
    plane (its weight's moment about the line is m g d) and C's height h [m] above the supporting wheel's
    contact; then the base's y axis (r01, r11, r21) in the floor frame. ``shape`` = (b, caster ahead of M,
    caster centre below M (base z), C's x, y, z in the base, wheel sphere radius).

    Both wheels and the caster are spheres: each touches the floor below its centre, at half its
    penetration (MuJoCo's contact point). Pure arithmetic, as ``into_floor_frame``: floats with
    ``math.sqrt``, (N,) arrays with ``np.sqrt`` (the same bits), floats in a kernel."""
    b, ahead, below, cx, cy, cz, radius = shape[0], shape[1], shape[2], shape[3], shape[4], shape[5], shape[6]
    s02, s12 = qx * qz + qw * qy, qy * qz - qw * qx
    r02, r12 = s02 + s02, s12 + s12
    kx, ky = ahead * r00 + below * r02, ahead * r10 + below * r12  # the caster's centre less M
    wx, wy = b * r01, b * r11  # the left wheel's centre less M (the right's: -)
    ox, oy = cx * r00 + cy * r01 + cz * r02, cx * r10 + cy * r11 + cz * r12  # C less M
    oz = pz + (cx * r20 + cy * r21 + cz * r22)
    ux, uy = kx - wx, ky - wy  # right wheel: from the left wheel's contact to the caster's
    n = sqrt(ux * ux + uy * uy)
    fxr, fyr = (0.0 - ux) / n, (0.0 - uy) / n
    dr = ((ox - wx) * uy - (oy - wy) * ux) / n
    hr = oz - 0.5 * (pz + b * r21 - radius)
    vx, vy = kx + wx, ky + wy  # left wheel: from the right wheel's contact to the caster's
    n = sqrt(vx * vx + vy * vy)
    fxl, fyl = vx / n, vy / n
    dl = ((oy + wy) * vx - (ox + wx) * vy) / n
    hl = oz - 0.5 * (pz - b * r21 - radius)
    return (fxr, fyr, r00 * fxr + r10 * fyr, r01 * fxr + r11 * fyr, r02 * fxr + r12 * fyr, dr, hr,
            fxl, fyl, r00 * fxl + r10 * fyl, r01 * fxl + r11 * fyl, r02 * fxl + r12 * fyl, dl, hl,
            r01, r11, r21)


@compiled.shared
def support_moments(line, force_x, force_y, force_z, spin, spin_acceleration, rates, alpha, inertia, radius, rise):
    """The moments of a step about the lines of ``support_lines`` (``line``, of the step's start state: the
    state its contact forces were solved at): the roll moment about the base x axis (+ lifts the left
    wheel), each wheel's moment about its line (right, left) and each its chassis' rotation part and that
    part's turn of C, (roll, line_r, line_l, rotation_r, rotation_l, turn_r, turn_l) [N m].

    ``force_*`` the wheels' summed friction (floor frame), ``spin`` IW (phi_R' + phi_L'), ``spin_acceleration``
    IW (phi_R'' + phi_L''), ``rates`` the base's body-frame rate w (bx, by, bz) at the start state and ``alpha``
    its change over the step / dt, ``inertia`` (ixx, ixy, ixz, iyy, iyz, izz) the robot's about C (wheels held
    still), ``radius`` the roll moment's lever, ``rise`` m d^2. About a line f: the friction's d'Alembert moment
    h f . (F_y, -F_x) (C at h above the contact, m a_C's horizontal part the friction), the spinning wheels'
    -(IW (phi'' y_b + phi' w x y_b)) and the chassis' -(I_C alpha + w x I_C w) - m d^2 f . alpha (C rising with
    the turn; -m d^2 f . alpha alone: ``turn_*``). Pure arithmetic (floats, (N,) arrays, a kernel's floats)."""
    bx, by, bz = rates[0], rates[1], rates[2]
    ax, ay, az = alpha[0], alpha[1], alpha[2]
    ixx, ixy, ixz, iyy, iyz, izz = inertia[0], inertia[1], inertia[2], inertia[3], inertia[4], inertia[5]
    gyro_x, pitch, gyro_z = spin * bz, -spin_acceleration, -spin * bx  # the spinning wheels' d'Alembert moment (base)
    roll = gyro_x + radius * (force_x * line[14] + force_y * line[15] + force_z * line[16])
    lx, ly, lz = ixx * bx + ixy * by + ixz * bz, ixy * bx + iyy * by + iyz * bz, ixz * bx + iyz * by + izz * bz
    turn_x = ixx * ax + ixy * ay + ixz * az + (by * lz - bz * ly)  # I_C alpha + w x I_C w
    turn_y = ixy * ax + iyy * ay + iyz * az + (bz * lx - bx * lz)
    turn_z = ixz * ax + iyz * ay + izz * az + (bx * ly - by * lx)
    # about the right wheel's line, line[0:7], then the left's, line[7:14]
    fx, fy, ex, ey, ez, h = line[0], line[1], line[2], line[3], line[4], line[6]
    line_r = h * (fx * force_y - fy * force_x) + (ex * gyro_x + ey * pitch + ez * gyro_z)
    rise_r = -rise * (ex * ax + ey * ay + ez * az)
    rotation_r = rise_r - (ex * turn_x + ey * turn_y + ez * turn_z)
    fx, fy, ex, ey, ez, h = line[7], line[8], line[9], line[10], line[11], line[13]
    line_l = h * (fx * force_y - fy * force_x) + (ex * gyro_x + ey * pitch + ez * gyro_z)
    rise_l = -rise * (ex * ax + ey * ay + ez * az)
    rotation_l = rise_l - (ex * turn_x + ey * turn_y + ez * turn_z)
    return roll, line_r, line_l, rotation_r, rotation_l, rise_r, rise_l


def _chassis_inertia(model: mujoco.MjModel, base: int) -> tuple[tuple[float, float, float], ...]:
    """Inertia [kg m^2] of the whole robot (``base`` and the bodies under it, wheels held still) about its
    centre of mass, in the base frame, at ``model``'s qpos0."""
    data, bodies, masses, centre = _robot_bodies(model, base)
    inertia = np.zeros((3, 3))
    for body, mass in zip(bodies, masses):
        frame = data.ximat[body].reshape(3, 3)
        arm = data.xipos[body] - centre
        inertia += frame @ np.diag(model.body_inertia[body]) @ frame.T + mass * (arm @ arm * np.eye(3) - np.outer(arm, arm))
    to_base = data.xmat[base].reshape(3, 3)
    return tuple(tuple(float(v) for v in row) for row in to_base.T @ inertia @ to_base)


def platform_with_payload(params: RobotParams, payload: Payload) -> tuple[float, tuple, tuple]:
    """Mass, centre (base frame) and principal inertia of the base body with ``payload`` on the platform
    (``combined_platform``; roll and pitch inertia at the platform's ratios, pitch by parallel axes)."""
    combined = combined_platform(params, payload)
    shift_old = params.com_offset - combined.com_offset
    shift_payload = payload.position[0] - combined.com_offset
    return (combined.m_platform, (combined.com_offset, 0.0, 0.0),
            (PLATFORM_ROLL_FRACTION * (params.i_platform + payload.yaw_inertia),
             PLATFORM_PITCH_FRACTION * (params.i_platform + payload.yaw_inertia)
             + params.m_platform * shift_old**2 + payload.mass * shift_payload**2,
             combined.i_platform))


class MujocoPlant:
    """The Table 1 WMR simulated by MuJoCo on a configurable terrain (``Plant`` protocol).

    Parameters
    ----------
    terrain : floor friction, per-wheel friction, friction patches and slope.
    params : Table 1 parameters; written into the compiled model (masses, inertias, G, +-b, r).
    dt : physics step [s]; at most half the contact time constant (4 ms in models/wmr.xml).
    torque_limit : symmetric saturation of each wheel torque [N m] (> 0; ``math.inf`` for none).
    input_disturbance : tau_d(t) of eq (4) -> (2,) [N m] (right, left), or None.
    model_path : MJCF scene to load (default: the shipped ``models/scene.xml``). It must hold the
        body ``base`` (free joint ``root``), wheel bodies/joints/geoms ``wheel_right``/``wheel_left``,
        motors ``right``/``left``, the ``caster`` geom and the two wheel contact sensors.

    Attributes
    ----------
    name : "mujoco".
    dt, torque_limit, terrain, params : as given.
    observation : the one ``Observation`` that ``reset`` and ``step`` update and return.
    tipping_moment : moment of the weight about a wheel-caster line [N m] (23.4 for Table 1).
    roll_moment : roll moment on the chassis over the last step [N m] (+ lifts the left wheel): the
        yawing wheels' gyroscopic moment plus the lateral friction times the axle's height, at the state
        the step started from (the one its contact forces were solved at).
    lifting_moments : (right, left) moment lifting each wheel over the last step [N m]: the larger of
        the roll moment towards it and the moment about the line from the other wheel's contact to the
        caster's at the step's start state, the chassis' tilt included (``support_lines``: the friction's
        and the spinning wheels' d'Alembert moment, ``support_moments``); a wheel tips at ``tipping_moment``.
    rotation_moments : (right, left) the chassis' rotation's part of the moment lifting each wheel over
        the last step [N m] (the d'Alembert moment of its angular acceleration about that line); a lift is
        also a tip when ``lifting_moments`` plus a positive one reaches ``tipping_thresholds``.
    tipping_thresholds : (right, left) the moment at which each wheel's lift counted as a tip over the last
        step [N m]: ``tipping_moment``, or, while the other wheel and the caster carry load (the support
        line's reaction is m (g + a)), m d (g + a) less the turn's share, d C's distance from the line and a
        C's floor-normal acceleration (d'Alembert for C's heave, as ``rotation_moments`` is for the rotation;
        a wheel lifted with nothing loaded, a robot in free fall, keeps ``tipping_moment``: a ballistic lift
        is a hop).
    rebounding : (right, left) the current lift of each wheel is tipping only as a tip's rebound
        (``TIP_REBOUND_WINDOW``).
    model, data : the compiled ``MjModel`` and its ``MjData``, for audits (mass matrix, contacts);
        stepping ``data`` by hand bypasses the friction rule and the observation.

    Raises
    ------
    ValueError
        On an argument out of range; the message names it.
    """

    name = "mujoco"

    def __init__(
        self,
        terrain: Terrain = Terrain(),
        params: RobotParams = RobotParams(),
        dt: float = 0.001,
        torque_limit: float = DEFAULT_TORQUE_LIMIT,
        input_disturbance: Callable[[float], np.ndarray] | None = None,
        model_path: str | Path | None = None,
    ) -> None:
        if not isinstance(terrain, Terrain):
            raise ValueError(f"terrain = {terrain!r}: expected a wmr_mj.plants.terrain.Terrain")
        if not isinstance(params, RobotParams):
            raise ValueError(f"params = {params!r}: expected a wmr_mj.params.RobotParams")
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt = {dt!r}: expected a positive time step [s]")
        if not (isinstance(torque_limit, (int, float)) and torque_limit > 0.0):
            raise ValueError(f"torque_limit = {torque_limit!r}: expected a positive torque [N m] or math.inf")
        if input_disturbance is not None and not callable(input_disturbance):
            raise ValueError(f"input_disturbance = {input_disturbance!r}: expected a function of time or None")
        path = Path(model_path) if model_path is not None else shipped_model_path()
        if not path.is_file():
            raise ValueError(f"model_path = {str(path)!r}: no such MJCF file")

        self.terrain = terrain
        self.params = params
        self.dt = float(dt)
        self.torque_limit = float(torque_limit)
        self._disturbance = input_disturbance

        spec = mujoco.MjSpec.from_file(str(path))
        _apply_params(spec, params)
        self._floor = floor_rotation(terrain.slope)
        self._inclined = terrain.slope.angle != 0.0
        if self._inclined:
            floor_geom = spec.geom("floor")
            if floor_geom is None:
                raise ValueError(f"model_path = {str(path)!r}: a slope needs the plane geom 'floor' (models/scene.xml)")
            floor_geom.quat = list(self._floor)
        _add_patch_visuals(spec, terrain, self._floor)
        spec.option.timestep = self.dt
        limited = math.isfinite(self.torque_limit)
        for motor in MOTORS:
            actuator = spec.actuator(motor)
            actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE if limited else mujoco.mjtLimited.mjLIMITED_FALSE
            if limited:
                actuator.ctrlrange = [-self.torque_limit, self.torque_limit]
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        model, data = self.model, self.data

        time_constant = _contact_time_constant(model)
        if self.dt > 0.5 * time_constant:
            raise ValueError(
                f"dt = {dt!r}: expected <= {0.5 * time_constant:g} s, half the contact time constant "
                f"{time_constant:g} s (MuJoCo would silently clamp the time constant to 2 dt, a softer "
                f"contact than the model states)"
            )

        # Slope: the floor plane is inclined, gravity stays vertical (see module docstring).
        self._gravity = model.opt.gravity.copy()
        self._floor_normal_gravity = -terrain.slope.normal_acceleration(float(np.linalg.norm(self._gravity))) * np.array(
            _rotate(self._floor, (0.0, 0.0, 1.0)))
        self.model, self.data = self._roll_on_the_table1_radius(spec)
        model, data = self.model, self.data

        # Bind names to indices once; the per-step path relies on this layout (qpos: root 0-6, wheels
        # 7, 8; qvel: root 0-5, wheels 6, 7; ctrl: right, left).
        root = model.joint("root")
        if root.type[0] != mujoco.mjtJoint.mjJNT_FREE or root.qposadr[0] != 0 or root.dofadr[0] != 0:
            raise ValueError(f"model_path = {str(path)!r}: expected the free joint 'root' to come first")
        wheel_qpos = tuple(int(model.joint(name).qposadr[0]) for name in WHEELS)
        wheel_dofs = tuple(int(model.joint(name).dofadr[0]) for name in WHEELS)
        if wheel_qpos != (7, 8) or wheel_dofs != (_RIGHT_DOF, _LEFT_DOF) or (model.nq, model.nv) != (9, 8):
            raise ValueError(f"model_path = {str(path)!r}: expected the wheel joints right after 'root' and no other joint")
        if tuple(model.actuator(name).id for name in MOTORS) != (0, 1):
            raise ValueError(f"model_path = {str(path)!r}: expected the motors 'right', 'left' first")
        adr = [int(model.sensor(name).adr[0]) for name in CONTACT_SENSORS]
        if adr[1] != adr[0] + CONTACT_SENSOR_SIZE or any(model.sensor(n).dim[0] != CONTACT_SENSOR_SIZE for n in CONTACT_SENSORS):
            raise ValueError(f"model_path = {str(path)!r}: expected the two wheel contact sensors adjacent, 'found force' each")
        self._wheel_geoms = tuple(model.geom(name).id for name in WHEELS)
        self._base = model.body("base").id
        self._platform = (float(model.body_mass[self._base]), model.body_ipos[self._base].copy(),
                          model.body_inertia[self._base].copy())

        # Persistent views into MjData (each attribute access of the bindings builds a new view);
        # the inputs as memoryviews, whose element writes take a float half as fast as numpy's
        self._qpos = data.qpos
        self._qvel = data.qvel
        self._ctrl = memoryview(data.ctrl)
        self._qfrc_applied = memoryview(data.qfrc_applied)
        # MuJoCo answers a non-finite or huge acceleration by resetting the state (mjWARN_BADQACC):
        # the robot would teleport with finite numbers. Counted here, reported as a NaN pose.
        self._warning_counts = data.warning.number
        self._bad_acceleration = int(mujoco.mjtWarning.mjWARN_BADQACC)
        self._contact_block = data.sensordata[adr[0] : adr[0] + 2 * CONTACT_SENSOR_SIZE]
        self._geom_friction = model.geom_friction
        self._pair_friction = model.pair_friction
        self._wheel_pairs = _wheel_pairs(model, self._wheel_geoms)
        self._step = mujoco.mj_step
        self._surface_velocity = model.geom_surfacevel
        model.flg_surfacevel = 1  # MuJoCo sets it at compile time only; the cap writes the velocities
        self._capped = [False, False]

        self._half_track = params.half_track
        self._radius = params.wheel_radius
        self._has_patches = bool(terrain.patches)
        self._friction = [math.nan, math.nan]
        if not self._has_patches:
            for wheel in range(2):
                self._set_friction(wheel, terrain.pair_friction(wheel, 0.0, 0.0))
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        if floor >= 0:  # for anyone inspecting the model; the wheel pairs (or the wheels' priority) make it inert
            self._geom_friction[floor, 0] = terrain.floor_friction

        self.observation = Observation()
        self._buffer = self.observation.values
        # struct writes the observation's doubles straight into its buffer; numpy's assignment from
        # a tuple inspects each element first (measured: ~0.25 us more per step)
        self._buffer_memory = memoryview(self._buffer)
        self._pack_observation = struct.Struct(f"{SIZE}d").pack_into
        self._sensed = self.observation.sensed
        self._steps = 0
        self._theta = 0.0
        self._torque = (0.0, 0.0)
        self._tau_d = (0.0, 0.0)
        self._ground = (0.0, 0.0, 0.0, 0.0)  # right x, y, left x, y of the wheels' ground points
        self._into_floor = _conjugate(self._floor)
        self._settled_height, self._settled_tilt = self._settle()
        caster = model.geom("caster")
        self._caster_place = (float(caster.pos[0]), float(caster.pos[2]), float(caster.size[0]))  # ahead, z, radius
        self.tipping_moment = self._tipping_moment()
        self.roll_moment = 0.0
        self.lifting_moments = (0.0, 0.0)
        self.rotation_moments = (0.0, 0.0)
        self._previous_rates = (0.0, 0.0)
        self._tangents = self._floor_tangents()
        self._spin_inertia = params.i_wheel_spin
        self._tip_window = int(round(TIP_LIFT_WINDOW / self.dt))
        self._rebound_window = int(round(TIP_REBOUND_WINDOW / self.dt))
        # The chassis' rotation in the moment lifting a wheel (_observe): its inertia about the centre of
        # mass and m d^2, d = tipping moment / weight the centre's distance from a wheel-caster line
        # (both, like the tipping moment, of the robot as built: a payload leaves them).
        (ixx, ixy, ixz), (_, iyy, iyz), (_, _, izz) = _chassis_inertia(model, self._base)
        self._chassis_inertia = (ixx, ixy, ixz, iyy, iyz, izz)
        self._rise_inertia = self.tipping_moment**2 / (params.total_mass * float(np.linalg.norm(self._gravity)) ** 2)
        self._previous_body_rates = (0.0, 0.0, 0.0)
        # The support lines (support_lines) and C's heave in the tipping threshold (_observe): the weight m g,
        # m, C's place in the base (the robot as built) and the wheels' sphere radius; the lines at rest, level
        self._weight = params.total_mass * float(np.linalg.norm(self._gravity))
        self._mass = params.total_mass
        self._centre = _robot_centre(model, self._base)
        self._support_shape = (params.half_track, self._caster_place[0], self._caster_place[1], *self._centre,
                               float(model.geom_size[self._wheel_geoms[0], 0]))
        self._rest_support = support_lines(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, self._settled_height,
                                           self._support_shape, math.sqrt)
        self._support = self._rest_support
        self._previous_rise_rate = 0.0
        self.tipping_thresholds = (self.tipping_moment, self.tipping_moment)
        self._last_tip_moment = [-self._tip_window - 1] * 2  # step at which each wheel's lifting moment last reached it
        self._tipping = [False, False]  # the current lift of each wheel is a tip
        self._last_caster_off = -self._tip_window - 1  # step at which the caster was last off the floor
        self._last_tip_landing = [-self._rebound_window - 1] * 2  # step at which each wheel last landed from a tip
        self.rebounding = [False, False]
        self.reset(np.zeros(3))

    # ------------------------------------------------------------------ setup helpers

    def _roll_on_the_table1_radius(self, spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The model recompiled with wheel spheres of radius r + p / 2, p a wheel's settled sag, and its data.

        MuJoCo puts a contact point in the middle of the penetration, so a sphere of radius R sunk p
        rolls on R - p / 2; Table 1's r (v = r phi' of the paper's kinematics) is then the rolling radius
        of a wheel under its static load, as for a tyre (issue 23: the tyre-like wheel-floor pairs sink
        0.50 mm, which on a sphere of radius r would make the wheels roll 0.17 % short).
        """
        radius = self.params.wheel_radius
        sag = radius - self._settle()[0]
        if sag <= 0.0:
            return self.model, self.data
        for name in WHEELS:
            spec.geom(name).size = [radius + 0.5 * sag, 0.0, 0.0]
        model = spec.compile()
        return model, mujoco.MjData(model)

    def _settle(self) -> tuple[float, tuple[float, float, float, float]]:
        """Height of M and tilt quaternion of the robot at rest on the floor (heading 0).

        Run with only the floor-normal part of gravity so the robot does not roll off a slope; the
        tilt is the small pitch from unequal wheel and caster sag. Both in the floor frame.
        """
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        data.qpos[0:3] = _rotate(self._floor, (0.0, 0.0, self.params.wheel_radius))
        data.qpos[3:7] = self._floor
        model.opt.gravity[:] = self._floor_normal_gravity
        for _ in range(int(round(SETTLE_TIME / self.dt))):
            mujoco.mj_step(model, data)
        model.opt.gravity[:] = self._gravity
        into_floor = _conjugate(self._floor)
        w, x, y, z = _quaternion_product(into_floor, data.qpos[3:7].tolist())
        heading = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
        tilt = _quaternion_product(_yaw_quaternion(-heading), (w, x, y, z))
        return _rotate(into_floor, data.qpos[0:3].tolist())[2], tilt

    def _tipping_moment(self) -> float:
        """Moment of the robot's weight about the line through one wheel's ground point and the caster's [N m].

        A roll moment above it lifts the other wheel with any contact model. Level-ground value (on a
        slope the in-plane gravity shifts it; the classification keeps this one).
        """
        params = self.params
        caster = self._caster_place[0]
        com = params.m_platform * params.com_offset / params.total_mass
        b = params.half_track
        distance = b * (caster - com) / math.hypot(caster, b)  # from (com, 0) to the line (0, -b)-(caster, 0)
        return params.total_mass * float(np.linalg.norm(self._gravity)) * distance

    def _floor_tangents(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """The contact frame's tangent axes of a wheel on the floor, in the floor frame (one plane: the same for
        every wheel contact), with the sign of the contact sensor's tangent forces as the force on the wheel."""
        model, data = self.model, self.data
        mujoco.mj_forward(model, data)  # the settled state: both wheels touch
        for contact in data.contact[:data.ncon]:
            if contact.geom2 in self._wheel_geoms or contact.geom1 in self._wheel_geoms:
                frame = contact.frame.reshape(3, 3)
                into_floor = _conjugate(self._floor)
                # The sensor (geom1 = the wheel) reports (normal, t1, -t2) of the force on the wheel in
                # MuJoCo's contact frame (n, t1, t2) (tests/test_contact.py checks it against mj_contactForce).
                return _rotate(into_floor, frame[1].tolist()), tuple(-v for v in _rotate(into_floor, frame[2].tolist()))
        raise ValueError("model: no wheel touches the floor after settling (expected the robot at rest on it)")

    def _classify_lift(self, wheel: int, airborne: bool, lifting_moment: float, threshold: float) -> float:
        """ON_FLOOR, TIPPING or HOPPING for wheel ``wheel`` over the step just taken (``Truth.lift``), the
        lift a tip where ``lifting_moment`` reaches ``threshold`` (``tipping_thresholds``); a lift that only
        the rebound rule makes tipping is also flagged in ``rebounding``."""
        steps = self._steps
        if lifting_moment >= threshold:
            self._last_tip_moment[wheel] = steps
        if not airborne:
            if self._tipping[wheel]:
                self._last_tip_landing[wheel] = steps
            self._tipping[wheel] = False
            self.rebounding[wheel] = False
            return ON_FLOOR
        window = self._tip_window
        tipped = steps - self._last_tip_moment[wheel] <= window or (
            self._last_caster_off != steps and steps - self._last_caster_off <= window)
        rebound = not self._tipping[wheel] and steps - self._last_tip_landing[wheel] <= self._rebound_window
        self.rebounding[wheel] = not tipped and (self.rebounding[wheel] or rebound)
        self._tipping[wheel] = self._tipping[wheel] or tipped or rebound
        return TIPPING if self._tipping[wheel] else HOPPING

    def _set_friction(self, wheel: int, value: float) -> None:
        """Sliding friction of wheel ``wheel``'s contact: its pair's (both tangent directions) or its geom's."""
        if value != self._friction[wheel]:
            pair = self._wheel_pairs[wheel]
            if pair >= 0:
                self._pair_friction[pair, 0:2] = value
            else:
                self._geom_friction[self._wheel_geoms[wheel], 0] = value
            self._friction[wheel] = value

    def _update_friction(self) -> None:
        """Friction rule at each wheel's ground point (state at the start of the coming step)."""
        xr, yr, xl, yl = self._ground
        terrain = self.terrain
        self._set_friction(0, terrain.pair_friction(0, xr, yr))
        self._set_friction(1, terrain.pair_friction(1, xl, yl))

    # ------------------------------------------------------------------ Plant interface

    def reset(self, pose: np.ndarray) -> Observation:
        """Place M at ``pose`` = (x, y, theta) in the floor plane, at rest on the floor, time 0.

        The robot starts at its settled sag and pitch (computed at construction), so there is no
        drop transient. Returns the plant's one ``Observation``.
        """
        values = np.asarray(pose, dtype=float).ravel()
        if values.size != 3 or not np.all(np.isfinite(values)):
            raise ValueError(f"pose = {pose!r}: expected finite (x, y, theta)")
        x, y, theta = values.tolist()
        model, data = self.model, self.data
        mujoco.mj_resetData(model, data)
        self._qpos[0:3] = _rotate(self._floor, (x, y, self._settled_height))
        self._qpos[3:7] = _quaternion_product(self._floor, _quaternion_product(_yaw_quaternion(theta), self._settled_tilt))
        self._steps = 0
        self._previous_rates = (0.0, 0.0)
        self._previous_body_rates = (0.0, 0.0, 0.0)
        self._previous_rise_rate = 0.0
        self._support = self._rest_support
        self._last_tip_moment = [-self._tip_window - 1] * 2
        self._tipping = [False, False]
        self._last_caster_off = -self._tip_window - 1
        self._last_tip_landing = [-self._rebound_window - 1] * 2
        self.rebounding = [False, False]
        self._theta = theta
        self._torque = (0.0, 0.0)
        self._tau_d = (0.0, 0.0)
        self._observe()  # ground points of the initial state, for the friction rule
        if self._has_patches:
            self._update_friction()
        # Contact forces of the initial state (once per reset; steps never call mj_forward).
        mujoco.mj_forward(model, data)
        self._observe()
        return self.observation

    def step(self, torque: np.ndarray) -> Observation:
        """Apply (right, left) wheel torque, saturated to +-``torque_limit``, for one ``dt``."""
        resets = self.prepare_step(torque)
        self._step(self.model, self.data)
        self.finish_step(resets)
        return self.observation

    def prepare_step(self, torque: np.ndarray) -> int:
        """The part of ``step`` before ``mj_step``: the torque, tau_d and the friction rule are set; returns
        the count of MuJoCo's state resets for ``finish_step`` (``wmr_mj.plants.mujoco_batch.MujocoCells``
        steps many plants' MuJoCo states in between, on ``mujoco.batch``)."""
        tau_r = float(torque[0])
        tau_l = float(torque[1])
        if not (-_INF < tau_r < _INF and -_INF < tau_l < _INF):
            raise ValueError(f"torque = {torque!r}: expected two finite wheel torques [N m]")
        limit = self.torque_limit
        tau_r = limit if tau_r > limit else (-limit if tau_r < -limit else tau_r)
        tau_l = limit if tau_l > limit else (-limit if tau_l < -limit else tau_l)
        ctrl = self._ctrl
        ctrl[0] = tau_r
        ctrl[1] = tau_l
        self._torque = (tau_r, tau_l)
        if self._disturbance is not None:
            # eq (4): M nu' + ... + tau_d = tau, so tau_d acts as the generalized force -tau_d.
            tau_d = self._disturbance(self._steps * self.dt)
            d_r, d_l = float(tau_d[0]), float(tau_d[1])
            qfrc = self._qfrc_applied
            qfrc[_RIGHT_DOF] = -d_r
            qfrc[_LEFT_DOF] = -d_l
            self._tau_d = (d_r, d_l)
        if self._has_patches:
            self._update_friction()
        return self._warning_counts[self._bad_acceleration]

    def finish_step(self, resets: int) -> None:
        """The part of ``step`` after ``mj_step``: the observation of the new state."""
        self._steps += 1
        self._observe()
        if self._warning_counts[self._bad_acceleration] != resets:
            self._buffer[0:3] = math.nan  # MuJoCo reset the state: this step has no physical outcome

    # ------------------------------------------------------------------ payload

    def add_payload(self, payload: Payload) -> None:
        """Put ``payload`` on the platform from the next step on (``wmr_mj.plants.payload``).

        The base body's mass, centre and inertia become those of platform and payload together;
        ``mj_setConst`` recomputes what MuJoCo derives from them (subtree masses, the inverse
        weights behind the constraint impedances). The state is kept.
        """
        self._set_platform(*platform_with_payload(self.params, payload))

    def remove_payload(self) -> None:
        """Back to the platform the plant was built with."""
        mass, ipos, inertia = self._platform
        self._set_platform(mass, ipos, inertia)

    def _set_platform(self, mass: float, centre, inertia) -> None:
        model, data = self.model, self.data
        model.body_mass[self._base] = mass
        model.body_ipos[self._base] = centre
        model.body_inertia[self._base] = inertia
        # mj_setConst works on data at qpos0: keep the state across it.
        saved = [getattr(data, name).copy() for name in _STATE_FIELDS]
        time = data.time
        mujoco.mj_setConst(model, data)
        model.flg_surfacevel = 1  # mj_setConst recomputes it from the surface velocities (zero unless capped)
        for name, values in zip(_STATE_FIELDS, saved):
            getattr(data, name)[:] = values
        data.time = time

    # ------------------------------------------------------------------ observation

    def _observe(self) -> None:
        """Fill the observation from qpos/qvel (new state) and the contact sensors (last step)."""
        px, py, pz, qw, qx, qy, qz, phi_r, phi_l = self._qpos.tolist()
        vx, vy, vz, bx, by, bz, rate_r, rate_l = self._qvel.tolist()
        if self._inclined:
            (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz) = into_floor_frame(
                self._into_floor, (px, py, pz), (vx, vy, vz), (qw, qx, qy, qz))
        found_r, normal_r, t1_r, t2_r, found_l, normal_l, t1_l, t2_l = self._contact_block.tolist()
        b = self._half_track

        # Heading theta: the body x axis e = x_b projected on the floor, kept continuous.
        theta, r00, r10, r20, r21, r22, r01, r11 = rotation_and_heading(qw, qx, qy, qz, self._theta, math.atan2, round)
        self._theta = theta
        planar = r00 * r00 + r10 * r10  # |e_xy|^2
        norm = math.sqrt(planar)
        # The free joint's angular velocity (bx, by, bz) is in the body frame, w = R (bx, by, bz).
        # theta' = (e_x e_y' - e_y e_x') / |e_xy|^2 with e' = w x e; using w . e = bx and |e| = 1 this is
        # (r21 by + r22 bz) / |e_xy|^2 (= bz on level ground).
        yaw_rate = (r21 * by + r22 * bz) / planar
        hx, hy = r00 / norm, r10 / norm  # heading in the floor plane; lateral (+y robot) is (-hy, hx)

        # Wheel centres sit at M -+ b y_b and move at v_M -+ b (w x y_b); w x y_b = R (-bz, 0, bx)
        # = -bz x_b + bx z_b, whose component along h is -(bz |e_xy|^2 + bx r20 r22) / |e_xy|
        # (x_b . z_b = 0). On level ground it is -w_z: the right wheel is the outer one when turning left.
        forward = vx * hx + vy * hy
        spin_forward = -(bz * planar + bx * r20 * r22) / norm
        radius = self._radius
        slip_r = forward - b * spin_forward - radius * rate_r
        slip_l = forward + b * spin_forward - radius * rate_l
        lateral = vy * hx - vx * hy
        if self._has_patches:  # only the friction rule reads the ground points (wheels at M -+ b y_b)
            self._ground = (px - b * r01, py - b * r11, px + b * r01, py + b * r11)
        # The state just read is the one the next step's contact is solved at: cap its friction reference.
        lateral_squared = lateral * lateral
        if slip_r * slip_r + lateral_squared > _CAP_SQUARED or self._capped[0]:
            self._cap_friction_reference(0, slip_r, lateral, hx, hy, phi_r, r00, r01, r10, r11, qw, qx, qy, qz)
        if slip_l * slip_l + lateral_squared > _CAP_SQUARED or self._capped[1]:
            self._cap_friction_reference(1, slip_l, lateral, hx, hy, phi_l, r00, r01, r10, r11, qw, qx, qy, qz)

        # Tilt and lift. A wheel's contact force of this step was solved at the state the step started from:
        # its moments are taken about that state's support lines (support_lines, kept from the last
        # observation) with its rates (the wheels' spin and the base's rate w), the accelerations the
        # step's changes of rate. About the line from the other wheel's contact to the caster's, the moment
        # lifting a wheel is the friction's d'Alembert moment (C at h above the contact; the friction is
        # m a_C's horizontal part) and the spinning wheels' (the motors' reaction IW phi'' and the
        # gyroscopic IW phi' w x y_b); the lifting moment is the larger of that and the roll moment about
        # the base's x axis (+ lifts the left wheel: the gyroscopic moment plus the lateral friction times
        # the axle's height r, issue 23's definition): each alone misses tips the other catches
        # (contact_study). The chassis' rotation adds the d'Alembert moment -(I_C alpha + w x I_C w) of the
        # robot turning about its centre of mass C and m d^2 alpha of C rising with the turn; it explains a
        # lift where it adds to the moment (a rocking chassis' overshoot), and a tip in progress, whose
        # excess moment turns the chassis, must not be explained away by it. While the other wheel and the
        # caster carry load, their reaction is m (g + a), a the floor-normal acceleration of C, and the
        # moment it holds the wheel down with is m (g + a) d (d: C's distance from the line, the chassis'
        # tilt included): the threshold is that less the m d^2 alpha the rotation term holds already (C
        # rising with the turn). With nothing loaded (a robot in free fall: a = -g) it stays the tipping
        # moment. A lift none of this explains is a hop (docs/mujoco_plant.md, "Tips and hops").
        roll = math.atan2(r21, r22)
        # max(a, b) and min(a, b) as conditionals: b if b > a (b < a) else a, their semantics (NaN included)
        # without two builtin calls a step (~0.1 us each)
        sine = -r20 if -r20 < 1.0 else 1.0
        pitch = math.asin(sine if sine > -1.0 else -1.0)
        (a1, b1, c1), (a2, b2, c2) = self._tangents
        t1_sum, t2_sum = t1_r + t1_l, t2_r + t2_l
        previous_r, previous_l = self._previous_rates
        self._previous_rates = (rate_r, rate_l)
        spin_inertia, dt = self._spin_inertia, self.dt
        spin_acceleration = spin_inertia * ((rate_r - previous_r + rate_l - previous_l) / dt)
        previous_x, previous_y, previous_z = start_rates = self._previous_body_rates
        self._previous_body_rates = (bx, by, bz)
        alpha = ((bx - previous_x) / dt, (by - previous_y) / dt, (bz - previous_z) / dt)
        line = self._support
        moment, line_r, line_l, rotation_r, rotation_l, turn_r, turn_l = support_moments(
            line, t1_sum * a1 + t2_sum * a2, t1_sum * b1 + t2_sum * b2, t1_sum * c1 + t2_sum * c2,
            spin_inertia * (previous_r + previous_l), spin_acceleration, start_rates, alpha, self._chassis_inertia,
            radius, self._rise_inertia)
        self._support = support_lines(qw, qx, qy, qz, r00, r10, r20, r01, r11, r21, r22, pz, self._support_shape,
                                      math.sqrt)  # the next step's start state
        self.roll_moment = moment
        self.rotation_moments = (rotation_r, rotation_l)
        rise_rate = centre_rise_rate(vz, bx, by, bz, r20, r21, r22, self._centre)
        weight = self._weight + self._mass * ((rise_rate - self._previous_rise_rate) / dt)  # m (g + a)
        self._previous_rise_rate = rise_rate
        lifting_r = -moment if -moment > line_r else line_r
        lifting_l = moment if moment > line_l else line_l
        self.lifting_moments = (lifting_r, lifting_l)
        ahead, below, caster_radius = self._caster_place
        caster_off = pz + ahead * r20 + below * r22 > caster_radius  # the caster's lowest point above the floor (floor frame)
        if caster_off:
            self._last_caster_off = self._steps
        airborne_r, airborne_l = not (found_r > 0.0 and normal_r > 0.0), not (found_l > 0.0 and normal_l > 0.0)
        tipping = self.tipping_moment
        threshold_r = line[5] * weight + turn_r if not (airborne_l or caster_off) else tipping
        threshold_l = line[12] * weight + turn_l if not (airborne_r or caster_off) else tipping
        self.tipping_thresholds = (threshold_r, threshold_l)
        lift_r = self._classify_lift(0, airborne_r, lifting_r + max(rotation_r, 0.0), threshold_r)
        lift_l = self._classify_lift(1, airborne_l, lifting_l + max(rotation_l, 0.0), threshold_l)

        self._sensed.time = self._steps * self.dt  # counted, not accumulated: no round-off drift
        tau_r, tau_l = self._torque
        self._pack_observation(
            self._buffer_memory, 0,
            px, py, theta,
            vx, vy, yaw_rate,
            phi_r, phi_l,
            rate_r, rate_l,
            tau_r, tau_l,
            slip_r, slip_l,
            lateral,
            normal_r, normal_l,
            1.0 if found_r > 0.0 else 0.0, 1.0 if found_l > 0.0 else 0.0,
            *self._tau_d,
            roll, pitch,
            lift_r, lift_l,
        )  # fmt: skip

    def _cap_friction_reference(self, wheel: int, slip: float, lateral: float, hx: float, hy: float, phi: float,
                                r00: float, r01: float, r10: float, r11: float,
                                qw: float, qx: float, qy: float, qz: float) -> None:
        """Give wheel ``wheel``'s geom the surface velocity that caps its contact's slip at ``SLIP_REFERENCE_CAP``.

        The contact point slides at ``slip`` along the heading (hx, hy) and ``lateral`` across it.
        Above the cap the wheel surface moves at -(1 - cap / speed) times that slip, so that MuJoCo's
        friction rows (efc_vel += surface velocity, mj_addSurfaceVel) see the slip scaled down to the
        cap; below it the surface velocity is zero.
        """
        surface = self._surface_velocity[self._wheel_geoms[wheel]]
        speed = math.sqrt(slip * slip + lateral * lateral)
        if speed <= SLIP_REFERENCE_CAP:
            surface[0:3] = 0.0
            self._capped[wheel] = False
            return
        scale = SLIP_REFERENCE_CAP / speed - 1.0
        ux = scale * (slip * hx - lateral * hy)  # world frame, in the floor plane
        uy = scale * (slip * hy + lateral * hx)
        # Into the wheel geom's frame, R_base R_y(phi): MuJoCo rotates the surface velocity by geom_xmat.
        bx = r00 * ux + r10 * uy
        by = r01 * ux + r11 * uy
        bz = 2.0 * (qx * qz + qw * qy) * ux + 2.0 * (qy * qz - qw * qx) * uy
        c, s = math.cos(phi), math.sin(phi)
        surface[0:3] = (c * bx - s * bz, by, s * bx + c * bz)
        self._capped[wheel] = True

    # ------------------------------------------------------------------ audits

    def wheel_contact_forces(self) -> np.ndarray:
        """Contact force of each wheel during the last step, (2, 3): right, left x (normal, tangent 1, tangent 2) [N].

        Zero for a wheel without contact. For tests and audits; not on the per-step path.
        """
        block = self._contact_block.reshape(2, CONTACT_SENSOR_SIZE)
        return block[:, 1:].copy()

    def wheel_friction(self) -> tuple[float, float]:
        """Sliding friction currently set on the (right, left) wheel contact."""
        return (self._friction[0], self._friction[1])
