"""The root zone of a notch between elastic parts (issue 13): a block on two notches against a 3-D FEA.

tests/data/notch_block.toml is one elastic block (40 x 26 mm) hung on two right-circular notches of the
reference stage's lever-hinge size (t = 1.39 mm, R = 3 mm, b = 12.8 mm) and pushed through a third. Its
six block modes each load mainly one direction of the notches: z (bounce), y, rz, torsion rx, axial x and
out-of-plane bending ry. The 3-D FEA (stagesim.check, 34 k unknowns, seconds) is the reference."""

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


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 13: the lumped model lacks the notches' root-zone compliance in "
                                        "their stiff directions (measured +10.8 to +12.4 % in z, rx, ry, x)")
def test_notches_between_elastic_blocks_match_the_3d_fea():
    """Elastic block in both models: the condensed block (distributing coupling at the notch faces) plus the
    closed-form notches should give the FEA within 3 % (issue 13's goal: a few percent). Measured: y +3.0 %,
    rz +0.1 %, but z +11.3 %, rx +10.8 %, ry +12.4 %, axial x +12.1 %: the stiff directions of a notch
    joined to a part of the same material lose 20-25 % of their stiffness to the root zone, which the
    condensation's distributing face does not hold."""
    errors = _errors("elastic", 1.0)
    assert max(abs(e) for e in errors) < 0.03, errors
