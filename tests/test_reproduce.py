"""`stagesim reproduce`: report and JSON from the same rows, and the provenance of every row (fast sections
only; the full chain runs in `make demo`)."""

import json
import re
import shutil
import tomllib

import pytest

from stagesim.cli import main
from stagesim.reproduce import COUNTED, PROVENANCE, Row

from conftest import DEFAULT_TOML, MIXED_TOML, scripts_module

#: The sections cheap enough to run here (about 10 s together): modes and statics, and the two 20 Hz
#: hysteresis loops. They hold the fitted rows (the derivation's targets) and calibrated ones (Fig. 8).
CHEAP = ("modes_statics", "hysteresis")


def _run(design, out, sections=CHEAP) -> tuple[dict, str]:
    argv = ["reproduce", str(design), "--out", str(out)]
    for s in sections:
        argv += ["--only", s]
    assert main(argv) == 0
    return json.loads((out / "results.json").read_text()), (out / "report.md").read_text()


@pytest.fixture(scope="module")
def cheap_report(tmp_path_factory):
    """results.json and report.md of the cheap sections on the default stage, computed once."""
    return _run(DEFAULT_TOML, tmp_path_factory.mktemp("reproduce"))


def test_every_row_has_a_provenance_and_the_report_says_the_same(cheap_report):
    """No row lacks a provenance, and report.md states for each row what results.json does: the same keys
    section by section, the same provenance, the same simulated value at the printed precision and the same
    pass/miss; the summary lists exactly the predicted and paper-method rows in both, and the legend
    explains every provenance word. Why: the report is written from the JSON rows, and a reader of either
    must not be told something the other does not say."""
    data, report = cheap_report
    assert set(data["sections"]) == set(CHEAP)
    rows = [r for sec in data["sections"].values() for r in sec["rows"]]
    assert rows and all(r["provenance"] in PROVENANCE for r in rows)
    for word in PROVENANCE:
        assert f"* `{word}`: " in report and word in data["legend"]["provenance"]
    for name, sec in data["sections"].items():
        table = _table_after(report, f"## {sec['title']}")
        assert list(table) == [r["key"] for r in sec["rows"]], name
        for r in sec["rows"]:
            _check_row(table[r["key"]], r)
    summary = _table_after(report, "## Summary")
    counted = [r["key"] for r in rows if r["provenance"] in COUNTED]
    assert counted and list(summary) == counted == [r["key"] for r in data["summary"]["rows"]]
    for r in rows:
        if r["key"] in summary:
            _check_row(summary[r["key"]], r)
    assert data["summary"]["provenance_counts"] == {p: sum(r["provenance"] == p for r in rows) for p in PROVENANCE}


def test_fitted_rows_are_the_derivations_targets(cheap_report):
    """The rows labelled `fitted` are exactly the numbers scripts/derive_yong2009.py fits or bounds (its
    TARGETS, read from the script, not copied; the coupling bound lives in the frequency-response section,
    not run here), each compared with the paper's value that was fitted; the `calibrated` rows of these
    sections are the Fig. 8 loop widths of scripts/calibrate_hysteresis.py. The Fig. 4 twist is reported by
    the derivation, not fitted: predicted. Why: a prediction labelled fitted would hide a test of the
    model, and a fit labelled predicted would count a reproduction by construction as one."""
    derive = scripts_module("derive_yong2009")
    calibrate = scripts_module("calibrate_hysteresis")
    data, _ = cheap_report
    rows = {r["key"]: r for sec in data["sections"].values() for r in sec["rows"]}
    target_rows = {"first_mode_hz": "first_mode_x_hz", "travel_m": "travel_x_m",
                   "structure_stiffness_ratio": "stiffness_ratio_x"}
    assert set(derive.TARGETS) == set(target_rows), "a derivation target has no row mapped here"
    assert set(derive.WINDOWS) <= set(derive.TARGETS)
    fitted = {k for k, r in rows.items() if r["provenance"] == "fitted"}
    assert fitted == set(target_rows.values())
    for target, key in target_rows.items():
        assert rows[key]["paper"] == derive.TARGETS[target], key
    assert rows["lever_twist_x_hz"]["provenance"] == "predicted"
    assert rows["lever_twist_x_hz"]["paper"] == derive.TWIST_TARGETS["twist_hz"]
    calibrated = {k for k, r in rows.items() if r["provenance"] == "calibrated"}
    assert calibrated == {f"loop_width_{d}" for d in calibrate.TARGETS}
    for drive, width in calibrate.TARGETS.items():
        assert rows[f"loop_width_{drive}"]["paper"] == width


