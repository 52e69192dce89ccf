"""The stiffness of the whole mechanism over its parts' rigid motions, with elastic parts condensed out.

With elastic parts (:mod:`stagesim.elastic`) the model has one rigid body per part and one stiffness
over all their motions. The unknowns are the parts' motions eta (6 per part: u at the body's origin,
its centre of mass, and theta, world axes) and the motions xi of the elastic parts' nodes (6 per
flexure end on an elastic part, at the flexure's compliance centre). The strain energy is

    U = 1/2 sum_f e_f^T K_f e_f + 1/2 sum_p xi_p^T K_c,p xi_p,

with e_f = x_child - x_parent the deformation of flexure f at its centre (a side's motion x is the
node's xi on an elastic part, P(c - o) eta on a rigid part, zero on the frame; P(d) = [[I, -[d]x],
[0, I]] moves a rigid motion from o to c) and K_f its stiffness from the flexure equations in world
axes; a leaf pair is its two leaves, each a spring at its own centre
(:meth:`stagesim.layout.Flexure.links`). The deformation of a pair is then the rigid relative motion
at its centre with the same force resultant as its leaves, e = K_f^-1 sum_i P_i^T K_i e_i
(P_i = P(c_i - c); the pair's stiffness K_f = sum_i P_i^T K_i P_i), which is its stress-resultant
deformation for the stress formulas. Each elastic part's nodes are tied to its body by its mean motion, C_p xi_p = eta_p
(C_p = P(o_p - c_p) A_p, :class:`stagesim.elastic.ElasticPart`). The nodes are massless, so they take
their static position for given eta: minimising U under the ties (Lagrange multipliers lambda),

    [[H_xixi, C^T], [C, 0]] [xi; lambda] = [-H_xieta; D] eta   ->   xi = R eta,

and the mechanism's stiffness is K = S^T H S with S = [I; R], H the Hessian of U in (eta, xi). It is
exact in statics and gives the flexures' deformation (stresses) through R.

With ``simulation.part_inertia = "static"`` a part's body is joined to the mean motion of its nodes
through its interior compliance C_i (:class:`stagesim.elastic.ElasticPart`, at the body origin
P C_i P^T, P = P(o_p - c_p)): C_p xi_p + delta_p = eta_p with the energy 1/2 delta^T C_i^-1 delta. The
ties become C xi - C_i lambda = D eta (delta = -C_i lambda), the same saddle point with -C_i in its
lower right block, and K = H_ee + H_ex R - D^T Lam holds as before (the envelope theorem). A load on the
body then deflects the part as its own inertia would (exactly, in statics, for its rigid-body inertia
loads); C_i = 0 is the Guyan tie. Without elastic parts K is
the sum of the flexures' stiffnesses between rigid bodies: the same linear model as joint springs on a
spanning tree with loop elements (:mod:`stagesim.mjcf`).

A notch joined to an elastic part has that part's root zone in series at the end on it
(:mod:`stagesim.flexures.root`): K_f = (diag(1/k) + sum_ends P(c - p_e) diag(D) P(c - p_e)^T)^-1 at its
centre c, p_e the end face's centre, so e_f is then the notch's end-to-end deformation, and the stress
map gives the notch's own part of it, C_f K_f e_f (the same wrench through notch and root).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from stagesim.blas import single_blas_thread
from stagesim.flexures.root import notch_root_compliance, series_root_stiffness
from stagesim.flexures.root import transport as shift  # P(d), the rigid-motion transport
from stagesim.flexures.stiffness import FlexureStiffness
from stagesim.layout import FRAME, Flexure, Layout

__all__ = ["MechanismStiffness", "mechanism_stiffness", "world_stiffness", "shift", "root_ends", "notch_with_roots"]

#: Size of the memos of a flexure's own matrices (below): a sweep's variants repeat most flexures, and
#: the keys are the few floats the matrices are made of (the axes tuples are themselves memoised by
#: :mod:`stagesim.layout`, so hashing them is cheap). Keys compare floats by value, so inputs differing
#: only in the sign of a zero share an entry; their matrices can differ only in the sign of zeros, which
#: the assembly's sums into zero-initialised arrays do not keep.
_MEMO_SIZE = 4096

#: The block of a node's side: its motion is the node's own (module notes). Shared and read-only; the
#: assembly skips the products with it, which are exact (each entry is one product by 1 plus zeros).
_IDENTITY = np.eye(6)
_IDENTITY.flags.writeable = False


def _solve(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """np.linalg.solve(A, B) for the small systems of the assembly: LAPACK's dgesv (LU with partial
    pivoting, the routine np.linalg.solve calls) through scipy's direct wrapper, without np.linalg.solve's
    checks and error-state context, which cost a 6x6 system four times its own work. The solution is
    C-ordered like np.linalg.solve's (and the same doubles: checked against it for 6x6 and 54x54 systems
    with the numpy and scipy builds of this project).

    Raises
    ------
    numpy.linalg.LinAlgError
        `A` is singular (as np.linalg.solve).
    """
    _, _, X, info = scipy.linalg.lapack.dgesv(A, B)
    if info > 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return np.ascontiguousarray(X)


def _read_only(a: np.ndarray) -> np.ndarray:
    """`a`, made read-only: the memoised matrices below are shared by every model built from them."""
    a.flags.writeable = False
    return a


@functools.lru_cache(maxsize=_MEMO_SIZE)
def _frame_transform(axes: tuple) -> np.ndarray:
    """(6, 6) T = blockdiag(F, F) of a flexure's `axes` (rows: its axes in world coordinates), read-only:
    a stiffness K in the flexure frame is T^T K T in world axes."""
    F = np.asarray(axes, dtype=float)
    T = np.zeros((6, 6))
    T[:3, :3] = F
    T[3:, 3:] = F
    return _read_only(T)


@functools.lru_cache(maxsize=_MEMO_SIZE)
def _diagonal_world(axes: tuple, stiffness: FlexureStiffness) -> np.ndarray:
    """Memoised :func:`world_stiffness` of a flexure with these `axes`, read-only."""
    T = _frame_transform(axes)
    return _read_only(T.T @ np.diag(stiffness.as_array()) @ T)


@functools.lru_cache(maxsize=_MEMO_SIZE)
def _notch_matrices(axes: tuple, stiffness: FlexureStiffness, half_span: float, depth: float, radius: float,
                    thickness: float, youngs_modulus: float, poisson_ratio: float,
                    ends: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
    """A notch with root zones (:func:`notch_with_roots`): (K_f, C_f K_f), both (6, 6), world axes,
    read-only; C_f K_f maps its end-to-end deformation to the notch's own (module notes). Memoised on
    everything they are made of."""
    D = notch_root_compliance(youngs_modulus, poisson_ratio, depth, radius, thickness)
    T = _frame_transform(axes)
    K = T.T @ series_root_stiffness(stiffness.as_array(), half_span, D, ends) @ T
    return _read_only(K), _read_only(_solve(_diagonal_world(axes, stiffness), K))


def _notch(flex: Flexure, material, ends: tuple[bool, bool]) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_notch_matrices` of a notch of this `material` (a resolved :class:`stagesim.materials.Material`)."""
    return _notch_matrices(flex.axes, flex.stiffness, 0.5 * flex.span, flex.depth, flex.radius, flex.thickness,
                           material.youngs_modulus, material.poisson_ratio, ends)


