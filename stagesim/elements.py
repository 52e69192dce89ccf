"""Loop-closing spring elements: lumping of parallel flexures, plugin configuration, linearisation.

A flexure that closes a kinematic loop of the mechanism is not a chain of joints but a compiled 6-DOF
spring-damper between the two bodies it joins, the ``stagesim.flexure`` MuJoCo passive-force plugin
(``stagesim/plugins/flexure/README.md``). The element measures the relative pose of two sites against
their relative pose at qpos0, e = (d, theta) in the frame of site 1, and has the elastic energy
U = 1/2 e^T K e; its damping acts on the deformation rate with C.

This module holds the Python side of that element:

* :func:`lump` combines flexures that join the same two bodies into one element about a common point
  (exact in the linear model: K = sum A_i^T K_i A_i with the rigid transforms A_i);
* :func:`format_matrix` / :func:`parse_matrix` write and read the plugin's matrix configuration;
* :func:`model_elements` reads every element back from a compiled model (so an MJCF file alone defines
  the mechanism) and :func:`element_jacobian` gives its relative-motion Jacobian J, whose
  J^T K J and J^T C J are the element's exact contribution to the linear model at the reference
  configuration (:mod:`stagesim.linear`).
"""

from __future__ import annotations

import base64
import binascii
from dataclasses import dataclass

import mujoco
import numpy as np

from stagesim.design.memo import Memo
from stagesim.exceptions import ModelError
from stagesim.plugins import FLEXURE_PLUGIN_NAME
from stagesim.smallmotion import skew

__all__ = [
    "ElementSpec", "LumpedFlexure", "lump", "rigid_transform", "format_matrix", "parse_matrix",
    "ModelElement", "model_elements", "element_jacobian", "element_deformation", "element_energy",
    "rotation_vector", "ELEMENT_KEYS",
]

#: Configuration keys of the plugin, in the order of its attribute table.
ELEMENT_KEYS = ("site1", "site2", "stiffness", "damping", "damping_beta")


@dataclass(frozen=True)
class ElementSpec:
    """One flexure as the element sees it: stiffness and damping about a point, in a frame.

    Attributes
    ----------
    centre : (3,) float
        Point about which `stiffness` is given, world coordinates [m].
    axes : (3, 3) float
        Rows: the frame's x, y, z axes in world coordinates.
    stiffness : (6, 6) float
        Symmetric stiffness in the frame, order (tx, ty, tz, rx, ry, rz) [N/m, N/rad, N m/rad].
    damping : (6, 6) float
        Symmetric damping in the same frame and order [N s/m, N s/rad, N m s/rad].
    """

    centre: tuple
    axes: tuple
    stiffness: np.ndarray
    damping: np.ndarray


@dataclass(frozen=True)
class LumpedFlexure:
    """Flexures in parallel between the same two bodies, combined into one element.

    Attributes
    ----------
    names : tuple of str
        The flexures combined, in layout order.
    centre : (3,) float
        Reference point: the mean of the flexures' centres [m].
    axes : (3, 3) float
        Element frame: the first flexure's frame (rows x, y, z in world).
    stiffness, damping : (6, 6) float
        Combined matrices in the element frame about `centre`.
    """

    names: tuple
    centre: tuple
    axes: tuple
    stiffness: np.ndarray
    damping: np.ndarray


def rigid_transform(flexure_axes, flexure_centre, element_axes, element_centre) -> np.ndarray:
    """(6, 6) map from the element's relative motion to a flexure's deformation, to first order.

    With element frame G (columns = axes) at point p and flexure frame F at point c, a small relative
    motion (d, theta) of the two bodies at p in G deforms the flexure by
    d_c = F^T G d - F^T [r]x G theta and theta_c = F^T G theta, with r = c - p (world).

    Parameters
    ----------
    flexure_axes, element_axes : (3, 3) float
        Rows: frame axes in world coordinates.
    flexure_centre, element_centre : (3,) float
        Frame origins [m].
    """
    F = np.asarray(flexure_axes, dtype=float).T
    G = np.asarray(element_axes, dtype=float).T
    r = np.asarray(flexure_centre, dtype=float) - np.asarray(element_centre, dtype=float)
    FG = F.T @ G
    A = np.zeros((6, 6))
    A[:3, :3] = FG
    A[:3, 3:] = -F.T @ skew(r) @ G
    A[3:, 3:] = FG
    return A


