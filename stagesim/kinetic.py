"""Kinetic energy of a motion of the stage, split by part and by motion component.

For a joint velocity q' each part's motion is reduced to a rigid motion: the velocity v of its centre of
mass and the angular velocity Omega = I^-1 L that carry its linear momentum and its angular momentum L
about that centre (for a part of one body, that body's v and w). Its kinetic energy is split into
translation along world x, y, z (1/2 M v_k^2) and rotation about world x, y, z (1/2 I_kk Omega_k^2, the
inertia in world axes; the cross terms are left out of the split), and ``deformation``: what the bodies'
own energies hold beyond that rigid motion (zero for a rigid part). A part is one body, or several: the
ghost copies of the weld formulation and the nodes of an elastic part
(:class:`stagesim.annotations.Mechanism.bodies`). Modes use it for their labels and energy shares
(:mod:`stagesim.modes`); the stage builder to name a mode without stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from stagesim.annotations import Mechanism

__all__ = ["MOTIONS", "BodyJacobians", "body_jacobians", "energy_table", "kinetic_energies", "body_energy"]

#: Motion components, in this order everywhere (then ``deformation`` for parts of several bodies).
MOTIONS = ("tx", "ty", "tz", "rx", "ry", "rz")


@dataclass(frozen=True)
class BodyJacobians:
    """Jacobians of the bodies that carry mass, at one configuration.

    Attributes
    ----------
    ids : list of int
        Body ids.
    parts : list of str
        The part each body belongs to.
    translation, rotation : (nb, 3, nv) float
        CoM translation and rotation Jacobians, world axes.
    inertia : (nb, 3, 3) float
        Each body's inertia about its centre of mass in world axes [kg m^2].
    com : (nb, 3) float
        Centres of mass [m].
    """

    ids: list
    parts: list
    translation: np.ndarray
    rotation: np.ndarray
    inertia: np.ndarray
    com: np.ndarray


def body_jacobians(model: mujoco.MjModel, data: mujoco.MjData, mechanism: Mechanism | None = None) -> BodyJacobians:
    """Jacobians of every body with mass at `data`'s kinematics (``mj_kinematics`` and ``mj_comPos`` done)."""
    # `not <= 0` rather than `> 0`: a body of NaN mass is kept, as a per-body test would keep it.
    ids = [b for b, m in enumerate(model.body_mass.tolist()) if b > 0 and not m <= 0.0]
    if not ids:
        return BodyJacobians([], [], np.array([]), np.array([]), np.array([]), np.array([]))
    nb, nv = len(ids), model.nv
    translation, rotation = np.zeros((nb, 3, nv)), np.zeros((nb, 3, nv))
    for i, b in enumerate(ids):
        mujoco.mj_jacBodyCom(model, data, translation[i], rotation[i], b)
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in ids]
    parts = [mechanism.part_of(name) for name in names] if mechanism is not None else names
    selected = np.array(ids)
    R = data.ximat[selected].reshape(nb, 3, 3)  # body frame -> world
    principal = np.zeros((nb, 9))
    principal[:, ::4] = model.body_inertia[selected]  # diag(I) in the body frame
    # R diag(I) R^T, one 3 x 3 product at a time (a batched matmul makes the same BLAS call per body).
    inertia = np.matmul(np.matmul(R, principal.reshape(nb, 3, 3)), R.transpose(0, 2, 1))
    return BodyJacobians(ids, parts, translation, rotation, inertia, data.xipos[selected])


