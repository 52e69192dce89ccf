"""Mode shapes in a recording: each mode animated over one period on its own timeline."""

from __future__ import annotations

import mujoco
import numpy as np

from stagesim.exceptions import InputError
from stagesim.recording.entities import rerun_module
from stagesim.recording.scene import StageGeometry, body_poses, ensure_geometry, quat_mul, quat_rotate, send_poses
from stagesim.recording.stream import Recording

__all__ = ["log_modes", "mode_timeline", "mode_frames"]


def mode_timeline(mode) -> str:
    """Timeline name of a mode, e.g. ``mode 00: 2682.7 Hz stage-y``."""
    return f"mode {mode.index:02d}: {mode.frequency_hz:.1f} Hz {mode.label}"


def log_modes(recording: Recording, stage, modes, frames: int = 48, amplitude_m: float = 15e-6) -> None:
    """Animate each mode shape over one period on its own timeline (:func:`mode_timeline`).

    Frame k of a mode sets ``qpos = qpos0 + a sin(2 pi k / frames) shape`` and runs the kinematics; a is
    chosen so that the largest displacement of any mesh vertex is `amplitude_m` (then exaggerated like a
    scan). ``/modes/current`` holds the mode's label on its timeline, ``/modes/table`` lists them all.

    Parameters
    ----------
    recording : Recording
    stage : stagesim.stage.Stage
    modes : stagesim.modes.ModalResult or sequence of Mode
    frames : int
        Frames per period (>= 4).
    amplitude_m : float
        Largest physical vertex displacement [m].
    """
    rr = rerun_module()
    model = stage if isinstance(stage, mujoco.MjModel) else stage.model
    mode_list = list(getattr(modes, "modes", modes))
    if frames < 4:
        raise InputError("frames", f"need at least 4 frames per period, got {frames}")
    if not amplitude_m > 0:
        raise InputError("amplitude_m", f"must be > 0 m, got {amplitude_m!r} m")
    geo = ensure_geometry(recording, model)
    st = recording.stream
    phase = 2.0 * np.pi * np.arange(frames) / frames
    rows = ["| # | frequency [Hz] | label | timeline |", "|---|---|---|---|"]
    for mode in mode_list:
        xpos, xquat = mode_frames(model, geo, mode.shape, phase, amplitude_m)
        name = mode_timeline(mode)
        index = rr.TimeColumn(name, sequence=np.arange(frames))
        send_poses(recording, geo, index, xpos, xquat)
        text = (f"# Mode {mode.index}: {mode.label}\n\n**{mode.frequency_hz:.1f} Hz**\n\n"
                f"Animated over one period, {frames} frames; largest displacement {amplitude_m * 1e6:g} um, "
                f"shown x{recording.exaggeration:g}.")
        st.send_columns("/modes/current", indexes=[rr.TimeColumn(name, sequence=[0])],
                        columns=rr.TextDocument.columns(text=[text], media_type=["text/markdown"]), strict=True)
        rows.append(f"| {mode.index} | {mode.frequency_hz:.1f} | {mode.label} | `{name}` |")
        recording._mode_timelines.append(name)
    recording._text("/modes/table", "# Modes\n\nSelect a mode's timeline to animate it.\n\n" + "\n".join(rows) + "\n")
    if "/modes/current" not in recording._texts:
        recording._texts.append("/modes/current")


def mode_frames(model, geo: StageGeometry, shape, phase: np.ndarray, amplitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Body poses of a lumped mode over `phase` [rad]: ``qpos = qpos0 + a sin(phase) shape``, a such that
    the largest displacement of any mesh vertex is `amplitude_m` [m]; (xpos, xquat) as
    :func:`stagesim.recording.scene.body_poses`."""
    shape = np.asarray(shape, dtype=float)
    eps = 1e-9 / max(float(np.max(np.abs(shape))), 1e-300)
    reach = _max_vertex_displacement(model, geo, model.qpos0 + eps * shape) / eps
    a = amplitude_m / reach if reach > 0 else 0.0
    return body_poses(model, model.qpos0 + a * np.sin(phase)[:, None] * shape[None, :])


def _max_vertex_displacement(model, geo: StageGeometry, qpos: np.ndarray) -> float:
    xpos, xquat = body_poses(model, qpos[None, :])
    worst = 0.0
    for b in geo.bodies:
        pts = np.vstack([m[1] for m in b.meshes] + [p[None, :] for _, p in b.joints])
        q0c = geo.rest_xquat[b.index] * np.array([1.0, -1.0, -1.0, -1.0])
        rel = quat_mul(xquat[0, b.index], q0c)
        moved = quat_rotate(np.broadcast_to(rel, (len(pts), 4)), pts - geo.rest_xpos[b.index]) + xpos[0, b.index]
        worst = max(worst, float(np.max(np.linalg.norm(moved - pts, axis=1))))
    return worst
