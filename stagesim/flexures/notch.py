"""Right-circular notch hinge: closed-form compliances and the lumped 6-DOF stiffness.

Geometry (Yong et al. 2009, Fig. 1a): a bridge of length 2R between two circular cut-outs of radius R,
minimum thickness t at the centre, depth b (the plate thickness). With x from the notch centre,

    h(x) = t + 2R - 2 sqrt(R^2 - x^2),   -R <= x <= R.

Shorthand used by the closed forms (``flexure-equations.md`` notation):
beta = t/(2R), a = 1 + beta, s = sqrt(2 beta + beta^2), T = arctan(sqrt((2 + beta)/beta)).

All functions take SI values (E [Pa], lengths [m]) and return compliances [m/N] or [rad/(N m)] or
stiffnesses [N/m] or [N m/rad]. They are exact Euler-Bernoulli integrals unless the name says otherwise.
"""

from __future__ import annotations

import functools

from typing import Callable

import numpy as np

from stagesim.flexures.stiffness import FlexureStiffness
from stagesim.flexures.torsion import rectangle_torsion_constant

__all__ = [
    "notch_thickness_profile",
    "axial_integral",
    "rotation_compliance_paros_weisbord",
    "rotation_stiffness_paros_weisbord_simplified",
    "rotation_compliance_lobontiu",
    "lateral_end_compliance_lobontiu",
    "axial_compliance_paros_weisbord",
    "axial_compliance_paros_weisbord_simplified",
    "centre_lateral_bending_compliance",
    "shear_compliance",
    "out_of_plane_rotation_compliance",
    "out_of_plane_translation_compliance",
    "torsion_stiffness_saint_venant",
    "torsion_stiffness_restrained",
    "notch_stiffness",
    "ROTATION_MODELS",
    "ROTATION_MODEL_VALIDITY",
    "DEFAULT_ROTATION_MODEL",
    "rotation_stiffness",
]

#: Timoshenko energy form factor of a rectangle (Gere & Timoshenko): shear compliance 6/5 dx/(G A).
SHEAR_FORM_FACTOR = 6.0 / 5.0


def _check_geometry(R: float, t: float) -> None:
    if not R > 0.0:
        raise ValueError(f"notch radius R must be > 0 m, got {R!r} m")
    if not t > 0.0:
        raise ValueError(f"notch thickness t must be > 0 m, got {t!r} m")


def _check_section(modulus: float, b: float, name: str = "Young's modulus E") -> None:
    if not modulus > 0.0:
        raise ValueError(f"{name} must be > 0 Pa, got {modulus!r} Pa")
    if not b > 0.0:
        raise ValueError(f"notch depth b must be > 0 m, got {b!r} m")


def _shorthand(R: float, t: float) -> tuple[float, float, float, float]:
    beta = t / (2.0 * R)
    a = 1.0 + beta
    s = np.sqrt(2.0 * beta + beta**2)
    T = np.arctan(np.sqrt((2.0 + beta) / beta))
    return beta, a, s, T


def notch_thickness_profile(x, R: float, t: float):
    """Local thickness h(x) = t + 2R - 2 sqrt(R^2 - x^2) [m] for |x| <= R [m]."""
    x = np.asarray(x, dtype=float)
    return t + 2.0 * R - 2.0 * np.sqrt(np.clip(R**2 - x**2, 0.0, None))


def axial_integral(R: float, t: float) -> float:
    """I1 = int_{-R}^{R} dx / h(x) [-] (dimensionless, a function of t/R only).

    Notes
    -----
    I1 = -pi/2 + 2 a T / s, the bracket of Paros & Weisbord's axial compliance (``flexure-equations.md``
    §1.2, identity [D, V]).
    """
    _check_geometry(R, t)
    _, a, s, T = _shorthand(R, t)
    return float(-np.pi / 2.0 + 2.0 * a * T / s)


