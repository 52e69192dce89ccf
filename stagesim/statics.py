"""Statics of a stage design: travel, stiffness seen by the stacks, amplification, stresses.

Linear statics on the constrained model (:class:`stagesim.linear.LinearSystem`), one load case per
declared axis (its stack over its full voltage range, the other stacks at rest) and one with every axis
at full stroke: the stack's blocked force k_piezo dL0 V / V_rated acts against the stack's own spring and
the structure, which is exactly the loaded-stroke relation of Yong et al. 2009, Eq. (1):
dL = k_piezo / (k_s + k_piezo) dL0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np

from stagesim.blas import single_blas_thread
from stagesim.exceptions import AnalysisError
from stagesim.flexures.stress import (beam_stations, check_sections, notch_stations, notch_stress_concentration,
                                      sections_max_stress)
from stagesim.linear import site_displacement_map
from stagesim.mjcf import flexure_deformation_rows
from stagesim.stage import Stage

__all__ = ["AxisStatics", "StaticsResult", "compute_statics", "flexure_stresses"]


@dataclass(frozen=True)
class AxisStatics:
    """Statics of one axis driven over its stack's full voltage range, the other stacks at rest.

    Attributes
    ----------
    travel : float
        Platform displacement along the axis at the sensor target [m].
    stack_stroke : float
        Extension of the loaded stack [m].
    structure_stiffness : float
        k_s: stiffness the stack pushes against (everything but its own spring) [N/m].
    structure_stiffness_ratio : float
        k_s / k_piezo [-].
    amplification_effective : float
        travel / stack_stroke [-].
    cross_axis_ratio : float
        Largest |displacement of another axis| / travel at full stroke [-], each along its ideal axis of
        motion at its sensor target (the mechanism's coupling; a misaligned sensor adds to the *measured*
        coupling, which :mod:`stagesim.sweep` reports); 0 for a one-axis stage.
    """

    travel: float
    stack_stroke: float
    structure_stiffness: float
    structure_stiffness_ratio: float
    amplification_effective: float
    cross_axis_ratio: float


@dataclass(frozen=True)
class StaticsResult:
    """Statics of every axis and the stress check.

    Attributes
    ----------
    axes : dict of str -> AxisStatics
        By axis name, in the design file's order.
    max_stress : float
        Largest normal stress over all flexures and load cases (each axis alone and all at full stroke) [Pa].
    critical_flexure : str
        Flexure where `max_stress` occurs.
    min_safety_factor_yield, min_safety_factor_fatigue : float
        Yield and fatigue strength over `max_stress` [-]; fatigue taken as fully reversed at the peak
        stress (conservative for 0-100 V scans, which load each flexure one way).
    flexure_stress : dict of str -> float
        Largest stress in each flexure [Pa].
    """

    axes: dict
    max_stress: float
    critical_flexure: str
    min_safety_factor_yield: float
    min_safety_factor_fatigue: float
    flexure_stress: dict

    def to_json(self) -> dict:
        """The CLI's JSON object (unit-suffixed keys)."""
        ax = self.axes
        return {
            "travel_m": {k: v.travel for k, v in ax.items()},
            "stack_stroke_m": {k: v.stack_stroke for k, v in ax.items()},
            "structure_stiffness_n_per_m": {k: v.structure_stiffness for k, v in ax.items()},
            "structure_stiffness_ratio": {k: v.structure_stiffness_ratio for k, v in ax.items()},
            "amplification_effective": {k: v.amplification_effective for k, v in ax.items()},
            "cross_axis_ratio": {k: v.cross_axis_ratio for k, v in ax.items()},
            "max_stress_pa": self.max_stress,
            "min_safety_factor_yield": self.min_safety_factor_yield,
            "min_safety_factor_fatigue": self.min_safety_factor_fatigue,
            "critical_flexure": self.critical_flexure,
        }


def flexure_deformation_maps(stage: Stage) -> dict[str, np.ndarray]:
    """(6, nv) map from joint displacement to each flexure's deformation in its own frame, by name
    (:func:`stagesim.mjcf.flexure_deformation_rows`): whichever formulation carries the flexure, and
    whether its parts are rigid or elastic."""
    return flexure_deformation_rows(stage.model, stage.info, stage.layout, stage.linear.reference)


def flexure_stresses(stage: Stage, q: np.ndarray, maps: dict | None = None) -> dict:
    """Largest normal stress in every flexure for joint displacement `q` [Pa].

    `q` (nv,) gives a float per flexure; (nv, k), k load cases as columns, a (k,) array per flexure.
    `maps` from :func:`flexure_deformation_maps` (computed if not given).
    """
    q = np.asarray(q, dtype=float)
    if q.ndim > 2:
        raise ValueError(f"q must have shape (nv,) or (nv, k), got shape {q.shape}")
    single = q.ndim == 1
    peak = _peak_stresses(stage, q[:, None] if single else q, maps)
    return {name: float(s[0]) for name, s in peak.items()} if single else peak


