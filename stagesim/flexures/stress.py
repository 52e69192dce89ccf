"""Maximum normal stress in notch hinges and leaf flexures.

The critical flexure of a stage is found from the loads at each flexure's compliance centre (the joint
forces of the lumped model): bending about z and y plus axial force, evaluated along the flexure where
the bending moment M(x) = M_c + F x grows with the distance x from the centre.
"""

from __future__ import annotations

import functools

import numpy as np

from stagesim.flexures.notch import notch_thickness_profile

__all__ = [
    "notch_stress_concentration",
    "notch_stress_concentration_peterson",
    "notch_stress_for_rotation",
    "beam_stress_for_deflection",
    "section_max_stress",
    "section_max_stress_batch",
    "sections_max_stress",
    "check_sections",
    "notch_stations",
    "beam_stations",
    "notch_max_stress",
    "beam_max_stress",
]


def _check_positive(name: str, value: float, unit: str = "m") -> None:
    if not value > 0.0:
        raise ValueError(f"{name} must be > 0 {unit}, got {value!r} {unit}")


def notch_stress_concentration(R: float, t: float) -> float:
    """Bending stress-concentration factor of a right-circular notch, K_t = (1 + t/(2R))^(9/20) [-].

    Parameters
    ----------
    R : float
        Notch radius [m].
    t : float
        Minimum thickness [m].

    Returns
    -------
    float
        Peak-to-nominal stress ratio at the notch root, nominal stress 6 M / (b t^2) on the minimum
        section t x b. 1.022 at t/R = 0.1, 1.200 at t/R = 1.

    Notes
    -----
    Provenance. This power law is widely quoted for notch hinges with the attribution "Lobontiu,
    *Compliant Mechanisms: Design of Flexure Hinges* (CRC 2002), fitted to Peterson's charts as given by
    Pilkey". Neither book, nor any other primary text stating this formula, was available to the
    project's source search (see ``docs/theory.md``), so the attribution is unconfirmed and the formula
    is kept as a legacy choice, not as a quoted result.

    What was checked. A right-circular notch is a flat bar of width D = t + 2R with two opposite
    semicircular edge notches of radius r = R. For that geometry in bending, Peterson's Chart 2.24
    polynomial (see :func:`notch_stress_concentration_peterson`) lies 0-6 % above this power law for
    0.05 <= t/R <= 1.5 (largest gap 5.7 % at t/R = 0.3); the two agree within 0.5 % at t/R = 1.5.
    The power law is therefore slightly non-conservative; use the Peterson form for fatigue margins.
    """
    _check_positive("notch radius R", R)
    _check_positive("notch thickness t", t)
    return float((1.0 + t / (2.0 * R)) ** 0.45)


def notch_stress_concentration_peterson(R: float, t: float) -> float:
    """K_t of a bar with opposite semicircular notches in bending (Peterson Chart 2.24 fit) [-].

    Parameters
    ----------
    R : float
        Notch radius [m] (semicircular notch: depth = radius).
    t : float
        Minimum thickness (net section) [m]; full width D = t + 2R.

    Notes
    -----
    K_t = 3.065 - 6.637 x + 8.229 x^2 - 3.636 x^3 with x = 2R / D, nominal stress on the net section
    (the minimum thickness t). It tends to 1.021 for t -> 0 (x -> 1), the shallow-notch end of the chart.

    References
    ----------
    W. D. Pilkey, D. F. Pilkey, *Peterson's Stress Concentration Factors*, 3rd ed., Wiley 2008,
    Chart 2.24 (opposite semicircular notches in a flat bar, bending); chart number as stated in the
    transcription below, not checked against the book.
    Coefficients as transcribed in Reuel Smith's R function ``stress.concentration.factor`` (2022-2024,
    case "RB2. Rectangular Bar with Opposite Semi-circle Edge Notches", loadtype 2 = bending),
    read in the public code index; the book itself was not available.
    """
    _check_positive("notch radius R", R)
    _check_positive("notch thickness t", t)
    x = 2.0 * R / (t + 2.0 * R)
    return float(3.065 - 6.637 * x + 8.229 * x**2 - 3.636 * x**3)


def notch_stress_for_rotation(k_rz: float, b: float, R: float, t: float, theta: float) -> float:
    """Peak bending stress K_t 6 K_theta |theta| / (b t^2) [Pa] for an in-plane rotation theta [rad].

    Parameters
    ----------
    k_rz : float
        Rotational stiffness of the hinge [N m/rad] (from the model the design uses).
    b, R, t : float
        Depth, radius, minimum thickness [m].
    theta : float
        Rotation of one end block relative to the other [rad].
    """
    _check_positive("rotational stiffness k_rz", k_rz, "N m/rad")
    _check_positive("notch depth b", b)
    return notch_stress_concentration(R, t) * 6.0 * k_rz * abs(theta) / (b * t**2)


