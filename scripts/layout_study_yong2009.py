"""Layout study for a decoupled reference stage (issue 14): where the cross-coupling of lever layouts comes from.

    python scripts/layout_study_yong2009.py [--only NAME,...] [--parts rigid,elastic] [--json FILE]
    python scripts/layout_study_yong2009.py --only NAME,... --refined FACTOR
    python scripts/layout_study_yong2009.py --mesh-check | --refit | --refit-stubby | --refit-candidate | --input-probe
    python scripts/layout_study_yong2009.py --losses
    python scripts/layout_study_yong2009.py --write-candidate FILE
    python scripts/layout_study_yong2009.py --refit-candidate [--with-coupling] [--refit-window] [--start KEY]
        [--lever-ratio A] [--hinge-ratio-max T_OVER_R] [--coupling-db DB] [--window-weight W] [--key KEY]

What it computes
----------------
Nine lever layouts of the reference stage, each built from ``models/yong2009_mixed.toml`` (the first inferred
layout, the default stage until issue 14; models/yong2009.toml is now the decoupled one) by editing its design
data (:data:`LAYOUTS`; the dimensions stay the committed ones unless a layout says otherwise), with the
elastic-part model's settings (``leaf_model = "timoshenko_3d"``, ``flexure_mass = "ends"``), once with
rigid and once with elastic parts (``simulation.parts``). For each: the first in-plane modes of both axes
and the platform's direction in the x mode (its axis is 0 deg), the x statics (travel, k_s / k_piezo,
effective amplification, cross-axis motion), the low-frequency coupling G_yx / G_xx with aligned sensors,
the largest |G_yx / G_xx| from 10 Hz to 1.2 f_x and where it is, the lowest mode and the x lever's twist
mode (:func:`stagesim.modes.twist_mode`). Every number is a prediction of the lumped model; nothing is
fitted here (the dimensions were fitted to the paper for the committed layout only).

Layouts (axis frame: u along the drive, v across; the lever lies along v)
----------------------------------------------------------------------------
``committed``      the committed file: pivot and input hinge on the lever's back face, output hinge on its
                   front face; the pivot-to-output vector has a component w + 2R along u.
``front``          all three hinge centres on one line along v on the lever's front face (pivot-to-output
                   perpendicular to the drive); the stack sits in front of the lever at its far end and
                   pushes back (a first-class lever: input beyond the pivot, output moving forward).
``front_tab``      ``front`` with the output hinge on a tab OUTPUT_TAB forward of the hinge line, which
                   cancels the lateral motion of the output under load (the lever's bending).
``front_tab_long`` ``front_tab`` with every inner-section pair LONG_PAIR long (softer across, the paper's
                   "flexible in the axis perpendicular to the motion").
``front_tab_mid``  ``front_tab`` without the sensor target block: each sensor reads the platform's edge at
                   mid-plane (the plate is then symmetric about its mid-plane, so out-of-plane modes do not
                   reach the in-plane sensors).
``front_tab_long_mid``  ``front_tab_long`` with the sensors of ``front_tab_mid``.
``front_tab_long_mid_y3``, ``_y6``  ``front_tab_long_mid`` with the y axis' leaves 3 % / 6 % thicker (the two
                   axes detuned: does a split of the near-degenerate modes remove the coupling?).
``slotted``        all three hinge centres on the lever's centre line: the stack and the drive bar's stem
                   reach into slots at the lever's ends, the pivot's frame island sits in a window.
``*_guided``       each drive bar held to the frame by two support pairs at its ends (as the guide bar is), so
                   that sideways loads on it go to the frame, not to the lever: ``front_mid_guided``,
                   ``front_tab_mid_guided`` (the ``front`` levers), and the ``strut`` layouts below.
``strut_mid``      the committed lever (second-class: the stack between pivot and output) with a link of
                   STRUT between its output hinge and the drive bar and a second notch at the bar (stiff
                   along the drive, soft across), sensors as ``front_tab_mid``; ``strut_mid_guided`` with
                   the drive bars guided; ``strut_long_mid_guided`` with a link of LONG_STRUT;
                   ``strut_long_mid_guided_ys`` that with the y axis' support leaves Y_SUPPORT_SCALE times
                   thicker (f_y about 4 % above f_x: the two first modes separated);
                   ``strut_long_thin_mid_guided`` with the link's two notches LINK_HINGE thick;
                   ``strut_long_thin_mid_guided_input`` that with the input notch's throat and radius
                   parameters of their own (the same stage unless set; the stubby probes and the candidate).

Beyond the table: ``--refit`` / ``--refit-stubby`` (exploratory least-squares refits with elastic parts),
``--input-probe`` (stubby input notches at the refit's best point), ``--losses`` (where the effective
amplification goes there), ``--mesh-check``, and ``--write-candidate FILE`` (the decoupled candidate's
design file: not a derived design).

The lever's overhang is 0.5 mm in the ``front`` layouts (at 2 mm its end would overlap the other axis'
stack base at the committed dimensions).

Results are written to ``scripts/layout_study_yong2009.json``; docs/model.md ("Decoupling the reference
stage") has the table and what it shows.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import tomllib
from pathlib import Path

import numpy as np

from stagesim.design import design_from_dict, design_to_toml
from stagesim.design.write import set_value
from stagesim.modes import compute_modes, in_plane_stage_mode, twist_mode
from stagesim.stage import build_stage
from stagesim.statics import compute_statics
from stagesim.sweep import band_coupling_db, low_frequency_coupling_db, stage_plant

ROOT = Path(__file__).resolve().parents[1]
#: The first inferred layout (the default stage until issue 14), which every layout here edits.
DESIGN_FILE = ROOT / "models" / "yong2009_mixed.toml"
RESULTS = ROOT / "scripts" / "layout_study_yong2009.json"
#: Output tab of ``front_tab`` [m]: the lateral motion of the output hinge at full stroke changes sign
#: between 3 and 4 mm at the committed dimensions (elastic parts); 3.5 mm is near its zero.
OUTPUT_TAB = 3.5e-3
#: Inner-section pair length of ``front_tab_long`` [m] (committed: 6 mm).
LONG_PAIR = 10e-3
#: Length of the output link of the ``strut`` layouts [m]: ``strut_*`` and ``strut_long_*``.
STRUT = 8e-3
LONG_STRUT = 16e-3
#: Throat of the link's two notches in ``strut_long_thin_mid_guided`` [m] (the lever hinges: 1.39 mm).
LINK_HINGE = 0.9e-3
#: Thickness factor of the y axis' support leaves in ``strut_long_mid_guided_ys`` (f_y about 4 % above f_x).
Y_SUPPORT_SCALE = 1.15
#: Band of the largest cross-coupling ratio: 10 Hz to this multiple of the x mode (issue 14's acceptance).
BAND_FACTOR = 1.2


def _template(d: dict) -> dict:
    return next(t for t in d["templates"] if t["name"] == "axis")


def _item(items: list, name: str) -> dict:
    return next(i for i in items if i["name"] == name)


def _model_settings(d: dict) -> dict:
    d["leaf_model"] = "timoshenko_3d"
    d["simulation"]["flexure_mass"] = "ends"
    for use in d["use"]:
        use.setdefault("parameters", {})["sensor_misalignment"] = 0.0
    return d


def committed(d: dict) -> dict:
    return d


def front(d: dict) -> dict:
    """Hinges on the front face, stack in front at the far end (first-class lever)."""
    p, t = d["parameters"], _template(d)
    p["overhang"] = 0.5e-3
    p["output_tab"] = 0.0
    p["u_lev1"] = "u_bar0 - 2 * R_hinge - output_tab"
    p["v_input"] = "v_pivot - input_arm"
    lever = _item(t["parts"], "lever")
    lever["shapes"] = [{"rect": {"centre": ["(u_lev0 + u_lev1) / 2", "v_input / 2"],
                                 "size": ["lever_width", "hinge_width + 2 * overhang - v_input"]}}]
    for name, v in (("pivot", "v_pivot"), ("input_hinge", "v_input")):
        f = _item(t["flexures"], name)
        f["centre"], f["direction"] = ["u_lev1 + R_hinge", v], [-1.0, 0.0]
    stack = _item(t["stacks"], "piezo")
    stack["tip"], stack["direction"] = ["u_lev1 + 2 * R_hinge", "v_input"], [-1.0, 0.0]
    return d


def front_tab(d: dict) -> dict:
    d = front(d)
    d["parameters"]["output_tab"] = OUTPUT_TAB
    _item(_template(d)["parts"], "lever")["shapes"].append(
        {"rect": {"centre": ["u_lev1 + output_tab / 2", 0.0], "size": ["output_tab", "hinge_width"]}})
    return d


def front_tab_long(d: dict) -> dict:
    d = front_tab(d)
    d["parameters"]["pair_length"] = LONG_PAIR
    return d


def _midplane_sensors(d: dict) -> dict:
    """No target block; each sensor reads the platform's edge facing away from its drive, at mid-plane."""
    platform = next(p for p in d["parts"] if p.get("role") == "platform")
    platform["shapes"] = [s for s in platform["shapes"] if "z" not in s]
    _item(_template(d)["sensors"], "sensor")["point"] = ["P", 0.0, 0.0]
    return d


