"""3-D FE study of one right-circular notch between rigid blocks: FE / ``notch_stiffness`` ratio per DOF.

    python scripts/notch_3d_study.py [--points TR:BD,...] [--quick] [--no-points] [--convergence]
                                     [--same-material [--blocks W:L[:REFINE],...] [--same-points TR:BD,...]]
                                     [--plane-2d TR:W:L,...] [--summary] [--json FILE]

What it computes
----------------
One right-circular notch (radius R, throat t, depth b = plate thickness; bridge x in [0, 2R], centre
(R, 0, 0)) between a clamped block and a rigid block, :func:`stagesim.fea.specimens.notch_specimen`: the
frame block is clamped (every node fixed), the far block is a rigid pad (an explicit-mass part whose nodes
follow one rigid motion exactly, :mod:`stagesim.fea.profile`). The profile (exact circular flanks) is
extruded through b in structured layers of 10-node tetrahedra (:func:`stagesim.fea.mesh.mesh_profile`,
``dim=3``), assembled by :func:`stagesim.fea.model.build_system` (3-D isotropic elasticity, scikit-fem), and
:func:`stagesim.fea.compliance.part_compliance` gives the pad's 6x6 compliance C about the notch centre.
The notch is symmetric about x = R, so C is diagonal there (the script reports the largest normalised
off-diagonal |C_ij| / sqrt(C_ii C_jj)); k_i = 1 / C_ii is compared with
:func:`stagesim.flexures.notch.notch_stiffness` (hinge model ``paros_weisbord``, the default and that of
``models/yong2009.toml``) as ratio_i = k_FE / k_closed.

Frame (``docs/theory.md`` §1, ``notch_stiffness``): x along the hinge, y across t (in-plane compliant
direction), z along b (plate normal). rz is the hinge rotation, ry the out-of-plane bending
(E b^3 / (12 I1), I1 = int dx/h), z the out-of-plane translation (E-B int x^2/h + Timoshenko shear 6/5),
rx the torsion (St-Venant + restrained-warping term, ``torsion_stiffness_restrained``).

Same-material blocks (``--same-material``, pivot point): :func:`stagesim.fea.specimens.notch_elastic_specimen`,
the notch between elastic blocks ``block`` (3R) long and ``width`` wide, clamped / loaded through a rigid pad at
their far ends: C_2. The blocks alone with the notch face rigid
(:func:`stagesim.fea.specimens.block_face_specimen`, the interface of a condensed elastic part,
:mod:`stagesim.fea.condense`): C_root, C_tip. In series with rigid interfaces the chain would have
C_2 = C_root + C_notch + C_tip (all 6x6 about the notch centre); the effective notch compliance
C_eff = C_2 - C_root - C_tip holds the notch and its root zones (the end faces not rigid), and
k_eff,i / k_closed,i is what a lumped notch spring between condensed elastic parts would need.
Block sets ``--blocks width_w:length_R[:refine]``: width in units of t + 2R (the notch's end line), length in
R (default 1:3,2:3); ``--same-points`` runs them at other (t/R, b/(2R)) points. ``--plane-2d`` does the same in
2-D plane stress (x, y, rz only; :func:`same_material_2d`), cheap enough for a sweep of the block width.

Points: (t/R, b/(2R)) with R = 3 mm; pivot of ``models/yong2009.toml``: t = 1.39 mm, b = 12.8 mm
(t/R = 0.4633, b/(2R) = 2.133).
Mesh (:func:`mesh_for`): n = 4 P2 tetrahedra across the throat (element size h(s)/n along the neck,
grading 0.2 outside, cap ``part_size`` = R/2), layers through b of about t (ceil(b / t), clipped to
[6, 24]). Convergence: the pivot point at ``MeshSettings.refined(1.5)``, change of every ratio. (A probe of
the pivot from n = 3, 7 layers, 8 k unknowns to n = 8, 20 layers, 116 k unknowns moved every ratio by
< 0.5 % beyond n = 4, 10 layers.)

Material: Al 7075-T6 as in the stage, E = 72 GPa, nu = 0.33 (only the geometry ratios and nu matter).
One thread (gmsh, assembly, MKL/PARDISO); one solve at a time. Results are merged into
``scripts/notch_3d_study.json`` after every solve (re-running a point replaces it); ``--summary`` prints
the tables and fits from that file without any FE.

Fits. :func:`fits`: descriptive factors on the rigid-block ratios, 1/(1 + a (b/(2R))^p [(t/R)^q]), and for z
the shear term scaled by s. :func:`fit_root_zone`: the same-material root zone as an addition dI to
I1 = int dx/h (each notch end adds dI/2), k_ry = E b^3 / (12 (I1 + dI)) with dI = c (t/R)^q, and
k_z = 1 / (12/(E b^3) (int x^2/h + R^2 dI_ry) + (6/5)(I1 + dI_s)/(G b)) with dI_s = c_s + d_s (R/b)^2,
fitted to the points of one block width (2 (t + 2R)); :func:`root_zone_terms` gives dI per point.

References
----------
J. M. Paros, L. Weisbord, "How to design flexure hinges", Machine Design 37 (1965) 151-156.
N. Lobontiu, *Compliant Mechanisms: Design of Flexure Hinges*, CRC Press 2002, ch. 2.
S. P. Timoshenko, J. N. Goodier, *Theory of Elasticity*, 3rd ed., McGraw-Hill 1970 (deep beams, end effects).
``/work/shared/reference/flexure-equations.md`` §1.1-1.7; ``docs/theory.md`` §2-4; ``scripts/leaf_3d_study.py``.
All quantities SI.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/ is not a package
import study_env  # noqa: E402  (before numpy: one thread for MKL, OpenMP and BLAS; MKL for pypardiso)

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

ROOT = study_env.ROOT

import numpy as np  # noqa: E402

import stagesim.fea.specimens as specimens  # noqa: E402
from stagesim.fea.compliance import part_compliance  # noqa: E402
from stagesim.fea.mesh import MeshSettings, mesh_profile  # noqa: E402
from stagesim.fea.model import FeaSettings, build_system  # noqa: E402
from stagesim.fea.profile import plate_profile  # noqa: E402
from stagesim.fea.solver import available_solver  # noqa: E402
from stagesim.flexures import notch as nf  # noqa: E402

E_PA = 72e9
NU = 0.33
RADIUS_M = 0.003
PIVOT_T_M = 0.00139
PIVOT_B_M = 0.0128
PIVOT = (PIVOT_T_M / RADIUS_M, PIVOT_B_M / (2.0 * RADIUS_M))
HINGE_MODEL = "paros_weisbord"
DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: Default points (t/R, b/(2R)), in the order run: the pivot, t/R at the pivot's b, b at the pivot's t/R,
#: then corners.
DEFAULT_POINTS = (PIVOT, (0.2, PIVOT[1]), (0.8, PIVOT[1]), (PIVOT[0], 0.5), (PIVOT[0], 1.0), (PIVOT[0], 4.0),
                  (0.8, 0.5), (0.2, 1.0), (0.8, 4.0), (0.2, 4.0))
ELEMENTS_ACROSS = 4
LAYER_HEIGHT_T = 1.0
LAYERS_MIN, LAYERS_MAX = 6, 24
REFINE_FACTOR = 1.5
GRADING = 0.2
PART_SIZE_R = 0.5
#: Same-material blocks: length in R, widths in (t + 2R), far pad / clamp length in R.
BLOCK_R = 3.0
BLOCK_WIDTHS_W = (1.0, 2.0)
END_R = 1.0
#: Blocks of the per-end root-face fit (fit_root_face), in (t + 2R): the width with the full (t/R, b/2R) cross.
ROOT_FACE_WIDTH_W = 2.0
#: t/R above which fit_root_face continues its power law with a second exponent (stubby notches).
STUBBY_FROM = 0.8
JSON_PATH = ROOT / "scripts" / "notch_3d_study.json"


# ------------------------------------------------------------------------------------------ closed forms


def closed_vector(E: float, nu: float, b: float, R: float, t: float) -> np.ndarray:
    """notch_stiffness (model HINGE_MODEL) as (x, y, z, rx, ry, rz) [N/m, N m/rad]."""
    k = nf.notch_stiffness(E, nu, b, R, t, HINGE_MODEL)
    return np.array([k.x, k.y, k.z, k.rx, k.ry, k.rz])


def closed_parts(E: float, nu: float, b: float, R: float, t: float) -> dict:
    """Terms of the out-of-plane and torsion closed forms (compliances [m/N], [rad/(N m)]; stiffness [N m/rad])."""
    G = E / (2.0 * (1.0 + nu))
    cs = nf.shear_compliance(G, b, R, t)
    cz = nf.out_of_plane_translation_compliance(E, G, b, R, t)
    lateral = nf.centre_lateral_bending_compliance(E, b, R, t) + cs
    return {"I1": nf.axial_integral(R, t), "z_bending_compliance": cz - cs, "z_shear_compliance": cs,
            "z_shear_share": cs / cz, "rx_saint_venant": nf.torsion_stiffness_saint_venant(G, b, R, t),
            "rx_warping": (b * b / 12.0) / lateral}


# ------------------------------------------------------------------------------------------ FE


def mesh_for(R: float, t: float, b: float) -> MeshSettings:
    """The study's base mesh for a notch (module docstring)."""
    layers = int(min(LAYERS_MAX, max(LAYERS_MIN, math.ceil(b / (LAYER_HEIGHT_T * t) - 1e-9))))
    return MeshSettings(elements_across=ELEMENTS_ACROSS, part_size=PART_SIZE_R * R, grading=GRADING, layers=layers)


