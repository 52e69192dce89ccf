"""Benchmarks of stagesim, printed as one JSON object (medians over repeats, measured in one run).

    python scripts/benchmark.py [--repeats N] [--commands] [--reproduce] [--baseline DIR] [--fea [--fea-3d]]
                                [--congruence]

Ratios compare variants measured in this same run: the spring elements against the weld formulation
(issue 15) come from scripts/bench_loops.py; ``--commands`` adds whole-command wall times of both
formulations (scripts/bench_commands.py), ``--reproduce`` includes ``stagesim reproduce`` (minutes).
``--baseline DIR`` (a checkout of earlier code, its plugins built) times the design sweep of that code
in the same run (``design_sweep.ratio_vs_baseline_serial``; issue 12). ``--fea``
adds the lumped evaluation against the 2-D continuum FEA of the same design (scripts/bench_fea.py;
``--fea-3d`` also the 3-D FEA: minutes, several GB; issue 13). ``--congruence`` adds the cold condensation
of the design's elastic parts with the congruent copies moved and with every part condensed
(scripts/bench_congruence.py, about a minute).

The formulation comparisons (spring elements vs welds: loops, commands) and the design-sweep rate run on
``--rigid-design`` (default the first layout, models/yong2009_mixed.toml): welds need rigid parts, and a
sweep of the reference stage's elastic parts condenses them again for every variant (seconds each). The
rest (build, step, sweeps, plugin, scan, recording, FEA) runs on ``--design``, the reference stage.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import mujoco

import stagesim
from stagesim.design import load_design
from stagesim.modes import compute_modes
from stagesim.stage import build_stage
from stagesim.statics import compute_statics
from stagesim.experiment import NoiseExperiment
from stagesim.sweep import model_sweep, noise_sweep, stage_plant

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_commands import bench_commands  # noqa: E402  (scripts/ is not a package)
from bench_design import bench_design, median_time  # noqa: E402
from bench_congruence import bench_congruence  # noqa: E402
from bench_fea import bench_fea  # noqa: E402
from bench_loops import bench_loops, rollout_scaling  # noqa: E402
from bench_plugin import bench_plugin  # noqa: E402
from bench_recording import bench_recording  # noqa: E402
from bench_scan import bench_scan  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--design", default=str(ROOT / "models" / "yong2009.toml"))
    parser.add_argument("--rigid-design", default=str(ROOT / "models" / "yong2009_mixed.toml"),
                        help="stage with rigid parts for spring vs weld and the design-sweep rate")
    parser.add_argument("--commands", action="store_true", help="time whole commands, spring vs weld")
    parser.add_argument("--reproduce", action="store_true", help="with --commands: include stagesim reproduce")
    parser.add_argument("--baseline", default=None, metavar="DIR",
                        help="checkout of earlier code: its design-sweep rate, measured in this run")
    parser.add_argument("--baseline-key", default="lever.pivot.thickness",
                        help="the pivot-thickness sweep key in the baseline's design format")
    parser.add_argument("--fea", action="store_true", help="lumped evaluation vs 2-D FEA (scripts/bench_fea.py)")
    parser.add_argument("--fea-3d", action="store_true", help="with --fea: also the 3-D FEA (minutes, GBs)")
    parser.add_argument("--congruence", action="store_true",
                        help="cold condensation with and without the congruent copies (scripts/bench_congruence.py)")
    args = parser.parse_args(argv)
    path = Path(args.design)
    design = load_design(path)
    stage = build_stage(design)

    build_s = median_time(lambda: build_stage(load_design(path)), args.repeats)

    def statics_and_modes():
        compute_statics(stage)
        compute_modes(stage.model, stage.linear, 10)

    analysis_s = median_time(statics_and_modes, args.repeats)
    data = mujoco.MjData(stage.model)
    nstep = 2000
    step_s = median_time(lambda: mujoco.mj_step(stage.model, data, nstep=nstep), max(3, args.repeats // 3)) / nstep
    # Model-method N x N sweep at 1000 points, after the model is built (plant assembly included, as the
    # CLI does it, and without it).
    plant = stage_plant(stage)
    sweep_s = median_time(lambda: model_sweep(stage_plant(stage), 10.0, 10e3, 1000), args.repeats)
    sweep_only_s = median_time(lambda: model_sweep(plant, 10.0, 10e3, 1000), args.repeats)
    # Noise method: a short run (one Welch segment at 50 Hz resolution, every input in parallel).
    cfg = NoiseExperiment(resolution_hz=50.0, averages=1, warmup_s=0.0)
    t0 = time.perf_counter()
    noise = noise_sweep(stage, cfg)
    noise_wall_s = time.perf_counter() - t0

    rigid_path = Path(args.rigid_design)
    rigid = load_design(rigid_path)
    loops = bench_loops(rigid, repeats=max(5, args.repeats // 2))
    threads = rollout_scaling(rigid)
    plugin = bench_plugin(stage, nstep=2000, repeats=max(3, args.repeats // 3))
    designs = bench_design(str(rigid_path), variants=100, workers=(1, 2), repeats=2, baseline=args.baseline,
                           baseline_key=args.baseline_key)
    commands = bench_commands(rigid_path, reproduce=args.reproduce) if args.commands else None
    scan = bench_scan(duration_s=0.1, design=path)
    recording = bench_recording(stage, duration_s=0.1, repeats=2, design_path=path)
    fea = bench_fea(str(path), three_d=args.fea_3d) if args.fea else None
    congruence = bench_congruence(str(path)) if args.congruence else None

    print(json.dumps({
        "stagesim_version": stagesim.__version__,
        "mujoco_version": mujoco.__version__,
        "python": platform.python_version(),
        "machine": platform.machine(),
        "repeats": args.repeats,
        "design": str(path),
        "rigid_design": str(rigid_path),
        "build_from_toml_s": build_s,
        "statics_plus_10_modes_s": analysis_s,
        "designs_per_second_build_statics_modes": 1.0 / (build_s + analysis_s),
        "physics_step_us": step_s * 1e6,
        "simulated_s_per_wall_s": stage.model.opt.timestep / step_s,
        "dofs": stage.model.nv,
        "sweep_model_1000_points_s": sweep_s,
        "sweep_model_1000_points_prebuilt_plant_s": sweep_only_s,
        "sweep_noise_simulated_s": len(stage.axes) * noise.simulated_s,
        "sweep_noise_wall_s": noise_wall_s,
        "sweep_noise_simulated_s_per_wall_s": len(stage.axes) * noise.simulated_s / noise_wall_s,
        "step_time_ratio_spring_vs_weld": loops["step_time_ratio_spring_vs_weld"],
        "sim_rate_ratio_spring_vs_weld": loops["sim_rate_ratio_spring_vs_weld"],
        "mode_change_max_rel": loops["mode_change_max_rel"],
        "free_vibration_error_max_rel": loops["free_vibration_error_max_rel"],
        "designs_per_s_serial": designs["designs_per_s"]["1"],
        "loops": loops,
        "rollout_threads": threads,
        "irc_plugin": plugin,
        "design_sweep": designs,
        "scan_100ms": scan,
        "recording_100ms_scan": recording,
        "commands": commands,
        "fea": fea,
        "congruence": congruence,
    }))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
