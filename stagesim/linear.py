"""Linear structural model of a compiled stage: M, K, C with the loop constraints eliminated exactly.

About the reference configuration qpos0 the stage is a linear mechanical system

    M q'' + C q' + K q = B u,   J q = 0,

with M from ``mj_fullM``, B the actuator gear, and K, C the joint springs and dampers (diagonal, every
joint is a flexure spring with one DOF) plus, for every loop-closing spring element
(``stagesim.flexure``), its exact linearisation J_e^T K_e J_e and J_e^T C_e J_e
(:func:`stagesim.elements.element_jacobian`). J is the weld-constraint Jacobian of the loop cuts of the
weld formulation (empty with spring elements). The constraint is eliminated with an orthonormal
null-space basis T of J (q = T x), giving the reduced matrices T^T M T, T^T K T, T^T C T
(``mujoco-notes.md`` §5, "modal reference for loops"): no soft-constraint stiffness enters.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.linalg import null_space

from stagesim.blas import single_blas_thread
from stagesim.elements import element_jacobian, model_elements
from stagesim.exceptions import AnalysisError

__all__ = ["LinearSystem", "linear_system", "weld_jacobian", "site_displacement_map", "relative_motion_map"]


@dataclass(frozen=True)
class LinearSystem:
    """Reduced linear model of a stage.

    Attributes
    ----------
    mass, stiffness, damping : (nv, nv) float
        Generalised matrices in joint coordinates [kg, kg m, kg m^2; N/m, N m/rad; N s/m, ...]; the
        stiffness and damping include the spring elements, so they are full, not diagonal.
    basis : (nv, nr) float
        Orthonormal null-space basis T of the loop constraints (q = T x).
    actuation : (nv, nu) float
        Generalised force per unit control, B [N/V or N m/V].
    constraint_jacobian : (nc, nv) float
        J of the weld constraints at qpos0.
    joint_damping : (nv,) float
        The joints' own dampers (MuJoCo ``dof_damping``, integrated implicitly by ``Euler``), the part of
        `damping` that is diagonal by construction [N s/m, N m s/rad].
    reference : mujoco.MjData or None
        The model's data at qpos0 after ``mj_forward`` (the configuration the matrices are taken at),
        for the analyses that need its kinematics (Jacobians, site frames): read it, never step or
        change it. Making an MjData costs about a millisecond, more with a condensed part's element,
        whose init parses its matrix; the statics and modes of one evaluation share this one.
    """

    mass: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    basis: np.ndarray
    actuation: np.ndarray
    constraint_jacobian: np.ndarray
    joint_damping: np.ndarray
    reference: mujoco.MjData | None = field(default=None, repr=False, compare=False)

    def reduce(self, matrix: np.ndarray) -> np.ndarray:
        """T^T A T."""
        return self.basis.T @ matrix @ self.basis

    @property
    def reduced_mass(self) -> np.ndarray:
        return self.reduce(self.mass)

    @property
    def reduced_stiffness(self) -> np.ndarray:
        return self.reduce(self.stiffness)

    @property
    def reduced_damping(self) -> np.ndarray:
        return self.reduce(self.damping)

    def static_displacement(self, force: np.ndarray, stiffness: np.ndarray | None = None) -> np.ndarray:
        """Joint displacement q = T (T^T K T)^-1 T^T f for generalised forces f (nv,) or (nv, k)."""
        K = self.stiffness if stiffness is None else stiffness
        x = np.linalg.solve(self.reduce(K), self.basis.T @ force)
        return self.basis @ x


def weld_jacobian(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(6 n_weld, nv) Jacobian of the relative motion of every weld's two bodies at body2's CoM.

    Rows per weld: relative translation (3), relative rotation (3). Only weld equalities are used by
    stagesim; any other active equality type raises :class:`AnalysisError`.
    """
    rows = []
    jp1, jr1 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    jp2, jr2 = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for i in range(model.neq):
        if int(model.eq_type[i]) != int(mujoco.mjtEq.mjEQ_WELD):
            raise AnalysisError(f"equality {i} is not a weld; only weld loop cuts are supported")
        b1, b2 = model.eq_obj1id[i], model.eq_obj2id[i]
        point = data.xipos[b2]
        mujoco.mj_jac(model, data, jp1, jr1, point, b1)
        mujoco.mj_jac(model, data, jp2, jr2, point, b2)
        rows.append(np.vstack([jp1 - jp2, jr1 - jr2]))
    return np.vstack(rows) if rows else np.zeros((0, model.nv))


