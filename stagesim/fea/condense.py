"""Condensed stiffness of one elastic part between its attachment points (Guyan reduction).

For the lumped model with elastic parts (issue 13, item 4): the part's own material is meshed
together with the flexures attached to it (so that the interfaces exist in the mesh), only the part's
elements are assembled, and the nodes of each interface (the part's nodes shared with the flexure's
elements) follow the rigid motion of a master point (u_i = t + theta x (x_i - c), the flexure's
compliance centre, say). Guyan (static) condensation onto the masters,

    K_c = K_mm - K_ms K_ss^-1 K_sm,

gives the exact static stiffness of the part between the points: a (n_r n_a) x (n_r n_a) matrix with
n_r = 3 (2-D: u_x, u_y, theta_z) or 6 (3-D: u, theta) per attachment, singular by the part's rigid
motions (it is free). Reference: R. J. Guyan, "Reduction of stiffness and mass matrices", AIAA J. 3(2)
(1965) 380, doi:10.2514/3.2874.

The condensation also gives the part's **mean rigid motion** as a function of the master motions. The
static shapes Psi (the part's displacement field for a unit motion of each master, slaves at their
static solution) are fitted by a rigid motion about a centre c in the mass-weighted least-squares sense,

    eta = A xi,   A = (G^T M G)^-1 G^T M Psi,

with M the part's consistent mass matrix and G its rigid motions about c. A rigid motion of all masters
gives back that motion (A reproduces rigid motions exactly), and eta is the motion whose momentum is the
part's when its field is the static shape: what a lumped model with one rigid body per part carries.

Guyan's shapes hold only for loads at the masters. A part's own inertia loads it everywhere: under the
rigid-body inertia load of a wrench W at c, F = M G (G^T M G)^-1 W (its resultant is W), the exact static
field is Psi xi + phi with xi the condensed system's answer to the masters' share Psi^T F = A^T W, and
phi = K_ss^-1 F_s the part's deformation with the masters held. Its mean motion is therefore

    eta = A xi + C_i W,   C_i = (G^T M G)^-1 (M G)_s^T K_ss^-1 (M G)_s (G^T M G)^-1,

(M G)_s the rows of M G on the slaves; the **interior compliance** C_i (6 x 6 in 3-D, symmetric, positive
semi-definite; with distributing faces K_ss^-1 is the saddle-point solve with the faces' fits held at
zero) is a compliance in series between the masters' mean motion and
the rigid body that carries the part's mass (:mod:`stagesim.condensed`, ``simulation.part_inertia =
"static"``). It is exact in statics for such loads and, in a mode, the first (static) term of the part's
response to its own inertia, which Guyan reduction leaves out (the same idea as the residual flexibility
of component mode synthesis: R. R. Craig and M. C. C. Bampton, AIAA J. 6(7) (1968) 1313,
doi:10.2514/3.4741).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp

from stagesim.exceptions import InputError
from stagesim.fea.mesh import mesh_profile
from stagesim.fea.model import FeaSettings, _mass_form, elastic_constants, rigid_basis, stiffness_matrix
from stagesim.fea.profile import PlateProfile
from stagesim.fea.solver import factorize

__all__ = ["CondensedStiffness", "condensed_part_stiffness"]


@dataclass(frozen=True)
class CondensedStiffness:
    """Guyan-condensed stiffness of a part.

    Attributes
    ----------
    part : str
    attachments : tuple of str
        Flexure names, in the order of the blocks of `K`.
    points : (n_a, 3) float
        Master points [m].
    K : (n_r n_a, n_r n_a) float
        [N/m, N/rad, N m/rad]; per attachment (u_x, u_y, theta_z) in 2-D or (u, theta) in 3-D.
    dim : int
    mean_motion : (n_r, n_r n_a) float
        A: the part's mean rigid motion about `centre` from the master motions (module docstring) [-, m,
        1/m].
    centre : (3,) float
        Centre of the mean motion: the part's plate material's centre of mass [m].
    mass : float
        The part's plate material [kg].
    node_mass : (n_r n_a, n_r n_a) float
        Psi^T M Psi: the part's kinetic energy in its static shapes, 1/2 xi'^T (Psi^T M Psi) xi'
        [kg, kg m, kg m^2]; with the rigid part of the motion it also holds the energy of deformation
        that a rigid body at the mean motion leaves out.
    rigid_mass : (n_r, n_r) float
        G^T M G: the plate material's rigid-body mass matrix about `centre`; the deformation's kinetic
        energy is 1/2 (xi'^T node_mass xi' - eta'^T rigid_mass eta'), eta' = A xi' (>= 0).
    interior_compliance : (n_r, n_r) float
        C_i: the mean motion about `centre` per wrench at `centre` applied as the part's rigid-body
        inertia load, masters held (module docstring) [m/N, rad/N, m/(N m), rad/(N m)].
    """

    part: str
    attachments: tuple[str, ...]
    points: np.ndarray
    K: np.ndarray
    dim: int
    mean_motion: np.ndarray
    centre: np.ndarray
    mass: float
    node_mass: np.ndarray | None = None
    rigid_mass: np.ndarray | None = None
    interior_compliance: np.ndarray | None = None


def condensed_part_stiffness(profile: PlateProfile, part: str, attachments: dict,
                             settings: FeaSettings = FeaSettings(), coupling=None) -> CondensedStiffness:
    """Condensed stiffness of `part` about the master points of its attachments (module docstring).

    Parameters
    ----------
    profile : PlateProfile
    part : str
        A part with plate material.
    attachments : dict of str -> (3,) float
        Flexure name -> master point [m] (e.g. the flexure's compliance centre); or the name of one
        region of a flexure (one leaf of a pair, ``x_guide_pair[1]``) for that region alone.
    settings : FeaSettings
        Analysis (plane stress/strain, 3-D) and mesh.
    coupling : dict of str -> str, optional
        Per attachment, how its interface nodes follow the master: ``"rigid"`` (default: they move with
        the master's rigid motion, the face stays plane, as beam theory assumes at a clamp) or
        ``"distributing"`` (the master's motion is the least-squares rigid fit of theirs; the face may
        warp).

    Returns
    -------
    CondensedStiffness
    """
    from skfem import Basis, ElementTetP2, ElementTriP2, asm

    regions = [r for r in profile.regions if r.role == "part" and r.owner == part]
    if not regions:
        raise InputError("part", f"no part {part!r} with plate material (parts: {', '.join(profile.parts)})")
    names = tuple(attachments)
    coupling = {name: "rigid" for name in names} | dict(coupling or {})
    region_names = {r.name for r in profile.regions if r.role == "flexure"}
    for name in names:
        if name not in profile.flexures and name not in region_names:
            raise InputError("attachments", f"no flexure or flexure region {name!r} in the profile")
        if coupling[name] not in ("rigid", "distributing"):
            raise InputError(f"coupling.{name}", f"{coupling[name]!r} is not 'rigid' or 'distributing'")
    flex = [r for r in profile.regions if r.role == "flexure" and (r.owner in names or r.name in names)]
    sub = replace(profile, regions=tuple(regions + flex), lumped_masses=(), pads=(), stacks=())
    mesh = mesh_profile(sub, settings.mesh_settings, settings.dim)
    dim = mesh.dim
    skm = mesh.skfem_mesh()
    kbasis = Basis(skm, ElementTriP2() if dim == 2 else ElementTetP2(), intorder=2)
    points = kbasis.doflocs
    in_part = np.isin(mesh.region, np.arange(len(regions)))
    mat = profile.material
    lam, mu = elastic_constants(mat.youngs_modulus, mat.poisson_ratio, settings.analysis)
    scale = profile.thickness if dim == 2 else 1.0
    factor = np.repeat(in_part.astype(float)[:, None] * settings.modulus_factor(part), kbasis.X.shape[1], 1)
    K = stiffness_matrix(kbasis, lam, mu, factor) * scale
    n_dofs = dim * kbasis.N

    scalar = kbasis.element_dofs
    part_nodes = np.unique(scalar[:, in_part])
    n_nodes = points.shape[1]
    owner = np.full(n_nodes, -1)
    faces, pts = [], []
    for k, name in enumerate(names):
        idx = [i for i, r in enumerate(sub.regions) if r.role == "flexure" and (r.owner == name or r.name == name)]
        shared = np.intersect1d(np.unique(scalar[:, np.isin(mesh.region, idx)]), part_nodes)
        shared = np.setdiff1d(shared, np.flatnonzero(owner >= 0))
        if shared.size == 0:
            raise InputError(f"attachments.{name}", f"flexure {name!r} does not touch part {part!r}")
        owner[shared] = k
        faces.append(shared)
        pts.append(np.asarray(attachments[name], dtype=float))
    nr = 3 if dim == 2 else 6

    def dofs_of(nodes):
        return (dim * nodes[:, None] + np.arange(dim)[None, :]).ravel()

    # Reduced unknowns: the rigid masters' motions, then every other part DOF (distributing faces too).
    # T maps them to the full DOFs (rigid faces: u_i = G_i eta).
    rigid = [k for k, name in enumerate(names) if coupling[name] == "rigid"]
    tied = np.concatenate([faces[k] for k in rigid]) if rigid else np.zeros(0, dtype=int)
    free = np.setdiff1d(part_nodes, tied)
    free_dofs = dofs_of(free)
    rows, cols, vals = [], [], []
    for j, k in enumerate(rigid):
        G = rigid_basis(points[:, faces[k]], pts[k][:dim])
        rr, cc = np.nonzero(G)
        rows.append(dofs_of(faces[k])[rr])
        cols.append(cc + nr * j)
        vals.append(G[rr, cc])
    n_r = nr * len(rigid)
    rows.append(free_dofs)
    cols.append(np.arange(n_r, n_r + free_dofs.size))
    vals.append(np.ones(free_dofs.size))
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_dofs, n_r + free_dofs.size))
    Kr = (T.T @ K @ T).tocsc()
    Kyr = Kr[n_r:, :n_r]
    Kyy = Kr[n_r:, n_r:]
    # Distributing faces: C y = eta_d, C the least-squares rigid fit of the face's DOFs.
    dist = [k for k, name in enumerate(names) if coupling[name] == "distributing"]
    position = {d: i for i, d in enumerate(free_dofs)}
    crow, ccol, cval = [], [], []
    for j, k in enumerate(dist):
        G = rigid_basis(points[:, faces[k]], pts[k][:dim])
        fit = np.linalg.solve(G.T @ G, G.T)
        rr, cc = np.nonzero(fit)
        crow.append(rr + nr * j)
        ccol.append(np.array([position[d] for d in dofs_of(faces[k])])[cc])
        cval.append(fit[rr, cc])
    n_d = nr * len(dist)
    ny = free_dofs.size
    # The part's mass (M = M_s (x) I_dim), its centre and its rigid motions G about it; M G on the free
    # unknowns is the rigid-body inertia load that is solved for beside the static shapes (C_i).
    sbasis = Basis(skm, ElementTriP2() if dim == 2 else ElementTetP2(), intorder=4)
    Ms = asm(_mass_form(), sbasis, rho=np.repeat(in_part.astype(float)[:, None] * mat.density,
                                              sbasis.X.shape[1], 1)) * scale
    ones = np.ones(Ms.shape[0])
    m_total = float(ones @ (Ms @ ones))
    centre = np.zeros(3)
    centre[:dim] = [ones @ (Ms @ points[c]) / m_total for c in range(dim)]
    G = rigid_basis(points, centre[:dim])
    MG = np.empty_like(G)
    for c in range(dim):
        MG[c::dim] = Ms @ G[c::dim]
    inertia = (T.T @ MG)[n_r:]  # (M G)_s
    if n_d:
        C = sp.csr_matrix((np.concatenate(cval), (np.concatenate(crow), np.concatenate(ccol))), shape=(n_d, ny))
        kkt = sp.bmat([[Kyy, C.T], [C, None]]).tocsc()
        rhs = np.vstack([np.hstack([-Kyr.toarray(), np.zeros((ny, n_d))]),
                         np.hstack([np.zeros((n_d, n_r)), np.eye(n_d)])])
        with factorize(kkt, settings.solver, dim, definite=False) as solve:
            Y = solve(rhs)[:ny]
            # A solve of its own (not more columns of the one above): the static shapes stay bit for bit
            # those of the condensation without C_i, whatever the solver does with several right-hand sides.
            phi = solve(np.vstack([inertia, np.zeros((n_d, nr))]))[:ny]
    else:
        with factorize(Kyy.tocsc(), settings.solver, dim) as solve:
            Y = solve(-Kyr.toarray())
            phi = solve(inertia)
    # z = Z eta on the reduced unknowns, eta = (rigid masters, distributing masters); K_c = Z^T K_r Z.
    Z = np.vstack([np.hstack([np.eye(n_r), np.zeros((n_r, n_d))]), Y])
    Kc = Z.T @ (Kr @ Z)
    order = np.concatenate([np.arange(nr * k, nr * k + nr) for k in rigid + dist]) if names else np.zeros(0, int)
    back = np.argsort(order)  # eta in `names` order
    Kc = Kc[np.ix_(back, back)]
    Psi = (T @ Z)[:, back]  # the static shapes on the full DOFs

    # Mean rigid motion and interior compliance (module docstring).
    rigid_mass = G.T @ MG
    A = np.linalg.solve(rigid_mass, MG.T @ Psi)
    Ci = np.linalg.solve(rigid_mass, np.linalg.solve(rigid_mass, inertia.T @ phi).T)
    MPsi = np.empty_like(Psi)
    for c in range(dim):
        MPsi[c::dim] = Ms @ Psi[c::dim]
    Mn = Psi.T @ MPsi
    return CondensedStiffness(part, names, np.array(pts), 0.5 * (Kc + Kc.T), dim, A, centre, m_total,
                              0.5 * (Mn + Mn.T), rigid_mass, 0.5 * (Ci + Ci.T))
