"""What a sweep or an optimisation will condense: the elastic parts its variants change.

A variant that changes a flexure joined to an elastic part, or the part itself, needs that part's
condensation again (a 3-D FEA of the part, seconds; docs/model.md section 8), where every other variant
is evaluated in milliseconds. These functions find that out before the run, from the variants' layouts
(milliseconds each) and the condensation cache, so that the command line can say what the run will
cost and offer the rigid-part screening model (``--parts rigid``, :func:`stagesim.design.with_part_model`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from stagesim.design import StageDesign
from stagesim.elastic import condensation_contents, moved_copies, pending_condensations, selects_elastic
from stagesim.exceptions import InputError
from stagesim.layout import build_layout

from stagesim.explore.design_sweep import grid
from stagesim.explore.keys import FreeVariable, Variable, apply_values

__all__ = ["CondensationPlan", "condensation_plan", "changed_elastic_parts", "moved_elastic_parts"]


@dataclass(frozen=True)
class CondensationPlan:
    """The elastic parts' condensations a sweep's variants need that no cache holds yet.

    Each is made by the first variant that needs it and read from the cache by every later one.

    Attributes
    ----------
    to_compute : int
        Distinct condensations (equal cache-key contents count once).
    by_part : dict of str -> int
        The same, per part.
    variants : int
        Variants that need at least one.
    """

    to_compute: int = 0
    by_part: dict = field(default_factory=dict)
    variants: int = 0


def condensation_plan(base: StageDesign, variables: list[Variable], cache_dir=None) -> CondensationPlan:
    """What :func:`stagesim.explore.design_sweep.run_sweep` of `variables` around `base` will condense.

    Builds every variant's layout (milliseconds each; nothing for a design without elastic parts) and
    looks its elastic parts up in this process's memory and the cache in `cache_dir` (default
    :func:`stagesim.elastic.cache_folder`). A variant that is not a valid design is left out (its row
    will say why).
    """
    if not selects_elastic(base):
        return CondensationPlan()
    seen: dict[str, set] = {}
    needing = 0
    for variant in grid(variables):
        try:
            pending = pending_condensations(build_layout(apply_values(base, variant.values(variables))), cache_dir)
        except InputError:
            continue
        needing += bool(pending)
        for part, content in pending.items():
            seen.setdefault(part, set()).add(content)
    by_part = {part: len(contents) for part, contents in seen.items()}
    return CondensationPlan(sum(by_part.values()), by_part, needing)


def changed_elastic_parts(base: StageDesign, free: list[FreeVariable]) -> tuple[str, ...]:
    """The elastic parts of `base` whose condensation changes when a free dimension moves to either of
    its bounds (the others at the base's values): the parts an optimisation condenses again for
    almost every candidate. Empty without elastic parts; a bound that is not a valid design is skipped."""
    if not selects_elastic(base):
        return ()
    reference = condensation_contents(build_layout(base))
    changed: dict[str, None] = {}
    for layout in _bound_layouts(base, free):
        for part, content in condensation_contents(layout).items():
            if reference.get(part) != content:
                changed[part] = None
    return tuple(changed)


def moved_elastic_parts(base: StageDesign, free: list[FreeVariable]) -> tuple[str, ...]:
    """The elastic parts that are moved copies of another part (:func:`stagesim.elastic.moved_copies`:
    never condensed themselves) at every bound of every free dimension, in layout order: of the parts
    :func:`changed_elastic_parts` names, these cost a candidate nothing."""
    if not selects_elastic(base):
        return ()
    moved: dict[str, None] | None = None
    for layout in _bound_layouts(base, free):
        here = moved_copies(layout)
        moved = dict.fromkeys(here) if moved is None else {p: None for p in moved if p in here}
    return tuple(moved or ())


def _bound_layouts(base: StageDesign, free: list[FreeVariable]):
    """The layout of `base` with each free dimension at each of its bounds (the others at the base's
    values), skipping a bound that is not a valid design."""
    for var in free:
        for bound in (var.lower, var.upper):
            try:
                yield build_layout(apply_values(base, {key: bound for key in var.keys}))
            except InputError:
                continue
