"""Statics of the default stage against Yong et al. 2009 (issue 2 acceptance)."""

import numpy as np
import pytest

from stagesim.statics import flexure_stresses


def test_travel_at_100_v_of_the_y_axis(default_statics):
    # Fig. 9: 25 um measured over a 100 V triangle. Fitted on x (scripts/derive_yong2009.py, re-run by
    # tests/test_derivation.py); y is a consequence: +-5 %, issue 14's acceptance (measured 24.93 um).
    assert default_statics.axes["y"].travel == pytest.approx(25e-6, rel=0.05)


def test_structure_stiffness_ratio_of_the_y_axis(default_statics):
    # Sec. II-B: k_s chosen about 20 % of k_piezo; fitted on x, y a consequence: 0.2 +- 0.03 (issue 14's
    # acceptance; measured 0.196).
    assert default_statics.axes["y"].structure_stiffness_ratio == pytest.approx(0.20, abs=0.03)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_loaded_stroke_follows_eq_1(default_statics, default_stage, axis):
    # Eq. (1): dL = k_piezo / (k_s + k_piezo) dL0. Independent of the fit: the model's statics must obey it
    # to solver precision because the stack is a force source behind its own spring.
    a = default_statics.axes[axis]
    stack = default_stage.stack_spec(axis)
    k = stack.stiffness
    expected = k / (a.structure_stiffness + k) * stack.free_stroke
    assert a.stack_stroke == pytest.approx(expected, rel=1e-9)


def test_effective_amplification_below_the_lever_ratio(default_statics, default_design):
    # Any hinge compliance or output load loses displacement (flexure-equations.md §4): the effective
    # amplification stays below the lever's l_out / l_in (Sec. II-A: about 2.5; the design file's ratio,
    # which statics no longer reports: a lever ratio is not defined for every mechanism).
    for name, a in default_statics.axes.items():
        ratio = default_design.parameters["output_arm"] / default_design.parameters["input_arm"]
        assert 0.0 < a.amplification_effective < ratio


def test_statics_keep_their_numbers(mixed_statics):
    # Regression reference on the first layout (models/yong2009_mixed.toml, the default stage before issue
    # 14; its numbers before the N-axis rewrite, identical): travel 24.83 / 24.93 um, k_s / k_piezo
    # 0.1981 / 0.1961, critical flexure x_drive_pair at 139.0 MPa.
    default_statics = mixed_statics
    ax = default_statics.axes
    assert list(ax) == ["x", "y"]
    assert ax["x"].travel == pytest.approx(2.4827541080853687e-05, rel=1e-9)
    assert ax["y"].travel == pytest.approx(2.492662485402173e-05, rel=1e-9)
    assert ax["x"].structure_stiffness_ratio == pytest.approx(0.19805707569654013, rel=1e-9)
    assert ax["y"].cross_axis_ratio == pytest.approx(0.015107747905919379, rel=1e-9)
    assert default_statics.critical_flexure == "x_drive_pair"
    assert default_statics.max_stress == pytest.approx(139016043.46145886, rel=1e-9)


def test_cross_axis_motion_below_2_percent(default_statics):
    # Fig. 9: motion on the other axis less than 2 % over the full range (the derivation keeps it
    # <= 1.5 % as an inequality, docs/model.md, so this checks the committed design still does).
    for a in default_statics.axes.values():
        assert a.cross_axis_ratio < 0.02


def test_yield_safety_factor_above_one(default_statics):
    assert default_statics.min_safety_factor_yield > 1.0
    assert default_statics.min_safety_factor_fatigue <= default_statics.min_safety_factor_yield


def test_stress_is_linear_in_displacement(default_stage):
    # Stress magnitudes scale with the load: doubling q doubles every flexure stress (no hidden offset).
    rng = np.random.default_rng(3)
    q = default_stage.linear.basis @ rng.normal(size=default_stage.linear.basis.shape[1]) * 1e-6
    s1 = flexure_stresses(default_stage, q)
    s2 = flexure_stresses(default_stage, 2 * q)
    for name in s1:
        assert s2[name] == pytest.approx(2 * s1[name], rel=1e-12)
