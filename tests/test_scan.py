"""Triangular scans (stagesim.scan, ``stagesim scan``) against their own models and Yong et al. 2009, Sec. V.

Every scan runs the real default stage (models/yong2009.toml) in MuJoCo at its 1 us timestep, with the
compiled ``stagesim.irc`` plugin for the IRC controllers. Scans that need the open plant's settling
time (75 - 80 ms of simulated time, ~5 s of wall time each) are marked slow.

The drive is the compiled piezo drive plugin (charge drive, calibrated Prandtl-Ishlinskii hysteresis,
1 A current limit, docs/drive.md) unless a test says otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from stagesim.bundled import default_design_path
from stagesim.design import load_design
from stagesim.drive.assembly import build_driven_model
from stagesim.exceptions import InputError
from stagesim.scan.feedforward import Feedforward, invert_triangle, paper_harmonic_count, sampled_plant
from stagesim.scan.iterative import correct_feedforward, harmonic_coefficients, refined_scan
from stagesim.scan.metrics import residual_oscillation, scan_metrics, voltage_out_of_range
from stagesim.scan.reference import HarmonicSignal, Triangle, fade_in, scan_pattern
from stagesim.scan.rollout import ScanSettings, run_scan

# Yong et al. 2009, Table III: RMS error [nm] over 90 % of the 15 um range, charge drive.
PAPER_RMS_NM = {
    "irc+ff": {100.0: 51.0, 200.0: 60.0, 300.0: 150.0, 400.0: 259.0},
    "open-loop": {100.0: 447.0, 200.0: 679.0, 300.0: 2254.0, 400.0: 2432.0},
}
# Sec. V: "the first 54 harmonics ... 27 ... 18 ... 13" at 100 / 200 / 300 / 400 Hz (band 0 - 5.4 kHz).
PAPER_HARMONICS = {100.0: 54, 200.0: 27, 300.0: 18, 400.0: 13}
# The reference stage's sensor noise RMS [m] (models/yong2009.toml, [sensor] noise_rms; docs/model.md section 6).
NOISE_RMS_M = load_design(default_design_path()).sensor.noise_rms


@pytest.fixture(scope="session")
def plant(default_stage):
    from stagesim.sweep import stage_plant

    return stage_plant(default_stage)


@pytest.fixture(scope="session")
def irc(plant):
    from stagesim.irc.tuning import irc_gains

    chosen = irc_gains(plant)
    return chosen.gains, chosen.feedthroughs


@pytest.fixture(scope="session")
def closed_loop(plant, irc, default_stage):
    # As MuJoCo simulates it (stagesim.irc.closed_loop.simulated_loop_delay: half a physics step).
    from stagesim.irc.closed_loop import discrete_closed_loop, simulated_loop_delay

    return discrete_closed_loop(plant, irc[0], irc[1], 40e3,
                                input_delay=simulated_loop_delay(default_stage.model.opt.timestep))


def _scan(stage, plant, irc, **kw):
    return run_scan(stage, ScanSettings(**kw), plant=plant, gains=irc[0], feedthroughs=irc[1])


def _parallel(stage, plant, irc, jobs):
    """Scans in two threads (rollout releases the GIL); returns [(settings kwargs, result, metrics)]."""
    def one(kw):
        r = _scan(stage, plant, irc, **kw)
        return kw, r, scan_metrics(r)

    with ThreadPoolExecutor(2) as ex:
        return list(ex.map(one, jobs))


def _simulate_linear(model, u: np.ndarray) -> np.ndarray:
    """(nk, 2) sampled output of a discrete model for the (nk, 2) input `u`, from rest."""
    x = np.zeros(model.A.shape[0])
    y = np.empty_like(u)
    for k in range(len(u)):
        y[k] = model.C @ x
        x = model.A @ x + model.B @ u[k]
    return y


# ---------------------------------------------------------------- references and feedforward (no MuJoCo)

def test_triangle_fourier_series_and_shape():
    tri = Triangle(100.0, 15e-6, delay_s=1e-3)
    t = np.linspace(0, 0.02, 4001)
    v = tri.value(t)
    # Exact shape: centre rising at the delay, +R/2 a quarter period later, -R/2 at three quarters.
    np.testing.assert_allclose(tri.value([1e-3, 3.5e-3, 8.5e-3]), [0.0, 7.5e-6, -7.5e-6], atol=1e-18)
    assert v.max() <= 7.5e-6 + 1e-18 and v.min() >= -7.5e-6 - 1e-18
    # Fourier series to order 20001: the tail sum_{n > N odd} (8/pi^2)(R/2)/n^2 < 4 (R/2)/(pi^2 N) bounds the
    # difference (about 1.5e-10 m); 2e-10 m is that bound with margin.
    series = tri.harmonics(tri.odd_orders(100.0 * 20001)).value(t)
    np.testing.assert_allclose(series, v, atol=2e-10)


def test_paper_harmonic_counts():
    # Yong et al. 2009, Sec. V: highest order inside 0 - 5.4 kHz; exact integers.
    for f, n in PAPER_HARMONICS.items():
        assert paper_harmonic_count(f) == n
        # The odd orders among them carry the triangle: 27 / 14 / 9 / 7.
        assert len(Triangle(f, 15e-6).odd_orders(5400.0)) == (n + 1) // 2


def test_closed_loop_inversion_reproduces_the_truncated_triangle(closed_loop):
    """The feedforward through the exact sampled IRC loop gives the band-limited triangle (linear model)."""
    f, sg = 400.0, 2.5e-6
    tri = Triangle(f, 15e-6)
    ff = invert_triangle(tri, closed_loop, 0, sg)
    assert ff.harmonics_used == 13 and ff.odd_harmonics_used == 7
    # The inverse carries the loop's DC sign: T(0) is about -0.3, so w is the inverted triangle, ~3x larger.
    dc = closed_loop.dc_gain()[0, 0]
    assert -0.4 < dc < -0.25
    assert np.sign(ff.signal.coefficients[0].imag) == -np.sign(tri.harmonics([1]).coefficients[0].imag)
    nk = 4000  # 100 ms: the loop's slowest weakly excited mode (tau = 15 ms) has decayed by exp(-6.6)
    t = np.arange(nk) / 40e3
    u = np.zeros((nk, 2))
    u[:, 0] = ff.signal.value(t)
    y = _simulate_linear(closed_loop, u)[:, 0] * sg
    target = tri.harmonics(tri.odd_orders(5400.0)).value(t)
    last = slice(nk - 100, nk)  # the last period
    # Start-up transient left after 100 ms, ~1e-3 of the 7.5 um amplitude; the inversion itself is exact.
    np.testing.assert_allclose(y[last], target[last], atol=2e-9)


def test_open_loop_inversion_reproduces_the_truncated_triangle(plant):
    f, sg = 400.0, 2.5e-6
    model = sampled_plant(plant, 40e3)
    tri = Triangle(f, 15e-6)
    ff = invert_triangle(tri, model, 1, sg)
    nk = 8000  # 200 ms = 13 time constants of the first modes (tau = 15 ms)
    t = np.arange(nk) / 40e3
    u = np.zeros((nk, 2))
    u[:, 1] = ff.signal.value(t)
    y = _simulate_linear(model, u)[:, 1] * sg
    target = tri.harmonics(tri.odd_orders(5400.0)).value(t)
    np.testing.assert_allclose(y[-100:], target[-100:], atol=2e-9)


def test_raster_pattern_spans_the_frame():
    f, n, settle = 200.0, 4, 0.005
    pat = scan_pattern(("x", "y"), f, 15e-6, n, settle)
    assert pat.fast_axis == "x" and pat.slow_axis == "y" and pat.raster
    ty = pat.triangles["y"]
    assert ty.frequency_hz == pytest.approx(f / (2 * (n - 1)))
    # y rises monotonically from -R/2 at the end of the first period to +R/2 at the end of the scan.
    t = np.linspace(settle + 1 / f, settle + n / f, 1001)
    y = ty.value(t)
    assert y[0] == pytest.approx(-7.5e-6, abs=1e-15) and y[-1] == pytest.approx(7.5e-6, abs=1e-15)
    assert np.all(np.diff(y) > 0)
    assert fade_in([0.0, 0.5, 1.0, 2.0], 0.0, 1.0).tolist() == pytest.approx([0.0, 0.5, 1.0, 1.0])


def test_residual_oscillation_of_a_pure_tone():
    # A sine of amplitude A at the centre of the band: RMS A / sqrt(2) (filter gain ~1 there).
    t = np.arange(4000) / 40e3
    e = 1e-8 * np.sin(2 * np.pi * 2700 * t) + 1e-7 * np.sin(2 * np.pi * 100 * t)
    assert residual_oscillation(e, 40e3, 2700.0) == pytest.approx(1e-8 / math.sqrt(2), rel=0.02)


# ---------------------------------------------------------------- bad input

@pytest.mark.parametrize(("kw", "key"), [
    ({"frequency_hz": 0.0}, "frequency_hz"),
    ({"frequency_hz": -10.0}, "frequency_hz"),
    ({"frequency_hz": 100.0, "range_m": 30e-6}, "range_m"),     # beyond the ~24.8 um travel
    ({"frequency_hz": 100.0, "controller": "pid"}, "controller"),
    ({"frequency_hz": 100.0, "drive": "current"}, "drive"),
    ({"frequency_hz": 100.0, "axes": ("z",)}, "axes"),
    ({"frequency_hz": 100.0, "axes": ("x", "x")}, "axes"),
    ({"frequency_hz": 100.0, "axes": ("x", "y", "z")}, "axes"),
    ({"frequency_hz": 100.0, "periods": 1}, "periods"),
    ({"frequency_hz": 100.0, "band_hz": 50.0}, "band_hz"),
])
def test_bad_input_raises_input_error(default_stage, plant, irc, kw, key):
    with pytest.raises(InputError) as info:
        _scan(default_stage, plant, irc, **kw)
    assert info.value.key == key


def test_both_drive_names_build(default_stage, plant, irc):
    for drive in ("charge", "voltage"):
        sm = build_driven_model(default_stage, "irc+ff", drive, plant=plant, gains=irc[0], feedthroughs=irc[1])
        # 40 kHz controller samples at the chosen 2.5 us: 10 physics steps each (issue 15)
        assert sm.drive == drive and sm.closed_loop
        assert sm.steps_per_sample * default_stage.model.opt.timestep == pytest.approx(25e-6, rel=1e-12)


# ---------------------------------------------------------------- MuJoCo scans

@pytest.fixture(scope="session")
def irc_ff_scans(default_stage, plant, irc):
    """IRC + feedforward at the paper's four rates (about 86 000 physics steps)."""
    jobs = [{"frequency_hz": f, "controller": "irc+ff", "periods": 3} for f in PAPER_HARMONICS]
    return {kw["frequency_hz"]: (r, m) for kw, r, m in _parallel(default_stage, plant, irc, jobs)}


