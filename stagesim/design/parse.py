"""Reading a design file: TOML -> parameters -> templates -> the evaluated mechanism graph, checked.

The format is documented in docs/model.md. Parsing is strict: every key is known, every reference
resolves, every dimension is physical; each failure is a :class:`~stagesim.exceptions.DesignError`
naming the dotted key (``flexures.x_pivot.thickness``, ``templates.axis.flexures.pivot@x_.parent``),
the value and its unit. Checks that need the placed geometry or the model (overlaps, a part not
connected to the frame, a stack tip off its part, a zero-stiffness mode) are made when the stage is
built (:mod:`stagesim.layout`, :mod:`stagesim.stage`).

The stage-wide tables, the frame and each placed item are parsed by pure functions of their table, the
parameter values its expressions refer to and a few design-wide values. Those steps are memoised on an
exact key of exactly these inputs, successes only (:func:`_placed`, :mod:`stagesim.design.memo`): a design
sweep re-parses only what its variants change, and gets the results and errors a fresh parse gives.
"""

from __future__ import annotations

import copy
import functools
import math
import tomllib
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

from stagesim.design.components import (
    DRIVE_MODES, FLEXURE_MASS_MODELS, LOOP_FORMULATIONS, PART_INERTIA_MODELS, PART_MESH_REFINEMENT_MAX, PART_MODELS,
    CapacitiveSensor, ChargeAmplifier, DampingSpec, MaterialSpec, PiezoStack, SimulationSpec,
)
from stagesim.design.expressions import referenced_names, resolve_parameters
from stagesim.design.mechanism import (
    FLEXURE_KINDS, FRAME, AxisDecl, FlexureSpec, MechanismSpec, PartSpec, SensorSpec, Shape, StackSpec,
)
from stagesim.design.memo import Memo, exact_key
from stagesim.design.schema import TOP_LEVEL_KEYS, StageDesign
from stagesim.design.tables import from_table, number, point
from stagesim.design.templates import Placement, expand
from stagesim.exceptions import DesignError
from stagesim.flexures.beam import LEAF_MODELS
from stagesim.flexures.notch import ROTATION_MODELS
from stagesim.flexures.notch_3d import NOTCH_MODELS

__all__ = ["design_from_dict", "loads_design", "load_design", "MISALIGNMENT_LIMIT", "CIRCLE_POINTS", "MAX_EXTENT"]

#: Largest |misalignment| of a stack or sensor [rad]: a misalignment is small by definition.
MISALIGNMENT_LIMIT = 0.1
#: Points of the polygon that stands for a ``circle`` shape.
CIRCLE_POINTS = 64
#: Largest coordinate or dimension of a stage [m]: a plate stage is centimetres to decimetres across;
#: beyond a metre MuJoCo's float32 meshes and the flexure formulas lose their meaning.
MAX_EXTENT = 1.0
#: Smallest dimension (thickness, radius, length, size) [m]: 0.1 um is far below any machined flexure; below
#: it the lumped formulas divide by numbers that underflow.
MIN_DIMENSION = 1e-7

_PART_KEYS = ("name", "role", "shapes", "mass", "material", "elastic")
_FLEXURE_KEYS = ("name", "kind", "parent", "child", "centre", "direction", "ends", "thickness", "radius", "length",
                 "spacing", "model")
_STACK_KEYS = ("name", "part", "tip", "direction", "misalignment")
_SENSOR_KEYS = ("name", "part", "point", "direction", "misalignment")
_AXIS_KEYS = ("name", "stack", "sensor")
_SHAPE_KINDS = ("rect", "polygon", "circle")
#: The stage-wide tables of a design file (:func:`_stage_tables`).
_STAGE_TABLES = ("material", "piezo", "charge_amplifier", "sensor", "damping", "simulation")


# --------------------------------------------------------------------------------------- helpers


def _check_keys(table: dict, allowed, key: str) -> None:
    if not isinstance(table, dict):
        raise DesignError(key, f"must be a table, got {table!r}")
    for k in table:
        if k not in allowed:
            raise DesignError(f"{key}.{k}", f"unknown key (known keys here: {', '.join(allowed)})")


def _text(table: dict, name: str, key: str, default=None, required: bool = False) -> str | None:
    if name not in table:
        if required:
            raise DesignError(f"{key}.{name}", "missing required key (a name)")
        return default
    value = table[name]
    if not isinstance(value, str) or not value:
        raise DesignError(f"{key}.{name}", f"must be a non-empty string, got {value!r}")
    return value


