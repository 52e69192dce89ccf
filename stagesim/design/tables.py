"""Strict parsing of a TOML table into a frozen dataclass, numbers possibly given as expressions.

The dataclass's fields are the table's keys; field metadata (:func:`stagesim.design.components.quantity`)
give each numeric key its unit and whether it must be positive. A float field accepts a number, a
parameter name or an expression string (:mod:`stagesim.design.expressions`) evaluated in the given
scope. Unknown keys, missing required keys, wrong types and values outside their range raise
:class:`~stagesim.exceptions.DesignError` naming the dotted key, the value and the unit.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Mapping

from stagesim.design.expressions import resolve_number
from stagesim.exceptions import DesignError

__all__ = ["from_table", "join", "number", "point", "unit_of", "REQUIRED"]

#: Marks a field without default.
REQUIRED = object()


def join(prefix: str, key: str) -> str:
    """Dotted key ``prefix.key`` (``key`` alone at the top level)."""
    return f"{prefix}.{key}" if prefix else key


def _field_default(f: dataclasses.Field):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return REQUIRED


def _is_dataclass_type(tp) -> bool:
    return isinstance(tp, type) and dataclasses.is_dataclass(tp)


def _strip_optional(tp):
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0]
    return tp


@functools.lru_cache(maxsize=None)
def _hints(cls) -> dict:
    return typing.get_type_hints(cls)


@functools.lru_cache(maxsize=256)
def _fields(cls) -> tuple[dataclasses.Field, ...]:
    # A class's fields never change once it is defined; dataclasses.fields builds the tuple anew each call.
    return dataclasses.fields(cls)


def unit_of(cls, name: str) -> str:
    """Unit of field `name` of dataclass `cls` ("-" if it has none)."""
    for f in dataclasses.fields(cls):
        if f.name == name:
            return f.metadata.get("unit", "-")
    raise KeyError(name)


def number(value, key: str, unit: str, scope: Mapping[str, float], positive: bool = False) -> float:
    """A number or expression [unit], finite, and > 0 if `positive`."""
    v = resolve_number(value, scope, key)
    if positive and not v > 0.0:
        raise DesignError(key, f"must be > 0 {unit}, got {v!r} {unit}"
                               + (f" (from {value!r})" if isinstance(value, str) else ""))
    return v


def point(value, key: str, scope: Mapping[str, float], n: int = 2, unit: str = "m") -> tuple[float, ...]:
    """A list of `n` numbers or expressions [unit], e.g. a point [x, y]."""
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise DesignError(key, f"must be a list of {n} numbers in {unit}, got {value!r}")
    return tuple(number(v, f"{key}[{i}]", unit, scope) for i, v in enumerate(value))


def _scalar(value, tp, key: str, meta: dict, scope: Mapping[str, float]):
    unit = meta.get("unit", "-")
    tp = _strip_optional(tp)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise DesignError(key, f"must be a number in {unit} or an expression, got {value!r}")
        return number(value, key, unit, scope, positive=meta.get("positive", True))
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise DesignError(key, f"must be an integer ({unit}), got {value!r}")
        if meta.get("positive", True) and not value > 0:
            raise DesignError(key, f"must be > 0 ({unit}), got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise DesignError(key, f"must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise DesignError(key, f"must be a string, got {value!r}")
        return value
    raise DesignError(key, f"unsupported value {value!r}")  # pragma: no cover


def from_table(cls, table, prefix: str, scope: Mapping[str, float], base=None, ignore: tuple[str, ...] = ()):
    """Dataclass `cls` from a TOML table; `base` (an instance of `cls`) supplies missing keys.

    Parameters
    ----------
    cls : type
        A frozen dataclass whose nested dataclass fields are sub-tables.
    table : dict
        The TOML table.
    prefix : str
        Its dotted key, for error messages.
    scope : mapping
        Parameter values for expressions.
    base : cls, optional
        Defaults for missing keys (else the dataclass defaults).
    ignore : tuple of str
        Keys of `table` that belong to the caller, not to `cls`.
    """
    if not isinstance(table, dict):
        raise DesignError(prefix or "<root>", f"must be a table, got {table!r}")
    names = {f.name for f in _fields(cls)}
    for key in table:
        if key not in names and key not in ignore:
            known = ", ".join(sorted(names | set(ignore)))
            raise DesignError(join(prefix, key), f"unknown key (known keys here: {known})")
    hints = _hints(cls)
    values = {}
    for f in _fields(cls):
        key = join(prefix, f.name)
        tp = hints[f.name]
        inherited = getattr(base, f.name) if base is not None else REQUIRED
        if _is_dataclass_type(tp):
            values[f.name] = from_table(tp, table.get(f.name, {}), key, scope,
                                        inherited if base is not None else None)
            continue
        if f.name in table:
            values[f.name] = _scalar(table[f.name], tp, key, dict(f.metadata), scope)
        elif inherited is not REQUIRED:
            values[f.name] = inherited
        else:
            default = _field_default(f)
            if default is REQUIRED or (isinstance(default, float) and math.isnan(default)):
                unit = f.metadata.get("unit", "-")
                raise DesignError(key, f"missing required key (a value in {unit})")
            values[f.name] = default
    return cls(**values)
