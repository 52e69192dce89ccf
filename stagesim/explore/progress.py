"""A minimal progress bar on stderr: count, bar, rate and ETA, redrawn at most 10 times a second."""

from __future__ import annotations

import sys
import time

__all__ = ["ProgressBar"]


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class ProgressBar:
    """``progress(done, total, counts)`` callback drawing one line on `stream` (a terminal).

    The rate counts only rows evaluated by this run (not rows taken from a resumed file).
    """

    def __init__(self, label: str = "sweep", stream=None, width: int = 28, unit: str = "designs"):
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.unit = unit
        self._t0 = None
        self._start_done = 0
        self._last = 0.0
        self._shown = False

    def __call__(self, done: int, total: int, counts: dict | None = None) -> None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0, self._start_done = now, done
        if done < total and now - self._last < 0.1:
            return
        self._last = now
        elapsed = now - self._t0
        new = done - self._start_done
        rate = new / elapsed if elapsed > 0 and new > 0 else 0.0
        eta = (total - done) / rate if rate > 0 else None
        frac = done / total if total else 1.0
        filled = int(round(self.width * frac))
        bar = "#" * filled + "." * (self.width - filled)
        extra = ""
        if counts:
            bad = {k: v for k, v in counts.items() if k != "ok" and v}
            if bad:
                extra = "  (" + ", ".join(f"{v} {k}" for k, v in bad.items()) + ")"
        line = (f"\r{self.label} {done}/{total} [{bar}] {100 * frac:3.0f}%  {rate:.1f} {self.unit}/s  "
                f"ETA {_clock(eta) if eta is not None else '--:--'}{extra}")
        self.stream.write(line + "\033[K")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        """End the line (call once at the end)."""
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False


class StatusLine:
    """``progress(n_evaluated, best_entry)`` callback of an optimisation: count, rate, best objective."""

    def __init__(self, objective: str, stream=None):
        self.objective = objective
        self.stream = stream if stream is not None else sys.stderr
        self._t0 = time.perf_counter()
        self._last = 0.0
        self._shown = False

    def __call__(self, n: int, best: dict | None) -> None:
        now = time.perf_counter()
        if now - self._last < 0.1:
            return
        self._last = now
        rate = n / (now - self._t0) if now > self._t0 else 0.0
        where = f"best feasible {self.objective} = {best[self.objective]:.6g}" if best else "no feasible design yet"
        stage = f" [{best['stage']}]" if best else ""
        self.stream.write(f"\roptimize {n} evaluations  {rate:.1f} designs/s  {where}{stage}\033[K")
        self.stream.flush()
        self._shown = True

    def close(self) -> None:
        if self._shown:
            self.stream.write("\n")
            self.stream.flush()
            self._shown = False
