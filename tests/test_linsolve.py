"""The sparse solver: right answers, symbolic reuse, indefinite fallback."""

from __future__ import annotations

import os

import numpy as np
import pytest
import scipy.sparse as sp

from physics import linsolve
from physics.linsolve import SymmetricSolver, superlu


def _spd(n: int, seed: int) -> sp.csr_matrix:
    A = sp.random(n, n, density=4.0 / n, random_state=seed)
    return sp.csr_matrix(A + A.T + sp.eye(n) * 10.0)


def _residual(A: sp.spmatrix, solve, b: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    return float(np.linalg.norm(A @ solve(b) - b) / np.linalg.norm(b))


def test_solves_spd_and_indefinite_and_reuses_the_analysis() -> None:
    n = 600
    A = _spd(n, 1)
    b = np.random.default_rng(0).normal(size=n)
    s = SymmetricSolver()
    assert _residual(A, s.factorise(A), b) < 1e-12
    # same pattern, other values: numeric phase only
    assert _residual(2.0 * A, s.factorise(2.0 * A), b) < 1e-12
    # indefinite (shifted past the smallest eigenvalues), same pattern
    B = sp.csr_matrix(A - sp.eye(n) * 10.5)
    assert _residual(B, s.factorise(B), b) < 1e-10
    if s.backend == "pardiso":
        assert s.analyses == 1
        assert s.indefinite == 1
    # a new coupling grows the pattern; afterwards the old pattern is a subset
    C = A.tolil()
    C[0, n - 1] = C[n - 1, 0] = 0.5
    C = sp.csr_matrix(C)
    assert _residual(C, s.factorise(C), b) < 1e-12
    assert _residual(A, s.factorise(A), b) < 1e-12
    if s.backend == "pardiso":
        assert s.analyses == 2
    assert s.factorisations == 5


def test_mkl_runs_in_its_reproducible_mode() -> None:
    """MKL's conditional numerical reproducibility is on (``MKL_CBWR_AUTO``) unless the
    environment chooses a mode: without it a path-sensitive solve read 2 % apart in two
    processes of the same code (``tests/test_injectivity.py``, the fold case)."""
    if linsolve.backend() != "pardiso":
        pytest.skip("MKL not available on this platform: SuperLU is the only backend")
    if "MKL_CBWR" in os.environ:
        pytest.skip("MKL_CBWR is set in the environment, which the solver leaves alone")
    assert linsolve.reproducibility_mode() == linsolve.MKL_CBWR_AUTO


def test_pardiso_agrees_with_superlu() -> None:
    if linsolve.backend() != "pardiso":
        pytest.skip("MKL not available on this platform: SuperLU is the only backend")
    A = _spd(400, 3)
    b = np.arange(400.0)
    x1 = SymmetricSolver().factorise(A)(b)
    x2 = superlu(A)(b)
    assert np.allclose(x1, x2, rtol=1e-10, atol=1e-12)



@pytest.mark.skipif(linsolve.backend() != "pardiso", reason="the inertia needs MKL PARDISO")
def test_inertia_counts_the_negative_eigenvalues() -> None:
    """Q diag(lam) Q^T with a random orthogonal Q (stored as a full sparse matrix) and a
    spectrum with 3 negative eigenvalues, one of them tiny against the rest."""
    n = 300
    lam = np.linspace(1.0, 50.0, n)
    lam[[5, 100, 299]] = [-2.0, -1e-4, -30.0]
    Q, _ = np.linalg.qr(np.random.default_rng(3).normal(size=(n, n)))
    A = (Q * lam) @ Q.T
    solver = SymmetricSolver()
    assert solver.inertia(sp.csr_matrix(0.5 * (A + A.T))) == (n - 3, 3)
    shifted = A + np.eye(n) * 31.0  # every eigenvalue now >= 1
    assert solver.inertia(sp.csr_matrix(0.5 * (shifted + shifted.T))) == (n, 0)


def test_free_block_matches_scipy_slicing_and_follows_a_new_pattern() -> None:
    A = _spd(300, 4)
    free = np.setdiff1d(np.arange(300), [0, 7, 150, 299])
    s = SymmetricSolver()
    for M in (A, 3.0 * A, sp.csr_matrix(A + sp.eye(300, k=5) + sp.eye(300, k=-5))):
        got, want = s.free_block(M, free), sp.csr_matrix(M)[free][:, free]
        assert np.array_equal(got.indptr, want.indptr)
        assert np.array_equal(got.indices, want.indices)
        assert np.array_equal(got.data, want.data)
    other = free[::2]
    assert (s.free_block(A, other) != A[other][:, other]).nnz == 0


def test_host_reference_workload_times_itself_and_refuses_no_repeats() -> None:
    from physics.hostspeed import _workload, host_reference_ms

    # deterministic: the same numbers every run (its time is what varies)
    assert _workload() == _workload()
    assert host_reference_ms(repeats=1) > 0.0
    with pytest.raises(ValueError, match="repeats"):
        host_reference_ms(repeats=0)
