"""The plate profile: one object holding the material of a stage's plate, exactly, from its layout.

A :class:`~stagesim.layout.Layout` places rigid parts, flexures and frame blocks as prisms. The plate
profile keeps what is cut from the plate (every solid spanning the plate thickness ``[-b/2, b/2]``) as
2-D *regions* with exact geometry: straight-edged polygons for parts, leaves and frame anchors, and
right-circular notch bridges with their true circular flanks (radius R, centred at +-(R + t/2) across
the bridge from its centre line, Yong et al. 2009, Fig. 1a). Everything else the model carries becomes
data beside the regions:

* solids of a part outside the plate (the sensor target block above the platform) are
  :class:`LumpedMass` objects attached to that part;
* a part with an explicit lumped mass (``Part.mass``, the stack tip) is not plate material: its
  footprint becomes a *pad* region, a rigid, massless block in the FEA that carries the part's mass
  (:class:`RigidPad`). For a stack tip the pad moves only along the stack (the lumped model's prismatic
  joint). The pad is also what a drawing needs: the block the stack pushes on. Without it, the free end
  of the input hinge would end in two zero-angle cusps (the notch flanks are tangent to the end line);
* stacks are axial springs from the frame to their tip part (:class:`StackSpring`);
* frame blocks are clamped regions.

Roles come from the data only (explicit mass, frame, flexure kind); part and flexure names are carried
for labels and results but never parsed.

Coordinates are world x, y [m] (``stagesim.layout``: platform centre at the origin, plate mid-plane
z = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

from stagesim.exceptions import DesignError
from stagesim.geometry import MassProperties, combine, mass_properties
from stagesim.layout import FRAME, Layout, Sensor
from stagesim.materials import Material

__all__ = [
    "ROLES",
    "Notch",
    "Region",
    "LumpedMass",
    "RigidPad",
    "StackSpring",
    "PlateProfile",
    "plate_profile",
    "material_regions",
    "check_profile",
    "CONNECT_TOLERANCE",
    "PLATE_TOLERANCE",
    "ARC_SAG",
    "CHECK_SAG",
]

#: Region roles: rigid-body parts of the plate, flexure material, clamped frame blocks, rigid pads.
ROLES = ("part", "flexure", "frame", "pad")
#: A solid belongs to the plate if its z-range equals [-b/2, b/2] within this [m].
PLATE_TOLERANCE = 1e-9
#: Regions closer than this [m] count as joined (round-off of rotated outlines is ~1e-17 m).
CONNECT_TOLERANCE = 1e-7
#: Arc discretisation of the polygon approximation: chord sag at most this fraction of R [-]
#: (1e-6: about 1100 chords per flank; the area of a notch is then 2e-12 relative low).
ARC_SAG = 1e-6
#: Coarser discretisation for the topology checks [-] (about 110 chords per flank).
CHECK_SAG = 1e-4


@dataclass(frozen=True)
class Notch:
    """A right-circular notch bridge, exact.

    The bridge spans s in [-R, R] along `axis` and n in [-(R + t/2), R + t/2] across it, minus the two
    discs of radius R centred at n = +-(R + t/2), s = 0; its local thickness is
    h(s) = t + 2R - 2 sqrt(R^2 - s^2) (``stagesim.flexures.notch.notch_thickness_profile``).

    Attributes
    ----------
    centre : (2,) float
        Notch centre (the throat) [m].
    axis : (2,) float
        Unit vector along the bridge (the flexure x axis) [-].
    radius : float
        R [m].
    thickness : float
        Minimum thickness t [m].
    """

    centre: tuple[float, float]
    axis: tuple[float, float]
    radius: float
    thickness: float

    @property
    def normal(self) -> tuple[float, float]:
        """In-plane unit normal to the bridge (the flexure y axis) [-]."""
        return (-self.axis[1], self.axis[0])

    @property
    def half_width(self) -> float:
        """Half the bridge's extent across it, R + t/2 [m]."""
        return self.radius + 0.5 * self.thickness

    def point(self, s: float, n: float) -> tuple[float, float]:
        """World point [m] of bridge coordinates s (along) and n (across) [m]."""
        (cx, cy), (ax, ay), (nx, ny) = self.centre, self.axis, self.normal
        return (cx + s * ax + n * nx, cy + s * ay + n * ny)

    def flank_centres(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """Centres of the two flank circles, at n = +(R + t/2) and n = -(R + t/2) [m]."""
        return self.point(0.0, self.half_width), self.point(0.0, -self.half_width)

    def end_segments(self) -> tuple[tuple[tuple[float, float], tuple[float, float]], ...]:
        """The two end lines s = -R and s = +R, each as (start, end) [m]."""
        R, h = self.radius, self.half_width
        return ((self.point(-R, -h), self.point(-R, h)), (self.point(R, -h), self.point(R, h)))

    @property
    def area(self) -> float:
        """Exact area 2R (t + 2R) - pi R^2 [m^2]."""
        R = self.radius
        return 2.0 * R * (self.thickness + 2.0 * R) - math.pi * R * R

    def polygon(self, sag: float = ARC_SAG) -> Polygon:
        """Polygon approximation, vertices on the true flanks, chord sag <= `sag` R [m/m]."""
        R, h = self.radius, self.half_width
        dphi = math.sqrt(8.0 * sag)
        n_arc = max(8, int(math.ceil(math.pi / dphi)))
        phi = np.linspace(math.pi, 2.0 * math.pi, n_arc + 1)  # lower half of the upper circle
        upper = [(R * math.cos(p), h + R * math.sin(p)) for p in phi]
        lower = [(-s, -n) for s, n in upper]  # the lower flank, point-symmetric
        local = upper + lower
        return Polygon([self.point(s, n) for s, n in local])


@dataclass(frozen=True)
class Region:
    """One piece of plate material: a polygon or an exact notch.

    Attributes
    ----------
    name : str
        Unique region name, e.g. ``x_lever`` or ``x_drive_pair[1]`` (for labels).
    role : str
        One of :data:`ROLES`.
    owner : str
        The part (roles ``part``, ``pad``), flexure (``flexure``) or ``"frame"`` it belongs to.
    key : str
        Design key of its dimensions (for error messages).
    outline : tuple of (float, float)
        Polygon vertices [m] (roles other than a notch); empty for a notch.
    notch : Notch or None
        The exact notch geometry of a circular flexure.
    """

    name: str
    role: str
    owner: str
    key: str
    outline: tuple[tuple[float, float], ...] = ()
    notch: Notch | None = None

    def polygon(self, sag: float = ARC_SAG) -> Polygon:
        """Shapely polygon [m] (arcs discretised with chord sag <= `sag` R)."""
        if self.notch is not None:
            return self.notch.polygon(sag)
        return Polygon(self.outline)

    @property
    def area(self) -> float:
        """Exact area [m^2]."""
        if self.notch is not None:
            return self.notch.area
        return float(Polygon(self.outline).area)


@dataclass(frozen=True)
class LumpedMass:
    """Material of a part outside the plate, lumped as a rigid mass attached to the part's region(s).

    Attributes
    ----------
    part : str
    mass : float
        [kg]
    com : (3,) float
        Centre of mass [m].
    inertia : (3, 3) float
        Inertia about the centre of mass, world axes [kg m^2].
    footprint : tuple of (float, float)
        Polygon [m] whose plate nodes carry the mass (the solid's own outline, clipped to the part).
    """

    part: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    footprint: tuple[tuple[float, float], ...]


@dataclass(frozen=True)
class RigidPad:
    """A rigid, massless pad region carrying an explicit lumped mass (a stack tip).

    Attributes
    ----------
    part : str
        The explicit-mass part.
    region : str
        Its pad region's name.
    mass : float
        The part's explicit mass [kg].
    com : (3,) float
        [m]
    inertia : (3, 3) float
        About `com`, world axes [kg m^2] (the part's solids scaled to `mass`).
    direction : (3,) float or None
        If the part is a stack tip: the stack direction, the pad's only motion (prismatic joint of the
        lumped model). None: the pad is a free rigid body.
    """

    part: str
    region: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], ...]
    direction: tuple[float, float, float] | None