def front_tab_mid(d: dict) -> dict:
    return _midplane_sensors(front_tab(d))


def front_tab_long_mid(d: dict) -> dict:
    return _midplane_sensors(front_tab_long(d))


def _y_beams_scaled(d: dict, scale: float) -> dict:
    """The y axis' inner-section and guide-support leaves `scale` times thicker (the axes detuned)."""
    t = _template(d)
    t.setdefault("parameters", {})["beam_scale"] = 1.0
    for f in t["flexures"]:
        if f["kind"] == "leaf_pair":
            f["thickness"] = f"({f['thickness']}) * beam_scale"
    next(u for u in d["use"] if u["prefix"] == "y_").setdefault("parameters", {})["beam_scale"] = scale
    return d


def front_tab_long_mid_y3(d: dict) -> dict:
    return _y_beams_scaled(front_tab_long_mid(d), 1.03)


def front_tab_long_mid_y6(d: dict) -> dict:
    return _y_beams_scaled(front_tab_long_mid(d), 1.06)


def slotted(d: dict) -> dict:
    """Hinge centres on the lever's centre line, in slots (stack, drive stem) and a window (pivot island)."""
    p, t = d["parameters"], _template(d)
    p.update({
        "slot_clearance": 1.5e-3, "stack_slot": 6.5e-3, "window_depth": 5.5e-3,
        "u_lev1": "u_bar0 - slot_clearance", "u_hinge": "u_lev1 - lever_width / 2",
        "v_input": "v_pivot - input_arm", "a_pivot": "hinge_width / 2 + 1e-3 + slot_clearance",
        "a_output": "hinge_width / 2 + slot_clearance", "v_lo": "v_input - hinge_width / 2 - overhang",
        "v_hi": "hinge_width / 2 + overhang",
    })
    back = "u_hinge - R_hinge"
    box = lambda u0, v0, u1, v1: {"polygon": [[u0, v0], [u1, v0], [u1, v1], [u0, v1]]}  # noqa: E731
    _item(t["parts"], "lever")["shapes"] = [
        box("u_lev0", "v_lo", back, "v_hi"),
        box(back, "v_input + stack_slot", "u_lev1", "v_pivot - a_pivot"),
        box(back, "v_pivot + a_pivot", "u_lev1", "-a_output"),
        box("u_hinge + R_hinge + window_depth", "v_pivot - a_pivot", "u_lev1", "v_pivot + a_pivot"),
    ]
    _item(t["parts"], "drive_bar")["shapes"].append(
        box("u_hinge + R_hinge", "-hinge_width / 2", "u_bar0", "hinge_width / 2"))
    for name, v, direction in (("pivot", "v_pivot", -1.0), ("input_hinge", "v_input", -1.0),
                               ("output_hinge", 0.0, 1.0)):
        f = _item(t["flexures"], name)
        f["centre"], f["direction"] = ["u_hinge", v], [direction, 0.0]
    stack = _item(t["stacks"], "piezo")
    stack["tip"], stack["direction"] = ["u_hinge + R_hinge", "v_input"], [-1.0, 0.0]
    return d


