"""The default layout of a recording, laid out from what was logged (3-D view, scan signals, FRFs, texts)."""

from __future__ import annotations

import numpy as np

from stagesim.frf import channel_name
from stagesim.recording.entities import LOG_FREQUENCY_TIMELINE, SCAN_VIEWS, SIM_TIME, path_part

__all__ = ["default_blueprint"]


def default_blueprint(rec):
    # rerun is an optional heavy import: only recordings load it.
    import rerun as rr
    import rerun.blueprint as rrb

    inf = rrb.TimeRangeBoundary.infinite()
    full_range = rrb.TimeAxis(view_range=rr.TimeRange(start=inf, end=inf))
    panels = []
    has_3d = rec._geometry is not None
    if has_3d:
        lo, hi = rec._geometry.bounds
        for offset in rec._copy_offsets:  # the view frames every copy of the stage
            lo, hi = np.minimum(lo, lo + offset), np.maximum(hi, hi + offset)
        centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
        eye = rrb.EyeControls3D(kind="Orbital", position=centre + size * np.array([0.15, -0.75, 0.95]),
                                look_target=centre, eye_up=[0.0, 0.0, 1.0])
        panels.append(rrb.Spatial3DView(origin="/world", name=f"stage, motion x{rec.exaggeration:g}",
                                        eye_controls=eye))
    scan_views = []
    for q, title in SCAN_VIEWS.items():
        if q not in rec._scan_quantities:
            continue
        if q == "position":  # reference, measured and true lie on top of each other: one view per axis
            scan_views += [rrb.TimeSeriesView(origin=f"/signals/position/{path_part(a)}", name=f"{a} {title}")
                           for a in rec._scan_axes]
        else:
            scan_views.append(rrb.TimeSeriesView(origin=f"/signals/{q}", name=title))
    frf_views = []
    if rec._frf_kinds:
        # Laid out like the paper's Fig. 7: one column per input axis; rows |G|, phase (and coherence) of
        # each output axis in turn.
        quantities = [("mag_db", "|G {}| [dB]"), ("phase_deg", "phase G {} [deg]")]
        if rec._frf_coherence:
            quantities.append(("coherence", "coherence {}"))
        for output in rec._frf_axes:
            for quantity, title in quantities:
                for inp in rec._frf_axes:
                    ch = channel_name(output, inp)
                    frf_views.append(rrb.TimeSeriesView(
                        origin="/frf", name=title.format(ch), axis_x=full_range,
                        contents=[f"+ /frf/{quantity}/{path_part(k)}/{path_part(ch)}" for k in rec._frf_kinds]))
    texts = [rrb.TextDocumentView(origin=p, name=_text_title(p)) for p in _text_order(rec)]
    groups = []
    if scan_views:
        groups.append(rrb.Grid(*scan_views, grid_columns=2, name="scan signals"))
    if frf_views:
        groups.append(rrb.Grid(*frf_views, grid_columns=max(1, len(rec._frf_axes)), name="frequency response"))
    text_tabs = rrb.Tabs(*texts, name="context") if texts else None
    if has_3d:
        left = rrb.Vertical(panels[0], text_tabs, row_shares=[3, 1]) if text_tabs else panels[0]
        right = groups[0] if len(groups) == 1 else (rrb.Tabs(*groups) if groups else None)
        root = rrb.Horizontal(left, right, column_shares=[2, 3]) if right else left
    else:
        body = groups[0] if len(groups) == 1 else rrb.Tabs(*groups) if groups else None
        root = rrb.Horizontal(body, text_tabs, column_shares=[3, 1]) if body and text_tabs else (body or text_tabs)
    if rec._scan_timelines:
        timeline, speed = rec._scan_timelines[0], 0.01
    elif rec._frf_kinds:
        timeline, speed = LOG_FREQUENCY_TIMELINE, None
    elif rec._mode_timelines:
        timeline, speed = rec._mode_timelines[0], None
    else:
        timeline, speed = None, None
    time_panel = rrb.TimePanel(timeline=timeline, playback_speed=speed, play_state="paused",
                               state="collapsed") if timeline else rrb.TimePanel(state="hidden")
    return rrb.Blueprint(root, time_panel, rrb.BlueprintPanel(state="collapsed"),
                         rrb.SelectionPanel(state="collapsed"), auto_layout=False, auto_views=False)


def _text_title(path: str) -> str:
    last = path.rsplit("/", 1)[-1]
    if path.startswith("/frf/summary/"):
        return f"FRF summary ({last})"
    if path.startswith("/metrics/"):
        return "scan metrics" if last == SIM_TIME else f"metrics ({last})"
    if path.startswith("/check/"):
        return {"current": "check: this mode", "table": "check"}.get(last, last)
    return {"current": "mode", "table": "modes"}.get(last, last)


def _text_order(rec) -> list[str]:
    """Results first (scan metrics, FRF summaries, the current mode, the mode table, the check's), then the
    context."""
    rank = [lambda p: p.startswith("/metrics/"), lambda p: p.startswith("/frf/summary/"),
            lambda p: p == "/modes/current", lambda p: p == "/modes/table", lambda p: p == "/check/current",
            lambda p: p == "/check/table", lambda p: True]
    return sorted(rec._texts, key=lambda p: next(k for k, test in enumerate(rank) if test(p)))
