"""Frequency-response data of the 2x2 stage plant: container, summary metrics, CSV files.

Channel names follow the paper's Fig. 7: ``"yx"`` is G_yx, the response of output y_y to input r_x,
stored at ``response[:, 1, 0]`` (index order: frequency, output, input).

Summary definitions (docs/cli.md, "sweep"):

* **resonance** of axis i: the dominant resonance, the highest peak of |G_ii| in the band among those that
  stand at least ``PEAK_PROMINENCE_DB`` above their surroundings (the paper's "first dominant mode"),
  refined between grid points (by the continuous model when one is given, else by a parabola through the
  three points around the peak in (log f, dB));
* **DC gain**: G_ii(0) when the exact zero-frequency gain is known (model method), else the power mean of
  |G_ii| over the low-frequency band f <= ``LOW_BAND_FRACTION`` x the first resonance;
* **peak**: |G_ii| at the resonance over the DC gain [dB] (the paper's "dynamic range", Sec. IV);
* **cross-coupling** G_ji / G_ii: the same low-frequency estimate (exact DC ratio for the model method),
  and the largest ratio over the whole swept band.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from scipy.signal import find_peaks

from stagesim.exceptions import AnalysisError, InputError

__all__ = [
    "CHANNELS", "FrequencyResponse", "AxisSummary", "SweepSummary", "summarize", "write_csv", "read_csv",
    "channel_index",
]

#: Channel name -> (output index, input index).
CHANNELS = {"xx": (0, 0), "yx": (1, 0), "xy": (0, 1), "yy": (1, 1)}
#: A resonance must rise this far above its neighbourhood [dB]; noise ripples and zeros do not.
PEAK_PROMINENCE_DB = 10.0
#: Upper edge of the "low-frequency" band as a fraction of the first resonance.
LOW_BAND_FRACTION = 0.1


def channel_index(name: str) -> tuple[int, int]:
    """(output, input) indices of a channel name such as ``"yx"``; InputError for anything else."""
    try:
        return CHANNELS[name]
    except KeyError:
        raise InputError("channel", f"must be one of {', '.join(CHANNELS)}, got {name!r}") from None


@dataclass(frozen=True)
class FrequencyResponse:
    """A 2x2 (or partial) frequency response.

    Attributes
    ----------
    frequency_hz : (n,) float
        Strictly increasing frequencies [Hz].
    response : (n, 2, 2) complex
        G[f, output, input] [V/V]; NaN for channels not measured.
    coherence : (n, 2, 2) float or None
        Ordinary coherence of each channel (noise method) [-].
    method : str
        "model", "noise" or "csv".
    """

    frequency_hz: np.ndarray
    response: np.ndarray
    coherence: np.ndarray | None = None
    method: str = "model"

    def channel(self, name: str) -> np.ndarray:
        o, i = channel_index(name)
        return self.response[:, o, i]

    def magnitude_db(self, name: str) -> np.ndarray:
        return 20.0 * np.log10(np.abs(self.channel(name)))

    def phase_deg(self, name: str) -> np.ndarray:
        """Unwrapped phase [deg]."""
        return np.degrees(np.unwrap(np.angle(self.channel(name))))

    def available(self) -> list[str]:
        """Channels with data."""
        return [c for c in CHANNELS if np.all(np.isfinite(self.channel(c)))]

    def band(self, fmin_hz: float, fmax_hz: float) -> "FrequencyResponse":
        """The part with fmin <= f <= fmax."""
        keep = (self.frequency_hz >= fmin_hz) & (self.frequency_hz <= fmax_hz)
        coh = None if self.coherence is None else self.coherence[keep]
        return FrequencyResponse(self.frequency_hz[keep], self.response[keep], coh, self.method)


@dataclass(frozen=True)
class AxisSummary:
    """Summary of one axis (see module notes for the definitions)."""

    resonance_hz: float
    peak_db: float
    dc_gain_db: float


@dataclass(frozen=True)
class SweepSummary:
    """Per-axis summary and cross-coupling [dB] of a 2x2 frequency response.

    Attributes
    ----------
    axes : dict
        "x", "y" -> :class:`AxisSummary`.
    cross_coupling_db, cross_coupling_max_db : dict
        "yx" -> |G_yx| / |G_xx|, "xy" -> |G_xy| / |G_yy| [dB], at low frequency and maximum over the band.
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
    from scipy.optimize import minimize_scalar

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
    """Resonance, peak, DC gain and cross-coupling of a 2x2 frequency response.

    Parameters
    ----------
    frf : FrequencyResponse
        Needs all four channels.
    dc_gain : (2, 2) array, optional
        Exact zero-frequency gain (model method); else the low-frequency band is used.
    continuous : callable, optional
        f [Hz] (n,) -> (n, 2, 2) response; refines each resonance between grid points.
    """
    missing = [c for c in CHANNELS if c not in frf.available()]
    if missing:
        raise InputError("response", f"a 2x2 summary needs all four channels; missing {', '.join(missing)}")
    f = frf.frequency_hz
    axes, low, high = {}, {}, {}
    for i, axis in enumerate(("x", "y")):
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
    for name, (o, i) in (("yx", (1, 0)), ("xy", (0, 1))):
        ratio = frf.response[:, o, i] / frf.response[:, i, i]
        if dc_gain is not None:
            low[name] = float(_db(dc_gain[o, i] / dc_gain[i, i]))
        else:
            edge = LOW_BAND_FRACTION * axes["xy"[i]].resonance_hz
            low[name] = (_low_band_mean_db(f, frf.response[:, o, i], edge)
                         - _low_band_mean_db(f, frf.response[:, i, i], edge))
        high[name] = float(np.max(_db(ratio)))
    return SweepSummary(axes=axes, cross_coupling_db=low, cross_coupling_max_db=high)


