"""Figures (matplotlib, Agg backend): Bode plots of the 2x2 FRF laid out like Fig. 7 of Yong et al. 2009.

Plotting only: every number shown is computed elsewhere and passed in.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stagesim.exceptions import InputError
from stagesim.frf import CHANNELS, FrequencyResponse

__all__ = ["bode_2x2", "save_figure"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bode_2x2(curves: list[tuple[FrequencyResponse, str]], title: str = ""):
    """Figure with the four channels: columns input r_x, r_y; rows |G_x.|, phase G_x., |G_y.|, phase G_y.

    Parameters
    ----------
    curves : list of (FrequencyResponse, label)
        Drawn over each other (e.g. model and noise methods, open and closed loop).
    """
    plt = _pyplot()
    fig, axes = plt.subplots(4, 2, figsize=(10, 10), sharex=True,
                             gridspec_kw={"height_ratios": [2, 1, 2, 1]})
    for frf, label in curves:
        for name, (o, i) in CHANNELS.items():
            g = frf.channel(name)
            if not np.all(np.isfinite(g)):
                continue
            mag_ax, ph_ax = axes[2 * o, i], axes[2 * o + 1, i]
            mag_ax.semilogx(frf.frequency_hz, frf.magnitude_db(name), label=label, lw=1)
            ph_ax.semilogx(frf.frequency_hz, frf.phase_deg(name), lw=1)
            mag_ax.set_title(f"$G_{{{name}}}$: y$_{name[0]}$ / r$_{name[1]}$", fontsize=10)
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