@dataclass(frozen=True)
class StackSpring:
    """A piezo stack: an axial spring from the frame to its tip part.

    Attributes
    ----------
    name, axis_name, tip : str
    point : (3,) float
        Tip point [m] (the stack anchor of the layout: the frame side of the input hinge).
    direction : (3,) float
        Unit push direction [-].
    stiffness : float
        k_piezo [N/m].
    force_per_volt : float
        Blocked force per volt [N/V].
    voltage_range : (float, float)
        [V]
    key : str
    """

    name: str
    axis_name: str
    tip: str
    point: tuple[float, float, float]
    direction: tuple[float, float, float]
    stiffness: float
    force_per_volt: float
    voltage_range: tuple[float, float]
    key: str

    @property
    def full_force(self) -> float:
        """Blocked force at the full voltage range [N]."""
        return self.force_per_volt * (self.voltage_range[1] - self.voltage_range[0])


@dataclass(frozen=True)
class PlateProfile:
    """The plate of a stage as one object: regions, lumped masses, pads, stacks and sensors.

    Attributes
    ----------
    regions : tuple of Region
        Parts, flexure material, frame anchors and pads; their union is the plate profile.
    thickness : float
        Plate thickness b [m] (extrusion depth of the 3-D model, out-of-plane thickness in 2-D).
    material : Material
        Plate material (E [Pa], nu [-], rho [kg/m^3]).
    lumped_masses : tuple of LumpedMass
    pads : tuple of RigidPad
    stacks : tuple of StackSpring
    sensors : tuple of stagesim.layout.Sensor
    flexure_kinds : tuple of (str, str)
        (flexure name, kind) in layout order.
    """

    regions: tuple[Region, ...]
    thickness: float
    material: Material
    lumped_masses: tuple[LumpedMass, ...]
    pads: tuple[RigidPad, ...]
    stacks: tuple[StackSpring, ...]
    sensors: tuple[Sensor, ...]
    flexure_kinds: tuple[tuple[str, str], ...]

    def by_role(self, role: str) -> tuple[Region, ...]:
        """Regions of one role."""
        return tuple(r for r in self.regions if r.role == role)

    @property
    def parts(self) -> tuple[str, ...]:
        """Names of the parts with plate material or pads, in region order."""
        seen: list[str] = []
        for r in self.regions:
            if r.role in ("part", "pad") and r.owner not in seen:
                seen.append(r.owner)
        return tuple(seen)

    @property
    def flexures(self) -> tuple[str, ...]:
        """Flexure names in layout order."""
        return tuple(name for name, _ in self.flexure_kinds)

    def shape(self, sag: float = ARC_SAG):
        """Shapely union of all regions [m] (a Polygon for a valid profile)."""
        return _joined(_grown(self.regions, sag))

    def area(self, sag: float = ARC_SAG) -> float:
        """Area of the profile (union of the regions) [m^2]."""
        return float(unary_union([r.polygon(sag) for r in self.regions]).area)