def _length(value, key: str, scope) -> float:
    """A positive length [m] between MIN_DIMENSION and MAX_EXTENT."""
    v = number(value, key, "m", scope, positive=True)
    if not MIN_DIMENSION <= v <= MAX_EXTENT:
        raise DesignError(key, f"{v!r} m is outside {MIN_DIMENSION:g} .. {MAX_EXTENT:g} m (a flexure stage's dimensions)")
    return v


def _within(values, key: str, unit: str = "m"):
    """`values` unchanged if every one is within +-MAX_EXTENT; DesignError naming `key` otherwise."""
    for v in values:
        if abs(v) > MAX_EXTENT:
            raise DesignError(key, f"{v!r} {unit} is beyond the {MAX_EXTENT:g} m a stage can extend")
    return values


def _unit(v, key: str) -> tuple[float, float]:
    n = math.hypot(v[0], v[1])
    if not n > 0.0:
        raise DesignError(key, f"must be a nonzero direction [dx, dy], got {list(v)!r}")
    return v[0] / n, v[1] / n


def _angle(value, key: str, scope) -> float:
    a = number(value, key, "rad", scope)
    if abs(a) >= MISALIGNMENT_LIMIT:
        raise DesignError(key, f"{a!r} rad is not a small misalignment (|angle| < {MISALIGNMENT_LIMIT} rad)")
    return a


@functools.lru_cache(maxsize=4096)
def _valid_outline(points) -> bool:
    poly = Polygon(points)
    return poly.is_valid and poly.area > 0.0


def _shapes(items, key: str, pl: Placement, plate: tuple[float, float]) -> tuple[Shape, ...]:
    if not isinstance(items, list):
        raise DesignError(key, f"must be a list of shapes ({{rect = ...}}, {{polygon = ...}}, {{circle = ...}}), "
                               f"got {items!r}")
    out = []
    for i, item in enumerate(items):
        k = f"{key}[{i}]"
        if not isinstance(item, dict):
            raise DesignError(k, f"must be a table such as {{rect = {{centre = [x, y], size = [w, h]}}}}, got {item!r}")
        kinds = [s for s in _SHAPE_KINDS if s in item]
        extra = [s for s in item if s not in (*_SHAPE_KINDS, "z")]
        if extra:
            raise DesignError(f"{k}.{extra[0]}", f"unknown key (a shape has one of {', '.join(_SHAPE_KINDS)} and "
                                                 "optionally z)")
        if len(kinds) != 1:
            raise DesignError(k, f"needs exactly one of {', '.join(_SHAPE_KINDS)}, got {kinds or 'none'}")
        kind = kinds[0]
        z = point(item["z"], f"{k}.z", pl.scope) if "z" in item else plate
        if not z[1] > z[0]:
            raise DesignError(f"{k}.z", f"z range {list(z)!r} m must be increasing")
        body = item[kind]
        sk = f"{k}.{kind}"
        if kind == "rect":
            _check_keys(body, ("centre", "size", "angle"), sk)
            c = point(body.get("centre", [0.0, 0.0]), f"{sk}.centre", pl.scope)
            if "size" not in body:
                raise DesignError(f"{sk}.size", "missing required key ([width, height] in m)")
            size = body["size"]
            if not isinstance(size, list) or len(size) != 2:
                raise DesignError(f"{sk}.size", f"must be a list of 2 numbers in m, got {size!r}")
            w, h = (_length(v, f"{sk}.size[{j}]", pl.scope) for j, v in enumerate(size))
            a = number(body.get("angle", 0.0), f"{sk}.angle", "rad", pl.scope)
            ca, sa = math.cos(a), math.sin(a)
            local = [(c[0] + ca * u - sa * v, c[1] + sa * u + ca * v)
                     for u, v in ((-w / 2, -h / 2), (w / 2, -h / 2), (w / 2, h / 2), (-w / 2, h / 2))]
        elif kind == "polygon":
            if not isinstance(body, list) or len(body) < 3:
                raise DesignError(sk, f"must be a list of at least 3 points [x, y], got {body!r}")
            local = [point(p, f"{sk}[{j}]", pl.scope) for j, p in enumerate(body)]
        else:
            _check_keys(body, ("centre", "radius", "points"), sk)
            c = point(body.get("centre", [0.0, 0.0]), f"{sk}.centre", pl.scope)
            r = _length(body["radius"], f"{sk}.radius", pl.scope) if "radius" in body else None
            if r is None:
                raise DesignError(f"{sk}.radius", "missing required key (a value in m)")
            n = body.get("points", CIRCLE_POINTS)
            if isinstance(n, bool) or not isinstance(n, int) or n < 8:
                raise DesignError(f"{sk}.points", f"must be an integer >= 8, got {n!r}")
            t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
            local = [(c[0] + r * math.cos(v), c[1] + r * math.sin(v)) for v in t]
        pts = tuple(pl.transform.point(p) for p in local)
        for p in pts:
            _within(p, sk)
        _within(z, f"{k}.z")
        if kind != "rect" and not _valid_outline(pts):
            raise DesignError(sk, "the outline crosses itself or has no area")
        out.append(Shape(pts, float(z[0]), float(z[1]), kind))
    return tuple(out)


