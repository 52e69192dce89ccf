"""The FEA's stiffness assembly from scalar forms equals scikit-fem's vector elasticity form.

stagesim.fea.model.stiffness_matrix assembles K from dim (dim + 1) / 2 scalar P2 forms (its docstring has
the identity). The reference is scikit-fem's own ``skfem.models.elasticity.linear_elasticity`` on
``ElementVector`` of the same element, assembled the usual way: the two must be the same matrix to
round-off (the sums run in another order: 1e-13 relative is a few hundred ulps of the largest entry),
with a modulus factor that varies between elements, in 2-D and 3-D.
"""

import numpy as np
import pytest
from skfem import Basis, BilinearForm, ElementTetP2, ElementTriP2, ElementVector, MeshTet, MeshTri, asm
from skfem.models.elasticity import linear_elasticity

from stagesim.fea.model import elastic_constants, stiffness_matrix


@pytest.mark.parametrize("dim, analysis", [(2, "plane_stress"), (2, "plane_strain"), (3, "3d")])
def test_scalar_form_assembly_equals_the_vector_form(dim, analysis):
    mesh = (MeshTri.init_symmetric().refined(2) if dim == 2 else MeshTet.init_tensor(*[np.linspace(0, 1, 4)] * 3))
    mesh = mesh.scaled([2e-3] * dim)  # millimetre elements, as the plates have
    scalar = ElementTriP2() if dim == 2 else ElementTetP2()
    lam, mu = elastic_constants(71.7e9, 0.33, analysis)
    rng = np.random.default_rng(3)
    per_element = rng.uniform(0.5, 2.0, mesh.nelements)
    sbasis = Basis(mesh, scalar, intorder=2)
    vbasis = Basis(mesh, ElementVector(scalar), intorder=2)
    factor = np.repeat(per_element[:, None], sbasis.X.shape[1], axis=1)

    K = stiffness_matrix(sbasis, lam, mu, factor)

    # The reference with the same factor: scikit-fem's form scaled per element (it is linear in lambda, mu).
    elasticity = linear_elasticity(lam, mu)

    @BilinearForm
    def reference(u, v, w):
        return w["factor"] * elasticity.form(u, v, w)

    K_ref = asm(reference, vbasis, factor=factor)
    assert K.shape == K_ref.shape == (dim * sbasis.N, dim * sbasis.N)
    difference = abs(K - K_ref).max()
    assert difference <= 1e-13 * abs(K_ref).max()
    assert abs(K - K.T).max() <= 1e-13 * abs(K_ref).max()  # symmetric, as the form is
