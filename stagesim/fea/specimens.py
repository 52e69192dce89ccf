"""Single-flexure layouts for FEA self-checks: a notch or a leaf between a clamped block and a rigid block.

Each specimen is an ordinary :class:`~stagesim.layout.Layout`, so it runs through the same profile,
mesh and FEA code as a stage:

* the frame block (clamped) on the side x < x_0 of the flexure: its root face is fully fixed;
* the flexure (a right-circular notch, span 2R, or a leaf of length l);
* on the far side a rigid block: an explicit-mass part, hence a rigid pad (:mod:`stagesim.fea.profile`)
  whose nodes follow one rigid motion exactly, the set-up of the closed-form compliances
  (flexure-equations.md §1.1: "hinge fixed at one end, loaded at the other"; §1.6: rigid end blocks);
* or, for a free cantilever, the leaf alone as an elastic part.

Geometry (world x along the flexure, y across it): the flexure spans x in [0, span], centre at
x = span / 2; blocks are ``block`` long and ``width`` wide.
"""

from __future__ import annotations

from stagesim.design import MaterialSpec, StageDesign
from stagesim.flexures.beam import beam_stiffness
from stagesim.flexures.notch import notch_stiffness
from stagesim.layout import FRAME, Flexure, Layout, Part, Solid

__all__ = ["notch_specimen", "leaf_specimen", "cantilever_specimen", "notch_chain_specimen", "TIP", "BEAM",
           "CHAIN_BLOCK"]

#: Name of the rigid block part and of the free cantilever part.
TIP = "block"
BEAM = "beam"
#: Mass of the rigid block [kg]: irrelevant for statics, small for modes.
TIP_MASS = 1e-6


def _design(E: float, nu: float, b: float, rho: float) -> StageDesign:
    # The closed forms as they are (no 3-D leaf factors): the specimens check them against the FEA.
    return StageDesign(name="specimen", plate_thickness=b, leaf_model="timoshenko",
                       material=MaterialSpec(youngs_modulus=E, poisson_ratio=nu, density=rho))


def _rect(x0: float, x1: float, y0: float, y1: float):
    return ((x0, y0), (x1, y0), (x1, y1), (x0, y1))


_AXES = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def notch_specimen(E: float, nu: float, b: float, R: float, t: float, rho: float = 2810.0,
                   block: float | None = None) -> Layout:
    """A right-circular notch (radius R, throat t [m]) from a clamped block to a rigid block.

    E [Pa], nu [-], b depth [m], rho [kg/m^3]; blocks `block` long (default 2R) [m] and t + 2R wide.
    The notch centre is at (R, 0).
    """
    block = 2.0 * R if block is None else block
    zb = (-0.5 * b, 0.5 * b)
    w = t + 2.0 * R
    tip = Part(TIP, (Solid(_rect(2.0 * R, 2.0 * R + block, -0.5 * w, 0.5 * w), *zb),), "block", mass=TIP_MASS)
    k = notch_stiffness(E, nu, b, R, t)
    flex = Flexure("notch", FRAME, TIP, "circular", (R, 0.0, 0.0), _AXES, k, b, t, 2.0 * R, R, None, (),
                   "notch", None)
    frame = (Solid(_rect(-block, 0.0, -0.5 * w, 0.5 * w), *zb),)
    return Layout(_design(E, nu, b, rho), (tip,), (flex,), (), (), frame)


def leaf_specimen(E: float, nu: float, b: float, l: float, t: float, rho: float = 2810.0,
                  block: float | None = None) -> Layout:
    """A leaf (length l, thickness t [m]) from a clamped block to a rigid block; leaf on x in [0, l]."""
    block = max(4.0 * t, 0.2 * l) if block is None else block
    zb = (-0.5 * b, 0.5 * b)
    w = 4.0 * t
    tip = Part(TIP, (Solid(_rect(l, l + block, -0.5 * w, 0.5 * w), *zb),), "block", mass=TIP_MASS)
    leaf = Solid(_rect(0.0, l, -0.5 * t, 0.5 * t), *zb)
    flex = Flexure("leaf", FRAME, TIP, "beam", (0.5 * l, 0.0, 0.0), _AXES, beam_stiffness(E, nu, b, l, t), b, t,
                   l, None, None, (leaf,), "leaf", None)
    frame = (Solid(_rect(-block, 0.0, -0.5 * w, 0.5 * w), *zb),)
    return Layout(_design(E, nu, b, rho), (tip,), (flex,), (), (), frame)


