"""The stage as a control plant: continuous-time state space from amplifier inputs to sensor outputs.

The plant of Yong et al. 2009 (Sec. III, Fig. 6) has inputs r_x, r_y [V], the voltages into the two charge
amplifiers, and outputs y_x, y_y [V], the capacitive sensors' output voltages. In between:

* the charge amplifier drives the stack with g_a r (equivalent voltage gain g_a = 10 V/V, Sec. III);
* the stack pushes with its blocked force per volt (the actuator gear, f = g_f v);
* the structure is the linear model of :mod:`stagesim.linear` with the loop constraints eliminated,
  M_r x'' + C_r x' + K_r x = T^T B g_a r, q = T x;
* each sensor reads the target's displacement along its (possibly misaligned) sensing axis, the x axis of
  its frame-fixed probe site, and outputs it divided by its gain g_s = 2.5 um/V: y = S q / g_s.

With the state z = (x, x') the plant is

    z' = [[0, I], [-M_r^-1 K_r, -M_r^-1 C_r]] z + [[0], [M_r^-1 T^T B g_a]] r,   y = [S T / g_s, 0] z.

Its DC gain is about 1 (0 dB, Fig. 7): 25 um of travel for 10 V of r, read at 2.5 um/V.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from stagesim.design import CapacitiveSensor, ChargeAmplifier
from stagesim.exceptions import AnalysisError, InputError
from stagesim.linear import LinearSystem

__all__ = ["Plant", "PlantGains", "plant_gains", "build_plant", "AXES"]

#: Axis names; channel "yx" means output y_y from input r_x.
AXES = ("x", "y")


@dataclass(frozen=True)
class PlantGains:
    """Electrical gains around the mechanism.

    Attributes
    ----------
    amplifier_gain : float
        Stack volts per volt of amplifier input r [V/V] (charge amplifier's equivalent voltage gain).
    sensor_gain : float
        Sensor sensitivity [m/V]: y = displacement / sensor_gain.
    source : str
        Where the gains came from ("design", "mjcf custom data" or "defaults").
    """

    amplifier_gain: float
    sensor_gain: float
    source: str


def _custom_numeric(model: mujoco.MjModel, name: str) -> float | None:
    nid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, name)
    if nid < 0:
        return None
    return float(model.numeric_data[model.numeric_adr[nid]])


def plant_gains(model: mujoco.MjModel, design=None) -> PlantGains:
    """Amplifier and sensor gains from the design, else from the MJCF custom numerics, else the defaults.

    ``stagesim build`` stores them as ``<numeric name="stagesim_amplifier_gain">`` and
    ``stagesim_sensor_gain`` so that an MJCF file alone is a complete plant.
    """
    if design is not None:
        return PlantGains(design.charge_amplifier.voltage_gain, design.sensor.gain, "design")
    amp = _custom_numeric(model, "stagesim_amplifier_gain")
    sens = _custom_numeric(model, "stagesim_sensor_gain")
    if amp is not None and sens is not None:
        return PlantGains(amp, sens, "mjcf custom data")
    return PlantGains(ChargeAmplifier().voltage_gain, CapacitiveSensor().gain, "defaults")


@dataclass(frozen=True)
class Plant:
    """Linear plant r [V] -> y [V] of a stage.

    Attributes
    ----------
    A : (n, n) float
        State matrix [1/s, 1/s^2] for z = (x, x'), x the reduced coordinates.
    B : (n, 2) float
        Input matrix; columns r_x, r_y.
    C : (2, n) float
        Output matrix; rows y_x, y_y.
    D : (2, 2) float
        Feedthrough (zero: displacement sensors see no direct input).
    gains : PlantGains
        The electrical gains used.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    gains: PlantGains
    _modal: tuple = field(default=None, repr=False, compare=False)

    inputs = ("r_x", "r_y")
    outputs = ("y_x", "y_y")

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def poles(self) -> np.ndarray:
        """Plant poles [rad/s], sorted by |imag| then real."""
        lam = self._modal_form()[0]
        return lam[np.lexsort((lam.real, np.abs(lam.imag)))]

    def _modal_form(self):
        if self._modal is None:
            lam, V = np.linalg.eig(self.A)
            Vinv_B = np.linalg.solve(V, self.B)
            CV = self.C @ V
            object.__setattr__(self, "_modal", (lam, CV, Vinv_B))
        return self._modal

    def frequency_response(self, frequency_hz) -> np.ndarray:
        """G(j 2 pi f) for each frequency: (nf, 2, 2) complex [V/V], indexed [f, output, input].

        Evaluated in the eigenbasis of A, G(s) = C V (s I - Lambda)^-1 V^-1 B + D, so that a sweep costs
        one (2 x n) (n x 2) product per frequency; :meth:`frequency_response_direct` is the reference.
        """
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        lam, CV, VB = self._modal_form()
        s = 2j * np.pi * f
        resolvent = 1.0 / (s[:, None] - lam[None, :])  # (nf, n)
        return np.einsum("on,fn,ni->foi", CV, resolvent, VB) + self.D[None, :, :]

    def frequency_response_direct(self, frequency_hz) -> np.ndarray:
        """Same as :meth:`frequency_response` by solving (sI - A) X = B at each frequency (slow, exact)."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        n = self.order
        out = np.empty((len(f), 2, 2), dtype=complex)
        for k, fk in enumerate(f):
            out[k] = self.C @ np.linalg.solve(2j * np.pi * fk * np.eye(n) - self.A, self.B) + self.D
        return out

    def dc_gain(self) -> np.ndarray:
        """(2, 2) zero-frequency gain -C A^-1 B + D [V/V]."""
        return -self.C @ np.linalg.solve(self.A, self.B) + self.D

    def state_space(self):
        """The plant as a python-control ``StateSpace`` (inputs r_x, r_y; outputs y_x, y_y)."""
        import control

        return control.ss(self.A, self.B, self.C, self.D, inputs=list(self.inputs), outputs=list(self.outputs),
                          name="stage")

    def channel(self, output: str, input: str):
        """SISO python-control ``StateSpace`` from r_<input> to y_<output>, e.g. ``channel("x", "x")``."""
        import control

        i, o = _axis_index(input, "input"), _axis_index(output, "output")
        return control.ss(self.A, self.B[:, [i]], self.C[[o], :], self.D[[o]][:, [i]])


def _axis_index(name: str, what: str) -> int:
    if name not in AXES:
        raise InputError(what, f"axis must be 'x' or 'y', got {name!r}")
    return AXES.index(name)


def _sensor_rows(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(2, nv): displacement of each sensor target along its probe's sensing axis per unit q [m]."""
    rows = []
    jp = np.zeros((3, model.nv))
    for axis in AXES:
        target = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{axis}_sensor")
        probe = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{axis}_sensor_probe")
        if target < 0 or probe < 0:
            raise AnalysisError(f"model has no sensor sites '{axis}_sensor' / '{axis}_sensor_probe'")
        mujoco.mj_jacSite(model, data, jp, None, target)
        direction = data.site_xmat[probe].reshape(3, 3)[:, 0]
        rows.append(direction @ jp)
    return np.array(rows)


def _actuator_columns(model: mujoco.MjModel, linear: LinearSystem) -> np.ndarray:
    """(nv, 2): generalised force per stack volt of the x and y stacks [N/V]."""
    cols = []
    for axis in AXES:
        aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{axis}_piezo")
        if aid < 0:
            raise AnalysisError(f"model has no actuator '{axis}_piezo'")
        cols.append(linear.actuation[:, aid])
    return np.array(cols).T


def build_plant(model: mujoco.MjModel, linear: LinearSystem, design=None) -> Plant:
    """State-space plant r -> y of a compiled stage (see module notes for the equations).

    Parameters
    ----------
    model : mujoco.MjModel
        Compiled stage with actuators ``x_piezo``/``y_piezo`` and sensor sites ``x_sensor``/``y_sensor``
        with probes ``*_sensor_probe``.
    linear : LinearSystem
        Its linear model (:func:`stagesim.linear.linear_system`).
    design : StageDesign, optional
        Supplies the amplifier and sensor gains (else the MJCF's custom numerics, else the defaults).
    """
    gains = plant_gains(model, design)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    T = linear.basis
    Mr, Kr, Cr = linear.reduced_mass, linear.reduced_stiffness, linear.reduced_damping
    n = T.shape[1]
    Minv_K = np.linalg.solve(Mr, Kr)
    Minv_C = np.linalg.solve(Mr, Cr)
    Minv_B = np.linalg.solve(Mr, T.T @ _actuator_columns(model, linear) * gains.amplifier_gain)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv_K, -Minv_C]])
    B = np.vstack([np.zeros((n, 2)), Minv_B])
    C = np.hstack([_sensor_rows(model, data) @ T / gains.sensor_gain, np.zeros((2, n))])
    return Plant(A=A, B=B, C=C, D=np.zeros((2, 2)), gains=gains)
