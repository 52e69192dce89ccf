"""Congruent elastic parts: one part's condensation moved rigidly onto another's place.

The two axes of an XY stage are usually one mechanism placed twice (rotated by 90 degrees, or mirrored
about a diagonal), and a stage's limbs, struts or supports repeat about its centre. Such parts are
**congruent**: everything their condensation depends on (:func:`stagesim.elastic.condensation_content`:
the plate regions meshed for the part, its attachment points and their couplings, the material, the plate
thickness and the mesh settings) is the other part's moved by a rigid motion of the plane,

    p_B = Q p_A + t,   Q = [[Q2, 0], [0, 1]],   Q2 orthogonal (a rotation about z, or a mirror, det -1),

with the points taken in the same order (the regions' vertices and notch centres, the attachment points)
and the notch axes moved by Q2 (up to their sign, a notch being symmetric about its centre). The
continuum problem of B is then A's moved (the material is isotropic and the plate symmetric about its
mid-plane, so a mirror in the plane is a symmetry of the 3-D part), and so is its condensation: with
each node's motion (u, theta) moved by N = blockdiag(Q, det(Q2) Q) (theta is an axial vector, which a
mirror turns over) and T = blockdiag(N, ..., N) over the nodes,

    K_B = T K_A T^T,   A_B = N A_A T^T,   c_B = Q c_A + t,   C_i,B = N C_i,A N^T

(stiffness, mean motion, its centre, interior compliance: :class:`stagesim.elastic.ElasticPart`).

This is exact for the continuum problem. Against a condensation of B meshed on its own it differs by
the discretisation where the mesher does not make moved meshes for moved geometry (measured on the
bundled stages, relative to the largest entry of K: at most 5e-14, round-off, for the reference stage's
four pairs; up to 7.6e-4 elsewhere, which moves none of the first twelve modes by more than 4e-5;
docs/model.md section 8).

Reducing a repeated substructure once and placing its reduced matrices by a coordinate transformation is
standard in substructuring (component-mode synthesis; e.g. R. R. Craig and A. J. Kurdila, *Fundamentals of
Structural Dynamics*, 2nd ed., Wiley 2006).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

__all__ = ["CONGRUENCE_TOLERANCE", "RigidMove", "rigid_move", "moved_condensation", "signature"]

#: Largest distance [m] between a moved point of one part and the same point of the other for the two
#: to count as congruent. The placements' round-off is ~1e-17 m (rotated outlines); 1 pm is far above it
#: and far below any dimension a mesh resolves (a condensation's sensitivity to a 1 pm change of a
#: 1 mm-scale feature is ~1e-9 relative).
CONGRUENCE_TOLERANCE = 1e-12


@dataclass(frozen=True)
class RigidMove:
    """p -> Q p + t, a rigid motion of the plane (Q = [[Q2, 0], [0, 1]], Q2 orthogonal).

    Attributes
    ----------
    rotation : (3, 3) float
        Q [-]; det(Q) = -1 for a mirror.
    translation : (3,) float
        t [m], zero along z.
    """

    rotation: np.ndarray
    translation: np.ndarray

    @property
    def mirror(self) -> bool:
        return float(np.linalg.det(self.rotation)) < 0.0

    def node_transform(self) -> np.ndarray:
        """(6, 6) N = blockdiag(Q, det(Q) Q): a node's motion (u, theta) or wrench (F, M) moved [-]."""
        N = np.zeros((6, 6))
        N[:3, :3] = self.rotation
        N[3:, 3:] = (-1.0 if self.mirror else 1.0) * self.rotation
        return N


@functools.lru_cache(maxsize=4096)
def signature(content: tuple) -> tuple:
    """What two congruent contents have equal, exactly: each region's role, kind (polygon or notch),
    vertex count and notch radius and thickness, the attachment each region belongs to (by index: the
    names differ between placed copies), the couplings, material, plate thickness and mesh settings.
    Memoised: a sweep's variants repeat most parts."""
    regions, material, thickness, settings, attachments, couplings = content
    index = {name: i for i, (name, _) in enumerate(attachments)}

    def belongs(r) -> object:
        if r.role != "flexure":
            return r.role
        return index.get(r.name, index.get(r.owner))

    shapes = tuple((r.role, belongs(r), len(r.outline),
                    None if r.notch is None else (r.notch.radius, r.notch.thickness)) for r in regions)
    return shapes, material, thickness, settings, tuple(kind for _, kind in couplings)


def _points(content: tuple) -> np.ndarray:
    """(m, 3) points of `content` in order: each region's vertices (a notch: its centre), then the
    attachment points [m]."""
    regions, _, _, _, attachments, _ = content
    pts = []
    for r in regions:
        if r.notch is not None:
            pts.append((*r.notch.centre, 0.0))
        else:
            pts.extend((x, y, 0.0) for x, y in r.outline)
    pts.extend(tuple(p) for _, p in attachments)
    return np.array(pts, dtype=float).reshape(-1, 3)


def rigid_move(content_a: tuple, content_b: tuple, tolerance: float = CONGRUENCE_TOLERANCE) -> RigidMove | None:
    """The rigid motion of the plane that moves condensation content `content_a` onto `content_b`
    (module notes), or None if they are not congruent within `tolerance` [m].

    Q2 and t are the least-squares fit of the ordered points (Kabsch: SVD of their centred
    cross-covariance, a mirror allowed); the contents are congruent when every moved point lies within
    `tolerance` of its counterpart, every notch axis (a unit vector) moves onto the other's within the
    same number (up to sign) and the rest of the contents is equal.
    """
    if signature(content_a) != signature(content_b):
        return None
    A, B = _points(content_a), _points(content_b)
    if A.shape != B.shape or len(A) < 2 or np.abs(A[:, 2] - B[:, 2]).max() > tolerance:
        return None
    ca, cb = A[:, :2].sum(axis=0) / len(A), B[:, :2].sum(axis=0) / len(B)
    U, _, Vt = np.linalg.svd((A[:, :2] - ca).T @ (B[:, :2] - cb))
    Q2 = Vt.T @ U.T
    t2 = cb - Q2 @ ca
    if np.abs(A[:, :2] @ Q2.T + t2 - B[:, :2]).max() > tolerance:
        return None
    for ra, rb in zip(content_a[0], content_b[0]):
        if ra.notch is not None:
            moved = Q2 @ np.asarray(ra.notch.axis, dtype=float)
            other = np.asarray(rb.notch.axis, dtype=float)
            if min(np.abs(moved - other).max(), np.abs(moved + other).max()) > tolerance:
                return None
    Q = np.eye(3)
    Q[:2, :2] = Q2
    return RigidMove(Q, np.array([t2[0], t2[1], 0.0]))


def moved_condensation(entry: tuple, move: RigidMove) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A condensation (K, A, centre, C_i) of part A (:class:`stagesim.elastic.ElasticPart`'s
    stiffness (6n, 6n), mean_motion (6, 6n), centre (3,), interior_compliance (6, 6)) moved onto the
    congruent part B = `move` A (module notes); the moved K is symmetrised (it is symmetric up to
    round-off)."""
    K, A, centre, Ci = entry
    N = move.node_transform()
    T = np.kron(np.eye(K.shape[0] // 6), N)
    K_b = T @ K @ T.T
    return (0.5 * (K_b + K_b.T), N @ A @ T.T, move.rotation @ np.asarray(centre, dtype=float) + move.translation,
            N @ Ci @ N.T)
