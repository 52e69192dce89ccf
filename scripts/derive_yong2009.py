"""Derive the dimensions of the reference stage, models/yong2009.toml (issue 14: the decoupled layout).

The layout is the file's own (docs/model.md, "The decoupled reference stage"): the paper's values (plate
12.8 mm, Al 7075, P-888.50 stacks, lever ratio 2.5, circular lever hinges, beam-pair inner section) and the
layout choices of the layout study (scripts/layout_study_yong2009.py: a link with two notches between the
lever's output hinge and the drive bar, guided drive bars, sensors at mid-plane, a stubby input notch).
The model is the reference plate's: elastic parts, 3-D leaves, flexure masses at the ends. The free
dimensions are fitted to the paper's design results on the x axis (the y axis is its mirror image, so its
numbers are consequences), by SLSQP with constraints:

    travel at 100 V       25 um     (measured, Fig. 9)        objective: ln(travel / 25 um)^2
    first in-plane mode   2.73 kHz  (measured, Sec. IV)       constraint: within 2675-2785 Hz
    k_s / k_piezo         0.20      (design rule, Sec. II-B)  constraint: within 0.175-0.225
    largest |G_yx / G_xx| from 10 Hz to 1.2 f_1               constraint: at or below -33 dB

Why constraints. The layout's product of first mode and travel at k_s / k_piezo = 0.2 is 59-64 kHz um
(the layout study: whatever the lever ratio or the hinges' t / R); the paper's measured pair is 68.3
kHz um, while its own ANSYS design predicted 2.5 kHz at 25 um (Sec. II-B: 62.5 kHz um). A plain
least-squares fit to the three numbers misses all three by a few percent; with the first mode and the
stiffness ratio held within windows (issue 14's acceptance, f within 3 % and k_s / k_piezo within 0.03,
less a margin) they take the slack, and the travel comes as near 25 um as the layout allows. The coupling
constraint keeps the fit away from layouts whose first two modes mix; -33 dB is the -30 dB acceptance less
the part mesh's few dB of noise in a coupling of order 1e-3.5.

The twist targets of Fig. 4 (6.28 kHz with circular lever hinges, 5.62 kHz as leaves of l = 2R) are
reported, not fitted: the lumped twist modes are 7-8 % above a 3-D FEA of the same plate (issue 13), so a
fit to them would fit that model error.

The fit starts at START (the layout study's best point, key ``refit_window_stubby_hinges_weighted`` of
scripts/layout_study_yong2009.json), runs until scipy's tolerances stop it (or its evaluation budget ends it, which the report says), and the dimensions are rounded
to 1 um (wire-EDM resolution). Calibrated after the fit: the damping (Eq. 2, as scripts/derive_yong2009.py),
the sensors' angles (the geometry's own low-frequency coupling is about -64 dB, below the paper's: the y
sensor is turned so that G_yx = -35 dB, the x sensor so that G_xy = -40 dB, Fig. 7; the paper attributes
its coupling also to sensors and machining), the stack hysteresis (scripts/calibrate_hysteresis.py).

Run:  python scripts/derive_yong2009.py [--write | --check] [--max-evaluations N]
"""

from __future__ import annotations

import argparse
import copy
import json
import re
import sys
import tomllib
from pathlib import Path

import numpy as np
from scipy.optimize import brentq, minimize

from stagesim.design import design_from_dict, design_to_dict
from stagesim.design.write import set_value
from stagesim.exceptions import StagesimError
from stagesim.modes import compute_modes, in_plane_stage_mode, twist_mode
from stagesim.stage import build_stage
from stagesim.statics import compute_statics
from stagesim.sweep import band_coupling_db, low_frequency_coupling_db, stage_plant

from calibrate_hysteresis import calibrate as calibrated_hysteresis  # scripts/, beside this file

ROOT = Path(__file__).resolve().parents[1]
DESIGN_FILE = ROOT / "models" / "yong2009.toml"

TARGETS = {"first_mode_hz": 2730.0, "travel_m": 25e-6, "structure_stiffness_ratio": 0.20}
#: Reported beside the fit, not fitted (module notes): Fig. 4b and Fig. 4a.
TWIST_TARGETS = {"twist_hz": 6280.0, "beam_hinge_twist_hz": 5620.0}
#: Targets that count only outside these bounds (module notes).
WINDOWS = {"first_mode_hz": (0.98 * 2730.0, 1.02 * 2730.0), "structure_stiffness_ratio": (0.175, 0.225)}
#: Largest |G_yx / G_xx| allowed [dB] from 10 Hz to BAND_FACTOR times the higher first mode.
COUPLING_DB = -33.0
BAND_FACTOR = 1.2
#: Fig. 7: the measured low-frequency G_xy / G_yy [dB] (G_yx / G_xx: CROSS_COUPLING_YX_DB, -35 dB).
CROSS_COUPLING_XY_DB = -40.0

