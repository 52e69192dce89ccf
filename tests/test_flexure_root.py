"""The root zone of a notch on an elastic part (stagesim.flexures.root, its use in stagesim.condensed).

The fit's constants are a labelled fit to the 3-D FE study in scripts/notch_3d_study.json; these tests
re-derive them from that file (no FE), check that the decomposition's form holds there, and check the
series algebra the mechanism uses."""

import numpy as np
import pytest

from conftest import ROOT, scripts_module
from stagesim.flexures.notch import notch_stiffness
from stagesim.flexures.root import (FIT_RANGE, ROOT_FIT, ROOT_FIT_STUBBY, STUBBY_FROM, notch_root_compliance,
                                    root_fit_extrapolated, series_root_stiffness, transport)

# The reference stage's lever notch (models/yong2009.toml), Al 7075-T6.
E, NU, B, R, T = 71.7e9, 0.33, 12.8e-3, 3e-3, 1.39e-3


@pytest.fixture(scope="module")
def study():
    mod = scripts_module("notch_3d_study")
    return mod, mod.load_results(ROOT / "scripts" / "notch_3d_study.json")


def test_fit_constants_are_the_study_fit(study):
    """ROOT_FIT and ROOT_FIT_STUBBY are fit_root_face of the committed study results, to the 4 digits the
    code carries; the fitted t/R range is that of the study's points."""
    mod, data = study
    result = mod.fit_root_face(data)
    fit = result["fit"]
    assert set(fit) == {d for d, v in ROOT_FIT.items() if v is not None}
    assert result["stubby_from"] == STUBBY_FROM
    for dof, (a, p, q) in ((d, v) for d, v in ROOT_FIT.items() if v is not None):
        assert fit[dof]["a"] == pytest.approx(a, abs=5e-5), dof
        assert fit[dof]["p"] == pytest.approx(p, abs=5e-5), dof
        assert fit[dof]["q"] == pytest.approx(q, abs=5e-5), dof
        assert fit[dof]["p_stubby"] == pytest.approx(ROOT_FIT_STUBBY[dof], abs=5e-5), dof
    t_over_r = [p[0] for p in result["points"]]
    assert (min(t_over_r), max(t_over_r)) == pytest.approx(FIT_RANGE["t_over_R"])


def test_stubby_notches_continue_the_law(study):
    """Above t/R = 0.8 the ratio continues from its value there (continuous in t/R), and reproduces the
    study's D at its stubby points within the fit errors of the module notes (x 3.0, z 15.7, rx 15.0, ry 1.3,
    rz 3.5 %: the tolerance is that error, plus 0.1 % for the 4 digits of the constants)."""
    r = 3e-3
    below = notch_root_compliance(E, NU, B, r, STUBBY_FROM * r * (1 - 1e-9))
    above = notch_root_compliance(E, NU, B, r, STUBBY_FROM * r * (1 + 1e-9))
    np.testing.assert_allclose(above, below, rtol=1e-6)
    assert not root_fit_extrapolated(B, r, 1.6 * r) and root_fit_extrapolated(B, r, 1.7 * r)
    mod, data = study
    result = mod.fit_root_face(data)
    error = {"x": 0.030, "z": 0.157, "rx": 0.150, "ry": 0.013, "rz": 0.035}
    n = 0
    for j, (tr, bd) in enumerate(result["points"]):
        if tr <= STUBBY_FROM:
            continue
        b, t = 2.0 * r * bd, tr * r
        model = notch_root_compliance(E, NU, b, r, t) * notch_stiffness(E, NU, b, r, t, "paros_weisbord").as_array()
        for i, dof in enumerate(("x", "y", "z", "rx", "ry", "rz")):
            if dof in error:
                assert model[i] == pytest.approx(result["ratio"][dof][j], rel=error[dof] + 1e-3), (tr, bd, dof)
        n += 1
    assert n == 4