def _grown(regions, sag: float) -> list:
    """Each region's polygon grown by :data:`CONNECT_TOLERANCE` (mitred): regions that closer count as
    joined."""
    return [r.polygon(sag).buffer(CONNECT_TOLERANCE, join_style="mitre") for r in regions]


def _joined(grown: list):
    """The union of grown region polygons, shrunk back by :data:`CONNECT_TOLERANCE`."""
    return unary_union(grown).buffer(-CONNECT_TOLERANCE, join_style="mitre")


# --------------------------------------------------------------------------------------- building


def _in_plate(solid, b: float) -> bool:
    return abs(solid.z0 + 0.5 * b) <= PLATE_TOLERANCE and abs(solid.z1 - 0.5 * b) <= PLATE_TOLERANCE


def _tuple3(a) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.asarray(a, dtype=float).ravel()[:3])


def _tuple33(a) -> tuple[tuple[float, float, float], ...]:
    return tuple(_tuple3(row) for row in np.asarray(a, dtype=float))


def _outline(solid) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in solid.outline)


def _part_regions(layout: Layout, rho: float, masses: bool = True):
    """Regions, lumped masses and pads of the parts (``masses=False``: the regions only; the masses and
    the pads' mass properties are left empty)."""
    b = layout.design.plate_thickness
    stacks = {s.tip: s for s in layout.stacks}
    regions, lumped, pads = [], [], []
    for part in layout.parts:
        plate = [s for s in part.solids if _in_plate(s, b)]
        if part.mass is not None or (not plate and part.lumped):
            # Explicit lumped mass, or a part made only of what it carries (a stack's moving end): not plate
            # material. Its footprint is a rigid, massless pad carrying that mass.
            solids = part.solids + tuple(s for s, _ in part.lumped)
            outline = unary_union([Polygon(s.outline) for s in solids])
            if outline.geom_type != "Polygon":
                raise DesignError(part.key, f"lumped-mass part {part.name!r} has a footprint in several pieces")
            name = part.name
            regions.append(Region(name, "pad", part.name, part.key,
                                  tuple((float(x), float(y)) for x, y in outline.exterior.coords[:-1])))
            if not masses:
                continue
            pieces = []
            if part.mass is not None and part.mass > 0.0:
                geo = mass_properties(part.solids, 1.0)
                pieces.append(MassProperties(part.mass, geo.com, geo.inertia * part.mass / geo.mass))
            for solid, mass in part.lumped:
                geo = mass_properties([solid], 1.0)
                pieces.append(MassProperties(mass, geo.com, geo.inertia * mass / geo.mass))
            total = combine(pieces)
            stack = stacks.get(part.name)
            pads.append(RigidPad(part.name, name, float(total.mass), _tuple3(total.com), _tuple33(total.inertia),
                                 _tuple3(stack.direction) if stack is not None else None))
            continue
        if not plate:
            raise DesignError(part.key, f"part {part.name!r} has no material in the plate "
                                        f"(z in [{-0.5 * b:.4g}, {0.5 * b:.4g}] m) and no explicit mass")
        for i, s in enumerate(plate):
            regions.append(Region(part.name if len(plate) == 1 else f"{part.name}[{i}]", "part", part.name, part.key,
                                  _outline(s)))
        if not masses:
            continue
        footprint = unary_union([Polygon(s.outline) for s in plate])
        for s in part.solids:
            if _in_plate(s, b):
                continue
            mp: MassProperties = mass_properties([s], rho)
            clip = Polygon(s.outline).intersection(footprint)
            if clip.area <= 0.0 or clip.geom_type != "Polygon":
                raise DesignError(part.key, f"a solid of part {part.name!r} outside the plate does not sit on "
                                            "the part's plate material (nothing to attach its mass to)")
            lumped.append(LumpedMass(part.name, mp.mass, _tuple3(mp.com), _tuple33(mp.inertia),
                                     tuple((float(x), float(y)) for x, y in clip.exterior.coords[:-1])))
        for solid, mass in part.lumped:
            # A mass the part carries (a stack's moving end pressing on it): attached over the part's face it
            # touches, or over the whole footprint where it only touches an edge.
            geo = mass_properties([solid], 1.0)
            clip = Polygon(solid.outline).buffer(1e-9).intersection(footprint)
            patch = clip if clip.area > 0.0 and clip.geom_type == "Polygon" else footprint
            lumped.append(LumpedMass(part.name, float(mass), _tuple3(geo.com), _tuple33(geo.inertia * mass / geo.mass),
                                     tuple((float(x), float(y)) for x, y in patch.exterior.coords[:-1])))
    return regions, lumped, pads