#: Free parameters: (name, lower, upper). The notch throats are ratios to R_hinge (t_hinge for the pivot,
#: t_link for the link's two notches), within the root-zone fit's t / R range (stagesim.flexures.root).
FREE = (
    ("lever_width", 10e-3, 50e-3),
    ("hinge_ratio", 0.2, 1.6),
    ("R_hinge", 1e-3, 6e-3),
    ("P2", 20e-3, 50e-3),
    ("output_arm", 20e-3, 70e-3),
    ("t_beam", 0.3e-3, 1.2e-3),
    ("link_ratio", 0.2, 0.8),
)
#: The layout study's best point (module notes), in the order of FREE.
START = (0.024266595218257015, 0.8176704887182388, 0.0034880970264251415, 0.032017580331499006,
         0.031502903726670854, 0.0005827845918671343, 0.3580357875325129)
#: Finite-difference step on the scaled parameters (2 %), above the coupling's mesh noise (the layout study).
DIFF_STEP = 2e-2
#: The fit's evaluation budget (module notes): the committed file is the best feasible point of these.
MAX_EVALUATIONS = 80
#: Lengths are rounded to this [m] before the calibrations.
ROUNDING = 1e-6


#: The lever hinges of the template (Fig. 4 compares them as notches and as leaves).
LEVER_HINGES = ("pivot", "input_hinge", "output_hinge")


def beam_hinge_variant(design_data: dict) -> dict:
    """The same design with every lever hinge a leaf of l = 2R, same t (Fig. 4 comparison).

    A leaf is t wide across, not t + 2R: the lever ends ``overhang`` beyond it (parameter hinge_width).
    The reference stage's link (its second notch stays a notch) keeps the width it has with circular
    hinges, which backs that notch's end line.
    """
    d = copy.deepcopy(design_data)
    if "strut_width" in d["parameters"]:
        d["parameters"]["strut_width"] = "t_hinge + 2 * R_hinge + 2e-3"
    d["parameters"]["hinge_width"] = "t_hinge"
    template = next(t for t in d["templates"] if t["name"] == "axis")
    for flexure in template["flexures"]:
        if flexure["name"] in LEVER_HINGES:
            flexure["kind"] = "leaf"
            flexure["length"] = f"2 * ({flexure.pop('radius')})"
    return d


#: Eq. (2) denominator s^2 + a1 s + a0 (Sec. IV, Step 1).
EQ2_A1, EQ2_A0 = 137.6, 2.958e8
#: Fig. 7: measured low-frequency cross-coupling G_yx / G_xx [dB].
CROSS_COUPLING_YX_DB = -35.0


def calibrated_damping() -> dict:
    """Stiffness-proportional damping with the paper's first-mode damping (Eq. 2).

    c = beta k gives zeta = beta omega / 2; beta = a1 / a0 puts zeta = a1 / (2 sqrt(a0)) at
    omega_n = sqrt(a0). Written as the design's loss factor (= 2 zeta) at that reference frequency.
    """
    omega_n = np.sqrt(EQ2_A0)
    return {"loss_factor": float(EQ2_A1 / omega_n), "reference_hz": float(omega_n / (2 * np.pi))}


def base_data() -> dict:
    return tomllib.loads(DESIGN_FILE.read_text())


def parameters(x) -> dict:
    """Design parameters [m] of a vector of FREE: t_hinge = hinge_ratio R_hinge, t_link = link_ratio R_hinge
    (the input arm is the file's expression ``output_arm / 2.5``, the paper's lever ratio: exact)."""
    v = {name: float(value) for (name, *_), value in zip(FREE, x)}
    v["t_hinge"] = v.pop("hinge_ratio") * v["R_hinge"]
    v["t_link"] = v.pop("link_ratio") * v["R_hinge"]
    return v


def rounded(values: dict) -> dict:
    """`values` rounded to ROUNDING [m]."""
    # 12 significant digits after the rounding: 0.023113, not 0.023112999999999998.
    return {k: float(f"{round(v / ROUNDING) * ROUNDING:.12g}") for k, v in values.items()}


