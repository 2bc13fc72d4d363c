"""Error coordinates of the paper's tracking problem, eqs (5)-(16), with an optional look-ahead point.

The robot tracks with a point P a distance L ahead of the axle midpoint M (L = 0 is the paper's
eq (5), where P = M). With the target T of the reference,

    e = R(theta) (p_T - p_P),                  R(theta) = [[cos, sin], [-sin, cos]]      (5)
    e' = kappa nu + xi1,                       nu = (phi_R', phi_L')                      (6)
    kappa = [[(e2/b - 1) r/2, -(e2/b + 1) r/2], [-(e1+L) r/(2b), (e1+L) r/(2b)]]
    xi1 = R(theta) p_T'                        (no slip: the slip terms of (6) are dropped)
    zeta1 = e,  zeta2 = e' + lambda e
    zeta2' = E zeta2 - lambda E zeta1 + Z tau + d                                        (15)
    Z = kappa M^-1,  E = -kappa M^-1 B(w) kappa^-1,                                       (12), (14)
    d = -Z tau_d + kappa' nu + xi1' + lambda e' - E xi1                                   (14)

(the last line is (14) with xi2 = -M^-1 tau_d, the no-slip case; ``model_disturbance`` evaluates it
as -Z tau_d - kappa M^-1 B nu + kappa' nu + xi1' + lambda e' - E e', which is the same with the exact
inverse and stays the d that closes (15) when E uses the damped one). det(kappa) = -r^2 (e1 + L)/(2b):
with L = 0 the goal e = 0 is singular; with L > 0 only the line e1 = -L is (target on the axle line).

Near that line kappa is replaced by a damped (Tikhonov) inverse, ``kappa^T (kappa kappa^T + delta^2 I)^-1``,
which bounds only the ill-conditioned direction and is the exact inverse away from it; the
damping ``delta^2`` rises smoothly from 0 at ``|det| = det_threshold`` to ``damping`` at det = 0.
The paper's plain inverse is the option ``singularity="none"``, which raises a fault instead.

Everything in the per-step path (``TrackingLayer.update``) is scalar Python arithmetic written out
for the 2x2 algebra, writing into preallocated arrays: no allocation, no general solver.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from typing import Literal

import numpy as np

SingularityHandling = Literal["damped", "none"]
VelocitySource = Literal["pose", "wheels"]
SINGULARITY_HANDLINGS = ("damped", "none")
VELOCITY_SOURCES = ("pose", "wheels")

# TrackingLayer's array attributes, in the order of its flat buffer: (slice, shape) each.
_LAYOUT = ((slice(0, 4), (4,)), (slice(4, 6), (2,)), (slice(6, 8), (2,)), (slice(8, 10), (2,)),
           (slice(10, 14), (2, 2)), (slice(14, 18), (2, 2)), (slice(18, 22), (2, 2)), (slice(22, 26), (2, 2)),
           (slice(26, 30), (2, 2)))
_VALUES = 30


@dataclass(frozen=True)
class NominalModel:
    """The model a controller believes in: eq (4) without slip, M nu' + B(w) nu + tau_d = tau.

    Attributes
    ----------
    wheel_radius : r [m].
    half_track : b, half the distance between the wheels [m].
    inertia : M as ((m11, m12), (m21, m22)) [kg m^2], symmetric positive definite.
    coriolis_coefficient : c_B with B(w) = c_B w [[0, 1], [-1, 0]] [kg m^2].
    """

    wheel_radius: float
    half_track: float
    inertia: tuple[tuple[float, float], tuple[float, float]]
    coriolis_coefficient: float

    def __post_init__(self) -> None:
        for name in ("wheel_radius", "half_track"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"NominalModel.{name} = {value!r}: expected a positive finite number")
        if not math.isfinite(self.coriolis_coefficient):
            raise ValueError(f"NominalModel.coriolis_coefficient = {self.coriolis_coefficient!r}: expected a finite number")
        m = np.asarray(self.inertia, dtype=float)
        if m.shape != (2, 2) or not np.all(np.isfinite(m)):
            raise ValueError(f"NominalModel.inertia = {self.inertia!r}: expected a finite 2x2 matrix")
        if abs(m[0, 1] - m[1, 0]) > 1e-12 * abs(m).max() or np.linalg.eigvalsh(m).min() <= 0.0:
            raise ValueError(f"NominalModel.inertia = {self.inertia!r}: expected a symmetric positive definite matrix")
        # Store as plain nested tuples of floats so that the dataclass stays hashable and frozen.
        object.__setattr__(self, "inertia", ((float(m[0, 0]), float(m[0, 1])), (float(m[1, 0]), float(m[1, 1]))))

    @classmethod
    def from_arrays(cls, wheel_radius: float, half_track: float, inertia: np.ndarray,
                    coriolis_coefficient: float) -> "NominalModel":
        """Build from a (2, 2) inertia array (e.g. ``wheel_dynamics(params).inertia``)."""
        m = np.asarray(inertia, dtype=float)
        return cls(float(wheel_radius), float(half_track), ((m[0, 0], m[0, 1]), (m[1, 0], m[1, 1])),
                   float(coriolis_coefficient))

    @classmethod
    def from_dynamics(cls, wheel_radius: float, half_track: float, dynamics) -> "NominalModel":
        """Build from any object with ``inertia`` (2, 2) and ``coriolis_coefficient`` attributes
        (``wmr_mj.params.wheel_dynamics(params, variant)`` returns one)."""
        return cls.from_arrays(wheel_radius, half_track, dynamics.inertia, dynamics.coriolis_coefficient)

    @property
    def inertia_matrix(self) -> np.ndarray:
        """M as a new (2, 2) array."""
        return np.array(self.inertia)


class TrackingLayer:
    """Per-step error coordinates, kappa, E, Z and their (damped) inverses for one tracking point.

    Parameters
    ----------
    model : the nominal model (r, b, M, c_B).
    look_ahead : L >= 0, distance of the tracking point P ahead of M [m]; 0 is the paper.
    lam : lambda > 0 of zeta2 = e' + lambda e (eq 12 leaves it open) [1/s].
    det_threshold : |det kappa| below which kappa counts as near-singular [m^2].
    damping : delta^2 of the damped inverse at det = 0 [m^2] (used when ``singularity="damped"``).
    singularity : "damped" (default) or "none" (the paper's plain inverse; near-singular steps then
        set ``fault = "singular"`` and the inverses are frozen at their last regular value, so that
        nothing non-finite is ever produced).
    velocity_source : how e' is obtained. "pose" (default): from the planar velocity handed with
        the pose, i.e. that of the scenario's ``sensing.pose_source`` (the truth: the true derivative
        of e also under slip; odometry: the encoders' no-slip velocity); "wheels": eq (6) from the
        (encoder) wheel rates, kappa nu + xi1, which drops the slip terms of xi1.

    Attributes (valid after ``update``)
    ----------
    e : (2,) e_p of eq (5) for the point P [m]; its norm is the position error of P.
    zeta_and_e : (6,) zeta then e, a view of the same memory (one copy for a signal row).
    values : tuple of 30 floats, the entries of zeta, e, e', xi1, kappa, kappa^-1, Z, Z^-1 and E
        (row by row) in that order, for callers that compute on floats.
    e_dot : (2,) e' [m/s].
    zeta : (4,) (zeta1, zeta2).
    kappa, kappa_inv, z, z_inv, e_matrix : (2, 2) kappa, its (damped) inverse, Z = kappa M^-1,
        Z^-1 = M kappa^-1 (damped), and E of eq (14).
    kappa_det : det kappa (undamped) [m^2].
    near_singular : whether |det kappa| < det_threshold at the last update.
    near_singular_steps : how many updates since ``reset`` were near-singular.
    xi1 : (2,) reference velocity in the robot frame, R(theta) p_T'.
    yaw_rate : w of eq (3) from the wheel rates [rad/s].
    fault : None, or "singular" (only with ``singularity="none"``).
    """

    def __init__(self, model: NominalModel, look_ahead: float = 0.0, lam: float = 1.0,
                 det_threshold: float = 2e-3, damping: float = 1e-4,
                 singularity: SingularityHandling = "damped", velocity_source: VelocitySource = "pose"):
        if not isinstance(model, NominalModel):
            raise ValueError(f"model = {model!r}: expected a NominalModel")
        if not (math.isfinite(look_ahead) and look_ahead >= 0.0):
            raise ValueError(f"look_ahead = {look_ahead!r}: expected a finite number >= 0")
        if not (math.isfinite(lam) and lam > 0.0):
            raise ValueError(f"lam = {lam!r}: expected a positive finite number")
        if not (math.isfinite(det_threshold) and det_threshold > 0.0):
            raise ValueError(f"det_threshold = {det_threshold!r}: expected a positive finite number")
        if not (math.isfinite(damping) and damping > 0.0):
            raise ValueError(f"damping = {damping!r}: expected a positive finite number")
        if singularity not in SINGULARITY_HANDLINGS:
            raise ValueError(f"singularity = {singularity!r}: expected one of {SINGULARITY_HANDLINGS}")
        if velocity_source not in VELOCITY_SOURCES:
            raise ValueError(f"velocity_source = {velocity_source!r}: expected one of {VELOCITY_SOURCES}")
        self.model = model
        self.look_ahead = float(look_ahead)
        self.lam = float(lam)
        self.det_threshold = float(det_threshold)
        self.damping = float(damping)
        self.singularity = singularity
        self.velocity_source = velocity_source

        (m11, m12), (m21, m22) = model.inertia
        det_m = m11 * m22 - m12 * m21
        self._m = (m11, m12, m21, m22)
        self._m_inv = (m22 / det_m, -m12 / det_m, -m21 / det_m, m11 / det_m)
        # M^-1 J with J = [[0, 1], [-1, 0]]: B(w) = c_B w J, so M^-1 B = c_B w (M^-1 J).
        a, b_, c, d = self._m_inv
        self._m_inv_j = (-b_, a, -d, c)

        # Every array attribute is a view into one flat buffer, so that an update publishes its 30
        # numbers with one write, by struct straight into the buffer's memory (numpy's assignment
        # from a tuple inspects each element first). Measured: 2.5 us per update, against 3.4 us
        # writing the arrays element by element.
        self._values = np.zeros(_VALUES)
        self._values_memory = memoryview(self._values)
        self._pack_values = struct.Struct(f"{_VALUES}d").pack_into
        (self.zeta, self.e, self.e_dot, self.xi1, self.kappa, self.kappa_inv, self.z, self.z_inv,
         self.e_matrix) = (self._values[part].reshape(shape) for part, shape in _LAYOUT)
        self.zeta_and_e = self._values[0:6]
        self.kappa_det = 0.0
        self.yaw_rate = 0.0
        self.near_singular = False
        self.near_singular_steps = 0
        self.fault: str | None = None
        # Scalars of the last update, reused by model_disturbance without re-reading arrays.
        self._last: tuple = ()
        self.values = (0.0,) * _VALUES
        self._inv = (0.0, 0.0, 0.0, 0.0)

    def reset(self) -> None:
        """Clear the near-singular counter and the fault."""
        self.near_singular_steps = 0
        self.near_singular = False
        self.fault = None
        self._inv = (0.0, 0.0, 0.0, 0.0)

    def update(self, pose: np.ndarray, velocity: np.ndarray, wheel_rate: np.ndarray,
               ref_position: np.ndarray, ref_velocity: np.ndarray) -> None:
        """Recompute every attribute from one sample.

        Parameters
        ----------
        pose : (3,) x_M, y_M, theta.
        velocity : (3,) x_M', y_M', theta' (world frame; used when ``velocity_source="pose"``).
        wheel_rate : (2,) phi_R', phi_L'.
        ref_position, ref_velocity : (2,) p_T and p_T' of the target.
        """
        x, y, th = pose.tolist()
        nu_r, nu_l = wheel_rate.tolist()
        xt, yt = ref_position.tolist()
        vxt, vyt = ref_velocity.tolist()
        r, b, L, lam = self.model.wheel_radius, self.model.half_track, self.look_ahead, self.lam
        c, s = math.cos(th), math.sin(th)
        dx = xt - x - L * c
        dy = yt - y - L * s
        e1 = c * dx + s * dy
        e2 = -s * dx + c * dy
        xi1 = c * vxt + s * vyt
        xi2 = -s * vxt + c * vyt
        v = 0.5 * r * (nu_r + nu_l)
        w = 0.5 * r / b * (nu_r - nu_l)
        if self.velocity_source == "wheels":
            # Eq (6) without slip: e' = kappa nu + xi1 = (w e2 - v, -w (e1 + L)) + R p_T'.
            ed1 = w * e2 - v + xi1
            ed2 = -w * (e1 + L) + xi2
        else:
            # Differentiate (5) with the measured motion: e' = w_m J e + R (p_T' - p_P'),
            # p_P' = p_M' + L w_m (-sin, cos).  Equal to (6) when there is no slip.
            xd, yd, wm = velocity.tolist()
            pdx = vxt - xd + L * wm * s
            pdy = vyt - yd - L * wm * c
            ed1 = wm * e2 + c * pdx + s * pdy
            ed2 = -wm * e1 - s * pdx + c * pdy

        # kappa of (6) with the look-ahead; det = -r^2 (e1 + L) / (2b).
        k11 = (e2 / b - 1.0) * 0.5 * r
        k12 = -(e2 / b + 1.0) * 0.5 * r
        k21 = -(e1 + L) * 0.5 * r / b
        k22 = -k21
        det = k11 * k22 - k12 * k21
        near = abs(det) < self.det_threshold
        self.near_singular = near
        if near:
            self.near_singular_steps += 1
        if near and self.singularity == "none":
            # The paper's plain inverse is unusable here: raise the fault, keep the last regular inverse.
            self.fault = "singular"
            i11, i12, i21, i22 = self._inv
        elif near:
            ratio = det / self.det_threshold
            delta2 = self.damping * (1.0 - ratio * ratio)
            # kappa^T (kappa kappa^T + delta^2 I)^-1, written out for 2x2.
            a11 = k11 * k11 + k12 * k12 + delta2
            a12 = k11 * k21 + k12 * k22
            a22 = k21 * k21 + k22 * k22 + delta2
            det_a = a11 * a22 - a12 * a12
            b11, b12, b22 = a22 / det_a, -a12 / det_a, a11 / det_a
            i11 = k11 * b11 + k21 * b12
            i12 = k11 * b12 + k21 * b22
            i21 = k12 * b11 + k22 * b12
            i22 = k12 * b12 + k22 * b22
        else:
            i11, i12, i21, i22 = k22 / det, -k12 / det, -k21 / det, k11 / det
        self._inv = (i11, i12, i21, i22)

        mi11, mi12, mi21, mi22 = self._m_inv
        z11 = k11 * mi11 + k12 * mi21
        z12 = k11 * mi12 + k12 * mi22
        z21 = k21 * mi11 + k22 * mi21
        z22 = k21 * mi12 + k22 * mi22
        m11, m12, m21, m22 = self._m
        zi11 = m11 * i11 + m12 * i21
        zi12 = m11 * i12 + m12 * i22
        zi21 = m21 * i11 + m22 * i21
        zi22 = m21 * i12 + m22 * i22
        # E = -kappa M^-1 B kappa^-1 = -c_B w kappa (M^-1 J) kappa^-1.
        j11, j12, j21, j22 = self._m_inv_j
        g = -self.model.coriolis_coefficient * w
        t11 = k11 * j11 + k12 * j21
        t12 = k11 * j12 + k12 * j22
        t21 = k21 * j11 + k22 * j21
        t22 = k21 * j12 + k22 * j22
        e11 = g * (t11 * i11 + t12 * i21)
        e12 = g * (t11 * i12 + t12 * i22)
        e21 = g * (t21 * i11 + t22 * i21)
        e22 = g * (t21 * i12 + t22 * i22)

        values = self.values = (e1, e2, ed1 + lam * e1, ed2 + lam * e2,    # zeta
                                e1, e2, ed1, ed2, xi1, xi2,                 # e, e', xi1
                                k11, k12, k21, k22, i11, i12, i21, i22,     # kappa, kappa^-1
                                z11, z12, z21, z22, zi11, zi12, zi21, zi22,  # Z, Z^-1
                                e11, e12, e21, e22)                         # E
        self._pack_values(self._values_memory, 0, *values)
        self.kappa_det = det
        self.yaw_rate = w
        self._last = (c, s, ed1, ed2, xi1, xi2, nu_r, nu_l, w, g, t11, t12, t21, t22,
                      e11, e12, e21, e22, z11, z12, z21, z22)

    def model_disturbance(self, ref_acceleration: np.ndarray, tau_d: np.ndarray, out: np.ndarray) -> np.ndarray:
        """The lumped d of (14) for the last update if the plant were the nominal model, no slip.

        d = -Z tau_d - kappa M^-1 B nu + kappa' nu + xi1' + lambda e' - E e', with
        xi1' = w J xi1 + R(theta) p_T'' and kappa' from e'. With the exact inverse this is (14)'s
        -Z tau_d + kappa' nu + xi1' + lambda e' - E xi1; written this way it is also the d that closes
        (15) where E uses the damped inverse. Written into ``out`` (2,) and returned.
        """
        out[0], out[1] = self.model_disturbance_of(*ref_acceleration.tolist(), *tau_d.tolist())
        return out

    def model_disturbance_of(self, axt: float, ayt: float, td1: float, td2: float) -> tuple[float, float]:
        """``model_disturbance`` on floats: p_T'' = (axt, ayt), tau_d = (td1, td2); returns (d1, d2)."""
        (c, s, ed1, ed2, xi1, xi2, nu_r, nu_l, w, g, t11, t12, t21, t22,
         e11, e12, e21, e22, z11, z12, z21, z22) = self._last
        rb = 0.5 * self.model.wheel_radius / self.model.half_track
        lam = self.lam
        # kappa' nu: row 1 of kappa changes with e2' (entries +-e2' r/(2b)), row 2 with e1'.
        kd_nu1 = ed2 * rb * (nu_r - nu_l)
        kd_nu2 = -ed1 * rb * (nu_r - nu_l)
        xid1 = w * xi2 + c * axt + s * ayt
        xid2 = -w * xi1 - s * axt + c * ayt
        # -kappa M^-1 B nu = g (kappa M^-1 J) nu with g = -c_B w.
        return ((-(z11 * td1 + z12 * td2) + g * (t11 * nu_r + t12 * nu_l) + kd_nu1 + xid1 + lam * ed1
                 - (e11 * ed1 + e12 * ed2)),
                (-(z21 * td1 + z22 * td2) + g * (t21 * nu_r + t22 * nu_l) + kd_nu2 + xid2 + lam * ed2
                 - (e21 * ed1 + e22 * ed2)))


class LumpedInputDisturbance:
    """The paper's disturbance read as the lumped d of (14), injected through a torque input.

    A plant takes an input disturbance tau_d of eq (4), which enters (15) as -Z tau_d. To make a
    given d_p(t) appear additively in zeta2' (the "lumped" reading of section 4.1), this callable
    returns tau_d = -Z^-1 d_p(t), with Z = kappa M^-1 of the true model at the plant's current
    state. Z does not depend on L or lambda (e1 + L and e2 are the target's coordinates relative
    to M), so one injector serves every controller. Near the axle line Z^-1 is the damped inverse
    of ``TrackingLayer``, so the injected torque stays bounded (by |M| / (2 sqrt(damping)) |d_p|).

    Use: give it as the plant's ``input_disturbance`` and ``bind`` it to the plant's observation
    (plants return one ``Observation`` object, updated in place, and sample tau_d at the start of a
    step, when that observation describes the state the step starts from)::

        injector = LumpedInputDisturbance(model, PaperSinusoid(), trajectory.sample)
        plant = AnalyticPlant(params, input_disturbance=injector)
        injector.bind(plant.reset(pose).sensed)

    Parameters
    ----------
    model : the true model (the plant's r, b, M, c_B).
    disturbance : d_p(t) -> (2,).
    reference : t -> ReferenceSample, the trajectory the run tracks.
    det_threshold, damping : of the damped inverse (``TrackingLayer``).
    """

    def __init__(self, model: NominalModel, disturbance, reference, det_threshold: float = 2e-3,
                 damping: float = 1e-4):
        if not callable(disturbance) or not callable(reference):
            raise ValueError("disturbance, reference: expected callables of time")
        self._layer = TrackingLayer(model, look_ahead=0.0, lam=1.0, det_threshold=det_threshold, damping=damping)
        self._disturbance = disturbance
        self._reference = reference
        self._sensed = None
        self._out = np.zeros(2)

    def bind(self, sensed) -> None:
        """Read the plant's state from ``sensed`` (an object with pose, velocity, wheel_rate)."""
        self._sensed = sensed

    def __call__(self, t: float) -> np.ndarray:
        """tau_d(t) = -Z^-1 d_p(t) at the bound state, (2,) (the same array every call)."""
        if self._sensed is None:
            raise ValueError("LumpedInputDisturbance: call bind(plant observation.sensed) before stepping")
        sensed = self._sensed
        reference = self._reference(t)
        layer = self._layer
        layer.update(sensed.pose, sensed.velocity, sensed.wheel_rate, reference.position, reference.velocity)
        d1, d2 = np.asarray(self._disturbance(t), dtype=float).tolist()
        zi = layer.z_inv
        self._out[0] = -(zi[0, 0] * d1 + zi[0, 1] * d2)
        self._out[1] = -(zi[1, 0] * d1 + zi[1, 1] * d2)
        return self._out
