"""Stage layout: the design's mechanism graph placed in space as solids, lumped flexures and stacks.

:func:`build_layout` turns the evaluated graph of a design (:class:`stagesim.design.MechanismSpec`) into
the objects the model builder consumes: parts with their solids and masses, flexures with their lumped
stiffness (from :mod:`stagesim.flexures`, the same numbers the flexure's solid is drawn from), stacks with
their force gain and moving mass, sensors and axes. It knows no mechanism: any planar arrangement of
parts, notches, leaves and leaf pairs works. The checks that need placed geometry are made here:
overlapping material, a part not connected to the frame, a stack tip that is not on its part, a part
without mass.

World frame: plate mid-plane at z = 0, plate between z = -b/2 and +b/2. A flexure's frame has x along
the flexure (from parent to child), y = z x x across its thickness, z the plate normal.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from stagesim.design import FRAME, FlexureSpec, PiezoStack, StackSpec, StageDesign
from stagesim.exceptions import DesignError
from stagesim.flexures.beam import leaf_stiffness
from stagesim.flexures.notch import ROTATION_MODELS, notch_stiffness, notch_thickness_profile
from stagesim.flexures.notch_3d import apply_notch_model
from stagesim.flexures.stiffness import FlexureStiffness

__all__ = ["Solid", "Part", "Flexure", "Stack", "Sensor", "AxisSpec", "Layout", "build_layout", "FRAME",
           "check_overlaps", "STACK_CAP", "LAYOUT_KINDS"]

# Visual/overlap size of the frame blocks that anchor flexures and stack bases. They belong to the rigid
# frame, so their size changes no result; they only make the geometry readable and let the overlap check
# see where the frame is.
ANCHOR_DEPTH = 4e-3
ANCHOR_MARGIN = 1e-3
# Points per circular flank of a notch outline (visual mesh, mass and overlap check).
NOTCH_POINTS = 24
#: Thickness of a stack's moving end cap [m]: the form its lumped moving mass is given.
STACK_CAP = 1e-3
#: Design flexure kind -> the layout's kind (the names the lumped-model code uses).
LAYOUT_KINDS = {"notch": "circular", "leaf": "beam", "leaf_pair": "beam_pair"}
#: A stack tip this close to its part's outline is on it [m].
TIP_TOLERANCE = 1e-6



@dataclass(frozen=True)
class Solid:
    """A prism: a 2-D polygon (world x, y) [m] extruded from z0 to z1 [m], at relative density `scale`."""

    outline: tuple[tuple[float, float], ...]
    z0: float
    z1: float
    scale: float = 1.0


@dataclass(frozen=True)
class Part:
    """A rigid body: its solids, the design key its dimensions come from, and its role.

    ``role`` is ``"platform"`` (the moving stage) or ``"free"`` (any other moving part).
    """

    name: str
    solids: tuple[Solid, ...]
    key: str
    mass: float | None = None  # explicit lumped mass [kg], inertia from the solids' form; None: from density
    role: str = "free"
    #: Masses the part carries that are not its material: (solid giving the form, mass [kg]), e.g. the
    #: moving end of a stack that pushes it.
    lumped: tuple[tuple[Solid, float], ...] = ()
    #: Density of the part's material [kg/m^3] when it differs from the plate's (None: the plate's).
    density: float | None = None
    #: Elastic (True), rigid (False) or as the design's simulation.parts (None).
    elastic: bool | None = None


@dataclass(frozen=True)
class Flexure:
    """A compliant connection between two parts, lumped at its compliance centre.

    Attributes
    ----------
    name : str
    parent, child : str
        Part names; `child` moves relative to `parent`.
    kind : str
        ``"circular"``, ``"beam"`` or ``"beam_pair"``.
    centre : (3,) float
        Compliance centre in world coordinates [m].
    axes : (3, 3) float
        Rows are the flexure x (length), y (thickness) and z (depth) axes in world coordinates.
    stiffness : FlexureStiffness
        Diagonal stiffness at the centre, flexure frame.
    depth, thickness : float
        b and t [m].
    span : float
        Length along x: 2R for a notch, l for a leaf [m].
    radius : float or None
        Notch radius R [m].
    spacing : float or None
        Leaf spacing of a beam pair [m].
    solids : tuple of Solid
        Material of the flexure itself (half of its mass goes to each side).
    key : str
        Design key of its dimensions.
    model : str or None
        Notch rotation model or leaf model (:data:`stagesim.flexures.beam.LEAF_MODELS`) it was sized with.
    """

    name: str
    parent: str
    child: str
    kind: str
    centre: tuple[float, float, float]
    axes: tuple[tuple[float, float, float], ...]
    stiffness: FlexureStiffness
    depth: float
    thickness: float
    span: float
    radius: float | None
    spacing: float | None
    solids: tuple[Solid, ...]
    key: str
    model: str | None = None

    def links(self) -> tuple[tuple[str, tuple[float, float, float], FlexureStiffness], ...]:
        """The springs the flexure is made of (:attr:`_links`: computed once per flexure, immutable)."""
        return self._links

    @functools.cached_property
    def _links(self) -> tuple[tuple[str, tuple[float, float, float], FlexureStiffness], ...]:
        """The springs the flexure is made of: (name, centre [m], diagonal stiffness in the flexure frame).

        One for a notch or a leaf (the flexure itself). Two for a leaf pair, one per leaf at the leaf's
        centre, named as its plate region (``<name>[0]``, ``<name>[1]``), each with the single leaf's
        stiffness: the inverse of :meth:`FlexureStiffness.parallel_pair` (K_rx = 2 k_rx + 2 k_z (s/2)^2,
        K_rz = 2 k_rz + 2 k_x (s/2)^2, twice the single value otherwise), so that the two springs
        between rigid parts are exactly the pair.
        """
        if self.kind != "beam_pair":
            return ((self.name, self.centre, self.stiffness),)
        K, half = self.stiffness, 0.5 * self.spacing
        single = FlexureStiffness(x=0.5 * K.x, y=0.5 * K.y, z=0.5 * K.z, rx=0.5 * (K.rx - K.z * half**2),
                                  ry=0.5 * K.ry, rz=0.5 * (K.rz - K.x * half**2))
        n = np.asarray(self.axes[1], dtype=float)
        c = np.asarray(self.centre, dtype=float)
        return tuple((f"{self.name}[{i}]", tuple(float(v) for v in c + sign * half * n), single)
                     for i, sign in enumerate((-1.0, 1.0)))


@dataclass(frozen=True)
class Stack:
    """A piezo stack: a prismatic joint from the frame to its tip part, spring k and force gain.

    ``spec`` is the stack's full specification (stroke, rails, hysteresis: what the drive needs).
    """

    name: str
    axis_name: str
    tip: str
    anchor: tuple[float, float, float]
    direction: tuple[float, float, float]
    stiffness: float
    force_per_volt: float
    voltage_range: tuple[float, float]
    solids: tuple[Solid, ...]
    key: str
    spec: PiezoStack | None = None


@dataclass(frozen=True)
class Sensor:
    """A displacement sensor reading `part`'s position along `direction` at `point` [m].

    `axis_direction` is the ideal sensing axis (the axis of motion); `direction` differs from it by the
    design's ``sensor_misalignment``.
    """

    name: str
    axis_name: str
    part: str
    point: tuple[float, float, float]
    direction: tuple[float, float, float]
    axis_direction: tuple[float, float, float]


@dataclass(frozen=True)
class AxisSpec:
    """A declared axis: the stack that drives it and the sensor that measures it (by name)."""

    name: str
    stack: str
    sensor: str


@dataclass(frozen=True)
class Layout:
    """Everything needed to build the model: parts, flexures, stacks, sensors, axes, and the design."""

    design: StageDesign
    parts: tuple[Part, ...]
    flexures: tuple[Flexure, ...]
    stacks: tuple[Stack, ...]
    sensors: tuple[Sensor, ...]
    frame_solids: tuple[Solid, ...]
    axes: tuple[AxisSpec, ...] = ()

    def stack(self, name: str) -> Stack:
        for s in self.stacks:
            if s.name == name:
                return s
        raise KeyError(name)

    def sensor(self, name: str) -> Sensor:
        for s in self.sensors:
            if s.name == name:
                return s
        raise KeyError(name)

    def part(self, name: str) -> Part:
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(name)

    def flexure(self, name: str) -> Flexure:
        for f in self.flexures:
            if f.name == name:
                return f
        raise KeyError(name)


# --------------------------------------------------------------------------------------- helpers


# --------------------------------------------------------------------------------------- flexures


@functools.lru_cache(maxsize=4096)
def _cached_notch_stiffness(E: float, nu: float, b: float, R: float, t: float, model: str, func) -> FlexureStiffness:
    # `func` (the registered model function) is part of the key, so re-registering a name is never stale.
    return notch_stiffness(E, nu, b, R, t, model)


@functools.lru_cache(maxsize=4096)
def _cached_beam_stiffness(E: float, nu: float, b: float, l: float, t: float, model: str) -> FlexureStiffness:
    return leaf_stiffness(E, nu, b, l, t, model)


def _notch_k(E: float, nu: float, b: float, R: float, t: float, model: str) -> FlexureStiffness:
    """notch_stiffness, memoised: the hinges of a stage, and of the variants of a sweep, repeat (the
    frozen FlexureStiffness is shared, the values are those of a fresh call)."""
    func = ROTATION_MODELS.get(model)
    if func is None:
        return notch_stiffness(E, nu, b, R, t, model)  # raises the registry's error
    return _cached_notch_stiffness(E, nu, b, R, t, model, func)


def _frame_of(direction) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors along (d) and across (n = z x d) a flexure or stack, in the plane."""
    d = np.array([direction[0], direction[1]], dtype=float)
    return d, np.array([-d[1], d[0]])


