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

import functools
import math
from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.linalg

from stagesim.annotations import MECHANISM_TEXT, Mechanism, model_mechanism
from stagesim.blas import single_blas_thread
from stagesim.exceptions import InputError
from stagesim.kinetic import MOTIONS, BodyJacobians, body_energy, body_jacobians, energy_table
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
    return _as_line(float(np.degrees(np.arctan2(vy, vx))))


def _as_line(angle_deg: float) -> float:
    """A direction [deg] as a line's, in [-90, 90) [deg]."""
    return (angle_deg + 90.0) % 180.0 - 90.0


def _nearest_axes(mechanism: Mechanism, angles_deg: list[float]) -> list[str | None]:
    """Declared axis whose direction (as a line) is nearest to each angle [deg] (None without axes).

    The gap to an axis is |direction_deg(cos d, sin d)| with d the angle from the axis, in radians; the
    trigonometry is elementwise, so each gap has the value of its own scalar computation.
    """
    names = [axis.name for axis in mechanism.axes]
    delta = np.radians(np.array([axis.direction_deg for axis in mechanism.axes])[None, :]
                       - np.array(angles_deg, dtype=float)[:, None])  # (angles, axes)
    out = []
    for gaps in np.degrees(np.arctan2(np.sin(delta), np.cos(delta))).tolist():
        best, best_gap = None, np.inf
        for name, gap in zip(names, gaps):
            gap = abs(_as_line(gap))
            if gap < best_gap:
                best, best_gap = name, gap
        out.append(best)
    return out


def _motion_name(part: str, group: str, mechanism: Mechanism | None, nearest) -> str:
    """The motion as a label says it (module notes) for the dominant part and its dominant motion group (a
    key of ``_GROUPS``); `nearest()` gives the declared axis nearest to the platform's direction of motion
    (None if there is none), `nearest` is None if that direction is not known."""
    if mechanism is not None and mechanism.roles.get(part) == "platform":
        if group == "in-plane" and nearest is not None:
            axis = nearest()
            return axis if axis is not None else "in-plane"
        return group
    return {"in-plane": "in-plane", "z": "bounce", "yaw": "in-plane", "tilt": "twist"}[group]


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
    group = max(groups, key=groups.get)
    nearest = None if platform_direction is None else lambda: _nearest_axes(mechanism, [platform_direction])[0]
    return part, _motion_name(part, group, mechanism, nearest)


def _part_blocks(keys: list) -> list[tuple[str, int, int]]:
    """(part, first column, number of columns) of each part in the keys of :func:`stagesim.kinetic.energy_table`
    (each part's six MOTIONS, then its ``deformation`` if it has several bodies)."""
    blocks, i, six = [], 0, len(MOTIONS)
    while i < len(keys):
        part = keys[i][0]
        width = six + 1 if i + six < len(keys) and keys[i + six] == (part, "deformation") else six
        blocks.append((part, i, width))
        i += width
    return blocks