# --------------------------------------------------------------------------------------- items


def _part(pl: Placement, plate, material: MaterialSpec) -> PartSpec:
    t, key = pl.table, pl.key
    _check_keys(t, _PART_KEYS, key)
    name = pl.rename(t["name"])
    if name == FRAME:
        raise DesignError(f"{key}.name", f"{FRAME!r} is the fixed frame; declare its material under [frame]")
    role = _text(t, "role", key, "free")
    if role not in ("platform", "free"):
        raise DesignError(f"{key}.role", f"unknown role {role!r} (-); known: platform, free")
    shapes = _shapes(t.get("shapes", []), f"{key}.shapes", pl, plate)
    mass = number(t["mass"], f"{key}.mass", "kg", pl.scope, positive=False) if "mass" in t else None
    if mass is not None and mass < 0.0:
        raise DesignError(f"{key}.mass", f"must be >= 0 kg, got {mass!r} kg")
    if mass is not None and mass > 0.0 and not shapes:
        raise DesignError(f"{key}.mass", "a lumped mass needs shapes to give its inertia")
    part_material = None
    if "material" in t:
        part_material = from_table(MaterialSpec, t["material"], f"{key}.material", pl.scope, base=material)
        part_material.resolve()
    elastic = t.get("elastic")
    if elastic is not None and not isinstance(elastic, bool):
        raise DesignError(f"{key}.elastic", f"must be true or false, got {elastic!r}")
    return PartSpec(name, role, shapes, mass, part_material, key, elastic)