def test_first_layouts_rows_are_its_derivations_targets(tmp_path):
    """The first layout (models/yong2009_mixed.toml) keeps the labels of its own derivation
    (scripts/derive_yong2009_mixed.py): its TARGETS and its cross-axis inequality are `fitted`, the twist
    among them; the report says where the beam-hinge twist comes from."""
    derive = scripts_module("derive_yong2009_mixed")
    data, report = _run(MIXED_TOML, tmp_path / "out", ("modes_statics",))
    assert data["derived_from_paper"] is True
    rows = {r["key"]: r for r in data["sections"]["modes_statics"]["rows"]}
    target_rows = {"first_mode_hz": "first_mode_x_hz", "travel_m": "travel_x_m",
                   "structure_stiffness_ratio": "stiffness_ratio_x", "twist_hz": "lever_twist_x_hz",
                   "beam_hinge_twist_hz": None}
    assert set(derive.TARGETS) == set(target_rows)
    fitted = {k for k, r in rows.items() if r["provenance"] == "fitted"}
    assert fitted == {v for v in target_rows.values() if v} | {"cross_axis_x", "cross_axis_y"}
    for key in ("cross_axis_x", "cross_axis_y"):  # the fit's limit sits inside the paper's bound
        assert derive.CROSS_AXIS_LIMIT < rows[key]["paper"] and rows[key]["bound"] == "<"
    assert "beam hinges" in _section_text(report, "## Modes and statics")


def test_fatigue_safety_factor_is_a_predicted_row(cheap_report):
    """The fatigue safety factor is reported beside the yield one (issue 14), both predicted (the paper states
    no stress); only the yield factor has an acceptance (> 1, validation.md) and the fatigue one is below it
    (its strength is lower)."""
    rows = {r["key"]: r for r in cheap_report[0]["sections"]["modes_statics"]["rows"]}
    yield_, fatigue = rows["safety_factor_yield"], rows["safety_factor_fatigue"]
    assert yield_["provenance"] == fatigue["provenance"] == "predicted"
    assert yield_["passed"] is True and fatigue["acceptance"] is None
    assert 0 < fatigue["simulated"] < yield_["simulated"]


def test_another_design_has_no_fitted_rows(tmp_path):
    """Only the bundled reference stage was fitted and calibrated to the paper: the same file with one
    dimension changed (thicker beams) gets no fitted or calibrated row, and its report says why. Why: the
    labels describe where a design's numbers came from, not the row."""
    text = DEFAULT_TOML.read_text()
    changed = re.sub(r"(?m)^t_beam = .*$", "t_beam = 0.0007", text)
    assert changed != text
    design = tmp_path / "variant.toml"
    design.write_text(changed)
    data, report = _run(design, tmp_path / "out", ("modes_statics",))
    assert data["derived_from_paper"] is False
    assert {r["provenance"] for r in data["sections"]["modes_statics"]["rows"]} == {"predicted"}
    assert "not a bundled stage derived from this paper" in report
    # The same content elsewhere is the reference stage.
    copy = tmp_path / "copy.toml"
    shutil.copy(DEFAULT_TOML, copy)
    from stagesim.reproduce import is_reference_design

    assert is_reference_design(copy) and not is_reference_design(design)


def test_a_row_cannot_lack_a_provenance():
    """Row has no default provenance and refuses a word outside the legend."""
    with pytest.raises(TypeError):
        Row("k", "q", 1.0, 1.0, "-", "src")  # noqa
    with pytest.raises(ValueError, match="provenance"):
        Row("k", "q", 1.0, 1.0, "-", "src", "guessed")


def test_difference_is_signed_and_relative_to_the_paper():
    """(simulated - paper) / paper as the legend defines it: for a negative paper value (the IRC gain,
    -4410) a larger magnitude is +; dB rows and bounds carry no relative difference."""
    gain = Row("k", "q", -4410.0, -4626.5, "1/s", "s", "predicted")
    assert gain.relative_difference == pytest.approx(216.5 / 4410)
    assert Row("k", "q", 2730.0, 2734.0, "Hz", "s", "fitted").relative_difference == pytest.approx(4 / 2730)
    assert Row("k", "q", -35.0, -36.4, "dB", "s", "predicted").relative_difference is None
    assert Row("k", "q", 0.02, 0.015, "-", "s", "fitted", bound="<").relative_difference is None


