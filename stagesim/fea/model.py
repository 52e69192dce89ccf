"""The continuum model of a plate profile: scikit-fem assembly, constraints, masses and stack springs.

Physics (SI throughout):

* isotropic linear elasticity, E, nu, rho of ``profile.material``; the elements of a ``part`` region
  may be made stiffer by a factor (``part_modulus_factor``, per part ``part_modulus_overrides``: the
  "rigid parts" check) without changing their density;
* 2-D: plane stress (sigma_zz = 0; lambda* = E nu / (1 - nu^2), mu = E / (2 (1 + nu))) or plane strain
  (eps_zz = 0; lambda = E nu / ((1 + nu)(1 - 2 nu))), both with out-of-plane thickness b: stiffness
  K = b int C eps(u) : eps(v) dA, mass M = b int rho u . v dA; 3-D: the same over the extruded volume;
* frame regions clamped (u = 0 at all their nodes);
* pads rigid and massless: all their nodes follow one master motion, u_i = s d for a stack tip (one
  DOF s along the stack direction d, the lumped model's prismatic joint) or u_i = t + theta x (x_i - c)
  for a free pad; the pad carries the part's explicit mass (and inertia) at its master;
* a stack is an axial spring k_piezo from the ground to its tip, acting on the tip motion along d;
* a lumped mass (the target block) is a rigid mass m with inertia I about its centre c, attached to the
  nodes of its footprint by their least-squares rigid motion r = P u (a distributing coupling: it adds
  mass P^T M_c P but no stiffness).

The reduced unknowns q map to all nodal displacements by u = T q (identity on free nodes, zero on the
frame, master motions on pads); K_r = T^T K T + sum k a a^T and M_r = T^T (M + sum P^T M_c P) T + pad
masses, with a the row that reads a stack's tip motion.

Rigid motion of a node set about a point c (least squares, unweighted over the nodes): with
G_i = [[1, 0, -(y_i - c_y)], [0, 1, x_i - c_x]] in 2-D ([I, -[x_i - c]x] in 3-D), P = (G^T G)^-1 G^T.
Rigid motions are reported as 6-vectors (u_x, u_y, u_z, theta_x, theta_y, theta_z) [m, rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from shapely import contains_xy
from shapely.geometry import Polygon

from stagesim.exceptions import InputError
from stagesim.fea.mesh import DEFAULT_MESH_2D, DEFAULT_MESH_3D, MeshSettings, PlateMesh
from stagesim.fea.profile import PlateProfile
from stagesim.fea.solver import available_solver

__all__ = ["ANALYSES", "FeaSettings", "FeaSystem", "build_system", "rigid_fit_operator", "rigid_basis",
           "elastic_constants", "stiffness_matrix", "check_settings"]

#: Analyses: the two 2-D bounds of a thick plate and the 3-D extrusion.
ANALYSES = ("plane_stress", "plane_strain", "3d")
#: Order of the 6-vector rigid motions.
MOTIONS = ("tx", "ty", "tz", "rx", "ry", "rz")


@dataclass(frozen=True)
class FeaSettings:
    """What to analyse and how finely.

    Attributes
    ----------
    analysis : str
        One of :data:`ANALYSES`.
    mesh : MeshSettings or None
        None: ``DEFAULT_MESH_2D`` for 2-D, ``DEFAULT_MESH_3D`` for 3-D.
    part_modulus_factor : float
        Young's modulus factor of every ``part`` region [-] (1: same material; 1000: "rigid" parts).
    part_modulus_overrides : tuple of (str, float)
        Per part name, a factor replacing `part_modulus_factor` [-].
    n_modes : int
        Modes to compute [-].
    shift_hz : float
        Shift of the shift-invert eigensolver [Hz]: the modes nearest -shift_hz^2 (i.e. the lowest) are
        found; > 0 keeps K + (2 pi shift)^2 M positive definite.
    threads : int
        Threads of the scikit-fem assembly [-] (meshing uses one thread, for a reproducible mesh;
        PARDISO uses MKL's own threads).
    solver : str
        Sparse direct solver: ``auto`` (PARDISO if installed, else SuperLU), ``superlu``, ``pardiso``.
    """

    analysis: str = "plane_stress"
    mesh: MeshSettings | None = None
    part_modulus_factor: float = 1.0
    part_modulus_overrides: tuple[tuple[str, float], ...] = ()
    n_modes: int = 12
    shift_hz: float = 100.0
    threads: int = 2
    solver: str = "auto"

    @property
    def dim(self) -> int:
        return 3 if self.analysis == "3d" else 2

    @property
    def mesh_settings(self) -> MeshSettings:
        if self.mesh is not None:
            return self.mesh
        return DEFAULT_MESH_3D if self.analysis == "3d" else DEFAULT_MESH_2D

    def modulus_factor(self, part: str) -> float:
        for name, factor in self.part_modulus_overrides:
            if name == part:
                return float(factor)
        return float(self.part_modulus_factor)


def check_settings(settings: FeaSettings, profile: PlateProfile | None = None) -> None:
    """Raise :class:`InputError` naming the setting for bad values."""
    if settings.analysis not in ANALYSES:
        raise InputError("analysis", f"unknown analysis {settings.analysis!r} (choose from {', '.join(ANALYSES)})")
    if not (settings.part_modulus_factor > 0.0 and math.isfinite(settings.part_modulus_factor)):
        raise InputError("part_modulus_factor", f"must be > 0, got {settings.part_modulus_factor!r} (dimensionless)")
    for name, factor in settings.part_modulus_overrides:
        if not (factor > 0.0 and math.isfinite(factor)):
            raise InputError(f"part_modulus_overrides.{name}", f"must be > 0, got {factor!r} (dimensionless)")
        if profile is not None and name not in profile.parts:
            raise InputError(f"part_modulus_overrides.{name}", f"no part {name!r} in the plate "
                                                               f"(parts: {', '.join(profile.parts)})")
    if settings.n_modes < 1:
        raise InputError("n_modes", f"must be >= 1, got {settings.n_modes}")
    if settings.threads < 1:
        raise InputError("threads", f"must be >= 1, got {settings.threads}")
    available_solver(settings.solver)
    if not settings.shift_hz > 0.0:
        raise InputError("shift_hz", f"must be > 0 Hz, got {settings.shift_hz!r} Hz")


def elastic_constants(E: float, nu: float, analysis: str) -> tuple[float, float]:
    """Lame constants (lambda, mu) [Pa] of the analysis: plane stress uses lambda* = E nu / (1 - nu^2)."""
    mu = E / (2.0 * (1.0 + nu))
    if analysis == "plane_stress":
        return E * nu / (1.0 - nu * nu), mu
    return E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu)), mu


def rigid_basis(points: np.ndarray, centre) -> np.ndarray:
    """G (dim n, n_r): nodal displacements of unit rigid motions about `centre`.

    Parameters
    ----------
    points : (dim, n) float
        Node coordinates [m].
    centre : (dim,) float
        Reference point [m].

    Returns
    -------
    (dim n, 3) in 2-D (u_x, u_y, theta_z) or (dim n, 6) in 3-D (u, theta), rows node-major
    (u_x0, u_y0, [u_z0,] u_x1, ...).
    """
    dim, n = points.shape
    d = points - np.asarray(centre, dtype=float)[:dim, None]
    if dim == 2:
        G = np.zeros((n, 2, 3))
        G[:, 0, 0] = G[:, 1, 1] = 1.0
        G[:, 0, 2] = -d[1]
        G[:, 1, 2] = d[0]
        return G.reshape(2 * n, 3)
    G = np.zeros((n, 3, 6))
    G[:, 0, 0] = G[:, 1, 1] = G[:, 2, 2] = 1.0
    # theta x d = -[d]x theta
    G[:, 0, 4], G[:, 0, 5] = d[2], -d[1]
    G[:, 1, 3], G[:, 1, 5] = -d[2], d[0]
    G[:, 2, 3], G[:, 2, 4] = d[1], -d[0]
    return G.reshape(3 * n, 6)


#: Penalty of the slide guidance of a stack-driven plate part, over the stack's axial stiffness: the
#: part's fitted motion across the stack and its rotation are held to about 1e-5 of the along-stack one.
SLIDE_PENALTY = 1e5


def _slide_guidance(G, d, fit, T, stack_stiffness: float, points, nodes, centre) -> sp.csr_matrix:
    """Penalty stiffness that holds a stack-driven plate part on the stack's slide, as the lumped model.

    The lumped model makes a part pushed by a stack a rigid body on the stack's slide joint: it moves
    along the stack direction `d` only. Here the part stays elastic; its least-squares rigid motion
    (``fit``, about `centre`) is held across `d` at the stack's tip point (rows e . G fit for the
    in-plane directions e normal to d) and in rotation (the rotation rows of ``fit``), by a penalty
    :data:`SLIDE_PENALTY` x the stack's axial stiffness [N/m], and that x L^2 for the rotations, L the
    RMS distance of the part's nodes from `centre` [m].

    Returns
    -------
    scipy.sparse matrix (n_reduced, n_reduced) [N/m], to add to the reduced stiffness.
    """
    dim = d.size
    k = SLIDE_PENALTY * stack_stiffness
    across = np.linalg.svd(d[None, :])[2][1:]  # orthonormal directions normal to d
    rows = [(e @ G) @ fit for e in across]
    rel = points[:, nodes] - np.asarray(centre, dtype=float)[:dim, None]
    length2 = float(np.mean(np.sum(rel**2, axis=0)))
    rot = range(2, 3) if dim == 2 else range(3, 6)
    weights = [k] * len(rows) + [k * length2] * len(rot)
    rows += [fit[i] for i in rot]
    A = sp.vstack([sp.csr_matrix(r) for r in rows]) @ T
    return (A.T @ sp.diags(weights) @ A).tocsr()


def rigid_fit_operator(points: np.ndarray, nodes: np.ndarray, centre, n_dofs: int) -> sp.csr_matrix:
    """P (n_r, n_dofs): least-squares rigid motion about `centre` of the nodes `nodes`.

    Parameters
    ----------
    points : (dim, n_nodes) float
        All node coordinates [m].
    nodes : (k,) int
        The node set.
    centre : (dim,) float
        [m]
    n_dofs : int
        dim n_nodes.
    """
    dim = points.shape[0]
    G = rigid_basis(points[:, nodes], centre)
    P = np.linalg.solve(G.T @ G, G.T)
    cols = (dim * nodes[:, None] + np.arange(dim)[None, :]).ravel()
    rows = np.repeat(np.arange(P.shape[0]), cols.size)
    return sp.csr_matrix((P.ravel(), (rows, np.tile(cols, P.shape[0]))), shape=(P.shape[0], n_dofs))


def to_six(r: np.ndarray, dim: int) -> np.ndarray:
    """A 2-D rigid motion (u_x, u_y, theta_z, ...) as the 6-vector (u_x, u_y, 0, 0, 0, theta_z)."""
    r = np.asarray(r)
    if dim == 3:
        return r
    out = np.zeros((6,) + r.shape[1:], dtype=r.dtype)
    out[0], out[1], out[5] = r[0], r[1], r[2]
    return out


@dataclass(frozen=True)
class FeaSystem:
    """Assembled, reduced system of a profile.

    Attributes
    ----------
    profile : PlateProfile
    mesh : PlateMesh
    settings : FeaSettings
    points : (dim, n_nodes) float
        Node coordinates in scikit-fem's numbering [m] (vector DOF of node k, component c: dim k + c).
    K, M : (n_r, n_r) sparse
        Reduced stiffness [N/m] and mass [kg] (stack springs and lumped masses included).
    T : (n_full, n_r) sparse
        u = T q.
    stack_rows : dict of str -> (n_r,) float
        Stack name -> the row a with a q = tip displacement along the stack [m].
    rigid_fits : dict of str -> (n_r_motion, n_full) sparse
        Part name -> P about the part's reference point.
    references : dict of str -> (3,) float
        Part name -> reference point of its rigid motion (its centre of mass) [m].
    part_inertia : dict of str -> (6,) float
        Part name -> (m, m, m, I_xx, I_yy, I_zz) about the reference point [kg, kg m^2].
    element_owner : (n_el,) int
        Index into `owners` of each element.
    owners : tuple of str
        Parts and flexures, the owners of the elements.
    modulus_factor : (n_el,) float
    """

    profile: PlateProfile
    mesh: PlateMesh
    settings: FeaSettings
    points: np.ndarray
    K: sp.csr_matrix
    M: sp.csr_matrix
    T: sp.csr_matrix
    stack_rows: dict
    rigid_fits: dict
    references: dict
    part_inertia: dict
    element_owner: np.ndarray
    owners: tuple
    modulus_factor: np.ndarray
    basis: object = field(repr=False)  # scalar P2 basis, degree-4 rule
    element: object = field(repr=False)  # the vector P2 element
    rho: np.ndarray = field(repr=False)
    lumped: tuple = field(repr=False)
    pad_masses: tuple = field(repr=False)
    part_nodes: dict = field(repr=False, default_factory=dict)

    def fit_operator(self, part: str, point) -> sp.csr_matrix:
        """P (n_r, n_full) of `part`'s rigid motion about `point` [m] (3,)."""
        return rigid_fit_operator(self.points, self.part_nodes[part], np.asarray(point, dtype=float)[:self.dim],
                                  self.points.size)

    def kinetic_energy(self, q: np.ndarray) -> dict:
        """Share of the kinetic energy of mode shape `q` (n_r,) per owner (parts, flexures) [-].

        Element integrals (1/2) int rho |u|^2 per owner, plus the lumped masses (1/2) r^T M_c r and the
        pads' masters to their parts; shares sum to 1.
        """
        from skfem import Functional

        u = self.full(q)
        scale = self.profile.thickness if self.dim == 2 else 1.0
        rho = np.repeat(self.rho[:, None], self.basis.X.shape[1], 1)
        form = Functional(lambda w: w["rho"] * w["u"] ** 2)
        e_el = scale * sum(form.elemental(self.basis, u=self.basis.interpolate(u[c::self.dim]), rho=rho)
                           for c in range(self.dim))
        energy = dict.fromkeys(self.owners, 0.0)
        sums = np.bincount(self.element_owner[self.element_owner >= 0], weights=e_el[self.element_owner >= 0],
                           minlength=len(self.owners))
        for name, e in zip(self.owners, sums):
            energy[name] += float(e)
        for part, P, Mc in self.lumped:
            r = P @ u
            energy[part] += float(r @ Mc @ r)
        for part, idx, Mc in self.pad_masses:
            r = q[idx]
            energy[part] += float(r @ Mc @ r)
        total = sum(energy.values())
        return {k: v / total for k, v in energy.items()}

    @property
    def dim(self) -> int:
        return self.mesh.dim

    @property
    def n_dofs(self) -> int:
        return int(self.K.shape[0])

    def full(self, q: np.ndarray) -> np.ndarray:
        """All nodal displacements u = T q [m]."""
        return self.T @ q

    def rigid_motion(self, part: str, q: np.ndarray) -> np.ndarray:
        """(6,) or (6, k) rigid motion of `part` for reduced displacement(s) `q` [m, rad]."""
        return to_six(self.rigid_fits[part] @ self.full(q), self.dim)

    def point_displacement(self, part: str, point, q: np.ndarray) -> np.ndarray:
        """(3,) displacement of a point rigidly attached to `part` [m]."""
        r = self.rigid_motion(part, q)
        d = np.asarray(point, dtype=float) - self.references[part]
        return r[:3] + np.cross(r[3:], d)


