"""Tests of stagesim.identify: second-order (Levy + SK) and subspace (McKelvey et al. 1996) fits.

Reference data: Yong, Aphale & Moheimani 2009 (IEEE Trans. Nanotechnol. 8(1)), Eq. (2) and Table II,
as collected in ``../shared/reference/targets.md`` ("Identification"). Eq. (2) prints b2 = -0.01, but
Table II's zeros of G (+-3.85e4) need b2 ~ -0.198 (targets.md, "Note on consistency"); both numerators
are tested and each test says which one it uses. All data are synthetic FRFs of known systems on the
paper's measurement band, 10 Hz - 10 kHz (500 log-spaced points).
"""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import least_squares

from stagesim.exceptions import AnalysisError, InputError
from stagesim.identify import (
    dominant_mode, fit_errors, fit_second_order, frf_of, modal_parameters, relative_degree, subspace_fit,
)

# Eq. (2) of Yong et al. 2009: G(s) = (b2 s^2 - 1.376 s + 2.929e8) / (s^2 + 137.6 s + 2.958e8), s in rad/s.
B2_EQ2 = -0.01      # as printed in Eq. (2)
B2_TABLE2 = -0.198  # reproduces Table II's zeros of G, +-3.85e4 (targets.md "Note on consistency")
DEN_EQ2 = np.array([1.0, 137.6, 2.958e8])
D_IRC = -4.0        # feedthrough of Table II / Sec. IV

FREQ_HZ = np.geomspace(10.0, 1e4, 500)  # Sec. III: excitation band 10 Hz - 10 kHz
S = 2j * np.pi * FREQ_HZ


def numerator(b2: float) -> np.ndarray:
    return np.array([b2, -1.376, 2.929e8])


def eq2_frf(b2: float) -> np.ndarray:
    return np.polyval(numerator(b2), S) / np.polyval(DEN_EQ2, S)


def noisy(h: np.ndarray, level: float, seed: int) -> np.ndarray:
    """Additive complex Gaussian noise of RMS `level` |H_k| at every point (circular, seeded)."""
    rng = np.random.default_rng(seed)
    e = (rng.standard_normal(h.shape) + 1j * rng.standard_normal(h.shape)) / np.sqrt(2.0)
    return h + level * np.abs(h) * e


def by_imag(p) -> np.ndarray:
    """Poles ordered by imaginary part (pairs the conjugates of distinct modes even when Re differs)."""
    p = np.asarray(p, dtype=complex)
    return p[np.argsort(p.imag)]


def round_sig(x: float, digits: int) -> float:
    """x rounded to `digits` significant figures (how the paper prints Table II)."""
    return float(f"{x:.{digits - 1}e}")


def printed(values, digits: int = 3) -> set[tuple[float, float]]:
    """Set of (Re, Im) of complex values rounded as printed in Table II (3 significant figures)."""
    out = set()
    for v in np.asarray(values, dtype=complex):
        re = round_sig(v.real, digits) if abs(v.real) > 1e-9 * abs(v) else 0.0
        im = round_sig(v.imag, digits) if abs(v.imag) > 1e-9 * abs(v) else 0.0
        out.add((re, im))
    return out


TRUE_POLES = by_imag(np.roots(DEN_EQ2))                   # -68.8 +- 17198.7 i
FN_TRUE_HZ = math.sqrt(DEN_EQ2[2]) / (2.0 * math.pi)      # 2737.3 Hz
ZETA_TRUE = DEN_EQ2[1] / (2.0 * math.sqrt(DEN_EQ2[2]))   # 0.0040


