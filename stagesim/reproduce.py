"""The paper's chain on one stage: every published number beside the simulated one (``stagesim reproduce``).

Yong, Aphale & Moheimani 2009: modes and statics (Sec. II), the frequency response and its
identification (Sec. III, Fig. 7, Eq. (2)), the IRC design and the closed loop (Sec. IV, Figs. 11, 13).
Each section computes its numbers into :class:`Row` objects (quantity, paper value, simulated value,
unit, source, provenance, acceptance); :func:`write_report` turns the same rows into ``report.md`` and
``results.json``, so the report's numbers are those of the JSON. Figures are written by
:mod:`stagesim.plots`; computing and plotting stay apart.

Every row says how its simulated number came to be (:data:`PROVENANCE`, explained by :data:`LEGEND`):
``fitted`` (an input of the design's derivation, ``scripts/derive_yong2009.py`` for the reference stage),
``calibrated`` (set from a paper number after the fit), ``predicted`` (a consequence of the model), and for
the scans with feedforward ``paper method`` (the one-shot model inversion of Sec. V) or ``extension``
(feedforward refined from measured trials, which the paper did not use). Only the bundled stages of
:data:`DERIVATIONS` (the reference stage and its first layout) were fitted and calibrated to the paper, each
its own way (:class:`Derivation`: which rows); on any other design (:attr:`PaperMapping.derived` False)
those rows are predictions. The summary (:meth:`Reproduction.summary`) lists the predicted and paper-method rows.

The paper's numbers refer to its x and y axes and to the lever of its x axis (the twisting mode of
Fig. 4b). Which axes and part of the stage play those roles is a :class:`PaperMapping`: given, or taken from
the stage by :func:`paper_mapping` (the declared axis whose line of motion is nearest 0 degrees is the
paper's x, the one nearest 90 degrees its y, and the x lever is the part the x stack's tip drives through its
flexure). Row keys use the paper's names (``first_mode_x_hz``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

import stagesim
from stagesim.bundled import default_design_path
from stagesim.drive.loop import hysteresis_loop
from stagesim.exceptions import InputError
from stagesim.frf import channel_name
from stagesim.identify import fit_mode_plus_constant, fit_second_order
from stagesim.irc.tuning import FEEDTHROUGH_FACTOR, design_irc, design_panel, irc_gains
from stagesim.irc.closed_loop_sweep import closed_loop_model_sweep, closed_loop_noise_sweep
from stagesim.modes import compute_modes, in_plane_stage_mode, twist_mode
from stagesim.plant import stage_plant
from stagesim.plots import bode_grid, hysteresis_figure, irc_design_figure, save_figure
from stagesim.recording import SIM_TIME, log_frf, log_modes, log_scan, log_sweep, scan_log_from_result
from stagesim.scan.iterative import refined_scan
from stagesim.scan.metrics import scan_metrics, voltage_out_of_range
from stagesim.scan.plot import scan_figure
from stagesim.scan.rollout import ScanSettings
from stagesim.statics import compute_statics
from stagesim.sweep import model_sweep, noise_sweep

__all__ = ["PaperMapping", "Derivation", "DERIVATIONS", "design_derivation", "Row", "Acceptance", "Section", "Reproduction", "paper_mapping", "reproduce",
           "write_report", "scan_voltage_report", "loop_voltage_report", "SECTIONS", "PROVENANCE", "LEGEND"]

#: How a row's simulated number came to be (the report's legend, :data:`LEGEND`, explains each word).
PROVENANCE = ("fitted", "calibrated", "predicted", "paper method", "extension")

#: Provenances whose rows test the model against the paper: the report's summary lists them.
COUNTED = ("predicted", "paper method")

#: The report's legend, also written into results.json.
LEGEND = {
    "provenance": {
        "fitted": "an input of the derivation: the design's derivation script (scripts/derive_yong2009.py for "
                  "the reference stage) fitted its free dimensions to this paper number, or held it within a "
                  "window or bound (docs/model.md, Derivation of the reference stage), or the row measures such a "
                  "number another way (the fitted mode in the FRF, the DC gain that is the fitted travel). "
                  "Agreement shows that the fit held, not that the model predicts the stage.",
        "calibrated": "set from a paper number after the fit: the damping from Eq. (2), the sensor angles from "
                      "G_yx = -35 dB and G_xy = -40 dB (Fig. 7; the first layout: the y sensor only), the "
                      "hysteresis weights from Fig. 8's loop widths (scripts/calibrate_hysteresis.py), the IRC "
                      "feedthrough D from the paper's D / G(0). Agreement is by construction.",
        "predicted": "a consequence of the model, used in no fit or calibration. These rows test the model; "
                     "the summary lists them.",
        "paper method": "a scan with the paper's IRC + feedforward, the one-shot inversion of the linear "
                        "closed-loop model (Sec. V): a prediction made the paper's way, listed in the summary.",
        "extension": "a scan whose feedforward was refined from measured trials of the scan (iterative "
                     "inversion, docs/scans.md), which the paper did not use: what the refinement can do, not "
                     "a prediction of the paper's numbers.",
    },
    "difference": "(simulated - paper) / paper, signed, in % (for a negative paper value + means larger in "
                  "magnitude); for quantities in dB, simulated - paper in dB. '-' where the paper gives no value "
                  "or only a bound.",
    "acceptance": "the band the simulated value must meet where one is stated, and where it is stated (the paper, "
                  "or the project's doc cited with it); result pass or miss, '-' where none is stated.",
    "fit_error": "relative RMS complex error of an identified model over the FRF points, "
                 "sqrt(sum_k |G_fit(j w_k) - H_k|^2 / sum_k |H_k|^2) (stagesim.identify.fit_errors); 0 is an exact "
                 "fit.",
}

#: Added to the legend when the design is not the bundled reference stage.
NOT_DERIVED = ("This design is not a bundled stage derived from this paper (models/yong2009.toml, the reference "
               "stage, or models/yong2009_mixed.toml, its first layout), whose dimensions and calibrations were "
               "fitted to it: none of its rows is fitted or calibrated to the paper, except the IRC feedthrough D, "
               "whose ratio to G(0) the design procedure takes from the paper.")


@dataclass(frozen=True)
class Acceptance:
    """A stated pass condition on a row's simulated value: low <= value <= high (< when `strict`).

    Attributes
    ----------
    text : str
        The condition as stated, e.g. ``< 2 %``, ``± 5 %``, ``≥ 25 dB``.
    source : str
        Where it is stated (the paper, or the doc whose band the tests check).
    low, high : float or None
        Bounds in the row's unit; None is open.
    strict : bool
        Whether the bounds themselves fail.
    """

    text: str
    source: str
    low: float | None = None
    high: float | None = None
    strict: bool = False

    def passed(self, value: float) -> bool:
        if not math.isfinite(value):
            return False
        if self.low is not None and (value <= self.low if self.strict else value < self.low):
            return False
        if self.high is not None and (value >= self.high if self.strict else value > self.high):
            return False
        return True

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _within_rel(paper: float, fraction: float, source: str, text: str | None = None) -> Acceptance:
    lo, hi = sorted((paper * (1 - fraction), paper * (1 + fraction)))
    return Acceptance(text or f"± {fraction * 100:g} %", source, lo, hi)


def _within_abs(paper: float, delta: float, unit: str, source: str) -> Acceptance:
    return Acceptance(f"± {delta:g}" + (f" {unit}" if unit else ""), source, paper - delta, paper + delta)


def _within_factor(paper: float, factor: float, source: str) -> Acceptance:
    return Acceptance(f"within {factor:g}x paper", source, paper / factor, paper * factor)


@dataclass(frozen=True)
class Row:
    """One compared quantity.

    Attributes
    ----------
    key : str
        Stable identifier (JSON key), e.g. ``first_mode_x_hz``.
    quantity : str
        Human-readable name.
    paper : float or None
        Published value (None if the paper gives none).
    simulated : float
        Our value.
    unit : str
        Unit of both values ("-" for ratios).
    source : str
        Where the paper's value comes from.
    provenance : str
        How the simulated value came to be, one of :data:`PROVENANCE` (required: no row goes without).
    note : str
        How the simulated value was obtained or what differs.
    bound : str
        "<" or ">" when the paper gives a bound, not a value; the bound is then the row's acceptance.
    acceptance : Acceptance or None
        The stated condition the simulated value must meet, if there is one.
    """

    key: str
    quantity: str
    paper: float | None
    simulated: float
    unit: str
    source: str
    provenance: str
    note: str = ""
    bound: str = ""
    acceptance: Acceptance | None = None

    def __post_init__(self):
        if self.provenance not in PROVENANCE:
            raise ValueError(f"row {self.key!r}: provenance {self.provenance!r} is not one of {PROVENANCE}")
        if self.bound:
            if self.bound not in ("<", ">") or self.paper is None:
                raise ValueError(f"row {self.key!r}: a bound is '<' or '>' on a paper value")
            if self.acceptance is None:
                limit = {"low": self.paper} if self.bound == ">" else {"high": self.paper}
                object.__setattr__(self, "acceptance", Acceptance(
                    f"{self.bound} {_fmt(self.paper, self.unit)}", f"paper, {self.source}", strict=True, **limit))

    @property
    def passed(self) -> bool | None:
        """Whether the simulated value meets the acceptance; None without one."""
        return None if self.acceptance is None else self.acceptance.passed(float(self.simulated))

    @property
    def difference(self) -> float | None:
        """simulated - paper; None without a paper value or for a paper bound."""
        return None if self.paper is None or self.bound else self.simulated - self.paper

    @property
    def relative_difference(self) -> float | None:
        """(simulated - paper) / paper; None without a paper value (or 0), for a bound, and in dB (use
        :attr:`difference`)."""
        if self.paper is None or self.paper == 0 or self.bound or self.unit == "dB":
            return None
        return (self.simulated - self.paper) / self.paper

    def to_json(self) -> dict:
        return {"key": self.key, "quantity": self.quantity, "paper": self.paper, "simulated": self.simulated,
                "unit": self.unit, "source": self.source, "provenance": self.provenance, "note": self.note,
                "bound": self.bound, "acceptance": None if self.acceptance is None else self.acceptance.to_json(),
                "passed": self.passed, "difference": self.difference,
                "relative_difference": self.relative_difference}


@dataclass(frozen=True)
class Section:
    """A section of the report: its rows, figures written (relative paths) and extra data."""

    name: str
    title: str
    rows: tuple[Row, ...]
    figures: tuple[str, ...] = ()
    data: dict = field(default_factory=dict)
    text: str = ""


@dataclass(frozen=True)
class Reproduction:
    """All sections of one run. `derived`: the design is the reference stage derived from the paper
    (:attr:`PaperMapping.derived`)."""

    design: str
    sections: tuple[Section, ...]
    versions: dict
    derived: bool = False

    def summary(self) -> dict:
        """The rows that test the model (provenance in :data:`COUNTED`) with their differences, and how many
        rows of each provenance there are."""
        rows = [(sec, r) for sec in self.sections for r in sec.rows]
        counted = [(s, r) for s, r in rows if r.provenance in COUNTED]
        with_acceptance = [r for _, r in counted if r.passed is not None]
        return {
            "provenance_counts": {p: sum(r.provenance == p for _, r in rows) for p in PROVENANCE},
            "acceptance": {"stated": len(with_acceptance), "passed": sum(bool(r.passed) for r in with_acceptance)},
            "rows": [{"section": s.name, "key": r.key, "quantity": r.quantity, "provenance": r.provenance,
                      "paper": r.paper, "simulated": r.simulated, "unit": r.unit, "difference": r.difference,
                      "relative_difference": r.relative_difference, "passed": r.passed} for s, r in counted],
        }

    def legend(self) -> dict:
        out = {**LEGEND, "provenance": dict(LEGEND["provenance"])}
        if not self.derived:
            out["design"] = NOT_DERIVED
        return out

    def to_json(self) -> dict:
        out = {"design": self.design, "versions": self.versions, "derived_from_paper": self.derived,
               "legend": self.legend(), "summary": self.summary(), "sections": {}}
        for sec in self.sections:
            out["sections"][sec.name] = {
                "title": sec.title, "rows": [r.to_json() for r in sec.rows],
                "figures": list(sec.figures), "data": sec.data,
            }
        return out


def _both_methods(notes: dict) -> dict:
    """`notes` with every ``{method}`` key written out for the model and the noise method."""
    return {k.format(method=m): v for k, v in notes.items() for m in ("model", "noise")}


@dataclass(frozen=True)
class Derivation:
    """What the derivation of a bundled reference stage took from the paper: which rows of the report it
    fitted and calibrated, and a note per row saying how.

    Attributes
    ----------
    design : str
        The bundled design file it derived (``models/<design>``).
    script : str
        The derivation script.
    fitted : frozenset of str
        Row keys that are inputs of the fit (or measure a fitted number another way: the fitted mode in
        the FRF, the DC gain that is the fitted travel).
    calibrated : frozenset of str
        Row keys set from a paper number after the fit.
    notes : dict of str -> str
        Row key -> how the derivation used it (added to the row's note).
    text : dict of str -> str
        Section name -> a paragraph for that section of the report.
    """

    design: str
    script: str
    fitted: frozenset
    calibrated: frozenset
    notes: dict = field(default_factory=dict)
    text: dict = field(default_factory=dict)

    def provenance(self, key: str) -> str:
        return "fitted" if key in self.fitted else "calibrated" if key in self.calibrated else "predicted"


_YX_ROWS = frozenset({"coupling_yx_model_db", "coupling_yx_noise_db"})
_DAMPING_ROWS = frozenset(f"{fit}_{a}_damping_ratio" for fit in ("second_order", "mode_plus_constant") for a in "xy")
_X_MODE_ROWS = frozenset({"resonance_x_model_hz", "resonance_x_noise_hz", "dc_gain_x_model_db", "dc_gain_x_noise_db",
                          "second_order_x_natural_frequency_hz", "mode_plus_constant_x_natural_frequency_hz"})
_LOOP_ROWS = frozenset({"loop_width_voltage", "loop_width_charge"})
_COMMON_NOTES = {
    "first_mode_x_hz": "derivation target (x axis)", "travel_x_m": "derivation target (x axis)",
    "stiffness_ratio_x": "derivation target (x axis)",
    "first_mode_y_hz": "the x mechanism turned by 90°; the derivation fitted x only",
    "travel_y_m": "the x mechanism turned by 90°; the derivation fitted x only",
    "stiffness_ratio_y": "the x mechanism turned by 90°; the derivation fitted x only",
    **_both_methods({"resonance_x_{method}_hz": "the fitted x mode",
                     "dc_gain_x_{method}_db": "the fitted travel / (2.5 um/V x 10 V)",
                     "peak_x_{method}_db": "with the damping calibrated to Eq. (2)",
                     "peak_y_{method}_db": "with the damping calibrated to Eq. (2)",
                     "coupling_yx_{method}_db": "y-sensor angle calibrated to it"}),
    **{f"{fit}_x_natural_frequency_hz": "the fitted x mode" for fit in ("second_order", "mode_plus_constant")},
    **{k: "the model's damping is Eq. (2)'s zeta at 2737 Hz" for k in _DAMPING_ROWS},
    **{k: "play weights calibrated to it (scripts/calibrate_hysteresis.py)" for k in _LOOP_ROWS},
}

_BAND_MAX_ROWS = frozenset({"coupling_yx_max_model_db", "coupling_yx_max_noise_db"})

#: The derivations of the bundled stages fitted to the paper, by design file name.
DERIVATIONS = {d.design: d for d in (
    Derivation(
        design="yong2009.toml", script="scripts/derive_yong2009.py",
        fitted=frozenset({"first_mode_x_hz", "travel_x_m", "stiffness_ratio_x"}) | _X_MODE_ROWS | _BAND_MAX_ROWS,
        calibrated=_YX_ROWS | frozenset({"coupling_xy_model_db", "coupling_xy_noise_db"}) | _DAMPING_ROWS | _LOOP_ROWS,
        notes={**_COMMON_NOTES,
               "first_mode_x_hz": "derivation constraint: within 2675-2785 Hz (x axis)",
               "stiffness_ratio_x": "derivation constraint: within 0.175-0.225 (x axis)",
               "travel_x_m": "derivation objective: as near 25 um as the constraints allow (x axis)",
               "lever_twist_x_hz": "reported by the derivation, not fitted (the lumped twist is 2.6 % below a "
                                   "3-D FEA of the same plate, docs/model.md)",
               **_both_methods({"coupling_xy_{method}_db": "x-sensor angle calibrated to it",
                                "coupling_yx_max_{method}_db": "derivation constraint: at or below -33 dB with "
                                                               "aligned sensors (the model's); here with the "
                                                               "calibrated ones"})},
        text={"modes_statics": "The derivation (scripts/derive_yong2009.py) fits the travel with the first mode "
                               "and k_s / k_piezo held within windows, and reports the Fig. 4 twist modes "
                               "without fitting them (docs/model.md, Derivation of the reference stage)."}),
    Derivation(
        design="yong2009_mixed.toml", script="scripts/derive_yong2009_mixed.py",
        fitted=frozenset({"first_mode_x_hz", "travel_x_m", "stiffness_ratio_x", "lever_twist_x_hz",
                          "cross_axis_x", "cross_axis_y"}) | _X_MODE_ROWS,
        calibrated=_YX_ROWS | _DAMPING_ROWS | _LOOP_ROWS,
        notes={**_COMMON_NOTES,
               "cross_axis_x": "the derivation keeps both at or below 1.5 % (inequality)",
               "cross_axis_y": "the derivation keeps both at or below 1.5 % (inequality)",
               "lever_twist_x_hz": "derivation target",
               **_both_methods({"coupling_xy_{method}_db": "geometry (no x-sensor angle)",
                                "coupling_yx_max_{method}_db": "first two modes mixed (docs/model.md)"})},
        text={"modes_statics": "The derivation's other target, the lever twist with beam hinges (5.62 kHz, "
                               "Fig. 4a), is computed on a variant of the design that only "
                               "scripts/derive_yong2009_mixed.py builds; it is not recomputed here (docs/model.md, "
                               "The first layout)."}),
)}


@dataclass(frozen=True)
class PaperMapping:
    """Which parts of the stage the paper's numbers refer to.

    Attributes
    ----------
    x, y : str
        The stage's axes that are the paper's x and y axes.
    x_lever : str or None
        The part whose twisting mode is the paper's x-lever twisting mode (Fig. 4b); None leaves the row out.
    derivation : Derivation or None
        The stage is a bundled stage whose dimensions were fitted, and whose damping, sensors and
        hysteresis were calibrated, to the paper (:data:`DERIVATIONS`): its rows are labelled ``fitted``
        and ``calibrated`` where the derivation says. None: every such row is a prediction.
    """

    x: str
    y: str
    x_lever: str | None = None
    derivation: Derivation | None = None

    @property
    def derived(self) -> bool:
        return self.derivation is not None

    @property
    def axes(self) -> dict[str, str]:
        """Paper axis name -> stage axis name."""
        return {"x": self.x, "y": self.y}

    def provenance(self, key: str) -> str:
        """The provenance of row `key`: as the derivation says, ``predicted`` without one."""
        return "predicted" if self.derivation is None else self.derivation.provenance(key)

    def note(self, key: str, before: str = "") -> str:
        """`before` with the derivation's note on row `key` (if any) after it, joined by "; "."""
        extra = "" if self.derivation is None else self.derivation.notes.get(key, "")
        return "; ".join(t for t in (before, extra) if t)


def paper_mapping(stage) -> PaperMapping:
    """The mapping of the module notes, from the stage's declared axes and its mechanism graph.

    `derivation` is left None: :func:`reproduce` sets it for a bundled stage derived from the paper.

    Raises
    ------
    InputError
        The stage has fewer than two axes (the paper's stage is an XY stage).
    """
    axes = stage.axes
    if len(axes) < 2:
        raise InputError("design", f"reproduce compares an XY stage with Yong et al. 2009; this stage has "
                                   f"{len(axes)} axis")

    def nearest(angle):  # as lines: an axis at -90 degrees is as near 90 degrees as one at +90
        return min(axes, key=lambda a: abs((a.direction_deg - angle + 90.0) % 180.0 - 90.0)).name

    x, y = nearest(0.0), nearest(90.0)
    if x == y:
        y = next(a.name for a in axes if a.name != x)
    lever = None
    if stage.layout is not None:
        tip = stage.layout.stack(stage.axis(x).stack).tip
        driven = [f.child if f.parent == tip else f.parent for f in stage.layout.flexures if tip in (f.parent, f.child)]
        lever = driven[0] if driven else None
    return PaperMapping(x, y, lever)


def design_derivation(design_path: str | Path) -> Derivation | None:
    """The derivation of :data:`DERIVATIONS` whose bundled design file the file at `design_path` holds (the
    same TOML content; comments and layout aside), None for any other design."""
    try:
        data = tomllib.loads(Path(design_path).read_text())
    except (OSError, ValueError):
        return None
    folder = default_design_path().parent
    for name, derivation in DERIVATIONS.items():
        try:
            if data == tomllib.loads((folder / name).read_text()):
                return derivation
        except OSError:
            continue
    return None


def is_reference_design(design_path: str | Path) -> bool:
    """Whether the design file holds the bundled reference stage (``models/yong2009.toml``, the same TOML
    content; comments and layout aside), the one whose dimensions and calibrations come from the paper."""
    derivation = design_derivation(design_path)
    return derivation is not None and derivation.design == default_design_path().name


# ------------------------------------------------------------------------------------------ sections

#: The docs that state the rows' acceptance bands (cited in each row beside the band).
VALIDATION_MD = "validation.md"
CONTROL_MD = "control.md"
DRIVE_MD = "drive.md"
SCANS_MD = "scans.md"


def _modes_statics(stage, ctx) -> Section:
    modal = compute_modes(stage.model, stage.linear, 30)
    st = compute_statics(stage)
    p = ctx["paper"]
    px, py = p.x, p.y
    cross_note = "mechanism only, ideal axes"
    if ctx.get("recording") is not None:
        log_modes(ctx["recording"], stage, modal.modes[:10])
    mode_ok = _within_rel(2730.0, 0.05, VALIDATION_MD)
    travel_ok = _within_rel(25e-6, 0.10, VALIDATION_MD)
    ks_ok = Acceptance("0.15 – 0.25", VALIDATION_MD, 0.15, 0.25)
    cross_ok = Acceptance("< 2 %", "paper, Fig. 9", high=0.02, strict=True)
    rows = [
        Row("first_mode_x_hz", "first in-plane mode, x", 2730.0, in_plane_stage_mode(modal, px).frequency_hz, "Hz",
            "Sec. IV (measured)", p.provenance("first_mode_x_hz"), p.note("first_mode_x_hz"), acceptance=mode_ok),
        Row("first_mode_y_hz", "first in-plane mode, y", 2730.0, in_plane_stage_mode(modal, py).frequency_hz, "Hz",
            "Sec. IV (measured)", p.provenance("first_mode_y_hz"), p.note("first_mode_y_hz"), acceptance=mode_ok),
        Row("travel_x_m", "travel at 100 V, x", 25e-6, st.axes[px].travel, "m", "Sec. III, Fig. 9",
            p.provenance("travel_x_m"), p.note("travel_x_m"), acceptance=travel_ok),
        Row("travel_y_m", "travel at 100 V, y", 25e-6, st.axes[py].travel, "m", "Sec. III, Fig. 9",
            p.provenance("travel_y_m"), p.note("travel_y_m"), acceptance=travel_ok),
        Row("stiffness_ratio_x", "k_s / k_piezo, x", 0.20, st.axes[px].structure_stiffness_ratio, "-",
            "Sec. II-B (design rule)", p.provenance("stiffness_ratio_x"), p.note("stiffness_ratio_x"),
            acceptance=ks_ok),
        Row("stiffness_ratio_y", "k_s / k_piezo, y", 0.20, st.axes[py].structure_stiffness_ratio, "-",
            "Sec. II-B (design rule)", p.provenance("stiffness_ratio_y"), p.note("stiffness_ratio_y"),
            acceptance=ks_ok),
        Row("cross_axis_x", "cross-axis motion at full stroke, x drive", 0.02, st.axes[px].cross_axis_ratio, "-",
            "Fig. 9 (< 2 %)", p.provenance("cross_axis_x"), p.note("cross_axis_x", cross_note), "<", cross_ok),
        Row("cross_axis_y", "cross-axis motion at full stroke, y drive", 0.02, st.axes[py].cross_axis_ratio, "-",
            "Fig. 9 (< 2 %)", p.provenance("cross_axis_y"), p.note("cross_axis_y", cross_note), "<", cross_ok),
    ]
    if p.x_lever is not None:
        rows.append(Row("lever_twist_x_hz", "lever twisting mode, circular hinges, x", 6280.0,
                        twist_mode(modal, p.x_lever).frequency_hz, "Hz", "Fig. 4b (FEA)",
                        p.provenance("lever_twist_x_hz"), p.note("lever_twist_x_hz", f"part {p.x_lever}"),
                        acceptance=_within_rel(6280.0, 0.10, VALIDATION_MD)))
    rows += [
        Row("safety_factor_yield", "minimum yield safety factor", None, st.min_safety_factor_yield, "-", "-",
            "predicted", f"yield strength over the peak stress, critical flexure {st.critical_flexure}",
            acceptance=Acceptance("> 1", VALIDATION_MD, low=1.0, strict=True)),
        Row("safety_factor_fatigue", "minimum fatigue safety factor", None, st.min_safety_factor_fatigue, "-", "-",
            "predicted", f"fatigue strength over the peak stress taken as fully reversed (conservative for "
                         f"0-100 V scans), critical flexure {st.critical_flexure}"),
    ]
    text = p.derivation.text.get("modes_statics", "") if p.derived and p.x_lever is not None else ""
    return Section("modes_statics", "Modes and statics (Sec. II)", tuple(rows), text=text)


def _frequency_response(stage, ctx) -> Section:
    plant = stage_plant(stage)
    ctx["plant"] = plant
    model = model_sweep(plant)
    noise = noise_sweep(stage)
    ctx["open_loop_noise"] = noise
    if ctx.get("recording") is not None:
        log_sweep(ctx["recording"], model, "model")
        log_sweep(ctx["recording"], noise, "noise")
    p = ctx["paper"]
    axes = p.axes
    yx, xy = channel_name(axes["y"], axes["x"]), channel_name(axes["x"], axes["y"])
    rows = []
    for method, res in (("model", model), ("noise", noise)):
        s = res.summary
        for a, name in axes.items():
            key = f"resonance_{a}_{method}_hz"
            rows.append(Row(key, f"dominant resonance, {a} ({method} method)", 2730.0,
                            s.axes[name].resonance_hz, "Hz", "Sec. IV, Fig. 7", p.provenance(key), p.note(key),
                            acceptance=_within_rel(2730.0, 0.05, VALIDATION_MD)))
            key = f"peak_{a}_{method}_db"
            rows.append(Row(key, f"peak above DC, {a} ({method} method)", 39.0,
                            s.axes[name].peak_db, "dB", "Sec. IV (dynamic range)", p.provenance(key), p.note(key),
                            acceptance=Acceptance("35 – 45 dB", VALIDATION_MD, 35.0, 45.0)))
            key = f"dc_gain_{a}_{method}_db"
            rows.append(Row(key, f"DC gain, {a} ({method} method)", 0.0,
                            s.axes[name].dc_gain_db, "dB", "Sec. III, Fig. 7", p.provenance(key), p.note(key),
                            acceptance=_within_abs(0.0, 1.0, "dB", VALIDATION_MD)))
        key = f"coupling_yx_{method}_db"
        rows.append(Row(key, f"low-frequency G_yx / G_xx ({method} method)", -35.0,
                        s.cross_coupling_db[yx], "dB", "Sec. III, Fig. 7", p.provenance(key), p.note(key),
                        acceptance=_within_abs(-35.0, 5.0, "dB", VALIDATION_MD)))
        key = f"coupling_xy_{method}_db"
        rows.append(Row(key, f"low-frequency G_xy / G_yy ({method} method)", -40.0,
                        s.cross_coupling_db[xy], "dB", "Sec. III, Fig. 7", p.provenance(key), p.note(key),
                        acceptance=_within_abs(-40.0, 5.0, "dB", VALIDATION_MD)))
        band_hz = (10.0, BAND_FACTOR * min(s.axes[n].resonance_hz for n in axes.values()))
        for channel, (o, i), paper_db in (("yx", (axes["y"], axes["x"]), -35.0), ("xy", (axes["x"], axes["y"]), -40.0)):
            key = f"coupling_{channel}_max_{method}_db"
            rows.append(Row(key, f"largest G_{channel} / G_{channel[1] * 2}, 10 Hz to {BAND_FACTOR:g} f_1 ({method} "
                                 "method)", paper_db, band_coupling_max_db(res.frf, o, i, band_hz), "dB",
                            "Sec. III, Fig. 7 (low frequency)", p.provenance(key),
                            p.note(key, f"resonances included, to {band_hz[1]:.0f} Hz"),
                            # Issue 14: with the stage's (calibrated) sensors the band maximum within 10 dB
                            # of the paper's low-frequency value; <= -30 dB is the aligned-sensor criterion,
                            # the geometry alone (docs/validation.md).
                            acceptance=_within_abs(paper_db, 10.0, "dB", VALIDATION_MD)))
    fig = "fig07_frf.png"
    save_figure(bode_grid([(noise.frf, "noise method"), (model.frf, "model method")],
                          "Open-loop FRF r -> y (cf. Fig. 7)"), ctx["out"] / fig)
    return Section("frequency_response", "Frequency response (Sec. III, Fig. 7)", tuple(rows), (fig,),
                   {"noise_simulated_s": noise.simulated_s})


#: The decoupling band of issue 14's acceptance: 10 Hz to this multiple of the first resonance.
BAND_FACTOR = 1.2


def band_coupling_max_db(frf, output: str, input_: str, band_hz: tuple[float, float]) -> float:
    """Largest |G_oi / G_ii| [dB] of the FRF's points inside `band_hz` [Hz] (o = `output`, i = `input_`)."""
    f = frf.frequency_hz
    inside = (f >= band_hz[0]) & (f <= band_hz[1])
    o, i = frf.axes.index(output), frf.axes.index(input_)
    return float(np.max(20 * np.log10(np.abs(frf.response[inside, o, i] / frf.response[inside, i, i]))))


def _identification(stage, ctx) -> Section:
    frf = ctx["open_loop_noise"].frf
    p = ctx["paper"]
    rows = []
    eq2_wn = math.sqrt(2.958e8) / (2 * math.pi)
    eq2_zeta = 137.6 / (2 * math.sqrt(2.958e8))
    for a, name in p.axes.items():
        i = frf.axes.index(name)
        g = frf.response[:, i, i]
        for name, fit in (("second_order", fit_second_order(frf.frequency_hz, g)),
                          ("mode_plus_constant", fit_mode_plus_constant(frf.frequency_hz, g))):
            key = f"{name}_{a}_natural_frequency_hz"
            rows.append(Row(key, f"{name.replace('_', ' ')} fit, f_n, {a}", eq2_wn, fit.natural_frequency_hz, "Hz",
                            "Eq. (2)", p.provenance(key), p.note(key, f"fit error {fit.fit_error:.3g}")))
            key = f"{name}_{a}_damping_ratio"
            rows.append(Row(key, f"{name.replace('_', ' ')} fit, zeta, {a}", eq2_zeta, fit.damping_ratio, "-",
                            "Eq. (2)", p.provenance(key), p.note(key, f"fit error {fit.fit_error:.3g}")))
    return Section("identification", "Identification from the noise-method FRF (Sec. IV, Eq. (2))", tuple(rows))


def _irc(stage, ctx) -> Section:
    paper = design_irc([-0.01, -1.376, 2.929e8], [1, 137.6, 2.958e8], -4.0)
    chosen = irc_gains(ctx["plant"])
    gains, feed = chosen.gains, chosen.feedthroughs
    model = closed_loop_model_sweep(ctx["plant"], gains, feed)
    noise = closed_loop_noise_sweep(stage, gains, feed)
    if ctx.get("recording") is not None:
        log_frf(ctx["recording"], noise.closed_loop, "closed_loop", noise.to_json())
    reduction_ok = Acceptance("≥ 25 dB", CONTROL_MD, low=25.0)
    rows = [Row("eq2_gain", "IRC gain for Eq. (2), D = -4", -4410.0, paper.gain, "1/s", "Sec. IV, Fig. 11",
                "predicted", "Step 3 on the paper's own model, not on the stage",
                acceptance=_within_rel(-4410.0, 0.05, CONTROL_MD))]
    for a, name in ctx["paper"].axes.items():
        design = chosen.designs[name].design
        g0 = design.plant_numerator[2] / design.plant_denominator[2]
        paper_ratio = math.isclose(feed[name], -FEEDTHROUGH_FACTOR * g0, rel_tol=1e-9)
        rows += [
            Row(f"feedthrough_{a}", f"feedthrough D, {a}", -4.0, feed[name], "-", "Sec. IV, Step 2",
                "calibrated" if paper_ratio else "predicted",
                f"the paper's D / G(0) = {FEEDTHROUGH_FACTOR:.3g} on the identified G(0) = {g0:.4g}" if paper_ratio
                else "1.1 D_max: the paper's D / G(0) would leave G + D non-minimum phase"),
            Row(f"gain_{a}", f"gain K, {a}", -4410.0, gains[name], "1/s", "Sec. IV, Step 3", "predicted",
                "maximum damping of the identified model's root locus"),
            Row(f"closed_loop_dc_gain_{a}", f"closed-loop DC gain, {a}", -0.4, noise.closed_loop_dc_gain[name], "-",
                "Sec. IV (0.4, inverted)", "predicted",
                "noise method; G(0) / (G(0) + D) is -0.329 for the paper's own Eq. (2) and D (control.md)"),
            Row(f"peak_reduction_{a}_model_db", f"peak reduction, {a} (model method)", 28.0,
                model.peak_reduction_db[name], "dB", "Fig. 13", "predicted", "relative to DC",
                acceptance=reduction_ok),
            Row(f"peak_reduction_{a}_noise_db", f"peak reduction, {a} (noise method, plugin)", 28.0,
                noise.peak_reduction_db[name], "dB", "Fig. 13(b)", "predicted", "relative to DC",
                acceptance=reduction_ok),
        ]
    fig11 = "fig11_root_locus.png"
    panels = [design_panel("Eq. (2), D = -4", paper)]
    panels += [design_panel(f"G {channel_name(a, a)} of the stage (identified)", d.design)
               for a, d in chosen.designs.items()]
    save_figure(irc_design_figure(panels, "IRC design: root locus and model closed loop (cf. Figs. 11, 13a)"),
                ctx["out"] / fig11)
    fig = "fig13_closed_loop.png"
    save_figure(bode_grid([(noise.open_loop.frf, "open loop"), (noise.closed_loop, "closed loop (IRC)")],
                          "Open vs closed loop, noise method (cf. Fig. 13b)"), ctx["out"] / fig)
    return Section("irc", "Integral resonant control (Sec. IV, Figs. 11-13)", tuple(rows), (fig11, fig),
                   {"stable": bool(noise.stable), "mujoco_warnings": noise.warnings})


def _hysteresis(stage, ctx) -> Section:
    # 20 Hz: quasi-static against the 2.7 kHz first mode (the loop of the drive law alone is reported
    # too); a 1 Hz triangle of the full stage takes about a minute per drive (docs/drive.md).
    p = ctx["paper"]
    loops = {d: hysteresis_loop(stage, d, 20.0, p.x) for d in ("voltage", "charge")}
    rows = [
        Row("loop_width_voltage", "hysteresis loop width, voltage drive", 0.126, loops["voltage"].fraction, "-",
            "Sec. III, Fig. 8", p.provenance("loop_width_voltage"),
            p.note("loop_width_voltage", f"20 Hz full-range triangle; drive law alone {loops['voltage'].law_fraction:.4f}"),
            acceptance=_within_abs(0.126, 0.02, "", DRIVE_MD)),
        Row("loop_width_charge", "hysteresis loop width, charge drive", 0.016, loops["charge"].fraction, "-",
            "Sec. III, Fig. 8", p.provenance("loop_width_charge"),
            p.note("loop_width_charge", f"20 Hz full-range triangle; drive law alone {loops['charge'].law_fraction:.4f}"),
            acceptance=_within_abs(0.016, 0.005, "", DRIVE_MD)),
    ]
    fig = "fig08_hysteresis.png"
    save_figure(hysteresis_figure([(l.r, l.displacement, f"{d} drive") for d, l in loops.items()]), ctx["out"] / fig)
    data, text = loop_voltage_report(loops, stage.stack_spec(p.x))
    return Section("hysteresis", "Hysteresis, voltage vs charge drive (Sec. III, Fig. 8)", tuple(rows), (fig,),
                   data, text)


def loop_voltage_report(loops: dict, stack) -> tuple[dict, str]:
    """The stack voltage of each hysteresis loop, and a warning when it left the amplifier's range.

    Parameters
    ----------
    loops : dict of str -> HysteresisLoop
        By drive (``voltage``, ``charge``); each has the stack voltage of every step [V].
    stack : PiezoStack
        The driven stack: its ``voltage_min``, ``voltage_max`` [V].

    Returns
    -------
    data : dict
        ``stack_voltage_min_v``, ``stack_voltage_max_v`` per drive [V], ``stack_voltage_limits_v``,
        ``voltage_out_of_range_drives``.
    text : str
        One paragraph for the report.
    """
    lo = {d: float(np.min(l.voltage)) for d, l in loops.items()}
    hi = {d: float(np.max(l.voltage)) for d, l in loops.items()}
    limits = (float(stack.voltage_min), float(stack.voltage_max))
    bad = voltage_out_of_range({d: (lo[d], hi[d]) for d in loops}, {d: limits for d in loops})
    data = {"stack_voltage_min_v": lo, "stack_voltage_max_v": hi, "stack_voltage_limits_v": list(limits),
            "voltage_out_of_range_drives": bad}
    text = ("Stack voltage over the loops: " + "; ".join(f"{d} drive {lo[d]:.2f} to {hi[d]:.2f} V" for d in loops)
            + f" (amplifier range {limits[0]:g} to {limits[1]:g} V).")
    if bad:
        text += (f" **Warning**: the stack voltage left the amplifier's range under {' and '.join(bad)} drive: the "
                 "charge drive's rails bound the charge, not the voltage, which follows the charge through the "
                 "dielectric hysteresis (docs/drive.md, Remanence); reported, not clipped.")
    return data, text


#: Measured trials of the refined IRC + feedforward rows (:mod:`stagesim.scan.iterative`): the correction
#: has converged by then on the default stage (a third trial changes the RMS error by 5 % or less, docs/scans.md).
REFINED_FF_TRIALS = 2


def scan_voltage_report(scans: list[tuple[str, object]]) -> tuple[dict, str]:
    """The stack voltage reached in a set of scans, and a warning when it left the amplifier's range.

    Parameters
    ----------
    scans : list of (str, ScanMetrics)
        A label per scan (e.g. ``"irc+ff 400 Hz"``) and its metrics (:func:`stagesim.scan.metrics.scan_metrics`).

    Returns
    -------
    data : dict
        For results.json: ``scans``, one entry per scan with its ``label``, ``stack_voltage_min_v``,
        ``stack_voltage_max_v``, ``stack_voltage_limits_v`` (per axis [V]) and ``voltage_out_of_range_axes``;
        ``stack_voltage_min_v``, ``stack_voltage_max_v`` per axis over all scans [V];
        ``voltage_out_of_range`` (any scan) and ``voltage_out_of_range_scans`` (their labels).
    text : str
        For report.md: the range per axis over all scans, and a warning naming every scan out of range.
    """
    entries = [{"label": label, "stack_voltage_min_v": dict(m.stack_voltage_min_v),
                "stack_voltage_max_v": dict(m.stack_voltage_max_v),
                "stack_voltage_limits_v": {a: list(v) for a, v in m.stack_voltage_limits_v.items()},
                "voltage_out_of_range_axes": list(m.voltage_out_of_range_axes)} for label, m in scans]
    axes = list(dict.fromkeys(a for e in entries for a in e["stack_voltage_min_v"]))
    lo = {a: min(e["stack_voltage_min_v"][a] for e in entries if a in e["stack_voltage_min_v"]) for a in axes}
    hi = {a: max(e["stack_voltage_max_v"][a] for e in entries if a in e["stack_voltage_max_v"]) for a in axes}
    limits = {a: next(e["stack_voltage_limits_v"][a] for e in entries if a in e["stack_voltage_limits_v"])
              for a in axes}
    bad = [e for e in entries if e["voltage_out_of_range_axes"]]
    data = {"scans": entries, "stack_voltage_min_v": lo, "stack_voltage_max_v": hi,
            "voltage_out_of_range": bool(bad), "voltage_out_of_range_scans": [e["label"] for e in bad]}
    text = ("Stack voltage over these scans (settling included, every physics step): "
            + "; ".join(f"{a} {lo[a]:.2f} to {hi[a]:.2f} V (amplifier range {limits[a][0]:g} to {limits[a][1]:g} V)"
                        for a in axes) + ".")
    if bad:
        where = ", ".join(f"{e['label']} (" + ", ".join(
            f"{a} {e['stack_voltage_min_v'][a]:.2f} to {e['stack_voltage_max_v'][a]:.2f} V"
            for a in e["voltage_out_of_range_axes"]) + ")" for e in bad)
        text += (f" **Warning**: the stack voltage left the amplifier's range in {len(bad)} of {len(entries)} scans: "
                 f"{where}. The charge drive's rails bound the charge, not the voltage, which follows the charge "
                 "through the dielectric hysteresis (docs/drive.md, Remanence); reported, not clipped.")
    return data, text


def _scans(stage, ctx) -> Section:
    plant = ctx.get("plant")
    if plant is None:
        plant = ctx["plant"] = stage_plant(stage)
    px = ctx["paper"].x
    rates = (100.0, 200.0, 300.0, 400.0)
    # Table III [nm] and Table IV [%] (IRC + ff row: RMS / 13.5 um).
    paper = {"open-loop": dict(zip(rates, (447, 679, 2254, 2432))),
             "irc+ff": dict(zip(rates, (51, 60, 150, 259)))}
    paper_percent = dict(zip(rates, (0.38, 0.44, 1.11, 1.92)))
    # (controller, frequency, periods, measured trials of the feedforward)
    jobs = [(c, f, 3, 0) for c in ("open-loop", "irc+ff") for f in rates]
    jobs += [("irc+ff", f, 3, REFINED_FF_TRIALS) for f in rates]
    jobs += [("open-loop", f, 2, 0) for f in (10.0, 20.0, 30.0, 40.0)]

    def one(job):
        c, f, n, trials = job
        r = refined_scan(stage, ScanSettings(frequency_hz=f, axes=(px,), controller=c, periods=n), trials,
                         plant=plant)
        return job, r, scan_metrics(r)

    # Two threads: the rollouts release the GIL.
    with ThreadPoolExecutor(2) as ex:
        out = {job: (r, m) for job, r, m in ex.map(one, jobs)}
    refined_note = (f"feedforward refined by {REFINED_FF_TRIALS} measured trials, which the paper did not use")
    # (controller, trials, key, label, provenance, note)
    variants = (("open-loop", 0, "open-loop", "open-loop", "predicted", ""),
                ("irc+ff", 0, "irc+ff", "IRC + ff (model inversion, as the paper)", "paper method",
                 "one-shot inversion of the linear closed-loop model (the paper's method)"),
                ("irc+ff", REFINED_FF_TRIALS, "irc+ff_refined",
                 f"IRC + ff refined by {REFINED_FF_TRIALS} measured trials", "extension", refined_note))
    rows, figs = [], []
    for c, trials, key, label, provenance, how in variants:
        for f in rates:
            r, m = out[(c, f, 3, trials)]
            accept = (_within_factor(paper[c][f] * 1e-9, 2.0, SCANS_MD) if c == "open-loop" else
                      Acceptance("≤ 2x paper", SCANS_MD, high=2 * paper[c][f] * 1e-9))
            rows.append(Row(f"rms_{key}_{int(f)}_m", f"RMS error, {label}, {f:g} Hz", paper[c][f] * 1e-9,
                            m.rms_error_m, "m", "Table III", provenance,
                            "; ".join(s for s in (how, f"{m.axes[px].rms_error_percent:.2f} % of 13.5 um"
                                                  + (f", {r.harmonics_used} harmonics" if r.harmonics_used else "")
                                                  + (", saturated" if m.saturated else "")
                                                  + (", stack voltage outside the amplifier's range"
                                                     if m.voltage_out_of_range else "")) if s),
                            acceptance=accept))
    for c, trials, key, label, provenance, how in variants[1:]:
        for f in rates:
            m = out[(c, f, 3, trials)][1]
            rows.append(Row(f"percent_{key}_{int(f)}", f"RMS error / 13.5 um, {label}, {f:g} Hz",
                            paper_percent[f], m.axes[px].rms_error_percent, "%", "Table IV", provenance, how,
                            acceptance=Acceptance("< 2 %", "paper, Sec. V", high=2.0, strict=True)))
        for f in rates:
            ol = out[("open-loop", f, 3, 0)][1].rms_error_m
            m = out[(c, f, 3, trials)][1]
            rows.append(Row(f"ratio_open_loop_{key}_{int(f)}", f"open loop / {label}, {f:g} Hz",
                            paper["open-loop"][f] / paper["irc+ff"][f], ol / m.rms_error_m, "-",
                            "Table III (ratio of its rows)", provenance, how,
                            acceptance=Acceptance("≥ 5", SCANS_MD, low=5.0)))
    low = [out[("open-loop", f, 2, 0)][1].residual_oscillation_m for f in (10.0, 20.0, 30.0, 40.0)]
    for f, v in zip((10, 20, 30, 40), low):
        rows.append(Row(f"residual_oscillation_{f}_m", f"residual oscillation, open loop, {f} Hz", None, v, "m",
                        "Fig. 10 (grows; 30 Hz excites the resonance)", "predicted"))
    rows.append(Row("residual_oscillation_ratio_40_10", "residual oscillation 40 Hz / 10 Hz", None, low[3] / low[0],
                    "-", "Fig. 10 (grows)", "predicted",
                    acceptance=Acceptance("≥ 3", f"{SCANS_MD}, reading of Fig. 10", low=3.0)))
    refined_400 = ("irc+ff", 400.0, 3, REFINED_FF_TRIALS)
    for name, job, title in (
            ("fig10_open_loop_40hz.png", ("open-loop", 40.0, 2, 0), "Open loop, 40 Hz (cf. Fig. 10)"),
            ("fig14_open_loop_400hz.png", ("open-loop", 400.0, 3, 0), "Open loop, 400 Hz (cf. Fig. 14)"),
            ("fig15_irc_ff_400hz.png", ("irc+ff", 400.0, 3, 0), "IRC + feedforward, 400 Hz (cf. Fig. 15)"),
            ("fig15_irc_ff_refined_400hz.png", refined_400,
             f"IRC + feedforward refined by {REFINED_FF_TRIALS} trials, 400 Hz (cf. Fig. 15)")):
        r, m = out[job]
        save_figure(scan_figure(r, m, title), ctx["out"] / name)
        figs.append(name)
    if ctx.get("recording") is not None:
        # The paper's Fig. 15 scan on the default timeline; the other figures' scans each on their own.
        for job, timeline in ((("irc+ff", 400.0, 3, 0), SIM_TIME),
                              (refined_400, f"{SIM_TIME}_400hz_refined"),
                              (("open-loop", 400.0, 3, 0), f"{SIM_TIME}_400hz_open_loop"),
                              (("open-loop", 40.0, 2, 0), f"{SIM_TIME}_40hz_open_loop")):
            r, m = out[job]
            log_scan(ctx["recording"], stage, scan_log_from_result(r, {"rms_error_m": m.rms_error_m}), timeline)
    voltage_data, voltage_text = scan_voltage_report(
        [(f"{c}{f' refined by {t} trials' if t else ''} {f:g} Hz", m) for (c, f, n, t), (_, m) in out.items()])
    text = ("Charge drive, 15 um, 3 periods after settling; metrics over the central 90 % of the range. The IRC + "
            "feedforward of the paper inverts the linear closed-loop model; its error here is the uncompensated "
            "charge-drive hysteresis (mostly the minor loop's offset from the pre-conditioned operating point). "
            f"The refined rows correct the same harmonics (and 0 Hz) from {REFINED_FF_TRIALS} measured trials of "
            "the scan (iterative inversion, Wu & Zou 2007), docs/scans.md. " + voltage_text)
    return Section("scans", "Triangular scans (Sec. V, Figs. 10, 14, 15, Tables III, IV)", tuple(rows), tuple(figs),
                   data={"stack_voltage": voltage_data}, text=text)


#: Sections in report order: (name, function).
SECTIONS: list[tuple[str, Callable]] = [
    ("modes_statics", _modes_statics),
    ("frequency_response", _frequency_response),
    ("identification", _identification),
    ("irc", _irc),
    ("hysteresis", _hysteresis),
    ("scans", _scans),
]


def reproduce(stage, design_path: str, out_dir: str | Path, only: list[str] | None = None,
              progress: Callable[[str], None] | None = None, recording=None,
              paper: PaperMapping | None = None) -> Reproduction:
    """Run the sections (all, or `only`) on `stage`, writing figures into `out_dir`.

    With a :class:`stagesim.recording.Recording`, the sections also log what they computed (modes,
    FRFs, closed loop). `paper` says which axes and part are the paper's and whether the stage is the
    reference stage derived from it (default: :func:`paper_mapping`, derived when `design_path` holds the
    bundled reference stage, :func:`is_reference_design`).
    """
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError("--out", f"cannot create {str(out)!r}: {err.strerror}") from err
    names = [n for n, _ in SECTIONS]
    for n in only or []:
        if n not in names:
            raise InputError("--only", f"unknown section {n!r} (known: {', '.join(names)})")
    if paper is None:
        paper = dataclasses.replace(paper_mapping(stage), derivation=design_derivation(design_path))
    ctx = {"out": out, "recording": recording, "paper": paper}
    sections = []
    for name, fn in SECTIONS:
        if only and name not in only and not _needed_by(name, only):
            continue
        if progress:
            progress(name)
        sections.append(fn(stage, ctx))
    return Reproduction(design=design_path, sections=tuple(sections),
                        versions={"stagesim": stagesim.__version__, "mujoco": mujoco.__version__},
                        derived=paper.derived)


def _needed_by(name: str, only: list[str]) -> bool:
    """Sections whose context later sections use."""
    needs = {"identification": {"frequency_response"}, "irc": {"frequency_response"}}
    return any(name in needs.get(o, set()) for o in only)


def _fmt(v: float | None, unit: str) -> str:
    if v is None:
        return "-"
    if unit == "m":
        return f"{v * 1e9:.1f} nm" if abs(v) < 1e-6 else f"{v * 1e6:.3f} µm"
    if unit == "-":
        return f"{v:.4g}"
    return f"{v:.4g} {unit}"


def _difference_text(r: Row) -> str:
    """The report's difference column: see LEGEND["difference"]."""
    if r.relative_difference is not None:
        return f"{r.relative_difference * 100:+.1f} %"
    if r.difference is None:
        return "-"
    if r.unit == "dB":
        return f"{r.difference:+.3g} dB"
    return _fmt(r.difference, r.unit)  # a paper value of 0 outside dB


def _result_text(r: Row) -> str:
    return "-" if r.passed is None else ("pass" if r.passed else "**miss**")


def _acceptance_text(r: Row) -> str:
    return "-" if r.acceptance is None else f"{r.acceptance.text} ({r.acceptance.source})"


#: Columns of a section's table in report.md (tests/test_reproduce.py reads them by these names).
COLUMNS = ("quantity", "provenance", "paper", "simulated", "difference", "acceptance", "result", "source", "note",
           "key")


def _table(header: tuple[str, ...], cells: list[list[str]]) -> list[str]:
    """A Markdown table; a '|' inside a cell is escaped."""
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return lines + ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in cells]