@functools.lru_cache(maxsize=_MEMO_SIZE)
def _leaf_force(point: tuple, centre: tuple, axes: tuple, stiffness: FlexureStiffness) -> tuple[np.ndarray, np.ndarray]:
    """A leaf of a pair at `point` (the pair's centre `centre`): its stiffness K_i in world axes and
    P_i^T K_i (P_i = P(point - centre)), the pair's force resultant per leaf deformation (module
    notes); read-only."""
    K = _diagonal_world(axes, stiffness)
    return K, _read_only(shift(np.subtract(point, centre)).T @ K)


def root_ends(flex: Flexure, elastic) -> tuple[bool, bool]:
    """(parent, child): which ends of a notch carry a root zone (they join an elastic part,
    :mod:`stagesim.flexures.root`); leaves: none (their faces' distributing coupling holds it,
    :mod:`stagesim.elastic`)."""
    if flex.kind != "circular":
        return (False, False)
    return (flex.parent in elastic, flex.child in elastic)


def notch_with_roots(flex: Flexure, design, ends: tuple[bool, bool]) -> np.ndarray:
    """(6, 6) stiffness of a notch at its centre in world axes with the root compliance of each flagged
    end in series (:func:`stagesim.flexures.root.series_root_stiffness`) [N/m, N/rad, N m/rad]."""
    return _notch(flex, design.material.resolve(), ends)[0].copy()


def world_stiffness(flex: Flexure, stiffness=None) -> np.ndarray:
    """(6, 6) stiffness of a flexure (or of one of its links, `stiffness`) at its centre in world axes
    (diagonal in the flexure frame) [N/m, N/rad, N m/rad]."""
    return _diagonal_world(flex.axes, flex.stiffness if stiffness is None else stiffness).copy()


