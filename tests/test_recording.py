"""Rerun recordings (stagesim.recording, stagesim.cli_record): written, read back in strict mode, checked.

Recordings are read with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41). The scan is a real 10 ms open-loop
triangle of the default stage in MuJoCo (``scripts/bench_recording.py``: the same run the benchmark
times), standing in for ``stagesim scan`` until it exists.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import socket
from pathlib import Path

import numpy as np
import pytest

from stagesim.exceptions import InputError

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "models" / "yong2009.toml"

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from stagesim import recording as srec  # noqa: E402
from stagesim.recording.scene import quat_rotate  # noqa: E402
from stagesim.cli_record import add_recording_args, recording_from_args, register, replay  # noqa: E402


def _bench_module():
    spec = importlib.util.spec_from_file_location("bench_recording", ROOT / "scripts" / "bench_recording.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(autouse=True)
def strict_rerun():
    """Every Rerun call in these tests raises on bad input instead of warning and dropping data."""
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


@pytest.fixture(scope="module")
def bench():
    return _bench_module()


@pytest.fixture(scope="module")
def scan(default_stage, bench):
    """A 10 ms triangle scan (x one period, y half) at the model's timestep, and its ScanLog."""
    run = bench.triangle_run(default_stage, duration_s=0.01)
    axes, metrics = bench.scan_signals(default_stage, run)
    return run, bench.scan_log_from_run(default_stage, run, axes, metrics)


@pytest.fixture(scope="module")
def context(default_stage):
    return srec.recording_context(default_stage, DESIGN, argv=["scan", "--rrd", "scan.rrd"])


@pytest.fixture(scope="module")
def scan_rrd(tmp_path_factory, default_stage, scan, context):
    path = tmp_path_factory.mktemp("rec") / "scan.rrd"
    with srec.open_recording("scan", context, rrd=path, exaggeration=500.0) as rec:
        srec.log_scan(rec, default_stage, scan[1])
    return path


from rrd_read import (  # noqa: E402
    chunks as _chunks, column as _column, entities as _entities, static_text as _static_text, vec_column as _vec_column,
)


# ------------------------------------------------------------------------------------------------ scans

def test_scan_recording_has_every_signal_with_every_sample(scan_rrd, scan, default_stage):
    run, log = scan
    nt = len(log.time)
    assert nt == round(0.01 / default_stage.model.opt.timestep)  # every physics step of the 10 ms
    entities = _entities(scan_rrd)
    for quantity in ("position", "error", "controller_output", "amplifier_command", "stack_voltage", "charge",
                     "hysteresis_state"):
        for axis in ("x", "y"):
            assert f"/signals/{quantity}/{axis}" in entities
    for axis in ("x", "y"):
        pos, t_ns = _column(scan_rrd, f"/signals/position/{axis}", "Scalars:scalars", "sim_time")
        assert pos.shape == (nt, 3)
        # Timestamps: rounded to the nanosecond, not truncated (rerun-notes.md §3), one step apart.
        np.testing.assert_array_equal(t_ns, np.round(log.time * 1e9).astype(np.int64))
        sig = log.axes[axis]
        np.testing.assert_array_equal(pos, np.c_[sig["reference_m"], sig["measured_m"], sig["true_m"]])
        for quantity, key in (("stack_voltage", "stack_voltage_v"), ("charge", "charge_c"),
                              ("controller_output", "controller_output_v"),
                              ("amplifier_command", "amplifier_command_v"), ("hysteresis_state", "hysteresis_state")):
            v, _ = _column(scan_rrd, f"/signals/{quantity}/{axis}", "Scalars:scalars", "sim_time")
            np.testing.assert_array_equal(v[:, 0], sig[key])


