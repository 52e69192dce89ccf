"""The stagesim.flexure spring element (compiled passive-force plugin) on small test mechanisms.

Checks, each against an independent reference: the force is the gradient of the element's energy
(finite differences), the linear stiffness and damping the analytic J^T K J and J^T C J, energy is
conserved without damping, a loop closed by the element has the modes of the same loop closed by a weld
(and of the rigid-loop matrix model), lumping parallel flexures is exact in the linear model, and bad
configuration is refused at compile time with the key, value and unit.
"""

import base64

import mujoco
import numpy as np
import pytest

import stagesim  # noqa: F401  (loads the plugin libraries)
from stagesim import plugins
from stagesim.elements import (
    ElementSpec, element_energy, element_jacobian, format_matrix, lump, model_elements, parse_matrix,
)
from stagesim.linear import linear_system

K_DIAG = "1000000.0 2000000.0 3000000.0 10.0 20.0 30.0"
QUAT = "0.9 0.1 0.3 0.2"


def two_body_xml(stiffness=K_DIAG, damping="", integrator="RK4", timestep=1e-5, extra_config=""):
    damping_cfg = f'<config key="damping" value="{damping}"/>' if damping else ""
    return f"""
<mujoco>
  <option timestep="{timestep}" integrator="{integrator}" gravity="0 0 0"/>
  <extension><plugin plugin="stagesim.flexure"><instance name="e1">
     <config key="site1" value="s1"/><config key="site2" value="s2"/>
     <config key="stiffness" value="{stiffness}"/>{damping_cfg}{extra_config}
  </instance></plugin></extension>
  <worldbody>
    <body name="a">
      <joint name="ax" type="slide" axis="1 0 0" stiffness="5e5"/>
      <joint name="az" type="hinge" axis="0 0 1" stiffness="50"/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 2e-4 3e-4"/>
      <site name="s1" pos="0.01 0.02 0" quat="{QUAT}"/>
    </body>
    <body name="b" pos="0.02 0.01 0.005">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.05" diaginertia="2e-5 3e-5 1e-5"/>
      <site name="s2" pos="-0.01 0.01 -0.005" quat="{QUAT}"/>
    </body>
  </worldbody>
</mujoco>"""


def plugin_force(model, data):
    """The element's generalised force: qfrc_passive minus the joints' own springs and dampers."""
    mujoco.mj_forward(model, data)
    return data.qfrc_passive - data.qfrc_spring - data.qfrc_damper


def perturbed(model, qpos, i, eps):
    q = qpos.copy()
    dq = np.zeros(model.nv)
    dq[i] = eps
    mujoco.mj_integratePos(model, q, dq, 1.0)
    return q


@pytest.fixture(scope="module")
def two_body():
    model = mujoco.MjModel.from_xml_string(two_body_xml(damping="3.0 1.0 2.0 0.01 0.02 0.03"))
    return model, model_elements(model)[0]


def test_force_is_the_gradient_of_the_element_energy_at_large_rotation(two_body):
    # A conservative element: Q = -dU/dq exactly, also far from the reference (0.4 rad, 50 um), where a
    # force law K e without the SO(3) Jacobian would be off by O(theta) (about 10 %).
    model, element = two_body
    data = mujoco.MjData(model)
    data.qpos[:2] = [1e-3, 0.05]
    data.qpos[2:5] += np.array([3e-5, -5e-5, 2e-5])
    quat = np.array([1.0, 0.1, -0.2, 0.15])
    data.qpos[5:9] = quat / np.linalg.norm(quat)
    force = plugin_force(model, data)
    q0 = data.qpos.copy()
    eps = 1e-7
    grad = np.zeros(model.nv)
    for i in range(model.nv):
        for sign in (1.0, -1.0):
            data.qpos[:] = perturbed(model, q0, i, sign * eps)
            mujoco.mj_kinematics(model, data)
            grad[i] += sign * element_energy(data, element) / (2 * eps)
    # central differences at eps = 1e-7: truncation ~eps^2 and round-off ~1e-16 U/eps, both < 1e-8
    np.testing.assert_allclose(force, -grad, rtol=0, atol=1e-8 * np.max(np.abs(grad)))


