"""Design sweeps and optimisation (issue 7): keys, evaluation, executors, resume, CLI.

The acceptance checks of issue 7 are marked in their docstrings. Numbers from a sweep must be the
numbers of the single-design commands (`stagesim statics`, `stagesim modes`), which build the model with
its visual meshes: the sweep builds it without them, so equality here is exact.

The sweeps run on the first layout of the reference stage (models/yong2009_mixed.toml): with rigid parts a
variant takes milliseconds, where the reference stage's elastic parts are condensed again for every variant
whose part shapes change (seconds each; docs/design-sweeps.md).
"""

import csv
import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from stagesim.cli import main
from stagesim.design import design_to_toml, load_design, lookup_key, replace_key
from stagesim.exceptions import DesignError, InputError
from stagesim.explore import (
    ProcessExecutor, SerialExecutor, apply_values, evaluate_design, evaluate_values, expand_key, numeric_columns,
    optimize, parse_constraint, parse_free, parse_vary, random_sample, read_csv, run_sweep,
)
from stagesim.explore.keys import key_unit
from stagesim.modes import compute_modes
from stagesim.statics import compute_statics

from conftest import MIXED_TOML

# The lever pivot of the template `axis`: one key, both uses (x_pivot and y_pivot).
PIVOT = "templates.axis.flexures.pivot.thickness"
HINGES = "templates.axis.flexures.{pivot,input_hinge,output_hinge}.thickness"