def _flexure(pl: Placement, default_model: str, default_leaf_model: str) -> FlexureSpec:
    t, key = pl.table, pl.key
    _check_keys(t, _FLEXURE_KEYS, key)
    name = pl.rename(t["name"])
    kind = _text(t, "kind", key, required=True)
    if kind not in FLEXURE_KINDS:
        raise DesignError(f"{key}.kind", f"unknown flexure kind {kind!r} (-); known: {', '.join(FLEXURE_KINDS)}")
    parent = pl.rename(_text(t, "parent", key, required=True))
    child = pl.rename(_text(t, "child", key, required=True))
    if parent == child:
        raise DesignError(f"{key}.child", f"{child!r} is also the parent: a flexure joins two different parts")
    length_from_ends = None
    if "ends" in t:
        if "centre" in t or "direction" in t:
            raise DesignError(f"{key}.ends", "give either ends or centre and direction, not both")
        ends = t["ends"]
        if not isinstance(ends, list) or len(ends) != 2:
            raise DesignError(f"{key}.ends", f"must be two points [[x0, y0], [x1, y1]] (parent end first), got {ends!r}")
        p0 = pl.transform.point(point(ends[0], f"{key}.ends[0]", pl.scope))
        p1 = pl.transform.point(point(ends[1], f"{key}.ends[1]", pl.scope))
        centre = (0.5 * (p0[0] + p1[0]), 0.5 * (p0[1] + p1[1]))
        direction = _unit((p1[0] - p0[0], p1[1] - p0[1]), f"{key}.ends")
        length_from_ends = math.hypot(p1[0] - p0[0], p1[1] - p0[1])
    else:
        if "centre" not in t:
            raise DesignError(f"{key}.centre", "missing required key ([x, y] in m; or give ends)")
        centre = pl.transform.point(point(t["centre"], f"{key}.centre", pl.scope))
        direction = _unit(pl.transform.vector(point(t.get("direction", [1.0, 0.0]), f"{key}.direction", pl.scope,
                                                    unit="-")), f"{key}.direction")

    def dim(k, required):
        if k not in t:
            if required:
                raise DesignError(f"{key}.{k}", f"missing required key for a {kind} flexure (a value in m)")
            return None
        return _length(t[k], f"{key}.{k}", pl.scope)

    def absent(k, why):
        if k in t:
            raise DesignError(f"{key}.{k}", why)

    _within(centre, f"{key}.centre" if "ends" not in t else f"{key}.ends")
    thickness = dim("thickness", True)
    radius = length = spacing = model = None
    if kind == "notch":
        radius = dim("radius", True)
        absent("length", "a notch has no length (its span is 2 R)")
        absent("spacing", "a notch is a single hinge (no spacing)")
        if thickness >= 2.0 * radius:
            raise DesignError(f"{key}.thickness", f"t = {thickness!r} m must be < 2R = {2 * radius!r} m for a "
                                                  "circular notch")
        model = _text(t, "model", key, None)
        if (model or default_model) not in ROTATION_MODELS:
            known = ", ".join(sorted(ROTATION_MODELS))
            raise DesignError(f"{key}.model" if model else "hinge_model",
                              f"unknown hinge model {model or default_model!r} (-); known: {known}")
        if length_from_ends is not None and not math.isclose(length_from_ends, 2.0 * radius, rel_tol=1e-9):
            raise DesignError(f"{key}.ends", f"{length_from_ends!r} m apart, the notch spans 2R = {2 * radius!r} m")
    else:
        absent("radius", f"a {kind} has no radius")
        model = _text(t, "model", key, None)
        if (model or default_leaf_model) not in LEAF_MODELS:
            raise DesignError(f"{key}.model" if model else "leaf_model",
                              f"unknown leaf model {model or default_leaf_model!r}; known: {', '.join(LEAF_MODELS)}")
        if "length" not in t and length_from_ends is not None:
            length = length_from_ends
        else:
            length = dim("length", True)
        if length_from_ends is not None and not math.isclose(length_from_ends, length, rel_tol=1e-9):
            raise DesignError(f"{key}.length", f"{length!r} m, but the ends are {length_from_ends!r} m apart")
        if kind == "leaf_pair":
            spacing = dim("spacing", True)
            if spacing <= thickness:
                raise DesignError(f"{key}.spacing", f"spacing {spacing:.4g} m must exceed the leaf thickness "
                                                    f"{thickness:.4g} m")
        else:
            absent("spacing", "a single leaf has no spacing (use kind = \"leaf_pair\")")
    return FlexureSpec(name, kind, parent, child, centre, direction, thickness, radius, length, spacing, model, key)


def _stack(pl: Placement, piezo: PiezoStack) -> StackSpec:
    t, key = pl.table, pl.key
    own = {k: v for k, v in t.items() if k not in _STACK_KEYS}
    spec = from_table(PiezoStack, own, key, pl.scope, base=piezo) if own else piezo
    _validate_piezo(spec, key)
    name = pl.rename(t["name"])
    part = pl.rename(_text(t, "part", key, required=True))
    if "tip" not in t:
        raise DesignError(f"{key}.tip", "missing required key ([x, y] in m: the tip point, on its part)")
    tip = _within(pl.transform.point(point(t["tip"], f"{key}.tip", pl.scope)), f"{key}.tip")
    for k in ("length", "width", "height"):
        _length(getattr(spec, k), f"{key}.{k}" if k in own else f"piezo.{k}", {})
    direction = _unit(pl.transform.vector(point(t.get("direction", [1.0, 0.0]), f"{key}.direction", pl.scope,
                                                unit="-")), f"{key}.direction")
    mis = pl.transform.sign * _angle(t.get("misalignment", 0.0), f"{key}.misalignment", pl.scope)
    return StackSpec(name, part, tip, direction, mis, spec, key)


def _sensor(pl: Placement) -> SensorSpec:
    t, key = pl.table, pl.key
    _check_keys(t, _SENSOR_KEYS, key)
    name = pl.rename(t["name"])
    part = pl.rename(_text(t, "part", key, required=True))
    if "point" not in t:
        raise DesignError(f"{key}.point", "missing required key ([x, y, z] in m)")
    p = _within(point(t["point"], f"{key}.point", pl.scope, n=3), f"{key}.point")
    xy = pl.transform.point(p[:2])
    direction = _unit(pl.transform.vector(point(t.get("direction", [1.0, 0.0]), f"{key}.direction", pl.scope,
                                                unit="-")), f"{key}.direction")
    mis = pl.transform.sign * _angle(t.get("misalignment", 0.0), f"{key}.misalignment", pl.scope)
    return SensorSpec(name, part, (xy[0], xy[1], p[2]), direction, mis, key)