def _axes(direction) -> tuple[tuple[float, float, float], ...]:
    d, n = _frame_of(direction)
    return ((float(d[0]), float(d[1]), 0.0), (float(n[0]), float(n[1]), 0.0), (0.0, 0.0, 1.0))


def _rect(c, d, n, along0: float, along1: float, across0: float, across1: float):
    """Corners of the rectangle [along0, along1] x [across0, across1] in the frame (d, n) at c."""
    return tuple((float(c[0] + a * d[0] + b * n[0]), float(c[1] + a * d[1] + b * n[1]))
                 for a, b in ((along0, across0), (along1, across0), (along1, across1), (along0, across1)))


@functools.lru_cache(maxsize=1024)
def _notch_half_profile(R: float, t: float) -> tuple[np.ndarray, np.ndarray]:
    s = np.linspace(-R, R, NOTCH_POINTS)
    return s, 0.5 * notch_thickness_profile(s, R, t)


def _notch_outline(c, d, n, R: float, t: float):
    """Polygon of a notch bridge: |s| <= R along the bridge, |m| <= h(s)/2 across it."""
    s, half = _notch_half_profile(R, t)
    s2 = np.concatenate([s, s[::-1]])
    m2 = np.concatenate([half, -half[::-1]])
    x = c[0] + s2 * d[0] + m2 * n[0]
    y = c[1] + s2 * d[1] + m2 * n[1]
    return tuple(zip(x.tolist(), y.tolist()))


