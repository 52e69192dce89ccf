"""MJCF model of a stage layout, built with :class:`mujoco.MjSpec`.

The flexures and stacks form a graph between the parts. A spanning tree of it, rooted at the frame,
becomes MuJoCo's kinematic tree: every tree flexure is six joints at its compliance centre (slides along,
then hinges about, the flexure x, y, z axes) with the lumped stiffness of :mod:`stagesim.flexures` and
stiffness-proportional damping. The remaining flexures close kinematic loops (the lever input, the guide
supports). The design's ``simulation.loops`` selects how:

* ``"spring"`` (default): each loop flexure is a ``stagesim.flexure`` element, a compiled 6-DOF
  spring-damper between the two bodies it joins (:mod:`stagesim.elements`), with the flexure's diagonal
  stiffness and damping in its own frame. Flexures in parallel between the same two bodies are lumped
  into one element about their mean centre (exact in the linear model). No constraint, no extra DOF.
* ``"weld"``: the loop is cut by hanging a copy of the body behind the flexure ("ghost", carrying an
  equal share of that body's mass and inertia) from the other side, carrying the flexure's six joints,
  and welding the copy to the body. The weld settings follow ``mujoco-notes.md`` §4 (solref = 2e-6 s,
  1; solimp 0.9999), which keep the loop error far below 0.1 % at a 1 us timestep.

With **elastic parts** (the design's ``simulation.parts``, :mod:`stagesim.elastic`) there is no tree of
flexure joints: every part is one body on six joints without stiffness from the frame (slides along,
hinges about, world x, y, z at its centre of mass; a part a stack drives is on the stack's slide joint
only), and one ``stagesim.flexure`` element, ``mechanism``, with a pair of sites per body (frame to
body, at the body's centre of mass) carries the whole mechanism's stiffness K over the bodies' motions,
the flexures and the parts' condensed compliance together (:mod:`stagesim.condensed`), with damping
beta K.

Body frames have world orientation and sit at their centre of mass, so joint axes are world directions.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import shapely
from shapely.geometry import Polygon

from stagesim import plugins
from stagesim.annotations import MECHANISM_TEXT, AxisInfo, Mechanism, mechanism_json
from stagesim.condensed import MechanismStiffness, mechanism_stiffness
from stagesim.design.memo import Memo
from stagesim.elastic import elastic_parts
from stagesim.elements import ElementSpec, LumpedFlexure, format_matrix, lump
from stagesim.exceptions import AnalysisError, DesignError, ModelError
from stagesim.flexures.stiffness import DOF_NAMES
from stagesim.geometry import MassProperties, combine, mass_properties, solid_mesh
from stagesim.layout import FRAME, Flexure, Layout, Stack
from stagesim.linear import linear_system, relative_motion_map
from stagesim.timestep import TimestepChoice, choose_timestep, step_matrix

__all__ = ["ModelInfo", "build_spec", "build_model", "layout_mechanism", "flexure_deformation_rows",
           "MECHANISM_ELEMENT", "WELD_SOLREF", "WELD_SOLIMP",
           "GHOST_TAG", "WELD_TIMESTEP"]

#: Weld constraint time constant [s] and damping ratio: ~2 timesteps at 1 us (mujoco-notes.md §4).
WELD_SOLREF = (2e-6, 1.0)
#: Constraint impedance d = 0.9999 everywhere: (1 - d) leaks into static accuracy (mujoco-notes.md §4).
WELD_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Marks a loop-closing copy of a body: "<part>__loop<k>" (weld formulation).
GHOST_TAG = "__loop"
#: Timestep of the weld formulation when the design sets none [s]: its weld time constant is 2 h.
WELD_TIMESTEP = 1e-6
#: Plugin instance carrying the mechanism's stiffness when parts are elastic.
MECHANISM_ELEMENT = "mechanism"

_COLOURS = {
    "frame": (0.55, 0.57, 0.6, 1.0),
    "platform": (0.82, 0.84, 0.88, 1.0),
    "lever": (0.35, 0.55, 0.85, 1.0),
    "bar": (0.45, 0.7, 0.6, 1.0),
    "flexure": (0.95, 0.6, 0.2, 1.0),
    "stack": (0.25, 0.25, 0.3, 1.0),
}


@dataclass(frozen=True)
class ModelInfo:
    """How the layout maps onto the model: tree, loop cuts and body masses.

    Attributes
    ----------
    tree_edges : tuple of str
        Flexure and stack names that form the kinematic tree.
    loop_edges : tuple of str
        Flexures that close loops (their joints sit on ghost bodies).
        In the spring formulation they are `elements`.
    ghosts : dict
        Ghost body name -> part it belongs to (weld formulation; empty otherwise).
    part_mass : dict
        Part name -> total mass [kg] (including half of each attached flexure).
    loops : str
        ``"spring"`` or ``"weld"``.
    elements : tuple of LumpedFlexure
        The loop-closing spring elements (spring formulation), each one plugin instance named
        ``"+".join(element.names)``.
    timestep : TimestepChoice or None
        How the timestep was chosen (None when the design sets it or before compilation).
    elastic : tuple of str
        The elastic parts (empty with rigid parts).
    stiffness : MechanismStiffness or None
        With elastic parts: the mechanism's stiffness carried by the element :data:`MECHANISM_ELEMENT`
        (then there are no tree or loop edges).
    """

    tree_edges: tuple[str, ...]
    loop_edges: tuple[str, ...]
    ghosts: dict
    part_mass: dict
    loops: str = "weld"
    elements: tuple = ()
    timestep: TimestepChoice | None = None
    elastic: tuple = ()
    stiffness: MechanismStiffness | None = None


def _edges(layout: Layout):
    """(name, parent, child, kind) of stacks first, then flexures, in layout order."""
    out = [(s.name, FRAME, s.tip, "stack") for s in layout.stacks]
    out += [(f.name, f.parent, f.child, "flexure") for f in layout.flexures]
    return out


def _spanning_tree(layout: Layout):
    """Split the connections into a kinematic tree rooted at the frame and loop-closing edges."""
    in_tree = {FRAME}
    tree, loops = [], []
    pending = _edges(layout)
    while pending:
        deferred = []
        progressed = False
        for edge in pending:
            _, a, b, _ = edge
            if a in in_tree and b in in_tree:
                loops.append(edge)
            elif a in in_tree or b in in_tree:
                tree.append(edge)
                in_tree.add(b if a in in_tree else a)
                progressed = True
            else:
                deferred.append(edge)
        if deferred and not progressed:
            names = ", ".join(e[0] for e in deferred)
            raise ModelError(f"connections not attached to the frame: {names}")
        pending = deferred
    missing = {p.name for p in layout.parts} - in_tree
    if missing:
        raise ModelError(f"parts not connected to the frame: {', '.join(sorted(missing))}")
    for name, a, b, kind in loops:
        if kind == "stack":
            stack = layout.stack(name)
            raise DesignError(f"{stack.key}.tip", f"stack {name!r} pushes part {stack.tip!r}, which another stack "
                                                  "already drives (a stack is a slide joint of its part); give "
                                                  "each stack its own pad part joined by a hinge")
    return tree, loops


def _scaled_to(solids, mass: float) -> MassProperties:
    """The mass properties of `solids`' form carrying `mass` [kg]."""
    geo = mass_properties(solids, 1.0)
    return MassProperties(mass, geo.com, geo.inertia * mass / geo.mass)


