"""A regular (non-editable) wheel of stagesim works outside the source tree.

The wheel is built from this checkout by scikit-build-core (the real CMake build of both plugins) into a
temporary folder and unpacked with ``pip install --target``; a Python started with ``-S`` (no site
initialisation, so the editable install's finder is not loaded) and a working directory outside the
repository imports that copy. It must find the bundled default stage inside the package, load both
compiled plugins through the ``mujoco.plugins`` entry point, and run a command on the default stage.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("wheel")
    pip = [sys.executable, "-m", "pip"]
    subprocess.run([*pip, "wheel", str(ROOT), "--no-build-isolation", "--no-deps", "-q", "-w", str(tmp / "dist"),
                    f"--config-settings=build-dir={tmp / 'build'}"], check=True, capture_output=True)
    wheel = next((tmp / "dist").glob("stagesim-*.whl"))
    subprocess.run([*pip, "install", "--no-deps", "-q", "--target", str(tmp / "site"), str(wheel)], check=True,
                   capture_output=True)
    return tmp / "site"


def _run(site: Path, code: str, cwd: Path) -> str:
    # -S: no site-packages processing, hence no editable finder; the dependencies come from the venv.
    path = f"{site}:{sysconfig.get_paths()['purelib']}:{sysconfig.get_paths()['platlib']}"
    # The condensed elastic parts' cache of the test session (conftest.py: in the checkout), not the user's.
    env = {"PYTHONPATH": path, "MPLBACKEND": "Agg", "STAGESIM_CACHE": os.environ["STAGESIM_CACHE"]}
    out = subprocess.run([sys.executable, "-S", "-c", code], cwd=cwd, env=env,
                         check=True, capture_output=True, text=True)
    return out.stdout


@pytest.mark.slow
def test_wheel_finds_the_default_stage_and_loads_the_plugins(installed, tmp_path):
    code = (
        "import json, mujoco, stagesim, stagesim.cli as c\n"
        "from stagesim.plugins import library_path\n"
        "from stagesim.drive.assembly import build_driven_model\n"
        "from stagesim.stage import load_stage\n"
        "p = c.default_design_path()\n"
        "sm = build_driven_model(load_stage(p), 'irc+ff', 'charge')\n"
        "print(json.dumps({'module': stagesim.__file__, 'design': str(p), 'exists': p.is_file(),\n"
        "                  'libraries': [str(library_path(k)) for k in ('irc', 'piezo', 'flexure')],\n"
        "                  'nplugin': sm.model.nplugin}))\n"
    )
    out = json.loads(_run(installed, code, tmp_path))
    assert out["module"].startswith(str(installed))
    assert out["design"] == str(installed / "stagesim" / "models" / "yong2009.toml") and out["exists"]
    assert all(lib.startswith(str(installed)) for lib in out["libraries"])
    # a drive and a controller per axis, and the one stiffness element of the elastic mechanism
    assert out["nplugin"] == 4 + 1


@pytest.mark.slow
def test_wheel_runs_statics_on_the_default_stage(installed, tmp_path):
    """``stagesim statics --json`` without a design argument, from the installed copy: the same numbers
    as from the source tree (same code, same design file), 24.49 um of travel on x (validation.md). The
    installed copy reads the test session's cache of condensed parts (the same content keys)."""
    code = "import sys; from stagesim.cli import main; sys.exit(main(['statics', '--json']))"
    out = json.loads(_run(installed, code, tmp_path))
    ref = json.loads(subprocess.run([sys.executable, "-m", "stagesim", "statics", "--json"], cwd=ROOT, check=True,
                                    capture_output=True, text=True).stdout)
    assert out == ref
    assert out["travel_m"]["x"] == pytest.approx(24.49e-6, rel=1e-3)
