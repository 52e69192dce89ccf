"""Root zone of a right-circular notch joined to a part of the same material: its compliance per end.

A notch's closed forms (:mod:`stagesim.flexures.notch`) assume rigid blocks at its two end faces
(x = +-R from its centre). Joined to a part of the same material, the load enters the part through the
notch's throat region rather than over a rigid face, and the material behind the face (the *root zone*,
about one plate thickness in size) adds compliance to the notch's stiff directions: axial x, the
out-of-plane z and ry, the torsion rx (issue 13; ``flexure-equations.md`` section 1.6). The lumped model
with elastic parts (:mod:`stagesim.elastic`) ties each notch face rigidly to its part's condensation, so
that the part's own material is in, and adds this root compliance in series at every end on an elastic
part (:mod:`stagesim.condensed`).

Definition (the decomposition of a 3-D FE study, ``scripts/notch_3d_study.py``, function
``root_face_compliance``): a notch between two same-material blocks, clamped and loaded far from it,
has the compliance C_chain; the blocks alone with the notch face rigid, C_root and C_tip; the notch
between rigid blocks, C_notch (all 6x6 at the notch centre). The excess

    dC = C_chain - C_root - C_tip - C_notch = sum_(ends) P(d) diag(D) P(d)^T,   d = centre - end face,

is split into two equal end compliances D, diagonal in the notch frame at their end faces (the form
fits the 36 entries of dC within 1e-3 of its largest at every point).

Fit (labelled; ``fit_root_face`` of that script, re-run by ``tests/test_flexure_root.py``): per DOF,

    D_i = a_i (t/R)^p_i (b/2R)^q_i C_closed,i,

C_closed the ``paros_weisbord`` notch compliance of the same notch, from five 3-D FE points t/R in
{0.2, 0.463, 0.8} x b/2R in {1, 2.13, 4} (blocks 2 (t + 2R) wide, 3R long, nu = 0.33). Largest fit
error per DOF: x 2.7 %, z 8.7 %, rx 13.5 %, ry 1.2 %, rz 7.7 % of D (D itself is 2-25 % of the notch's
compliance, so of the stiffness a few tenths of a percent to 3 %). Blocks twice as wide change D by
-10.5...+14.6 % (z and rx the most; the others within 2.2 %). Stubby notches, t/R above
:data:`STUBBY_FROM` = 0.8: the law continues from its value there as (t/R / 0.8)^ps_i
(:data:`ROOT_FIT_STUBBY`), ps_i fitted to four more points, t/R = 1.2 at b/2R in {1, 2.13, 4} and
t/R = 1.6 at 2.13, with the base fit held (so the range below is unchanged); largest error there x 3.0 %,
z 15.7 %, rx 15.0 %, ry 1.3 %, rz 3.5 % of D (D grows to 20-60 % of the notch's compliance at t/R 1.2-1.6,
rz the least). Between rigid blocks the closed forms themselves are further off for such notches (the
same study: k_y 17 % and k_x 7-10 % stiffer in the FE, k_rx 12-19 % softer at t/R 1.2-1.6; at t/R 0.46:
11 %, 1 %, -1 %), which this term does not correct. Across t (y) the decomposition gives a
small negative D (-1 to -4 % of the notch's y compliance at every point: the rigid-face blocks
over-constrain their faces' warping); the model takes D_y = 0. Outside the fitted ranges t/R and
b/2R are clamped to them (:data:`FIT_RANGE`), and :func:`root_fit_extrapolated` says so.

References: the decomposition follows the series-interface idea of Guyan-condensed substructures (R. J.
Guyan, AIAA J. 3(2) (1965) 380); the out-of-plane root-zone effect for short, deep hinges is discussed
in ``flexure-equations.md`` section 1.6.
"""

from __future__ import annotations

import numpy as np

from stagesim.flexures.notch import notch_stiffness
from stagesim.flexures.stiffness import DOF_NAMES
from stagesim.smallmotion import skew

__all__ = ["ROOT_FIT", "ROOT_FIT_STUBBY", "STUBBY_FROM", "FIT_RANGE", "transport", "notch_root_compliance",
           "root_fit_extrapolated", "series_root_stiffness"]

