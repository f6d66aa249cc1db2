"""Sparse direct solves of symmetric tangents, with the symbolic analysis reused.

Why this solver. Every Newton iteration factorises a tangent whose sparsity pattern is
fixed by the mesh (plus the contact couplings, which only ever add entries), so the
symbolic analysis is done once per pattern. MKL PARDISO factorises several times faster
than SuperLU here (docs/performance.md, Sparse direct solvers), so it is used where
Intel's ``mkl`` wheel exists (x86_64), reached through ``ctypes`` on ``mkl_rt`` (a few
lines; pypardiso would add a hashing layer that hides which phase runs), and SuperLU
everywhere else.

The tangent of a hyperelastic body with penalty contact is symmetric. It is positive
definite near a stable equilibrium but not always during the first iterations of a
step (compressed fibres are excluded by the law; the neo-Hookean geometric stiffness and
the gap curvature terms can still make it indefinite), so Cholesky is tried first and a
failure falls back to the symmetric indefinite factorisation of the same analysed
pattern: both give the Newton direction; the line search decides what to accept.

Over 400 lines as one concept: the PARDISO handle, the SuperLU fallback and the solver
front share one analysed pattern and its counters; split, each half would reach into
the other's state.

Pattern reuse. The solver keeps the union of the patterns it has seen. A tangent whose
pattern lies inside it is scattered into the stored pattern (explicit zeros elsewhere)
and only the numeric phase runs; a new entry outside it triggers a new analysis of the
grown union.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import glob
import os
import sys
from collections.abc import Callable
from typing import Any

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

Solve = Callable[[np.ndarray], np.ndarray]


class SingularTangent(RuntimeError):
    """The tangent could not be factorised (zero pivot in every factorisation tried)."""


MKL_CBWR_AUTO = 2
"""MKL's conditional numerical reproducibility mode set before its first use (unless the
environment sets ``MKL_CBWR``): the same results run after run on one machine. Without
it PARDISO's results depended on what the process had done before (on an AMD EPYC host,
MKL 2026.2.2: the fold case of ``tests/test_injectivity.py`` read 0.18608 N from zero
when run alone and 0.19028 N in the full suite, its warm start falling back to the same
solve 0.19061 N; with it 0.19047 N everywhere). The cost, measured there: the 2D
tangent's factorisation 2.9 ms either way, a solve 0.2 -> 0.5 ms; the 3D suction
tangent (52,641 DOFs) 2.2-2.4 -> 2.4-2.7 s a factorisation, 0.03 -> 0.04-0.06 s a solve.
It does not make results equal across processor types."""


def reproducibility_mode() -> int | None:
    """MKL's conditional numerical reproducibility setting (``MKL_CBWR_Get``), None
    without MKL."""
    if _MKL is None:
        return None
    return int(_MKL.MKL_CBWR_Get(ctypes.c_int(-1)))


def _load_mkl() -> ctypes.CDLL | None:
    if os.environ.get("TISSUEBENCH_SOLVER", "").lower() == "superlu":
        return None
    found = ctypes.util.find_library("mkl_rt")
    names = ([found] if found else [])
    names += sorted(glob.glob(os.path.join(sys.prefix, "lib", "libmkl_rt.so*")), key=len)
    for name in names:
        if not name:
            continue
        try:
            lib = ctypes.CDLL(name)
            lib.pardiso  # noqa: B018 - the symbol must exist
        except (OSError, AttributeError):
            continue
        if "MKL_CBWR" not in os.environ:  # a user's own setting stands
            try:
                lib.MKL_CBWR_Set(ctypes.c_int(MKL_CBWR_AUTO))
            except AttributeError:
                pass
        threads = int(os.environ.get("MKL_NUM_THREADS", "1"))
        try:
            lib.MKL_Set_Num_Threads(ctypes.c_int(threads))
        except AttributeError:
            pass
        return lib
    return None


_MKL: ctypes.CDLL | None = _load_mkl()

SKIP_SPD_AFTER_FAILURE = 3
"""After a failed Cholesky, factorise this many tangents with LDL^T before trying again."""

_I32P = ctypes.POINTER(ctypes.c_int32)
_F64P = ctypes.POINTER(ctypes.c_double)
_F32P = ctypes.POINTER(ctypes.c_float)


def backend() -> str:
    """``"pardiso"`` where MKL loaded, else ``"superlu"``."""
    return "pardiso" if _MKL is not None else "superlu"


def superlu(K: sp.spmatrix) -> Solve:
    """SuperLU factorisation of a square sparse matrix (the portable fallback)."""
    lu = spla.splu(sp.csc_matrix(K), permc_spec="MMD_AT_PLUS_A",
                   options={"SymmetricMode": True})
    return lu.solve  # type: ignore[no-any-return]


def unsymmetric_lu(K: sp.spmatrix) -> Solve:
    """SuperLU factorisation of an unsymmetric square sparse matrix (the frictional
    contact's tangent where MKL is absent, and :class:`UnsymmetricSolver`'s fallback),
    COLAMD ordering and partial pivoting.

    Raises:
        SingularTangent: the matrix is singular.
    """
    try:
        lu = spla.splu(sp.csc_matrix(K), permc_spec="COLAMD")
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularTangent(str(exc)) from exc
    return lu.solve  # type: ignore[no-any-return]


def same_pattern(pattern: tuple[np.ndarray, np.ndarray] | None, K: sp.csr_matrix) -> bool:
    """Whether the CSR matrix ``K`` has the stored ``(indptr, indices)`` pattern (None: no
    pattern stored yet); the test of the layouts kept per pattern here and in
    ``physics.solver.contact`` and ``physics.indentation.force_control``."""
    return (pattern is not None and pattern[0].shape == K.indptr.shape
            and pattern[1].shape == K.indices.shape and np.array_equal(pattern[0], K.indptr)
            and np.array_equal(pattern[1], K.indices))


def pattern_of(K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
    """A copy of ``K``'s ``(indptr, indices)``, to compare with :func:`same_pattern`."""
    return K.indptr.copy(), K.indices.copy()


