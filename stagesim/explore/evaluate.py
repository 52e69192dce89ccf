"""One design variant evaluated: statics, modes and low-frequency coupling as a flat row of named values.

The row is what the single-design commands report (``stagesim statics``, ``stagesim modes``), flattened
into unit-suffixed columns (:func:`metric_columns`): the stage-wide columns of :data:`METRIC_UNITS`, one
set per declared axis named after the axis (:data:`AXIS_METRIC_UNITS`, e.g. ``travel_<axis>_m``), the
twisting mode ``twist_<part>_hz`` of each part asked for, and ``mode<i>_hz`` / ``mode<i>_label``. The
model is built without its visual meshes (:func:`stagesim.mjcf.build_model` with ``visual=False``): the
same bodies, joints and inertias, so the same numbers, in a third of the time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from stagesim.design import StageDesign
from stagesim.exceptions import InputError
from stagesim.layout import build_layout
from stagesim.linear import linear_system
from stagesim.mjcf import build_model
from stagesim.modes import compute_modes, twist_mode
from stagesim.stage import Stage
from stagesim.statics import compute_statics

from stagesim.explore.keys import apply_values

__all__ = [
    "METRIC_UNITS", "AXIS_METRIC_UNITS", "metric_columns", "numeric_columns", "build_stage_fast", "design_axes",
    "evaluate_design", "evaluate_values", "DEFAULT_N_MODES", "STATUS_OK", "STATUS_INVALID", "STATUS_FAILED",
]

#: Modes computed per variant (as ``stagesim modes``): enough to contain both lever twisting modes of the
#: default stage (indices 5 and 6).
DEFAULT_N_MODES = 10

STATUS_OK = "ok"
#: The variant is not a valid design (a key's value, a cross-key check, overlapping parts): exit-2 errors.
STATUS_INVALID = "invalid"
#: A valid design whose model or analysis failed (compile error, singular stiffness, ...).
STATUS_FAILED = "failed"

#: Stage-wide output columns and their units ("-" dimensionless, "" text). travel_m,
#: structure_stiffness_ratio and cross_coupling_db are the worst axis.
METRIC_UNITS: dict[str, str] = {
    "first_mode_hz": "Hz",
    "first_mode_label": "",
    "travel_m": "m",
    "structure_stiffness_ratio": "-",
    "cross_coupling_db": "dB",
    "max_stress_pa": "Pa",
    "critical_flexure": "",
    "min_safety_factor_yield": "-",
    "min_safety_factor_fatigue": "-",
}

#: Per-axis output columns, ``{axis}`` replaced by each declared axis name, and their units.
AXIS_METRIC_UNITS: dict[str, str] = {
    "stage_{axis}_mode_hz": "Hz",
    "travel_{axis}_m": "m",
    "stack_stroke_{axis}_m": "m",
    "structure_stiffness_{axis}_n_per_m": "N/m",
    "structure_stiffness_ratio_{axis}": "-",
    "amplification_effective_{axis}": "-",
    "cross_axis_ratio_{axis}": "-",
    "cross_coupling_{axis}_db": "dB",
}


def metric_columns(n_modes: int = DEFAULT_N_MODES, axes: Sequence[str] = (),
                   twist_parts: Sequence[str] = ()) -> dict[str, str]:
    """All output columns of a row with their units: :data:`METRIC_UNITS`, the per-axis columns of each of
    `axes` (:data:`AXIS_METRIC_UNITS`), ``twist_<part>_hz`` of each of `twist_parts`, then mode<i>_hz / _label."""
    out = dict(METRIC_UNITS)
    for axis in axes:
        out.update({template.format(axis=axis): unit for template, unit in AXIS_METRIC_UNITS.items()})
    for part in twist_parts:
        out[f"twist_{part}_hz"] = "Hz"
    for i in range(n_modes):
        out[f"mode{i}_hz"] = "Hz"
        out[f"mode{i}_label"] = ""
    return out


def numeric_columns(n_modes: int = DEFAULT_N_MODES, axes: Sequence[str] = (),
                    twist_parts: Sequence[str] = ()) -> list[str]:
    """Output columns that hold numbers (usable as objective or constraint)."""
    return [k for k, unit in metric_columns(n_modes, axes, twist_parts).items() if unit]


def design_axes(design: StageDesign) -> tuple[str, ...]:
    """The axis names a design declares (its per-axis columns), from its layout (no model is compiled)."""
    return tuple(a.name for a in build_layout(design).axes)


def build_stage_fast(design: StageDesign) -> Stage:
    """:func:`stagesim.stage.build_stage` without the visual meshes and without choosing a timestep (the
    same mechanism for every analysis that does not step it in time)."""
    layout = build_layout(design)
    model, info, spec = build_model(layout, visual=False, choose_step=False)
    return Stage(model=model, linear=linear_system(model), design=design, layout=layout, info=info, spec=spec)


def _db(ratio: float) -> float:
    return 20.0 * math.log10(ratio) if ratio > 0.0 else -math.inf


def evaluate_design(design: StageDesign, n_modes: int = DEFAULT_N_MODES, twist_parts: Sequence[str] = ()) -> dict:
    """Metrics of one valid design (:func:`metric_columns` of its axes); raises what the build or analyses raise.

    The low-frequency cross-coupling of an axis is 20 log10 of its static cross-axis ratio (``stagesim
    statics``: the largest other axis's platform motion over the travel, at full stroke) [dB];
    ``cross_coupling_db`` is the largest (worst) over the axes. ``twist_<part>_hz`` is the lowest twisting
    mode of each part in `twist_parts` (:func:`stagesim.modes.twist_mode`).
    """
    stage = build_stage_fast(design)
    statics = compute_statics(stage)
    modes = compute_modes(stage.model, stage.linear, n_modes)
    ax = statics.axes
    row: dict = {}
    first = modes.modes[0]
    row["first_mode_hz"] = first.frequency_hz
    row["first_mode_label"] = first.label
    row["travel_m"] = min(a.travel for a in ax.values())
    row["structure_stiffness_ratio"] = max(a.structure_stiffness_ratio for a in ax.values())
    row["cross_coupling_db"] = _db(max(a.cross_axis_ratio for a in ax.values()))
    for name, a in ax.items():
        stage_mode = next((m for m in modes.modes if m.role == "platform" and m.motion == name), None)
        row[f"stage_{name}_mode_hz"] = stage_mode.frequency_hz if stage_mode is not None else None
        row[f"travel_{name}_m"] = a.travel
        row[f"stack_stroke_{name}_m"] = a.stack_stroke
        row[f"structure_stiffness_{name}_n_per_m"] = a.structure_stiffness
        row[f"structure_stiffness_ratio_{name}"] = a.structure_stiffness_ratio
        row[f"amplification_effective_{name}"] = a.amplification_effective
        row[f"cross_axis_ratio_{name}"] = a.cross_axis_ratio
        row[f"cross_coupling_{name}_db"] = _db(a.cross_axis_ratio)
    for part in twist_parts:
        row[f"twist_{part}_hz"] = twist_mode(modes, part).frequency_hz
    row["max_stress_pa"] = statics.max_stress
    row["critical_flexure"] = statics.critical_flexure
    row["min_safety_factor_yield"] = statics.min_safety_factor_yield
    row["min_safety_factor_fatigue"] = statics.min_safety_factor_fatigue
    for m in modes.modes:
        row[f"mode{m.index}_hz"] = m.frequency_hz
        row[f"mode{m.index}_label"] = m.label
    return {k: _clean(row.get(k)) for k in metric_columns(n_modes, tuple(ax), twist_parts)}


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def evaluate_values(base: StageDesign, values: dict[str, object], n_modes: int = DEFAULT_N_MODES,
                    twist_parts: Sequence[str] = ()) -> dict:
    """Row of the variant of `base` with the concrete design keys `values` set.

    Never raises for a bad variant: ``status`` is ``ok``, ``invalid`` (an input error: the reason names
    the key) or ``failed`` (model or analysis), ``error`` the one-line reason, the metrics None unless ok
    (the stage-wide columns; a table writer fills the per-axis columns of a failed row with empty cells).
    """
    empty = dict.fromkeys(metric_columns(n_modes, (), twist_parts))
    try:
        design = apply_values(base, values)
        metrics = evaluate_design(design, n_modes, twist_parts)
    except InputError as err:
        return {"status": STATUS_INVALID, "error": str(err), **empty}
    except Exception as err:  # noqa: BLE001 - one failing variant must not stop a sweep
        return {"status": STATUS_FAILED, "error": f"{type(err).__name__}: {err}".replace("\n", " "), **empty}
    return {"status": STATUS_OK, "error": "", **metrics}
