"""The stage in 3-D: meshes and joints of a compiled model at rest, exaggerated body poses, forward kinematics."""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

from stagesim.annotations import model_mechanism
from stagesim.elements import model_elements
from stagesim.exceptions import AnalysisError
from stagesim.recording.entities import JOINT_COLOUR, REST_COLOUR, rerun_module
from stagesim.recording.stream import Recording

__all__ = ["POSE_RATE_HZ", "StageGeometry", "stage_geometry", "exaggerated_transforms", "body_poses", "pose_indices",
           "ensure_geometry", "log_bodies", "send_poses", "platform_part", "quat_mul", "quat_rotate", "STAGE_ROOT"]

#: Rate of the 3-D poses of a scan [Hz]: 100 us apart, about 4 frames per period of the 2.7 kHz modes.
#: Signals are never decimated.
POSE_RATE_HZ = 10e3


def platform_part(model: mujoco.MjModel) -> str | None:
    """The part with role ``platform`` (its scan path is traced), None for a model without annotations."""
    try:
        return model_mechanism(model).platform
    except AnalysisError:
        return None


@dataclass(frozen=True)
class _BodyGeometry:
    name: str
    index: int
    meshes: list  # (geom name, vertices (3k, 3) rest world [m], normals (3k, 3), rgba (4,) uint8)
    joints: list  # (label, position (3,) rest world [m])
    fixed: bool  # welded to the world: never moves, no transform logged
    edges: np.ndarray  # (k, 2, 3) feature edges (outline) in rest world coordinates [m]


@dataclass(frozen=True)
class StageGeometry:
    """Rest pose and per-body meshes of a model (from the compiled model's own mesh data).

    Attributes
    ----------
    rest_xpos : (nbody, 3) float
        Body origins at ``qpos0`` [m].
    rest_xquat : (nbody, 4) float
        Body orientations at ``qpos0``, MuJoCo order w, x, y, z.
    bodies : list
        Bodies with meshes or joints.
    """

    rest_xpos: np.ndarray
    rest_xquat: np.ndarray
    bodies: list

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper corner of all meshes at rest, (3,) each [m]."""
        pts = [m[1] for b in self.bodies for m in b.meshes] or [np.zeros((1, 3))]
        allp = np.vstack(pts)
        return allp.min(axis=0), allp.max(axis=0)

    def body_vertices(self, name: str) -> np.ndarray:
        """All mesh vertices of body `name` in rest world coordinates, (n, 3) [m] (flat-shaded: repeated)."""
        b = next(b for b in self.bodies if b.name == name)
        return np.vstack([m[1] for m in b.meshes]) if b.meshes else np.zeros((0, 3))


def _primitive_mesh(model: mujoco.MjModel, g: int):
    t, size = model.geom_type[g], model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if t == mujoco.mjtGeom.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if t == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1])
    if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(radius=size[0], height=2 * size[1])
    return None  # planes, ellipsoids, height fields: not in stagesim models


def stage_geometry(model: mujoco.MjModel) -> StageGeometry:
    """Meshes of every geom posed at ``qpos0``, grouped by body, and the flexure joints.

    Mesh geoms use ``model.mesh_vert``/``mesh_face`` (the trimesh prisms of :mod:`stagesim.geometry` that
    :mod:`stagesim.mjcf` put into the model, re-centred by MuJoCo) placed with the geom's rest pose
    ``geom_xpos``/``geom_xmat``, so the view is the model. Faces get their own vertices (flat shading).
    Joints are grouped by anchor (the six joints of a flexure share one) and sit on the body they move,
    labelled with the common stem of their names; a loop-closing spring element is one point, at its site
    on its first body.
    """
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)  # xpos/xquat are zero before kinematics runs
    # Loop-closing spring elements have no joints: show each at its site on body 1, named as the element.
    element_points: dict[int, dict[str, np.ndarray]] = {}
    for element in model_elements(model):
        body = int(model.site_bodyid[element.site1])
        element_points.setdefault(body, {})[element.name] = data.site_xpos[element.site1].copy()
    bodies = []
    for b in range(1, model.nbody):
        meshes, edges = [], []
        for g in np.nonzero(model.geom_bodyid == b)[0]:
            R = data.geom_xmat[g].reshape(3, 3)
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = model.geom_dataid[g]
                va, vn = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
                fa, fn = model.mesh_faceadr[mid], model.mesh_facenum[mid]
                verts, faces = model.mesh_vert[va:va + vn].astype(float), model.mesh_face[fa:fa + fn]
            else:
                prim = _primitive_mesh(model, g)
                if prim is None:
                    continue
                verts, faces = np.asarray(prim.vertices), np.asarray(prim.faces)
            world = verts @ R.T + data.geom_xpos[g]
            tri = world[faces]  # (nf, 3, 3)
            normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
            normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
            rgba = np.clip(np.round(model.geom_rgba[g] * 255), 0, 255).astype(np.uint8)
            name = model.geom(g).name or f"geom{g}"
            meshes.append((name, tri.reshape(-1, 3), np.repeat(normal, 3, axis=0), rgba))
            edges.append(_feature_edges(world, faces, normal))
        # The joints of one flexure share their anchor on the body: one point per anchor, labelled with the
        # common stem of its joints' names (a display label only).
        anchors: dict[tuple, list[str]] = {}
        xmat = data.xmat[b].reshape(3, 3)
        for j in np.nonzero(model.jnt_bodyid == b)[0]:
            anchors.setdefault(tuple(np.round(model.jnt_pos[j], 12)), []).append(model.joint(j).name or f"joint{j}")
        joints: dict[str, np.ndarray] = {}
        for pos, names in anchors.items():
            joints[_joint_label(names)] = data.xpos[b] + xmat @ np.array(pos)
        joints.update(element_points.get(b, {}))
        if meshes or joints:
            bodies.append(_BodyGeometry(model.body(b).name, int(b), meshes, list(joints.items()),
                                        bool(model.body_weldid[b] == 0),
                                        np.concatenate(edges) if edges else np.zeros((0, 2, 3))))
    return StageGeometry(data.xpos.copy(), data.xquat.copy(), bodies)


def _joint_label(names: list[str]) -> str:
    """Label of the joints at one anchor: their names' common stem (``x_pivot_tx`` .. ``x_pivot_rz`` ->
    ``x_pivot``), or the one joint's name."""
    if len(names) == 1:
        return names[0]
    stem = os.path.commonprefix(names).rstrip("_")
    return stem or "+".join(names)


