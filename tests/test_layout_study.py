"""The layout study behind issue 14 (scripts/layout_study_yong2009.py, docs/model.md "Decoupling the
reference stage"): the claims the docs make from it, re-measured on the real models.

Each threshold sits between the documented value and the opposite claim, with the margin stated; the
numbers are predictions of the lumped model for layouts that are not fitted to the paper."""

import math

import pytest

from conftest import scripts_module


@pytest.fixture(scope="module")
def study():
    return scripts_module("layout_study_yong2009")


def test_committed_layout_couples_at_resonance(study):
    """The committed layout's cross channel reaches the direct one near resonance (documented +8.0 dB with
    rigid parts; the threshold 0 dB leaves 8 dB) while its low-frequency coupling is low (-45.5 dB;
    threshold -40 dB): the problem issue 14 is about."""
    r = study.study("committed", "rigid")
    assert r["coupling_yx_band_max_db"] > 0.0
    assert r["coupling_yx_low_db"] < -40.0


@pytest.mark.slow
def test_colinear_hinges_decouple_with_rigid_levers_not_with_elastic_ones(study):
    """front_tab_mid: with rigid parts the coupling stays below -30 dB from 10 Hz to 1.2 f_x (documented
    -32.4 dB; 2.4 dB margin) and below -45 dB at low frequency (-48.7 dB); with elastic parts the
    coupling at resonance is above -30 dB (documented -25.8 dB; 4.2 dB margin) and the static coupling
    above -35 dB (-32.5 dB): the elastic levers' coupling the docs name as the open problem."""
    rigid = study.study("front_tab_mid", "rigid")
    assert rigid["coupling_yx_band_max_db"] < -30.0
    assert rigid["coupling_yx_low_db"] < -45.0
    elastic = study.study("front_tab_mid", "elastic")
    assert elastic["coupling_yx_band_max_db"] > -30.0
    assert elastic["coupling_yx_low_db"] > -35.0
    # The levers' roll about their hinge line is the lowest mode, below the first in-plane one.
    assert elastic["lowest_mode"].endswith("bounce") and elastic["lowest_mode_hz"] < elastic["first_mode_x_hz"]


@pytest.fixture(scope="module")
def measured(study):
    """study.study(name, parts), each computed once for the tests below."""
    cache = {}

    def get(name: str, parts: str) -> dict:
        if (name, parts) not in cache:
            cache[name, parts] = study.study(name, parts)
        return cache[name, parts]

    return get


@pytest.mark.slow
def test_guided_bars_and_a_long_link_decouple_the_committed_lever_with_elastic_parts(measured):
    """strut_long_mid_guided (the committed lever, a 16 mm two-notch link to a drive bar guided to the
    frame): with elastic parts the coupling stays below -30 dB from 10 Hz to 1.2 f_x (documented
    -32.0 dB: a 2 dB margin, which docs/model.md compares with the parts' mesh noise) and below -55 dB at
    low frequency (-64.1 dB). Without the guides (strut_mid) the cross channel exceeds the direct one at
    resonance (documented +11.1 dB; threshold 0 dB): the guides, not the link, decouple."""
    guided = measured("strut_long_mid_guided", "elastic")
    assert guided["coupling_yx_band_max_db"] < -30.0
    assert guided["coupling_yx_low_db"] < -55.0
    # The committed lever's hinges are not colinear: no soft roll below the first in-plane mode.
    assert guided["lowest_mode"] == "platform x"
    assert measured("strut_mid", "elastic")["coupling_yx_band_max_db"] > 0.0


@pytest.mark.slow
def test_separating_the_first_modes_leaves_the_coupling_at_resonance(measured):
    """strut_long_mid_guided_ys (the y support leaves 15 % thicker): f_y 3.9 % above f_x (threshold 3 %)
    and the x mode along its axis (documented 0.1 deg; threshold 1 deg), yet the band maximum of
    |G_yx / G_xx| stays within 2 dB of the mirror-identical layout's (documented -32.5 vs -32.0 dB): near
    the y resonance the ratio is about the modal coupling over 2 zeta, whatever the split."""
    same = measured("strut_long_mid_guided", "elastic")
    split = measured("strut_long_mid_guided_ys", "elastic")
    assert split["first_mode_y_hz"] / split["first_mode_x_hz"] - 1.0 > 0.03
    assert abs(split["x_mode_direction_deg"]) < 1.0
    assert abs(split["coupling_yx_band_max_db"] - same["coupling_yx_band_max_db"]) < 2.0


