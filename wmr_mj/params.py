"""Table 1 of the paper and the wheel-coordinate dynamics terms of eq (4), derived and as printed.

Conventions used everywhere in wmr-mj: the robot frame has x forward and y to the left; the right
wheel sits at y = -b and the left at y = +b; wheel rates are positive when rolling forward. The
wheel centres move forward at r phi_R' + mu_R' and r phi_L' + mu_L' (mu' = longitudinal slip
velocity), so forward speed v = r (phi_R' + phi_L') / 2 + (mu_R' + mu_L') / 2 and yaw rate
w = r (phi_R' - phi_L') / (2 b) + (mu_R' - mu_L') / (2 b) (eqs 2-3). The lateral slip delta is a
displacement of M along +y of the robot frame, so u = delta' is the lateral velocity of M.

Derivation of the ``derived`` variant (Newton-Euler of the whole robot about M, projected on the
wheel coordinates). Total mass m = mG + 2 mW with its centre c = mG a / m ahead of M; yaw inertia
about M  I_M = IG + mG a^2 + 2 mW b^2 + 2 ID. In the rotating robot frame the ground forces
F_R, F_L (forward, at the wheels) and the lateral force (at the axle, no moment about M) satisfy
    F_R + F_L = m (v' - w u - c w^2) = m (v' - w u) - mG a w^2          (forward)
    b (F_R - F_L) = I_M w' + m c (u' + v w) = I_M w' + mG a (u' + v w)  (yaw about M)
and each wheel spins by IW phi'' = tau - r F. Eliminating F_R, F_L:
    tau_R,L = IW phi_R,L'' + (r/2) [m (v' - w u) - mG a w^2] +- (r/(2b)) [I_M w' + mG a (u' + v w)].
Substituting (2)-(3) and collecting: the phi'' terms give M; the w^2 and v w terms give
mG a r/(2b) w (r phi_L' + mu_L', -(r phi_R' + mu_R')) = B(w) (nu + mu'/r), i.e. B with c_B =
mG a r^2/(2b) and an extra slip Coriolis term B(w)/r mu' the paper omits; the mu'' terms give
Q = (M - IW I)/r; -(r/2) m w u gives C(w) = -(m r/2) w [1, 1]^T; the u' term gives
G = mG a r/(2b) [1, -1]^T. Here w is the full yaw rate of eq (3), slip included.
The spinning wheels' gyroscopic moment acts about the robot's x axis (roll) and so does not enter
the planar equations. Numbers for Table 1 and every difference from the printed formulas:
``docs/model_differences.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Literal

import numpy as np

ModelVariant = Literal["derived", "printed"]
MODEL_VARIANTS: tuple[str, ...] = ("derived", "printed")

# The pattern of B in eq (4): B(w) = c_B * w * SKEW (skew-symmetric, so B does no work).
SKEW = np.array([[0.0, 1.0], [-1.0, 0.0]])


@dataclass(frozen=True)
class RobotParams:
    """Physical parameters of the WMR, Table 1 of the paper (SI units).

    Attributes
    ----------
    m_platform : mG, mass of the platform [kg], its centre of mass G is ``a`` ahead of M.
    i_platform : IG, yaw inertia of the platform about G [kg m^2].
    m_wheel : mW, mass of each wheel [kg].
    i_wheel_spin : IW, inertia of each wheel about its rotation axis [kg m^2].
    i_wheel_diameter : ID, inertia of each wheel about a diameter [kg m^2].
    half_track : b, half the distance between the wheels [m] (Table 1: "radius of the wheel shaft").
    com_offset : a, distance from the axle midpoint M forward to G [m].
    wheel_radius : r [m].
    """

    m_platform: float = 10.0
    i_platform: float = 4.0
    m_wheel: float = 2.0
    i_wheel_spin: float = 0.1
    i_wheel_diameter: float = 0.05
    half_track: float = 0.3
    com_offset: float = 0.2
    wheel_radius: float = 0.15

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            # a = 0 (G on the axle) is a valid robot; every other Table 1 entry must be positive.
            lowest_ok = f.name == "com_offset"
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not numeric or not np.isfinite(value) or value < 0.0 or (value == 0.0 and not lowest_ok):
                expected = "a number >= 0" if lowest_ok else "a positive number"
                raise ValueError(f"RobotParams.{f.name} = {value!r}: expected {expected}")

    @property
    def total_mass(self) -> float:
        """m = mG + 2 mW [kg]."""
        return self.m_platform + 2.0 * self.m_wheel

    @property
    def yaw_inertia_about_m(self) -> float:
        """I_M = IG + mG a^2 + 2 mW b^2 + 2 ID [kg m^2], the yaw inertia of the whole robot about M."""
        return (
            self.i_platform
            + self.m_platform * self.com_offset**2
            + 2.0 * self.m_wheel * self.half_track**2
            + 2.0 * self.i_wheel_diameter
        )


def disc_wheels(params: RobotParams = RobotParams()) -> RobotParams:
    """``params`` with wheels that are uniform discs of their mass and radius: IW = mW r^2 / 2 and
    ID = mW r^2 / 4 (0.0225 and 0.01125 kg m^2 for Table 1's 2 kg, r = 0.15 m wheel).

    Table 1's IW = 0.1 kg m^2 is more than any 2 kg wheel of radius 0.15 m can have (a ring, all mass
    at the rim: mW r^2 = 0.045); the disc is a physically consistent wheel of the same mass and size
    (a rigid body: 2 ID = IW, the thin-disc limit). A scenario selects it with
    ``robot: {table1: {i_wheel_spin: 0.0225, i_wheel_diameter: 0.01125}}``.
    """
    spin = params.m_wheel * params.wheel_radius**2 / 2.0
    return replace(params, i_wheel_spin=spin, i_wheel_diameter=spin / 2.0)


@dataclass(frozen=True)
class SlipTerms:
    """Coefficients of the slip terms of eq (4): Q mu'' + slip_coriolis * B(w)/r mu' + C(w) delta' + G delta''.

    Attributes
    ----------
    q : Q, (2, 2) [kg m].
    c_coefficient : C(w) = c_coefficient * w * [1, 1]^T [kg m].
    g : G, (2,) [kg m].
    slip_coriolis : 1.0 in the derived model (the Coriolis force of the slip velocity,
        B(w)/r mu') and 0.0 as printed (the paper has no such term).
    """

    q: np.ndarray  # (2, 2)
    c_coefficient: float
    g: np.ndarray  # (2,)
    slip_coriolis: float


@dataclass(frozen=True)
class WheelDynamics:
    """Eq (4) in wheel coordinates for one model variant.

    Attributes
    ----------
    variant : "derived" or "printed".
    inertia : M, (2, 2) [kg m^2].
    coriolis_coefficient : c_B such that B(w) = c_B * w * SKEW [kg m^2].
    slip : the slip coefficients.
    """

    variant: str
    inertia: np.ndarray
    coriolis_coefficient: float
    slip: SlipTerms

    def coriolis(self, yaw_rate: float) -> np.ndarray:
        """B(w) of eq (4), (2, 2)."""
        return self.coriolis_coefficient * yaw_rate * SKEW


def wheel_dynamics(params: RobotParams, variant: str = "derived") -> WheelDynamics:
    """The eq (4) terms of ``params`` for ``variant`` ("derived" or "printed").

    The printed variant copies the paper's formulas verbatim; its differences from the derivation
    are listed in the README (model differences table, ``docs/model_differences.md``).

    Raises
    ------
    ValueError
        If ``variant`` is not one of ``MODEL_VARIANTS``.
    """
    mg, ig = params.m_platform, params.i_platform
    mw, iw, i_d = params.m_wheel, params.i_wheel_spin, params.i_wheel_diameter
    b, a, r = params.half_track, params.com_offset, params.wheel_radius
    if variant == "derived":
        m, i_m = params.total_mass, params.yaw_inertia_about_m
        m11 = m * r**2 / 4 + i_m * r**2 / (4 * b**2) + iw
        m12 = m * r**2 / 4 - i_m * r**2 / (4 * b**2)
        q1 = r / 4 * (m + i_m / b**2)
        q2 = r / 4 * (m - i_m / b**2)
        return WheelDynamics(
            variant="derived",
            inertia=np.array([[m11, m12], [m12, m11]]),
            coriolis_coefficient=mg * a * r**2 / (2 * b),
            slip=SlipTerms(
                q=np.array([[q1, q2], [q2, q1]]),
                # (r/2) m (-w u): the rotating-frame part of the forward acceleration, u = delta' along +y
                c_coefficient=-m * r / 2,
                g=mg * a * r / (2 * b) * np.array([1.0, -1.0]),
                slip_coriolis=1.0,
            ),
        )
    if variant == "printed":
        # Paper, after eq (4), verbatim: m11 with 2 mW r^2 (derived: mW r^2), B without a, Q without
        # its mW r and with the second term over b (not b^2), C with + sign and mG (derived: -m);
        # the slip Coriolis term B(w)/r mu' absent.
        m11 = mg * (r**2 / 4 + a**2 * r**2 / (4 * b**2)) + r**2 / (4 * b**2) * (ig + 2 * i_d) + 2 * mw * r**2 + iw
        m12 = mg * (r**2 / 4 - a**2 * r**2 / (4 * b**2)) - r**2 / (4 * b**2) * (ig + 2 * i_d)
        q1 = mg * r / 4 * (1 + a**2 / b**2) + r / (4 * b) * (ig + 2 * i_d)
        q2 = mg * r / 4 * (1 - a**2 / b**2) - r / (4 * b) * (ig + 2 * i_d)
        return WheelDynamics(
            variant="printed",
            inertia=np.array([[m11, m12], [m12, m11]]),
            coriolis_coefficient=mg * r**2 / (2 * b),
            slip=SlipTerms(
                q=np.array([[q1, q2], [q2, q1]]),
                c_coefficient=mg * r / 2,
                g=mg * a * r / (2 * b) * np.array([1.0, -1.0]),
                slip_coriolis=0.0,
            ),
        )
    raise ValueError(f"model variant {variant!r}: expected one of {', '.join(MODEL_VARIANTS)}")