def _guided(d: dict) -> dict:
    """Each drive bar held to the frame by two support pairs at its ends, as the guide bar is: the bar moves
    along the drive and carries sideways loads (the other axis' drive pair, bent by the platform's motion)
    to the frame instead of to the lever."""
    t = _template(d)
    d["parameters"]["drive_support_spacing"] = "drive_bar_depth - t_beam"
    for sign, name in ((1.0, "drive_support_pos"), (-1.0, "drive_support_neg")):
        t["flexures"].append({
            "name": name, "kind": "leaf_pair", "parent": "drive_bar", "child": "frame",
            "centre": ["(u_bar0 + u_bar1) / 2", f"{sign} * (bar_span / 2 + support_length / 2)"],
            "direction": [0.0, sign], "length": "support_length", "thickness": "t_beam",
            "spacing": "drive_support_spacing"})
    return d


def _strut(d: dict, length: float) -> dict:
    """A link between the lever's output hinge and the drive bar, with a second notch at the bar: stiff along
    the drive, soft across (two hinges), so the lever's output arc does not push the guided bar sideways."""
    p, t = d["parameters"], _template(d)
    p["strut_length"] = length
    p["strut_width"] = "hinge_width + 2e-3"  # the notch end lines backed by material, 1 mm each side
    p["u_link1"] = "u_bar0 - 2 * R_hinge"
    p["u_link0"] = "u_link1 - strut_length"
    p["u_lev1"] = "u_link0 - 2 * R_hinge"
    t["parts"].append({"name": "link", "shapes": [
        {"rect": {"centre": ["(u_link0 + u_link1) / 2", 0.0], "size": ["strut_length", "strut_width"]}}]})
    out = _item(t["flexures"], "output_hinge")
    out["child"], out["centre"] = "link", ["u_link0 - R_hinge", 0.0]
    t["flexures"].append({"name": "link_hinge", "kind": "notch", "parent": "link", "child": "drive_bar",
                          "centre": ["u_bar0 - R_hinge", 0.0], "direction": [1.0, 0.0],
                          "thickness": "t_hinge", "radius": "R_hinge"})
    return d


def _y_supports_scaled(d: dict, scale: float) -> dict:
    """The y axis' support leaves (drive and guide bars) `scale` times thicker: f_y rises, f_x stays."""
    t = _template(d)
    t.setdefault("parameters", {})["support_scale"] = 1.0
    for f in t["flexures"]:
        if "support" in f["name"]:
            f["thickness"] = f"({f['thickness']}) * support_scale"
    next(u for u in d["use"] if u["prefix"] == "y_").setdefault("parameters", {})["support_scale"] = scale
    return d


def front_mid_guided(d: dict) -> dict:
    return _guided(_midplane_sensors(front(d)))


def front_tab_mid_guided(d: dict) -> dict:
    return _guided(front_tab_mid(d))


def strut_mid(d: dict) -> dict:
    return _midplane_sensors(_strut(d, STRUT))


def strut_mid_guided(d: dict) -> dict:
    return _guided(strut_mid(d))


def strut_long_mid_guided(d: dict) -> dict:
    return _guided(_midplane_sensors(_strut(d, LONG_STRUT)))


def strut_long_mid_guided_ys(d: dict) -> dict:
    return _y_supports_scaled(strut_long_mid_guided(d), Y_SUPPORT_SCALE)


def strut_long_thin_mid_guided(d: dict) -> dict:
    """``strut_long_mid_guided`` with both notches of the link LINK_HINGE thick: a notch's bending stiffness
    goes about as t^2.5, its axial stiffness about as t^0.5, so thin link notches make the link soft across
    and keep it stiff along the drive."""
    d = strut_long_mid_guided(d)
    d["parameters"]["t_link"] = LINK_HINGE
    for name in ("output_hinge", "link_hinge"):
        _item(_template(d)["flexures"], name)["thickness"] = "t_link"
    return d