def _flexure(spec: FlexureSpec, design: StageDesign) -> Flexure:
    material = design.material.resolve()
    b = design.plate_thickness
    E, nu = material.youngs_modulus, material.poisson_ratio
    if spec.kind == "notch":
        model = spec.model or design.hinge_model
        k = apply_notch_model(_notch_k(E, nu, b, spec.radius, spec.thickness, model), design.notch_model, b,
                              spec.radius, spec.thickness)
    elif spec.kind == "leaf":
        model = spec.model or design.leaf_model
        k = _cached_beam_stiffness(E, nu, b, spec.length, spec.thickness, model)
    else:
        model = spec.model or design.leaf_model
        k = _cached_beam_stiffness(E, nu, b, spec.length, spec.thickness, model).parallel_pair(spec.spacing)
    centre, axes, solids = _flexure_geometry(spec.kind, tuple(spec.centre), tuple(spec.direction), spec.radius,
                                             spec.thickness, spec.length, spec.spacing, b)
    return Flexure(
        name=spec.name, parent=spec.parent, child=spec.child, kind=LAYOUT_KINDS[spec.kind],
        centre=centre, axes=axes, stiffness=k, depth=b,
        thickness=spec.thickness, span=spec.span, radius=spec.radius, spacing=spec.spacing, solids=solids,
        key=spec.key, model=model,
    )


