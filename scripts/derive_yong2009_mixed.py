"""Derive the dimensions of the first inferred layout of the reference stage, models/yong2009_mixed.toml.

It was the bundled default stage until issue 14: its lever's output moves on an arc, and its first two modes
mix (docs/model.md, "The first layout"); models/yong2009.toml, derived by scripts/derive_yong2009.py,
replaced it. The shared pieces (damping from Eq. 2, the Fig. 4 beam-hinge variant, writing the numbers
back) live in that script.

Yong, Aphale & Moheimani (2009) publish no flexure dimensions. This script fixes what the paper states
(plate 12.8 mm, Al 7075, P-888.50 stacks, lever ratio 2.5, circular lever hinges, beam-pair inner
section) plus a few documented layout choices, and solves for the free dimensions so that the lumped
model reproduces the paper's design results:

    first in-plane mode   2.73 kHz  (measured, Sec. IV)
    travel at 100 V       25 um     (measured, Fig. 9)
    k_s / k_piezo         0.20      (design rule, Sec. II-B)
    lever twisting mode   6.28 kHz  (ANSYS, Fig. 4b)

    lever twisting mode with the lever hinges as leaves of l = 2R, same t   5.62 kHz (ANSYS, Fig. 4a)
    cross-axis motion at full stroke  <= 1.5 %  (inequality; measured < 2 %, Fig. 9)

Two properties the geometry cannot give are then calibrated from the paper's identified plant (Sec. III-IV):

    structural damping    stiffness-proportional, beta = a1 / a0 of Eq. (2)'s denominator
                          (zeta = 0.0040 at omega_n = sqrt(a0), 2737 Hz)
    y-sensor misalignment in-plane angle of the y sensing axis that makes the measured low-frequency
                          cross-coupling |G_yx / G_xx| = -35 dB (Fig. 7); the smallest such angle is taken.
                          G_xy is left to the geometry (no x-sensor misalignment).
    stack hysteresis      Prandtl-Ishlinskii play weights that give Fig. 8's loop widths, 12.6 % (voltage
                          drive) and 1.6 % (charge drive), by scripts/calibrate_hysteresis.py (docs/drive.md).

Every other number the model reports (amplification, cross-axis motion, stresses, all other modes, G_xy)
is a consequence, not a fit. Run:  python scripts/derive_yong2009_mixed.py [--write | --check]
"""

from __future__ import annotations

import argparse
import copy
import json
import tomllib
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from stagesim.design import design_from_dict, design_to_dict
from stagesim.design.write import set_value
from stagesim.modes import compute_modes, in_plane_stage_mode, twist_mode
from stagesim.stage import build_stage
from stagesim.statics import compute_statics
from stagesim.sweep import low_frequency_coupling_db, stage_plant

from calibrate_hysteresis import calibrate as calibrated_hysteresis  # scripts/, beside this file
from derive_yong2009 import (CROSS_COUPLING_YX_DB, beam_hinge_variant, calibrated_damping, write_or_check,
                             write_values)
from derive_yong2009 import calibrated_sensor_misalignment as sensor_angle

ROOT = Path(__file__).resolve().parents[1]

TARGETS = {
    "first_mode_hz": 2730.0,
    "travel_m": 25e-6,
    "structure_stiffness_ratio": 0.20,
    "twist_hz": 6280.0,
    "beam_hinge_twist_hz": 5620.0,
}

#: Paper values and layout choices (docs/model.md, "Fixed choices") are the layout of the committed design
#: file, models/yong2009.toml: its template and parameters; the fit sets the free parameters below.
DESIGN_FILE = ROOT / "models" / "yong2009_mixed.toml"
AMPLIFICATION = 2.5  # Sec. II-A: "approximately 2.5"
#: Fig. 9: cross-axis motion "less than 2 %" measured; the fit keeps a margin below it.
CROSS_AXIS_LIMIT = 0.015

#: Free dimensions: (parameter of the design file, initial, lower, upper) [m]. The input arm follows the
#: output arm (AMPLIFICATION); every other dimension is a layout choice of the file.
FREE = [
    ("lever_width", 20e-3, 5e-3, 40e-3),
    ("t_hinge", 0.6e-3, 0.2e-3, 1.5e-3),
    ("R_hinge", 1.0e-3, 0.3e-3, 3.0e-3),
    ("P2", 30e-3, 15e-3, 50e-3),
    ("output_arm", 25e-3, 15e-3, 45e-3),
    ("t_beam", 0.8e-3, 0.3e-3, 1.5e-3),
]


def base_data() -> dict:
    return tomllib.loads(DESIGN_FILE.read_text())


