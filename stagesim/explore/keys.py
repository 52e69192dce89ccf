"""Design keys of a sweep or an optimisation: patterns, command-line specs and applying values.

A *key pattern* names one or more numeric design keys, dotted as in the TOML file:

* ``axes.x.lever.pivot.thickness`` - that one key (the x axis only);
* ``axes.*.lever.pivot.thickness`` - ``*`` matches any one level, here both axes;
* ``lever.pivot.thickness`` - a key that is not a top-level key of the design file is looked up under
  every axis: the same as ``axes.*.lever.pivot.thickness``;
* ``lever.{pivot,input_hinge,output_hinge}.thickness`` - braces list alternatives (all three lever
  hinges of both axes here).

All keys a pattern names are set to the same value: one sweep variable or one free dimension.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
import types
import typing
from dataclasses import dataclass

import numpy as np

from stagesim import design as _design
from stagesim.design import StageDesign, design_to_dict, validate_design
from stagesim.exceptions import DesignError, InputError

__all__ = [
    "Variable", "FreeVariable", "Constraint", "expand_key", "parse_vary", "parse_free", "parse_constraint",
    "apply_values", "key_unit",
]


@dataclass(frozen=True)
class Variable:
    """One swept quantity: the design keys it sets and its grid values.

    Attributes
    ----------
    name : str
        The pattern as given (the column name in the results table).
    keys : tuple of str
        Concrete dotted design keys, all set to the same value.
    values : tuple
        Grid values, in the design file's SI unit (:func:`key_unit`).
    """

    name: str
    keys: tuple[str, ...]
    values: tuple


@dataclass(frozen=True)
class FreeVariable:
    """One free dimension of an optimisation: its design keys and bounds [SI unit of the keys]."""

    name: str
    keys: tuple[str, ...]
    lower: float
    upper: float


@dataclass(frozen=True)
class Constraint:
    """``column >= bound`` or ``column <= bound`` on an output column of the results table."""

    column: str
    op: str
    bound: float

    @property
    def scale(self) -> float:
        """Normalisation of the violation: |bound|, or 1 for a zero bound."""
        return abs(self.bound) if self.bound != 0.0 else 1.0

    def margin(self, value) -> float:
        """Normalised slack, >= 0 when satisfied; -inf for a missing value."""
        if value is None or not math.isfinite(value):
            return -math.inf
        slack = value - self.bound if self.op == ">=" else self.bound - value
        return slack / self.scale

    def satisfied(self, value) -> bool:
        return self.margin(value) >= 0.0

    def __str__(self) -> str:
        return f"{self.column}{self.op}{self.bound!r}"


# --------------------------------------------------------------------------------------- key patterns


def _brace_expand(pattern: str) -> list[str]:
    match = re.search(r"\{([^{}]*)\}", pattern)
    if not match:
        return [pattern]
    head, tail = pattern[: match.start()], pattern[match.end():]
    out = []
    for alt in match.group(1).split(","):
        out += _brace_expand(head + alt.strip() + tail)
    return out


def _leaves(tree: dict, prefix: str = "") -> dict[str, object]:
    out = {}
    for k, v in tree.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict):
            out.update(_leaves(v, key))
        else:
            out[key] = v
    return out


def _match(tree, parts: list[str], done: list[str], option: str, pattern: str) -> list[str]:
    if not parts:
        if isinstance(tree, dict):
            known = ", ".join(sorted(tree))
            raise InputError(option, f"{pattern!r}: {'.'.join(done)} is a table, not a value (keys in it: {known})")
        return [".".join(done)]
    if not isinstance(tree, dict):
        raise InputError(option, f"{pattern!r}: {'.'.join(done)} is a value, it has no key {parts[0]!r}")
    head, rest = parts[0], parts[1:]
    if head == "*":
        out, errors = [], []
        for k in tree:
            if isinstance(tree[k], dict) or not rest:
                try:
                    out += _match(tree[k], rest, done + [k], option, pattern)
                except InputError as err:
                    errors.append(err)
        if not out and errors:
            raise errors[0]
        return out
    if head not in tree:
        where = ".".join(done) or "the top level"
        known = ", ".join(sorted(tree))
        raise InputError(option, f"unknown design key {pattern!r}: no {head!r} under {where} (known: {known})")
    return _match(tree[head], rest, done + [head], option, pattern)


def expand_key(design: StageDesign, pattern: str, option: str = "key") -> tuple[str, ...]:
    """Concrete dotted keys named by `pattern` (see the module notes); :class:`InputError` if none.

    Parameters
    ----------
    design : StageDesign
        The base design: keys are looked up in its TOML form (:func:`stagesim.design.design_to_dict`).
    pattern : str
        A dotted key, with optional ``*`` levels and ``{a,b}`` alternatives.
    option : str
        Option named in error messages (``--vary``, ``--free``).
    """
    pattern = pattern.strip()
    if not pattern or not re.fullmatch(r"[A-Za-z0-9_.*{},]+", pattern):
        raise InputError(option, f"{pattern!r} is not a dotted design key (e.g. axes.x.lever.pivot.thickness)")
    tree = design_to_dict(design)
    keys: list[str] = []
    for alt in _brace_expand(pattern):
        parts = alt.split(".")
        if any(not p for p in parts):
            raise InputError(option, f"{pattern!r} has an empty level")
        bare = parts[0] not in tree and parts[0] != "*"
        if bare:
            parts = ["axes", "*"] + parts  # a per-axis key given without its axis: both axes
        try:
            found = _match(tree, parts, [], option, pattern)
        except InputError as err:
            if bare and len(parts) == 3:
                known = ", ".join(sorted(tree))
                raise InputError(option, f"unknown design key {pattern!r}: neither a top-level key ({known}) "
                                         f"nor a key of an axis") from None
            raise err from None
        if not found:
            raise InputError(option, f"design key pattern {pattern!r} matches no value")
        keys += [k for k in found if k not in keys]
    for key in keys:
        if _field_of(key)[1] is not float:
            raise InputError(option, f"{key} is not a number ({key_unit(key)} value {_leaves(tree)[key]!r}); "
                                     "only numeric keys can be varied")
    return tuple(keys)


# --------------------------------------------------------------------------------------- applying values


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


def _scalar_type(tp):
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0]
    return tp


@functools.lru_cache(maxsize=None)
def _field_of(key: str) -> tuple[dataclasses.Field, type]:
    """The dataclass field behind a concrete dotted key and its scalar type."""
    cls = StageDesign
    parts = key.split(".")
    i = 0
    while True:
        if i >= len(parts) or not dataclasses.is_dataclass(cls):
            raise DesignError(key, "not a value of the design file")
        name = parts[i]
        f = next((f for f in dataclasses.fields(cls) if f.name == name), None)
        if f is None:
            raise DesignError(key, "unknown key")
        tp = _hints(cls)[name]
        if typing.get_origin(tp) is dict:  # axes.<name>
            if i + 1 >= len(parts) or parts[i + 1] not in _design.AXIS_NAMES:
                raise DesignError(key, f"unknown axis (known: {', '.join(_design.AXIS_NAMES)})")
            cls, i = _design.AxisDesign, i + 2
            continue
        if i == len(parts) - 1:
            return f, _scalar_type(tp)
        cls, i = tp, i + 1


def key_unit(key: str) -> str:
    """Unit of a concrete design key as in the design file (``m``, ``Pa``, ``-`` ...)."""
    f, _ = _field_of(key)
    return f.metadata.get("unit", "-")


def _set(obj, parts: list[str], value, key: str):
    head = parts[0]
    if isinstance(obj, dict):  # the axes table
        new = dict(obj)
        new[head] = _set(obj[head], parts[1:], value, key)
        return new
    cls = type(obj)
    if len(parts) == 1:
        f = next(f for f in dataclasses.fields(cls) if f.name == head)
        # the design file's own single-value check: type, finiteness, sign, with its error messages
        parsed = _design._parse_scalar(value, _hints(cls)[head], key, dict(f.metadata))
        return dataclasses.replace(obj, **{head: parsed})
    return dataclasses.replace(obj, **{head: _set(getattr(obj, head), parts[1:], value, key)})


def apply_values(design: StageDesign, values: dict[str, object]) -> StageDesign:
    """Copy of `design` with concrete dotted keys set, validated like a design file.

    The same as successive :func:`stagesim.design.replace_key` calls (single-value checks, then the
    cross-key checks of :func:`stagesim.design.validate_design`) without re-parsing the whole design, which
    would cost a quarter of an evaluation. Overlapping parts are found later, by the layout.
    """
    for key, value in values.items():
        _field_of(key)  # unknown key -> DesignError naming it
        if isinstance(value, np.generic):
            value = value.item()
        design = _set(design, key.split("."), value, key)
    validate_design(design)
    return design


# --------------------------------------------------------------------------------------- command-line specs

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"


def _number(text: str, option: str, what: str) -> float:
    text = text.strip()
    if not re.fullmatch(_NUMBER, text):
        raise InputError(option, f"{what} {text!r} is not a number")
    value = float(text)
    if not math.isfinite(value):
        raise InputError(option, f"{what} {text!r} is not finite")
    return value


def _split(spec: str, option: str, form: str) -> tuple[str, str]:
    if spec.count("=") != 1:
        raise InputError(option, f"{spec!r}: expected {form}")
    key, rhs = spec.split("=")
    if not key.strip() or not rhs.strip():
        raise InputError(option, f"{spec!r}: expected {form}")
    return key.strip(), rhs.strip()


def parse_vary(spec: str, design: StageDesign) -> Variable:
    """``KEY=START:STOP:N`` (N values, linearly spaced, both ends included, rounded to 12 significant
    digits) or ``KEY=v1,v2,...``."""
    option = "--vary"
    form = "KEY=START:STOP:N or KEY=V1,V2,..."
    key, rhs = _split(spec, option, form)
    if ":" in rhs:
        fields = rhs.split(":")
        if len(fields) != 3:
            raise InputError(option, f"{spec!r}: a range is START:STOP:N, got {len(fields)} fields")
        start = _number(fields[0], option, "START")
        stop = _number(fields[1], option, "STOP")
        if not re.fullmatch(r"\d+", fields[2].strip()) or int(fields[2]) < 1:
            raise InputError(option, f"{spec!r}: N must be an integer >= 1, got {fields[2].strip()!r}")
        n = int(fields[2])
        if n == 1 and start != stop:
            raise InputError(option, f"{spec!r}: N = 1 needs START = STOP")
        # 12 significant digits: 0.8e-3:2e-3:7 gives 0.0008, not linspace's 0.0007999999999999999
        values = tuple(float(f"{v:.12g}") for v in np.linspace(start, stop, n))
    else:
        values = tuple(_number(v, option, "value") for v in rhs.split(","))
    keys = expand_key(design, key, option)
    return Variable(key, keys, values)


def parse_free(spec: str, design: StageDesign) -> FreeVariable:
    """``KEY=LO:HI``: a free dimension between its bounds."""
    option = "--free"
    key, rhs = _split(spec, option, "KEY=LO:HI")
    fields = rhs.split(":")
    if len(fields) != 2:
        raise InputError(option, f"{spec!r}: expected KEY=LO:HI")
    lo, hi = _number(fields[0], option, "LO"), _number(fields[1], option, "HI")
    if not hi > lo:
        raise InputError(option, f"{spec!r}: HI = {hi!r} must exceed LO = {lo!r}")
    return FreeVariable(key, expand_key(design, key, option), lo, hi)


def parse_constraint(spec: str, columns) -> Constraint:
    """``COLUMN>=VALUE`` or ``COLUMN<=VALUE`` on a numeric output column (`columns`: the known ones)."""
    option = "--constraint"
    match = re.fullmatch(r"\s*([A-Za-z0-9_]+)\s*(>=|<=|>|<)\s*(\S+)\s*", spec)
    if not match:
        raise InputError(option, f"{spec!r}: expected COLUMN>=VALUE or COLUMN<=VALUE, e.g. travel_m>=25e-6")
    column, op, value = match.groups()
    if column not in columns:
        raise InputError(option, f"{spec!r}: unknown output column {column!r} (known: {', '.join(columns)})")
    op = {">": ">=", "<": "<="}.get(op, op)
    return Constraint(column, op, _number(value, option, "bound"))