def _part_mass(layout: Layout) -> dict[str, MassProperties]:
    """Mass properties of each part: its material (or explicit mass), the lumped masses it carries, and
    half of the material of each flexure attached to it.

    Each part's pieces are first written as a hashable recipe (:func:`_piece`) and combined once per
    recipe (:func:`_combined`, memoised): a design sweep's variant changes a few flexures, and only the
    parts they join are combined again. The arrays returned are shared and read-only.
    """
    rho = float(layout.design.material.resolve().density)
    recipes: dict[str, list[tuple]] = {p.name: [] for p in layout.parts}
    for part in layout.parts:
        if part.mass is not None:
            if part.mass > 0.0:
                recipes[part.name].append(("scaled", tuple(part.solids), float(part.mass)))
        elif part.solids:
            recipes[part.name].append(("material", tuple(part.solids), float(part.density or rho)))
        for solid, mass in part.lumped:
            recipes[part.name].append(("scaled", (solid,), float(mass)))
    at_ends = layout.design.simulation.flexure_mass == "ends"
    ends = _flexure_ends(layout) if at_ends else {}
    for flex in layout.flexures:
        for side in (flex.parent, flex.child):
            if side != FRAME:
                if at_ends:
                    end = tuple(float(v) for v in ends[flex.name][side])
                    recipes[side].append(("half_at_end", tuple(flex.solids), rho, tuple(flex.axes[0]), end))
                else:
                    recipes[side].append(("half", tuple(flex.solids), rho))
    return {name: _combined(tuple(items)) for name, items in recipes.items()}