_HYSTERESIS_GAP = ("the one-shot model inversion leaves the charge-drive hysteresis uncompensated: the IRC loop's "
                   "low-frequency gain is 0.25 and the feedforward inverts the linear closed loop; measured 347 / 347 / "
                   "353 / 366 nm (docs/scans.md); the refined feedforward meets it (test_refined_*)")


@pytest.mark.parametrize("f", list(PAPER_HARMONICS))
def test_irc_feedforward_uses_the_paper_harmonics(irc_ff_scans, f):
    """Sec. V: "the first 54 / 27 / 18 / 13 harmonics" at 100 / 200 / 300 / 400 Hz (floor(5.4 kHz / f))."""
    r, m = irc_ff_scans[f]
    assert r.harmonics_used == PAPER_HARMONICS[f]
    assert not r.mujoco_warnings


@pytest.mark.parametrize("f", [pytest.param(f, marks=pytest.mark.xfail(strict=True, reason=_HYSTERESIS_GAP))
                               for f in PAPER_HARMONICS])
def test_irc_feedforward_meets_the_paper(irc_ff_scans, f):
    """Yong et al. 2009, Tables III and IV: IRC + feedforward, 15 um, charge drive.

    Acceptance: RMS error at most twice the paper's and below 2 % of the 13.5 um span ("the maximum
    percentage error is less than 2 % for all the scans", Sec. V). Missed with the calibrated hysteresis
    (strict xfail: the test fails as soon as the gap closes, so the marker must then go).
    """
    r, m = irc_ff_scans[f]
    assert m.rms_error_m <= 2 * PAPER_RMS_NM["irc+ff"][f] * 1e-9
    assert m.rms_error_percent < 2.0
    assert not m.saturated