def test_logged_error_rms_equals_the_scans_metric(scan_rrd, scan, bench):
    """Central-90 % RMS of the logged error = the scan's rms_error_m, to 1e-9 relative (issue #6).

    The central range is the metric's own (bench_recording.central_rms) applied to the logged reference:
    the triangle's grid puts samples exactly on the range's edges, where two roundings of the same edge
    (0.05 vs 0.5 x (1 - 0.9) of the span) disagree by one sample and the RMS by about 3e-6.
    """
    _, log = scan
    err, _ = _column(scan_rrd, "/signals/error/x", "Scalars:scalars", "sim_time")
    pos, _ = _column(scan_rrd, "/signals/position/x", "Scalars:scalars", "sim_time")
    reference = pos[:, 0]
    lo, hi = reference.min(), reference.max()
    keep = (reference >= lo + 0.05 * (hi - lo)) & (reference <= hi - 0.05 * (hi - lo))
    assert 0.8 < keep.mean() < 0.95  # a triangle: ~90 % of the samples
    rms = bench.central_rms(reference, err[:, 0])
    np.testing.assert_allclose(rms, log.metrics["rms_error_m"], rtol=1e-9)
    metrics = json.loads(_static_text(scan_rrd, "/metrics/sim_time").split("```json\n")[1].split("```")[0])
    np.testing.assert_allclose(metrics["rms_error_m"], rms, rtol=1e-9)
    assert 1e-9 < rms < 15e-6  # a real, non-trivial tracking error of a 15 um open-loop scan


def test_scan_3d_poses_are_decimated_and_exact(scan_rrd, scan, default_stage):
    _, log = scan
    model = default_stage.model
    geo = srec.stage_geometry(model)
    nb = len(log.body_time)
    assert nb == 101  # 10 ms at POSE_RATE_HZ = 10 kHz, both ends
    assert nb < len(log.time) / 20  # decimated: 40 physics steps of 2.5 us per pose
    b = next(g for g in geo.bodies if g.name == "platform")
    trans, t_ns = _vec_column(scan_rrd, "/world/stage/platform", "Transform3D:translation", "sim_time")
    quat, _ = _vec_column(scan_rrd, "/world/stage/platform", "Transform3D:quaternion", "sim_time")
    assert trans.shape == (nb, 3)
    np.testing.assert_array_equal(t_ns, np.round(log.body_time * 1e9).astype(np.int64))
    # The logged transform moves the platform's rest origin by 500 x its real displacement.
    x0 = geo.rest_xpos[b.index]
    q = quat[:, [3, 0, 1, 2]].astype(float)
    moved = quat_rotate(q, np.broadcast_to(x0, (nb, 3))) + trans
    np.testing.assert_allclose(moved - x0, 500.0 * (log.body_xpos[:, b.index] - x0), atol=2e-6)
    # Fixed bodies (the frame) get no transform; every moving one does.
    entities = _entities(scan_rrd)
    assert "/world/stage/frame" not in entities or not _chunks(scan_rrd, "/world/stage/frame", static=False)
    for g in geo.bodies:
        if not g.fixed:
            assert f"/world/stage/{g.name}" in entities


def test_scan_recording_carries_context_and_blueprint(scan_rrd, default_stage):
    assert "stagesim scan --rrd scan.rrd" in _static_text(scan_rrd, "/context/command")
    versions = _static_text(scan_rrd, "/context/versions")
    import mujoco

    import stagesim

    assert f"| mujoco | {mujoco.__version__} |" in versions
    assert f"| stagesim | {stagesim.__version__} |" in versions
    assert "[materials]" in _static_text(scan_rrd, "/context/design") or "name" in _static_text(
        scan_rrd, "/context/design")
    assert default_stage.spec.to_xml().strip() in _static_text(scan_rrd, "/context/mjcf")
    assert "x500" in _static_text(scan_rrd, "/context/recording")
    reader = RrdReader(scan_rrd)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    assert reader.recordings()[0].application_id == "stagesim"