def cantilever_specimen(E: float, nu: float, b: float, l: float, t: float, rho: float = 2810.0) -> Layout:
    """A free cantilever: the beam (length l, thickness t [m]) is an elastic part clamped at x = 0."""
    zb = (-0.5 * b, 0.5 * b)
    beam = Part(BEAM, (Solid(_rect(0.0, l, -0.5 * t, 0.5 * t), *zb),), "beam")
    frame = (Solid(_rect(-2.0 * t, 0.0, -t, t), *zb),)
    return Layout(_design(E, nu, b, rho), (beam,), (), (), (), frame)


#: Names of the same-material blocks of :func:`notch_elastic_specimen` and :func:`block_face_specimen`.
ROOT_BLOCK = "root_block"
TIP_BLOCK = "tip_block"


def notch_elastic_specimen(E: float, nu: float, b: float, R: float, t: float, rho: float = 2810.0,
                           block: float | None = None, width: float | None = None,
                           end: float | None = None) -> Layout:
    """A right-circular notch between two blocks of the same material, clamped and loaded far from it.

    The notch (radius R, throat t [m], centre (R, 0)) joins an elastic block x in [-block, 0] (part
    ``ROOT_BLOCK``), whose far end x in [-block - end, -block] is a clamped frame block, to an elastic
    block x in [2R, 2R + block] (part ``TIP_BLOCK``) loaded through a rigid pad x in
    [2R + block, 2R + block + end] (part ``TIP``). Blocks and pads are `width` wide (default t + 2R,
    the notch's end line; wider blocks back the end line with material on both sides). Defaults:
    block = 3R, end = R. E [Pa], nu [-], b depth [m], rho [kg/m^3].
    """
    block = 3.0 * R if block is None else block
    end = R if end is None else end
    w = t + 2.0 * R
    width = w if width is None else width
    zb = (-0.5 * b, 0.5 * b)
    hw = 0.5 * width
    root = Part(ROOT_BLOCK, (Solid(_rect(-block, 0.0, -hw, hw), *zb),), "block")
    tip_block = Part(TIP_BLOCK, (Solid(_rect(2.0 * R, 2.0 * R + block, -hw, hw), *zb),), "block")
    pad = Part(TIP, (Solid(_rect(2.0 * R + block, 2.0 * R + block + end, -hw, hw), *zb),), "block", mass=TIP_MASS)
    k = notch_stiffness(E, nu, b, R, t)
    flex = Flexure("notch", ROOT_BLOCK, TIP_BLOCK, "circular", (R, 0.0, 0.0), _AXES, k, b, t, 2.0 * R, R, None, (),
                   "notch", None)
    frame = (Solid(_rect(-block - end, -block, -hw, hw), *zb),)
    return Layout(_design(E, nu, b, rho), (root, tip_block, pad), (flex,), (), (), frame)


