"""Frequency-response data of the N x N stage plant: container, summary metrics, CSV files.

Channels. A stage with axes a_1 .. a_N has N x N channels; the response of the output of axis ``o``
(its sensor, y_o) to the input of axis ``i`` (its amplifier, r_i) is the channel named ``"o:i"``
(:func:`channel_name`), stored at ``response[:, O, I]`` with O, I the axes' positions (index order:
frequency, output, input). For the paper's XY stage, ``"y:x"`` is G_yx of Fig. 7, the response of y_y to
r_x. The separator works for axis names of any length and needs no quoting on a command line. Channels
are listed input by input (:func:`channel_names`: ``x:x``, ``y:x``, ``x:y``, ``y:y``).

Summary definitions (docs/cli.md, "sweep"):

* **resonance** of axis i: the dominant resonance, the highest peak of |G_ii| in the band among those that
  stand at least ``PEAK_PROMINENCE_DB`` above their surroundings (the paper's "first dominant mode"),
  refined between grid points (by the continuous model when one is given, else by a parabola through the
  three points around the peak in (log f, dB));
* **DC gain**: G_ii(0) when the exact zero-frequency gain is known (model method), else the power mean of
  |G_ii| over the low-frequency band f <= ``LOW_BAND_FRACTION`` x the first resonance;
* **peak**: |G_ii| at the resonance over the DC gain [dB] (the paper's "dynamic range", Sec. IV);
* **cross-coupling** G_oi / G_ii of every ordered pair of axes o != i, keyed by the channel ``"o:i"``: the
  same low-frequency estimate (exact DC ratio for the model method), and the largest ratio over the whole
  swept band.

Phase. :meth:`FrequencyResponse.phase_deg` is the unwrapped phase [deg]: continuous over the band and
starting, at the lowest frequency, in [-180, 180] (numpy's ``angle``); past the resonances and the zeros of
a cross channel it can run to -1000 deg and below. It is the phase of the CSV files, the JSON (``sweep
--json --full``, ``irc sweep``) and the recordings. The figures fold it into one 360-degree window per
panel (:func:`wrap_phase_deg`, :func:`phase_window_deg`): (-180, 180], or (-270, 90] or (-90, 270] when the
curves of that panel cross the window's edge fewer times there (a stage's phase of 0 deg at DC that
falls to -180 deg at its first resonance stays inside (-270, 90]).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.signal import find_peaks

from stagesim.exceptions import AnalysisError, InputError

__all__ = [
    "CHANNEL_SEPARATOR", "SWEEP_BAND_HZ", "FrequencyResponse", "AxisSummary", "SweepSummary", "summarize",
    "write_csv", "read_csv", "channel_name", "channel_names", "cross_channel_names", "wrap_phase_deg",
    "phase_window_deg", "PHASE_WINDOWS_DEG",
]

#: Between the output and the input axis in a channel name: ``"y:x"`` is output y from input x.
CHANNEL_SEPARATOR = ":"
#: Default band of sweeps, identification and IRC design [Hz]: the paper's analyser band (Sec. III).
SWEEP_BAND_HZ = (10.0, 10e3)
#: A resonance must rise this far above its neighbourhood [dB]; noise ripples and zeros do not.
PEAK_PROMINENCE_DB = 10.0
#: Upper edge of the "low-frequency" band as a fraction of the first resonance.
LOW_BAND_FRACTION = 0.1
#: Lower edges [deg] of the 360-degree phase windows (lower, lower + 360] a plotted phase is folded into,
#: in order of preference (module notes, Phase).
PHASE_WINDOWS_DEG = (-180.0, -270.0, -90.0)


def wrap_phase_deg(phase_deg, lower_deg: float = -180.0) -> np.ndarray:
    """Phase folded into the window (lower_deg, lower_deg + 360] by whole turns.

    Parameters
    ----------
    phase_deg : array_like of float
        Phase [deg], e.g. unwrapped (:meth:`FrequencyResponse.phase_deg`).
    lower_deg : float
        Lower edge of the window [deg], excluded; default -180 gives (-180, 180].

    Returns
    -------
    ndarray of float
        The same phase modulo 360 deg, in the window [deg].
    """
    upper = float(lower_deg) + 360.0
    return upper - np.mod(upper - np.asarray(phase_deg, dtype=float), 360.0)


def _wraps(phase_deg: np.ndarray, lower_deg: float) -> int:
    """Times a continuous phase crosses the edge of the window (lower, lower + 360]."""
    ph = np.asarray(phase_deg, dtype=float)
    ph = ph[np.isfinite(ph)]
    return int(np.count_nonzero(np.abs(np.diff(wrap_phase_deg(ph, lower_deg))) > 180.0))


def phase_window_deg(phases_deg: Sequence, candidates: Sequence[float] = PHASE_WINDOWS_DEG) -> float:
    """Lower edge of the window, among `candidates`, in which the unwrapped `phases_deg` wrap the fewest times.

    Parameters
    ----------
    phases_deg : sequence of (n,) float
        Unwrapped phases [deg] drawn on the same axes (e.g. model and noise method, open and closed loop).
    candidates : sequence of float
        Lower edges [deg] of (lower, lower + 360], in order of preference: the first wins a tie.

    Returns
    -------
    float
        The lower edge [deg].
    """
    counts = [sum(_wraps(ph, lo) for ph in phases_deg) for lo in candidates]
    return float(candidates[int(np.argmin(counts))])


def channel_name(output: str, input: str) -> str:
    """Name of the channel from the input of axis `input` to the output of axis `output`: ``"output:input"``."""
    return f"{output}{CHANNEL_SEPARATOR}{input}"


def channel_names(axes: Sequence[str]) -> list[str]:
    """All N x N channel names of `axes`, input by input (``x:x``, ``y:x``, ``x:y``, ``y:y``)."""
    return [channel_name(o, i) for i in axes for o in axes]


def cross_channel_names(axes: Sequence[str]) -> list[str]:
    """The N (N - 1) off-diagonal channels ``o:i``, o != i, input by input."""
    return [channel_name(o, i) for i in axes for o in axes if o != i]


def _channel_map(axes: Sequence[str]) -> dict[str, tuple[int, int]]:
    out = {}
    for i, a_in in enumerate(axes):
        for o, a_out in enumerate(axes):
            name = channel_name(a_out, a_in)
            if name in out:
                raise InputError("axes", f"axis names {', '.join(axes)} give the channel name {name!r} twice "
                                         f"(an axis name contains {CHANNEL_SEPARATOR!r})")
            out[name] = (o, i)
    return out


@dataclass(frozen=True)
class FrequencyResponse:
    """An N x N (or partial) frequency response.

    Attributes
    ----------
    frequency_hz : (n,) float
        Strictly increasing frequencies [Hz].
    response : (n, N, N) complex
        G[f, output, input] [V/V]; NaN for channels not measured.
    coherence : (n, N, N) float or None
        Ordinary coherence of each channel (noise method) [-].
    method : str
        "model", "noise" or "csv".
    axes : tuple of str
        Names of the N axes, in the order of the outputs and inputs (module notes).
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    coherence: np.ndarray | None = None
    method: str = "model"
    axes: tuple[str, ...] = ()

    def __post_init__(self):
        axes = tuple(self.axes)
        object.__setattr__(self, "axes", axes)
        shape = np.shape(self.response)
        if len(shape) != 3 or shape[1:] != (len(axes), len(axes)) or not axes:
            raise InputError("axes", f"a response of shape {shape} needs one name per axis (n, N, N), "
                                     f"got axes {axes!r}")

    @property
    def channels(self) -> dict[str, tuple[int, int]]:
        """Channel name -> (output index, input index), input by input (module notes)."""
        return _channel_map(self.axes)

    def channel_index(self, name: str, key: str = "channel") -> tuple[int, int]:
        """(output, input) indices of channel `name`; InputError naming `key` and the channels otherwise."""
        try:
            return self.channels[name]
        except KeyError:
            raise InputError(key, f"unknown channel {name!r} (channels are output{CHANNEL_SEPARATOR}input: "
                                  f"{', '.join(self.channels)})") from None

    def channel(self, name: str) -> np.ndarray:
        o, i = self.channel_index(name)
        return self.response[:, o, i]

    def magnitude_db(self, name: str) -> np.ndarray:
        return 20.0 * np.log10(np.abs(self.channel(name)))

    def phase_deg(self, name: str) -> np.ndarray:
        """Unwrapped phase [deg], starting in [-180, 180] at the lowest frequency (module notes, Phase)."""
        return np.degrees(np.unwrap(np.angle(self.channel(name))))

    def available(self) -> list[str]:
        """Channels with data."""
        return [c for c, (o, i) in self.channels.items() if np.all(np.isfinite(self.response[:, o, i]))]

    def band(self, fmin_hz: float, fmax_hz: float) -> "FrequencyResponse":
        """The part with fmin <= f <= fmax."""
        keep = (self.frequency_hz >= fmin_hz) & (self.frequency_hz <= fmax_hz)
        coh = None if self.coherence is None else self.coherence[keep]
        return FrequencyResponse(self.frequency_hz[keep], self.response[keep], coh, self.method, self.axes)