# --------------------------------------------------------------------------------------- assembly


def stiffness_matrix(basis, lam: float, mu: float, factor: np.ndarray, threads: int = 0) -> sp.csr_matrix:
    """Isotropic linear-elastic stiffness on a scalar P2 `basis`, in the interleaved vector DOF order.

    With the scalar shape functions phi_a and D_kl[a, b] = int f d_k phi_a d_l phi_b (f: `factor`), the
    block of test component i and trial component j is

        K_(a i),(b j) = lambda D_ij + mu D_ji + mu delta_ij sum_k D_kk,

    which is int f (2 mu eps(u) : eps(v) + lambda tr eps(u) tr eps(v)) for u = phi_b e_j, v = phi_a e_i
    (2 eps(u) : eps(v) = delta_ij grad phi_a . grad phi_b + d_j phi_a d_i phi_b). Vector DOF
    dim k + c is component c of scalar node k, the numbering of scikit-fem's ``ElementVector`` of the
    same element. Assembled as dim (dim + 1) / 2 scalar forms (D_lk = D_kl^T) instead of one vector form
    evaluated for every pair of the element's dim x n vector shape functions: the same matrix to
    round-off (3.7e-16 relative, measured on a condensed part's 3-D mesh) in a quarter of the time.

    Parameters
    ----------
    basis : skfem.Basis
        Scalar ``ElementTriP2`` (2-D) or ``ElementTetP2`` (3-D) basis with its quadrature (degree 2 is
        exact for straight P2 elements).
    lam, mu : float
        Lame constants [Pa] (:func:`elastic_constants`).
    factor : (n_elements, n_quadrature) float
        Modulus factor per quadrature point [-].
    threads : int
        scikit-fem assembly threads (0 or 1: one).

    Returns
    -------
    scipy.sparse.csr_matrix
        (dim N, dim N) [N/m per unit of the mesh's length; times the thickness in 2-D].
    """
    from skfem import BilinearForm, asm

    dim = basis.mesh.dim()
    n = threads if threads > 1 else 0

    def form(k: int, l: int):
        @BilinearForm(nthreads=n)
        def d_kl(u, v, w):
            return w["factor"] * v.grad[k] * u.grad[l]
        return d_kl

    D = {}
    for k in range(dim):
        for l in range(k, dim):
            D[k, l] = asm(form(k, l), basis, factor=factor).tocsr()
            if l != k:
                D[l, k] = D[k, l].T.tocsr()
    laplace = sum(D[k, k] for k in range(dim))
    rows, cols, vals = [], [], []
    for i in range(dim):
        for j in range(dim):
            block = (lam * D[i, j] + mu * D[j, i] + (mu * laplace if i == j else 0.0)).tocoo()
            rows.append(dim * block.row + i)
            cols.append(dim * block.col + j)
            vals.append(block.data)
    N = dim * basis.N
    K = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(N, N))
    K.sum_duplicates()
    return K


