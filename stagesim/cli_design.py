"""``stagesim design sweep|optimize``: the designer's workflow (argument parsing and output only).

The work is done by :mod:`stagesim.explore`; the guide is ``docs/design-sweeps.md``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

__all__ = ["register"]

#: Exit code after Ctrl-C (128 + SIGINT), as shells report it.
EXIT_INTERRUPTED = 130


def register(sub) -> None:
    """Add the ``design`` command to the CLI's subparsers `sub`."""
    p = sub.add_parser("design", help="sweeps and optimisation of design dimensions (docs/design-sweeps.md)")
    dsub = p.add_subparsers(dest="design_command", required=True, metavar="{sweep,optimize}")

    s = dsub.add_parser("sweep", help="evaluate a grid of variants of a design")
    s.add_argument("design", nargs="?", default=None, help="design TOML (default: models/yong2009.toml)")
    s.add_argument("--vary", action="append", required=True, metavar="KEY=START:STOP:N",
                   help="design key and its values: START:STOP:N (N linearly spaced, ends included) or "
                        "V1,V2,...; repeat for a grid. KEY: a parameter name (t_hinge) or a dotted key of "
                        "the TOML file (templates.axis.flexures.pivot.thickness: every use of the template); "
                        "* matches one level, {a,b} lists alternatives (docs/design-sweeps.md)")
    _common(s)
    s.add_argument("--csv", metavar="FILE", help="write the table here (rows appended as they finish)")
    s.add_argument("--plot", metavar="DIR", help="write one PNG per output and a trade-off plot into DIR")
    s.add_argument("--resume", action="store_true", help="keep the finished rows of --csv FILE, run the rest")
    s.set_defaults(func=_cmd_sweep)

    o = dsub.add_parser("optimize", help="search free dimensions for the best design meeting constraints")
    o.add_argument("design", nargs="?", default=None, help="design TOML (default: models/yong2009.toml)")
    o.add_argument("--free", action="append", required=True, metavar="KEY=LO:HI",
                   help="a free dimension and its bounds (key patterns as for sweep --vary); repeat")
    goal = o.add_mutually_exclusive_group(required=True)
    goal.add_argument("--maximize", metavar="COLUMN", help="output column to maximise, e.g. first_mode_hz")
    goal.add_argument("--minimize", metavar="COLUMN", help="output column to minimise")
    o.add_argument("--constraint", action="append", default=[], metavar="EXPR",
                   help="COLUMN>=VALUE or COLUMN<=VALUE, e.g. 'travel_m>=25e-6'; repeat")
    o.add_argument("-o", "--output", default="optimized.toml", help="best design TOML (default: optimized.toml)")
    o.add_argument("--history", metavar="FILE", help="CSV of every variant evaluated")
    o.add_argument("--seed", type=int, default=0, help="seed of the global search (default 0)")
    o.add_argument("--maxiter", type=int, default=30, help="generations of differential evolution (default 30)")
    o.add_argument("--popsize", type=int, default=10, help="population per free dimension (default 10)")
    o.add_argument("--no-polish", action="store_true", help="skip the local COBYLA polish")
    _common(o)
    o.set_defaults(func=_cmd_optimize)


def _common(p) -> None:
    p.add_argument("--modes", type=int, default=10, metavar="N", help="modes per variant (default 10)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: every core; 1 = this process)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the evaluations on this Dask distributed scheduler, e.g. tcp://host:8786")
    p.add_argument("--parts", choices=("design", "elastic", "rigid"), default="design",
                   help="parts of the lumped model: as the design file says (default), or all elastic or all "
                        "rigid. rigid: a screening run, milliseconds per variant where a variant that changes "
                        "a flexure joined to an elastic part condenses that part again (about a second); "
                        "rigid parts are about 16 %% stiff in plane on the reference plate "
                        "(docs/design-sweeps.md)")
    p.add_argument("--json", action="store_true", help="print one JSON object (no progress bar)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def _check_common(args) -> None:
    from stagesim.exceptions import InputError

    if args.modes < 1:
        raise InputError("--modes", f"number of modes must be >= 1, got {args.modes}")
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", f"must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise InputError("--workers", "give either --workers (local) or --scheduler (Dask), not both")


def _load(args):
    """The design file's design, and the one the run evaluates (its parts as ``--parts`` says)."""
    from stagesim.cli import default_design_path
    from stagesim.design import load_design, with_part_model

    design = load_design(Path(args.design) if args.design else default_design_path())
    return design, (design if args.parts == "design" else with_part_model(design, args.parts))


def _show_progress(args) -> bool:
    return not args.json and not args.quiet and sys.stderr.isatty()


def _fmt(value, fmt: str) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, fmt)


