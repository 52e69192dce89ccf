"""Elastic parts and the condensed mechanism (stagesim.elastic, stagesim.condensed, stagesim.fea.condense).

Exactness checks (formulation against formulation, no tolerance but rounding) and physics checks of the
condensation; the comparison with the continuum FEA of the whole plate is `stagesim check`
(tests/test_check.py, docs/fea.md).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from stagesim.condensed import _constrained_minimum, mechanism_stiffness, shift, world_stiffness
from stagesim.design import load_design
from stagesim.design.write import replace_key
from stagesim.elastic import ElasticPart, condensation_content, elastic_parts, is_elastic, part_nodes
from stagesim.exceptions import DesignError
from stagesim.fea.condense import condensed_part_stiffness
from stagesim.fea.mesh import MeshSettings
from stagesim.fea.model import FeaSettings, rigid_basis
from stagesim.fea.profile import material_regions, plate_profile
from stagesim.layout import build_layout
from stagesim.linear import linear_system
from stagesim.mjcf import build_model, flexure_deformation_rows
from stagesim.modes import compute_modes


@pytest.fixture(scope="module")
def layout(mixed_design):
    # The first layout (models/yong2009_mixed.toml): rigid parts by its setting, the same plate elastic below.
    return build_layout(mixed_design)


@pytest.fixture(scope="module")
def elastic_layout(mixed_design):
    design = dataclasses.replace(mixed_design,
                                 simulation=dataclasses.replace(mixed_design.simulation, parts="elastic"))
    return build_layout(design)


def test_leaf_pair_links_are_exactly_the_pair(layout):
    """The two leaves of a pair, each a spring at its own centre, sum to the pair's lumped stiffness
    (FlexureStiffness.parallel_pair inverted; exact to rounding)."""
    pairs = [f for f in layout.flexures if f.kind == "beam_pair"]
    assert pairs
    for flex in pairs:
        links = flex.links()
        assert len(links) == 2
        total = sum(shift(np.subtract(point, flex.centre)).T @ world_stiffness(flex, k) @ shift(np.subtract(point, flex.centre))
                    for _, point, k in links)
        K = world_stiffness(flex)
        assert np.abs(total - K).max() < 1e-12 * np.abs(K).max()


def test_condensed_formulation_with_rigid_parts_is_the_joint_tree(layout):
    """One body per part and one mechanism element give the same linear model as the tree of joint
    springs with loop elements (both exact descriptions of the same springs): modes to 1e-9."""
    tree, _, _ = build_model(layout, visual=False, choose_step=False, elastic={})
    cond, info, _ = build_model(layout, visual=False, choose_step=False, elastic={}, condensed=True)
    assert info.stiffness is not None and info.elastic == ()
    f_tree = compute_modes(tree, linear_system(tree), 12).frequencies_hz()
    f_cond = compute_modes(cond, linear_system(cond), 12).frequencies_hz()
    assert np.max(np.abs(f_cond / f_tree - 1.0)) < 1e-9


def test_condensed_flexure_deformation_is_the_relative_motion(layout):
    """With rigid parts the condensed formulation's flexure deformation (through the bodies' motions) is
    the parts' relative motion at the flexure centre; for a leaf pair the force-equivalent deformation
    of its two leaves is the same rigid relative motion (1e-9 of the largest entry)."""
    model, info, _ = build_model(layout, visual=False, choose_step=False, elastic={}, condensed=True)
    rows = flexure_deformation_rows(model, info, layout)
    plain = flexure_deformation_rows(model, dataclasses.replace(info, stiffness=None), layout)
    for name, D in rows.items():
        assert np.abs(D - plain[name]).max() < 1e-9 * max(np.abs(plain[name]).max(), 1.0)


def _bar_part_condensation(layout, coupling):
    profile = plate_profile(layout)
    part = "x_drive_bar"
    nodes = part_nodes(layout, part)
    settings = FeaSettings(analysis="plane_stress", mesh=MeshSettings(elements_across=4, part_size=2e-3))
    return nodes, condensed_part_stiffness(profile, part, {n.name: n.point for n in nodes}, settings,
                                           coupling={n.name: coupling for n in nodes})


@pytest.mark.parametrize("coupling", ["rigid", "distributing"])
def test_condensation_is_free_and_its_mean_motion_reproduces_rigid_motions(layout, coupling):
    """K_c has the part's rigid motions as null space (a free part), and the mean-motion operator A
    returns a rigid motion of the masters exactly: to rounding of the sparse solve (1e-8 of |K_c|; for
    A, whose rotation row is in 1/m, 1e-6 of |A|: the distributing KKT system mixes stiffness ~1e9 N/m
    with unit constraint rows, a condition number near 1e10)."""
    nodes, c = _bar_part_condensation(layout, coupling)
    # (3 n, 3): master motions (u_x, u_y, theta_z) of unit rigid motions about the centre
    G = np.vstack([np.vstack([rigid_basis(np.array(n.point)[:2, None], c.centre[:2]), [0.0, 0.0, 1.0]])
                   for n in nodes])
    assert np.abs(c.K @ G).max() < 1e-8 * np.abs(c.K).max()
    assert np.abs(c.mean_motion @ G - np.eye(3)).max() < 1e-6 * np.abs(c.mean_motion).max()


def test_distributing_coupling_is_softer_than_rigid(layout):
    """A distributing face constrains less than a rigid one, so K_rigid - K_dist is positive
    semi-definite (the minimum energy over a larger set is lower); eigenvalues >= -1e-9 |K|."""
    _, rigid = _bar_part_condensation(layout, "rigid")
    _, dist = _bar_part_condensation(layout, "distributing")
    w = np.linalg.eigvalsh(rigid.K - dist.K)
    assert w.min() > -1e-9 * np.abs(rigid.K).max()
    assert w.max() > 1e-3 * np.abs(rigid.K).max()  # and it does release something


def test_interior_compliance_is_a_compliance_and_grows_with_freer_faces(layout):
    """The interior compliance C_i (the mean motion under the part's own rigid-body inertia load with its
    faces held; stagesim.fea.condense) is symmetric positive semi-definite and non-zero in every
    direction of the plane, and a distributing face, which holds less than a rigid one, gives the larger
    one: C_dist - C_rigid positive semi-definite (round-off: 1e-9 of |C|)."""
    _, rigid = _bar_part_condensation(layout, "rigid")
    _, dist = _bar_part_condensation(layout, "distributing")
    for c in (rigid, dist):
        Ci = c.interior_compliance
        assert Ci.shape == (3, 3)
        assert np.abs(Ci - Ci.T).max() < 1e-12 * np.abs(Ci).max()
        w = np.linalg.eigvalsh(Ci)
        assert w.min() > 0.0
    w = np.linalg.eigvalsh(dist.interior_compliance - rigid.interior_compliance)
    assert w.min() > -1e-9 * np.abs(dist.interior_compliance).max()
    assert w.max() > 1e-3 * np.abs(dist.interior_compliance).max()


def test_which_parts_are_elastic(layout, elastic_layout):
    """Rigid by the design's setting; elastic with plate material and two flexures or more; a part a
    stack drives stays rigid (its stack is its slide joint)."""
    assert not any(is_elastic(layout, p) for p in layout.parts)
    names = {p.name for p in elastic_layout.parts if is_elastic(elastic_layout, p)}
    driven = {s.tip for s in elastic_layout.stacks}
    assert driven and not (names & driven)
    assert {"platform", "x_lever", "y_lever"} <= names


@pytest.mark.slow
def test_elastic_parts_lower_every_mode_and_the_stiffness(elastic_layout, layout, tmp_path_factory):
    """Parts that deform can only lower the stiffness: every mode of the elastic model is below the
    rigid one (Rayleigh), and K_rigid - K_elastic is positive semi-definite on the bodies' motions."""
    cache = tmp_path_factory.getbasetemp() / "stagesim-cache"
    el = elastic_parts(elastic_layout, cache)
    assert el and all(isinstance(e, ElasticPart) for e in el.values())
    rigid, _, _ = build_model(layout, visual=False, choose_step=False, elastic={}, condensed=True)
    elastic, info, _ = build_model(elastic_layout, visual=False, choose_step=False, elastic=el)
    assert set(info.elastic) == set(el)
    f_r = compute_modes(rigid, linear_system(rigid), 12).frequencies_hz()
    f_e = compute_modes(elastic, linear_system(elastic), 12).frequencies_hz()
    assert np.all(f_e < f_r)
    origins = {b: o for b, o in zip(info.stiffness.bodies, info.stiffness.origins)}
    K_r = mechanism_stiffness(layout, {}, origins).K
    w = np.linalg.eigvalsh(K_r - info.stiffness.K)
    assert w.min() > -1e-9 * np.abs(K_r).max()