def test_linear_stiffness_and_damping_equal_the_analytic_jt_k_j(two_body):
    # At the reference configuration the element's tangent stiffness is J^T K J (no geometric term:
    # the force is zero there), checked against central differences of the compiled forces.
    model, element = two_body
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    J = element_jacobian(model, data, element)
    K_analytic = J.T @ element.stiffness @ J
    C_analytic = J.T @ element.damping @ J
    eps = 1e-6
    K_fd = np.zeros((model.nv, model.nv))
    C_fd = np.zeros((model.nv, model.nv))
    q0 = model.qpos0.copy()
    for i in range(model.nv):
        cols = []
        for sign in (1.0, -1.0):
            data.qpos[:] = perturbed(model, q0, i, sign * eps)
            data.qvel[:] = 0.0
            cols.append(plugin_force(model, data))
        K_fd[:, i] = -(cols[0] - cols[1]) / (2 * eps)
        data.qpos[:] = q0
        vcols = []
        for sign in (1.0, -1.0):
            data.qvel[:] = 0.0
            data.qvel[i] = sign * eps
            vcols.append(plugin_force(model, data))
        C_fd[:, i] = -(vcols[0] - vcols[1]) / (2 * eps)
    # The acceptance figure of the issue: 1e-9 relative to the largest entry. The force is smooth, so
    # central differences at 1e-6 leave ~1e-12 truncation and ~1e-10 round-off.
    np.testing.assert_allclose(K_fd, K_analytic, rtol=0, atol=1e-9 * np.max(np.abs(K_analytic)))
    np.testing.assert_allclose(C_fd, C_analytic, rtol=0, atol=1e-9 * np.max(np.abs(C_analytic)))
    # and linear_system() adds exactly this to the joint springs
    lin = linear_system(model)
    joint_k = np.diag(model.jnt_stiffness[model.dof_jntid])
    np.testing.assert_allclose(lin.stiffness - joint_k, K_analytic, rtol=0, atol=1e-12 * np.max(np.abs(K_analytic)))


def test_element_frame_stiffness_is_the_configured_matrix():
    # With body 1 fixed and body 2 free, moving site 2 by a small twist in the site-1 frame returns
    # exactly -K times the twist as the wrench on body 2: the 6x6 itself, not only J^T K J.
    full = np.array([[4e6, 1e5, 0, 0, 0, 2e3], [1e5, 3e6, 0, 0, 0, 0], [0, 0, 5e6, 0, 0, 0],
                     [0, 0, 0, 20.0, 0, 0], [0, 0, 0, 0, 30.0, 0], [2e3, 0, 0, 0, 0, 40.0]])
    xml = two_body_xml(stiffness=format_matrix(full))
    model = mujoco.MjModel.from_xml_string(xml)
    element = model_elements(model)[0]
    np.testing.assert_array_equal(element.stiffness, full)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    J = element_jacobian(model, data, element)
    # the free joint's dofs (2..7) move body 2; J restricted to them maps onto e invertibly
    Jb = J[:, 2:]
    K_free = (Jb.T @ full @ Jb)
    lin = linear_system(model)
    np.testing.assert_allclose(lin.stiffness[2:, 2:], K_free, rtol=1e-12, atol=1e-9)
    left = np.linalg.solve(Jb.T, K_free)  # J^-T K_free
    back = np.linalg.solve(Jb.T, left.T).T  # J^-T K_free J^-1 = K
    np.testing.assert_allclose(back, full, rtol=1e-9, atol=1e-9 * np.max(np.abs(full)))


