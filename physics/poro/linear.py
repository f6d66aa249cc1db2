"""Sparse direct solves of the unsymmetric u-p tangent, its analysis kept per pattern.

The consistent tangent of the biphasic formulation is unsymmetric (the flux term's
derivative in ``u``), so the project's symmetric PARDISO path does not apply. Where MKL
loaded (``physics.solver.linsolve``), this factorises it with PARDISO's real unsymmetric
type (``mtype 11``) on the project's PARDISO handle, the symbolic analysis done once per
sparsity pattern (the reduced tangent of a problem keeps one); elsewhere, or where
PARDISO fails, by the project's SuperLU path (``linsolve.unsymmetric_lu``). PARDISO
factorised a 3D block's 5,752-unknown tangent 7-8 times faster than SuperLU
(docs/performance.md, Porohyperelastic core).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from tissuebench.physics.solver import linsolve
from tissuebench.physics.solver.linsolve import SingularTangent, Solve, same_pattern

MTYPE_REAL_UNSYMMETRIC = 11

REFINE_RTOL = 1e-9
"""Relative residual a PARDISO solve must reach (after at most two refinement steps)
before its answer is used; else that matrix is factorised by SuperLU."""


class UnsymmetricSolver:
    """Factorise a sequence of unsymmetric sparse matrices of (mostly) one pattern.

    ``factorise(K)`` returns ``b -> K^-1 b`` valid until the next call; ``analyses``,
    ``factorisations`` and ``fallbacks`` (SuperLU after a PARDISO failure) count.
    """

    def __init__(self) -> None:
        self._handle: linsolve._Pardiso | None = None
        self._pattern: tuple[np.ndarray, np.ndarray] | None = None
        self.analyses = 0
        self.factorisations = 0
        self.fallbacks = 0

    @property
    def backend(self) -> str:
        return linsolve.backend()

    def factorise(self, K: sp.spmatrix) -> Solve:
        """Numeric factorisation of ``K``; returns a solve function.

        Raises:
            SingularTangent: no factorisation succeeded.
        """
        self.factorisations += 1
        K = sp.csr_matrix(K)
        K.sum_duplicates()
        K.sort_indices()
        lib = linsolve._MKL
        if lib is None:
            return linsolve.unsymmetric_lu(K)
        h = self._handle
        if h is None or not same_pattern(self._pattern, K):
            h = linsolve._Pardiso(lib)
            h.analyse(K.shape[0], K.indptr, K.indices, MTYPE_REAL_UNSYMMETRIC)
            self._handle, self._pattern = h, linsolve.pattern_of(K)
            self.analyses += 1
        h.data[:] = K.data
        err, _ = h.call(22)
        if err != 0:
            self.fallbacks += 1
            return linsolve.unsymmetric_lu(K)
        fallback: list[Solve] = []

        def solve(b: np.ndarray) -> np.ndarray:
            if fallback:
                return fallback[0](b)
            b = np.asarray(b, dtype=np.float64)
            bnorm = float(np.linalg.norm(b))
            x = _pardiso_solve(h, b)
            for _ in range(3):
                r = b - K @ x
                if not bnorm > 0 or float(np.linalg.norm(r)) <= REFINE_RTOL * bnorm:
                    return x
                x = x + _pardiso_solve(h, r)
            self.fallbacks += 1
            fallback.append(linsolve.unsymmetric_lu(K))
            return fallback[0](b)

        return solve


def _pardiso_solve(h: linsolve._Pardiso, b: np.ndarray) -> np.ndarray:
    err, x = h.call(33, b)
    if err != 0 or x is None:
        raise SingularTangent(f"PARDISO solve failed (error {err})")
    return x