def _flexure_regions(layout: Layout):
    b = layout.design.plate_thickness
    regions = []
    for f in layout.flexures:
        if f.kind == "circular":
            ax = np.asarray(f.axes[0][:2], dtype=float)
            ax /= np.linalg.norm(ax)
            notch = Notch((float(f.centre[0]), float(f.centre[1])), (float(ax[0]), float(ax[1])),
                          float(f.radius), float(f.thickness))
            regions.append(Region(f.name, "flexure", f.name, f.key, (), notch))
            continue
        plate = [s for s in f.solids if _in_plate(s, b)]
        if not plate:
            raise DesignError(f.key, f"flexure {f.name!r} has no material in the plate")
        for i, s in enumerate(plate):
            regions.append(Region(f.name if len(plate) == 1 else f"{f.name}[{i}]", "flexure", f.name, f.key,
                                  _outline(s)))
    return regions


def material_regions(layout: Layout) -> tuple[Region, ...]:
    """The regions of the parts and the flexures (roles ``part``, ``pad``, ``flexure``): those of
    :func:`plate_profile` without the frame anchors, which only the full profile needs (finding them
    unites every region's polygon, the costly step); what an elastic part's cache key is made of."""
    return tuple(_part_regions(layout, layout.design.material.resolve().density, masses=False)[0]) + tuple(
        _flexure_regions(layout))


