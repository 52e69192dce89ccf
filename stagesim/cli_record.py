"""Command-line pieces for Rerun recordings: the ``--rrd/--spawn/--connect/--exaggerate`` flags and ``replay``.

Wiring into :mod:`stagesim.cli` (docs/recordings.md):

* ``add_recording_args(p)`` on the ``scan``, ``sweep``, ``modes``, ``reproduce`` and ``check`` parsers
  (``exaggerate=False`` where nothing moves in 3-D, i.e. ``sweep``);
* in the command, ``with recording_session(args, kind, context) as rec:`` (or ``rec =
  recording_from_args(...)``, then ``rec.close()``) before the work starts, so that a bad ``--rrd`` or
  ``--connect`` fails with exit code 2 before anything runs, and the ``log_*`` calls of
  :mod:`stagesim.recording` inside it when ``rec`` is not None;
* ``register(sub)`` adds ``stagesim replay FILE.rrd``.

No flag means no recording (``None``); a viewer is only started by ``--spawn``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import subprocess
from pathlib import Path

from stagesim.exceptions import InputError

__all__ = ["add_recording_args", "recording_from_args", "recording_session", "recording_context_of", "register",
           "replay"]

#: Default of --connect without a URL (kept equal to stagesim.recording.DEFAULT_CONNECT_URL, which
#: is not imported here so that building the parser stays light).
_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
_EXAGGERATION = 500.0


def add_recording_args(parser: argparse.ArgumentParser, exaggerate: bool = True) -> None:
    """Add ``--rrd PATH``, ``--spawn``, ``--connect [URL]`` and (if `exaggerate`) ``--exaggerate F``."""
    g = parser.add_argument_group("Rerun recording (any combination; none: no recording)")
    g.add_argument("--rrd", metavar="PATH", default=None, help="write a Rerun recording (.rrd) to PATH")
    g.add_argument("--spawn", action="store_true", help="start a Rerun viewer and stream to it (needs a display)")
    g.add_argument("--connect", metavar="URL", nargs="?", const=_CONNECT_URL, default=None,
                   help=f"stream to a running Rerun viewer (default URL {_CONNECT_URL})")
    if exaggerate:
        g.add_argument("--exaggerate", metavar="F", type=float, default=None,
                       help=f"factor on the motion in the 3-D view (default {_EXAGGERATION:g})")


def recording_from_args(args: argparse.Namespace, kind: str, context):
    """The :class:`stagesim.recording.Recording` the flags ask for, or None without any.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed by a parser with :func:`add_recording_args`.
    kind : str
        One of :data:`stagesim.recording.KINDS` ("scan", "sweep", "modes", "reproduce", "check").
    context : stagesim.recording.RecordingContext or callable
        From :func:`stagesim.recording.recording_context`, or a function returning it (called only when
        a recording is asked for: it writes the MJCF, which costs time a run without flags need not pay).

    Raises
    ------
    InputError
        Exit code 2: unwritable ``--rrd``, unreachable ``--connect``, ``--spawn`` without a display,
        ``--exaggerate`` not a positive number or given without an output.
    """
    rrd = getattr(args, "rrd", None)
    spawn = bool(getattr(args, "spawn", False))
    connect = getattr(args, "connect", None)
    factor = getattr(args, "exaggerate", None)
    if rrd is None and not spawn and connect is None:
        if factor is not None:
            raise InputError("--exaggerate", "only applies to a recording: add --rrd PATH, --spawn or --connect")
        return None
    if factor is not None and not (math.isfinite(factor) and factor > 0):
        raise InputError("--exaggerate", f"must be a positive factor, got {factor!r}")
    from stagesim.recording import DEFAULT_EXAGGERATION, open_recording

    if callable(context):
        context = context()
    return open_recording(kind, context, rrd=rrd, spawn=spawn, connect=connect,
                          exaggeration=DEFAULT_EXAGGERATION if factor is None else factor)


def recording_session(args: argparse.Namespace, kind: str, context):
    """Context manager around :func:`recording_from_args`: yields the Recording (or None without flags),
    closes it when the block ends normally and removes the partial file when it raises.

    Example::

        with recording_session(args, "modes", lambda: recording_context(stage, path, argv)) as rec:
            result = compute_modes(stage.model, stage.linear, args.n)
            if rec is not None:
                log_modes(rec, stage, result)
    """
    rec = recording_from_args(args, kind, context)
    return contextlib.nullcontext(None) if rec is None else rec


def recording_context_of(stage, path, argv):
    """The `context` argument of :func:`recording_session`: a function that makes the
    :func:`stagesim.recording.recording_context` of the run, importing :mod:`stagesim.recording` (Rerun,
    about half a second) only when a recording is asked for."""

    def make():
        from stagesim.recording import recording_context

        return recording_context(stage, path, argv)

    return make


def replay(path: str | Path, web: bool = False, port: int | None = None) -> int:
    """Open `path` in the Rerun viewer of the installed rerun-sdk; the viewer's exit code.

    With `web`, serve the web viewer instead (``rerun --web-viewer``: open the printed address in a
    browser; works without a display). InputError (exit 2) for a missing or non-Rerun file, or where no
    display is available and `web` is not set.
    """
    from stagesim.recording import display_available, rerun_executable

    p = Path(path)
    if not p.is_file():
        raise InputError("file", f"cannot read {str(p)!r}: {'is a directory' if p.is_dir() else 'No such file'}")
    with p.open("rb") as fh:
        magic = fh.read(4)
    if magic != b"RRF2":
        raise InputError("file", f"{str(p)!r} is not a Rerun recording (.rrd)")
    exe = rerun_executable()
    if exe is None:
        raise InputError("replay", "the `rerun` viewer executable was not found (it comes with rerun-sdk)")
    if not web and not display_available():
        raise InputError("replay", f"no display available (DISPLAY and WAYLAND_DISPLAY are unset): run "
                                   f"`stagesim replay {p} --web` and open the printed address in a browser, "
                                   f"or copy the file to a machine with a display and run `rerun {p.name}` "
                                   "(Rerun 0.41)")
    cmd = [exe, str(p)]
    if web:
        # Bound to this machine only (rerun's default is 0.0.0.0); reach it remotely through `ssh -L`.
        cmd = [exe, "--web-viewer", "--bind", "127.0.0.1", *(["--web-viewer-port", str(port)] if port else []),
               str(p)]
    try:
        return subprocess.call(cmd)
    except KeyboardInterrupt:
        return 130


def _cmd_replay(args) -> int:
    return replay(args.file, web=args.web, port=args.port)


def register(sub) -> None:
    """Add ``stagesim replay FILE.rrd [--web [--port N]]`` to the subcommands `sub`."""
    p = sub.add_parser("replay", help="open a Rerun recording (.rrd) in the viewer")
    p.add_argument("file", metavar="FILE.rrd", help="recording written with --rrd")
    p.add_argument("--web", action="store_true", help="serve the web viewer instead of opening a window")
    p.add_argument("--port", type=int, default=None, help="with --web: HTTP port (default 9090)")
    p.set_defaults(func=_cmd_replay)