def lump(names, specs) -> LumpedFlexure:
    """Combine flexures in parallel into one element about the mean of their centres.

    K = sum_i A_i^T K_i A_i and C = sum_i A_i^T C_i A_i with A_i from :func:`rigid_transform`: the
    element's stiffness equals the sum of the flexures' in the linear model, exactly (to round-off).
    A single flexure is returned unchanged (its own frame and centre).

    Parameters
    ----------
    names : sequence of str
        Flexure names, for the record.
    specs : sequence of ElementSpec
        The flexures, in the same order.
    """
    specs = list(specs)
    if not specs:
        raise ValueError("lump needs at least one flexure")
    if len(specs) == 1:
        s = specs[0]
        return LumpedFlexure(tuple(names), tuple(s.centre), tuple(map(tuple, s.axes)),
                             np.asarray(s.stiffness, dtype=float), np.asarray(s.damping, dtype=float))
    centre = np.mean([np.asarray(s.centre, dtype=float) for s in specs], axis=0)
    axes = np.asarray(specs[0].axes, dtype=float)
    K = np.zeros((6, 6))
    C = np.zeros((6, 6))
    for s in specs:
        A = rigid_transform(s.axes, s.centre, axes, centre)
        K += A.T @ np.asarray(s.stiffness) @ A
        C += A.T @ np.asarray(s.damping) @ A
    # Symmetric by construction up to round-off; make it exactly so for the plugin's check.
    K = 0.5 * (K + K.T)
    C = 0.5 * (C + C.T)
    return LumpedFlexure(tuple(names), tuple(float(v) for v in centre), tuple(map(tuple, axes)), K, C)


#: Matrices of more numbers than one 6 x 6 block's upper triangle (a condensed mechanism's 66 x 66 has
#: 2211) are written as :data:`BINARY_PREFIX` and the base64 of their little-endian doubles: exact, and
#: written and read in microseconds where the shortest decimals took 2-4 ms of every evaluation of a
#: design with elastic parts; the smaller ones stay readable decimals.
TEXT_MAX = 21

#: Prefix of a matrix given as base64 doubles (the flexure plugin's README).
BINARY_PREFIX = "b64:"


def format_matrix(matrix: np.ndarray) -> str:
    """Plugin text of a symmetric n x n matrix: n numbers if diagonal, else its upper triangle.

    Numbers are written exactly, so that the compiled model holds these doubles: up to
    :data:`TEXT_MAX` numbers with ``repr`` (the shortest decimal that reads back the same), above that as
    ``b64:`` and the base64 (RFC 4648) of the numbers as little-endian IEEE-754 doubles, which the
    plugin decodes; :func:`parse_matrix` reads both.
    """
    a = np.asarray(matrix, dtype=float)
    if a.ndim != 2 or a.shape[0] != a.shape[1] or a.shape[0] % 6:
        raise ValueError(f"expected a (6N, 6N) matrix, got shape {a.shape}")
    # The texts of matrices written lately, by their exact bytes: a sweep's variants repeat most elements.
    return _TEXTS.get((a.shape[0], a.tobytes()), _format, a)


def _format(a: np.ndarray) -> str:
    if np.count_nonzero(a - np.diag(np.diag(a))) == 0:
        values = np.diag(a)
    else:
        values = a[np.triu_indices(a.shape[0])]
    if values.size > TEXT_MAX:
        text = BINARY_PREFIX + base64.b64encode(np.ascontiguousarray(values, dtype="<f8").tobytes()).decode("ascii")
    else:
        text = " ".join(map(repr, values.tolist()))
    _remember(text, values)
    return text


#: The numbers of the matrices this process formatted lately, by their text. The linear analysis reads
#: every element back from the compiled model (:func:`model_elements`); both notations round-trip
#: exactly, so the remembered numbers are the parsed ones.
_FORMATTED: dict[str, np.ndarray] = {}
_FORMATTED_MAX = 64
#: :func:`format_matrix`'s texts by (n, the matrix's bytes), and the matrices :func:`parse_matrix` built,
#: by (text, n): the lately used ones.
_TEXTS = Memo(_FORMATTED_MAX)
_PARSED = Memo(_FORMATTED_MAX)


def _remember(text: str, values: np.ndarray) -> None:
    if len(_FORMATTED) >= _FORMATTED_MAX:
        del _FORMATTED[next(iter(_FORMATTED))]  # the oldest (dicts keep insertion order)
    values = np.array(values, dtype=float)
    values.flags.writeable = False
    _FORMATTED[text] = values


def parse_matrix(text: str, n: int = 6) -> np.ndarray:
    """Inverse of :func:`format_matrix` for an n x n matrix (also n^2 numbers, row-major); zeros if empty.

    Returns a new array each call (a caller may change it); the matrices of texts read lately are
    memoised (every evaluation of a design reads its elements back from the compiled model).
    """
    return _PARSED.get((text, n), _matrix_of_text, text, n).copy()