def test_two_diagonal_end_compliances_reproduce_the_fe_excess(study):
    """The decomposition's form: dC (36 entries, 6x6 at the notch centre) is two equal diagonal end
    compliances at the end faces, within 1e-3 of max |dC| at every same-material point (measured below
    2e-4: the FE chain is symmetric about the notch centre and its off-diagonal terms are those of the
    transport)."""
    mod, data = study
    rigid = {(round(r["t_over_R"], 4), round(r["b_over_2R"], 4)): r for r in data["rows"]
             if r["kind"] == "rigid_blocks" and r.get("refine", 1.0) == 1.0}
    n = 0
    for s in data["same_material"]:
        rg = rigid[(round(s["t_over_R"], 4), round(s["b_over_2R"], 4))]
        dC = (np.asarray(s["C_full"]) - np.asarray(s["C_root_block"]) - np.asarray(s["C_tip_block"])
              - np.asarray(rg["C_fe"]))
        dC = 0.5 * (dC + dC.T)
        D = mod.root_face_compliance(s, rg)
        Rm = rg["R_m"]
        fit = sum(transport((-sg * Rm, 0, 0)) @ np.diag(D) @ transport((-sg * Rm, 0, 0)).T for sg in (1.0, -1.0))
        assert np.abs(fit - dC).max() < 1e-3 * np.abs(dC).max()
        n += 1
    assert n >= 5


def test_root_compliance_is_a_fraction_of_the_notch_compliance():
    """For the lever notch (t/R = 0.46, b/2R = 2.13, inside the fit) each end adds 2-25 % of the closed-form
    compliance in every fitted DOF (the study: x 18, z 12, rx 13, ry 15, rz 2.5 %), nothing across t."""
    assert not root_fit_extrapolated(B, R, T)
    D = notch_root_compliance(E, NU, B, R, T)
    closed = 1.0 / notch_stiffness(E, NU, B, R, T, "paros_weisbord").as_array()
    share = D / closed
    assert share[1] == 0.0
    assert np.all((share[[0, 2, 3, 4, 5]] > 0.02) & (share[[0, 2, 3, 4, 5]] < 0.25)), share
    # A stiffer material has proportionally less compliance (linear elasticity, same geometry).
    assert np.allclose(notch_root_compliance(2 * E, NU, B, R, T), 0.5 * D)


def test_outside_the_fit_the_edges_are_used():
    """b/2R = 5 (models/bridge_xy.toml's notches) lies beyond the fitted 4: the ratio is that at 4."""
    b, r, t = 10e-3, 1e-3, 0.4e-3
    assert root_fit_extrapolated(b, r, t)
    at_edge = FIT_RANGE["b_over_2R"][1] * 2 * r
    closed = 1.0 / notch_stiffness(E, NU, b, r, t, "paros_weisbord").as_array()
    closed_edge = 1.0 / notch_stiffness(E, NU, at_edge, r, t, "paros_weisbord").as_array()
    assert np.allclose(notch_root_compliance(E, NU, b, r, t) / closed,
                       notch_root_compliance(E, NU, at_edge, r, t) / closed_edge)


def test_series_root_stiffness_is_the_series_compliance():
    """No root end: the diagonal springs. One end: C = diag(1/k) + P D P^T, which couples the end's
    rotation into the centre's translation (z with ry, y with rz) with the sign of the end's side; two
    equal ends: the couplings cancel by symmetry. Always symmetric positive definite and softer."""
    k = notch_stiffness(E, NU, B, R, T).as_array()
    D = notch_root_compliance(E, NU, B, R, T)
    assert np.allclose(series_root_stiffness(k, R, D, (False, False)), np.diag(k))
    child = series_root_stiffness(k, R, D, (False, True))
    parent = series_root_stiffness(k, R, D, (True, False))
    both = series_root_stiffness(k, R, D, (True, True))
    for K in (child, parent, both):
        assert np.allclose(K, K.T)
        assert np.all(np.linalg.eigvalsh(np.diag(k) - K) > -1e-9 * k.max())  # never stiffer
        assert np.all(np.linalg.eigvalsh(K) > 0)
    Cc = np.linalg.inv(child)
    P = transport((-R, 0, 0))
    assert np.allclose(Cc, np.diag(1 / k) + P @ np.diag(D) @ P.T, rtol=1e-9, atol=0)
    assert np.sign(np.linalg.inv(child)[2, 4]) == -np.sign(np.linalg.inv(parent)[2, 4]) != 0
    Cb = np.linalg.inv(both)
    assert abs(Cb[2, 4]) < 1e-9 * np.sqrt(Cb[2, 2] * Cb[4, 4])


