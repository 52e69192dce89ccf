"""Frequency sweeps of the default stage: the plant r -> y, the model method, the noise experiment, CSV files.

Targets are the paper's (Yong et al. 2009, Sec. III-IV, Fig. 7, Eq. (2); ../shared/reference/targets.md).
"""

import json

import numpy as np
import pytest

from stagesim.cli import main
from stagesim.exceptions import InputError
from stagesim.experiment import NoiseExperiment, band_limited_noise, quantise
from stagesim.drive.assembly import drive_excitation
from stagesim.frf import FrequencyResponse, channel_names, read_csv, summarize, write_csv
from stagesim.identify import fit_second_order
from stagesim.sweep import (RESOLUTION_BINS_MIN, band_coupling_db, bins_per_half_power, low_frequency_coupling_db,
                            model_sweep, noise_sweep, stage_plant)

from conftest import DEFAULT_TOML, DEFAULT_XML


@pytest.fixture(scope="module")
def plant(default_stage):
    return stage_plant(default_stage)


@pytest.fixture(scope="module")
def model_result(plant):
    return model_sweep(plant, 10.0, 10e3, 1000)


@pytest.fixture(scope="module")
def mixed_model_result(mixed_stage):
    # The first layout (models/yong2009_mixed.toml): its cross channels wind through many turns of phase.
    return model_sweep(stage_plant(mixed_stage), 10.0, 10e3, 1000)


@pytest.fixture(scope="module")
def noise_result(default_stage):
    # The CLI defaults: 2.5 Hz resolution, 4 Welch averages, 1.02 s simulated per input.
    return noise_sweep(default_stage, NoiseExperiment())


# ----------------------------------------------------------------------------------------------- plant

def test_plant_dc_gain_is_about_0_db(plant):
    # Fig. 7 / targets.md: plant DC gain 0 dB; acceptance +-1 dB. 25 um per 10 V at 2.5 um/V is 1 V/V.
    dc = 20 * np.log10(np.abs(np.diag(plant.dc_gain())))
    assert np.all(np.abs(dc) < 1.0)


def test_plant_poles_are_the_structural_modes(plant, default_modes):
    # The plant's poles are the damped modes of the same reduced matrices: |lambda| = omega_n exactly
    # (stiffness-proportional damping keeps the undamped mode shapes), to eigen-solver round-off.
    lam = plant.poles
    wn = np.sort(np.abs(lam[lam.imag > 0]))[:10] / (2 * np.pi)
    ref = np.array([m.frequency_hz for m in default_modes.modes[:10]])
    np.testing.assert_allclose(wn, ref, rtol=1e-8)


def test_first_mode_damping_matches_eq2(plant):
    # Eq. (2): zeta = 137.6 / (2 sqrt(2.958e8)) = 0.0040003. The default damping is calibrated at the
    # paper's omega_n (2737.3 Hz); stiffness-proportional, zeta = beta omega / 2 scales with frequency:
    # our first modes (2675.8 / 2676.3 Hz) have 0.0040003 x f / 2737.3 (measured to 1e-5: the poles
    # of the damped system against the undamped law), which is within 3 % of Eq. (2)'s (issue 14 allows
    # a factor 1.5 for the identified zeta; measured -2.2 %).
    lam = plant.poles
    first = lam[lam.imag > 0][:2]
    zeta = -first.real / np.abs(first)
    law = 0.0040003 * (np.abs(first) / (2 * np.pi)) / 2737.28
    np.testing.assert_allclose(zeta, law, rtol=1e-4)
    assert zeta == pytest.approx(0.0040003, rel=0.03)


def test_modal_frf_equals_direct_solution(plant):
    # Eigenbasis evaluation vs (sI - A)^-1 B at each frequency: same system, round-off of a 88-state
    # eigen-decomposition of a lightly damped model (~1e-9 observed).
    f = np.geomspace(10, 10e3, 37)
    np.testing.assert_allclose(plant.frequency_response(f), plant.frequency_response_direct(f), rtol=1e-6)