def _piece(kind: str, solids: tuple, value: float, *where) -> MassProperties:
    """One piece of a part's mass from its recipe entry: ``("material", solids, density)``, ``("scaled",
    solids, mass)`` (the solids' form carrying that mass), ``("half", solids, density)`` (half of a
    flexure's material) or ``("half_at_end", solids, density, x axis, end point)`` (that half collapsed to
    the flexure's end, :func:`_collapsed_to`)."""
    if kind == "material":
        return mass_properties(solids, value)
    if kind == "scaled":
        return _scaled_to(solids, value)
    half = mass_properties(solids, value).scaled(0.5)
    if kind == "half":
        return half
    axis, end = where
    return _collapsed_to(half, axis, end)


@functools.lru_cache(maxsize=4096)
def _combined(recipe: tuple) -> MassProperties:
    """The part's mass properties from its pieces' recipe (:func:`_part_mass`), read-only."""
    props = combine([_piece(*item) for item in recipe])
    props.com.flags.writeable = False
    props.inertia.flags.writeable = False
    return props


def _flexure_ends(layout: Layout) -> dict[str, dict[str, np.ndarray]]:
    """The end of each flexure on each of its two sides, by flexure name: centre -/+ span/2 along its x
    axis, assigned to the side whose outline is nearer (the frame's shapes for the frame) [m].

    Memoised on what it depends on (each flexure's frame and span and the shapes of its two sides); the
    arrays are shared and read-only.
    """
    solids = {FRAME: tuple(layout.frame_solids), **{p.name: tuple(p.solids) for p in layout.parts}}
    key = tuple((f.name, f.parent, f.child, tuple(f.centre), tuple(f.axes[0]), float(f.span),
                 solids[f.parent], solids[f.child]) for f in layout.flexures)
    return {name: dict(sides) for name, sides in _ends_of(key).items()}


@functools.lru_cache(maxsize=256)
def _ends_of(flexures: tuple) -> dict[str, dict[str, np.ndarray]]:
    """:func:`_flexure_ends` of flexures given as (name, parent, child, centre, x axis, span, parent's
    solids, child's solids); the point-to-outline distances of all of them in one vectorised shapely call."""
    polygons, points, owner = [], [], []  # one (outline, end point) pair per row; owner: (flexure, side, end)
    candidates = []
    for i, (_, _, _, centre, axis, span, parent_solids, child_solids) in enumerate(flexures):
        x = np.asarray(axis, dtype=float)
        c = np.asarray(centre, dtype=float)
        a, b = c - 0.5 * span * x, c + 0.5 * span * x
        a.flags.writeable = False
        b.flags.writeable = False
        candidates.append((a, b))
        for s, side_solids in enumerate((parent_solids, child_solids)):
            for e, p in enumerate((a, b)):
                for solid in side_solids:
                    polygons.append(_outline_polygon(solid.outline))
                    points.append((float(p[0]), float(p[1])))
                    owner.append((i, s, e))
    dist = np.full((len(flexures), 2, 2), math.inf)
    if points:
        values = shapely.distance(np.array(polygons, dtype=object), shapely.points(np.array(points)))
        for (i, s, e), d in zip(owner, values):
            dist[i, s, e] = min(dist[i, s, e], float(d))
    out = {}
    for i, (name, parent, child, *_) in enumerate(flexures):
        a, b = candidates[i]
        direct = dist[i, 0, 0] + dist[i, 1, 1]
        swapped = dist[i, 0, 1] + dist[i, 1, 0]
        out[name] = {parent: a, child: b} if direct <= swapped else {parent: b, child: a}
    return out


@functools.lru_cache(maxsize=4096)
def _outline_polygon(outline: tuple) -> Polygon:
    # Shapely polygons are immutable: every flexure end of a part, and a sweep's variants, which repeat
    # most parts, share one per outline (building them was a third of a model build with elastic parts).
    return shapely.polygons(np.array(outline, dtype=float))  # as Polygon(outline), in half the time


