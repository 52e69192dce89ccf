"""Figures (matplotlib, Agg backend): Bode plots of the N x N FRF laid out like Fig. 7 of Yong et al. 2009.

Plotting only: every number shown is computed elsewhere and passed in.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stagesim.exceptions import InputError
from stagesim.frf import FrequencyResponse, phase_window_deg, wrap_phase_deg

__all__ = ["bode_grid", "save_figure", "irc_design_figure", "hysteresis_figure", "root_locus_view",
           "LOCUS_VIEW_REACH"]

#: Closed-loop poles up to this multiple of the plant's natural frequency (the largest |pole| of G) are
#: brought into the root-locus view; those farther out are named in an annotation instead [1].
LOCUS_VIEW_REACH = 4.0


def _pyplot():
    # matplotlib is optional and heavy (about 0.5 s): imported only when a figure is drawn.
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _broken_at_wraps(x: np.ndarray, phase_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`x` and a folded phase with a NaN inserted at each wrap (a jump of more than 180 deg), so that the
    line breaks there instead of crossing the panel."""
    cut = np.flatnonzero(np.abs(np.diff(phase_deg)) > 180.0) + 1
    return np.insert(np.asarray(x, dtype=float), cut, np.nan), np.insert(phase_deg, cut, np.nan)


def bode_grid(curves: list[tuple[FrequencyResponse, str]], title: str = ""):
    """Figure with the N x N channels: column j is input r_j, rows |G_i.| and phase G_i. for each output i.

    The phase is drawn folded into one 360-degree window per panel, shared by the curves on it
    (:func:`stagesim.frf.phase_window_deg`: (-180, 180], or (-270, 90] or (-90, 270] where the curves wrap
    fewer times), with the line broken at each wrap, ticks every 90 deg and the window as the axis limits.
    The data (:meth:`FrequencyResponse.phase_deg`, CSV and JSON) stay unwrapped.

    Parameters
    ----------
    curves : list of (FrequencyResponse, label)
        Drawn over each other (e.g. model and noise methods, open and closed loop); all on the same axes.
    title : str
        Figure title.
    """
    plt = _pyplot()
    axes_names = curves[0][0].axes
    for frf, _ in curves:
        if tuple(frf.axes) != tuple(axes_names):
            raise InputError("curves", f"curves on different axes: {axes_names} and {frf.axes}")
    n = len(axes_names)
    fig, axes = plt.subplots(2 * n, n, figsize=(5 * n, 5 * n), sharex=True, squeeze=False,
                             gridspec_kw={"height_ratios": [2, 1] * n})
    # One phase window per panel, chosen from all the curves drawn on it.
    phases = {}
    for frf, _ in curves:
        for name in frf.available():
            phases.setdefault(frf.channels[name], []).append(frf.phase_deg(name))
    window = {oi: phase_window_deg(ph) for oi, ph in phases.items()}
    for k, (frf, label) in enumerate(curves):
        for name, (o, i) in frf.channels.items():
            g = frf.response[:, o, i]
            if not np.all(np.isfinite(g)):
                continue
            mag_ax, ph_ax = axes[2 * o, i], axes[2 * o + 1, i]
            color = f"C{k % 10}"
            mag_ax.semilogx(frf.frequency_hz, frf.magnitude_db(name), label=label, lw=1, color=color)
            lo = window[(o, i)]
            ph_ax.semilogx(*_broken_at_wraps(frf.frequency_hz, wrap_phase_deg(frf.phase_deg(name), lo)), lw=1,
                           color=color)
            ph_ax.set_ylim(lo, lo + 360.0)
            ph_ax.set_yticks(np.arange(lo, lo + 361.0, 90.0))
            mag_ax.set_title(f"$G$ {name}: y$_{{{axes_names[o]}}}$ / r$_{{{axes_names[i]}}}$", fontsize=10)
            mag_ax.set_ylabel("magnitude [dB]")
            ph_ax.set_ylabel("phase [deg]")
    for ax in axes.flat:
        ax.grid(True, which="both", lw=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("frequency [Hz]")
    if len(curves) > 1:
        axes[0, 0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def save_figure(fig, path: str | Path, key: str = "--plot") -> None:
    """Write `fig` to `path` (format from the suffix) and close it; InputError if the path is unwritable."""
    plt = _pyplot()
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
    except (OSError, ValueError) as err:
        raise InputError(key, f"cannot write figure {str(path)!r}: {err}") from err
    finally:
        plt.close(fig)


def root_locus_view(plant_poles, design_poles, reach: float = LOCUS_VIEW_REACH):
    """Axis limits of a root-locus panel that show every closed-loop pole within reach.

    The frame of Fig. 11 (real -0.5 to 0.05, imaginary -1.2 to 1.2 times the plant's natural frequency
    w_n, the largest |pole| of G) is widened, with a 10 % margin, to take in every closed-loop pole at the
    chosen gain with |p| <= `reach` w_n (the integrator's real pole lies near w_n at the gain of maximum
    damping). Poles farther out that the frame does not hold anyway are returned in `outside`, for the
    figure to name.

    Parameters
    ----------
    plant_poles : (n,) complex
        Poles of G [rad/s].
    design_poles : (m,) complex
        Closed-loop poles at the chosen gain [rad/s].
    reach : float
        Poles up to reach x w_n are framed [1].

    Returns
    -------
    xlim, ylim : (float, float)
        Real and imaginary axis limits [rad/s].
    outside : (k,) complex
        Closed-loop poles left outside the limits [rad/s].
    """
    wn = float(np.max(np.abs(plant_poles)))
    poles = np.asarray(design_poles, dtype=complex)
    inside = np.abs(poles) <= reach * wn
    x0, x1, y1 = -0.5 * wn, 0.05 * wn, 1.2 * wn
    for p in poles[inside]:
        x0, x1 = min(x0, p.real - 0.1 * abs(p)), max(x1, p.real + 0.1 * abs(p))
        y1 = max(y1, abs(p.imag) + 0.1 * abs(p))
    seen = (poles.real >= x0) & (poles.real <= x1) & (np.abs(poles.imag) <= y1)
    return (x0, x1), (-y1, y1), poles[~seen]


def irc_design_figure(panels: list[dict], title: str = "", reach: float = LOCUS_VIEW_REACH):
    """Root locus (Fig. 11) and open/closed-loop FRF (Fig. 13a) of IRC designs, one row per panel.

    Each panel: ``label``, ``locus`` (k, 3) complex poles [rad/s], ``plant_poles``, ``zeros``
    (of G + D), ``design_poles`` (closed loop at the chosen gain), ``frequency_hz``, ``open_db``,
    ``closed_db``. Every closed-loop pole at the chosen gain is drawn (red squares), and the view takes
    them all in (:func:`root_locus_view`); a pole beyond `reach` (default :data:`LOCUS_VIEW_REACH`) times
    the plant's natural frequency is named in an annotation instead ("n closed-loop poles beyond the view
    at ...").
    """
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 2, figsize=(11, 4.2 * len(panels)), squeeze=False)
    for row, pnl in zip(axes, panels):
        ax = row[0]
        loc = pnl["locus"]
        for j in range(loc.shape[1]):
            ax.plot(loc[:, j].real, loc[:, j].imag, ".", ms=1.5, color="C0")
        ax.plot(np.real(pnl["plant_poles"]), np.imag(pnl["plant_poles"]), "x", color="k", label="poles of G")
        ax.plot(np.real(pnl["zeros"]), np.imag(pnl["zeros"]), "o", mfc="none", color="k", label="zeros of G + D")
        poles = np.asarray(pnl["design_poles"])
        ax.plot(poles.real, poles.imag, "s", color="C3", label=f"closed loop at the chosen gain ({len(poles)} poles)")
        # Frame the resonant branches (Fig. 11) and every closed-loop pole at the chosen gain; the
        # integrator's real branch runs on to -infinity at higher gains.
        xlim, ylim, outside = root_locus_view(pnl["plant_poles"], poles, reach)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        if len(outside):
            where = ", ".join(f"{p.real:.3g}{p.imag:+.3g}j" for p in outside)
            ax.annotate(f"{len(outside)} closed-loop pole{'s' if len(outside) > 1 else ''} beyond the view at "
                        f"{where} rad/s", xy=(0.02, 0.03), xycoords="axes fraction", fontsize=8, color="C3")
        ax.set_xlabel("real [rad/s]")
        ax.set_ylabel("imaginary [rad/s]")
        ax.set_title(f"root locus, {pnl['label']}", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(True, lw=0.3)
        ax = row[1]
        ax.semilogx(pnl["frequency_hz"], pnl["open_db"], "--", label="open loop")
        ax.semilogx(pnl["frequency_hz"], pnl["closed_db"], label="closed loop (IRC)")
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("magnitude [dB]")
        ax.set_title(f"frequency response, {pnl['label']}", fontsize=10)
        ax.legend(fontsize=8)
        ax.grid(True, which="both", lw=0.3)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def hysteresis_figure(loops: list[tuple], title: str = "Hysteresis loops (cf. Fig. 8)"):
    """Displacement [um] against amplifier input [V]; `loops` is a list of (r [V], x [m], label)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for r, x, label in loops:
        ax.plot(r, np.asarray(x) * 1e6, label=label, lw=1)
    ax.set_xlabel("amplifier input r [V]")
    ax.set_ylabel("displacement [um]")
    ax.set_title(title)
    ax.grid(True, lw=0.3)
    ax.legend()
    fig.tight_layout()
    return fig
