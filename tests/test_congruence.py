"""Congruent elastic parts (stagesim.congruence): one part's condensation moved onto another's place.

The transformation is checked three ways: against the mesher where it makes moved meshes (the reference
stage's y lever, to round-off), by the rigid motions a moved condensation must leave free and reproduce
(exact for any mesh, and sensitive to the sign of the rotations under a mirror), and against a mirrored
part condensed on its own mesh (within the two meshes' difference).
"""

from __future__ import annotations

import dataclasses
import shutil

import numpy as np
import pytest

from stagesim.condensed import shift
from stagesim.congruence import CONGRUENCE_TOLERANCE, moved_condensation, rigid_move
from stagesim.design import load_design, replace_key
from stagesim.elastic import (CACHE_KIND, COUPLING, cache_folder, condensation_contents, elastic_parts, part_mesh,
                              part_nodes)
from stagesim.fea.cache import cache_key, entry_path, store_entry
from stagesim.fea.condense import condensed_part_stiffness
from stagesim.fea.model import FeaSettings
from stagesim.fea.profile import plate_profile
from stagesim.layout import build_layout

from conftest import DEFAULT_TOML, ROOT

AXIS_PARTS = ("drive_bar", "lever", "link", "guide_bar")


@pytest.fixture(scope="module")
def reference_layout():
    return build_layout(load_design(DEFAULT_TOML))


@pytest.fixture(scope="module")
def xytheta_layout():
    return build_layout(replace_key(load_design(ROOT / "models" / "xytheta.toml"), "simulation.parts", "elastic"))


def _entry(part):
    return part.stiffness, part.mean_motion, part.centre, part.interior_compliance


def _direct(layout, part: str):
    """The part condensed on its own mesh (what it would be without the congruence)."""
    nodes = part_nodes(layout, part)
    kinds = {f.name: f.kind for f in layout.flexures}
    settings = FeaSettings(analysis="3d", mesh=part_mesh(layout.design.simulation.part_mesh_refinement))
    return condensed_part_stiffness(plate_profile(layout), part, {n.name: n.point for n in nodes}, settings,
                                    coupling={n.name: COUPLING[kinds[n.flexure]] for n in nodes})


def test_the_y_axis_is_the_x_axis_turned_by_90_degrees(reference_layout):
    contents = condensation_contents(reference_layout)
    for name in AXIS_PARTS:
        move = rigid_move(contents[f"x_{name}"], contents[f"y_{name}"])
        assert move is not None and not move.mirror, name
        # (x, y) -> (-y, x) about the stage centre, to the placements' round-off.
        assert np.abs(move.rotation - [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]).max() < 1e-15
        assert np.abs(move.translation).max() < 1e-15
    assert rigid_move(contents["x_lever"], contents["x_link"]) is None
    assert rigid_move(contents["x_lever"], contents["platform"]) is None


def test_congruence_is_within_the_tolerance_and_the_notch_dimensions(reference_layout):
    contents = condensation_contents(reference_layout)
    regions = contents["y_lever"][0]
    i = next(k for k, r in enumerate(regions) if r.outline)
    j = next(k for k, r in enumerate(regions) if r.notch is not None)

    def with_region(k, region):
        return (regions[:k] + (region,) + regions[k + 1:], *contents["y_lever"][1:])

    def shifted(d):
        (x, y), *rest = regions[i].outline
        return with_region(i, dataclasses.replace(regions[i], outline=((x + d, y), *rest)))

    assert rigid_move(contents["x_lever"], shifted(0.01 * CONGRUENCE_TOLERANCE)) is not None
    assert rigid_move(contents["x_lever"], shifted(1e-9)) is None  # 1 nm: another part
    thinner = dataclasses.replace(regions[j].notch, thickness=regions[j].notch.thickness * (1.0 - 1e-12))
    assert rigid_move(contents["x_lever"], with_region(j, dataclasses.replace(regions[j], notch=thinner))) is None