class _Pardiso:
    """One PARDISO handle: analysis of a pattern, numeric factorisations, solves."""

    def __init__(self, lib: ctypes.CDLL, single: bool = False) -> None:
        self.lib = lib
        self.single = single
        """Single precision factor and solves (``iparm[27] = 1``): arrays in float32."""
        self.pt = np.zeros(64, dtype=np.int64)
        self.n = 0
        self.mtype = 0
        self.indptr = np.zeros(1, dtype=np.int32)
        self.indices = np.zeros(0, dtype=np.int32)
        self.data = np.zeros(0)
        self.iparm = np.zeros(64, dtype=np.int32)

    def _iparm(self, mtype: int) -> np.ndarray:
        ip = np.zeros(64, dtype=np.int32)
        ip[0] = 1  # iparm given
        ip[1] = 2  # nested dissection (METIS) ordering
        # Iterative refinement: two steps for LDL^T, whose pivots may be perturbed; none
        # for Cholesky, where PARDISO otherwise ran both steps on every solve for nothing
        # (default as-built tangent, 5,400 DOFs: solve 3.07 -> 1.03 ms, relative residual
        # 5e-13 / 7e-13; 14,786 DOFs: 12.6 -> 4.5 ms, 2.1e-12 both).
        # (the LU's solves refine themselves only where needed: UnsymmetricSolver).
        ip[7] = 2 if mtype == -2 else 0
        ip[9] = 8 if mtype == -2 else 13  # pivot perturbation 1e-8 (LDL^T), 1e-13
        ip[10] = 0  # no scaling: the analysis must not depend on the values
        ip[12] = 0  # no weighted matching, for the same reason
        ip[27] = 1 if self.single else 0
        ip[34] = 1  # zero-based indices
        return ip

    def call(self, phase: int, b: np.ndarray | None = None) -> tuple[int, np.ndarray | None]:
        nrhs = 1 if b is None or b.ndim == 1 else b.shape[1]
        dtype, ptr = (np.float32, _F32P) if self.single else (np.float64, _F64P)
        bb = np.zeros(self.n, dtype=dtype) if b is None else np.asfortranarray(b, dtype=dtype)
        x = np.zeros_like(bb)
        err = ctypes.c_int32(0)
        self.lib.pardiso(
            self.pt.ctypes.data_as(ctypes.POINTER(ctypes.c_int64)),
            ctypes.byref(ctypes.c_int32(1)), ctypes.byref(ctypes.c_int32(1)),
            ctypes.byref(ctypes.c_int32(self.mtype)), ctypes.byref(ctypes.c_int32(phase)),
            ctypes.byref(ctypes.c_int32(self.n)), self.data.ctypes.data_as(ptr),
            self.indptr.ctypes.data_as(_I32P), self.indices.ctypes.data_as(_I32P),
            ctypes.POINTER(ctypes.c_int32)(), ctypes.byref(ctypes.c_int32(nrhs)),
            self.iparm.ctypes.data_as(_I32P), ctypes.byref(ctypes.c_int32(0)),
            bb.ctypes.data_as(ptr), x.ctypes.data_as(ptr), ctypes.byref(err))
        return int(err.value), (x.astype(np.float64) if b is not None else None)

    def release(self) -> None:
        if self.n and self.mtype:
            self.call(-1)
        self.pt[:] = 0
        self.mtype = 0

    def analyse(self, n: int, indptr: np.ndarray, indices: np.ndarray, mtype: int,
                iparm: dict[int, int] | None = None) -> None:
        """Symbolic analysis of the upper-triangle CSR pattern; ``iparm``: entries that
        replace the production settings (:meth:`_iparm`), for the solver benchmarks."""
        self.release()
        self.n, self.mtype = n, mtype
        self.indptr = np.ascontiguousarray(indptr, dtype=np.int32)
        self.indices = np.ascontiguousarray(indices, dtype=np.int32)
        self.data = np.zeros(len(indices), dtype=np.float32 if self.single else np.float64)
        self.iparm = self._iparm(mtype)
        for k, v in (iparm or {}).items():
            self.iparm[k] = v
        err, _ = self.call(11)
        if err != 0:
            raise SingularTangent(f"PARDISO analysis failed (error {err})")

    def __del__(self) -> None:  # free MKL's memory with the handle
        try:
            self.release()
        except Exception:  # noqa: BLE001 - interpreter shutdown
            pass