def test_meshes_are_the_model_geometry(default_stage):
    """The 3-D meshes at rest coincide with the trimesh prisms of stagesim.geometry (same solids)."""
    from scipy.spatial import cKDTree

    from stagesim.geometry import solid_mesh

    geo = srec.stage_geometry(default_stage.model)
    for part in ("platform", "x_lever", "y_drive_bar"):
        ours = geo.body_vertices(part)
        solids = default_stage.layout.part(part).solids
        mesh_verts = np.vstack([solid_mesh(s).vertices for s in solids])
        own = [m for m in next(b for b in geo.bodies if b.name == part).meshes if m[0].startswith(part + "_geom")]
        verts = np.vstack([m[1] for m in own])
        d, _ = cKDTree(mesh_verts).query(verts)
        # MuJoCo stores mesh vertices (re-centred, up to ~0.05 m from the mesh centre) as float32, whose
        # spacing there is 3.7e-9 m: 1e-8 m is a few float32 steps
        assert d.max() < 1e-8, part  # every logged vertex is a vertex of the part's prism
        d, _ = cKDTree(verts).query(mesh_verts)
        assert d.max() < 1e-8, part  # and every prism vertex is logged
        assert len(ours) >= len(verts)
    # Elastic parts: one stiffness element holds the whole mechanism; a stack keeps its one joint.
    joints = {n for b in geo.bodies for n, _ in b.joints}
    assert {"mechanism", "x_piezo_extension", "y_piezo_extension"} <= joints


def test_joints_are_named_after_their_flexures(mixed_stage):
    """Rigid parts (the first layout): tree flexures by their joints (the common stem of the six joint names
    at one anchor), a stack by its one joint, loop-closing flexures by their spring element."""
    geo = srec.stage_geometry(mixed_stage.model)
    joints = {n for b in geo.bodies for n, _ in b.joints}
    assert {"x_pivot", "y_pivot", "x_drive_pair", "y_input_hinge", "x_piezo_extension",
            "x_guide_support_pos+x_guide_support_neg"} <= joints


def test_exaggeration_is_linear_and_keeps_joined_bodies_joined(default_stage):
    import mujoco

    model = default_stage.model
    geo = srec.stage_geometry(model)
    rng = np.random.default_rng(1)
    from stagesim.modes import compute_modes

    mode = compute_modes(model, default_stage.linear, 1).modes[0]
    shape = mode.shape / np.max(np.abs(mode.shape)) * 1e-7
    xpos, xquat = srec.body_poses(model, model.qpos0 + shape)
    b = next(g for g in geo.bodies if g.name == "x_lever")
    pts = b.meshes[0][1][rng.integers(0, len(b.meshes[0][1]), 20)]

    def vis(scale):
        t, q = srec.exaggerated_transforms(xpos[:, b.index], xquat[:, b.index], geo.rest_xpos[b.index],
                                           geo.rest_xquat[b.index], scale)
        return quat_rotate(np.broadcast_to(q[0, [3, 0, 1, 2]], (len(pts), 4)), pts) + t[0]

    real = vis(1.0)
    data = mujoco.MjData(model)
    data.qpos[:] = model.qpos0 + shape
    mujoco.mj_kinematics(model, data)
    R = data.xmat[b.index].reshape(3, 3)
    np.testing.assert_allclose(real, (pts - geo.rest_xpos[b.index]) @ R.T + data.xpos[b.index], atol=1e-15)
    np.testing.assert_allclose(vis(1000.0) - pts, 1000.0 * (real - pts), rtol=1e-3, atol=1e-12)


# ------------------------------------------------------------------------------------------------ sweeps

@pytest.fixture(scope="module")
def sweep_rrd(tmp_path_factory, default_stage):
    from stagesim.sweep import model_sweep, stage_plant

    result = model_sweep(stage_plant(default_stage), 10.0, 10e3, 300)
    path = tmp_path_factory.mktemp("rec") / "sweep.rrd"
    context = srec.recording_context(default_stage, DESIGN, argv=["sweep", "--rrd", str(path)])
    with srec.open_recording("sweep", context, rrd=path) as rec:
        srec.log_sweep(rec, result)
    return path, result


