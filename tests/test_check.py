"""``stagesim check``: the lumped model against the FEA of the same plate (issue 13, item 3).

The default stage with rigid lumped parts (``simulation.parts = "rigid"`` where the design has that key)
against coarse 2-D FEAs (4 quadratic triangles across each throat and leaf, 3 mm in the parts: 52 k
unknowns, about 10 s per analysis on the project's 2-core machine); the four FEA runs are shared through
one cache folder, so the CLI tests read them back. Tolerances come from measurements on this mesh
(quoted in each test) and from docs/fea.md (default meshes); the 3-D check is slow-marked.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np
import pytest

from stagesim.check import (
    clusters, compare, fea_part_motions, lumped_part_motions, mode_mac, pair_modes, reference_analyses, run_check,
    subspace_mac, weighted_mac,
)
from stagesim.exceptions import InputError
from stagesim.modes import compute_modes
from stagesim.stage import build_stage
from stagesim.statics import compute_statics

from conftest import MIXED_TOML

COARSE = {"elements_across": 4, "part_size": 3e-3}
COARSE_ARGS = ["--elements-across", "4", "--part-size", "3e-3"]


def rigid_design(design):
    """The design with rigid lumped parts (the model the first layout's dimensions were fitted with)."""
    sim = design.simulation
    if hasattr(sim, "parts"):
        design = dataclasses.replace(design, simulation=dataclasses.replace(sim, parts="rigid"))
    return design


@pytest.fixture(scope="module")
def stage(mixed_design):
    return build_stage(rigid_design(mixed_design))


@pytest.fixture(scope="module")
def lumped(stage):
    return compute_modes(stage.model, stage.linear, 12), compute_statics(stage)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("fea-cache")


@pytest.fixture(scope="module")
def fea_same(stage, cache):
    """The two coarse 2-D FEA results of the same-material check (as run_check makes them)."""
    from stagesim.fea.model import FeaSettings
    from stagesim.fea.run import run_fea

    out = {}
    for a in reference_analyses("2d"):
        s = FeaSettings(analysis=a, n_modes=12)
        s = dataclasses.replace(s, mesh=dataclasses.replace(s.mesh_settings, **COARSE))
        out[a] = run_fea(stage.layout, s, ("modes", "statics"), cache_dir=cache)
    return out


@pytest.fixture(scope="module")
def same(stage, cache, fea_same):
    """Same-material FEA parts: the lumped model's rigid-part error shows."""
    return run_check(stage, "2d", mesh=COARSE, cache_dir=cache)


@pytest.fixture(scope="module")
def rigid(stage, cache):
    """FEA parts 1000x stiffer (the lumped model's assumption)."""
    return run_check(stage, "2d", mesh=COARSE, part_modulus_factor=1000.0, cache_dir=cache)


# ------------------------------------------------------------------------------ part motions, MAC


def test_part_motions_carry_the_whole_kinetic_energy(stage, lumped):
    """With rigid parts, 1/2 sum_p r_p^T M_p r_p of each mass-normalised mode is 1/2 (phi^T M phi = 1).

    An identity of the reduction: every body with mass belongs to a moving part and moves rigidly with it,
    so the part motions and the 6x6 part mass matrices reproduce the mode's kinetic energy exactly (to
    round-off, 1e-9 relative). A wrong Jacobian row, a dropped body or a wrong inertia transform breaks it.
    """
    modes, _ = lumped
    pm = lumped_part_motions(stage, modes)
    assert "frame" not in pm.parts and stage.mechanism.platform in pm.parts
    for i in range(len(modes.modes)):
        e = sum(pm.motions[i, k] @ pm.mass[k] @ pm.motions[i, k] for k in range(len(pm.parts)))
        assert 0.5 * e == pytest.approx(0.5, rel=1e-9)


def test_weighted_mac_is_scale_and_sign_free_and_uses_the_metric():
    W = np.diag([1.0, 4.0])
    a = np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 1.0]])
    b = np.array([[-3.0, 0.0], [1.0, 1.0]])
    mac = weighted_mac(a, b, W)
    assert mac[0, 0] == pytest.approx(1.0) and mac[1, 0] == pytest.approx(0.0)
    # (a^T W b)^2 / (a^T W a b^T W b) with a = (2, 1), b = (1, 1): (2 + 4)^2 / ((4 + 4)(1 + 4)) = 0.9
    assert mac[2, 1] == pytest.approx(0.9)
    # (1, 1) and (1, -1) are orthogonal unweighted, not in W: (1 - 4)^2 / (5 * 5).
    assert weighted_mac(np.array([[1.0, 1.0]]), np.array([[1.0, -1.0]]), W)[0, 0] == pytest.approx(9.0 / 25.0)