def _collapsed_to(half: MassProperties, axis, end) -> MassProperties:
    """A flexure half's mass moved to its end `end` and collapsed along the flexure's length (`axis`,
    its x axis in world coordinates).

    The lumped-mass placement of a beam element: each node carries half the mass. The half keeps its
    spread across the thickness and the depth (second moments S' = P S P, P = 1 - x x^T, x the flexure
    axis), so a deep flexure's share of the out-of-plane inertia stays; its spread along its length,
    which a mass at the node does not have, is removed. I = tr(S) 1 - S.
    """
    x = np.asarray(axis, dtype=float)
    S = 0.5 * np.trace(half.inertia) * np.eye(3) - half.inertia
    P = np.eye(3) - np.outer(x, x)
    S = P @ S @ P
    # the end face lies at the end along x, the half's centroid across the flexure is kept
    com = np.asarray(half.com, dtype=float)
    com = com + x * float(x @ (np.asarray(end, dtype=float) - com))
    return MassProperties(half.mass, com, np.trace(S) * np.eye(3) - S)


def _add_mesh_geoms(spec: mujoco.MjSpec, body, solids, origin, prefix: str, colour: str, group: int = 2):
    for k, solid in enumerate(solids):
        mesh = solid_mesh(solid)
        name = f"{prefix}_mesh{k}"
        spec.add_mesh(
            name=name,
            uservert=(mesh.vertices - origin).ravel().tolist(),
            userface=mesh.faces.ravel().tolist(),
        )
        body.add_geom(
            name=f"{prefix}_geom{k}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
            contype=0, conaffinity=0, group=group, rgba=_COLOURS[colour],
        )


def _colour_of(part) -> str:
    return "platform" if part.role == "platform" else "bar"


def _add_flexure_joints(body, flex: Flexure, origin: np.ndarray, beta: float, reverse: bool = False):
    # Python floats once per flexure, not per joint (the same doubles: the spec copies them).
    k = flex.stiffness.as_array().tolist()
    axes = np.array(flex.axes)
    if reverse:
        axes = -axes  # the same springs seen from the other side
    axes = axes.tolist()
    pos = (np.array(flex.centre) - origin).tolist()
    for i, dof in enumerate(DOF_NAMES):
        jtype = mujoco.mjtJoint.mjJNT_SLIDE if i < 3 else mujoco.mjtJoint.mjJNT_HINGE
        body.add_joint(
            name=f"{flex.name}_{dof}", type=jtype, pos=pos, axis=axes[i % 3],
            stiffness=[k[i], 0.0, 0.0], damping=[beta * k[i], 0.0, 0.0],
        )


def _add_stack_joint(body, stack: Stack, origin: np.ndarray, beta: float):
    body.add_joint(
        name=f"{stack.name}_extension", type=mujoco.mjtJoint.mjJNT_SLIDE,
        pos=(np.array(stack.anchor) - origin).tolist(), axis=list(stack.direction),
        stiffness=[stack.stiffness, 0.0, 0.0], damping=[beta * stack.stiffness, 0.0, 0.0],
    )


def _element_spec(flex: Flexure, beta: float) -> ElementSpec:
    k = np.diag(flex.stiffness.as_array())
    return ElementSpec(centre=tuple(flex.centre), axes=tuple(map(tuple, flex.axes)), stiffness=k, damping=beta * k)


def _loop_elements(loops, flex_by_name: dict, beta: float) -> list[tuple[str, str, LumpedFlexure]]:
    """(body 1, body 2, element) per pair of bodies joined by loop flexures, in layout order.

    Body 1 is the first flexure's parent, so a single flexure keeps its own frame and direction.
    """
    groups: dict[frozenset, list[Flexure]] = {}
    for name, a, b, _ in loops:
        groups.setdefault(frozenset((a, b)), []).append(flex_by_name[name])
    out = []
    for members in groups.values():
        first = members[0]
        # exact bytes, so that -0.0 and 0.0 (equal as floats) stay apart
        key = tuple((f.name, np.asarray(f.centre, dtype=float).tobytes(), np.asarray(f.axes, dtype=float).tobytes(),
                     np.asarray(f.stiffness.as_array(), dtype=float).tobytes()) for f in members)
        out.append((first.parent, first.child, _lumped(key, float(beta), tuple(members))))
    return out


def _lumped(key: tuple, beta: float, members: tuple) -> LumpedFlexure:
    """:func:`stagesim.elements.lump` of `members`, memoised on what it reads (`key`: each member's name,
    centre, axes and stiffness; `beta`), read-only: a sweep's variants repeat most loop elements."""
    return _LUMPED.get((key, beta), _lump_read_only, beta, members)