def test_sweep_recording_frf_on_frequency_timelines(sweep_rrd):
    path, result = sweep_rrd
    f = result.frf.frequency_hz
    for ch in ("x:x", "y:x", "x:y", "y:y"):
        part = ch.replace(":", "\\:")  # Rerun escapes the channel's ':' in the entity path
        mag, seq_log = _column(path, f"/frf/mag_db/model/{part}", "Scalars:scalars", srec.LOG_FREQUENCY_TIMELINE)
        phase, seq_lin = _column(path, f"/frf/phase_deg/model/{part}", "Scalars:scalars", srec.FREQUENCY_TIMELINE)
        assert len(mag) == len(phase) == 300
        np.testing.assert_array_equal(mag[:, 0], result.frf.magnitude_db(ch))
        np.testing.assert_array_equal(phase[:, 0], result.frf.phase_deg(ch))
        np.testing.assert_array_equal(seq_log, np.round(1000 * np.log10(f)).astype(np.int64))
        np.testing.assert_array_equal(seq_lin, np.round(1000 * f).astype(np.int64))
        assert len(np.unique(seq_log)) == 300 and len(np.unique(seq_lin)) == 300  # no two points collide
    summary = _static_text(path, "/frf/summary/model")
    assert f"{result.summary.axes['x'].resonance_hz:.6g}" in summary
    assert "| key | x | y |" in summary and "| key | y:x | x:y |" in summary
    assert "cross_coupling_db" in summary
    assert "/world" not in _entities(path)  # nothing moves in a sweep: no 3-D view


# ------------------------------------------------------------------------------------------------- modes

def test_modes_recording_one_timeline_per_mode(tmp_path, default_stage, default_modes):
    modes = default_modes.modes[:3]
    path = tmp_path / "modes.rrd"
    context = srec.recording_context(default_stage, DESIGN, argv=["modes", "--rrd", str(path)])
    with srec.open_recording("modes", context, rrd=path) as rec:
        srec.log_modes(rec, default_stage, modes, frames=24)
    table = _static_text(path, "/modes/table")
    geo = srec.stage_geometry(default_stage.model)
    for mode in modes:
        name = srec.mode_timeline(mode)
        assert f"{mode.frequency_hz:.1f} Hz" in name and mode.label in name
        assert name in table
        trans, seq = _vec_column(path, "/world/stage/platform", "Transform3D:translation", name)
        np.testing.assert_array_equal(seq, np.arange(24))
        np.testing.assert_allclose(trans[0], 0.0, atol=1e-7)  # sin 0 = 0: at rest
        # a quarter period: the largest vertex displacement is 15 um, shown x500 (platform <= that)
        b = next(g for g in geo.bodies if g.name == "platform")
        quat, _ = _vec_column(path, "/world/stage/platform", "Transform3D:quaternion", name)
        q = quat[6, [3, 0, 1, 2]].astype(float)
        verts = b.meshes[0][1]
        moved = quat_rotate(np.broadcast_to(q, (len(verts), 4)), verts) + trans[6]
        assert np.max(np.linalg.norm(moved - verts, axis=1)) <= srec.DEFAULT_EXAGGERATION * 15e-6 * 1.001
        texts = [c for c in _chunks(path, "/modes/current", timeline=name) if c.entity_path == "/modes/current"]
        assert any(mode.label in t[0] for c in texts for t in c.to_record_batch().column("TextDocument:text").to_pylist())
    # the in-plane stage modes visibly move the platform: > 1 mm in the view
    stage_mode = next(m for m in modes if m.role == "platform" and m.motion in ("x", "y"))
    trans, _ = _vec_column(path, "/world/stage/platform", "Transform3D:translation", srec.mode_timeline(stage_mode))
    assert np.max(np.abs(trans)) > 1e-3


# ------------------------------------------------------------------------------------- errors and the CLI