def plate_profile(layout: Layout, check: bool = True) -> PlateProfile:
    """The plate profile of a layout (see the module docstring); checked by :func:`check_profile`.

    Parameters
    ----------
    layout : stagesim.layout.Layout
    check : bool
        Run :func:`check_profile` (False: the caller checks it before it meshes anything).

    Returns
    -------
    PlateProfile

    Raises
    ------
    DesignError
        A part without plate material, a profile that is not one connected body, a notch end that no
        material backs (key, value and unit in the message).
    """
    material = layout.design.material.resolve()
    b = layout.design.plate_thickness
    parts, masses, pads = _part_regions(layout, material.density)
    regions = list(parts) + _flexure_regions(layout)
    # Frame blocks that anchor plate material (pivots, guide supports). A block touching no moving
    # material (the stack's base block: the stack body between is not plate) is left out: the frame
    # ring that joins the anchors is not part of the layout, and the stack's ground needs no region.
    moving = unary_union([r.polygon(CHECK_SAG) for r in regions]).buffer(CONNECT_TOLERANCE)
    for i, s in enumerate(layout.frame_solids):
        if _in_plate(s, b) and Polygon(s.outline).intersects(moving):
            regions.append(Region(f"{FRAME}[{i}]", "frame", FRAME, "frame", _outline(s)))
    stacks = tuple(StackSpring(s.name, s.axis_name, s.tip, _tuple3(s.anchor), _tuple3(s.direction),
                               float(s.stiffness), float(s.force_per_volt),
                               (float(s.voltage_range[0]), float(s.voltage_range[1])), s.key)
                   for s in layout.stacks)
    pad_parts = {p.part for p in pads}
    for s in stacks:
        if s.tip not in pad_parts and s.tip not in {r.owner for r in parts}:
            raise DesignError(s.key, f"stack {s.name!r} pushes on {s.tip!r}, which is not in the plate")
    profile = PlateProfile(tuple(regions), float(b), material, tuple(masses), tuple(pads), stacks,
                           tuple(layout.sensors), tuple((f.name, f.kind) for f in layout.flexures))
    if check:
        check_profile(profile)
    return profile


# --------------------------------------------------------------------------------------- checks


def check_profile(profile: PlateProfile) -> None:
    """Raise :class:`DesignError` unless the profile is one connected body with backed notch ends.

    Also every polygon must be simple with positive area and every notch must have 0 < t < 2R.

    A notch whose end line (length t + 2R) is not fully covered by neighbouring material would end in
    two zero-angle cusps (the flanks are tangent to the end line there): no mesh can resolve them and no
    machine can cut them.
    """
    for r in profile.regions:
        if r.notch is not None:
            n = r.notch
            if not (n.radius > 0.0 and 0.0 < n.thickness < 2.0 * n.radius):
                raise DesignError(f"{r.key}.thickness", f"notch {r.owner!r}: t = {n.thickness!r} m must lie in "
                                                        f"(0, 2R) with R = {n.radius!r} m > 0")
            continue
        poly = Polygon(r.outline)
        if len(r.outline) < 3 or not poly.is_valid or poly.area <= 0.0:
            raise DesignError(r.key, f"region {r.name!r} is not a simple polygon of positive area "
                                     f"(area {poly.area:.4g} m^2, {len(r.outline)} vertices)")
    grown = _grown(profile.regions, CHECK_SAG)
    shape = _joined(grown)
    if shape.geom_type != "Polygon":
        pieces = sorted(shape.geoms, key=lambda g: -g.area)
        lonely = [r.name for r in profile.regions if not r.polygon(CHECK_SAG).intersects(pieces[0].buffer(CONNECT_TOLERANCE))]
        raise DesignError(
            "profile",
            f"the plate is not one connected body: {len(pieces)} pieces (largest {pieces[0].area:.4g} m^2); "
            f"not joined to it: {', '.join(lonely[:6])}{' ...' if len(lonely) > 6 else ''}",
        )
    # A notch's end lines lie on the boundary of its own polygon: only the regions whose grown boxes meet
    # its grown box can back them (the union of the others is the same there).
    boxes = shapely.bounds(grown)
    for k, region in enumerate(profile.regions):
        if region.notch is None:
            continue
        lo_x, lo_y, hi_x, hi_y = boxes[k]
        near = (boxes[:, 0] <= hi_x) & (boxes[:, 2] >= lo_x) & (boxes[:, 1] <= hi_y) & (boxes[:, 3] >= lo_y)
        near[k] = False
        others = unary_union([grown[i] for i in np.flatnonzero(near)])
        for start, end in region.notch.end_segments():
            line = LineString([start, end])
            missing = line.length - line.intersection(others).length
            if missing > 2.0 * CONNECT_TOLERANCE:
                raise DesignError(
                    f"{region.key}.radius",
                    f"notch {region.owner!r}: {missing:.4g} m of its {line.length:.4g} m end line at "
                    f"({0.5 * (start[0] + end[0]):.4g}, {0.5 * (start[1] + end[1]):.4g}) m is not backed by "
                    f"material (R = {region.notch.radius:.4g} m, t = {region.notch.thickness:.4g} m); "
                    "its flanks would end in zero-angle cusps",
                )
