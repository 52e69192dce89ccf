"""Throughput of design sweeps (issue 7): statics + modes + low-frequency coupling per variant.

    python scripts/bench_design.py [--variants N] [--workers 1,2] [--repeats R]
                                   [--baseline DIR [--baseline-key KEY]]

Prints one JSON object. A sweep of the lever pivot thickness (both axes) of the first layout
(models/yong2009_mixed.toml, rigid parts; the default stage before issue 14) is timed
serially (this process) and on warm pools of local worker processes (start-up timed separately); the
rate is the best of `repeats` runs, which on a shared machine is the least disturbed one.

With ``--baseline DIR`` (a checkout of earlier stagesim code, e.g. ``git worktree add /tmp/base
<commit>``, with its plugins built) the same serial sweep also runs on that code, in a subprocess with
the same interpreter and packages,
alternating with this code's runs, and the ratio of the rates is reported (the key of the pivot
thickness in that code's design format: ``--baseline-key``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The lever pivots of both axes in the default stage's design file (one template flexure).
PIVOT_KEY = "templates.axis.flexures.pivot.thickness"
#: What the baseline subprocess runs: a serial sweep, its rate printed as JSON.
_BASELINE = """
import json, sys, time
sys.path[:0] = [sys.argv[1], sys.argv[4]]  # run with -S: no editable-install finder for this tree
# The compiled plugins are installed in site-packages, not in the baseline's source tree: without them
# the spring-element models do not compile, and a sweep of failed rows is no measurement.
import stagesim.plugins
stagesim.plugins.__path__.append(sys.argv[4] + "/stagesim/plugins")
from stagesim.design import load_design
from stagesim.explore.keys import parse_vary
try:
    from stagesim.explore.design_sweep import run_sweep
except ImportError:  # code before the module renames of issue 12
    from stagesim.explore.sweep import run_sweep
