"""The root zone of a notch between elastic parts (issue 13): a block on two notches against a 3-D FEA.

tests/data/notch_block.toml is one elastic block (40 x 26 mm) hung on two right-circular notches of the
reference stage's lever-hinge size (t = 1.39 mm, R = 3 mm, b = 12.8 mm) and pushed through a third. Its
six block modes each load mainly one direction of the notches: z (bounce), y, rz, torsion rx, axial x and
out-of-plane bending ry. The 3-D FEA (stagesim.check, 34 k unknowns, seconds) is the reference; each FEA
(elastic parts, and parts 1000x stiffer) runs once for the module (an FEA cache in a temporary folder:
the FEA does not depend on the lumped model's options)."""

from pathlib import Path

import pytest

from stagesim.check import run_check
from stagesim.design import load_design
from stagesim.design.write import replace_key
from stagesim.stage import build_stage
from stagesim.statics import compute_statics

SPECIMEN = Path(__file__).resolve().parent / "data" / "notch_block.toml"
#: The six block modes (the seventh, the stack pad on its notch near 100 kHz, is not compared).
BLOCK_MODES = 6
#: The modes of the notches' stiff directions: bounce z, twist rx, twist 2 ry, in-plane 3 axial x.
STIFF = ("block bounce", "block twist", "block twist 2", "block in-plane 3")


@pytest.fixture(scope="module")
def fea_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("root_zone_fea")


def _rows(fea_cache, parts: str, part_modulus_factor: float, **keys) -> dict[str, float]:
    design = replace_key(load_design(SPECIMEN), "simulation.parts", parts)
    for key, value in keys.items():
        design = replace_key(design, key.replace("__", "."), value)
    result = run_check(build_stage(design), "3d", n_modes=BLOCK_MODES + 1, part_modulus_factor=part_modulus_factor,
                       cache_dir=fea_cache)
    rows = [r for r in result.modes if r.label.startswith("block")]
    assert len(rows) == BLOCK_MODES and all(r.mac > 0.98 for r in rows), [(r.label, r.mac) for r in rows]
    return {r.label: r.error_rel for r in rows}


@pytest.mark.slow
def test_notches_between_rigid_blocks_match_the_3d_fea(fea_cache):
    """Rigid blocks in both models (the FEA's parts 1000x stiffer): the notch springs alone. With their
    3-D factors (notch_model = "closed_3d", the default; stagesim.flexures.notch_3d) measured -0.9 to
    +0.0 %: within 2 %, the factors' fit error at this notch's size (a point of the fit) plus the FEA's
    own mesh change on refinement (0.3 %). The plain closed forms: -5.4 % (rz) to -1.1 % (z), within 6 %,
    the spread of the one-notch 3-D study between rigid blocks (docs/theory.md section 1)."""
    corrected = _rows(fea_cache, "rigid", 1000.0)
    assert max(abs(e) for e in corrected.values()) < 0.02, corrected
    closed = _rows(fea_cache, "rigid", 1000.0, notch_model="closed")
    assert max(abs(e) for e in closed.values()) < 0.06, closed


@pytest.fixture(scope="module")
def elastic_errors(fea_cache):
    return _rows(fea_cache, "elastic", 1.0)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="issue 13: with the interior compliance and the 3-D notch factors the block "
                                       "modes are -1.4 to -4.2 % (rz the most); goal 3 %")
def test_notches_between_elastic_blocks_match_the_3d_fea(elastic_errors):
    """Elastic block in both models, the defaults (notches with their 3-D factors and root zones, the
    block's interior compliance): within 3 % of the FEA would be issue 13's goal on this specimen.
    Measured: bounce -1.4 %, y -2.5 %, rz -4.2 %, twist -2.9 %, twist 2 -3.0 %, axial x -2.8 %
    (docs/model.md section 8)."""
    assert max(abs(e) for e in elastic_errors.values()) < 0.03, elastic_errors


@pytest.mark.slow
def test_elastic_block_is_held_within_five_percent(elastic_errors):
    """The present state, held: every block mode within 5 % (measured at most -4.2 %, rz; 0.8 % margin,
    about the FEA's own mesh change on refinement x1.5 plus the notch factors' fit error). With the Guyan
    tie the stiff directions were +5.5 to +7.8 %, so this fails if the interior compliance is lost."""
    assert max(abs(e) for e in elastic_errors.values()) < 0.05, elastic_errors


@pytest.mark.slow
def test_interior_compliance_brings_the_stiff_directions_to_the_fea(fea_cache, elastic_errors):
    """``simulation.part_inertia = "static"`` (the default): the block's body is joined to its nodes' mean
    motion through its interior compliance (its static deformation under its own rigid-body inertia,
    nodes held; stagesim.fea.condense). The four modes of the notches' stiff directions, +6.1 to +7.8 %
    with the Guyan tie (the same notches), come within 3.5 % (measured -1.4, -2.9, -3.0, -2.8 %; the FEA
    mesh is fixed, the margin is the notch factors' fit error) and each is nearer the FEA than with the
    Guyan tie."""
    guyan = _rows(fea_cache, "elastic", 1.0, simulation__part_inertia="guyan")
    for label in STIFF:
        assert abs(elastic_errors[label]) < 0.035, (label, elastic_errors)
        assert abs(elastic_errors[label]) < abs(guyan[label]), (label, elastic_errors, guyan)
    # Statics under the stack are loads at the nodes, not on the bodies: the option leaves them unchanged.
    static = compute_statics(build_stage(load_design(SPECIMEN))).axes
    tied = compute_statics(build_stage(replace_key(load_design(SPECIMEN), "simulation.part_inertia", "guyan"))).axes
    for axis, row in static.items():
        assert row.travel == pytest.approx(tied[axis].travel, rel=1e-9)
        assert row.structure_stiffness == pytest.approx(tied[axis].structure_stiffness, rel=1e-9)


@pytest.mark.slow
def test_root_term_moves_the_block_statics_towards_the_fea():
    """The block under a static load at its centre with the Guyan tie and the plain closed forms, the model
    the root term was measured in (scripts/root_zone_diagnostics.py): in each of the notches' stiff
    directions (x, z, rx, ry) the root term brings the lumped compliance nearer the FEA's (measured
    lumped / FEA 0.90, 0.97, 0.89, 0.94 with it; 0.78, 0.89, 0.80, 0.82 without), and none is more
    compliant than the FEA. (The FEA's load is spread evenly over the block's nodes, not by mass, so
    the interior compliance, which answers mass-proportional loads, is not judged by this check.)"""
    from conftest import scripts_module

    r = scripts_module("root_zone_diagnostics").block_specimen()
    with_root, without = r["ratio_lumped_over_fea"], r["ratio_without_root_over_fea"]
    for i in (0, 2, 3, 4):
        assert abs(with_root[i] - 1.0) < abs(without[i] - 1.0), (i, with_root, without)
        assert with_root[i] < 1.0, (i, with_root)