def design_dict(values: dict, base: dict | None = None) -> dict:
    """The design data with `values` set and both sensors aligned (the fit's coupling is the geometry's;
    the angles are calibrated after it)."""
    d = copy.deepcopy(base if base is not None else base_data())
    d["parameters"].update(values)
    for prefix in ("x_", "y_"):
        set_value(d, f"use.{prefix}.parameters.sensor_misalignment", 0.0)
    return d


def evaluate(design, with_twists: bool = False) -> dict:
    """The fitted and reported numbers of a design (x axis unless named)."""
    stage = build_stage(design)
    modal = compute_modes(stage.model, stage.linear, 16)
    mx, my = in_plane_stage_mode(modal, "x"), in_plane_stage_mode(modal, "y")
    statics = compute_statics(stage)
    x = statics.axes["x"]
    plant = stage_plant(stage)
    band = band_coupling_db(plant, BAND_FACTOR * max(mx.frequency_hz, my.frequency_hz))
    out = {
        "first_mode_hz": mx.frequency_hz,
        "first_mode_y_hz": my.frequency_hz,
        "travel_m": x.travel,
        "travel_y_m": statics.axes["y"].travel,
        "structure_stiffness_ratio": x.structure_stiffness_ratio,
        "amplification_effective": x.amplification_effective,
        "cross_axis_ratio": max(a.cross_axis_ratio for a in statics.axes.values()),
        "coupling_yx_band_max_db": band["y:x"][0],
        "coupling_xy_band_max_db": band["x:y"][0],
        "coupling_low_db": low_frequency_coupling_db(plant),
        "min_safety_factor_yield": statics.min_safety_factor_yield,
        "min_safety_factor_fatigue": statics.min_safety_factor_fatigue,
    }
    if with_twists:
        out["twist_hz"] = twist_mode(modal, "x_lever").frequency_hz
        beam = design_from_dict(beam_hinge_variant(design_to_dict(design)))
        beam_stage = build_stage(beam)
        out["beam_hinge_twist_hz"] = twist_mode(compute_modes(beam_stage.model, beam_stage.linear, 16),
                                                "x_lever").frequency_hz
    return out


def constraint_vector(got: dict) -> np.ndarray:
    """The fit's inequality constraints of the numbers `got` (:func:`evaluate`), each >= 0 when met: the
    first mode and k_s / k_piezo inside their WINDOWS (log margins to each edge), and the band maximum of
    |G_yx / G_xx| at or below COUPLING_DB (in units of 10 dB)."""
    out = []
    for key, (lo, hi) in WINDOWS.items():
        out += [np.log(got[key] / lo), np.log(hi / got[key])]
    out.append((COUPLING_DB - got["coupling_yx_band_max_db"]) / 10.0)
    return np.array(out, dtype=float)


def objective(got: dict) -> float:
    """ln(travel / 25 um) squared: the travel as near its target as the constraints allow."""
    return float(np.log(got["travel_m"] / TARGETS["travel_m"]) ** 2)


#: A point meets the constraints when each log margin is >= -FEASIBILITY: the 1 um rounding of the
#: dimensions moves the first mode by about 3e-5 relative.
FEASIBILITY = 1e-4
#: Objective and constraints of a variant the layout refuses (overlapping parts): worse than any point.
INFEASIBLE_OBJECTIVE, INFEASIBLE_CONSTRAINT = 1.0, -1.0