def beam_stress_for_deflection(E: float, l: float, t: float, delta: float, guided: bool = True) -> float:
    """Peak bending stress of a leaf for a lateral end deflection delta [m] (Euler-Bernoulli) [Pa].

    Fixed-guided: sigma = 3 E t |delta| / l^2 (end moments 6 E I delta / l^2);
    cantilever: sigma = 3 E t |delta| / (2 l^2).
    """
    _check_positive("Young's modulus E", E, "Pa")
    _check_positive("beam length l", l)
    _check_positive("beam thickness t", t)
    factor = 3.0 if guided else 1.5
    return factor * E * t * abs(delta) / l**2


def section_max_stress(loads, x, h, b: float, kt: float = 1.0) -> float:
    """Largest normal stress along a flexure of rectangular section h(x) x b [Pa].

    Parameters
    ----------
    loads : (6,) or (6, k) float
        [F_x, F_y, F_z, M_x, M_y, M_z] at the compliance centre, flexure frame [N, N m]; k load cases as
        columns give (k,) results.
    x : (n,) float
        Stations along the flexure, measured from the centre [m].
    h : (n,) float
        Thickness at the stations [m].
    b : float
        Depth [m].
    kt : float
        Stress-concentration factor applied to the bending terms [-].

    Notes
    -----
    sigma(x) = |F_x|/(b h) + K_t [ 6 |M_z + F_y x| / (b h^2) + 6 |M_y - F_z x| / (h b^2) ];
    the moduli of the terms are added, which is exact at the corner of the section where both bending
    stresses peak with the same sign, and conservative otherwise. Shear and torsion stresses are left
    out (they vanish where bending peaks).
    """
    loads = np.asarray(loads, dtype=float)
    if loads.shape[:1] != (6,) or loads.ndim > 2:
        raise ValueError(f"loads must have shape (6,) or (6, k) [N, N m], got shape {loads.shape}")
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    _check_positive("section depth b", b)
    if not np.all(h > 0.0):
        raise ValueError(f"section thickness h must be > 0 m everywhere, got min {float(np.min(h))!r} m")
    if not kt >= 1.0:
        raise ValueError(f"stress-concentration factor kt must be >= 1, got {kt!r} (dimensionless)")
    cases = loads if loads.ndim == 2 else loads[:, None]
    peak = _peak_stress(cases[None], x[None], h[None], np.array([float(b)]), np.array([float(kt)]))[0]
    return float(peak[0]) if loads.ndim == 1 else peak


def section_max_stress_batch(loads, x, h, b, kt) -> np.ndarray:
    """:func:`section_max_stress` of n flexures with the same number of stations at once [Pa].

    Parameters
    ----------
    loads : (n, 6, k) float
        Centre loads of each flexure, k load cases as columns [N, N m].
    x, h : (n, s) float
        Stations from each flexure's centre and the thickness there [m].
    b, kt : (n,) float
        Depth [m] and stress-concentration factor [-] of each.

    Returns
    -------
    (n, k) float
        Equal, element by element, to :func:`section_max_stress` of each flexure (the same operations).
    """
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    if x.ndim != 2 or h.shape != x.shape:
        raise ValueError(f"expected loads (n, 6, k), x and h (n, s), b and kt (n,), got x {x.shape}, h {h.shape}")
    # The stations one flexure after another: sections_max_stress with s stations each.
    return sections_max_stress(loads, x.ravel(), h.ravel(), b, kt, np.full(x.shape[0], x.shape[1]))


def check_sections(b: np.ndarray, h: np.ndarray, kt: np.ndarray) -> None:
    """The checks of :func:`sections_max_stress`: ValueError unless every depth `b` [m] and thickness
    `h` [m] is > 0 and every stress-concentration factor `kt` [-] is >= 1 (arrays of any shape)."""
    if not (b > 0.0).all():
        raise ValueError(f"section depth b must be > 0 m, got min {float(np.min(b))!r} m")
    if not (h > 0.0).all():
        raise ValueError(f"section thickness h must be > 0 m everywhere, got min {float(np.min(h))!r} m")
    if not (kt >= 1.0).all():
        raise ValueError(f"stress-concentration factor kt must be >= 1, got min {float(np.min(kt))!r} (dimensionless)")