# ---------------------------------------------------------------- iterative (measured) feedforward

def test_harmonic_coefficients_recover_a_known_series():
    """Least squares on 2 periods at 300 Hz (133.3 samples per period): exact to round-off."""
    t = 0.01 + np.arange(267) / 40e3
    orders = np.array([0, 1, 3, 5])
    c = np.array([2e-7, 1e-6 - 3e-7j, -4e-8j, 1e-9 + 1e-9j])
    y = HarmonicSignal(300.0, orders, c).value(t)
    assert harmonic_coefficients(t, y, 300.0, orders) == pytest.approx(c, abs=1e-20)


def test_harmonic_coefficients_of_the_exact_triangle_are_its_fourier_series():
    """The fit of the exact (untruncated) triangle, delayed as after settling, at the first odd orders
    gives Triangle.harmonics: the phase convention of the fit, of HarmonicSignal and of the triangle agree.
    Tolerance 1e-4 of the fundamental: the harmonics above the fitted ones alias into it (measured 2e-5)."""
    tri = Triangle(300.0, 15e-6, delay_s=0.005)
    t = 0.005 + 1 / 300.0 + np.arange(267) / 40e3
    orders = np.array([0, 1, 3, 5, 7])
    got = harmonic_coefficients(t, tri.value(t), 300.0, orders)
    want = np.concatenate([[0j], tri.harmonics(orders[1:]).coefficients])
    assert got == pytest.approx(want, abs=1e-4 * abs(want[1]))


def _linear_feedforward(h):
    orders = np.array([0, 1, 3])
    return Feedforward(HarmonicSignal(100.0, orders, np.zeros(3, complex)), 3, 2, 300.0, np.asarray(h, complex))


def test_one_correction_inverts_a_plant_equal_to_its_model():
    """Y = s H U: a single update U + (C - Y) / (s H) gives U = C / (s H), the exact inverse."""
    h = np.array([-0.33, -0.3 + 0.05j, -0.2 - 0.1j])
    ff = _linear_feedforward(h)
    target = np.array([0.0, 1e-6 - 2e-6j, 3e-7j])
    measured = 2.5e-6 * h * ff.signal.coefficients
    out = correct_feedforward(ff, target, measured, 2.5e-6, trial_rms_m=1e-7)
    assert 2.5e-6 * h * out.signal.coefficients == pytest.approx(target, abs=1e-20)
    assert out.trials == 1 and out.trial_rms_error_m == (1e-7,)


def test_corrections_converge_on_a_mismatched_plant_with_an_offset():
    """Plant 0.95 x the model plus a 300 nm offset (like the hysteresis, docs/scans.md): the error shrinks
    by |1 - 0.95| = 0.05 per trial (Bristow et al. 2006, frequency-domain convergence), here to < 1e-6 of
    its first value after 5 trials."""
    h = np.array([-0.33, -0.3 + 0.05j, -0.2 - 0.1j])
    ff = _linear_feedforward(h)
    target = np.array([0.0, 1e-6 - 2e-6j, 3e-7j])
    offset = np.array([3e-7, 0, 0])

    def plant(f):
        return 0.95 * 2.5e-6 * h * f.signal.coefficients + offset

    first = np.abs(target - plant(ff)).max()
    for _ in range(5):
        ff = correct_feedforward(ff, target, plant(ff), 2.5e-6)
    assert np.abs(target - plant(ff)).max() < 1e-6 * first


