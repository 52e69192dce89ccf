"""The compiled piezo drive plugin ``stagesim.piezo`` against its Python reference and Fig. 8.

Every test runs the real compiled library in real MuJoCo models: a 1-DOF stack "axis" (the P-888.50's
200 N/um spring and 30 N/V blocked force per volt, 50 g: a 10 kHz mode) for the long checks, in
particular the acceptance loop widths with a 1 Hz full-range triangle, and the default stage
(models/yong2009.toml) for the closed loop with IRC and a 20 Hz triangle.

Loop width (docs/drive.md): max over input levels of |x_fall(r) - x_rise(r)| at equal amplifier input r,
over the loop's displacement span; measured on the falling branch and the rising branch after it of a
full-range (0-10 V input, 0-100 V stack) triangle.
"""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest
from mujoco import rollout

from stagesim import plugins
from stagesim.annotations import AxisInfo
from stagesim.design import design_from_dict, design_to_dict
from stagesim.drive.hysteresis import (
    STATE_FIELDS, DriveConfig, DriveLaw, PrandtlIshlinskii, inverse_operator, loop_width, uniform_operator,
)
from stagesim.drive.loop import hysteresis_loops, triangle
from stagesim.drive.drive_plugin import compile_with_drive, drive_config, drive_state, stage_drive_config
from stagesim.exceptions import DesignError, ModelError
from stagesim.irc.law import IrcConfig
from stagesim.irc.irc_plugin import stage_irc_config

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
NFIX = len(STATE_FIELDS)
COL = {name: i for i, name in enumerate(STATE_FIELDS)}

# Stack alone with a 50 g payload: k = 200 N/um (Table I), zeta ~ 0.2 (c = 1265 N s/m), gear 30 N/V: at a
# steady 100 V of effective voltage the spring holds 3000 N -> 15 um, the P-888.50's nominal stroke.
AXIS_XML = """
<mujoco model="drive_axis">
  <option timestep="{timestep}" integrator="{integrator}" gravity="0 0 0"/>
  <worldbody>
    <site name="probe"/>
    <body name="platform">
      <joint name="x_piezo_extension" type="slide" axis="1 0 0" stiffness="2e8" damping="1265"/>
      <geom type="box" size="0.01 0.01 0.01" mass="0.05"/>
      <site name="target"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="x_piezo" joint="x_piezo_extension" gear="30" ctrllimited="true" ctrlrange="0 100"/>
  </actuator>
  <sensor>
    <framepos name="x_sensor_pos" objtype="site" objname="target" reftype="site" refname="probe"/>
  </sensor>
</mujoco>
"""


#: The hand-written axis: its actuator and sensor, as a stage model's annotations would give them.
AXIS = (AxisInfo(name="x", actuator="x_piezo", joint="x_piezo_extension", sensor="x_sensor_pos", site="target",
                 direction=(1.0, 0.0, 0.0), stack="x_piezo"),)


@pytest.fixture(scope="module")
def calibrated(default_stage):
    """Charge- and voltage-drive configurations of the default stage's x axis (calibrated hysteresis)."""
    return {d: stage_drive_config(default_stage, "x", drive=d) for d in ("charge", "voltage")}


def axis_model(config: DriveConfig, timestep: float = 1e-6, integrator: str = "Euler"):
    spec = mujoco.MjSpec.from_string(AXIS_XML.format(timestep=timestep, integrator=integrator))
    return compile_with_drive(spec, AXIS, {"x": config})


def run(model, ctrl: np.ndarray):
    data = mujoco.MjData(model)
    x0 = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, data, x0, FULL)
    states, sensordata = rollout.rollout(model, data, x0, ctrl, nstep=len(ctrl))
    return states[0], sensordata[0]


def plugin_columns(model, name: str) -> slice:
    instance = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
    start = 1 + model.nq + model.nv + model.na + model.plugin_stateadr[instance]
    return slice(start, start + model.plugin_statenum[instance])


def reference(config: DriveConfig, timestep: float, ctrl, controller_r=None) -> np.ndarray:
    """DriveLaw state after each step, fed the plugin's inputs (ctrl, held IRC output before the step)."""
    law = DriveLaw(config)
    controller_r = np.zeros(len(ctrl)) if controller_r is None else controller_r
    out = np.empty((len(ctrl), config.state_size))
    for i, (c, r) in enumerate(zip(np.asarray(ctrl).tolist(), np.asarray(controller_r).tolist())):
        law.advance(timestep, c, r)
        out[i] = law.state()
    return out