def _feature_edges(verts: np.ndarray, faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(k, 2, 3) edges of a triangle mesh where the surface bends (> ~1 deg) or ends: its outline."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    owner = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((e[:, 1], e[:, 0]))
    e, owner = e[order], owner[order]
    same = np.all(e[1:] == e[:-1], axis=1)
    keep = np.ones(len(e), dtype=bool)
    pair = np.nonzero(same)[0]  # e[k] and e[k + 1] are one edge shared by two faces
    smooth = np.einsum("ij,ij->i", normals[owner[pair]], normals[owner[pair + 1]]) > 0.9998
    keep[pair[smooth]] = False
    keep[pair + 1] = False  # each shared edge once
    return verts[e[keep]]


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of wxyz quaternions, broadcasting."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors v (..., 3) by wxyz quaternions q (..., 4)."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def exaggerated_transforms(xpos: np.ndarray, xquat: np.ndarray, rest_xpos: np.ndarray, rest_xquat: np.ndarray,
                           scale: float) -> tuple[np.ndarray, np.ndarray]:
    """Rigid transforms that move rest-world points of a body by `scale` times its real displacement.

    The body's translation from rest is scaled, ``x_vis = x0 + s (x - x0)``, and so is its rotation from
    rest, ``R_vis = exp(s log(R R0^T))``; a point w of the rest body goes to ``R_vis (w - x0) + x_vis``. To
    first order this is s times the real displacement field, so bodies joined at a flexure stay joined.

    Parameters
    ----------
    xpos, xquat : (n, 3), (n, 4) float
        Body positions [m] and orientations (w, x, y, z) over time.
    rest_xpos, rest_xquat : (3,), (4,) float
        The body at rest.
    scale : float
        Exaggeration factor [-].

    Returns
    -------
    translation : (n, 3) float
        [m], applied after the rotation.
    quaternion : (n, 4) float
        Rerun order x, y, z, w.
    """
    q0_conj = rest_xquat * np.array([1.0, -1.0, -1.0, -1.0])
    rel = quat_mul(xquat, q0_conj)
    rel *= np.where(rel[:, :1] < 0, -1.0, 1.0)  # shortest rotation
    vec = rel[:, 1:]
    s = np.linalg.norm(vec, axis=1, keepdims=True)
    angle = 2.0 * np.arctan2(s[:, 0], rel[:, 0])[:, None]
    axis = np.divide(vec, s, out=np.zeros_like(vec), where=s > 0)
    half = 0.5 * scale * angle
    q = np.concatenate([np.cos(half), np.sin(half) * axis], axis=1)
    x_vis = rest_xpos + scale * (xpos - rest_xpos)
    translation = x_vis - quat_rotate(q, np.broadcast_to(rest_xpos, x_vis.shape))
    return translation, q[:, [1, 2, 3, 0]]


def ensure_geometry(rec: Recording, model: mujoco.MjModel) -> StageGeometry:
    if rec._geometry is not None:
        return rec._geometry
    rr = rerun_module()
    geo = stage_geometry(model)
    rec.stream.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True, strict=True)
    log_bodies(rec, geo, STAGE_ROOT, "/world/rest")
    rec._geometry = geo
    return geo