def _lump_read_only(beta: float, members: tuple) -> LumpedFlexure:
    element = lump([f.name for f in members], [_element_spec(f, beta) for f in members])
    element.stiffness.flags.writeable = False
    element.damping.flags.writeable = False
    return element


#: The loop elements built lately (:func:`_lumped`).
_LUMPED = Memo(1024)


def _frame_quat(axes) -> list[float]:
    """Quaternion of the frame whose x, y, z axes (rows of `axes`) are given in world coordinates."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.asarray(axes, dtype=float).T.ravel())
    return quat.tolist()


def _add_free_joints(body, name: str):
    """Six joints without stiffness at the body's origin: slides along, hinges about, world x, y, z."""
    for i, dof in enumerate(DOF_NAMES):
        body.add_joint(name=f"{name}_{dof}", type=mujoco.mjtJoint.mjJNT_SLIDE if i < 3 else mujoco.mjtJoint.mjJNT_HINGE,
                       pos=[0.0, 0.0, 0.0], axis=[1.0 if k == i % 3 else 0.0 for k in range(3)])


def build_spec(layout: Layout, visual: bool = True, elastic: dict | None = None,
               cache_dir=None, condensed: bool | None = None) -> tuple[mujoco.MjSpec, ModelInfo]:
    """MjSpec of the stage and the mapping from layout to model.

    Parameters
    ----------
    layout : Layout
        From :func:`stagesim.layout.build_layout`.
    visual : bool
        Add the mesh geoms of every solid (default). Without them the model is the same mechanism with
        the same bodies, joints, inertias, sites and sensors (the inertials are explicit and the meshes
        never collide), so statics and modes are identical; it is what design sweeps evaluate, because
        meshing the solids is most of the build time.
    elastic : dict, optional
        The elastic parts (:func:`stagesim.elastic.elastic_parts`); computed, or read from the cache,
        when not given.
    cache_dir : path, optional
        Cache of condensed parts (default :func:`stagesim.elastic.cache_folder`).
    condensed : bool, optional
        One body per part and one mechanism element (module notes); default: when there are elastic
        parts. With rigid parts it is the same linear model as the tree of joint springs.

    Returns
    -------
    spec : mujoco.MjSpec
        Its timestep is the design's, or a placeholder until :func:`build_model` chooses one.
    info : ModelInfo
    """
    design = layout.design
    beta = design.damping.beta
    loop_mode = design.simulation.loops
    spec = mujoco.MjSpec()
    spec.modelname = design.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    fixed_step = design.simulation.timestep
    spec.option.timestep = fixed_step if fixed_step is not None else WELD_TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.gravity = [0.0, 0.0, -9.81] if design.simulation.gravity else [0.0, 0.0, 0.0]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)

    tree, loops = _spanning_tree(layout)
    masses = _part_mass(layout)
    if elastic is None:
        elastic = elastic_parts(layout, cache_dir)
    if elastic and loop_mode == "weld":
        raise DesignError("simulation.loops", f"\"weld\" needs rigid parts (parts {', '.join(elastic)} are elastic); "
                                              "set simulation.parts = \"rigid\" or use loops = \"spring\"")
    if condensed is None:
        condensed = bool(elastic)
    if condensed and loop_mode == "weld":
        raise DesignError("simulation.loops", "\"weld\" has no meaning in the condensed formulation")
    if condensed:
        # One body per part on the frame (module notes); the stacks' slide joints stay.
        tree = [e for e in tree if e[3] == "stack"]
        driven = {e[2] for e in tree}
        tree += [(f"{p.name}_free", FRAME, p.name, "free") for p in layout.parts if p.name not in driven]
        loops = []
    flex_by_name = {f.name: f for f in layout.flexures}
    stack_by_name = {s.name: s for s in layout.stacks}

    # Weld formulation: share of each part's mass per copy, a part behind k loop cuts being split into
    # k + 1 equal bodies.
    ghost_side = {}
    copies = {p.name: 1 for p in layout.parts}
    if loop_mode == "weld":
        for name, a, b, _ in loops:
            ghost_side[name] = (a, b) if b != FRAME else (b, a)  # (hang from, copy of)
        for _, copy_of in ghost_side.values():
            copies[copy_of] += 1

    bodies = {}
    origins = {FRAME: np.zeros(3)}
    frame_body = spec.worldbody.add_body(name=FRAME, pos=[0.0, 0.0, 0.0])
    bodies[FRAME] = frame_body
    if visual:
        _add_mesh_geoms(spec, frame_body, layout.frame_solids, np.zeros(3), "frame", "frame")
        for stack in layout.stacks:
            _add_mesh_geoms(spec, frame_body, stack.solids, np.zeros(3), stack.name, "stack")

    def add_body(name: str, parent: str, mp: MassProperties, share: float):
        origin = mp.com
        body = bodies[parent].add_body(name=name, pos=(origin - origins[parent]).tolist())
        body.explicitinertial = True
        body.mass = mp.mass * share
        body.ipos = [0.0, 0.0, 0.0]
        inertia = mp.inertia * share
        body.fullinertia = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        bodies[name] = body
        origins[name] = origin
        return body, origin

    for name, a, b, kind in tree:
        parent, child = (a, b) if a in bodies else (b, a)
        body, origin = add_body(child, parent, masses[child], 1.0 / copies[child])
        if visual:
            part = layout.part(child)
            _add_mesh_geoms(spec, body, part.solids + tuple(s for s, _ in part.lumped), origin, child,
                            _colour_of(part))
        if kind == "stack":
            _add_stack_joint(body, stack_by_name[name], origin, beta)
        elif kind == "free":
            _add_free_joints(body, child)
        else:
            flex = flex_by_name[name]
            _add_flexure_joints(body, flex, origin, beta, reverse=(child == flex.parent))

    ghosts = {}
    elements: list[LumpedFlexure] = []
    if loop_mode == "weld":
        counter = {p.name: 0 for p in layout.parts}
        for name, a, b, kind in loops:
            hang_from, copy_of = ghost_side[name]
            counter[copy_of] += 1
            ghost = f"{copy_of}{GHOST_TAG}{counter[copy_of]}"
            body, origin = add_body(ghost, hang_from, masses[copy_of], 1.0 / copies[copy_of])
            ghosts[ghost] = copy_of
            flex = flex_by_name[name]
            _add_flexure_joints(body, flex, origin, beta, reverse=(copy_of == flex.parent))
            eq = spec.add_equality(
                name=f"{name}_loop", type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY,
                name1=copy_of, name2=ghost,
            )
            data = np.zeros(12)
            data[10] = 1.0  # torquescale; relpose all zero -> the relative pose at qpos0 (identity here)
            eq.data = data.tolist()
            eq.solref = list(WELD_SOLREF)
            eq.solimp = list(WELD_SOLIMP)
    elif loops:
        # Two sites that coincide at qpos0 carry the element frame: site 1 on body 1, site 2 on a
        # massless, jointless child body of body 2 ("<element>_element", rigidly part of body 2) that
        # also references the plugin instance. MuJoCo computes every passive plugin instance, referenced
        # or not, but MjSpec.copy() keeps only instances that a body, geom, mesh, actuator or sensor
        # references (user_model.cc, CopyPlugin), and a body references at most one instance.
        spec.activate_plugin(plugins.FLEXURE_PLUGIN_NAME)
        for body1, body2, element in _loop_elements(loops, flex_by_name, beta):
            instance = "+".join(element.names)
            quat = _frame_quat(element.axes)
            p = spec.add_plugin(name=instance, plugin_name=plugins.FLEXURE_PLUGIN_NAME, active=True)
            site1, site2 = f"{instance}_site1", f"{instance}_site2"
            bodies[body1].add_site(name=site1, pos=(np.array(element.centre) - origins[body1]).tolist(),
                                   quat=quat, size=[2e-4, 2e-4, 2e-4], group=4)
            anchor = bodies[body2].add_body(name=f"{instance}_element",
                                            pos=(np.array(element.centre) - origins[body2]).tolist(), quat=quat)
            anchor.plugin = p
            anchor.add_site(name=site2, size=[2e-4, 2e-4, 2e-4], group=4)
            p.config = {"site1": site1, "site2": site2,
                        "stiffness": format_matrix(element.stiffness), "damping": format_matrix(element.damping)}
            elements.append(element)
    stiffness = None
    if condensed:
        # The mechanism's stiffness on every body's motion relative to the frame at its centre of mass:
        # one pair of world-aligned sites per body (frame, body), one element.
        stiffness = mechanism_stiffness(layout, elastic, {b: origins[b] for b in masses})
        spec.activate_plugin(plugins.FLEXURE_PLUGIN_NAME)
        p = spec.add_plugin(name=MECHANISM_ELEMENT, plugin_name=plugins.FLEXURE_PLUGIN_NAME, active=True)
        firsts, seconds = [], []
        for body, origin in zip(stiffness.bodies, stiffness.origins):
            first, second = f"{body}_ref", f"{body}_origin"
            bodies[FRAME].add_site(name=first, pos=origin.tolist(), size=[2e-4, 2e-4, 2e-4], group=4)
            bodies[body].add_site(name=second, pos=[0.0, 0.0, 0.0], size=[2e-4, 2e-4, 2e-4], group=4)
            firsts.append(first)
            seconds.append(second)
        anchor = bodies[FRAME].add_body(name=f"{MECHANISM_ELEMENT}_element", pos=[0.0, 0.0, 0.0])
        anchor.plugin = p
        p.config = {"site1": " ".join(firsts), "site2": " ".join(seconds), "stiffness": format_matrix(stiffness.K),
                    "damping_beta": repr(float(beta))}

    # Flexure material as visual geoms on the parent side, and a marker site at its centre (visual models
    # only: no analysis reads them).
    if visual:
        for flex in layout.flexures:
            side = flex.parent if flex.parent in bodies else FRAME
            _add_mesh_geoms(spec, bodies[side], flex.solids, origins[side], flex.name, "flexure")
            bodies[side].add_site(name=f"{flex.name}_centre", pos=(np.array(flex.centre) - origins[side]).tolist(),
                                  size=[2e-4, 2e-4, 2e-4], group=3)

    # A capacitive sensor measures the target's displacement along its axis relative to its probe, which
    # is fixed to the frame: the probe is a frame site at the target's rest position with its x axis along
    # the sensing direction, so component 0 of `<sensor>_pos` is the measured displacement [m].
    for sensor in layout.sensors:
        pos = np.array(sensor.point) - origins[sensor.part]
        bodies[sensor.part].add_site(name=sensor.name, pos=pos.tolist(), size=[5e-4, 5e-4, 5e-4], group=3)
        half = 0.5 * np.arctan2(sensor.direction[1], sensor.direction[0])
        bodies[FRAME].add_site(name=f"{sensor.name}_probe", pos=(np.array(sensor.point) - origins[FRAME]).tolist(),
                               quat=[float(np.cos(half)), 0.0, 0.0, float(np.sin(half))],
                               size=[5e-4, 5e-4, 5e-4], group=3)
        spec.add_sensor(name=f"{sensor.name}_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                        objtype=mujoco.mjtObj.mjOBJ_SITE, objname=sensor.name,
                        reftype=mujoco.mjtObj.mjOBJ_SITE, refname=f"{sensor.name}_probe")

    for stack in layout.stacks:
        joint = f"{stack.name}_extension"
        lo, hi = stack.voltage_range
        spec.add_actuator(
            name=stack.name, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
            gear=[stack.force_per_volt, 0, 0, 0, 0, 0], ctrllimited=True, ctrlrange=[lo, hi],
        )
        spec.add_sensor(name=f"{stack.name}_extension", type=mujoco.mjtSensor.mjSENS_JOINTPOS,
                        objtype=mujoco.mjtObj.mjOBJ_JOINT, objname=joint)
        spec.add_sensor(name=f"{stack.name}_force", type=mujoco.mjtSensor.mjSENS_ACTUATORFRC,
                        objtype=mujoco.mjtObj.mjOBJ_ACTUATOR, objname=stack.name)

    # The electrical gains around the mechanism, so that the MJCF file alone defines the plant r -> y
    # (stagesim.plant.plant_gains reads them back), and the axes and part roles (stagesim.annotations).
    design = layout.design
    spec.add_numeric(name="stagesim_amplifier_gain", data=[design.charge_amplifier.voltage_gain])
    spec.add_numeric(name="stagesim_sensor_gain", data=[design.sensor.gain])
    spec.add_text(name=MECHANISM_TEXT, data=mechanism_json(layout_mechanism(layout, ghosts)))

    info = ModelInfo(
        tree_edges=tuple(e[0] for e in tree), loop_edges=tuple(e[0] for e in loops), ghosts=ghosts,
        part_mass={k: v.mass for k, v in masses.items()}, loops=loop_mode, elements=tuple(elements),
        elastic=tuple(elastic), stiffness=stiffness,
    )
    return spec, info