def test_unwritable_rrd_is_an_input_error_and_leaves_no_file(tmp_path, context):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    for bad in (tmp_path, blocker / "scan.rrd"):
        with pytest.raises(InputError) as err:
            srec.open_recording("scan", context, rrd=bad)
        assert err.value.key == "--rrd" and str(bad) in str(err.value)
    assert "is not a directory" in str(err.value)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_connect_is_an_input_error(tmp_path, context):
    import time

    url = f"rerun+http://127.0.0.1:{_free_port()}/proxy"
    t0 = time.perf_counter()
    with pytest.raises(InputError) as err:
        srec.open_recording("scan", context, rrd=tmp_path / "x.rrd", connect=url)
    assert time.perf_counter() - t0 < 5.0
    assert err.value.key == "--connect" and url in str(err.value)
    assert not list(tmp_path.iterdir())  # nothing started, nothing written
    with pytest.raises(InputError, match="not a Rerun gRPC URL"):
        srec.open_recording("scan", context, connect="nonsense")


def test_spawn_without_display_is_an_input_error(monkeypatch, context):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="no display") as err:
        srec.open_recording("scan", context, spawn=True)
    assert err.value.key == "--spawn"


def test_failed_run_leaves_no_file(tmp_path, context):
    path = tmp_path / "scan.rrd"
    with pytest.raises(RuntimeError, match="boom"):
        with srec.open_recording("scan", context, rrd=path):
            raise RuntimeError("boom")
    assert not list(tmp_path.iterdir())


def _parser():
    p = argparse.ArgumentParser(prog="stagesim")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("scan")
    add_recording_args(s)
    s = sub.add_parser("sweep")
    add_recording_args(s, exaggerate=False)
    register(sub)
    return p


def test_cli_flags(tmp_path, context):
    p = _parser()
    assert recording_from_args(p.parse_args(["scan"]), "scan", context) is None  # no flag, no recording
    args = p.parse_args(["scan", "--connect"])
    assert args.connect == srec.DEFAULT_CONNECT_URL
    with pytest.raises(InputError, match="only applies"):
        recording_from_args(p.parse_args(["scan", "--exaggerate", "10"]), "scan", context)
    with pytest.raises(InputError) as err:
        recording_from_args(p.parse_args(["scan", "--rrd", str(tmp_path / "a.rrd"), "--exaggerate", "-1"]),
                            "scan", context)
    assert err.value.key == "--exaggerate"
    assert not hasattr(p.parse_args(["sweep"]), "exaggerate")
    calls = []
    assert recording_from_args(p.parse_args(["scan"]), "scan", lambda: calls.append(1)) is None
    assert not calls  # the context is only built for a recording
    rec = recording_from_args(p.parse_args(["scan", "--rrd", str(tmp_path / "d" / "a.rrd"), "--exaggerate", "250"]),
                              "scan", lambda: context)
    assert rec.exaggeration == 250.0
    assert rec.close() == tmp_path / "d" / "a.rrd"
    assert (tmp_path / "d" / "a.rrd").stat().st_size > 0


def test_replay_errors(tmp_path, monkeypatch, scan_rrd):
    p = _parser()
    args = p.parse_args(["replay", str(tmp_path / "missing.rrd")])
    with pytest.raises(InputError, match="No such file"):
        args.func(args)
    text = tmp_path / "not.rrd"
    text.write_text("hello")
    with pytest.raises(InputError, match="not a Rerun recording"):
        replay(text)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(InputError, match="no display available") as err:
        replay(scan_rrd)
    assert "--web" in str(err.value)


# ------------------------------------------------------------------------------------------ the viewer

def _vulkan_available() -> bool:
    import glob

    return bool(glob.glob("/usr/share/vulkan/icd.d/*.json") or glob.glob("/etc/vulkan/icd.d/*.json"))