@dataclass(frozen=True)
class AxisSummary:
    """Summary of one axis (see module notes for the definitions)."""

    resonance_hz: float
    peak_db: float
    dc_gain_db: float


@dataclass(frozen=True)
class SweepSummary:
    """Per-axis summary and cross-coupling [dB] of an N x N frequency response.

    Attributes
    ----------
    axes : dict
        Axis name -> :class:`AxisSummary`.
    cross_coupling_db, cross_coupling_max_db : dict
        Channel ``"o:i"`` (o != i) -> |G_oi| / |G_ii| [dB], at low frequency and maximum over the band.
    """

    axes: dict
    cross_coupling_db: dict
    cross_coupling_max_db: dict

    def to_json(self) -> dict:
        return {
            "resonance_hz": {k: a.resonance_hz for k, a in self.axes.items()},
            "peak_db": {k: a.peak_db for k, a in self.axes.items()},
            "dc_gain_db": {k: a.dc_gain_db for k, a in self.axes.items()},
            "cross_coupling_db": dict(self.cross_coupling_db),
            "cross_coupling_max_db": dict(self.cross_coupling_max_db),
        }


def _db(x):
    return 20.0 * np.log10(np.abs(x))


def _dominant_peak(f: np.ndarray, mag_db: np.ndarray) -> int:
    """Index of the highest peak of |G| that stands PEAK_PROMINENCE_DB above its surroundings."""
    peaks, props = find_peaks(mag_db, prominence=PEAK_PROMINENCE_DB)
    if len(peaks) == 0:
        raise AnalysisError(f"no resonance found between {f[0]:.4g} and {f[-1]:.4g} Hz "
                            f"(no peak {PEAK_PROMINENCE_DB:g} dB above its surroundings)")
    return int(peaks[np.argmax(mag_db[peaks])])


