"""Put the compiled IRC controller (MuJoCo plugin ``stagesim.irc``) on the axes of a stage model.

:func:`compile_with_irc` turns the motor actuator ``<axis>_piezo`` of a stage spec into a
``stagesim.irc`` plugin actuator (same name, joint and gear; one plugin instance ``<axis>_irc`` per
axis) and compiles. Its ``ctrl`` becomes the loop reference w in sensor volts (Yong et al. 2009,
Fig. 12a), and the actuator force the plant's stack voltage ``amplifier_gain * r``.
:func:`irc_state` reads an axis's controller state back from ``MjData``. :class:`IrcCallback` runs
the same law in Python as a ``mujoco.set_mjcb_control`` callback (for comparison and benchmarks).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import mujoco

from stagesim import plugins
from stagesim.irc.law import IrcConfig, IrcLaw
from stagesim.exceptions import ModelError

__all__ = [
    "IrcCallback", "IrcState", "STATE_SIZE", "actuator_name", "callback_model", "compile_with_irc",
    "instance_name", "irc_spec", "irc_state", "stage_irc_config",
]

#: Number of mjtNum of plugin state per instance (layout: :class:`IrcState`, plugin README).
STATE_SIZE = 7


def actuator_name(axis: str) -> str:
    """Name of the piezo actuator of `axis` in a stage model (``x`` -> ``x_piezo``)."""
    return f"{axis}_piezo"


def instance_name(axis: str) -> str:
    """Name of the IRC plugin instance of `axis` (``x`` -> ``x_irc``)."""
    return f"{axis}_irc"


def stage_irc_config(design, **overrides) -> IrcConfig:
    """IrcConfig with the sensor and amplifier gains of a stage design.

    Parameters
    ----------
    design : stagesim.design.StageDesign
        Supplies ``sensor.gain`` [m/V] and ``charge_amplifier.voltage_gain`` [V/V].
    **overrides
        Any other :class:`IrcConfig` field (gain [1/s], feedthrough [1], rate [Hz], ...).

    Returns
    -------
    IrcConfig
    """
    base = IrcConfig(sensor_gain=design.sensor.gain,
                     amplifier_gain=design.charge_amplifier.voltage_gain)
    return replace(base, **overrides)


def _per_axis(configs: IrcConfig | Mapping[str, IrcConfig], axes) -> dict[str, IrcConfig]:
    if isinstance(configs, IrcConfig):
        return {axis: configs for axis in axes}
    return dict(configs)


def irc_spec(spec: mujoco.MjSpec, configs: IrcConfig | Mapping[str, IrcConfig],
             axes: tuple[str, ...] = ("x", "y")) -> mujoco.MjSpec:
    """Copy of a stage spec whose piezo actuators are driven by ``stagesim.irc``.

    Parameters
    ----------
    spec : mujoco.MjSpec
        Stage spec with motor actuators ``<axis>_piezo`` and sensors ``<axis>_sensor_pos``; not
        modified.
    configs : IrcConfig or mapping of str to IrcConfig
        One configuration for every axis in `axes`, or one per axis name (only those axes get a
        controller). ``sensor=None`` means ``<axis>_sensor_pos``.
    axes : tuple of str
        Axes that get a controller when `configs` is a single IrcConfig.

    Returns
    -------
    mujoco.MjSpec
        The copy. Each converted actuator keeps its name, joint and gear [N/V], loses its native
        gain, bias and dynamics (the plugin writes ``actuator_force`` = stack volts) and its ctrl
        range (ctrl is the reference in sensor volts, unlimited).

    Raises
    ------
    ModelError
        An axis has no actuator ``<axis>_piezo``.
    """
    plugins.load()
    out = spec.copy()
    out.activate_plugin(plugins.IRC_PLUGIN_NAME)
    for axis, config in _per_axis(configs, axes).items():
        if config.sensor is None:
            config = replace(config, sensor=f"{axis}_sensor_pos")
        try:
            act = out.actuator(actuator_name(axis))
        except (KeyError, ValueError) as err:
            raise ModelError(f"axis {axis!r}: the stage has no actuator {actuator_name(axis)!r}") from err
        if act is None:
            raise ModelError(f"axis {axis!r}: the stage has no actuator {actuator_name(axis)!r}")
        instance = out.add_plugin(name=instance_name(axis), plugin_name=plugins.IRC_PLUGIN_NAME,
                                  active=True)
        instance.config = config.plugin_config()
        # Same name, transmission (target joint) and gear; plain force actuator driven by the plugin.
        act.dyntype = mujoco.mjtDyn.mjDYN_NONE
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_NONE
        act.gainprm = [1.0] + [0.0] * (len(act.gainprm) - 1)
        act.biasprm = [0.0] * len(act.biasprm)
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
        act.plugin = instance
    return out


def compile_with_irc(spec: mujoco.MjSpec, configs: IrcConfig | Mapping[str, IrcConfig],
                     axes: tuple[str, ...] = ("x", "y")) -> mujoco.MjModel:
    """Compile a stage spec with the IRC plugin on its axes (see :func:`irc_spec`).

    Parameters
    ----------
    spec : mujoco.MjSpec
        Stage spec (not modified).
    configs : IrcConfig or mapping of str to IrcConfig
        Controller configuration(s), see :func:`irc_spec`.
    axes : tuple of str
        Axes with a controller when `configs` is a single IrcConfig.

    Returns
    -------
    mujoco.MjModel

    Raises
    ------
    ModelError
        The plugin rejected a configuration (the message names the instance, key, value and unit,
        e.g. ``config 'rate' = '-1' [Hz] must be > 0``) or the model did not compile.
    stagesim.plugins.PluginLoadError
        The plugin library is missing or built for another MuJoCo version.
    """
    modified = irc_spec(spec, configs, axes)
    try:
        return modified.compile()
    except ValueError as err:
        reason = plugins.last_error()
        if reason and "plugin->init failed" in str(err):
            raise ModelError(reason) from err
        raise ModelError(f"cannot compile the stage with the IRC plugin: {err}") from err


@dataclass(frozen=True)
class IrcState:
    """Plugin state of one axis (``MjData.plugin_state`` at the instance's address).

    Attributes
    ----------
    x : float
        Integrator state x_{k+1} after the last sample [V].
    r_held : float
        Amplifier input r held by the DAC [V]; actuator force = amplifier_gain * r_held [stack V].
    last_sample_index : float
        Index k = floor((t_prev + h/2) rate) of the last sample, -1 before the first.
    n_samples : float
        Samples taken since reset.
    y_quantised : float
        Quantised measurement of the last sample [sensor V].
    reference : float
        Reference w of the last sample (the actuator's ctrl) [sensor V].
    output : float
        Controller output u_k = x_k of the last sample, before offset and DAC [V].
    """

    x: float
    r_held: float
    last_sample_index: float
    n_samples: float
    y_quantised: float
    reference: float
    output: float


def irc_state(model: mujoco.MjModel, data: mujoco.MjData, axis: str) -> IrcState:
    """Read the IRC plugin state of `axis`.

    Parameters
    ----------
    model : mujoco.MjModel
        Model compiled by :func:`compile_with_irc`.
    data : mujoco.MjData
        Its data.
    axis : str
        Axis name (``x`` or ``y``).

    Returns
    -------
    IrcState

    Raises
    ------
    ModelError
        The axis has no IRC plugin instance.
    """
    try:
        adr, _ = plugins.instance_state_address(model, instance_name(axis))
    except ModelError:
        raise ModelError(f"axis {axis!r}: the model has no IRC plugin instance {instance_name(axis)!r}") from None
    values = [float(v) for v in data.plugin_state[adr:adr + STATE_SIZE]]
    return IrcState(*values)


def callback_model(spec: mujoco.MjSpec, axes: tuple[str, ...] = ("x", "y")) -> mujoco.MjModel:
    """Compile a stage spec for :class:`IrcCallback`: piezo motors with unlimited ctrl.

    Parameters
    ----------
    spec : mujoco.MjSpec
        Stage spec (not modified).
    axes : tuple of str
        Axes whose ``<axis>_piezo`` loses its ctrl range (the callback writes stack volts, which may be
        negative like the plugin's force).

    Returns
    -------
    mujoco.MjModel
    """
    out = spec.copy()
    for axis in axes:
        out.actuator(actuator_name(axis)).ctrllimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return out.compile()


class IrcCallback:
    """The ``stagesim.irc`` law as a Python ``mjcb_control`` callback, step for step.

    Writes ``ctrl = amplifier_gain * r_held`` [stack V] of each axis's motor ``<axis>_piezo``, whose
    gain is 1, so the force equals the plugin's. At the start of step n (``d.time`` = t_n) it first
    takes the sample the plugin's ``advance`` takes at the end of step n-1 (position and reference of
    step n-1, time t_n), so on a model from :func:`callback_model` the trajectory is bit-identical to
    the plugin's. Assumes one ``mj_forward`` per ``mj_step`` (Euler or implicit integrators, not RK4).

    Parameters
    ----------
    model : mujoco.MjModel
        Stage model with motor actuators ``<axis>_piezo`` and sensors ``<axis>_sensor_pos``.
    configs : IrcConfig or mapping of str to IrcConfig
        As for :func:`compile_with_irc`.
    axes : tuple of str
        Axes under control when `configs` is a single IrcConfig.

    Attributes
    ----------
    reference : dict of str to float
        Reference w of each axis [sensor V] (the plugin actuator's ctrl); set it between steps.
    laws : dict of str to IrcLaw
        Controller state of each axis.

    Examples
    --------
    >>> cb = IrcCallback(model, IrcConfig())          # doctest: +SKIP
    >>> mujoco.set_mjcb_control(cb)                    # doctest: +SKIP
    >>> mujoco.mj_step(model, data, nstep=1000)        # doctest: +SKIP
    >>> mujoco.set_mjcb_control(None)                  # doctest: +SKIP
    """

    def __init__(self, model: mujoco.MjModel,
                 configs: IrcConfig | Mapping[str, IrcConfig], axes: tuple[str, ...] = ("x", "y")):
        self.laws: dict[str, IrcLaw] = {}
        self.reference: dict[str, float] = {}
        self._io: list[tuple[str, IrcLaw, int, int]] = []
        self._previous: dict[str, tuple[float, float] | None] = {}
        for axis, config in _per_axis(configs, axes).items():
            if config.sensor is None:
                config = replace(config, sensor=f"{axis}_sensor_pos")
            sensor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, config.sensor)
            act = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, actuator_name(axis))
            if sensor < 0 or act < 0:
                raise ModelError(f"axis {axis!r}: the model has no sensor {config.sensor!r} or "
                                 f"actuator {actuator_name(axis)!r}")
            law = IrcLaw(config)
            self.laws[axis] = law
            self.reference[axis] = 0.0
            self._previous[axis] = None
            self._io.append((axis, law, int(model.sensor_adr[sensor]) + config.component, act))

    def reset(self) -> None:
        """Back to the state after ``mj_resetData`` (keeps the references)."""
        for axis, law, _, _ in self._io:
            law.reset()
            self._previous[axis] = None

    def __call__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        h = model.opt.timestep
        sensordata = data.sensordata
        ctrl = data.ctrl
        for axis, law, adr, act in self._io:
            previous = self._previous[axis]
            if previous is not None:
                law.advance(data.time, h, previous[0], previous[1])
            self._previous[axis] = (float(sensordata[adr]), self.reference[axis])
            ctrl[act] = law.force()