def fit(x0=START, max_evaluations: int = MAX_EVALUATIONS, progress=None) -> dict:
    """SLSQP on the free parameters scaled by `x0` (module notes): :func:`objective` subject to
    :func:`constraint_vector` >= 0 within FREE's bounds, forward differences of DIFF_STEP. Returns the best
    feasible point evaluated, its numbers, the number of evaluations, scipy's status and message (status
    None when `max_evaluations` ended it)."""
    x0 = np.asarray(x0, dtype=float)
    cache, evaluations = {}, []

    class Budget(Exception):
        pass

    def numbers(z):
        key = tuple(np.round(np.asarray(z, dtype=float), 12))
        if key not in cache:
            if len(evaluations) >= max_evaluations:
                raise Budget
            x = np.asarray(z) * x0
            try:
                cache[key] = evaluate(design_from_dict(design_dict(parameters(x))))
            except StagesimError as err:
                cache[key] = None
                evaluations.append({"x": list(map(float, x)), "error": str(err)})
                return None
            got = cache[key]
            evaluations.append({"x": list(map(float, x)), "got": got, "objective": objective(got),
                                "constraints": constraint_vector(got).tolist()})
            if progress:
                progress(evaluations[-1])
        return cache[key]

    def f(z):
        got = numbers(z)
        return INFEASIBLE_OBJECTIVE if got is None else objective(got)

    def g(z):
        got = numbers(z)
        return np.full(2 * len(WINDOWS) + 1, INFEASIBLE_CONSTRAINT) if got is None else constraint_vector(got)

    bounds = [(lo / s, hi / s) for (_, lo, hi), s in zip(FREE, x0)]
    try:
        res = minimize(f, np.ones(len(x0)), method="SLSQP", bounds=bounds,
                       constraints=[{"type": "ineq", "fun": g}],
                       options={"eps": DIFF_STEP, "ftol": 1e-10, "maxiter": 100})
        status, message = int(res.status), str(res.message)
        numbers(res.x)
    except Budget:
        status, message = None, "evaluation budget spent"
    # The result is the best feasible point evaluated (SLSQP's last iterate when it is feasible and best):
    # with the coupling's mesh noise in the constraint, its iterates need not end feasible.
    feasible = [e for e in evaluations if "got" in e and min(e["constraints"]) >= -FEASIBILITY]
    if not feasible:
        raise RuntimeError("the fit evaluated no point that meets every constraint")
    best = min(feasible, key=lambda e: e["objective"])
    x, got = np.asarray(best["x"]), best["got"]
    on_bound = [n for (n, lo, hi), v in zip(FREE, x) if min(v - lo, hi - v) <= 1e-3 * (hi - lo)]
    return {"x": list(map(float, x)), "got": got, "objective": objective(got),
            "constraints": constraint_vector(got).tolist(), "evaluations": len(evaluations),
            "status": status, "message": message, "on_bound": on_bound}


def calibrated_sensor_misalignment(design_data: dict, prefix: str, channel: str, target_db: float,
                                   points: int = 21) -> float:
    """Smallest angle [rad] of the sensor of use `prefix` with the low-frequency coupling `channel`
    (``"y:x"``: G_yx / G_xx) at `target_db`; the other sensor as in `design_data`. The roots are bracketed
    on `points` angles over +-0.05 rad and refined by brentq."""
    def excess(angle: float) -> float:
        d = copy.deepcopy(design_data)
        set_value(d, f"use.{prefix}.parameters.sensor_misalignment", float(angle))
        return low_frequency_coupling_db(stage_plant(build_stage(design_from_dict(d))))[channel] - target_db

    grid = np.linspace(-0.05, 0.05, points)
    values = np.array([excess(a) for a in grid])
    roots = [brentq(excess, grid[k], grid[k + 1], xtol=1e-9) for k in range(len(grid) - 1)
             if np.sign(values[k]) != np.sign(values[k + 1])]
    if not roots:
        raise RuntimeError(f"no {prefix} sensor angle within +-0.05 rad gives {channel} = {target_db} dB")
    return float(min(roots, key=abs))


def calibrate(data: dict) -> tuple[dict, dict]:
    """The calibrations after the fit on design data with the fitted dimensions: a copy of `data` with the
    damping (Eq. 2), the stack hysteresis (Fig. 8) and the sensors' angles (Fig. 7) set, and the angles
    {use prefix: rad}."""
    data = copy.deepcopy(data)
    data["damping"] = calibrated_damping()
    data["piezo"]["hysteresis"] = calibrated_hysteresis()
    # Rounded to 1 urad: the coupling moves by < 0.01 dB. From aligned sensors: y first, then x.
    angles = {}
    for prefix in ("x_", "y_"):
        set_value(data, f"use.{prefix}.parameters.sensor_misalignment", 0.0)
    for prefix, channel, target in (("y_", "y:x", CROSS_COUPLING_YX_DB), ("x_", "x:y", CROSS_COUPLING_XY_DB)):
        angles[prefix] = round(calibrated_sensor_misalignment(data, prefix, channel, target), 6)
        set_value(data, f"use.{prefix}.parameters.sensor_misalignment", angles[prefix])
    return data, angles