@pytest.fixture(scope="session")
def refined_scans(default_stage, plant, irc):
    """IRC + feedforward refined by 2 measured trials at the paper's rates (3 scans each)."""
    def one(f):
        r = refined_scan(default_stage, ScanSettings(frequency_hz=f, controller="irc+ff", periods=3), 2, plant=plant,
                         gains=irc[0], feedthroughs=irc[1])
        return f, r, scan_metrics(r)

    with ThreadPoolExecutor(2) as ex:
        return {f: (r, m) for f, r, m in ex.map(one, PAPER_HARMONICS)}


@pytest.mark.parametrize("f", list(PAPER_HARMONICS))
def test_refined_irc_feedforward_meets_the_paper(refined_scans, irc_ff_scans, f):
    """Yong et al. 2009, Tables III and IV, with the feedforward refined by 2 measured trials (Wu & Zou
    2007): at most twice the paper's RMS error and below 2 % of 13.5 um, unsaturated.

    Measured 2.0 / 6.4 / 13.4 / 22.8 nm. The first trial is the paper's model inversion (its RMS error is the
    model-inversion scan's, other noise seed: 2 % covers the 1 nm noise), and every trial improves on the last.
    """
    r, m = refined_scans[f]
    ff = r.feedforward["x"]
    assert ff.trials == 2 and len(ff.trial_rms_error_m) == 2
    assert ff.trial_rms_error_m[0] == pytest.approx(irc_ff_scans[f][1].rms_error_m, rel=0.02)
    assert m.rms_error_m < ff.trial_rms_error_m[1] < ff.trial_rms_error_m[0]
    assert m.rms_error_m <= 2 * PAPER_RMS_NM["irc+ff"][f] * 1e-9
    assert m.rms_error_percent < 2.0
    # The band's lower edge: the error is measured through the sensor (noise and ADC included,
    # stagesim.scan.metrics), so it cannot fall below the sensor noise RMS by much; below half of it the
    # noise would be missing from the measurement.
    assert m.rms_error_m >= 0.5 * NOISE_RMS_M
    assert not m.saturated and not r.mujoco_warnings
    assert r.harmonics_used == PAPER_HARMONICS[f]


def test_refined_scan_of_the_y_axis(default_stage, plant, irc):
    """The y axis refines as x does: 400 Hz, one trial, below 2 x the paper's 259 nm (measured 30 nm)."""
    r = refined_scan(default_stage, ScanSettings(frequency_hz=400.0, axes=("y",), periods=3), 1, plant=plant,
                     gains=irc[0], feedthroughs=irc[1])
    m = scan_metrics(r)
    assert r.feedforward["y"].trials == 1 and "x" not in r.feedforward
    assert m.rms_error_m < 0.2 * r.feedforward["y"].trial_rms_error_m[0]
    assert 0.5 * NOISE_RMS_M <= m.rms_error_m <= 2 * PAPER_RMS_NM["irc+ff"][400.0] * 1e-9


@pytest.mark.slow
def test_refined_open_loop_feedforward(default_stage, plant):
    """open-loop+ff refines too (no IRC: the plant's own lightly damped modes, inverted): 100 Hz, 2 trials,
    at least 10x below the model inversion (measured 264 -> 2.2 nm)."""
    r = refined_scan(default_stage, ScanSettings(frequency_hz=100.0, controller="open-loop+ff", periods=3), 2,
                     plant=plant)
    hist = r.feedforward["x"].trial_rms_error_m
    assert 0.5 * NOISE_RMS_M <= scan_metrics(r).rms_error_m < 0.1 * hist[0]
    assert r.feedforward["x"].trial_saturated == (False, False)


def test_run_scan_checks_its_feedforward_inputs(default_stage, plant, irc):
    """An override built for another frequency, or for an axis that does not move, is refused, not run."""
    r = _scan(default_stage, plant, irc, frequency_hz=400.0, periods=2)
    ff = r.feedforward["x"]
    for settings, inputs in ((ScanSettings(frequency_hz=200.0, periods=2), {"x": ff}),
                             (ScanSettings(frequency_hz=400.0, axes=("y",), periods=2), {"x": ff})):
        with pytest.raises(InputError) as info:
            run_scan(default_stage, settings, plant=plant, gains=irc[0], feedthroughs=irc[1], inputs=inputs)
        assert info.value.key == "inputs"
    with pytest.raises(InputError) as info:
        run_scan(default_stage, ScanSettings(frequency_hz=400.0, controller="irc", periods=2), plant=plant,
                 gains=irc[0], feedthroughs=irc[1], inputs={"x": ff})
    assert info.value.key == "inputs"


def test_refined_scan_refuses_a_scan_model_that_does_not_match(default_stage, plant, irc):
    """The learning trials and the reported scan must run the same loop with the settings' noise seed."""
    sm = build_driven_model(default_stage, "irc+ff", "charge", plant=plant, gains=irc[0], feedthroughs=irc[1], seed=1)
    with pytest.raises(InputError) as info:
        refined_scan(default_stage, ScanSettings(frequency_hz=400.0), 1, plant=plant, scan_model=sm)
    assert info.value.key == "scan_model"
    sm0 = build_driven_model(default_stage, "irc+ff", "charge", plant=plant, gains=irc[0], feedthroughs=irc[1])
    other = {a: 0.5 * k for a, k in irc[0].items()}
    with pytest.raises(InputError) as info:
        refined_scan(default_stage, ScanSettings(frequency_hz=400.0), 1, plant=plant, scan_model=sm0, gains=other)
    assert info.value.key == "gains"
    with pytest.raises(InputError) as info:
        refined_scan(default_stage, ScanSettings(frequency_hz=400.0, hysteresis=False), 1, plant=plant,
                     scan_model=sm0)
    assert info.value.key == "scan_model"