def sections_max_stress(loads, x, h, b, kt, counts) -> np.ndarray:
    """:func:`section_max_stress` of n flexures, each with its own number of stations, at once [Pa].

    Parameters
    ----------
    loads : (n, 6, k) float
        Centre loads of each flexure, k load cases as columns [N, N m].
    x, h : (m,) float
        Stations from the centre and the thickness there [m], every flexure's one after another.
    b, kt : (n,) float
        Depth [m] and stress-concentration factor [-] of each.
    counts : (n,) int
        Number of stations of each (>= 1, summing to m).

    Returns
    -------
    (n, k) float
        Equal, element by element, to :func:`section_max_stress` of each flexure: the same operations on
        each station, then the largest of each flexure's.
    """
    loads = np.asarray(loads, dtype=float)
    x = np.asarray(x, dtype=float)
    h = np.asarray(h, dtype=float)
    b = np.asarray(b, dtype=float)
    kt = np.asarray(kt, dtype=float)
    counts = np.asarray(counts, dtype=int)
    n = loads.shape[0]
    if loads.ndim != 3 or loads.shape[1] != 6 or b.shape != (n,) or kt.shape != (n,) or counts.shape != (n,) \
            or not (counts >= 1).all() or x.shape != (int(counts.sum()),) or h.shape != x.shape:
        raise ValueError(f"expected loads (n, 6, k), b, kt and counts >= 1 (n,), x and h (sum(counts),), got "
                         f"{loads.shape}, {b.shape}, {kt.shape}, {counts.shape}, {x.shape}, {h.shape}")
    check_sections(b, h, kt)
    # _peak_stress's elementwise operations station by station, on component x case x station arrays
    # (contiguous, stations innermost: long inner loops), then the largest over each flexure's stations.
    components = np.repeat(np.ascontiguousarray(loads.transpose(1, 2, 0)), counts, axis=2)  # (6, k, m)
    sigma = _stress(components, x, h, np.repeat(b, counts), np.repeat(kt, counts))  # (k, m)
    return np.maximum.reduceat(sigma, np.cumsum(counts) - counts, axis=1).T


def _peak_stress(loads: np.ndarray, x: np.ndarray, h: np.ndarray, b: np.ndarray, kt: np.ndarray) -> np.ndarray:
    # loads (n, 6, k), x and h (n, s), b and kt (n,) -> (n, k): the Notes' sigma(x), maximum over x.
    components = [loads[:, i, :, None] for i in range(6)]  # (n, k, 1) each
    return _stress(components, x[:, None, :], h[:, None, :], b[:, None, None], kt[:, None, None]).max(axis=-1)


def _stress(components, x: np.ndarray, h: np.ndarray, b: np.ndarray, kt: np.ndarray) -> np.ndarray:
    # The Notes' sigma, |F_x| / (b h) + kt (6 |M_z + F_y x| / (b h^2) + 6 |M_y - F_z x| / (h b^2)), each
    # operation in that order (in place where the operand is a temporary); `components` F_x .. M_z
    # broadcast against x, h, b, kt to the full shape.
    fx, fy, fz, _, my, mz = components
    bending_z = fy * x
    np.add(mz, bending_z, out=bending_z)
    np.abs(bending_z, out=bending_z)
    np.multiply(6.0, bending_z, out=bending_z)
    np.divide(bending_z, b * h**2, out=bending_z)
    bending_y = fz * x
    np.subtract(my, bending_y, out=bending_y)
    np.abs(bending_y, out=bending_y)
    np.multiply(6.0, bending_y, out=bending_y)
    np.divide(bending_y, h * b**2, out=bending_y)
    np.add(bending_z, bending_y, out=bending_z)
    np.multiply(kt, bending_z, out=bending_z)
    sigma = np.abs(fx) / (b * h)
    np.add(sigma, bending_z, out=sigma)
    return sigma


def notch_max_stress(loads, b: float, R: float, t: float, n: int = 201) -> float:
    """Largest normal stress in a right-circular notch hinge under centre loads [Pa].

    `loads` (6,) or (6, k) as in :func:`section_max_stress`.

    The notch-root factor :func:`notch_stress_concentration` is applied along the whole notch, which is
    conservative away from the root where the nominal stress is lower anyway.
    """
    if n < 3 or n % 2 == 0:
        raise ValueError(f"station count n must be odd and >= 3 (to include the centre), got {n!r} (dimensionless)")
    _check_positive("notch radius R", R)
    _check_positive("notch thickness t", t)
    x, h = notch_stations(R, t, n)
    return section_max_stress(loads, x, h, b, notch_stress_concentration(R, t))


@functools.lru_cache(maxsize=1024)
def notch_stations(R: float, t: float, n: int = 201) -> tuple[np.ndarray, np.ndarray]:
    """Stations x from the centre and thickness h(x) of a right-circular notch, where
    :func:`notch_max_stress` evaluates it [m]: (n,) each, read-only (memoised: they repeat for every
    hinge of a stage and every variant of a sweep)."""
    x = np.linspace(-R, R, n)
    h = notch_thickness_profile(x, R, t)
    x.flags.writeable = False
    h.flags.writeable = False
    return x, h


def beam_max_stress(loads, b: float, l: float, t: float) -> float:
    """Largest normal stress in a uniform leaf under midpoint loads [Pa] (peak at the roots, K_t = 1).

    `loads` (6,) or (6, k) as in :func:`section_max_stress`.
    """
    x, h = beam_stations(l, t)
    return section_max_stress(loads, x, h, b, 1.0)


@functools.lru_cache(maxsize=1024)
def beam_stations(l: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Stations (the two roots and the middle) and thickness of a uniform leaf of length `l`, thickness
    `t`, where :func:`beam_max_stress` evaluates it [m]: (3,) each, read-only (memoised, as
    :func:`notch_stations`)."""
    _check_positive("beam length l", l)
    _check_positive("beam thickness t", t)
    x, h = np.array([-0.5 * l, 0.0, 0.5 * l]), np.full(3, t)
    x.flags.writeable = False
    h.flags.writeable = False
    return x, h
