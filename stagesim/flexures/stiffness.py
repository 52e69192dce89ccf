"""Lumped 6-DOF stiffness of a flexure at its compliance centre.

Every flexure model in :mod:`stagesim.flexures` reduces a flexure to a diagonal stiffness in its own frame,
referred to the point about which the compliance matrix is diagonal (the notch centre, the beam midpoint,
the centroid of a symmetric beam pair). The MJCF builder turns the six numbers into six joints.

Flexure frame: x along the flexure (the direction of its length), y across its minimum thickness t (the
compliant in-plane direction), z along its depth b (the plate normal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["FlexureStiffness", "DOF_NAMES"]

#: Order of the six DOF everywhere in stagesim: translations x, y, z then rotations about x, y, z.
DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")


@dataclass(frozen=True)
class FlexureStiffness:
    """Diagonal stiffness of a flexure at its compliance centre, in the flexure frame.

    Attributes
    ----------
    x, y, z : float
        Translational stiffness along the length, across the thickness and along the depth [N/m].
    rx, ry, rz : float
        Rotational stiffness: torsion about the length, out-of-plane bending, in-plane bending [N m/rad].
    """

    x: float
    y: float
    z: float
    rx: float
    ry: float
    rz: float

    def as_array(self) -> np.ndarray:
        """(6,) float: stiffness in :data:`DOF_NAMES` order [N/m, N/m, N/m, N m/rad x3]."""
        return np.array([self.x, self.y, self.z, self.rx, self.ry, self.rz], dtype=float)

    def parallel_pair(self, spacing: float) -> "FlexureStiffness":
        """Stiffness of two identical flexures side by side, at the pair's centroid.

        Parameters
        ----------
        spacing : float
            Centre-to-centre distance of the two flexures along the flexure y axis [m].

        Notes
        -----
        Each flexure sits at y = +-s/2 from the centroid. Summing T_i^T K_i T_i for the rigid transforms
        T_i gives, with no cross terms left by symmetry,

            K_rz = 2 k_rz + 2 k_x (s/2)^2,    K_rx = 2 k_rx + 2 k_z (s/2)^2,

        and twice the single value for the other four DOF. The differential-axial term is what makes a
        beam pair a parallelogram guide that resists in-plane rotation.
        """
        if not spacing > 0.0:
            raise ValueError(f"pair spacing must be > 0 m, got {spacing!r} m")
        half = 0.5 * spacing
        return FlexureStiffness(
            x=2.0 * self.x,
            y=2.0 * self.y,
            z=2.0 * self.z,
            rx=2.0 * self.rx + 2.0 * self.z * half**2,
            ry=2.0 * self.ry,
            rz=2.0 * self.rz + 2.0 * self.x * half**2,
        )