def xy_stage(f1_hz=2.70e3, f2_hz=2.75e3, zeta=0.004) -> control.StateSpace:
    """Two lightly damped, weakly coupled modes of an XY stage (x mode 2.7 kHz, y mode 2.75 kHz).

    Modal form x = (q1, q1', q2, q2'), unit static gain of the direct channels; the input and output
    participations of the other axis are 1.5-3 % (-36 to -30 dB; Sec. III measured -35 / -40 dB).
    """
    w1, w2 = 2 * np.pi * f1_hz, 2 * np.pi * f2_hz
    a = np.zeros((4, 4))
    a[0, 1] = a[2, 3] = 1.0
    a[1, :2] = -w1 ** 2, -2 * zeta * w1
    a[3, 2:] = -w2 ** 2, -2 * zeta * w2
    b = np.zeros((4, 2))
    b[1] = w1 ** 2 * np.array([1.0, 0.015])
    b[3] = w2 ** 2 * np.array([0.02, 1.0])
    c = np.zeros((2, 4))
    c[:, 0] = 1.0, 0.03
    c[:, 2] = 0.018, 1.0
    return control.ss(a, b, c, np.zeros((2, 2)))


# ---------------------------------------------------------------------------------------------------
# Exact data of Eq. (2): both estimators recover the model
# ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_second_order_recovers_eq2(b2):
    # Eq. (2) is in the model class, so Levy's step is already exact; 0.1 % is the acceptance bound,
    # measured error ~1e-13 (rounding of the scaled least squares).
    fit = fit_second_order(FREQ_HZ, eq2_frf(b2))
    assert_allclose(fit.denominator, DEN_EQ2, rtol=1e-3)
    assert_allclose(fit.denominator, DEN_EQ2, rtol=1e-8)
    # b1 s is at most 3e-4 of |N(s)| on the band, the worst-determined coefficient (measured 4e-10)
    assert_allclose(fit.numerator, numerator(b2), rtol=1e-6)
    assert fit.fit_error < 1e-10 and fit.max_error_db < 1e-9
    assert fit.iterations <= 3
    assert_allclose(by_imag(fit.poles), TRUE_POLES, rtol=1e-10)
    assert_allclose(fit.natural_frequency_hz, FN_TRUE_HZ, rtol=1e-10)
    assert_allclose(fit.damping_ratio, ZETA_TRUE, rtol=1e-8)
    assert_allclose(fit.dc_gain, 2.929e8 / 2.958e8, rtol=1e-10)  # b0 / a0 = 0.990 (0 dB, Sec. III)


@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_subspace_order2_recovers_eq2(b2):
    # Acceptance: poles within 0.1 %; exact data give ~1e-14, asserted at 1e-9.
    fit = subspace_fit(FREQ_HZ, eq2_frf(b2), order=2)
    assert_allclose(by_imag(fit.poles), TRUE_POLES, rtol=1e-3)
    assert_allclose(by_imag(fit.poles), TRUE_POLES, rtol=1e-9)
    # D = G(inf) = b2 (the s^2 coefficient of the numerator over the monic denominator)
    assert_allclose(fit.D, [[b2]], rtol=1e-8)
    assert fit.fit_error < 1e-10
    # order 2 is visible in the singular values: a gap of > 10 decades after the second
    assert fit.singular_values[2] < 1e-10 * fit.singular_values[1]


def test_second_order_numerator_degree_one():
    # Structure option: b2 fixed to 0 fits G(s) = (b1 s + b0) / (s^2 + a1 s + a0) exactly.
    h = np.polyval([-1.376, 2.929e8], S) / np.polyval(DEN_EQ2, S)
    fit = fit_second_order(FREQ_HZ, h, numerator_degree=1)
    assert fit.numerator[0] == 0.0
    assert_allclose(fit.denominator, DEN_EQ2, rtol=1e-8)
    assert_allclose(fit.numerator[1:], [-1.376, 2.929e8], rtol=1e-5)


# ---------------------------------------------------------------------------------------------------
# Table II of Yong et al. 2009 at the printed number of digits (3 significant figures)
# ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["second_order", "subspace"])
@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_table2_poles(method, b2):
    # Table II row 1 (and row 2, same poles): -68.8 +- 1.72e4 i, for either numerator
    h = eq2_frf(b2)
    fit = fit_second_order(FREQ_HZ, h) if method == "second_order" else subspace_fit(FREQ_HZ, h, order=2)
    assert printed(fit.poles) == {(-68.8, 1.72e4), (-68.8, -1.72e4)}


