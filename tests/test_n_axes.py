"""Every analysis, controller and scan on stages with one and with three axes (tests/synthetic_stages.py).

The stages are built from the layout dataclasses, not from a design file, and their axes are named
``stroke`` and ``alpha``, ``beta``, ``gamma``: nothing in the chain may assume two axes called x and y.
Expectations are self-checks (two independent computations of one number, symmetry of the 120 degree
stage) and loose physical bounds, not published values.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from stagesim.drive.assembly import build_driven_model, drive_excitation
from stagesim.drive.loop import hysteresis_loop
from stagesim.drive.drive_plugin import stage_drive_config
from stagesim.exceptions import InputError
from stagesim.experiment import NoiseExperiment
from stagesim.frf import channel_names, cross_channel_names
from stagesim.identify import identify_channels
from stagesim.irc.closed_loop import discrete_closed_loop
from stagesim.irc.tuning import irc_gains
from stagesim.irc.closed_loop_sweep import closed_loop_model_sweep
from stagesim.modes import compute_modes, in_plane_stage_mode
from stagesim.scan.metrics import scan_metrics
from stagesim.scan.rollout import ScanSettings, run_scan
from stagesim.statics import compute_statics
from stagesim.sweep import model_sweep, noise_sweep, stage_plant

from synthetic_stages import THREE_AXES, one_axis_stage, three_axis_stage


@pytest.fixture(scope="module")
def one():
    return one_axis_stage()


@pytest.fixture(scope="module")
def three():
    return three_axis_stage()


@pytest.fixture(scope="module", params=["one", "three"])
def stage(request, one, three):
    return {"one": one, "three": three}[request.param]


@pytest.fixture(scope="module")
def plant(stage):
    return stage_plant(stage)


@pytest.fixture(scope="module")
def gains(plant):
    return irc_gains(plant)


def test_the_stages_declare_their_axes(one, three):
    assert one.axis_names == ("stroke",)
    assert three.axis_names == THREE_AXES
    assert [round(a.direction_deg) for a in three.axes] == [-90, 30, 150]


# ------------------------------------------------------------------------------------- statics, modes

def test_statics_per_declared_axis(stage):
    st = compute_statics(stage)
    assert tuple(st.axes) == stage.axis_names
    data = st.to_json()
    assert set(data["travel_m"]) == set(stage.axis_names)
    for name, a in st.axes.items():
        # Eq. (1) of Yong et al. 2009, dL = k_p / (k_s + k_p) dL0: exact for a force source behind its spring.
        spec = stage.stack_spec(name)
        assert a.stack_stroke == pytest.approx(spec.stiffness / (a.structure_stiffness + spec.stiffness)
                                               * spec.free_stroke, rel=1e-9)
        assert 0 < a.travel < spec.free_stroke
    if len(stage.axes) == 1:
        # Direct drive on soft guides: nearly the free stroke, and no other axis to couple into.
        assert st.axes["stroke"].amplification_effective == pytest.approx(1.0, abs=0.01)
        assert st.axes["stroke"].cross_axis_ratio == 0.0
    else:
        # 120 degree symmetry: every axis alike to rounding.
        for key in ("travel", "structure_stiffness", "cross_axis_ratio"):
            values = [getattr(a, key) for a in st.axes.values()]
            np.testing.assert_allclose(values, values[0], rtol=1e-9)


def test_modes_are_labelled_with_the_declared_axes(stage):
    # The platform's two in-plane translation modes are labelled with the declared axis nearest their
    # direction. The three-axis stage is 3-fold symmetric, so its pair is degenerate and the directions
    # within it are arbitrary: count the labels, do not ask for particular axes there.
    modes = compute_modes(stage.model, stage.linear, 6)
    platform = stage.mechanism.platform
    labels = {f"{platform} {name}" for name in stage.axis_names}
    in_plane = [m for m in modes.modes if m.label in labels]
    assert len(in_plane) >= min(2, len(stage.axis_names)), [m.label for m in modes.modes]
    assert all(1e3 < m.frequency_hz < 10e3 for m in in_plane)
    if len(stage.axis_names) <= 2:
        for name in stage.axis_names:
            assert in_plane_stage_mode(modes, name).label == f"{platform} {name}"


# ------------------------------------------------------------------------------------- plant and sweeps

def test_plant_is_n_by_n_and_its_dc_gain_is_the_statics(stage, plant):
    n = len(stage.axes)
    assert plant.axes == stage.axis_names and plant.B.shape[1] == n and plant.C.shape[0] == n
    assert plant.inputs == tuple(f"r_{a}" for a in stage.axis_names)
    # Two computations of the static travel: the plant's G_ii(0) against compute_statics (full stack range).
    st = compute_statics(stage)
    g0 = plant.dc_gain()
    for i, name in enumerate(stage.axis_names):
        lo, hi = stage.layout.stack(stage.axis(name).stack).voltage_range
        travel = g0[i, i] * plant.gains.sensor_gain * (hi - lo) / plant.gains.amplifier_gain
        assert travel == pytest.approx(st.axes[name].travel, rel=1e-6)
    f = np.array([100.0, 3e3])
    np.testing.assert_allclose(plant.frequency_response(f), plant.frequency_response_direct(f), rtol=1e-7)
    with pytest.raises(InputError, match="unknown axis 'x'"):
        plant.channel("x", stage.axis_names[0])


def test_model_sweep_channels_and_summary(stage, plant):
    res = model_sweep(plant, 100.0, 10e3, 300)
    names = stage.axis_names
    assert list(res.frf.channels) == channel_names(names)
    data = res.to_json(full=True)
    assert data["axes"] == list(names) and set(data["resonance_hz"]) == set(names)
    assert list(data["cross_coupling_db"]) == cross_channel_names(names)
    assert len(data["magnitude_db"]) == len(names) ** 2
    for name in names:
        assert 1e3 < res.summary.axes[name].resonance_hz < 10e3
    if len(names) == 3:
        # The symmetric stage couples every ordered pair alike.
        np.testing.assert_allclose(list(res.summary.cross_coupling_db.values()),
                                   res.summary.cross_coupling_db["beta:alpha"], rtol=1e-9)


def test_identification_of_every_diagonal_channel(stage, plant):
    res = model_sweep(plant, 100.0, 10e3, 400)
    fits = identify_channels(res.frf, order=2)
    assert list(fits) == [f"{a}:{a}" for a in stage.axis_names]
    for a in stage.axis_names:
        fn = fits[f"{a}:{a}"].second_order.natural_frequency_hz
        assert fn == pytest.approx(res.summary.axes[a].resonance_hz, rel=0.02)
        assert "zeros_with_feedthrough_rad_per_s" in fits[f"{a}:{a}"].to_json()["second_order"]


@pytest.mark.slow
def test_noise_sweep_excites_every_input(three):
    """One simulation per input (three threads): a 3 x 3 FRF whose diagonal agrees with the model below the
    resonance within 1.5 dB (coarse: 50 Hz bins, two averages; with one the estimate's scatter alone
    reached 1.5 dB in one bin once the timestep moved from 25 us / 104 to 5 us / 21). The analyser samples
    at 40 kHz, a whole number of the stage's 0.238 us steps."""
    cfg = NoiseExperiment(resolution_hz=50.0, averages=2, warmup_s=0.002, analyser_rate_hz=40e3)
    res = noise_sweep(three, cfg, 100.0, 8000.0)
    assert res.frf.response.shape[1:] == (3, 3) and not res.warnings
    model = stage_plant(three).frequency_response(res.frf.frequency_hz)
    low = res.frf.frequency_hz <= 2500.0
    for i in range(3):
        err = 20 * np.log10(np.abs(res.frf.response[low, i, i] / model[low, i, i]))
        assert np.max(np.abs(err)) < 1.5