def rotation_compliance_paros_weisbord(E: float, b: float, R: float, t: float) -> float:
    """In-plane rotational compliance theta_z / M_z, Paros & Weisbord full form [rad/(N m)].

    Notes
    -----
    theta/M = 3 / (2 E b R^2) * 1/(2 beta + beta^2) *
    [ (3 + 4 beta + 2 beta^2) / ((1 + beta)(2 beta + beta^2))
      + 6 (1 + beta) / (2 beta + beta^2)^(3/2) * arctan(sqrt((2 + beta)/beta)) ].

    Identical to the Euler-Bernoulli integral 12/(E b) int dx/h^3 for any t/R > 0. Within about +-4 % of
    3-D FE for b/t >= 10 and 0.1 <= t/R <= 1 (``flexure-equations.md`` §1.6).

    References
    ----------
    J. M. Paros, L. Weisbord, "How to design flexure hinges", Machine Design 37 (1965) 151-156.
    """
    _check_geometry(R, t)
    _check_section(E, b)
    beta, a, _, T = _shorthand(R, t)
    q = 2.0 * beta + beta**2
    bracket = (3.0 + 4.0 * beta + 2.0 * beta**2) / (a * q) + 6.0 * a / q**1.5 * T
    return float(3.0 / (2.0 * E * b * R**2) / q * bracket)


def rotation_stiffness_paros_weisbord_simplified(E: float, b: float, R: float, t: float) -> float:
    """In-plane rotational stiffness, Paros & Weisbord simplified form, K = 2 E b t^(5/2) / (9 pi sqrt(R)).

    Returns [N m/rad]. The beta -> 0 limit of the full form: 0.6 % soft at t/R = 0.05, 12 % soft at
    t/R = 1 (``flexure-equations.md`` §1.2 table). Valid for t << R.
    """
    _check_geometry(R, t)
    _check_section(E, b)
    return float(2.0 * E * b * t**2.5 / (9.0 * np.pi * np.sqrt(R)))


def rotation_compliance_lobontiu(E: float, b: float, R: float, t: float) -> float:
    """In-plane rotational compliance, Lobontiu's closed form [rad/(N m)].

    Notes
    -----
    C = 24 r / (E w t^3 (2r + t)(4r + t)^3) *
    [ t (4r + t)(6 r^2 + 4 r t + t^2) + 6 r (2r + t)^2 sqrt(t (4r + t)) arctan(sqrt(1 + 4r/t)) ],
    with r = R, w = b. Numerically the same as the full Paros-Weisbord form (another algebraic route to the
    same integral) for any R.

    Erratum: the transcription in ``flexure-equations.md`` §1.3 (and the commented-out line of
    ``LobontiuSymmetricCircularFun.m``) has 24 r^2 in the prefactor. That is dimensionally wrong (the
    result would carry an extra length) and agrees with the integral only at r = 1; the prefactor used
    here is 24 r.

    References
    ----------
    N. Lobontiu, *Compliant Mechanisms: Design of Flexure Hinges*, CRC Press 2002, ch. 2; transcribed in
    rsaleeb/Compliant-Joint-Selection ``LobontiuSymmetricCircularFun.m`` @ 95e8f8b.
    """
    _check_geometry(R, t)
    _check_section(E, b)
    r, w = R, b
    root = np.sqrt(t * (4.0 * r + t))
    bracket = t * (4.0 * r + t) * (6.0 * r**2 + 4.0 * r * t + t**2) + 6.0 * r * (
        2.0 * r + t
    ) ** 2 * root * np.arctan(np.sqrt(1.0 + 4.0 * r / t))
    return float(24.0 * r / (E * w * t**3 * (2.0 * r + t) * (4.0 * r + t) ** 3) * bracket)