def _dominant_motions(keys: list, shares: np.ndarray, mechanism: Mechanism, directions: list) -> list[tuple[str, str]]:
    """:func:`dominant_motion` of each row of `shares` as a dict with `keys`, all rows at once.

    Parameters
    ----------
    keys : list of (str, str)
        ``(part, motion)`` of each column, as :func:`stagesim.kinetic.energy_table` gives them.
    shares : (n, len(keys)) float
        Kinetic-energy shares without NaN, one mode per row [-].
    mechanism : Mechanism
        Roles and axes.
    directions : list of float or None
        The platform's in-plane direction of motion in each mode [deg].

    Notes
    -----
    The same additions as :func:`dominant_motion`, elementwise across modes and parts: a part's total adds
    its shares in the keys' order, as a running sum (``np.add.accumulate``, in order by definition), a
    motion group's sum its motions' shares in the order of ``_GROUPS``. dominant_motion's sums start at 0
    and a part without deformation is padded with a zero here: either changes at most the sign of a zero
    sum, which no comparison sees. ``argmax`` then picks the first largest, as ``max`` over a dict does
    when no value is NaN.
    """
    n = len(shares)
    blocks = _part_blocks(keys)
    names = [part for part, _, _ in blocks]
    width = max(w for _, _, w in blocks)
    if all(w == width for _, _, w in blocks):
        by_part = shares.reshape(n, len(blocks), width)
    else:
        padded = np.concatenate([shares, np.zeros((n, 1))], axis=1)  # column -1: zero
        by_part = padded[:, [list(range(start, start + w)) + [-1] * (width - w) for _, start, w in blocks]]
    # by_part (n, parts, width): each part's shares in the order of MOTIONS, then its deformation.
    part = np.argmax(np.add.accumulate(by_part, axis=2)[:, :, -1], axis=1)  # (n,)
    chosen = by_part[np.arange(n), part]  # (n, width)
    sums = np.empty((n, len(_GROUPS)))
    for g, motions in enumerate(_GROUPS.values()):
        total = chosen[:, MOTIONS.index(motions[0])]
        for m in motions[1:]:
            total = total + chosen[:, MOTIONS.index(m)]
        sums[:, g] = total
    group = np.argmax(sums, axis=1)  # (n,)
    group_names = list(_GROUPS)
    dominant = [(names[p], group_names[g]) for p, g in zip(part.tolist(), group.tolist())]
    # The platform's in-plane modes are named after the nearest axis: every gap at once.
    asked = [k for k, (part, group) in enumerate(dominant) if group == "in-plane" and directions[k] is not None
             and mechanism.roles.get(part) == "platform"]
    nearest = dict(zip(asked, _nearest_axes(mechanism, [directions[k] for k in asked])))
    out = []
    for k, (part, group) in enumerate(dominant):
        known = None if directions[k] is None else (lambda k=k: nearest[k])
        out.append((part, _motion_name(part, group, mechanism, known)))
    return out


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
    w2, x = _lowest_eigenpairs(Kr, Mr, n)
    mechanism = _mechanism(model)
    data = linear.reference
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
    shapes = linear.basis @ x
    jacobians = body_jacobians(model, data, mechanism)
    keys, energies = energy_table(model, jacobians, shapes)
    directions = _platform_directions(model, mechanism, jacobians, shapes)
    # Each mode's kinetic-energy shares e / total (an IEEE division, elementwise as in Python).
    rows = energies.tolist()
    totals = [sum(row) for row in rows]  # as sum(dict.values()): the keys' order, one at a time
    shares = energies / np.array(totals)[:, None] if keys and 0.0 not in totals else None
    if shares is not None and not np.isnan(shares).any():
        share_rows = shares.tolist()
        dominant = _dominant_motions(keys, shares, mechanism, directions)
    else:  # no body with mass, a mode without kinetic energy, a NaN: mode by mode (and Python's errors)
        share_rows = [[e / total for e in row] for row, total in zip(rows, totals)]
        dominant = [dominant_motion(dict(zip(keys, share)), mechanism, direction)
                    for share, direction in zip(share_rows, directions)]
    labels = _unique([f"{part} {motion}" for part, motion in dominant])
    # max(w2, 0): a round-off negative eigenvalue (a mode without stiffness) gives 0 Hz. (math.sqrt and
    # np.sqrt are both IEEE square roots.)
    frequencies = [math.sqrt(max(w, 0.0)) / (2 * np.pi) for w in w2.tolist()]
    roles = mechanism.roles
    return ModalResult(tuple(
        Mode(i, frequencies[i], labels[i], shapes[:, i], dict(zip(keys, share_rows[i])), directions[i], part, motion,
             roles.get(part, "free"))
        for i, (part, motion) in enumerate(dominant)))


_MECHANISMS: dict[bytes, Mechanism] = {}  # the parsed annotations by their text