def test_noise_sweep_through_the_drive_on_one_axis(one):
    cfg = NoiseExperiment(resolution_hz=100.0, averages=1, warmup_s=0.002, analyser_rate_hz=40e3)
    res = noise_sweep(one, cfg, 200.0, 6000.0, excitation=drive_excitation(one, "charge"))
    assert res.drive == "charge" and res.frf.axes == ("stroke",)
    assert np.all(np.isfinite(res.frf.response))


# ------------------------------------------------------------------------------------- IRC and drive

def test_irc_design_and_closed_loop_per_axis(stage, plant, gains):
    assert set(gains.gains) == set(stage.axis_names) == set(gains.designs)
    res = closed_loop_model_sweep(plant, gains.gains, gains.feedthroughs, fmin_hz=100.0, fmax_hz=10e3, points=400)
    assert res.stable
    data = res.to_json()
    assert data["axes"] == list(stage.axis_names)
    for a in stage.axis_names:
        assert res.peak_reduction_db[a] > 15.0
        assert res.closed_loop_dc_gain[a] < 0  # K < 0 inverts (Sec. IV)
    # The delayed ZOH loop (as MuJoCo simulates it) has one extra state per axis and the same DC gain.
    loop = discrete_closed_loop(plant, gains.gains, gains.feedthroughs, 40e3, input_delay=1e-7)
    ideal = discrete_closed_loop(plant, gains.gains, gains.feedthroughs, 40e3)
    assert loop.A.shape[0] == ideal.A.shape[0] + len(stage.axes)
    np.testing.assert_allclose(loop.dc_gain(), ideal.dc_gain(), rtol=1e-6, atol=1e-9)
    with pytest.raises(InputError, match="no value for axis"):
        discrete_closed_loop(plant, {}, gains.feedthroughs)