@dataclass(frozen=True)
class MechanismStiffness:
    """The mechanism's stiffness over its bodies' motions (module notes).

    Attributes
    ----------
    bodies : tuple of str
        Parts, in the order of the blocks of `K`.
    origins : (nb, 3) float
        Each body's origin (its centre of mass) [m].
    K : (6 nb, 6 nb) float
        Stiffness on eta, world axes [N/m, N/rad, N m/rad].
    nodes : tuple of (str, str)
        (part, flexure) of each node, in the order of the blocks of `recovery`.
    recovery : (6 nn, 6 nb) float
        R: node motions xi = R eta.
    deformation : dict
        Flexure -> (6, 6 nb): its deformation e_f (world axes, at its centre) from eta.
    """

    bodies: tuple[str, ...]
    origins: np.ndarray = field(repr=False)
    K: np.ndarray = field(repr=False)
    nodes: tuple = ()
    recovery: np.ndarray = field(repr=False, default=None)
    deformation: dict = field(repr=False, default_factory=dict)


def mechanism_stiffness(layout: Layout, elastic: dict, origins: dict) -> MechanismStiffness:
    """Assemble and condense the mechanism's stiffness (module notes).

    Parameters
    ----------
    layout : Layout
    elastic : dict of str -> ElasticPart
        The elastic parts (:func:`stagesim.elastic.elastic_parts`).
    origins : dict of str -> (3,) float
        Every part's body origin [m].

    Returns
    -------
    MechanismStiffness
    """
    with single_blas_thread():  # a few hundred unknowns: threads only cost (module blas)
        return _mechanism_stiffness(layout, elastic, origins)


def _mechanism_stiffness(layout: Layout, elastic: dict, origins: dict) -> MechanismStiffness:
    bodies = tuple(p.name for p in layout.parts)
    index = {b: i for i, b in enumerate(bodies)}
    nodes = tuple((part, n.name) for part, ep in elastic.items() for n in ep.nodes)
    node_index = {key: i for i, key in enumerate(nodes)}
    nb, nn = len(bodies), len(nodes)
    nz = 6 * (nb + nn)
    # The material, resolved once for the notches with root zones (on the first that needs it).
    material = functools.cache(layout.design.material.resolve)

    def side(part: str, link: str, point) -> list:
        """The side's motion x over (eta, xi) as (column offset, 6x6 block) terms (none on the frame)."""
        if part == FRAME:
            return []
        if part in elastic:
            return [(6 * (nb + node_index[(part, link)]), _IDENTITY)]
        return [(6 * index[part], shift(np.subtract(point, origins[part])))]

    def deformation(flex: Flexure, link: str, point) -> list:
        """e = x_child - x_parent as (column offset, block, sign) terms: B has at most two blocks."""
        return ([(k, T, 1.0) for k, T in side(flex.child, link, point)] +
                [(k, T, -1.0) for k, T in side(flex.parent, link, point)])

    def blocks(terms, G=None) -> list:
        """The 6 x nz map G B of the terms as (column offset, 6x6 block) pairs (G = 1 if not given; on a
        node's side, T = 1, the block is +-G itself)."""
        if G is None:
            return [(k, sign * T) for k, T, sign in terms]
        return [(k, sign * G if T is _IDENTITY else G @ (sign * T)) for k, T, sign in terms]

    H = np.zeros((nz, nz))

    def add(terms, Kw: np.ndarray) -> None:
        # H += B^T Kw B, block by block (B is 6 x nz with two nonzero blocks, +-T): each block of H gets
        # +-Ta^T Kw Tb, the sign that of sa sb (sa, sb = +-1: the same numbers as multiplying by them).
        for ka, Ta, sa in terms:
            left = Kw if Ta is _IDENTITY else Ta.T @ Kw
            for kb, Tb, sb in terms:
                block = left if Tb is _IDENTITY else left @ Tb
                if sa * sb > 0.0:
                    H[ka:ka + 6, kb:kb + 6] += block
                else:
                    H[ka:ka + 6, kb:kb + 6] -= block

    maps = {}  # flexure -> its deformation map over (eta, xi) as (column offset, 6x6 block) pairs
    for flex in layout.flexures:
        links = flex.links()
        ends = root_ends(flex, elastic)
        if any(ends):
            # A notch on an elastic part: its root zones in series; the map gives the notch's own
            # deformation (the flexure equations' stresses), C_f K e of the end-to-end motion e.
            (name, point, _), = links
            terms = deformation(flex, name, point)
            Kw, own = _notch(flex, material(), ends)
            add(terms, Kw)
            maps[flex.name] = blocks(terms, own)
            continue
        if len(links) == 1:
            (name, point, k), = links
            terms = deformation(flex, name, point)
            add(terms, _diagonal_world(flex.axes, k))
            maps[flex.name] = blocks(terms)
            continue
        force = []  # sum_i P_i^T K_i e_i
        for name, point, k in links:
            terms = deformation(flex, name, point)
            Kw, PtK = _leaf_force(point, flex.centre, flex.axes, k)
            add(terms, Kw)
            force += blocks(terms, PtK)
        G = _solve(_diagonal_world(flex.axes, flex.stiffness), np.hstack([F for _, F in force]))
        maps[flex.name] = [(k, G[:, 6 * i:6 * i + 6]) for i, (k, _) in enumerate(force)]
    for part, ep in elastic.items():
        k = 6 * (nb + node_index[(part, ep.nodes[0].name)])
        H[k:k + 6 * len(ep.nodes), k:k + 6 * len(ep.nodes)] += ep.stiffness
    e, x = slice(0, 6 * nb), slice(6 * nb, nz)
    if nn == 0:
        return MechanismStiffness(bodies, np.array([origins[b] for b in bodies]), 0.5 * (H + H.T), (),
                                  np.zeros((0, 6 * nb)), {name: _dense(B, nz) for name, B in maps.items()})
    C = np.zeros((6 * len(elastic), 6 * nn))
    D = np.zeros((6 * len(elastic), 6 * nb))
    Ci = np.zeros((6 * len(elastic), 6 * len(elastic))) if layout.design.simulation.part_inertia == "static" else None
    for j, (part, ep) in enumerate(elastic.items()):
        k = 6 * node_index[(part, ep.nodes[0].name)]
        P = shift(np.subtract(origins[part], ep.centre))
        C[6 * j:6 * j + 6, k:k + 6 * len(ep.nodes)] = P @ ep.mean_motion
        D[6 * j:6 * j + 6, 6 * index[part]:6 * index[part] + 6] = _IDENTITY
        if Ci is not None:
            Ci[6 * j:6 * j + 6, 6 * j:6 * j + 6] = P @ ep.interior_compliance @ P.T
    R, Lam = _constrained_minimum(H[x, x], H[x, e], C, D, Ci)
    # K = S^T H S, S = [I; R]; stationarity (H_xx R + H_xe + C^T Lam = 0) and the ties (C R = D) reduce
    # R^T H_xx R to -R^T H_xe - D^T Lam, so K = H_ee + H_ex R - D^T Lam.
    K = H[e, e] + H[e, x] @ R - D.T @ Lam
    S = np.vstack([np.eye(6 * nb), R])
    return MechanismStiffness(bodies, np.array([origins[b] for b in bodies]), 0.5 * (K + K.T), nodes, R,
                              {name: _times(B, S) for name, B in maps.items()})