def _matrix_of_text(text: str, n: int) -> np.ndarray:
    return _matrix_of(_values_of(text), n)


def _values_of(text: str) -> np.ndarray:
    """The numbers of a plugin matrix text (decimal, hexadecimal or ``b64:`` doubles), exactly."""
    values = _FORMATTED.get(text)
    if values is not None:
        return values
    stripped = text.strip()
    if stripped.startswith(BINARY_PREFIX):
        try:
            raw = base64.b64decode(stripped[len(BINARY_PREFIX):], validate=True)
        except binascii.Error as err:
            raise ModelError(f"a {FLEXURE_PLUGIN_NAME} matrix given as {BINARY_PREFIX!r} is not base64: "
                             f"{err}") from None
        if len(raw) % 8:
            raise ModelError(f"a {FLEXURE_PLUGIN_NAME} matrix given as {BINARY_PREFIX!r} has {len(raw)} bytes, "
                             "not whole 8-byte doubles")
        return np.frombuffer(raw, dtype="<f8").astype(float)
    if "x" in text:  # hexadecimal numbers among them, as the plugin's strtod reads them: exact
        return np.array([float.fromhex(t) if "x" in t else float(t) for t in text.split()], dtype=float)
    return np.array(text.split(), dtype=float)  # correctly rounded, as float(): the same doubles


def _matrix_of(values: np.ndarray, n: int) -> np.ndarray:
    """The n x n matrix of n (diagonal), n (n + 1) / 2 (upper triangle) or n^2 numbers."""
    out = np.zeros((n, n))
    if not values.size:
        return out
    if len(values) == n:
        return np.diag(values)
    if len(values) == n * (n + 1) // 2:
        out[np.triu_indices(n)] = values
        return out + np.triu(out, 1).T
    if len(values) == n * n:
        return np.array(values).reshape(n, n)
    raise ModelError(f"a {FLEXURE_PLUGIN_NAME} matrix of {n} x {n} has {n}, {n * (n + 1) // 2} or {n * n} "
                     f"numbers, got {len(values)}")


@dataclass(frozen=True)
class ModelElement:
    """A ``stagesim.flexure`` instance of a compiled model: N pairs of sites and a 6N x 6N K and C.

    Attributes
    ----------
    name : str
        Instance name.
    sites1, sites2 : tuple of int
        Site ids of each pair; a pair's frame is its site 1's.
    stiffness, damping : (6N, 6N) float
        As configured [N/m, N/rad, N m/rad; N s/m, ...].
    reference_translation : (N, 3) float
        R1^T (p2 - p1) at qpos0 per pair [m] (zero for sites built coincident, ~1e-9 m after an MJCF
        round trip).
    reference_rotation : (N, 3, 3) float
        R1^T R2 at qpos0 per pair.
    """

    name: str
    sites1: tuple
    sites2: tuple
    stiffness: np.ndarray
    damping: np.ndarray
    reference_translation: np.ndarray
    reference_rotation: np.ndarray

    @property
    def site1(self) -> int:
        """Site 1 of the first pair (the only one of a flexure's element)."""
        return self.sites1[0]

    @property
    def site2(self) -> int:
        return self.sites2[0]

    @property
    def pairs(self) -> int:
        return len(self.sites1)


def _instance_config(model: mujoco.MjModel, instance: int) -> list[str]:
    # mjModel stores every instance's config as "value\0value\0..." in plugin_attr, in the order of the
    # plugin's attribute table, from plugin_attradr[instance].
    start = int(model.plugin_attradr[instance])
    end = int(model.plugin_attradr[instance + 1]) if instance + 1 < model.nplugin else len(model.plugin_attr)
    raw = bytes(model.plugin_attr[start:end]).split(b"\0")
    return [v.decode() for v in raw[: len(ELEMENT_KEYS)]] + [""] * max(0, len(ELEMENT_KEYS) - len(raw))


_SLOT_CACHE: dict[str, int] = {}


