"""Every bundled design (models/*.toml) builds and runs through statics, modes and a model sweep.

Issue 12 (item 3, acceptance): "a test runs each [bundled stage] through statics, modes and a model
sweep". The checks are design sanity that any of these files must pass, not a fit to the papers:

* the geometry: the stage builds (no overlapping material, every part connected, every stack tip on its
  part), its plate profile is one connected body with backed notch ends, and the overlap check is live
  on the file (the platform made twice as large collides);
* statics at full stroke: every axis moves forwards, the stack's loaded stroke is the loaded-stroke
  relation of the structure stiffness it reports, the effective amplification stays below the
  mechanism's rigid-link (kinematic) ratio, the yield safety factor exceeds 1, the cross-axis motion is
  small where the design intends decoupling;
* modes: unique labels naming a part of the layout, kinetic-energy shares in [0, 1] summing to 1, the
  platform dominates the first mode, and its in-plane modes along every declared direction are among the
  lowest;
* the model sweep of every declared axis (N x N): DC gains agree with the statics, each axis'
  resonance is one of the computed modes, the DC cross-coupling is small where the design intends decoupling;
* the XY-theta stage's documented sensor relation theta = (s_theta - s_y) / (2 d).

Published numbers used in assertions, each with its source (the other published anchors are compared,
not asserted, in the designs' headers and /work/research/bundled_stages.md: the dimensions are inferred
and the deviations are what that comparison shows):

* direct_drive_xy: cross-coupling between the axes < 1 % (AIME 2016, doi 10.1177/1687814016638301,
  abstract);
* single_axis: overall size 50 mm x 44 mm x 7 mm (Ling et al., Actuators 11(5) 134, 2022, abstract);
* yong2009: cross-axis motion < 2 % at full stroke (Yong et al. 2009, Fig. 9, as stagesim.reproduce
  checks it); lever ratio 2.5 (Yong et al. 2009, as models/yong2009.toml cites it).
"""

from __future__ import annotations

import copy
import math
import tomllib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from stagesim.design import design_from_dict, load_design
from stagesim.exceptions import DesignError
from stagesim.irc.law import IrcConfig
from stagesim.layout import build_layout, check_overlaps
from stagesim.linear import site_displacement_map
from stagesim.modes import compute_modes
from stagesim.stage import build_stage
from stagesim.statics import compute_statics

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.toml"))
NAMES = [p.stem for p in MODELS]

#: Per-design expectations. ``kinematic``: the rigid-link ratio of output to stack extension, an upper
#: bound of the effective amplification (hinge compliance only loses motion; the guides load it further);
#: ``cross_max``: largest cross-axis ratio where the design intends decoupling (None: not intended or not
#: checked); ``tagged``: the file marks its numbers as [paper] / [inferred].
EXPECT = {
    # Lever ratio 2.5 and cross-axis motion < 2 % (Yong et al. 2009; stagesim.reproduce's rows); the link of
    # the decoupled layout carries the lever's output along the drive, so the ratio is the lever's.
    "yong2009": dict(kinematic=2.5, cross_max=0.02, tagged=False),
    # The first layout of the reference stage: the same paper numbers.
    "yong2009_mixed": dict(kinematic=2.5, cross_max=0.02, tagged=False),
    # Direct drive: no amplifier (ratio 1); the paper's < 1 % cross-coupling (AIME 2016, abstract).
    "direct_drive_xy": dict(kinematic=1.0, cross_max=0.01, tagged=True),
    # Half-bridge at 5 deg: cot(5 deg) / 2 (models/bridge_xy.toml header). Decoupled by design ("a novel
    # decoupled XY ... stage", Zhang et al. 2019); the 1 % bound is ours, as for the direct-drive stage.
    "bridge_xy": dict(kinematic=0.5 / math.tan(math.radians(5.0)), cross_max=0.01, tagged=True),
    # Lever 2 x semi-bridge at 8 deg cot(8 deg) / 2 (models/single_axis.toml header); one axis.
    "single_axis": dict(kinematic=2.0 * 0.5 / math.tan(math.radians(8.0)), cross_max=None, tagged=True),
    # Lever 2.5. Each stack drives its own strut's sensor; the rest is the struts' notch bending (5 % with
    # rigid parts, 7-9 % with elastic parts; models/xytheta.toml). 12 % bounds it; the paper gives no figure.
    "xytheta": dict(kinematic=2.5, cross_max=0.12, tagged=True),
}


