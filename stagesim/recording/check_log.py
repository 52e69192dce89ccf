"""The check in a recording: each lumped mode beside the FEA mode it was paired with, animated together.

Two copies of the stage stand side by side in the 3-D view: the lumped model (``/world/stage``, its mode
shape as ``stagesim modes`` records it) and, to its right, the FEA (``/world/fea``), each part moved by
the FEA mode's rigid motion of that part (:func:`stagesim.check.fea_part_motions`: the part-level shape
the check's MAC compares; the FEA's own deformation inside a part is not shown). The FEA shape's sign is
chosen so that it correlates positively with the lumped one (r_lumped^T M r_fea > 0, M the parts' mass
metric), as mode shapes have no sign of their own; both are scaled so that their largest mesh-vertex
displacement is the same. Each compared row has its own timeline, ``check NN: <label>, lumped F Hz, FEA
F Hz``, one period in `frames` frames.
"""

from __future__ import annotations

import numpy as np

from stagesim.exceptions import InputError
from stagesim.recording.entities import rerun_module
from stagesim.recording.mode_log import mode_frames
from stagesim.recording.scene import STAGE_ROOT, ensure_geometry, log_bodies, quat_mul, send_poses
from stagesim.recording.stream import Recording

__all__ = ["log_check", "check_timeline", "FEA_ROOT", "fea_part_frames"]

#: Entity path of the FEA copy of the stage.
FEA_ROOT = "/world/fea"
#: Gap between the two copies, as a fraction of the stage's width [-].
_GAP = 0.25

_ANALYSIS = {"3d": "3-D", "plane_stress": "plane stress", "plane_strain": "plane strain"}


def check_timeline(row) -> str:
    """Timeline name of a compared row, e.g. ``check 00: platform x, lumped 2675.8 Hz, FEA 2709.0 Hz``."""
    return f"check {row.index:02d}: {row.label}, lumped {row.lumped_hz:.1f} Hz, FEA {row.fea_hz:.1f} Hz"


