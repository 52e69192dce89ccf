"""One BLAS thread for the lumped model's small dense algebra.

The lumped model's matrices are small (a few hundred unknowns at most, in the constrained solve of a
mechanism with elastic parts, :mod:`stagesim.condensed`): BLAS threads do not make them faster on a
quiet machine, and on a loaded one a busy-waiting BLAS thread per process makes them many times slower
(measured in docs/fea.md, "Cost"). Design-sweep workers run under the same limit.
"""

from __future__ import annotations

import contextlib

__all__ = ["single_blas_thread"]

_CONTROLLER: list = []


def single_blas_thread():
    """Context limiting the loaded BLAS libraries to one thread (threadpoolctl; no-op without it).

    The libraries are looked up once, at the first call (numpy and scipy are loaded by then); entering
    the context costs about 20 us.
    """
    if not _CONTROLLER:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # pragma: no cover - optional
            _CONTROLLER.append(None)
        else:
            _CONTROLLER.append(ThreadpoolController())
    if _CONTROLLER[0] is None:  # pragma: no cover
        return contextlib.nullcontext()
    return _CONTROLLER[0].limit(limits=1, user_api="blas")
