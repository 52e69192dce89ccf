"""Compiled MuJoCo engine plugins of stagesim: finding and loading the shared library.

The library ``libstagesim_irc.so`` (sources in ``irc/``, built by the package's own install through
scikit-build-core and CMake) registers the actuator plugin ``stagesim.irc`` when it is loaded. It is
loaded at ``import stagesim`` and by MuJoCo itself at the end of ``import mujoco``, through the
``mujoco.plugins`` entry point :func:`load`.

This module imports only the standard library (MuJoCo imports it while ``import mujoco`` is still
running, so importing ``mujoco`` here would recurse).
"""

from __future__ import annotations

import ctypes
import importlib.metadata
from pathlib import Path

__all__ = ["IRC_PLUGIN_NAME", "PluginLoadError", "library_path", "load", "open_library", "last_error"]

#: Name under which the IRC controller is registered with MuJoCo (``<plugin plugin="stagesim.irc">``).
IRC_PLUGIN_NAME = "stagesim.irc"

_LIBRARY = "libstagesim_irc.so"
_VERSION_FILE = "stagesim_irc.mujoco-version"
_NOT_BUILT = "stagesim's IRC plugin was not built; reinstall with a C++ compiler (pip install -e .)"

_handle: ctypes.CDLL | None = None


class PluginLoadError(ImportError):
    """The compiled plugin library is missing, or was built for another MuJoCo version."""


def _search_dirs() -> list[Path]:
    # The package's search path: in a wheel install one folder holding this file and the library; in
    # a scikit-build-core editable install (redirect mode) the source folder, and the folder in
    # site-packages where the library was installed, which the redirect finder lists as well.
    dirs = [Path(p) for p in __path__]  # noqa: F821  (module attribute of a package)
    here = Path(__file__).resolve().parent
    if here not in dirs:
        dirs.insert(0, here)
    return dirs


def library_path() -> Path:
    """Path of the compiled IRC plugin library.

    Returns
    -------
    pathlib.Path
        The first ``libstagesim_irc.so`` on the package's search path.

    Raises
    ------
    PluginLoadError
        The library was not built (the package was installed without a C++ compiler or copied
        without its build).
    """
    for folder in _search_dirs():
        candidate = folder / _LIBRARY
        if candidate.is_file():
            return candidate
    searched = ", ".join(str(d) for d in _search_dirs())
    raise PluginLoadError(f"{_NOT_BUILT}; {_LIBRARY} not found in {searched}")


def _running_mujoco_version() -> str | None:
    # Without importing mujoco: the installed distribution's version (mujoco-core ships the library).
    for dist in ("mujoco-core", "mujoco"):
        try:
            return importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            continue
    return None


def load() -> ctypes.CDLL:
    """Load the plugin library once, registering ``stagesim.irc`` with MuJoCo.

    Idempotent; this is the ``mujoco.plugins`` entry point (MuJoCo calls it with no argument at the
    end of ``import mujoco``). The library links ``libmujoco.so.<version>`` of the mujoco wheel
    through its RUNPATH (``$ORIGIN/../../mujoco``), so it may be loaded before or after mujoco.

    Returns
    -------
    ctypes.CDLL
        The handle, kept for the life of the process (MuJoCo's registry points into the library).

    Raises
    ------
    PluginLoadError
        The library is missing, or it was built against another MuJoCo version than the one
        installed (the plugin ABI changes with every release); the message names both versions.
    """
    global _handle
    if _handle is None:
        _handle = open_library(library_path())
    return _handle


def open_library(path: Path) -> ctypes.CDLL:
    """Open one plugin library after checking the MuJoCo version it was built against.

    Parameters
    ----------
    path : pathlib.Path
        The ``libstagesim_irc.so`` to open; the file ``stagesim_irc.mujoco-version`` beside it holds
        the MuJoCo version of the build.

    Returns
    -------
    ctypes.CDLL

    Raises
    ------
    PluginLoadError
        Missing library, version mismatch (both versions named) or a failed ``dlopen``.
    """
    path = Path(path)
    if not path.is_file():
        raise PluginLoadError(f"{_NOT_BUILT}; {path} does not exist")
    version_file = path.with_name(_VERSION_FILE)
    built = version_file.read_text().strip() if version_file.is_file() else None
    running = _running_mujoco_version()
    if built is not None and running is not None and built != running:
        raise PluginLoadError(
            f"{path} was built against MuJoCo {built} but MuJoCo {running} is installed; "
            "rebuild stagesim (pip install -e .)"
        )
    try:
        handle = ctypes.CDLL(str(path))
    except OSError as err:
        raise PluginLoadError(
            f"cannot load {path} (built against MuJoCo {built or 'unknown'}, installed MuJoCo "
            f"{running or 'none'}): {err}; rebuild stagesim (pip install -e .)"
        ) from err
    handle.stagesim_irc_last_error.restype = ctypes.c_char_p
    handle.stagesim_irc_last_error.argtypes = []
    return handle


def last_error() -> str:
    """Reason of the last failed ``stagesim.irc`` initialisation on this thread.

    MuJoCo's compile error only says ``plugin->init failed``; the plugin writes why (key, value, unit)
    here and to ``mju_warning``.

    Returns
    -------
    str
        The message, or ``""`` if the last initialisation succeeded or the library is not loaded.
    """
    if _handle is None:
        return ""
    return _handle.stagesim_irc_last_error().decode("utf-8", "replace")