def test_python_control_state_space_gives_the_same_frf(plant):
    import control

    f = np.array([50.0, 1000.0, 2700.0, 6000.0])
    sys = plant.state_space()
    ours = plant.frequency_response(f)
    assert sys.input_labels == ["r_x", "r_y"] and sys.output_labels == ["y_x", "y_y"]
    for o in range(2):
        for i in range(2):
            theirs = np.array([control.evalfr(sys[o, i], 2j * np.pi * fk) for fk in f])
            np.testing.assert_allclose(ours[:, o, i], theirs, rtol=1e-6)


def test_plant_from_mjcf_equals_plant_from_toml(default_stage, plant):
    # The committed MJCF keeps ~6 significant digits (see test_model); gains come from its custom data.
    from stagesim.stage import load_stage

    xml_plant = stage_plant(load_stage(DEFAULT_XML))
    assert xml_plant.gains.source == "mjcf custom data"
    np.testing.assert_allclose(xml_plant.dc_gain(), plant.dc_gain(), rtol=1e-4, atol=1e-6)


# ------------------------------------------------------------------------------------- model method

def test_model_sweep_meets_the_paper(model_result):
    s = model_result.summary
    # 2.73 kHz (Sec. IV): the x platform mode is fitted (scripts/derive_yong2009.py), the y resonance is a
    # consequence: +-3 % (issue 14's acceptance; measured 2681.6 Hz).
    assert s.axes["y"].resonance_hz == pytest.approx(2730.0, rel=0.03)
    for axis in "xy":
        # Dynamic range 39 dB (Sec. IV); acceptance 35-45 dB.
        assert 35.0 <= s.axes[axis].peak_db <= 45.0
        assert abs(s.axes[axis].dc_gain_db) <= 1.0
    # Fig. 7: G_xy -40 dB at low frequency, a consequence of the geometry (G_yx -35 dB is calibrated by the
    # y sensor's angle, scripts/derive_yong2009.py): within 5 dB (measured -36.4 dB). Channel "x:y" is G_xy.
    assert s.cross_coupling_db["x:y"] == pytest.approx(-40.0, abs=5.0)


def test_model_sweep_keeps_its_numbers(mixed_stage):
    # Regression reference on the first layout (models/yong2009_mixed.toml, the default stage before issue
    # 14; the numbers before the N-axis rewrite, identical to the last digit printed): refined resonances
    # 2735.3 / 2681.6 Hz, exact DC coupling -35.0 / -36.4 dB.
    s = model_sweep(stage_plant(mixed_stage), 10.0, 10e3, 1000).summary
    assert s.axes["x"].resonance_hz == pytest.approx(2735.3373987692826, rel=1e-9)
    assert s.axes["y"].resonance_hz == pytest.approx(2681.555688321834, rel=1e-9)
    assert s.cross_coupling_db["y:x"] == pytest.approx(-34.99982003501709, abs=1e-6)
    assert s.cross_coupling_db["x:y"] == pytest.approx(-36.41352792478316, abs=1e-6)


def test_resonance_is_refined_to_the_continuous_peak(plant, model_result):
    # The refined resonance must be a maximum of |G_xx| to far better than the 0.7 % grid spacing.
    fr = model_result.summary.axes["x"].resonance_hz
    g = np.abs(plant.frequency_response(fr * np.array([1 - 1e-4, 1.0, 1 + 1e-4]))[:, 0, 0])
    assert g[1] >= g[0] and g[1] >= g[2]


def test_coupling_comes_from_the_sensor_misalignment(default_design):
    # Without the calibrated y-sensor angle the measured G_yx falls to the mechanism's own coupling,
    # well below -35 dB: the coupling is from an explicit, physical design parameter.
    from stagesim.design import replace_key
    from stagesim.stage import build_stage

    aligned = replace_key(default_design, "use.y_.parameters.sensor_misalignment", 0.0)
    got = low_frequency_coupling_db(stage_plant(build_stage(aligned)))
    assert got["y:x"] < -40.0