_reset_peak_rss = study_env.reset_peak_rss
_peak_rss_mb = study_env.peak_rss_mb


def compliance_of(layout, mesh: MeshSettings, point) -> dict:
    """6x6 compliance of ``specimens.TIP`` about `point` [m], with sizes, wall times and memory."""
    settings = FeaSettings(analysis="3d", mesh=mesh, n_modes=1, threads=1, solver="auto")
    gc.collect()
    isolated = _reset_peak_rss()
    t0 = time.perf_counter()
    profile = plate_profile(layout)
    pm = mesh_profile(profile, mesh, dim=3, threads=1)
    t1 = time.perf_counter()
    system = build_system(profile, pm, settings)
    t2 = time.perf_counter()
    C = part_compliance(system, specimens.TIP, point)
    t3 = time.perf_counter()
    n_dofs, n_el = int(system.n_dofs), int(pm.n_elements)
    del system, pm
    gc.collect()
    return {"C": C, "n_dofs": n_dofs, "n_elements": n_el,
            "mesh": {"elements_across": mesh.elements_across, "layers": mesh.layers, "grading": mesh.grading,
                     "part_size_m": mesh.part_size},
            "wall_s": {"mesh": t1 - t0, "assemble": t2 - t1, "solve": t3 - t2, "total": t3 - t0},
            "peak_rss_mb": _peak_rss_mb(), "peak_rss_isolated": isolated}


def _offdiag(C: np.ndarray) -> float:
    d = np.sqrt(np.abs(np.diag(C)))
    return float(np.abs(C / np.outer(d, d) - np.eye(6)).max())


def point_key(t_over_r: float, b_over_2r: float, refine: float = 1.0) -> str:
    return f"tR={t_over_r:.4f}_bD={b_over_2r:.4f}" + ("" if refine == 1.0 else f"_refine={refine:g}")


def fe_point(t_over_r: float, b_over_2r: float, refine: float = 1.0, E: float = E_PA, nu: float = NU,
             R: float = RADIUS_M) -> dict:
    """FE stiffness of one notch between rigid blocks at its centre and its ratio to the closed forms."""
    t, b = t_over_r * R, b_over_2r * 2.0 * R
    mesh = mesh_for(R, t, b)
    if refine != 1.0:
        mesh = mesh.refined(refine)
    res = compliance_of(specimens.notch_specimen(E, nu, b, R, t), mesh, (R, 0.0, 0.0))
    C = res.pop("C")
    k_fe = 1.0 / np.diag(C)
    k_stiff = np.diag(np.linalg.inv(C))  # diagonal of the FE stiffness matrix (= k_fe when C is diagonal)
    k_cf = closed_vector(E, nu, b, R, t)
    return {"key": point_key(t_over_r, b_over_2r, refine), "kind": "rigid_blocks", "refine": refine,
            "t_over_R": t_over_r, "b_over_2R": b_over_2r, "b_over_t": b / t, "R_m": R, "t_m": t, "b_m": b,
            "E_pa": E, "nu": nu, **res,
            "ratio": dict(zip(DOFS, (k_fe / k_cf).tolist())),
            "ratio_stiffness_diagonal": dict(zip(DOFS, (k_stiff / k_cf).tolist())),
            "k_fe": dict(zip(DOFS, k_fe.tolist())), "k_closed": dict(zip(DOFS, k_cf.tolist())),
            "closed_terms": closed_parts(E, nu, b, R, t),
            "max_offdiag_rel": _offdiag(C), "C_fe": C.tolist()}


