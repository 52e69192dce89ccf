"""Design keys of a sweep or an optimisation: patterns, command-line specs and applying values.

A *key pattern* names one or more numeric keys of the design file, dotted as in the file
(:mod:`stagesim.design.write`: arrays of tables are entered by the entry's name):

* ``t_hinge`` - a bare name is a parameter: the same as ``parameters.t_hinge``;
* ``templates.axis.flexures.pivot.thickness`` - that one key (here in a template, so every use of it);
* ``flexures.*.thickness`` - ``*`` matches any one level (here every flexure declared at the top level);
* ``templates.axis.flexures.{pivot,input_hinge}.thickness`` - braces list alternatives.

A key holds a number or an expression; a swept value replaces it by a number. All keys a pattern names
are set to the same value: one sweep variable or one free dimension.
"""

from __future__ import annotations

import fnmatch
import math
import re
from dataclasses import dataclass

import numpy as np

from stagesim.design import StageDesign, design_from_dict, numeric_keys
from stagesim.design.components import (
    CapacitiveSensor, ChargeAmplifier, DampingSpec, MaterialSpec, PiezoStack, SimulationSpec,
)
from stagesim.design.tables import unit_of
from stagesim.design.write import with_value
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


def expand_key(design: StageDesign, pattern: str, option: str = "key") -> tuple[str, ...]:
    """Concrete dotted keys named by `pattern` (see the module notes); :class:`InputError` if none.

    Parameters
    ----------
    design : StageDesign
        The base design: keys are looked up in its file (:func:`stagesim.design.numeric_keys`).
    pattern : str
        A dotted key, with optional ``*`` levels and ``{a,b}`` alternatives, or a parameter name.
    option : str
        Option named in error messages (``--vary``, ``--free``).
    """
    pattern = pattern.strip()
    if not pattern or not re.fullmatch(r"[A-Za-z0-9_.*{},@]+", pattern):
        raise InputError(option, f"{pattern!r} is not a dotted design key (e.g. t_hinge or "
                                 "templates.axis.flexures.pivot.thickness)")
    numeric = numeric_keys(design)
    top = set(design.source)
    keys: list[str] = []
    for alt in _brace_expand(pattern):
        parts = alt.split(".")
        if any(not p for p in parts):
            raise InputError(option, f"{pattern!r} has an empty level")
        if parts[0] not in top and parts[0] != "*":
            if len(parts) == 1 and f"parameters.{alt}" in numeric:
                parts = ["parameters", alt]
            else:
                params = ", ".join(design.source.get("parameters", {})) or "none"
                raise InputError(option, f"unknown design key {pattern!r}: neither a top-level key "
                                         f"({', '.join(sorted(top))}) nor a parameter ({params})")
        found = [k for k in numeric if _matches(k.split("."), parts)]
        if not found:
            close = [k for k in numeric if k.startswith(parts[0] + ".")][:8]
            raise InputError(option, f"design key pattern {pattern!r} matches no numeric value"
                                     + (f" (numeric keys there include {', '.join(close)})" if close else ""))
        keys += [k for k in found if k not in keys]
    return tuple(keys)


def _matches(key_parts: list[str], pattern_parts: list[str]) -> bool:
    return len(key_parts) == len(pattern_parts) and all(
        fnmatch.fnmatchcase(k, p) if p == "*" else k == p for k, p in zip(key_parts, pattern_parts))


# --------------------------------------------------------------------------------------- applying values

_TABLES = {"material": MaterialSpec, "piezo": PiezoStack, "charge_amplifier": ChargeAmplifier,
           "sensor": CapacitiveSensor, "damping": DampingSpec, "simulation": SimulationSpec}
# Units of the mechanism's numeric keys by their last level (docs/model.md).
_ITEM_UNITS = {"thickness": "m", "radius": "m", "length": "m", "spacing": "m", "centre": "m", "ends": "m",
               "tip": "m", "point": "m", "size": "m", "translate": "m", "z": "m", "mass": "kg",
               "misalignment": "rad", "rotate": "rad", "angle": "rad", "direction": "-", "points": "-"}


def key_unit(key: str) -> str:
    """Unit of a concrete design key (``m``, ``Pa``, ``-`` ...); ``SI`` for a parameter (no declared unit)."""
    parts = [p for p in key.split(".") if not p.isdigit()]
    if parts[0] == "parameters" or (len(parts) >= 3 and parts[-2] == "parameters"):
        return "SI"
    if parts[0] == "plate_thickness":
        return "m"
    if parts[0] in _TABLES:
        cls = _TABLES[parts[0]]
        if parts[0] == "piezo" and len(parts) > 2 and parts[1] == "hysteresis":
            return "-"
        try:
            return unit_of(cls, parts[-1])
        except KeyError:
            pass
    for p in reversed(parts):
        if p in _ITEM_UNITS:
            return _ITEM_UNITS[p]
    return "-"


def apply_values(design: StageDesign, values: dict[str, object]) -> StageDesign:
    """Copy of `design` with concrete dotted keys set to numbers, parsed and checked like a design file.

    Overlapping parts and the other geometric checks are found later, by the layout.
    """
    if not values:
        return design
    data = design.source  # each key copies only its path (with_value); the base design is not changed
    for key, value in values.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise DesignError(key, f"must be a finite number in {key_unit(key)}, got {value!r}")
        data = with_value(data, key, value)
    return design_from_dict(data, copy_data=False)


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