def test_band_coupling_reads_the_largest_ratio_of_the_band(plant, model_result):
    # Issue 14's decoupling criterion: the largest |G_oi / G_ii| from 10 Hz to 1.2 f_1. Over 10-20 Hz the
    # stage is quasi-static ((f / f_1)^2 < 1e-4), so the band's largest ratio is the DC one within 0.01 dB;
    # over 10 Hz - 1.2 f_1 it is at least the DC one and at least the model sweep's largest in-band value
    # (a coarser grid of the same response), and it lies inside the band.
    dc = low_frequency_coupling_db(plant)
    quasi_static = band_coupling_db(plant, 20.0)
    f1 = min(a.resonance_hz for a in model_result.summary.axes.values())
    band = band_coupling_db(plant, 1.2 * f1)
    g = model_result.frf
    for channel, (o, i) in (("y:x", (1, 0)), ("x:y", (0, 1))):
        assert quasi_static[channel][0] == pytest.approx(dc[channel], abs=0.01)
        assert band[channel][0] >= dc[channel] - 0.01
        inside = g.frequency_hz <= 1.2 * f1
        coarse = 20 * np.log10(np.abs(g.response[inside, o, i] / g.response[inside, i, i]))
        assert band[channel][0] >= coarse.max() - 0.05  # the grids differ; the ratio is smooth at 0.2 %
        assert 10.0 <= band[channel][1] <= 1.2 * f1
    with pytest.raises(InputError, match="fmin_hz"):
        band_coupling_db(plant, 5.0)


def test_summary_needs_four_channels(model_result):
    frf = model_result.frf
    partial = frf.response.copy()
    partial[:, 1, 0] = np.nan
    with pytest.raises(InputError, match="missing y:x"):
        summarize(FrequencyResponse(frf.frequency_hz, partial, axes=frf.axes))


def test_channel_names_work_for_any_axis_names():
    # Output first, then the input, separated by ':', input by input; names of any length.
    assert channel_names(("x", "y")) == ["x:x", "y:x", "x:y", "y:y"]
    frf = FrequencyResponse(np.array([1.0, 2.0]), np.ones((2, 3, 3)), axes=("theta", "u1", "u2"))
    assert frf.channel_index("u2:theta") == (2, 0) and len(frf.available()) == 9
    with pytest.raises(InputError, match="unknown channel 'xx'"):
        frf.channel("xx")
    with pytest.raises(InputError, match="needs one name per axis"):
        FrequencyResponse(np.array([1.0, 2.0]), np.ones((2, 2, 2)))


# ------------------------------------------------------------------------------------- noise method

@pytest.mark.slow
def test_noise_method_matches_model_method(noise_result, plant, model_result):
    frf = noise_result.frf
    assert noise_result.warnings == {}
    for axis, i in (("x", 0), ("y", 1)):
        fr_model = model_result.summary.axes[axis].resonance_hz
        # Acceptance: resonance within 1 % (bins are 2.5 Hz = 0.09 % apart).
        assert noise_result.summary.axes[axis].resonance_hz == pytest.approx(fr_model, rel=0.01)
        band = (frf.frequency_hz >= 10.0) & (frf.frequency_hz <= 0.8 * fr_model)
        model = plant.frequency_response(frf.frequency_hz[band])[:, i, i]
        err_db = 20 * np.log10(np.abs(frf.response[band, i, i]) / np.abs(model))
        # Acceptance: within 1 dB and coherence > 0.9 from 10 Hz to 0.8 x the first resonance.
        assert np.max(np.abs(err_db)) < 1.0
        assert np.min(frf.coherence[band, i, i]) > 0.9


@pytest.mark.slow
def test_noise_frf_is_a_second_order_mode_to_issue_14s_fit_error(noise_result):
    """Issue 14's identification acceptance: the second-order fit (Eq. (2) form, Step 1 of the paper's IRC
    design) of each direct channel of the default noise FRF has a relative RMS error below 0.1.

    The floor is the model itself: the same fit of the exact model FRF on these bins leaves 0.069, almost
    all of it between 5.4 and 8 kHz (higher modes a second-order model cannot hold). At the default
    resolution the estimate adds little (measured 0.085 / 0.092); at 5 Hz bins the leakage bias at the
    21 Hz-wide peak gave 0.106 / 0.128, so this test fails if the default resolution loses its bins.
    """
    frf = noise_result.frf
    assert noise_result.bins_per_half_power >= RESOLUTION_BINS_MIN
    for axis in frf.axes:
        fit = fit_second_order(frf.frequency_hz, frf.channel(f"{axis}:{axis}"))
        assert fit.fit_error < 0.1, axis
        # Paper's zeta 0.004 within a factor 1.5 (issue 14); the calibration of Eq. (2) sets the model's.
        assert 0.004 / 1.5 < fit.damping_ratio < 0.004 * 1.5