def block_face_specimen(E: float, nu: float, b: float, R: float, t: float, side: str, rho: float = 2810.0,
                        block: float | None = None, width: float | None = None, end: float | None = None,
                        face: float | None = None) -> Layout:
    """One block of :func:`notch_elastic_specimen` alone, its notch face made rigid (no notch).

    The face is the notch's end line (t + 2R wide, centred on y = 0), covered by a rigid sliver `face`
    long (default R/20). ``side="root"``: the block x in [-block, 0] clamped at its far end as in
    :func:`notch_elastic_specimen`, the sliver x in [0, face] a rigid pad (part ``TIP``, the load point).
    ``side="tip"``: the sliver x in [2R - face, 2R] clamped (a frame block), the block x in [2R, 2R + block]
    loaded through its far rigid pad (part ``TIP``). Either way the compliance of ``TIP`` is that of the block
    between a rigid notch face and its far end: what a condensed elastic part with a rigidly tied interface
    adds to a notch in series. Lengths [m], E [Pa], nu [-], rho [kg/m^3].
    """
    block = 3.0 * R if block is None else block
    end = R if end is None else end
    face = R / 20.0 if face is None else face
    w = t + 2.0 * R
    width = w if width is None else width
    zb = (-0.5 * b, 0.5 * b)
    hw = 0.5 * width
    if side == "root":
        body = Part(ROOT_BLOCK, (Solid(_rect(-block, 0.0, -hw, hw), *zb),), "block")
        pad = Part(TIP, (Solid(_rect(0.0, face, -0.5 * w, 0.5 * w), *zb),), "block", mass=TIP_MASS)
        frame = (Solid(_rect(-block - end, -block, -hw, hw), *zb),)
    elif side == "tip":
        body = Part(TIP_BLOCK, (Solid(_rect(2.0 * R, 2.0 * R + block, -hw, hw), *zb),), "block")
        pad = Part(TIP, (Solid(_rect(2.0 * R + block, 2.0 * R + block + end, -hw, hw), *zb),), "block",
                   mass=TIP_MASS)
        frame = (Solid(_rect(2.0 * R - face, 2.0 * R, -0.5 * w, 0.5 * w), *zb),)
    else:
        raise ValueError(f"side must be 'root' or 'tip', got {side!r}")
    return Layout(_design(E, nu, b, rho), (body, pad), (), (), (), frame)


#: Name of the elastic middle block of :func:`notch_chain_specimen`.
CHAIN_BLOCK = "mid"


def notch_chain_specimen(E: float, nu: float, b: float, R: float, t: float, rho: float = 2810.0,
                         block: float | None = None, width: float | None = None,
                         end: float | None = None) -> tuple[Layout, tuple[float, float, float]]:
    """A chain the lumped model can build: frame, notch A, an elastic block, notch B, a rigid tip block.

    Notch A (centre (R, 0)) joins the clamped frame block x in [-end, 0] to the block ``CHAIN_BLOCK``
    x in [2R, 2R + block] (`width` wide, default 2 (t + 2R); length default 3R), an ordinary elastic part
    with two flexures; notch B (centre (3R + block, 0)) joins it to the rigid tip ``TIP`` (an explicit
    mass, a rigid pad in the FEA) x in [4R + block, 4R + block + end]. The tip's compliance about
    notch B's centre, the returned point [m], is what both models are compared on (the root zones of
    both notches sit on the elastic block). E [Pa], nu [-], lengths [m], rho [kg/m^3].
    """
    block = 3.0 * R if block is None else block
    end = R if end is None else end
    w = t + 2.0 * R
    width = 2.0 * w if width is None else width
    zb = (-0.5 * b, 0.5 * b)
    k = notch_stiffness(E, nu, b, R, t)
    x_b = 3.0 * R + block
    a = Flexure("A", FRAME, CHAIN_BLOCK, "circular", (R, 0.0, 0.0), _AXES, k, b, t, 2.0 * R, R, None, (), "A", None)
    n = Flexure("B", CHAIN_BLOCK, TIP, "circular", (x_b, 0.0, 0.0), _AXES, k, b, t, 2.0 * R, R, None, (), "B", None)
    mid = Part(CHAIN_BLOCK, (Solid(_rect(2.0 * R, 2.0 * R + block, -0.5 * width, 0.5 * width), *zb),), "block")
    tip = Part(TIP, (Solid(_rect(4.0 * R + block, 4.0 * R + block + end, -0.5 * w, 0.5 * w), *zb),), "block",
               mass=TIP_MASS)
    frame = (Solid(_rect(-end, 0.0, -0.5 * w, 0.5 * w), *zb),)
    return Layout(_design(E, nu, b, rho), (mid, tip), (a, n), (), (), frame), (x_b, 0.0, 0.0)
