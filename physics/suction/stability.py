"""Stability of a converged suction state, and branch switching to the stable one.

Every converged increment is checked for negative tangent eigenvalues
(``SuctionSettings.stability_check``). The frictionless rim leaves the skin under the head
free to slide sideways over the very soft adipose; on fine enough meshes that nearly
neutral mode turns unstable at about 10 kPa, and the symmetric state is a saddle a tissue
would not stay in. Such a state is pushed along its unstable mode and minimised again at
the same load (:func:`restabilise`), so the reading is always that of a stable
equilibrium. Record: docs/validation.md, Suction stability and branch switching.

With friction the tangent is not symmetric: it has no inertia (its eigenvalues may be
complex) and there is no potential to descend, so neither the count nor the switch
applies. :func:`frictional_unstable_count` counts instead the eigenvalues with a negative
real part among the :data:`FRICTION_EIGENVALUES` nearest zero (shift-invert Arnoldi on
the tangent's LU); a real one crossing zero is where the increment loses uniqueness
(``det K = 0``), the event the inertia count detects in the symmetric case. A frictional
state found unstable ends the solve with a typed failure (``physics.suction.stepping``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from tissuebench.physics.solver.newton import NewtonFailure, NewtonStats
from tissuebench.physics.suction.settings import DESCENT_SHIFT

if TYPE_CHECKING:
    from tissuebench.physics.suction.model import SuctionModel

LANCZOS_SEED = 0
"""Seed of the Lanczos start vector of :func:`unstable_mode` (any fixed value: the same
mode, with the same sign, in every run)."""

FRICTION_EIGENVALUES = 6
"""Eigenvalues of a frictional tangent nearest zero that :func:`frictional_unstable_count`
inspects (each an Arnoldi solve or a few on the tangent's LU)."""

__all__ = ["FRICTION_EIGENVALUES", "descent_shift", "free_tangent_at",
           "frictional_unstable_count", "negative_eigenvalues", "restabilise",
           "unstable_mode"]


def negative_eigenvalues(model: SuctionModel, u: np.ndarray, descent: float, pressure: float
                         ) -> int:
    """Number of negative eigenvalues of the free-dof tangent at a converged state
    (``u`` mm, rim descent mm, pressure MPa; the contact multipliers it converged
    with): 0 where the state is a minimum of the potential (stable)."""
    return model._linear.inertia(free_tangent_at(model, u, descent, pressure))[1]


def frictional_unstable_count(model: SuctionModel, u: np.ndarray, descent: float,
                              pressure: float) -> int:
    """Eigenvalues with a negative real part among the :data:`FRICTION_EIGENVALUES` of the
    unsymmetric free tangent nearest zero at a converged frictional state (``u`` mm, rim
    descent mm, pressure MPa; the multipliers it converged with and the friction history
    of its increment, not yet committed): 0 where none is found (module docstring). A
    lower bound of the count where more than that many are negative."""
    Kf = free_tangent_at(model, u, descent, pressure)
    solve = model._linear.unsymmetric.factorise(Kf)
    n = Kf.shape[0]
    op = spla.LinearOperator(Kf.shape, matvec=solve, dtype=float)
    start = np.random.default_rng(LANCZOS_SEED).uniform(-1.0, 1.0, n)
    try:
        vals = spla.eigs(Kf, k=min(FRICTION_EIGENVALUES, n - 2), sigma=0.0, OPinv=op,
                         which="LM", tol=1e-8, v0=start, return_eigenvectors=False)
    except spla.ArpackNoConvergence as exc:  # the ones that did converge
        vals = exc.eigenvalues
    return int(np.sum(np.real(vals) < 0.0))


def free_tangent_at(model: SuctionModel, u: np.ndarray, descent: float, pressure: float
                    ) -> sp.csr_matrix:
    """The free-dof tangent at ``u`` with the multipliers the state converged with
    (on the slide rim's reduced DOFs with ``rim="slide"``)."""
    lam = None
    if model.contact is not None and model.converged_lam is not None:
        lam, model.contact.lam = model.contact.lam, model.converged_lam
    try:
        _, _, K = model._evaluate(descent, pressure)(u, True)
    finally:
        if lam is not None and model.contact is not None:
            model.contact.lam = lam
    if model.slide is not None:
        return model._linear.free_block((model.slide.T.T @ K @ model.slide.T).tocsr(),
                                       model._free_q)
    return model._linear.free_block(K, model.free)


def descent_shift(model: SuctionModel, u: np.ndarray, descent: float, pressure: float) -> float:
    """The descent's tangent shift (N/mm): ``DESCENT_SHIFT`` times the mean diagonal of
    the free tangent at a state (``u`` mm, rim descent mm, pressure MPa)."""
    return DESCENT_SHIFT * float(np.abs(free_tangent_at(model, u, descent, pressure)
                                        .diagonal()).mean())


def unstable_mode(model: SuctionModel, u: np.ndarray, descent: float, pressure: float,
                  count: int = 1) -> tuple[float, np.ndarray] | None:
    """The lowest eigenvalue (N/mm) of the free tangent at a converged state with
    ``count`` negative eigenvalues, and its mode over all DOFs (largest entry 1).

    Shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) about a small negative shift,
    on an LDL^T factorisation of the shifted tangent; the shift is made ten times
    larger until an eigenvalue below zero is among those nearest to it; None if none
    is found. Not for ``rim="slide"`` (its tangent lives on reduced DOFs). The Lanczos
    start is a fixed pseudo-random vector: eigsh's own is drawn from fresh entropy, so
    the mode's sign, and with it the branch a switch takes (sliding one way or the
    other), changed from run to run (docs/validation.md, Suction stability and branch
    switching).
    """
    if model.slide is not None:
        raise NotImplementedError("unstable_mode: not for the slide rim's reduced DOFs")
    Kf = free_tangent_at(model, u, descent, pressure)
    scale = float(np.abs(Kf.diagonal()).mean())
    k = min(count + 3, Kf.shape[0] - 1)
    for attempt in range(5):
        sigma = -1e-5 * scale * 10.0 ** attempt
        shifted = Kf - sp.identity(Kf.shape[0], format="csr") * sigma
        solve = model._linear.factorise(shifted)
        op = spla.LinearOperator(Kf.shape, matvec=solve, dtype=float)
        start = np.random.default_rng(LANCZOS_SEED).uniform(-1.0, 1.0, Kf.shape[0])
        vals, vecs = spla.eigsh(Kf, k=k, sigma=sigma, OPinv=op, which="LM", tol=1e-8,
                                v0=start)
        i = int(np.argmin(vals))
        if vals[i] < 0.0:
            mode = np.zeros(model.ndofs)
            mode[model.free] = vecs[:, i]
            return float(vals[i]), mode / float(np.abs(mode).max())
    return None


def restabilise(model: SuctionModel, u: np.ndarray, descent: float, pressure: float,
                count: int, stats: NewtonStats) -> tuple[np.ndarray, float, float] | None:
    """A stable equilibrium at the load of the unstable converged state ``u``
    (``count`` negative tangent eigenvalues): branch switching.

    The state is pushed along its unstable mode (:meth:`unstable_mode`) by
    ``branch_amplitude_mm``, and the potential is minimised from there at the same
    rim descent (mm) and pressure (MPa) with the multiplier updates of
    :meth:`equilibrium`; an indefinite tangent on the way takes its Newton step on the
    tangent shifted by twice the magnitude of the lowest eigenvalue, so the descent
    cannot return to the saddle. Tried with 1 and 4 times the amplitude and both
    signs, until the end state has no negative eigenvalue. The unstable mode found is the
    skin under the head sliding sideways over the soft adipose (docs/validation.md,
    Suction stability and branch switching).

    Returns:
        (displacement mm, rim force N, largest penetration mm) of the stable state, or
        None if no push gave one (the multipliers are then those of ``u``).
    """
    found_mode = model.unstable_mode(u, descent, pressure, count)
    if found_mode is None:
        return None
    lowest, mode = found_mode
    shift = 2.0 * abs(lowest)
    model._branch_shift = shift
    lam = None if model.contact is None else (
        model.converged_lam.copy() if model.converged_lam is not None else None)
    amp = model.settings.branch_amplitude_mm
    for push in (amp, -amp, 4 * amp, -4 * amp):
        if model.contact is not None and lam is not None:
            model.contact.lam = lam.copy()
        guess = u + push * mode
        if not model._admissible(guess):
            continue
        try:
            out = model.equilibrium(guess, descent, pressure, stats, final=True,
                                   convexify=shift)
        except NewtonFailure:
            continue
        if model.negative_eigenvalues(out[0], descent, pressure) == 0:
            return out
    if model.contact is not None and lam is not None:
        model.contact.lam = lam
        model.converged_lam = lam
    return None