def derive(x0=START, max_evaluations: int = MAX_EVALUATIONS, progress=None) -> tuple[dict, dict, dict]:
    """Fit, round and calibrate: the design data, the sensors' angles {prefix: rad} and the report."""
    result = fit(x0, max_evaluations, progress)
    values = rounded(parameters(result["x"]))
    data, angles = calibrate(design_dict(values))
    design = design_from_dict(data)
    report = {
        "fit": {k: result[k] for k in ("x", "objective", "constraints", "evaluations", "status", "message",
                                       "on_bound")},
        "free_parameters_m": values,
        "calibrated": {"damping": data["damping"], "sensor_misalignment_rad": angles,
                       "piezo_hysteresis": data["piezo"]["hysteresis"]},
        "targets": TARGETS, "windows": WINDOWS, "coupling_max_db": COUPLING_DB, "twist_targets": TWIST_TARGETS,
        "fitted_unrounded": result["got"],
        "model_aligned_sensors": evaluate(design_from_dict(design_dict(values))),
        "model": evaluate(design, with_twists=True),
    }
    return data, angles, report


def written_text(data: dict, angles: dict, text: str | None = None) -> str:
    """The design file's text with the derived numbers in place (the committed text by default)."""
    text = DESIGN_FILE.read_text() if text is None else text
    values = {name: v for name, v in data["parameters"].items() if not isinstance(v, str)}
    text = write_values(text, {"parameters": values, "damping": data["damping"],
                               "piezo.hysteresis": data["piezo"]["hysteresis"]}, angles["y_"])
    return write_use_angle(text, "x_", angles["x_"])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help=f"write {DESIGN_FILE.name}")
    group.add_argument("--check", action="store_true",
                       help=f"exit 1 unless {DESIGN_FILE.name} already holds the derived numbers")
    parser.add_argument("--max-evaluations", type=int, default=MAX_EVALUATIONS,
                        help=f"model evaluations of the fit (default {MAX_EVALUATIONS}, the committed file's)")
    parser.add_argument("--start", choices=("study", "file"), default="study",
                        help="start at START (the layout study's best) or at the file's dimensions")
    args = parser.parse_args(argv)
    x0 = START if args.start == "study" else file_start()
    progress = lambda e: print(json.dumps(e), file=sys.stderr, flush=True)  # noqa: E731
    data, angles, report = derive(x0, args.max_evaluations, progress)
    print(json.dumps(report, indent=2))
    text = DESIGN_FILE.read_text()
    return write_or_check(DESIGN_FILE, text, written_text(data, angles, text), args.write, args.check)


def write_or_check(path: Path, text: str, new: str, write: bool, check: bool) -> int:
    """``--write``: put the derived text `new` into `path`; ``--check``: 1 (and the differing lines on
    stderr) unless the file's `text` is already `new`; else 0."""
    if write:
        path.write_text(new)
        print(f"wrote {path}", file=sys.stderr)
    elif check and new != text:
        changed = [f"  file: {a.strip()}\n  derived: {b.strip()}" for a, b in zip(text.splitlines(), new.splitlines())
                   if a != b]
        print(f"{path} differs from the derivation in {len(changed)} lines:\n" + "\n".join(changed),
              file=sys.stderr)
        return 1
    return 0


def file_start() -> tuple:
    """FREE of the committed file's dimensions (the ratios from its rounded throats)."""
    p = base_data()["parameters"]
    values = {"hinge_ratio": p["t_hinge"] / p["R_hinge"], "link_ratio": p["t_link"] / p["R_hinge"]}
    return tuple(values.get(name, p.get(name)) for name, *_ in FREE)


def write_values(text: str, tables: dict[str, dict], misalignment: float) -> str:
    """The design file's text with the numbers of `tables` (table -> key -> value) and the y sensor's
    misalignment replaced in place, comments and layout kept."""
    out, table = [], ""
    for line in text.splitlines():
        header = re.fullmatch(r"\[([A-Za-z0-9_.]+)\]\s*", line)
        if header:
            table = header.group(1)
        elif line.startswith("[["):
            table = ""
        match = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*) = ([-+0-9.eE]+)(\s*#.*)?", line)
        if match and table in tables and match.group(1) in tables[table]:
            line = f"{match.group(1)} = {tables[table][match.group(1)]!r}{match.group(3) or ''}"
        out.append(line)
    return write_use_angle("\n".join(out) + "\n", "y_", misalignment)


def write_use_angle(text: str, prefix: str, angle: float) -> str:
    """The design file's text with the sensor angle of the use `prefix` replaced: the use's line only (the
    template's default line reads the same), the first such line after ``prefix = "<prefix>"`` within
    that [[use]] table."""
    return re.sub(rf'(prefix = "{prefix}"\n(?:(?!\[).*\n)*?parameters = \{{ sensor_misalignment = )[-+0-9.eE]+( \}})',
                  rf"\g<1>{angle!r}\g<2>", text, count=1)


if __name__ == "__main__":
    raise SystemExit(main())
