"""Small rigid motions: the cross-product matrix used wherever a motion (u, theta) is moved between points.

For vectors a, b: ``skew(a) @ b == np.cross(a, b)``. A small rotation theta moves a point at offset d by
theta x d = -skew(d) theta, which is the off-diagonal block of the transport of a rigid motion
(:func:`stagesim.flexures.root.transport`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["skew"]


def skew(v) -> np.ndarray:
    """(3, 3) [v]x, the matrix of the cross product with the (3,) vector `v` (any unit)."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
