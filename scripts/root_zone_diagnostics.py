"""Static diagnostics of the notches' root term (issue 13; docs/model.md section 8), printed as JSON.

    python scripts/root_zone_diagnostics.py [--json FILE]

Two static comparisons of the lumped model with elastic parts (rigid notch faces, root compliance in
series, :mod:`stagesim.flexures.root`) against the 3-D FEA of the same plate (default mesh, PARDISO
when available):

* ``block_specimen``: ``tests/data/notch_block.toml``. A load at the block's centre (0.02, 0, 0) m:
  in the FEA spread over the block's nodes by the least-squares rigid fit and read back as the block's
  rigid motion (:func:`stagesim.fea.compliance.part_compliance`); in the lumped model on the block's body,
  the pad on its stack's slide with the stack's axial stiffness. Ratio lumped / FEA of the diagonal of
  the 6x6 compliance, with and without the root term.
* ``chain``: :func:`stagesim.fea.specimens.notch_chain_specimen` at the lever notch's size (t = 1.39 mm,
  R = 3 mm, b = 12.8 mm, Al 7075-T6): the rigid tip's compliance about notch B's centre (also a slow test,
  ``tests/test_flexure_root.py``, at the finer mesh of ``scripts/notch_3d_study.py``).

A few seconds of FEA each (34 k and 60 k unknowns). All quantities SI; ratios [-] in the order
x, y, z, rx, ry, rz of the notch frame (world axes here).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import stagesim.condensed as condensed  # noqa: E402
from stagesim.design import load_design  # noqa: E402
from stagesim.design.write import replace_key  # noqa: E402
from stagesim.elastic import elastic_parts  # noqa: E402
from stagesim.fea.compliance import part_compliance  # noqa: E402
from stagesim.fea.model import FeaSettings  # noqa: E402
from stagesim.fea.profile import plate_profile  # noqa: E402
from stagesim.fea.run import fea_system  # noqa: E402
from stagesim.fea.specimens import CHAIN_BLOCK, TIP, notch_chain_specimen  # noqa: E402
from stagesim.flexures.root import transport  # noqa: E402
from stagesim.stage import build_stage  # noqa: E402

SPECIMEN = ROOT / "tests" / "data" / "notch_block.toml"
BLOCK_CENTRE = (0.02, 0.0, 0.0)
SETTINGS = FeaSettings(analysis="3d", n_modes=1)


def _without_root(fn):
    """`fn()` with the root term switched off (the model before it: the same faces, no series term)."""
    original = condensed.root_ends
    condensed.root_ends = lambda flex, elastic: (False, False)
    try:
        return fn()
    finally:
        condensed.root_ends = original


def block_compliances(design, point, settings: FeaSettings = SETTINGS):
    """The block's 6x6 compliance at `point` with the pad on its stack's slide: lumped with the root term,
    lumped without it, and the 3-D FEA's (least-squares rigid fit over the block's nodes), and the FEA's
    unknowns. `design`: a block specimen (parts ``block`` and ``pad``, one stack)."""
    stage = build_stage(design)
    layout, ms = stage.layout, stage.info.stiffness
    ib, ip = ms.bodies.index("block"), ms.bodies.index("pad")
    stack = layout.stacks[0]
    axis = int(np.argmax(np.abs(stack.direction)))
    point = np.asarray(point, dtype=float)

    def compliance(K):
        keep = list(range(6 * ib, 6 * ib + 6)) + [6 * ip + axis]
        Kr = K[np.ix_(keep, keep)].copy()
        Kr[6, 6] += stack.stiffness
        P = transport(point - ms.origins[ib])
        return P @ np.linalg.inv(Kr)[:6, :6] @ P.T

    origins = dict(zip(ms.bodies, ms.origins))
    parts = elastic_parts(layout)
    C_root = compliance(ms.K)
    C_none = _without_root(lambda: compliance(condensed.mechanism_stiffness(layout, parts, origins).K))
    system = fea_system(plate_profile(layout), settings)
    return C_root, C_none, part_compliance(system, "block", point), int(system.n_dofs)


def block_specimen() -> dict:
    # The model the root term was measured in: the Guyan tie (no interior compliance, which answers
    # mass-proportional loads, while this FEA load is spread evenly over the nodes) and the plain closed forms.
    design = replace_key(replace_key(load_design(SPECIMEN), "simulation.part_inertia", "guyan"), "notch_model", "closed")
    C_root, C_none, C_fe, n_dofs = block_compliances(design, BLOCK_CENTRE)
    return {"n_dofs": n_dofs, "point_m": list(BLOCK_CENTRE),
            "ratio_lumped_over_fea": (np.diag(C_root) / np.diag(C_fe)).tolist(),
            "ratio_without_root_over_fea": (np.diag(C_none) / np.diag(C_fe)).tolist()}


def chain(E: float = 71.7e9, nu: float = 0.33, b: float = 12.8e-3, R: float = 3e-3, t: float = 1.39e-3,
          mesh=None) -> dict:
    """The chain's tip compliance, lumped / FEA; `mesh` (MeshSettings) replaces the default 3-D mesh."""
    layout, point = notch_chain_specimen(E, nu, b, R, t)
    parts = elastic_parts(layout)
    origins = {CHAIN_BLOCK: np.array([3.5 * R, 0.0, 0.0]), TIP: np.asarray(point)}

    def tip():
        ms = condensed.mechanism_stiffness(layout, parts, origins)
        i = ms.bodies.index(TIP)
        return np.linalg.inv(ms.K)[6 * i:6 * i + 6, 6 * i:6 * i + 6]

    C_root = tip()
    C_none = _without_root(tip)
    settings = SETTINGS if mesh is None else FeaSettings(analysis="3d", n_modes=1, mesh=mesh)
    system = fea_system(plate_profile(layout), settings)
    C_fe = part_compliance(system, TIP, point)
    return {"n_dofs": int(system.n_dofs), "point_m": list(point),
            "ratio_lumped_over_fea": (np.diag(C_root) / np.diag(C_fe)).tolist(),
            "ratio_without_root_over_fea": (np.diag(C_none) / np.diag(C_fe)).tolist()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None, help="also write the result to this file")
    args = parser.parse_args(argv)
    out = {"dofs": ["x", "y", "z", "rx", "ry", "rz"], "block_specimen": block_specimen(), "chain": chain()}
    text = json.dumps(out)
    if args.json:
        Path(args.json).write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