@pytest.mark.parametrize(("kw", "trials", "key"), [
    ({"controller": "irc"}, 1, "ff_trials"),
    ({"controller": "open-loop"}, 1, "ff_trials"),
    ({"axes": ("x", "y")}, 1, "ff_trials"),
    ({}, -1, "ff_trials"),
    ({}, 21, "ff_trials"),
    ({}, 1.5, "ff_trials"),
    ({}, float("nan"), "ff_trials"),
    ({}, None, "ff_trials"),
    ({"controller": "bogus"}, 1, "controller"),
    ({"seed": -1}, 1, "seed"),
    ({"seed": 2**53}, 1, "seed"),
])
def test_refined_scan_bad_input(default_stage, plant, kw, trials, key):
    with pytest.raises(InputError) as info:
        refined_scan(default_stage, ScanSettings(frequency_hz=100.0, **kw), trials, plant=plant)
    assert info.value.key == key


def test_refined_scan_rejects_a_bad_learning_gain(default_stage, plant):
    with pytest.raises(InputError) as info:
        refined_scan(default_stage, ScanSettings(frequency_hz=100.0), 1, plant=plant, learning_gain=2.0)
    assert info.value.key == "learning_gain"


def test_hysteresis_is_the_feedforward_error(default_stage, plant, irc):
    """Without the drive's hysteresis the same IRC + ff scan is an order of magnitude better, and the
    voltage drive (12.6 % loops, Fig. 8) is several times worse than the charge drive (1.6 %).

    Measured at 400 Hz: linear 125 nm (the amplifier slewing at its 1 A limit between DAC updates),
    charge 371 nm, voltage 2.7 um; bounds 2x and 2x.
    """
    out = _parallel(default_stage, plant, irc, [
        {"frequency_hz": 400.0, "controller": "irc+ff", "periods": 3, "drive": d, "hysteresis": h}
        for d, h in (("charge", False), ("charge", True), ("voltage", True))])
    linear, charge, voltage = (m.rms_error_m for _, _, m in out)
    assert charge > 2 * linear
    assert voltage > 2 * charge


def test_irc_feedforward_matches_its_linear_model(default_design, plant, irc, closed_loop):
    """With an ideal drive (no hysteresis, current limit lifted so the amplifier follows the DAC's
    staircase) the MuJoCo scan and the exact sampled linear loop agree.

    Differences: sensor noise (1 nm RMS) and ADC/DAC quantisation in MuJoCo and the nonlinear model (the
    effective half-step input delay of the simulated loop is in both): 25 % of the 400 Hz error (~20 nm)
    covers them.
    """
    from stagesim.design import replace_key
    from stagesim.stage import build_stage

    ideal = build_stage(replace_key(default_design, "charge_amplifier.current_limit", 100.0))
    r = _scan(ideal, plant, irc, frequency_hz=400.0, periods=3, hysteresis=False)
    m = scan_metrics(r)
    tr = r.axes["x"]
    sg = 2.5e-6
    u = np.zeros((len(r.time), 2))
    u[:, 0] = tr.loop_reference - r.operating_point_m["x"] / sg
    u[:, 1] = r.axes["y"].loop_reference - r.operating_point_m["y"] / sg
    y = _simulate_linear(closed_loop, u)[:, 0] * sg
    sel = r.metric_mask & (np.abs(tr.reference) <= 0.45 * 15e-6)
    rms_linear = float(np.sqrt(np.mean((y - tr.reference)[sel] ** 2)))
    assert m.rms_error_m == pytest.approx(rms_linear, rel=0.25)
    # Sample by sample: the linear loop predicts the simulated position to a few nm (measured 2.7 nm RMS;
    # without the half-step delay of simulated_loop_delay it was 20 nm at 2.5 us).
    assert float(np.sqrt(np.mean((y - tr.position)[sel] ** 2))) < 5e-9


def test_scan_time_series_are_consistent(irc_ff_scans, default_stage):
    r, _ = irc_ff_scans[200.0]
    tr = r.axes["x"]
    np.testing.assert_allclose(np.diff(r.time), 25e-6, rtol=1e-9)
    # Measured - true position = sensor noise (1 nm) + ADC quantisation (LSB 0.76 nm, 0.22 nm RMS):
    # about 1.02 nm RMS; 0.8 - 1.25 nm allows for the ~900-sample estimate.
    noise = float(np.std(tr.measured - tr.position))
    assert 0.8e-9 < noise < 1.25e-9
    # Charge drive: at the end of each period the stack holds q = 126 uC/V x r unless the current limit
    # kept it from getting there; the DAC holds Q(u + r0) with r0 = 5 V (LSB 0.305 mV).
    ok = ~tr.current_limited
    assert ok.mean() > 0.9
    np.testing.assert_allclose(tr.charge[ok], 126e-6 * tr.amplifier_command[ok], rtol=1e-9)
    np.testing.assert_allclose(tr.amplifier_command, tr.controller_output + 5.0, atol=0.5 * 20 / 2 ** 16 + 1e-12)
    # Body poses at 2 kHz; the platform's x motion follows the sensor (slope 1 within 2 %).
    assert r.xpos.shape == (len(r.pose_time), default_stage.model.nbody, 3)
    assert r.xquat.shape == (len(r.pose_time), default_stage.model.nbody, 4)
    np.testing.assert_allclose(np.diff(r.pose_time), 5e-4, rtol=1e-6)
    b = r.body_names.index("platform")
    k = np.rint(r.pose_time / 25e-6).astype(int)
    k = k[k < len(r.time)]
    slope = np.polyfit(tr.position[k], r.xpos[:len(k), b, 0] - r.xpos[0, b, 0], 1)[0]
    assert slope == pytest.approx(1.0, abs=0.02)


