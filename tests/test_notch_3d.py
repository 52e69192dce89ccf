"""The notches' 3-D factors (stagesim.flexures.notch_3d, ``notch_model = "closed_3d"``).

The constants are a labelled fit to the rigid-block rows of the 3-D FE study in scripts/notch_3d_study.json;
these tests re-derive them from that file (no FE) and check how the factors enter the layout."""

import numpy as np
import pytest

from conftest import ROOT, scripts_module
from stagesim.design import load_design
from stagesim.design.write import replace_key
from stagesim.exceptions import DesignError
from stagesim.flexures.notch import notch_stiffness
from stagesim.flexures.notch_3d import FIT_RANGE, NOTCH_3D_FIT, apply_notch_model, notch_3d_factors
from stagesim.layout import build_layout

DOFS = ("x", "y", "z", "rx", "ry", "rz")
#: The largest fit error per DOF over the study's points, as the module docstring states it [-].
STATED_ERROR = {"x": 0.020, "y": 0.016, "z": 0.014, "rx": 0.111, "ry": 0.020, "rz": 0.034}
SPECIMEN = ROOT / "tests" / "data" / "notch_block.toml"


@pytest.fixture(scope="module")
def study():
    mod = scripts_module("notch_3d_study")
    return mod, mod.load_results(ROOT / "scripts" / "notch_3d_study.json")


def test_fit_constants_are_the_study_fit(study):
    """NOTCH_3D_FIT is fit_rigid_blocks of the committed study, to the 4 digits the code carries; the
    fitted ranges are those of the study's points, and the stated errors are the fit's (rounded up)."""
    mod, data = study
    result = mod.fit_rigid_blocks(data)
    for dof in DOFS:
        np.testing.assert_allclose(NOTCH_3D_FIT[dof], result["fit"][dof]["c"], rtol=0, atol=5e-5, err_msg=dof)
        assert result["fit"][dof]["max_abs_err_rel"] <= STATED_ERROR[dof] + 5e-4, dof
        assert result["fit"][dof]["max_abs_err_rel"] > STATED_ERROR[dof] - 1e-3, dof
    assert tuple(result["t_over_R"]) == pytest.approx(FIT_RANGE["t_over_R"])
    assert tuple(result["b_over_2R"]) == pytest.approx(FIT_RANGE["b_over_2R"])


def test_factors_reproduce_the_study_points(study):
    """At each rigid-block point of the study the factor is the FE's stiffness over the closed form
    within the stated fit error (the fit's own residual; 1e-3 for the 4-digit rounding)."""
    _, data = study
    rows = [r for r in data["rows"] if r["kind"] == "rigid_blocks" and r.get("refine", 1.0) == 1.0]
    assert len(rows) == 14
    for r in rows:
        f = notch_3d_factors(r["b_m"], r["R_m"], r["t_m"])
        for i, dof in enumerate(DOFS):
            assert f[i] == pytest.approx(r["ratio"][dof], rel=STATED_ERROR[dof] + 1e-3), (r["key"], dof)


def test_outside_the_fit_the_edges_are_used():
    R, b = 3e-3, 12.8e-3
    np.testing.assert_array_equal(notch_3d_factors(b, R, 2.0 * R), notch_3d_factors(b, R, 1.6 * R))
    np.testing.assert_array_equal(notch_3d_factors(30e-3, R, R), notch_3d_factors(24e-3, R, R))


def test_closed_3d_multiplies_the_closed_forms_in_the_layout():
    """The layout's notch stiffness under the two models (the specimen's notches: t = 1.39 mm, R = 3 mm,
    b = 12.8 mm, Al 7075-T6): closed is the closed form itself, closed_3d that times the factors; across the throat
    (y) the 3-D notch is about 10 % stiffer (the study's 10.9 % at this size)."""
    design = load_design(SPECIMEN)
    closed = build_layout(replace_key(design, "notch_model", "closed")).flexures[0]
    corrected = build_layout(replace_key(design, "notch_model", "closed_3d")).flexures[0]
    mat = design.material.resolve()
    k = notch_stiffness(mat.youngs_modulus, mat.poisson_ratio, 12.8e-3, 3e-3, 1.39e-3, "paros_weisbord").as_array()
    np.testing.assert_allclose(closed.stiffness.as_array(), k, rtol=1e-12)
    f = notch_3d_factors(12.8e-3, 3e-3, 1.39e-3)
    np.testing.assert_allclose(corrected.stiffness.as_array(), k * f, rtol=1e-12)
    assert 1.09 < f[1] < 1.12
    assert apply_notch_model(closed.stiffness, "closed", 12.8e-3, 3e-3, 1.39e-3) is closed.stiffness
    with pytest.raises(ValueError, match="unknown notch model"):
        apply_notch_model(closed.stiffness, "fea", 12.8e-3, 3e-3, 1.39e-3)


def test_unknown_notch_model_is_named():
    with pytest.raises(DesignError, match="notch_model"):
        replace_key(load_design(SPECIMEN), "notch_model", "fea")