#: (a, p, q) of D_i / C_closed,i = a (t/R)^p (b/2R)^q per DOF (module docstring); y: no root term.
ROOT_FIT: dict[str, tuple[float, float, float] | None] = {
    "x": (0.2476, 0.5194, 0.0480),
    "y": None,
    "z": (0.3011, 0.6089, -0.4663),
    "rx": (0.0974, 0.6681, 0.8022),
    "ry": (0.2014, 0.5245, 0.1658),
    "rz": (0.1195, 1.9530, -0.0932),
}
#: t/R above which the law continues with the exponents of ROOT_FIT_STUBBY.
STUBBY_FROM = 0.8
#: ps of D_i / C_closed,i = a_i 0.8^p_i (b/2R)^q_i (t/R / 0.8)^ps_i for t/R > STUBBY_FROM (module docstring).
ROOT_FIT_STUBBY: dict[str, float | None] = {"x": 0.3997, "y": None, "z": 0.6223, "rx": 0.0386, "ry": 0.3747,
                                            "rz": 1.2696}
#: Fitted ranges: t/R and b/2R of the study's points.
FIT_RANGE = {"t_over_R": (0.2, 1.6), "b_over_2R": (1.0, 4.0)}


#: The (6, 6) identity, copied by :func:`transport` (a copy costs a fifth of building it with np.eye).
_IDENTITY = np.eye(6)
_IDENTITY.flags.writeable = False


def transport(d) -> np.ndarray:
    """(6, 6) P(d): the motion (u, theta) at o + d of a rigid motion given at o (small rotations).

    A compliance D located at a point p contributes P(c - p) D P(c - p)^T at a point c.
    """
    P = _IDENTITY.copy()
    P[:3, 3:] = -skew(d)
    return P


def root_fit_extrapolated(b: float, R: float, t: float) -> bool:
    """Whether (t/R, b/2R) lies outside :data:`FIT_RANGE` (the fit is then evaluated at the nearest edge)."""
    tr, bd = t / R, b / (2.0 * R)
    (t0, t1), (b0, b1) = FIT_RANGE["t_over_R"], FIT_RANGE["b_over_2R"]
    return not (t0 <= tr <= t1 and b0 <= bd <= b1)


def notch_root_compliance(E: float, nu: float, b: float, R: float, t: float) -> np.ndarray:
    """Per-end root compliance D (6,) of a notch on a same-material part, at its end face, notch frame.

    Parameters
    ----------
    E : float
        Young's modulus [Pa].
    nu : float
        Poisson's ratio [-] (the fit is at 0.33).
    b, R, t : float
        Depth, radius, throat [m].

    Returns
    -------
    ndarray, shape (6,)
        (x, y, z) [m/N] and (rx, ry, rz) [rad/(N m)]: D_i = a_i (t/R)^p_i (b/2R)^q_i / k_closed,i, for
        t/R > 0.8 a_i 0.8^p_i (b/2R)^q_i (t/R / 0.8)^ps_i / k_closed,i (module docstring), D_y = 0.
    """
    (t0, t1), (b0, b1) = FIT_RANGE["t_over_R"], FIT_RANGE["b_over_2R"]
    tr = min(max(t / R, t0), t1)
    bd = min(max(b / (2.0 * R), b0), b1)
    closed = notch_stiffness(E, nu, b, R, t, "paros_weisbord").as_array()
    out = np.zeros(6)
    for i, dof in enumerate(DOF_NAMES):
        fit = ROOT_FIT[dof]
        if fit is not None:
            a, p, q = fit
            ratio = a * min(tr, STUBBY_FROM)**p * bd**q
            if tr > STUBBY_FROM:
                ratio *= (tr / STUBBY_FROM)**ROOT_FIT_STUBBY[dof]
            out[i] = ratio / closed[i]
    return out


def series_root_stiffness(k: np.ndarray, half_span: float, D: np.ndarray, ends: tuple[bool, bool]) -> np.ndarray:
    """(6, 6) stiffness at a flexure's centre, flexure frame, of its springs `k` with root compliance `D`
    in series at the ends flagged in `ends` (parent end at x = -half_span, child end at +half_span).

        C = diag(1/k) + sum_(ends) P(-x_e) diag(D) P(-x_e)^T,   K = C^-1.

    With no end flagged: diag(k). Units as `k` [N/m, N m/rad]; `half_span` [m]; D (6,) as
    :func:`notch_root_compliance`.
    """
    k = np.asarray(k, dtype=float)
    if not any(ends):
        return np.diag(k)
    C = np.diag(1.0 / k)
    root = np.diag(D)  # the same at both ends
    for flagged, x_end in zip(ends, (-half_span, half_span)):
        if flagged:
            P = transport((-x_end, 0.0, 0.0))
            C = C + P @ root @ P.T
    K = np.linalg.inv(C)
    return 0.5 * (K + K.T)