def _mass_form(threads: int = 0):
    from skfem import BilinearForm

    @BilinearForm(nthreads=threads if threads > 1 else 0)
    def mass(u, v, w):  # scalar: u v (one component)
        return w["rho"] * u * v

    return mass


def _node_sets(mesh, basis, n_regions: int) -> list[np.ndarray]:
    """Nodes (scikit-fem numbering) of each region's elements."""
    dofs = basis.element_dofs  # (n_local, n_el)
    return [np.unique(dofs[:, mesh.region == i]) for i in range(n_regions)]


def _element_fields(profile: PlateProfile, mesh: PlateMesh, settings: FeaSettings):
    roles = np.array([r.role for r in profile.regions])
    owners_of = [r.owner for r in profile.regions]
    factor = np.ones(mesh.n_elements)
    rho = np.full(mesh.n_elements, profile.material.density)
    for i, r in enumerate(profile.regions):
        sel = mesh.region == i
        if r.role == "part":
            factor[sel] = settings.modulus_factor(r.owner)
        elif r.role == "pad":
            rho[sel] = 0.0  # the pad's mass is the part's explicit mass, at its master
    owners = tuple(dict.fromkeys(o for o, role in zip(owners_of, roles) if role != "frame"))
    owner_index = {o: i for i, o in enumerate(owners)}
    element_owner = np.array([owner_index.get(owners_of[i], -1) for i in mesh.region])
    return factor, rho, owners, element_owner