def design_dict(params: np.ndarray, base: dict | None = None) -> dict:
    d = copy.deepcopy(base if base is not None else base_data())
    values = {name: float(v) for (name, *_), v in zip(FREE, params)}
    values["input_arm"] = values["output_arm"] / AMPLIFICATION
    d["parameters"].update(values)
    return d


def evaluate(design, with_beam_variant: bool = True) -> dict:
    stage = build_stage(design)
    modal = compute_modes(stage.model, stage.linear, 30)
    statics = compute_statics(stage)
    out = {
        "first_mode_hz": in_plane_stage_mode(modal, "x").frequency_hz,
        "travel_m": statics.axes["x"].travel,
        "structure_stiffness_ratio": statics.axes["x"].structure_stiffness_ratio,
        "twist_hz": twist_mode(modal, "x_lever").frequency_hz,
        "min_safety_factor_yield": statics.min_safety_factor_yield,
        "cross_axis_ratio": max(a.cross_axis_ratio for a in statics.axes.values()),
    }
    if with_beam_variant:
        beam = design_from_dict(beam_hinge_variant(design_to_dict(design)))
        out["beam_hinge_twist_hz"] = evaluate(beam, with_beam_variant=False)["twist_hz"]
    return out


def residuals(params: np.ndarray) -> np.ndarray:
    try:
        got = evaluate(design_from_dict(design_dict(params)))
    except Exception:
        return np.full(len(TARGETS) + 1, 10.0)
    res = [np.log(got[k] / v) for k, v in TARGETS.items()]
    # Inequality: cross-axis motion at full stroke below the limit (one-sided penalty).
    res.append(max(0.0, np.log(got["cross_axis_ratio"] / CROSS_AXIS_LIMIT)))
    return np.array(res)


def calibrated_sensor_misalignment(design_data: dict) -> float:
    """Smallest y-sensor angle [rad] with |G_yx(0) / G_xx(0)| = CROSS_COUPLING_YX_DB (the x sensor aligned),
    bracketed on 101 angles over +-0.05 rad."""
    return sensor_angle(design_data, "y_", "y:x", CROSS_COUPLING_YX_DB, points=101)


def derive() -> tuple[dict, float, dict]:
    """Fit, round and calibrate: the design data, the y sensor's misalignment [rad] and the report."""
    x0 = np.array([f[1] for f in FREE])
    lo = np.array([f[2] for f in FREE])
    hi = np.array([f[3] for f in FREE])
    fit = least_squares(residuals, x0, bounds=(lo, hi), x_scale=x0, diff_step=1e-3, xtol=1e-10, ftol=1e-10)
    # Round to 1 um (wire-EDM resolution) so the file is readable.
    params = np.round(fit.x / 1e-6) * 1e-6
    data = design_dict(params)
    data["damping"] = calibrated_damping()
    data["piezo"]["hysteresis"] = calibrated_hysteresis()
    # Rounded to 1 urad: the file stays readable and the coupling moves by < 0.01 dB.
    misalignment = round(calibrated_sensor_misalignment(data), 6)
    set_value(data, "use.y_.parameters.sensor_misalignment", misalignment)
    design = design_from_dict(data)
    got = evaluate(design)
    got["cross_coupling_db"] = low_frequency_coupling_db(stage_plant(build_stage(design)))
    report = {
        "free_parameters_m": dict(zip([f[0] for f in FREE], params.tolist())),
        "calibrated": {"damping": data["damping"], "y_sensor_misalignment_rad": misalignment,
                       "piezo_hysteresis": data["piezo"]["hysteresis"]},
        "targets": TARGETS,
        "model": got,
        "twist_drop_hz": got["twist_hz"] - got["beam_hinge_twist_hz"],
    }
    return data, misalignment, report


def written_text(data: dict, misalignment: float, text: str | None = None) -> str:
    """The design file's text with the derived numbers in place (the committed text by default)."""
    text = DESIGN_FILE.read_text() if text is None else text
    values = {name: v for name, v in data["parameters"].items() if not isinstance(v, str)}
    return write_values(text, {"parameters": values, "damping": data["damping"],
                               "piezo.hysteresis": data["piezo"]["hysteresis"]}, misalignment)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", action="store_true", help="write models/yong2009_mixed.toml")
    group.add_argument("--check", action="store_true",
                       help="exit 1 unless models/yong2009_mixed.toml already holds the derived numbers")
    args = parser.parse_args(argv)
    data, misalignment, report = derive()
    print(json.dumps(report, indent=2))
    text = DESIGN_FILE.read_text()
    return write_or_check(DESIGN_FILE, text, written_text(data, misalignment, text), args.write, args.check)


if __name__ == "__main__":
    raise SystemExit(main())
