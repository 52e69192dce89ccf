"""``stagesim check``: the lumped model and the FEA of the same plate side by side (argument parsing, output).

The work is done by :mod:`stagesim.check`; the guide is ``docs/fea.md`` ("stagesim check"). Hook into the
main parser with :func:`register` (``sub`` the CLI's subparsers). The handler returns 0; bad input
raises :class:`~stagesim.exceptions.InputError` naming the option (the CLI prints one line, exit code 2);
a failed FEA raises :class:`~stagesim.exceptions.FEAError` (exit 1).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from stagesim.cli_fea import add_fea_options, mesh_overrides
from stagesim.cli_record import add_recording_args, recording_context_of, recording_session

__all__ = ["register", "add_check_parser", "cmd_check", "PLOT_SUFFIXES"]

#: Figure formats of ``--plot``.
PLOT_SUFFIXES = (".png", ".svg", ".pdf")
#: As :data:`stagesim.check.REFERENCES` and :data:`stagesim.check.BAND_HZ` (not imported here: building
#: the parser must not load MuJoCo and the FEA).
REFERENCES = ("2d", "3d")
BAND_HZ = 10.0e3


def register(sub) -> None:
    """Add ``check`` to the subparsers `sub`."""
    add_check_parser(sub)


def add_check_parser(sub) -> None:
    """Add ``check [DESIGN]`` to the subparsers `sub`."""
    p = sub.add_parser("check", help="the lumped model against a continuum FEA of the same plate (docs/fea.md)")
    p.add_argument("design", nargs="?", default=None, help="design TOML (default: models/yong2009.toml)")
    p.add_argument("--reference", choices=REFERENCES, default="2d",
                   help="FEA reference: 2d = mean of plane stress and plane strain (both run, shown as bounds; "
                        "in-plane modes only), 3d = the extruded plate (also out-of-plane modes; minutes and "
                        "several GB, docs/fea.md) (default 2d)")
    p.add_argument("--bounds", action="store_true", help="with --reference 3d, also run and show the 2-D bounds")
    p.add_argument("--parts", choices=("design", "elastic", "rigid"), default="design",
                   help="parts of the lumped model: as the design file says (simulation.parts, default), or all "
                        "elastic or rigid, to see what the option does (docs/model.md)")
    p.add_argument("-n", "--n", dest="n", type=int, default=12,
                   help="modes of the lumped model and of each FEA (default 12)")
    p.add_argument("--band-hz", type=float, default=BAND_HZ, metavar="HZ",
                   help=f"modes up to this lumped frequency count in the summary errors [Hz] (default {BAND_HZ:g})")
    add_fea_options(p, prefix="FEA: ")
    p.add_argument("--json", action="store_true", help="print one JSON object (no progress)")
    p.add_argument("--plot", default=None, metavar="FILE",
                   help="write the figure (frequencies lumped vs FEA with the bounds, errors): .png, .svg, .pdf")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress on stderr")
    add_recording_args(p)
    p.set_defaults(func=cmd_check)


def _check_args(args) -> dict:
    """InputError naming the option for bad values; returns the mesh overrides."""
    from stagesim.exceptions import InputError

    if args.n < 1:
        raise InputError("-n", f"number of modes must be >= 1, got {args.n}")
    if not (args.band_hz > 0.0 and math.isfinite(args.band_hz)):
        raise InputError("--band-hz", f"must be > 0 Hz, got {args.band_hz!r} Hz")
    if not (args.rigid_parts > 0.0 and math.isfinite(args.rigid_parts)):
        raise InputError("--rigid-parts", f"must be > 0, got {args.rigid_parts!r} (dimensionless)")
    if args.elements_across is not None and args.elements_across < 1:
        raise InputError("--elements-across", f"must be >= 1, got {args.elements_across}")
    if args.layers is not None and args.layers < 1:
        raise InputError("--layers", f"must be >= 1, got {args.layers}")
    if args.part_size is not None and not (args.part_size > 0.0 and math.isfinite(args.part_size)):
        raise InputError("--part-size", f"must be > 0 m, got {args.part_size!r} m")
    if args.plot is not None and Path(args.plot).suffix.lower() not in PLOT_SUFFIXES:
        raise InputError("--plot", f"unknown figure format {Path(args.plot).suffix or '(none)'!r} of "
                                   f"{args.plot!r} (choose from {', '.join(PLOT_SUFFIXES)})")
    return mesh_overrides(args)


def _stage(args):
    from stagesim.cli import default_design_path
    from stagesim.exceptions import DesignError, InputError
    from stagesim.stage import load_stage

    path = Path(args.design) if args.design else default_design_path()
    if path.suffix.lower() == ".xml":
        raise DesignError("design", f"the check needs a TOML design file (the FEA is made from its layout), "
                                    f"got MJCF {str(path)!r}")
    if args.parts == "design":
        stage = load_stage(path)
    else:
        from stagesim.design import load_design, with_part_model
        from stagesim.stage import build_stage

        stage = build_stage(with_part_model(load_design(path), args.parts))
    ndof = stage.linear.reduced_mass.shape[0]
    if args.n > ndof:
        raise InputError("-n", f"{args.n} modes requested; the model has {ndof} independent DOF (1 .. {ndof})")
    return path, stage


def _progress(args):
    if args.json or args.quiet:
        return None

    def say(step, detail):
        print(f"stagesim check: {step}: {detail}", file=sys.stderr, flush=True)

    return say


def _pct(v) -> str:
    return "-" if v is None else f"{100.0 * v:+.1f} %"


def _hz(v) -> str:
    return "-" if v is None else f"{v:.1f}"


def _deg(v) -> str:
    return "-" if v is None else f"{v:.1f}"


_SHORT = {"plane_stress": "plane stress", "plane_strain": "plane strain", "3d": "3-D"}


def print_table(result, design: str = "", out=None) -> None:
    """The check as text: one row per mode and per static quantity (columns explained in docs/fea.md)."""
    out = out or sys.stdout
    ref = "mean of plane stress and plane strain" if result.reference == "2d" else "3-D"
    print(f"stagesim check{' ' + design if design else ''}: reference {result.reference} ({ref}), FEA parts "
          f"E x {result.part_modulus_factor:g}", file=out)
    others = [a for a in result.analyses if a != "3d"]  # the 2-D bounds (3-D is the reference when run)
    head = (f"{'#':>3s}  {'lumped mode':22s} {'plane':12s} {'lumped [Hz]':>11s} {'FEA [Hz]':>9s} {'error':>8s} "
            f"{'MAC':>6s} {'dir [deg] lumped/FEA':>21s}")
    head += "".join(f"  {_SHORT[a]:>18s}" for a in others) + "  FEA label"
    print(head, file=out)
    for r in result.modes:
        line = (f"{r.index:3d}  {r.label:22s} {r.plane:12s} {r.lumped_hz:11.1f} {_hz(r.fea_hz):>9s} "
                f"{_pct(r.error_rel):>8s} {r.mac:6.3f} "
                f"{_deg(r.lumped_platform_direction_deg) + ' / ' + _deg(r.fea_platform_direction_deg):>21s}")
        for a in others:
            b = [b for b in r.bounds if b.analysis == a]
            cell = "-" if not b or b[0].fea_hz is None else f"{b[0].fea_hz:.1f} ({_pct(b[0].error_rel)})"
            line += f"  {cell:>18s}"
        line += f"  {r.fea_label}{'' if r.in_band else '  (above band)'}"
        if r.subspace_mac is not None:
            line += f"  (degenerate pair: subspace MAC {r.subspace_mac:.3f})"
        print(line, file=out)
    band = f"modes <= {result.band_hz:g} Hz"
    summary = f"max |error| in plane ({band}): {_pct(result.max_in_plane_error_rel).lstrip('+')}"
    if result.reference == "3d":
        summary += f"; out of plane: {_pct(result.max_out_of_plane_error_rel).lstrip('+')}"
    print(summary, file=out)
    if result.unmatched:
        print(f"no FEA mode matches lumped mode(s) {', '.join(map(str, result.unmatched))} (MAC < 0.5): "
              "raise -n or look at the mode shapes", file=out)
    print("", file=out)
    print(f"{'statics':24s} {'lumped':>10s} {'FEA':>10s} {'error':>8s}"
          + "".join(f"  {_SHORT[a]:>18s}" for a in others), file=out)
    for name, ax in result.statics.items():
        rows = [("travel [um]", ax.travel_lumped * 1e6, ax.travel_fea * 1e6, ax.travel_error_rel, "travel_m",
                 "travel_error_rel", 1e6),
                ("k_s [N/um]", ax.ks_lumped * 1e-6, ax.ks_fea * 1e-6, ax.ks_error_rel, "ks_n_per_m", "ks_error_rel",
                 1e-6)]
        for label, lum, fea, err, key, ekey, scale in rows:
            line = f"{name + ' ' + label:24s} {lum:10.2f} {fea:10.2f} {_pct(err):>8s}"
            for a in others:
                b = ax.bounds.get(a)
                line += f"  {'-' if b is None else f'{b[key] * scale:.2f} ({_pct(b[ekey])})':>18s}"
            print(line, file=out)
        print(f"{name + ' cross-axis [%]':24s} {100 * ax.cross_axis_lumped:10.2f} {100 * ax.cross_axis_fea:10.2f}",
              file=out)
    runs = "; ".join(f"{_SHORT[a]} {s['n_dofs']} unknowns, {s['wall_s']:.1f} s{' (cached)' if s['cached'] else ''}"
                     for a, s in result.fea.items())
    print(f"\nFEA: {runs}; lumped modes and statics {result.lumped_wall_s:.3f} s", file=out)
    for note in result.notes:
        print(f"note: {note}", file=out)


def cmd_check(args) -> int:
    """Run the check and print its table or JSON (and write the figure and the recording)."""
    from stagesim.check import check_figure, run_check
    from stagesim.cli_fea import default_cache_dir

    mesh = _check_args(args)
    path, stage = _stage(args)
    cache = None if args.no_cache else (args.cache_dir or default_cache_dir())
    # The recording opens first, so that a bad --rrd or --connect fails before the FEA runs.
    with recording_session(args, "check", recording_context_of(stage, path, args.argv)) as rec:
        result = run_check(stage, args.reference, n_modes=args.n, part_modulus_factor=args.rigid_parts,
                           mesh=mesh, solver=args.solver, bounds=args.bounds, band_hz=args.band_hz,
                           cache_dir=cache, progress=_progress(args))
        if rec is not None:
            from stagesim.recording import log_check

            log_check(rec, stage, result)
    if args.plot:
        from stagesim.plots import save_figure

        save_figure(check_figure(result, f"{path.name}: lumped model vs FEA"), args.plot, key="--plot")
    if args.json:
        out = result.to_json()
        out["design"] = str(path)
        print(json.dumps(out))
        return 0
    print_table(result, str(path))
    return 0
