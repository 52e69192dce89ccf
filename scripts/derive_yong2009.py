"""Derive the dimensions of the bundled default stage, models/yong2009.toml.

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
is a consequence, not a fit. Run:  python scripts/derive_yong2009.py [--write | --check]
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
from scipy.optimize import brentq, least_squares

from stagesim.design import design_from_dict, design_to_dict
from stagesim.design.write import set_value
from stagesim.modes import compute_modes, in_plane_stage_mode, twist_mode
from stagesim.stage import build_stage
from stagesim.statics import compute_statics
from stagesim.sweep import low_frequency_coupling_db, stage_plant

from calibrate_hysteresis import calibrate as calibrated_hysteresis  # scripts/, beside this file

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
DESIGN_FILE = ROOT / "models" / "yong2009.toml"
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
#: The lever hinges of the template (Fig. 4 compares them as notches and as leaves).
LEVER_HINGES = ("pivot", "input_hinge", "output_hinge")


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


def beam_hinge_variant(design_data: dict) -> dict:
    """The same design with every lever hinge a leaf of l = 2R, same t (Fig. 4 comparison).

    A leaf is t wide across, not t + 2R: the lever ends ``overhang`` beyond it (parameter hinge_width).
    """
    d = copy.deepcopy(design_data)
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


def calibrated_sensor_misalignment(design_data: dict) -> float:
    """Smallest y-sensor angle [rad] with |G_yx(0) / G_xx(0)| = CROSS_COUPLING_YX_DB."""
    def excess(angle: float) -> float:
        d = copy.deepcopy(design_data)
        set_value(d, "use.y_.parameters.sensor_misalignment", float(angle))
        return low_frequency_coupling_db(stage_plant(build_stage(design_from_dict(d))))["y:x"] - CROSS_COUPLING_YX_DB

    grid = np.linspace(-0.05, 0.05, 101)
    values = np.array([excess(a) for a in grid])
    roots = [brentq(excess, grid[k], grid[k + 1], xtol=1e-9) for k in range(len(grid) - 1)
             if np.sign(values[k]) != np.sign(values[k + 1])]
    if not roots:
        raise RuntimeError("no sensor angle within +-0.05 rad gives the measured cross-coupling")
    return float(min(roots, key=abs))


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
    group.add_argument("--write", action="store_true", help="write models/yong2009.toml")
    group.add_argument("--check", action="store_true",
                       help="exit 1 unless models/yong2009.toml already holds the derived numbers")
    args = parser.parse_args(argv)
    data, misalignment, report = derive()
    print(json.dumps(report, indent=2))
    text = DESIGN_FILE.read_text()
    new = written_text(data, misalignment, text)
    if args.write:
        DESIGN_FILE.write_text(new)
        print(f"wrote {DESIGN_FILE}", file=sys.stderr)
    elif args.check and new != text:
        changed = [f"  file: {a.strip()}\n  derived: {b.strip()}" for a, b in zip(text.splitlines(), new.splitlines())
                   if a != b]
        print(f"{DESIGN_FILE} differs from the derivation in {len(changed)} lines:\n" + "\n".join(changed),
              file=sys.stderr)
        return 1
    return 0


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
    text = "\n".join(out) + "\n"
    # The y use's line only (the template's default line reads the same): the first such line after
    # `prefix = "y_"`, within that [[use]] table.
    return re.sub(r'(prefix = "y_"\n(?:(?!\[).*\n)*?parameters = \{ sensor_misalignment = )[-+0-9.eE]+( \})',
                  rf"\g<1>{misalignment!r}\g<2>", text, count=1)


if __name__ == "__main__":
    raise SystemExit(main())
