"""Named parameters and arithmetic expressions of a design file, evaluated safely.

Any numeric field of a design may be a number, the name of a parameter, or an expression of parameters
written as a TOML string::

    [parameters]
    t_hinge = 1.39e-3
    R_hinge = "2.16 * t_hinge"
    lever_out = "2.5 * lever_in"

The language is arithmetic only: numbers, names, ``+ - * / **``, unary ``+ -``, parentheses, the
functions ``sqrt sin cos tan atan2 min max abs`` and the constant ``pi``. Expressions are parsed with
:mod:`ast` and evaluated by the tree turned into nested Python closures, once per expression (never
``eval``). Parameters may refer to each other in any order; :func:`resolve_parameters` evaluates them in
dependency order and refuses cycles.

Every failure is a :class:`~stagesim.exceptions.DesignError` naming the key and the expression: an
unknown name, a cycle, a syntax error, a division by zero, a non-finite result.
"""

from __future__ import annotations

import ast
import functools
import math
import operator
from collections.abc import Callable, Mapping

from stagesim.design.memo import Memo, exact_key
from stagesim.exceptions import DesignError

__all__ = ["FUNCTIONS", "CONSTANTS", "parse_expression", "expression_names", "referenced_names", "evaluate",
           "resolve_parameters", "resolve_number"]

#: Functions an expression may call, with their number of arguments (None: two or more).
FUNCTIONS = {
    "sqrt": (math.sqrt, 1), "sin": (math.sin, 1), "cos": (math.cos, 1), "tan": (math.tan, 1),
    "atan2": (math.atan2, 2), "abs": (abs, 1), "min": (min, None), "max": (max, None),
}
#: Names an expression may use without defining them.
CONSTANTS = {"pi": math.pi}

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}


def parse_expression(text: str, key: str) -> ast.expr:
    """Syntax tree of `text`, checked to hold only the allowed constructs (module notes)."""
    tree, problem = _parse(text.strip())
    if problem is not None:
        raise DesignError(key, problem)
    return tree


@functools.lru_cache(maxsize=65536)
def _parse(text: str) -> tuple[ast.expr | None, str | None]:
    # (tree, None) or (None, what is wrong). Memoised: a design sweep parses the same expressions for
    # every variant (the trees are never mutated).
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as err:
        return None, f"{text!r} is not an arithmetic expression ({err.msg})"
    for node in ast.walk(tree):
        if isinstance(node, (ast.Expression, ast.Load)) or type(node) in _BINARY or type(node) in _UNARY:
            continue
        if isinstance(node, (ast.BinOp, ast.UnaryOp, ast.Name)):
            continue
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            continue
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS or node.keywords:
                name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
                return None, f"{text!r}: {name!r} is not an allowed function (allowed: {', '.join(FUNCTIONS)})"
            continue
        return None, (f"{text!r}: {type(node).__name__.lower()} is not allowed in an expression (numbers, parameter "
                      f"names, + - * / **, parentheses and {', '.join(FUNCTIONS)} only)")
    return tree.body, None


def expression_names(tree: ast.expr) -> set[str]:
    """Names an expression refers to (functions excluded)."""
    return set(_names(tree))


def referenced_names(value) -> frozenset[str]:
    """Every name that a string anywhere in `value` refers to, read as an expression.

    `value` is design data: a number, a string, or dicts (their values), lists and tuples of them. A
    parse of `value` that succeeds reads from its scope only names in this set: it evaluates only strings
    of `value`, and a string that is not a valid expression fails. The memoised parsers key on the
    values of these names alone (:mod:`stagesim.design.parse`).
    """
    names: set[str] = set()
    pending = [value]
    while pending:
        v = pending.pop()
        if type(v) is str:
            names |= _text_names(v)
        elif isinstance(v, str):  # a subclass of str might hash or compare unlike its text: not cached
            names |= _text_names.__wrapped__(v)
        elif isinstance(v, dict):
            pending.extend(v.values())
        elif isinstance(v, (list, tuple)):
            pending.extend(v)
    return frozenset(names)


@functools.lru_cache(maxsize=65536)
def _text_names(text: str) -> frozenset[str]:
    """The names expression `text` refers to; none if it is not a valid expression."""
    try:
        tree, _ = _parse(text.strip())
    except Exception:  # ast.parse refuses it (a null byte, too deep): evaluating it fails the same way
        return frozenset()
    return frozenset() if tree is None else _names(tree)


@functools.lru_cache(maxsize=65536)
def _names(tree: ast.expr) -> frozenset[str]:
    calls = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    return frozenset(n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and id(n) not in calls)


#: An expression compiled to nested closures: (scope, key, text) -> value. `key` and `text` are only for
#: the messages of the errors it raises.
Evaluator = Callable[[Mapping[str, float], str, str], float]


@functools.lru_cache(maxsize=65536)
def _compiled(node: ast.expr) -> Evaluator:
    # Memoised like _parse (a tree is never mutated): a design sweep evaluates the same expressions for
    # every variant, and calling the closures is about twice as fast as walking the tree each time. The
    # operations, their order and the errors are those of a walk of the tree, node by node.
    if isinstance(node, ast.Constant):
        constant = float(node.value)
        return lambda scope, key, text: constant
    if isinstance(node, ast.Name):
        return functools.partial(_name_value, node.id)
    if isinstance(node, ast.UnaryOp):
        unary, operand = _UNARY[type(node.op)], _compiled(node.operand)
        return lambda scope, key, text: unary(operand(scope, key, text))
    if isinstance(node, ast.BinOp):
        return functools.partial(_binary_value, _BINARY[type(node.op)], _compiled(node.left), _compiled(node.right))
    if isinstance(node, ast.Call):
        return functools.partial(_call_value, node.func.id, tuple(_compiled(a) for a in node.args))
    raise AssertionError(f"cannot compile {ast.dump(node)}")  # pragma: no cover - _parse refuses it


