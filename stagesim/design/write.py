"""Writing a design back and editing it by key: the design file as data.

A design keeps the TOML data it was read from (``StageDesign.source``), expressions as written. Writing
(:func:`design_to_toml`) gives that file back (comments aside); editing (:func:`replace_key`) sets one
value at a dotted key and parses the result again, so every check runs on the edited design.

Keys are dotted paths into the file. An array of tables (``[[flexures]]``, ``[[templates]]``,
``[[use]]``) is entered by the ``name`` of an entry (a ``[[use]]`` by its name, else its prefix, else its
template), any other list by a 0-based index::

    parameters.t_hinge
    flexures.x_pivot.thickness
    templates.axis.flexures.pivot.thickness
    use.y_.parameters.sensor_misalignment
    parts.platform.shapes.0.rect.size.1
"""

from __future__ import annotations

import copy

import tomli_w

from stagesim.design.components import PART_MODELS
from stagesim.design.parse import design_from_dict
from stagesim.design.schema import StageDesign
from stagesim.exceptions import DesignError

__all__ = ["design_to_dict", "design_to_toml", "replace_key", "set_value", "with_value", "with_part_model", "lookup_key",
           "numeric_keys"]


def design_to_dict(design: StageDesign) -> dict:
    """The design's TOML data (a deep copy of what it was read from)."""
    return copy.deepcopy(design.source)


