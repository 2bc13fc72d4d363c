"""Table 1 and the eq (4) terms: the derivation against an independent kinetic-energy computation,
the printed variant against the paper's formulas, and dimensional homogeneity."""

import dataclasses
import math

import numpy as np
import pytest

from wmr_mj.params import MODEL_VARIANTS, SKEW, RobotParams, wheel_dynamics

# Table 1 of the paper, typed in here again rather than read from RobotParams.
MG, IG, MW, IW, ID, B, A, R = 10.0, 4.0, 2.0, 0.1, 0.05, 0.3, 0.2, 0.15


def kinetic_energy(nu: np.ndarray, mg=MG, ig=IG, mw=MW, iw=IW, i_d=ID, b=B, a=A, r=R) -> float:
    """Kinetic energy of platform and wheels, summed part by part, at wheel rates ``nu`` (no slip)."""
    v = r * (nu[0] + nu[1]) / 2
    w = r * (nu[0] - nu[1]) / (2 * b)
    platform = 0.5 * mg * (v**2 + (a * w) ** 2) + 0.5 * ig * w**2  # G moves at (v, a w) in the robot frame
    wheels = sum(0.5 * mw * (v - w * y) ** 2 for y in (-b, b))  # wheel centres at y = -b (right), +b (left)
    spin = 0.5 * iw * (nu[0] ** 2 + nu[1] ** 2) + 2 * 0.5 * i_d * w**2
    return platform + wheels + spin


def inertia_from_energy(**kwargs) -> np.ndarray:
    """M of T = nu^T M nu / 2 by polarisation: M_ij = T(e_i + e_j) - T(e_i) - T(e_j)."""
    e = np.eye(2)
    energy = [kinetic_energy(e[i], **kwargs) for i in range(2)]
    return np.array([[kinetic_energy(e[i] + e[j], **kwargs) - energy[i] - energy[j] for j in range(2)] for i in range(2)])


def test_derived_inertia_is_the_hessian_of_the_kinetic_energy():
    np.testing.assert_allclose(wheel_dynamics(RobotParams()).inertia, inertia_from_energy(), rtol=1e-13)


def test_derived_inertia_matches_the_notes():
    m = MG + 2 * MW
    i_m = IG + MG * A**2 + 2 * MW * B**2 + 2 * ID
    m11 = m * R**2 / 4 + i_m * R**2 / (4 * B**2) + IW
    m12 = m * R**2 / 4 - i_m * R**2 / (4 * B**2)
    np.testing.assert_allclose(wheel_dynamics(RobotParams()).inertia, [[m11, m12], [m12, m11]], rtol=1e-13)
    # shared/notes/paper.md quotes these to four places.
    assert round(m11, 4) == 0.4825 and round(m12, 4) == -0.2250


def test_derived_coriolis_slip_coefficients():
    dyn = wheel_dynamics(RobotParams())
    m = MG + 2 * MW
    i_m = IG + MG * A**2 + 2 * MW * B**2 + 2 * ID
    assert dyn.coriolis_coefficient == pytest.approx(MG * A * R**2 / (2 * B), rel=1e-13)
    np.testing.assert_allclose(dyn.slip.q, (dyn.inertia - IW * np.eye(2)) / R, rtol=1e-13)
    np.testing.assert_allclose(dyn.slip.q[0], [R / 4 * (m + i_m / B**2), R / 4 * (m - i_m / B**2)], rtol=1e-13)
    assert dyn.slip.c_coefficient == pytest.approx(-m * R / 2, rel=1e-13)
    np.testing.assert_allclose(dyn.slip.g, MG * A * R / (2 * B) * np.array([1.0, -1.0]), rtol=1e-13)
    assert dyn.slip.slip_coriolis == 1.0


def test_printed_terms_are_the_papers_formulas():
    # Transcribed from the lines after eq (4) of the paper.
    m11 = MG * (R**2 / 4 + A**2 * R**2 / (4 * B**2)) + R**2 / (4 * B**2) * (IG + 2 * ID) + 2 * MW * R**2 + IW
    m12 = MG * (R**2 / 4 - A**2 * R**2 / (4 * B**2)) - R**2 / (4 * B**2) * (IG + 2 * ID)
    q1 = MG * R / 4 * (1 + A**2 / B**2) + R / (4 * B) * (IG + 2 * ID)
    q2 = MG * R / 4 * (1 - A**2 / B**2) - R / (4 * B) * (IG + 2 * ID)
    dyn = wheel_dynamics(RobotParams(), "printed")
    np.testing.assert_allclose(dyn.inertia, [[m11, m12], [m12, m11]], rtol=1e-13)
    assert dyn.coriolis_coefficient == pytest.approx(MG * R**2 / (2 * B), rel=1e-13)
    np.testing.assert_allclose(dyn.slip.q, [[q1, q2], [q2, q1]], rtol=1e-13)
    assert dyn.slip.c_coefficient == pytest.approx(MG * R / 2, rel=1e-13)
    np.testing.assert_allclose(dyn.slip.g, MG * A * R / (2 * B) * np.array([1.0, -1.0]), rtol=1e-13)
    assert dyn.slip.slip_coriolis == 0.0
    assert round(m11, 4) == 0.5275  # the notes' printed value