def same_material_point(t_over_r: float, b_over_2r: float, width_w: float, rigid: dict | None = None,
                        block_r: float = BLOCK_R, refine: float = 1.0, E: float = E_PA, nu: float = NU,
                        R: float = RADIUS_M, progress=None) -> dict:
    """Notch between same-material blocks, and the blocks alone with a rigid notch face (module docstring).

    width_w: block width in units of t + 2R [-]; block_r: block length in units of R [-]; refine: mesh factor.
    """
    t, b = t_over_r * R, b_over_2r * 2.0 * R
    w = t + 2.0 * R
    geo = {"block": block_r * R, "width": width_w * w, "end": END_R * R}
    mesh = mesh_for(R, t, b)
    if refine != 1.0:
        mesh = mesh.refined(refine)
    centre = (R, 0.0, 0.0)
    full = compliance_of(specimens.notch_elastic_specimen(E, nu, b, R, t, **geo), mesh, centre)
    if progress:
        progress(f"  notch + blocks: {full['n_dofs']} dofs, {full['wall_s']['total']:.1f} s")
    # the blocks alone: no notch size field, so cap the size at the notch's element size near its ends
    bmesh = MeshSettings(elements_across=ELEMENTS_ACROSS, part_size=0.25 * R / refine, grading=GRADING,
                         layers=mesh.layers)
    sides = {}
    for side in ("root", "tip"):
        sides[side] = compliance_of(specimens.block_face_specimen(E, nu, b, R, t, side, **geo), bmesh, centre)
        if progress:
            progress(f"  {side} block: {sides[side]['n_dofs']} dofs, {sides[side]['wall_s']['total']:.1f} s")
    C2, Cr, Ct = full.pop("C"), sides["root"].pop("C"), sides["tip"].pop("C")
    C_eff = C2 - Cr - Ct
    k_cf = closed_vector(E, nu, b, R, t)
    out = {"key": point_key(t_over_r, b_over_2r, refine) + f"_same_material_width={width_w:g}w_block={block_r:g}R",
           "kind": "same_material", "refine": refine, "block_over_R": block_r,
           "t_over_R": t_over_r, "b_over_2R": b_over_2r, "block_m": geo["block"], "width_m": geo["width"],
           "end_m": geo["end"], "width_over_w": width_w, "full": full, "root_block": sides["root"],
           "tip_block": sides["tip"],
           "ratio_effective": dict(zip(DOFS, (1.0 / np.diag(C_eff) / k_cf).tolist())),
           "ratio_effective_stiffness_diagonal": dict(zip(DOFS, (np.diag(np.linalg.inv(C_eff)) / k_cf).tolist())),
           "ratio_total_chain": dict(zip(DOFS, (1.0 / np.diag(C2) / k_cf).tolist())),
           "block_share_of_chain": dict(zip(DOFS, (np.diag(Cr + Ct) / np.diag(C2)).tolist())),
           "max_offdiag_rel_effective": _offdiag(C_eff),
           "C_full": C2.tolist(), "C_root_block": Cr.tolist(), "C_tip_block": Ct.tolist()}
    if rigid is not None:
        Cn = np.asarray(rigid["C_fe"])
        root_zone = np.diag(C_eff) - np.diag(Cn)
        out["root_zone_over_rigid_notch"] = dict(zip(DOFS, (root_zone / np.diag(Cn)).tolist()))
        out["effective_over_rigid_fe"] = dict(zip(DOFS, (np.diag(Cn) / np.diag(C_eff)).tolist()))
    return out


def same_material_2d(t_over_r: float, width_w: float, block_r: float = BLOCK_R, analysis: str = "plane_stress",
                     elements_across: int = 8, E: float = E_PA, nu: float = NU, R: float = RADIUS_M,
                     b: float = PIVOT_B_M) -> dict:
    """2-D (`analysis`) version of :func:`same_material_point`: in-plane x, y, rz only, plus rigid blocks.

    Cheap; gives the in-plane root-zone (spreading) term against block width. Mesh: `elements_across` P2
    triangles across the throat, grading 0.2, cap R/4 (blocks alone: R/8).
    """
    from stagesim.fea.compliance import part_compliance as pc

    t = t_over_r * R
    w = t + 2.0 * R
    geo = {"block": block_r * R, "width": width_w * w, "end": END_R * R}
    centre = (R, 0.0, 0.0)

    def comp(layout, mesh):
        settings = FeaSettings(analysis=analysis, mesh=mesh, n_modes=1, threads=1, solver="superlu")
        profile = plate_profile(layout)
        system = build_system(profile, mesh_profile(profile, mesh, dim=2, threads=1), settings)
        return pc(system, specimens.TIP, centre), int(system.n_dofs)

    mesh = MeshSettings(elements_across=elements_across, part_size=0.25 * R, grading=0.2)
    bmesh = MeshSettings(elements_across=elements_across, part_size=0.125 * R, grading=0.2)
    t0 = time.perf_counter()
    Cn, _ = comp(specimens.notch_specimen(E, nu, b, R, t), mesh)
    C2, n2 = comp(specimens.notch_elastic_specimen(E, nu, b, R, t, **geo), mesh)
    Cr, _ = comp(specimens.block_face_specimen(E, nu, b, R, t, "root", **geo), bmesh)
    Ct, _ = comp(specimens.block_face_specimen(E, nu, b, R, t, "tip", **geo), bmesh)
    C_eff = C2 - Cr - Ct
    k_cf = closed_vector(E, nu, b, R, t)[[0, 1, 5]]
    dofs = ("x", "y", "rz")
    return {"key": f"2d_{analysis}_tR={t_over_r:.4f}_width={width_w:g}w_block={block_r:g}R",
            "analysis": analysis, "t_over_R": t_over_r, "width_over_w": width_w, "block_over_R": block_r,
            "n_dofs": n2, "ratio_rigid": dict(zip(dofs, (1.0 / np.diag(Cn) / k_cf).tolist())),
            "ratio_effective": dict(zip(dofs, (1.0 / np.diag(C_eff) / k_cf).tolist())),
            "root_zone_over_rigid_notch": dict(zip(dofs, (np.diag(C_eff) / np.diag(Cn) - 1.0).tolist())),
            "root_zone_x_dI": float((C_eff[0, 0] - Cn[0, 0]) * E * b),
            "I1": nf.axial_integral(R, t), "wall_s": time.perf_counter() - t0}