def _rigid_motion_energies(mass: np.ndarray, com: np.ndarray, inertia: np.ndarray, v: np.ndarray, w: np.ndarray,
                           own: np.ndarray) -> np.ndarray:
    """Energies of the rigid motion of one part of several bodies and its deformation, for n motions.

    Parameters
    ----------
    mass : (m,) float
        The bodies' masses [kg].
    com : (m, 3) float
        Their centres of mass [m].
    inertia : (m, 3, 3) float
        Their inertias about their centres of mass, world axes [kg m^2].
    v, w : (n, m, 3) float
        Their centre-of-mass velocities [m/s] and angular velocities [rad/s] in each motion.
    own : (n, m, 6) float
        Their own energies per motion component [J].

    Returns
    -------
    (n, 7) float
        1/2 M v_c,k^2 (k = x, y, z), 1/2 I_kk Omega_k^2, then the deformation energy (the bodies' own
        energies beyond the rigid motion, at least 0) [J].

    Notes
    -----
    Every motion gets the same operations in the same order as one motion alone: elementwise across
    motions, and each reduction over the same contiguous memory layout as one motion's (nm, 3) or (nm, 6)
    block (numpy sums a contiguous row pairwise, a column in sequence), so the values do not depend on how
    many motions are passed.
    """
    v, w, own = np.ascontiguousarray(v), np.ascontiguousarray(w), np.ascontiguousarray(own)
    M = mass.sum()
    c = (mass[:, None] * com).sum(axis=0) / M
    r = com - c
    IP = sum(I + mb * (np.dot(rb, rb) * np.eye(3) - np.outer(rb, rb)) for I, mb, rb in zip(inertia, mass, r))
    vc = (mass[None, :, None] * v).sum(axis=1) / M  # (n, 3)
    # Angular momentum about the part's centre of mass, then Omega = I_P^-1 L (one 3 x 3 solve per motion).
    L = sum(np.matmul(I, w[:, b, :, None])[..., 0] + mb * np.cross(rb, v[:, b])
            for b, (I, mb, rb) in enumerate(zip(inertia, mass, r)))
    omega = np.linalg.solve(IP, L[:, :, None])[..., 0]
    rigid = np.concatenate([0.5 * M * vc**2, 0.5 * np.diag(IP) * omega**2], axis=1)  # (n, 6)
    deformation = own.reshape(len(own), -1).sum(axis=1) - sum(rigid.T)
    return np.concatenate([rigid, np.where(deformation > 0.0, deformation, 0.0)[:, None]], axis=1)


def energy_table(model: mujoco.MjModel, jacobians: BodyJacobians, qdots: np.ndarray) -> tuple[list, np.ndarray]:
    """:func:`kinetic_energies` as a table: the keys ``(part, motion)`` and one row of energies per motion.

    Parameters
    ----------
    model : mujoco.MjModel
        Gives the bodies' masses.
    jacobians : BodyJacobians
        Of `model`'s bodies with mass.
    qdots : (nv, n) float
        Joint velocities, one motion per column.

    Returns
    -------
    keys : list of (str, str)
        Part by part, in order of the parts' first bodies: the :data:`MOTIONS`, then ``deformation`` for a
        part of several bodies.
    energies : (n, len(keys)) float
        Kinetic energy of each motion per key [J].
    """
    v = np.einsum("bin,nk->kbi", jacobians.translation, qdots)  # (n, nb, 3)
    w = np.einsum("bin,nk->kbi", jacobians.rotation, qdots)
    mass = model.body_mass[jacobians.ids]
    I = jacobians.inertia
    own = np.empty(v.shape[:2] + (6,))  # (n, nb, 6): each body's 1/2 m v_k^2, then 1/2 I_kk w_k^2
    np.multiply(0.5 * mass[None, :, None], v**2, out=own[:, :, :3])
    np.multiply(0.5 * np.einsum("bii->bi", I)[None], w**2, out=own[:, :, 3:])
    groups: dict[str, list[int]] = {}
    for bi, part in enumerate(jacobians.parts):
        groups.setdefault(part, []).append(bi)
    if len(groups) == len(jacobians.parts):  # every part one body: the bodies' own energies, in order
        return [(part, motion) for part in groups for motion in MOTIONS], own.reshape(len(own), -1)
    keys, columns = [], []
    for part, members in groups.items():
        keys += [(part, motion) for motion in MOTIONS]
        if len(members) == 1:
            columns.append(own[:, members[0]])
        else:
            keys.append((part, "deformation"))
            columns.append(_rigid_motion_energies(mass[members], jacobians.com[members], I[members], v[:, members],
                                                  w[:, members], own[:, members]))
    return keys, np.concatenate(columns, axis=1)


def kinetic_energies(model: mujoco.MjModel, jacobians: BodyJacobians, qdots: np.ndarray) -> list[dict]:
    """Per-part, per-motion kinetic energies ``{(part, motion): J}`` of each column of `qdots` (nv, n)."""
    keys, energies = energy_table(model, jacobians, qdots)
    return [dict(zip(keys, row)) for row in energies.tolist()]


def body_energy(model: mujoco.MjModel, data: mujoco.MjData, qdot: np.ndarray, mechanism: Mechanism | None = None) -> dict:
    """Kinetic energy ``{(part, motion): J}`` of the joint velocity `qdot` (nv,) [J] (module notes)."""
    return kinetic_energies(model, body_jacobians(model, data, mechanism), np.asarray(qdot, dtype=float)[:, None])[0]