def strut_long_thin_mid_guided_input(d: dict) -> dict:
    """``strut_long_thin_mid_guided`` with the input hinge's throat and radius their own parameters
    ``t_input``, ``R_input`` (equal to ``t_hinge``, ``R_hinge`` unless set: the same stage), so that the input
    notch can be made axially stiff (stubby) without stiffening the pivot as much. Its end line, t + 2R,
    must stay on the stack's 10 mm face."""
    d = strut_long_thin_mid_guided(d)
    d["parameters"].update({"t_input": "t_hinge", "R_input": "R_hinge"})
    t = _template(d)
    hinge = _item(t["flexures"], "input_hinge")
    hinge.update({"thickness": "t_input", "radius": "R_input", "centre": ["u_lev0 - R_input", hinge["centre"][1]]})
    stack = _item(t["stacks"], "piezo")
    stack["tip"] = ["u_lev0 - 2 * R_input", stack["tip"][1]]
    return d


LAYOUTS = {f.__name__: f for f in (committed, front, front_tab, front_tab_long, front_tab_mid, front_tab_long_mid,
                                    front_tab_long_mid_y3, front_tab_long_mid_y6, slotted, front_mid_guided,
                                    front_tab_mid_guided, strut_mid, strut_mid_guided, strut_long_mid_guided,
                                    strut_long_mid_guided_ys, strut_long_thin_mid_guided,
                                    strut_long_thin_mid_guided_input)}


def layout_data(name: str, parts: str, data: dict | None = None, parameters: dict | None = None) -> dict:
    """Design data of layout `name` with `parts` ``"rigid"`` or ``"elastic"``, built from the committed design
    file's data (or `data`, such data edited); `parameters` are set after the layout is applied (values of
    its own parameters, e.g. ``t_link``)."""
    base = copy.deepcopy(data) if data is not None else tomllib.loads(DESIGN_FILE.read_text())
    d = _model_settings(LAYOUTS[name](base))
    d["parameters"].update(parameters or {})
    set_value(d, "simulation.parts", parts)
    return d


def study(name: str, parts: str, data: dict | None = None, parameters: dict | None = None) -> dict:
    """The predicted numbers of one layout (module notes); arguments as :func:`layout_data`."""
    stage = build_stage(design_from_dict(layout_data(name, parts, data, parameters)))
    modal = compute_modes(stage.model, stage.linear, 16)
    mx, my = in_plane_stage_mode(modal, "x"), in_plane_stage_mode(modal, "y")
    x = compute_statics(stage).axes["x"]
    plant = stage_plant(stage)
    band_max_db, band_max_hz = band_coupling_db(plant, BAND_FACTOR * mx.frequency_hz)["y:x"]
    return {
        "first_mode_x_hz": mx.frequency_hz, "first_mode_y_hz": my.frequency_hz,
        "x_mode_direction_deg": mx.platform_direction_deg,
        "travel_x_m": x.travel, "stiffness_ratio_x": x.structure_stiffness_ratio,
        "amplification_effective_x": x.amplification_effective, "cross_axis_x": x.cross_axis_ratio,
        "coupling_yx_low_db": low_frequency_coupling_db(plant)["y:x"],
        "coupling_yx_band_max_db": band_max_db, "coupling_yx_band_max_at_hz": band_max_hz,
        "lowest_mode": modal.modes[0].label, "lowest_mode_hz": modal.modes[0].frequency_hz,
        "lever_twist_x_hz": twist_mode(modal, "x_lever").frequency_hz,
    }


#: The part-mesh refinements (``simulation.part_mesh_refinement``) and platform sizes of
#: :func:`mesh_sensitivity`: the default condensation mesh and 1.5 times finer (3 across each flexure
#: stub, 2.7 mm in the parts, 4 layers), each at the committed P2 and 5 um more.
MESH_CHECK = (1.0, 1.5)
MESH_CHECK_P2 = (35.995e-3, 36.000e-3)


def mesh_sensitivity(name: str = "strut_long_mid_guided_ys") -> dict:
    """The elastic-parts band maximum of `name` for each part-mesh refinement of MESH_CHECK and platform size
    of MESH_CHECK_P2: how much the condensation mesh moves a coupling of order 1e-3.5 of the direct one
    (docs/model.md)."""
    out = {}
    for refinement in MESH_CHECK:
        for p2 in MESH_CHECK_P2:
            d = tomllib.loads(DESIGN_FILE.read_text())
            d["parameters"]["P2"] = p2
            set_value(d, "simulation.part_mesh_refinement", refinement)
            r = study(name, "elastic", d)
            out[f"refinement {refinement:g}, P2 = {p2 * 1e3:.3f} mm"] = {k: r[k] for k in (
                "coupling_yx_band_max_db", "coupling_yx_low_db", "first_mode_x_hz", "travel_x_m")}
    return out


