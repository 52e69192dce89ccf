"""Triangular scans simulated in MuJoCo: the virtual version of Yong et al. 2009, Figs. 10, 14, 15.

:func:`run_scan` builds the scan model (:func:`stagesim.drive.assembly.build_driven_model`), computes the
input of every controller sample and rolls the physics out at the model's own timestep
(``mujoco.rollout``, chunks of 10 000 steps, GIL released), from the static equilibrium at the
operating point. The scan moves one declared axis, or two in a raster (:mod:`stagesim.scan.reference`);
every axis of the stage is simulated and recorded (the others hold their operating points). Signal chain
per axis, sample k at t_k = k T (T = 1 / 40 kHz):

* reference: the triangle about the operating point [m] (:mod:`stagesim.scan.reference`);
* input: ``open-loop`` r_k = r0 + tri / (s H_ii(0)); ``open-loop+ff`` r_k = r0 + inversion of the sampled
  plant; ``irc`` w_k = w0 + tri / (s T_ii(0)); ``irc+ff`` w_k = w0 + inversion of the discrete closed
  loop (:mod:`stagesim.scan.feedforward`; s the sensor gain, r0 the mid-range amplifier input, w0 the
  operating point in sensor volts);
* DAC: r quantised (16 bit, +-10 V, round half up), clamped to the stack range (0 - 10 V of amplifier
  input = 0 - 100 V on the stack) and held for T; in closed loop by the IRC plugin, in open loop by this
  module with the same quantiser;
* ADC: y_k = Q(p(t_k) / s + n_k), p the sensor's displacement, n_k white noise of ``sensor.noise_rms``
  (1 nm); in closed loop the plugin's own measurement (its state), in open loop seeded numpy noise;
* measured displacement: s y_k minus the operating point; error = measured - reference;
* stack voltage: the drive plugin's state, per sample (:attr:`AxisTrace.stack_voltage`, at the end of
  each controller period) and its lowest and highest value over every physics step of the record,
  settling included (:attr:`ScanResult.stack_voltage_range_v`), beside the stack's rails
  (:attr:`ScanResult.stack_voltage_limits_v`). Under charge drive the amplifier's rails bound the charge,
  not the voltage: the stack voltage follows the charge through the dielectric hysteresis and can leave
  the rails (docs/drive.md, Remanence). Nothing clips it; :mod:`stagesim.scan.metrics` reports it.

Timeline: ``settle_s`` of settling, then N periods of the fast triangle. The input and the reference
are faded in with a raised cosine over the first period (``fade_in``), so the stage is not kicked from
rest; the metrics (:mod:`stagesim.scan.metrics`) use only the time after the settling time and the
first period, when the fade-in and the start transient are over. The default settling time is five
time constants 1 / (zeta omega) of the slowest mode that stands out in the loop actually simulated
(:func:`resonant_time_constant`; open plant: the first modes, tau = 15 ms, so 75 - 80 ms; IRC loop: the
damped first modes, tau = 0.6 ms, so 3 ms), rounded up to whole periods, so that the measured periods
are the periodic steady state that the paper measured.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field, replace

import mujoco
import mujoco.rollout
import numpy as np

from stagesim.converters import Quantiser
from stagesim.drive.assembly import DrivenModel, build_driven_model, check_controller, check_drive
from stagesim.exceptions import InputError
from stagesim.irc.closed_loop import discrete_closed_loop, simulated_loop_delay
from stagesim.plant import stage_plant
from stagesim.scan.feedforward import DEFAULT_BAND_HZ, Feedforward, invert_triangle, sampled_plant
from stagesim.scan.reference import ScanPattern, check_scan_axes, fade_in, scan_pattern
from stagesim.simulate import warning_counts
from stagesim.sweep import model_sweep

__all__ = ["AxisTrace", "ScanResult", "ScanSettings", "check_scan_model", "default_settle_s", "resolve_axes",
           "resonant_time_constant", "run_scan", "stage_travel_m", "MAX_SEED", "RESONANCE_BAND_HZ"]

_FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CHUNK_SAMPLES = 400

#: Largest sensor-noise seed: the IRC plugin takes seeds up to 2^53 (exact in floats and JSON); a scan
#: gives axis k's controller seed + k and, with measured trials, the learning trials seed + 1. With up to
#: 2 axes this is the limit; more axes lower it by one each (checked in run_scan).
MAX_SEED = 2**53 - 2

#: Band [Hz] searched for each axis's first resonance (the residual oscillation's centre).
RESONANCE_BAND_HZ = (100.0, 10e3)


@dataclass(frozen=True)
class ScanSettings:
    """What to scan and how (module notes).

    Attributes
    ----------
    frequency_hz : float
        Fast-axis triangle frequency f [Hz].
    range_m : float
        Peak-to-peak range [m] (paper: 15 um, Sec. V).
    axes : tuple of str
        Scanned axes by name: ``(a,)`` a single-axis triangle on a, ``(fast, slow)`` a raster
        (:mod:`stagesim.scan.reference`); ``()`` (default): the stage's first declared axis
        (:func:`run_scan` resolves it).
    controller : str
        ``open-loop``, ``open-loop+ff``, ``irc`` or ``irc+ff``.
    drive : str
        ``charge`` or ``voltage`` (:mod:`stagesim.scan.model`).
    hysteresis : bool
        False: the drive without its hysteresis operators (linear stack; for comparisons).
    periods : int
        Periods N of the fast triangle after settling (>= 2; the first is the transient).
    band_hz : float
        Upper edge of the inversion band [Hz] (paper: 5.4 kHz).
    rate_hz : float
        Controller / DAC / ADC rate [Hz] (paper: 40 kHz).
    settle_s : float or None
        Settling time before the N periods [s]; None: :func:`default_settle_s`.
    noise_rms : float or None
        Sensor noise, RMS [m]; None: the design's (1 nm).
    seed : int
        Sensor-noise seed.
    pose_rate_hz : float
        Rate of the recorded body poses [Hz].
    """

    frequency_hz: float
    range_m: float = 15e-6
    axes: tuple = ()
    controller: str = "irc+ff"
    drive: str = "charge"
    hysteresis: bool = True
    periods: int = 3
    band_hz: float = DEFAULT_BAND_HZ
    rate_hz: float = 40e3
    settle_s: float | None = None
    noise_rms: float | None = None
    seed: int = 0
    pose_rate_hz: float = 2000.0

    def validate(self) -> None:
        """InputError naming the first bad setting (the stage-dependent range check is in :func:`run_scan`)."""
        f = self.frequency_hz
        if not (isinstance(f, (int, float)) and math.isfinite(f) and f > 0):
            raise InputError("frequency_hz", f"must be a positive frequency, got {f!r} Hz")
        if not (math.isfinite(self.range_m) and self.range_m > 0):
            raise InputError("range_m", f"must be a positive peak-to-peak range, got {self.range_m!r} m")
        if self.axes != ():
            check_scan_axes(self.axes)
        check_controller(self.controller)
        check_drive(self.drive)
        if int(self.periods) != self.periods or self.periods < 2:
            raise InputError("periods", f"need at least 2 periods (the first is the transient), got {self.periods!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise InputError("rate_hz", f"must be a positive rate, got {self.rate_hz!r} Hz")
        if f >= 0.5 * self.rate_hz:
            raise InputError("frequency_hz", f"{f:g} Hz must be below the controller's Nyquist frequency "
                                             f"{0.5 * self.rate_hz:g} Hz")
        band_ok = math.isfinite(self.band_hz) and f <= self.band_hz < 0.5 * self.rate_hz
        if self.controller.endswith("+ff") and not band_ok:
            raise InputError("band_hz", f"the inversion band 0 - {self.band_hz!r} Hz must contain the scan frequency "
                                        f"{f:g} Hz and stay below the Nyquist frequency {0.5 * self.rate_hz:g} Hz")
        if self.settle_s is not None and not (math.isfinite(self.settle_s) and self.settle_s >= 0):
            raise InputError("settle_s", f"must be >= 0 s, got {self.settle_s!r} s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed <= MAX_SEED:
            raise InputError("seed", f"must be an integer from 0 to {MAX_SEED}, got {self.seed!r}")
        if not (math.isfinite(self.pose_rate_hz) and 0 < self.pose_rate_hz <= self.rate_hz):
            raise InputError("pose_rate_hz", f"must be in (0, {self.rate_hz:g}] Hz, got {self.pose_rate_hz!r} Hz")


@dataclass(frozen=True)
class AxisTrace:
    """Signals of one axis at the controller samples (all (nk,) float).

    Attributes
    ----------
    reference : ndarray
        Reference displacement about the operating point [m].
    measured : ndarray
        Sensor output (noise, ADC) as displacement about the operating point [m].
    position : ndarray
        True sensor displacement about the operating point, no noise [m].
    error : ndarray
        measured - reference [m].
    loop_reference : ndarray
        IRC loop reference w [sensor V] (NaN in open loop).
    controller_output : ndarray
        IRC output u_k before offset and DAC [V]; open loop: the command r before the DAC [V].
    amplifier_command : ndarray
        Amplifier input r after the DAC and limits [V].
    stack_voltage : ndarray
        Stack voltage [V], from the drive plugin's state.
    charge : ndarray
        Stack charge [C], from the drive plugin's state.
    effective_voltage : ndarray
        Displacement-producing voltage [V] after the hysteresis (the hysteresis state's output).
    current_limited : ndarray of bool
        The amplifier's current limit acted in the controller period ending at this sample.
    saturated : ndarray of bool
        DAC at its limit (stack at 0 or 100 V), ADC out of range or amplifier current-limited.
    """

    reference: np.ndarray
    measured: np.ndarray
    position: np.ndarray
    error: np.ndarray
    loop_reference: np.ndarray
    controller_output: np.ndarray
    amplifier_command: np.ndarray
    stack_voltage: np.ndarray
    charge: np.ndarray
    effective_voltage: np.ndarray
    current_limited: np.ndarray
    saturated: np.ndarray


@dataclass(frozen=True)
class ScanResult:
    """Time series of a simulated scan (computing only; plots and recordings use it).

    Attributes
    ----------
    settings : ScanSettings
        As run (``settle_s`` resolved).
    time : (nk,) float
        Controller sample times [s].
    axes : dict of str to AxisTrace
        Every axis of the stage, in its order (moving or holding).
    metric_mask : (nk,) bool
        Samples after settling and the first period (the metrics' window).
    settle_s, metrics_start_s : float
        End of settling, start of the metrics window [s].
    pattern : ScanPattern
        The scanned axes and their triangles.
    feedforward : dict of str to Feedforward
        Per moving axis, for the ``+ff`` controllers.
    operating_point_m : dict of str to float
        Sensor displacement at the operating point [m].
    resonance_hz : dict of str to float
        First resonance of each diagonal plant channel [Hz] (for the residual oscillation).
    pose_time : (np,) float
        Times of the body poses [s].
    body_names : tuple of str
        Body names, world first.
    xpos : (np, nbody, 3) float
        Body positions [m].
    xquat : (np, nbody, 4) float
        Body orientations (w, x, y, z).
    gains, feedthroughs : dict
        IRC K [1/s], D [1] per axis (closed loop).
    mujoco_warnings : dict
        Warning name -> count.
    steps : int
        Physics steps simulated.
    timestep : float
        Physics timestep [s].
    wall_s : float
        Wall time of the rollout [s].
    stack_voltage_range_v : dict of str to (float, float)
        Per axis, the lowest and highest stack voltage over every physics step, the initial state and the
        settling included [V].
    stack_voltage_limits_v : dict of str to (float, float)
        Per axis, its stack's ``voltage_min`` and ``voltage_max``, the amplifier's range in stack volts [V].
    """

    settings: ScanSettings
    time: np.ndarray
    axes: dict
    metric_mask: np.ndarray
    settle_s: float
    metrics_start_s: float
    pattern: ScanPattern
    feedforward: dict
    operating_point_m: dict
    resonance_hz: dict
    pose_time: np.ndarray = field(repr=False)
    body_names: tuple = field(repr=False)
    xpos: np.ndarray = field(repr=False)
    xquat: np.ndarray = field(repr=False)
    gains: dict = field(default_factory=dict)
    feedthroughs: dict = field(default_factory=dict)
    mujoco_warnings: dict = field(default_factory=dict)
    steps: int = 0
    timestep: float = 0.0
    wall_s: float = 0.0
    stack_voltage_range_v: dict = field(default_factory=dict)
    stack_voltage_limits_v: dict = field(default_factory=dict)

    @property
    def simulated_s(self) -> float:
        """Simulated time [s]."""
        return self.steps * self.timestep

    @property
    def saturated(self) -> bool:
        """True if any axis's DAC or ADC saturated."""
        return any(bool(np.any(tr.saturated)) for tr in self.axes.values())

    @property
    def harmonics_used(self) -> int | None:
        """Paper's harmonic count floor(band / f) of the fast axis, None without feedforward."""
        ff = self.feedforward.get(self.pattern.fast_axis)
        return None if ff is None else ff.harmonics_used


def stage_travel_m(stage, plant) -> dict:
    """Static travel of each axis over its stack's voltage range [m]: |G_ii(0)| s (V_max - V_min) / g_amp."""
    m = stage.model
    g = plant.dc_gain()
    out = {}
    for i, a in enumerate(plant.axes):
        aid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, stage.axis(a).actuator)
        lo, hi = m.actuator_ctrlrange[aid]
        out[a] = float(abs(g[i, i]) * plant.gains.sensor_gain * (hi - lo) / plant.gains.amplifier_gain)
    return out


def resolve_axes(settings: ScanSettings, axis_names) -> ScanSettings:
    """`settings` with its scanned axes resolved on a stage with `axis_names`: ``()`` becomes the first
    axis; InputError (``axes``) for a name the stage does not declare."""
    axes = tuple(settings.axes) or tuple(axis_names[:1])
    axes = check_scan_axes(axes)
    for a in axes:
        if a not in axis_names:
            raise InputError("axes", f"unknown axis {a!r}; the stage's axes are {', '.join(axis_names)}")
    return settings if axes == tuple(settings.axes) else replace(settings, axes=axes)


def resonant_time_constant(model, channels=None, threshold: float = 1.0) -> float:
    """Slowest decay time 1 / (zeta omega) of the modes that stand out in the diagonal channels [s].

    A pole lambda_i of the sampled model (modal residue r_i in channel H_jj) stands out when its
    resonant peak |r_i| / (1 - |lambda_i|) is at least `threshold` x |H_jj(1)| (0 dB over DC by
    default): the open plant's first modes (about 15 ms), but no mode of the IRC loop. Returns 0 when
    no mode qualifies.

    Parameters
    ----------
    model : SampledModel or DiscreteClosedLoop
        Sampled model with ``A``, ``B``, ``C``, ``period``, ``dc_gain()``.
    channels : tuple of int, optional
        Diagonal channels considered (default all).
    threshold : float
        Peak-over-DC ratio [1].

    Returns
    -------
    float
        -T / ln|lambda| of the slowest qualifying pole [s].
    """
    lam, V = np.linalg.eig(model.A)
    CV = model.C @ V
    VB = np.linalg.solve(V, model.B)
    dc = model.dc_gain()
    if channels is None:
        channels = range(dc.shape[0])
    mag = np.abs(lam)
    stable = (mag < 1.0) & (mag > 1e-12)
    tau = np.zeros_like(mag)
    tau[stable] = -model.period / np.log(mag[stable])
    out = 0.0
    for j in channels:
        peak = np.abs(CV[j, :] * VB[:, j]) / np.maximum(1.0 - mag, 1e-300)
        sel = stable & (peak >= threshold * abs(dc[j, j]))
        if np.any(sel):
            out = max(out, float(np.max(tau[sel])))
    return out


def default_settle_s(model, frequency_hz: float, time_constants: float = 5.0, channels=None) -> float:
    """Settling time: `time_constants` x :func:`resonant_time_constant`, rounded up to whole periods [s]."""
    tau = resonant_time_constant(model, channels)
    return math.ceil(time_constants * tau * frequency_hz - 1e-9) / frequency_hz


def run_scan(stage, settings: ScanSettings, *, plant=None, gains: dict | None = None,
             feedthroughs: dict | None = None, scan_model: DrivenModel | None = None,
             inputs: dict | None = None) -> ScanResult:
    """Simulate one triangular scan in MuJoCo (module notes).

    Parameters
    ----------
    stage : stagesim.stage.Stage
        The stage (a TOML design: the drive takes its parameters from it).
    settings : ScanSettings
        Scan, controller and drive; ``settings.axes`` names declared axes of the stage.
    plant : stagesim.plant.Plant, optional
        Its linear plant (computed if missing).
    gains, feedthroughs : float or dict of str to float, optional
        IRC K [1/s] and D [1] (every axis, or per axis); default designed from the plant (Sec. IV).
    scan_model : DrivenModel, optional
        A model from :func:`stagesim.drive.assembly.build_driven_model` for this controller and drive, to
        reuse across scans.
    inputs : dict of str to Feedforward, optional
        Per moving axis, the feedforward input to use instead of the model inversion (``+ff`` controllers only),
        e.g. one refined by measured trials (:mod:`stagesim.scan.iterative`).

    Returns
    -------
    ScanResult
        ``settings`` with the scanned axes and the settling time resolved.

    Raises
    ------
    InputError
        Bad settings, an axis the stage does not declare, or a range beyond an axis's travel.

    Examples
    --------
    >>> from stagesim.stage import load_stage                       # doctest: +SKIP
    >>> result = run_scan(load_stage("models/yong2009.toml"),
    ...                   ScanSettings(frequency_hz=200.0))          # doctest: +SKIP
    >>> scan_metrics(result).rms_error_m                            # doctest: +SKIP
    """
    settings.validate()
    if plant is None:
        plant = stage_plant(stage)
    names = plant.axes
    settings = resolve_axes(settings, names)
    if settings.seed + len(names) - 1 > MAX_SEED + 1:
        raise InputError("seed", f"must be at most {MAX_SEED + 2 - len(names)} for {len(names)} axes "
                                 f"(axis k's controller uses seed + k), got {settings.seed}")
    travel = stage_travel_m(stage, plant)
    moving = settings.axes
    for a in moving:
        if settings.range_m > travel[a] * (1 + 1e-9):
            raise InputError("range_m", f"{settings.range_m:.4g} m exceeds the {a} travel of the stage, "
                                        f"{travel[a]:.4g} m over the stack's voltage range")
    if scan_model is None:
        scan_model = build_driven_model(stage, settings.controller, settings.drive, hysteresis=settings.hysteresis,
                                        plant=plant, gains=gains, feedthroughs=feedthroughs,
                                        rate_hz=settings.rate_hz, noise_rms=settings.noise_rms, seed=settings.seed)
    else:
        check_scan_model(scan_model, settings)
    sm = scan_model
    _check_inputs(inputs, sm, settings, moving)
    model = sm.model
    T = 1.0 / sm.rate_hz
    f = float(settings.frequency_hz)
    sg = sm.sensor_gain

    # The linear model whose input the controller shapes: closed loop w -> y, or the sampled plant r -> y.
    # The loop as MuJoCo simulates it has an effective input delay of half a physics step.
    if sm.closed_loop:
        lin = discrete_closed_loop(plant, sm.gains, sm.feedthroughs, sm.rate_hz,
                                   input_delay=simulated_loop_delay(model.opt.timestep))
    else:
        lin = sampled_plant(plant, sm.rate_hz)
    settle = settings.settle_s
    if settle is None:
        settle = default_settle_s(lin, f)
    summary = model_sweep(plant, *RESONANCE_BAND_HZ, 400).summary
    resonance = {a: float(summary.axes[a].resonance_hz) for a in names}

    pattern = scan_pattern(settings.axes, f, settings.range_m, int(settings.periods), settle)
    duration = settle + settings.periods / f
    nk = int(math.ceil(duration * sm.rate_hz - 1e-9))
    tk = np.arange(nk) * T
    envelope = fade_in(tk, 0.0, 1.0 / f)
    dc = lin.dc_gain()

    reference = {a: np.zeros(nk) for a in names}
    delta = {a: np.zeros(nk) for a in names}
    feedforward: dict[str, Feedforward] = {}
    for i, a in enumerate(names):
        tri = pattern.triangles.get(a)
        if tri is None:
            continue
        reference[a] = envelope * tri.value(tk)
        if sm.feedforward:
            ff = (inputs or {}).get(a) or invert_triangle(tri, lin, i, sg, settings.band_hz)
            feedforward[a] = ff
            delta[a] = envelope * ff.signal.value(tk)
        else:
            delta[a] = reference[a] / (sg * dc[i, i])

    steps = sm.steps_per_sample
    nstep = nk * steps
    h = model.opt.timestep
    dac = Quantiser.make(sm.dac_bits, sm.dac_range)
    q_dac = dac.lsb
    dac_hi = {a: min(sm.output_limits[a][1], sm.dac_range - q_dac) + 0.5 * q_dac for a in names}
    dac_lo = {a: max(sm.output_limits[a][0], -sm.dac_range) - 0.5 * q_dac for a in names}
    ids = sm.actuator_ids

    # Per-sample plant or loop inputs.
    if sm.closed_loop:
        w = {a: sm.operating_point_m[a] / sg + delta[a] for a in names}
        r_cmd = None
    else:
        w = None
        r_cmd = {a: sm.bias_r[a] + delta[a] for a in names}
        r_dac = {a: np.clip(dac.array(r_cmd[a]), *sm.output_limits[a]) for a in names}

    pose_every = max(1, int(round(1.0 / (settings.pose_rate_hz * h))))
    nq = model.nq
    pose_rows, pose_t = [sm.initial_state[None, 1:1 + nq].copy()], [np.zeros(1)]
    pos = {a: np.empty(nk) for a in names}
    plug = {a: np.empty((nk, 7)) for a in names} if sm.closed_loop else None
    # Drive state per sample: voltage, charge, effective voltage, amplifier input r.
    drv = {a: np.empty((nk, 4)) for a in names}
    # Lowest and highest stack voltage over every physics step, from the initial state on.
    v_lo = {a: float(sm.initial_state[sm.drive_state_index[a] + 1]) for a in names}
    v_hi = dict(v_lo)
    nstate = mujoco.mj_stateSize(model, _FULL)
    chunk = _CHUNK_SAMPLES * steps
    data = mujoco.MjData(model)
    state = sm.initial_state.copy()
    state_buf = np.empty((1, chunk, nstate))
    sens_buf = np.empty((1, chunk, model.nsensordata))
    # Every actuator starts from its operating value; the axes' inputs are written per chunk.
    ctrl = np.tile(sm.base_ctrl, (1, chunk, 1))
    t0 = _time.perf_counter()
    for start in range(0, nstep, chunk):
        n = min(chunk, nstep - start)
        k0 = start // steps
        k1 = k0 + n // steps
        for a in names:
            src = w[a] if sm.closed_loop else sm.ctrl_per_r * r_dac[a]
            ctrl[0, :n, ids[a]] = np.repeat(src[k0:k1], steps)
        if n < chunk:
            # rollout writes only into C-contiguous output arrays (a slice [:, :n] is one here only
            # because the leading dimension is 1): give the last, shorter chunk arrays of its own.
            state_buf = np.empty((1, n, nstate))
            sens_buf = np.empty((1, n, model.nsensordata))
            ctrl = np.ascontiguousarray(ctrl[:, :n])
        mujoco.rollout.rollout(model, data, state, ctrl[:, :n], nstep=n, state=state_buf, sensordata=sens_buf)
        state = state_buf[0, n - 1].copy()
        rows = np.arange(0, n, steps)
        for a in names:
            # sensordata[j] is evaluated at the start of step j (time t_j); the plugin's sample k is taken
            # at the end of step j = k * steps from that sensordata, and is in the state after step j.
            pos[a][k0:k1] = sens_buf[0, rows, sm.sensor_adr[a]]
            if sm.closed_loop:
                idx = sm.plugin_state_index[a]
                plug[a][k0:k1] = state_buf[0, rows, idx:idx + 7]
            # The drive at the end of each controller period, just before the next DAC update.
            di = sm.drive_state_index[a]
            drv[a][k0:k1] = state_buf[0, rows + steps - 1][:, [di + 1, di + 2, di + 4, di + 0]]
            v_lo[a] = min(v_lo[a], float(np.min(state_buf[0, :n, di + 1])))
            v_hi[a] = max(v_hi[a], float(np.max(state_buf[0, :n, di + 1])))
        # Poses at t = j / pose_rate (the state after step n is at time (n + 1) h).
        prow = np.arange((pose_every - 1 - start) % pose_every, n, pose_every)
        pose_rows.append(state_buf[0, prow, 1:1 + nq].copy())
        pose_t.append(state_buf[0, prow, 0].copy())
    wall = _time.perf_counter() - t0

    # Body poses from the recorded qpos (forward kinematics only).
    qpos = np.concatenate(pose_rows)
    xpos = np.empty((len(qpos), model.nbody, 3))
    xquat = np.empty((len(qpos), model.nbody, 4))
    kin = mujoco.MjData(model)
    for j, q in enumerate(qpos):
        kin.qpos[:] = q
        mujoco.mj_kinematics(model, kin)
        xpos[j] = kin.xpos
        xquat[j] = kin.xquat
    body_names = tuple(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or "" for b in range(model.nbody))

    axes = {}
    rng = np.random.default_rng(settings.seed)
    adc = Quantiser.make(sm.adc_bits, sm.adc_range)
    for a in names:
        p = pos[a]
        if sm.closed_loop:
            st = plug[a]
            if np.any(st[:, 2] != np.arange(nk)):
                raise InputError("rate_hz", "controller samples are not aligned with the physics steps")
            y = st[:, 4]
            u = st[:, 6]
            r = st[:, 1]
            loop_ref = st[:, 5]
            pre_dac = u + sm.bias_r[a]
            y_volts = y  # quantised already; ADC range check on the noiseless signal below
        else:
            noise = rng.standard_normal(nk) * (sm.noise_rms / sg)
            y = adc.array(p / sg + noise)
            u = r_cmd[a]
            r = r_dac[a]
            loop_ref = np.full(nk, np.nan)
            pre_dac = u
            y_volts = y
        adc_sat = np.abs(p / sg) >= sm.adc_range - 0.5 * adc.lsb
        dac_sat = (pre_dac > dac_hi[a]) | (pre_dac < dac_lo[a])
        current_limited = _amplifier_lagging(sm.drive_configs[a], drv[a])
        op = sm.operating_point_m[a]
        measured = y_volts * sg - op
        axes[a] = AxisTrace(reference=reference[a], measured=measured, position=p - op,
                            error=measured - reference[a], loop_reference=loop_ref, controller_output=u,
                            amplifier_command=r, stack_voltage=drv[a][:, 0], charge=drv[a][:, 1],
                            effective_voltage=drv[a][:, 2], current_limited=current_limited,
                            saturated=adc_sat | dac_sat | current_limited)

    metrics_start = settle + 1.0 / f
    mask = tk >= metrics_start - 0.5 * T
    resolved = replace(settings, settle_s=float(settle)) if settings.settle_s is None else settings
    return ScanResult(settings=resolved, time=tk, axes=axes, metric_mask=mask, settle_s=float(settle),
                      metrics_start_s=float(metrics_start), pattern=pattern, feedforward=feedforward,
                      operating_point_m=dict(sm.operating_point_m), resonance_hz=resonance,
                      pose_time=np.concatenate(pose_t), body_names=body_names,
                      xpos=xpos, xquat=xquat, gains=dict(sm.gains), feedthroughs=dict(sm.feedthroughs),
                      mujoco_warnings=warning_counts(data), steps=int(nstep), timestep=float(h), wall_s=float(wall),
                      stack_voltage_range_v={a: (v_lo[a], v_hi[a]) for a in names},
                      stack_voltage_limits_v={a: (float(sm.drive_configs[a].voltage_min),
                                                  float(sm.drive_configs[a].voltage_max)) for a in names})


def check_scan_model(scan_model: DrivenModel, settings: ScanSettings) -> None:
    """InputError unless `scan_model` was built for these settings (controller, drive, rate, hysteresis)."""
    built = (scan_model.controller, scan_model.drive, float(scan_model.rate_hz), scan_model.hysteresis)
    asked = (settings.controller, settings.drive, float(settings.rate_hz), bool(settings.hysteresis))
    if built != asked:
        def txt(c, d, r, h):
            return f"{c}/{d} at {r:g} Hz{'' if h else ' without hysteresis'}"

        raise InputError("scan_model", f"built for {txt(*built)}, the settings ask for {txt(*asked)}")


def _check_inputs(inputs, sm: DrivenModel, settings: ScanSettings, moving) -> None:
    """InputError unless every feedforward override fits the scan: a ``+ff`` controller, the axis of a
    single-axis scan, the scan's frequency, harmonics below the Nyquist frequency."""
    if not inputs:
        return
    if not sm.feedforward:
        raise InputError("inputs", f"feedforward inputs given, but controller {sm.controller!r} has no feedforward")
    for a, ff in inputs.items():
        if a not in moving or len(moving) > 1:
            raise InputError("inputs", f"a feedforward for axis {a!r}, but the scan moves {', '.join(moving)} "
                                       "(overrides need a single-axis scan of that axis)")
        f = ff.signal.frequency_hz
        if not math.isclose(f, settings.frequency_hz, rel_tol=1e-12):
            raise InputError("inputs", f"the {a} feedforward is for {f:g} Hz, the scan runs at "
                                       f"{settings.frequency_hz:g} Hz")
        top = float(np.max(ff.signal.orders, initial=0)) * f
        if top >= 0.5 * settings.rate_hz:
            raise InputError("inputs", f"the {a} feedforward has a harmonic at {top:g} Hz, above the controller's "
                                       f"Nyquist frequency {0.5 * settings.rate_hz:g} Hz")


def _amplifier_lagging(config, drive: np.ndarray) -> np.ndarray:
    """Samples at which the current-limited amplifier has not reached its command (saturation).

    Between two DAC updates the amplifier slews at its current limit towards the new target, which is
    the normal smoothing of the DAC staircase when it catches up within the period. The waveform is
    saturated when it has not: at the end of the period (the sample, `drive` rows: voltage, charge,
    effective voltage, r) the charge (charge drive) or voltage (voltage drive) still differs from the
    rail-clamped target g r. Tolerance: 1e-9 of the full range (round-off of the slew steps).
    """
    v, q, r = drive[:, 0], drive[:, 1], drive[:, 3]
    if config.drive == "charge":
        lo, hi = config.capacitance * config.voltage_min, config.capacitance * config.voltage_max
        target, actual = np.clip(config.charge_gain * r, lo, hi), q
    else:
        lo, hi = config.voltage_min, config.voltage_max
        target, actual = np.clip(config.voltage_gain * r, lo, hi), v
    return np.abs(actual - target) > 1e-9 * (hi - lo)