@pytest.mark.parametrize("method", ["second_order", "subspace"])
def test_table2_zeros_of_g(method):
    # Table II row 1: zeros of G at +-3.85e4 (a right-half-plane zero: non-minimum phase). Reproduced by
    # b2 = -0.198 only; the printed b2 = -0.01 puts them at about +-1.71e5 (targets.md).
    h = eq2_frf(B2_TABLE2)
    fit = fit_second_order(FREQ_HZ, h) if method == "second_order" else subspace_fit(FREQ_HZ, h, order=2)
    assert printed(fit.zeros) == {(3.85e4, 0.0), (-3.85e4, 0.0)}
    fit_eq2 = fit_second_order(FREQ_HZ, eq2_frf(B2_EQ2))
    assert printed(fit_eq2.zeros) == {(1.71e5, 0.0), (-1.71e5, 0.0)}


@pytest.mark.parametrize("method", ["second_order", "subspace"])
@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_zeros_with_feedthrough_identity(method, b2):
    # Closed form: zeros of G + D are the roots of N(s) + D den(s) (Table II row 2 construction);
    # identified models of exact data reproduce them to the fit accuracy (~1e-9 here, rtol 1e-6).
    h = eq2_frf(b2)
    fit = fit_second_order(FREQ_HZ, h) if method == "second_order" else subspace_fit(FREQ_HZ, h, order=2)
    expected = by_imag(np.roots(numerator(b2) + D_IRC * DEN_EQ2))
    assert_allclose(by_imag(fit.zeros_with_feedthrough(D_IRC)), expected, rtol=1e-6)


def test_table2_zeros_of_g_plus_d_as_computed():
    # What Eq. (2) actually gives for the zeros of G + D, D = -4 (computed, 3 significant figures):
    # b2 = -0.01 : -68.8 +- 1.49e4 i  (real part = Table II; b1 = a1 b2 makes Re = -a1/2 for every D)
    # b2 = -0.198: -65.7 +- 1.46e4 i  (imaginary part 0.4 % above Table II's 1.45e4)
    fit = fit_second_order(FREQ_HZ, eq2_frf(B2_EQ2))
    assert printed(fit.zeros_with_feedthrough(D_IRC)) == {(-68.8, 1.49e4), (-68.8, -1.49e4)}
    fit = fit_second_order(FREQ_HZ, eq2_frf(B2_TABLE2))
    assert printed(fit.zeros_with_feedthrough(D_IRC)) == {(-65.7, 1.46e4), (-65.7, -1.46e4)}
    # the minimum-phase claim of Sec. IV holds for both: the zeros of G + D are in the left half plane
    assert np.all(fit.zeros_with_feedthrough(D_IRC).real < 0.0)


@pytest.mark.xfail(strict=True, reason="Table II row 2 (zeros of G + D = -68.8 +- 1.45e4 i) is not "
                   "reproduced at 3 digits by Eq. (2) with b2 = -0.01 or -0.198; Re = -68.8 needs "
                   "b2 in [-0.013, -0.007], which moves the zeros of G to +-1.7e5")
@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_table2_zeros_of_g_plus_d_printed(b2):
    fit = fit_second_order(FREQ_HZ, eq2_frf(b2))
    assert printed(fit.zeros_with_feedthrough(D_IRC)) == {(-68.8, 1.45e4), (-68.8, -1.45e4)}