#: The exploratory refit (:func:`refit`): free parameter, start, bounds. The notch throats are given as
#: t / R, kept inside the range the root-zone fit covered then (t/R 0.2-0.8, :mod:`stagesim.flexures.root`);
#: the start is the committed file's dimensions and LINK_HINGE.
REFIT_FREE = (
    ("lever_width", 26.298e-3, 10e-3, 50e-3),
    ("hinge_ratio", 1.39 / 3.0, 0.2, 0.8),
    ("R_hinge", 3.0e-3, 1e-3, 6e-3),
    ("P2", 35.995e-3, 20e-3, 50e-3),
    ("output_arm", 45e-3, 20e-3, 70e-3),
    ("t_beam", 0.675e-3, 0.3e-3, 1.2e-3),
    ("link_ratio", 0.9 / 3.0, 0.2, 0.8),
)
#: The paper's numbers the refit aims at (as scripts/derive_yong2009.py), x axis, elastic parts.
REFIT_TARGETS = {"first_mode_x_hz": 2730.0, "travel_x_m": 25e-6, "stiffness_ratio_x": 0.20}
#: One-sided penalty above this band maximum [dB]: the -30 dB goal less the part mesh's few dB of noise.
REFIT_COUPLING_DB = -36.0
#: The window refit (``--refit-window``): these targets count only outside a band, the acceptance of issue 14
#: (f within 3 %, k_s / k_piezo within 0.03) less a margin, so that the travel, still a target, may take the
#: slack: does a point of the layout meet all three acceptance windows at once?
REFIT_WINDOWS = {"first_mode_x_hz": (0.98 * 2730.0, 1.02 * 2730.0), "stiffness_ratio_x": (0.175, 0.225)}


def _window_residual(value: float, lo: float, hi: float) -> float:
    """ln(value / lo) below `lo`, ln(value / hi) above `hi`, 0 between."""
    return float(np.log(value / lo)) if value < lo else float(np.log(value / hi)) if value > hi else 0.0


#: The stubby refit (``--refit-stubby``): REFIT_FREE with the lever notches' t/R up to 1.6, the range of the
#: root-zone fit since its stubby points (:data:`stagesim.flexures.root.FIT_RANGE`), and the input hinge's
#: t/R free on its own (layout ``strut_long_thin_mid_guided_input``); started from the first refit's best.
REFIT_FREE_STUBBY = tuple(("hinge_ratio", start, lo, 1.6) if name == "hinge_ratio" else (name, start, lo, hi)
                          for name, start, lo, hi in REFIT_FREE) + (("input_ratio", 1.39 / 3.0, 0.2, 1.6),)
REFIT_STUBBY_LAYOUT = "strut_long_thin_mid_guided_input"


#: The paper's lever ratio ("approximately 2.5", Sec. II-A): the input arm is the output arm over it.
LEVER_RATIO = 2.5


def refit_parameters(x, free=REFIT_FREE, lever_ratio: float = LEVER_RATIO) -> dict:
    """Design parameters of a vector of the free parameters `free` (REFIT_FREE or REFIT_FREE_STUBBY):
    t_hinge = hinge_ratio R, t_link = link_ratio R, t_input = input_ratio R (stubby refit), the input arm
    from the output arm at `lever_ratio` (the paper's 2.5 unless set)."""
    v = {name: float(value) for (name, *_), value in zip(free, x)}
    v["t_hinge"] = v.pop("hinge_ratio") * v["R_hinge"]
    v["t_link"] = v.pop("link_ratio") * v["R_hinge"]
    if "input_ratio" in v:
        v["t_input"] = v.pop("input_ratio") * v["R_hinge"]
    v["input_arm"] = v["output_arm"] / lever_ratio
    return v


class _Budget(Exception):
    """The refit's evaluation budget is spent."""


def refit(name: str = "strut_long_thin_mid_guided", max_evaluations: int = 90, progress=None, free=REFIT_FREE,
          x0=None, fixed: dict | None = None, coupling_penalty: bool = True, diff_step: float = 5e-3,
          windows: dict | None = None, lever_ratio: float = LEVER_RATIO,
          coupling_db: float = REFIT_COUPLING_DB, window_weight: float = 1.0) -> dict:
    """Least squares of ln(model / target) over REFIT_TARGETS (or the window residual, times
    `window_weight`, for the targets in `windows`), plus (band max - `coupling_db`) / 10 dB when positive,
    on the free parameters `free`, elastic parts. Exploratory: a local fit from the committed (mixed file's)
    dimensions; it shows how near the targets the layout gets (scripts/derive_yong2009.py, issue 14's
    derivation, starts from the best point of one such refit).

    Returns the start and the best evaluated point (parameters and the numbers of :func:`study`), the
    number of evaluations (every model evaluation counts, the finite differences too: the fit stops when
    `max_evaluations` are spent) and the optimiser's status (None when the budget ended it). `free`: the
    free parameters with their start and bounds; `x0`: another start (default: the starts in `free`);
    `fixed`: parameters held at these values; `coupling_penalty=False` drops the coupling term (for a start
    well below the threshold, whose mesh noise would otherwise dominate the finite differences);
    `diff_step`: the relative finite-difference step; `windows`: targets that count only outside a band
    (:data:`REFIT_WINDOWS`, :func:`_window_residual`); `lever_ratio`: the geometric lever ratio held
    (:func:`refit_parameters`); `coupling_db`: where the coupling penalty starts [dB]; `window_weight`: the
    factor on the window residuals (above 1 the windows act more like constraints)."""
    from scipy.optimize import least_squares

    from stagesim.exceptions import StagesimError

    evaluations = []

    def residuals(x):
        if len(evaluations) >= max_evaluations:
            raise _Budget
        try:
            r = study(name, "elastic", parameters={**refit_parameters(x, free, lever_ratio),
                                                              **(fixed or {})})
        except StagesimError as err:  # a variant whose parts overlap: outside the feasible region
            evaluations.append({"x": list(map(float, x)), "error": str(err)})
            return np.full(len(REFIT_TARGETS) + 1, 10.0 * max(1.0, window_weight))
        res = [window_weight * _window_residual(r[k], *windows[k]) if k in (windows or {}) else np.log(r[k] / v)
               for k, v in REFIT_TARGETS.items()]
        res.append(max(0.0, (r["coupling_yx_band_max_db"] - coupling_db) / 10.0) if coupling_penalty else 0.0)
        evaluations.append({"x": list(map(float, x)), "result": r, "cost": 0.5 * float(np.sum(np.square(res)))})
        if progress:
            progress(evaluations[-1])
        return np.array(res)

    x0 = np.array([f[1] for f in free] if x0 is None else x0, dtype=float)
    try:
        status = int(least_squares(residuals, x0, bounds=([f[2] for f in free], [f[3] for f in free]),
                                   x_scale=x0, diff_step=diff_step, xtol=1e-6, ftol=1e-8).status)
    except _Budget:
        status = None
    ok = [e for e in evaluations if "result" in e]
    best = min(ok, key=lambda e: e["cost"])
    bounds = {n: [lo, hi] for n, _, lo, hi in free}
    at_bound = [n for (n, _, lo, hi), v in zip(free, best["x"]) if min(v - lo, hi - v) <= 1e-3 * (hi - lo)]
    return {"layout": name,
            "start": {"parameters_m": {**refit_parameters(x0, free, lever_ratio), **(fixed or {})}, **ok[0]},
            "best": {"parameters_m": {**refit_parameters(best["x"], free, lever_ratio), **(fixed or {})}, **best},
            "evaluations": len(evaluations), "status": status, "targets": REFIT_TARGETS,
            "coupling_penalty_above_db": coupling_db if coupling_penalty else None,
            "free": [n for n, *_ in free], "bounds": bounds, "at_bound": at_bound, "fixed": dict(fixed or {}),
            "diff_step": diff_step, "windows": dict(windows or {}), "window_weight": window_weight,
            "lever_ratio": lever_ratio}