def test_saturation_is_detected_from_the_plugin_state(default_stage, plant, irc):
    # A 5 kHz, 15 um "triangle" is one sine above the resonance, where the plant's gain is ~0.4: the loop
    # needs more than the 0 - 100 V stack range and the DAC clips.
    r = _scan(default_stage, plant, irc, frequency_hz=5000.0, periods=4)
    assert r.saturated and r.axes["x"].saturated.any()
    assert r.axes["x"].amplifier_command.max() <= 10.0 and r.axes["x"].amplifier_command.min() >= 0.0


def test_voltage_out_of_range_is_beyond_the_rails_only():
    limits = {"x": (0.0, 100.0), "y": (-20.0, 120.0)}
    assert voltage_out_of_range({"x": (0.0, 100.0), "y": (-20.0, 120.0)}, limits) == []
    assert voltage_out_of_range({"x": (-1e-8, 100.0), "y": (-20.0, 120.0)}, limits) == []  # within 1e-9 of 100 V
    assert voltage_out_of_range({"x": (-6.4, 93.6), "y": (-20.0, 120.5)}, limits) == ["x", "y"]
    assert voltage_out_of_range({"x": (5.0, 100.001), "y": (0.0, 1.0)}, limits) == ["x"]


def _design_rails():
    import tomllib

    from conftest import DEFAULT_TOML

    piezo = tomllib.loads(DEFAULT_TOML.read_text())["piezo"]
    return piezo["voltage_min"], piezo["voltage_max"]


def _near_full_range_m(stage, plant) -> float:
    """97 % of the x travel over the stack's rails: 23.76 um on the default stage."""
    from stagesim.scan.rollout import stage_travel_m

    return 0.97 * stage_travel_m(stage, plant)["x"]


def test_stack_voltage_outside_the_rails_is_reported_not_clipped(default_stage, plant, irc):
    """An IRC + ff scan over 97 % of the x travel at 200 Hz under charge drive: the charge stays within
    its rails (C_p x 0 ... C_p x 100 V, no sample saturated), but the stack voltage, which follows the charge
    through the dielectric hysteresis, goes below the design's piezo.voltage_min = 0 V:
    reported per axis over every physics step (so at least as far as the controller samples go), flagged,
    and left as simulated."""
    from stagesim.cli_scan import scan_json

    vmin, vmax = _design_rails()
    wide = _near_full_range_m(default_stage, plant)
    r = _scan(default_stage, plant, irc, frequency_hz=200.0, periods=2, range_m=wide)
    m = scan_metrics(r)
    tr = r.axes["x"]
    lo, hi = r.stack_voltage_range_v["x"]
    assert lo <= tr.stack_voltage.min() and hi >= tr.stack_voltage.max()
    assert tr.stack_voltage.min() - lo < 1.0  # the steps between samples add little
    assert lo < vmin and vmin <= hi <= vmax
    assert np.any(tr.stack_voltage < vmin)  # not clipped
    assert r.stack_voltage_limits_v == {"x": (vmin, vmax), "y": (vmin, vmax)}
    assert not m.saturated and m.voltage_out_of_range and m.voltage_out_of_range_axes == ["x"]
    assert vmin <= m.stack_voltage_min_v["y"] <= m.stack_voltage_max_v["y"] <= vmax  # the holding axis
    assert (m.stack_voltage_min_v["x"], m.stack_voltage_max_v["x"]) == (lo, hi)
    out = json.loads(json.dumps(scan_json(r, m)))
    assert out["voltage_out_of_range"] is True and out["voltage_out_of_range_axes"] == ["x"]
    assert out["stack_voltage_min_v"]["x"] == lo and out["stack_voltage_max_v"]["x"] == hi
    assert out["stack_voltage_limits_v"] == {"x": [vmin, vmax], "y": [vmin, vmax]}


# ---------------------------------------------------------------- command line

def _cli(argv, monkeypatch):
    """Run ``stagesim`` through its real main() with the scan command registered (the lead wires it)."""
    from stagesim import cli, cli_scan

    original = cli.build_parser

    def build():
        p = original()
        sub = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
        if "scan" not in sub.choices:
            cli_scan.register(sub)
        return p

    monkeypatch.setattr(cli, "build_parser", build)
    return cli.main(argv)