@pytest.mark.slow
@pytest.mark.skipif(not _vulkan_available(), reason="needs a Vulkan driver (e.g. lavapipe, mesa-vulkan-drivers) "
                                                     "for the headless Rerun viewer")
def test_recording_opens_in_the_viewer_with_the_default_layout(tmp_path, default_stage, scan, context):
    """The Rerun 0.41 viewer (headless) loads a scan + sweep + modes recording with our default layout."""
    from stagesim.modes import compute_modes
    from stagesim.sweep import model_sweep, stage_plant

    path = tmp_path / "reproduce.rrd"
    with srec.open_recording("reproduce", context, rrd=path) as rec:
        srec.log_scan(rec, default_stage, scan[1])
        srec.log_sweep(rec, model_sweep(stage_plant(default_stage), 10.0, 10e3, 200))
        srec.log_modes(rec, default_stage, compute_modes(default_stage.model, default_stage.linear, 2), frames=8)
    png = tmp_path / "viewer.png"
    state = srec.open_in_headless_viewer(path, png, "sim_time", time_s=0.005, port=_free_port(), settle_s=1.0)
    assert state["viewer_version"] == rr.__version__ == "0.41.0"
    assert state["current_timeline"] == "sim_time"
    names = {name for _, name, _ in state["views"]}
    assert f"stage, motion x{srec.DEFAULT_EXAGGERATION:g}" in names
    assert {"x position [m]: reference, measured, true", "tracking error [m]", "|G x:x| [dB]",
            "phase G y:y [deg]", "FRF summary (model)", "modes", "mjcf", "design", "command", "versions"} <= names
    assert not state["reports"]  # no view failed to visualise its data
    assert {srec.LOG_FREQUENCY_TIMELINE, srec.FREQUENCY_TIMELINE, "sim_time"} <= set(state["timelines"])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_recording_session(tmp_path, context):
    from stagesim.cli_record import recording_session

    p = _parser()
    with recording_session(p.parse_args(["scan"]), "scan", context) as rec:
        assert rec is None
    args = p.parse_args(["scan", "--rrd", str(tmp_path / "ok.rrd")])
    with recording_session(args, "scan", context) as rec:
        assert rec.path == tmp_path / "ok.rrd"
    assert RrdReader(tmp_path / "ok.rrd").recordings()
    with pytest.raises(ValueError):
        with recording_session(p.parse_args(["scan", "--rrd", str(tmp_path / "bad.rrd")]), "scan", context):
            raise ValueError("simulation failed")
    assert sorted(q.name for q in tmp_path.iterdir()) == ["ok.rrd"]


def test_scan_without_poses_and_with_a_vector_hysteresis_state(tmp_path, default_stage, context):
    t = np.arange(50) * 1e-6
    h = np.c_[np.sin(t * 1e5), np.cos(t * 1e5)]
    log = srec.ScanLog(time=t, axes={"x": {"reference_m": t, "error_m": -t, "hysteresis_state": h,
                                           "charge_c": None}})
    path = tmp_path / "small.rrd"
    with srec.open_recording("scan", context, rrd=path) as rec:
        srec.log_scan(rec, default_stage, log, timeline="sim_time 2")
        with pytest.raises(InputError, match="reserved"):
            srec.log_scan(rec, default_stage, log, timeline=srec.LOG_FREQUENCY_TIMELINE)
        with pytest.raises(InputError, match="49 samples"):
            srec.log_scan(rec, default_stage, srec.ScanLog(time=t, axes={"x": {"error_m": t[1:]}}))
    v, _ = _column(path, "/signals/hysteresis_state/x", "Scalars:scalars", "sim_time 2")
    np.testing.assert_array_equal(v, h)
    entities = _entities(path)
    assert "/signals/charge/x" not in entities and "/signals/position/x" in entities
    assert "/world/stage/platform/platform_geom0" in entities  # the stage at rest is still shown


