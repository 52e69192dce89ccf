"""Cost of the lumped model against the continuum FEA of the same design, measured in one run (issue 13).

    python scripts/bench_fea.py [DESIGN] [--repeats R] [--no-3d] [--rigid-parts FACTOR]

Prints one JSON object:

* ``lumped_s``: the lumped evaluation as a design sweep does it: build (layout, MJCF without visual
  meshes, linear system) + statics + 10 modes, the median over blocks of `repeats` evaluations timed
  before the FEA runs and after each of them, alternating with the ``elastic`` configuration below
  (``timing_blocks`` has each block's medians: the machine's speed drifts within a run;
  ``lumped_min_s`` the fastest: on a shared machine the least disturbed); ``lumped_full_build_s`` the same with
  :func:`stagesim.stage.build_stage` (visual meshes, timestep choice: what ``stagesim build`` does);
* ``fea``: per analysis (plane stress, plane strain, 3-D), one run of profile + mesh + assembly + 10 modes
  + statics at the default mesh of the analysis, with a cold cache (a fresh temporary folder: a real
  solve), its unknowns, wall time and the process's peak memory after it (3-D last: the peak is its);
* ``ratio``: FEA wall time over ``lumped_s`` (the median) for each analysis and for the 2-D reference (plane stress
  and plane strain together, as ``stagesim check`` runs them); the issue's goal is >= 1000 for a 2-D FEA;
* ``check``: the in-plane frequency error of the lumped model against the 2-D reference (and against
  3-D), from these same FEA runs (:func:`stagesim.check.compare`), since the goal is speed *at* a
  frequency error (<= 3 %); ``load_average`` at the end (the machine's other work disturbs both sides);
* ``elastic.first_evaluation_s`` / ``first_evaluation_ratio``: the elastic design evaluated with every
  in-process memo of stagesim emptied first (its condensed parts from the disk cache): what a design
  costs the first time a process sees it, where the repeated evaluations above find their notch formulas,
  outlines and mass properties memoised;
* ``elastic``: the same lumped timings, ratios and check for the design with elastic parts and 3-D
  leaves (``simulation.parts = "elastic"``, ``leaf_model = "timoshenko_3d"``: the reference plate of
  docs/model.md §8), against the same FEA runs (the FEA does not depend on either setting). Its
  condensations are read from the cache (made first if missing: seconds per part); with rigid parts
  the default stage is about 15 % off in plane, so the goal "1000x at <= 3 %" is judged here
  (``goal_met_2d``: against the faster of the two 2-D runs, the smaller ratio).

Imports (MuJoCo, scikit-fem, gmsh) are timed once, apart. On this project's machine the FEA needs
``PYPARDISO_MKL_RT`` pointing at ``libmkl_rt.so`` when Python runs without its site initialisation (as
``./.py`` does); otherwise the 3-D run falls back to SuperLU (slower, more memory).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
N_MODES = 10


#: The in-process memos of stagesim that are plain dicts (module, name), emptied with the functools ones
#: and the stagesim.design.memo.Memo ones (the parser's, the plugin matrix texts, the loop elements): the
#: parsed annotations, the condensed parts read from disk, the matrices formatted lately. (Not the
#: flexure plugin's registry slot: a cost of the process, not of a design.)
DICT_MEMOS = (("stagesim.modes", "_MECHANISMS"), ("stagesim.elastic", "_LOADED"), ("stagesim.elements", "_FORMATTED"))


def clear_memos() -> int:
    """Empty every memo of the stagesim modules loaded (the number emptied): the functools ones, every
    stagesim.design.memo.Memo and :data:`DICT_MEMOS`."""
    from stagesim.design.memo import clear_memos as clear_design_memos

    n = 0
    for name, module in list(sys.modules.items()):
        if name == "stagesim" or name.startswith("stagesim."):
            for value in list(vars(module).values()):
                if callable(getattr(value, "cache_clear", None)) and getattr(value, "__module__", None) == name:
                    value.cache_clear()
                    n += 1
    clear_design_memos()
    for module, attribute in DICT_MEMOS:
        if module in sys.modules:
            getattr(sys.modules[module], attribute).clear()
            n += 1
    return n


def run_times(fn, repeats: int) -> list:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return times


def bench_fea(design_path=None, repeats: int = 7, three_d: bool = True, part_modulus_factor: float = 1.0,
              progress=None) -> dict:
    """The measurements of the module docstring, as a dict."""
    t0 = time.perf_counter()
    import gmsh  # noqa: F401
    import mujoco  # noqa: F401
    import skfem  # noqa: F401

    from stagesim.check import compare
    from stagesim.design import load_design, replace_key
    from stagesim.explore.evaluate import build_stage_fast
    from stagesim.fea.model import FeaSettings
    from stagesim.fea.run import run_fea
    from stagesim.fea.solver import available_solver
    from stagesim.modes import compute_modes
    from stagesim.stage import build_stage
    from stagesim.statics import compute_statics

    import_s = time.perf_counter() - t0
    say = progress or (lambda msg: None)
    path = Path(design_path) if design_path else ROOT / "models" / "yong2009.toml"
    design = load_design(path)
    elastic_design = replace_key(replace_key(design, "simulation.parts", "elastic"), "leaf_model", "timoshenko_3d")

    def lumped(build, d=design):
        stage = build(d)
        statics = compute_statics(stage)
        modes = compute_modes(stage.model, stage.linear, N_MODES)
        return stage, modes, statics

    lumped(build_stage_fast)  # warm-up (first MuJoCo compile, plugin load)
    lumped_full_s = statistics.median(run_times(lambda: lumped(build_stage), max(3, repeats // 2)))
    stage, modes, statics = lumped(build_stage)
    say("lumped, elastic parts: condensations (cached after the first run)")
    elastic = lumped(build_stage_fast, elastic_design)
    # The machine's speed drifts within a run (one run timed the same configuration at 28 and 45 ms a
    # minute apart): the lumped timings come in blocks, one before the FEA runs and one after each, the
    # two configurations alternating within a block, and their medians are taken over all blocks.
    times, elastic_times, first_times, blocks = [], [], [], []

    def first_evaluation() -> float:
        # The elastic design as if this process had never seen it: every in-process memo emptied (the
        # condensed parts still come from the disk cache). A repeated evaluation of one design finds its
        # notch formulas, outlines, mass properties ... memoised; a sweep's variant finds most of them.
        clear_memos()
        return run_times(lambda: lumped(build_stage_fast, elastic_design), 1)[0]

    def timing_block(label: str) -> None:
        say(f"lumped: {repeats} repeats of each configuration ({label})")
        a, b, c = [], [], []
        for _ in range(repeats):
            a += run_times(lambda: lumped(build_stage_fast), 1)
            b += run_times(lambda: lumped(build_stage_fast, elastic_design), 1)
            c.append(first_evaluation())
        times.extend(a)
        elastic_times.extend(b)
        first_times.extend(c)
        blocks.append({"when": label, "lumped_s": statistics.median(a), "elastic_s": statistics.median(b),
                       "elastic_first_s": statistics.median(c)})

    timing_block("before the FEA")
    analyses = ("plane_stress", "plane_strain") + (("3d",) if three_d else ())
    fea, results = {}, {}
    for a in analyses:
        settings = FeaSettings(analysis=a, n_modes=N_MODES, part_modulus_factor=part_modulus_factor)
        with tempfile.TemporaryDirectory(prefix="stagesim-bench-fea-") as cold:
            say(f"{a}: FEA, cold cache")
            t = time.perf_counter()
            r = run_fea(stage.layout, settings, ("modes", "statics"), cache_dir=cold,
                        progress=lambda step, detail, a=a: say(f"{a} {step}: {detail}"))
            wall = time.perf_counter() - t
        assert not r.cached
        ms = settings.mesh_settings
        results[a] = r
        fea[a] = {"wall_s": wall, "solve_s": r.wall_s, "n_dofs": r.n_dofs, "n_elements": r.n_elements,
                  "peak_memory_mb": r.peak_memory_mb, "solver": available_solver(settings.solver, settings.dim),
                  "mesh": {"elements_across": ms.elements_across, "part_size_m": ms.part_size,
                           "grading": ms.grading, "layers": ms.layers if settings.dim == 3 else None},
                  "first_hz": float(r.modes.frequencies_hz()[0])}
        timing_block(f"after {a}")
    lumped_s, lumped_min_s = statistics.median(times), min(times)
    elastic_s = statistics.median(elastic_times)
    first_s = statistics.median(first_times)

    def ratios(seconds: float) -> dict:
        out = {a: fea[a]["wall_s"] / seconds for a in analyses}
        out["2d_reference"] = (fea["plane_stress"]["wall_s"] + fea["plane_strain"]["wall_s"]) / seconds
        return out

    def checks(lumped_result) -> dict:
        out = {}
        for ref in ("2d",) + (("3d",) if three_d else ()):
            c = compare(*lumped_result, results, ref)
            out[ref] = {"max_in_plane_error_rel": c.max_in_plane_error_rel,
                        "max_out_of_plane_error_rel": c.max_out_of_plane_error_rel,
                        "first_two_mac": [r.mac for r in c.modes[:2]]}
        return out

    ratio, check = ratios(lumped_s), checks((stage, modes, statics))
    elastic_ratio, elastic_check = ratios(elastic_s), checks(elastic)
    return {
        "design": str(path), "part_modulus_factor": part_modulus_factor,
        "lumped_parts": getattr(design.simulation, "parts", "rigid"), "n_modes": N_MODES,
        "import_s": import_s, "lumped_s": lumped_s, "lumped_min_s": lumped_min_s,
        "lumped_full_build_s": lumped_full_s, "repeats": repeats, "timing_blocks": blocks,
        "load_average": os.getloadavg(),
        "fea": fea, "ratio": ratio, "check": check,
        "elastic": {"lumped_s": elastic_s, "lumped_min_s": min(elastic_times), "ratio": elastic_ratio,
                    "check": elastic_check, "first_evaluation_s": first_s,
                    "first_evaluation_ratio": ratios(first_s)},
        "goal_ratio_2d": 1000.0, "goal_error_2d": 0.03,
        # Against one 2-D run, the faster of the two (the smaller ratio): the strict reading of the goal.
        "goal_met_2d": bool(min(elastic_ratio["plane_stress"], elastic_ratio["plane_strain"]) >= 1000.0
                            and elastic_check["2d"]["max_in_plane_error_rel"] <= 0.03),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("design", nargs="?", default=None, help="design TOML (default: models/yong2009.toml)")
    parser.add_argument("--repeats", type=int, default=7, help="repeats of the lumped evaluation (median)")
    parser.add_argument("--no-3d", action="store_true", help="skip the 3-D FEA (minutes, several GB)")
    parser.add_argument("--rigid-parts", type=float, default=1.0, metavar="FACTOR",
                        help="Young's modulus factor of the FEA's parts (default 1)")
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args(argv)
    say = None if args.quiet else (lambda msg: print(f"bench_fea: {msg}", file=sys.stderr, flush=True))
    print(json.dumps(bench_fea(args.design, args.repeats, not args.no_3d, args.rigid_parts, say), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
