"""MJCF model of a stage layout, built with :class:`mujoco.MjSpec`.

Every flexure becomes six joints at its compliance centre (slides along, then hinges about, the
flexure x, y, z axes) with the lumped stiffness of :mod:`stagesim.flexures` and stiffness-proportional
damping. The mechanism has closed kinematic loops (lever input, the second drive pair, the guide
supports): a loop is cut at one flexure by hanging a copy of the body behind it ("ghost", carrying an
equal share of that body's mass and inertia) from the other side, and welding the copy to the body. The
weld settings follow ``mujoco-notes.md`` §4 (solref = 2e-6 s, 1; solimp 0.9999), which keep the loop
error far below 0.1 % (measured by :func:`stagesim.simulate.random_force_run`).

Body frames have world orientation and sit at their centre of mass, so joint axes are world directions.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stagesim.exceptions import ModelError
from stagesim.flexures.stiffness import DOF_NAMES
from stagesim.geometry import MassProperties, combine, mass_properties, solid_mesh
from stagesim.layout import FRAME, Flexure, Layout, Stack

__all__ = ["ModelInfo", "build_spec", "build_model", "WELD_SOLREF", "WELD_SOLIMP", "GHOST_TAG"]

#: Weld constraint time constant [s] and damping ratio: ~2 timesteps at 1 us (mujoco-notes.md §4).
WELD_SOLREF = (2e-6, 1.0)
#: Constraint impedance d = 0.9999 everywhere: (1 - d) leaks into static accuracy (mujoco-notes.md §4).
WELD_SOLIMP = (0.9999, 0.9999, 0.001, 0.5, 2.0)
#: Marks a loop-closing copy of a body: "<part>__loop<k>".
GHOST_TAG = "__loop"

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
    ghosts : dict
        Ghost body name -> part it belongs to.
    part_mass : dict
        Part name -> total mass [kg] (including half of each attached flexure).
    """

    tree_edges: tuple[str, ...]
    loop_edges: tuple[str, ...]
    ghosts: dict
    part_mass: dict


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
    return tree, loops


def _part_mass(layout: Layout) -> dict[str, MassProperties]:
    """Mass properties of each part, with half of the material of each flexure attached to it."""
    rho = layout.design.material.resolve().density
    pieces: dict[str, list[MassProperties]] = {p.name: [] for p in layout.parts}
    for part in layout.parts:
        if part.mass is not None:
            geo = mass_properties(part.solids, 1.0)
            pieces[part.name].append(MassProperties(part.mass, geo.com, geo.inertia * part.mass / geo.mass))
        else:
            pieces[part.name].append(mass_properties(part.solids, rho))
    for flex in layout.flexures:
        half = mass_properties(flex.solids, rho).scaled(0.5)
        for side in (flex.parent, flex.child):
            if side != FRAME:
                pieces[side].append(half)
    return {name: combine(items) for name, items in pieces.items()}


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


def _colour_of(part_name: str) -> str:
    if part_name == "platform":
        return "platform"
    if part_name.endswith("_lever"):
        return "lever"
    if part_name.endswith("_stack"):
        return "stack"
    return "bar"


def _add_flexure_joints(body, flex: Flexure, origin: np.ndarray, beta: float, reverse: bool = False):
    k = flex.stiffness.as_array()
    axes = np.array(flex.axes)
    if reverse:
        axes = -axes  # the same springs seen from the other side
    pos = np.array(flex.centre) - origin
    for i, dof in enumerate(DOF_NAMES):
        jtype = mujoco.mjtJoint.mjJNT_SLIDE if i < 3 else mujoco.mjtJoint.mjJNT_HINGE
        body.add_joint(
            name=f"{flex.name}_{dof}", type=jtype, pos=pos.tolist(), axis=axes[i % 3].tolist(),
            stiffness=[float(k[i]), 0.0, 0.0], damping=[float(beta * k[i]), 0.0, 0.0],
        )


def _add_stack_joint(body, stack: Stack, origin: np.ndarray, beta: float):
    body.add_joint(
        name=f"{stack.name}_extension", type=mujoco.mjtJoint.mjJNT_SLIDE,
        pos=(np.array(stack.anchor) - origin).tolist(), axis=list(stack.direction),
        stiffness=[stack.stiffness, 0.0, 0.0], damping=[beta * stack.stiffness, 0.0, 0.0],
    )


def build_spec(layout: Layout, visual: bool = True) -> tuple[mujoco.MjSpec, ModelInfo]:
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

    Returns
    -------
    spec : mujoco.MjSpec
    info : ModelInfo
    """
    design = layout.design
    beta = design.damping.beta
    spec = mujoco.MjSpec()
    spec.modelname = design.name
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = design.simulation.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.gravity = [0.0, 0.0, -9.81] if design.simulation.gravity else [0.0, 0.0, 0.0]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONTACT)

    tree, loops = _spanning_tree(layout)
    masses = _part_mass(layout)
    flex_by_name = {f.name: f for f in layout.flexures}
    stack_by_name = {s.name: s for s in layout.stacks}

    # Share of each part's mass per copy: a part behind k loop cuts is split into k + 1 equal bodies.
    ghost_side = {}
    for name, a, b, _ in loops:
        ghost_side[name] = (a, b) if b != FRAME else (b, a)  # (hang from, copy of)
    copies = {p.name: 1 for p in layout.parts}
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
            _add_mesh_geoms(spec, body, layout.part(child).solids, origin, child, _colour_of(child))
        if kind == "stack":
            _add_stack_joint(body, stack_by_name[name], origin, beta)
        else:
            flex = flex_by_name[name]
            _add_flexure_joints(body, flex, origin, beta, reverse=(child == flex.parent))

    ghosts = {}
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

    # Flexure material as visual geoms on the parent side.
    for flex in layout.flexures:
        side = flex.parent if flex.parent in bodies else FRAME
        if visual:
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
    # (stagesim.plant.plant_gains reads them back).
    design = layout.design
    spec.add_numeric(name="stagesim_amplifier_gain", data=[design.charge_amplifier.voltage_gain])
    spec.add_numeric(name="stagesim_sensor_gain", data=[design.sensor.gain])

    info = ModelInfo(
        tree_edges=tuple(e[0] for e in tree), loop_edges=tuple(e[0] for e in loops), ghosts=ghosts,
        part_mass={k: v.mass for k, v in masses.items()},
    )
    return spec, info


def build_model(layout: Layout, visual: bool = True) -> tuple[mujoco.MjModel, ModelInfo, mujoco.MjSpec]:
    """Compiled model, mapping and the spec it came from; :class:`ModelError` if MuJoCo refuses it.

    `visual` as in :func:`build_spec`.
    """
    spec, info = build_spec(layout, visual)
    try:
        model = spec.compile()
    except Exception as err:  # mujoco raises ValueError with its compiler message
        raise ModelError(f"MuJoCo could not compile the stage model: {err}") from err
    return model, info, spec