def test_scans_report_the_stack_voltage_and_warn_outside_its_range(default_stage):
    """The scans section's stack voltage report on two real scans of the default stage: the paper's 15 um
    IRC + ff scan at 400 Hz stays inside 0 - 100 V; a 24 um one at 200 Hz (98 % of the travel, charge
    drive) goes below 0 V. The JSON holds each scan's range and the overall range per axis; the text states
    the range and a warning naming exactly the scan that left it (and not the other)."""
    import json as _json

    from stagesim.reproduce import scan_voltage_report
    from stagesim.scan.metrics import scan_metrics
    from stagesim.scan.rollout import ScanSettings, run_scan, stage_travel_m
    from stagesim.sweep import stage_plant

    vmin, vmax = (tomllib.loads(DEFAULT_TOML.read_text())["piezo"][k] for k in ("voltage_min", "voltage_max"))
    plant = stage_plant(default_stage)
    wide = 0.97 * stage_travel_m(default_stage, plant)["x"]
    scans = [(label, scan_metrics(run_scan(default_stage, ScanSettings(frequency_hz=f, periods=2, range_m=r),
                                           plant=plant)))
             for label, f, r in (("irc+ff 400 Hz", 400.0, 15e-6), ("irc+ff 200 Hz wide", 200.0, wide))]
    data, text = scan_voltage_report(scans)
    _json.dumps(data)
    ok, wide_m = scans[0][1], scans[1][1]
    assert not ok.voltage_out_of_range and wide_m.voltage_out_of_range_axes == ["x"]
    assert [e["label"] for e in data["scans"]] == ["irc+ff 400 Hz", "irc+ff 200 Hz wide"]
    assert [e["voltage_out_of_range_axes"] for e in data["scans"]] == [[], ["x"]]
    assert data["voltage_out_of_range"] is True and data["voltage_out_of_range_scans"] == ["irc+ff 200 Hz wide"]
    assert data["stack_voltage_min_v"]["x"] == wide_m.stack_voltage_min_v["x"] < vmin
    assert data["stack_voltage_max_v"]["x"] == max(m.stack_voltage_max_v["x"] for _, m in scans)
    assert data["scans"][1]["stack_voltage_limits_v"]["x"] == [vmin, vmax]
    assert f"x {data['stack_voltage_min_v']['x']:.2f} to " in text
    assert f"(amplifier range {vmin:g} to {vmax:g} V)" in text
    warning = text.split("**Warning**")[1]
    assert "in 1 of 2 scans" in warning and "irc+ff 200 Hz wide (x " in warning and "400 Hz" not in warning
    # Without the wide scan there is nothing to warn about.
    data, text = scan_voltage_report(scans[:1])
    assert data["voltage_out_of_range"] is False and "Warning" not in text


def test_hysteresis_section_reports_the_stack_voltage_of_its_loops(default_stage):
    """The hysteresis section's 20 Hz full-range loops (Fig. 8): under voltage drive the stack voltage spans
    exactly the amplifier's rails; under charge drive the rails bound the charge, and the voltage, which
    follows it through the dielectric hysteresis, goes below 0 V after the falling branch (docs/drive.md,
    Remanence; about -6 V here). The report states both ranges and warns for the charge drive only."""
    from stagesim.drive.loop import hysteresis_loop
    from stagesim.reproduce import loop_voltage_report

    loops = {d: hysteresis_loop(default_stage, d, 20.0, "x") for d in ("voltage", "charge")}
    stack = default_stage.stack_spec("x")
    data, text = loop_voltage_report(loops, stack)
    assert data["stack_voltage_limits_v"] == [stack.voltage_min, stack.voltage_max]
    assert data["stack_voltage_min_v"]["voltage"] == pytest.approx(stack.voltage_min, abs=1e-9)
    assert data["stack_voltage_max_v"]["voltage"] == pytest.approx(stack.voltage_max, abs=1e-9)
    assert data["stack_voltage_min_v"]["charge"] < stack.voltage_min - 1.0
    assert data["voltage_out_of_range_drives"] == ["charge"]
    assert "charge drive" in text.split("**Warning**")[1] and "voltage drive" not in text.split("**Warning**")[1]
    assert f"charge drive {data['stack_voltage_min_v']['charge']:.2f} to" in text


def test_reproduce_bad_section_exits_2(tmp_path, capsys):
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(tmp_path), "--only", "nonsense"])
    assert code == 2


def test_reproduce_unwritable_out_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(blocker / "sub"), "--only", "modes_statics"])
    assert code == 2


def _section_text(report: str, heading: str) -> str:
    start = report.index(heading)
    end = report.find("\n## ", start + 1)
    return report[start:end if end >= 0 else None]


