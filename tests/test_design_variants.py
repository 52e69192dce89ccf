"""Design variants share the base design's data: editing by path copy, memoised expression evaluation."""

import copy

import pytest

from stagesim.design import design_from_dict, replace_key
from stagesim.design.expressions import evaluate
from stagesim.design.write import set_value, with_value
from stagesim.exceptions import DesignError
from stagesim.explore.keys import apply_values

PIVOT = "templates.axis.flexures.pivot.thickness"


def test_with_value_equals_a_deep_copy_set_in_place(mixed_design):
    for key, value in [(PIVOT, 1.2e-3), ("parameters.t_hinge", 1.1e-3), ("use.y_.parameters.extra", 2.0),
                       ("plate_thickness", 0.01)]:
        expected = copy.deepcopy(mixed_design.source)
        set_value(expected, key, value)
        assert with_value(mixed_design.source, key, value) == expected


def test_with_value_raises_what_set_value_raises(mixed_design):
    for key in ["templates.nothing.flexures.pivot.thickness", "templates.axis.flexures.9.thickness",
                "plate_thickness.x", "a..b"]:
        with pytest.raises(DesignError) as edited:
            with_value(mixed_design.source, key, 1.0)
        with pytest.raises(DesignError) as in_place:
            set_value(copy.deepcopy(mixed_design.source), key, 1.0)
        assert str(edited.value) == str(in_place.value)


def test_variants_leave_the_base_design_unchanged(mixed_design):
    before = copy.deepcopy(mixed_design.source)
    variant = apply_values(mixed_design, {PIVOT: 1.2e-3, "use.y_.parameters.sensor_misalignment": 1e-3})
    replace_key(mixed_design, "parameters.t_hinge", 1.1e-3)
    assert mixed_design.source == before
    assert variant.source != before
    assert design_from_dict(copy.deepcopy(variant.source)) == variant


def test_memoised_expression_gives_the_same_value_for_every_scope():
    text = "2 * a + max(b, 1e-3) ** 2 - sqrt(a)"
    for a, b in [(1.0, 2.0), (4.0, -1.0), (9.0, 0.5)]:
        assert evaluate(text, {"a": a, "b": b}, "k") == 2 * a + max(b, 1e-3) ** 2 - a ** 0.5
    with pytest.raises(DesignError, match="unknown name 'b'"):
        evaluate(text, {"a": 1.0}, "k")
