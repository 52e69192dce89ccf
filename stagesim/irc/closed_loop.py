"""The stage in closed loop with the sampled IRC controller on both axes, as a linear discrete-time model.

The controller samples y at T = 1/rate and holds its output (ZOH), so the exact linear model of the loop
is discrete: the plant z' = A z + B r, y = C z sampled with a zero-order-hold input,

    z_{k+1} = A_d z_k + B_d r_k,   A_d = exp(A T),   B_d = int_0^T exp(A s) ds B,

and per axis the law of :mod:`stagesim.irc.law` without quantisation,

    r_k = x_k,   x_{k+1} = a x_k + b (w_k - y_k),   a = exp(-K D T),   b = (1 - a) / D.

Stacked, with the state (z, x): A_cl = [[A_d, B_d], [-b C, diag(a)]], B_cl = [[0], [diag(b)]],
C_cl = [C, 0]; the closed-loop FRF from the reference w to y is C_cl (e^{jwT} I - A_cl)^-1 B_cl,
valid below the Nyquist frequency rate/2 (it describes the sampled output). This is the "model
method" of ``stagesim sweep --controller irc``; the "noise method" runs the plugin in MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm

from stagesim.exceptions import InputError
from stagesim.irc.law import zoh_coefficients
from stagesim.plant import AXES, Plant

__all__ = ["SampledModel", "DiscreteClosedLoop", "discrete_closed_loop", "zoh_discretise"]


def zoh_discretise(A: np.ndarray, B: np.ndarray, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation (A_d, B_d) by the matrix exponential of [[A, B], [0, 0]] T."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    E = expm(M * period)
    return E[:n, :n], E[:n, n:]


@dataclass(frozen=True)
class SampledModel:
    """Discrete state-space model x_{k+1} = A x_k + B u_k, y_k = C x_k with a 2x2 FRF.

    Attributes
    ----------
    A, B, C : ndarray
        (n, n), (n, 2), (2, n) matrices.
    period : float
        Sample period T [s].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    period: float
    _modal: tuple = field(default=None, repr=False, compare=False)

    #: Input key named when a frequency above the Nyquist frequency is asked for.
    nyquist_key = "frequency_hz"

    def _modal_form(self):
        if self._modal is None:
            lam, V = np.linalg.eig(self.A)
            object.__setattr__(self, "_modal", (lam, self.C @ V, np.linalg.solve(V, self.B)))
        return self._modal

    def frequency_response(self, frequency_hz) -> np.ndarray:
        """(nf, 2, 2) complex response at z = exp(j 2 pi f T), f below the Nyquist frequency [Hz]."""
        f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
        if np.any(f >= 0.5 / self.period):
            raise InputError(self.nyquist_key, f"the sampled model is defined below the Nyquist frequency "
                                        f"{0.5 / self.period:g} Hz, got {f.max():g} Hz")
        lam, CV, VB = self._modal_form()
        z = np.exp(2j * np.pi * f * self.period)
        return np.einsum("on,fn,ni->foi", CV, 1.0 / (z[:, None] - lam[None, :]), VB)

    def dc_gain(self) -> np.ndarray:
        """(2, 2) gain at z = 1."""
        n = self.A.shape[0]
        return self.C @ np.linalg.solve(np.eye(n) - self.A, self.B)


@dataclass(frozen=True)
class DiscreteClosedLoop(SampledModel):
    """Closed loop w -> y of the stage with IRC on both axes (module notes): a :class:`SampledModel`
    whose state is the plant state, then one controller state per axis.

    Attributes
    ----------
    gains, feedthroughs : dict
        K [1/s] and D [V/V] per axis.
    """

    gains: dict = field(default_factory=dict)
    feedthroughs: dict = field(default_factory=dict)

    nyquist_key = "fmax_hz"

    @property
    def spectral_radius(self) -> float:
        """max |eig(A_cl)|: the loop is stable iff < 1."""
        return float(np.max(np.abs(self._modal_form()[0])))


def discrete_closed_loop(plant: Plant, gains: dict, feedthroughs: dict, rate: float = 40e3) -> DiscreteClosedLoop:
    """Closed loop of `plant` with IRC (K = gains[axis], D = feedthroughs[axis]) sampled at `rate` [Hz]."""
    if not rate > 0:
        raise InputError("rate", f"must be > 0 Hz, got {rate!r} Hz")
    T = 1.0 / rate
    Ad, Bd = zoh_discretise(plant.A, plant.B, T)
    n = plant.order
    a = np.zeros(2)
    b = np.zeros(2)
    for i, axis in enumerate(AXES):
        a[i], b[i] = zoh_coefficients(gains[axis], feedthroughs[axis], rate)
    A = np.block([[Ad, Bd], [-b[:, None] * plant.C, np.diag(a)]])
    B = np.vstack([np.zeros((n, 2)), np.diag(b)])
    C = np.hstack([plant.C, np.zeros((2, 2))])
    return DiscreteClosedLoop(A=A, B=B, C=C, period=T, gains=dict(gains), feedthroughs=dict(feedthroughs))
