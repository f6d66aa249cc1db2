"""Newton's method on a potential, with a backtracking line search and a J > 0 guard.

The tissue problems here are conservative (hyperelastic energy plus a contact penalty
potential, or a fixed-direction pressure), so every load level is a minimisation. The
line search accepts a step when the potential decreases (Armijo) or, where the tangent is
indefinite, when the free residual norm decreases; it never accepts a step that inverts
an element (a full first step into undeformed skin inverts elements at a pin edge).

Friction (``unsymmetric=True``) makes the problem non-conservative: the tangent is
unsymmetric and there is no potential to decrease. Such a solve factorises by LU
(``linsolve.UnsymmetricSolver``: PARDISO, else SuperLU), takes no CG steps and no
``convexify`` shifts, and its line search accepts a step where the free residual norm
decreases, or by the natural monotonicity test (``NewtonSettings.unsymmetric_merit``; the
potential it is given, the normal contact's, is not used).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from tissuebench.designspace.errors import check_choice, check_range
from tissuebench.physics.solver.linsolve import SingularTangent, SymmetricSolver


class NewtonFailure(RuntimeError):
    """Newton did not converge at one load level (the load stepper may cut the step)."""


UNSYMMETRIC_MERITS = ("residual", "natural")
""":class:`NewtonSettings` ``unsymmetric_merit`` choices."""


@dataclass(frozen=True)
class NewtonSettings:
    """Newton settings.

    Attributes:
        max_iterations: iterations per solve before giving up.
        rtol: residual norm relative to the reaction-force norm.
        atol_N: absolute residual floor, N.
        max_backtracks: halvings of the step in the line search.
        krylov_iterations: where > 0, each Newton step is first tried by conjugate
            gradients on the current tangent, preconditioned with the last Cholesky
            factor a step of the same solve was taken on (:func:`stale_pcg`), in at
            most this many iterations; the tangent is factorised only where that fails
            (the iteration stalls, or meets a direction of non-positive curvature). 0:
            every step factorises (exact Newton).
        krylov_eta: the largest relative residual a CG step is solved to (the forcing
            term of an inexact Newton method). Below it the forcing term is the Newton
            residual over the reaction scale (the quantity ``rtol`` bounds), so the
            linear error of a step, ``eta |R|``, is of the order ``|R|^2`` of Newton's own
            quadratic term and the convergence stays quadratic: at the last step of a
            solve to ``rtol`` 1e-6, CG is solved to 1e-6.
        unsymmetric_merit: the line search's test of a frictional (``unsymmetric``)
            Newton step: ``"residual"`` (the free residual norm decreases) or
            ``"natural"`` (Deuflhard's natural monotonicity test: the simplified Newton
            correction ``J^-1 R(u + a du)`` on the step's own LU factor is shorter than
            the step ``du``; affine invariant, so the stiff skin's residual does not
            swamp the soft adipose's): on the 3D models 17-28 % fewer Newton iterations
            (docs/validation.md, Friction on the suction rim).
    """

    max_iterations: int = 25
    rtol: float = 1e-6
    atol_N: float = 1e-10
    max_backtracks: int = 10
    krylov_iterations: int = 0
    krylov_eta: float = 1e-2
    unsymmetric_merit: str = "residual"

    def __post_init__(self) -> None:
        check_range("max_iterations", self.max_iterations, 1, 1000)
        check_range("rtol", self.rtol, 0.0, 1e-2, low_open=True)
        check_range("atol_N", self.atol_N, 0.0, 1.0)
        check_range("max_backtracks", self.max_backtracks, 0, 60)
        check_range("krylov_iterations", self.krylov_iterations, 0, 500)
        check_range("krylov_eta", self.krylov_eta, 0.0, 0.5, low_open=True)
        check_choice("unsymmetric_merit", self.unsymmetric_merit, UNSYMMETRIC_MERITS)


@dataclass
class NewtonStats:
    """Counters across solves."""

    iterations: int = 0
    factorisations: int = 0
    assembly_s: float = 0.0
    solve_s: float = 0.0
    history: list[float] = field(default_factory=list)
    last_solve: Callable[[np.ndarray], np.ndarray] | None = None
    """Factorised tangent of the last Newton iteration (valid until the next factorisation)."""
    linear: SymmetricSolver = field(default_factory=SymmetricSolver)
    """The sparse solver; share one per mesh so its symbolic analysis is reused."""
    shifted_steps: int = 0
    """Steps on a shifted tangent: Levenberg-Marquardt steps tried after a failed line
    search (``LM_SHIFTS``), and ``convexify`` steps on an indefinite tangent."""
    krylov_steps: int = 0
    """Newton steps solved by CG on a stale factor (``NewtonSettings.krylov_iterations``)."""
    krylov_failures: int = 0
    """CG attempts that stalled or met non-positive curvature (the tangent was factorised)."""
    krylov_iterations: int = 0
    """CG iterations of all attempts."""
    preconditioner: tuple[Callable[[np.ndarray], np.ndarray], int] | None = None
    """The last Cholesky factor a Newton step was taken on (of its tangent, or of the
    tangent shifted by ``convexify``; not a Levenberg-Marquardt one), with the solver's
    ``cholesky_generation`` when it was made: valid only while that is unchanged (the
    solver's Cholesky handle holds one factor at a time)."""


KRYLOV_COUNTERS = ("krylov_steps", "krylov_failures", "krylov_iterations")
""":class:`NewtonStats`' counters of the CG steps (what a result or checkpoint reports)."""

Evaluate = Callable[[np.ndarray, bool], tuple[float, np.ndarray, "sp.csr_matrix | None"]]
"""u, want_tangent -> (potential N mm, residual N, tangent N/mm or None)."""

LM_SHIFTS = (1e-4, 1e-3, 1e-2, 1e-1, 1.0)
"""Shifts ``mu / mean |K_ii|`` of the Levenberg-Marquardt steps tried, in order, when
the line search finds no admissible descent along the Newton step."""


def _line_search(u: np.ndarray, free: np.ndarray, du_free: np.ndarray, r_free: np.ndarray,
                 energy: float, rnorm: float, evaluate: Evaluate,
                 admissible: Callable[[np.ndarray], bool], settings: NewtonSettings,
                 stats: NewtonStats, descent_only: bool = False, eager: bool = True,
                 residual_only: bool = False,
                 natural: Callable[[np.ndarray], np.ndarray] | None = None
                 ) -> tuple[np.ndarray, float, np.ndarray, "sp.csr_matrix | None", float] | None:
    """Backtracking along ``du_free``: the first admissible step (halving from 1) that
    decreases the potential (Armijo) or (unless ``descent_only``) the free residual norm,
    as (state, potential, residual, tangent or None, step factor); None if none does.
    ``eager``: assemble the full step's tangent with its residual (the tangent is
    returned only then). ``residual_only``: the residual norm alone decides (no
    potential: friction). ``natural``: the factor's solve ``J^-1``; the residual test is
    then the natural monotonicity test ``|J^-1 R(trial)| < |du|``
    (``NewtonSettings.unsymmetric_merit``)."""
    slope = 0.0 if residual_only else float(r_free @ du_free)
    dnorm = float(np.linalg.norm(du_free))
    alpha = 1.0
    for _ in range(settings.max_backtracks + 1):
        trial = u.copy()
        trial[free] += alpha * du_free
        if admissible(trial):
            t0 = time.perf_counter()
            # Where the full step is likely to be taken, assemble its tangent at once;
            # backtracks only need the potential and residual.
            e_trial, res_trial, K_trial = evaluate(trial, eager and alpha == 1.0)
            stats.assembly_s += time.perf_counter() - t0
            armijo = slope < 0 and e_trial <= energy + 1e-4 * alpha * slope
            if natural is not None:
                smaller = float(np.linalg.norm(natural(res_trial[free]))) < dnorm
            else:
                smaller = not descent_only and float(np.linalg.norm(res_trial[free])) < rnorm
            if armijo or smaller:
                return trial, e_trial, res_trial, K_trial, alpha
        alpha *= 0.5
    return None


def factorise(K: sp.spmatrix, stats: NewtonStats, unsymmetric: bool = False
              ) -> Callable[[np.ndarray], np.ndarray]:
    """Sparse direct factorisation of a (free-dof) symmetric tangent with the solver in
    ``stats`` (``physics.solver.linsolve``), or with ``unsymmetric`` by its LU
    (``SymmetricSolver.unsymmetric``); returns a solve function.

    Raises:
        NewtonFailure: the tangent is singular.
    """
    try:
        solve = (stats.linear.unsymmetric.factorise(K) if unsymmetric
                 else stats.linear.factorise(K))
    except SingularTangent as exc:
        raise NewtonFailure(f"singular tangent ({exc})") from exc
    stats.factorisations += 1
    return solve


SHIFT_ESCALATION = (1.0, 10.0, 100.0, 1000.0)
"""Multiples of ``newton``'s ``convexify`` shift tried in turn on an indefinite tangent:
the step is taken on the first shifted tangent whose Cholesky succeeds, so that it
descends the potential (a shift below the most negative eigenvalue's magnitude leaves
the tangent indefinite, and its LDL^T step need not descend). Only where none is
positive definite is the largest shifted tangent factorised by LDL^T. Effect on the
suction reading: docs/performance.md, Shift escalation. Like every change of the path it
moves which of the nearby stable end states a solve reaches (the suction reading's path
band: ``benchmarks.bench_suction``)."""


def _convex_solve(Kf: sp.csr_matrix, shift: float, stats: NewtonStats
                  ) -> Callable[[np.ndarray], np.ndarray]:
    """Solve on the Cholesky factor of ``Kf``, or where ``Kf`` is not positive definite of
    ``Kf + f shift I`` for the first ``f`` of ``SHIFT_ESCALATION`` that is (``newton``'s
    ``convexify``); the factor is kept for CG steps."""
    try:
        solve = stats.linear.cholesky(Kf)
        cholesky = True
        if solve is None:
            stats.shifted_steps += 1
            eye = sp.identity(Kf.shape[0], format="csr")
            for factor in SHIFT_ESCALATION[:-1]:
                solve = stats.linear.cholesky(Kf + eye * (shift * factor))
                if solve is not None:
                    break
            else:  # the largest shift: Cholesky, else LDL^T (factorise tries both)
                solve = stats.linear.factorise(Kf + eye * (shift * SHIFT_ESCALATION[-1]))
                cholesky = stats.linear.last_was_cholesky
    except SingularTangent as exc:
        raise NewtonFailure(f"singular tangent ({exc})") from exc
    if cholesky:
        _keep_preconditioner(solve, stats)
    stats.factorisations += 1
    return solve


def _keep_preconditioner(solve: Callable[[np.ndarray], np.ndarray], stats: NewtonStats
                         ) -> None:
    """Keep ``solve``, the Cholesky factor just made, for later CG steps (a mixed-precision
    factor's unrefined solve: a preconditioner needs no refinement)."""
    stats.preconditioner = (getattr(solve, "precondition", solve),
                            stats.linear.cholesky_generation)


def _valid_preconditioner(stats: NewtonStats) -> Callable[[np.ndarray], np.ndarray] | None:
    """The kept factor, or None where another factorisation has replaced it since."""
    kept = stats.preconditioner
    if kept is None or kept[1] != stats.linear.cholesky_generation:
        return None
    return kept[0]


PCG_PATIENCE = 3
"""CG iterations of :func:`stale_pcg` before its rate so far may give it up."""


def stale_pcg(K: sp.csr_matrix, b: np.ndarray, precondition: Callable[[np.ndarray], np.ndarray],
              rtol: float, max_iterations: int) -> tuple[np.ndarray | None, int]:
    """Conjugate gradients on ``K x = b`` preconditioned with ``precondition`` (the factor
    of a nearby SPD matrix), from ``x = 0``; returns ``(x, iterations)`` once the residual
    is within ``rtol`` of ``|b|``, or ``(None, iterations)`` where it cannot be had in
    ``max_iterations``.

    Gives up at the first direction of non-positive curvature (``K`` not positive definite
    there, so the step would not be a minimiser's), and early when the mean residual
    reduction so far would need more than ``max_iterations`` (after ``PCG_PATIENCE``
    iterations). Every
    CG iterate of a positive-curvature run descends the quadratic model, so ``b . x > 0``:
    the step it gives is a descent direction of the potential (``newton``'s line search).
    """
    x = np.zeros_like(b)
    r = b.copy()
    bnorm = float(np.linalg.norm(b))
    if not bnorm > 0:
        return x, 0
    z = precondition(r)
    p = z.copy()
    rz = float(r @ z)
    for k in range(1, max_iterations + 1):
        Kp = K @ p
        curvature = float(p @ Kp)
        if not curvature > 0:
            return None, k
        step = rz / curvature
        x += step * p
        r -= step * Kp
        rel = float(np.linalg.norm(r)) / bnorm
        if rel <= rtol:
            return x, k
        if not np.isfinite(rel):
            return None, k
        if k >= PCG_PATIENCE and (rel >= 1.0
                                  or np.log(rtol) / np.log(rel) * k > max_iterations):
            return None, k
        z = precondition(r)
        rz_next = float(r @ z)
        p = z + (rz_next / rz) * p
        rz = rz_next
    return None, max_iterations


def _krylov_step(Kf: sp.csr_matrix, r_free: np.ndarray, rnorm: float, scale: float,
                 settings: NewtonSettings, stats: NewtonStats) -> np.ndarray | None:
    """The Newton step by CG on the kept factor (``NewtonSettings.krylov_iterations``), or
    None where there is none to use or CG fails (then the caller factorises)."""
    if settings.krylov_iterations <= 0 or (precondition := _valid_preconditioner(stats)) is None:
        return None
    eta = min(settings.krylov_eta, rnorm / scale)
    du, its = stale_pcg(Kf, -r_free, precondition, eta, settings.krylov_iterations)
    stats.krylov_iterations += its
    if du is None:
        stats.krylov_failures += 1
        return None
    stats.krylov_steps += 1
    stats.last_solve = None  # no factor of this tangent
    return du


def newton(
    u0: np.ndarray,
    free: np.ndarray,
    evaluate: Evaluate,
    admissible: Callable[[np.ndarray], bool],
    reaction_scale: Callable[[np.ndarray], float],
    settings: NewtonSettings,
    stats: NewtonStats,
    convexify: float | None = None,
    unsymmetric: bool = False,
) -> np.ndarray:
    """Minimise the potential over the ``free`` dofs starting from ``u0``.

    Args:
        u0: starting displacement (prescribed dofs already set), mm.
        free: indices of the unknown dofs.
        evaluate: potential, residual and tangent at a displacement.
        admissible: False where the displacement inverts an element.
        reaction_scale: force scale of the current state (N) for the relative test.
        settings: tolerances.
        stats: counters, updated in place.
        convexify: where given (N/mm), an iterate whose tangent is not positive definite
            takes its step on the tangent shifted by this times the identity (or by the
            first of its multiples in ``SHIFT_ESCALATION`` that makes it positive
            definite), so the step descends the potential away from a saddle instead of
            heading for it (a plain Newton step is attracted by any stationary point).
            Used to leave an unstable equilibrium along its unstable mode
            (``physics.suction``); with a shift larger than the most negative
            eigenvalue's magnitude the shifted tangent is positive definite. Iterates with
            a positive definite tangent take the plain Newton step, so the convergence at
            the minimum stays quadratic.
        unsymmetric: a frictional, non-potential problem (module docstring): LU steps,
            a residual-norm line search; ``convexify`` and CG steps are not used.

    Raises:
        NewtonFailure: no convergence within ``max_iterations`` or no admissible step.
    """
    u = u0.copy()
    t0 = time.perf_counter()
    energy, res, K = evaluate(u, True)
    stats.assembly_s += time.perf_counter() - t0
    eager = True
    for it in range(settings.max_iterations):
        r_free = res[free]
        rnorm = float(np.linalg.norm(r_free))
        scale = max(reaction_scale(u), 1e-12)
        tol = settings.atol_N + settings.rtol * scale
        stats.history.append(rnorm)
        if rnorm <= tol and it > 0:
            return u
        assert K is not None
        t0 = time.perf_counter()
        Kf = stats.linear.free_block(K, free)
        du_free = None if unsymmetric else _krylov_step(Kf, r_free, rnorm, scale, settings,
                                                        stats)
        if du_free is None:
            if unsymmetric:
                solve = factorise(Kf, stats, unsymmetric=True)
            elif convexify is None:
                solve = factorise(Kf, stats)
                if stats.linear.last_was_cholesky:
                    _keep_preconditioner(solve, stats)
            else:
                solve = _convex_solve(Kf, convexify, stats)
            stats.last_solve = solve
            du_free = -solve(r_free)
        stats.solve_s += time.perf_counter() - t0
        if not np.all(np.isfinite(du_free)):
            raise NewtonFailure("singular tangent (non-finite Newton step)")
        if rnorm <= tol:  # converged on entry; the extra step only polished
            u[free] += du_free
            return u
        # Leaving a saddle (convexify): only steps that lower the potential, or a
        # residual-decreasing step could lead back to it.
        found = _line_search(u, free, du_free, r_free, energy, rnorm, evaluate, admissible,
                             settings, stats, descent_only=convexify is not None and
                             not unsymmetric, eager=eager, residual_only=unsymmetric,
                             natural=solve if unsymmetric and settings.unsymmetric_merit
                             == "natural" else None)
        if found is None:
            # Levenberg-Marquardt fallback: shift the tangent by mu I, which shortens the
            # step and turns it towards steepest descent (for a large enough shift the
            # direction decreases the potential even where K is indefinite). Only ever
            # runs where the plain Newton step has failed, so converging solves are
            # unchanged.
            scale = float(np.abs(Kf.diagonal()).mean())
            for tau in LM_SHIFTS:
                t0 = time.perf_counter()
                shifted = Kf + sp.identity(Kf.shape[0], format="csr") * (tau * scale)
                try:
                    du_lm = -factorise(shifted, stats, unsymmetric)(r_free)
                except NewtonFailure:
                    continue
                finally:
                    stats.solve_s += time.perf_counter() - t0
                stats.last_solve = None  # the shifted factor is not the tangent's
                stats.shifted_steps += 1
                found = _line_search(u, free, du_lm, r_free, energy, rnorm, evaluate,
                                     admissible, settings, stats, residual_only=unsymmetric)
                if found is not None:
                    break
        stats.iterations += 1
        if found is None:
            raise NewtonFailure(f"line search found no admissible descent (|R| = {rnorm:.3e} N)")
        trial, e_trial, res_trial, K_trial, alpha = found
        # The full step's tangent is assembled with its residual only while full steps
        # are being taken: a backtrack wastes it (a tangent pass costs about three
        # residual passes). The iterates are the same either way.
        eager = alpha == 1.0
        if K_trial is None:
            t0 = time.perf_counter()
            e_trial, res_trial, K_trial = evaluate(trial, True)
            stats.assembly_s += time.perf_counter() - t0
        u, energy, res, K = trial, e_trial, res_trial, K_trial
    raise NewtonFailure(
        f"no convergence in {settings.max_iterations} iterations (|R| = {stats.history[-1]:.3e} N)"
    )


def uzawa_stage(u: np.ndarray, free: np.ndarray, evaluate: Evaluate,
                admissible: Callable[[np.ndarray], bool],
                reaction_scale: Callable[[np.ndarray], float], settings: NewtonSettings,
                stats: NewtonStats, penetration: Callable[[np.ndarray], float],
                gap_tol_mm: float, loose_rtol: float, tight: bool,
                convexify: float | None = None, polish: bool = True,
                unsymmetric: bool = False) -> tuple[np.ndarray, bool]:
    """One Newton solve of an inexact augmented-Lagrangian (Uzawa) loop; the caller
    updates the multipliers.

    Until ``tight``, the solve stops at ``loose_rtol`` (its multipliers are still to be
    updated, so only the end state needs ``settings.rtol``); the first state whose
    ``penetration`` (mm) is within ``gap_tol_mm`` is polished to ``settings.rtol`` at the
    same multipliers, and every later solve is tight. ``convexify``, ``unsymmetric``: see
    :func:`newton`.
    Measured: a mesh group of the design
    benchmark 289 -> 254 Newton iterations (readings within 2.2e-6), the coarse suction
    solve 151 -> 133. ``polish=False``: a stage whose state cannot be the end point (the
    caller updates the multipliers whatever its gap) stops at ``loose_rtol`` regardless
    (``physics.indentation.force_control.FORCE_MIN_UPDATES``).

    Returns:
        ``(u, tight)``.
    """
    loose = settings if tight else dataclasses.replace(
        settings, rtol=max(loose_rtol, settings.rtol))
    u = newton(u, free, evaluate, admissible, reaction_scale, loose, stats, convexify,
               unsymmetric)
    if not tight and polish and penetration(u) <= gap_tol_mm:
        return newton(u, free, evaluate, admissible, reaction_scale, settings, stats,
                      convexify, unsymmetric), True
    return u, tight