def lateral_end_compliance_lobontiu(E: float, b: float, R: float, t: float) -> float:
    """End deflection per end force, u_y / F_y, notch clamped at the other end [m/N] (bending only).

    Notes
    -----
    Lobontiu's closed form for l = 2r (``flexure-equations.md`` §1.3); equal to
    12/(E b) int xi^2 dx / h^3 with xi the distance from the loaded end.
    """
    _check_geometry(R, t)
    _check_section(E, b)
    r, w = R, b
    pi = np.pi
    q5 = np.sqrt(t**5 * (4.0 * r + t) ** 5)
    term1 = 2.0 * (2.0 + pi) * r + pi * t
    term2 = 8.0 * r**3 * (44.0 * r**2 + 28.0 * r * t + 5.0 * t**2) / (t**2 * (4.0 * r + t) ** 2)
    poly = (
        -80.0 * r**4
        + 24.0 * r**3 * t
        + 8.0 * (3.0 + 2.0 * pi) * r**2 * t**2
        + 4.0 * (1.0 + 2.0 * pi) * r * t**3
        + pi * t**4
    )
    term3 = (2.0 * r + t) * np.sqrt(t * (4.0 * r + t)) * poly / q5
    term4 = (
        -8.0
        * (2.0 * r + t) ** 4
        * (-6.0 * r**2 + 4.0 * r * t + t**2)
        / q5
        * np.arctan(np.sqrt(1.0 + 4.0 * r / t))
    )
    return float(3.0 / (4.0 * E * w * (2.0 * r + t)) * (term1 + term2 + term3 + term4))


def axial_compliance_paros_weisbord(E: float, b: float, R: float, t: float) -> float:
    """Axial compliance u_x / F_x = I1 / (E b) [m/N], Paros & Weisbord full form (exact E-B)."""
    _check_section(E, b)
    return axial_integral(R, t) / (E * b)


def axial_compliance_paros_weisbord_simplified(E: float, b: float, R: float, t: float) -> float:
    """Axial compliance, simplified form (pi sqrt(R/t) - 2.57)/(E b) [m/N].

    Poor away from t << R (0.90 of the full value at t/R = 0.2); kept for comparison only.
    """
    _check_geometry(R, t)
    _check_section(E, b)
    return float((np.pi * np.sqrt(R / t) - 2.57) / (E * b))


def centre_lateral_bending_compliance(E: float, b: float, R: float, t: float) -> float:
    """C_c = 12/(E b) int x^2 dx / h^3, the bending part of the centre-referred lateral compliance [m/N].

    Notes
    -----
    Obtained exactly from the end-load compliance by the parallel-axis identity
    C_y,Fy = R^2 C_theta_z + C_c (``flexure-equations.md`` §1.1, [D, V]).
    """
    return lateral_end_compliance_lobontiu(E, b, R, t) - R**2 * rotation_compliance_lobontiu(E, b, R, t)


def shear_compliance(G: float, b: float, R: float, t: float) -> float:
    """Timoshenko shear compliance C_s = (6/5)/(G b) int dx/h [m/N] (same for y and z shear)."""
    _check_section(G, b, "shear modulus G")
    return SHEAR_FORM_FACTOR * axial_integral(R, t) / (G * b)


def out_of_plane_rotation_compliance(E: float, b: float, R: float, t: float) -> float:
    """theta_y / M_y = 12 I1 / (E b^3) [rad/(N m)]: bending about the thickness direction."""
    _check_section(E, b)
    return 12.0 * axial_integral(R, t) / (E * b**3)


def _x2_over_h_integral(R: float, t: float) -> float:
    """int_{-R}^{R} x^2 / h dx = (R^2/2) [pi/2 + 2a + pi s^2 - 4 a s T] [m^2] (``flexure-equations.md`` §1.3)."""
    _, a, s, T = _shorthand(R, t)
    return float(R**2 / 2.0 * (np.pi / 2.0 + 2.0 * a + np.pi * s**2 - 4.0 * a * s * T))


def out_of_plane_translation_compliance(E: float, G: float, b: float, R: float, t: float) -> float:
    """Centre-referred out-of-plane compliance u_z / F_z = 12/(E b^3) int x^2/h dx + C_s [m/N]."""
    _check_geometry(R, t)
    _check_section(E, b)
    return 12.0 / (E * b**3) * _x2_over_h_integral(R, t) + shear_compliance(G, b, R, t)