def _peak_stresses(stage: Stage, cases: np.ndarray, maps: dict | None) -> dict:
    """:func:`flexure_stresses` of the load cases `cases` (nv, k): a (k,) array per flexure name [Pa]."""
    maps = flexure_deformation_maps(stage) if maps is None else maps
    flexures = stage.layout.flexures
    if not flexures:
        return {}
    rows, sections = _stress_sections(flexures, maps)
    # Deformation of every flexure (one matrix product per flexure, as maps[name] @ cases), then every
    # section's stress at once, with the same operations as notch_max_stress / beam_max_stress of one.
    local = np.matmul(np.stack(rows), cases)  # (flexures, 6, k)
    try:
        stress = sections_max_stress(_section_loads(local, sections), sections.x, sections.h, sections.depth,
                                     sections.kt, sections.counts)
    except ValueError:
        _check_by_station_count(sections)
        raise
    whole, pairs = len(sections.whole), len(sections.pairs)
    peak = np.empty((len(flexures), stress.shape[1]))
    peak[sections.whole] = stress[:whole]
    peak[sections.pairs] = np.maximum(stress[whole:whole + pairs], stress[whole + pairs:])  # max is exact
    out: dict[str, np.ndarray] = {}
    for flex, s in zip(flexures, peak):
        out[flex.name] = np.maximum(out[flex.name], s) if flex.name in out else s
    return out


class _Sections(NamedTuple):
    """The sections whose stress is checked: whole flexures (notches, leaves), then the leaves of the pairs
    at +s/2, then those at -s/2 along the pair's y axis.

    Attributes
    ----------
    whole, pairs : list of int
        Index in the layout of each whole flexure, of each pair.
    stiffness : (whole + pairs, 6) float
        Diagonal stiffness in the flexure frame [N/m, N m/rad]: each whole flexure's, then one leaf's of
        each pair.
    half : (pairs,) float
        s/2 of each pair [m].
    x, h : (m,) float
        Stations from each section's centre and the thickness there [m], section after section.
    depth, kt : (whole + 2 pairs,) float
        b [m] and the bending stress-concentration factor [-] of each section.
    counts : list of int
        Number of stations of each section.
    layout_order : list of int
        The sections in the layout's order (a pair's +s/2 leaf, then its -s/2 leaf).
    """

    whole: list
    pairs: list
    stiffness: np.ndarray
    half: np.ndarray
    x: np.ndarray
    h: np.ndarray
    depth: np.ndarray
    kt: np.ndarray
    counts: list
    layout_order: list


class _Flexure(NamedTuple):
    """What the stress check needs of one notch or leaf (`half` = 0), or of one leaf pair (`half` = s/2 [m],
    `stiffness` one leaf's)."""

    index: int
    stiffness: tuple
    x: np.ndarray
    h: np.ndarray
    depth: float
    kt: float
    half: float


def _stress_sections(flexures, maps: dict) -> tuple[list, _Sections]:
    """The deformation map of each of a layout's flexures (``maps[name]``) and their sections, flexure by
    flexure in the layout's order (the order of the geometry checks)."""
    rows, whole, pairs, order = [], [], [], []
    for i, flex in enumerate(flexures):
        rows.append(maps[flex.name])
        if flex.kind == "circular":
            x, h = notch_stations(flex.radius, flex.thickness)
            kt = notch_stress_concentration(flex.radius, flex.thickness)
            order.append(("whole", len(whole)))
            whole.append(_Flexure(i, _diagonal(flex.stiffness), x, h, flex.depth, kt, 0.0))
        elif flex.kind == "beam":
            x, h = beam_stations(flex.span, flex.thickness)
            order.append(("whole", len(whole)))
            whole.append(_Flexure(i, _diagonal(flex.stiffness), x, h, flex.depth, 1.0, 0.0))
        else:
            leaf = _diagonal(flex.links()[0][2])  # one leaf's stiffness (its model's)
            x, h = beam_stations(flex.span, flex.thickness)
            order += [("plus", len(pairs)), ("minus", len(pairs))]
            pairs.append(_Flexure(i, leaf, x, h, flex.depth, 1.0, 0.5 * flex.spacing))
    start = {"whole": 0, "plus": len(whole), "minus": len(whole) + len(pairs)}
    sections = whole + pairs + pairs  # each pair twice: its leaf at +s/2, then at -s/2
    return rows, _Sections(
        whole=[f.index for f in whole], pairs=[f.index for f in pairs],
        stiffness=np.array([f.stiffness for f in whole + pairs], dtype=float),
        half=np.array([f.half for f in pairs], dtype=float),
        x=np.concatenate([f.x for f in sections]), h=np.concatenate([f.h for f in sections]),
        depth=np.array([f.depth for f in sections], dtype=float), kt=np.array([f.kt for f in sections], dtype=float),
        counts=[len(f.x) for f in sections], layout_order=[start[kind] + j for kind, j in order],
    )