# Text table of a sweep: (header, column, format, scale); ``{axis}`` expands to each of the design's axes.
_TABLE = [
    ("first mode [Hz]", "first_mode_hz", ".1f", 1.0),
    ("label", "first_mode_label", "s", None),
    ("travel {axis} [um]", "travel_{axis}_m", ".3f", 1e6),
    ("ks/kp {axis}", "structure_stiffness_ratio_{axis}", ".4f", 1.0),
    ("A_eff {axis}", "amplification_effective_{axis}", ".3f", 1.0),
    ("coupling [dB]", "cross_coupling_db", ".1f", 1.0),
    ("stress [MPa]", "max_stress_pa", ".1f", 1e-6),
    ("SF yield", "min_safety_factor_yield", ".3f", 1.0),
    ("SF fatigue", "min_safety_factor_fatigue", ".3f", 1.0),
]


def _table(axes) -> list:
    out = []
    for header, col, fmt, scale in _TABLE:
        if "{axis}" in col:
            out += [(header.format(axis=a), col.format(axis=a), fmt, scale) for a in axes]
        else:
            out.append((header, col, fmt, scale))
    return out


def _cell(row, col, fmt, scale):
    v = row.get(col)
    if v is None:
        return "-"
    if scale is None:
        return str(v)
    return _fmt(v * scale, fmt)


def _print_table(result) -> None:
    names = [v.name for v in result.variables]
    table = _table(result.axes)
    headers = ["#", *names, *(h for h, *_ in table)]
    body = []
    for row in result.rows:
        cells = [str(row["index"]), *(f"{row[n]:.6g}" for n in names)]
        if row["status"] == "ok":
            cells += [_cell(row, c, f, s) for _, c, f, s in table]
        else:
            cells += [f"{row['status']}: {row['error']}"]
        body.append(cells)
    full = len(headers)
    widths = [max([len(headers[k])] + [len(r[k]) for r in body if len(r) == full or k < len(r) - 1])
              for k in range(full)]
    print("  ".join(h.rjust(w) for h, w in zip(headers, widths)))
    for cells in body:
        if len(cells) < len(headers):  # invalid/failed: the reason runs to the end of the line
            print("  ".join(c.rjust(w) for c, w in zip(cells[:-1], widths)) + "  " + cells[-1])
        else:
            print("  ".join(c.rjust(w) for c, w in zip(cells, widths)))


