"""The plate profile of a layout and its drawings (DXF, SVG, PNG); bad profiles are refused.

Reference numbers here are exact geometry: the notch area 2R(t + 2R) - pi R^2, the 10 mm target cube,
the profile area of the union of the regions (shapely, flanks discretised with chord sag 1e-6 R, i.e.
5e-8 relative area error on the default stage, measured), and a DXF area recomputed from the bulges with
ezdxf's own arc geometry.
"""

from __future__ import annotations

import dataclasses
import math
import re
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from stagesim.exceptions import DesignError, InputError
from stagesim.fea.export import (ANNOTATION_LAYER, OUTLINE_LAYER, profile_figure, write_dxf, write_png,
                                 write_profile, write_svg)
from stagesim.fea.outline import profile_outline
from stagesim.fea.profile import plate_profile
from stagesim.layout import Part, Solid, build_layout


@pytest.fixture(scope="module")
def layout(mixed_design):
    return build_layout(mixed_design)


@pytest.fixture(scope="module")
def profile(layout):
    return plate_profile(layout)


@pytest.fixture(scope="module")
def outline(profile):
    return profile_outline(profile)


def _notches(profile):
    return [r.notch for r in profile.regions if r.notch is not None]


def test_profile_roles_come_from_the_data(layout, profile):
    """Parts without plate material that a stack drives become pads, off-plate solids lumped masses,
    flexures keep their kind.

    Where the numbers come from: the default layout has 9 parts, 2 of them stack pads carrying the
    stack's moving mass k_piezo / (2 pi 70 kHz)^2 (design.PiezoStack.moving_mass), one 10 mm cube target block on the
    platform (rho = 2810 kg/m^3: 2.81 g exactly), 6 notches (3 per axis) and 8 frame blocks of which the 2
    stack base blocks touch no plate material. Exact counts and masses (1e-12: same arithmetic).
    """
    assert {p.part for p in profile.pads} == {s.tip for s in layout.stacks}
    for pad in profile.pads:
        assert pad.mass == pytest.approx(layout.design.piezo.moving_mass, rel=1e-12)
        assert pad.direction is not None  # stack tips: prismatic
    assert len(profile.lumped_masses) == 1
    lm = profile.lumped_masses[0]
    assert lm.part == "platform"
    assert lm.mass == pytest.approx(2810.0 * 0.01**3, rel=1e-12)
    assert lm.com[2] == pytest.approx(0.5 * 0.0128 + 0.005, rel=1e-12)
    assert len(_notches(profile)) == 6
    assert len(profile.by_role("frame")) == 6
    assert set(profile.flexures) == {f.name for f in layout.flexures}


def test_notch_region_area_is_exact(profile):
    """Notch area = 2R(t + 2R) - pi R^2 exactly; its polygon approximation as predicted.

    Where the numbers come from: the bridge rectangle minus two half discs (exact). The polygon has its
    vertices on the flanks every d_phi = sqrt(8 sag) with sag = 1e-6: each chord leaves a circular segment
    R^2 d_phi^3 / 12 of the disc in the polygon, pi R^2 d_phi^2 / 12 per flank, so the polygon is larger
    by 2 pi R^2 d_phi^2 / 12 = 3.77e-11 m^2 (2.3e-6 relative). Checked to 1 % of that excess: it fails if
    the flanks were mirrored (convex) or sampled off the circle.
    """
    n = _notches(profile)[0]
    R = n.radius
    exact = 2.0 * R * (n.thickness + 2.0 * R) - math.pi * R**2
    assert n.area == pytest.approx(exact, rel=1e-15)
    d_phi = math.pi / math.ceil(math.pi / math.sqrt(8e-6))
    excess = 2.0 * math.pi * R**2 * d_phi**2 / 12.0
    assert n.polygon().area - exact == pytest.approx(excess, rel=0.01)


def test_outline_is_closed_with_exact_arcs(profile, outline):
    """The outline: one exterior loop, one hole per beam-pair slot, four quarter arcs of radius R per notch.

    Where the numbers come from: each notch flank is a half circle split at the throat (two quarter
    arcs, bulge -tan(pi/8) in a counter-clockwise exterior); 6 notches -> 24 arcs; the default stage has
    8 beam pairs -> 8 slots. The area of the loops (exact, with the arc segments) equals the shapely union
    within 1e-6 relative (measured 4.7e-8, the discretisation of the union).
    """
    assert outline.exterior.area > 0.0 and all(h.area < 0.0 for h in outline.holes)
    assert len(outline.holes) == 8
    arcs = outline.arcs
    assert len(arcs) == 4 * len(_notches(profile))
    assert all(a.bulge == pytest.approx(-math.tan(math.pi / 8.0), rel=1e-9) for a in arcs)
    assert outline.area == pytest.approx(profile.area(), rel=1e-6)
    for loop in outline.loops:
        for s0, s1 in zip(loop.segments, loop.segments[1:] + loop.segments[:1]):
            assert np.allclose(s0.end, s1.start, atol=1e-12)


