"""Statics of a stage design: travel, stiffness seen by the stacks, amplification, stresses.

Linear statics on the constrained model (:class:`stagesim.linear.LinearSystem`), one load case per
declared axis (its stack over its full voltage range, the other stacks at rest) and one with every axis
at full stroke: the stack's blocked force k_piezo dL0 V / V_rated acts against the stack's own spring and
the structure, which is exactly the loaded-stroke relation of Yong et al. 2009, Eq. (1):
dL = k_piezo / (k_s + k_piezo) dL0.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stagesim.blas import single_blas_thread
from stagesim.exceptions import AnalysisError
from stagesim.flexures.stress import beam_stations, notch_stations, notch_stress_concentration, section_max_stress_batch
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
    maps = flexure_deformation_maps(stage) if maps is None else maps
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    cases = q[:, None] if single else q
    # One section per notch, per beam and per leaf of a pair, evaluated together in groups of the same
    # station count (the same operations as notch_max_stress / beam_max_stress, one flexure at a time).
    sections: dict[int, list] = {}  # station count -> [(flexure, loads, x, h, b, kt)]
    for flex in stage.layout.flexures:
        local = maps[flex.name] @ cases  # (6, k)
        if flex.kind == "circular":
            x, h = notch_stations(flex.radius, flex.thickness)
            kt = notch_stress_concentration(flex.radius, flex.thickness)
            sections.setdefault(len(x), []).append(
                (flex.name, flex.stiffness.as_array()[:, None] * local, x, h, flex.depth, kt))
        elif flex.kind == "beam":
            x, h = beam_stations(flex.span, flex.thickness)
            sections.setdefault(len(x), []).append(
                (flex.name, flex.stiffness.as_array()[:, None] * local, x, h, flex.depth, 1.0))
        else:
            leaf = flex.links()[0][2].as_array()[:, None]  # one leaf's stiffness (its model's)
            x, h = beam_stations(flex.span, flex.thickness)
            for r in (0.5 * flex.spacing, -0.5 * flex.spacing):
                # Leaf offset r along the pair's y axis: u_leaf = u + theta x (0, r, 0).
                d = local.copy()
                d[0] -= local[5] * r
                d[2] += local[3] * r
                sections.setdefault(len(x), []).append((flex.name, leaf * d, x, h, flex.depth, 1.0))
    peak: dict[str, np.ndarray] = {}
    for group in sections.values():
        names, loads, x, h, b, kt = zip(*group)
        stress = section_max_stress_batch(np.stack(loads), np.stack(x), np.stack(h), np.array(b), np.array(kt))
        for name, s in zip(names, stress):
            peak[name] = np.maximum(peak[name], s) if name in peak else s
    return {flex.name: float(peak[flex.name][0]) if single else peak[flex.name] for flex in stage.layout.flexures}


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
        q = lin.static_displacement(lin.actuation @ u)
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
    per_case = flexure_stresses(stage, np.column_stack(cases), flexure_deformation_maps(stage))
    stress = {name: float(np.max(s)) for name, s in per_case.items()}
    critical = max(stress, key=stress.get)
    material = design.material.resolve()
    return StaticsResult(
        axes=results, max_stress=stress[critical], critical_flexure=critical,
        min_safety_factor_yield=material.yield_strength / stress[critical],
        min_safety_factor_fatigue=material.fatigue_strength / stress[critical], flexure_stress=stress,
    )