def _paper_text(r: Row) -> str:
    return f"{r.bound} {_fmt(r.paper, r.unit)}" if r.bound else _fmt(r.paper, r.unit)


def write_report(rep: Reproduction, out_dir: str | Path) -> tuple[Path, Path]:
    """Write ``results.json`` and ``report.md`` (from the same rows) into `out_dir`; return their paths."""
    out = Path(out_dir)
    data = rep.to_json()
    results = out / "results.json"
    results.write_text(json.dumps(data, indent=1, default=_jsonable))
    legend = data["legend"]
    lines = [
        "# stagesim reproduction of Yong, Aphale & Moheimani 2009",
        "",
        f"Design: `{rep.design}`. stagesim {rep.versions['stagesim']}, MuJoCo {rep.versions['mujoco']}. Every number "
        "below is in `results.json` (same values, full precision; the row's `key` is its JSON key).",
        "",
        "## Legend",
        "",
        "**Provenance**, how each simulated number came to be:",
        "",
    ]
    lines += [f"* `{word}`: {text}" for word, text in legend["provenance"].items()]
    lines += ["", f"**Difference** = {legend['difference']}", "",
              f"**Acceptance**: {legend['acceptance']}", "",
              f"**Fit error** (identification notes): {legend['fit_error']}", ""]
    if "design" in legend:
        lines += [f"**Design**: {legend['design']}", ""]
    summary = data["summary"]
    counts = ", ".join(f"{n} {p}" for p, n in summary["provenance_counts"].items())
    counted = [(sec, r) for sec in rep.sections for r in sec.rows if r.provenance in COUNTED]
    lines += ["## Summary: the predictions", "",
              f"Rows: {counts}. The {len(counted)} predicted and paper-method rows are the ones that test the model "
              f"against the paper; {summary['acceptance']['passed']} of the {summary['acceptance']['stated']} with a "
              "stated acceptance pass.", ""]
    lines += _table(("quantity", "section", "provenance", "paper", "simulated", "difference", "acceptance",
                     "result", "key"),
                    [[r.quantity, sec.name, r.provenance, _paper_text(r), _fmt(r.simulated, r.unit),
                      _difference_text(r), _acceptance_text(r), _result_text(r), f"`{r.key}`"] for sec, r in counted])
    lines.append("")
    for sec in rep.sections:
        lines += [f"## {sec.title}", ""]
        if sec.text:
            lines += [sec.text, ""]
        lines += _table(COLUMNS, [[r.quantity, r.provenance, _paper_text(r), _fmt(r.simulated, r.unit),
                                   _difference_text(r), _acceptance_text(r), _result_text(r), r.source, r.note,
                                   f"`{r.key}`"] for r in sec.rows])
        lines.append("")
        for fig in sec.figures:
            lines += [f"![{fig}]({fig})", ""]
    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report, results


def _jsonable(v):
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")
