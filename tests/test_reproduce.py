"""`stagesim reproduce`: report and JSON from the same rows (fast sections only; the full chain runs in
`make demo`)."""

import json
import re

import pytest

from stagesim.cli import main

from conftest import DEFAULT_TOML


def test_report_numbers_equal_results_json(tmp_path, capsys):
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(tmp_path), "--only", "modes_statics", "--json"])
    assert code == 0
    data = json.loads((tmp_path / "results.json").read_text())
    rows = data["sections"]["modes_statics"]["rows"]
    report = (tmp_path / "report.md").read_text()
    for row in rows:
        line = next(l for l in report.splitlines() if l.startswith(f"| {row['quantity']} |"))
        shown = line.split("|")[3].strip()
        value = float(re.match(r"[-+0-9.e]+", shown).group())
        scale = {"µm": 1e6, "nm": 1e9}.get(shown.split()[-1], 1.0) if row["unit"] == "m" else 1.0
        expected = row["simulated"] * scale
        # The report prints 4 significant digits (3 decimals in um, 1 in nm): equal to the JSON at that
        # precision.
        assert value == pytest.approx(expected, rel=5e-4, abs=0.05)
    bounded = [r for r in rows if r["bound"]]
    assert bounded and all(r["within_bound"] for r in bounded)


def test_reproduce_bad_section_exits_2(tmp_path, capsys):
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(tmp_path), "--only", "nonsense"])
    assert code == 2


def test_reproduce_unwritable_out_exits_2(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["reproduce", str(DEFAULT_TOML), "--out", str(blocker / "sub"), "--only", "modes_statics"])
    assert code == 2