def _axis(pl: Placement) -> AxisDecl:
    t, key = pl.table, pl.key
    _check_keys(t, _AXIS_KEYS, key)
    name = pl.rename(t["name"])
    stack = _text(t, "stack", key)
    if stack is None:
        raise DesignError(f"{key}.stack", "missing required key (the stack that drives the axis)")
    sensor = _text(t, "sensor", key)
    if sensor is None:
        raise DesignError(f"{key}.sensor", "missing required key: an axis needs a sensor that measures it")
    return AxisDecl(name, pl.rename(stack), pl.rename(sensor), key)


# --------------------------------------------------------------------------------------- checks


def _validate_piezo(p: PiezoStack, key: str) -> None:
    if p.voltage_max <= p.voltage_min:
        raise DesignError(f"{key}.voltage_max", f"{p.voltage_max} V must exceed voltage_min {p.voltage_min} V")
    h = p.hysteresis
    if h.plays > 1000:
        raise DesignError(f"{key}.hysteresis.plays", f"{h.plays} (-) is more than 1000 play operators")
    for name in ("dielectric_weight", "residual_weight"):
        weight = getattr(h, name)
        if weight < 0.0:
            raise DesignError(f"{key}.hysteresis.{name}", f"must be >= 0, got {weight!r} (dimensionless)")
        w0 = h.linear_weight(weight)
        if not w0 > 0.0:
            raise DesignError(f"{key}.hysteresis.{name}",
                              f"{weight!r} (-) leaves no linear part (w0 = {w0:.4g} must be > 0): too much hysteresis")


def _stage_tables(tables: dict, scope) -> tuple:
    """The stage-wide tables (`tables`: name -> TOML table, :data:`_STAGE_TABLES`) parsed and checked."""
    material = from_table(MaterialSpec, tables["material"], "material", scope)
    material.resolve()
    piezo = from_table(PiezoStack, tables["piezo"], "piezo", scope)
    _validate_piezo(piezo, "piezo")
    amplifier = from_table(ChargeAmplifier, tables["charge_amplifier"], "charge_amplifier", scope)
    if amplifier.drive not in DRIVE_MODES:
        raise DesignError("charge_amplifier.drive", f"unknown drive {amplifier.drive!r} (-); known: charge, voltage")
    sensor = from_table(CapacitiveSensor, tables["sensor"], "sensor", scope)
    damping = from_table(DampingSpec, tables["damping"], "damping", scope)
    if damping.loss_factor < 0.0:
        raise DesignError("damping.loss_factor", f"must be >= 0, got {damping.loss_factor!r} (dimensionless)")
    simulation = from_table(SimulationSpec, tables["simulation"], "simulation", scope)
    if simulation.loops not in LOOP_FORMULATIONS:
        raise DesignError("simulation.loops",
                          f"unknown loop formulation {simulation.loops!r}; known: spring, weld")
    if simulation.parts not in PART_MODELS:
        raise DesignError("simulation.parts", f"unknown part model {simulation.parts!r}; known: elastic, rigid")
    if simulation.flexure_mass not in FLEXURE_MASS_MODELS:
        raise DesignError("simulation.flexure_mass", f"unknown flexure mass placement {simulation.flexure_mass!r}; "
                                                     f"known: {', '.join(FLEXURE_MASS_MODELS)}")
    if simulation.part_inertia not in PART_INERTIA_MODELS:
        raise DesignError("simulation.part_inertia", f"unknown part inertia model {simulation.part_inertia!r}; "
                                                     f"known: {', '.join(PART_INERTIA_MODELS)}")
    if not 1.0 <= simulation.part_mesh_refinement <= PART_MESH_REFINEMENT_MAX:
        raise DesignError("simulation.part_mesh_refinement",
                          f"{simulation.part_mesh_refinement!r} (dimensionless) is not in 1 .. {PART_MESH_REFINEMENT_MAX:g}")
    return material, piezo, amplifier, sensor, damping, simulation


def _unique(items, kind: str) -> None:
    seen = {}
    for item in items:
        if item.name in seen:
            raise DesignError(f"{item.key}.name", f"{kind} {item.name!r} is defined twice (also {seen[item.name]})")
        seen[item.name] = item.key