def test_bins_per_half_power_is_the_first_modes_bandwidth_over_the_resolution(plant, default_modes):
    # B_r = 2 zeta_1 f_1 of the lowest oscillatory pole (half-power width of a lightly damped mode).
    lam = plant.poles
    first = lam[lam.imag > 0][np.argmin(np.abs(lam[lam.imag > 0]))]
    zeta, f1 = -first.real / abs(first), abs(first) / (2 * np.pi)
    assert f1 == pytest.approx(default_modes.modes[0].frequency_hz, rel=1e-9)
    assert bins_per_half_power(plant, 2.5) == pytest.approx(2 * zeta * f1 / 2.5, rel=1e-12)
    assert bins_per_half_power(plant, 5.0) == pytest.approx(0.5 * bins_per_half_power(plant, 2.5), rel=1e-12)


def test_cli_noise_sweep_warns_of_a_coarse_resolution(capsys):
    # 100 Hz bins put 0.2 bins across the reference stage's ~22 Hz half-power bandwidth.
    code = main(["sweep", str(DEFAULT_TOML), "--method", "noise", "--resolution-hz", "100", "--averages", "1",
                 "--json"])
    out, err = capsys.readouterr()
    assert code == 0
    assert "bins across the first mode's half-power bandwidth" in err
    assert json.loads(out)["bins_per_half_power_bandwidth"] < 1.0


def test_noise_experiment_is_deterministic(default_stage):
    # Seeded: two short runs give identical FRFs bit for bit; another seed does not.
    cfg = NoiseExperiment(resolution_hz=100.0, averages=1, warmup_s=0.002)
    a = noise_sweep(default_stage, cfg)
    b = noise_sweep(default_stage, cfg)
    np.testing.assert_array_equal(a.frf.response, b.frf.response)
    c = noise_sweep(default_stage, NoiseExperiment(resolution_hz=100.0, averages=1, warmup_s=0.002, seed=1))
    assert not np.array_equal(a.frf.response, c.frf.response)


def test_excitation_is_band_limited_and_scaled():
    rng = np.random.default_rng(3)
    x = band_limited_noise(100_000, 1e-6, (10.0, 10e3), 0.3, rng)
    assert np.max(np.abs(x)) == pytest.approx(0.3, rel=1e-12)
    spec = np.abs(np.fft.rfft(x))
    f = np.fft.rfftfreq(len(x), 1e-6)
    assert np.max(spec[f > 10e3]) < 1e-9 * np.max(spec)


def test_quantiser_is_16_bit_mid_tread():
    lsb = 20.0 / 2**16
    assert quantise(np.array([0.4 * lsb, 0.6 * lsb]), 16, 10.0).tolist() == [0.0, lsb]
    assert quantise(np.array([50.0]), 16, 10.0)[0] == pytest.approx(10.0 - lsb)


def test_one_quantiser_for_the_analyser_the_scans_and_the_irc_law():
    # The analyser's ADC is the IRC plugin's converter (round half up): arrays elementwise equal to the
    # scalar reference law, bit for bit, across saturation and exact half steps.
    from stagesim.irc.law import quantise as law_quantise

    lsb = 20.0 / 2**16
    v = np.concatenate([np.random.default_rng(5).uniform(-12.0, 12.0, 2000), np.arange(-4, 5) * 0.5 * lsb,
                        [np.inf, -np.inf]])
    np.testing.assert_array_equal(quantise(v, 16, 10.0), [law_quantise(float(x), 16, 10.0) for x in v])


@pytest.mark.parametrize("kwargs, key", [
    ({"band_hz": (100.0, 10.0)}, "band_hz"),
    ({"band_hz": (10.0, 40e3)}, "band_hz"),
    ({"analyser_rate_hz": 33e3}, "analyser_rate_hz"),
    ({"resolution_hz": 7.0}, "resolution_hz"),
    ({"averages": 0}, "averages"),
    ({"peak": 0.0}, "peak"),
])
def test_bad_noise_settings_name_the_key(kwargs, key):
    with pytest.raises(InputError) as err:
        NoiseExperiment(**kwargs).validate(1e-6)
    assert err.value.key == key


