"""``stagesim check``: the lumped model of a design side by side with a continuum FEA of the same plate.

A designer runs this before trusting a sweep (issue 13, item 3): one row per lumped mode (frequency, signed
error, MAC, platform direction, labels) and per axis (travel, k_s), against a stated FEA reference.

**Reference.** ``"3d"``: the profile extruded to the plate thickness (:mod:`stagesim.fea`), which has the
out-of-plane modes too; ``"2d"``: the mean of plane stress and plane strain, the two bounds of a thick
plate (both are run and shown as bounds; use it when 3-D is too slow for a design). With ``"3d"`` the two
2-D bounds can be run as well (``bounds=True``).

**Part-motion vectors.** Both models are reduced to the rigid motion of every moving part that both
have (the parts of the design file, frame excluded), 6 numbers per part, r_p = (u_x, u_y, u_z, theta_x,
theta_y, theta_z) [m, rad] about the lumped part's centre of mass c_p, world axes:

* lumped mode (joint-space shape phi): each body b of the part moves rigidly with its CoM velocity
  v_b = J_p,b phi and angular velocity w_b = J_r,b phi (MuJoCo Jacobians). With
  X_b = [[I, -[x_b - c_p]x], [0, I]] (part motion -> body motion) and M_b = diag(m_b I, I_b) (I_b the
  body's full inertia tensor in world axes), the part's motion is the momentum-consistent fit
  r_p = M_p^-1 sum_b X_b^T M_b (v_b, w_b) with M_p = sum_b X_b^T M_b X_b; for a part that is one rigid
  body (or rigid copies of it) this is exactly its motion;
* FEA mode: the least-squares rigid fit of the part's nodes (:mod:`stagesim.fea.model`, unweighted over
  the nodes) about the FEA's reference point c_F of the part (its CoM with lumped masses and pads),
  moved to c_p: u(c_p) = u(c_F) + theta x (c_p - c_F) (c_p and c_F differ by 0.1-0.8 mm on the default
  stage because the lumped bodies carry shares of the flexures' mass).

**MAC.** Kinetic-energy weighted, with the lumped part mass matrices W = diag(M_p) for both vectors
(the same metric on both sides):

    MAC(a, b) = (a^T W b)^2 / ((a^T W a) (b^T W b)),

so a^T W a is twice the rigid-body kinetic energy of the parts moving with velocity a. Against a 2-D
FEA only the in-plane components (u_x, u_y, theta_z) enter (rows and columns of W restricted), since the
2-D model has no others; against 3-D all six. MAC ignores scale and sign.

**Pair MAC.** Modes whose frequencies lie within :data:`CLUSTER_REL` of each other (a symmetric stage's
x / y pair) are degenerate: any combination of them is a mode, so each one's direction, and its MAC,
is arbitrary in both models. For each mode of such a lumped cluster the row also carries the cluster's
**subspace MAC**: the smallest cos^2 of the principal angles between the span of the cluster's lumped
shapes and the span of their paired reference shapes (in the metric W; for one mode it is the MAC),
which does not depend on the directions chosen inside the pair. Reference: A. Bjorck and G. H. Golub,
Math. Comp. 27(123) (1973) 579, doi:10.2307/2005662 (principal angles from the singular values of the
product of orthonormal bases).

**Pairing.** The lumped modes compared are the in-plane ones (in-plane share of the kinetic energy,
tx + ty + rz over all parts, >= :data:`IN_PLANE_MIN`) against a 2-D reference, and all of them against
3-D. They are paired one-to-one with the FEA modes of each analysis by the assignment that maximises the
total MAC (Hungarian method, ``scipy.optimize.linear_sum_assignment``); a pair with MAC below
:data:`MAC_MIN` is no match (the row shows no FEA frequency). For the 2-D reference each bound is paired
on its own; the reference frequency is the mean of the two bounds' frequencies, and the reference shape
the mean of their part-motion vectors (each normalised in the W norm, signs aligned), from which the row's
MAC and platform direction come.

**Errors.** ``error_rel = (lumped - fea) / fea``, signed (> 0: the lumped model is stiffer / faster).
``max_in_plane_error_rel`` (and with 3-D ``max_out_of_plane_error_rel``) is the largest |error_rel| over
the matched rows whose lumped frequency is at most ``band_hz`` (10 kHz: the band of the issue's
acceptance). Statics per axis: travel at full voltage and k_s (the stiffness the stack pushes against)
with ``(lumped - fea) / fea``, and the cross-axis ratios of both.

Computation only; :func:`check_figure` draws a result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from stagesim.exceptions import InputError
from stagesim.fea.modal import fold_direction_deg
from stagesim.fea.model import FeaSettings
from stagesim.fea.run import FeaResult, run_fea
from stagesim.modes import ModalResult, compute_modes
from stagesim.smallmotion import skew
from stagesim.stage import Stage
from stagesim.statics import StaticsResult, compute_statics

__all__ = [
    "REFERENCES", "MAC_MIN", "CLUSTER_REL", "IN_PLANE_MIN", "BAND_HZ", "PartMotions", "BoundMatch", "ModeRow",
    "AxisRow", "CheckResult", "CheckShapes", "lumped_part_motions", "fea_part_motions", "weighted_mac", "mode_mac",
    "subspace_mac", "clusters", "pair_modes", "compare", "run_check", "reference_analyses", "check_figure",
]

#: FEA references: "2d" = mean of plane stress and plane strain (both run), "3d" = the extruded plate.
REFERENCES = ("2d", "3d")
#: Below this MAC a pairing is no match [-].
MAC_MIN = 0.5
#: Lumped modes closer than this relative frequency gap form a degenerate cluster (pair MAC) [-]: a
#: symmetric stage's pair is split by round-off and meshing (1e-4 in the lumped model, 4e-4 in the
#: FEA of bridge_xy), ordinary neighbours by more than a percent.
CLUSTER_REL = 2e-3
#: A lumped mode with at least this share of its kinetic energy in tx, ty, rz is in-plane [-].
IN_PLANE_MIN = 0.5
#: Default band of the summary errors [Hz] (issue 13: "every mode below 10 kHz").
BAND_HZ = 10.0e3

_IN_PLANE = np.array([0, 1, 5])  # tx, ty, rz of the 6-vectors
_BOUNDS_2D = ("plane_stress", "plane_strain")


def reference_analyses(reference: str, bounds: bool = False) -> tuple[str, ...]:
    """The FEA analyses a reference needs (3-D with ``bounds`` also runs the 2-D bounds)."""
    if reference not in REFERENCES:
        raise InputError("reference", f"unknown FEA reference {reference!r} (choose from {', '.join(REFERENCES)})")
    if reference == "2d":
        return _BOUNDS_2D
    return ("3d",) + (_BOUNDS_2D if bounds else ())


# ----------------------------------------------------------------------------------- part motions


@dataclass(frozen=True)
class PartMotions:
    """Lumped modes reduced to part motions, and the metric of the MAC.

    Attributes
    ----------
    parts : tuple of str
        Moving parts (design-file names), frame excluded.
    centres : (n_parts, 3) float
        Each part's centre of mass c_p in the lumped model [m].
    mass : (n_parts, 6, 6) float
        M_p about c_p, world axes [kg, kg m^2].
    motions : (n_modes, n_parts, 6) float
        r_p of each lumped mode [m, rad per unit modal coordinate].
    """

    parts: tuple
    centres: np.ndarray
    mass: np.ndarray
    motions: np.ndarray


def lumped_part_motions(stage: Stage, modes: ModalResult) -> PartMotions:
    """Each lumped mode as the rigid motions of the parts (module docstring)."""
    model, mech = stage.model, stage.mechanism
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    bodies: dict[str, list[int]] = {}
    for b in range(1, model.nbody):
        part = mech.part_of(model.body(b).name)
        if model.body_mass[b] <= 0.0 or mech.roles.get(part) == "frame" or part not in mech.roles:
            continue
        bodies.setdefault(part, []).append(b)
    parts = tuple(bodies)
    shapes = np.column_stack([m.shape for m in modes.modes])  # (nv, n_modes)
    centres = np.zeros((len(parts), 3))
    mass = np.zeros((len(parts), 6, 6))
    motions = np.zeros((shapes.shape[1], len(parts), 6))
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for k, part in enumerate(parts):
        ids = bodies[part]
        m = model.body_mass[ids]
        c = (m[:, None] * data.xipos[ids]).sum(axis=0) / m.sum()
        Mp = np.zeros((6, 6))
        momentum = np.zeros((6, shapes.shape[1]))
        for b in ids:
            R = data.ximat[b].reshape(3, 3)
            Mb = np.zeros((6, 6))
            Mb[:3, :3] = model.body_mass[b] * np.eye(3)
            Mb[3:, 3:] = R @ np.diag(model.body_inertia[b]) @ R.T
            X = np.eye(6)
            X[:3, 3:] = -skew(data.xipos[b] - c)
            mujoco.mj_jacBodyCom(model, data, jp, jr, b)
            vel = np.vstack([jp, jr]) @ shapes  # (6, n_modes)
            Mp += X.T @ Mb @ X
            momentum += X.T @ Mb @ vel
        centres[k], mass[k] = c, Mp
        motions[:, k, :] = np.linalg.lstsq(Mp, momentum, rcond=None)[0].T
    return PartMotions(parts, centres, mass, motions)


def fea_part_motions(fea_modes, parts, centres) -> np.ndarray:
    """(n_fea_modes, n_parts, 6) FEA rigid motions of `parts` about `centres` (module docstring).

    A part missing from the FEA gets zeros (it then lowers the MAC of any mode that moves it). Results
    cached before the FEA kept its reference points (:attr:`FeaModes.references` empty) are taken about
    the FEA's own points as if they were `centres`.
    """
    refs = fea_modes.reference_points()
    out = np.zeros((len(fea_modes.modes), len(parts), 6))
    for k, (part, c) in enumerate(zip(parts, centres)):
        shift = c - refs[part] if part in refs else np.zeros(3)
        for i, mode in enumerate(fea_modes.modes):
            r = mode.rigid_motion.get(part)
            if r is None:
                continue
            r = np.asarray(r, dtype=float)
            out[i, k, :3] = r[:3] + np.cross(r[3:], shift)
            out[i, k, 3:] = r[3:]
    return out


def _metric(mass: np.ndarray, dim: int) -> np.ndarray:
    """Block-diagonal W over the parts, restricted to the in-plane components for a 2-D analysis."""
    idx = _IN_PLANE if dim == 2 else np.arange(6)
    n = len(idx)
    W = np.zeros((mass.shape[0] * n, mass.shape[0] * n))
    for k, Mp in enumerate(mass):
        W[k * n:(k + 1) * n, k * n:(k + 1) * n] = Mp[np.ix_(idx, idx)]
    return W


def _flat(motions: np.ndarray, dim: int) -> np.ndarray:
    """(n_modes, n_parts * n_components) vectors of the MAC."""
    idx = _IN_PLANE if dim == 2 else np.arange(6)
    return motions[:, :, idx].reshape(motions.shape[0], -1)


def weighted_mac(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> np.ndarray:
    """MAC matrix (n_A, n_B) of the rows of `A` and `B` in the metric `W` (module docstring)."""
    cross = A @ W @ B.T
    na = np.einsum("ij,jk,ik->i", A, W, A)
    nb = np.einsum("ij,jk,ik->i", B, W, B)
    with np.errstate(invalid="ignore", divide="ignore"):
        mac = cross**2 / np.outer(na, nb)
    return np.nan_to_num(mac, nan=0.0, posinf=0.0)


def mode_mac(motions: PartMotions, fea_modes, dim: int, rows=None) -> np.ndarray:
    """MAC matrix (n_rows, n_fea) of the lumped modes `rows` (default all) and the FEA modes.

    `dim` 2 compares the in-plane components only (a 2-D FEA), 3 all six (module docstring).
    """
    rows = np.arange(motions.motions.shape[0]) if rows is None else np.asarray(rows, dtype=int)
    F = fea_part_motions(fea_modes, motions.parts, motions.centres)
    return weighted_mac(_flat(motions.motions[rows], dim), _flat(F, dim), _metric(motions.mass, dim))


def subspace_mac(A: np.ndarray, B: np.ndarray, W: np.ndarray) -> float:
    """Smallest cos^2 of the principal angles between the row spaces of `A` (k, n) and `B` (k, n) in the
    metric `W` (module docstring, pair MAC) [-]; the MAC for k = 1."""
    L = np.linalg.cholesky(W)
    Qa = np.linalg.qr((A @ L).T)[0]
    Qb = np.linalg.qr((B @ L).T)[0]
    sigma = np.linalg.svd(Qa.T @ Qb, compute_uv=False)
    return float(np.clip(sigma.min(), 0.0, 1.0) ** 2)


def clusters(frequencies, rel: float = CLUSTER_REL) -> list[list[int]]:
    """Indices of `frequencies` (ascending) grouped where neighbours are within `rel` of each other; only
    groups of two or more."""
    groups, current = [], []
    for i, f in enumerate(frequencies):
        if current and abs(f - frequencies[current[-1]]) > rel * abs(frequencies[current[-1]]):
            groups.append(current)
            current = []
        current.append(i)
    groups.append(current)
    return [g for g in groups if len(g) > 1]


def pair_modes(mac: np.ndarray, mac_min: float = MAC_MIN) -> list:
    """For each row, the paired column (max total MAC, one-to-one) or None if no pair reaches `mac_min`."""
    from scipy.optimize import linear_sum_assignment

    out = [None] * mac.shape[0]
    if mac.size == 0:
        return out
    rows, cols = linear_sum_assignment(mac, maximize=True)
    for i, j in zip(rows, cols):
        if mac[i, j] >= mac_min:
            out[int(i)] = int(j)
    return out


# ---------------------------------------------------------------------------------------- results


def _rel(lumped: float, fea: float | None) -> float | None:
    if fea is None or not math.isfinite(fea) or fea == 0.0:
        return None
    return (lumped - fea) / fea


@dataclass(frozen=True)
class BoundMatch:
    """A lumped mode against the paired mode of one FEA analysis.

    Attributes
    ----------
    analysis : str
        ``plane_stress``, ``plane_strain`` or ``3d``.
    fea_index : int or None
        Index of the paired FEA mode (None: no match).
    fea_hz : float or None
    error_rel : float or None
        (lumped - fea) / fea [-].
    mac : float
        MAC of the pair (of the best candidate if no match) [-].
    fea_label : str
    fea_platform_direction_deg : float or None
    """

    analysis: str
    fea_index: int | None
    fea_hz: float | None
    error_rel: float | None
    mac: float
    fea_label: str = ""
    fea_platform_direction_deg: float | None = None

    def to_json(self) -> dict:
        return {"fea_index": self.fea_index, "fea_hz": self.fea_hz, "error_rel": self.error_rel, "mac": self.mac,
                "fea_label": self.fea_label, "fea_platform_direction_deg": self.fea_platform_direction_deg}


@dataclass(frozen=True)
class ModeRow:
    """One lumped mode against the reference (module docstring).

    Attributes
    ----------
    index : int
        Lumped mode index (0-based).
    label : str
        Lumped label (``platform y``, ``x_lever twist``, ...).
    plane : str
        ``in-plane`` or ``out-of-plane``.
    in_plane_share : float
        Lumped kinetic energy in tx, ty, rz [-].
    lumped_hz : float
    fea_hz : float or None
        Reference frequency (None: no FEA mode matches) [Hz].
    error_rel : float or None
        (lumped - fea) / fea [-].
    mac : float
        MAC with the reference shape [-].
    lumped_platform_direction_deg, fea_platform_direction_deg : float or None
        In-plane direction of the platform's translation in [-90, 90) [deg].
    fea_label : str
        Label of the paired FEA mode (3-D or plane stress).
    in_band : bool
        lumped_hz <= band_hz: counted in the summary errors.
    bounds : tuple of BoundMatch
        Per FEA analysis run (the reference's own pairing for 3-D, and the 2-D bounds when run).
    subspace_mac : float or None
        For a mode of a degenerate lumped cluster (module docstring, pair MAC), the cluster's subspace MAC
        with the reference (3-D, or plane stress for the 2-D reference); None otherwise [-].
    """

    index: int
    label: str
    plane: str
    in_plane_share: float
    lumped_hz: float
    fea_hz: float | None
    error_rel: float | None
    mac: float
    lumped_platform_direction_deg: float | None
    fea_platform_direction_deg: float | None
    fea_label: str
    in_band: bool
    bounds: tuple
    subspace_mac: float | None = None

    @property
    def matched(self) -> bool:
        return self.fea_hz is not None

    def bound(self, analysis: str) -> BoundMatch:
        for b in self.bounds:
            if b.analysis == analysis:
                return b
        raise KeyError(f"no {analysis} FEA in this check")

    def to_json(self) -> dict:
        return {"index": self.index, "label": self.label, "plane": self.plane,
                "in_plane_share": self.in_plane_share, "lumped_hz": self.lumped_hz, "fea_hz": self.fea_hz,
                "error_rel": self.error_rel, "mac": self.mac,
                "lumped_platform_direction_deg": self.lumped_platform_direction_deg,
                "fea_platform_direction_deg": self.fea_platform_direction_deg, "fea_label": self.fea_label,
                "in_band": self.in_band, "subspace_mac": self.subspace_mac,
                "bounds": {b.analysis: b.to_json() for b in self.bounds}}


@dataclass(frozen=True)
class AxisRow:
    """Statics of one axis (full voltage on its stack, the other at rest) against the reference.

    Attributes
    ----------
    axis : str
    travel_lumped, travel_fea : float
        [m]
    travel_error_rel : float
        [-]
    ks_lumped, ks_fea : float
        k_s [N/m].
    ks_error_rel : float
        [-]
    cross_axis_lumped, cross_axis_fea : float
        Cross-axis ratio [-].
    bounds : dict
        Analysis -> {"travel_m", "ks_n_per_m", "travel_error_rel", "ks_error_rel", "cross_axis_ratio"}.
    """

    axis: str
    travel_lumped: float
    travel_fea: float
    travel_error_rel: float
    ks_lumped: float
    ks_fea: float
    ks_error_rel: float
    cross_axis_lumped: float
    cross_axis_fea: float
    bounds: dict

    def to_json(self) -> dict:
        return {"travel_lumped_m": self.travel_lumped, "travel_fea_m": self.travel_fea,
                "travel_error_rel": self.travel_error_rel, "ks_lumped_n_per_m": self.ks_lumped,
                "ks_fea_n_per_m": self.ks_fea, "ks_error_rel": self.ks_error_rel,
                "cross_axis_ratio_lumped": self.cross_axis_lumped, "cross_axis_ratio_fea": self.cross_axis_fea,
                "bounds": self.bounds}


@dataclass(frozen=True)
class CheckShapes:
    """The mode shapes a check compared, as part motions (for a recording: :func:`stagesim.recording.log_check`).

    Attributes
    ----------
    lumped : ModalResult
        The lumped modes (their generalised shapes).
    parts : PartMotions
        The lumped modes as part motions, the parts, their centres and the MAC's metric.
    fea_motions : dict of str -> (n_fea_modes, n_parts, 6) float
        By analysis, each FEA mode's rigid motion of `parts` about their lumped centres
        (:func:`fea_part_motions`) [m, rad per unit].
    analysis : str
        The analysis whose mode each row names (``fea_label``, and its :class:`BoundMatch`): ``3d`` for
        the 3-D reference, ``plane_stress`` for the 2-D one (whose frequency is the bounds' mean).
    """

    lumped: ModalResult
    parts: PartMotions
    fea_motions: dict
    analysis: str

    def fea_index(self, row: "ModeRow") -> int | None:
        """The FEA mode paired with `row` in :attr:`analysis` (None: unmatched there)."""
        return next((b.fea_index for b in row.bounds if b.analysis == self.analysis), None)


@dataclass(frozen=True)
class CheckResult:
    """The lumped model against the FEA reference (module docstring).

    Attributes
    ----------
    reference : str
        ``2d`` (mean of plane stress and plane strain) or ``3d``.
    analyses : tuple of str
        FEA analyses run.
    modes : tuple of ModeRow
    statics : dict of str -> AxisRow
    band_hz : float
    max_in_plane_error_rel : float or None
        Largest |error_rel| of the matched in-plane rows in the band (None: none) [-].
    max_out_of_plane_error_rel : float or None
        The same over out-of-plane rows (3-D reference only) [-].
    unmatched : tuple of int
        Lumped indices of the compared rows without an FEA match.
    part_modulus_factor : float
        Of the FEA's parts (1: same material; 1000: "rigid" parts).
    fea : dict
        Analysis -> run summary (unknowns, elements, wall time, cached, mesh).
    lumped_wall_s : float
        Lumped modes and statics [s].
    notes : tuple of str
    shapes : CheckShapes or None
        The compared shapes (not in :meth:`to_json`).
    """

    reference: str
    analyses: tuple
    modes: tuple
    statics: dict
    band_hz: float
    max_in_plane_error_rel: float | None
    max_out_of_plane_error_rel: float | None
    unmatched: tuple
    part_modulus_factor: float
    fea: dict
    lumped_wall_s: float = math.nan
    notes: tuple = ()
    shapes: CheckShapes | None = field(default=None, repr=False, compare=False)

    def rows(self, plane: str | None = None) -> tuple:
        return tuple(r for r in self.modes if plane is None or r.plane == plane)

    def to_json(self) -> dict:
        return {
            "reference": self.reference,
            "reference_description": ("mean of plane stress and plane strain" if self.reference == "2d"
                                      else "3-D (profile extruded to the plate thickness)"),
            "analyses": list(self.analyses), "part_modulus_factor": self.part_modulus_factor,
            "band_hz": self.band_hz, "max_in_plane_error_rel": self.max_in_plane_error_rel,
            "max_out_of_plane_error_rel": self.max_out_of_plane_error_rel,
            "unmatched": list(self.unmatched),
            "modes": [r.to_json() for r in self.modes],
            "statics": {k: v.to_json() for k, v in self.statics.items()},
            "fea": self.fea, "lumped_wall_s": self.lumped_wall_s if math.isfinite(self.lumped_wall_s) else None,
            "notes": list(self.notes),
        }


def _fea_summary(r: FeaResult) -> dict:
    ms = r.settings.mesh_settings
    return {"n_dofs": r.n_dofs, "n_elements": r.n_elements, "wall_s": r.wall_s, "cached": r.cached,
            "n_modes": len(r.modes.modes) if r.modes is not None else 0,
            "mesh": {"elements_across": ms.elements_across, "part_size_m": ms.part_size, "grading": ms.grading,
                     "layers": ms.layers if r.settings.dim == 3 else None}}


def _direction(motion: np.ndarray, k: int | None) -> float | None:
    """Platform direction of a (n_parts, 6) motion (None without a platform or translation)."""
    if k is None or not (abs(motion[k, 0]) + abs(motion[k, 1]) > 0.0):
        return None
    return fold_direction_deg(float(motion[k, 0]), float(motion[k, 1]))


def _in_plane_share(mode) -> float:
    return float(sum(v for (_, m), v in mode.energy.items() if m in ("tx", "ty", "rz")))


def compare(stage: Stage, modes: ModalResult, statics: StaticsResult, fea: dict, reference: str = "2d",
            band_hz: float = BAND_HZ, mac_min: float = MAC_MIN) -> CheckResult:
    """The check of lumped `modes` and `statics` of `stage` against FEA results (module docstring).

    Parameters
    ----------
    stage : Stage
        Built from a design (the same one the FEA profile was made from).
    modes : ModalResult
        :func:`stagesim.modes.compute_modes` of the stage.
    statics : StaticsResult
        :func:`stagesim.statics.compute_statics` of the stage.
    fea : dict of str -> FeaResult
        By analysis, with modes and statics: ``plane_stress`` and ``plane_strain`` for the 2-D reference,
        ``3d`` (and optionally the 2-D bounds) for the 3-D one.
    reference : {"2d", "3d"}
    band_hz : float
        Summary band [Hz].

    Raises
    ------
    InputError
        Unknown reference (key ``reference``), a needed analysis missing (key ``fea``), bad band.
    """
    needed = reference_analyses(reference)
    missing = [a for a in needed if a not in fea]
    if missing:
        raise InputError("fea", f"the {reference} reference needs the {', '.join(missing)} FEA result(s)")
    if not (band_hz > 0.0 and math.isfinite(band_hz)):
        raise InputError("band_hz", f"must be > 0 Hz, got {band_hz!r} Hz")
    for a, r in fea.items():
        if r.modes is None or r.statics is None:
            raise InputError("fea", f"the {a} FEA result has no {'modes' if r.modes is None else 'statics'}")
    analyses = tuple(a for a in ("3d",) + _BOUNDS_2D if a in fea)
    pm = lumped_part_motions(stage, modes)
    platform = stage.mechanism.platform
    kp = pm.parts.index(platform) if platform in pm.parts else None
    shares = [_in_plane_share(m) for m in modes.modes]
    planes = ["in-plane" if s >= IN_PLANE_MIN else "out-of-plane" for s in shares]
    rows_idx = [i for i, p in enumerate(planes) if reference == "3d" or p == "in-plane"]
    notes = []

    # Pair each analysis on its own.
    pairing, macs, motions = {}, {}, {}
    for a in analyses:
        dim = fea[a].settings.dim
        F = fea_part_motions(fea[a].modes, pm.parts, pm.centres)
        if not fea[a].modes.references:
            notes.append(f"{a}: cached FEA result without reference points; its part motions are taken "
                         "about the lumped centres of mass")
        cand = [i for i in rows_idx if dim == 3 or planes[i] == "in-plane"]
        mac = mode_mac(pm, fea[a].modes, dim, cand)
        pairs = pair_modes(mac, mac_min)
        pairing[a] = {i: p for i, p in zip(cand, pairs)}
        macs[a] = {i: mac[r] for r, i in enumerate(cand)}
        motions[a] = F
    fea_modes = {a: fea[a].modes.modes for a in analyses}

    def bound(a: str, i: int) -> BoundMatch:
        j = pairing[a].get(i)
        row = macs[a].get(i)
        best = float(row.max()) if row is not None and row.size else 0.0
        if j is None:
            return BoundMatch(a, None, None, None, best)
        m = fea_modes[a][j]
        return BoundMatch(a, j, m.frequency_hz, _rel(modes.modes[i].frequency_hz, m.frequency_hz), float(row[j]),
                          m.label, _direction(motions[a][j], kp))

    out_rows = []
    for i in rows_idx:
        lm = modes.modes[i]
        bounds = tuple(bound(a, i) for a in analyses if i in pairing[a])
        by = {b.analysis: b for b in bounds}
        if reference == "3d":
            ref = by["3d"]
            fea_hz, mac, direction, label = ref.fea_hz, ref.mac, ref.fea_platform_direction_deg, ref.fea_label
        else:
            ps, pe = by["plane_stress"], by["plane_strain"]
            fea_hz = mac = direction = None
            label = ps.fea_label or pe.fea_label
            if ps.fea_index is not None and pe.fea_index is not None:
                fea_hz = 0.5 * (ps.fea_hz + pe.fea_hz)
                W = _metric(pm.mass, 2)
                a_vec = _flat(motions["plane_stress"][[ps.fea_index]], 2)[0]
                b_vec = _flat(motions["plane_strain"][[pe.fea_index]], 2)[0]
                a_vec = a_vec / math.sqrt(a_vec @ W @ a_vec)
                b_vec = b_vec / math.sqrt(b_vec @ W @ b_vec)
                mean = a_vec + math.copysign(1.0, a_vec @ W @ b_vec) * b_vec
                mac = float(weighted_mac(_flat(pm.motions[[i]], 2), mean[None, :], W)[0, 0])
                mean6 = np.zeros((len(pm.parts), 6))
                mean6[:, _IN_PLANE] = mean.reshape(len(pm.parts), 3)
                direction = _direction(mean6, kp)
            else:
                mac = min(ps.mac, pe.mac)
        out_rows.append(ModeRow(
            index=i, label=lm.label, plane=planes[i], in_plane_share=shares[i], lumped_hz=lm.frequency_hz,
            fea_hz=fea_hz, error_rel=_rel(lm.frequency_hz, fea_hz), mac=float(mac),
            lumped_platform_direction_deg=_direction(pm.motions[i], kp), fea_platform_direction_deg=direction,
            fea_label=label, in_band=lm.frequency_hz <= band_hz, bounds=bounds))

    # Degenerate clusters: one subspace MAC per cluster against its paired reference modes.
    ref_analysis = "3d" if reference == "3d" else "plane_stress"
    dim = fea[ref_analysis].settings.dim
    W = _metric(pm.mass, dim)
    by_index = {r.index: k for k, r in enumerate(out_rows)}
    for group in clusters([m.frequency_hz for m in modes.modes]):
        members = [i for i in group if i in by_index and pairing[ref_analysis].get(i) is not None]
        if len(members) != len(group):
            continue
        partners = [pairing[ref_analysis][i] for i in members]
        value = subspace_mac(_flat(pm.motions[members], dim), _flat(motions[ref_analysis][partners], dim), W)
        for i in members:
            out_rows[by_index[i]] = replace(out_rows[by_index[i]], subspace_mac=value)

    def worst(plane: str) -> float | None:
        errs = [abs(r.error_rel) for r in out_rows if r.plane == plane and r.in_band and r.error_rel is not None]
        return max(errs) if errs else None

    axes = {}
    for name, lum in statics.axes.items():
        per = {}
        for a in analyses:
            fa = fea[a].statics.axes.get(name)
            if fa is None:
                continue
            per[a] = {"travel_m": fa.travel, "ks_n_per_m": fa.structure_stiffness,
                      "travel_error_rel": _rel(lum.travel, fa.travel),
                      "ks_error_rel": _rel(lum.structure_stiffness, fa.structure_stiffness),
                      "cross_axis_ratio": fa.cross_axis_ratio}
        ref_names = needed
        if not all(a in per for a in ref_names):
            raise InputError("fea", f"axis {name!r} has no stack in the FEA profile")
        travel = float(np.mean([per[a]["travel_m"] for a in ref_names]))
        ks = float(np.mean([per[a]["ks_n_per_m"] for a in ref_names]))
        cross = float(np.mean([per[a]["cross_axis_ratio"] for a in ref_names]))
        axes[name] = AxisRow(name, lum.travel, travel, _rel(lum.travel, travel), lum.structure_stiffness, ks,
                             _rel(lum.structure_stiffness, ks), lum.cross_axis_ratio, cross, per)

    factor = fea[needed[0]].settings.part_modulus_factor
    return CheckResult(
        reference=reference, analyses=analyses, modes=tuple(out_rows), statics=axes, band_hz=float(band_hz),
        max_in_plane_error_rel=worst("in-plane"),
        max_out_of_plane_error_rel=worst("out-of-plane") if reference == "3d" else None,
        unmatched=tuple(r.index for r in out_rows if not r.matched), part_modulus_factor=float(factor),
        fea={a: _fea_summary(fea[a]) for a in analyses}, notes=tuple(notes),
        shapes=CheckShapes(modes, pm, motions, ref_analysis))


def run_check(stage: Stage, reference: str = "2d", *, n_modes: int = 12, part_modulus_factor: float = 1.0,
              mesh: dict | None = None, solver: str = "auto", bounds: bool = False, band_hz: float = BAND_HZ,
              cache_dir=None, progress=None) -> CheckResult:
    """Lumped modes and statics of `stage`, the FEA of its plate, and :func:`compare`.

    Parameters
    ----------
    stage : Stage
        Built from a TOML design (the FEA needs its layout).
    reference : {"2d", "3d"}
    n_modes : int
        Modes of the lumped model and of each FEA [-].
    part_modulus_factor : float
        Young's modulus factor of the FEA's parts (1000: the "rigid parts" check) [-].
    mesh : dict, optional
        :class:`~stagesim.fea.mesh.MeshSettings` fields replacing each analysis's defaults (e.g.
        ``{"elements_across": 4, "part_size": 3e-3}``).
    solver : str
        FEA sparse solver (``auto``, ``superlu``, ``pardiso``).
    bounds : bool
        With the 3-D reference, also run the two 2-D bounds.
    band_hz : float
        Summary band [Hz].
    cache_dir : str or Path, optional
        FEA result cache (None: no cache).
    progress : callable, optional
        ``progress(step, detail)``; steps are ``lumped`` and ``<analysis> <fea step>``.
    """
    if stage.layout is None:
        raise InputError("design", "the check needs a TOML design file (the FEA is made from its layout)")
    analyses = reference_analyses(reference, bounds)
    say = progress or (lambda step, detail: None)
    say("lumped", f"{n_modes} modes and statics")
    t0 = time.perf_counter()
    modes = compute_modes(stage.model, stage.linear, n_modes)
    statics = compute_statics(stage)
    lumped_wall = time.perf_counter() - t0
    results = {}
    for a in analyses:
        s = FeaSettings(analysis=a, n_modes=n_modes, part_modulus_factor=part_modulus_factor, solver=solver)
        if mesh:
            try:
                s = replace(s, mesh=replace(s.mesh_settings, **mesh))
            except TypeError as err:
                raise InputError("mesh", f"unknown mesh setting: {err}") from err
        results[a] = run_fea(stage.layout, s, ("modes", "statics"), cache_dir=cache_dir,
                             progress=(lambda step, detail, a=a: say(f"{a} {step}", detail)))
    out = compare(stage, modes, statics, results, reference, band_hz)
    return replace(out, lumped_wall_s=lumped_wall)


# ----------------------------------------------------------------------------------------- figure


def check_figure(result: CheckResult, title: str = ""):
    """Frequencies of the lumped model and the FEA per compared mode, with the 2-D bounds; errors below.

    Top: one column per row of the check (lumped order), the lumped frequency, the reference frequency
    and, when the 2-D analyses ran, a bar from plane stress to plane strain. Bottom: error_rel [%] of the
    reference (and of each 2-D bound). Plotting only.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = result.modes
    x = np.arange(len(rows))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(max(6.0, 0.75 * len(rows) + 3.0), 7.0), sharex=True,
                                      gridspec_kw={"height_ratios": [3, 2]})
    nan = float("nan")
    lumped = np.array([r.lumped_hz for r in rows])
    ref = np.array([r.fea_hz if r.fea_hz is not None else nan for r in rows])
    top.plot(x, lumped * 1e-3, "o", color="C0", label="lumped model")
    top.plot(x, ref * 1e-3, "s", mfc="none", color="C3",
             label="FEA reference: " + ("3-D" if result.reference == "3d" else "mean of plane stress / strain"))
    has_2d = all(a in result.analyses for a in _BOUNDS_2D)
    if has_2d:
        lo, hi = [], []
        for r in rows:
            f = [b.fea_hz for b in r.bounds if b.analysis in _BOUNDS_2D and b.fea_hz is not None]
            lo.append(min(f) if len(f) == 2 else nan)
            hi.append(max(f) if len(f) == 2 else nan)
        lo, hi = np.array(lo), np.array(hi)
        top.vlines(x + 0.15, lo * 1e-3, hi * 1e-3, color="0.45", lw=1.5, label="plane stress .. plane strain")
        top.plot(x + 0.15, lo * 1e-3, "_", color="0.45", ms=8)
        top.plot(x + 0.15, hi * 1e-3, "_", color="0.45", ms=8)
    top.set_ylabel("frequency [kHz]")
    top.grid(True, alpha=0.3)
    top.legend(fontsize=8)
    err = np.array([100 * r.error_rel if r.error_rel is not None else nan for r in rows])
    bottom.axhline(0.0, color="k", lw=0.8)
    bottom.plot(x, err, "s", color="C3", label="(lumped - reference) / reference")
    for a, marker in (("plane_stress", "v"), ("plane_strain", "^")):
        if a in result.analyses:
            e = []
            for r in rows:
                b = [b for b in r.bounds if b.analysis == a]
                e.append(100 * b[0].error_rel if b and b[0].error_rel is not None else nan)
            bottom.plot(x, e, marker, color="0.5", mfc="none", label=f"vs {a.replace('_', ' ')}")
    bottom.set_ylabel("error [%]")
    bottom.grid(True, alpha=0.3)
    bottom.legend(fontsize=8)
    bottom.set_xticks(x)
    bottom.set_xticklabels([f"{r.label}\nMAC {r.mac:.2f}" for r in rows], rotation=60, ha="right", fontsize=7)
    shaded = False
    for k, r in enumerate(rows):
        if r.plane != "in-plane":
            for ax in (top, bottom):
                ax.axvspan(k - 0.45, k + 0.45, color="0.93", zorder=0,
                           label="out of plane" if ax is top and not shaded else None)
            shaded = True
    top.legend(fontsize=8)
    band = result.band_hz
    if np.isfinite(band) and (lumped > band).any():
        edge = int(np.argmax(lumped > band)) - 0.5
        for ax in (top, bottom):
            ax.axvline(edge, color="0.6", ls=":", lw=1)
    fig.suptitle(title or f"lumped model vs FEA ({result.reference} reference, part modulus x"
                          f"{result.part_modulus_factor:g})", fontsize=10)
    fig.tight_layout()
    return fig