def _check_graph(mech: MechanismSpec) -> None:
    parts = set(mech.part_names)
    _unique(mech.parts, "part")
    _unique(mech.flexures, "flexure")
    _unique(mech.stacks, "stack")
    _unique(mech.sensors, "sensor")
    _unique(mech.axes, "axis")
    platforms = [p for p in mech.parts if p.role == "platform"]
    if len(platforms) > 1:
        raise DesignError(f"{platforms[1].key}.role", f"a second platform ({platforms[0].name!r} is one): at most one "
                                                      "part has role platform")
    for f in mech.flexures:
        for side in ("parent", "child"):
            name = getattr(f, side)
            if name != FRAME and name not in parts:
                known = ", ".join(sorted(parts | {FRAME}))
                raise DesignError(f"{f.key}.{side}", f"part {name!r} does not exist (parts: {known})")
    for s in mech.stacks:
        if s.part not in parts:
            raise DesignError(f"{s.key}.part", f"part {s.part!r} does not exist (parts: {', '.join(sorted(parts))})")
    for s in mech.sensors:
        if s.part not in parts:
            raise DesignError(f"{s.key}.part", f"part {s.part!r} does not exist (parts: {', '.join(sorted(parts))})")
    stacks = {s.name for s in mech.stacks}
    sensors = {s.name for s in mech.sensors}
    if not mech.axes:
        raise DesignError("axes", "missing: declare at least one [[axes]] (name, stack, sensor)")
    used = {}
    for a in mech.axes:
        if a.stack not in stacks:
            raise DesignError(f"{a.key}.stack", f"stack {a.stack!r} does not exist (stacks: {', '.join(sorted(stacks)) or 'none'})")
        if a.sensor not in sensors:
            raise DesignError(f"{a.key}.sensor", f"sensor {a.sensor!r} does not exist (sensors: "
                                                 f"{', '.join(sorted(sensors)) or 'none'}): an axis needs a sensor")
        if a.stack in used:
            raise DesignError(f"{a.key}.stack", f"stack {a.stack!r} already drives axis {used[a.stack]!r}")
        used[a.stack] = a.name


# --------------------------------------------------------------------------------------- memoised steps

# Sizes: a sweep adds an entry per variant for each item it changes, and keeps using those it does not
# (the least recently used goes first); an entry is a kilobyte or two.
_BY_SCOPE = Memo(maxsize=2048)  # placed items by their table and whole scope
_BY_NAMES = Memo(maxsize=2048)  # placed items by their table and the values of the names it refers to
_SEEN = Memo(maxsize=2048)  # the placements parsed so far (their keys but the scope)
_NAMES = Memo(maxsize=2048)  # the names a table refers to, by the table's exact key
_STAGE = Memo(maxsize=256)  # the stage-wide tables
_FROZEN = Memo(maxsize=64)  # the exact keys of the stage-wide dataclasses of a step's context, by identity


def _used_scope_key(data, data_key: bytes, scope) -> bytes | None:
    """Exact key of the values in `scope` of the names that `data`'s strings refer to.

    Those are all the scope a parse of `data` reads (:func:`referenced_names`, memoised here on `data_key`,
    the exact key of `data`); a name absent from `scope` is absent from the key, so the key also says
    which of them are defined. A variant that changes one parameter changes only the keys of the tables
    whose expressions use it.
    """
    names = _NAMES.get(data_key, _sorted_names, data)
    return exact_key(tuple((n, scope[n]) for n in names if n in scope))


def _sorted_names(data) -> tuple[str, ...]:
    return tuple(sorted(referenced_names(data)))  # sorted: the key does not depend on set order


def _stage_tables_memo(tables: dict, scope) -> tuple:
    """:func:`_stage_tables`, memoised on the tables and the values of the names they refer to."""
    tables_key = exact_key(tables)
    used = None if tables_key is None else _used_scope_key(tables, tables_key, scope)
    return _STAGE.get(None if used is None else (tables_key, used), _stage_tables, tables, scope)


def _context_key(step, context: tuple) -> bytes | None:
    """Exact key of a step and the design-wide values it reads besides its placement."""
    return exact_key(step.__qualname__, *(_frozen_key(v) if isinstance(v, (MaterialSpec, PiezoStack)) else v
                                          for v in context))


def _with_key(value) -> tuple[object, bytes | None]:
    return value, exact_key(value)


