"""Cold condensation of a design's elastic parts with and without the congruent copies (model.md section 8).

    python scripts/bench_congruence.py [DESIGN] [--repeats R]

Prints one JSON object. Each run is a fresh process condensing every elastic part of the design into an
empty cache folder (:func:`stagesim.elastic.elastic_parts`), once with the congruent parts moved (the
default) and once with every part condensed on its own mesh (``move_congruent=False``), the two
alternating `repeats` times in this run; the ratio of the medians is the speed-up. Also reported: how
many parts each condenses, and the largest difference between the two results' stiffnesses (the
meshes' discretisation where the mesher does not make moved meshes, round-off where it does).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

_RUN = """
import json, sys, tempfile, time
import numpy as np
from stagesim.design import load_design
from stagesim.elastic import elastic_parts
from stagesim.layout import build_layout
layout = build_layout(load_design(sys.argv[1]))
with tempfile.TemporaryDirectory() as cache:
    t0 = time.perf_counter()
    parts = elastic_parts(layout, cache, move_congruent=sys.argv[2] == "moved")
    wall = time.perf_counter() - t0
    import os
    entries = len([f for f in os.listdir(cache) if f.endswith(".pkl")])
np.savez(sys.argv[3], **{name: p.stiffness for name, p in parts.items()})
print(json.dumps({"wall_s": wall, "parts": len(parts), "condensed": entries}))
"""


def _run(design: Path, mode: str, out: Path) -> dict:
    done = subprocess.run([sys.executable, "-c", _RUN, str(design), mode, str(out)], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def bench_congruence(design=None, repeats: int = 2) -> dict:
    import tempfile

    import numpy as np

    design = Path(design) if design else ROOT / "models" / "yong2009.toml"
    runs = {"moved": [], "condensed": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            for mode in runs:
                runs[mode].append(_run(design, mode, Path(tmp) / f"{mode}{k}.npz"))
        moved, own = np.load(Path(tmp) / "moved0.npz"), np.load(Path(tmp) / "condensed0.npz")
        diff = {name: float(np.abs(moved[name] - own[name]).max() / np.abs(own[name]).max()) for name in own.files}
    wall = {mode: statistics.median(r["wall_s"] for r in rs) for mode, rs in runs.items()}
    return {
        "design": str(design), "repeats": repeats,
        "cold_condensation_s": wall, "cold_condensation_s_all": {m: [r["wall_s"] for r in rs] for m, rs in runs.items()},
        "speedup": wall["condensed"] / wall["moved"],
        "parts": runs["moved"][0]["parts"],
        "condensed_parts": {mode: rs[0]["condensed"] for mode, rs in runs.items()},
        "stiffness_max_rel_difference": max(diff.values()) if diff else 0.0,
        "stiffness_rel_difference_by_part": diff,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("design", nargs="?", default=None)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args(argv)
    print(json.dumps(bench_congruence(args.design, args.repeats)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