def _expect(name: str) -> dict:
    return EXPECT.get(name, dict(kinematic=None, cross_max=None, tagged=False))


_CACHE: dict = {}


def _built(name: str):
    """(stage, statics, modes) of models/<name>.toml, built once per session."""
    if name not in _CACHE:
        stage = build_stage(load_design(ROOT / "models" / f"{name}.toml"))
        ndof = stage.linear.reduced_mass.shape[0]
        modes = compute_modes(stage.model, stage.linear, min(12, ndof))
        _CACHE[name] = (stage, compute_statics(stage), modes)
    return _CACHE[name]


def test_models_are_found():
    # The parametrisation below would silently run nothing without them.
    assert {"yong2009", "yong2009_mixed", "direct_drive_xy", "bridge_xy", "single_axis", "xytheta"} <= set(NAMES)


# ------------------------------------------------------------------------------------------ geometry


@pytest.mark.parametrize("name", NAMES)
def test_design_cites_its_source(name):
    path = ROOT / "models" / f"{name}.toml"
    data = tomllib.loads(path.read_text())
    assert data.get("reference", "").strip(), "every bundled design names its source in `reference`"
    if _expect(name)["tagged"]:
        text = path.read_text()
        assert "[paper]" in text and "[inferred]" in text


@pytest.mark.parametrize("name", NAMES)
def test_builds_without_overlap(name):
    from stagesim.fea.profile import plate_profile

    stage, _, _ = _built(name)
    check_overlaps(stage.layout)  # raises DesignError on overlapping material
    # One connected body, every notch end backed by material, valid polygons (raises DesignError).
    profile = plate_profile(stage.layout)
    assert profile.regions
    assert stage.mechanism.platform is not None, "a bundled stage declares its platform"
    assert len(stage.axis_names) >= 1


@pytest.mark.parametrize("name", NAMES)
def test_overlap_check_is_live(name):
    # The platform twice as large must collide with what surrounds it: the check above is not vacuous.
    data = tomllib.loads((ROOT / "models" / f"{name}.toml").read_text())
    bigger = copy.deepcopy(data)
    platform = next(p for p in bigger["parts"] if p.get("role") == "platform")
    rect = platform["shapes"][0]["rect"]
    rect["size"] = [f"2 * ({s})" for s in rect["size"]]
    with pytest.raises(DesignError, match="overlap"):
        build_layout(design_from_dict(bigger))


def test_single_axis_fits_the_published_envelope():
    # Ling et al. 2022 (abstract): 50 mm x 44 mm x 7 mm. The plate is the 7 mm; the profile must fit the
    # 50 x 44 mm (the file also declares the border as frame material, so the overlap check enforces it).
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    stage, _, _ = _built("single_axis")
    assert stage.design.plate_thickness == pytest.approx(7e-3)
    solids = [s for part in stage.layout.parts for s in part.solids] + \
             [s for f in stage.layout.flexures for s in f.solids]
    x0, y0, x1, y1 = unary_union([Polygon(s.outline) for s in solids]).bounds
    assert x1 - x0 <= 50e-3 and y1 - y0 <= 44e-3
    assert -25e-3 <= x0 and x1 <= 25e-3 and -22e-3 <= y0 and y1 <= 22e-3


# ------------------------------------------------------------------------------------------ statics


