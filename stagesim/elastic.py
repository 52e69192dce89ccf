"""Elastic parts: a part's own compliance between the points where it is joined, for the lumped model.

A lumped model with rigid parts is 10–15 % too stiff in plane and 20–30 % out of plane for a plate stage
(docs/fea.md): levers, bars and the platform where short, deep flexures join them deform. An **elastic**
part keeps the flexures as joint springs from the flexure equations and gets, between its attachment
points, the stiffness a continuum FEA of the part itself gives:

1. **Nodes.** Every flexure joined to the part is a node at the flexure's compliance centre (each leaf
   of a leaf pair its own node, at the leaf's centre: the part's compliance between the two leaves'
   roots is what lets a pair's differential axial stiffness, its resistance to rotation, fall). The
   flexure's forces and moments reach the part on the face where it joins it. A leaf's face follows
   its node's motion in the least-squares sense (a *distributing* coupling: the face may warp), which
   puts the part's material behind the face, the root zone, and the face's warping in series with the
   leaf formulas. A notch's face is tied rigidly to its node (the notch formulas' own assumption), and
   the notch's root zone on the part, which the rigid face leaves out, is a series compliance of the
   notch (:mod:`stagesim.flexures.root`, from a 3-D FE decomposition; a distributing face does not hold
   it for a short, deep notch: measured, docs/model.md section 8). A part with fewer than two flexures
   has nothing to deform between and stays rigid; so does a part without plate material or with an
   explicit mass (a lumped body), and a part a stack drives directly (its stack is a slide joint on it:
   give the stack a pad part and a hinge to the part, as real stages have).
2. **Stiffness.** The part is meshed in 3-D with stubs of its flexures and condensed onto the nodes
   (Guyan, static condensation: K_c = K_mm - K_ms K_ss^-1 K_sm,
   :func:`stagesim.fea.condense.condensed_part_stiffness`): K_c is 6n x 6n, singular only by the
   part's rigid motions.
3. **Mean motion.** The part stays one rigid body in the model, with its whole mass and inertia. Its
   motion eta is the mass-weighted mean rigid motion of its deformed shape: eta = A xi for node
   motions xi (A from the same condensation). The node motions are not bodies: they are eliminated
   from the whole mechanism's stiffness (:mod:`stagesim.condensed`). The part's own kinetic energy of
   deformation is left out, which is exact when its own modes are far above those of the mechanism
   (the lumped model's band, 10 kHz). With ``simulation.part_inertia = "static"`` the body is not tied
   to that mean motion but joined to it by the part's **interior compliance**, its static deformation
   under its own rigid-body inertia loads with the nodes held
   (:func:`stagesim.fea.condense.condensed_part_stiffness`; :mod:`stagesim.condensed`).

The condensation is cached on disk by a hash of the part's profile, its flexures, material and mesh
settings (:func:`cache_folder`). A part **congruent** to an earlier part of the layout (the same regions,
attachments and settings moved by a rotation or mirror of the plane, :mod:`stagesim.congruence`: the
second axis of an XY stage, a stage's repeated limbs) is not meshed: it takes that part's condensation,
moved. Which parts are moved copies is decided from the layout alone (never from what the cache holds),
so a design gives the same model whatever was condensed before.

References: R. J. Guyan, AIAA J. 3(2) (1965) 380, doi:10.2514/3.2874; the condensed-flexible-body
("reduced-order flexible solid") idea of Simscape Multibody and SPACAR's flexible beams.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from stagesim.congruence import RigidMove, moved_condensation, rigid_move, signature
from stagesim.fea.cache import cache_key, cache_root, entry_path, load_entry, store_entry
from stagesim.fea.condense import condensed_part_stiffness
from stagesim.fea.mesh import MeshSettings
from stagesim.fea.model import FeaSettings
from stagesim.fea.profile import PlateProfile, material_regions, plate_profile
from stagesim.layout import Layout

__all__ = ["ElasticNode", "ElasticPart", "elastic_parts", "pending_condensations", "selects_elastic", "part_nodes",
           "is_elastic", "condensation_content", "condensation_contents", "moved_copies",
           "PART_MESH", "part_mesh", "COUPLING", "cache_folder"]


#: Mesh of the condensation: 3-D, 2 elements across each flexure stub, 4 mm in the parts, 3 layers (the
#: lever's condensed stiffness is within 0.5 % of the default 3-D mesh's, 3 across, 3 mm, 4 layers, at a
#: third of the cost); a design refines it with ``simulation.part_mesh_refinement`` (:func:`part_mesh`).
PART_MESH = MeshSettings(elements_across=2, part_size=4e-3, layers=3)
#: How a flexure's end face follows its node, by flexure kind (module notes;
#: :func:`stagesim.fea.condense.condensed_part_stiffness`): a notch's face is rigid and its root zone is a
#: series compliance (:mod:`stagesim.flexures.root`); a leaf's face distributes.
COUPLING = {"circular": "rigid", "beam": "distributing", "beam_pair": "distributing"}


#: Kind of the cache entries (K, A, centre, C_i); "-2": the interior compliance added (entries of the
#: kind before it hold no C_i and are not read).
CACHE_KIND = "part-condensed-2"


def cache_folder() -> Path:
    """Where condensed parts are cached: ``parts/`` in :func:`stagesim.fea.cache.cache_root`."""
    return cache_root() / "parts"


@dataclass(frozen=True)
class ElasticNode:
    """A point where an elastic part is joined: a flexure's compliance centre.

    Attributes
    ----------
    name : str
        The flexure's name, or for a leaf of a pair its region name (``<flexure>[0]``, ``[1]``).
    point : (3,) float
        World [m].
    flexure : str
        The flexure.
    """

    name: str
    point: tuple[float, float, float]
    flexure: str = ""


@dataclass(frozen=True)
class ElasticPart:
    """An elastic part, ready for the mechanism's stiffness (:mod:`stagesim.condensed`).

    Attributes
    ----------
    part : str
    nodes : tuple of ElasticNode
    stiffness : (6n, 6n) float
        Condensed stiffness at the nodes, world axes, per node (u_x, u_y, u_z, theta_x, theta_y,
        theta_z) [N/m, N/rad, N m/rad].
    mean_motion : (6, 6n) float
        A: the part's mean rigid motion about `centre` (u, theta) from the node motions [-, m, 1/m].
    centre : (3,) float
        Centre of `mean_motion`: the centre of mass of the part's plate material [m].
    interior_compliance : (6, 6) float
        The mean motion about `centre` per wrench at `centre` applied as the part's own rigid-body
        inertia load, nodes held (:class:`stagesim.fea.condense.CondensedStiffness`) [m/N, rad/N,
        m/(N m), rad/(N m)].
    """

    part: str
    nodes: tuple[ElasticNode, ...]
    stiffness: np.ndarray = field(repr=False)
    mean_motion: np.ndarray = field(repr=False)
    centre: tuple[float, float, float] = (0.0, 0.0, 0.0)
    interior_compliance: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((6, 6)))

    def node_of(self, name: str) -> int:
        for i, n in enumerate(self.nodes):
            if n.name == name:
                return i
        raise KeyError(name)


def _plate(solids, b: float):
    return [s for s in solids if abs(s.z0 + 0.5 * b) < 1e-9 and abs(s.z1 - 0.5 * b) < 1e-9]


def part_nodes(layout: Layout, part: str) -> tuple[ElasticNode, ...]:
    """The nodes of a part (module notes), in layout order: its flexures' compliance centres, and the
    centres of each leaf of a pair (:meth:`stagesim.layout.Flexure.links`)."""
    return tuple(ElasticNode(name, point, f.name) for f in layout.flexures if part in (f.parent, f.child)
                 for name, point, _ in f.links())


def _nodes_by_part(layout: Layout) -> dict[str, tuple[ElasticNode, ...]]:
    """:func:`part_nodes` of every part joined to a flexure, from one pass over the flexures (each
    flexure's links computed once, not once per part)."""
    nodes: dict[str, list] = {}
    for f in layout.flexures:
        mine = [ElasticNode(name, point, f.name) for name, point, _ in f.links()]
        for part in dict.fromkeys((f.parent, f.child)):  # a part once, should a flexure join it to itself
            nodes.setdefault(part, []).extend(mine)
    return {part: tuple(n) for part, n in nodes.items()}


def is_elastic(layout: Layout, part, nodes: tuple | None = None) -> bool:
    """Whether `part` is modelled elastic: selected (its own ``elastic`` or the design's
    ``simulation.parts``), with plate material and no explicit mass (a lumped body), not driven by a
    stack, with two flexures or more (`nodes`: its :func:`part_nodes`, if known)."""
    if not _selected(layout, part):
        return False
    if part.mass is not None or not _plate(part.solids, layout.design.plate_thickness):
        return False
    if any(s.tip == part.name for s in layout.stacks):
        return False
    return len(part_nodes(layout, part.name) if nodes is None else nodes) >= 2


def _selected(layout: Layout, part) -> bool:
    """Whether `part` asks to be elastic: its own ``elastic``, else the design's ``simulation.parts``."""
    own = part.elastic
    return own if own is not None else layout.design.simulation.parts == "elastic"


def selects_elastic(design) -> bool:
    """Whether any part of `design` (a StageDesign) asks to be elastic (its own ``elastic`` or the
    design's ``simulation.parts``): if none does, no layout of it or of its variants has elastic parts."""
    wide = design.simulation.parts == "elastic"
    return any(p.elastic if p.elastic is not None else wide for p in design.mechanism.parts)


def part_mesh(refinement: float = 1.0) -> MeshSettings:
    """The condensation mesh: :data:`PART_MESH`, refined by `refinement` (``simulation.part_mesh_refinement``)."""
    return PART_MESH.refined(refinement)


#: Condensations already read or computed in this process, by (cache folder, key): the variants of a
#: sweep re-use every part they do not change, without reading its entry again. Bounded (oldest out).
_LOADED: dict[tuple[str, tuple], tuple] = {}
_LOADED_MAX = 256


def condensation_content(part: str, nodes, layout: Layout, regions, kinds: dict, settings: FeaSettings,
                         material) -> tuple:
    """Everything a part's condensation depends on, its cache key's content: the plate regions that are
    meshed for it (the part's own, and each attached flexure's, a leaf pair's leaves by their own names
    ``<pair>[i]``, as :func:`stagesim.fea.condense.condensed_part_stiffness` selects them), the material,
    the plate thickness, the mesh settings, the attachment points and their couplings."""
    attachments = {n.name: n.point for n in nodes}
    coupling = {n.name: COUPLING[kinds[n.flexure]] for n in nodes}
    mine = [r for r in regions if (r.role == "part" and r.owner == part) or
            (r.role == "flexure" and (r.owner in attachments or r.name in attachments))]
    return (tuple(mine), material, float(layout.design.plate_thickness), settings, tuple(attachments.items()),
            tuple(coupling.items()))


@dataclass(frozen=True)
class _Condensation:
    """One elastic part's condensation as a layout asks for it: the part, its nodes, and the content of
    its cache key (:func:`condensation_content`)."""

    part: str
    nodes: tuple
    content: tuple


def _condensations(layout: Layout) -> list[_Condensation]:
    """The condensation every elastic part of `layout` needs, in layout order (none for rigid parts)."""
    if not any(_selected(layout, p) for p in layout.parts):
        return []  # a rigid-part design: no flexure's links to walk (half a millisecond per build)
    nodes = _nodes_by_part(layout)
    candidates = [p for p in layout.parts if is_elastic(layout, p, nodes.get(p.name, ()))]
    if not candidates:
        return []
    regions = material_regions(layout)
    kinds = {f.name: f.kind for f in layout.flexures}
    # What every part's condensation shares: its mesh settings and the material (resolved once).
    settings = FeaSettings(analysis="3d", mesh=part_mesh(layout.design.simulation.part_mesh_refinement))
    material = layout.design.material.resolve()
    return [_Condensation(p.name, nodes[p.name],
                          condensation_content(p.name, nodes[p.name], layout, regions, kinds, settings, material))
            for p in candidates]


def _known(memo: tuple[str, tuple], cache_dir) -> tuple | None:
    """The condensation of `memo` = (cache folder, content) if this process or the disk cache has it."""
    if memo in _LOADED:
        return _LOADED[memo]
    cached = load_entry(cache_dir, CACHE_KIND, cache_key(CACHE_KIND, *memo[1]))
    return None if cached is None else _remember(memo, cached)


def _condensed(job: _Condensation, layout: Layout, cache_dir,
               profile: Callable[[], PlateProfile]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    # In memory the content itself is the key (frozen dataclasses and tuples of floats: hashed in
    # microseconds); on disk its digest.
    memo = (str(cache_dir), job.content)
    known = _known(memo, cache_dir)
    if known is not None:
        return known
    # Only what is meshed needs the full profile and its checks (`profile()`, built once per layout); a
    # cached entry was checked when it was computed.
    kinds = {f.name: f.kind for f in layout.flexures}
    coupling = {n.name: COUPLING[kinds[n.flexure]] for n in job.nodes}
    settings = FeaSettings(analysis="3d", mesh=part_mesh(layout.design.simulation.part_mesh_refinement))
    result = condensed_part_stiffness(profile(), job.part, {n.name: n.point for n in job.nodes}, settings,
                                      coupling=coupling)
    entry = (result.K, result.mean_motion, result.centre, result.interior_compliance)
    store_entry(cache_dir, CACHE_KIND, cache_key(CACHE_KIND, *job.content), entry)
    return _remember(memo, entry)


def _remember(memo: tuple[str, tuple], entry: tuple) -> tuple:
    for array in entry:
        if isinstance(array, np.ndarray):
            array.flags.writeable = False  # shared by every model built from it
    if len(_LOADED) >= _LOADED_MAX:
        del _LOADED[next(iter(_LOADED))]
    _LOADED[memo] = entry
    return entry


@functools.lru_cache(maxsize=4096)
def _move_between(content_a: tuple, content_b: tuple) -> RigidMove | None:
    # Memoised: a sweep's variants repeat most parts, so most pairs.
    return rigid_move(content_a, content_b)


@dataclass(frozen=True)
class _Moved:
    """A part of a layout that is a moved copy of its `source`-th part (module notes).

    `made` remembers, by cache folder, the source's condensation last moved and the result: a repeated
    evaluation of the layout finds both without moving or hashing anything again (the source's entry
    is the same object while this process holds it, :data:`_LOADED`).
    """

    source: int
    move: RigidMove
    made: dict = field(default_factory=dict, compare=False)

    def of(self, source_entry: tuple, cache_dir) -> tuple:
        """The moved condensation of `source_entry` (arrays read-only)."""
        known = self.made.get(str(cache_dir))
        if known is not None and known[0] is source_entry:
            return known[1]
        entry = moved_condensation(source_entry, self.move)
        for array in entry:
            array.flags.writeable = False  # as a condensation read from the cache
        self.made[str(cache_dir)] = (source_entry, entry)
        return entry


@functools.lru_cache(maxsize=256)
def _congruence_plan(contents: tuple) -> tuple:
    """For each condensation of a layout (`contents`: their contents in layout order): None if the part
    is condensed itself, else a :class:`_Moved`: the condensation of the first earlier part that is
    condensed itself and congruent to it, moved (module notes)."""
    plan: list = []
    condensed: dict[tuple, list[int]] = {}  # signature -> the parts condensed themselves that have it
    for content in contents:
        same = condensed.setdefault(signature(content), [])
        found = next((_Moved(i, move) for i in same for move in (_move_between(contents[i], content),)
                      if move is not None), None)
        if found is None:
            same.append(len(plan))
        plan.append(found)
    return tuple(plan)


def _plan(jobs: list[_Condensation]) -> tuple:
    return _congruence_plan(tuple(job.content for job in jobs))


def elastic_parts(layout: Layout, cache_dir=None, move_congruent: bool = True) -> dict[str, ElasticPart]:
    """The elastic parts of a layout (module notes), by name; empty when the design's parts are rigid.

    The first call for a design meshes and condenses each part that is not a moved copy of an earlier
    one (seconds per part); later calls read the cache in `cache_dir` (default :func:`cache_folder`).
    With `move_congruent` False every part is condensed on its own mesh (what the model was before the
    congruent copies; for studies of the meshes' difference and for the benchmark: the models build
    from the default).
    """
    jobs = _condensations(layout)
    if not jobs:
        return {}
    cache_dir = cache_folder() if cache_dir is None else cache_dir
    profile = functools.cache(lambda: plate_profile(layout, check=True))
    out, entries = {}, []
    plan = _plan(jobs) if move_congruent else (None,) * len(jobs)
    for job, moved in zip(jobs, plan):
        entry = _condensed(job, layout, cache_dir, profile) if moved is None else moved.of(entries[moved.source],
                                                                                           cache_dir)
        entries.append(entry)
        K, A, centre, Ci = entry
        out[job.part] = ElasticPart(job.part, job.nodes, K, A, tuple(float(v) for v in centre), Ci)
    return out


def moved_copies(layout: Layout) -> dict[str, str]:
    """The elastic parts of `layout` that are moved copies of another (module notes): part -> the part
    whose condensation it takes, moved (:mod:`stagesim.congruence`)."""
    jobs = _condensations(layout)
    return {job.part: jobs[moved.source].part for job, moved in zip(jobs, _plan(jobs)) if moved is not None}


def condensation_contents(layout: Layout) -> dict[str, tuple]:
    """The content of each elastic part's condensation cache key (:func:`condensation_content`), by part
    name: two layouts need the same condensation of a part exactly when these are equal."""
    return {job.part: job.content for job in _condensations(layout)}


def pending_condensations(layout: Layout, cache_dir=None) -> dict[str, tuple]:
    """The elastic parts of `layout` whose condensation neither this process nor the cache in `cache_dir`
    (default :func:`cache_folder`) holds: what building its model would mesh and condense first
    (seconds per part); a part congruent to an earlier one is not among them (it is moved, module
    notes). By part name, the content of each condensation's cache key (:func:`condensation_content`:
    equal contents are one condensation, whichever layout asks)."""
    cache_dir = cache_folder() if cache_dir is None else cache_dir
    jobs = _condensations(layout)
    return {job.part: job.content for job, moved in zip(jobs, _plan(jobs))
            if moved is None and (str(cache_dir), job.content) not in _LOADED
            and not entry_path(cache_dir, CACHE_KIND, cache_key(CACHE_KIND, *job.content)).is_file()}