def _table_after(report: str, heading: str) -> dict[str, dict[str, str]]:
    """The first table after `heading`: key (the `key` column) -> column name -> cell."""
    lines = [l for l in _section_text(report, heading).splitlines() if l.startswith("|")]
    def split(line):  # cells between unescaped pipes
        return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip()[1:-1])]

    header = split(lines[0])
    out = {}
    for line in lines[2:]:
        assert len(split(line)) == len(header), line
        cells = dict(zip(header, split(line)))
        out[cells["key"].strip("`")] = cells
    return out


def _check_row(cells: dict[str, str], row: dict) -> None:
    """A report row against its JSON row: provenance, pass/miss and the simulated value, which the report
    prints to 4 significant digits (3 decimals in um, 1 in nm)."""
    assert cells["provenance"] == row["provenance"], row["key"]
    assert cells["result"] == {None: "-", True: "pass", False: "**miss**"}[row["passed"]], row["key"]
    shown = cells["simulated"]
    value = float(re.match(r"[-+0-9.e]+", shown).group())
    scale = {"µm": 1e6, "nm": 1e9}.get(shown.split()[-1], 1.0) if row["unit"] == "m" else 1.0
    assert value == pytest.approx(row["simulated"] * scale, rel=5e-4, abs=0.05), row["key"]


@pytest.mark.slow
def test_scans_section_report_json_and_recording(tmp_path, capsys):
    """The scans section (24 scans, about a minute): report = JSON; the one-shot IRC + ff rows are labelled
    `paper method`, the refined ones `extension` and say in their note that the paper did not refine, the
    open-loop ones `predicted`; the refined IRC + ff rows meet the acceptance (<= 2 x Table III, < 2 % of
    13.5 um, open loop >= 5x) and are not implausibly good: the error is measured by the sensor, whose white
    noise (sensor.noise_rms of the design, 1 nm RMS) no feedforward removes, so each is at least 0.9 x that
    noise (0.9: the sample fluctuation of an RMS over >= 1000 samples is a few %; an error below the noise
    would mean the trials learned the reported scan's own noise, which their other seed forbids); the
    recording holds the four figure scans, each on its own timeline with its metrics
    equal to the JSON rows (1e-12 relative)."""
    from rerun.chunk import RrdReader

    rrd = tmp_path / "reproduce.rrd"
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(tmp_path), "--only", "scans", "--rrd", str(rrd)])
    assert code == 0
    data = json.loads((tmp_path / "results.json").read_text())
    sec = data["sections"]["scans"]
    rows = {r["key"]: r for r in sec["rows"]}
    voltage = sec["data"]["stack_voltage"]
    assert len(voltage["scans"]) == 16 and set(voltage["stack_voltage_min_v"]) == {"x", "y"}
    assert "Stack voltage over these scans" in (tmp_path / "report.md").read_text()
    table = _table_after((tmp_path / "report.md").read_text(), f"## {sec['title']}")
    assert list(table) == list(rows)
    for r in rows.values():
        _check_row(table[r["key"]], r)
        expected = ("extension" if "refined" in r["key"] else "paper method" if "irc+ff" in r["key"]
                    else "predicted")
        assert r["provenance"] == expected, r["key"]
        if expected == "extension":
            assert "the paper did not use" in r["note"], r["key"]
    noise = tomllib.loads(DEFAULT_TOML.read_text())["sensor"]["noise_rms"]
    for f in (100, 200, 300, 400):
        rms = rows[f"rms_irc+ff_refined_{f}_m"]
        assert 0.9 * noise <= rms["simulated"] <= 2 * rms["paper"] and rms["passed"]
        assert rows[f"percent_irc+ff_refined_{f}"]["simulated"] < 2.0
        assert rows[f"ratio_open_loop_irc+ff_refined_{f}"]["simulated"] >= 5.0
    docs = {}
    for chunk in RrdReader(rrd).stream().filter(content="/metrics/**"):
        rb = chunk.to_record_batch()
        text = next(c for c in rb.column_names if c.endswith("TextDocument:text"))
        docs[chunk.entity_path] = str(rb.column(text).flatten()[0])
    assert len(docs) == 4
    expected = {"/metrics/sim_time": rows["rms_irc+ff_400_m"]["simulated"],
                "/metrics/sim_time_400hz_refined": rows["rms_irc+ff_refined_400_m"]["simulated"],
                "/metrics/sim_time_400hz_open_loop": rows["rms_open-loop_400_m"]["simulated"]}
    for path, value in expected.items():
        logged = json.loads(docs[path].split("```json")[1].split("```")[0])["rms_error_m"]
        assert logged == pytest.approx(value, rel=1e-12)