def test_part_mesh_refinement_reaches_the_condensation(tmp_path):
    """simulation.part_mesh_refinement condenses the parts on the refined mesh (stagesim.elastic.part_mesh):
    the notch block's condensed stiffness changes, by more than rounding (1e-6) and by less than 5 % in
    every diagonal term (the default mesh is within 0.5 % of the 3-across one for the lever, module notes
    of stagesim.elastic; 5 % leaves room for a small block's stub-dominated terms)."""
    design = load_design(Path(__file__).parent / "data" / "notch_block.toml")
    design = dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, parts="elastic"))
    fine = dataclasses.replace(design, simulation=dataclasses.replace(design.simulation, part_mesh_refinement=1.5))
    coarse_parts = elastic_parts(build_layout(design), tmp_path)
    fine_parts = elastic_parts(build_layout(fine), tmp_path)
    assert set(coarse_parts) == set(fine_parts) and coarse_parts
    for name in coarse_parts:
        a, b = np.diag(coarse_parts[name].stiffness), np.diag(fine_parts[name].stiffness)
        change = np.abs(b / a - 1.0)
        assert change.max() > 1e-6
        assert change.max() < 0.05


def _saddle_problem(rng, definite: bool, nx: int = 30, ne: int = 12, nc: int = 6):
    """A random mechanism-sized problem of _constrained_minimum: Hxx, Hxe, Hee of a positive definite H
    (its first node direction held by nothing when not `definite`), the ties C and D."""
    A = rng.normal(size=(nx + ne, nx + ne))
    H = A @ A.T + (nx + ne) * np.eye(nx + ne)
    if not definite:  # a node direction held by nothing but the ties: H_xx singular
        H[0, :] = H[:, 0] = 0.0
    return H[:nx, :nx], H[:nx, nx:], H[nx:, nx:], rng.normal(size=(nc, nx)), rng.normal(size=(nc, ne))


