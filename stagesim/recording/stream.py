"""An open recording: its sinks (file, spawned viewer, running viewer), checked before anything runs.

:func:`open_recording` opens one and logs the context; :meth:`Recording.close` sends the default blueprint
(:mod:`stagesim.recording.blueprint`) and finalises the file.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import sys
import uuid
from pathlib import Path
from urllib.parse import urlparse

from stagesim.exceptions import InputError
from stagesim.recording.blueprint import default_blueprint
from stagesim.recording.context import RecordingContext
from stagesim.recording.entities import FREQUENCY_TIMELINE, LOG_FREQUENCY_TIMELINE, SIM_TIME, fence, rerun_module

__all__ = ["APPLICATION_ID", "DEFAULT_CONNECT_URL", "DEFAULT_EXAGGERATION", "KINDS", "Recording", "open_recording",
           "rerun_executable", "display_available"]

#: Application id of every stagesim recording (the viewer keys layouts by it).
APPLICATION_ID = "stagesim"
#: ``--connect`` without a URL: a viewer on this machine (``rerun`` listens on port 9876).
DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
#: Default factor on the micrometre motion in the 3-D view: a 15 um scan moves the platform by 7.5 mm,
#: 15 % of its 50 mm width, on a stage 140 mm across; the levers' rotations (up to 0.6 mrad in a 15 um
#: scan about mid-range) become 0.3 rad, small enough that parts joined at a flexure stay visibly joined.
#: At 1000 the levers' rigid rotation (0.6 rad) visibly opens gaps of a few mm at their flexures.
DEFAULT_EXAGGERATION = 500.0
#: What a recording can be made for (``recording_from_args(args, kind, ...)``).
KINDS = ("scan", "sweep", "modes", "reproduce", "check")


def rerun_executable() -> str | None:
    """The ``rerun`` viewer of the installed rerun-sdk wheel (next to the Python executable), else PATH."""
    local = Path(sys.executable).parent / "rerun"
    if local.is_file() and os.access(local, os.X_OK):
        return str(local)
    return shutil.which("rerun")


def display_available() -> bool:
    """True where a native viewer window can open (always on macOS and Windows; X11 or Wayland on Linux)."""
    if sys.platform.startswith("linux") or "bsd" in sys.platform:
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _check_reachable(url: str, timeout_s: float = 2.0) -> None:
    """InputError("--connect") unless a TCP connection to the URL's host and port opens."""
    parsed = urlparse(url[len("rerun+"):] if url.startswith("rerun+") else url)
    if parsed.scheme not in ("http", "https") or not parsed.hostname:
        raise InputError("--connect", f"{url!r} is not a Rerun gRPC URL like {DEFAULT_CONNECT_URL!r}")
    port = parsed.port or (443 if parsed.scheme == "https" else 80)
    try:
        with socket.create_connection((parsed.hostname, port), timeout=timeout_s):
            pass
    except OSError as err:
        reason = err.strerror or str(err) or type(err).__name__
        raise InputError("--connect", f"no Rerun viewer reachable at {url} ({parsed.hostname}:{port}: {reason}); "
                                      "start one with `rerun` (or `rerun --serve-web` on a remote machine)") from None


def _partial_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.partial")