@pytest.mark.parametrize("name", NAMES)
def test_statics(name):
    stage, st, _ = _built(name)
    exp = _expect(name)
    assert set(st.axes) == set(stage.axis_names)
    for axis, a in st.axes.items():
        spec = stage.stack_spec(axis)
        free = spec.free_stroke * (spec.voltage_max - spec.voltage_min) / spec.rated_voltage
        # Moves forwards, by a stroke below the free stroke.
        assert a.travel > 0.0, f"{axis}: a positive voltage must move the platform along +{axis}"
        assert 0.0 < a.stack_stroke < free
        # Loaded stroke dL = k_p / (k_p + k_s) dL0 (Yong et al. 2009, Eq. (1)): exact in linear statics.
        assert a.stack_stroke == pytest.approx(free / (1.0 + a.structure_stiffness_ratio), rel=1e-6)
        if exp["kinematic"] is not None:
            # Compliance of hinges, leaves (and elastic parts) only loses motion. The lower bound catches a
            # mechanism that does not amplify: the bundled stages keep 0.31 (the bridge, whose notches'
            # axial compliance costs the most, with elastic parts) to 0.95 (direct drive) of it.
            assert 0.25 * exp["kinematic"] < a.amplification_effective < exp["kinematic"]
        if exp["cross_max"] is not None:
            assert a.cross_axis_ratio < exp["cross_max"]
    # Full stroke on every axis, alone and all together: below the yield strength.
    assert st.min_safety_factor_yield > 1.0, f"critical flexure {st.critical_flexure}"
    # The sensor reads the whole travel inside the ADC's range (+-10 V, stagesim.irc.law): a scan about
    # mid-travel of a stage whose travel exceeds it reads a clipped position (single_axis did, with the
    # reference stage's 2.5 um/V sensor and 77 um of travel: every controller saw the same clipped signal).
    adc_range = IrcConfig.__dataclass_fields__["adc_range"].default
    for axis, a in st.axes.items():
        assert a.travel <= adc_range * stage.design.sensor.gain, f"{axis}: travel beyond the sensor's range"


# ------------------------------------------------------------------------------------------ modes


def _directions(stage) -> set[int]:
    """Distinct in-plane directions of the axes, as lines, in whole degrees."""
    return {round(a.direction_deg) % 180 for a in stage.axes}


@pytest.mark.parametrize("name", NAMES)
def test_modes(name):
    stage, _, modal = _built(name)
    modes = modal.modes
    labels = [m.label for m in modes]
    assert len(set(labels)) == len(labels), f"labels not unique: {labels}"
    part_names = {p.name for p in stage.layout.parts}
    axis_names = set(stage.axis_names)
    roles = {m.role for m in modes}
    assert "platform" in roles
    for m in modes:
        assert m.part in part_names and m.label.startswith(m.part + " ")
        share = m.energy_share
        assert sum(share.values()) == pytest.approx(1.0, abs=1e-9)
        assert all(-1e-12 <= v <= 1.0 + 1e-12 for v in share.values())
        assert share[m.part] == max(share.values())
        if m.role == "platform":
            assert m.motion in axis_names | {"z", "yaw", "tilt", "in-plane"}
    # The designs put the platform's modes lowest: the first mode is the platform's ...
    assert modes[0].role == "platform", f"first mode {modes[0].label}"
    # ... and its in-plane translations along every declared direction are among the first six. Counted,
    # not named: a symmetric XY stage has a degenerate pair whose directions are arbitrary within the pair.
    in_plane = [m for m in modes[:6] if m.role == "platform" and m.motion in axis_names]
    assert len(in_plane) >= len(_directions(stage))


# ------------------------------------------------------------------------------------------ sweep


