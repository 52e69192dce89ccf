"""The bundled stages fitted to the paper follow from their derivations: scripts/derive_yong2009.py (the
reference stage, models/yong2009.toml), scripts/derive_yong2009_mixed.py (its first layout,
models/yong2009_mixed.toml) and scripts/calibrate_hysteresis.py, re-run here and compared with the files.

The derivations fit free dimensions to the paper (docs/model.md, "Derivation of the reference stage" and
"The first layout"), round them to 1 um, and calibrate the damping (Eq. 2), the sensors' angles (Fig. 7,
rounded to 1 urad) and the stack hysteresis (Fig. 8, rounded to 4 significant digits). The files are the
derivations' output, not hand-tuned copies of it."""

import tomllib

import numpy as np
import pytest

from stagesim.design import load_design

from conftest import DEFAULT_TOML as DESIGN
from conftest import MIXED_TOML, scripts_module


def test_hysteresis_calibration_reproduces_the_committed_weights():
    """calibrate_hysteresis with the design's own amplifier and stack gives the committed play weights.
    Exact equality: both are the calibration rounded to its DIGITS significant digits (the rounding the
    file records), so any change of the drive law, the targets or the stack data shows here."""
    calibrate = scripts_module("calibrate_hysteresis")
    for path in (DESIGN, MIXED_TOML):
        design = load_design(path)
        got = calibrate.calibrate(design.charge_amplifier, design.piezo, plays=design.piezo.hysteresis.plays)
        h = design.piezo.hysteresis
        assert got == {"plays": h.plays, "dielectric_weight": h.dielectric_weight, "residual_weight": h.residual_weight}


@pytest.mark.slow
def test_reference_calibrations_reproduce_the_committed_file():
    """The calibrations of scripts/derive_yong2009.py on the committed dimensions (damping from Eq. 2,
    hysteresis from Fig. 8, the y then the x sensor's angle from Fig. 7's -35 / -40 dB) write back exactly
    the committed text: the angles are brentq roots rounded to 1 urad, so a change of the model's
    low-frequency coupling by more than about 0.001 dB, or of a calibration target, shows here. The
    calibrated file then has the paper's couplings (each within 0.01 dB: the 1 urad rounding)."""
    derive = scripts_module("derive_yong2009")
    text = DESIGN.read_text()
    data, angles = derive.calibrate(tomllib.loads(text))
    new = derive.written_text(data, angles, text)
    changed = [(a, b) for a, b in zip(text.splitlines(), new.splitlines()) if a != b]
    assert not changed, f"calibration differs from {DESIGN.name}: {changed}"
    assert new == text
    from stagesim.stage import build_stage
    from stagesim.sweep import low_frequency_coupling_db, stage_plant

    got = low_frequency_coupling_db(stage_plant(build_stage(load_design(DESIGN))))
    assert got["y:x"] == pytest.approx(derive.CROSS_COUPLING_YX_DB, abs=0.01)
    assert got["x:y"] == pytest.approx(derive.CROSS_COUPLING_XY_DB, abs=0.01)


@pytest.mark.slow
def test_reference_dimensions_are_the_derivations_optimum():
    """scripts/derive_yong2009.py's problem at the committed dimensions (aligned sensors, as the fit sees
    them), and its fit restarted from there (fast settings: its first gradient and step,
    RESTART_EVALUATIONS model evaluations; the derivation from the layout study's point took 80).

    The committed point meets the first-mode and k_s / k_piezo windows to the rounding (1 um moves the
    first mode by about 3e-5: each log margin >= -FEASIBILITY = -1e-4). Its largest in-band coupling is
    within 1 dB of the fit's -33 dB bound (the 1 um rounding moved it by 0.55 dB, to -32.85 dB: the part
    mesh's noise in a ratio of order 1e-1.6, which the bound's 3 dB margin below the -30 dB acceptance is
    for) and so meets the acceptance. The restart finds no feasible point with more than 0.02 um more
    travel (the fit's own last iterations changed it by about that). A changed flexure formula, mass
    model or part condensation that moved the optimum would give a restart that gains more, or a
    committed point outside the windows."""
    derive = scripts_module("derive_yong2009")
    from stagesim.design import design_from_dict

    committed = derive.evaluate(design_from_dict(derive.design_dict({})))
    margins = derive.constraint_vector(committed)
    assert np.all(margins[:-1] >= -derive.FEASIBILITY), margins
    assert committed["coupling_yx_band_max_db"] <= derive.COUPLING_DB + 1.0
    assert committed["coupling_yx_band_max_db"] <= -30.0 and committed["coupling_xy_band_max_db"] <= -30.0
    try:
        result = derive.fit(derive.file_start(), max_evaluations=RESTART_EVALUATIONS)
    except RuntimeError:  # no feasible point among them: none with more travel either
        result = None
    assert result is None or result["got"]["travel_m"] <= committed["travel_m"] + 0.02e-6


#: One forward-difference gradient of the 7 free dimensions, the start and one step.
RESTART_EVALUATIONS = 9


@pytest.mark.slow
def test_first_layout_derivation_reproduces_its_design_file():
    """The first layout's full derivation (about a minute): fit, rounding and calibrations write back
    exactly the committed text of models/yong2009_mixed.toml. A changed flexure formula, mass model, mode
    labeller or target would move a fitted dimension by more than the 1 um rounding or a calibrated number
    by more than its printed digits, and fail here."""
    derive = scripts_module("derive_yong2009_mixed")
    data, misalignment, report = derive.derive()
    text = MIXED_TOML.read_text()
    new = derive.written_text(data, misalignment, text)
    changed = [(a, b) for a, b in zip(text.splitlines(), new.splitlines()) if a != b]
    assert not changed, f"derivation differs from {MIXED_TOML.name}: {changed}"
    assert new == text
    # The fit is an optimum inside its bounds except where docs/model.md says it ends on one.
    on_bound = {name for (name, _, lo, hi) in derive.FREE
                if min(abs(report["free_parameters_m"][name] - lo), abs(report["free_parameters_m"][name] - hi)) < 1e-9}
    assert on_bound == {"R_hinge", "output_arm"}