# ------------------------------------------------------------------------------------------ CSV files

def test_csv_round_trip(model_result, tmp_path):
    path = tmp_path / "frf.csv"
    write_csv(model_result.frf, path)
    assert path.read_text().splitlines()[0].split(",")[:3] == ["frequency_hz", "g_x:x_mag_db", "g_x:x_phase_deg"]
    back = read_csv(path)
    assert back.axes == ("x", "y")
    np.testing.assert_allclose(back.response, model_result.frf.response, rtol=1e-12)
    np.testing.assert_array_equal(back.frequency_hz, model_result.frf.frequency_hz)


# ------------------------------------------------------------------------------------------------ phase

def test_wrap_phase_deg_folds_by_whole_turns():
    from stagesim.frf import wrap_phase_deg

    ph = np.array([-1000.0, -540.0, -180.0, -179.5, 0.0, 180.0, 359.0, 725.0])
    for lo in (-180.0, -270.0, -90.0):
        w = wrap_phase_deg(ph, lo)
        assert np.all((w > lo) & (w <= lo + 360.0))
        turns = np.mod(w - ph, 360.0)  # whole turns: 0 (or 360 - round-off)
        assert np.all(np.minimum(turns, 360.0 - turns) < 1e-9)
    np.testing.assert_array_equal(wrap_phase_deg([-180.0, 180.0, -540.0]), [180.0, 180.0, 180.0])  # (-180, 180]
    np.testing.assert_array_equal(wrap_phase_deg([-180.0, -190.0], -270.0), [-180.0, -190.0])


def test_phase_data_stays_unwrapped_and_the_plot_folds_it(mixed_model_result):
    """phase_deg (CSV, JSON, recordings) is the unwrapped phase, starting in [-180, 180] at 10 Hz and equal
    to the angle of G modulo 360; the cross channels of the first layout run past -1000 deg. The Bode plot draws every phase
    inside one 360-degree window per panel: the diagonal channels in (-270, 90], which holds their whole
    phase (0 deg at DC to -191 deg past the higher modes) with no wrap; the cross channels in a window
    they leave and re-enter, with the line broken (NaN) at each wrap."""
    from stagesim.frf import phase_window_deg
    from stagesim.plots import bode_grid

    frf = mixed_model_result.frf
    for ch in frf.channels:
        ph = frf.phase_deg(ch)
        assert -180.0 <= ph[0] <= 180.0
        assert np.max(np.abs(np.diff(ph))) < 180.0
        np.testing.assert_allclose(np.exp(1j * np.radians(ph)), np.exp(1j * np.angle(frf.channel(ch))), atol=1e-12)
    assert min(frf.phase_deg("y:x").min(), frf.phase_deg("x:y").min()) < -1000.0
    for ch in ("x:x", "y:y"):
        assert phase_window_deg([frf.phase_deg(ch)]) == -270.0
        assert -270.0 < frf.phase_deg(ch).min() and frf.phase_deg(ch).max() <= 90.0
    fig = bode_grid([(frf, "model")])
    try:
        n = len(frf.axes)
        grid = np.array(fig.axes).reshape(2 * n, n)
        for ch, (o, i) in frf.channels.items():
            ax = grid[2 * o + 1, i]
            lo, hi = ax.get_ylim()
            assert hi - lo == pytest.approx(360.0) and lo == phase_window_deg([frf.phase_deg(ch)])
            (line,) = ax.get_lines()
            y = np.asarray(line.get_ydata(), dtype=float)
            shown = y[np.isfinite(y)]
            assert shown.size == len(frf.frequency_hz) and np.all((shown > lo) & (shown <= hi)), ch
            gaps = np.count_nonzero(~np.isfinite(y))
            assert (gaps == 0) if ch in ("x:x", "y:y") else (gaps >= 2), ch
    finally:
        import matplotlib.pyplot as plt

        plt.close(fig)