def test_printed_and_derived_differ_where_the_notes_say():
    derived, printed = wheel_dynamics(RobotParams()), wheel_dynamics(RobotParams(), "printed")
    # m11: 2 mW r^2 printed where the derivation has mW r^2; m12 agrees.
    assert printed.inertia[0, 0] - derived.inertia[0, 0] == pytest.approx(MW * R**2, rel=1e-12)
    assert printed.inertia[0, 1] == pytest.approx(derived.inertia[0, 1], rel=1e-12)
    # B: the printed coefficient lacks the factor a.
    assert derived.coriolis_coefficient / printed.coriolis_coefficient == pytest.approx(A, rel=1e-12)


def test_coriolis_matrix_is_skew_and_inertia_positive_definite():
    for variant in MODEL_VARIANTS:
        dyn = wheel_dynamics(RobotParams(), variant)
        bw = dyn.coriolis(0.7)
        np.testing.assert_array_equal(bw, -bw.T)
        np.testing.assert_allclose(bw, dyn.coriolis_coefficient * 0.7 * SKEW)
        np.testing.assert_array_equal(dyn.inertia, dyn.inertia.T)
        assert np.all(np.linalg.eigvalsh(dyn.inertia) > 0)


def scaled(params: RobotParams, mass: float, length: float) -> RobotParams:
    """Same robot in other units: masses times ``mass``, lengths times ``length``."""
    return RobotParams(
        m_platform=params.m_platform * mass, i_platform=params.i_platform * mass * length**2,
        m_wheel=params.m_wheel * mass, i_wheel_spin=params.i_wheel_spin * mass * length**2,
        i_wheel_diameter=params.i_wheel_diameter * mass * length**2, half_track=params.half_track * length,
        com_offset=params.com_offset * length, wheel_radius=params.wheel_radius * length,
    )


# Exponents (mass, length) of each term in SI: M, B [kg m^2]; Q, C, G [kg m].
UNITS = {"inertia": (1, 2), "coriolis_coefficient": (1, 2), "q": (1, 1), "c_coefficient": (1, 1), "g": (1, 1)}


def homogeneity_error(variant: str, term: str) -> float:
    """Relative deviation of ``term`` from its SI scaling law when units change by (3, 2)."""
    mass, length = 3.0, 2.0
    base, other = wheel_dynamics(RobotParams(), variant), wheel_dynamics(scaled(RobotParams(), mass, length), variant)
    get = (lambda d: getattr(d.slip, term)) if term in ("q", "c_coefficient", "g") else (lambda d: getattr(d, term))
    p, q = UNITS[term]
    expected = np.asarray(get(base)) * mass**p * length**q
    return float(np.max(np.abs(np.asarray(get(other)) - expected)) / np.max(np.abs(expected)))


@pytest.mark.parametrize("term", list(UNITS))
def test_every_derived_term_has_consistent_units(term):
    assert homogeneity_error("derived", term) < 1e-12


def test_printed_q_and_b_are_the_terms_with_inconsistent_units():
    # Q's second term r/(4b)(IG + 2ID) has kg m^2 where Q needs kg m (it should be over b^2);
    # B's mG r^2/(2b) has kg m where B needs kg m^2 (the factor a is missing).
    assert homogeneity_error("printed", "q") > 0.1
    assert homogeneity_error("printed", "coriolis_coefficient") > 0.1
    for term in ("inertia", "c_coefficient", "g"):
        assert homogeneity_error("printed", term) < 1e-12


def test_energy_hessian_tracks_the_derivation_for_other_parameters():
    other = dict(mg=7.0, ig=1.3, mw=0.9, iw=0.02, i_d=0.011, b=0.21, a=0.05, r=0.08)
    params = RobotParams(m_platform=7.0, i_platform=1.3, m_wheel=0.9, i_wheel_spin=0.02,
                         i_wheel_diameter=0.011, half_track=0.21, com_offset=0.05, wheel_radius=0.08)
    np.testing.assert_allclose(wheel_dynamics(params).inertia, inertia_from_energy(**other), rtol=1e-13)


def test_total_mass_and_yaw_inertia():
    params = RobotParams()
    assert params.total_mass == MG + 2 * MW
    assert params.yaw_inertia_about_m == pytest.approx(IG + MG * A**2 + 2 * MW * B**2 + 2 * ID, rel=1e-14)


@pytest.mark.parametrize("name", [f.name for f in dataclasses.fields(RobotParams)])
@pytest.mark.parametrize("value", [-1.0, math.nan, math.inf, "1", True])
def test_bad_parameters_raise(name, value):
    with pytest.raises(ValueError, match=name):
        RobotParams(**{name: value})


def test_zero_is_allowed_only_for_the_com_offset():
    assert RobotParams(com_offset=0.0).com_offset == 0.0
    with pytest.raises(ValueError, match="half_track"):
        RobotParams(half_track=0.0)


def test_unknown_variant_raises():
    with pytest.raises(ValueError, match="variant"):
        wheel_dynamics(RobotParams(), "exact")