def _mass_properties(profile, system_parts, rho_el, basis, element_owner, owners, dim, b):
    """Centre of mass and (m, I_kk) per part from the element integrals, lumped masses and pads."""
    props = {}
    X = basis.mapping.F(basis.X)  # (dim, n_el, nqp) physical quadrature points
    dx = basis.dx  # (n_el, nqp) weights [m^dim]
    for part in system_parts:
        k = owners.index(part)
        sel = element_owner == k
        scale = b if dim == 2 else 1.0
        w = (rho_el[sel][:, None] * dx[sel]) * scale
        m = float(w.sum())
        pts = X[:, sel, :]
        first = np.array([(w * pts[c]).sum() for c in range(dim)])
        second = np.array([[(w * pts[a] * pts[c]).sum() for c in range(dim)] for a in range(dim)])
        items = []
        if m > 0.0:
            com = first / m
            cov = second - m * np.outer(com, com)  # int rho (x - c)(x - c)^T
            c3 = np.zeros(3)
            c3[:dim] = com
            S = np.zeros((3, 3))
            S[:dim, :dim] = cov
            if dim == 2:
                S[2, 2] = m * b * b / 12.0
            items.append((m, c3, np.trace(S) * np.eye(3) - S))
        for lm in profile.lumped_masses:
            if lm.part == part:
                items.append((lm.mass, np.asarray(lm.com), np.asarray(lm.inertia)))
        for pad in profile.pads:
            if pad.part == part:
                items.append((pad.mass, np.asarray(pad.com), np.asarray(pad.inertia)))
        mt = sum(i[0] for i in items)
        com = sum(i[0] * i[1] for i in items) / mt
        inertia = np.zeros((3, 3))
        for mi, ci, Ii in items:
            d = ci - com
            inertia += Ii + mi * (d @ d * np.eye(3) - np.outer(d, d))
        props[part] = (com, np.array([mt, mt, mt, *np.diag(inertia)]))
    return props