def _constrained_minimum(Hxx: np.ndarray, Hxe: np.ndarray, C: np.ndarray, D: np.ndarray, Ci=None):
    """R and the multipliers Lam of min 1/2 xi^T Hxx xi + xi^T Hxe eta subject to C xi = D eta:
    xi = R eta, lambda = Lam eta (module notes); with the interior compliances `Ci` the ties are
    C xi - Ci lambda = D eta.

    Hxx is positive definite when every node is held by a flexure in all six directions (the flexure
    equations give no zero stiffness): then by its Cholesky factor and the Schur complement of the ties,
    S_c = C Hxx^-1 C^T (about half the work of the saddle-point system); otherwise the saddle-point
    system [[Hxx, C^T], [C, 0]] by LU.
    """
    nx, nc = Hxx.shape[0], C.shape[0]
    try:
        factor = scipy.linalg.cho_factor(Hxx, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        kkt = np.block([[Hxx, C.T], [C, np.zeros((nc, nc)) if Ci is None else -Ci]])
        sol = np.linalg.solve(kkt, np.vstack([-Hxe, D]))
        return sol[:nx], sol[nx:]
    # Y = Hxx^-1 [Hxe, C^T]. Hxe is zero in the columns of the elastic parts' bodies (their motion reaches
    # the nodes through the ties only), so is Y there: only the other columns are solved (a triangular
    # solve treats each column on its own: the same numbers as solving them all).
    live = np.flatnonzero(Hxe.any(axis=0))
    Y = scipy.linalg.cho_solve(factor, np.hstack([Hxe[:, live], C.T]), check_finite=False)
    Y1, Y2 = np.zeros(Hxe.shape, order="F"), Y[:, len(live):]
    Y1[:, live] = Y[:, :len(live)]
    # xi = -Y1 eta - Y2 lambda; C xi - Ci lambda = D eta gives (C Y2 + Ci) lambda = -(D + C Y1) eta.
    Lam = -_solve(C @ Y2 if Ci is None else C @ Y2 + Ci, D + C @ Y1)
    return -Y1 - Y2 @ Lam, Lam


def _dense(blocks: list, nz: int) -> np.ndarray:
    """The 6 x nz matrix of (column offset, 6x6 block) pairs (blocks at one offset add)."""
    B = np.zeros((6, nz))
    for k, T in blocks:
        B[:, k:k + 6] += T
    return B


def _times(blocks: list, S: np.ndarray) -> np.ndarray:
    """B S of the 6 x nz matrix B given as (column offset, 6x6 block) pairs."""
    out = np.zeros((6, S.shape[1]))
    for k, T in blocks:
        out += T @ S[k:k + 6]
    return out