def design_to_toml(design: StageDesign, header: str = "") -> str:
    """TOML text of the design; reading it back gives an equal design. `header` becomes # comments."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    body = tomli_w.dumps(design.source)
    return ("\n".join(lines) + "\n\n" if lines else "") + body


def _entry_label(entry: dict, array: str) -> str | None:
    if not isinstance(entry, dict):
        return None
    if array == "use":
        return entry.get("name") or entry.get("prefix") or entry.get("template")
    return entry.get("name")


def _slot(node, part: str, array: str, key: str, create: bool):
    """The key (a table) or index (a list) that `part` names in `node`, the table entry created if missing
    and `create`."""
    if isinstance(node, dict):
        if part not in node:
            if not create:
                raise DesignError(key, f"unknown key: {part!r} is not set in the design file")
            node[part] = {}
        return part
    if isinstance(node, list):
        if part.isdigit():
            i = int(part)
            if i >= len(node):
                raise DesignError(key, f"index {i} is out of range (the list has {len(node)} entries)")
            return i
        for i, entry in enumerate(node):
            if _entry_label(entry, array) == part:
                return i
        names = [n for n in (_entry_label(e, array) for e in node) if n]
        raise DesignError(key, f"no entry named {part!r} in {array} (entries: {', '.join(names) or 'none'})")
    raise DesignError(key, f"{part!r}: cannot enter a value ({node!r}), only tables and lists")


def _step(node, part: str, array: str, key: str, create: bool):
    return node[_slot(node, part, array, key, create)]


def _parent(data: dict, key: str, create: bool):
    parts = key.split(".")
    if not all(parts):
        raise DesignError(key, "not a dotted key")
    node, array = data, ""
    for part in parts[:-1]:
        nxt = _step(node, part, array, key, create)
        array = part if isinstance(nxt, list) else array
        node = nxt
    return node, parts[-1], array


def lookup_key(design: StageDesign, key: str):
    """The value written at `key` (a number, an expression string, ...); DesignError if absent."""
    node, last, array = _parent(copy.deepcopy(design.source), key, create=False)
    return _step(node, last, array, key, create=False)


def set_value(data: dict, key: str, value) -> None:
    """Set the value at dotted `key` in design data `data` (in place; module notes for the path rules).

    Missing intermediate tables are created (setting ``use.y_.parameters.m`` in a use without
    parameters); parsing the data afterwards says whether the key means something there.
    """
    node, last, _ = _parent(data, key, create=True)
    _assign(node, last, key, value)


def with_value(data: dict, key: str, value) -> dict:
    """Design data `data` with the value at dotted `key` set to `value`, `data` left as it is.

    The same path rules, created tables and errors as :func:`set_value`, but only the tables and lists on
    the path to the key are copied; the rest is shared with `data`. The result is as good as a deep copy
    edited in place as long as neither is changed in place afterwards (design data is only read once
    parsed), and a design sweep's variants no longer copy the whole file each.
    """
    parts = key.split(".")
    if not all(parts):
        raise DesignError(key, "not a dotted key")
    root = copy.copy(data)
    node, array = root, ""
    for part in parts[:-1]:
        slot = _slot(node, part, array, key, create=True)
        nxt = copy.copy(node[slot]) if isinstance(node[slot], (dict, list)) else node[slot]
        node[slot] = nxt  # node is already a copy: the original's entry is untouched
        array = part if isinstance(nxt, list) else array
        node = nxt
    _assign(node, parts[-1], key, value)
    return root


def _assign(node, last: str, key: str, value) -> None:
    if isinstance(node, list):
        if not last.isdigit() or int(last) >= len(node):
            raise DesignError(key, f"{last!r} is not an index of the list (0 .. {len(node) - 1})")
        node[int(last)] = value
    elif isinstance(node, dict):
        node[last] = value
    else:
        raise DesignError(key, f"cannot set a value inside {node!r}")


def replace_key(design: StageDesign, key: str, value) -> StageDesign:
    """Copy of `design` with the value at dotted `key` set to `value`, parsed and checked again."""
    return design_from_dict(with_value(design.source, key, value), copy_data=False)


def with_part_model(design: StageDesign, parts: str) -> StageDesign:
    """Copy of `design` with every part `parts` (``"elastic"`` or ``"rigid"``): ``simulation.parts`` set and
    each part's own ``elastic`` key removed, parsed and checked again.

    The source changes with it, so a variant of the copy (:func:`replace_key`, a design sweep) keeps the
    part model. A part that cannot be elastic (fewer than two flexures, an explicit mass, a stack on it)
    stays rigid under ``"elastic"`` (:func:`stagesim.elastic.is_elastic`).
    """
    if parts not in PART_MODELS:
        raise DesignError("simulation.parts", f"unknown part model {parts!r}; known: {', '.join(PART_MODELS)}")
    data = copy.deepcopy(design.source)
    simulation = data.get("simulation", {})
    if not isinstance(simulation, dict):
        raise DesignError("simulation", f"must be a table, got {simulation!r}")
    data["simulation"] = {**simulation, "parts": parts}
    for key, value in data.items():
        if key not in ("parameters", "simulation"):  # a parameter may be named "elastic"
            _drop_part_elastic(value)
    return design_from_dict(data, copy_data=False)


def _drop_part_elastic(table) -> None:
    """Remove every ``elastic`` key below `table` (only a part's table has one, parse._PART_KEYS)."""
    if isinstance(table, dict):
        table.pop("elastic", None)
        for value in table.values():
            _drop_part_elastic(value)
    elif isinstance(table, list):
        for value in table:
            _drop_part_elastic(value)


def numeric_keys(design: StageDesign) -> dict[str, object]:
    """Every key of the file that holds a number or an expression, with its value as written.

    Arrays of named tables are entered by name; other lists by index. Strings that are not expressions
    (names, choices) are left out: a key is numeric if it holds a number, or if it holds a string in a
    place where the parser expects a number (a parameter, a dimension).
    """
    out: dict[str, object] = {}
    names = {"name", "role", "kind", "parent", "child", "part", "stack", "sensor", "template", "prefix", "model",
             "preset", "drive", "loops", "parts", "flexure_mass", "reference", "hinge_model", "notch_model",
             "part_inertia"}

    def walk(node, prefix: str, array: str):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in names and isinstance(v, str):
                    continue
                walk(v, f"{prefix}.{k}" if prefix else k, k if isinstance(v, list) else array)
        elif isinstance(node, list):
            for i, v in enumerate(node):
                label = _entry_label(v, array)
                walk(v, f"{prefix}.{label if label else i}", array)
        elif isinstance(node, bool):
            return
        elif isinstance(node, (int, float)) or (isinstance(node, str) and prefix.split(".")[0] != "name"):
            out[prefix] = node

    walk(design.source, "", "")
    return out