def energy_drift(timestep: float, duration: float = 0.2) -> float:
    """Largest relative change of the total energy (kinetic, joint springs, element) over `duration`."""
    model = mujoco.MjModel.from_xml_string(two_body_xml(timestep=timestep))
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    element = model_elements(model)[0]
    data = mujoco.MjData(model)
    data.qvel[:] = [0.02, 1.0, 0.01, -0.02, 0.015, 3.0, -2.0, 4.0]

    def energy():
        mujoco.mj_forward(model, data)
        return data.energy[0] + data.energy[1] + element_energy(data, element)

    e0 = energy()
    nstep = int(round(duration / timestep))
    worst = 0.0
    for _ in range(100):
        mujoco.mj_step(model, data, nstep=nstep // 100)
        worst = max(worst, abs(energy() - e0) / e0)
    mujoco.mj_forward(model, data)
    assert element_energy(data, element) > 1e-3 * e0, "the test must actually deform the element"
    return worst


def test_energy_is_conserved_without_damping():
    # 10^5 RK4 steps of 2 us (the stiffest mode, 3e6 N/m on 50 g, at omega h = 0.015), at rotations up to
    # about 0.1 rad. RK4's own energy error scales as h^4: halving the step must divide the drift by about
    # 16, which shows that what is left is the integrator's, not a non-conservative force (whose drift
    # would not fall with h).
    fine = energy_drift(2e-6)
    coarse = energy_drift(4e-6)
    assert fine < 1e-6
    assert coarse / fine > 8.0


def test_damping_dissipates():
    model = mujoco.MjModel.from_xml_string(two_body_xml(damping="300.0 100.0 200.0 0.001 0.002 0.003"))
    model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_ENERGY)
    element = model_elements(model)[0]
    data = mujoco.MjData(model)
    data.qvel[:] = [0.02, 1.0, 0.01, -0.02, 0.015, 3.0, -2.0, 4.0]
    energies = []
    for _ in range(50):
        mujoco.mj_step(model, data, nstep=200)
        mujoco.mj_forward(model, data)
        energies.append(data.energy[0] + data.energy[1] + element_energy(data, element))
    assert np.all(np.diff(energies) <= 1e-12 * energies[0])
    assert energies[-1] < 0.5 * energies[0]


LOOP_XML = """
<mujoco>
  <option timestep="1e-6" gravity="0 0 0"/>
  {extension}
  <worldbody>
    <body name="b1">
      <joint name="j1" type="slide" axis="1 0 0" stiffness="1e8"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      <body name="b2">
        <joint name="j2" type="slide" axis="1 0 0" stiffness="5e7"/>
        <inertial pos="0 0 0" mass="0.05" diaginertia="1e-6 1e-6 1e-6"/>
        <site name="s2"/>
      </body>
    </body>
    <body name="b3">
      <joint name="j3" type="slide" axis="1 0 0" stiffness="1e8"/>
      <inertial pos="0 0 0" mass="0.01" diaginertia="1e-6 1e-6 1e-6"/>
      <site name="s3"/>
      {ghost}
    </body>
  </worldbody>
  {equality}
</mujoco>"""


def loop_modes(kind):
    # world -> b1 (k1 = 1e8, 10 g) -> b2 (k2 = 5e7, 50 g); world -> b3 (k3 = 1e8, 10 g); b3 and b2 joined
    # by a stiff x spring k_loop (element), or by that spring on a massless-ish ghost welded to b2.
    k_loop = 2e9
    if kind == "element":
        ext = f"""<extension><plugin plugin="stagesim.flexure"><instance name="loop">
          <config key="site1" value="s3"/><config key="site2" value="s2"/>
          <config key="stiffness" value="{k_loop} 0 0 0 0 0"/></instance></plugin></extension>"""
        xml = LOOP_XML.format(extension=ext, ghost="", equality="")
    else:
        ghost = f"""<body name="g"><joint name="jg" type="slide" axis="1 0 0" stiffness="{k_loop}"/>
          <inertial pos="0 0 0" mass="1e-9" diaginertia="1e-12 1e-12 1e-12"/></body>"""
        eq = """<equality><weld body1="b2" body2="g" solref="2e-6 1" solimp="0.9999 0.9999 0.001"/></equality>"""
        xml = LOOP_XML.format(extension="", ghost=ghost, equality=eq)
    model = mujoco.MjModel.from_xml_string(xml)
    lin = linear_system(model)
    from scipy.linalg import eigh

    w2 = eigh(lin.reduced_stiffness, lin.reduced_mass, eigvals_only=True)
    return np.sqrt(w2[w2 > 1.0]) / (2 * np.pi)


def test_loop_closed_by_element_and_by_weld_have_the_same_modes():
    # Exact reference: the 3-DOF chain with the loop spring, eig(K, M) by hand.
    m = np.diag([0.01, 0.05, 0.01])
    k1, k2, k3, kl = 1e8, 5e7, 1e8, 2e9
    K = np.array([[k1 + k2, -k2, 0.0], [-k2, k2 + kl, -kl], [0.0, -kl, k3 + kl]])
    from scipy.linalg import eigh

    exact = np.sqrt(eigh(K, m, eigvals_only=True)) / (2 * np.pi)
    element = loop_modes("element")
    weld = loop_modes("weld")
    np.testing.assert_allclose(element[:3], exact, rtol=1e-10)
    # the weld variant has the ghost's 1e-9 kg: its modes differ from the exact ones by ~m_ghost/m
    np.testing.assert_allclose(weld[:3], exact, rtol=1e-6)


