"""The reference stage follows from its derivation: scripts/derive_yong2009.py and
scripts/calibrate_hysteresis.py re-run here, compared with what models/yong2009.toml holds.

The derivation fits the free dimensions to the paper (docs/model.md, "Derivation of the default stage"),
rounds them to 1 um, and calibrates the damping (Eq. 2), the y sensor's angle (Fig. 7, rounded to 1 urad)
and the stack hysteresis (Fig. 8, rounded to 4 significant digits). Re-running it must give the committed
file back character for character: the file is the derivation's output, not a hand-tuned copy of it."""

import pytest

from stagesim.design import load_design

from conftest import DEFAULT_TOML as DESIGN, scripts_module


def test_hysteresis_calibration_reproduces_the_committed_weights():
    """calibrate_hysteresis with the design's own amplifier and stack gives the committed play weights.
    Exact equality: both are the calibration rounded to its DIGITS significant digits (the rounding the
    file records), so any change of the drive law, the targets or the stack data shows here."""
    calibrate = scripts_module("calibrate_hysteresis")
    design = load_design(DESIGN)
    got = calibrate.calibrate(design.charge_amplifier, design.piezo, plays=design.piezo.hysteresis.plays)
    h = design.piezo.hysteresis
    assert got == {"plays": h.plays, "dielectric_weight": h.dielectric_weight, "residual_weight": h.residual_weight}


@pytest.mark.slow
def test_derivation_reproduces_the_committed_design_file():
    """The full derivation (about a minute): fit, rounding and calibrations write back exactly the committed
    text. A changed flexure formula, mass model, mode labeller or target would move a fitted dimension by
    more than the 1 um rounding or a calibrated number by more than its printed digits, and fail here."""
    derive = scripts_module("derive_yong2009")
    data, misalignment, report = derive.derive()
    text = DESIGN.read_text()
    new = derive.written_text(data, misalignment, text)
    changed = [(a, b) for a, b in zip(text.splitlines(), new.splitlines()) if a != b]
    assert not changed, f"derivation differs from {DESIGN.name}: {changed}"
    assert new == text
    # The fit is an optimum inside its bounds except where docs/model.md says it ends on one.
    on_bound = {name for (name, _, lo, hi) in derive.FREE
                if min(abs(report["free_parameters_m"][name] - lo), abs(report["free_parameters_m"][name] - hi)) < 1e-9}
    assert on_bound == {"R_hinge", "output_arm"}
