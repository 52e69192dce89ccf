"""Sparse direct factorisation for the FEA: SuperLU (scipy, always there) or PARDISO (MKL, optional).

PARDISO (through ``pypardiso``, if installed) is 8 times faster than SuperLU at factorising the 3-D
stage (10 s vs 81 s, 445 k unknowns) with half the memory; on 2-D systems SuperLU is faster (4.6 s vs 13 s
for the default stage's modes: pypardiso checks the matrix on every solve). ``"auto"`` therefore picks
PARDISO for 3-D systems when it can be imported, SuperLU otherwise. Both factorise once and then solve many right-hand sides (the shift-invert eigensolver calls
the solve about 2-3 times per mode).
"""

from __future__ import annotations

import os

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from stagesim.exceptions import FEAError, InputError

__all__ = ["SOLVERS", "Factorization", "factorize", "available_solver"]

SOLVERS = ("auto", "superlu", "pardiso")


def available_solver(solver: str = "auto", dim: int = 3) -> str:
    """The solver `solver` resolves to for a `dim`-D system: ``superlu`` or ``pardiso``."""
    if solver not in SOLVERS:
        raise InputError("solver", f"unknown solver {solver!r} (choose from {', '.join(SOLVERS)})")
    if solver != "auto":
        return solver
    if dim < 3:
        return "superlu"
    try:
        import pypardiso  # noqa: F401
    except ImportError:
        return "superlu"
    return "pardiso"


class Factorization:
    """A factorised matrix: call it with (n,) or (n, k) right-hand sides; ``close()`` frees the factor.

    Use as a context manager: PARDISO keeps its factor in MKL's memory (several GB for a 3-D stage)
    until it is released explicitly.
    """

    def __init__(self, solve, release=None):
        self._solve = solve
        self._release = release

    def __call__(self, b):
        return self._solve(b)

    def close(self) -> None:
        if self._release is not None:
            self._release()
        self._release = None
        self._solve = None

    def __enter__(self) -> "Factorization":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _out_of_memory(A, name: str) -> str:
    hint = "" if name == "pardiso" else "--solver pardiso (about half the memory, pip install pypardiso), or "
    return (f"not enough memory to factorise the {A.shape[0]}-unknown system with {name}: use {hint}a coarser "
            "mesh (--elements-across, --part-size, --layers; docs/fea.md gives the cost of each)")


def _pardiso_solver(pypardiso, mtype: int):
    """A ``pypardiso.PyPardisoSolver`` of matrix type `mtype`.

    Without ``PYPARDISO_MKL_RT`` in the environment, pypardiso looks for MKL's ``mkl_rt`` library at every
    construction, by ``ctypes.util.find_library`` and then a recursive glob of ``sys.prefix`` (0.5-0.9 s
    in this project's virtual environment, measured: about a seventh of condensing a part). The library
    the first construction loads is therefore named in ``PYPARDISO_MKL_RT`` for the later ones (and for
    worker processes started afterwards); a path the user set is left as it is.
    """
    ps = pypardiso.PyPardisoSolver(mtype=mtype)
    path = getattr(ps.libmkl, "_name", None)
    if path and "PYPARDISO_MKL_RT" not in os.environ:
        os.environ["PYPARDISO_MKL_RT"] = path
    return ps


def factorize(A: sp.spmatrix, solver: str = "auto", dim: int = 3, definite: bool = True) -> Factorization:
    """Factorise the square sparse matrix `A` (see :class:`Factorization`).

    `A` must be symmetric: positive definite with `definite` (the FEA's K_r and K_r + |sigma| M_r are),
    indefinite otherwise (a saddle-point system [[K, C^T], [C, 0]] of constraints C; PARDISO's
    Bunch-Kaufman factorisation, mtype -2). SuperLU factorises either as a general matrix.

    Raises
    ------
    FEAError
        If `A` is singular (a part not held), or PARDISO was asked for and is not installed.
    """
    name = available_solver(solver, dim)
    if name == "superlu":
        try:
            lu = spla.splu(sp.csc_matrix(A))
        except MemoryError:
            raise FEAError(_out_of_memory(A, name)) from None
        except RuntimeError as err:
            raise FEAError(f"the system matrix is singular ({err}): a part is not held by the frame") from err
        return Factorization(lu.solve)
    try:
        import pypardiso
    except ImportError as err:
        raise FEAError("solver 'pardiso' needs the pypardiso package (pip install pypardiso)") from err
    # Real symmetric positive definite (mtype 2): Cholesky-type factorisation of the upper triangle,
    # about 8x faster than SuperLU and half its memory on the 3-D stage (docs/fea.md). Indefinite
    # (mtype -2): the same triangle with every diagonal entry stored, zeros included (PARDISO pivots on
    # the diagonal; a constraint row has nothing else in the upper triangle).
    if definite:
        U = sp.triu(sp.csr_matrix(A), format="csr")
    else:
        T = sp.triu(sp.coo_matrix(A), format="coo")
        n, d = A.shape[0], np.arange(A.shape[0])
        # COO -> CSR sums duplicates and keeps explicit zeros (an arithmetic sum would prune them)
        U = sp.csr_matrix((np.concatenate([T.data, np.zeros(n)]),
                           (np.concatenate([T.row, d]), np.concatenate([T.col, d]))), shape=A.shape)
    U.sort_indices()
    ps = _pardiso_solver(pypardiso, 2 if definite else -2)
    try:
        ps.factorize(U)
    except MemoryError:
        ps.free_memory(everything=True)
        raise FEAError(_out_of_memory(A, name)) from None
    except Exception as err:  # pypardiso raises PyPardisoError (an Exception) for a singular matrix
        ps.free_memory(everything=True)
        raise FEAError(f"PARDISO could not factorise the system ({err}): is a part not held by the frame?") from err

    def solve(b):
        x = ps.solve(U, np.asarray(b, dtype=float))
        if not np.all(np.isfinite(x)):
            raise FEAError("PARDISO returned a non-finite solution: the system matrix is singular")
        return x

    return Factorization(solve, lambda: ps.free_memory(everything=True))
