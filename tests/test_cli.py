"""CLI contract: --json output with unit-suffixed keys, exit codes 0 / 2 / 1, no tracebacks."""

import json
import re
import subprocess
import sys

import pytest

from stagesim.cli import main

from conftest import DEFAULT_TOML, DEFAULT_XML, MIXED_TOML


def run(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_statics_json_keys(capsys):
    code, out, _ = run(["statics", str(DEFAULT_TOML), "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    for key in ("travel_m", "structure_stiffness_ratio", "amplification_effective", "cross_axis_ratio"):
        assert set(data[key]) == {"x", "y"}
    assert "amplification_geometric" not in data  # a lever ratio: not defined for every mechanism
    for key in ("max_stress_pa", "min_safety_factor_yield", "min_safety_factor_fatigue", "critical_flexure"):
        assert key in data


def test_modes_json_from_toml_and_from_mjcf_agree(capsys):
    code, out, _ = run(["modes", str(DEFAULT_TOML), "-n", "5", "--json"], capsys)
    assert code == 0
    from_toml = json.loads(out)["modes"]
    code, out, _ = run(["modes", str(DEFAULT_XML), "-n", "5", "--json"], capsys)
    from_xml = json.loads(out)["modes"]
    assert [m["label"] for m in from_toml] == [m["label"] for m in from_xml]
    f = [m["frequency_hz"] for m in from_toml]
    for a, b in zip(from_toml, from_xml):
        assert set(a) == {"index", "frequency_hz", "label", "part", "motion", "platform_direction_deg",
                          "energy_share"}
        assert sum(a["energy_share"].values()) == pytest.approx(1.0, rel=1e-12)
        assert -90.0 <= a["platform_direction_deg"] < 90.0
        # The direction of a mode within 0.1 % of another (the reference stage's first pair: 0.02 % apart)
        # is ill-conditioned: a relative change e of the matrices turns it by about e / split rad, so the
        # MJCF's 1e-6 rounding may turn it by up to about 0.25 deg (measured 0.006 deg); 1e-3 deg otherwise.
        near = any(abs(g / a["frequency_hz"] - 1.0) < 1e-3 for g in f if g != a["frequency_hz"])
        assert a["platform_direction_deg"] == pytest.approx(b["platform_direction_deg"], abs=0.3 if near else 1e-3)
        # MJCF stores 6 significant digits of each stiffness and mass: agreement to ~1e-6.
        assert a["frequency_hz"] == pytest.approx(b["frequency_hz"], rel=1e-5)


def test_build_writes_compilable_mjcf(tmp_path, capsys):
    out_file = tmp_path / "stage.xml"
    code, out, _ = run(["build", str(DEFAULT_TOML), "-o", str(out_file), "--json"], capsys)
    assert code == 0
    assert json.loads(out)["dofs"] > 0
    import mujoco

    mujoco.MjModel.from_xml_path(str(out_file))


def test_an_mjcf_file_not_built_by_stagesim_is_bad_input(tmp_path, capsys):
    # A model of someone else's has no stagesim annotations: the user gave the wrong file (exit 2, one
    # line naming it), not an internal failure (exit 1).
    foreign = tmp_path / "foreign.xml"
    foreign.write_text('<mujoco><worldbody><body><joint type="slide"/><geom size="0.1" mass="1"/>'
                       "</body></worldbody></mujoco>")
    code, out, err = run(["modes", str(foreign)], capsys)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert "foreign.xml" in err and "not built by stagesim" in err


def test_build_reports_the_elastic_parts_and_how_the_timestep_was_set(tmp_path, capsys):
    # An elastic design has one mechanism element and no loop elements; a welded design without a
    # timestep of its own runs at the weld formulation's default step, which the JSON says.
    code, out, _ = run(["build", str(DEFAULT_TOML.parent / "single_axis.toml"), "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["mechanism_element"] is True and data["loop_elements"] == 0
    assert set(data["elastic_parts"]) == {"lever", "output"}
    welded = tmp_path / "welded.toml"
    # (welds need rigid parts: the first layout, models/yong2009_mixed.toml)
    welded.write_text(MIXED_TOML.read_text().replace('loops = "spring"', 'loops = "weld"'))
    code, out, _ = run(["build", str(welded), "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["loops"] == "weld" and data["timestep_limit"] == "weld formulation default"


def test_bad_design_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    # Lever hinges 10 mm thick against a 3 mm notch radius: t >= 2R is not a notch.
    text = re.sub(r"(?m)^t_hinge = [0-9.e-]+$", "t_hinge = 0.01", DEFAULT_TOML.read_text())
    assert "t_hinge = 0.01\n" in text
    bad.write_text(text)
    code, out, err = run(["statics", str(bad), "--json"], capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert "templates.axis.flexures.pivot@x_.thickness" in lines[0] and " m " in lines[0] + " "


def test_missing_file_exits_2(tmp_path, capsys):
    code, _, err = run(["modes", str(tmp_path / "none.toml")], capsys)
    assert code == 2
    assert "none.toml" in err


def test_bad_option_exits_2(capsys):
    code, _, err = run(["modes", str(DEFAULT_TOML), "-n", "0"], capsys)
    assert code == 2
    assert "-n" in err


def test_console_script_runs_without_traceback(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("plate_thickness = -1\n")
    proc = subprocess.run([sys.executable, "-m", "stagesim", "statics", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr
    assert "plate_thickness" in proc.stderr


def test_reproduce_sections_in_the_help_are_the_library_ones():
    # The CLI writes them out so that --help does not import the library; they must agree.
    from stagesim.cli import REPRODUCE_SECTIONS
    from stagesim.reproduce import SECTIONS

    assert REPRODUCE_SECTIONS == tuple(name for name, _ in SECTIONS)


@pytest.mark.parametrize("argv, option", [
    (["sweep", "--fmin-hz", "-5"], "--fmin-hz"),  # the library's key fmin_hz, reported as the option
    (["modes", "-n", "100000"], "-n"),  # more modes than the model has: refused, not capped
    (["scan", "--range-m", "-1e-6"], "--range-m"),  # a negative number with an exponent parses as a value
    (["drive", "loop", "--freq-hz", "-3"], "--freq-hz"),
])
def test_errors_name_the_option_the_user_typed(argv, option, capsys):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert err.startswith(f"stagesim: error: {option}: ") and err.count("\n") == 1, err


@pytest.mark.parametrize("argv, first", [
    (["reproduce", "--only", "bogus"], "--only: invalid choice: 'bogus'"),
    (["statics", "--voltage", "5"], "--voltage: unrecognized argument"),
    (["modes", "-n", "abc"], "-n: invalid int value: 'abc'"),
])
def test_usage_errors_name_the_option_first(argv, first, capsys):
    # Errors of the argument parser take the form of every other bad input: one line, the option first.
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"stagesim: error: {first}"), lines