#: Stubby input notches tried at the first refit's best point (``--input-probe``): (t_input, R_input) [m],
#: each with its end line t + 2R on the stack's 10 mm face and t/R within the root fit's 1.6.
INPUT_PROBE = ((3.0e-3, 3.4287e-3), (3.5e-3, 2.6e-3), (3.9e-3, 2.44e-3), (3.2e-3, 2.0e-3))


#: A larger geometric lever ratio tried on the candidate (``--input-probe``): the input arm shortened.
RATIO_PROBE = 2.75


def input_notch_probe() -> dict:
    """The numbers of :func:`study` at the first refit's best point with the input notch of each INPUT_PROBE
    entry (layout ``strut_long_thin_mid_guided_input``; the other dimensions held): how much an axially stiff
    input notch buys. Keyed ``t_input=..mm,R_input=..mm``; ``as refit`` is the point itself; ``candidate,
    lever ratio 2.75`` the candidate (:func:`candidate_parameters`) with the input arm output_arm / RATIO_PROBE
    (at 3.0 the stack meets the frame)."""
    best = refit_best_parameters()
    out = {"as refit": study(REFIT_STUBBY_LAYOUT, "elastic", parameters=best)}
    for t_in, r_in in INPUT_PROBE:
        out[f"t_input={t_in * 1e3:g}mm,R_input={r_in * 1e3:g}mm"] = study(
            REFIT_STUBBY_LAYOUT, "elastic", parameters={**best, "t_input": t_in, "R_input": r_in})
    candidate = candidate_parameters()
    out[f"candidate, lever ratio {RATIO_PROBE:g}"] = study(
        REFIT_STUBBY_LAYOUT, "elastic", parameters={**candidate, "input_arm": candidate["output_arm"] / RATIO_PROBE})
    return out


#: The input notch of the candidate design (``--write-candidate``): the probe's 3.5 mm / 2.6 mm.
CANDIDATE_INPUT = (3.5e-3, 2.6e-3)


def refit_best_parameters() -> dict:
    """Design parameters of the first refit's recorded best point (``refit`` in the results file)."""
    return refit_parameters(_load(RESULTS)["refit"]["best"]["x"])


def candidate_parameters() -> dict:
    """Parameters of the decoupled candidate: the first refit's best point with the input notch
    CANDIDATE_INPUT (layout ``strut_long_thin_mid_guided_input``)."""
    t_in, r_in = CANDIDATE_INPUT
    return {**refit_best_parameters(), "t_input": t_in, "R_input": r_in}


def candidate_data() -> dict:
    """Design data of the decoupled candidate (:func:`candidate_parameters`), elastic parts. A starting point
    for issue 14's derivation, not a derived design: its travel is about 13 % short (docs/model.md), and its
    damping, hysteresis and sensor settings are the committed file's."""
    return layout_data(REFIT_STUBBY_LAYOUT, "elastic", parameters=candidate_parameters())


#: The x axis' hinges whose in-plane stiffness (along and across) :func:`amplification_losses` raises, and
#: by how much: 100 times makes each practically inextensible while its bending stays.
LOSS_HINGES = ("x_pivot", "x_input_hinge", "x_output_hinge", "x_link_hinge", "x_drive_pair")
LOSS_FACTOR = 100.0