@pytest.mark.parametrize("name", NAMES)
def test_model_sweep(name):
    from stagesim.sweep import model_sweep, stage_plant

    stage, st, modal = _built(name)
    plant = stage_plant(stage)
    result = model_sweep(plant, 10.0, 10e3, 400)
    g0 = plant.dc_gain()
    axes = list(stage.axis_names)
    freqs = modal.frequencies_hz()
    model, lin = stage.model, stage.linear
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    names = [model.actuator(a).name for a in range(model.nu)]
    for i, axis in enumerate(axes):
        info = stage.axis(axis)
        spec = stage.stack_spec(axis)
        dv = spec.voltage_max - spec.voltage_min
        # r [V] -> stack V (amplifier gain) -> static displacement -> sensor [V], read along the sensor's
        # actual (possibly misaligned) direction: the statics' solution seen by the plant's sensor.
        sensor = stage.layout.sensor(info.site)
        u = np.zeros(model.nu)
        u[names.index(info.actuator)] = 1.0
        q = lin.static_displacement(lin.actuation @ u)
        read = float(site_displacement_map(model, data, sensor.name, sensor.direction) @ q)
        assert g0[i, i] == pytest.approx(read * plant.gains.amplifier_gain / plant.gains.sensor_gain, rel=1e-6)
        # ... which, along the ideal axis, is the statics' travel per volt.
        ideal = float(site_displacement_map(model, data, sensor.name, sensor.axis_direction) @ q)
        assert ideal * dv == pytest.approx(st.axes[axis].travel, rel=1e-6)
        # The resonance the sweep finds is a mode of the structure (light damping: the peak is within
        # 0.1 % of the undamped frequency; 0.5 % leaves room for the frequency grid's refinement).
        fr = result.summary.axes[axis].resonance_hz
        assert np.min(np.abs(freqs - fr) / fr) < 5e-3, f"{axis}: resonance {fr:.1f} Hz is no mode"
        cross_max = _expect(name)["cross_max"]
        if cross_max is not None:
            for j in range(len(axes)):
                if j != i:
                    assert abs(g0[j, i] / g0[i, i]) < cross_max


# ------------------------------------------------------------------------------------------ XY-theta


def test_xytheta_sensor_relation():
    # models/xytheta.toml documents theta = (s_theta - s_y) / (2 d) and y_c = (s_y + s_theta) / 2 for a
    # rigid platform: both sensors read along y, at x = -d and x = +d. Checked against the yaw and the
    # y motion at x = 0 of the body carrying the sensor targets, for each stack at full stroke.
    stage, _, _ = _built("xytheta")
    model, lin = stage.model, stage.linear
    d = stage.design.parameters["d"]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sy, sth = stage.layout.sensor("y_sensor"), stage.layout.sensor("theta_sensor")
    rows = {s.name: site_displacement_map(model, data, s.name, s.axis_direction) for s in (sy, sth)}
    site_y = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "y_sensor")
    site_t = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "theta_sensor")
    # Exact for one rigid body; an elastic platform may carry the two targets on different node bodies.
    rel = 1e-9 if model.site_bodyid[site_y] == model.site_bodyid[site_t] else 2e-2
    body = int(model.site_bodyid[site_y])
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    centre = np.array([0.0, sy.point[1], sy.point[2]])  # the point between the two targets, x = 0
    mujoco.mj_jac(model, data, jp, jr, centre, body)
    names = [model.actuator(a).name for a in range(model.nu)]
    for stack in ("y_piezo", "theta_piezo", "x_piezo"):
        u = np.zeros(model.nu)
        spec = stage.layout.stack(stack).spec
        u[names.index(stack)] = spec.voltage_max - spec.voltage_min
        q = lin.static_displacement(lin.actuation @ u)
        s_y, s_t = float(rows["y_sensor"] @ q), float(rows["theta_sensor"] @ q)
        yaw, y_c = float(jr[2] @ q), float(jp[1] @ q)
        scale = max(abs(s_y), abs(s_t))
        assert (s_t - s_y) / (2.0 * d) == pytest.approx(yaw, rel=rel, abs=rel * scale / d)
        assert (s_y + s_t) / 2.0 == pytest.approx(y_c, rel=rel, abs=rel * scale)
    # And the stacks turn the platform the way the header says: y (at -d) clockwise, theta (at +d)
    # counter-clockwise, each by about its stroke / (2 d).
    st = _built("xytheta")[1]
    for stack, axis, sign in (("y_piezo", "y", -1.0), ("theta_piezo", "theta", 1.0)):
        u = np.zeros(model.nu)
        u[names.index(stack)] = 100.0
        yaw = float(jr[2] @ lin.static_displacement(lin.actuation @ u))
        assert sign * yaw == pytest.approx(st.axes[axis].travel / (2.0 * d), rel=0.1)
