"""The sparse factorisations of the FEA (stagesim.fea.solver): both solvers solve, and PARDISO's MKL
library is looked up once per process."""

from __future__ import annotations

import ctypes
import os

import numpy as np
import pytest
import scipy.sparse as sp

from stagesim.fea.solver import factorize


def _laplacian(n: int = 40) -> sp.csr_matrix:
    """A symmetric positive definite test matrix (1-D Laplacian with a unit shift)."""
    return sp.diags([-np.ones(n - 1), 3.0 * np.ones(n), -np.ones(n - 1)], [-1, 0, 1], format="csr")


@pytest.mark.parametrize("solver", ["superlu", "pardiso"])
def test_factorisation_solves(solver):
    if solver == "pardiso":
        pytest.importorskip("pypardiso")
    A = _laplacian()
    b = np.arange(A.shape[0], dtype=float)
    with factorize(A, solver) as solve:
        x = solve(b)
    # a well-conditioned 40 x 40 system (condition number < 5): round-off only
    np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-12 * np.abs(b).max())


def test_pardiso_names_the_mkl_library_it_found_for_later_solvers(monkeypatch, tmp_path):
    # pypardiso searches for mkl_rt (find_library, then a recursive glob of sys.prefix: 0.5-0.9 s) at every
    # solver it makes unless PYPARDISO_MKL_RT names it; after the first factorisation the variable names
    # a library that loads, and a value the user set is kept.
    pytest.importorskip("pypardiso")
    monkeypatch.delenv("PYPARDISO_MKL_RT", raising=False)
    with factorize(_laplacian(), "pardiso"):
        pass
    path = os.environ.get("PYPARDISO_MKL_RT")
    assert path and ctypes.CDLL(path).pardiso
    users = tmp_path / "libmkl_rt_of_the_user.so"  # another name of the same library
    users.symlink_to(path)
    monkeypatch.setenv("PYPARDISO_MKL_RT", str(users))
    with factorize(_laplacian(), "pardiso"):
        pass
    assert os.environ["PYPARDISO_MKL_RT"] == str(users)