def amplification_losses(name: str = "strut_long_thin_mid_guided", parameters: dict | None = None) -> dict:
    """Where the effective amplification of the x axis goes (elastic parts): A_eff of the design, then with
    one item made stiff at a time (each hinge of LOSS_HINGES LOSS_FACTOR times stiffer along and across,
    all four lever hinges together, the lever rigid), and with rigid parts. The rise over the design's
    A_eff is that item's share of the loss (the shares need not add up: the items interact)."""
    import dataclasses

    from stagesim.layout import build_layout
    from stagesim.linear import linear_system
    from stagesim.mjcf import build_model
    from stagesim.stage import Stage

    def data(parts: str, rigid_lever: bool = False) -> dict:
        d = layout_data(name, parts, parameters=parameters)
        if rigid_lever:
            _item(_template(d)["parts"], "lever")["elastic"] = False
        return d

    def a_eff(d: dict, stiff=()) -> float:
        design = design_from_dict(d)
        layout = build_layout(design)
        flexures = tuple(dataclasses.replace(f, stiffness=dataclasses.replace(
            f.stiffness, x=f.stiffness.x * LOSS_FACTOR, y=f.stiffness.y * LOSS_FACTOR)) if f.name in stiff else f
            for f in layout.flexures)
        layout = dataclasses.replace(layout, flexures=flexures)
        model, info, spec = build_model(layout, visual=False, choose_step=False)
        stage = Stage(model=model, linear=linear_system(model), design=design, layout=layout, info=info, spec=spec)
        return compute_statics(stage).axes["x"].amplification_effective

    elastic = data("elastic")
    out = {"design": a_eff(elastic)}
    for hinge in LOSS_HINGES:
        out[f"{hinge} stiff"] = a_eff(elastic, (hinge,))
    out["lever hinges stiff"] = a_eff(elastic, LOSS_HINGES[:4])
    out["lever rigid"] = a_eff(data("elastic", rigid_lever=True))
    out["rigid parts"] = a_eff(data("rigid"))
    return out


