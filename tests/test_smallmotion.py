"""stagesim.smallmotion: the cross-product matrix every small-motion transport uses."""

import numpy as np

from stagesim.flexures.root import transport
from stagesim.smallmotion import skew


def test_skew_is_the_cross_product():
    """skew(a) b = a x b for random vectors (exact up to rounding: 1e-15 relative)."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(skew(a).T, -skew(a), rtol=0, atol=0)


def test_transport_moves_a_rotation_to_the_point_displacement():
    """A rotation theta about o moves the point o + d by theta x d (the definition of the transport)."""
    d, theta = np.array([0.01, -0.02, 0.005]), np.array([1e-3, 2e-3, -3e-3])
    motion = transport(d) @ np.concatenate([np.zeros(3), theta])
    np.testing.assert_allclose(motion[:3], np.cross(theta, d), rtol=1e-14)
    np.testing.assert_allclose(motion[3:], theta, rtol=0)