@pytest.mark.parametrize("definite, zero_columns", [(True, False), (False, False), (True, True)])
def test_constrained_minimum_solves_the_saddle_point_system(definite, zero_columns):
    # The mechanism's node motions: Cholesky + Schur complement when H_xx is positive definite, the
    # saddle-point system by LU otherwise; both must equal the dense solve of [[H, C^T], [C, 0]] and give
    # K = S^T H S by the reduced form H_ee + H_ex R - D^T Lam (stagesim.condensed). Round-off tolerance.
    Hxx, Hxe, Hee, C, D = _saddle_problem(np.random.default_rng(7), definite)
    if zero_columns:  # bodies reaching the nodes only through the ties (elastic parts): solved apart
        Hxe[:, [1, 4, 5]] = 0.0
    nx, ne, nc = Hxx.shape[0], Hee.shape[0], C.shape[0]
    R, Lam = _constrained_minimum(Hxx, Hxe, C, D)
    kkt = np.block([[Hxx, C.T], [C, np.zeros((nc, nc))]])
    expected = np.linalg.solve(kkt, np.vstack([-Hxe, D]))
    np.testing.assert_allclose(R, expected[:nx], rtol=0, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_allclose(Lam, expected[nx:], rtol=0, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_allclose(C @ R, D, atol=1e-10)
    S = np.vstack([R, np.eye(ne)])  # rows: xi, then eta
    Hfull = np.block([[Hxx, Hxe], [Hxe.T, Hee]])
    np.testing.assert_allclose(Hee + Hxe.T @ R - D.T @ Lam, S.T @ Hfull @ S, rtol=1e-10, atol=1e-10 * np.abs(Hee).max())


@pytest.mark.parametrize("definite", [True, False])
def test_constrained_minimum_with_interior_compliance(definite):
    # simulation.part_inertia = "static": the ties C xi - Ci lambda = D eta (stagesim.condensed), delta =
    # D eta - C xi carrying the energy 1/2 delta^T Ci^-1 delta. Both branches must equal the dense solve of
    # [[H, C^T], [C, -Ci]], and the reduced form H_ee + H_ex R - D^T Lam must be the Hessian of the whole
    # energy, S^T H S + (D - C R)^T Ci^-1 (D - C R). Round-off tolerance.
    rng = np.random.default_rng(11)
    Hxx, Hxe, Hee, C, D = _saddle_problem(rng, definite)
    nx, ne, nc = Hxx.shape[0], Hee.shape[0], C.shape[0]
    B = rng.normal(size=(nc, nc))
    Ci = 1e-2 * (B @ B.T + nc * np.eye(nc))
    R, Lam = _constrained_minimum(Hxx, Hxe, C, D, Ci)
    kkt = np.block([[Hxx, C.T], [C, -Ci]])
    expected = np.linalg.solve(kkt, np.vstack([-Hxe, D]))
    np.testing.assert_allclose(R, expected[:nx], rtol=0, atol=1e-10 * np.abs(expected).max())
    np.testing.assert_allclose(Lam, expected[nx:], rtol=0, atol=1e-10 * np.abs(expected).max())
    S = np.vstack([R, np.eye(ne)])
    Hfull = np.block([[Hxx, Hxe], [Hxe.T, Hee]])
    gap = D - C @ R
    whole = S.T @ Hfull @ S + gap.T @ np.linalg.solve(Ci, gap)
    np.testing.assert_allclose(Hee + Hxe.T @ R - D.T @ Lam, whole, rtol=1e-9, atol=1e-9 * np.abs(whole).max())
    # Ci -> 0 is the Guyan tie.
    R0, _ = _constrained_minimum(Hxx, Hxe, C, D)
    R1, _ = _constrained_minimum(Hxx, Hxe, C, D, 1e-12 * Ci)
    np.testing.assert_allclose(R1, R0, rtol=0, atol=1e-8 * np.abs(R0).max())


def test_unknown_part_inertia_model_is_named():
    design = load_design(Path(__file__).resolve().parent / "data" / "notch_block.toml")
    with pytest.raises(DesignError, match="simulation.part_inertia"):
        replace_key(design, "simulation.part_inertia", "craig_bampton")


def test_a_condensation_depends_on_the_leaves_joined_to_its_part(default_design):
    """The cache content of a part's condensation (stagesim.elastic.condensation_content) holds every
    plate region meshed with it, a leaf pair's leaves included (regions ``<pair>[i]``, owner the pair): a
    thinner leaf changes the interface faces of the condensed part, so a sweep of the leaf thickness,
    which leaves the leaf centres where they are, must not reuse the condensation of another thickness."""
    def content(design):
        lay = build_layout(design)
        nodes = part_nodes(lay, "x_drive_bar")
        kinds = {f.name: f.kind for f in lay.flexures}
        regions = material_regions(lay)
        out = condensation_content("x_drive_bar", nodes, lay, regions, kinds, FeaSettings(analysis="3d"),
                                   design.material.resolve())
        return out, {r.name for r in out[0]}

    base, names = content(default_design)
    assert {"x_drive_pair[0]", "x_drive_pair[1]"} <= names
    thinner, _ = content(replace_key(default_design, "templates.axis.flexures.drive_pair.thickness", 0.5e-3))
    assert thinner[4] == base[4]  # the attachment points stay
    assert thinner != base