def harsh_input(nstep: int, seed: int) -> np.ndarray:
    """Random steps beyond both rails (-1..11 V, held 3 ms) plus a 300 Hz, 1 V ripple."""
    rng = np.random.default_rng(seed)
    levels = np.repeat(rng.uniform(-1.0, 11.0, nstep // 3000 + 1), 3000)[:nstep]
    return levels + np.sin(2 * np.pi * 300.0 * np.arange(nstep) * 1e-6)


# ----------------------------------------------------------------------------- the law itself


def test_inverse_operator_undoes_the_operator():
    # Kuhnen 2003: the inverse of a PI operator is PI with r'_i = W_i r_i - sum w_j r_j,
    # w'_i = -w_i / (W_i W_{i-1}). On an arbitrary input history the composition is the identity to
    # rounding (1e-13 V on 100 V).
    op = uniform_operator(10, 0.44, 100.0)
    inv = inverse_operator(op)
    rng = np.random.default_rng(0)
    u = np.concatenate([np.linspace(0, 100, 300), np.linspace(100, 20, 200), rng.uniform(0, 100, 500)])
    p, q = [0.0] * op.n, [0.0] * op.n
    back = np.array([inv.update(op.update(x, p), q) for x in u.tolist()])
    np.testing.assert_allclose(back, u, rtol=0, atol=1e-12)


def test_uniform_operator_keeps_the_full_range_span():
    # w0 D + sum w_i (D - 2 r_i) = D: a full-range cycle has the stack's nominal gain (15 um at 100 V), and
    # the width of a PI loop at mid-range is sum w_i min(2 r_i, D - 2 r_i) (each play's trapezoid).
    op = uniform_operator(10, 0.44, 100.0)
    u = np.concatenate([np.linspace(0, 100, 1001), np.linspace(100, 0, 1001)[1:], np.linspace(0, 100, 1001)[1:]])
    plays = [0.0] * op.n
    y = np.array([op.update(x, plays) for x in u.tolist()])
    loop_u, loop_y = u[1000:], y[1000:]
    assert np.ptp(loop_y) == pytest.approx(100.0, rel=1e-12)
    width, _ = loop_width(loop_u, loop_y)
    analytic = sum(w * min(2 * r, 100 - 2 * r) for w, r in zip(op.weights, op.thresholds))
    assert width == pytest.approx(analytic, rel=1e-9)


def test_loop_width_definition_on_a_known_loop():
    # A parallelogram loop: falling branch x = u + 0.2 (u = 1 .. 0), rising branch x = u (u = 0.01 .. 1)
    # -> width 0.2 over the span 1.2 - 0.01.
    u = np.concatenate([np.linspace(1, 0, 101), np.linspace(0, 1, 101)[1:]])
    x = np.concatenate([np.linspace(1.2, 0.2, 101), np.linspace(0, 1, 101)[1:]])
    width, fraction = loop_width(u, x)
    assert width == pytest.approx(0.2, rel=1e-12)
    assert fraction == pytest.approx(0.2 / 1.19, rel=1e-12)


# ----------------------------------------------------------------------------- plugin == reference


@pytest.mark.parametrize("drive", ["charge", "voltage"])
def test_plugin_equals_reference_bit_for_bit(calibrated, drive):
    # 30 000 steps of 1 us on the 1-DOF axis with random steps beyond both rails (clamped) and big enough
    # to hit the current limit, plus a ripple (unlimited tracking in between). Only +, -, *, /, min, max
    # in both implementations, same order, -ffp-contract=off: tolerance zero.
    config = calibrated[drive]
    model = axis_model(config)
    ctrl = harsh_input(30_000, seed=1)[:, None]
    states, _ = run(model, ctrl)
    plugin = states[:, plugin_columns(model, "x_drive")]
    ref = reference(config, model.opt.timestep, ctrl[:, 0])
    np.testing.assert_array_equal(plugin, ref)
    last = plugin[-1]
    assert last[COL["n_steps"]] == 30_000
    assert 1000 < last[COL["n_current_limited"]] < 29_000  # both regimes exercised
    assert last[COL["n_rail_clamped"]] > 1000
    assert np.max(np.abs(plugin[:, COL["current"]])) <= config.current_limit * (1 + 1e-12)


def test_plugin_equals_reference_on_the_stage_with_irc(default_stage, calibrated):
    # Default stage, 10 000 steps: x in charge drive under IRC (gear-0 actuator x_irc, the drive adds the
    # controller's held r to its own ctrl), y in voltage drive open loop. The IRC output the drive used in
    # step i is r_held of the state before step i.
    design = default_stage.design
    irc = stage_irc_config(design, noise_rms=0.01, seed=4)
    model = compile_with_drive(default_stage.spec, default_stage.axes,
                               {"x": calibrated["charge"], "y": calibrated["voltage"]}, {"x": irc})
    nstep = 10_000
    rng = np.random.default_rng(2)
    ctrl = np.zeros((nstep, model.nu))
    act = {model.actuator(i).name: i for i in range(model.nu)}
    ctrl[:, act["x_piezo"]] = 5.0  # feedforward bias: mid-range stack
    ctrl[:, act["x_irc"]] = np.repeat(rng.uniform(-1.0, 1.0, nstep // 1000), 1000)  # reference w
    ctrl[:, act["y_piezo"]] = harsh_input(nstep, seed=3)
    states, _ = run(model, ctrl)
    irc_cols = plugin_columns(model, "x_irc")
    r_held = states[:, irc_cols.start + 1]
    r_before = np.concatenate([[0.0], r_held[:-1]])
    assert np.ptp(r_held) > 0.1  # the controller acts
    x = states[:, plugin_columns(model, "x_drive")]
    h = model.opt.timestep
    np.testing.assert_array_equal(x, reference(calibrated["charge"], h, ctrl[:, act["x_piezo"]], r_before))
    np.testing.assert_array_equal(x[:, COL["r"]], ctrl[:, act["x_piezo"]] + r_before)
    y = states[:, plugin_columns(model, "y_drive")]
    np.testing.assert_array_equal(y, reference(calibrated["voltage"], h, ctrl[:, act["y_piezo"]]))
    # The gear-0 controller actuator exerts nothing; the drive's force is v_eff [stack V].
    assert model.actuator_gear[act["x_irc"], 0] == 0.0


# ----------------------------------------------------------------------------- Fig. 8 acceptance


@pytest.mark.parametrize("drive, target, tol", [("voltage", 0.126, 0.02), ("charge", 0.016, 0.005)])
def test_quasi_static_1hz_loop_width(calibrated, drive, target, tol):
    # Issue 5 acceptance: 1 Hz full-range triangle, loop width 12.6 +- 2 % (voltage) and 1.6 +- 0.5 %
    # (charge) of the maximum displacement (Yong et al. 2009, Fig. 8, Sec. III). Compiled plugin on the
    # 1-DOF stack axis (10 kHz mode: 1 Hz is quasi-static); 10 us steps keep it at 150 000 steps (the law
    # is rate-independent and the current, 2.5 mA, is far below the limit).
    config = calibrated[drive]
    h = 1e-5
    model = axis_model(config, timestep=h)
    n = int(1.5 / h)
    ctrl = triangle(np.arange(n) * h, 1.0, 0.0, 10.0)[:, None]
    states, sensordata = run(model, ctrl)
    x = sensordata[1:, 0]
    start = n // 3
    width, fraction = loop_width(ctrl[start:-1, 0], x[start:])
    assert fraction == pytest.approx(target, abs=tol)
    # The calibration (scripts/calibrate_hysteresis.py, re-run by tests/test_derivation.py) fits the pure
    # drive law; this is the compiled plugin on a 1-DOF axis, whose quasi-static loop must be the law's:
    # the 1-DOF dynamics add < 0.01 percentage points at 1 Hz.
    law = DriveLaw(config)
    v_eff = np.array([law.advance(h, float(r)).effective_voltage for r in ctrl[:-1, 0]])
    assert fraction == pytest.approx(loop_width(ctrl[start:-1, 0], v_eff[start:])[1], abs=1e-4)
    # Full-range span = the stack's nominal stroke 15 um (P-888.50, 200 N/um * 15 um = 3000 N = 30 N/V * 100 V).
    assert np.ptp(x[start:]) == pytest.approx(15e-6, rel=1e-3)
    assert states[-1, plugin_columns(model, "x_drive")][COL["n_current_limited"]] == 0


@pytest.mark.slow
def test_stage_20hz_triangle_loop_widths(default_stage, default_statics, calibrated):
    # The default stage itself (56 DOF, 1.67 us): a 1 Hz run would take ~6e5 steps per drive, so a 20 Hz
    # full-range triangle (Fig. 10: open-loop scans are still accurate at 20 Hz; 2.7 kHz first mode).
    # Still within the acceptance bands; the first-mode ringing the triangle corners excite (~1 % of the
    # range at the corner, zeta = 0.004) adds ~0.15-0.2 percentage points over the drive law alone,
    # which is exact (law_fraction).
    voltage, charge = hysteresis_loops(default_stage, [calibrated["voltage"], calibrated["charge"]],
                                       frequency_hz=20.0)
    assert voltage.fraction == pytest.approx(0.126, abs=0.02)
    assert charge.fraction == pytest.approx(0.016, abs=0.005)
    assert 0 < voltage.fraction - voltage.law_fraction < 0.004
    assert 0 < charge.fraction - charge.law_fraction < 0.004
    # Travel: the full-range loop spans the model's static travel (24.49 um; within 1 %: the ringing and the
    # hysteresis' share of the span) with both drives (nominal gain kept), and so the paper's 25 um (Fig. 9)
    # within issue 14's 5 %.
    for loop in (voltage, charge):
        assert loop.span == pytest.approx(default_statics.axes["x"].travel, rel=0.01)
        assert loop.span == pytest.approx(25e-6, rel=0.05)
        assert loop.n_current_limited == 0
    # Voltage drive: the voltage spans the rails, the charge is hysteretic; charge drive: the charge
    # spans C_p * 100 V = 1.26 mC and the stack voltage stays below 100 V (Sec. III).
    assert voltage.voltage.min() == pytest.approx(0.0, abs=1e-9) and voltage.voltage.max() == pytest.approx(100.0, rel=1e-12)
    assert np.ptp(charge.charge) == pytest.approx(1.26e-3, rel=1e-9)
    assert charge.voltage.max() < 100.0


# ----------------------------------------------------------------------------- current limit


def test_current_limit_saturates_and_is_flagged(calibrated):
    # Sec. V: scans at 400 Hz were limited to 15 um "to ascertain that the current limit of the charge
    # amplifier is not exceeded". A 400 Hz triangle over 60 % of the range needs 1.26 mC * 0.6 * 2 * 400 Hz
    # = 0.60 A (< 1.0 A): tracked exactly, no flag; the full range at 500 Hz needs 1.26 A: slew-limited,
    # flagged, and the charge falls short of its target.
    config = calibrated["charge"]
    model = axis_model(config)
    n = 5000  # two periods at 400 Hz
    t = np.arange(n) * 1e-6
    for r_max, f, limited in ((6.0, 400.0, False), (10.0, 500.0, True)):
        ctrl = triangle(t, f, 0.0, r_max)[:, None]
        states, _ = run(model, ctrl)
        drive = states[:, plugin_columns(model, "x_drive")]
        current = drive[:, COL["current"]]
        assert np.max(np.abs(current)) <= config.current_limit * (1 + 1e-12)
        shortfall = np.max(np.abs(drive[:, COL["charge"]] - config.charge_gain * ctrl[:, 0]))
        if limited:
            assert drive[-1, COL["n_current_limited"]] > 1000
            assert np.max(np.abs(current)) == pytest.approx(config.current_limit, rel=1e-9)
            assert shortfall > 20e-6  # tens of uC behind the command
        else:
            assert drive[-1, COL["n_current_limited"]] == 0
            assert np.max(np.abs(current)) == pytest.approx(0.6048, rel=1e-3)
            assert shortfall < 1e-18
    data = mujoco.MjData(model)
    data.ctrl[0] = 10.0
    mujoco.mj_step(model, data, nstep=100)
    state = drive_state(model, data, "x")
    assert state.saturated and state.n_current_limited == 100
    assert state.charge == pytest.approx(100 * config.current_limit * 1e-6, rel=1e-12)


# ----------------------------------------------------------------------------- MuJoCo integration


def test_state_is_carried_by_get_set_state_and_rollout(calibrated):
    config = calibrated["voltage"]
    model = axis_model(config)
    ctrl = harsh_input(4000, seed=5)
    data = mujoco.MjData(model)
    for c in ctrl[:2000]:
        data.ctrl[0] = c
        mujoco.mj_step(model, data)
    saved = np.empty(mujoco.mj_stateSize(model, FULL))
    mujoco.mj_getState(model, data, saved, FULL)
    for c in ctrl[2000:]:
        data.ctrl[0] = c
        mujoco.mj_step(model, data)
    expected = np.empty_like(saved)
    mujoco.mj_getState(model, data, expected, FULL)
    # A fresh MjData restored from the saved state continues identically...
    other = mujoco.MjData(model)
    mujoco.mj_setState(model, other, saved, FULL)
    assert drive_state(model, other, "x").n_steps == 2000
    for c in ctrl[2000:]:
        other.ctrl[0] = c
        mujoco.mj_step(model, other)
    got = np.empty_like(saved)
    mujoco.mj_getState(model, other, got, FULL)
    np.testing.assert_array_equal(got, expected)
    # ...and so does rollout from that state, bit for bit.
    states, _ = rollout.rollout(model, mujoco.MjData(model), saved, ctrl[2000:, None], nstep=2000)
    np.testing.assert_array_equal(states[0, -1], expected)
    # mj_resetData returns to the virgin stack.
    mujoco.mj_resetData(model, other)
    s = drive_state(model, other, "x")
    assert s.n_steps == 0 and s.voltage == 0.0 and set(s.dielectric_plays) == {0.0}


def test_compute_is_pure_and_rk4_advances_once_per_step(calibrated):
    # compute() runs 4x per RK4 step and on every mj_forward; only advance() stores the step.
    config = calibrated["charge"]
    for integrator in ("Euler", "RK4"):
        model = axis_model(config, integrator=integrator)
        data = mujoco.MjData(model)
        data.ctrl[0] = 4.0
        for _ in range(5):
            mujoco.mj_forward(model, data)
        s = drive_state(model, data, "x")
        assert s.n_steps == 0 and s.charge == 0.0
        # The force already follows this step's ctrl (no added latency): v_eff of the pending step.
        assert data.actuator_force[0] == DriveLaw(config).force(1e-6, 4.0)
        mujoco.mj_step(model, data, nstep=50)
        assert drive_state(model, data, "x").n_steps == 50


def test_actuator_force_times_gear_is_the_blocked_force(calibrated):
    # 30 N/V (P-888.50: 200 N/um * 15 um / 100 V): at a steady input the generalised force on the
    # extension joint is gear * v_eff.
    model = axis_model(calibrated["voltage"])
    data = mujoco.MjData(model)
    data.ctrl[0] = 7.0
    mujoco.mj_step(model, data, nstep=2000)
    s = drive_state(model, data, "x")
    assert s.voltage == 70.0 and s.n_current_limited > 0
    assert data.qfrc_actuator[0] == pytest.approx(30.0 * s.effective_voltage, rel=1e-12)
    assert data.sensordata[0] == pytest.approx(30.0 * s.effective_voltage / 2e8, rel=1e-3)


@pytest.mark.parametrize("change, message", [
    ({"drive": "current"}, "config 'drive' = 'current' [-] must be 'charge' or 'voltage'"),
    ({"current_limit": -1.0}, "config 'current_limit' = '-1' [A] must be > 0"),
    ({"capacitance": 0.0}, "config 'capacitance' = '0' [F] must be > 0"),
    ({"voltage_min": 100.0}, "config 'voltage_min' = '100' [V] must be < voltage_max = 100 V"),
    ({"residual": PrandtlIshlinskii(1.0, (5.0, 2.0), (0.1, 0.1))},
     "config 'residual_thresholds' = '5.0 2.0' [V] must be strictly increasing"),
    ({"residual": PrandtlIshlinskii(1.0, (5.0,), (0.1, 0.1))}, "config 'residual_weights' = '0.1 0.1' [1] has 2"),
    ({"dielectric": PrandtlIshlinskii(-0.5, (), ())}, "config 'dielectric_weight0' = '-0.5' [1] must be > 0"),
    ({"dielectric": PrandtlIshlinskii(0.5, (1.0,), (-0.6,))}, "partial sum w0 + w_1..w_1 = -0.1 must be > 0"),
])
def test_invalid_config_raises_model_error_with_key_value_unit(change, message):
    with pytest.raises(ModelError, match="stagesim.piezo instance 'x_drive'") as info:
        axis_model(replace(DriveConfig(), **change))
    assert message in str(info.value)
    assert message in plugins.last_error("piezo")


def test_controller_must_be_an_irc_instance_declared_after_the_drive():
    spec = mujoco.MjSpec.from_string(AXIS_XML.format(timestep=1e-6, integrator="Euler"))
    from stagesim.drive.drive_plugin import drive_spec

    # Wrong name.
    bad = drive_spec(spec, AXIS, {"x": DriveConfig()})
    bad.plugin("x_drive").config = {**DriveConfig().plugin_config(), "controller": "nope"}
    with pytest.raises(ValueError, match="plugin->init failed"):
        bad.compile()
    assert "config 'controller' = 'nope' [name] is not a plugin instance" in plugins.last_error("piezo")
    # An IRC instance declared before the drive: its advance would sample before the drive stores the step.
    early = mujoco.MjSpec.from_string(AXIS_XML.format(timestep=1e-6, integrator="Euler"))
    early.activate_plugin(plugins.IRC_PLUGIN_NAME)
    irc = early.add_plugin(name="x_irc", plugin_name=plugins.IRC_PLUGIN_NAME, active=True)
    irc.config = IrcConfig(sensor="x_sensor_pos").plugin_config()
    act = early.add_actuator(name="x_irc", target="x_piezo_extension", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                             gear=[0.0] * 6)
    act.plugin = irc
    early = drive_spec(early, AXIS, {"x": DriveConfig()})
    early.plugin("x_drive").config = {**DriveConfig().plugin_config(), "controller": "x_irc"}
    with pytest.raises(ValueError, match="plugin->init failed"):
        early.compile()
    assert "must be declared after this instance" in plugins.last_error("piezo")
    with pytest.raises(ModelError, match="an IRC controller needs the drive"):
        compile_with_drive(spec, AXIS, {}, {"x": IrcConfig()})
    with pytest.raises(ModelError, match="axis 'z'"):
        compile_with_drive(spec, AXIS, {"z": DriveConfig()})


# ----------------------------------------------------------------------------- design file


def test_design_keys_select_and_validate_the_drive(default_design, default_stage):
    # The default stage: charge drive (the paper's), 1.0 A, C_p = 126 uC/V / 10 = 12.6 uF, calibrated plays.
    amp = default_design.charge_amplifier
    assert amp.drive == "charge" and amp.current_limit == 1.0
    assert amp.load_capacitance == pytest.approx(12.6e-6, rel=1e-12)
    h = default_stage.stack_spec("x").hysteresis
    assert h.plays == 10 and h.dielectric_weight > 5 * h.residual_weight > 0
    config = stage_drive_config(default_stage, "x", drive="voltage")
    assert config.drive == "voltage" and config.dielectric.n == 10
    data = design_to_dict(default_design)
    data["charge_amplifier"]["drive"] = "voltage"
    assert drive_config(design_from_dict(data).charge_amplifier, default_stage.stack_spec("x")).drive == "voltage"
    for key, value, message in (
        ("charge_amplifier.drive", "current", "unknown drive 'current' (-); known: charge, voltage"),
        ("charge_amplifier.current_limit", -0.1, "must be > 0 A, got -0.1 A"),
        ("piezo.hysteresis.plays", 2.5, "must be an integer (-), got 2.5"),
        ("piezo.hysteresis.dielectric_weight", 2.0, "2.0 (-) leaves no linear part"),
        ("piezo.hysteresis.residual_weight", -0.1, "must be >= 0, got -0.1 (dimensionless)"),
    ):
        bad = design_to_dict(default_design)
        node = bad
        *path, last = key.split(".")
        for part in path:
            node = node[part]
        node[last] = value
        with pytest.raises(DesignError, match="^" + key.replace(".", r"\.")) as info:
            design_from_dict(bad)
        assert message in str(info.value)


def test_cli_drive_loop_selects_the_drive(capsys):
    # `stagesim drive loop`: --drive overrides the design file; 200 Hz keeps it short (7500 steps) and is
    # still below the current limit (0.5 A); the width is then dynamic, not Fig. 8's, so only its order.
    import json

    from stagesim.cli import main

    assert main(["drive", "loop", "--drive", "voltage", "--freq-hz", "200", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["drive"] == "voltage" and out["current_limited_steps"] == 0
    assert out["drive_law_loop_width_percent"] == pytest.approx(12.6, abs=0.01)
    assert out["peak_current_a"] == pytest.approx(12.6e-6 * 100 * 2 * 200, rel=1e-3)
    assert main(["drive", "loop", "--current-limit", "-1"]) == 2
    assert "--current-limit: must be > 0 A, got -1.0 A" in capsys.readouterr().err
    assert main(["drive", "loop", "--axis", "z"]) == 2
    assert "--axis: unknown axis 'z'; the stage's axes are x, y" in capsys.readouterr().err
