"""The layout study behind issue 14 (scripts/layout_study_yong2009.py, docs/model.md "Decoupling the
reference stage"): the claims the docs make from it, re-measured on the real models.

Each threshold sits between the documented value and the opposite claim, with the margin stated; the
numbers are predictions of the lumped model for layouts that are not fitted to the paper."""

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
