"""What a sweep or an optimisation will condense, and the rigid-part screening model (docs/design-sweeps.md).

A variant that changes a flexure joined to an elastic part needs that part's condensation again (a 3-D
FEA, seconds). The plan is found from the variants' layouts and the cache alone: these tests never
condense anything (an empty cache folder, counted, not filled), so they run in seconds.
"""

import json

import pytest

from stagesim.cli import main
from stagesim.design import load_design, loads_design, with_part_model
from stagesim.elastic import condensation_contents, pending_condensations, selects_elastic
from stagesim.exceptions import DesignError
from stagesim.explore.condensations import changed_elastic_parts, condensation_plan, moved_elastic_parts
from stagesim.explore.keys import apply_values, parse_free, parse_vary
from stagesim.layout import build_layout

from conftest import DEFAULT_TOML, MIXED_TOML

PIVOT = "templates.axis.flexures.pivot.thickness"
#: The reference stage's nine elastic parts (models/yong2009.toml, simulation.parts = "elastic").
NINE = {"platform", "x_drive_bar", "x_lever", "x_link", "x_guide_bar", "y_drive_bar", "y_lever", "y_link",
        "y_guide_bar"}


@pytest.fixture(scope="module")
def reference():
    return load_design(DEFAULT_TOML)


def test_the_pivots_change_only_the_levers_condensations(reference):
    # The pivot notch joins the lever to the frame: only the lever's mesh (with the notch's stub) changes.
    base = condensation_contents(build_layout(reference))
    variant = condensation_contents(build_layout(apply_values(reference, {PIVOT: 1.05e-3})))
    assert set(base) == NINE
    assert sorted(p for p in base if base[p] != variant[p]) == ["x_lever", "y_lever"]


#: The parts of the reference stage condensed themselves: the y axis is the x axis turned by 90 degrees,
#: so its four parts are moved copies of the x parts (stagesim.congruence).
CONDENSED = {"platform", "x_drive_bar", "x_lever", "x_link", "x_guide_bar"}


def test_a_plan_counts_each_distinct_condensation_once(reference, tmp_path):
    # Two pivot values, an empty cache: the parts the pivot does not touch are one condensation each for
    # both variants, the x lever one per value; the y parts are moved copies of the x parts (both axes
    # take the template's pivot), so they are never condensed.
    plan = condensation_plan(reference, [parse_vary(f"{PIVOT}=1.0e-3,1.1e-3", reference)], tmp_path)
    assert plan.by_part == {**dict.fromkeys(CONDENSED - {"x_lever"}, 1), "x_lever": 2}
    assert plan.to_compute == 6
    assert plan.variants == 2
    assert not any(tmp_path.iterdir())  # planning computes nothing


def test_an_invalid_variant_is_left_out_of_the_plan(reference, tmp_path):
    # A notch thicker than twice its radius is no design: that variant's row will be "invalid", and it
    # needs no condensation.
    plan = condensation_plan(reference, [parse_vary(f"{PIVOT}=0.02,1.1e-3", reference)], tmp_path)
    assert plan.variants == 1
    assert plan.by_part["x_lever"] == 1
    assert "y_lever" not in plan.by_part


def test_an_optimisation_is_told_which_parts_its_free_dimensions_change(reference):
    free = [parse_free(f"{PIVOT}=0.9e-3:1.3e-3", reference)]
    assert changed_elastic_parts(reference, free) == ("x_lever", "y_lever")
    # Both levers take the template's pivot: the y lever stays the x lever's moved copy at both bounds;
    # every y part is one, changed or not (the caller keeps the changed ones).
    assert moved_elastic_parts(reference, free) == ("y_drive_bar", "y_lever", "y_link", "y_guide_bar")


def test_rigid_designs_plan_nothing(tmp_path):
    mixed = load_design(MIXED_TOML)  # simulation.parts = "rigid"
    assert not selects_elastic(mixed)
    assert condensation_plan(mixed, [parse_vary(f"{PIVOT}=1.0e-3,1.1e-3", mixed)], tmp_path).to_compute == 0
    assert changed_elastic_parts(mixed, [parse_free(f"{PIVOT}=0.9e-3:1.3e-3", mixed)]) == ()


def test_a_rigid_part_model_makes_every_part_and_every_variant_rigid(reference, tmp_path):
    rigid = with_part_model(reference, "rigid")
    assert rigid.simulation.parts == "rigid"
    assert not selects_elastic(rigid)
    assert pending_condensations(build_layout(rigid), tmp_path) == {}
    variant = apply_values(rigid, {PIVOT: 1.05e-3})  # re-parsed from the changed source
    assert variant.simulation.parts == "rigid"
    assert reference.simulation.parts == "elastic"  # the original is not changed
    # Everything else is the same design.
    assert rigid.mechanism.flexures == reference.mechanism.flexures


def test_the_part_model_overrides_a_parts_own_elastic_key():
    text = MIXED_TOML.read_text()
    assert text.count('name = "platform"') == 1
    design = loads_design(text.replace('name = "platform"', 'name = "platform"\nelastic = true', 1))
    assert selects_elastic(design)
    assert not selects_elastic(with_part_model(design, "rigid"))
    # ... and the other way: every part elastic where it can be (a part's own elastic = false removed).
    rigid_own = loads_design(text.replace('name = "platform"', 'name = "platform"\nelastic = false', 1)
                             .replace('parts = "rigid"', 'parts = "elastic"', 1))
    assert not next(p for p in rigid_own.mechanism.parts if p.name == "platform").elastic
    elastic = with_part_model(rigid_own, "elastic")
    assert elastic.simulation.parts == "elastic"
    assert next(p for p in elastic.mechanism.parts if p.name == "platform").elastic is None


def test_an_unknown_part_model_is_refused():
    with pytest.raises(DesignError, match="simulation.parts"):
        with_part_model(load_design(MIXED_TOML), "soft")


def test_a_sweep_with_rigid_parts_reports_it(capsys):
    code = main(["design", "sweep", str(DEFAULT_TOML), "--parts", "rigid", "--vary", f"{PIVOT}=1.0e-3,1.1e-3",
                 "--workers", "1", "--modes", "3", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["parts"] == "rigid"
    assert out["condensations_to_compute"] == 0
    assert out["counts"]["ok"] == 2


def test_an_optimisation_with_rigid_parts_writes_the_optimum_into_the_files_own_design(tmp_path, capsys):
    # The search is a screening: the written design keeps the file's part model (elastic) and takes the
    # optimum's dimension.
    output = tmp_path / "best.toml"
    code = main(["design", "optimize", str(DEFAULT_TOML), "--parts", "rigid", "--free", f"{PIVOT}=0.9e-3:1.3e-3",
                 "--maximize", "first_mode_hz", "--maxiter", "1", "--popsize", "2", "--no-polish",
                 "--workers", "1", "--modes", "3", "-o", str(output), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    assert out["parts"] == "rigid"
    written = load_design(output)
    assert written.simulation.parts == "elastic"
    assert "searched with rigid parts" in output.read_text()
    pivots = {f.thickness for f in written.mechanism.flexures if f.name.endswith("pivot")}
    assert pivots == {out["free"][0]["value"]}
