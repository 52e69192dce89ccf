"""Rerun recordings of scans, sweeps and mode sets: the one package that makes Rerun calls.

``rerun`` is imported lazily (:func:`stagesim.recording.entities.rerun_module`), so that importing stagesim
(which MuJoCo does through its plugin entry point) stays light. Everything is logged on ``rerun-sdk==0.41.0``.
By what they record:

* :mod:`~stagesim.recording.context`: the command line, design, MJCF and versions every recording carries;
* :mod:`~stagesim.recording.stream`: :func:`open_recording` and :class:`Recording` (sinks, checks, close);
* :mod:`~stagesim.recording.scene`: the stage in 3-D (meshes, joints, exaggerated poses);
* :mod:`~stagesim.recording.scan_log`, :mod:`~stagesim.recording.frf_log`, :mod:`~stagesim.recording.mode_log`,
  :mod:`~stagesim.recording.check_log`: scans, frequency responses, mode shapes, the check against the FEA;
* :mod:`~stagesim.recording.blueprint`: the default layout; :mod:`~stagesim.recording.viewer`: the headless
  viewer; :mod:`~stagesim.recording.entities`: timelines, entity-path parts, colours.

Everything public is importable from this package as before (``from stagesim.recording import log_scan``).

A recording is opened with :func:`open_recording` (a file, a spawned viewer, a running viewer, any
combination; never a viewer unless asked), filled with :func:`log_scan`, :func:`log_sweep` /
:func:`log_frf`, :func:`log_modes` and :func:`log_check`, and closed with :meth:`Recording.close` (or ``with``), which
writes the default blueprint laid out from what was logged. Every recording carries its context
(design file, generated MJCF, command line, versions) as text documents.

Entity paths (docs/recordings.md has the full table):

* ``/context/{command,versions,design,mjcf,recording}``: static text documents;
* ``/world``: the 3-D scene (right-handed, z up, metres); ``/world/stage/<body>`` a time-varying
  ``Transform3D`` (the body's exaggerated displacement from rest, identity at rest), under it
  ``/world/stage/<body>/<geom>`` static meshes in rest world coordinates and ``/world/stage/<body>/joints``
  the flexure joints as labelled points; ``/world/rest/<body>`` rest outlines, ``/world/trace/<timeline>``
  the platform's (exaggerated) path during a scan;
* ``/signals/<quantity>/<axis>``: scan signals on the ``sim_time`` timeline, SI units, unscaled;
  ``/metrics/<timeline>`` the scan's metrics as JSON text;
* ``/frf/{mag_db,phase_deg,coherence}/<kind>/<channel>``: FRFs on the ``frequency_millihertz`` and
  ``log10_frequency_x1000`` timelines; ``/frf/summary/<kind>`` the summary as text;
* ``/modes/table`` (text) and ``/modes/current``, one timeline ``mode NN: F Hz label`` per mode;
* ``/world/fea/<body>`` the FEA copy of the stage beside it (``/world/fea_rest/<body>`` its rest
  outlines, ``/world/labels`` the two copies' names), ``/check/table`` and ``/check/current``, one timeline
  ``check NN: label, lumped F Hz, FEA F Hz`` per compared mode.
"""

from stagesim.recording.check_log import check_timeline as check_timeline, log_check as log_check
from stagesim.recording.context import RecordingContext as RecordingContext, recording_context as recording_context
from stagesim.recording.entities import (
    FREQUENCY_TIMELINE as FREQUENCY_TIMELINE, LOG_FREQUENCY_TIMELINE as LOG_FREQUENCY_TIMELINE,
    SCAN_SIGNALS as SCAN_SIGNALS, SIM_TIME as SIM_TIME,
)
from stagesim.recording.frf_log import log_frf as log_frf, log_sweep as log_sweep
from stagesim.recording.mode_log import log_modes as log_modes, mode_timeline as mode_timeline
from stagesim.recording.scan_log import (
    ScanLog as ScanLog, log_scan as log_scan, scan_log_from_result as scan_log_from_result,
)
from stagesim.recording.scene import (
    POSE_RATE_HZ as POSE_RATE_HZ, StageGeometry as StageGeometry, body_poses as body_poses,
    exaggerated_transforms as exaggerated_transforms, pose_indices as pose_indices, stage_geometry as stage_geometry,
)
from stagesim.recording.stream import (
    APPLICATION_ID as APPLICATION_ID, DEFAULT_CONNECT_URL as DEFAULT_CONNECT_URL,
    DEFAULT_EXAGGERATION as DEFAULT_EXAGGERATION, KINDS as KINDS, Recording as Recording,
    display_available as display_available, open_recording as open_recording, rerun_executable as rerun_executable,
)
from stagesim.recording.viewer import open_in_headless_viewer as open_in_headless_viewer

__all__ = [
    "APPLICATION_ID", "DEFAULT_CONNECT_URL", "DEFAULT_EXAGGERATION", "POSE_RATE_HZ", "SCAN_SIGNALS",
    "SIM_TIME", "FREQUENCY_TIMELINE", "LOG_FREQUENCY_TIMELINE", "KINDS",
    "RecordingContext", "recording_context", "Recording", "open_recording", "ScanLog", "log_scan",
    "log_sweep", "log_frf", "log_modes", "body_poses", "pose_indices", "mode_timeline", "rerun_executable",
    "display_available", "stage_geometry", "StageGeometry", "exaggerated_transforms", "open_in_headless_viewer",
    "scan_log_from_result", "log_check", "check_timeline",
]