#: Entity path of the stage's bodies in the 3-D view.
STAGE_ROOT = "/world/stage"


def log_bodies(rec: Recording, geo: StageGeometry, root: str, rest_root: str) -> None:
    """Log every body's meshes and joint points under ``<root>/<body>`` and the moving bodies' rest
    outlines under ``<rest_root>/<body>`` (static)."""
    rr = rerun_module()
    st = rec.stream
    for b in geo.bodies:
        base = f"{root}/{b.name}"
        for name, verts, normals, rgba in b.meshes:
            st.log(f"{base}/{name}", rr.Mesh3D(vertex_positions=verts.astype(np.float32),
                                               vertex_normals=normals.astype(np.float32),
                                               albedo_factor=rgba), static=True, strict=True)
        if not b.fixed and len(b.edges):
            st.log(f"{rest_root}/{b.name}", rr.LineStrips3D(b.edges.astype(np.float32), radii=rr.Radius.ui_points(0.75),
                                                            colors=REST_COLOUR), static=True, strict=True)
        if b.joints:
            st.log(f"{base}/joints", rr.Points3D([p for _, p in b.joints], labels=[n for n, _ in b.joints],
                                                 radii=4e-4, colors=JOINT_COLOUR, show_labels=False),
                   static=True, strict=True)


def send_poses(rec: Recording, geo: StageGeometry, index, xpos: np.ndarray, xquat: np.ndarray,
               root: str = STAGE_ROOT) -> None:
    """The moving bodies' poses (xpos (n, nbody, 3) [m], xquat (n, nbody, 4) w, x, y, z) on the
    timeline `index`, as transforms of ``<root>/<body>`` exaggerated by the recording's factor."""
    rr = rerun_module()
    for b in geo.bodies:
        if b.fixed:
            continue
        t, q = exaggerated_transforms(xpos[:, b.index], xquat[:, b.index], geo.rest_xpos[b.index],
                                      geo.rest_xquat[b.index], rec.exaggeration)
        rec.stream.send_columns(f"{root}/{b.name}", indexes=[index],
                                columns=rr.Transform3D.columns(translation=t, quaternion=q), strict=True)


def body_poses(model: mujoco.MjModel, qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World poses of every body for each row of `qpos` (forward kinematics).

    Parameters
    ----------
    qpos : (n, nq) float
        Joint positions.

    Returns
    -------
    xpos : (n, nbody, 3) float
        [m].
    xquat : (n, nbody, 4) float
        w, x, y, z.
    """
    qpos = np.atleast_2d(qpos)
    data = mujoco.MjData(model)
    xpos = np.empty((len(qpos), model.nbody, 3))
    xquat = np.empty((len(qpos), model.nbody, 4))
    for k, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        xpos[k] = data.xpos
        xquat[k] = data.xquat
    return xpos, xquat


def pose_indices(time: np.ndarray, rate_hz: float = POSE_RATE_HZ) -> np.ndarray:
    """Indices of the samples kept for the 3-D view: about one per 1/rate_hz, first and last included."""
    time = np.asarray(time, dtype=float)
    if len(time) < 2:
        return np.arange(len(time))
    dt = float(np.median(np.diff(time)))
    step = max(1, int(round(1.0 / (rate_hz * dt)))) if dt > 0 else 1
    idx = np.arange(0, len(time), step)
    if idx[-1] != len(time) - 1:
        idx = np.append(idx, len(time) - 1)
    return idx