def _rotvec_quat(v: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions w, x, y, z of rotation vectors (n, 3) [rad]."""
    angle = np.linalg.norm(v, axis=1, keepdims=True)
    axis = np.divide(v, angle, out=np.zeros_like(v), where=angle > 0)
    return np.concatenate([np.cos(0.5 * angle), np.sin(0.5 * angle) * axis], axis=1)


def fea_part_frames(geo, part_of: dict, parts: tuple, centres: np.ndarray, motion: np.ndarray, phase: np.ndarray,
                    amplitude_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Body poses of the FEA copy over `phase` [rad]: each body of part p moved by a sin(phase) r_p.

    Parameters
    ----------
    geo : stagesim.recording.scene.StageGeometry
    part_of : dict of str -> str
        Body name -> its part.
    parts : tuple of str
    centres : (n_parts, 3) float
        The point each part's rigid motion is about [m].
    motion : (n_parts, 6) float
        Rigid motion (u at the centre, theta) of each part [m, rad per unit].
    phase : (frames,) float
    amplitude_m : float
        Largest displacement of any mesh vertex [m] (a is chosen for it, to first order).

    Returns
    -------
    xpos : (frames, nbody, 3) float
    xquat : (frames, nbody, 4) float
        w, x, y, z; bodies without a part in `parts` stay at rest.
    """
    index = {p: k for k, p in enumerate(parts)}
    moving = [(b, index[part_of[b.name]]) for b in geo.bodies
              if not b.fixed and part_of.get(b.name) in index]
    reach = 0.0
    for b, k in moving:
        pts = np.vstack([m[1] for m in b.meshes]) if b.meshes else geo.rest_xpos[b.index][None, :]
        u, theta = motion[k, :3], motion[k, 3:]
        reach = max(reach, float(np.max(np.linalg.norm(u + np.cross(theta, pts - centres[k]), axis=1))))
    a = amplitude_m / reach if reach > 0 else 0.0
    s = a * np.sin(phase)
    nb = len(geo.rest_xpos)
    xpos = np.broadcast_to(geo.rest_xpos, (len(phase), nb, 3)).copy()
    xquat = np.broadcast_to(geo.rest_xquat, (len(phase), nb, 4)).copy()
    for b, k in moving:
        u, theta = motion[k, :3], motion[k, 3:]
        at_origin = u + np.cross(theta, geo.rest_xpos[b.index] - centres[k])
        xpos[:, b.index] += s[:, None] * at_origin
        rot = _rotvec_quat(s[:, None] * theta[None, :])
        xquat[:, b.index] = quat_mul(rot, np.broadcast_to(geo.rest_xquat[b.index], rot.shape))
    return xpos, xquat


def log_check(recording: Recording, stage, result, frames: int = 48, amplitude_m: float = 15e-6) -> None:
    """Log every compared row of a check (:func:`stagesim.check.compare`) with an FEA match: the lumped
    mode and the FEA mode side by side on the row's timeline (:func:`check_timeline`; module notes),
    ``/check/current`` the row's numbers on it, ``/check/table`` all rows.

    Parameters
    ----------
    recording : Recording
    stage : stagesim.stage.Stage
        The stage the check was run on.
    result : stagesim.check.CheckResult
        With its shapes (as :func:`stagesim.check.compare` makes it).
    frames : int
        Frames per period (>= 4).
    amplitude_m : float
        Largest physical vertex displacement of either copy [m].
    """
    shapes = result.shapes
    if shapes is None:
        raise InputError("result", "the check result holds no mode shapes (make it with stagesim.check.compare)")
    if frames < 4:
        raise InputError("frames", f"need at least 4 frames per period, got {frames}")
    if not amplitude_m > 0:
        raise InputError("amplitude_m", f"must be > 0 m, got {amplitude_m!r} m")
    rr = rerun_module()
    model = stage.model
    geo = ensure_geometry(recording, model)
    st = recording.stream
    lo, hi = geo.bounds
    offset = np.array([(1.0 + _GAP) * float(hi[0] - lo[0]), 0.0, 0.0])
    for root in (FEA_ROOT, FEA_ROOT + "_rest"):
        st.log(root, rr.Transform3D(translation=offset), static=True, strict=True)
    recording._copy_offsets.append(offset)
    log_bodies(recording, geo, FEA_ROOT, FEA_ROOT + "_rest")
    analysis = _ANALYSIS.get(shapes.analysis, shapes.analysis)
    top = np.array([0.5 * (lo[0] + hi[0]), hi[1], hi[2]])
    st.log("/world/labels", rr.Points3D([top, top + offset], labels=["lumped model", f"FEA ({analysis})"],
                                        radii=rr.Radius.ui_points(1.0), show_labels=True), static=True, strict=True)

    part_of = {b.name: stage.mechanism.part_of(b.name) for b in geo.bodies}
    pm = shapes.parts
    motions = shapes.fea_motions[shapes.analysis]
    phase = 2.0 * np.pi * np.arange(frames) / frames
    reference = "3-D" if result.reference == "3d" else "mean of plane stress and plane strain"
    rows = ["| # | lumped mode | plane | lumped [Hz] | FEA [Hz] | error | MAC | timeline |",
            "|---|---|---|---|---|---|---|---|"]
    for row in result.modes:
        j = shapes.fea_index(row)
        if j is None or row.fea_hz is None:
            rows.append(f"| {row.index} | {row.label} | {row.plane} | {row.lumped_hz:.1f} | - | - | - | "
                        "(no FEA match) |")
            continue
        fea = motions[j]
        lumped = pm.motions[row.index]
        sign = 1.0 if np.einsum("ki,kij,kj->", lumped, pm.mass, fea) >= 0.0 else -1.0
        xpos, xquat = mode_frames(model, geo, shapes.lumped.modes[row.index].shape, phase, amplitude_m)
        fpos, fquat = fea_part_frames(geo, part_of, pm.parts, pm.centres, sign * fea, phase, amplitude_m)
        name = check_timeline(row)
        index = rr.TimeColumn(name, sequence=np.arange(frames))
        send_poses(recording, geo, index, xpos, xquat, STAGE_ROOT)
        send_poses(recording, geo, index, fpos, fquat, FEA_ROOT)
        shown = next(b for b in row.bounds if b.analysis == shapes.analysis)
        of_shape = ("" if result.reference == "3d" else
                    f"The FEA frequency is the mean of the 2-D bounds; the shape shown is the {analysis} mode "
                    f"({shown.fea_hz:.1f} Hz). ")
        text = (f"# {row.label}\n\n| | lumped | FEA |\n|---|---|---|\n"
                f"| frequency | {row.lumped_hz:.1f} Hz | {row.fea_hz:.1f} Hz |\n"
                f"| label | {row.label} | {row.fea_label} |\n\n{of_shape}"
                f"error {100.0 * row.error_rel:+.2f} % against the {reference}, MAC {row.mac:.3f}, {row.plane}. "
                f"Left the lumped model, right the FEA's rigid part motions; one period, {frames} frames, "
                f"largest displacement {amplitude_m * 1e6:g} um, shown x{recording.exaggeration:g}.")
        st.send_columns("/check/current", indexes=[rr.TimeColumn(name, sequence=[0])],
                        columns=rr.TextDocument.columns(text=[text], media_type=["text/markdown"]), strict=True)
        rows.append(f"| {row.index} | {row.label} | {row.plane} | {row.lumped_hz:.1f} | {row.fea_hz:.1f} | "
                    f"{100.0 * row.error_rel:+.2f} % | {row.mac:.3f} | `{name}` |")
        recording._mode_timelines.append(name)
    recording._text("/check/table", f"# Check against the FEA ({reference})\n\nSelect a row's timeline to "
                                    "animate the lumped mode (left) and the FEA mode (right).\n\n"
                                    + "\n".join(rows) + "\n")
    if "/check/current" not in recording._texts:
        recording._texts.append("/check/current")