def _element_slot() -> int:
    """Registry slot of the stagesim.flexure plugin (``mjModel.plugin`` holds slots, not names; the
    Python bindings expose no registry lookup, so a two-body probe model is compiled once)."""
    if "slot" not in _SLOT_CACHE:
        spec = mujoco.MjSpec()
        body = spec.worldbody.add_body(name="a")
        body.add_joint(type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        body.mass = 1.0
        body.explicitinertial = True
        body.inertia = [1.0, 1.0, 1.0]
        body.add_site(name="s2")
        spec.worldbody.add_site(name="s1")
        spec.activate_plugin(FLEXURE_PLUGIN_NAME)
        p = spec.add_plugin(name="probe", plugin_name=FLEXURE_PLUGIN_NAME, active=True)
        p.config = {"site1": "s1", "site2": "s2", "stiffness": "1 1 1 1 1 1"}
        _SLOT_CACHE["slot"] = int(spec.compile().plugin[0])
    return _SLOT_CACHE["slot"]


def model_elements(model: mujoco.MjModel, data: mujoco.MjData | None = None) -> tuple[ModelElement, ...]:
    """Every ``stagesim.flexure`` element of a compiled model, with its configuration; `data`, if given,
    holds the kinematics at qpos0 (the reference configuration; made here otherwise)."""
    if model.nplugin == 0:
        return ()
    slot = _element_slot()
    instances = [i for i in range(model.nplugin) if int(model.plugin[i]) == slot]
    if not instances:
        return ()
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)  # at qpos0: the reference configuration
    out = []
    for instance in instances:
        site1, site2, stiffness, damping, beta = _instance_config(model, instance)
        s1 = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in site1.split())
        s2 = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n) for n in site2.split())
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_PLUGIN, instance) or f"#{instance}"
        d0, q0 = [], []
        for a, b in zip(s1, s2):
            R1 = data.site_xmat[a].reshape(3, 3)
            R2 = data.site_xmat[b].reshape(3, 3)
            d0.append(R1.T @ (data.site_xpos[b] - data.site_xpos[a]))
            q0.append(R1.T @ R2)
        n = 6 * len(s1)
        K = parse_matrix(stiffness, n)
        C = float(beta) * K if beta.strip() else parse_matrix(damping, n)
        out.append(ModelElement(name, s1, s2, K, C,
                                np.array(d0), np.array(q0)))
    return tuple(out)


def element_jacobian(model: mujoco.MjModel, data: mujoco.MjData, element: ModelElement) -> np.ndarray:
    """(6N, nv) Jacobian of the element's deformation rate e' = J q' at zero deformation.

    Per pair J_i = [R1^T (Jp2 - Jp1 + [r]x Jr1); R1^T (Jr2 - Jr1)] with the site Jacobians, r = p2 - p1
    and R1 the pair's site-1 frame (the plugin's e' at theta = 0). At the reference configuration, where
    e = 0 and the element's force vanishes, the element adds exactly J^T K J to the stiffness and J^T C J
    to the damping of the linear model (no geometric term).
    """
    rows = []
    for a, b in zip(element.sites1, element.sites2):
        jp1, jr1 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        jp2, jr2 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, jp1, jr1, a)
        mujoco.mj_jacSite(model, data, jp2, jr2, b)
        R1 = data.site_xmat[a].reshape(3, 3)
        r = data.site_xpos[b] - data.site_xpos[a]
        rows += [R1.T @ (jp2 - jp1 + skew(r) @ jr1), R1.T @ (jr2 - jr1)]
    return np.vstack(rows)


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """(3,) rotation vector theta of a rotation matrix, |theta| <= pi [rad] (the plugin's log map)."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(matrix, dtype=float).ravel())
    if quat[0] < 0.0:
        quat = -quat
    s = float(np.linalg.norm(quat[1:]))
    factor = 2.0 * np.arctan2(s, quat[0]) / s if s > 1e-12 else 2.0 / quat[0]
    return factor * quat[1:]


def element_deformation(data: mujoco.MjData, element: ModelElement) -> np.ndarray:
    """(6N,) deformation e = (d [m], theta [rad]) of every pair at the data's current kinematics.

    d = R1^T (p2 - p1) - d0, theta = log(R1^T R2 Q0^T) with the reference values d0, Q0, as the plugin
    computes it (README.md of the plugin).
    """
    out = []
    for i, (a, b) in enumerate(zip(element.sites1, element.sites2)):
        R1 = data.site_xmat[a].reshape(3, 3)
        R2 = data.site_xmat[b].reshape(3, 3)
        d = R1.T @ (data.site_xpos[b] - data.site_xpos[a]) - element.reference_translation[i]
        out += [d, rotation_vector(R1.T @ R2 @ element.reference_rotation[i].T)]
    return np.concatenate(out)


def element_energy(data: mujoco.MjData, element: ModelElement) -> float:
    """Elastic energy 1/2 e^T K e of the element [J] at the data's current kinematics."""
    e = element_deformation(data, element)
    return 0.5 * float(e @ element.stiffness @ e)