def _check_writable(path: Path) -> None:
    if path.is_dir():
        raise InputError("--rrd", f"cannot write {str(path)!r}: it is a directory")
    ancestor = path.parent
    while not ancestor.exists() and ancestor != ancestor.parent:
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise InputError("--rrd", f"cannot write {str(path)!r}: {str(ancestor)!r} is not a directory")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise InputError("--rrd", f"cannot write {str(path)!r}: {err.strerror}") from None
    if not os.access(path.parent, os.W_OK | os.X_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError("--rrd", f"cannot write {str(path)!r}: permission denied")


class Recording:
    """An open Rerun recording of one stagesim run; use :func:`open_recording`.

    The file sink writes ``.<name>.partial`` beside the target and renames it on a successful
    :meth:`close`: a ``--rrd`` file exists only complete (with its footer and default blueprint).

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    context : RecordingContext
    exaggeration : float
        Factor on the motion in the 3-D view [-].
    path : Path or None
        The ``.rrd`` file written on close.
    stream : rerun.RecordingStream
    """

    def __init__(self, kind: str, context: RecordingContext, stream, path: Path | None, live: list[str],
                 exaggeration: float):
        self.kind = kind
        self.context = context
        self.stream = stream
        self.path = path
        self.live = live
        self.exaggeration = exaggeration
        self.closed = False
        self.bytes_written: int | None = None
        # What was logged, for the default blueprint.
        self._geometry = None
        self._copy_offsets: list = []  # translations [m] of further copies of the stage (the check's FEA)
        self._scan_timelines: list[str] = []
        self._scan_quantities: set[str] = set()
        self._scan_axes: list[str] = []
        self._frf_kinds: list[str] = []
        self._frf_axes: tuple[str, ...] = ()
        self._frf_coherence = False
        self._mode_timelines: list[str] = []
        self._texts: list[str] = []

    # -- lifecycle
    def __enter__(self) -> "Recording":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def blueprint(self):
        """The default layout for what was logged (3-D view, time series, FRF plots, context)."""
        return default_blueprint(self)

    def close(self) -> Path | None:
        """Send the default blueprint, flush every sink, finalise the file; the ``.rrd`` path or None.

        Raises InputError("--connect") when the viewer could not be reached at the end (the file, if any,
        still holds everything).
        """
        if self.closed:
            return self.path
        self.closed = True
        self.stream.send_blueprint(self.blueprint(), make_active=True, make_default=True)
        lost = None
        try:
            self.stream.flush(timeout_sec=30.0)
        except RuntimeError as err:  # gRPC sink: viewer gone; the file sink got everything
            lost = err
        self.stream.disconnect()
        if self.path is not None:
            partial = _partial_path(self.path)
            size = partial.stat().st_size if partial.exists() else 0
            if size == 0:
                raise InputError("--rrd", f"Rerun wrote nothing to {str(partial)!r}; {str(self.path)!r} not created")
            os.replace(partial, self.path)
            self.bytes_written = size
        if lost is not None:
            where = f" ({str(self.path)!r} is complete)" if self.path else ""
            raise InputError("--connect", f"lost the Rerun viewer ({', '.join(self.live)}): {lost}{where}")
        return self.path

    def abort(self) -> None:
        """Close after a failure: no file is left behind."""
        if self.closed:
            return
        self.closed = True
        try:
            self.stream.flush(timeout_sec=5.0)
        except RuntimeError:
            pass
        self.stream.disconnect()
        if self.path is not None:
            _partial_path(self.path).unlink(missing_ok=True)

    # -- small helpers used by the log functions
    def _text(self, path: str, text: str, markdown: bool = True) -> None:
        rr = rerun_module()
        self.stream.log(path, rr.TextDocument(text, media_type="text/markdown" if markdown else "text/plain"),
                        static=True, strict=True)
        if path not in self._texts:
            self._texts.append(path)


def open_recording(kind: str, context: RecordingContext, *, rrd: str | Path | None = None, spawn: bool = False,
                   connect: str | None = None, exaggeration: float = DEFAULT_EXAGGERATION,
                   port: int = 9876) -> Recording:
    """Open a recording to a file, a spawned viewer and/or a running viewer, and log the context.

    Parameters
    ----------
    kind : str
        One of :data:`KINDS` (names the recording in the viewer).
    context : RecordingContext
        From :func:`recording_context`.
    rrd : str or Path, optional
        ``.rrd`` file to write (parent folders are created).
    spawn : bool
        Start a native viewer (needs a display) and stream to it.
    connect : str, optional
        gRPC URL of a running viewer, e.g. :data:`DEFAULT_CONNECT_URL`.
    exaggeration : float
        Factor on the motion in the 3-D view (> 0) [-].
    port : int
        Port of the spawned viewer.

    Raises
    ------
    InputError
        ``--rrd`` unwritable, ``--connect`` unreachable, ``--spawn`` without display or viewer,
        ``--exaggerate`` not a positive number, or no output at all. Checked before anything runs.
    """
    if kind not in KINDS:
        raise InputError("kind", f"must be one of {', '.join(KINDS)}, got {kind!r}")
    if not (isinstance(exaggeration, (int, float)) and math.isfinite(exaggeration) and exaggeration > 0):
        raise InputError("--exaggerate", f"must be a positive factor, got {exaggeration!r}")
    if rrd is None and not spawn and connect is None:
        raise InputError("--rrd", "a recording needs an output: --rrd PATH, --spawn or --connect [URL]")
    path = None
    if rrd is not None:
        path = Path(rrd)
        _check_writable(path)
    if connect is not None:
        _check_reachable(connect)
    exe = None
    if spawn:
        if not display_available():
            raise InputError("--spawn", "no display to open a viewer on (DISPLAY and WAYLAND_DISPLAY are unset); "
                                        "write a file with --rrd PATH and open it where there is a display "
                                        "(`stagesim replay PATH`), or use --connect URL")
        exe = rerun_executable()
        if exe is None:
            raise InputError("--spawn", "the `rerun` viewer executable was not found (it comes with rerun-sdk)")

    rr = rerun_module()
    stream = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    sinks, live = [], []
    if path is not None:
        partial = _partial_path(path)
        try:
            sinks.append(rr.FileSink(str(partial)))
        except RuntimeError as err:
            raise InputError("--rrd", f"cannot write {str(path)!r}: {err}") from None
    if spawn:
        # recording= is needed: without it (no global rr.init) spawn() is "disabled" and silently ignored.
        rr.spawn(port=port, connect=False, executable_path=exe, hide_welcome_screen=True, recording=stream)
        sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"))
        live.append(f"spawned viewer on port {port}")
    if connect is not None:
        sinks.append(rr.GrpcSink(connect))
        live.append(connect)
    try:
        stream.set_sinks(*sinks)
    except RuntimeError as err:
        if path is not None:
            _partial_path(path).unlink(missing_ok=True)
        if path is not None:
            raise InputError("--rrd", f"cannot write {str(path)!r}: {err}") from None
        raise InputError("--connect", f"cannot open the recording: {err}") from None
    rec = Recording(kind, context, stream, path, live, float(exaggeration))
    rr.send_recording_name(f"stagesim {kind}", recording=stream)
    _log_context(rec)
    return rec


def _log_context(rec: Recording) -> None:
    c = rec.context
    rec._text("/context/command", f"# Command\n\n{fence(c.command, 'sh')}")
    rows = "\n".join(f"| {k} | {v} |" for k, v in c.versions.items())
    rec._text("/context/versions", f"# Versions\n\n| package | version |\n|---|---|\n{rows}\n")
    if c.design_text is not None:
        lang = "xml" if (c.design_path or "").lower().endswith(".xml") else "toml"
        rec._text("/context/design", f"# Design file\n\n`{c.design_path}`\n\n{fence(c.design_text, lang)}")
    if c.mjcf is not None:
        rec._text("/context/mjcf", f"# Generated MJCF\n\n{fence(c.mjcf, 'xml')}")
    rec._text("/context/recording", _recording_notes(rec))


def _recording_notes(rec: Recording) -> str:
    return (f"# Recording\n\n* kind: `{rec.kind}`\n"
            f"* 3-D view: motion exaggerated **x{rec.exaggeration:g}** (`--exaggerate`); signals are unscaled SI\n"
            f"* scans on timeline `{SIM_TIME}`; FRFs on `{LOG_FREQUENCY_TIMELINE}` (1000 log10 f/Hz) and "
            f"`{FREQUENCY_TIMELINE}`; each mode on its own timeline `mode NN: F Hz label`, each checked mode on\n"
            "  `check NN: label, lumped F Hz, FEA F Hz`\n"
            "* entity paths: docs/recordings.md\n")