def test_given_gains_for_every_or_for_each_axis(plant):
    every = irc_gains(plant, gain=-3000.0, feedthrough=-3.0)
    assert set(every.gains.values()) == {-3000.0} and every.designs == {}
    first = plant.axes[0]
    with pytest.raises(InputError, match="no value for axis"):
        irc_gains(plant, gain={first: -3000.0} if len(plant.axes) > 1 else {}, feedthrough=-3.0)
    with pytest.raises(InputError, match="unknown axis 'x'"):
        irc_gains(plant, gain={"x": -3000.0}, feedthrough=-3.0)


def test_drive_and_controller_on_every_axis(stage, plant, gains):
    dm = build_driven_model(stage, "irc", "charge", plant=plant, gains=gains.gains, feedthroughs=gains.feedthroughs)
    n = len(stage.axes)
    assert dm.axes == stage.axis_names and dm.model.nplugin >= 2 * n
    assert set(dm.bias_r) == set(dm.output_limits) == set(stage.axis_names)
    for a in stage.axis_names:
        assert dm.bias_r[a] == pytest.approx(5.0) and dm.output_limits[a] == (0.0, 10.0)
        assert stage_drive_config(stage, a).voltage_max == stage.stack_spec(a).voltage_max
    with pytest.raises(InputError, match="unknown axis"):
        stage_drive_config(stage, "x")


def test_hysteresis_loop_of_each_axis(three):
    # 200 Hz full range: well below the 5 kHz modes; the drive law alone gives the loop of Fig. 8's
    # voltage drive, whatever the mechanism (it is the same stack).
    for a in ("alpha", "gamma"):
        loop = hysteresis_loop(three, "voltage", 200.0, a)
        assert loop.law_fraction == pytest.approx(0.126, abs=2e-3)
        assert loop.span > 0 and loop.n_current_limited == 0
    with pytest.raises(InputError, match="--axis"):
        hysteresis_loop(three, "voltage", 200.0, "x")


# ------------------------------------------------------------------------------------- scans

@pytest.mark.parametrize("controller", ["irc+ff", "open-loop+ff"])
def test_single_axis_scan_of_the_one_axis_stage(one, controller):
    plant = stage_plant(one)
    settings = ScanSettings(frequency_hz=200.0, range_m=5e-6, controller=controller, periods=2,
                            hysteresis=False, settle_s=0.005 if controller == "open-loop+ff" else None)
    r = run_scan(one, settings, plant=plant)
    m = scan_metrics(r)
    assert r.settings.axes == ("stroke",) and set(r.axes) == {"stroke"}
    assert m.cross_axis_error_m is None and m.cross_axis_errors_m == {}
    assert not m.saturated and not r.mujoco_warnings
    # A linear stack and the exact sampled-model inversion: well inside 2 % of the central span.
    assert m.rms_error_percent < 2.0