@pytest.mark.parametrize("text, key", [
    ("f,g_x:x_mag_db,g_x:x_phase_deg\n1,0,0\n2,0,0\n", "frequency_hz"),
    ("frequency_hz,g_x:x_mag_db\n1,0\n2,0\n", "g_x:x_phase_deg"),
    ("frequency_hz,g_x:x_mag_db,g_x:x_phase_deg\n1,0,0\n2,abc,0\n", "g_x:x_mag_db"),
    ("frequency_hz,g_x:x_mag_db,g_x:x_phase_deg\n1,0,0\n2,,0\n", "g_x:x_mag_db"),
    ("frequency_hz,g_x:x_mag_db,g_x:x_phase_deg\n2,0,0\n1,0,0\n", "frequency_hz"),
    ("frequency_hz,g_x:x_mag_db,g_x:x_phase_deg\n-1,0,0\n1,0,0\n", "frequency_hz"),
    ("frequency_hz,other\n1,0\n2,0\n", "csv"),
    ("frequency_hz,g_xx_mag_db,g_xx_phase_deg\n1,0,0\n2,0,0\n", "g_xx_mag_db"),   # no output:input
])
def test_bad_csv_names_the_column(tmp_path, text, key):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_csv(path)
    assert err.value.key == key


# ------------------------------------------------------------------------------------------------ CLI

def test_cli_sweep_json_csv_and_plot(tmp_path, capsys):
    csv_path, png = tmp_path / "frf.csv", tmp_path / "frf.png"
    code = main(["sweep", str(DEFAULT_TOML), "--points", "200", "--json", "--full", "--csv", str(csv_path),
                 "--plot", str(png)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert data["axes"] == ["x", "y"]
    for key in ("resonance_hz", "peak_db", "dc_gain_db"):
        assert set(data[key]) == {"x", "y"}
    for key in ("cross_coupling_db", "cross_coupling_max_db"):
        assert set(data[key]) == {"y:x", "x:y"}
    assert len(data["frequency_hz"]) == 200
    assert set(data["magnitude_db"]) == {"x:x", "y:x", "x:y", "y:y"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(read_csv(csv_path).frequency_hz) == 200


@pytest.mark.parametrize("args", [
    ["--fmin-hz", "100", "--fmax-hz", "50"],
    ["--fmin-hz", "0"],
    ["--fmin-hz", "-5"],
    ["--points", "1"],
    ["--method", "chirp"],
    ["--fmax-hz", "nan"],
    ["--drive", "charge"],                                   # the model method has no drive
    ["--method", "noise", "--drive", "current"],
])
def test_cli_sweep_bad_input_exits_2(args, capsys):
    code = main(["sweep", str(DEFAULT_TOML), *args, "--json"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.mark.parametrize("drive", ["charge", "voltage"])
def test_noise_sweep_through_the_drive_plugin_sees_its_small_signal_gain(default_stage, default_design, drive):
    """The noise experiment through the piezo drive plugin (hysteresis pre-conditioned at mid-range):
    the low-frequency gain relative to the linear actuator is the drive's small-signal gain after a
    reversal, w_0 of the residual operator (charge, 0.957) times, in voltage drive, w_0 of the dielectric
    operator (0.957 x 0.709 = 0.679; docs/drive.md, "Small-signal gain").

    Tolerance 2 %: the 0.3 V noise peaks pass the first play threshold (0.25 V of amplifier input), which
    raises the incremental gain by at most that play's share; measured 0.957 / 0.685. The resonance does
    not move (the drive is stiffness-neutral): 0.1 %.
    """
    from stagesim.drive.drive_plugin import stage_drive_config

    cfg = NoiseExperiment(resolution_hz=20.0, averages=2, warmup_s=0.005)
    lin = noise_sweep(default_stage, cfg)
    drv = noise_sweep(default_stage, cfg, excitation=drive_excitation(default_stage, drive))
    assert drv.drive == drive and lin.drive is None and not drv.warnings
    c = stage_drive_config(default_stage, "x", drive=drive)
    expected = c.residual.weight0 * (c.dielectric.weight0 if drive == "voltage" else 1.0)
    low = drv.frf.frequency_hz <= 200.0
    ratio = np.abs(drv.frf.channel("x:x")[low]) / np.abs(lin.frf.channel("x:x")[low])
    assert np.median(ratio) == pytest.approx(expected, rel=0.02)
    for a in ("x", "y"):
        assert drv.summary.axes[a].resonance_hz == pytest.approx(lin.summary.axes[a].resonance_hz, rel=1e-3)