def site_displacement_map(model: mujoco.MjModel, data: mujoco.MjData, site: str, direction) -> np.ndarray:
    """(nv,) row mapping joint displacement to the site's displacement along `direction` [m per unit q]."""
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        raise AnalysisError(f"site {site!r} not in the model")
    jp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, None, sid)
    return np.asarray(direction, dtype=float) @ jp


def relative_motion_map(model: mujoco.MjModel, data: mujoco.MjData, parent: str, child: str, point,
                        axes) -> np.ndarray:
    """(6, nv) map from joint displacement to the small motion of body `child` relative to `parent`.

    Rows: translation of the point of `child` at `point` relative to the point of `parent` there, then
    rotation, both in the frame whose axes are the rows of `axes` (a flexure's frame): F^T (Jp_c - Jp_p)
    and F^T (Jr_c - Jr_p) at the current configuration. For a flexure this is its deformation, whatever
    carries it (its own six joints, a spring element, a welded ghost body).

    Parameters
    ----------
    parent, child : str
        Body names.
    point : (3,) float
        World point [m].
    axes : (3, 3) float
        Rows: frame axes in world coordinates.
    """
    jac = np.zeros((4, 3, model.nv))  # child's jp, jr, parent's jp, jr (mj_jac writes every entry)
    at = np.asarray(point, dtype=float)
    for k, name in enumerate((child, parent)):
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        if body < 0:
            raise AnalysisError(f"body {name!r} not in the model")
        mujoco.mj_jac(model, data, jac[2 * k], jac[2 * k + 1], at, body)
    F = np.asarray(axes, dtype=float)
    out = np.empty((6, model.nv))
    out[:3] = F @ (jac[0] - jac[2])
    out[3:] = F @ (jac[1] - jac[3])
    return out


def linear_system(model: mujoco.MjModel) -> LinearSystem:
    """Linear model of `model` about qpos0 with loop constraints eliminated (see module notes).

    Its dense algebra runs on one BLAS thread (:func:`stagesim.blas.single_blas_thread`): at the lumped
    model's sizes threads cost more than they save (a 104-DOF stage: 19 ms with two threads, 5 ms with
    one, measured on the 2-core development machine).
    """
    with single_blas_thread():
        return _linear_system(model)


def _linear_system(model: mujoco.MjModel) -> LinearSystem:
    simple = (int(mujoco.mjtJoint.mjJNT_SLIDE), int(mujoco.mjtJoint.mjJNT_HINGE))
    for j in range(model.njnt):
        # A ball or free joint may carry bodies held only by spring elements; its own spring (a
        # rotation-vector spring about qpos0) is not a lumped flexure and is not linearised here.
        if int(model.jnt_type[j]) not in simple and model.jnt_stiffness[j] != 0.0:
            raise AnalysisError(f"joint {j} is a ball or free joint with a spring: not a lumped flexure model")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    K = np.diag(model.jnt_stiffness[model.dof_jntid].astype(float))  # 0 on ball and free joints
    joint_damping = np.asarray(model.dof_damping, dtype=float).reshape(model.nv, -1)[:, 0].copy()
    C = np.diag(joint_damping)
    B = np.zeros((model.nv, model.nu))
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            raise AnalysisError(f"actuator {a} does not act on a joint")
        dof = model.jnt_dofadr[model.actuator_trnid[a, 0]]
        B[dof, a] = model.actuator_gear[a, 0]
    for element in model_elements(model, data):
        Je = element_jacobian(model, data, element)
        K += Je.T @ element.stiffness @ Je
        C += Je.T @ element.damping @ Je
    J = weld_jacobian(model, data)
    T = null_space(J) if J.shape[0] else np.eye(model.nv)
    return LinearSystem(M, K, C, T, B, J, joint_damping, data)