def _jsonable(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _cmd_sweep(args) -> int:
    from stagesim.explore.evaluate import metric_columns
    from stagesim.explore.keys import key_unit, parse_vary
    from stagesim.explore.progress import ProgressBar
    from stagesim.explore.condensations import condensation_plan
    from stagesim.explore.design_sweep import grid, run_sweep

    _check_common(args)
    _, base = _load(args)
    variables = [parse_vary(spec, base) for spec in args.vary]
    total = len(grid(variables))
    plan = condensation_plan(base, variables)
    bar = ProgressBar("sweep") if _show_progress(args) else None
    told = args.json or not plan.to_compute

    def progress(done, all_, counts):
        # The first call comes once the sweep's options are checked, before any variant runs: the notice
        # is not printed for a run that stops on bad input.
        nonlocal told
        if not told:
            told = True
            parts = ", ".join(f"{name} ({n})" for name, n in plan.by_part.items())
            print(f"stagesim: {plan.variants} of {total} variants change elastic parts that are not cached: "
                  f"{plan.to_compute} condensations to compute, a 3-D FEA of one part each (seconds; "
                  f"parts: {parts}); --parts rigid screens the grid in milliseconds per variant "
                  "(docs/design-sweeps.md)", file=sys.stderr)
        if bar is not None:
            bar(done, all_, counts)

    try:
        result = run_sweep(base, variables, n_modes=args.modes, workers=args.workers, scheduler=args.scheduler,
                           csv_path=args.csv, resume=args.resume, progress=progress)
    except KeyboardInterrupt:  # while the workers were starting: nothing evaluated yet
        if bar is not None:
            bar.close()
            bar = None
        print("stagesim: interrupted before any variant finished", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if bar is not None:
            bar.close()
    plots = []
    if args.plot and not result.interrupted:
        from stagesim.explore.figures import plot_sweep

        plots = [str(p) for p in plot_sweep(result, args.plot)]
    if args.json:
        units = {"index": "", **{v.name: key_unit(v.keys[0]) for v in variables}, "status": "", "error": "",
                 **metric_columns(args.modes, result.axes)}
        print(json.dumps({
            "design": args.design, "variables": [
                {"name": v.name, "keys": list(v.keys), "values": list(v.values), "unit": key_unit(v.keys[0])}
                for v in variables],
            "total": total, "parts": args.parts, "condensations_to_compute": plan.to_compute,
            "condensations_by_part": plan.by_part,
            "counts": result.counts, "resumed": result.resumed, "interrupted": result.interrupted,
            "elapsed_s": result.elapsed_s, "csv": args.csv, "plots": plots, "units": units,
            "rows": [{c: _jsonable(r.get(c)) for c in result.columns} for r in result.rows],
        }))
    else:
        _print_table(result)
        c = result.counts
        rate = (len(result.rows) - result.resumed) / result.elapsed_s if result.elapsed_s > 0 else 0.0
        print(f"{len(result.rows)} of {total} variants: {c['ok']} ok, {c['invalid']} invalid, {c['failed']} failed"
              + (f" ({result.resumed} from {args.csv})" if result.resumed else "")
              + f"; {result.elapsed_s:.2f} s, {rate:.1f} designs/s", file=sys.stderr)
        for p in plots:
            print(f"wrote {p}", file=sys.stderr)
    if result.interrupted:
        where = f" in {args.csv}; re-run with --resume to finish" if args.csv else " (no --csv file)"
        print(f"stagesim: interrupted: {len(result.rows)} of {total} variants finished{where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    return 0


def _cmd_optimize(args) -> int:
    from stagesim.design import design_to_toml
    from stagesim.exceptions import InputError
    from stagesim.explore.condensations import changed_elastic_parts, moved_elastic_parts
    from stagesim.explore.evaluate import design_axes, numeric_columns
    from stagesim.explore.keys import apply_values, key_unit, parse_constraint, parse_free
    from stagesim.explore.optimize import optimize
    from stagesim.explore.progress import StatusLine
    from stagesim.explore.design_sweep import write_csv

    _check_common(args)
    if args.maxiter < 1:
        raise InputError("--maxiter", f"must be >= 1, got {args.maxiter}")
    if args.popsize < 1:
        raise InputError("--popsize", f"must be >= 1, got {args.popsize}")
    original, base = _load(args)
    free = [parse_free(spec, base) for spec in args.free]
    axes = design_axes(base)
    columns = numeric_columns(args.modes, axes)
    constraints = [parse_constraint(spec, columns) for spec in args.constraint]
    objective = args.maximize or args.minimize
    if objective not in columns:
        raise InputError("--maximize" if args.maximize else "--minimize",
                         f"unknown output column {objective!r} (known: {', '.join(columns)})")
    output = Path(args.output)
    if not output.parent.exists():
        raise InputError("--output", f"directory {str(output.parent)!r} does not exist")
    changed = changed_elastic_parts(base, free)
    moved = [p for p in moved_elastic_parts(base, free) if p in changed]
    condensed = [p for p in changed if p not in moved]
    if condensed and not args.json:
        copies = f"; {', '.join(moved)} moved copies of other parts, not condensed" if moved else ""
        print(f"stagesim: the free dimensions change elastic parts ({', '.join(changed)}{copies}): almost every "
              f"candidate condenses {', '.join(condensed)} again, a 3-D FEA of one part each (about a second); "
              "--parts rigid searches in milliseconds per candidate (docs/design-sweeps.md)", file=sys.stderr)
    status = StatusLine(objective) if _show_progress(args) else None
    try:
        result = optimize(base, free, objective, maximize=bool(args.maximize), constraints=constraints,
                          n_modes=args.modes, seed=args.seed, maxiter=args.maxiter, popsize=args.popsize,
                          polish=not args.no_polish, workers=args.workers, scheduler=args.scheduler,
                          progress=status)
    except KeyboardInterrupt:
        if status is not None:
            status.close()
        print("stagesim: interrupted: no design written", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if status is not None:
            status.close()
    goal = f"{'maximize' if args.maximize else 'minimize'} {objective}"
    if result.design is not None:
        # With --parts the optimum's dimensions go into the file's own design (its part model kept): the
        # search was made with another; the header says so.
        written = result.design if args.parts == "design" else apply_values(
            original, {key: result.values[v.name] for v in free for key in v.keys})
        header = (f"Written by: stagesim design optimize ({goal}"
                  + "".join(f", {c}" for c in constraints) + ")\n"
                  + f"base design: {args.design or 'models/yong2009.toml'}\n"
                  + "free: " + ", ".join(f"{v.name} in [{v.lower!r}, {v.upper!r}]" for v in free) + "\n"
                  + (f"searched with {args.parts} parts (--parts {args.parts}); the design keeps its own part "
                     "model: check it with stagesim statics and modes\n" if args.parts != "design" else "")
                  + ("all constraints met" if result.feasible else "NO FEASIBLE DESIGN FOUND: least violation"))
        try:
            output.write_text(design_to_toml(written, header=header))
        except OSError as err:
            raise InputError("--output", f"cannot write {str(output)!r}: {err.strerror}") from err
    if args.history:
        names = [v.name for v in free]
        cols = ["index", *names, "stage", "status", "error", *[c for c in result.row if c not in ("status", "error")]]
        cols = list(dict.fromkeys(cols))
        write_csv(args.history, cols, result.history)
    if args.json:
        print(json.dumps({
            "output": str(output) if result.design is not None else None, "feasible": result.feasible,
            "objective": objective, "maximize": bool(args.maximize),
            "free": [{"name": v.name, "keys": list(v.keys), "lower": v.lower, "upper": v.upper,
                      "unit": key_unit(v.keys[0]), "value": result.values[v.name]} for v in free],
            "constraints": [{"column": c.column, "op": c.op, "bound": c.bound,
                             "value": _jsonable(result.row.get(c.column)),
                             "satisfied": c.satisfied(result.row.get(c.column))} for c in constraints],
            "evaluations": result.evaluations, "elapsed_s": result.elapsed_s, "history": args.history,
            "parts": args.parts, "elastic_parts_changed": list(changed), "elastic_parts_moved": moved,
            "row": {k: _jsonable(v) for k, v in result.row.items()},
        }))
        return 0
    _print_optimum(result, free, constraints, goal, output if result.design is not None else None, axes)
    return 0


def _print_optimum(result, free, constraints, goal, output, axes) -> None:
    from stagesim.explore.keys import key_unit

    row = result.row
    if output is not None:
        state = "meets every constraint" if result.feasible else "NO FEASIBLE DESIGN FOUND (least violation)"
        print(f"best design written to {output}: {state}")
    else:
        print("no valid design found")
    print(f"goal: {goal}")
    print("free dimensions:")
    for v in free:
        x = result.values[v.name]
        span = v.upper - v.lower
        edge = " (at lower bound)" if x - v.lower <= 1e-6 * span else (
            " (at upper bound)" if v.upper - x <= 1e-6 * span else "")
        print(f"  {v.name} = {x:.6g} {key_unit(v.keys[0])}  in [{v.lower:.6g}, {v.upper:.6g}]{edge}")
    if constraints:
        print("constraints:")
        for c in constraints:
            value = row.get(c.column)
            print(f"  {c.column} {c.op} {c.bound:.6g}: {_fmt(value, '.6g')}  "
                  f"{'ok' if c.satisfied(value) else 'VIOLATED'}")
    e = result.evaluations
    print(f"evaluations: {e['global']} global + {e['polish']} polish = {e['total']} in {result.elapsed_s:.1f} s")
    if row["status"] != "ok":
        print(f"{row['status']}: {row['error']}")
        return
    print("report:")
    lines = [
        ("first mode [Hz]", f"{row['first_mode_hz']:.1f} ({row['first_mode_label']})"),
        *((f"{a}: platform mode [Hz]", _fmt(row[f"stage_{a}_mode_hz"], ".1f")) for a in axes),
        *((f"{a}: travel [um]", f"{row[f'travel_{a}_m'] * 1e6:.3f}") for a in axes),
        *((f"{a}: k_s / k_piezo", f"{row[f'structure_stiffness_ratio_{a}']:.4f}") for a in axes),
        *((f"{a}: amplification effective", f"{row[f'amplification_effective_{a}']:.3f}") for a in axes),
        *((f"{a}: cross-coupling [dB]", _fmt(row[f"cross_coupling_{a}_db"], ".1f")) for a in axes),
        ("max stress [MPa]", f"{row['max_stress_pa'] * 1e-6:.1f} in {row['critical_flexure']}"),
        ("safety factor yield / fatigue", f"{row['min_safety_factor_yield']:.3f} / {row['min_safety_factor_fatigue']:.3f}"),
    ]
    for label, text in lines:
        print(f"  {label:32s}{text}")
    modes = [(k, row[k], row[k.replace('_hz', '_label')]) for k in row if k.startswith("mode") and k.endswith("_hz")]
    print("  modes: " + ", ".join(f"{f:.0f} Hz {lab}" for _, f, lab in modes if f is not None))