def table(results: dict) -> str:
    rows = ["| layout | parts | f_x [Hz] | f_y [Hz] | x mode dir. [deg] | travel [um] | k_s/k_p | A_eff | "
            "cross-axis [%] | G_yx/G_xx low [dB] | band max [dB] at [Hz] | lowest mode [Hz] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, by_parts in results.items():
        for parts, r in by_parts.items():
            rows.append(
                f"| {name} | {parts} | {r['first_mode_x_hz']:.0f} | {r['first_mode_y_hz']:.0f} | "
                f"{r['x_mode_direction_deg']:+.1f} | {r['travel_x_m'] * 1e6:.2f} | {r['stiffness_ratio_x']:.3f} | "
                f"{r['amplification_effective_x']:.2f} | {r['cross_axis_x'] * 100:.2f} | "
                f"{r['coupling_yx_low_db']:.1f} | {r['coupling_yx_band_max_db']:.1f} at "
                f"{r['coupling_yx_band_max_at_hz']:.0f} | {r['lowest_mode']} {r['lowest_mode_hz']:.0f} |")
    return "\n".join(rows)


def _load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.exists() else {}


def _save(path: Path, results: dict) -> None:
    path.write_text(json.dumps(results, indent=1) + "\n")


def _store(path: Path, key: str, value: dict, shown: dict | None = None) -> int:
    """Merge `value` under `key` into the results file (read again now: a long run may overlap another),
    print `shown` (default `value`) as JSON; the exit status 0."""
    results = _load(path)
    results[key] = value
    _save(path, results)
    print(json.dumps(value if shown is None else shown, indent=1))
    return 0


def _progress(evaluation: dict) -> None:
    print(json.dumps(evaluation), file=sys.stderr, flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=",".join(LAYOUTS), help="layouts, comma-separated")
    parser.add_argument("--parts", default="rigid,elastic", help="part models, comma-separated")
    parser.add_argument("--json", type=Path, default=RESULTS, help="results file (merged)")
    parser.add_argument("--refined", type=float, default=None, metavar="FACTOR",
                        help="with --only: elastic parts on the part mesh refined FACTOR times "
                             "(simulation.part_mesh_refinement), stored as 'elastic_refined_<FACTOR>'")
    parser.add_argument("--mesh-check", action="store_true",
                        help="only the part-mesh sensitivity of the coupling at resonance (JSON on stdout)")
    parser.add_argument("--losses", action="store_true",
                        help="only the amplification loss budget at the refit's best point (merged into the "
                             "results file under 'refit_losses'; run --refit first)")
    parser.add_argument("--refit", action="store_true",
                        help="only the exploratory refit of strut_long_thin_mid_guided (90 evaluations, 10-30 min; merged "
                             "into the results file under 'refit')")
    parser.add_argument("--write-candidate", type=Path, default=None, metavar="FILE",
                        help="only write the decoupled candidate's design file (candidate_data) to FILE")
    parser.add_argument("--input-probe", action="store_true",
                        help="only the stubby input notches of INPUT_PROBE at the refit's best point (merged "
                             "under 'input_probe'; run --refit first)")
    parser.add_argument("--refit-candidate", action="store_true",
                        help="only a refit of the candidate (its input notch held, REFIT_FREE from the --refit best, "
                             "no coupling term unless --with-coupling, 2 %% steps; 45 evaluations; merged under "
                             "'refit_candidate')")
    parser.add_argument("--start", default="refit", metavar="KEY",
                        help="with --refit-candidate: start from the best point stored under KEY (default: refit)")
    parser.add_argument("--with-coupling", action="store_true",
                        help="with --refit-candidate: keep the coupling term (merged under 'refit_candidate_coupled')")
    parser.add_argument("--refit-window", action="store_true",
                        help="with --refit-candidate: the first mode and k_s / k_piezo count only outside "
                             "REFIT_WINDOWS (merged under 'refit_window', '_from_<start>' appended unless the start is "
                             "'refit')")
    parser.add_argument("--lever-ratio", type=float, default=LEVER_RATIO, metavar="A",
                        help="with --refit-candidate: the geometric lever ratio held (default 2.5; "
                             "'_ratio_<A>' appended to the key otherwise)")
    parser.add_argument("--hinge-ratio-max", type=float, default=None, metavar="T_OVER_R",
                        help="with --refit-candidate: the upper bound of the pivot's and output hinge's t/R "
                             "(default REFIT_FREE's 0.8; '_hinges_<T_OVER_R>' appended to the key)")
    parser.add_argument("--coupling-db", type=float, default=REFIT_COUPLING_DB, metavar="DB",
                        help="with --refit-candidate --with-coupling: where the coupling penalty starts "
                             "(default -36; '_coupling_<DB>' appended to the key otherwise)")
    parser.add_argument("--window-weight", type=float, default=1.0, metavar="W",
                        help="with --refit-window: the factor on the window residuals (default 1)")
    parser.add_argument("--key", default=None,
                        help="with --refit-candidate: store the result under KEY instead of the name built "
                             "from the options")
    parser.add_argument("--refit-stubby", action="store_true",
                        help="only the stubby refit (REFIT_FREE_STUBBY, from the best of --refit; 90 evaluations; "
                             "merged under 'refit_stubby')")
    args = parser.parse_args(argv)
    if args.losses:
        best = _load(args.json)["refit"]["best"]["x"]
        return _store(args.json, "refit_losses", amplification_losses(parameters=refit_parameters(best)))
    if args.mesh_check:
        print(json.dumps(mesh_sensitivity(), indent=1))
        return 0
    if args.write_candidate:
        args.write_candidate.write_text(design_to_toml(design_from_dict(candidate_data())))
        print(f"wrote {args.write_candidate}", file=sys.stderr)
        return 0
    if args.input_probe:
        return _store(args.json, "input_probe", input_notch_probe())
    if args.coupling_db != REFIT_COUPLING_DB and not (args.refit_candidate and args.with_coupling):
        parser.error("--coupling-db needs --refit-candidate --with-coupling")
    if args.window_weight != 1.0 and not (args.refit_candidate and args.refit_window):
        parser.error("--window-weight needs --refit-candidate --refit-window")
    if args.refit_candidate:
        t_in, r_in = CANDIDATE_INPUT
        window = "refit_window" + ("" if args.with_coupling else "_uncoupled")
        key = (window if args.refit_window else "refit_candidate_coupled" if args.with_coupling
               else "refit_candidate") + ("" if args.start == "refit" else f"_from_{args.start}") + (
            "" if args.lever_ratio == LEVER_RATIO else f"_ratio_{args.lever_ratio:g}") + (
            "" if args.hinge_ratio_max is None else f"_hinges_{args.hinge_ratio_max:g}") + (
            "" if args.coupling_db == REFIT_COUPLING_DB else f"_coupling_{args.coupling_db:g}") + (
            "" if args.window_weight == 1.0 else f"_weight_{args.window_weight:g}")
        key = args.key or key
        free = REFIT_FREE if args.hinge_ratio_max is None else tuple(
            (n, x, lo, args.hinge_ratio_max if n == "hinge_ratio" else hi) for n, x, lo, hi in REFIT_FREE)
        result = refit(REFIT_STUBBY_LAYOUT, max_evaluations=45, x0=_load(args.json)[args.start]["best"]["x"],
                       fixed={"t_input": t_in, "R_input": r_in}, coupling_penalty=args.with_coupling,
                       diff_step=2e-2, progress=_progress, windows=REFIT_WINDOWS if args.refit_window else None,
                       lever_ratio=args.lever_ratio, free=free, coupling_db=args.coupling_db,
                       window_weight=args.window_weight)
        return _store(args.json, key, result, result["best"])
    if args.refit_stubby:
        first = _load(args.json)["refit"]["best"]["x"]
        start = list(first) + [first[[n for n, *_ in REFIT_FREE].index("hinge_ratio")]]
        result = refit(REFIT_STUBBY_LAYOUT, free=REFIT_FREE_STUBBY, x0=start, progress=_progress)
        return _store(args.json, "refit_stubby", result, result["best"])
    if args.refit:
        result = refit(progress=_progress)
        return _store(args.json, "refit", result, result["best"])
    results = _load(args.json)
    for name in args.only.split(","):
        if name not in LAYOUTS:
            print(f"--only: unknown layout {name!r} (known: {', '.join(LAYOUTS)})", file=sys.stderr)
            return 2
        if args.refined is not None:
            d = tomllib.loads(DESIGN_FILE.read_text())
            set_value(d, "simulation.part_mesh_refinement", args.refined)
            key = f"elastic_refined_{args.refined:g}"
            results.setdefault(name, {})[key] = study(name, "elastic", d)
            print(f"{name} {key}: {json.dumps(results[name][key])}", file=sys.stderr, flush=True)
            _save(args.json, results)
            continue
        for parts in args.parts.split(","):
            results.setdefault(name, {})[parts] = study(name, parts)
            print(f"{name} {parts}: {json.dumps(results[name][parts])}", file=sys.stderr, flush=True)
            _save(args.json, results)
    print(table({n: results[n] for n in LAYOUTS if n in results}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
