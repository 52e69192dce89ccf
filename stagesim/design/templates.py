"""Reusable sub-assemblies: ``[[templates]]`` instantiated by ``[[use]]``, rotated, mirrored, renamed.

A template is a named group of parts, flexures, stacks, sensors and axes written in its own local
coordinates, with default parameters of its own::

    [[templates]]
    name = "axis"
    parameters = { sensor_misalignment = 0.0 }
    [[templates.parts]]
    name = "lever"
    ...

    [[use]]
    template = "axis"
    prefix = "x_"

    [[use]]
    template = "axis"
    prefix = "y_"
    rotate = "pi / 2"
    parameters = { sensor_misalignment = -0.0136 }

Each use places a copy:

* **names**: every name the template defines gets the use's ``prefix``; a reference to a name the
  template does not define (``platform``, ``frame``) is left as it is;
* **parameters**: the template's defaults, replaced by the use's, both evaluated in the design's global
  scope; the template's items see the global parameters and these;
* **geometry**: points p and directions d become R(rotate) M p + translate and R(rotate) M d, M the
  mirror about the local x axis (y -> -y) when ``mirror = true``; angles about z become
  rotate + s * angle and misalignments s * misalignment, s = -1 when mirrored.

The result is a list of placements (:class:`Placement`): each item table with the scope it is evaluated in, the
transform it is placed with, and the name map of its copy.
"""

from __future__ import annotations

import functools
import math
import types
from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

from stagesim.design.expressions import resolve_parameters
from stagesim.design.memo import Memo, exact_key
from stagesim.design.tables import number, point
from stagesim.exceptions import DesignError

__all__ = ["Transform", "Placement", "IDENTITY", "ITEM_KINDS", "expand"]

#: The arrays of tables a design (or a template) may hold, in build order.
ITEM_KINDS = ("parts", "flexures", "stacks", "sensors", "axes")

_USE_KEYS = ("template", "name", "prefix", "rotate", "translate", "mirror", "parameters")
_TEMPLATE_KEYS = ("name", "parameters", *ITEM_KINDS)


@dataclass(frozen=True)
class Transform:
    """Planar placement: mirror about local x (optional), then rotate by `angle` [rad], then translate [m]."""

    angle: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)
    mirror: bool = False

    @property
    def sign(self) -> float:
        """-1 if mirrored (angles about z change sign), else 1."""
        return -1.0 if self.mirror else 1.0

    @functools.cached_property
    def _matrix(self) -> tuple[float, float, float, float]:
        c, s = math.cos(self.angle), math.sin(self.angle)
        return (c, s, s, -c) if self.mirror else (c, -s, s, c)  # row-major R M

    def point(self, p) -> tuple[float, float]:
        if self.angle == 0.0 and not self.mirror and self.offset == (0.0, 0.0):
            return float(p[0]), float(p[1])
        a, b, c, d = self._matrix
        return a * p[0] + b * p[1] + self.offset[0], c * p[0] + d * p[1] + self.offset[1]

    def vector(self, v) -> tuple[float, float]:
        if self.angle == 0.0 and not self.mirror:
            return float(v[0]), float(v[1])
        a, b, c, d = self._matrix
        return a * v[0] + b * v[1], c * v[0] + d * v[1]

    def angle_of(self, a: float) -> float:
        """A rotation about z of the local frame, in the world."""
        return self.angle + self.sign * a


IDENTITY = Transform()


#: The name map of a global item: none of its names change.
_NO_NAMES: Mapping[str, str] = types.MappingProxyType({})


class Placement(NamedTuple):
    """One item table to evaluate, with where and how.

    A named tuple rather than a frozen dataclass: every parse makes one per item, and a frozen
    dataclass's ``__init__`` took a third of :func:`expand`'s time.

    Attributes
    ----------
    kind : str
        One of :data:`ITEM_KINDS`.
    table : dict
        The item as written.
    key : str
        Its dotted key (``flexures.x_pivot`` or ``templates.axis.flexures.pivot@x_``).
    scope : dict
        Parameter values its expressions see.
    transform : Transform
        Where its geometry goes.
    names : mapping
        Local name -> placed name for the names its template defines (empty for global items).
    """

    kind: str
    table: dict
    key: str
    scope: Mapping[str, float]
    transform: Transform = IDENTITY
    names: Mapping[str, str] = _NO_NAMES

    def rename(self, name: str) -> str:
        """The placed name of a reference."""
        return self.names.get(name, name)


def _item_name(item, key: str, one_word: bool = True) -> str:
    """The `name` of an item (`one_word`: checked for whitespace; a template's name is only a key)."""
    if not isinstance(item, dict):
        raise DesignError(key, f"must be a table, got {item!r}")
    name = item.get("name")
    if not isinstance(name, str) or not name:
        raise DesignError(f"{key}.name", "missing required key (a name, a non-empty string)")
    if one_word:
        _check_one_word(name, f"{key}.name")
    return name


def _check_one_word(text: str, key: str) -> None:
    """Item names (and use prefixes) become the names of the model's bodies, joints and sites, and a
    flexure element lists its sites separated by spaces: no whitespace in them; and design keys address
    items by name between dots (``templates.axis.flexures.pivot.thickness``): no dot either."""
    # Every parse checks every name again; a str's answer depends on its characters alone (a subclass
    # of str might not: it is checked afresh).
    problem = _word_problem(text) if type(text) is str else _word_problem.__wrapped__(text)
    if problem is not None:
        raise DesignError(key, problem)


@functools.lru_cache(maxsize=4096)
def _word_problem(text: str) -> str | None:
    """What makes `text` not one word (:func:`_check_one_word`), None if it is one."""
    if any(c.isspace() for c in text):
        return f"{text!r} contains whitespace; a name is one word (it names the model's bodies, joints and sites)"
    if "." in text:
        return f"{text!r} contains '.'; design keys address items by name between dots"
    return None