def test_subspace_mac_ignores_the_directions_inside_a_pair():
    # A degenerate pair: any rotation of the two shapes inside their span is as good a pair of modes. Its
    # subspace MAC is 1 whatever the rotation, while the mode-by-mode MAC follows the angle (cos^2).
    rng = np.random.default_rng(3)
    B = rng.normal(size=(5, 5))
    W = B @ B.T + 5.0 * np.eye(5)
    A = rng.normal(size=(2, 5))
    angle = 0.7
    rot = np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    assert subspace_mac(A, rot @ A, W) == pytest.approx(1.0, abs=1e-12)
    assert weighted_mac(A[:1], (rot @ A)[:1], W)[0, 0] < 0.99
    # One mode: it is the MAC; a shape out of the span lowers it.
    assert subspace_mac(A[:1], A[1:], W) == pytest.approx(weighted_mac(A[:1], A[1:], W)[0, 0], rel=1e-12)
    other = np.vstack([A[0], A[1] + 3.0 * rng.normal(size=5)])
    assert subspace_mac(A, other, W) < 0.9


def test_clusters_group_near_equal_frequencies():
    assert clusters([100.0, 100.01, 150.0, 200.0, 200.3, 200.5]) == [[0, 1], [3, 4, 5]]
    assert clusters([100.0, 110.0]) == []
    assert clusters([100.0, 100.0 * (1 + 2.5e-3)]) == []


def test_pairing_is_one_to_one_and_drops_weak_pairs():
    mac = np.array([[0.9, 0.8], [0.85, 0.1], [0.2, 0.3]])
    # Greedy would give row 0 -> 0 and row 1 nothing good; the assignment maximises the total.
    assert pair_modes(mac) == [1, 0, None]
    assert pair_modes(mac, mac_min=0.85) == [None, 0, None]  # 0 -> 1 (0.8) is below the threshold
    assert pair_modes(np.zeros((0, 3))) == []