# ---------------------------------------------------------------------------------------------------
# Robustness to noise
# ---------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("b2", [B2_EQ2, B2_TABLE2])
def test_noise_one_percent(b2, seed):
    # Acceptance: 1 % additive complex noise (RMS 0.01 |H_k| per point) -> f_n within 0.1 %, zeta within
    # 10 %. Measured over seeds 0-4: f_n errors < 1.2e-4, zeta errors < 1.8e-2 for both estimators.
    h = noisy(eq2_frf(b2), 0.01, seed)
    fit = fit_second_order(FREQ_HZ, h)
    assert_allclose(fit.natural_frequency_hz, FN_TRUE_HZ, rtol=1e-3)
    assert_allclose(fit.damping_ratio, ZETA_TRUE, rtol=0.1)
    fn_hz, zeta = modal_parameters(subspace_fit(FREQ_HZ, h, order=2).poles)
    assert_allclose(fn_hz, [FN_TRUE_HZ], rtol=1e-3)
    assert_allclose(zeta, [ZETA_TRUE], rtol=0.1)
    # the residual is the noise: relative RMS ~ 0.01 |H| weighted by |H|^2
    assert 0.005 < fit.fit_error < 0.02


# ---------------------------------------------------------------------------------------------------
# MIMO
# ---------------------------------------------------------------------------------------------------

def test_mimo_two_by_two_order_four():
    # Acceptance: 2 x 2, two modes 2.7 / 2.75 kHz (1.8 % apart, Sec. III: first resonance ~2.7 kHz on
    # both axes), -30 dB-level coupling; order 4 -> poles within 0.1 %. Exact data: ~1e-14, asserted 1e-9.
    system = xy_stage()
    h = frf_of(system, FREQ_HZ)
    assert h.shape == (FREQ_HZ.size, 2, 2)
    fit = subspace_fit(FREQ_HZ, h, order=4)
    true = by_imag(system.poles())
    assert_allclose(by_imag(fit.poles), true, rtol=1e-3)
    assert_allclose(by_imag(fit.poles), true, rtol=1e-9)
    assert fit.fit_error < 1e-10
    assert fit.B.shape == (4, 2) and fit.C.shape == (2, 4) and fit.D.shape == (2, 2)
    # per-channel zeros: a p x m nested tuple; a modal channel G_ij = sum_k r_ij,k / (s^2 + ...) of two
    # modes has two finite zeros
    zeros = fit.zeros
    assert len(zeros) == 2 and all(len(row) == 2 for row in zeros)
    truth = control.ss(system.A, system.B[:, [0]], system.C[[0], :], 0.0).zeros()
    assert_allclose(by_imag(zeros[0][0]), by_imag(truth), rtol=1e-6)


def test_mimo_noise():
    # Not an acceptance item: 1 % noise on all four channels, same bounds as the SISO acceptance
    # (f_n 0.1 %, zeta 10 %); measured over seeds 0-7: f_n < 1.2e-4, zeta < 2.4e-2.
    h = noisy(frf_of(xy_stage(), FREQ_HZ), 0.01, seed=1)
    fn_hz, zeta = modal_parameters(subspace_fit(FREQ_HZ, h, order=4).poles)
    assert_allclose(fn_hz, [2.70e3, 2.75e3], rtol=1e-3)
    assert_allclose(zeta, [0.004, 0.004], rtol=0.1)


# ---------------------------------------------------------------------------------------------------
# Independent check: direct nonlinear least squares on the complex error
# ---------------------------------------------------------------------------------------------------