def run(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


# --------------------------------------------------------------------------------------- build speed-ups


def test_analytic_prism_mass_properties_equal_the_mesh_integral(mixed_stage):
    # geometry._single integrates the outline exactly (Green's theorem); trimesh integrates the extruded
    # mesh. Both are exact for a prism, so they agree to round-off.
    from stagesim.geometry import _single, solid_mesh

    layout = mixed_stage.layout
    solids = [s for p in layout.parts for s in p.solids] + [s for f in layout.flexures for s in f.solids]
    for solid in solids:
        mesh = solid_mesh(solid)
        mesh.density = 2810.0 * solid.scale
        mp = _single(solid, 2810.0)
        assert mp.mass == pytest.approx(mesh.mass, rel=1e-12)
        np.testing.assert_allclose(mp.com, mesh.center_mass, rtol=0, atol=1e-15)
        np.testing.assert_allclose(mp.inertia, mesh.moment_inertia, rtol=0,
                                   atol=1e-12 * np.abs(mesh.moment_inertia).max())


def test_model_without_visual_meshes_gives_identical_analyses(mixed_stage, mixed_statics):
    from stagesim.explore.evaluate import build_stage_fast

    fast = build_stage_fast(mixed_stage.design)
    assert fast.model.ngeom == 0 and mixed_stage.model.ngeom > 0
    np.testing.assert_array_equal(fast.linear.mass, mixed_stage.linear.mass)
    np.testing.assert_array_equal(fast.linear.stiffness, mixed_stage.linear.stiffness)
    assert compute_statics(fast).to_json() == mixed_statics.to_json()
    a = compute_modes(fast.model, fast.linear, 10)
    b = compute_modes(mixed_stage.model, mixed_stage.linear, 10)
    assert [(m.frequency_hz, m.label) for m in a.modes] == [(m.frequency_hz, m.label) for m in b.modes]


# --------------------------------------------------------------------------------------- keys


def test_key_patterns(mixed_design):
    d = mixed_design
    assert expand_key(d, PIVOT) == (PIVOT,)
    assert expand_key(d, "templates.*.flexures.pivot.thickness") == (PIVOT,)  # `*`: any one level
    assert expand_key(d, "t_hinge") == ("parameters.t_hinge",)  # a bare name is a parameter
    assert expand_key(d, "parameters.t_hinge") == ("parameters.t_hinge",)
    assert expand_key(d, "P2") == ("parameters.P2",)
    assert expand_key(d, HINGES) == tuple(f"templates.axis.flexures.{f}.thickness"
                                          for f in ("pivot", "input_hinge", "output_hinge"))
    assert expand_key(d, "{t_hinge,t_beam}") == ("parameters.t_hinge", "parameters.t_beam")
    assert len(expand_key(d, "templates.axis.flexures.*.thickness")) == 7  # every flexure of the template
    assert expand_key(d, "piezo.stiffness") == ("piezo.stiffness",)
    assert expand_key(d, "use.y_.parameters.sensor_misalignment") == ("use.y_.parameters.sensor_misalignment",)
    assert [key_unit(k) for k in (PIVOT, "parameters.t_hinge", "piezo.stiffness")] == ["m", "SI", "N/m"]


def _items(design, prefix):
    m = design.mechanism
    return [x for x in (*m.parts, *m.flexures, *m.stacks, *m.sensors) if x.name.startswith(prefix)]


def test_template_key_changes_every_use_and_only_its_item(mixed_design):
    new = apply_values(mixed_design, {PIVOT: 1.0e-3})
    thickness = {f.name: f.thickness for f in new.mechanism.flexures}
    old = {f.name: f.thickness for f in mixed_design.mechanism.flexures}
    assert thickness["x_pivot"] == thickness["y_pivot"] == 1.0e-3
    assert {k: v for k, v in thickness.items() if not k.endswith("_pivot")} == \
        {k: v for k, v in old.items() if not k.endswith("_pivot")}
    assert new.mechanism.parts == mixed_design.mechanism.parts  # the lever keeps its shape
    assert new == replace_key(mixed_design, PIVOT, 1.0e-3)
    # the parameter the pivot's expression named: all six lever hinges (and the lever's length)
    hinges = apply_values(mixed_design, {"parameters.t_hinge": 1.0e-3}).mechanism.flexures
    assert sorted(f.name for f in hinges if f.thickness == 1.0e-3) == sorted(
        f"{a}_{h}" for a in "xy" for h in ("pivot", "input_hinge", "output_hinge"))


def test_use_key_changes_only_that_use(mixed_design):
    key = "use.y_.parameters.sensor_misalignment"
    new = apply_values(mixed_design, {key: 0.01})
    assert [s.misalignment for s in _items(new, "y_") if s.name == "y_sensor"] == [0.01]
    assert _items(new, "x_") == _items(mixed_design, "x_")
    assert [x for x in _items(new, "y_") if x.name != "y_sensor"] == \
        [x for x in _items(mixed_design, "y_") if x.name != "y_sensor"]
    assert new == replace_key(mixed_design, key, 0.01)


@pytest.mark.parametrize("key, value", [
    ("parameters.lever_width", 0.02), ("parameters.P2", 0.04), ("piezo.stiffness", 1.5e8),
    ("material.youngs_modulus", 70e9), ("parameters.support_spacing", 0.0025), (PIVOT, 1.0e-3),
    ("use.y_.parameters.sensor_misalignment", 0.0),
])
def test_apply_values_equals_replace_key(mixed_design, key, value):
    assert apply_values(mixed_design, {key: value}) == replace_key(mixed_design, key, value)


def test_apply_values_checks_like_the_design_file(mixed_design):
    # the error names the template key and the use (`@x_`) whose copy failed
    with pytest.raises(DesignError, match=r"templates.axis.flexures.pivot@x_.thickness: must be > 0 m"):
        apply_values(mixed_design, {PIVOT: -1e-3})
    with pytest.raises(DesignError, match=r"must be < 2R"):
        apply_values(mixed_design, {PIVOT: 7e-3})
    with pytest.raises(DesignError, match=r"pivot@x_.thickness: must be > 0 m, got -0.001 m \(from 't_hinge'\)"):
        apply_values(mixed_design, {"parameters.t_hinge": -1e-3})


@pytest.mark.parametrize("spec, message", [
    ("templates.axis.flexures.pivt.thickness=1e-3:2e-3:3",
     "design key pattern 'templates.axis.flexures.pivt.thickness' matches no numeric value"),
    ("nonsense=1:2:3", "unknown design key 'nonsense': neither a top-level key .* nor a parameter .*t_hinge"),
    ("lever.pivot.thickness=1e-3,2e-3", "unknown design key 'lever.pivot.thickness'"),  # the old per-axis key
    ("templates.axis.flexures.pivot=1:2:3", "'templates.axis.flexures.pivot' matches no numeric value"),  # a table
    ("name=1,2", "'name' matches no numeric value"),  # a text key
    ("t_hinge=1e-3:2e-3", "START:STOP:N"),
    ("t_hinge=1e-3:2e-3:0", "N must be an integer >= 1"),
    ("t_hinge=1e-3:2e-3:x", "N must be an integer"),
    ("t_hinge=1e-3,abc", "'abc' is not a number"),
    ("t_hinge", "expected KEY="),
])
def test_bad_vary(mixed_design, spec, message):
    with pytest.raises(InputError, match=message) as err:
        parse_vary(spec, mixed_design)
    assert err.value.key == "--vary"


def test_vary_values(mixed_design):
    var = parse_vary(f"{PIVOT}=0.8e-3:2e-3:7", mixed_design)
    assert var.values == (0.0008, 0.001, 0.0012, 0.0014, 0.0016, 0.0018, 0.002)
    assert var.keys == (PIVOT,)
    var = parse_vary("P2=0.03,0.04", mixed_design)
    assert var.values == (0.03, 0.04) and var.keys == ("parameters.P2",)


def test_constraints_and_free(mixed_design):
    cols = numeric_columns()
    c = parse_constraint("travel_m>=25e-6", cols)
    assert (c.column, c.op, c.bound) == ("travel_m", ">=", 25e-6)
    assert c.satisfied(26e-6) and not c.satisfied(24e-6) and not c.satisfied(None)
    assert parse_constraint("cross_coupling_db <= -35", cols).satisfied(-36.0)
    with pytest.raises(InputError, match="unknown output column 'travel'"):
        parse_constraint("travel>=1", cols)
    with pytest.raises(InputError, match="expected COLUMN>=VALUE"):
        parse_constraint("travel_m=>1", cols)
    with pytest.raises(InputError, match="must exceed LO"):
        parse_free("lever_width=3e-2:2e-2", mixed_design)
    with pytest.raises(InputError, match="expected KEY=LO:HI"):
        parse_free("lever_width=2e-2", mixed_design)
    free = parse_free("lever_width=2e-2:3e-2", mixed_design)
    assert (free.keys, free.lower, free.upper) == (("parameters.lever_width",), 2e-2, 3e-2)


@pytest.mark.parametrize("args, key, text", [
    (["design", "sweep", "--vary", "templates.axis.flexures.pivt.thickness=1e-3:2e-3:3"], "--vary", "pivt"),
    (["design", "sweep", "--vary", "lever.pivot.thickness=1e-3:2e-3:3"], "--vary", "unknown design key"),
    (["design", "sweep", "--vary", f"{PIVOT}=1e-3:2e-3"], "--vary", "START:STOP:N"),
    (["design", "sweep", "--vary", f"{PIVOT}=1e-3:2e-3:3", "--resume"], "--resume", "--csv"),
    (["design", "sweep", "--vary", f"{PIVOT}=1e-3:2e-3:3", "--modes", "0"], "--modes", ">= 1"),
    (["design", "optimize", "--free", "lever_width=1:", "--maximize", "first_mode_hz"], "--free", "HI"),
    (["design", "optimize", "--free", "lever_wdth=0.02:0.03", "--maximize", "first_mode_hz"], "--free", "wdth"),
    (["design", "optimize", "--free", "lever_width=0.02:0.03", "--maximize", "first_mode"], "--maximize",
     "unknown output column 'first_mode'"),
    (["design", "optimize", "--free", "lever_width=0.02:0.03", "--maximize", "first_mode_hz",
      "--constraint", "travel_um>=25"], "--constraint", "unknown output column 'travel_um'"),
    (["design", "optimize", "--free", "lever_width=0.02:0.03", "--maximize", "first_mode_hz",
      "--constraint", "travel_m=25e-6"], "--constraint", "expected COLUMN>=VALUE"),
])
def test_bad_options_exit_2_naming_the_problem(capsys, args, key, text):
    """Issue 7 acceptance: bad --vary/--free/--constraint syntax or an unknown key gives exit code 2."""
    code, out, err = run(args, capsys)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith(f"stagesim: error: {key}: ")
    assert text in err


def test_argparse_errors_exit_2(capsys):
    code, _, err = run(["design", "sweep"], capsys)  # --vary is required
    assert code == 2 and "--vary" in err
    code, _, err = run(["design", "optimize", str(MIXED_TOML), "--free", "lever_width=0.02:0.03"], capsys)
    assert code == 2 and "--maximize" in err


# --------------------------------------------------------------------------------------- sweeps


def test_pivot_thickness_sweep_matches_single_design_commands(tmp_path, capsys, mixed_design):
    """Issue 7 acceptance: 7 lever pivot thicknesses, each row checked against `statics` and `modes`.

    Trends of this model (the template's pivot, so the pivot of both axes, 0.8 to 2.0 mm around the default
    1.39 mm; measured: first mode 2619.4 -> 2719.8 Hz): the first mode rises and the structure stiffness rises, so the loaded stack stroke falls, monotonically. The travel
    does not fall: it *rises* (24.47 -> 24.96 um on x), because the pivot's translational compliance is lost
    motion in series with the lever (effective amplification 1.944 -> 2.001, docs/model.md, "Achieved vs
    target"), and that outweighs the stiffer rotation. The largest stress is in the x drive pair, which
    follows the travel, so the yield safety factor rises with thinner hinges (3.575 at 2.0 mm, 3.715 at
    0.8 mm). Issue 7 expected the opposite two trends; these tests pin what the model gives.
    """
    code, out, _ = run(["design", "sweep", str(MIXED_TOML), "--vary", f"{PIVOT}=0.8e-3:2.0e-3:7",
                        "--workers", "1", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    rows = data["rows"]
    assert [r["status"] for r in rows] == ["ok"] * 7
    for row in rows:
        statics, modes = _single_design(tmp_path, mixed_design, row[PIVOT], capsys)
        assert row["travel_x_m"] == statics["travel_m"]["x"]
        assert row["travel_y_m"] == statics["travel_m"]["y"]
        assert row["structure_stiffness_ratio_x"] == statics["structure_stiffness_ratio"]["x"]
        assert row["amplification_effective_y"] == statics["amplification_effective"]["y"]
        assert row["min_safety_factor_yield"] == statics["min_safety_factor_yield"]
        assert row["max_stress_pa"] == statics["max_stress_pa"]
        assert row["cross_coupling_db"] == 20 * math.log10(max(statics["cross_axis_ratio"].values()))
        assert row["first_mode_hz"] == modes[0]["frequency_hz"]
        assert row["first_mode_label"] == modes[0]["label"]
        for m in modes:
            assert row[f"mode{m['index']}_hz"] == m["frequency_hz"]
            assert row[f"mode{m['index']}_label"] == m["label"]
    first = [r["first_mode_hz"] for r in rows]
    stroke = [r["stack_stroke_x_m"] for r in rows]
    travel = [r["travel_x_m"] for r in rows]
    sf = [r["min_safety_factor_yield"] for r in rows]
    assert np.all(np.diff(first) > 0), "first mode rises with the pivot thickness"
    assert np.all(np.diff(stroke) < 0), "stack stroke falls (stiffer structure)"
    assert np.all(np.diff(travel) > 0), "travel rises (less lost motion in the pivot)"
    assert np.all(np.diff(sf) < 0), "safety factor rises with thinner hinges (lower drive-pair stress)"


def _single_design(tmp_path, base, t, capsys):
    design = apply_values(base, {PIVOT: t})
    path = tmp_path / f"pivot_{t}.toml"
    path.write_text(design_to_toml(design))
    code, out, _ = run(["statics", str(path), "--json"], capsys)
    assert code == 0
    statics = json.loads(out)
    code, out, _ = run(["modes", str(path), "--json"], capsys)
    assert code == 0
    return statics, json.loads(out)["modes"]


def test_invalid_variants_become_rows_and_the_sweep_goes_on(mixed_design, tmp_path):
    """Issue 7: a geometrically invalid variant is a row with its reason."""
    variables = [parse_vary(f"{PIVOT}=1e-3,7e-3", mixed_design),
                 parse_vary("P2=0.012,0.036", mixed_design)]
    path = tmp_path / "sweep.csv"
    result = run_sweep(mixed_design, variables, workers=1, csv_path=path)
    status = [r["status"] for r in result.rows]
    assert status == ["invalid", "ok", "invalid", "invalid"]
    # a 12 mm platform brings the axes' guide supports together: the error names the template key and use
    assert "overlap" in result.rows[0]["error"]
    assert "templates.axis.flexures.guide_support_pos@x_" in result.rows[0]["error"]
    assert "must be < 2R" in result.rows[2]["error"]
    assert result.rows[1]["first_mode_hz"] > 0 and result.rows[0]["first_mode_hz"] is None
    columns, rows = read_csv(path)
    assert columns == result.columns
    assert [r["status"] for r in rows] == status
    assert rows[1]["first_mode_hz"] == result.rows[1]["first_mode_hz"]  # repr round trip is exact


def test_failed_variant_is_a_row(mixed_design, monkeypatch):
    import stagesim.explore.evaluate as ev

    def boom(design, n_modes=10, twist_parts=()):
        raise RuntimeError("singular\nstiffness")

    monkeypatch.setattr(ev, "evaluate_design", boom)
    row = evaluate_values(mixed_design, {})
    assert row["status"] == "failed" and row["error"] == "RuntimeError: singular stiffness"


def test_interrupt_keeps_rows_and_resume_skips_them(mixed_design, tmp_path):
    """Issue 7: Ctrl-C leaves the finished rows in the file; --resume evaluates only the others."""
    variables = [parse_vary(f"{PIVOT}=1e-3:2e-3:6", mixed_design)]
    path = tmp_path / "sweep.csv"

    def stop_after_3(done, total, counts):
        if done == 3:
            raise KeyboardInterrupt

    first = run_sweep(mixed_design, variables, workers=1, csv_path=path, progress=stop_after_3)
    assert first.interrupted and len(first.rows) == 3
    _, rows = read_csv(path)
    assert sorted(r["index"] for r in rows) == [0, 1, 2]

    evaluated = []
    second = run_sweep(mixed_design, variables, workers=1, csv_path=path, resume=True,
                       progress=lambda done, total, counts: evaluated.append(done))
    assert not second.interrupted and second.resumed == 3
    assert evaluated == [3, 4, 5, 6]
    full = run_sweep(mixed_design, variables, workers=1)
    assert second.rows == full.rows
    with open(path, newline="") as fh:
        assert [int(r["index"]) for r in csv.DictReader(fh)] == list(range(6))


def test_resume_refuses_another_sweep(mixed_design, tmp_path):
    path = tmp_path / "sweep.csv"
    run_sweep(mixed_design, [parse_vary(f"{PIVOT}=1e-3,2e-3", mixed_design)], workers=1, csv_path=path)
    with pytest.raises(InputError, match="not the same sweep"):
        run_sweep(mixed_design, [parse_vary(f"{PIVOT}=1e-3,3e-3", mixed_design)], workers=1, csv_path=path,
                  resume=True)
    with pytest.raises(InputError, match="other columns"):
        run_sweep(mixed_design, [parse_vary("lever_width=0.02,0.03", mixed_design)], workers=1, csv_path=path,
                  resume=True)


def test_sweep_cli_csv_plot_and_text(tmp_path, capsys):
    path = tmp_path / "out.csv"
    plots = tmp_path / "plots"
    code, out, err = run(["design", "sweep", str(MIXED_TOML), "--vary", f"{PIVOT}=1e-3:2e-3:3", "--vary", "lever_width=0.024,0.028",
                          "--workers", "1", "--csv", str(path), "--plot", str(plots)], capsys)
    assert code == 0
    assert "first mode [Hz]" in out and len(out.splitlines()) == 1 + 6
    assert "6 of 6 variants: 6 ok" in err
    columns, rows = read_csv(path)
    assert columns[:3] == ["index", PIVOT, "lever_width"] and len(rows) == 6
    names = sorted(p.name for p in plots.iterdir())
    assert "tradeoff_first_mode_vs_travel.png" in names and "first_mode_hz.png" in names
    assert "safety_factor.png" in names and "travel_m.png" in names


def test_sweep_json_is_one_object_and_quiet(capsys):
    code, out, err = run(["design", "sweep", str(MIXED_TOML), "--vary", "lever_width=0.024,0.028", "--vary", f"{HINGES}=1.39e-3",
                          "--workers", "1", "--json"], capsys)
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["units"]["first_mode_hz"] == "Hz"
    assert data["units"]["lever_width"] == "SI" and data["units"][HINGES] == "m"  # parameters have no unit
    assert data["variables"][0]["keys"] == ["parameters.lever_width"]
    assert data["variables"][1]["keys"] == [f"templates.axis.flexures.{f}.thickness"
                                            for f in ("pivot", "input_hinge", "output_hinge")]
    assert len(data["rows"]) == 2 and data["counts"]["ok"] == 2


def test_serial_multiprocess_and_dask_tables_are_identical(mixed_design):
    """Issue 7 acceptance: the same 50-variant sweep, serial, 2 local processes and a Dask LocalCluster."""
    distributed = pytest.importorskip("distributed")
    variables = [parse_vary(f"{PIVOT}=0.8e-3:2.0e-3:10", mixed_design),
                 parse_vary("lever_width=0.020,0.024,0.028,0.032,0.036", mixed_design)]
    serial = run_sweep(mixed_design, variables, workers=1)
    assert len(serial.rows) == 50 and serial.counts["ok"] > 40
    with ProcessExecutor(mixed_design, workers=2) as ex:
        parallel = run_sweep(mixed_design, variables, executor=ex)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl:
        dask = run_sweep(mixed_design, variables, scheduler=cl.scheduler_address)
    assert parallel.rows == serial.rows
    assert dask.rows == serial.rows


def test_dask_scheduler_unreachable_is_an_input_error(mixed_design):
    pytest.importorskip("distributed")
    from stagesim.explore import DaskExecutor

    with pytest.raises(InputError, match="cannot connect to the Dask scheduler") as err:
        DaskExecutor(mixed_design, address="tcp://127.0.0.1:9", timeout=0.5)
    assert err.value.key == "--scheduler"


@pytest.mark.slow
def test_ctrl_c_on_the_command_line(tmp_path):
    """Issue 7: SIGINT to a parallel sweep: exit 130, finished rows kept, --resume completes the file."""
    path = tmp_path / "sweep.csv"
    args = [sys.executable, "-m", "stagesim", "design", "sweep", str(MIXED_TOML), "--vary", f"{PIVOT}=0.8e-3:2.0e-3:150",
            "--workers", "2", "--csv", str(path)]
    # A shell without job control starts background jobs with SIGINT ignored, and Python then keeps it
    # ignored (no KeyboardInterrupt): give the child the default disposition, as a terminal would.
    proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.time() + 60
    while time.time() < deadline:
        if path.exists() and len(path.read_text().splitlines()) > 20:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "re-run with --resume" in err
    _, rows = read_csv(path)
    assert 20 <= len(rows) < 150
    done = {r["index"] for r in rows}
    code = subprocess.run(args + ["--resume", "--json"], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert code.returncode == 0, code.stderr
    data = json.loads(code.stdout)
    assert data["resumed"] == len(done) and data["counts"]["ok"] == 150
    _, rows = read_csv(path)
    assert [r["index"] for r in rows] == list(range(150))


# --------------------------------------------------------------------------------------- optimisation

# the three lever hinges of both axes; the lever width; every beam leaf (drive, guide, guide-support pairs)
FREE = [f"{HINGES}=0.8e-3:2.0e-3", "lever_width=15e-3:35e-3", "t_beam=0.4e-3:1.0e-3"]
CONSTRAINTS = ["travel_m>=25e-6", "min_safety_factor_yield>=2", "cross_coupling_db<=-35"]


@pytest.mark.slow
def test_optimum_beats_a_random_sample_and_survives_its_toml(tmp_path, capsys, mixed_design):
    """Issue 7 acceptance: maximise the first mode s.t. travel >= 25 um, SF_yield >= 2, coupling <= -35 dB
    over three free dimensions; at least as good as the best feasible of 200 random points; re-evaluated
    from the written TOML."""
    out_toml = tmp_path / "best.toml"
    code, out, _ = run(["design", "optimize", str(MIXED_TOML), "--free", FREE[0], "--free", FREE[1], "--free", FREE[2],
                        "--maximize", "first_mode_hz", *sum((["--constraint", c] for c in CONSTRAINTS), []),
                        "--maxiter", "12", "--workers", "2", "-o", str(out_toml), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert data["feasible"] and all(c["satisfied"] for c in data["constraints"])
    best = data["row"]["first_mode_hz"]

    again = evaluate_design(load_design(out_toml))
    assert again["first_mode_hz"] == best
    assert again["travel_m"] >= 25e-6
    assert again["min_safety_factor_yield"] >= 2.0
    assert again["cross_coupling_db"] <= -35.0

    free = [parse_free(s, mixed_design) for s in FREE]
    cons = [parse_constraint(s, numeric_columns()) for s in CONSTRAINTS]
    sample = random_sample(mixed_design, free, 200, seed=7, workers=2)
    feasible = [r["first_mode_hz"] for r in sample
                if r["status"] == "ok" and all(c.satisfied(r[c.column]) for c in cons)]
    assert feasible, "the random sample has feasible points"
    assert best >= max(feasible)


def test_optimize_small_run_writes_a_reloadable_design(tmp_path, capsys, mixed_design):
    out_toml = tmp_path / "best.toml"
    history = tmp_path / "history.csv"
    code, out, _ = run(["design", "optimize", str(MIXED_TOML), "--free", "lever_width=20e-3:30e-3", "--maximize", "first_mode_hz",
                        "--constraint", "travel_m>=24.5e-6", "--maxiter", "2", "--popsize", "3", "--workers", "1",
                        "-o", str(out_toml), "--history", str(history)], capsys)
    assert code == 0
    assert "best design written to" in out and "meets every constraint" in out and "report:" in out
    design = load_design(out_toml)
    width = design.parameters["lever_width"]
    assert 20e-3 <= width <= 30e-3 and lookup_key(design, "parameters.lever_width") == width  # written as a number
    for lever in ("x_lever", "y_lever"):  # one parameter: both axes' levers
        points = design.mechanism.part(lever).shapes[0].points
        assert math.dist(points[0], points[1]) == pytest.approx(width, rel=1e-12)
    _, rows = read_csv(history)
    assert len(rows) >= 6 and {"global"} <= {r["stage"] for r in rows}


def test_optimize_is_reproducible_serial_vs_processes(mixed_design):
    free = [parse_free("lever_width=20e-3:30e-3", mixed_design), parse_free(f"{PIVOT}=1e-3:2e-3", mixed_design)]
    cons = [parse_constraint("travel_m>=24.5e-6", numeric_columns())]
    a = optimize(mixed_design, free, "first_mode_hz", constraints=cons, maxiter=3, popsize=4, polish_maxiter=10,
                 workers=1)
    with ProcessExecutor(mixed_design, workers=2) as ex:
        b = optimize(mixed_design, free, "first_mode_hz", constraints=cons, maxiter=3, popsize=4,
                     polish_maxiter=10, executor=ex)
    assert a.values == b.values and a.row == b.row and a.evaluations == b.evaluations


def test_executors_share_one_interface(mixed_design):
    values = [{}, {"parameters.lever_width": 0.02}]
    with SerialExecutor(mixed_design) as ex:
        rows = ex.map(values)
    assert rows[0]["status"] == rows[1]["status"] == "ok"
    assert rows[0]["first_mode_hz"] != rows[1]["first_mode_hz"]