def _parabolic_peak(f: np.ndarray, mag_db: np.ndarray, k: int) -> tuple[float, float]:
    """Vertex of the parabola through (log f, dB) at k-1, k, k+1."""
    if k == 0 or k == len(f) - 1:
        return float(f[k]), float(mag_db[k])
    x = np.log(f[k - 1:k + 2])
    y = mag_db[k - 1:k + 2]
    a, b, c = np.polyfit(x - x[1], y, 2)
    if a >= 0:
        return float(f[k]), float(mag_db[k])
    xv = -b / (2 * a)
    return float(f[k] * math.exp(xv)), float(c - b * b / (4 * a))


def _refine_continuous(g: Callable[[float], complex], f_lo: float, f_hi: float) -> tuple[float, float]:
    """Maximum of |g(f)| on [f_lo, f_hi] by bounded scalar search to 1e-9 relative in f."""
    res = minimize_scalar(lambda lf: -abs(g(math.exp(lf))), bounds=(math.log(f_lo), math.log(f_hi)),
                          method="bounded", options={"xatol": 1e-10})
    return float(math.exp(res.x)), float(_db(g(math.exp(res.x))))


def _low_band_mean_db(f: np.ndarray, values: np.ndarray, f_edge: float) -> float:
    keep = f <= f_edge
    if not np.any(keep):
        keep = np.zeros_like(f, dtype=bool)
        keep[0] = True
    return float(10.0 * np.log10(np.mean(np.abs(values[keep]) ** 2)))


