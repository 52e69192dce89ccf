"""Solid geometry of parts: trimesh prisms (visual meshes) and their exact mass properties."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import trimesh
from shapely.geometry import Polygon

from stagesim.layout import Solid

__all__ = ["MassProperties", "solid_mesh", "mass_properties", "combine"]


@dataclass(frozen=True)
class MassProperties:
    """Mass [kg], centre of mass (3,) [m] and inertia (3, 3) about the centre of mass [kg m^2], world axes."""

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def scaled(self, factor: float) -> "MassProperties":
        """The same distribution with mass and inertia multiplied by `factor` (a share of a split body)."""
        return MassProperties(self.mass * factor, self.com, self.inertia * factor)


def solid_mesh(solid: Solid) -> trimesh.Trimesh:
    """Watertight mesh of a prism: `solid.outline` extruded from z0 to z1 [m]."""
    mesh = trimesh.creation.extrude_polygon(Polygon(solid.outline), height=solid.z1 - solid.z0)
    mesh.apply_translation([0.0, 0.0, solid.z0])
    return mesh


@functools.lru_cache(maxsize=8192)
def _single(solid: Solid, density: float) -> MassProperties:
    """Exact mass properties of one prism from its outline (Green's theorem), without meshing.

    With the polygon's area A, centroid (cx, cy) and central second moments S_xx = int (y - cy)^2 dA,
    S_yy = int (x - cx)^2 dA, S_xy = int (x - cx)(y - cy) dA, a prism of height h and density rho has
    m = rho A h, centre (cx, cy, (z0 + z1)/2) and, about it,
    I_xx = rho h S_xx + m h^2/12, I_yy = rho h S_yy + m h^2/12, I_zz = rho h (S_xx + S_yy),
    I_xy = -rho h S_xy, I_xz = I_yz = 0. This equals the mesh integral of the extruded solid (trimesh) to
    round-off (~1e-16 relative), an order of magnitude faster than meshing.
    """
    pts = np.asarray(solid.outline, dtype=float)
    origin = pts.mean(axis=0)  # local origin: keeps the polygon sums well conditioned
    x, y = (pts - origin).T
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cross = x * yn - xn * y
    area = 0.5 * cross.sum()
    cx = ((x + xn) * cross).sum() / (6.0 * area)
    cy = ((y + yn) * cross).sum() / (6.0 * area)
    iyy_o = ((y * y + y * yn + yn * yn) * cross).sum() / 12.0  # int y^2 dA about the local origin
    ixx_o = ((x * x + x * xn + xn * xn) * cross).sum() / 12.0  # int x^2 dA
    ixy_o = ((x * yn + 2.0 * x * y + 2.0 * xn * yn + xn * y) * cross).sum() / 24.0  # int x y dA
    if area < 0.0:  # clockwise outline
        area, iyy_o, ixx_o, ixy_o = -area, -iyy_o, -ixx_o, -ixy_o
    s_xx = iyy_o - area * cy * cy
    s_yy = ixx_o - area * cx * cx
    s_xy = ixy_o - area * cx * cy
    h = solid.z1 - solid.z0
    rho_h = density * solid.scale * h
    mass = rho_h * area
    axial = mass * h * h / 12.0
    inertia = np.array([
        [rho_h * s_xx + axial, -rho_h * s_xy, 0.0],
        [-rho_h * s_xy, rho_h * s_yy + axial, 0.0],
        [0.0, 0.0, rho_h * (s_xx + s_yy)],
    ])
    com = np.array([cx + origin[0], cy + origin[1], 0.5 * (solid.z0 + solid.z1)])
    # Memoised (the solids of a stage and of its design-sweep variants repeat): the arrays are shared.
    com.flags.writeable = False
    inertia.flags.writeable = False
    return MassProperties(float(mass), com, inertia)


def combine(items: list[MassProperties]) -> MassProperties:
    """Mass properties of rigidly joined pieces (parallel-axis theorem).

    With masses m_i, centres c_i and central inertias I_i: m = sum m_i, c = sum m_i c_i / m and
    I = sum I_i + tr(D) 1 - D with D = sum m_i d_i d_i^T, d_i = c_i - c. One piece is returned as it is.
    """
    if not items:
        raise ValueError("no pieces to combine")
    if len(items) == 1:
        return items[0]
    m = np.array([p.mass for p in items])
    coms = np.array([p.com for p in items])
    mass = float(m.sum())
    com = m @ coms / mass
    d = coms - com
    spread = (m[:, None] * d).T @ d
    inertia = np.sum([p.inertia for p in items], axis=0) + np.trace(spread) * np.eye(3) - spread
    return MassProperties(mass, com, inertia)


@functools.lru_cache(maxsize=4096)
def _mass_properties(solids: tuple, density: float) -> MassProperties:
    props = combine([_single(s, density) for s in solids])
    # Memoised like _single (a sweep's variants repeat most parts): the arrays are shared, read-only.
    props.com.flags.writeable = False
    props.inertia.flags.writeable = False
    return props


def mass_properties(solids, density: float) -> MassProperties:
    """Mass properties of solids of one material of `density` [kg/m^3] (each at its own `scale`)."""
    return _mass_properties(tuple(solids), float(density))
