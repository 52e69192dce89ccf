"""Issue 13's goals on a bundled stage against its 3-D FEA: models/single_axis.toml.

The smallest bundled plate (7 mm thick, 92 k unknowns in the default 3-D mesh: about 30 s and 1.4 GB
with PARDISO) holds all three kinds of mode below 10 kHz (in plane, a platform tilt out of plane) and
a lever on notches. The goals (issue 13's acceptance): every in-plane mode below 10 kHz within 3 % of
the 3-D FEA, every out-of-plane one within 5 %, travel and k_s within 5 %, MAC of the first two modes at
least 0.95; measured with the default model (docs/model.md section 2.8): in plane -1.9 / +0.7 %, out of
plane -2.9 %, travel +0.5 %, k_s -1.6 %, MAC 1.000. With rigid parts the same check misses the in-plane
goal (+10.1 %), so the test sees what the elastic model does. Every number is predicted, none fitted."""

from pathlib import Path

import pytest

from stagesim.check import run_check
from stagesim.design import load_design
from stagesim.design.write import replace_key
from stagesim.stage import build_stage

DESIGN = Path(__file__).resolve().parents[1] / "models" / "single_axis.toml"


@pytest.fixture(scope="module")
def fea_cache(tmp_path_factory):
    return tmp_path_factory.mktemp("single_axis_fea")


@pytest.mark.slow
def test_default_model_meets_the_goals_and_rigid_parts_do_not(fea_cache):
    elastic = run_check(build_stage(load_design(DESIGN)), "3d", n_modes=8, cache_dir=fea_cache)
    assert elastic.max_in_plane_error_rel < 0.03, elastic.max_in_plane_error_rel
    assert elastic.max_out_of_plane_error_rel < 0.05, elastic.max_out_of_plane_error_rel
    in_band = [r for r in elastic.modes if r.in_band]
    assert len(in_band) == 3 and all(r.matched for r in in_band), [(r.label, r.fea_hz) for r in in_band]
    assert all(r.mac >= 0.95 for r in elastic.modes[:2]), [(r.label, r.mac) for r in elastic.modes[:2]]
    for row in elastic.statics.values():
        assert abs(row.travel_error_rel) < 0.05 and abs(row.ks_error_rel) < 0.05, row
    rigid = run_check(build_stage(replace_key(load_design(DESIGN), "simulation.parts", "rigid")), "3d", n_modes=8,
                      cache_dir=fea_cache)
    assert rigid.max_in_plane_error_rel > 0.05, rigid.max_in_plane_error_rel
