"""The parser's memos (stagesim.design.memo): a memoised parse gives exactly what a fresh one gives.

Each test parses variants in an order that would expose a stale memo entry (a value read from an earlier
variant), and compares with a fresh parse (every memo emptied first): the same design, every float the
same bits, or the same error message.
"""

import copy
import dataclasses
import math
import tomllib

import pytest

from stagesim.design import design_from_dict
from stagesim.design.memo import Memo, clear_memos, exact_key
from stagesim.design.write import set_value
from stagesim.exceptions import DesignError
from stagesim.explore.keys import apply_values

from conftest import MIXED_TOML

PIVOT = "templates.axis.flexures.pivot.thickness"


@pytest.fixture(scope="module")
def data():
    return tomllib.loads(MIXED_TOML.read_text())


def _exact(obj):
    """A form of `obj` that is equal only if every field and every float's bits are."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return type(obj).__name__, tuple((f.name, _exact(getattr(obj, f.name))) for f in dataclasses.fields(obj))
    if isinstance(obj, float):
        return float.hex(obj)
    if isinstance(obj, (list, tuple)):
        return type(obj).__name__, tuple(_exact(v) for v in obj)
    if isinstance(obj, dict):
        return tuple((k, _exact(v)) for k, v in obj.items())
    return type(obj).__name__, obj


def _parse(data):
    """(exact form, None) of the parsed design, or (None, (type, message)) of the error."""
    try:
        return _exact(design_from_dict(copy.deepcopy(data))), None
    except Exception as err:  # noqa: BLE001 - the error itself is compared
        return None, (type(err).__name__, str(err))


def _fresh(data):
    clear_memos()
    return _parse(data)


def _edited(data, key, value):
    d = copy.deepcopy(data)
    set_value(d, key, value)
    return d


def test_parameter_used_by_an_expression_changes_the_items_that_use_it(data):
    # R_hinge is the radius of the notches and enters the lever's and the stack's positions.
    base = design_from_dict(copy.deepcopy(data))
    other = design_from_dict(_edited(data, "parameters.R_hinge", 0.0031))
    pivots = [f for f in other.mechanism.flexures if f.name == "x_pivot"]
    assert pivots[0].radius == 0.0031
    assert [f for f in base.mechanism.flexures if f.name == "x_pivot"][0].radius == 0.003
    assert base.mechanism.stacks[0].tip != other.mechanism.stacks[0].tip
    # Three values or more: the second is stored by the names its items use, the third looks there.
    variants = [data] + [_edited(data, "parameters.R_hinge", r) for r in (0.0031, 0.0032, 0.0033)] + [data]
    memoised = [_parse(v) for v in variants]
    assert memoised == [_fresh(v) for v in variants]


def test_template_parameter_of_one_use_changes_that_use_only(data):
    d = design_from_dict(_edited(data, "use.y_.parameters.sensor_misalignment", 0.02))
    sensors = {s.name: s.misalignment for s in d.mechanism.sensors}
    assert sensors == {"x_sensor": 0.0, "y_sensor": 0.02}
    assert _parse(_edited(data, "use.y_.parameters.sensor_misalignment", 0.02)) == \
        _fresh(_edited(data, "use.y_.parameters.sensor_misalignment", 0.02))


def test_sweep_of_a_key_and_of_a_parameter_match_fresh_parses(mixed_design):
    for key, values in ((PIVOT, (1.0e-3, 1.1e-3, 1.0e-3, 1.2e-3)),
                        ("parameters.t_hinge", (1.3e-3, 1.4e-3, 1.5e-3, 1.3e-3, 1.6e-3))):
        memoised = [_exact(apply_values(mixed_design, {key: v})) for v in values]
        fresh = []
        for v in values:
            clear_memos()
            fresh.append(_exact(apply_values(mixed_design, {key: v})))
        assert memoised == fresh, key


def test_invalid_value_after_valid_ones_raises_the_same_message(mixed_design):
    def message(value):
        with pytest.raises(DesignError) as err:
            apply_values(mixed_design, {PIVOT: value})
        return str(err.value)

    clear_memos()
    fresh = {v: message(v) for v in (-1e-3, 0.01, 2.0)}
    for v in (-1e-3, 0.01, 2.0):
        apply_values(mixed_design, {PIVOT: 1.0e-3})
        assert message(v) == fresh[v]
        assert message(v) == fresh[v]  # errors are not stored: the same again
    assert "templates.axis.flexures.pivot@x_.thickness" in fresh[-1e-3]


def test_values_equal_but_of_another_type_or_sign_are_told_apart(data):
    # 1 == 1.0 == True and 0.0 == -0.0: a memo keyed on equality would hand out the wrong result.
    cases = [
        ("parts.platform.elastic", (True, 1, False, 0, True)),
        ("templates.axis.sensors.sensor.misalignment", (0.0, -0.0, 0.0)),
        ("frame.shapes", ([{"circle": {"radius": 0.01, "points": 16}}], [{"circle": {"radius": 0.01, "points": 16.0}}],
                          [{"circle": {"radius": 0.01, "points": True}}], [{"circle": {"radius": 0.01, "points": 16}}])),
    ]
    for key, values in cases:
        memoised = [_parse(_edited(data, key, v)) for v in values]
        assert memoised == [_fresh(_edited(data, key, v)) for v in values], key
    signs = [math.copysign(1.0, design_from_dict(_edited(data, cases[1][0], v)).mechanism.sensors[0].misalignment)
             for v in cases[1][1]]
    assert signs == [1.0, -1.0, 1.0]


def test_data_changed_in_place_is_parsed_again(data):
    d = copy.deepcopy(data)
    first = design_from_dict(d, copy_data=False)
    d["templates"][0]["flexures"][0]["thickness"] = 1.2e-3  # the same table object, changed
    second = design_from_dict(d, copy_data=False)
    assert [f.thickness for f in first.mechanism.flexures if f.name == "x_pivot"] == [first.parameters["t_hinge"]]
    assert [f.thickness for f in second.mechanism.flexures if f.name == "x_pivot"] == [1.2e-3]


def test_results_do_not_share_what_a_caller_may_change(data):
    first = design_from_dict(copy.deepcopy(data))
    first.parameters["R_hinge"] = 1.0
    second = design_from_dict(copy.deepcopy(data))
    assert second.parameters["R_hinge"] == 0.003
    assert second.source is not first.source


def test_memo_is_bounded_and_stores_successes_only():
    memo = Memo(maxsize=2)
    calls = []

    def compute(x):
        calls.append(x)
        if x < 0:
            raise ValueError(x)
        return x * 2

    assert [memo.get(k, compute, k) for k in (1, 2, 1, 3)] == [2, 4, 2, 6]
    assert calls == [1, 2, 3] and len(memo) == 2  # 2 went (least recently used), 1 stayed
    assert memo.get(2, compute, 2) == 4 and calls == [1, 2, 3, 2]
    for _ in range(2):
        with pytest.raises(ValueError):
            memo.get(-1, compute, -1)
    assert calls[-2:] == [-1, -1]
    assert memo.get(None, compute, 5) == 10 and len(memo) == 2  # no key: not stored


def test_exact_key_tells_types_and_signs_apart():
    keys = [exact_key(v) for v in (1, 1.0, True, 0.0, -0.0, "1", [1.0], (1.0,))]
    assert len(set(keys)) == len(keys)
    assert exact_key(lambda: 0) is None


def test_error_naming_every_parameter_follows_the_parameters(data):
    # The message lists every known name, more than the memo keys on: an error is never stored.
    bad = _edited(data, "templates.axis.flexures.pivot.radius", "R_hinge + nope")
    variants = [bad, _edited(bad, "parameters.zzz", 1.0), bad]
    memoised = [_parse(v) for v in variants]
    assert memoised == [_fresh(v) for v in variants]
    assert "zzz" in memoised[1][1][1] and "zzz" not in memoised[0][1][1]