def _dxf_area(entity) -> float:
    """Area of a closed LWPOLYLINE from its vertices and bulges, with ezdxf's arc geometry."""
    from ezdxf.math import Vec2, bulge_to_arc

    pts = list(entity.get_points("xyb"))
    area = 0.0
    for (x0, y0, b), (x1, y1, _) in zip(pts, pts[1:] + pts[:1]):
        area += 0.5 * (x0 * y1 - x1 * y0)
        if b:
            _, _, _, r = bulge_to_arc(Vec2(x0, y0), Vec2(x1, y1), b)
            theta = 4.0 * math.atan(b)
            area += 0.5 * r * r * (theta - math.sin(theta))
    return area


def test_dxf_reads_back_closed_with_arcs_and_the_profile_area(profile, tmp_path):
    """DXF read back with ezdxf: closed outline polylines in mm, 4 arcs of radius R per notch, the area.

    Where the numbers come from: R = 3 mm for every notch of the default stage (models/yong2009.toml);
    the area from the bulges (ezdxf.math.bulge_to_arc, independent of stagesim's arc code) equals the
    profile's shapely area within 1e-6 relative (the acceptance criterion; measured 5e-8).
    """
    import ezdxf

    path = write_dxf(profile, tmp_path / "stage.dxf")
    doc = ezdxf.readfile(path)
    assert doc.units == ezdxf.units.MM
    lines = doc.modelspace().query(f'LWPOLYLINE[layer=="{OUTLINE_LAYER}"]')
    assert len(lines) == 9 and all(e.closed for e in lines)
    bulges = [b for e in lines for (_, _, b) in e.get_points("xyb") if b]
    assert len(bulges) == 4 * len(_notches(profile))
    from ezdxf.math import Vec2, bulge_to_arc

    for e in lines:
        pts = list(e.get_points("xyb"))
        for (x0, y0, b), (x1, y1, _) in zip(pts, pts[1:] + pts[:1]):
            if b:
                assert bulge_to_arc(Vec2(x0, y0), Vec2(x1, y1), b)[3] == pytest.approx(3.0, rel=1e-9)
    area_mm2 = sum(_dxf_area(e) for e in lines)
    assert area_mm2 * 1e-6 == pytest.approx(profile.area(), rel=1e-6)
    texts = {t.dxf.text for t in doc.modelspace().query(f'TEXT[layer=="{ANNOTATION_LAYER}"]')}
    assert {"platform", "x_pivot", "x_piezo", "x_sensor"} <= texts


def _svg_area(d: str) -> float:
    """Area of an SVG path of M/L/A/Z commands (SVG y down), each subpath with its own sign."""
    tokens = re.findall(r"[MLAZ]|-?\d+(?:\.\d+)?(?:e-?\d+)?", d)
    area, i, start, cur = 0.0, 0, None, None
    while i < len(tokens):
        c = tokens[i]
        if c == "M":
            start = cur = (float(tokens[i + 1]), -float(tokens[i + 2]))
            i += 3
        elif c == "L":
            nxt = (float(tokens[i + 1]), -float(tokens[i + 2]))
            area += 0.5 * (cur[0] * nxt[1] - nxt[0] * cur[1])
            cur, i = nxt, i + 3
        elif c == "A":
            r = float(tokens[i + 1])
            sweep = int(tokens[i + 5])
            nxt = (float(tokens[i + 6]), -float(tokens[i + 7]))
            chord = math.dist(cur, nxt)
            theta = 2.0 * math.asin(min(1.0, chord / (2.0 * r)))  # minor arcs only (large-arc flag 0)
            theta = theta if sweep == 0 else -theta  # y flipped: sweep 0 on screen is counter-clockwise in y-up
            area += 0.5 * (cur[0] * nxt[1] - nxt[0] * cur[1]) + 0.5 * r * r * (theta - math.sin(theta))
            cur, i = nxt, i + 8
        else:  # Z
            area += 0.5 * (cur[0] * start[1] - start[0] * cur[1])
            i += 1
    return area


def test_svg_draws_the_same_outline(profile, outline, tmp_path):
    """The SVG path has every loop and arc, and its area (recomputed from the path text) is the profile's.

    Where the numbers come from: 9 loops ("M"), 24 arcs ("A", radius 3 mm); area within 1e-6 relative
    (coordinates printed with 6 decimals in mm: 1e-6 mm on 100 mm, far below 1e-6 relative of the area).
    """
    path = write_svg(profile, tmp_path / "stage.svg")
    root = ET.parse(path).getroot()
    ns = {"svg": "http://www.w3.org/2000/svg"}
    d = root.find("svg:g/svg:path", ns).get("d")
    assert d.count("M") == len(outline.loops)
    assert d.count("A") == len(outline.arcs)
    assert abs(_svg_area(d)) * 1e-6 == pytest.approx(profile.area(), rel=1e-6)
    labels = {t.text for t in root.iter("{http://www.w3.org/2000/svg}text")}
    assert "platform" in labels and "y_piezo" in labels