def test_frf_with_coherence_and_two_kinds(tmp_path, context):
    from stagesim.frf import FrequencyResponse

    f = np.linspace(5.0, 10e3, 400)
    g = np.tile((1.0 / (1.0 + 1j * f / 2.7e3))[:, None, None], (1, 2, 2))
    coh = np.full((400, 2, 2), 0.99)
    path = tmp_path / "frf.rrd"
    with srec.open_recording("sweep", context, rrd=path) as rec:
        srec.log_frf(rec, FrequencyResponse(f, g, coh, "noise", ("x", "y")), "open_loop",
                     {"peak_db": {"x": 1.0, "y": 2.0}})
        srec.log_frf(rec, FrequencyResponse(f, 0.5 * g, None, "model", ("x", "y")), "closed_loop")
        with pytest.raises(InputError, match="axes x, y"):
            srec.log_frf(rec, FrequencyResponse(f, g[:, :1, :1], None, "model", ("theta",)), "other")
    coherence, _ = _column(path, "/frf/coherence/open_loop/y\\:x", "Scalars:scalars", srec.FREQUENCY_TIMELINE)
    np.testing.assert_array_equal(coherence[:, 0], 0.99)
    mag, _ = _column(path, "/frf/mag_db/closed_loop/x\\:x", "Scalars:scalars", srec.LOG_FREQUENCY_TIMELINE)
    np.testing.assert_allclose(mag[:, 0], 20 * np.log10(np.abs(0.5 * g[:, 0, 0])), rtol=1e-12)
    assert "/frf/coherence/closed_loop/x\\:x" not in _entities(path)
    assert "| `peak_db` | 1 | 2 |" in _static_text(path, "/frf/summary/open_loop")


def test_cli_scan_recording_rms_equals_the_json(tmp_path, capsys):
    """`stagesim scan --rrd` on the real scan (IRC + ff, drive plugin): the logged error's RMS over the
    scan's metric window (after settling and the first period) and the central 90 % of the reference span
    (|reference| <= 0.45 R, docs/scans.md) equals the JSON's rms_error_m to 1e-9 relative: the file holds
    the simulated samples themselves (float64 scalars), so only summation order differs."""
    from stagesim.cli import main

    path = tmp_path / "scan.rrd"
    code = main(["scan", "--freq-hz", "400", "--periods", "2", "--json", "--rrd", str(path)])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and path.is_file()
    err, t_ns = _column(path, "/signals/error/x", "Scalars:scalars", "sim_time")
    pos, _ = _column(path, "/signals/position/x", "Scalars:scalars", "sim_time")
    t = t_ns * 1e-9
    period = 25e-6
    keep = (t >= out["metrics_start_s"] - 0.5 * period) & (np.abs(pos[:, 0]) <= 0.45 * out["range_m"] * (1 + 1e-12))
    rms = float(np.sqrt(np.mean(err[keep, 0] ** 2)))
    np.testing.assert_allclose(rms, out["rms_error_m"], rtol=1e-9)
    assert "/world/stage/platform" in _entities(path)


# ------------------------------------------------------------------------------------------------- CLI

@pytest.mark.parametrize("argv, expected", [
    (["modes", str(DESIGN), "-n", "3"], {"/modes/table", "/world/stage/platform"}),
    (["sweep", str(DESIGN), "--points", "40"], {"/frf/summary/model"}),
    (["sweep", str(DESIGN), "--points", "40", "--controller", "irc"],
     {"/frf/summary/open_loop", "/frf/summary/closed_loop"}),
])
def test_cli_commands_write_their_recording(tmp_path, capsys, argv, expected):
    # The commands import stagesim.recording only when a recording is asked for (it costs half a
    # second): with --rrd the file must still hold what the command logs, read back from the file.
    from stagesim.cli import main

    path = tmp_path / "run.rrd"
    assert main([*argv, "--rrd", str(path), "--json"]) == 0
    json.loads(capsys.readouterr().out)
    entities = _entities(path)
    assert expected <= entities, sorted(entities)
    assert "/context/command" in entities