def _frozen_key(value) -> bytes | None:
    """``exact_key(value)`` of a stage-wide dataclass (MaterialSpec, PiezoStack), made once per object.

    The memoised stage-wide tables are the same objects for every variant of a sweep, and pickling a
    dataclass costs several times as much as a table. Safe by identity: the entry keeps the object alive
    (no other object takes its id), and a frozen dataclass of numbers, strings and such dataclasses does
    not change.
    """
    obj, key = _FROZEN.get(id(value), _with_key, value)
    return key if obj is value else exact_key(value)


def _use_keys(pl: Placement) -> tuple[bytes | None, bytes | None]:
    """Exact keys of what a placement shares with the other items of its use: its transform and name map,
    and its whole scope (the global parameters or its use's)."""
    t = pl.transform
    return exact_key(t.angle, t.offset, t.mirror, dict(pl.names)), exact_key(dict(pl.scope))


class _Keys:
    """The exact keys of one parse's shared objects, each made once.

    Placements share tables (a template's, between its uses), and transforms, name maps and scopes (a
    use's, between its items). They are told apart by identity, which is safe: each entry keeps its
    objects alive, so no other object takes their ids, and nothing changes them during the parse.
    """

    def __init__(self):
        self._tables: dict[int, tuple[object, bytes | None]] = {}
        self._uses: dict[tuple[int, int, int], tuple[tuple, tuple]] = {}

    def table(self, pl: Placement) -> bytes | None:
        """``exact_key(pl.table)``."""
        entry = self._tables.get(id(pl.table))
        if entry is None:
            entry = self._tables[id(pl.table)] = (pl.table, exact_key(pl.table))
        return entry[1]

    def use(self, pl: Placement) -> tuple[bytes | None, bytes | None]:
        """:func:`_use_keys` of `pl`."""
        ident = (id(pl.transform), id(pl.names), id(pl.scope))
        entry = self._uses.get(ident)
        if entry is None:
            entry = self._uses[ident] = ((pl.transform, pl.names, pl.scope), _use_keys(pl))
        return entry[1]


def _placed(step, pl: Placement, context: tuple = (), context_key: bytes | None = None, keys: _Keys | None = None):
    """``step(pl, *context)``, memoised on what it reads (module notes).

    Looked up by the placement's table and whole scope first: a sweep that changes no parameter finds
    every item it does not change there, for the price of one pickle of its table. On a miss, by the
    table and the values of the names it refers to only (:func:`_used_scope_key`): a sweep of a
    parameter re-parses only the items that use it.

    Parameters
    ----------
    step : callable
        A function of the placement's table, key, scope (through its expressions), transform and name
        map and of `context` alone, returning a frozen dataclass or a tuple of them.
    pl : Placement
    context : tuple
        The design-wide values `step` reads besides the placement.
    context_key : bytes, optional
        ``_context_key(step, context)``, if the caller has it.
    keys : _Keys, optional
        The keys made so far in this parse.
    """
    if context_key is None:
        context_key = _context_key(step, context)
    keys = keys if keys is not None else _Keys()
    table_key = keys.table(pl)
    use_key, scope_key = keys.use(pl)
    if table_key is None or context_key is None or use_key is None or scope_key is None:
        return step(pl, *context)
    return _BY_SCOPE.get((table_key, pl.key, scope_key, context_key, use_key), _placed_by_names, step, pl, context,
                         table_key, context_key, use_key)


def _placed_by_names(step, pl: Placement, context: tuple, table_key: bytes, context_key: bytes, use_key: bytes):
    """``step(pl, *context)`` memoised on the exact keys of the placement but its scope and on the values of
    the names its table refers to (:func:`_used_scope_key`)."""
    key = (table_key, pl.key, context_key, use_key)
    if not _SEEN.remember(key):
        # A placement parsed for the first time (what a sweep changes) is not in _BY_NAMES; it goes there
        # from its second parse on (a parameter sweep re-parses the unchanged ones).
        return step(pl, *context)
    used = _used_scope_key(pl.table, table_key, pl.scope)
    return _BY_NAMES.get(None if used is None else (*key, used), step, pl, *context)


def _placed_items(placements: list[Placement], build: dict, keys: _Keys) -> dict[str, tuple]:
    """Each kind's placements parsed by its step (`build`: kind -> (step, context)), in the order given."""
    by_kind: dict[str, list[Placement]] = {kind: [] for kind in build}
    for pl in placements:
        if pl.kind in by_kind:
            by_kind[pl.kind].append(pl)
    items = {}
    for kind, (step, context) in build.items():
        context_key = _context_key(step, context)
        items[kind] = tuple(_placed(step, pl, context, context_key, keys) for pl in by_kind[kind])
    return items