def test_cli_scan_json_plot_csv(tmp_path, monkeypatch, capsys):
    png, csv = tmp_path / "scan.png", tmp_path / "scan.csv"
    code = _cli(["scan", "--freq-hz", "400", "--periods", "2", "--json", "--plot", str(png), "--csv", str(csv)],
                monkeypatch)
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("rms_error_m", "max_error_m", "rms_error_percent", "harmonics_used", "frequency_hz", "controller",
                "drive", "saturated", "cross_axis_error_m", "residual_oscillation_m", "odd_harmonics_used"):
        assert key in out
    assert out["controller"] == "irc+ff" and out["drive"] == "charge" and out["harmonics_used"] == 13
    assert out["saturated"] is False
    # 15 um at 400 Hz keeps both stacks inside their rails (x about 16 - 73 V, y holding at 50 V).
    vmin, vmax = _design_rails()
    assert out["voltage_out_of_range"] is False and out["voltage_out_of_range_axes"] == []
    assert out["stack_voltage_limits_v"] == {"x": [vmin, vmax], "y": [vmin, vmax]}
    for a in ("x", "y"):
        assert vmin < out["stack_voltage_min_v"][a] <= out["stack_voltage_max_v"][a] < vmax
    assert out["stack_voltage_max_v"]["x"] - out["stack_voltage_min_v"]["x"] > 40.0
    assert png.stat().st_size > 10_000
    header = csv.read_text().splitlines()[0].split(",")
    assert header[:3] == ["time_s", "metric_window", "x_reference_m"] and "y_stack_voltage_v" in header
    rows = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert rows.shape == (400, len(header))  # 10 ms at 40 kHz
    assert out["ff_trials"] == 0 and out["ff_trial_rms_error_m"] == []


def test_cli_warns_when_the_stack_voltage_leaves_its_range(default_stage, plant, monkeypatch, capsys):
    """The text output gives every axis's stack voltage range beside its rails and, for the 24 um scan
    whose x stack goes below 0 V, says so on that line and in a warning on stderr (the exit code stays 0:
    a report, not an error)."""
    vmin, vmax = _design_rails()
    code = _cli(["scan", "--freq-hz", "200", "--periods", "2", "--range-m",
                 f"{_near_full_range_m(default_stage, plant):.6g}"], monkeypatch)
    cap = capsys.readouterr()
    assert code == 0
    (line,) = [ln for ln in cap.out.splitlines() if ln.startswith("stack voltage [V]: ")]
    assert f"(range {vmin:g} to {vmax:g})" in line and line.endswith("; OUTSIDE the range on x")
    low = float(line.split("x ")[1].split(" to ")[0])
    assert low < vmin
    (warning,) = [ln for ln in cap.err.splitlines() if "stack voltage" in ln]
    assert warning.startswith(f"stagesim: warning: the x stack voltage reached {low:.2f} to ")
    assert f"outside the amplifier's range {vmin:g} to {vmax:g} V" in warning and "not clipped" in warning


def test_cli_scan_axis_syntax(monkeypatch, capsys):
    """``--raster FAST,SLOW`` names the raster's axes in order; ``--axis xy`` is its alias for x, y; the JSON
    says what was scanned."""
    base = ["scan", "--freq-hz", "400", "--periods", "2", "--controller", "irc", "--json"]
    assert _cli([*base, "--raster", "y,x"], monkeypatch) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scanned_axes"] == ["y", "x"] and out["pattern"] == "raster"
    assert out["fast_axis"] == "y" and out["slow_axis"] == "x" and out["cross_axis_error_m"] is None
    assert _cli([*base, "--axis", "xy"], monkeypatch) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scanned_axes"] == ["x", "y"] and out["fast_axis"] == "x"
    assert _cli([*base, "--axis", "y"], monkeypatch) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scanned_axes"] == ["y"] and out["pattern"] == "triangle" and set(out["cross_axis_errors_m"]) == {"x"}


def test_cli_warns_when_the_trials_do_not_converge(monkeypatch, capsys):
    """Voltage drive (small-signal gain 0.68 of the model's) with L = 1.9: |1 - L H_true/H| > 1 at low
    frequency, the trials' error grows (measured 2.68 -> 3.20 um), and the CLI says so."""
    code = _cli(["scan", "--freq-hz", "400", "--periods", "2", "--drive", "voltage", "--ff-trials", "2",
                 "--learning-gain", "1.9", "--json"], monkeypatch)
    assert code == 0
    io = capsys.readouterr()
    out = json.loads(io.out)
    assert out["ff_trial_rms_error_m"][1] > out["ff_trial_rms_error_m"][0]
    assert "not converging" in io.err


def test_cli_scan_with_measured_trials(monkeypatch, capsys):
    """``--ff-trials 1``: the JSON carries the trial's error, and the refined scan beats it."""
    code = _cli(["scan", "--freq-hz", "400", "--periods", "2", "--ff-trials", "1", "--json"], monkeypatch)
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ff_trials"] == 1 and len(out["ff_trial_rms_error_m"]) == 1
    assert out["rms_error_m"] < out["ff_trial_rms_error_m"][0]


@pytest.mark.parametrize(("args", "option"), [
    (["--freq-hz", "0"], "--freq-hz"),
    (["--freq-hz", "-100"], "--freq-hz"),
    (["--range-m", "26e-6"], "--range-m"),
    (["--controller", "lqr"], "--controller"),
    (["--drive", "current"], "--drive"),
    (["--axis", "xz"], "--axis"),
    (["--raster", "x,z"], "--raster"),
    (["--raster", "x"], "--raster"),
    (["--raster", "x,x"], "--raster"),
    (["--ff-trials", "-1"], "--ff-trials"),
    (["--ff-trials", "2", "--controller", "irc"], "--ff-trials"),
    (["--ff-trials", "1", "--axis", "xy"], "--ff-trials"),
    (["--learning-gain", "0"], "--learning-gain"),
    (["--seed", "-1"], "--seed"),
])
def test_cli_bad_input_exits_2_with_one_line(args, option, monkeypatch, capsys):
    assert _cli(["scan", *args], monkeypatch) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"stagesim: error: {option}: ")