def test_lumping_parallel_flexures_is_exact_in_the_linear_model():
    # Two flexures between the same bodies, at different points and in different frames, as two elements
    # and as one lumped element: identical generalised stiffness (to round-off).
    rng = np.random.default_rng(3)

    def random_frame():
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, q)
        return R.reshape(3, 3).T  # rows = axes

    specs = [ElementSpec(centre=tuple(rng.normal(size=3) * 0.01), axes=tuple(map(tuple, random_frame())),
                         stiffness=np.diag(rng.uniform(1, 10, 6) * [1e6, 1e6, 1e6, 10, 10, 10]),
                         damping=np.diag(rng.uniform(1, 10, 6) * [1, 1, 1, 1e-5, 1e-5, 1e-5])) for _ in range(2)]
    lumped = lump(["a", "b"], specs)

    def model_with(elements):
        spec = mujoco.MjSpec()
        spec.option.gravity = [0, 0, 0]
        body = spec.worldbody.add_body(name="b", pos=[0.001, 0.002, 0.003])
        body.add_freejoint()
        body.explicitinertial = True
        body.mass = 0.1
        body.inertia = [1e-4, 1e-4, 1e-4]
        spec.activate_plugin(plugins.FLEXURE_PLUGIN_NAME)
        for k, (centre, axes, K, C) in enumerate(elements):
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.asarray(axes).T.ravel())
            spec.worldbody.add_site(name=f"w{k}", pos=list(centre), quat=quat.tolist())
            body.add_site(name=f"b{k}", pos=list(np.array(centre) - [0.001, 0.002, 0.003]), quat=quat.tolist())
            p = spec.add_plugin(name=f"e{k}", plugin_name=plugins.FLEXURE_PLUGIN_NAME, active=True)
            p.config = {"site1": f"w{k}", "site2": f"b{k}", "stiffness": format_matrix(K), "damping": format_matrix(C)}
        return spec.compile()

    separate = linear_system(model_with([(s.centre, s.axes, s.stiffness, s.damping) for s in specs]))
    combined = linear_system(model_with([(lumped.centre, lumped.axes, lumped.stiffness, lumped.damping)]))
    np.testing.assert_allclose(combined.stiffness, separate.stiffness, rtol=0,
                               atol=1e-10 * np.max(np.abs(separate.stiffness)))
    np.testing.assert_allclose(combined.damping, separate.damping, rtol=0,
                               atol=1e-10 * np.max(np.abs(separate.damping)))


def test_matrix_text_round_trip():
    full = np.arange(36.0).reshape(6, 6)
    sym = full + full.T
    np.testing.assert_array_equal(parse_matrix(format_matrix(sym)), sym)
    assert len(format_matrix(np.diag([1.0, 2, 3, 4, 5, 6])).split()) == 6
    assert len(format_matrix(sym).split()) == 21


def _b64(values) -> str:
    return "b64:" + base64.b64encode(np.asarray(values, dtype="<f8").tobytes()).decode("ascii")


def test_large_matrices_are_written_as_base64_doubles_and_the_plugin_reads_the_same_doubles():
    # format_matrix writes matrices of more than 21 numbers as "b64:" + base64 of little-endian doubles
    # (elements.TEXT_MAX): the compiled element must hold exactly the doubles of the decimal text (both
    # notations are exact), so the plugin's force on a perturbed pose is bit-identical; the plugin's
    # strtod reads hexadecimal numbers too. A 6 x 6 upper triangle (21 numbers) stays decimal; a 12 x 12
    # one (78) is base64 and parse_matrix reads it back exactly.
    rng = np.random.default_rng(3)
    a = rng.standard_normal((6, 6))
    K = a @ a.T * 1e6 + np.diag([1e7, 2e7, 3e7, 10.0, 20.0, 30.0])
    upper = K[np.triu_indices(6)].tolist()
    assert format_matrix(K) == " ".join(repr(v) for v in upper)
    forces = []
    for text in (" ".join(repr(v) for v in upper), " ".join(v.hex() for v in upper), _b64(upper),
                 " " + _b64(upper) + " "):
        model = mujoco.MjModel.from_xml_string(two_body_xml(stiffness=text))
        data = mujoco.MjData(model)
        data.qpos[:] = perturbed(model, model.qpos0, 0, 1e-4)
        forces.append(plugin_force(model, data))
    assert np.any(forces[0] != 0.0)
    np.testing.assert_array_equal(forces[0], forces[1])
    np.testing.assert_array_equal(forces[0], forces[2])
    np.testing.assert_array_equal(forces[0], forces[3])
    b = rng.standard_normal((12, 12))
    big = b + b.T
    text = format_matrix(big)
    assert text.startswith("b64:")
    np.testing.assert_array_equal(parse_matrix(text, 12), big)  # remembered
    assert parse_matrix(" " + text, 12).tobytes() == big.tobytes()  # another text: decoded