def summarize(frf: FrequencyResponse, dc_gain: np.ndarray | None = None,
              continuous: Callable[[np.ndarray], np.ndarray] | None = None) -> SweepSummary:
    """Resonance, peak, DC gain and cross-coupling of an N x N frequency response.

    Parameters
    ----------
    frf : FrequencyResponse
        Needs all N x N channels.
    dc_gain : (N, N) array, optional
        Exact zero-frequency gain (model method); else the low-frequency band is used.
    continuous : callable, optional
        f [Hz] (n,) -> (n, N, N) response; refines each resonance between grid points.
    """
    missing = [c for c in frf.channels if c not in frf.available()]
    if missing:
        n = len(frf.axes)
        raise InputError("response", f"a {n}x{n} summary needs all {n * n} channels; missing {', '.join(missing)}")
    f = frf.frequency_hz
    axes, low, high = {}, {}, {}
    for i, axis in enumerate(frf.axes):
        g = frf.response[:, i, i]
        mag = _db(g)
        k = _dominant_peak(f, mag)
        if continuous is not None:
            lo, hi = f[max(k - 1, 0)], f[min(k + 1, len(f) - 1)]
            fr, peak = _refine_continuous(lambda x: continuous(np.array([x]))[0, i, i], lo, hi)
        else:
            fr, peak = _parabolic_peak(f, mag, k)
        if dc_gain is not None:
            dc = float(_db(dc_gain[i, i]))
        else:
            dc = _low_band_mean_db(f, g, LOW_BAND_FRACTION * fr)
        axes[axis] = AxisSummary(resonance_hz=fr, peak_db=peak - dc, dc_gain_db=dc)
    for name, (o, i) in frf.channels.items():
        if o == i:
            continue
        ratio = frf.response[:, o, i] / frf.response[:, i, i]
        if dc_gain is not None:
            low[name] = float(_db(dc_gain[o, i] / dc_gain[i, i]))
        else:
            edge = LOW_BAND_FRACTION * axes[frf.axes[i]].resonance_hz
            low[name] = (_low_band_mean_db(f, frf.response[:, o, i], edge)
                         - _low_band_mean_db(f, frf.response[:, i, i], edge))
        high[name] = float(np.max(_db(ratio)))
    return SweepSummary(axes=axes, cross_coupling_db=low, cross_coupling_max_db=high)


# ------------------------------------------------------------------------------------------- CSV files

#: A channel's CSV columns: ``g_<output>:<input>_<quantity>``.
_COLUMN = re.compile(r"^g_(?P<channel>.+)_(?P<quantity>mag_db|phase_deg|coherence)$")


def _columns(channels) -> list[str]:
    cols = ["frequency_hz"]
    for c in channels:
        cols += [f"g_{c}_mag_db", f"g_{c}_phase_deg"]
    return cols


def write_csv(frf: FrequencyResponse, path: str | Path) -> None:
    """One row per frequency: ``frequency_hz``, then ``g_<ch>_mag_db``, ``g_<ch>_phase_deg`` per channel
    (``<ch>`` the channel name ``output:input``, phase unwrapped), then ``g_<ch>_coherence`` for the noise
    method."""
    channels = frf.available()
    header = _columns(channels)
    cols = [frf.frequency_hz]
    for c in channels:
        cols += [frf.magnitude_db(c), frf.phase_deg(c)]
    if frf.coherence is not None:
        for c in channels:
            header.append(f"g_{c}_coherence")
            o, i = frf.channel_index(c)
            cols.append(frf.coherence[:, o, i])
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for row in np.column_stack(cols):
                w.writerow([repr(float(v)) for v in row])
    except OSError as err:
        raise InputError("--csv", f"cannot write {str(path)!r}: {err.strerror}") from err