def test_png_renders_the_same_outline(profile, outline, tmp_path):
    """The PNG's filled pixels cover the outline's area within 0.5 %.

    Where the numbers come from: the figure (fill only, edge line off) is rasterised with known axis
    limits, so each pixel stands for a known area, partly covered pixels (anti-aliasing) by their colour
    fraction. The arcs are drawn as chords every 2 degrees (area error 1e-4 relative); anti-aliased
    boundary pixels (0.06 mm along a 1.1 m perimeter, 1.4 % of the area) average out to well below that
    (measured 1.3e-4 in all). 0.5 % bounds both; a missing drive-pair slot (1.2 %), lever (30 %) or platform (27 %)
    fails it. The DXF and SVG tests check the geometry exactly; this one that
    the PNG shows that geometry.
    """
    import matplotlib.pyplot as plt

    fig = profile_figure(profile, outline, annotate=False)
    ax = fig.axes[0]
    ax.patches[0].set_edgecolor("none")  # count the fill only
    ax.set_title("")
    ax.set_aspect("auto")
    ax.set_xlim(-80, 60)
    ax.set_ylim(-80, 40)
    ax.set_axis_off()
    ax.set_position([0, 0, 1, 1])
    fig.set_size_inches(14, 12)
    fig.set_dpi(170)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(float)
    plt.close(fig)
    fill = np.array([0xC8, 0xCC, 0xD4], dtype=float)
    covered = np.clip(np.abs(255.0 - img).sum(axis=2) / np.abs(255.0 - fill).sum(), 0.0, 1.0)
    pixel_mm2 = (140.0 / img.shape[1]) * (120.0 / img.shape[0])
    assert covered.sum() * pixel_mm2 * 1e-6 == pytest.approx(outline.area, rel=0.005)
    path = write_png(profile, tmp_path / "stage.png")
    assert path.stat().st_size > 10_000
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_write_profile_dispatches_on_the_suffix(layout, tmp_path):
    for suffix in (".dxf", ".svg", ".png"):
        assert write_profile(layout, tmp_path / f"p{suffix}").stat().st_size > 0
    with pytest.raises(InputError, match=r"^output: unknown drawing format '\.pdf'"):
        write_profile(layout, tmp_path / "p.pdf")


# ------------------------------------------------------------------------------------------- bad input


def test_a_floating_part_is_refused(layout):
    """A part joined to nothing: DesignError, one line naming the profile and the loose region."""
    far = Solid(((1.0, 1.0), (1.01, 1.0), (1.01, 1.01), (1.0, 1.01)), -0.0064, 0.0064)
    bad = dataclasses.replace(layout, parts=layout.parts + (Part("loose", (far,), "loose"),))
    with pytest.raises(DesignError) as err:
        plate_profile(bad)
    msg = str(err.value)
    assert msg.startswith("profile: the plate is not one connected body: 2 pieces") and "loose" in msg
    assert "\n" not in msg


def test_a_notch_end_without_material_is_refused(layout):
    """Without the stack-tip pads the input hinges' far ends are free: zero-angle cusps, refused.

    Where the numbers come from: the free end line of a notch is t + 2R = 7.39 mm long (t = 1.39 mm,
    R = 3 mm, models/yong2009.toml); all of it is unbacked.
    """
    tips = {s.tip for s in layout.stacks}
    bad = dataclasses.replace(layout, parts=tuple(p for p in layout.parts if p.name not in tips), stacks=())
    with pytest.raises(DesignError) as err:
        plate_profile(bad)
    msg = str(err.value)
    assert re.match(r"templates\.axis\.flexures\.input_hinge@[xy]_\.radius: notch '[xy]_input_hinge': 0\.00739 m of its "
                    r"0\.00739 m end line", msg), msg
    assert "\n" not in msg


def test_an_invalid_polygon_is_refused(profile):
    """A self-intersecting (bow-tie) region is refused before meshing (gmsh would not return on it)."""
    from stagesim.fea.profile import check_profile

    r = profile.regions[0]
    bowtie = ((-0.01, -0.01), (0.01, 0.01), (0.01, -0.01), (-0.01, 0.01))
    bad = dataclasses.replace(profile, regions=(dataclasses.replace(r, outline=bowtie),) + profile.regions[1:])
    with pytest.raises(DesignError, match=r"^parts\.platform: region 'platform' is not a simple polygon"):
        check_profile(bad)