@functools.lru_cache(maxsize=4096)
def _flexure_geometry(kind: str, centre: tuple, direction: tuple, radius, thickness: float, length, spacing,
                      b: float) -> tuple:
    """(centre (3,), axes (3 x 3), solids) of a flexure [m]; memoised: the flexures of a sweep's variants
    repeat, and their outlines are immutable tuples."""
    zb = (-0.5 * b, 0.5 * b)
    c = np.array(centre)
    d, n = _frame_of(direction)
    if kind == "notch":
        solids = (Solid(_notch_outline(c, d, n, radius, thickness), *zb),)
    elif kind == "leaf":
        half_l, half_t = 0.5 * length, 0.5 * thickness
        solids = (Solid(_rect(c, d, n, -half_l, half_l, -half_t, half_t), *zb),)
    else:
        half_l, half_t = 0.5 * length, 0.5 * thickness
        solids = tuple(Solid(_rect(c + sign * 0.5 * spacing * n, d, n, -half_l, half_l, -half_t, half_t), *zb)
                       for sign in (-1.0, 1.0))
    return (float(c[0]), float(c[1]), 0.0), _axes(direction), solids


def _flexure_anchor(spec: FlexureSpec) -> Solid | None:
    """Frame block behind the frame-side end of a flexure joined to the frame (drawing, overlap check)."""
    if FRAME not in (spec.parent, spec.child):
        return None
    c = np.array(spec.centre)
    d, n = _frame_of(spec.direction)
    half = 0.5 * spec.span
    half_w = 0.5 * spec.width + ANCHOR_MARGIN
    if spec.parent == FRAME:
        along = (-half - ANCHOR_DEPTH, -half)
    else:
        along = (half, half + ANCHOR_DEPTH)
    return Solid(_rect(c, d, n, *along, -half_w, half_w), 0.0, 0.0)


# --------------------------------------------------------------------------------------- stacks


def _stack(spec: StackSpec, axis_name: str, b: float) -> tuple[Stack, Solid, tuple[Solid, float]]:
    """The stack, its frame base block and its moving end (cap solid, moving mass)."""
    p: PiezoStack = spec.spec
    tip = np.array(spec.tip)
    d, n = _frame_of(spec.direction)
    hw, hz = 0.5 * p.width, (-0.5 * p.height, 0.5 * p.height)
    body = Solid(_rect(tip, d, n, -p.length, -STACK_CAP, -hw, hw), *hz)
    cap = Solid(_rect(tip, d, n, -STACK_CAP, 0.0, -hw, hw), *hz)
    base = Solid(_rect(tip, d, n, -p.length - ANCHOR_DEPTH, -p.length, -hw - ANCHOR_MARGIN, hw + ANCHOR_MARGIN),
                 0.0, 0.0)
    ca, sa = math.cos(spec.misalignment), math.sin(spec.misalignment)
    force = (ca * d[0] - sa * d[1], sa * d[0] + ca * d[1])
    stack = Stack(
        name=spec.name, axis_name=axis_name, tip=spec.part, anchor=(float(tip[0]), float(tip[1]), 0.0),
        direction=(float(force[0]), float(force[1]), 0.0), stiffness=p.stiffness, force_per_volt=p.force_per_volt,
        voltage_range=(p.voltage_min, p.voltage_max), solids=(body,), key=spec.key, spec=p,
    )
    return stack, base, (cap, p.moving_mass)


# --------------------------------------------------------------------------------------- build


def _plate_solids(solids, b: float):
    return [s for s in solids if s.z1 > -0.5 * b and s.z0 < 0.5 * b]


