"""3-D factors of a right-circular notch between rigid blocks: the closed forms corrected to a 3-D FEA.

The closed forms of :mod:`stagesim.flexures.notch` are beam theory with plain E. A notch of a plate stage
is 3-D (b/t about 9-13 for the reference stage's hinges): between rigid blocks, a 3-D P2 FE study
(``scripts/notch_3d_study.py``, ``rigid_blocks`` rows: 14 points t/R in [0.2, 1.6] x b/2R in [0.5, 4],
nu = 0.33, converged within 0.4 %) gives, at the reference stage's lever hinge (t/R = 0.463, b/2R =
2.13), k_y 10.9 % stiffer than the closed form (across the throat: a wide section bends at nearly the
plate modulus E/(1 - nu^2)), k_ry 3.9 % and k_rz 2.1 % softer, k_x, k_z and k_rx within 1.4 %; at
other sizes up to +18 % (y) and -28 % (rx, narrow stubby notches). ``notch_model = "closed_3d"`` multiplies
each closed-form stiffness by the labelled fit

    k_i = f_i k_closed,i,   ln f_i = c0_i + c1_i ln(t/R) + c2_i ln(b/2R)

(:data:`NOTCH_3D_FIT`, ``fit_rigid_blocks`` of the study, re-run by ``tests/test_notch_3d.py``). Largest fit
error over the study's points: x 2.0 %, y 1.6 %, z 1.4 %, rx 11.1 %, ry 2.0 %, rz 3.4 % (rms 0.8-1.7 %,
rx 5.6 %). Outside the fitted ranges (:data:`FIT_RANGE`) t/R and b/2R are clamped to them. The notch's
root zone on an elastic part (:mod:`stagesim.flexures.root`) is defined against the same 3-D notch between
rigid blocks, so the two add without overlap.

The closed_3d model is what ``leaf_model = "timoshenko_3d"`` is for leaves (:mod:`stagesim.flexures.beam`).
``flexure-equations.md`` section 1.6: for such hinges 3-D, not plane stress, is the reference.
"""

from __future__ import annotations

import math

import numpy as np

from stagesim.flexures.stiffness import DOF_NAMES, FlexureStiffness

__all__ = ["NOTCH_MODELS", "NOTCH_3D_FIT", "FIT_RANGE", "notch_3d_factors", "apply_notch_model"]

#: Notch models (``notch_model`` of a design): the closed forms as they are, or with the 3-D factors.
NOTCH_MODELS = ("closed", "closed_3d")
#: (c0, c1, c2) of ln(k_FE / k_closed) = c0 + c1 ln(t/R) + c2 ln(b/2R), per DOF of the notch frame
#: (module docstring; 4 digits of the study's fit).
NOTCH_3D_FIT: dict[str, tuple[float, float, float]] = {
    "x": (0.0084, 0.0408, 0.0537),
    "y": (0.1231, 0.0552, 0.0267),
    "z": (-0.0350, 0.0067, 0.0716),
    "rx": (-0.2089, -0.0910, 0.1492),
    "ry": (-0.0182, 0.0368, 0.0349),
    "rz": (-0.0817, -0.0423, 0.0444),
}
#: Fitted ranges: t/R and b/2R of the study's points.
FIT_RANGE = {"t_over_R": (0.2, 1.6), "b_over_2R": (0.5, 4.0)}


def notch_3d_factors(b: float, R: float, t: float) -> np.ndarray:
    """f (6,): the 3-D notch's stiffness over the closed form's, per DOF (x, y, z, rx, ry, rz) [-].

    Parameters
    ----------
    b, R, t : float
        Depth, radius, throat [m]; t/R and b/2R are clamped to :data:`FIT_RANGE`.
    """
    (t0, t1), (b0, b1) = FIT_RANGE["t_over_R"], FIT_RANGE["b_over_2R"]
    lt = math.log(min(max(t / R, t0), t1))
    lb = math.log(min(max(b / (2.0 * R), b0), b1))
    return np.array([math.exp(c0 + c1 * lt + c2 * lb) for c0, c1, c2 in (NOTCH_3D_FIT[d] for d in DOF_NAMES)])


def apply_notch_model(k: FlexureStiffness, model: str, b: float, R: float, t: float) -> FlexureStiffness:
    """The closed-form stiffness `k` under `model` (:data:`NOTCH_MODELS`): unchanged for ``closed``, times
    :func:`notch_3d_factors` for ``closed_3d`` [N/m, N m/rad]."""
    if model == "closed":
        return k
    if model != "closed_3d":
        raise ValueError(f"unknown notch model {model!r}; known: {', '.join(NOTCH_MODELS)}")
    f = notch_3d_factors(b, R, t)
    return FlexureStiffness(*(float(v) for v in k.as_array() * f))