# ------------------------------------------------------------------------------------------ fits


def fits(rows: list[dict], nu: float = NU) -> dict:
    """Candidate closed-form factors on the out-of-plane ratios, least squares in the relative error.

    * ``deep_shear``: z only. Scale the Timoshenko shear term by s (the closed form's 6/5 -> s 6/5), fitted:
      k_z = 1 / (C_b + s C_s). s > 1 says the short deep panel is more shear compliant than 6/5.
    * ``power``: ratio = 1 / (1 + a (b/(2R))^p), a and p fitted per DOF (the beam error grows with depth over
      length); also with t/R: ratio = 1 / (1 + a (b/(2R))^p (t/R)^q).
    """
    from scipy.optimize import least_squares

    out = {}
    if not rows:
        return out
    bd = np.array([r["b_over_2R"] for r in rows])
    tr = np.array([r["t_over_R"] for r in rows])
    for dof in ("z", "ry", "rx", "y", "x", "rz"):
        ra = np.array([r["ratio"][dof] for r in rows])
        entry = {}
        if dof == "z":
            cb = np.array([r["closed_terms"]["z_bending_compliance"] for r in rows])
            cs = np.array([r["closed_terms"]["z_shear_compliance"] for r in rows])
            cfe = 1.0 / np.array([r["k_fe"]["z"] for r in rows])
            # exact per point: s_i = (C_fe - C_b) / C_s
            s_i = (cfe - cb) / cs
            s = least_squares(lambda x: (cb + x[0] * cs) / cfe - 1.0, [1.0]).x[0]
            err = (cb + s * cs) / cfe - 1.0
            entry["deep_shear"] = {"s": float(s), "s_per_point": s_i.tolist(), "max_abs_err_rel": float(np.abs(err).max()),
                                   "rms_err_rel": float(np.sqrt(np.mean(err**2)))}
        if len(rows) >= 3:
            def model_p(x):
                return 1.0 / (1.0 + math.exp(x[0]) * bd ** x[1])
            sol = least_squares(lambda x: model_p(x) / ra - 1.0, [math.log(0.1), 1.0])
            err = model_p(sol.x) / ra - 1.0
            entry["power"] = {"a": math.exp(sol.x[0]), "p": float(sol.x[1]), "max_abs_err_rel": float(np.abs(err).max()),
                              "rms_err_rel": float(np.sqrt(np.mean(err**2)))}
        if len(rows) >= 4 and len(set(tr.tolist())) >= 2:
            def model_q(x):
                return 1.0 / (1.0 + math.exp(x[0]) * bd ** x[1] * tr ** x[2])
            sol = least_squares(lambda x: model_q(x) / ra - 1.0, [math.log(0.1), 1.0, 0.0])
            err = model_q(sol.x) / ra - 1.0
            entry["power_t"] = {"a": math.exp(sol.x[0]), "p": float(sol.x[1]), "q": float(sol.x[2]),
                                "max_abs_err_rel": float(np.abs(err).max()), "rms_err_rel": float(np.sqrt(np.mean(err**2)))}
        out[dof] = entry
    return out


def root_zone_terms(s: dict, rigid: dict, E: float = E_PA, nu: float = NU) -> dict:
    """The root zone as an addition dI [-] to I1 = int dx/h, per DOF, from C_eff - C_notch(rigid FE).

    x: dI = dC_x E b; ry: dI = dC_ry E b^3 / 12; z: dI = dC_z G b / (6/5) (as if all shear). ``pred``: the
    ratios k_eff / k_closed if x's dI is put into the closed forms, I1 -> I1 + dI in x, ry and the z shear term
    (and R^2 dI into int x^2/h), on top of the rigid-block FE ratio.
    """
    R, t_over_r, b = rigid["R_m"], rigid["t_over_R"], rigid["b_m"]
    G = E / (2.0 * (1.0 + nu))
    Cn = np.diag(np.asarray(rigid["C_fe"]))
    C_eff = np.diag(np.asarray(s["C_full"]) - np.asarray(s["C_root_block"]) - np.asarray(s["C_tip_block"]))
    dC = C_eff - Cn
    dI = {"x": dC[0] * E * b, "ry": dC[4] * E * b**3 / 12.0, "z_shear_equiv": dC[2] * G * b / nf.SHEAR_FORM_FACTOR}
    d = dI["x"]
    k_cf = closed_vector(E, nu, b, R, t_over_r * R)
    pred = {"x": 1.0 / ((Cn[0] + d / (E * b)) * k_cf[0]),
            "ry": 1.0 / ((Cn[4] + 12.0 * d / (E * b**3)) * k_cf[4]),
            "z": 1.0 / ((Cn[2] + 12.0 * R**2 * d / (E * b**3) + nf.SHEAR_FORM_FACTOR * d / (G * b)) * k_cf[2])}
    return {"I1": nf.axial_integral(R, t_over_r * R), "dI": dI, "pred_from_dI_x": pred}