def test_sk_matches_direct_nonlinear_least_squares():
    # SK's fixed point approximates the minimiser of sum |H_k - G(s_k)|^2 (Pintelon & Schoukens 2012);
    # scipy's Levenberg-Marquardt on the same criterion, started from peak picking and knowing
    # nothing of Levy/SK, must land at the same model. Measured: f_n 2e-8, zeta 7e-6, cost 3e-7 apart.
    h = noisy(eq2_frf(B2_TABLE2), 0.01, seed=2009)
    fn0_hz, zeta0 = dominant_mode(FREQ_HZ, h)
    assert abs(fn0_hz / FN_TRUE_HZ - 1) < 0.02  # peak picking: grid step 1.4 %
    w_ref = 2 * np.pi * fn0_hz
    sn = S / w_ref  # normalised s: all parameters O(1)

    def residual(x):
        r = np.polyval(x[:3], sn) / np.polyval([1.0, x[3], x[4]], sn) - h
        return np.concatenate([r.real, r.imag])

    sol = least_squares(residual, [0.0, 0.0, h[0].real, 2 * zeta0, 1.0], method="lm",
                        xtol=1e-14, ftol=1e-14, gtol=1e-14)
    assert sol.success
    a1, a0 = sol.x[3] * w_ref, sol.x[4] * w_ref ** 2
    fit = fit_second_order(FREQ_HZ, h)
    assert_allclose(fit.natural_frequency_hz, math.sqrt(a0) / (2 * math.pi), rtol=1e-6)
    assert_allclose(fit.damping_ratio, a1 / (2 * math.sqrt(a0)), rtol=1e-4)
    cost_nls = np.sum(residual(sol.x) ** 2)
    cost_sk = np.sum(np.abs(fit.frf(FREQ_HZ) - h) ** 2)
    assert cost_nls * (1 - 1e-9) <= cost_sk <= cost_nls * (1 + 1e-5)


# ---------------------------------------------------------------------------------------------------
# Options, conversions, helpers
# ---------------------------------------------------------------------------------------------------

def test_enforce_stability_mirrors_unstable_poles():
    # Data of an unstable mode (+68.8 +- 1.72e4 i): the plain fit finds it, enforce_stability mirrors it to
    # -68.8 +- 1.72e4 i (same |j omega - p| on the axis); exact mirror image, asserted at 1e-9.
    den_unstable = np.array([1.0, -137.6, 2.958e8])
    h = np.polyval(numerator(B2_EQ2), S) / np.polyval(den_unstable, S)
    plain = subspace_fit(FREQ_HZ, h, order=2)
    assert_allclose(by_imag(plain.poles), by_imag(np.roots(den_unstable)), rtol=1e-9)
    stable = subspace_fit(FREQ_HZ, h, order=2, enforce_stability=True)
    assert_allclose(by_imag(stable.poles), TRUE_POLES, rtol=1e-9)


def test_conversions_and_json():
    h = eq2_frf(B2_TABLE2)
    so = fit_second_order(FREQ_HZ, h)
    ss = subspace_fit(FREQ_HZ, h, order=2)
    # python-control objects reproduce the data (exact model class: ~1e-12)
    assert_allclose(frf_of(so.transfer_function(), FREQ_HZ), h, rtol=1e-9)
    assert_allclose(frf_of(ss.state_space(), FREQ_HZ), h, rtol=1e-9)
    assert_allclose(ss.frf(FREQ_HZ), h, rtol=1e-9)
    for result in (so, ss):
        data = json.loads(json.dumps(result.to_json()))
        assert {"poles_rad_per_s", "zeros_rad_per_s", "fit_error_relative_rms", "max_error_db"} <= set(data)
    data = so.to_json()
    assert_allclose(data["natural_frequency_hz"], FN_TRUE_HZ, rtol=1e-10)
    assert_allclose(sorted(p[1] for p in data["poles_rad_per_s"]), [-17198.7, 17198.7], rtol=1e-6)
    assert ss.to_json()["natural_frequencies_hz"] == pytest.approx([FN_TRUE_HZ], rel=1e-10)
    with pytest.raises(AttributeError):
        so.iterations = 0  # frozen
    with pytest.raises(ValueError):
        ss.A[0, 0] = 0.0  # read-only arrays


def test_relative_degree_counts_zeros_at_infinity():
    # G = 1 / (s^2 + s + 1) in controllable form: d = 0, c b = 0, c A b = 1 -> r = 2 (no finite zero);
    # adding d = -4 makes it biproper, r = 0, two finite zeros (as G + D in Table II).
    a = np.array([[0.0, 1.0], [-1.0, -1.0]])
    b = np.array([[0.0], [1.0]])
    c = np.array([[1.0, 0.0]])
    assert relative_degree(a, b, c, np.zeros((1, 1))) == 2
    assert relative_degree(a, b, c, np.array([[-4.0]])) == 0
    assert relative_degree(a, b, np.array([[0.0, 1.0]]), np.zeros((1, 1))) == 1


