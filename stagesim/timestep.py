"""The physics timestep of a stage model: the largest that is stable and keeps the low modes accurate.

MuJoCo's ``Euler`` integrator is semi-implicit (symplectic) Euler with the joint dampers implicit:

    (M + h D) v' = M v + h (-K q - C_e v + B u),    q' = q + h v',

D the diagonal joint damping, C_e the damping of the spring elements (explicit). For the undamped linear
system every mode is its own oscillator, stable for omega h < 2, and oscillating at the warped frequency

    omega_h = (2 / h) asin(omega h / 2) = omega (1 + (omega h)^2 / 24 + ...)

(``mujoco-notes.md`` §3). :func:`choose_timestep` therefore takes

* h_stability = fraction * 2 / omega_max, omega_max the top mode of the model (the stack tip on its
  input hinge in the default stage, about 100 kHz);
* h_accuracy, the largest h whose warping of the n-th mode stays within `tolerance` (0.1 % for the first
  10 modes, so every one of them is within 0.1 % in free vibration);

the smaller of the two, rounded down to an integer fraction of the common period of every sampled device:
the plugins' sampling rate (``simulation.sample_rate_hz``: IRC controller, drive, ADC/DAC) and the noise
experiment's analyser (:data:`ANALYSER_RATE_HZ`, :class:`stagesim.experiment.NoiseExperiment`), so that each
updates on exact steps. For 40 kHz and 50 kHz the common period is 1 / lcm = 5 us (200 kHz). It then checks the
result on the complete linearised step map, damping included: its spectral radius must not exceed 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from stagesim.exceptions import AnalysisError

__all__ = ["TimestepChoice", "choose_timestep", "common_period", "step_matrix", "warped_frequency", "MIN_TIMESTEP",
           "ANALYSER_RATE_HZ"]

#: The noise experiment's default analyser rate [Hz] (the paper's signal analyser band, 0-10 kHz, with margin):
#: :class:`stagesim.experiment.NoiseExperiment` samples at it, so the chosen timestep divides its period too.
ANALYSER_RATE_HZ = 50e3

#: Smallest timestep the choice will go down to [s] (1e-8 s: a hundredth of the smallest useful step).
MIN_TIMESTEP = 1e-8


@dataclass(frozen=True)
class TimestepChoice:
    """The chosen timestep and why.

    Attributes
    ----------
    timestep : float
        h [s].
    limit : str
        ``"stability"`` or ``"accuracy"``: the criterion that bounded h before rounding.
    top_mode_hz : float
        Highest natural frequency of the model [Hz], the one that bounds stability.
    accurate_mode_hz : float
        Frequency of the highest mode kept accurate (the n-th) [Hz].
    n_accurate : int
        Number of modes kept within `tolerance`.
    tolerance : float
        Allowed relative frequency error of those modes [-].
    warping_rel : float
        Predicted relative frequency error of the n-th mode at h [-].
    stability_ratio : float
        omega_max h / 2: 1 is the undamped stability limit [-].
    spectral_radius : float
        Of the linearised step map at h, damping included (<= 1: stable) [-].
    sample_period : float
        The plugins' sampling period, 1 / sample_rate_hz [s].
    common_period : float
        The period h divides: that of every rate given (:func:`common_period`) [s].
    """

    timestep: float
    limit: str
    top_mode_hz: float
    accurate_mode_hz: float
    n_accurate: int
    tolerance: float
    warping_rel: float
    stability_ratio: float
    spectral_radius: float
    sample_period: float
    common_period: float

    @property
    def steps_per_sample(self) -> int:
        """Physics steps per sampling period."""
        return int(round(self.sample_period / self.timestep))


def common_period(rates_hz) -> float:
    """Shortest period [s] that is a whole number of periods of every rate in `rates_hz` [Hz]: 1 / lcm of the
    rates. The rates must be whole numbers of hertz (to 1e-9 relative); :class:`ValueError` otherwise."""
    whole = []
    for rate in rates_hz:
        n = round(rate)
        if not (n >= 1 and abs(rate - n) <= 1e-9 * rate):
            raise ValueError(f"sampling rate {rate!r} Hz is not a whole number of hertz")
        whole.append(n)
    return 1.0 / math.lcm(*whole)


def warped_frequency(omega, h: float):
    """Frequency at which semi-implicit Euler oscillates a mode of angular frequency omega [rad/s]."""
    x = 0.5 * np.asarray(omega, dtype=float) * h
    return 2.0 / h * np.arcsin(np.minimum(x, 1.0))


def _accuracy_step(omega: float, tolerance: float) -> float:
    """Largest h with warped_frequency(omega, h) <= (1 + tolerance) omega (asin(x)/x is increasing)."""
    lo, hi = 0.0, 1.0  # x = omega h / 2 in [0, 1]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if math.asin(mid) / mid <= 1.0 + tolerance:
            lo = mid
        else:
            hi = mid
    return 2.0 * lo / omega


def step_matrix(linear, h: float) -> np.ndarray:
    """(2 n, 2 n) linearised map (x, v) -> (x', v') of one Euler step of the reduced model.

    The joint dampers (``linear.joint_damping``, MuJoCo's ``dof_damping``) are implicit, the rest of
    the damping (spring elements) explicit, as in MuJoCo's ``Euler``.
    """
    T = linear.basis
    D_joint = np.diag(linear.joint_damping)
    M = linear.reduce(linear.mass)
    K = linear.reduce(linear.stiffness)
    D = linear.reduce(D_joint)
    Ce = linear.reduce(linear.damping - D_joint)
    n = T.shape[1]
    A = M + h * D
    Kv = np.linalg.solve(A, -h * K)
    Vv = np.linalg.solve(A, M - h * Ce)
    out = np.empty((2 * n, 2 * n))
    out[n:, :n] = Kv
    out[n:, n:] = Vv
    out[:n, :n] = np.eye(n) + h * Kv
    out[:n, n:] = h * Vv
    return out


def choose_timestep(linear, n_accurate: int = 10, tolerance: float = 1e-3, stability_fraction: float = 0.8,
                    sample_rate_hz: float = 40e3, other_rates_hz=(ANALYSER_RATE_HZ,)) -> TimestepChoice:
    """Largest stable timestep keeping the first `n_accurate` modes within `tolerance` (module notes).

    Parameters
    ----------
    linear : stagesim.linear.LinearSystem
        The model's linear system (no weld constraints needed; with them the reduced system is used).
    n_accurate : int
        Modes whose free-vibration frequency must stay within `tolerance` of the matrix modes.
    tolerance : float
        Relative frequency error allowed [-] (1e-3: 0.1 %).
    stability_fraction : float
        h_stability = fraction * 2 / omega_max [-], a margin below the undamped limit.
    sample_rate_hz : float
        The plugins' sampling rate [Hz].
    other_rates_hz : sequence of float
        Other sampled devices' rates [Hz] (default: the noise analyser's). h is the common period of all
        the rates (:func:`common_period`) over the smallest integer k that satisfies both criteria; if a
        rate is not a whole number of hertz, the plugins' period 1 / sample_rate_hz alone (a noise
        experiment then refuses an analyser rate its steps do not divide, naming it).

    Returns
    -------
    TimestepChoice

    Raises
    ------
    AnalysisError
        The model has no positive mode, or no candidate step is stable with its damping.
    """
    Mr, Kr = linear.reduced_mass, linear.reduced_stiffness
    w2 = scipy.linalg.eigh(Kr, Mr, eigvals_only=True)
    omega = np.sqrt(np.clip(w2, 0.0, None))
    if not omega[-1] > 0.0:
        raise AnalysisError("the model has no positive natural frequency: no timestep can be chosen")
    n = min(n_accurate, len(omega))
    w_top, w_n = float(omega[-1]), float(omega[n - 1])
    h_stab = stability_fraction * 2.0 / w_top
    h_acc = _accuracy_step(w_n, tolerance) if w_n > 0 else math.inf
    limit = "stability" if h_stab <= h_acc else "accuracy"
    try:
        period = common_period((sample_rate_hz, *other_rates_hz))
    except ValueError:  # a rate that is not whole hertz: the plugins' period alone (the analyser checks its own)
        period = 1.0 / sample_rate_hz
    k = max(1, math.ceil(period / min(h_stab, h_acc) - 1e-9))
    # The undamped criterion is enough unless the explicit (spring-element) damping is heavy: then search
    # smaller steps, k growing by half each time, down to MIN_TIMESTEP.
    while True:
        h = period / k
        rho = float(np.max(np.abs(np.linalg.eigvals(step_matrix(linear, h)))))
        if rho <= 1.0 + 1e-9:
            break
        if h < MIN_TIMESTEP:
            raise AnalysisError(f"no stable timestep found down to {h:.3g} s (spectral radius {rho:.6g}): the "
                                "explicit damping of the spring elements is too heavy")
        k = max(k + 1, int(k * 1.5))
    return TimestepChoice(
        timestep=h, limit=limit, top_mode_hz=w_top / (2 * math.pi), accurate_mode_hz=w_n / (2 * math.pi),
        n_accurate=n, tolerance=tolerance, warping_rel=float(warped_frequency(w_n, h) / w_n - 1.0),
        stability_ratio=0.5 * w_top * h, spectral_radius=rho, sample_period=1.0 / sample_rate_hz,
        common_period=period,
    )
