"""Undamped modes of a stage from its reduced mass and stiffness matrices, labelled by dominant motion.

A mode's label names the part with most kinetic energy, as the design file names it, and its dominant
motion; every label of a result is unique. The part roles and the axes come from the model
(:mod:`stagesim.annotations`), so labels need no naming convention:

* the platform (role ``platform``): ``platform <axis>`` for in-plane translation, with the declared axis
  whose direction is nearest to the motion (``platform in-plane`` without axes), ``platform z``,
  ``platform yaw`` (rotation about z) or ``platform tilt`` (about an in-plane axis);
* any other part ``P``: ``P twist`` (rotation about an in-plane axis: the lever twisting modes of
  Yong et al. 2009, Fig. 4), ``P bounce`` (out-of-plane translation) or ``P in-plane``;
* a label that is already taken gets the suffix `` 2``, `` 3``, ... in order of frequency.

Each mode also carries its kinetic-energy share per part (summing to 1) and the platform's in-plane
direction of motion, so mixed modes show at a glance.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from stagesim.annotations import Mechanism, model_mechanism
from stagesim.blas import single_blas_thread
from stagesim.exceptions import InputError
from stagesim.kinetic import body_energy, body_jacobians, kinetic_energies
from stagesim.linear import LinearSystem

__all__ = [
    "Mode", "ModalResult", "compute_modes", "body_energy", "label_mode", "out_of_plane_share",
    "twist_mode", "in_plane_stage_mode", "direction_deg", "dominant_motion",
]

_GROUPS = {"in-plane": ("tx", "ty"), "z": ("tz",), "yaw": ("rz",), "tilt": ("rx", "ry")}


@dataclass(frozen=True)
class Mode:
    """One mode.

    Attributes
    ----------
    index : int
        0-based, by increasing frequency.
    frequency_hz : float
        Undamped natural frequency [Hz].
    label : str
        Dominant part and motion, unique within its result, e.g. ``platform x``, ``x_lever twist``.
    shape : (nv,) float
        Mass-normalised joint-space shape (phi^T M phi = 1) [1/sqrt(kg)...].
    energy : dict
        Kinetic-energy share of each part and motion, ``{(part, motion): share}`` summing to 1.
    platform_direction_deg : float or None
        In-plane direction of the platform's translation, degrees from world x in [-90, 90) [deg]
        (None without a platform).
    part : str
        The dominant part (most kinetic energy).
    motion : str
        Its dominant motion as the label says it: an axis name, ``in-plane``, ``z``, ``yaw``, ``tilt``
        (platform), ``twist``, ``bounce``, ``in-plane`` (other parts).
    role : str
        The dominant part's role (``platform``, ``free``).
    """

    index: int
    frequency_hz: float
    label: str
    shape: np.ndarray
    energy: dict
    platform_direction_deg: float | None = None
    part: str = ""
    motion: str = ""
    role: str = "free"

    @property
    def omega(self) -> float:
        """Angular frequency [rad/s]."""
        return 2.0 * np.pi * self.frequency_hz

    @property
    def energy_share(self) -> dict[str, float]:
        """Kinetic-energy share per part [-], summing to 1."""
        out: dict[str, float] = {}
        for (part, _), e in self.energy.items():
            out[part] = out.get(part, 0.0) + e
        return out


@dataclass(frozen=True)
class ModalResult:
    modes: tuple[Mode, ...]

    def first(self, label: str) -> Mode:
        """Lowest mode with this label; KeyError if none."""
        for mode in self.modes:
            if mode.label == label:
                return mode
        raise KeyError(f"no mode labelled {label!r} among the first {len(self.modes)}")

    def frequencies_hz(self) -> np.ndarray:
        return np.array([m.frequency_hz for m in self.modes])


def direction_deg(vx: float, vy: float) -> float:
    """Direction of the in-plane vector (vx, vy) as a line, degrees from x in [-90, 90) [deg]."""
    angle = float(np.degrees(np.arctan2(vy, vx)))
    return (angle + 90.0) % 180.0 - 90.0


def _nearest_axis(mechanism: Mechanism, angle_deg: float) -> str | None:
    """Declared axis whose direction (as a line) is nearest to `angle_deg`."""
    best, best_gap = None, np.inf
    for axis in mechanism.axes:
        gap = abs(direction_deg(np.cos(np.radians(axis.direction_deg - angle_deg)),
                                np.sin(np.radians(axis.direction_deg - angle_deg))))
        if gap < best_gap:
            best, best_gap = axis.name, gap
    return best


def dominant_motion(energy: dict, mechanism: Mechanism | None = None,
                    platform_direction: float | None = None) -> tuple[str, str]:
    """(part, motion) of the dominant part and motion (module notes).

    Parameters
    ----------
    energy : dict
        ``{(part, motion): share}``.
    mechanism : Mechanism, optional
        Roles and axes; without it no part is treated as the platform.
    platform_direction : float, optional
        The platform's in-plane direction of motion [deg], to name the nearest axis.
    """
    parts: dict[str, float] = {}
    for (part, _), e in energy.items():
        parts[part] = parts.get(part, 0.0) + e
    part = max(parts, key=parts.get)
    groups = {g: sum(energy.get((part, m), 0.0) for m in motions) for g, motions in _GROUPS.items()}
    motion = max(groups, key=groups.get)
    if mechanism is not None and mechanism.roles.get(part) == "platform":
        if motion == "in-plane" and platform_direction is not None:
            axis = _nearest_axis(mechanism, platform_direction)
            return part, axis if axis is not None else "in-plane"
        return part, motion
    return part, {"in-plane": "in-plane", "z": "bounce", "yaw": "in-plane", "tilt": "twist"}[motion]


def label_mode(energy: dict, mechanism: Mechanism | None = None, platform_direction: float | None = None) -> str:
    """Label ``"<part> <motion>"`` of :func:`dominant_motion`, before the uniqueness suffix."""
    part, motion = dominant_motion(energy, mechanism, platform_direction)
    return f"{part} {motion}"


def _unique(labels: list[str]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for label in labels:
        seen[label] = seen.get(label, 0) + 1
        out.append(label if seen[label] == 1 else f"{label} {seen[label]}")
    return out


def compute_modes(model: mujoco.MjModel, linear: LinearSystem, n: int = 10) -> ModalResult:
    """The `n` lowest undamped modes: eig(T^T K T, T^T M T), shapes mapped back by q = T x.

    Parameters
    ----------
    model : mujoco.MjModel
        Built by stagesim (its annotations give the part roles and axes of the labels).
    linear : LinearSystem
        From :func:`stagesim.linear.linear_system` of the same model.
    n : int
        Number of modes, 1 up to the number of independent DOF.

    Raises
    ------
    InputError
        `n` outside 1 .. the number of independent DOF (key ``n``).

    Notes
    -----
    On one BLAS thread (as :func:`stagesim.linear.linear_system`): the generalised eigenproblem of a
    104-DOF stage took 14.5 ms with two threads and a fraction of it with one.
    """
    with single_blas_thread():
        return _compute_modes(model, linear, n)


def _compute_modes(model: mujoco.MjModel, linear: LinearSystem, n: int) -> ModalResult:
    Mr, Kr = linear.reduced_mass, linear.reduced_stiffness
    ndof = Mr.shape[0]
    if not 1 <= n <= ndof:
        raise InputError("n", f"{n} modes requested; the model has {ndof} independent DOF (1 .. {ndof})")
    w2, x = scipy.linalg.eigh(Kr, Mr, subset_by_index=[0, n - 1])
    mechanism = model_mechanism(model)
    data = linear.reference
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
    shapes = linear.basis @ x
    jacobians = body_jacobians(model, data, mechanism)
    energies = kinetic_energies(model, jacobians, shapes)
    platform = mechanism.platform
    platform_rows = None
    if platform is not None and platform in jacobians.parts:
        # (2, nv) the platform's centre-of-mass velocity along x, y (its bodies' mass-weighted mean)
        members = [i for i, p in enumerate(jacobians.parts) if p == platform]
        m = model.body_mass[[jacobians.ids[i] for i in members]]
        platform_rows = np.einsum("b,bin->in", m / m.sum(), jacobians.translation[members])[:2]
    directions, labels, shares, dominant = [], [], [], []
    for i in range(n):
        total = sum(energies[i].values())
        share = {k: v / total for k, v in energies[i].items()}
        direction = None
        if platform_rows is not None:
            vx, vy = platform_rows @ shapes[:, i]
            direction = direction_deg(vx, vy)
        part, motion = dominant_motion(share, mechanism, direction)
        directions.append(direction)
        shares.append(share)
        dominant.append((part, motion))
        labels.append(f"{part} {motion}")
    modes = tuple(
        Mode(i, float(np.sqrt(max(w2[i], 0.0)) / (2 * np.pi)), label, shapes[:, i], share, direction, part, motion,
             mechanism.roles.get(part, "free"))
        for i, (label, share, direction, (part, motion)) in enumerate(zip(_unique(labels), shares, directions,
                                                                            dominant)))
    return ModalResult(modes)


def out_of_plane_share(mode: Mode, part: str) -> float:
    """Share of the mode's kinetic energy in `part`'s out-of-plane motion (tz, rx, ry) [-]."""
    return sum(mode.energy.get((part, m), 0.0) for m in ("tz", "rx", "ry"))


def twist_mode(result: ModalResult, part: str) -> Mode:
    """The mode in which `part` moves most out of plane: the largest share of its tz, rx, ry energy.

    For a lever this is the lumped-model counterpart of the lever twisting mode of Yong et al. 2009,
    Fig. 4 (the default stage's derivation fits it). KeyError if no mode moves `part` out of plane.
    """
    best = max(result.modes, key=lambda m: out_of_plane_share(m, part))
    if out_of_plane_share(best, part) <= 0.0:
        raise KeyError(f"no mode moves part {part!r} out of plane")
    return best


def in_plane_stage_mode(result: ModalResult, axis: str) -> Mode:
    """The lowest mode in which the platform dominates, translating in-plane nearest to `axis`.

    That is the first in-plane resonance along the axis (label ``<platform> <axis>``).
    """
    for mode in result.modes:
        if mode.role == "platform" and mode.motion == axis:
            return mode
    raise KeyError(f"no in-plane platform mode along axis {axis!r} among the first {len(result.modes)}")