UNSYMMETRIC_RTOL = 1e-9
"""Largest relative residual ``|K x - b| / |b|`` of a PARDISO LU solve
(:class:`UnsymmetricSolver`); above it the solve is refined (``x += LU^-1 (b - K x)``, at
most :data:`UNSYMMETRIC_REFINEMENTS` times), and where that does not reach it (perturbed
pivots) the matrix is factorised again by SuperLU. A frictional 3D meter tangent (8,644
free DOFs) solved to 3e-13 unrefined; PARDISO's own two refinement steps on every solve
made each 4.4 times slower."""

UNSYMMETRIC_REFINEMENTS = 2


class UnsymmetricSolver:
    """LU factorisations of a sequence of unsymmetric sparse matrices of (mostly) one
    pattern: the frictional contact's tangents (``physics.solver.newton``, ``unsymmetric``).

    PARDISO real unsymmetric (``mtype 11``) on the full pattern, its symbolic analysis
    kept for the union of the patterns seen (as :class:`SymmetricSolver`'s), no scaling
    or matching (the analysis must not depend on the values it is reused for); each
    solve is checked against :data:`UNSYMMETRIC_RTOL`, refined where it misses it, and
    falls back to SuperLU where that fails too. Without MKL, SuperLU
    (:func:`unsymmetric_lu`). Speed: docs/performance.md, Friction solves.
    """

    def __init__(self) -> None:
        self._handle: _Pardiso | None = None
        self._n = -1
        self._keys = np.zeros(0, dtype=np.int64)  # sorted row-major keys of the union
        self._last: tuple[tuple[np.ndarray, np.ndarray], np.ndarray] | None = None
        self.analyses = 0
        self.factorisations = 0
        self.fallbacks = 0
        """Matrices whose PARDISO solve missed :data:`UNSYMMETRIC_RTOL` (SuperLU took over)."""

    def factorise(self, K: sp.spmatrix) -> Solve:
        """``b -> K^-1 b`` for the square matrix ``K``.

        Raises:
            SingularTangent: the matrix is singular.
        """
        self.factorisations += 1
        if _MKL is None:
            return unsymmetric_lu(K)
        K = _canonical(K)
        pos = self._positions(K)
        h = self._handle
        assert h is not None
        if _numeric(h, pos, K.data) != 0:
            raise SingularTangent("PARDISO LU factorisation failed")
        pardiso = _solver_of(h)
        exact: list[Solve] = []

        def solve(b: np.ndarray) -> np.ndarray:
            if exact:
                return exact[0](b)
            x = pardiso(b)
            bnorm = float(np.linalg.norm(b))
            for k in range(UNSYMMETRIC_REFINEMENTS + 1):
                r = b - K @ x
                if float(np.linalg.norm(r)) <= UNSYMMETRIC_RTOL * bnorm:
                    return x
                if k < UNSYMMETRIC_REFINEMENTS:
                    x = x + pardiso(r)
            self.fallbacks += 1
            exact.append(unsymmetric_lu(K))
            return exact[0](b)

        return solve

    def _positions(self, K: sp.csr_matrix) -> np.ndarray:
        """Where ``K``'s entries sit in the analysed union pattern, analysing the grown
        union first where ``K`` has an entry outside it."""
        if self._last is not None and same_pattern(self._last[0], K):
            return self._last[1]
        n = K.shape[0]
        keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(K.indptr)) * n + K.indices
        pos = np.searchsorted(self._keys, keys)
        inside = (n == self._n and len(self._keys) > 0 and bool(np.all(pos < len(self._keys)))
                  and np.array_equal(self._keys[np.minimum(pos, len(self._keys) - 1)], keys))
        if not inside:
            self._keys = keys if n != self._n else np.union1d(self._keys, keys)
            self._n = n
            rows, cols = np.divmod(self._keys, n)
            indptr = np.concatenate(([0], np.cumsum(np.bincount(rows, minlength=n))))
            if self._handle is not None:
                self._handle.release()
            assert _MKL is not None
            self._handle = _Pardiso(_MKL)
            self._handle.analyse(n, indptr, cols, 11)
            self.analyses += 1
            pos = np.searchsorted(self._keys, keys)
        self._last = (pattern_of(K), pos)
        return pos


