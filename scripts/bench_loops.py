"""Loop-closing flexures as spring elements vs ghost bodies and welds, measured side by side (issue 15).

    python scripts/bench_loops.py [--design models/yong2009_mixed.toml] [--repeats R] [--nstep N]

Prints one JSON object. The same design is built twice, once per formulation (``simulation.loops``):
"spring" at its chosen timestep and "weld" at its 1 us. Step times are the minimum over `repeats`
interleaved timings of ``mj_step(model, data, nstep=N)`` in CPU time (the least disturbed by concurrent
load); the ratios are taken within this one run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _step_time(model, data, nstep: int) -> float:
    t0 = time.process_time()
    mujoco.mj_step(model, data, nstep=nstep)
    return (time.process_time() - t0) / nstep


def formulation(design, loops: str):
    """The design with its loops closed by `loops`, at that formulation's default timestep."""
    sim = dataclasses.replace(design.simulation, loops=loops, timestep=None)
    return dataclasses.replace(design, simulation=sim)


def bench_loops(design, repeats: int = 7, nstep: int = 4000, n_modes: int = 10, free_vibration: bool = True) -> dict:
    """Step time, simulation rate, modes and free-vibration accuracy of both formulations.

    Returns
    -------
    dict
        ``step_us`` and ``timestep_s`` per formulation, ``step_time_ratio_spring_vs_weld``,
        ``sim_rate_ratio_spring_vs_weld`` (simulated seconds per CPU second, each at its own default
        timestep), ``mode_change_max_rel`` (first `n_modes`, spring vs weld), ``free_vibration_error_max_rel``
        (spring model, first `n_modes`, MuJoCo free vibration vs the matrix modes), ``timestep`` (the
        choice and its limiting criterion), ``dofs``, ``constraint_rows``.
    """
    from stagesim.modes import compute_modes
    from stagesim.simulate import free_vibration_frequency
    from stagesim.stage import build_stage

    stages = {loops: build_stage(formulation(design, loops)) for loops in ("spring", "weld")}
    datas = {k: mujoco.MjData(s.model) for k, s in stages.items()}
    best = {k: np.inf for k in stages}
    for _ in range(repeats):
        for k, s in stages.items():
            mujoco.mj_resetData(s.model, datas[k])
            best[k] = min(best[k], _step_time(s.model, datas[k], nstep))
    h = {k: float(s.model.opt.timestep) for k, s in stages.items()}
    rate = {k: h[k] / best[k] for k in stages}
    modes = {k: compute_modes(s.model, s.linear, n_modes) for k, s in stages.items()}
    f_spring, f_weld = modes["spring"].frequencies_hz(), modes["weld"].frequencies_hz()
    out = {
        "step_us": {k: v * 1e6 for k, v in best.items()},
        "timestep_s": h,
        "simulated_s_per_cpu_s": rate,
        "step_time_ratio_spring_vs_weld": best["spring"] / best["weld"],
        "sim_rate_ratio_spring_vs_weld": rate["spring"] / rate["weld"],
        "mode_change_max_rel": float(np.max(np.abs(f_spring / f_weld - 1.0))),
        "modes_hz_spring": f_spring.tolist(),
        "dofs": {k: int(s.model.nv) for k, s in stages.items()},
        "constraint_rows": {k: int(6 * s.model.neq) for k, s in stages.items()},
        "loop_elements": len(stages["spring"].info.elements),
    }
    choice = stages["spring"].info.timestep
    if choice is not None:
        out["timestep"] = {"timestep_s": choice.timestep, "limit": choice.limit, "top_mode_hz": choice.top_mode_hz,
                           "stability_ratio": choice.stability_ratio, "spectral_radius": choice.spectral_radius,
                           "warping_rel_mode_n": choice.warping_rel, "n_accurate": choice.n_accurate}
    if free_vibration:
        spring = stages["spring"]
        errors = [free_vibration_frequency(spring.model, spring.linear, m) / m.frequency_hz - 1.0
                  for m in modes["spring"].modes]
        out["free_vibration_error_rel"] = errors
        out["free_vibration_error_max_rel"] = float(np.max(np.abs(errors)))
    return out


def rollout_scaling(design, nstep: int = 20000, threads=(1, 2), repeats: int = 3) -> dict:
    """Physics steps per wall second of ``mujoco.rollout`` with 1 and 2 trajectories (threads) at once.

    One model, `k` MjData (rollout runs one thread per MjData); the best of `repeats`. The ratio
    ``scaling[k]`` = rate with k threads / rate with 1 shows how the noise experiment (two excited
    inputs, two threads) uses the cores it is given.
    """
    from mujoco import rollout

    from stagesim.stage import build_stage

    stage = build_stage(design)
    model = stage.model
    full = mujoco.mjtState.mjSTATE_FULLPHYSICS
    x0 = np.empty(mujoco.mj_stateSize(model, full))
    mujoco.mj_getState(model, mujoco.MjData(model), x0, full)
    rates = {}
    for k in threads:
        datas = [mujoco.MjData(model) for _ in range(k)]
        ctrl = np.full((k, nstep, model.nu), 50.0)
        best = 0.0
        for _ in range(repeats):
            t0 = time.perf_counter()
            rollout.rollout(model, datas, np.tile(x0, (k, 1)), ctrl, nstep=nstep)
            best = max(best, k * nstep / (time.perf_counter() - t0))
        rates[k] = best
    return {"steps_per_s": {str(k): r for k, r in rates.items()},
            "scaling": {str(k): r / rates[threads[0]] for k, r in rates.items()}, "nstep": nstep}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default=str(ROOT / "models" / "yong2009_mixed.toml"),
                        help="design with rigid parts (welds need them; default: the first layout)")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--nstep", type=int, default=4000)
    args = parser.parse_args(argv)
    from stagesim.design import load_design

    print(json.dumps(bench_loops(load_design(args.design), args.repeats, args.nstep), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