# ------------------------------------------------------------------------------------------- CSV files

def _columns(channels) -> list[str]:
    cols = ["frequency_hz"]
    for c in channels:
        cols += [f"g_{c}_mag_db", f"g_{c}_phase_deg"]
    return cols


def write_csv(frf: FrequencyResponse, path: str | Path) -> None:
    """One row per frequency: ``frequency_hz``, then ``g_<ch>_mag_db``, ``g_<ch>_phase_deg`` per channel
    (phase unwrapped), then ``g_<ch>_coherence`` for the noise method."""
    channels = frf.available()
    header = _columns(channels)
    cols = [frf.frequency_hz]
    for c in channels:
        cols += [frf.magnitude_db(c), frf.phase_deg(c)]
    if frf.coherence is not None:
        for c in channels:
            header.append(f"g_{c}_coherence")
            o, i = CHANNELS[c]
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


def read_csv(path: str | Path) -> FrequencyResponse:
    """Read a frequency response written by :func:`write_csv` or by hand (e.g. measured data).

    Needs ``frequency_hz`` [Hz] and, for at least one channel, ``g_<ch>_mag_db`` [dB] and
    ``g_<ch>_phase_deg`` [deg]; other columns are ignored. Channels not given are NaN. Raises
    :class:`InputError` naming the column (and row) that is missing, empty or not a number.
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
    channels = [c for c in CHANNELS if f"g_{c}_mag_db" in header or f"g_{c}_phase_deg" in header]
    for c in channels:
        for col in (f"g_{c}_mag_db", f"g_{c}_phase_deg"):
            if col not in header:
                raise InputError(col, f"column missing in {str(path)!r}: each channel needs magnitude and phase")
    if not channels:
        raise InputError("csv", f"{str(path)!r} has no g_<xx|yx|xy|yy>_mag_db / _phase_deg columns")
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
    response = np.full((len(f), 2, 2), np.nan, dtype=complex)
    for c in channels:
        o, i = CHANNELS[c]
        response[:, o, i] = 10.0 ** (data[f"g_{c}_mag_db"] / 20.0) * np.exp(1j * np.radians(data[f"g_{c}_phase_deg"]))
    return FrequencyResponse(f, response, None, "csv")