def test_a_moved_condensation_is_the_condensation_of_the_moved_mesh(reference_layout):
    # On the reference stage the mesher makes the y lever's mesh the x lever's turned (measured: the two
    # condensations agree to 5e-14 of the largest entry): the moved x lever must then be the directly
    # condensed y lever to round-off (a wrong sign or order of any block would show at order 1).
    parts = elastic_parts(reference_layout)
    direct = _direct(reference_layout, "y_lever")
    contents = condensation_contents(reference_layout)
    K, A, c, Ci = moved_condensation(_entry(parts["x_lever"]),
                                     rigid_move(contents["x_lever"], contents["y_lever"]))
    for got, want in ((K, direct.K), (A, direct.mean_motion), (Ci, direct.interior_compliance)):
        assert np.abs(got - want).max() < 1e-11 * np.abs(want).max()
    assert np.abs(c - np.asarray(direct.centre)).max() < 1e-15
    # ... and it is what the model uses for the y lever; without the congruent copies the y lever is the
    # directly condensed one (the same condensation of the same mesh; to round-off, as its cache entry
    # may come from an earlier version of the assembly: 4e-14 apart, docs/fea.md).
    assert np.array_equal(parts["y_lever"].stiffness, K)
    own = elastic_parts(reference_layout, move_congruent=False)
    assert np.abs(own["y_lever"].stiffness - direct.K).max() < 1e-12 * np.abs(direct.K).max()
    assert np.array_equal(own["x_lever"].stiffness, parts["x_lever"].stiffness)


def _rigid_motions(part):
    """(6n, 6): each node's motion under the six unit rigid motions about the world origin."""
    return np.vstack([shift(np.asarray(n.point)) for n in part.nodes])


def test_a_mirrored_condensation_leaves_the_rigid_motions_free(xytheta_layout):
    # xytheta's theta lever is the x lever mirrored. A condensation of a free part stores no energy in a
    # rigid motion of its nodes and its mean motion is that rigid motion: both must hold for the moved
    # one, at its own nodes. Under a mirror the rotations turn over (axial vectors); moving them as plain
    # vectors breaks both by order 1, which the second half shows.
    contents = condensation_contents(xytheta_layout)
    move = rigid_move(contents["x_lever"], contents["theta_lever"])
    assert move is not None and move.mirror
    parts = elastic_parts(xytheta_layout)
    theta = parts["theta_lever"]
    X = _rigid_motions(theta)
    scale = np.abs(theta.stiffness).max() * np.abs(X).max()
    assert np.abs(theta.stiffness @ X).max() < 1e-8 * scale
    assert np.abs(theta.mean_motion @ X - shift(np.asarray(theta.centre))).max() < 1e-9

    K = parts["x_lever"].stiffness
    N = np.zeros((6, 6))
    N[:3, :3] = N[3:, 3:] = move.rotation  # wrong: the rotations moved as polar vectors
    T = np.kron(np.eye(K.shape[0] // 6), N)
    assert np.abs(T @ K @ T.T @ X).max() > 1e-3 * scale


@pytest.mark.slow
def test_a_mirrored_condensation_is_within_the_meshes_difference_of_its_own(xytheta_layout):
    # Mirrored, the mesher makes another mesh: the moved and the directly condensed theta lever differ by
    # the two meshes' discretisation (measured 7.6e-4 of the largest entry of K, 2.4e-3 of the mean
    # motion's); the bounds are those with a margin of about 2, and the effect on xytheta's first 12 modes
    # is 4e-5 at most (docs/model.md section 8).
    theta = elastic_parts(xytheta_layout)["theta_lever"]
    direct = _direct(xytheta_layout, "theta_lever")
    assert np.abs(theta.stiffness - direct.K).max() < 2e-3 * np.abs(direct.K).max()
    assert np.abs(theta.mean_motion - direct.mean_motion).max() < 5e-3 * np.abs(direct.mean_motion).max()


def test_a_moved_part_is_moved_whatever_the_cache_holds(reference_layout, tmp_path):
    # Which parts are moved copies follows from the layout alone: an entry under the y lever's own key
    # (here a wrong one, planted) is never read, so a design's model does not depend on what was
    # condensed before.
    parts = elastic_parts(reference_layout)  # the default cache: condensed once per machine
    contents = condensation_contents(reference_layout)
    for name in ("platform",) + tuple(f"x_{p}" for p in AXIS_PARTS):
        src = entry_path(cache_folder(), CACHE_KIND, cache_key(CACHE_KIND, *contents[name]))
        shutil.copy(src, entry_path(tmp_path, CACHE_KIND, cache_key(CACHE_KIND, *contents[name])))
    wrong = tuple(np.zeros_like(np.asarray(a)) for a in _entry(parts["x_lever"]))
    store_entry(tmp_path, CACHE_KIND, cache_key(CACHE_KIND, *contents["y_lever"]), wrong)
    again = elastic_parts(reference_layout, tmp_path)
    assert np.array_equal(again["y_lever"].stiffness, parts["y_lever"].stiffness)
    assert np.abs(again["y_lever"].stiffness).max() > 0.0