def test_scan_and_raster_on_the_three_axis_stage(three):
    plant = stage_plant(three)
    g = irc_gains(plant)
    common = dict(frequency_hz=400.0, range_m=3e-6, controller="irc+ff", hysteresis=False)
    single = run_scan(three, ScanSettings(axes=("beta",), periods=2, **common), plant=plant, gains=g.gains,
                      feedthroughs=g.feedthroughs)
    m = scan_metrics(single)
    assert single.pattern.fast_axis == "beta" and set(single.axes) == set(THREE_AXES)
    assert set(m.cross_axis_errors_m) == {"alpha", "gamma"}
    assert m.cross_axis_error_m == max(m.cross_axis_errors_m.values())
    assert m.rms_error_percent < 2.0 and not m.saturated
    raster = run_scan(three, ScanSettings(axes=("gamma", "alpha"), periods=3, **common), plant=plant,
                      gains=g.gains, feedthroughs=g.feedthroughs)
    mr = scan_metrics(raster)
    assert raster.pattern.raster and raster.pattern.slow_axis == "alpha"
    assert set(mr.axes) == {"gamma", "alpha"} and set(mr.cross_axis_errors_m) == {"beta"}
    assert not raster.mujoco_warnings
    with pytest.raises(InputError) as err:
        run_scan(three, ScanSettings(axes=("x",), **common), plant=plant, gains=g.gains, feedthroughs=g.feedthroughs)
    assert err.value.key == "axes"


# ------------------------------------------------------------------------------------- output

def test_recording_and_figure_of_a_three_by_three_frf(three, tmp_path):
    from rerun.chunk import RrdReader

    from stagesim import recording as srec
    from stagesim.plots import bode_grid, save_figure

    res = model_sweep(stage_plant(three), 100.0, 10e3, 100)
    path = tmp_path / "frf.rrd"
    with srec.open_recording("sweep", srec.recording_context(three, None, argv=["sweep"]), rrd=path) as rec:
        srec.log_sweep(rec, res)
    entities = {c.entity_path for c in RrdReader(path).stream()}
    for ch in channel_names(THREE_AXES):
        assert "/frf/mag_db/model/" + ch.replace(":", "\\:") in entities
    png = tmp_path / "frf.png"
    save_figure(bode_grid([(res.frf, "model")]), png)
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert json.loads(json.dumps(res.to_json()))["cross_coupling_db"]


def test_per_axis_columns_of_a_design_row():
    from stagesim.explore.evaluate import metric_columns

    cols = metric_columns(2, THREE_AXES, twist_parts=("alpha_tip",))
    for a in THREE_AXES:
        assert f"travel_{a}_m" in cols and f"cross_coupling_{a}_db" in cols
    assert cols["twist_alpha_tip_hz"] == "Hz" and "mode1_label" in cols and "travel_x_m" not in cols


def test_reproduce_needs_an_xy_stage(one, three):
    from stagesim.reproduce import paper_mapping

    with pytest.raises(InputError, match="1 axis"):
        paper_mapping(one)
    m = paper_mapping(three)  # nearest 0 deg: beta (30 deg); nearest 90 deg: alpha (-90 deg, a line)
    assert (m.x, m.y) == ("beta", "alpha") and m.x_lever == "disc"


def test_command_line_on_the_three_axis_model(three, tmp_path, capsys):
    """The model-only commands on the stage's MJCF file (the file carries its axes): per-axis and per-channel
    JSON, and the text tables, for three axes."""
    from stagesim.cli import main

    xml = tmp_path / "three.xml"
    xml.write_text(three.xml())
    assert main(["sweep", str(xml), "--fmin-hz", "100", "--points", "200", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["axes"] == list(THREE_AXES) and list(out["cross_coupling_db"]) == cross_channel_names(THREE_AXES)
    assert main(["sweep", str(xml), "--fmin-hz", "100", "--points", "200", "--controller", "irc", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] and set(out["peak_reduction_db"]) == set(THREE_AXES)
    assert main(["irc", "design", str(xml), "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)["gain"]) == set(THREE_AXES)
    assert main(["identify", str(xml), "--fmin-hz", "100", "--channel", "gamma:beta", "--json"]) == 0
    assert list(json.loads(capsys.readouterr().out)["channels"]) == ["gamma:beta"]
    assert main(["sweep", str(xml), "--fmin-hz", "100", "--points", "200"]) == 0
    text = capsys.readouterr().out
    assert "alpha" in text and "gamma:beta" in text
    assert main(["identify", str(xml), "--channel", "x:y"]) == 2
    assert "--channel: unknown channel 'x:y'" in capsys.readouterr().err