import os
_design = sys.argv[1] + "/models/yong2009_mixed.toml"
design = load_design(_design if os.path.exists(_design) else sys.argv[1] + "/models/yong2009.toml")
variables = [parse_vary(sys.argv[2] + "=0.8e-3:2.0e-3:" + sys.argv[3], design)]
run_sweep(design, [parse_vary(sys.argv[2] + "=0.8e-3:2.0e-3:3", design)])  # warm-up
t0 = time.perf_counter()
result = run_sweep(design, variables)
rate = len(result.rows) / (time.perf_counter() - t0)
print(json.dumps({"rate": rate, "not_ok": [r["error"] for r in result.rows if r["status"] != "ok"][:3]}))
"""


def baseline_rate(folder: str, key: str, variants: int) -> float:
    """Serial designs per second of the sweep on the code in `folder` (a subprocess)."""
    import subprocess

    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    if "PYPARDISO_MKL_RT" not in env:
        # Under -S the subprocess's sys.prefix is the base interpreter's, where pypardiso finds no MKL:
        # a baseline that condenses or runs a 3-D FEA would fall back to SuperLU and time another solver.
        found = sorted(Path(sys.prefix).glob("lib/libmkl_rt.so*"))
        if found:
            env["PYPARDISO_MKL_RT"] = str(found[0])
    import sysconfig

    out = subprocess.run([sys.executable, "-S", "-c", _BASELINE, str(Path(folder).resolve()), key, str(variants),
                          sysconfig.get_paths()["purelib"]],
                         capture_output=True, text=True, env=env, check=True, cwd=folder)
    answer = json.loads(out.stdout.strip().splitlines()[-1])
    if answer["not_ok"]:
        raise RuntimeError(f"the baseline's variants failed, so its rate measures nothing: {answer['not_ok'][0]}")
    return float(answer["rate"])


def _all_ok(rows: list, what: str) -> None:
    """A rate of failed evaluations measures nothing: every row must have status ok."""
    bad = [r for r in rows if r["status"] != "ok"]
    if bad:
        raise RuntimeError(f"{what}: {len(bad)} of {len(rows)} variants not ok, e.g. {bad[0]['error']}")


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_design(design_path: str | os.PathLike | None = None, variants: int = 200, workers=(1, 2),
                 repeats: int = 3, baseline: str | None = None, baseline_key: str = "lever.pivot.thickness") -> dict:
    """Designs per second of a sweep, serial and with each worker count in `workers`.

    Returns
    -------
    dict
        ``build_stage_s`` (with visual meshes, as ``stagesim build``), ``build_stage_fast_s`` (without, as
        sweeps build), ``evaluate_s`` (one variant: build + statics + 10 modes + coupling),
        ``designs_per_s`` {workers: rate}, ``scaling`` {workers: rate / serial rate},
        ``pool_startup_s`` {workers: s}, and the machine.
    """
    from stagesim.design import load_design
    from stagesim.explore.evaluate import build_stage_fast, evaluate_values
    from stagesim.explore.executor import ProcessExecutor, SerialExecutor, available_cores
    from stagesim.explore.keys import parse_vary
    from stagesim.explore.design_sweep import run_sweep
    from stagesim.stage import build_stage

    # The first layout (rigid parts): a variant of the reference stage re-condenses its elastic parts.
    path = Path(design_path) if design_path else ROOT / "models" / "yong2009_mixed.toml"
    design = load_design(path)
    variables = [parse_vary(f"{PIVOT_KEY}=0.8e-3:2.0e-3:{variants}", design)]
    build_s = median_time(lambda: build_stage(design), 9)
    fast_s = median_time(lambda: build_stage_fast(design), 15)
    eval_s = median_time(lambda: evaluate_values(design, {PIVOT_KEY: 1.2e-3}), 15)

    rates, startup, reference = {}, {}, None
    for w in workers:
        t0 = time.perf_counter()
        executor = SerialExecutor(design) if w == 1 else ProcessExecutor(design, workers=w)
        startup[w] = time.perf_counter() - t0
        best = 0.0
        with executor:
            for _ in range(repeats):
                t0 = time.perf_counter()
                result = run_sweep(design, variables, executor=executor)
                rate = len(result.rows) / (time.perf_counter() - t0)
                best = max(best, rate)
                _all_ok(result.rows, f"{w} workers")
                if reference is None:
                    reference = result.rows
                elif result.rows != reference:
                    raise RuntimeError(f"{w} workers gave another table than the first run")
        rates[w] = best
    serial = rates.get(1)
    # The same sweep on the weld formulation (loops closed by ghost bodies and welds, issue 15), serially
    # in this run: its rate, and how far its table is from the spring elements' (the same linear model).
    import dataclasses

    weld = dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, loops="weld"))
    weld_rate, weld_rows = 0.0, None
    with SerialExecutor(weld) as executor:
        for _ in range(repeats):
            t0 = time.perf_counter()
            weld_result = run_sweep(weld, variables, executor=executor)
            weld_rate = max(weld_rate, len(weld_result.rows) / (time.perf_counter() - t0))
            weld_rows = weld_result.rows
            _all_ok(weld_rows, "weld formulation")
    worst = 0.0
    for a, b in zip(reference, weld_rows):
        for key, va in a.items():
            vb = b.get(key)
            if isinstance(va, float) and isinstance(vb, float) and key != "elapsed_s" and va != 0.0:
                worst = max(worst, abs(vb / va - 1.0))
    compared = {}
    if baseline:
        # Alternate: a baseline run, then this code's serial sweep again, `repeats` times; best of each.
        base, mine = 0.0, 0.0
        with SerialExecutor(design) as executor:
            for _ in range(repeats):
                base = max(base, baseline_rate(baseline, baseline_key, variants))
                t0 = time.perf_counter()
                mine_result = run_sweep(design, variables, executor=executor)
                mine = max(mine, variants / (time.perf_counter() - t0))
                _all_ok(mine_result.rows, "alternating serial runs")
        compared = {"baseline": str(baseline), "designs_per_s_baseline_serial": base,
                    "designs_per_s_serial_alternating": mine, "ratio_vs_baseline_serial": mine / base}
    return {
        "design": str(path),
        "variants": variants,
        "repeats": repeats,
        "cores": available_cores(),
        "build_stage_s": build_s,
        "build_stage_fast_s": fast_s,
        "evaluate_s": eval_s,
        "designs_per_s": {str(w): r for w, r in rates.items()},
        "designs_per_s_per_core_serial": serial,
        "scaling": {str(w): r / serial for w, r in rates.items()} if serial else {},
        "pool_startup_s": {str(w): s for w, s in startup.items()},
        "tables_identical": True,
        "designs_per_s_weld_serial": weld_rate,
        "speedup_spring_vs_weld_serial": serial / weld_rate if serial else None,
        "table_max_rel_difference_vs_weld": worst,
        **compared,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default=None)
    parser.add_argument("--variants", type=int, default=200)
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts (1 = serial)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--baseline", default=None, help="checkout of earlier code to compare with")
    parser.add_argument("--baseline-key", default="lever.pivot.thickness",
                        help="the pivot-thickness sweep key in the baseline's design format")
    args = parser.parse_args(argv)
    workers = tuple(int(w) for w in args.workers.split(","))
    print(json.dumps(bench_design(args.design, args.variants, workers, args.repeats, args.baseline,
                                  args.baseline_key)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