def build_system(profile: PlateProfile, mesh: PlateMesh, settings: FeaSettings) -> FeaSystem:
    """Assemble and reduce the continuum model (module docstring).

    Parameters
    ----------
    profile : PlateProfile
    mesh : PlateMesh
        Of the same profile, ``mesh.dim`` matching ``settings.analysis``.
    settings : FeaSettings

    Returns
    -------
    FeaSystem
    """
    from skfem import Basis, ElementTetP2, ElementTriP2, ElementVector, asm

    check_settings(settings, profile)
    dim = mesh.dim
    if dim != settings.dim:
        raise InputError("analysis", f"{settings.analysis!r} needs a {settings.dim}-D mesh, got {dim}-D")
    mat = profile.material
    b = profile.thickness
    skm = mesh.skfem_mesh()
    elem = ElementVector(ElementTriP2() if dim == 2 else ElementTetP2())  # for the stresses (static_solve)
    # Stiffness: degree-2 rule, exact for straight P2 elements (grad . grad is of degree 2); mass:
    # degree 4, exact for P2 x P2.
    # The mass matrix is block-diagonal in the components: M = M_s (x) I_dim in the interleaved DOF
    # order (vector DOF dim k + c), with M_s the scalar P2 mass matrix (nine times less memory).
    kbasis = Basis(skm, ElementTriP2() if dim == 2 else ElementTetP2(), intorder=2)
    basis = Basis(skm, ElementTriP2() if dim == 2 else ElementTetP2(), intorder=4)
    points = basis.doflocs
    n_full = dim * basis.N
    factor, rho_el, owners, element_owner = _element_fields(profile, mesh, settings)
    lam, mu = elastic_constants(mat.youngs_modulus, mat.poisson_ratio, settings.analysis)
    scale = b if dim == 2 else 1.0
    K = scale * stiffness_matrix(kbasis, lam, mu, np.repeat(factor[:, None], kbasis.X.shape[1], axis=1),
                                 settings.threads)
    Ms = scale * asm(_mass_form(settings.threads), basis, rho=np.repeat(rho_el[:, None], basis.X.shape[1], axis=1))
    M = sp.kron(Ms, sp.identity(dim), format="csr")
    del kbasis

    region_nodes = _node_sets(mesh, basis, len(profile.regions))
    owner_nodes: dict[str, np.ndarray] = {}
    for r, nodes in zip(profile.regions, region_nodes):
        owner_nodes[r.owner] = np.union1d(owner_nodes.get(r.owner, np.zeros(0, dtype=np.int64)), nodes)
    n_nodes = points.shape[1]
    status = np.zeros(n_nodes, dtype=np.int64)  # 0 free, 1 frame, 2 + k pad k
    for r, nodes in zip(profile.regions, region_nodes):
        if r.role == "pad":
            k = [p.region for p in profile.pads].index(r.name)
            status[nodes[status[nodes] == 0]] = 2 + k
    for r, nodes in zip(profile.regions, region_nodes):
        if r.role == "frame":
            status[nodes] = 1
    parts = [p for p in profile.parts]
    props = _mass_properties(profile, parts, rho_el, basis, element_owner, owners, dim, b)
    references = {p: props[p][0] for p in parts}

    # T: free DOFs keep their own column, pad nodes follow their pad's master DOFs.
    free_nodes = np.flatnonzero(status == 0)
    free_dofs = (dim * free_nodes[:, None] + np.arange(dim)[None, :]).ravel()
    rows, cols, vals = [free_dofs], [np.arange(free_dofs.size)], [np.ones(free_dofs.size)]
    ncol = free_dofs.size
    masters: dict[str, np.ndarray] = {}
    pad_mass = []  # (part, master columns, mass matrix)
    for k, pad in enumerate(profile.pads):
        nodes = np.flatnonzero(status == 2 + k)
        ndofs = (dim * nodes[:, None] + np.arange(dim)[None, :]).ravel()
        if pad.direction is not None:
            d = np.asarray(pad.direction, dtype=float)[:dim]
            rows.append(ndofs)
            cols.append(np.full(ndofs.size, ncol))
            vals.append(np.tile(d, nodes.size))
            masters[pad.part] = np.array([ncol])
            pad_mass.append((pad.part, np.array([ncol]), np.array([[pad.mass]])))
            ncol += 1
        else:
            G = rigid_basis(points[:, nodes], pad.com)
            nr = G.shape[1]
            rr, cc = np.nonzero(G)
            rows.append(ndofs[rr])
            cols.append(ncol + cc)
            vals.append(G[rr, cc])
            idx = np.arange(ncol, ncol + nr)
            masters[pad.part] = idx
            I = np.asarray(pad.inertia)
            Mc = np.diag([pad.mass] * dim + ([I[2, 2]] if dim == 2 else list(np.diag(I))))
            if dim == 3:
                Mc[3:, 3:] = I
            pad_mass.append((pad.part, idx, Mc))
            ncol += nr
    T = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n_full, ncol))

    # Lumped masses through their footprint's rigid fit.
    M_extra = sp.csr_matrix((n_full, n_full))
    lumped = []
    for lm in profile.lumped_masses:
        nodes = owner_nodes[lm.part]
        inside = contains_xy(Polygon(lm.footprint).buffer(1e-9), points[0, nodes], points[1, nodes])
        P = rigid_fit_operator(points, nodes[inside], np.asarray(lm.com)[:dim], n_full)
        I = np.asarray(lm.inertia)
        if dim == 2:
            Mc = np.diag([lm.mass, lm.mass, I[2, 2]])
        else:
            Mc = np.zeros((6, 6))
            Mc[:3, :3] = lm.mass * np.eye(3)
            Mc[3:, 3:] = I
        M_extra = M_extra + P.T @ sp.csr_matrix(Mc) @ P
        lumped.append((lm.part, P, Mc))

    Kr = (T.T @ K @ T).tocsr()
    Mr = (T.T @ (M + M_extra) @ T).tocsr()
    if pad_mass:
        rr = np.concatenate([np.repeat(idx, idx.size) for _, idx, _ in pad_mass])
        cc = np.concatenate([np.tile(idx, idx.size) for _, idx, _ in pad_mass])
        vv = np.concatenate([np.asarray(Mc, dtype=float).ravel() for _, _, Mc in pad_mass])
        Mr = (Mr + sp.csr_matrix((vv, (rr, cc)), shape=Mr.shape)).tocsr()

    rigid_fits = {}
    for part in parts:
        rigid_fits[part] = rigid_fit_operator(points, owner_nodes[part], references[part][:dim], n_full)
    stack_rows = {}
    for s in profile.stacks:
        if s.tip in masters and len(masters[s.tip]) == 1:
            a = np.zeros(ncol)
            a[masters[s.tip][0]] = 1.0
        else:  # a stack pushing on a plate part: its tip point's rigid motion along d
            d = np.asarray(s.direction, dtype=float)[:dim]
            G = rigid_basis(np.asarray(s.point, dtype=float)[:dim, None], references[s.tip])
            fit = rigid_fits[s.tip]
            row = (d @ G) @ fit
            a = np.asarray((sp.csr_matrix(row) @ T).todense()).ravel()
            Kr = Kr + _slide_guidance(G, d, fit, T, s.stiffness, points, owner_nodes[s.tip], references[s.tip])
        stack_rows[s.name] = a
        a_sp = sp.csr_matrix(a)
        Kr = Kr + s.stiffness * (a_sp.T @ a_sp)
    return FeaSystem(
        profile=profile, mesh=mesh, settings=settings, points=points, K=Kr.tocsr(), M=Mr, T=T,
        stack_rows=stack_rows, rigid_fits=rigid_fits, references=references,
        part_inertia={p: props[p][1] for p in parts}, element_owner=element_owner, owners=owners,
        modulus_factor=factor, basis=basis, element=elem, rho=rho_el, lumped=tuple(lumped), pad_masses=tuple(pad_mass),
        part_nodes={p: owner_nodes[p] for p in parts},
    )