def fit_root_zone(data: dict, width_w: float = 2.0, E: float = E_PA, nu: float = NU) -> dict:
    """Closed-form root-zone correction fitted to the same-material points of one block width.

    Model (I1 -> I1 + dI, i.e. each end of the notch adds dI/2 to int dx/h; no rigid-block FE factor):

    * ry: k = E b^3 / (12 (I1 + dI)), dI = c (t/R)^q; fitted with q = 0 and with q free;
    * z:  k = 1 / (12/(E b^3) (int x^2/h + R^2 dI_b) + (6/5)(I1 + dI_s)/(G b)), dI_b the ry value at the point
      (the end rotations under the moment F R), dI_s = c_s + d_s (R/b)^2 fitted (and c_s alone).

    Errors are (model / FE - 1) of k_eff (same-material FE, C_chain - C_blocks).
    """
    from scipy.optimize import least_squares

    pts = [s for s in data.get("same_material", []) if abs(s["width_over_w"] - width_w) < 1e-9
           and s.get("refine", 1.0) == 1.0 and s["block_over_R"] == BLOCK_R]
    if len(pts) < 2:
        return {}
    R = RADIUS_M
    G = E / (2.0 * (1.0 + nu))
    tr = np.array([s["t_over_R"] for s in pts])
    b = np.array([s["b_over_2R"] * 2.0 * R for s in pts])
    I1 = np.array([nf.axial_integral(R, v * R) for v in tr])
    X2 = np.array([nf._x2_over_h_integral(R, v * R) for v in tr])
    k_ry_fe = np.array([s["ratio_effective"]["ry"] for s in pts]) * np.array(
        [closed_vector(E, nu, bb, R, v * R)[4] for v, bb in zip(tr, b)])
    k_z_fe = np.array([s["ratio_effective"]["z"] for s in pts]) * np.array(
        [closed_vector(E, nu, bb, R, v * R)[2] for v, bb in zip(tr, b)])

    def k_ry(dI):
        return E * b**3 / (12.0 * (I1 + dI))

    def k_z(dI_b, dI_s):
        return 1.0 / (12.0 / (E * b**3) * (X2 + R**2 * dI_b) + nf.SHEAR_FORM_FACTOR * (I1 + dI_s) / (G * b))

    out = {"width_over_w": width_w, "points": [[float(a), float(c)] for a, c in zip(tr, b / (2.0 * R))]}
    s0 = least_squares(lambda x: k_ry(x[0]) / k_ry_fe - 1.0, [0.8])
    e0 = k_ry(s0.x[0]) / k_ry_fe - 1.0
    out["ry_const"] = {"dI": float(s0.x[0]), "max_abs_err_rel": float(np.abs(e0).max()), "err": e0.tolist()}
    s1 = least_squares(lambda x: k_ry(x[0] * tr ** x[1]) / k_ry_fe - 1.0, [0.8, 0.0])
    e1 = k_ry(s1.x[0] * tr ** s1.x[1]) / k_ry_fe - 1.0
    out["ry_power"] = {"c": float(s1.x[0]), "q": float(s1.x[1]), "max_abs_err_rel": float(np.abs(e1).max()),
                       "err": e1.tolist()}
    dI_b = s1.x[0] * tr ** s1.x[1]
    s2 = least_squares(lambda x: k_z(dI_b, x[0]) / k_z_fe - 1.0, [0.8])
    e2 = k_z(dI_b, s2.x[0]) / k_z_fe - 1.0
    out["z_const"] = {"dI_s": float(s2.x[0]), "max_abs_err_rel": float(np.abs(e2).max()), "err": e2.tolist()}
    s3 = least_squares(lambda x: k_z(dI_b, x[0] + x[1] * (R / b) ** 2) / k_z_fe - 1.0, [0.5, 3.0])
    e3 = k_z(dI_b, s3.x[0] + s3.x[1] * (R / b) ** 2) / k_z_fe - 1.0
    out["z_depth"] = {"c_s": float(s3.x[0]), "d_s": float(s3.x[1]), "max_abs_err_rel": float(np.abs(e3).max()),
                      "err": e3.tolist()}
    return out


def fit_root_zones(data: dict) -> dict:
    """:func:`fit_root_zone` for every block width with at least three points (block length 3R, base mesh)."""
    widths = sorted({s["width_over_w"] for s in data.get("same_material", [])})
    out = {}
    for w in widths:
        n = sum(1 for s in data["same_material"] if s["width_over_w"] == w and s.get("refine", 1.0) == 1.0
                and s["block_over_R"] == BLOCK_R)
        if n >= 3:
            out[f"{w:g}w"] = fit_root_zone(data, w)
    return out


def root_face_compliance(s: dict, rigid: dict) -> np.ndarray:
    """Per-end root compliance D (6,) at the notch's end face, from one same-material point [m/N, rad/(N m)].

    The chain's excess over its rigid-interface parts, dC = C_chain - C_root_block - C_tip_block - C_notch
    (rigid-block FE), all 6x6 at the notch centre, is split into two equal end compliances, each diagonal
    in the notch frame and located at its end face x = +-R:

        dC = sum_(s = +-1) P(d_s) diag(D) P(d_s)^T,   d_s = (-s R, 0, 0)  (centre minus face),

    with P(d) the rigid-motion transport of :func:`stagesim.flexures.root.transport`; D by least squares
    over the 36 entries (the residual, below 1e-3 of max |dC| at every point, says the form holds).
    """
    from stagesim.flexures.root import transport

    R = rigid["R_m"]
    dC = np.asarray(s["C_full"]) - np.asarray(s["C_root_block"]) - np.asarray(s["C_tip_block"]) - np.asarray(rigid["C_fe"])
    dC = 0.5 * (dC + dC.T)
    basis = []
    for i in range(6):
        E = np.zeros((6, 6))
        E[i, i] = 1.0
        basis.append(sum(transport((-sgn * R, 0.0, 0.0)) @ E @ transport((-sgn * R, 0.0, 0.0)).T for sgn in (1.0, -1.0)))
    A = np.array([B.ravel() for B in basis]).T
    D, *_ = np.linalg.lstsq(A, dC.ravel(), rcond=None)
    return D