PRECISIONS = ("double", "mixed")
"""Precisions of :class:`SymmetricSolver`'s Cholesky factorisations."""

REFINED_RTOL = 1e-10
"""Relative residual to which a mixed-precision solve is refined (a double-precision
PARDISO Cholesky solve reaches 7e-12 on the suction reading's tangent)."""

MAX_REFINEMENTS = 8
"""Refinement steps of a mixed-precision solve before it falls back to a double factor."""


class SymmetricSolver:
    """Factorise a sequence of symmetric sparse matrices of (mostly) one pattern.

    Use one instance per mesh; :meth:`factorise` returns a solve function valid until the
    next call. ``analyses`` and ``factorisations`` count the phases run.

    ``precision="mixed"``: the Cholesky factorisations are made in single precision
    (PARDISO ``iparm[27] = 1``) and every solve is refined in double precision by
    iterative refinement (``x += L^-T L^-1 (b - K x)``) to :data:`REFINED_RTOL`; where
    refinement does not converge (a factor too inaccurate for the matrix's condition),
    that solve and the later ones of the same matrix use a double factorisation made then.
    A matrix whose single-precision Cholesky fails counts as not positive definite.
    Timings: docs/performance.md, Mixed precision. The
    LDL^T factorisations (indefinite matrices, :meth:`inertia`) stay in double.
    """

    def __init__(self, precision: str = "double") -> None:
        if precision not in PRECISIONS:
            raise ValueError(f"precision must be one of {PRECISIONS}, not {precision!r}")
        self.precision = precision
        self._handles: dict[tuple[int, bool], _Pardiso] = {}
        self._pattern: tuple[int, np.ndarray, np.ndarray] = (0, np.zeros(1), np.zeros(0))
        self._n = -1
        self._keys = np.zeros(0, dtype=np.int64)  # sorted upper-triangle keys of the union
        self._last_pattern: tuple[np.ndarray, np.ndarray] | None = None
        self._last_map: tuple[np.ndarray, np.ndarray] | None = None
        self.analyses = 0
        self.factorisations = 0
        self.indefinite = 0
        self.last_was_cholesky = False
        """Whether the last :meth:`factorise` gave a PARDISO Cholesky factor (an SPD
        matrix; False for LDL^T and for SuperLU, which cannot tell)."""
        self._skip_spd = 0
        self.refinement_fallbacks = 0
        """Mixed-precision solves whose refinement did not converge (a double factor was
        made instead)."""
        self.cholesky_generation = 0
        """Counts the events that overwrite or free the Cholesky handle's factor (every
        Cholesky attempt, every new analysis): a solve function of that factor is valid
        while this is unchanged (``physics.solver.newton``'s kept preconditioner)."""
        self._block_memo: tuple[Any, ...] | None = None
        self.unsymmetric = UnsymmetricSolver()
        """The LU factorisations of the same mesh's unsymmetric (frictional) tangents."""

    @property
    def backend(self) -> str:
        return backend()

    def free_block(self, K: sp.spmatrix, free: np.ndarray) -> sp.csr_matrix:
        """``K[free][:, free]`` of a CSR matrix, by one gather of its data when ``K`` has
        the pattern (and ``free`` the indices) of the last call: scipy's two fancy
        indexings cost 1.5 ms a Newton iteration on the 5.3k-DOF meter model, the gather
        a tenth of that. Entries and their order are those of scipy's result."""
        K = sp.csr_matrix(K)
        memo = self._block_memo
        if not (memo is not None and same_pattern(memo[0], K) and memo[1].shape == free.shape
                and np.array_equal(memo[1], free)):
            # Slice a copy whose values are the entries' positions (exact in float64).
            tag = sp.csr_matrix((np.arange(1, K.nnz + 1, dtype=np.float64), K.indices,
                                 K.indptr), shape=K.shape)[free][:, free]
            memo = (pattern_of(K), np.array(free, copy=True), tag.data.astype(np.int64) - 1,
                    tag.indices.copy(), tag.indptr.copy(), tag.shape)
            self._block_memo = memo
        return sp.csr_matrix((K.data[memo[2]], memo[3].copy(), memo[4].copy()), shape=memo[5])

    def _upper(self, K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
        """(mask of the upper-triangle entries of K.data, their row-major keys)."""
        n = K.shape[0]
        rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(K.indptr))
        mask = K.indices >= rows
        return mask, rows[mask] * n + K.indices[mask]

    def _positions(self, K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray] | None:
        """Where K's upper entries sit in the stored union pattern (None if outside)."""
        if same_pattern(self._last_pattern, K):
            return self._last_map
        mask, keys = self._upper(K)
        pos = np.searchsorted(self._keys, keys)
        pos = np.minimum(pos, len(self._keys) - 1) if len(self._keys) else pos
        if len(self._keys) == 0 or not np.array_equal(self._keys[pos], keys):
            return None
        self._last_pattern = pattern_of(K)
        self._last_map = (mask, pos)
        return self._last_map

    def _analyse(self, K: sp.csr_matrix) -> None:
        n = K.shape[0]
        _, keys = self._upper(K)
        self._keys = keys if self._n != n else np.union1d(self._keys, keys)
        self._n = n
        rows, cols = np.divmod(self._keys, n)
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.add.at(indptr, rows + 1, 1)
        indptr = np.cumsum(indptr)
        self.cholesky_generation += 1
        for handle in self._handles.values():
            handle.release()
        self._handles = {}
        self._pattern = (n, indptr, cols)
        self._handle(2, self.precision == "mixed")
        self.analyses += 1
        self._last_pattern = None

    def _handle(self, mtype: int, single: bool = False) -> _Pardiso:
        """The PARDISO handle of ``mtype`` (in single precision if ``single``) on the
        current pattern, analysed on first use (the indefinite one only when a tangent
        turns out not to be SPD)."""
        key = (mtype, single)
        if key not in self._handles:
            assert _MKL is not None
            h = _Pardiso(_MKL, single)
            h.analyse(*self._pattern, mtype)
            self._handles[key] = h
        return self._handles[key]

    def factorise(self, K: sp.spmatrix) -> Solve:
        """Numeric factorisation of the symmetric matrix ``K``; returns ``b -> K^-1 b``.

        Raises:
            SingularTangent: if no factorisation succeeds.
        """
        self.factorisations += 1
        self.last_was_cholesky = False
        K = _canonical(K)
        if _MKL is None:
            return _superlu(K)
        pos, values = self._on_pattern(K)
        if self._skip_spd > 0:
            # The last tangents were indefinite: a failed Cholesky costs up to a whole
            # factorisation, so go to LDL^T directly for a few calls, then try again.
            self._skip_spd -= 1
            self.indefinite += 1
            return self._ldlt(pos, values)
        spd = self._spd(pos, values, K)
        if spd is not None:
            self.last_was_cholesky = True
            return spd
        self.indefinite += 1
        self._skip_spd = SKIP_SPD_AFTER_FAILURE
        return self._ldlt(pos, values)

    def cholesky(self, K: sp.spmatrix) -> Solve | None:
        """``b -> K^-1 b`` by a Cholesky factorisation of ``K``, or None where ``K`` is not
        positive definite (PARDISO's SPD factorisation fails; SuperLU: never None, it
        cannot tell, so callers treat it as definite)."""
        K = _canonical(K)
        self.factorisations += 1
        if _MKL is None:
            return _superlu(K)
        return self._spd(*self._on_pattern(K), K)

    def _spd(self, pos: np.ndarray, values: np.ndarray, K: sp.csr_matrix) -> Solve | None:
        """Cholesky (``mtype 2``) of the values at ``pos`` of the analysed pattern (the
        matrix ``K``), in the solver's precision; None where PARDISO finds the matrix not
        positive definite."""
        self.cholesky_generation += 1
        if self.precision == "mixed":
            h = self._handle(2, True)
            if _numeric(h, pos, values) != 0:
                return None
            return RefinedSolve(_solver_of(h), K, lambda: self._exact(pos, values))
        return self._double_spd(pos, values)

    def _double_spd(self, pos: np.ndarray, values: np.ndarray) -> Solve | None:
        h = self._handle(2)
        return _solver_of(h) if _numeric(h, pos, values) == 0 else None

    def _exact(self, pos: np.ndarray, values: np.ndarray) -> Solve:
        """A double-precision factor of the values at ``pos`` (Cholesky, else LDL^T): a
        mixed-precision solve's fallback."""
        self.refinement_fallbacks += 1
        found = self._double_spd(pos, values)
        return found if found is not None else self._ldlt(pos, values)

    def inertia(self, K: sp.spmatrix) -> tuple[int, int]:
        """Numbers of positive and negative eigenvalues of the symmetric matrix ``K``
        (Sylvester's law of inertia on PARDISO's LDL^T pivots; a zero pivot perturbed by
        PARDISO counts by the sign it got).

        A tangent with a negative eigenvalue at a converged state is not a minimum of the
        potential: the state is unstable (a saddle), so the equilibrium there is not the
        one a loaded tissue would stay in.

        Raises:
            SingularTangent: the factorisation failed.
            NotImplementedError: without MKL (SuperLU's LU does not give the inertia).
        """
        if _MKL is None:
            raise NotImplementedError("the inertia needs MKL PARDISO (physics.solver.linsolve)")
        self._ldlt(*self._on_pattern(_canonical(K)))
        h = self._handles[(-2, False)]
        return int(h.iparm[21]), int(h.iparm[22])

    def _on_pattern(self, K: sp.csr_matrix) -> tuple[np.ndarray, np.ndarray]:
        """(positions in the analysed union pattern, values) of ``K``'s upper entries,
        analysing the grown union first if ``K`` has an entry outside it."""
        if K.shape[0] != self._n or (found := self._positions(K)) is None:
            self._analyse(K)
            found = self._positions(K)
            assert found is not None
        mask, pos = found
        return pos, K.data[mask]

    def _ldlt(self, pos: np.ndarray, values: np.ndarray) -> Solve:
        h = self._handle(-2)
        err = _numeric(h, pos, values)
        if err == 0:
            return _solver_of(h)
        raise SingularTangent(f"PARDISO numeric factorisation failed (error {err})")