def layout_mechanism(layout: Layout, ghosts: dict | None = None) -> Mechanism:
    """Axes (actuator, joint, sensor of each), part roles and ghost bodies of a layout, as the builder
    names them."""
    axes = []
    for axis in layout.axes:
        stack, sensor = layout.stack(axis.stack), layout.sensor(axis.sensor)
        axes.append(AxisInfo(name=axis.name, actuator=stack.name, joint=f"{stack.name}_extension",
                             sensor=f"{sensor.name}_pos", site=sensor.name,
                             direction=tuple(float(v) for v in sensor.axis_direction), stack=stack.name))
    roles = {FRAME: "frame", **{p.name: p.role for p in layout.parts}}
    return Mechanism(tuple(axes), roles, dict(ghosts or {}))


def flexure_deformation_rows(model: mujoco.MjModel, info: ModelInfo, layout: Layout,
                             data: mujoco.MjData | None = None) -> dict[str, np.ndarray]:
    """(6, nv) map from joint displacement to each flexure's deformation in its own frame, by name.

    The motion of the flexure's child side relative to its parent side at its centre: from the two
    parts' motions (:func:`stagesim.linear.relative_motion_map`), whichever formulation carries the
    flexure; with elastic parts, from the bodies' motions through the condensed node motions
    (:class:`stagesim.condensed.MechanismStiffness`). `data`, if given, holds the kinematics at qpos0
    (e.g. :attr:`stagesim.linear.LinearSystem.reference`; made here otherwise).
    """
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
    ms = info.stiffness
    if ms is None:
        return {flex.name: relative_motion_map(model, data, flex.parent, flex.child, flex.centre, flex.axes)
                for flex in layout.flexures}
    J = np.zeros((6 * len(ms.bodies), model.nv))
    for i, (body, origin) in enumerate(zip(ms.bodies, ms.origins)):
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jacp, jacr, origin, model.body(body).id)
        J[6 * i:6 * i + 3], J[6 * i + 3:6 * i + 6] = jacp, jacr
    out = {}
    for flex in layout.flexures:
        F = np.asarray(flex.axes, dtype=float)
        D = ms.deformation[flex.name] @ J
        out[flex.name] = np.vstack([F @ D[:3], F @ D[3:]])
    return out


