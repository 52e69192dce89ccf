"""Tracking metrics of a simulated scan, as Yong et al. 2009 report them (Sec. V, Tables III and IV).

Window: the samples after the settling time and the first period (:attr:`ScanResult.metric_mask`).
Per moving axis, with e = measured - reference (the sensor's view, noise and ADC included, like the
paper's measurement):

* central range: samples whose reference lies in the middle `central_fraction` (90 %) of its span,
  |ref| <= 0.45 R, i.e. 13.5 um of a 15 um scan ("90 % of the scanning range (13.5 um)"): the
  turn-arounds are excluded;
* ``rms_error_m``, ``max_error_m``: RMS and largest |e| over the central range [m];
* ``rms_error_percent``: 100 x RMS / (0.9 R), the paper's Table IV for IRC + feedforward (its
  open-loop row divides by the full 15 um instead, ``rms_error_percent_full_range``);
* ``residual_oscillation_m``: RMS of e band-passed around the first resonance f_r of the axis
  (4th-order Butterworth, zero phase, f_r / 1.5 - 1.5 f_r) over the whole window (turn-arounds
  included): the ringing of Fig. 10, apart from the slow tracking error;
* ``cross_axis_error_m``: the largest, over the axes that do not scan, RMS of an axis's measured motion
  about its operating point over the fast axis's central range (``cross_axis_errors_m`` per axis); None
  when no axis holds (a one-axis stage, or a raster of both axes of an XY stage).

Per axis of the stage, moving or holding, over the whole record (settling included, every physics step):

* ``stack_voltage_min_v``, ``stack_voltage_max_v``: the lowest and highest stack voltage [V]
  (:attr:`ScanResult.stack_voltage_range_v`), beside ``stack_voltage_limits_v``, the stack's
  ``voltage_min`` and ``voltage_max`` (the amplifier's range in stack volts);
* ``voltage_out_of_range_axes``: the axes whose stack voltage left [voltage_min, voltage_max] by more than
  :data:`VOLTAGE_TOLERANCE` of the span. Under charge drive the rails bound the charge and the voltage can
  pass them (docs/drive.md, Remanence); this is a report, the simulation does not clip the voltage.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from stagesim.exceptions import InputError

__all__ = ["AxisMetrics", "ScanMetrics", "residual_oscillation", "scan_metrics", "voltage_out_of_range",
           "VOLTAGE_TOLERANCE"]

#: Band of the residual oscillation around the first resonance f_r: [f_r / 1.5, 1.5 f_r].
RESONANCE_BAND_FACTOR = 1.5

#: A stack voltage beyond its rail by more than this fraction of the span (voltage_max - voltage_min) is
#: out of range: round-off of the drive law's steps stays far below it [1].
VOLTAGE_TOLERANCE = 1e-9


@dataclass(frozen=True)
class AxisMetrics:
    """Tracking metrics of one moving axis (module notes).

    Attributes
    ----------
    rms_error_m, max_error_m : float
        Over the central range [m].
    rms_error_percent : float
        RMS / central span [%].
    rms_error_percent_full_range : float
        RMS / full range [%].
    residual_oscillation_m : float
        RMS of the band-passed error [m].
    central_span_m : float
        central_fraction x range [m].
    samples : int
        Samples in the central range.
    """

    rms_error_m: float
    max_error_m: float
    rms_error_percent: float
    rms_error_percent_full_range: float
    residual_oscillation_m: float
    central_span_m: float
    samples: int

    def to_json(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True)
class ScanMetrics:
    """Metrics of a scan: per moving axis, the fast axis's at the top level.

    Attributes
    ----------
    axes : dict of str to AxisMetrics
        Moving axes.
    fast_axis : str
        The axis whose metrics are the scan's.
    cross_axis_error_m : float or None
        Largest RMS motion of an axis that does not scan [m]; None when every axis scans.
    saturated : bool
        A DAC or ADC saturated anywhere in the record.
    cross_axis_errors_m : dict of str to float
        RMS motion of each axis that does not scan [m].
    stack_voltage_min_v, stack_voltage_max_v : dict of str to float
        Per axis of the stage, the lowest and highest stack voltage of the record [V].
    stack_voltage_limits_v : dict of str to (float, float)
        Per axis, its stack's voltage_min and voltage_max [V].
    voltage_out_of_range_axes : list of str
        Axes whose stack voltage left its limits (:func:`voltage_out_of_range`).
    """

    axes: dict
    fast_axis: str
    cross_axis_error_m: float | None
    saturated: bool
    cross_axis_errors_m: dict = field(default_factory=dict)
    stack_voltage_min_v: dict = field(default_factory=dict)
    stack_voltage_max_v: dict = field(default_factory=dict)
    stack_voltage_limits_v: dict = field(default_factory=dict)
    voltage_out_of_range_axes: list = field(default_factory=list)

    @property
    def voltage_out_of_range(self) -> bool:
        """True if any axis's stack voltage left its stack's [voltage_min, voltage_max]."""
        return bool(self.voltage_out_of_range_axes)

    @property
    def rms_error_m(self) -> float:
        return self.axes[self.fast_axis].rms_error_m

    @property
    def max_error_m(self) -> float:
        return self.axes[self.fast_axis].max_error_m

    @property
    def rms_error_percent(self) -> float:
        return self.axes[self.fast_axis].rms_error_percent

    @property
    def residual_oscillation_m(self) -> float:
        return self.axes[self.fast_axis].residual_oscillation_m


def residual_oscillation(error: np.ndarray, rate_hz: float, resonance_hz: float,
                         factor: float = RESONANCE_BAND_FACTOR) -> float:
    """RMS of `error` band-passed to [f_r / factor, f_r factor] (Butterworth, 4th order, zero phase).

    Parameters
    ----------
    error : (n,) float
        Contiguous, uniformly sampled error [m].
    rate_hz : float
        Its sampling rate [Hz].
    resonance_hz : float
        Centre f_r [Hz].
    factor : float
        Band edges f_r / factor and f_r factor.

    Returns
    -------
    float
        RMS [m].
    """
    lo, hi = resonance_hz / factor, resonance_hz * factor
    if not hi < 0.5 * rate_hz:
        raise InputError("resonance_hz", f"band {lo:g} - {hi:g} Hz must lie below the Nyquist frequency "
                                         f"{0.5 * rate_hz:g} Hz")
    sos = signal.butter(4, [lo, hi], btype="bandpass", fs=rate_hz, output="sos")
    error = np.asarray(error, dtype=float)
    if error.size < 2:
        return float("nan")
    # scipy's default edge padding (27 samples here), shortened for records of few samples.
    padlen = min(3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())), error.size - 1)
    return float(np.sqrt(np.mean(signal.sosfiltfilt(sos, error, padlen=padlen) ** 2)))


def voltage_out_of_range(ranges_v: dict, limits_v: dict, tolerance: float = VOLTAGE_TOLERANCE) -> list[str]:
    """Axes whose stack voltage range leaves its limits.

    Parameters
    ----------
    ranges_v : dict of str to (float, float)
        Per axis, the lowest and highest stack voltage reached [V].
    limits_v : dict of str to (float, float)
        Per axis, voltage_min and voltage_max of its stack [V].
    tolerance : float
        Allowance beyond a limit, as a fraction of the span voltage_max - voltage_min [1].

    Returns
    -------
    list of str
        The axes of `ranges_v`, in its order, with min < voltage_min - tol or max > voltage_max + tol.
    """
    out = []
    for a, (lo, hi) in ranges_v.items():
        vmin, vmax = limits_v[a]
        tol = tolerance * (vmax - vmin)
        if lo < vmin - tol or hi > vmax + tol:
            out.append(a)
    return out


def scan_metrics(result, central_fraction: float = 0.9) -> ScanMetrics:
    """Metrics of a :class:`stagesim.scan.rollout.ScanResult` (module notes).

    Parameters
    ----------
    result : ScanResult
        The scan.
    central_fraction : float
        Fraction of the span kept around the centre (paper: 0.9).

    Returns
    -------
    ScanMetrics
    """
    if not 0 < central_fraction <= 1:
        raise InputError("central_fraction", f"must be in (0, 1], got {central_fraction!r}")
    window = result.metric_mask
    rate = 1.0 / (result.time[1] - result.time[0])
    out = {}
    central = {}
    for a, tri in result.pattern.triangles.items():
        tr = result.axes[a]
        half = 0.5 * central_fraction * tri.range_m
        sel = window & (np.abs(tr.reference) <= half * (1 + 1e-12))
        central[a] = sel
        e = tr.error[sel]
        if e.size == 0:
            raise InputError("periods", "no sample of the central range in the metrics window")
        rms = float(np.sqrt(np.mean(e ** 2)))
        out[a] = AxisMetrics(rms_error_m=rms, max_error_m=float(np.max(np.abs(e))),
                             rms_error_percent=100.0 * rms / (central_fraction * tri.range_m),
                             rms_error_percent_full_range=100.0 * rms / tri.range_m,
                             residual_oscillation_m=residual_oscillation(tr.error[window], rate,
                                                                         result.resonance_hz[a]),
                             central_span_m=float(central_fraction * tri.range_m), samples=int(e.size))
    fast = result.pattern.fast_axis
    errors = {a: float(np.sqrt(np.mean(tr.measured[central[fast]] ** 2)))
              for a, tr in result.axes.items() if a not in result.pattern.triangles}
    cross = max(errors.values()) if errors else None
    ranges, limits = result.stack_voltage_range_v, result.stack_voltage_limits_v
    return ScanMetrics(axes=out, fast_axis=fast, cross_axis_error_m=cross, saturated=result.saturated,
                       cross_axis_errors_m=errors,
                       stack_voltage_min_v={a: float(lo) for a, (lo, _) in ranges.items()},
                       stack_voltage_max_v={a: float(hi) for a, (_, hi) in ranges.items()},
                       stack_voltage_limits_v={a: (float(lo), float(hi)) for a, (lo, hi) in limits.items()},
                       voltage_out_of_range_axes=voltage_out_of_range(ranges, limits))
