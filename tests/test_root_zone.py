"""The root zone of a notch between elastic parts (issue 13): a block on two notches against a 3-D FEA.

tests/data/notch_block.toml is one elastic block (40 x 26 mm) hung on two right-circular notches of the
reference stage's lever-hinge size (t = 1.39 mm, R = 3 mm, b = 12.8 mm) and pushed through a third. Its
six block modes each load mainly one direction of the notches: z (bounce), y, rz, torsion rx, axial x and
out-of-plane bending ry. The 3-D FEA (stagesim.check, 34 k unknowns, seconds) is the reference; the FEA
run of the elastic case is shared by its two tests (a module fixture)."""

from pathlib import Path

import pytest

from stagesim.check import run_check
from stagesim.design import load_design
from stagesim.design.write import replace_key
from stagesim.stage import build_stage

SPECIMEN = Path(__file__).resolve().parent / "data" / "notch_block.toml"
#: The six block modes (the seventh, the stack pad on its notch near 100 kHz, is not compared).
BLOCK_MODES = 6


def _errors(parts: str, part_modulus_factor: float) -> list[float]:
    design = replace_key(load_design(SPECIMEN), "simulation.parts", parts)
    result = run_check(build_stage(design), "3d", n_modes=BLOCK_MODES + 1, part_modulus_factor=part_modulus_factor)
    rows = [r for r in result.modes if r.label.startswith("block")]
    assert len(rows) == BLOCK_MODES and all(r.mac > 0.98 for r in rows), [(r.label, r.mac) for r in rows]
    return [r.error_rel for r in rows]


@pytest.mark.slow
def test_notches_between_rigid_blocks_match_the_3d_fea():
    """Rigid blocks in both models (the FEA's parts 1000x stiffer): the closed-form notch springs alone.
    Measured -5.4 % (rz) to -1.1 % (z); within 6 %, the spread of the one-notch 3-D study between rigid
    blocks (docs/theory.md section 1, scripts/notch_3d_study.py)."""
    errors = _errors("rigid", 1000.0)
    assert max(abs(e) for e in errors) < 0.06, errors


@pytest.fixture(scope="module")
def elastic_errors():
    return _errors("elastic", 1.0)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 13: with the notches' root term (stagesim.flexures.root) the stiff "
                                        "directions are still +5.5 to +7.3 % high (z, rx, ry, x); goal 3 %")
def test_notches_between_elastic_blocks_match_the_3d_fea(elastic_errors):
    """Elastic block in both models: the condensed block (rigid notch faces) plus the closed-form notches
    with their root zones in series should give the FEA within 3 % (issue 13's goal: a few percent).
    Measured: y -0.4 %, rz -4.4 % (the closed form's own rotation error, -5.4 % between rigid blocks),
    but z +6.7 %, rx +5.7 %, ry +7.3 %, axial x +5.5 % (docs/model.md section 8)."""
    assert max(abs(e) for e in elastic_errors) < 0.03, elastic_errors


@pytest.mark.slow
def test_root_term_holds_the_elastic_block_within_eight_percent(elastic_errors):
    """The present state, held: every block mode within 8 % (measured at most +7.3 %, ry; 0.7 % margin,
    about the FEA's own mesh change on refinement x1.5 plus the fit's error on the notch's stiff
    directions). Without the root term (distributing faces at the notches) they were +10.8 to +12.4 %,
    so this fails if the root term is lost."""
    assert max(abs(e) for e in elastic_errors) < 0.08, elastic_errors


@pytest.mark.slow
def test_root_term_moves_the_block_statics_towards_the_fea():
    """The block under a static load at its centre (scripts/root_zone_diagnostics.py): in each of the
    notches' stiff directions (x, z, rx, ry) the root term brings the lumped compliance nearer the FEA's
    (measured lumped / FEA 0.90, 0.97, 0.89, 0.94 with it; 0.78, 0.89, 0.80, 0.82 without), and none
    is more compliant than the FEA (the remaining gap, docs/model.md section 8, is on the stiff side)."""
    from conftest import scripts_module

    r = scripts_module("root_zone_diagnostics").block_specimen()
    with_root, without = r["ratio_lumped_over_fea"], r["ratio_without_root_over_fea"]
    for i in (0, 2, 3, 4):
        assert abs(with_root[i] - 1.0) < abs(without[i] - 1.0), (i, with_root, without)
        assert with_root[i] < 1.0, (i, with_root)