@functools.lru_cache(maxsize=8)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1] (an eigenvalue problem: computed once per n)."""
    nodes, weights = np.polynomial.legendre.leggauss(n)
    nodes.flags.writeable = False
    weights.flags.writeable = False
    return nodes, weights


def torsion_stiffness_saint_venant(G: float, b: float, R: float, t: float, n: int = 64) -> float:
    """St-Venant torsional stiffness 1 / int dx / (G J(h(x)), b) [N m/rad].

    Parameters
    ----------
    G : float
        Shear modulus [Pa].
    b, R, t : float
        Depth, radius, minimum thickness [m].
    n : int
        Gauss-Legendre nodes per panel [-].

    Notes
    -----
    The integral is taken in x = R sin(phi), which removes the square-root behaviour of h at the ends.
    The integrand 1/J ~ 1/(t + R phi^2)^3 peaks at the centre with a width of about sqrt(t/R) in phi, so
    the half-range [0, pi/2] is split into panels with edges at w, 2w, 4w, ... (w = sqrt(t/R)/2), each
    with n nodes; n = 64 converges to better than 1e-12 relative for 1e-3 <= t/R <= 2.
    (A single 64-point rule over the whole range, used before, was 3e-6 off at t/R = 0.05 and 2 % off
    at t/R = 0.01.)
    """
    _check_geometry(R, t)
    _check_section(G, b, "shear modulus G")
    if n < 2:
        raise ValueError(f"node count n must be >= 2, got {n!r} (dimensionless)")
    nodes, weights = _gauss_legendre(n)
    half = np.pi / 2.0
    width = 0.5 * np.sqrt(t / R)
    edges = [0.0]
    edge = width
    while edge < half:
        edges.append(edge)
        edge *= 2.0
    edges.append(half)
    # All panels' nodes in one array (row i: panel i): the integrand is elementwise, so each value is
    # the one a panel-by-panel evaluation gives, and each row is summed on its own, in panel order.
    lo, hi = np.array(edges[:-1])[:, None], np.array(edges[1:])[:, None]
    phi = 0.5 * (hi - lo) * nodes + 0.5 * (hi + lo)
    h = notch_thickness_profile(R * np.sin(phi), R, t)
    integrand = R * np.cos(phi) / (G * rectangle_torsion_constant(b, h))
    total = 0.0
    for half_width, row in zip((0.5 * (hi - lo)).ravel().tolist(), weights * integrand):
        total += half_width * np.sum(row)
    return float(1.0 / (2.0 * total))


def torsion_stiffness_restrained(E: float, G: float, b: float, R: float, t: float) -> float:
    """Torsional stiffness with warping restrained by the rigid end blocks [N m/rad].

    Notes
    -----
    K_theta_x = 1 / int dx/(G J) + (b^2/12) / (C_c + C_s)

    The second term is the differential bending of the z-slices of the hinge guided between rigid blocks
    (derived model, ``flexure-equations.md`` §1.4 [D, F]); St-Venant torsion alone is 3 to 20 times too
    soft for notches with b/t >= 10. Against 3-D FE: -8 % ... +15 % (-8 % ... +3 % for b/t >= 10).
    """
    lateral = centre_lateral_bending_compliance(E, b, R, t) + shear_compliance(G, b, R, t)
    return torsion_stiffness_saint_venant(G, b, R, t) + (b**2 / 12.0) / lateral


def _k_pw(E, b, R, t, nu):
    return 1.0 / rotation_compliance_paros_weisbord(E, b, R, t)


def _k_pw_simplified(E, b, R, t, nu):
    return rotation_stiffness_paros_weisbord_simplified(E, b, R, t)


def _k_lobontiu(E, b, R, t, nu):
    return 1.0 / rotation_compliance_lobontiu(E, b, R, t)


RotationModel = Callable[[float, float, float, float, float], float]

#: In-plane rotational stiffness models by name: f(E, b, R, t, nu) -> K_theta_z [N m/rad].
#: Further published models register themselves here (see :mod:`stagesim.flexures`).
ROTATION_MODELS: dict[str, RotationModel] = {
    "paros_weisbord": _k_pw,
    "paros_weisbord_simplified": _k_pw_simplified,
    "lobontiu": _k_lobontiu,
}

#: Stated validity of each model in :data:`ROTATION_MODELS`, by name:
#: (t/R min, t/R max, lower band, upper band), the band being the relative deviation
#: K_model / K_exact - 1 from the exact Euler-Bernoulli integral 12/(E b) int dx/h^3 that the model
#: may show inside its range. Every registered model must have an entry (``tests/test_notch.py``).
#: Exact forms: identical to the integral (rounding only). PW simplified: the beta -> 0 limit of the
#: full form, 0.6 % soft at t/R = 0.05 and 12.2 % soft at t/R = 1 (``flexure-equations.md`` §1.2, [V]);
#: the band [-13 %, 0] states that.
ROTATION_MODEL_VALIDITY: dict[str, tuple[float, float, float, float]] = {
    "paros_weisbord": (0.02, 2.0, -1e-12, 1e-12),
    "lobontiu": (0.02, 2.0, -1e-12, 1e-12),
    "paros_weisbord_simplified": (1e-6, 1.0, -0.13, 0.0),
}

#: Default model: the exact Euler-Bernoulli value, within +-4 % of 3-D FE for the stage's b/t >= 10.
DEFAULT_ROTATION_MODEL = "paros_weisbord"


def rotation_stiffness(model: str, E: float, b: float, R: float, t: float, nu: float) -> float:
    """K_theta_z [N m/rad] of the named model in :data:`ROTATION_MODELS`; KeyError if unknown."""
    try:
        func = ROTATION_MODELS[model]
    except KeyError:
        known = ", ".join(repr(k) for k in sorted(ROTATION_MODELS))
        raise KeyError(f"unknown rotation model {model!r}; known: {known}") from None
    return func(E, b, R, t, nu)


# A pure function of floats, called for every notch of every built model (and again for the root zones of
# elastic parts): cached, so that the variants of a sweep recompute only the notches they change.
@functools.lru_cache(maxsize=4096)
def notch_stiffness(
    E: float, nu: float, b: float, R: float, t: float, model: str = DEFAULT_ROTATION_MODEL
) -> FlexureStiffness:
    """Lumped 6-DOF stiffness of a right-circular notch at its centre.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson's ratio [-].
    b : float
        Depth (plate thickness) [m].
    R : float
        Notch radius [m].
    t : float
        Minimum thickness [m].
    model : str
        Name in :data:`ROTATION_MODELS` for the in-plane rotational stiffness.

    Returns
    -------
    FlexureStiffness
        x: E b / I1; y: 1/(C_c + C_s); z: 1/(12/(E b^3) int x^2/h + C_s); rx: restrained torsion;
        ry: E b^3 / (12 I1); rz: the chosen model (``flexure-equations.md`` §1.7).

    Notes
    -----
    With the joints at the notch centre the E-B compliance matrix is diagonal, and the lumped springs
    reproduce the end-load compliances C_y,Fy, C_y,Mz and C_theta_z exactly.
    """
    if not -1.0 < nu < 0.5:
        raise ValueError(f"Poisson's ratio nu must lie in (-1, 0.5), got {nu!r} (dimensionless)")
    _check_geometry(R, t)
    _check_section(E, b)
    G = E / (2.0 * (1.0 + nu))
    return FlexureStiffness(
        x=1.0 / axial_compliance_paros_weisbord(E, b, R, t),
        y=1.0 / (centre_lateral_bending_compliance(E, b, R, t) + shear_compliance(G, b, R, t)),
        z=1.0 / out_of_plane_translation_compliance(E, G, b, R, t),
        rx=torsion_stiffness_restrained(E, G, b, R, t),
        ry=1.0 / out_of_plane_rotation_compliance(E, b, R, t),
        rz=rotation_stiffness(model, E, b, R, t, nu),
    )