def test_fit_errors_definition():
    # relative RMS: 1 % error on every point -> exactly 0.01; a 10 % magnitude error -> 20 log10 1.1 dB
    h = eq2_frf(B2_EQ2)
    rel, max_db = fit_errors(h, 1.01 * h)
    assert_allclose(rel, 0.01, rtol=1e-12)
    assert_allclose(max_db, 20 * np.log10(1.01), rtol=1e-9)


def test_order_selection_from_singular_values():
    # Two modes in the data: the subspace singular values drop by > 10 decades after the 4th (MIMO: one
    # pair of states per mode), which is how the order is chosen from measured data.
    fit = subspace_fit(FREQ_HZ, frf_of(xy_stage(), FREQ_HZ), order=4, q=6)
    sv = fit.singular_values
    assert sv.shape == (12,)
    assert sv[4] < 1e-10 * sv[3]


# ---------------------------------------------------------------------------------------------------
# Bad input
# ---------------------------------------------------------------------------------------------------

H_OK = eq2_frf(B2_EQ2)
F3 = np.array([100.0, 1000.0, 5000.0])


def _decreasing():
    f = FREQ_HZ.copy()
    f[10], f[11] = f[11], f[10]
    return f


BAD_INPUTS = [
    # (label, function, args, kwargs, key, text expected in the message)
    ("2-D frequency", fit_second_order, (FREQ_HZ[:, None], H_OK), {}, "frequency_hz", "1-D"),
    ("two points", fit_second_order, (FREQ_HZ[:2], H_OK[:2]), {}, "frequency_hz", "at least 3"),
    ("zero frequency", fit_second_order, (np.r_[0.0, FREQ_HZ[1:]], H_OK), {}, "frequency_hz", "0 Hz"),
    ("negative frequency", subspace_fit, (np.r_[-5.0, FREQ_HZ[1:]], H_OK, 2), {}, "frequency_hz", "-5 Hz"),
    ("duplicate frequency", fit_second_order, (np.r_[FREQ_HZ[:1], FREQ_HZ[:-1]], H_OK), {},
     "frequency_hz", "strictly increasing"),
    ("decreasing frequency", subspace_fit, (_decreasing(), H_OK, 2), {}, "frequency_hz", "index 11"),
    ("nan frequency", fit_second_order, (np.r_[np.nan, FREQ_HZ[1:]], H_OK), {}, "frequency_hz", "nan"),
    ("complex frequency", fit_second_order, (FREQ_HZ + 0j, H_OK), {}, "frequency_hz", "real"),
    ("short response", fit_second_order, (FREQ_HZ, H_OK[:-1]), {}, "response", "n = 500"),
    ("nan response", subspace_fit, (FREQ_HZ, np.r_[H_OK[:-1], np.nan], 2), {}, "response", "index"),
    ("inf response", fit_second_order, (FREQ_HZ, np.r_[np.inf, H_OK[1:]]), {}, "response", "not finite"),
    ("2-D response", subspace_fit, (FREQ_HZ, np.stack([H_OK, H_OK], 1), 2), {}, "response", "(n, p, m)"),
    ("MIMO to SISO fit", fit_second_order, (FREQ_HZ, np.zeros((500, 2, 2)) + H_OK[:, None, None]), {},
     "response", "(n, 1, 1)"),
    ("string response", fit_second_order, (FREQ_HZ, np.array(["a"] * 500)), {}, "response", "numbers"),
    ("negative weight", fit_second_order, (FREQ_HZ, H_OK), {"weights": -np.ones(500)}, "weights", ">= 0"),
    ("weight shape", subspace_fit, (FREQ_HZ, H_OK, 2), {"weights": np.ones(3)}, "weights", "n = 500"),
    ("order zero", subspace_fit, (FREQ_HZ, H_OK, 0), {}, "order", ">= 1"),
    ("order float", subspace_fit, (FREQ_HZ, H_OK, 2.0), {}, "order", "integer"),
    ("order above data", subspace_fit, (F3, H_OK[:3], 3), {}, "order", "largest order 2"),
    ("order above q", subspace_fit, (FREQ_HZ, H_OK, 5), {"q": 3}, "order", "(q - 1) p = 2"),
    ("q above data", subspace_fit, (F3, H_OK[:3], 1), {"q": 4}, "q", "q = 4"),
    ("q too small", subspace_fit, (FREQ_HZ, H_OK, 1), {"q": 1}, "q", ">= 2"),
    ("bilinear scale", subspace_fit, (FREQ_HZ, H_OK, 2), {"bilinear_scale": -1.0}, "bilinear_scale", "rad/s"),
    ("numerator degree", fit_second_order, (FREQ_HZ, H_OK), {"numerator_degree": 3}, "numerator_degree", "3"),
    ("tolerance", fit_second_order, (FREQ_HZ, H_OK), {"tolerance": 0.0}, "tolerance", "positive"),
]