def _frame_shapes(pl: Placement, plate) -> tuple[Shape, ...]:
    return _shapes(pl.table.get("shapes", []), "frame.shapes", pl, plate)


# --------------------------------------------------------------------------------------- entry points


def design_from_dict(data: dict, copy_data: bool = True) -> StageDesign:
    """Parse and check a design from its TOML data (module notes); the data is kept as ``source``.

    ``copy_data=False`` keeps `data` itself (the caller hands it over and does not change it again).
    """
    if not isinstance(data, dict):
        raise DesignError("<root>", f"must be a table, got {data!r}")
    source = copy.deepcopy(data) if copy_data else data
    for k in data:
        if k not in TOP_LEVEL_KEYS:
            raise DesignError(k, f"unknown key (known top-level keys: {', '.join(TOP_LEVEL_KEYS)})")
    params = data.get("parameters", {})
    if not isinstance(params, dict):
        raise DesignError("parameters", f"must be a table, got {params!r}")
    scope = resolve_parameters(params)
    name = data.get("name", "stage")
    if not isinstance(name, str):
        raise DesignError("name", f"must be a string, got {name!r}")
    reference = data.get("reference", "")
    if not isinstance(reference, str):
        raise DesignError("reference", f"must be a string, got {reference!r}")
    if "plate_thickness" not in data:
        raise DesignError("plate_thickness", "missing required key (a value in m)")
    b = _length(data["plate_thickness"], "plate_thickness", scope)
    scope = {**scope, "plate_thickness": b}
    hinge_model = data.get("hinge_model", "paros_weisbord")
    if not isinstance(hinge_model, str) or hinge_model not in ROTATION_MODELS:
        known = ", ".join(sorted(ROTATION_MODELS))
        raise DesignError("hinge_model", f"unknown hinge model {hinge_model!r} (-); known: {known}")
    leaf_model = data.get("leaf_model", "timoshenko_3d")
    if not isinstance(leaf_model, str) or leaf_model not in LEAF_MODELS:
        raise DesignError("leaf_model", f"unknown leaf model {leaf_model!r}; known: {', '.join(LEAF_MODELS)}")
    notch_model = data.get("notch_model", "closed_3d")
    if not isinstance(notch_model, str) or notch_model not in NOTCH_MODELS:
        raise DesignError("notch_model", f"unknown notch model {notch_model!r}; known: {', '.join(NOTCH_MODELS)}")
    tables = {k: data.get(k, {}) for k in _STAGE_TABLES}
    material, piezo, amplifier, sensor, damping, simulation = _stage_tables_memo(tables, scope)

    plate = (-0.5 * b, 0.5 * b)
    frame = data.get("frame", {})
    _check_keys(frame, ("shapes",), "frame")
    keys = _Keys()
    frame_shapes = _placed(_frame_shapes, Placement("frame", frame, "frame", scope), (plate,), keys=keys)
    placements = expand(data, scope)
    build = {
        "parts": (_part, (plate, material)),
        "flexures": (_flexure, (hinge_model, leaf_model)),
        "stacks": (_stack, (piezo,)),
        "sensors": (_sensor, ()),
        "axes": (_axis, ()),
    }
    items = _placed_items(placements, build, keys)
    mechanism = MechanismSpec(items["parts"], items["flexures"], items["stacks"], items["sensors"], items["axes"],
                              frame_shapes)
    _check_graph(mechanism)
    return StageDesign(name=name, reference=reference, plate_thickness=b, hinge_model=hinge_model,
                       leaf_model=leaf_model, notch_model=notch_model, material=material, piezo=piezo,
                       charge_amplifier=amplifier,
                       sensor=sensor, damping=damping, simulation=simulation,
                       parameters={k: v for k, v in scope.items() if k != "plate_thickness"},
                       mechanism=mechanism, source=source)


def loads_design(text: str, source: str = "<string>") -> StageDesign:
    """Parse a design from TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise DesignError(source, f"not valid TOML: {err}") from err
    return design_from_dict(data)


def load_design(path: str | Path) -> StageDesign:
    """Read and check a TOML design file."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise DesignError("design", f"cannot read design file {str(path)!r}: {err.strerror}") from err
    return loads_design(text, str(path))