def test_stress_map_of_a_rooted_notch_is_its_own_deformation(tmp_path_factory):
    """In the condensed mechanism a notch on an elastic part deforms end to end as notch + root in series;
    its stress map must give the notch's own share, C_f K_f e (one wrench through both), so that the
    closed-form stresses see the formula springs' deformation. Checked on the block specimen's notch
    'left' (frame to the elastic block): e is the block node's motion from the recovery R."""
    from stagesim.condensed import mechanism_stiffness, notch_with_roots, root_ends, world_stiffness
    from stagesim.design import load_design
    from stagesim.elastic import elastic_parts
    from stagesim.layout import build_layout
    from stagesim.mjcf import build_model

    layout = build_layout(load_design(ROOT / "tests" / "data" / "notch_block.toml"))
    el = elastic_parts(layout, tmp_path_factory.getbasetemp() / "stagesim-cache")
    _, info, _ = build_model(layout, visual=False, choose_step=False, elastic=el)
    origins = {b: o for b, o in zip(info.stiffness.bodies, info.stiffness.origins)}
    ms = mechanism_stiffness(layout, el, origins)
    flex = next(f for f in layout.flexures if f.name == "left")
    assert root_ends(flex, el) == (False, True)
    eta = np.random.default_rng(1).normal(size=ms.K.shape[0]) * 1e-6
    i = ms.nodes.index(("block", "left"))
    e_total = (ms.recovery @ eta)[6 * i:6 * i + 6]
    own = ms.deformation["left"] @ eta
    wrench = notch_with_roots(flex, layout.design, (False, True)) @ e_total
    assert np.allclose(world_stiffness(flex) @ own, wrench, rtol=1e-9, atol=1e-12 * np.abs(wrench).max())
    # The root holds part of the strain energy: U_notch = 1/2 w C_f w below U = 1/2 w (C_f + C_root) w.
    assert 0.5 * own @ wrench < 0.5 * e_total @ wrench


@pytest.mark.slow
def test_chain_statics_match_the_3d_fea(study):
    """A chain the lumped model builds (frame, notch, elastic block, notch, rigid tip;
    stagesim.fea.specimens.notch_chain_specimen, the lever notch's t/R, b/2R): the tip's 6x6 compliance
    from the condensed mechanism (rigid notch faces + root terms) against the 3-D FE at the study's mesh.
    Measured: axial x +5.9 %, the others within 2.7 % (y -1.4, z +2.7, rx -1.6, ry +1.7, rz -1.1 %);
    without the root term -3 to -11 %. Bounds: 8 % axial, 4 % otherwise (the fit's own error on D is
    up to 13 % of a 12-25 % term, 1.5-3 % of the compliance, plus the FE's 0.5 % mesh change)."""
    mod, _ = study
    r, t, b = mod.RADIUS_M, 0.4633 * mod.RADIUS_M, 2.1333 * 2 * mod.RADIUS_M
    diagnostics = scripts_module("root_zone_diagnostics")
    result = diagnostics.chain(mod.E_PA, mod.NU, b, r, t, mesh=mod.mesh_for(r, t, b))
    ratio = np.asarray(result["ratio_lumped_over_fea"])
    assert 1.0 < ratio[0] < 1.08, ratio
    assert np.all(np.abs(ratio[1:] - 1.0) < 0.04), ratio