@pytest.mark.parametrize("value, expected", [
    ("b64:AAAA", "base64 of little-endian doubles"),  # 3 bytes: not whole doubles
    ("b64:@@@@AAAAAAA=", "base64 of little-endian doubles"),  # not of the alphabet
    (_b64([1.0, 2.0, 3.0, 4.0, 5.0, float("nan")]), "finite numbers"),
    (_b64([1.0, 2.0, -5.0, 1.0, 1.0, 1.0]), "negative diagonal entry 2"),
])
def test_bad_base64_matrix_is_a_compile_error_with_the_reason(value, expected):
    with pytest.raises(ValueError, match="plugin"):
        mujoco.MjModel.from_xml_string(two_body_xml(stiffness=value))
    assert expected in plugins.last_error("flexure")


def test_parsing_a_matrix_this_process_formatted_reads_the_same_numbers():
    # parse_matrix remembers the numbers of the texts format_matrix wrote (the linear analysis reads
    # every element back from the compiled model): the same doubles as parsing the text afresh, and a
    # caller's changes to the parsed matrix do not reach the next parse.
    rng = np.random.default_rng(7)
    a = rng.standard_normal((12, 12)) * 1e7
    sym = a + a.T
    text = format_matrix(sym)
    first = parse_matrix(text, 12)
    fresh = parse_matrix(" " + text, 12)  # another text of the same numbers: parsed, not remembered
    np.testing.assert_array_equal(first, fresh)
    np.testing.assert_array_equal(first, sym)
    first[0, 0] = 0.0
    np.testing.assert_array_equal(parse_matrix(text, 12), sym)


@pytest.mark.parametrize("config, expected", [
    ({"stiffness": "1 2 -5 1 1 1"}, "negative diagonal entry 2"),
    ({"stiffness": "1 2 3 4 5"}, "has 5 numbers"),
    ({"stiffness": "1 2 3 4 5 nan"}, "finite numbers"),
    ({"stiffness": ""}, "'stiffness' = '' [N/m, N/rad, N m/rad (per component)] is required"),
    # unit diagonal, 2 everywhere else: eigenvalues 11 and -1 (five times)
    ({"stiffness": " ".join("1" if i == j else "2" for i in range(6) for j in range(i, 6))},
     "not positive semidefinite"),
    ({"stiffness": " ".join(str(float(v)) for v in np.eye(6).ravel() + np.eye(6, k=1).ravel())}, "not symmetric"),
    ({"damping": "1 1 1 -1 1 1"}, "'damping'"),
    ({"damping_beta": "-1e-6"}, "'damping_beta' = '-9.9999999999999995e-07' [s] must be >= 0"),
    ({"damping_beta": "1e-6", "damping": "1 1 1 1 1 1"}, "'damping_beta' = '1e-6' [s] and 'damping' are both given"),
    ({"damping_beta": "fast"}, "'damping_beta' = 'fast' [s] must be a finite number"),
    ({"site2": "nowhere"}, "'site2' = 'nowhere' [name] is not a site of the model"),
    ({"site2": "s1b"}, "same body as its site1"),
    ({"site2": "s2 s1b"}, "lists 2 sites, site1 lists 1"),
])
def test_bad_configuration_is_a_compile_error_with_the_reason(config, expected):
    values = {"site1": "s1", "site2": "s2", "stiffness": K_DIAG, "damping": ""}
    values.update(config)
    cfg = "".join(f'<config key="{k}" value="{v}"/>' for k, v in values.items() if v != "" or k == "stiffness")
    xml = two_body_xml().replace(
        '<config key="site1" value="s1"/><config key="site2" value="s2"/>\n     '
        f'<config key="stiffness" value="{K_DIAG}"/>', cfg)
    xml = xml.replace(f'<site name="s1" pos="0.01 0.02 0" quat="{QUAT}"/>',
                      f'<site name="s1" pos="0.01 0.02 0" quat="{QUAT}"/><site name="s1b"/>')
    with pytest.raises(ValueError, match="plugin"):
        mujoco.MjModel.from_xml_string(xml)
    assert expected in plugins.last_error("flexure")