def _numeric(h: _Pardiso, pos: np.ndarray, values: np.ndarray) -> int:
    """PARDISO's numeric phase on ``h`` for the values at ``pos`` of its analysed pattern
    (the other entries zero); its error code, 0 on success."""
    h.data[:] = 0.0
    h.data[pos] = values
    err, _ = h.call(22)
    return err


class RefinedSolve:
    """``b -> K^-1 b`` by a single-precision factor of ``K`` refined in double precision
    (:class:`SymmetricSolver`'s ``mixed`` precision); ``precondition`` is the unrefined
    factor solve (an approximate inverse, for preconditioning)."""

    def __init__(self, precondition: Solve, K: sp.csr_matrix, exact: Callable[[], Solve]
                 ) -> None:
        self.precondition = precondition
        self._K = K
        self._make_exact = exact
        self._exact: Solve | None = None
        self.refinements = 0

    def __call__(self, b: np.ndarray) -> np.ndarray:
        if self._exact is not None:
            return self._exact(b)
        b = np.asarray(b, dtype=np.float64)
        bnorm = float(np.linalg.norm(b))
        x = self.precondition(b)
        if not bnorm > 0:
            return x
        r = b - self._K @ x
        rnorm = float(np.linalg.norm(r))
        for _ in range(MAX_REFINEMENTS):
            if rnorm <= REFINED_RTOL * bnorm:
                return x
            x = x + self.precondition(r)
            self.refinements += 1
            r = b - self._K @ x
            previous, rnorm = rnorm, float(np.linalg.norm(r))
            if not rnorm < 0.5 * previous:  # diverging or stalled: the factor is too coarse
                break
        if rnorm <= REFINED_RTOL * bnorm:
            return x
        self._exact = self._make_exact()
        return self._exact(b)


def _superlu(K: sp.csr_matrix) -> Solve:
    """:func:`superlu`, its singular factor as :class:`SingularTangent`."""
    try:
        return superlu(K)
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise SingularTangent(str(exc)) from exc


def _canonical(K: sp.spmatrix) -> sp.csr_matrix:
    """``K`` as CSR with summed duplicates and sorted indices."""
    K = sp.csr_matrix(K)
    K.sum_duplicates()
    K.sort_indices()
    return K


def _solver_of(h: _Pardiso) -> Solve:
    def solve(b: np.ndarray) -> np.ndarray:
        err, x = h.call(33, np.asarray(b, dtype=np.float64))
        if err != 0:
            raise SingularTangent(f"PARDISO solve failed (error {err})")
        assert x is not None
        return x
    return solve