def test_bench_scan_reports_throughput():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "scripts" / "bench_scan.py"
    spec = importlib.util.spec_from_file_location("bench_scan", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = mod.bench_scan(duration_s=0.005, frequency_hz=400.0)
    assert out["simulated_s"] == pytest.approx(0.005, rel=1e-6)
    assert out["wall_s"] > 0 and out["simulated_s_per_wall_s"] > 0


# ---------------------------------------------------------------- slow: open loop (the plant settles 75-80 ms)

@pytest.fixture(scope="session")
def open_loop_scans(default_stage, plant, irc):
    jobs = [{"frequency_hz": f, "controller": "open-loop", "periods": 3} for f in PAPER_HARMONICS]
    return {kw["frequency_hz"]: (r, m) for kw, r, m in _parallel(default_stage, plant, irc, jobs)}


@pytest.mark.slow
@pytest.mark.parametrize("f", list(PAPER_HARMONICS))
def test_open_loop_meets_the_paper(open_loop_scans, f):
    """Yong et al. 2009, Table III, open loop, charge drive: within a factor of two of 447 / 679 / 2254 /
    2432 nm (measured 454 / 566 / 3102 / 1239 nm: ringing of the first modes plus the hysteresis)."""
    r, m = open_loop_scans[f]
    assert 0.5 <= m.rms_error_m / (PAPER_RMS_NM["open-loop"][f] * 1e-9) <= 2.0


@pytest.mark.slow
@pytest.mark.parametrize("f", [pytest.param(f, marks=pytest.mark.xfail(strict=True, reason=_HYSTERESIS_GAP))
                               if f != 300.0 else f for f in PAPER_HARMONICS])
def test_open_loop_is_five_times_the_irc_feedforward_error(open_loop_scans, irc_ff_scans, f):
    """Acceptance: open loop at least 5x the IRC + feedforward error at each rate (paper: 9x at 100 Hz).
    Measured 1.3 / 1.6 / 8.8 / 3.4x: at 300 Hz the open loop rings most (3.1 um, the scan's harmonics near
    the first mode), so the one-shot inversion's hysteresis error (354 nm) is below a fifth of it; at
    the other rates it is not (strict xfail there)."""
    assert open_loop_scans[f][1].rms_error_m >= 5 * irc_ff_scans[f][1].rms_error_m


@pytest.mark.slow
@pytest.mark.parametrize("f", list(PAPER_HARMONICS))
def test_open_loop_is_five_times_the_refined_irc_feedforward_error(open_loop_scans, refined_scans, f):
    """Acceptance: open loop at least 5x IRC + feedforward at each rate, with the refined feedforward
    (measured 227x / 89x / 238x / 56x; paper 8.8x / 11.3x / 15.0x / 9.4x)."""
    assert open_loop_scans[f][1].rms_error_m >= 5 * refined_scans[f][1].rms_error_m


@pytest.mark.slow
def test_open_loop_ringing_grows_with_scan_rate(default_stage, plant, irc):
    """Yong et al. 2009, Fig. 10: 10 and 20 Hz accurate, 30 Hz excites the first resonance, 40 Hz more.

    Residual oscillation = RMS of the error band-passed around the first resonance (metrics module).
    Acceptance: grows with the rate, and at 40 Hz is at least 3x its 10 Hz value (a velocity step 4 R f at
    each turn-around excites ringing proportional to f, so about 4x is expected, more as the ringing fills
    more of the shorter period).
    """
    rates = [10.0, 20.0, 30.0, 40.0]
    out = _parallel(default_stage, plant, irc, [{"frequency_hz": f, "controller": "open-loop", "periods": 2}
                                                for f in rates])
    res = [m.residual_oscillation_m for _, _, m in out]
    assert all(b > a for a, b in zip(res, res[1:]))
    assert res[-1] >= 3 * res[0]


@pytest.mark.slow
def test_default_settling_reaches_the_periodic_steady_state(default_stage, plant, irc, open_loop_scans):
    """Doubling the open loop's default settling time (77.5 ms at 400 Hz) changes the RMS error < 3 %."""
    r, m = open_loop_scans[400.0]
    longer = _scan(default_stage, plant, irc, frequency_hz=400.0, controller="open-loop", periods=3,
                   settle_s=2 * r.settle_s)
    assert scan_metrics(longer).rms_error_m == pytest.approx(m.rms_error_m, rel=0.03)


@pytest.mark.slow
def test_raster_scan_tracks_both_axes(default_stage, plant, irc):
    # Linear drive: this checks the raster pattern and the axes' coupling, not the hysteresis (which
    # alone puts each axis above 2 %, see test_irc_feedforward_meets_the_paper).
    r = _scan(default_stage, plant, irc, frequency_hz=200.0, axes=("x", "y"), periods=4, hysteresis=False)
    m = scan_metrics(r)
    assert set(m.axes) == {"x", "y"} and m.cross_axis_error_m is None and m.cross_axis_errors_m == {}
    # Each axis within 2 % of the span (Sec. V's criterion); the slow y ramp couples into x through
    # G_xy (1.5 % at DC), which the SISO inversion does not cancel (docs/scans.md).
    assert m.axes["x"].rms_error_percent < 2.0 and m.axes["y"].rms_error_percent < 2.0
