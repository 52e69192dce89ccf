"""Wall time of whole stagesim commands with spring elements and with the weld formulation (issue 15).

    python scripts/bench_commands.py [--design models/yong2009_mixed.toml] [--reproduce] [--out DIR]

Prints one JSON object. Each command runs as a user runs it (a subprocess of the installed ``stagesim``),
once on the design as it is ("spring": spring elements at the chosen timestep) and once on a copy whose
``[simulation]`` table selects ``loops = "weld"`` at 1 us (the formulation before issue 15), one after the
other in this run; the ratio weld / spring is the speed-up. ``stagesim reproduce`` (minutes) only with
``--reproduce``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

COMMANDS = {
    "sweep_noise": ["sweep", "{design}", "--method", "noise", "--json"],
    "scan_400hz_irc_ff": ["scan", "{design}", "--freq-hz", "400", "--controller", "irc+ff", "--json"],
}
REPRODUCE = {"reproduce": ["reproduce", "{design}", "--out", "{out}/reproduce-{variant}", "--json"]}


def weld_variant(design: Path, folder: Path) -> Path:
    """A copy of `design` with loops closed by welds at 1 us (``[simulation]`` replaced)."""
    from stagesim.design import design_from_dict, design_to_toml

    data = tomllib.loads(design.read_text())
    data.setdefault("simulation", {}).update({"loops": "weld", "timestep": 1e-6})
    path = folder / f"{design.stem}-weld.toml"
    path.write_text(design_to_toml(design_from_dict(data)))
    return path


def _run(args: list[str]) -> float:
    exe = Path(sys.executable).with_name("stagesim")
    t0 = time.perf_counter()
    done = subprocess.run([str(exe), *args], capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"stagesim {' '.join(args)} failed ({done.returncode}): {done.stderr.strip()[-500:]}")
    return wall


def bench_commands(design: Path, reproduce: bool = False, out: Path | None = None) -> dict:
    """Wall seconds per command and formulation, and the ratio weld / spring."""
    commands = dict(COMMANDS)
    if reproduce:
        commands.update(REPRODUCE)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        out = out or folder
        designs = {"spring": design, "weld": weld_variant(design, folder)}
        result = {}
        for name, template in commands.items():
            walls = {}
            for variant, path in designs.items():
                args = [a.format(design=path, out=out, variant=variant) for a in template]
                walls[variant] = _run(args)
            result[name] = {"wall_s": walls, "speedup_weld_over_spring": walls["weld"] / walls["spring"]}
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--design", default=str(ROOT / "models" / "yong2009_mixed.toml"),
                        help="design with rigid parts (welds need them; default: the first layout)")
    parser.add_argument("--reproduce", action="store_true", help="also time stagesim reproduce (minutes)")
    parser.add_argument("--out", default=None, help="folder for reproduce outputs (default: a temporary one)")
    args = parser.parse_args(argv)
    print(json.dumps(bench_commands(Path(args.design), args.reproduce, Path(args.out) if args.out else None),
                     indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