def _diagonal(k) -> tuple:
    """The six diagonal entries of a FlexureStiffness, in DOF order."""
    return (k.x, k.y, k.z, k.rx, k.ry, k.rz)


def _section_loads(local: np.ndarray, sections: _Sections) -> np.ndarray:
    """(sections, 6, k) centre loads [N, N m] of the sections from their flexures' deformation `local`
    (flexures, 6, k): K d, elementwise.

    A leaf at offset r along the pair's y axis deforms as u_leaf = u + theta x (0, r, 0): its x and z
    displacements pick up -theta_z r and +theta_x r.
    """
    K = sections.stiffness[:, :, None]
    whole = len(sections.whole)
    pair = local[sections.pairs]  # (pairs, 6, k)
    leaves = []
    for r in (sections.half[:, None], -sections.half[:, None]):
        d = pair.copy()
        d[:, 0] -= pair[:, 5] * r
        d[:, 2] += pair[:, 3] * r
        leaves.append(K[whole:] * d)
    return np.concatenate([K[:whole] * local[sections.whole]] + leaves)


def _check_by_station_count(sections: _Sections) -> None:
    """The section checks (:func:`stagesim.flexures.stress.check_sections`) on the groups of sections with the
    same number of stations, in the order the layout gives them: the ValueError of the first group that
    fails, as when the groups were evaluated one after another."""
    first = np.cumsum(sections.counts) - sections.counts
    groups: dict[int, list[int]] = {}
    for i in sections.layout_order:
        groups.setdefault(sections.counts[i], []).append(i)
    for group in groups.values():
        check_sections(sections.depth[group], np.concatenate([sections.h[first[i]:first[i] + sections.counts[i]]
                                                              for i in group]), sections.kt[group])


def compute_statics(stage: Stage) -> StaticsResult:
    """Statics of a stage built from a design (see :class:`StaticsResult`), on one BLAS thread (as
    :func:`stagesim.linear.linear_system`)."""
    with single_blas_thread():
        return _compute_statics(stage)


def _compute_statics(stage: Stage) -> StaticsResult:
    if stage.design is None or stage.layout is None:
        raise AnalysisError("statics needs a design file (stresses and stack data are not in MJCF)")
    model, lin, design = stage.model, stage.linear, stage.design
    data = lin.reference
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
    sensors = {a.name: site_displacement_map(model, data, a.site, a.direction) for a in stage.axes}
    T = lin.basis
    Kr = lin.reduce(lin.stiffness)  # T^T K T, the same for every axis's stroke
    results, cases = {}, []
    for axis in stage.axes:
        stack = stage.layout.stack(axis.stack)
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, axis.actuator)
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, axis.joint)
        if aid < 0 or jid < 0:
            raise AnalysisError(f"axis {axis.name!r}: the model has no actuator {axis.actuator!r} or joint "
                                f"{axis.joint!r}")
        lo, hi = stack.voltage_range
        u = np.zeros(model.nu)
        u[aid] = hi - lo
        q = T @ np.linalg.solve(Kr, T.T @ (lin.actuation @ u))  # lin.static_displacement, Kr reduced once
        cases.append(q)
        dof = model.jnt_dofadr[jid]
        # k_s: remove this stack's own spring (its joint's; the input hinge's element adds to the same
        # diagonal entry), push its tip with a unit force.
        K = lin.stiffness.copy()
        K[dof, dof] -= model.jnt_stiffness[jid]
        unit = np.zeros(model.nv)
        unit[dof] = 1.0
        k_s = 1.0 / lin.static_displacement(unit, K)[dof]
        travel = float(sensors[axis.name] @ q)
        cross = max((abs(float(sensors[o] @ q)) for o in sensors if o != axis.name), default=0.0)
        stroke = float(q[dof])
        results[axis.name] = AxisStatics(
            travel=travel, stack_stroke=stroke, structure_stiffness=float(k_s),
            structure_stiffness_ratio=float(k_s / stack.stiffness),
            amplification_effective=travel / stroke, cross_axis_ratio=cross / abs(travel),
        )
    cases.append(sum(cases))
    per_case = _peak_stresses(stage, np.column_stack(cases), flexure_deformation_maps(stage))
    stress = dict(zip(per_case, np.array(list(per_case.values())).max(axis=1).tolist())) if per_case else {}
    critical = max(stress, key=stress.get)
    material = design.material.resolve()
    return StaticsResult(
        axes=results, max_stress=stress[critical], critical_flexure=critical,
        min_safety_factor_yield=material.yield_strength / stress[critical],
        min_safety_factor_fatigue=material.fatigue_strength / stress[critical], flexure_stress=stress,
    )