def _mechanism(model: mujoco.MjModel) -> Mechanism:
    """:func:`stagesim.annotations.model_mechanism` of `model`, parsed once per annotation text: the variants
    of a design sweep share theirs, and the JSON parse costs several times the look-up. Read only."""
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, MECHANISM_TEXT)
    if tid < 0:
        return model_mechanism(model)  # its error
    start = int(model.text_adr[tid])
    text = model.text_data[start:start + int(model.text_size[tid])]
    mechanism = _MECHANISMS.get(text)
    if mechanism is None:
        if len(_MECHANISMS) >= 64:
            _MECHANISMS.clear()
        mechanism = _MECHANISMS[text] = model_mechanism(model)
    return mechanism


@functools.lru_cache(maxsize=64)
def _gvx_workspace(n: int) -> int | None:
    """Optimal LAPACK workspace of ``dsygvx`` for order `n`, as :func:`scipy.linalg.eigh` queries it (None if
    the query fails). It sets the block size of the tridiagonal reduction, so it must be the same to get the
    same bits."""
    work, info = scipy.linalg.lapack.dsygvx_lwork(n, uplo="L")
    return int(work) if info == 0 else None


def _lowest_eigenpairs(K: np.ndarray, M: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The `n` lowest eigenpairs of K x = w2 M x: ``scipy.linalg.eigh(K, M, subset_by_index=[0, n - 1])``.

    Parameters
    ----------
    K, M : (m, m) float
        Stiffness and (positive definite) mass matrices; the lower triangles are used.
    n : int
        Number of eigenpairs, 1 <= n <= m.

    Returns
    -------
    w2 : (n,) float
        Eigenvalues, ascending [rad^2/s^2].
    x : (m, n) float
        Eigenvectors, x^T M x = 1.

    Notes
    -----
    The LAPACK routine eigh chooses for this problem (``dsygvx``, the same arguments and workspace), called
    directly: the wrapper's validation costs about a fifth of the solve at a stage's sizes. Non-finite
    input, other dtypes and LAPACK failures go through eigh itself, for its errors and messages.
    """
    lwork = _gvx_workspace(K.shape[0])
    if (lwork is None or K.dtype != np.float64 or M.dtype != np.float64 or not np.isfinite(K).all()
            or not np.isfinite(M).all()):
        return scipy.linalg.eigh(K, M, subset_by_index=[0, n - 1])
    w2, x, found, _, info = scipy.linalg.lapack.dsygvx(K, M, itype=1, jobz="V", range="I", uplo="L", il=1, iu=n,
                                                       lwork=lwork)
    if info != 0:
        return scipy.linalg.eigh(K, M, subset_by_index=[0, n - 1])
    return w2[:found], x[:, :found]


def _platform_directions(model: mujoco.MjModel, mechanism: Mechanism, jacobians: BodyJacobians,
                         shapes: np.ndarray) -> list:
    """In-plane direction of the platform's centre-of-mass motion in each shape (column of `shapes`), degrees
    from world x in [-90, 90) [deg]; None for every shape without a platform body with mass."""
    platform = mechanism.platform
    if platform is None or platform not in jacobians.parts:
        return [None] * shapes.shape[1]
    # (2, nv): the platform's centre-of-mass velocity along x, y (its bodies' mass-weighted mean).
    members = [i for i, p in enumerate(jacobians.parts) if p == platform]
    m = model.body_mass[[jacobians.ids[i] for i in members]]
    rows = np.einsum("b,bin->in", m / m.sum(), jacobians.translation[members])[:2]
    # One matrix-vector product per shape, as rows @ shapes[:, i] (a matrix product could round differently).
    vx, vy = np.ascontiguousarray(np.matmul(rows, shapes.T[:, :, None])[..., 0].T)
    # direction_deg of each (vx, vy): elementwise, so the same values as one at a time.
    return [_as_line(angle) for angle in np.degrees(np.arctan2(vy, vx)).tolist()]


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