def _check_connected(design: StageDesign) -> None:
    mech = design.mechanism
    neighbours: dict[str, set[str]] = {p.name: set() for p in mech.parts}
    neighbours[FRAME] = set()
    for f in mech.flexures:
        neighbours[f.parent].add(f.child)
        neighbours[f.child].add(f.parent)
    for s in mech.stacks:
        neighbours[FRAME].add(s.part)
        neighbours[s.part].add(FRAME)
    seen, todo = {FRAME}, [FRAME]
    while todo:
        for nxt in neighbours[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    for p in mech.parts:
        if p.name not in seen:
            raise DesignError(p.key, f"part {p.name!r} is not connected to the frame by any chain of flexures "
                                     "and stacks")


def _check_tips(layout: Layout, design: StageDesign) -> None:
    for spec in design.mechanism.stacks:
        part = layout.part(spec.part)
        footprint = _footprint(part.solids, -math.inf, math.inf)
        if footprint is None:
            continue  # a part made only of what is attached to it: the tip is where the part is
        gap = footprint.distance(Point(spec.tip))
        if gap > TIP_TOLERANCE:
            raise DesignError(f"{spec.key}.tip", f"the tip ({spec.tip[0]:.6g}, {spec.tip[1]:.6g}) m is {gap:.3g} m "
                                                 f"from part {spec.part!r}: a stack's tip must be on its part")


def build_layout(design: StageDesign) -> Layout:
    """Place every part, flexure, stack and sensor of `design` (module notes).

    Raises
    ------
    DesignError
        Parts overlap, a part is not connected to the frame, a stack's tip is off its part, a part has no
        mass (no material and nothing attached to it).
    """
    mech = design.mechanism
    b = design.plate_thickness
    _check_connected(design)
    axis_of_stack = {a.stack: a.name for a in mech.axes}
    axis_of_sensor = {a.sensor: a.name for a in mech.axes}
    stacks, frame_solids = [], [Solid(s.points, s.z0, s.z1) for s in mech.frame_shapes]
    lumped: dict[str, list] = {p.name: [] for p in mech.parts}
    for spec in mech.stacks:
        stack, base, cap = _stack(spec, axis_of_stack.get(spec.name, ""), b)
        stacks.append(stack)
        frame_solids.append(base)
        lumped[spec.part].append(cap)
    parts = []
    for spec in mech.parts:
        solids = tuple(Solid(s.points, s.z0, s.z1) for s in spec.shapes)
        density = spec.material.resolve().density if spec.material is not None else None
        if not solids and not lumped[spec.name]:
            raise DesignError(f"{spec.key}.shapes", f"part {spec.name!r} has no material and nothing attached to "
                                                    "it (no stack pushes it): it would have no mass")
        parts.append(Part(spec.name, solids, spec.key, mass=spec.mass, role=spec.role,
                          lumped=tuple(lumped[spec.name]), density=density, elastic=spec.elastic))
    flexures = []
    for spec in mech.flexures:
        flexures.append(_flexure(spec, design))
        anchor = _flexure_anchor(spec)
        if anchor is not None:
            frame_solids.append(anchor)
    sensors = []
    for spec in mech.sensors:
        ca, sa = math.cos(spec.misalignment), math.sin(spec.misalignment)
        d = spec.direction
        measured = (ca * d[0] - sa * d[1], sa * d[0] + ca * d[1], 0.0)
        sensors.append(Sensor(spec.name, axis_of_sensor.get(spec.name, ""), spec.part, spec.point, measured,
                              (d[0], d[1], 0.0)))
    # The frame blocks are drawn through the plate.
    frame_solids = [s if s.z1 > s.z0 else Solid(s.outline, -0.5 * b, 0.5 * b) for s in frame_solids]
    axes = tuple(AxisSpec(a.name, a.stack, a.sensor) for a in mech.axes)
    layout = Layout(design, tuple(parts), tuple(flexures), tuple(stacks), tuple(sensors), tuple(frame_solids), axes)
    _check_tips(layout, design)
    check_overlaps(layout)
    return layout


# --------------------------------------------------------------------------------------- overlap check

#: Overlap area below which two parts only touch [m^2] (1 um x 1 um): numerical noise of the outlines.
OVERLAP_TOLERANCE = 1e-12


@functools.lru_cache(maxsize=16384)
def _polygon(outline) -> Polygon:
    # shapely.polygons of the array: the same coordinates as Polygon(outline) in half the time (a sweep's
    # variant makes a few new outlines)
    return shapely.polygons(np.array(outline, dtype=float))


@functools.lru_cache(maxsize=4096)
def _footprint(solids: tuple, z_lo: float, z_hi: float):
    """Union of the outlines of `solids` reaching into z_lo < z < z_hi (None if none does); memoised, as
    the parts of a sweep's variants repeat (shapely geometries are immutable)."""
    polys = [_polygon(s.outline) for s in solids if s.z1 > z_lo and s.z0 < z_hi]
    if not polys:
        return None
    return polys[0] if len(polys) == 1 else unary_union(polys)


def _check_own_overlap(part) -> None:
    """A part's shapes that overlap each other would count their common material twice in its mass."""
    for i, si in enumerate(part.solids):
        for sj in part.solids[i + 1:]:
            if si.z1 <= sj.z0 or sj.z1 <= si.z0:
                continue
            a, c = _polygon(si.outline), _polygon(sj.outline)
            if a.intersects(c) and not a.touches(c):
                area = a.intersection(c).area
                if area > OVERLAP_TOLERANCE:
                    raise DesignError(f"{part.key}.shapes", f"two shapes of part {part.name!r} overlap by "
                                                            f"{area:.3e} m^2 (their common material would count "
                                                            "twice in its mass); make them disjoint")


def check_overlaps(layout: Layout) -> None:
    """Raise :class:`DesignError` naming the two items whose material overlaps inside the plate.

    The frame is one item, the union of its blocks. Pairs are found by their bounding boxes; each pair's
    common area is memoised by the two items' solids (a sweep's variant changes a few items, and only
    their pairs are tested again). Against the frame, the areas an item shares with the blocks near it,
    one by one, bound the area it shares with their union from above; only when they exceed the
    tolerance is the union built (a variant that moves a frame anchor would otherwise rebuild it).
    """
    b = layout.design.plate_thickness
    z_lo, z_hi = -0.5 * b, 0.5 * b
    items: list[tuple[str, str, tuple]] = []  # (what, key, solids in the plate); what: "part 'x_lever'" etc.

    def add(what: str, key: str, solids: tuple) -> None:
        inside = tuple(s for s in solids if s.z1 > z_lo and s.z0 < z_hi)
        if inside:
            items.append((what, key, inside))

    for part in layout.parts:
        add(f"part {part.name!r}", part.key, part.solids + tuple(s for s, _ in part.lumped))
        _check_own_overlap(part)
    for flex in layout.flexures:
        add(f"flexure {flex.name!r}", flex.key, flex.solids)
    for stack in layout.stacks:
        add(f"stack {stack.name!r}", stack.key, stack.solids)
    n = len(items)
    frame = tuple(s for s in layout.frame_solids if s.z1 > z_lo and s.z0 < z_hi)
    # Bounding boxes of the items and, after them, of the frame's blocks one by one.
    box = np.array([_bounds(solids) for _, _, solids in items] + [_bounds((s,)) for s in frame]).reshape(-1, 4)
    apart = ((box[:, None, 0] > box[None, :, 2]) | (box[None, :, 0] > box[:, None, 2]) |
             (box[:, None, 1] > box[None, :, 3]) | (box[None, :, 1] > box[:, None, 3]))
    near = ~apart
    # The near pairs of items (i < j) and the frame blocks near each item, found at once; visited in
    # index order, the frame last for each item (the first overlap found is reported).
    later: list[list[int]] = [[] for _ in range(n)]
    for i, j in zip(*(idx.tolist() for idx in np.nonzero(np.triu(near[:n, :n], 1)))):
        later[i].append(j)
    blocks_near: list[list[int]] = [[] for _ in range(n)]
    for i, k in zip(*(idx.tolist() for idx in np.nonzero(near[:n, n:]))):
        blocks_near[i].append(k)
    for i in range(n):
        name_a, key_a, a = items[i]
        for j in later[i]:
            name_b, key_b, bb = items[j]
            _raise_if_shared(name_a, key_a, name_b, key_b, _shared_area(a, bb, z_lo, z_hi))
        blocks = [frame[k] for k in blocks_near[i]]
        # The areas shared with the blocks one by one bound the area shared with their union from above.
        if blocks and sum(_shared_area(a, (block,), z_lo, z_hi) for block in blocks) > OVERLAP_TOLERANCE:
            _raise_if_shared(name_a, key_a, "the frame", "frame", _shared_area(a, frame, z_lo, z_hi))


def _raise_if_shared(name_a: str, key_a: str, name_b: str, key_b: str, area: float) -> None:
    if area > OVERLAP_TOLERANCE:
        raise DesignError(
            key_a if key_a != "frame" else key_b,
            f"{name_a} and {name_b} overlap by {area:.3e} m^2 (check the dimensions under {key_a} and {key_b})",
        )


@functools.lru_cache(maxsize=16384)
def _bounds(solids: tuple) -> tuple[float, float, float, float]:
    """(xmin, ymin, xmax, ymax) of the outlines of `solids` [m] (memoised like the footprints)."""
    pts = np.array([p for s in solids for p in s.outline])
    return (*pts.min(axis=0), *pts.max(axis=0))


@functools.lru_cache(maxsize=65536)
def _shared_area(solids_a: tuple, solids_b: tuple, z_lo: float, z_hi: float) -> float:
    """Area common to the footprints of two groups of solids in the plate z_lo < z < z_hi [m^2]; 0 where
    they only touch (the parts and the flexures joining them) or do not meet."""
    a, c = _footprint(solids_a, z_lo, z_hi), _footprint(solids_b, z_lo, z_hi)
    if not a.intersects(c) or a.touches(c):
        return 0.0
    return float(a.intersection(c).area)