@pytest.mark.parametrize("label, func, args, kwargs, key, text", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_bad_input_names_key(label, func, args, kwargs, key, text):
    with pytest.raises(InputError) as info:
        func(*args, **kwargs)
    assert info.value.key == key
    assert text in str(info.value)


def test_sk_non_convergence_is_analysis_error():
    # Pure noise is far from a second-order model: one SK iteration cannot meet tolerance 1e-15.
    rng = np.random.default_rng(0)
    h = rng.standard_normal(500) + 1j * rng.standard_normal(500)
    with pytest.raises(AnalysisError, match="did not converge"):
        fit_second_order(FREQ_HZ, h, tolerance=1e-15, max_iterations=1)


def test_mode_plus_constant_fit_recovers_eq2_exactly():
    # Eq. (2) has the mode-plus-constant structure exactly (b1 = a1 b2: -1.376 = 137.6 x -0.01), so
    # the structured fit returns its coefficients to round-off of the least-squares solve (~1e-12
    # observed); 1e-9 leaves margin. Its zeros of G + D stay in the left half plane for D < -G(0).
    from stagesim.identify import fit_mode_plus_constant

    f = np.geomspace(10.0, 10e3, 500)
    s = 2j * np.pi * f
    h = (-0.01 * s**2 - 1.376 * s + 2.929e8) / (s**2 + 137.6 * s + 2.958e8)
    fit = fit_mode_plus_constant(f, h)
    np.testing.assert_allclose(fit.denominator, [1.0, 137.6, 2.958e8], rtol=1e-9)
    np.testing.assert_allclose(fit.numerator, [-0.01, -1.376, 2.929e8], rtol=1e-9, atol=1e-9)
    for d in (-1.0, -4.0, -10.0):
        assert np.all(np.real(fit.zeros_with_feedthrough(d)) < 0)


def test_mode_plus_constant_fit_with_noise():
    # 1 % complex noise (seeded): natural frequency within 0.1 %, damping within 10 %, as for the
    # general fit (acceptance of the identification issue).
    from stagesim.identify import fit_mode_plus_constant

    rng = np.random.default_rng(5)
    f = np.geomspace(10.0, 10e3, 500)
    s = 2j * np.pi * f
    h = 2.9e8 / (s**2 + 137.6 * s + 2.958e8) - 0.05
    h = h * (1 + 0.01 * (rng.standard_normal(f.size) + 1j * rng.standard_normal(f.size)) / np.sqrt(2))
    fit = fit_mode_plus_constant(f, h)
    assert fit.natural_frequency_hz == pytest.approx(np.sqrt(2.958e8) / (2 * np.pi), rel=1e-3)
    assert fit.damping_ratio == pytest.approx(137.6 / (2 * np.sqrt(2.958e8)), rel=0.1)