def _name_value(name: str, scope: Mapping[str, float], key: str, text: str) -> float:
    if name in scope:
        return scope[name]
    if name in CONSTANTS:
        return CONSTANTS[name]
    known = ", ".join(sorted(set(scope) | set(CONSTANTS))) or "none"
    raise DesignError(key, f"{text!r}: unknown name {name!r} (known names: {known})")


def _binary_value(op, left: Evaluator, right: Evaluator, scope: Mapping[str, float], key: str, text: str) -> float:
    a = left(scope, key, text)
    b = right(scope, key, text)
    try:
        value = op(a, b)
    except ZeroDivisionError:
        raise DesignError(key, f"{text!r}: division by zero") from None
    except OverflowError:
        raise DesignError(key, f"{text!r}: the result overflows") from None
    if isinstance(value, complex):
        raise DesignError(key, f"{text!r}: {a!r} ** {b!r} is not a real number")
    return float(value)


def _call_value(name: str, arguments: tuple[Evaluator, ...], scope: Mapping[str, float], key: str,
                text: str) -> float:
    func, nargs = FUNCTIONS[name]
    args = [a(scope, key, text) for a in arguments]
    if (nargs is not None and len(args) != nargs) or (nargs is None and len(args) < 2):
        want = f"{nargs}" if nargs is not None else "2 or more"
        raise DesignError(key, f"{text!r}: {name} takes {want} arguments, got {len(args)}")
    try:
        return float(func(*args))
    except (ValueError, OverflowError) as err:
        raise DesignError(key, f"{text!r}: {name}{tuple(args)} is not defined ({err})") from None


def evaluate(text: str, scope: Mapping[str, float], key: str) -> float:
    """Value of expression `text` with the parameter values `scope`; DesignError naming `key` otherwise."""
    value = _compiled(parse_expression(text, key))(scope, key, text)
    if not math.isfinite(value):
        raise DesignError(key, f"{text!r} evaluates to {value!r}, not a finite number")
    return value


def resolve_number(value, scope: Mapping[str, float], key: str) -> float:
    """A design value: a number as it is, a string as an expression of `scope`."""
    if isinstance(value, bool):
        raise DesignError(key, f"must be a number or an expression, got {value!r}")
    if isinstance(value, (int, float)):
        value = float(value)
        if not math.isfinite(value):
            raise DesignError(key, f"must be finite, got {value!r}")
        return value
    if isinstance(value, str):
        return evaluate(value, scope, key)
    raise DesignError(key, f"must be a number or an expression (a string), got {value!r}")


#: Resolved parameter tables by the exact key of (table, prefix, outer) (:mod:`stagesim.design.memo`).
_PARAMETERS = Memo(maxsize=512)


def resolve_parameters(table: Mapping[str, object], prefix: str = "parameters",
                       outer: Mapping[str, float] | None = None) -> dict[str, float]:
    """Values of a ``[parameters]`` table whose entries may refer to each other and to `outer`.

    Memoised on the exact key of all three arguments (:mod:`stagesim.design.memo`): the variants of a
    sweep that changes no parameter resolve them once. Each call returns a new dict; errors are raised
    afresh every time.

    Parameters
    ----------
    table : mapping
        Name -> number or expression.
    prefix : str
        Dotted key of the table, for error messages.
    outer : mapping, optional
        Values visible to the expressions (an enclosing scope); the table's own names shadow them.

    Returns
    -------
    dict
        Name -> value, `outer` included.

    Raises
    ------
    DesignError
        A name that is not an identifier or shadows a constant or function, an unknown name, a cycle
        (all its members named), or any evaluation error.
    """
    key = exact_key(table, prefix, outer)
    return dict(_PARAMETERS.get(key, _resolve_parameters, table, prefix, outer))


def _resolve_parameters(table: Mapping[str, object], prefix: str, outer: Mapping[str, float] | None) -> dict[str, float]:
    scope = dict(outer or {})
    pending: dict[str, tuple[object, set[str]]] = {}
    for name, value in table.items():
        key = f"{prefix}.{name}"
        if not name.isidentifier() or name in CONSTANTS or name in FUNCTIONS:
            raise DesignError(key, f"{name!r} cannot be a parameter name (an identifier that is not "
                                   f"{', '.join([*CONSTANTS, *FUNCTIONS])})")
        if isinstance(value, str):
            pending[name] = (value, expression_names(parse_expression(value, key)))
        else:
            scope[name] = resolve_number(value, {}, key)
    # Own names shadow outer ones: drop outer values of names defined here as expressions.
    for name in pending:
        scope.pop(name, None)
    while pending:
        ready = [n for n, (_, deps) in pending.items() if not (deps & set(pending))]
        if not ready:
            cycle = _find_cycle({n: deps & set(pending) for n, (_, deps) in pending.items()})
            raise DesignError(f"{prefix}.{cycle[0]}", "parameters refer to each other in a cycle: "
                                                      + " -> ".join(cycle + [cycle[0]]))
        for name in ready:
            text, _ = pending.pop(name)
            scope[name] = evaluate(text, scope, f"{prefix}.{name}")
    return scope


def _find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One cycle of a dependency graph in which every node has an unresolved dependency."""
    start = min(graph)
    path, seen = [start], {start: 0}
    while True:
        nxt = min(graph[path[-1]])
        if nxt in seen:
            return path[seen[nxt]:]
        seen[nxt] = len(path)
        path.append(nxt)