def _compile(spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as err:  # mujoco raises ValueError with its compiler message
        reason = plugins.last_error("flexure")
        detail = f" ({reason})" if reason and "plugin" in str(err) else ""
        raise ModelError(f"MuJoCo could not compile the stage model: {err}{detail}") from err


def build_model(layout: Layout, visual: bool = True, choose_step: bool = True, elastic: dict | None = None,
                cache_dir=None, condensed: bool | None = None) -> tuple[mujoco.MjModel, ModelInfo, mujoco.MjSpec]:
    """Compiled model, mapping and the spec it came from; :class:`ModelError` if MuJoCo refuses it.

    `visual` as in :func:`build_spec`. Without a timestep in the design, the spring formulation gets
    the one :func:`stagesim.timestep.choose_timestep` picks for the compiled model (recorded in
    ``info.timestep``, written into both the model and the spec); the weld formulation gets
    :data:`WELD_TIMESTEP`. ``choose_step=False`` skips that choice (the model keeps the placeholder
    :data:`WELD_TIMESTEP`): for analyses that never step the model (statics, modes, design sweeps).
    """
    spec, info = build_spec(layout, visual, elastic, cache_dir, condensed)
    model = _compile(spec)
    simulation = layout.design.simulation
    if choose_step and simulation.timestep is None and info.loops == "spring":
        try:
            choice = choose_timestep(linear_system(model), sample_rate_hz=simulation.sample_rate_hz)
        except AnalysisError as err:
            damping = layout.design.damping
            raise DesignError("damping.loss_factor", f"{damping.loss_factor!r} (dimensionless) is too much damping for the "
                                                     f"spring elements, whose damping is explicit ({err}); lower "
                                                     "it, set simulation.timestep, or use simulation.loops = "
                                                     "\"weld\"") from err
        spec.option.timestep = choice.timestep
        model.opt.timestep = choice.timestep
        info = dataclasses.replace(info, timestep=choice)
    elif choose_step and simulation.timestep is not None and info.loops == "spring":
        rho = float(np.max(np.abs(np.linalg.eigvals(step_matrix(linear_system(model), simulation.timestep)))))
        if rho > 1.0 + 1e-9:
            raise DesignError("simulation.timestep", f"{simulation.timestep!r} s is unstable for this stage (the "
                                                     f"Euler step map's spectral radius is {rho:.6g} > 1); leave it "
                                                     "out to have the largest stable one chosen")
    return model, info, spec