@pytest.mark.slow
def test_first_class_levers_lose_more_amplification_than_the_committed_lever(measured):
    """front_mid_guided (first-class levers: the pivot between stack and output) against
    strut_long_mid_guided (second-class) with elastic parts: effective amplification 1.16 against 1.54
    documented (ratio 0.75; threshold 0.85). The first-class pivot carries F_in + F_out and a pivot
    displacement d costs (A + 1) d of output motion instead of (A - 1) d."""
    first = measured("front_mid_guided", "elastic")["amplification_effective_x"]
    second = measured("strut_long_mid_guided", "elastic")["amplification_effective_x"]
    assert first < 0.85 * second


@pytest.mark.slow
def test_thin_link_notches_lower_the_coupling_at_resonance(measured):
    """strut_long_thin_mid_guided (the link's notches 0.9 mm instead of 1.39 mm) against
    strut_long_mid_guided, elastic parts: the band maximum falls from -32.0 to -56.7 dB documented
    (threshold: 10 dB lower; with the part mesh refined 1.5 times -33.1 and -46.9 dB, still 13.8 dB
    apart), with the first mode within 1 % (2416 vs 2432 Hz) and the travel within
    1 % (19.74 vs 19.78 um): the link's sideways stiffness is the remaining coupling path."""
    thick = measured("strut_long_mid_guided", "elastic")
    thin = measured("strut_long_thin_mid_guided", "elastic")
    assert thin["coupling_yx_band_max_db"] < thick["coupling_yx_band_max_db"] - 10.0
    assert abs(thin["first_mode_x_hz"] / thick["first_mode_x_hz"] - 1.0) < 0.01
    assert abs(thin["travel_x_m"] / thick["travel_x_m"] - 1.0) < 0.01


@pytest.mark.slow
def test_the_refit_points_amplification_is_lost_mostly_in_the_input_hinge(study):
    """The loss budget at the exploratory refit's recorded best point (scripts/layout_study_yong2009.json,
    docs/model.md): stiffening the input hinge along and across gains the most of any single hinge
    (documented +0.140 against at most +0.052: a ratio of 2.7, threshold 2), and the lever's elasticity is
    a loss of the same order (+0.198 with the lever rigid; threshold +0.1). Re-measured on the real model
    from the recorded point."""
    import json

    best = json.loads(study.RESULTS.read_text())["refit"]["best"]
    losses = study.amplification_losses(parameters=study.refit_parameters(best["x"]))
    gain = {k: v - losses["design"] for k, v in losses.items() if k != "design"}
    others = [gain[f"{h} stiff"] for h in study.LOSS_HINGES if h != "x_input_hinge"]
    assert gain["x_input_hinge stiff"] > 2.0 * max(others)
    assert gain["lever rigid"] > 0.1


@pytest.mark.slow
def test_a_stubby_input_notch_meets_the_frequency_but_not_the_travel(study):
    """The decoupled candidate (candidate_parameters: the refit's best point with a 3.5 mm / 2.6 mm input notch,
    docs/model.md "Stubby input notches"): its first mode is within the issue's +-3 % of the paper's
    2.73 kHz (documented 2707 Hz, -0.8 %), k_s / k_piezo within 0.2 +- 0.03 (0.204), the coupling at
    resonance below -30 dB with aligned sensors (-48.7 dB at the default part mesh, whose noise there is
    about 10 dB: threshold -35 dB), and the travel still short of 25 um - 5 % (21.7 um; threshold 23 um,
    between the two). Re-measured from the recorded refit point (every number a prediction)."""
    r = study.study(study.REFIT_STUBBY_LAYOUT, "elastic", parameters=study.candidate_parameters())
    assert abs(r["first_mode_x_hz"] / 2730.0 - 1.0) < 0.03
    assert abs(r["stiffness_ratio_x"] - 0.2) < 0.03
    assert r["coupling_yx_band_max_db"] < -35.0
    assert r["travel_x_m"] < 23e-6


def test_window_residual_counts_only_outside_the_band(study):
    """The window refit's residual (docs/model.md, the window refit): zero inside [lo, hi] and at its
    ends, ln(value / bound) beyond either end, so the refit is pulled back to the nearest end only."""
    lo, hi = study.REFIT_WINDOWS["first_mode_x_hz"]
    assert study._window_residual(0.5 * (lo + hi), lo, hi) == 0.0
    assert study._window_residual(lo, lo, hi) == 0.0 and study._window_residual(hi, lo, hi) == 0.0
    assert study._window_residual(0.9 * lo, lo, hi) == pytest.approx(math.log(0.9), rel=1e-12)
    assert study._window_residual(1.1 * hi, lo, hi) == pytest.approx(math.log(1.1), rel=1e-12)