def test_fea_motions_are_moved_to_the_lumped_centres():
    """A pure rotation theta_z about the FEA's point c_F is, at c_p = c_F + d, u = theta x d."""
    from stagesim.fea.modal import FeaMode, FeaModes

    r = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    mode = FeaMode(0, 1.0, "p rz", {"p": 1.0}, {"p": r}, 0.0, 1.0)
    modes = FeaModes((mode,), "plane_stress", 10, 0.0, (("p", (1.0, 0.0, 0.0)),))
    out = fea_part_motions(modes, ("p",), np.array([[1.0, 0.5, 0.0]]))
    np.testing.assert_allclose(out[0, 0], [-1.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # (0,0,2) x (0,0.5,0)


def test_results_cached_without_reference_points_still_compare():
    """FeaModes pickled before it kept its reference points read back with ``references == ()`` (a class
    default), and their motions are then taken as they are (no shift), with a note in the check."""
    import pickle

    from stagesim.fea.modal import FeaMode, FeaModes

    r = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    modes = FeaModes((FeaMode(0, 1.0, "p rz", {"p": 1.0}, {"p": r}, 0.0, 1.0),), "plane_stress", 10, 0.0,
                     (("p", (1.0, 0.0, 0.0)),))
    del modes.__dict__["references"]  # as an entry written by the older class
    old = pickle.loads(pickle.dumps(modes))
    assert old.references == () and old.reference_points() == {}
    np.testing.assert_allclose(fea_part_motions(old, ("p",), np.array([[1.0, 0.5, 0.0]]))[0, 0], r)


def test_reference_analyses():
    assert reference_analyses("2d") == ("plane_stress", "plane_strain")
    assert reference_analyses("3d") == ("3d",)
    assert reference_analyses("3d", bounds=True) == ("3d", "plane_stress", "plane_strain")
    with pytest.raises(InputError, match=r"^reference: unknown FEA reference '4d'"):
        reference_analyses("4d")


# --------------------------------------------------------------------------- the default stage, 2-D


def test_json_has_every_key(same):
    out = same.to_json()
    json.dumps(out, allow_nan=False)  # strict JSON: no NaN or infinity anywhere
    assert out["reference"] == "2d" and out["analyses"] == ["plane_stress", "plane_strain"]
    assert out["max_in_plane_error_rel"] == pytest.approx(max(abs(m["error_rel"]) for m in out["modes"]))
    assert out["modes"] and out["unmatched"] == []
    for m in out["modes"]:
        for key in ("index", "label", "plane", "lumped_hz", "fea_hz", "error_rel", "mac", "fea_label",
                    "lumped_platform_direction_deg", "fea_platform_direction_deg", "in_band"):
            assert key in m, key
        assert m["plane"] == "in-plane"
        assert set(m["bounds"]) == {"plane_stress", "plane_strain"}
        for b in m["bounds"].values():
            assert {"fea_hz", "error_rel", "mac", "fea_index"} <= set(b)
        assert m["error_rel"] == pytest.approx((m["lumped_hz"] - m["fea_hz"]) / m["fea_hz"], rel=1e-12)
        assert m["fea_hz"] == pytest.approx(0.5 * sum(b["fea_hz"] for b in m["bounds"].values()), rel=1e-12)
    assert set(out["statics"]) == {"x", "y"}
    for ax in out["statics"].values():
        for key in ("travel_error_rel", "ks_error_rel", "travel_lumped_m", "travel_fea_m", "ks_lumped_n_per_m",
                    "ks_fea_n_per_m", "cross_axis_ratio_lumped", "cross_axis_ratio_fea"):
            assert key in ax, key
    assert set(out["fea"]) == {"plane_stress", "plane_strain"} and out["fea"]["plane_stress"]["n_dofs"] > 10_000


def test_only_in_plane_lumped_modes_are_rows_against_2d(same, lumped):
    """The 2-D reference has no out-of-plane modes: the lumped platform z, lever twist and tilt modes are
    not rows. Default stage (lumped, 12 modes): in-plane are 0 platform y, 1 platform x, 3 yaw, 7 and 8
    the levers in-plane (docs/fea.md table)."""
    modes, _ = lumped
    assert [r.index for r in same.modes] == [0, 1, 3, 7, 8]
    assert all("twist" not in modes.modes[r.index].label and "tilt" not in modes.modes[r.index].label
               for r in same.modes)


def test_the_first_two_modes_pair_with_the_fea_first_two(same, stage, lumped, fea_same):
    """Lumped modes 0 and 1 pair with FEA modes 0 and 1 of both bounds, MAC >= 0.9, not swapped.

    Measured (coarse mesh): both models mix x and y into directions near +-45 deg, lumped 49.3 / -41.0
    deg, FEA 49.8 / -40.2 deg (plane stress; test_fea_stage measures 49.9 / -40.2 at the default mesh);
    MAC 0.998 (parts' in-plane rigid motion, energy weighted). The crossed pairs (lumped 0 with FEA 1)
    have MAC < 0.05 (measured < 1e-3): the mixing angle is the same in both models, so the pairing is
    not an accident of near-equal frequencies.
    """
    r0, r1 = same.modes[0], same.modes[1]
    assert (r0.index, r1.index) == (0, 1)
    for a in ("plane_stress", "plane_strain"):
        assert (r0.bound(a).fea_index, r1.bound(a).fea_index) == (0, 1)
        assert r0.bound(a).mac >= 0.9 and r1.bound(a).mac >= 0.9
    assert r0.mac >= 0.9 and r1.mac >= 0.9
    for r in (r0, r1):
        assert abs(r.lumped_platform_direction_deg - r.fea_platform_direction_deg) < 5.0
    assert abs(abs(r0.lumped_platform_direction_deg - r1.lumped_platform_direction_deg) - 90.0) < 10.0
    # The crossed pairs, from the same (cached) FEA results.
    modes, _ = lumped
    pm = lumped_part_motions(stage, modes)
    for a, res in fea_same.items():
        mac = mode_mac(pm, res.modes, 2, [0, 1])
        assert mac[0, 1] < 0.05 and mac[1, 0] < 0.05, (a, mac[:, :2])
        assert mac[0, 0] == pytest.approx(r0.bound(a).mac, rel=1e-12)


def test_same_material_parts_show_the_rigid_part_error(same):
    """FEA parts of the plate's own material: the lumped model (rigid parts) is 10-16 % too high in plane.

    Measured on this mesh against the 2-D mean: +13.4, +13.5, +10.4, +15.7, +15.4 % (platform y, x, yaw,
    levers); plane stress +7.3 .. +19.0 % lower/higher than plane strain by 5-6 points (docs/fea.md,
    default mesh: plane stress 12-16 %, plane strain 7-11 %; issue 13: about 15 % and 10 %). Band
    [+7, +20] % for every row; plane stress always further than plane strain (it is the softer bound).
    k_s: measured +32.6 % (docs/fea.md: 26-41 %), band [+20, +45] %; travel +8.9 % (docs: 8-12 %),
    band [+5, +13] %.
    """
    for r in same.modes:
        assert 0.07 <= r.error_rel <= 0.20, (r.label, r.error_rel)
        assert r.bound("plane_stress").error_rel > r.bound("plane_strain").error_rel > 0.0
        assert r.mac >= 0.95  # measured 0.983 (levers) .. 0.999
    assert 0.10 <= same.max_in_plane_error_rel <= 0.20
    for ax in same.statics.values():
        assert 0.20 <= ax.ks_error_rel <= 0.45, ax
        assert 0.05 <= ax.travel_error_rel <= 0.13, ax


def test_rigid_fea_parts_bring_the_errors_down(rigid, same):
    """Parts 1000x stiffer in the FEA: the lumped model's error is that its parts are not rigid.

    Measured on this mesh: against plane stress every in-plane mode within 1.0 % (+0.91, +0.97, -1.00,
    -0.45, -0.48 %; docs/fea.md, default mesh: 0.4-1.0 %; issue 13: about 1 %): bound 1.5 %. Plane
    strain is 3-7 % stiffer (the notch hinges of a 12.8 mm plate are nearer plane strain), so the 2-D
    mean is 1.2-3.9 % above the lumped model (largest: yaw, -3.88 %): bound 5 %, against 10-16 % with
    the plate's own material (at least three times smaller). MAC 0.9999 (bound 0.999). k_s within 1.3 %
    of plane stress (measured +1.29 %, bound 2.5 %).
    """
    for r in rigid.modes:
        assert abs(r.bound("plane_stress").error_rel) <= 0.015, (r.label, r.bound("plane_stress").error_rel)
        assert r.mac >= 0.999
    assert rigid.max_in_plane_error_rel <= 0.05
    assert rigid.max_in_plane_error_rel < same.max_in_plane_error_rel / 3.0
    assert rigid.part_modulus_factor == 1000.0 and same.part_modulus_factor == 1.0
    for ax in rigid.statics.values():
        assert abs(ax.bounds["plane_stress"]["ks_error_rel"]) <= 0.025, ax


def test_compare_needs_the_reference_analyses(stage, lumped, fea_same):
    modes, statics = lumped
    with pytest.raises(InputError, match=r"^fea: the 3d reference needs the 3d FEA"):
        compare(stage, modes, statics, fea_same, "3d")
    with pytest.raises(InputError, match=r"^band_hz: must be > 0 Hz"):
        compare(stage, modes, statics, fea_same, "2d", band_hz=0.0)


def test_the_band_limits_the_summary(stage, lumped, fea_same, same):
    """Rows above band_hz stay in the table but leave the summary: with a 5 kHz band only the platform
    modes (2.7, 2.7, 4.7 kHz) count, not the levers (6.9 kHz)."""
    modes, statics = lumped
    narrow = compare(stage, modes, statics, fea_same, "2d", band_hz=5e3)
    assert [r.index for r in narrow.modes] == [r.index for r in same.modes]
    counted = [abs(r.error_rel) for r in narrow.modes if r.lumped_hz <= 5e3]
    assert len(counted) == 3 and narrow.max_in_plane_error_rel == pytest.approx(max(counted))
    assert narrow.max_in_plane_error_rel < same.max_in_plane_error_rel


# ------------------------------------------------------------------------------------------------ CLI


def _cli(argv, capsys=None):
    """Exit code of ``stagesim check ARGV`` as the CLI's main() maps it (0 / 2 for bad input / 1)."""
    import sys

    from stagesim.cli_check import add_check_parser
    from stagesim.exceptions import StagesimError

    parser = argparse.ArgumentParser(prog="stagesim")
    sub = parser.add_subparsers(dest="command", required=True)
    add_check_parser(sub)
    try:
        args = parser.parse_args(["check", *argv])
        args.argv = ["check", *argv]  # as stagesim.cli.main sets it (the recording's command line)
        return args.func(args)
    except SystemExit as err:  # argparse: bad choice or type
        return err.code
    except InputError as err:
        print(f"stagesim: error: {err}", file=sys.stderr)
        return 2
    except StagesimError as err:
        print(f"stagesim: internal error: {err}", file=sys.stderr)
        return 1


def test_cli_json_and_figure(cache, same, tmp_path, capsys):
    """The CLI's JSON is the library's (read back from the shared cache) and --plot writes the figure."""
    fig = tmp_path / "check.png"
    rc = _cli([str(MIXED_TOML), *COARSE_ARGS, "--cache-dir", str(cache), "--json", "--plot", str(fig)])
    captured = capsys.readouterr()
    assert rc == 0 and captured.err == ""  # --json: no progress
    out = json.loads(captured.out)
    assert out["design"].endswith("yong2009_mixed.toml")
    for key in ("reference", "modes", "max_in_plane_error_rel", "statics"):
        assert key in out
    assert out["fea"]["plane_stress"]["cached"] and out["fea"]["plane_strain"]["cached"]
    assert [m["fea_hz"] for m in out["modes"]] == pytest.approx([r.fea_hz for r in same.modes], rel=1e-12)
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and fig.stat().st_size > 10_000


def test_cli_table_and_progress(cache, capsys):
    rc = _cli([str(MIXED_TOML), *COARSE_ARGS, "--cache-dir", str(cache)])
    captured = capsys.readouterr()
    assert rc == 0
    assert "stagesim check: plane_stress done: from the cache" in captured.err
    lines = captured.out.splitlines()
    assert lines[0].startswith("stagesim check ") and "reference 2d" in lines[0]
    assert any(line.split()[:3] == ["0", "platform", "y"] for line in lines)
    assert any(line.startswith("max |error| in plane") for line in lines)
    assert any(line.startswith("x k_s [N/um]") for line in lines)


# ------------------------------------------------------------------------------------- recording

def _displacement(path, root, body, verts, timeline, frame):
    """The displacement of `verts` (rest world [m]) of `body` under `root` at `frame` of `timeline`, in
    the view (exaggerated) [m]."""
    from rrd_read import vec_column
    from stagesim.recording.scene import quat_rotate

    t, _ = vec_column(path, f"{root}/{body}", "Transform3D:translation", timeline)
    q, _ = vec_column(path, f"{root}/{body}", "Transform3D:quaternion", timeline)
    quat = q[frame, [3, 0, 1, 2]].astype(float)
    return quat_rotate(np.broadcast_to(quat, (len(verts), 4)), verts) + t[frame] - verts


@pytest.fixture(scope="module")
def check_rrd(tmp_path_factory, stage, same):
    """The same-material check recorded (stagesim check --rrd), 24 frames per period."""
    rr = pytest.importorskip("rerun")
    from stagesim import recording as srec

    path = tmp_path_factory.mktemp("check-rec") / "check.rrd"
    rr.set_strict_mode(True)  # a bad Rerun call raises instead of dropping data
    try:
        context = srec.recording_context(stage, MIXED_TOML, argv=["check", "--rrd", str(path)])
        with srec.open_recording("check", context, rrd=path) as rec:
            srec.log_check(rec, stage, same, frames=24)
    finally:
        rr.set_strict_mode(False)
    return path


def test_a_check_recording_animates_each_lumped_mode_beside_its_fea_mode(check_rrd, stage, same):
    """Every compared row has its timeline with both copies moving; at a quarter period the platform of
    each in-plane platform mode moves in the direction the check reports for its model (lumped and FEA:
    e.g. 49.3 and 49.8 deg for the first mode on this mesh), and the two copies the same way round (the
    FEA shape's sign follows the lumped one's)."""
    from rrd_read import entities, static_text
    from stagesim import recording as srec

    table = static_text(check_rrd, "/check/table")
    assert {"/world/stage/platform", "/world/fea/platform", "/world/labels", "/check/current"} <= entities(check_rrd)
    geo = srec.stage_geometry(stage.model)
    verts = geo.body_vertices("platform")
    for row in same.modes:
        name = srec.check_timeline(row)
        assert name in table
        for root in ("/world/stage", "/world/fea"):
            np.testing.assert_allclose(_displacement(check_rrd, root, "platform", verts, name, 0), 0.0, atol=1e-9)
        if row.label not in ("platform x", "platform y"):
            continue
        # The directions the check reports are those of the translation at the part's centre of mass.
        centre = same.shapes.parts.centres[same.shapes.parts.parts.index("platform")][None, :]
        lumped = _displacement(check_rrd, "/world/stage", "platform", centre, name, 6)[0]
        fea = _displacement(check_rrd, "/world/fea", "platform", centre, name, 6)[0]
        for d, want in ((lumped, row.lumped_platform_direction_deg), (fea, row.fea_platform_direction_deg)):
            got = np.degrees(np.arctan2(d[1], d[0]))
            assert abs((got - want + 90.0) % 180.0 - 90.0) < 1.0, (row.label, got, want)
        assert lumped[:2] @ fea[:2] > 0.99 * np.linalg.norm(lumped[:2]) * np.linalg.norm(fea[:2])
        # Both copies at the same scale: the largest vertex displacement is 15 um in either (x500 in the
        # view), and a platform mode moves the platform by most of it.
        for root in ("/world/stage", "/world/fea"):
            reach = np.linalg.norm(_displacement(check_rrd, root, "platform", verts, name, 6), axis=1).max()
            assert 0.5 * 500 * 15e-6 < reach <= 500 * 15e-6 * 1.001, (root, reach)


def test_the_fea_copy_follows_the_lumped_sign(tmp_path, stage, same):
    """Mode shapes have no sign: with every FEA shape negated the recording is the same."""
    rr = pytest.importorskip("rerun")
    from stagesim import recording as srec

    shapes = same.shapes
    flipped = dataclasses.replace(same, shapes=dataclasses.replace(
        shapes, fea_motions={a: -m for a, m in shapes.fea_motions.items()}))
    verts = srec.stage_geometry(stage.model).body_vertices("platform")
    moved = []
    for result, name in ((same, "a.rrd"), (flipped, "b.rrd")):
        path = tmp_path / name
        rr.set_strict_mode(True)
        try:
            context = srec.recording_context(stage, MIXED_TOML, argv=["check"])
            with srec.open_recording("check", context, rrd=path) as rec:
                srec.log_check(rec, stage, result, frames=8)
        finally:
            rr.set_strict_mode(False)
        moved.append(_displacement(path, "/world/fea", "platform", verts, srec.check_timeline(result.modes[0]), 2))
    np.testing.assert_allclose(moved[0], moved[1], atol=1e-12)
    assert np.abs(moved[0]).max() > 1e-3


def test_cli_check_records_and_refuses_a_bad_rrd_before_the_fea(cache, tmp_path, capsys):
    path = tmp_path / "check.rrd"
    assert _cli([str(MIXED_TOML), *COARSE_ARGS, "--cache-dir", str(cache), "--json", "--rrd", str(path)]) == 0
    assert json.loads(capsys.readouterr().out)["modes"]
    from rrd_read import static_text

    assert "Check against the FEA" in static_text(path, "/check/table")
    empty = tmp_path / "no-fea-yet"
    empty.mkdir()
    rc = _cli([str(MIXED_TOML), *COARSE_ARGS, "--cache-dir", str(empty), "--rrd", str(tmp_path)])
    assert rc == 2 and "--rrd" in capsys.readouterr().err
    assert not any(empty.iterdir())  # refused before any FEA ran


@pytest.mark.parametrize("argv, key", [
    (["-n", "0"], "-n"),
    (["-n", "500"], "-n"),
    (["--band-hz", "-1"], "--band-hz"),
    (["--rigid-parts", "0"], "--rigid-parts"),
    (["--elements-across", "0"], "--elements-across"),
    (["--layers", "0"], "--layers"),
    (["--part-size", "nan"], "--part-size"),
    (["--plot", "check.gif"], "--plot"),
    (["models/yong2009.xml"], "design"),
    (["no/such/design.toml"], None),
])
def test_bad_input_exits_2_with_one_line(argv, key, capsys, tmp_path):
    """Every refusal happens before any FEA runs (no cache entry appears), one line naming the option."""
    rc = _cli([*argv, "--cache-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2
    assert len(err.strip().splitlines()) == 1 and err.startswith("stagesim: error: ")
    if key is not None:
        assert err.startswith(f"stagesim: error: {key}: "), err
    assert list(tmp_path.iterdir()) == []


def test_bad_choice_exits_2(capsys):
    assert _cli(["--reference", "4d"]) == 2
    assert "invalid choice: '4d'" in capsys.readouterr().err


def test_the_parser_constants_are_the_library_s():
    """cli_check keeps its own copies (building the parser must not import MuJoCo or the FEA)."""
    import stagesim.check as check
    import stagesim.cli_check as cli_check

    assert cli_check.REFERENCES == check.REFERENCES and cli_check.BAND_HZ == check.BAND_HZ


# ----------------------------------------------------------------------------------------------- slow


@pytest.mark.slow
def test_3d_reference_has_the_out_of_plane_modes(stage):
    """3-D reference (coarse: 2 tetrahedra across, 5 mm, 1 layer; 45 s with SuperLU): every lumped mode is
    a row, out-of-plane ones included, and the FEA's first mode is the platform along z.

    Measured on this mesh: all 12 lumped modes paired (MAC 0.84-0.998); the 3-D platform z mode, 2255 Hz,
    lies below both in-plane platform modes (issue 13; docs/fea.md, default 3-D mesh: 2176 Hz); in-plane
    errors +7.5 .. +14.2 % (default mesh: +8.3 .. +14.9 %), out-of-plane errors below 10 kHz +23 .. +32 %
    (default mesh +28 .. +37 %, i.e. the FEA 22-27 % below the lumped model). Bands: in plane [+5, +20] %,
    out of plane [+15, +45] %, MAC >= 0.8. The tilt modes (12.8 kHz) are rows but outside the 10 kHz band.
    """
    res = run_check(stage, "3d", mesh={"elements_across": 2, "part_size": 5e-3, "layers": 1})
    assert res.analyses == ("3d",) and len(res.modes) == 12 and res.unmatched == ()
    planes = {r.label: r.plane for r in res.modes}
    assert planes["platform z"] == "out-of-plane" and planes["x_lever twist"] == "out-of-plane"
    assert planes["platform y"] == "in-plane"
    z = next(r for r in res.modes if r.label == "platform z")
    assert z.bound("3d").fea_index == 0
    assert all(z.fea_hz < r.fea_hz for r in res.modes if r.label in ("platform x", "platform y"))
    for r in res.modes:
        assert r.mac >= 0.8, (r.label, r.mac)
        motion = r.fea_label.split()[-1]
        assert (motion in ("tx", "ty", "rz")) == (r.plane == "in-plane"), (r.label, r.fea_label)
        if r.in_band:
            lo, hi = (0.05, 0.20) if r.plane == "in-plane" else (0.15, 0.45)
            assert lo <= r.error_rel <= hi, (r.label, r.error_rel)
    assert not next(r for r in res.modes if r.label == "platform tilt").in_band
    assert res.max_out_of_plane_error_rel == pytest.approx(
        max(abs(r.error_rel) for r in res.modes if r.plane == "out-of-plane" and r.in_band))



@pytest.mark.parametrize("placement, lowest, highest", [("ends", -0.04, 0.04), ("centre", -0.20, -0.10)])
def test_flexure_mass_at_its_ends_gives_a_block_on_two_leaves_its_rotary_inertia(placement, lowest, highest):
    """single_axis: the output block's yaw on its two 10 mm leaves, against the coarse 2-D FEA.

    With each half of a leaf's mass at the leaf's centroid ("centre") the block carries the leaves'
    length as rotary inertia: measured -14.5 % on the default 2-D mesh (docs/model.md section 3); with
    the halves at the leaf ends ("ends", the lumped-mass placement of a beam element) +2.5 %. The bands
    allow this coarse mesh (a few %) and keep the two placements apart, so the test fails if the
    placement were ignored.
    """
    from conftest import ROOT
    from stagesim.design import load_design

    design = load_design(ROOT / "models" / "single_axis.toml")
    design = dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, flexure_mass=placement))
    result = run_check(build_stage(design), "2d", mesh=COARSE)
    yaw = [m for m in result.modes if m.label == "output yaw"]
    assert len(yaw) == 1
    assert lowest < yaw[0].error_rel < highest, yaw[0]


@pytest.mark.slow
def test_reference_stage_meets_the_continuum_check(default_stage, tmp_path_factory):
    """Issue 14's acceptance on the reference plate (models/yong2009.toml, elastic parts): every in-plane mode
    below 10 kHz within 3 % of the 2-D FEA of the same plate (the mean of plane stress and plane strain, the
    bounds of a thick plate; default mesh), the first two paired (MAC >= 0.9), and the x travel within 5 %
    of the FEA's (the statics' acceptance). Predicted: the dimensions were fitted to the paper, not to the FEA."""
    result = run_check(default_stage, "2d", cache_dir=tmp_path_factory.mktemp("fea-reference"))
    assert result.max_in_plane_error_rel is not None and result.max_in_plane_error_rel <= 0.03
    assert all(r.mac is not None and r.mac >= 0.9 for r in result.modes[:2])
    assert abs(result.statics["x"].travel_error_rel) <= 0.05