def fit_rigid_blocks(data: dict) -> dict:
    """Log-linear fit of the 3-D notch between rigid blocks over the closed forms, per DOF (the factors of
    ``notch_model = "closed_3d"``, :mod:`stagesim.flexures.notch_3d`):

        ln(k_FE / k_closed) = c0 + c1 ln(t/R) + c2 ln(b/2R),

    least squares in the log over the ``rigid_blocks`` rows at the base mesh; with each DOF's largest and
    rms relative error and the fitted ranges of t/R and b/2R."""
    rows = [r for r in data.get("rows", []) if r["kind"] == "rigid_blocks" and r.get("refine", 1.0) == 1.0]
    if len(rows) < 4:
        return {}
    tr = np.array([r["t_over_R"] for r in rows])
    bd = np.array([r["b_over_2R"] for r in rows])
    X = np.column_stack([np.ones_like(tr), np.log(tr), np.log(bd)])
    out = {"form": "ln(k_FE / k_closed) = c0 + c1 ln(t/R) + c2 ln(b/2R)",
           "points": [[float(a), float(c)] for a, c in zip(tr, bd)],
           "t_over_R": [float(tr.min()), float(tr.max())], "b_over_2R": [float(bd.min()), float(bd.max())],
           "fit": {}}
    for dof in DOFS:
        ratio = np.array([r["ratio"][dof] for r in rows])
        c = np.linalg.lstsq(X, np.log(ratio), rcond=None)[0]
        err = np.exp(X @ c) / ratio - 1.0
        out["fit"][dof] = {"c": [float(v) for v in c], "max_abs_err_rel": float(np.abs(err).max()),
                           "rms_err_rel": float(np.sqrt(np.mean(err**2)))}
    return out


def fit_root_face(data: dict, width_w: float = ROOT_FACE_WIDTH_W) -> dict:
    """Power-law fit of the per-end root compliance over the closed-form notch compliance, per DOF.

    ratio_i = D_i / C_closed,i = a_i (t/R)^p_i (b/2R)^q_i, least squares in log ratio over the same-material
    points with t/R <= STUBBY_FROM of blocks `width_w` (t + 2R) wide and 3R long (base mesh), C_closed from
    ``notch_stiffness`` (``paros_weisbord``); above STUBBY_FROM (stubby notches) the law continues from its
    value there as (t/R / STUBBY_FROM)^ps_i, ps_i by least squares in log ratio over the stubby points (the
    base fit, made first, is not changed by them). y is not fitted (its D is small and negative at every
    point: reported, and the model takes 0, :mod:`stagesim.flexures.root`). Also: the largest fit error of
    each range, and the change of D with 4 (t + 2R) wide blocks at the points run with both widths.
    """
    rigid = {(round(r["t_over_R"], 4), round(r["b_over_2R"], 4)): r for r in data.get("rows", [])
             if r["kind"] == "rigid_blocks" and r.get("refine", 1.0) == 1.0}
    per = {}
    for s in data.get("same_material", []):
        key = (round(s["t_over_R"], 4), round(s["b_over_2R"], 4))
        if s.get("refine", 1.0) != 1.0 or s["block_over_R"] != BLOCK_R or key not in rigid:
            continue
        rg = rigid[key]
        closed = np.array([rg["k_closed"][d] for d in DOFS])
        per.setdefault(s["width_over_w"], {})[key] = root_face_compliance(s, rg) * closed
    pts = per.get(width_w, {})
    keys = sorted(k for k in pts if k[0] <= STUBBY_FROM + 1e-9)
    stubby = sorted(k for k in pts if k[0] > STUBBY_FROM + 1e-9)
    if len(keys) < 4:
        return {}
    X = np.array([[1.0, np.log(k[0]), np.log(k[1])] for k in keys])
    out = {"width_over_w": width_w, "block_over_R": BLOCK_R, "points": [list(k) for k in keys + stubby],
           "stubby_from": STUBBY_FROM,
           "ratio": {d: [float(pts[k][i]) for k in keys + stubby] for i, d in enumerate(DOFS)}, "fit": {}}
    wide = per.get(2.0 * width_w, {})
    for i, d in enumerate(DOFS):
        if d == "y":
            continue
        y = np.array([pts[k][i] for k in keys])
        c, *_ = np.linalg.lstsq(X, np.log(y), rcond=None)
        err = np.exp(X @ c) / y - 1.0
        both = [k for k in keys if k in wide]
        fit = {"a": float(np.exp(c[0])), "p": float(c[1]), "q": float(c[2]),
               "max_abs_err_rel": float(np.abs(err).max()),
               "wider_blocks_change": [float(wide[k][i] / pts[k][i] - 1.0) for k in both]}
        if stubby:
            base = np.array([fit["a"] * STUBBY_FROM**fit["p"] * k[1]**fit["q"] for k in stubby])
            u = np.log(np.array([k[0] for k in stubby]) / STUBBY_FROM)
            v = np.log(np.array([pts[k][i] for k in stubby]) / base)
            ps = float(u @ v / (u @ u))
            fit["p_stubby"] = ps
            fit["stubby_max_abs_err_rel"] = float(np.abs(np.exp(ps * u - v) - 1.0).max())
        out["fit"][d] = fit
    return out


# ------------------------------------------------------------------------------------------ storage / CLI


def load_results(path: Path = JSON_PATH) -> dict:
    if path.exists():
        return json.loads(path.read_text())
    return {}


def save_result(entry: dict, section: str, path: Path = JSON_PATH) -> None:
    data = load_results(path)
    data.setdefault("meta", {}).update({
        "material": {"E_pa": E_PA, "nu": NU}, "R_m": RADIUS_M, "hinge_model": HINGE_MODEL,
        "element": "P2 tetrahedra (scikit-fem), structured layers through b (gmsh)",
        "solver": available_solver("auto", 3),
        "setup": "notch_specimen: clamped frame block, rigid pad block; part_compliance at the notch centre "
                 "(R, 0, 0); ratio = (1/C_ii) / notch_stiffness(model='paros_weisbord')",
        "mesh_rule": {"elements_across": ELEMENTS_ACROSS, "layer_height_over_t": LAYER_HEIGHT_T,
                      "layers_clip": [LAYERS_MIN, LAYERS_MAX], "grading": GRADING, "part_size_over_R": PART_SIZE_R,
                      "refine_factor": REFINE_FACTOR},
        "dofs": "notch frame: x along the hinge, y across t, z along b; rz hinge rotation, ry out-of-plane bending",
    })
    items = data.setdefault(section, [])
    items[:] = [e for e in items if e["key"] != entry["key"]] + [entry]
    if section == "same_material_2d":
        items.sort(key=lambda e: (e["t_over_R"], e["width_over_w"], e["block_over_R"]))
    if section == "rows":
        items.sort(key=lambda e: (e["t_over_R"], e["b_over_2R"]))
    data["fit"] = fits(data.get("rows", []))
    data["fit_root_zone"] = fit_root_zones(data)
    data["fit_root_face"] = fit_root_face(data)
    data["fit_rigid_blocks"] = fit_rigid_blocks(data)
    path.write_text(json.dumps(data, indent=1))