@pytest.mark.parametrize("delta, accepted", [(0.0, True), (1e-11, True), (1e-6, False)])
def test_semidefinite_test_has_the_documented_tolerance(delta, accepted):
    # J - delta (I - J/6), J the 6 x 6 matrix of ones: eigenvalues 6 and -delta (five times), diagonal
    # 1 - 5 delta / 6, so the normalised matrix's smallest eigenvalue is -delta / (1 - 5 delta / 6). The
    # plugin accepts down to -1e-9 (README.md of the plugin): a singular stiffness (delta = 0) and
    # round-off below the tolerance compile, a clearly indefinite one does not.
    J = np.ones((6, 6))
    K = J - delta * (np.eye(6) - J / 6.0)
    xml = two_body_xml().replace(f'<config key="stiffness" value="{K_DIAG}"/>',
                                 f'<config key="stiffness" value="{format_matrix(K)}"/>')
    if accepted:
        assert np.allclose(model_elements(mujoco.MjModel.from_xml_string(xml))[0].stiffness, K, rtol=0, atol=1e-15)
    else:
        with pytest.raises(ValueError, match="plugin"):
            mujoco.MjModel.from_xml_string(xml)
        assert "smallest eigenvalue of the normalised matrix -1e-06" in plugins.last_error("flexure")


def test_stiffness_proportional_damping_is_beta_times_the_stiffness():
    # damping_beta: C = beta K in the plugin (README.md of the plugin), the same doubles as a damping
    # matrix written out; the linear model and the plugin's force agree on it.
    K = np.diag([3e8, 1e7, 8e8, 120.0, 5400.0, 230.0]) + 0.0
    K[0, 5] = K[5, 0] = 1e3
    beta = 4.7e-7
    by_beta = mujoco.MjModel.from_xml_string(two_body_xml(
        stiffness=format_matrix(K), extra_config=f'<config key="damping_beta" value="{beta!r}"/>'))
    by_matrix = mujoco.MjModel.from_xml_string(two_body_xml(stiffness=format_matrix(K),
                                                            damping=format_matrix(beta * K)))
    np.testing.assert_array_equal(model_elements(by_beta)[0].damping, beta * K)
    forces = []
    for model in (by_beta, by_matrix):
        data = mujoco.MjData(model)
        data.qvel[:] = np.linspace(-1e-3, 1e-3, model.nv)
        forces.append(plugin_force(model, data))
    np.testing.assert_array_equal(forces[0], forces[1])
    assert np.any(forces[0] != 0.0)


def test_unknown_key_is_a_compile_error():
    with pytest.raises(ValueError, match="stiffnes"):
        mujoco.MjModel.from_xml_string(two_body_xml(extra_config='<config key="stiffnes" value="1"/>'))


def test_reference_pose_is_taken_from_the_model():
    # Sites that do not coincide at qpos0 (here 1 um and 1 mrad apart, as after rounding) leave the element
    # undeformed there: no force at qpos0, and the same linear stiffness.
    xml = two_body_xml().replace('<site name="s2" pos="-0.01 0.01 -0.005" quat="0.9 0.1 0.3 0.2"/>',
                                 '<site name="s2" pos="-0.009999 0.01 -0.005" quat="0.9 0.1009 0.3 0.2"/>')
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    np.testing.assert_allclose(plugin_force(model, data), 0.0, atol=1e-9)
    element = model_elements(model)[0]
    assert np.linalg.norm(element.reference_translation) == pytest.approx(1e-6, rel=0.5)
    np.testing.assert_allclose(element_energy(data, element), 0.0, atol=1e-24)