def _csv_channels(header: list[str], path: Path) -> tuple[list[str], tuple[str, ...]]:
    """Channel names of the ``g_<output>:<input>_...`` columns and the axes they name, in header order."""
    channels, axes = [], []
    for col in header:
        m = _COLUMN.match(col)
        if m is None or m["quantity"] == "coherence":
            continue
        ch = m["channel"]
        parts = ch.split(CHANNEL_SEPARATOR)
        if len(parts) != 2 or not all(parts):
            raise InputError(col, f"column of {str(path)!r}: a channel is named output{CHANNEL_SEPARATOR}input, "
                                  f"e.g. g_y{CHANNEL_SEPARATOR}x_mag_db, got {ch!r}")
        if ch not in channels:
            channels.append(ch)
        for a in parts:
            if a not in axes:
                axes.append(a)
    return channels, tuple(axes)


def read_csv(path: str | Path) -> FrequencyResponse:
    """Read a frequency response written by :func:`write_csv` or by hand (e.g. measured data).

    Needs ``frequency_hz`` [Hz] and, for at least one channel ``output:input``, ``g_<output>:<input>_mag_db``
    [dB] and ``g_<output>:<input>_phase_deg`` [deg]; other columns are ignored. The axes are the names the
    channels use, in the order they first appear; channels not given are NaN. Raises :class:`InputError`
    naming the column (and row) that is missing, empty or not a number.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise InputError("csv", f"cannot read {str(path)!r}: {err.strerror}") from err
    rows = list(csv.reader(text.splitlines()))
    if not rows:
        raise InputError("csv", f"{str(path)!r} is empty")
    header = [h.strip() for h in rows[0]]
    if "frequency_hz" not in header:
        raise InputError("frequency_hz", f"column missing in {str(path)!r} (columns: {', '.join(header)})")
    channels, axes = _csv_channels(header, path)
    for c in channels:
        for col in (f"g_{c}_mag_db", f"g_{c}_phase_deg"):
            if col not in header:
                raise InputError(col, f"column missing in {str(path)!r}: each channel needs magnitude and phase")
    if not channels:
        raise InputError("csv", f"{str(path)!r} has no g_<output>{CHANNEL_SEPARATOR}<input>_mag_db / _phase_deg "
                                "columns")
    data = {}
    body = [r for r in rows[1:] if any(cell.strip() for cell in r)]
    if len(body) < 2:
        raise InputError("csv", f"{str(path)!r} has {len(body)} data rows; at least 2 are needed")
    for col in _columns(channels):
        j = header.index(col)
        values = []
        for n, r in enumerate(body, start=2):
            try:
                v = float(r[j])
            except (IndexError, ValueError):
                cell = r[j] if j < len(r) else ""
                raise InputError(col, f"row {n} of {str(path)!r}: {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise InputError(col, f"row {n} of {str(path)!r}: {v!r} is not finite")
            values.append(v)
        data[col] = np.array(values)
    f = data["frequency_hz"]
    if np.any(f <= 0):
        raise InputError("frequency_hz", f"frequencies must be > 0 Hz, got {f.min():.6g} Hz")
    if np.any(np.diff(f) <= 0):
        raise InputError("frequency_hz", "frequencies must be strictly increasing (Hz)")
    index = _channel_map(axes)
    response = np.full((len(f), len(axes), len(axes)), np.nan, dtype=complex)
    for c in channels:
        o, i = index[c]
        response[:, o, i] = 10.0 ** (data[f"g_{c}_mag_db"] / 20.0) * np.exp(1j * np.radians(data[f"g_{c}_phase_deg"]))
    return FrequencyResponse(f, response, None, "csv", axes)