def _items(container: dict, kind: str, key: str) -> list:
    items = container.get(kind, [])
    if not isinstance(items, list):
        raise DesignError(f"{key}{kind}", f"must be an array of tables ([[{kind}]]), got {items!r}")
    return items


def expand(data: dict, scope: Mapping[str, float]) -> list[Placement]:
    """Every item of the design, global ones first, then each ``[[use]]`` in order (module notes).

    Parameters
    ----------
    data : dict
        The design file as read from TOML.
    scope : mapping
        Global parameter values.

    Raises
    ------
    DesignError
        Unknown template, bad use keys (prefix, rotate, translate, mirror, parameters), an item without a
        name, a template parameter that the template does not declare.
    """
    out: list[Placement] = []
    for kind in ITEM_KINDS:
        for i, item in enumerate(_items(data, kind, "")):
            name = _item_name(item, f"{kind}[{i}]")
            out.append(Placement(kind, item, f"{kind}.{name}", scope))
    templates = {}
    raw_templates = data.get("templates", [])
    if not isinstance(raw_templates, list):
        raise DesignError("templates", "must be an array of tables ([[templates]])")
    for i, t in enumerate(raw_templates):
        name = _item_name(t, f"templates[{i}]", one_word=False)
        for k in t:
            if k not in _TEMPLATE_KEYS:
                raise DesignError(f"templates.{name}.{k}", f"unknown key (known keys here: {', '.join(_TEMPLATE_KEYS)})")
        if name in templates:
            raise DesignError(f"templates.{name}", "a template of this name is already defined")
        templates[name] = t
    uses = data.get("use", [])
    if not isinstance(uses, list):
        raise DesignError("use", "must be an array of tables ([[use]])")
    seen_uses = set()
    members: dict[str, list[tuple[str, dict, str]]] = {}  # template name -> _members(template)
    for i, use in enumerate(uses):
        if not isinstance(use, dict):
            raise DesignError(f"use[{i}]", f"must be a table, got {use!r}")
        for k in use:
            if k not in _USE_KEYS:
                raise DesignError(f"use[{i}].{k}", f"unknown key (known keys here: {', '.join(_USE_KEYS)})")
        tname = use.get("template")
        if not isinstance(tname, str) or tname not in templates:
            known = ", ".join(templates) or "none"
            raise DesignError(f"use[{i}].template", f"unknown template {tname!r} (defined: {known})")
        prefix = use.get("prefix", "")
        if not isinstance(prefix, str):
            raise DesignError(f"use[{i}].prefix", f"must be a string, got {prefix!r}")
        _check_one_word(prefix, f"use[{i}].prefix")
        label = use.get("name", prefix or tname)
        if not isinstance(label, str) or not label:
            raise DesignError(f"use[{i}].name", f"must be a non-empty string, got {label!r}")
        if label in seen_uses:
            raise DesignError(f"use[{i}].name", f"{label!r} is already the name of a use; give each [[use]] "
                                                "its own name or prefix")
        seen_uses.add(label)
        ukey = f"use.{label}"
        template = templates[tname]
        defaults = template.get("parameters", {})
        overrides = use.get("parameters", {})
        if not isinstance(defaults, dict):
            raise DesignError(f"templates.{tname}.parameters", "must be a table")
        if not isinstance(overrides, dict):
            raise DesignError(f"{ukey}.parameters", "must be a table")
        for k in overrides:
            if k not in defaults:
                raise DesignError(f"{ukey}.parameters.{k}", f"template {tname!r} has no parameter {k!r} "
                                                            f"(its parameters: {', '.join(defaults) or 'none'})")
        local, transform = _USE_FRAMES.get(exact_key(use, defaults, ukey, scope), _use_frame, use, defaults,
                                           overrides, ukey, scope)
        if tname not in members:  # a template's names are checked at its first use; later uses pass alike
            members[tname] = _members(template, tname)
        names = {n: prefix + n for n in dict.fromkeys(name for _, _, name in members[tname])}
        for kind, item, _ in members[tname]:
            local_name = item["name"]
            out.append(Placement(kind, item, f"templates.{tname}.{kind}.{local_name}@{label}", local,
                                 transform, names))
    return out


#: Each use's scope and transform (:func:`_use_frame`), by the exact key of what they are made of.
_USE_FRAMES = Memo(maxsize=256)


def _use_frame(use: dict, defaults: dict, overrides: dict, ukey: str,
               scope: Mapping[str, float]) -> tuple[Mapping[str, float], Transform]:
    """The scope of a use's items (read-only: it is memoised) and their transform."""
    local = resolve_parameters({**defaults, **overrides}, f"{ukey}.parameters", outer=scope)
    transform = Transform(
        angle=number(use.get("rotate", 0.0), f"{ukey}.rotate", "rad", scope),
        offset=point(use.get("translate", [0.0, 0.0]), f"{ukey}.translate", scope),
        mirror=_flag(use.get("mirror", False), f"{ukey}.mirror"),
    )
    return types.MappingProxyType(local), transform


def _members(template: dict, tname: str) -> list[tuple[str, dict, str]]:
    """(kind, table, name) of each item of a template, in build order, every name checked."""
    out = []
    for kind in ITEM_KINDS:
        for j, item in enumerate(_items(template, kind, f"templates.{tname}.")):
            out.append((kind, item, _item_name(item, f"templates.{tname}.{kind}[{j}]")))
    return out


def _flag(value, key: str) -> bool:
    if not isinstance(value, bool):
        raise DesignError(key, f"must be true or false, got {value!r}")
    return value