def _parse_points(text: str):
    pts = []
    for item in text.split(","):
        a, c = item.split(":")
        pts.append((PIVOT[0] if a == "p" else float(a), PIVOT[1] if c == "p" else float(c)))
    return tuple(pts)


def _fmt_ratios(r: dict) -> str:
    return " ".join(f"{r[d]:7.4f}" for d in DOFS)


def summary(data: dict) -> str:
    lines = ["Right-circular notch, 3-D P2 FE; ratio = k_FE / notch_stiffness (paros_weisbord) at the notch centre",
             f"{'t/R':>6} {'b/2R':>6} {'b/t':>6} | " + " ".join(f"{d:>7}" for d in DOFS)
             + f" | {'offdg':>6} {'dofs':>7} {'wall s':>6} {'MB':>6}"]
    for r in data.get("rows", []):
        lines.append(f"{r['t_over_R']:6.3f} {r['b_over_2R']:6.3f} {r['b_over_t']:6.2f} | " + _fmt_ratios(r["ratio"])
                     + f" | {r['max_offdiag_rel']:6.3f} {r['n_dofs']:7d} {r['wall_s']['total']:6.1f} "
                     f"{r['peak_rss_mb']:6.0f}")
    for c in data.get("convergence", []):
        lines.append(f"convergence t/R = {c['t_over_R']:.4f}, b/2R = {c['b_over_2R']:.4f} (x{c['refine']:g}, "
                     f"{c['base_dofs']} -> {c['refined_dofs']} dofs): change "
                     + " ".join(f"{d} {c['change_rel'][d]:+.2%}" for d in DOFS))
    for s in data.get("same_material", []):
        lines.append(f"same-material blocks t/R = {s['t_over_R']:.4f}, b/2R = {s['b_over_2R']:.4f}, block "
                     f"{s['block_m'] * 1e3:.1f} mm long, {s['width_m'] * 1e3:.2f} mm wide, mesh x"
                     f"{s.get('refine', 1.0):g} ({s['full']['n_dofs']} dofs):")
        lines.append("  k_eff/k_closed (C_eff = C_chain - C_blocks)  " + _fmt_ratios(s["ratio_effective"]))
        if "root_zone_over_rigid_notch" in s:
            lines.append("  root-zone compliance / rigid-block notch     "
                         + " ".join(f"{s['root_zone_over_rigid_notch'][d]:+7.3f}" for d in DOFS))
        lines.append("  blocks' share of chain compliance            "
                     + " ".join(f"{s['block_share_of_chain'][d]:7.3f}" for d in DOFS))
        rigid = next((r for r in data.get("rows", []) if r["key"] == point_key(s["t_over_R"], s["b_over_2R"])), None)
        if rigid is not None:
            rz = root_zone_terms(s, rigid)
            lines.append(f"  root zone as I1 -> I1 + dI (I1 = {rz['I1']:.3f}): dI from x {rz['dI']['x']:.3f}, ry "
                         f"{rz['dI']['ry']:.3f}, z (as shear) {rz['dI']['z_shear_equiv']:.3f}")
    for e in data.get("same_material_2d", []):
        lines.append(f"2-D {e['analysis']} t/R = {e['t_over_R']:.4f}, width {e['width_over_w']:g} w, block "
                     f"{e['block_over_R']:g} R: rigid " + " ".join(f"{d} {e['ratio_rigid'][d]:.4f}" for d in ("x", "y", "rz"))
                     + "; effective " + " ".join(f"{d} {e['ratio_effective'][d]:.4f}" for d in ("x", "y", "rz"))
                     + f"; dI_x = {e['root_zone_x_dI']:.4f} (I1 = {e['I1']:.3f})")
    fit = data.get("fit") or {}
    if "z" in fit and "deep_shear" in fit["z"]:
        f = fit["z"]["deep_shear"]
        lines.append(f"fit z: shear term x s, s = {f['s']:.3f} (6/5 -> {1.2 * f['s']:.3f}), max err "
                     f"{f['max_abs_err_rel']:.2%}; per point s = " + ", ".join(f"{v:.3f}" for v in f["s_per_point"]))
    for dof, e in fit.items():
        if "power" in e:
            p = e["power"]
            lines.append(f"fit {dof:>2}: 1/(1 + a (b/2R)^p): a = {p['a']:.4f}, p = {p['p']:.3f}, max err "
                         f"{p['max_abs_err_rel']:.2%}" + (f"; with (t/R)^q: a = {e['power_t']['a']:.4f}, p = "
                                                          f"{e['power_t']['p']:.3f}, q = {e['power_t']['q']:.3f}, "
                                                          f"max err {e['power_t']['max_abs_err_rel']:.2%}"
                                                          if "power_t" in e else ""))
    for fr in (data.get("fit_root_zone") or {}).values():
        lines.append(f"root-zone fit (same-material, width {fr['width_over_w']:g} (t + 2R), I1 -> I1 + dI):")
        a, c = fr["ry_const"], fr["ry_power"]
        lines.append(f"  ry: dI = {a['dI']:.3f}: max err {a['max_abs_err_rel']:.2%}; dI = {c['c']:.3f} (t/R)^{c['q']:.3f}: "
                     f"max err {c['max_abs_err_rel']:.2%}")
        a, c = fr["z_const"], fr["z_depth"]
        lines.append(f"  z (R^2 dI_ry in int x^2/h): dI_s = {a['dI_s']:.3f}: max err {a['max_abs_err_rel']:.2%}; "
                     f"dI_s = {c['c_s']:.3f} + {c['d_s']:.3f} (R/b)^2: max err {c['max_abs_err_rel']:.2%}")
    rf = data.get("fit_root_face") or {}
    if rf:
        lines.append(f"root face (per end, at the end face; blocks {rf['width_over_w']:g} (t + 2R) wide, "
                     f"{rf['block_over_R']:g} R long): D_i / C_closed,i = a (t/R)^p (b/2R)^q")
        for d, f in rf["fit"].items():
            lines.append(f"  {d:>2}: a = {f['a']:.4f}, p = {f['p']:.3f}, q = {f['q']:.3f}; max err "
                         f"{f['max_abs_err_rel']:.1%}; blocks twice as wide: "
                         + ", ".join(f"{v:+.1%}" for v in f["wider_blocks_change"])
                         + (f"; above t/R = {rf['stubby_from']:g}: x (t/R / {rf['stubby_from']:g})^"
                            f"{f['p_stubby']:.3f}, max err {f['stubby_max_abs_err_rel']:.1%}" if "p_stubby" in f else ""))
        lines.append("   y: D_y / C_closed,y = " + ", ".join(f"{v:+.3f}" for v in rf["ratio"]["y"]) + " (not fitted)")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=_parse_points, default=None,
                   help="points 't/R:b/2R,...' ('p' for the pivot value); default: DEFAULT_POINTS")
    p.add_argument("--quick", action="store_true", help="the pivot only")
    p.add_argument("--no-points", action="store_true", help="run no rigid-block points")
    p.add_argument("--convergence", action="store_true", help="refine the pivot point x1.5")
    p.add_argument("--same-material", action="store_true", help="pivot notch between same-material blocks")
    p.add_argument("--blocks", default=None,
                   help="same-material block sets 'width_w:length_R[:refine],...' (default 1:3,2:3)")
    p.add_argument("--same-points", type=_parse_points, default=None,
                   help="points of the same-material runs (default: the pivot)")
    p.add_argument("--plane-2d", default=None,
                   help="2-D plane-stress same-material sweep 't/R:width_w:length_R,...' (in-plane DOFs only)")
    p.add_argument("--summary", action="store_true", help="print the tables of the JSON file only")
    p.add_argument("--json", default=str(JSON_PATH), help="results file (merged after every solve)")
    args = p.parse_args(argv)
    path = Path(args.json)

    def progress(msg):
        print(msg, file=sys.stderr, flush=True)

    if args.summary:
        data = load_results(path)
        data["fit"] = fits(data.get("rows", []))
        data["fit_root_zone"] = fit_root_zones(data)
        data["fit_root_face"] = fit_root_face(data)
        path.write_text(json.dumps(data, indent=1))
        print(summary(data))
        return 0
    points = () if args.no_points else ((PIVOT,) if args.quick else (args.points or DEFAULT_POINTS))
    t0 = time.perf_counter()
    for tr, bd in points:
        progress(f"t/R = {tr:.4f}, b/2R = {bd:.4f}")
        r = fe_point(tr, bd)
        save_result(r, "rows", path)
        progress(f"  {r['n_dofs']} dofs, {r['mesh']['layers']} layers, {r['wall_s']['total']:.1f} s, "
                 f"{r['peak_rss_mb']:.0f} MB: " + " ".join(f"{d} {r['ratio'][d]:.4f}" for d in DOFS))
    rows = {e["key"]: e for e in load_results(path).get("rows", [])}
    if args.convergence:
        base = rows.get(point_key(*PIVOT)) or fe_point(*PIVOT)
        progress("convergence: pivot refined x1.5")
        fine = fe_point(*PIVOT, refine=REFINE_FACTOR)
        change = {d: (fine["ratio"][d] - base["ratio"][d]) / fine["ratio"][d] for d in DOFS}
        save_result({"key": point_key(*PIVOT, REFINE_FACTOR), "t_over_R": PIVOT[0], "b_over_2R": PIVOT[1],
                     "refine": REFINE_FACTOR, "base_dofs": base["n_dofs"], "refined_dofs": fine["n_dofs"],
                     "base_ratio": base["ratio"], "refined": fine, "change_rel": change,
                     "max_abs_change_rel": max(abs(v) for v in change.values())}, "convergence", path)
        progress(f"  {fine['n_dofs']} dofs, {fine['wall_s']['total']:.1f} s: change "
                 + " ".join(f"{d} {change[d]:+.2e}" for d in DOFS))
    if args.same_material:
        blocks = [(w, BLOCK_R, 1.0) for w in BLOCK_WIDTHS_W]
        if args.blocks:
            blocks = [tuple(float(v) for v in item.split(":")) + ((1.0,) if item.count(":") == 1 else ())
                      for item in args.blocks.split(",")]
        for tr, bd in (args.same_points or (PIVOT,)):
            rigid = rows.get(point_key(tr, bd))
            if rigid is None:
                rigid = fe_point(tr, bd)
                save_result(rigid, "rows", path)
                rows[rigid["key"]] = rigid
            for width, length, refine in blocks:
                progress(f"same-material blocks t/R = {tr:.4f}, b/2R = {bd:.4f}: width {width:g} (t + 2R), "
                         f"length {length:g} R, mesh x{refine:g}")
                s = same_material_point(tr, bd, width, rigid, block_r=length, refine=refine, progress=progress)
                save_result(s, "same_material", path)
                progress("  k_eff/k_closed " + " ".join(f"{d} {s['ratio_effective'][d]:.4f}" for d in DOFS))
    if args.plane_2d:
        for item in args.plane_2d.split(","):
            tr, wd, ln = (PIVOT[0] if v == "p" else float(v) for v in item.split(":"))
            r2 = same_material_2d(tr, wd, ln)
            save_result(r2, "same_material_2d", path)
            progress(f"2-D t/R = {tr:.4f}, width {wd:g} w, length {ln:g} R: rigid "
                     + " ".join(f"{d} {r2['ratio_rigid'][d]:.4f}" for d in ("x", "y", "rz")) + "; effective "
                     + " ".join(f"{d} {r2['ratio_effective'][d]:.4f}" for d in ("x", "y", "rz"))
                     + f"; dI_x = {r2['root_zone_x_dI']:.4f} (I1 = {r2['I1']:.4f}), {r2['wall_s']:.1f} s")
    data = load_results(path)
    print(summary(data))
    print(f"wall time {time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
