"""Viscohyperelastic law: the neo-Hookean matrix with a one-term Prony series on its shear.

The adipose of the therapy model (docs/model.md, Viscohyperelastic adipose). Pure functions
on batched arrays in the style of :mod:`physics.solver.materials` (MPa, component order
(x, y, z) in 3D and (r, z, theta) in the axisymmetric model), plus a kernel that carries
the history per quadrature point.

Law (Simo 1987; Holzapfel 2000, sec. 6.10), in the reference configuration::

    S(t) = S_vol(J) + (1 - g1) S_iso(C) + Q(t),
    Q(t) = g1 int_0^t exp(-(t - s) / tau1) dS_iso/ds ds,

with ``S_vol`` and ``S_iso`` the volumetric and isochoric second Piola-Kirchhoff stresses of
:func:`materials.neo_hookean` (``S_iso`` with ``D1 = inf``, ``S_vol`` with ``C10 = 0``). Only
the shear relaxes: the bulk modulus ``2 / D1`` is elastic. Convention of Abaqus's Prony
input: ``g1`` is the fraction of the *instantaneous* shear modulus that relaxes, and
``C10`` (from ``E``, ``nu``) is the instantaneous one: ``mu_0 = 2 C10``, long-term
``(1 - g1) mu_0``; the small-strain shear relaxation modulus is
``G(t) = mu_0 (1 - g1 (1 - exp(-t / tau1)))``.

Time step ``dt`` from a converged state n, ``x = dt / tau1``, the exponential recursion::

    Q_{n+1} = exp(-x) Q_n + g1 (1 - exp(-x)) / x (S_iso_{n+1} - S_iso_n)

integrates the hereditary integral exactly where ``S_iso`` is linear in time over the step
(a small-strain linear ramp comes out exact at any ``dt``); elsewhere it is second order in
``dt``. Chosen over the midpoint recursion (``exp(-x / 2)`` on the increment) for that
exactness and its accuracy at steps near ``tau1`` (docs/validation.md, Viscohyperelastic
adipose). At fixed history the step is hyperelastic with the incremental potential::

    W = W_vol + a W_iso + H_n : (C - I) / 2,   a = 1 - g1 + g1 (1 - exp(-x)) / x,
    H_n = exp(-x) Q_n - g1 (1 - exp(-x)) / x S_iso_n,

so ``P = P_vol + a P_iso + F H_n`` and ``dP/dF = A_vol + a A_iso + delta_ik H_LJ`` (major
symmetric; ``Q_{n+1} = H_n + g1 (1 - exp(-x)) / x S_iso_{n+1}``): a Newton step of a
viscoelastic body minimises ``W``, as for the elastic ones. ``dt = 0`` or ``tau1 = inf``
give the instantaneous elastic law, ``dt >> tau1`` the long-term one (``a -> 1 - g1``).

History per point, ``(..., 2, 3, 3)`` (MPa): ``[..., 0, :, :]`` is ``Q_n``, ``[..., 1, :, :]``
is ``S_iso_n``, both at the last converged state; zeros is the unstrained state at rest.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import quad_vec
from skfem import CellBasis

from tissuebench.physics.solver.kernel import HyperelasticKernel
from tissuebench.physics.solver.materials import (
    _component_pairs,
    _det_cof,
    neo_hookean,
    neo_hookean_stress,
)
from tissuebench.physics.solver.newton import NewtonSettings, NewtonStats, newton

Array = NDArray[np.float64]

ADIPOSE_G1 = 0.39
"""Relaxing fraction of the adipose's instantaneous shear modulus (-), docs/model.md."""
ADIPOSE_TAU_S = 700.0
"""Relaxation time of the adipose's Prony term (s), docs/model.md."""

HISTORY_SHAPE = (2, 3, 3)
"""Trailing shape of a point's history: ``Q`` and ``S_iso`` (MPa) of the last state."""


def rest_history(shape: tuple[int, ...] = ()) -> Array:
    """History (MPa) of points unstrained and at rest, shape ``shape + (2, 3, 3)``."""
    return np.zeros(tuple(shape) + HISTORY_SHAPE)


def _iso(F: Array, C10: ArrayLike, tangent: bool, components: ArrayLike | None
         ) -> tuple[Array, Array, Array | None, Array]:
    """Isochoric neo-Hookean ``W``, ``P``, ``A`` (or None) and ``S = F^-1 P`` (MPa)."""
    A: Array | None
    if tangent:
        W, P, A = neo_hookean(F, C10, np.inf, components=components)
    else:
        (W, P), A = neo_hookean_stress(F, C10, np.inf), None
    J, cof = _det_cof(F)
    with np.errstate(divide="ignore", invalid="ignore"):  # J <= 0: P is NaN already
        S = np.einsum("...iM,...iJ->...MJ", cof, P) / J[..., None, None]  # F^-1 = cof^T / J
    return W, P, A, S


def relaxed_history(F: ArrayLike, C10: ArrayLike) -> Array:
    """History (MPa) of points held at ``F`` (-) for ``t >> tau1`` (no stress left to relax).

    ``C10`` (MPa) as in :func:`prony_neo_hookean`; shape ``F.shape[:-2] + (2, 3, 3)``. A
    model whose preload has long settled starts from this, not from :func:`rest_history`.
    """
    F = np.asarray(F, dtype=float)
    S = _iso(F, C10, False, None)[3]
    return np.stack([np.zeros_like(S), S], axis=-3)


def _check(g1: ArrayLike, tau_s: ArrayLike, dt_s: ArrayLike) -> tuple[Array, Array, Array]:
    g, tau, dt = (np.asarray(v, dtype=float) for v in (g1, tau_s, dt_s))
    if not np.all((g >= 0.0) & (g < 1.0)):
        raise ValueError(f"`g1` must be in [0, 1), but got {g1!r}")
    if not np.all(tau > 0.0):  # inf allowed: no relaxation
        raise ValueError(f"`tau_s` must be > 0 s, but got {tau_s!r}")
    if not np.all((dt >= 0.0) & np.isfinite(dt)):
        raise ValueError(f"`dt_s` must be finite and >= 0 s, but got {dt_s!r}")
    return g, tau, dt


def step_factors(g1: ArrayLike, tau_s: ArrayLike, dt_s: ArrayLike) -> tuple[Array, Array]:
    """``(exp(-x), g1 (1 - exp(-x)) / x)`` of a step, ``x = dt_s / tau_s`` (-).

    ``g1`` (-) in [0, 1), ``tau_s`` (s) > 0 or inf, ``dt_s`` (s) >= 0; broadcastable.
    The second factor is ``g1`` at ``x = 0`` (its limit), computed with ``expm1``.
    """
    g, tau, dt = _check(g1, tau_s, dt_s)
    x = dt / tau
    with np.errstate(divide="ignore", invalid="ignore"):
        gam = np.where(x > 0.0, -np.expm1(-x) / np.where(x > 0.0, x, 1.0), 1.0)
    return np.exp(-x), g * gam


def _step(F: Array, C10: ArrayLike, D1: ArrayLike, g1: ArrayLike, tau_s: ArrayLike,
          dt_s: ArrayLike, history: ArrayLike, tangent: bool, components: ArrayLike | None
          ) -> tuple[Array, Array, Array | None, Array]:
    decay, gg = step_factors(g1, tau_s, dt_s)
    h = np.asarray(history, dtype=float)
    if h.shape[-3:] != HISTORY_SHAPE:
        raise ValueError(f"`history` must have shape (..., 2, 3, 3), but got {h.shape}")
    g = np.asarray(g1, dtype=float)
    a = 1.0 - g + gg
    H = decay[..., None, None] * h[..., 0, :, :] - gg[..., None, None] * h[..., 1, :, :]
    Wi, Pi, Ai, Si = _iso(F, C10, tangent, components)
    if tangent:
        Wv, Pv, Av = neo_hookean(F, 0.0, D1, components=components)
    else:
        Wv, Pv = neo_hookean_stress(F, 0.0, D1)
    C_I = np.einsum("...kI,...kJ->...IJ", F, F) - np.eye(3)
    W = Wv + a * Wi + 0.5 * np.einsum("...IJ,...IJ->...", H, C_I)
    P = Pv + a[..., None, None] * Pi + F @ H
    Q = H + gg[..., None, None] * Si
    new = np.stack(np.broadcast_arrays(Q, Si), axis=-3)
    if not tangent:
        return W, P, None, new
    assert Ai is not None
    if components is None:
        A = Av + a[..., None, None, None, None] * Ai + np.einsum("ik,...LJ->...iJkL", np.eye(3), H)
    else:
        _, row, col = _component_pairs(components)
        h9 = np.broadcast_to(H, P.shape).reshape(P.shape[:-2] + (9,))
        same = (row[:, None] == row[None, :]).astype(float)
        A = Av + a[..., None, None] * Ai + np.take(
            h9, 3 * col[None, :] + col[:, None], axis=-1) * same
    return W, P, A, new


def prony_neo_hookean(
    F: ArrayLike, C10: ArrayLike, D1: ArrayLike, g1: ArrayLike, tau_s: ArrayLike,
    dt_s: ArrayLike, history: ArrayLike, *, components: ArrayLike | None = None,
) -> tuple[Array, Array, Array, Array]:
    """One time step of the viscohyperelastic law (module docstring) at fixed history.

    Args:
        F: deformation gradients (-) at the step's end, ``(..., 3, 3)``, ``det F > 0``.
        C10, D1: instantaneous neo-Hookean constants (MPa, 1/MPa), :func:`materials.c10_d1`.
        g1: relaxing fraction of the instantaneous shear modulus (-), in [0, 1).
        tau_s: relaxation time (s), > 0 (inf: no relaxation).
        dt_s: step length (s), >= 0 (0: the instantaneous response).
        history: ``(..., 2, 3, 3)`` (MPa) at the step's start (:func:`rest_history`).
        components: flat indices of the tangent's components, as in :func:`materials.neo_hookean`.

    Returns:
        ``W`` (MPa, the step's incremental potential), ``P`` (MPa) ``(..., 3, 3)``, the
        algorithmic tangent ``dP/dF`` (MPa) ``(..., 3, 3, 3, 3)`` or ``(..., m, m)``, and
        the history at the step's end (commit it once the step has converged). NaN where
        ``det F <= 0``.
    """
    W, P, A, new = _step(np.asarray(F, dtype=float), C10, D1, g1, tau_s, dt_s, history,
                         True, components)
    assert A is not None
    return W, P, A, new


def prony_neo_hookean_stress(
    F: ArrayLike, C10: ArrayLike, D1: ArrayLike, g1: ArrayLike, tau_s: ArrayLike,
    dt_s: ArrayLike, history: ArrayLike,
) -> tuple[Array, Array, Array]:
    """``W``, ``P`` and the new history of :func:`prony_neo_hookean`, without the tangent."""
    W, P, _, new = _step(np.asarray(F, dtype=float), C10, D1, g1, tau_s, dt_s, history,
                         False, None)
    return W, P, new


# -- material-point paths and the small-strain closed forms (the law's checks) ----------
def strain_path(F: ArrayLike, t_s: ArrayLike, C10: ArrayLike, D1: ArrayLike, g1: ArrayLike,
                tau_s: ArrayLike, history: ArrayLike | None = None) -> tuple[Array, Array]:
    """Stress along a prescribed deformation path (homogeneous, one step per time).

    Args:
        F: deformation gradients (-) ``(nt, ..., 3, 3)`` at the times ``t_s``.
        t_s: non-decreasing times (s) ``(nt,)``; ``F[0]`` is reached from ``history``
            with ``dt = 0`` (an instantaneous jump), each later one in a step.
        C10, D1, g1, tau_s: as in :func:`prony_neo_hookean`.
        history: the state before ``t_s[0]`` (MPa); default at rest.

    Returns:
        ``P`` (MPa) ``(nt, ..., 3, 3)`` and the history at ``t_s[-1]``.
    """
    F = np.asarray(F, dtype=float)
    t = np.asarray(t_s, dtype=float)
    if t.ndim != 1 or t.shape[0] != F.shape[0] or np.any(np.diff(t) < 0.0):
        raise ValueError(f"`t_s` must be non-decreasing of shape ({F.shape[0]},)")
    h = rest_history(F.shape[1:-2]) if history is None else np.asarray(history, dtype=float)
    P = np.empty_like(F)
    for n in range(t.size):
        dt = 0.0 if n == 0 else t[n] - t[n - 1]
        _, P[n], h = prony_neo_hookean_stress(F[n], C10, D1, g1, tau_s, dt, h)
    return P, h


def uniaxial_path(stretch: ArrayLike, t_s: ArrayLike, C10: float, D1: float, g1: float,
                  tau_s: float, rtol: float = 1e-12) -> tuple[Array, Array]:
    """Uniaxial tension along x, the lateral faces traction-free (homogeneous, from rest).

    Each step solves the lateral stretch ``mu`` (``F = diag(stretch, mu, mu)``) for
    ``P_yy = 0`` by Newton on the algorithmic tangent, to ``|P_yy| <= rtol |P_xx|`` or a
    step of ``mu`` below 1e-15 (round-off).
    Arguments as in :func:`strain_path` (``stretch`` (-) of shape ``(nt,)``).

    Returns:
        The nominal stress ``P_xx`` (MPa) and the lateral stretch ``mu`` (-), ``(nt,)`` each.

    Raises:
        RuntimeError: a step's Newton did not converge in 50 iterations.
    """
    lam = np.asarray(stretch, dtype=float)
    t = np.asarray(t_s, dtype=float)
    Pxx, mus = np.empty_like(lam), np.empty_like(lam)
    h, mu = rest_history(), 1.0
    for n in range(lam.size):
        dt = 0.0 if n == 0 else t[n] - t[n - 1]
        for _ in range(50):
            F = np.diag([lam[n], mu, mu])
            _, P, A, new = prony_neo_hookean(F, C10, D1, g1, tau_s, dt, h)
            step = P[1, 1] / (A[1, 1, 1, 1] + A[1, 1, 2, 2])
            if abs(P[1, 1]) <= rtol * abs(P[0, 0]) or abs(step) <= 1e-15:  # round-off
                break
            mu -= step
        else:
            raise RuntimeError(f"uniaxial_path: no lateral equilibrium at step {n}")
        Pxx[n], mus[n], h = P[0, 0], mu, new
    return Pxx, mus


def held_after_path(F_of_s: Callable[[float], ArrayLike], t_path_s: float, t_s: ArrayLike,
                    C10: float, D1: float, g1: float, tau_s: float) -> Array:
    """The law's exact ``P`` (MPa) at times ``t_s >= t_path_s`` (s) after a path from rest.

    ``F_of_s`` gives ``F`` (-) over ``0 <= s <= t_path_s`` (``F_of_s(0) = I``), then held.
    ``Q`` at the path's end is the hereditary integral integrated by parts,
    ``g1 (S_iso(t) - int_0^t exp(-(t - s) / tau) S_iso(s) ds / tau)`` (no derivative of the
    path), by adaptive quadrature; after it ``Q`` decays as ``exp(-t / tau)``. A reference
    for the time stepping that does not use it.
    """
    def S_iso(s: float) -> Array:
        return _iso(np.asarray(F_of_s(s), dtype=float), C10, False, None)[3]

    conv = quad_vec(lambda s: np.exp(-(t_path_s - s) / tau_s) * S_iso(s), 0.0, t_path_s,
                    epsabs=0.0, epsrel=1e-13, limit=400)[0]
    Q_end = g1 * (S_iso(t_path_s) - np.asarray(conv) / tau_s)
    F = np.asarray(F_of_s(t_path_s), dtype=float)
    P_el = neo_hookean_stress(F, 0.0, D1)[1] + (1.0 - g1) * _iso(F, C10, False, None)[1]
    decay = np.exp(-(np.asarray(t_s, dtype=float) - t_path_s) / tau_s)
    return P_el + np.einsum("iK,nKJ->niJ", F, decay[:, None, None] * Q_end)


def ramp_response(t_s: ArrayLike, t_ramp_s: float, g: float, tau_s: float) -> Array:
    """Small-strain stress under a linear strain ramp over ``[0, t_ramp_s]``, then held.

    Closed form for the relaxation function ``1 - g (1 - exp(-t / tau_s))`` (-): the stress
    divided by the instantaneous modulus times the held strain, at times ``t_s`` (s) >= 0.
    ``t_ramp_s = 0`` is the step, ``(1 - g) + g exp(-t / tau_s)``.
    """
    t = np.asarray(t_s, dtype=float)
    if t_ramp_s == 0.0:
        return (1.0 - g) + g * np.exp(-t / tau_s)
    tc = np.minimum(t, t_ramp_s)
    # (1/t_r) int_0^tc [(1 - g) + g exp(-(t - s)/tau)] ds
    return ((1.0 - g) * tc + g * tau_s * np.exp(-(t - tc) / tau_s)
            * -np.expm1(-tc / tau_s)) / t_ramp_s


def uniaxial_moduli(E_MPa: float, nu: float, g1: float, tau_s: float
                    ) -> tuple[float, float, float]:
    """Small-strain uniaxial relaxation ``E(t) = E_inf + (E_0 - E_inf) exp(-t / tau_E)``.

    With the shear relaxing and the bulk modulus ``K`` elastic, ``E = 9 K G / (3 K + G)``
    in the Laplace domain is a ratio of two linear polynomials: one exponential, of time
    ``tau_E = tau_s (3 K + G_0) / (3 K + G_inf)`` (longer than ``tau_s``). ``E_MPa``, ``nu``
    the instantaneous constants. Returns ``(E_0, E_inf, tau_E)`` (MPa, MPa, s).
    """
    K = E_MPa / (3.0 * (1.0 - 2.0 * nu))
    G0 = E_MPa / (2.0 * (1.0 + nu))
    Ginf = (1.0 - g1) * G0
    E_inf = 9.0 * K * Ginf / (3.0 * K + Ginf)
    return 9.0 * K * G0 / (3.0 * K + G0), E_inf, tau_s * (3.0 * K + G0) / (3.0 * K + Ginf)


def loss_tangent(omega_rad_s: ArrayLike, g1: float, tau_s: float) -> Array:
    """Small-strain shear loss tangent ``g1 w tau / (1 - g1 + (w tau)^2)`` (-).

    From ``G*(w) / mu_0 = 1 - g1 + g1 i w tau / (1 + i w tau)`` at angular frequency
    ``omega_rad_s`` (rad/s); largest, ``g1 / (2 sqrt(1 - g1))``, at ``w tau = sqrt(1 - g1)``.
    """
    wt = np.asarray(omega_rad_s, dtype=float) * tau_s
    return np.asarray(g1 * wt / (1.0 - g1 + wt * wt))


def uniaxial_body_path(basis: CellBasis, stretch: ArrayLike, t_s: ArrayLike, E_MPa: float,
                       nu: float, g1: float, tau_s: float, *, axisymmetric: bool = False,
                       settings: NewtonSettings | None = None) -> tuple[Array, NewtonStats]:
    """:func:`uniaxial_path` on a body: the unit cube (3D) or unit cylinder (axisymmetric).

    ``basis`` on ``[0, 1]^3`` mm (or ``(r, z)`` in ``[0, 1]^2``); rollers on the faces
    ``x_i = 0``, the face ``x = 1`` (``z = 1``) displaced to ``stretch`` (-) at each time
    ``t_s`` (s; ``stretch[0] = 1`` at rest), a :meth:`ViscoelasticKernel.solve_step` each.
    Its state is homogeneous, in any Lagrange space of order >= 1.

    Returns:
        The nominal stress (MPa: the loaded face's reaction over its reference area) and
        the Newton counters. ``settings`` default: rtol 1e-10, atol 1e-18 N.
    """
    k = ViscoelasticKernel(basis, E_MPa, nu, g1=g1, tau_s=tau_s, axisymmetric=axisymmetric)
    X, comps, axis = basis.doflocs, basis.split_indices(), 1 if axisymmetric else 0
    rollers = [c[np.isclose(X[i, c], 0.0)] for i, c in enumerate(comps)]
    top = comps[axis][np.isclose(X[axis, comps[axis]], 1.0)]
    free = np.setdiff1d(np.arange(k.ndofs), np.concatenate(rollers + [top]))
    settings = settings or NewtonSettings(rtol=1e-10, atol_N=1e-18)
    stats, lam, t = NewtonStats(), np.asarray(stretch, dtype=float), np.asarray(t_s, dtype=float)
    u, out = np.zeros(k.ndofs), np.zeros(t.size)
    for n in range(1, t.size):
        u[top] = lam[n] - 1.0
        u = k.solve_step(u, free, t[n] - t[n - 1], settings, stats)
        out[n] = k.residual(u)[top].sum() / (np.pi if axisymmetric else 1.0)
    return out, stats


# -- a body of the law --------------------------------------------------------------------
class ViscoelasticKernel(HyperelasticKernel):
    """:class:`HyperelasticKernel` of a viscohyperelastic body: history per point.

    The numpy backend's assembly with :func:`prony_neo_hookean` as the law (no fibres).
    A time step: :meth:`begin_step` (``dt``), Newton on the step's potential (residual,
    tangent and energy as for the elastic kernel, at fixed history), :meth:`commit` at the
    converged state. Between a commit and the next step the kernel evaluates the committed
    state (``dt = 0``), so reactions and fields read after a commit are the step's.
    ``history`` (``(nelems * nqp, 2, 3, 3)``, MPa) and ``time_s`` are the state a resumable
    run checkpoints with its displacement.

    Args:
        basis, E_MPa, nu, axisymmetric, chunk_elements: as for :class:`HyperelasticKernel`
            (``E_MPa``, ``nu`` the instantaneous constants).
        g1: relaxing fraction of the shear modulus (-), in [0, 1), scalar or per element/point.
        tau_s: relaxation time (s), > 0, finite, same shapes.
    """

    def __init__(self, basis: CellBasis, E_MPa: ArrayLike, nu: ArrayLike, *, g1: ArrayLike,
                 tau_s: ArrayLike, axisymmetric: bool = False, chunk_elements: int = 2048
                 ) -> None:
        super().__init__(basis, E_MPa, nu, axisymmetric=axisymmetric,
                         chunk_elements=chunk_elements, backend="numpy")
        self.g1: Array = self._per_qp("g1", g1).ravel()
        self.tau_s: Array = self._per_qp("tau_s", tau_s).ravel()
        _check(self.g1, self.tau_s, 0.0)
        self.history: Array = rest_history((self.g1.size,))
        self.dt_s = 0.0
        self.time_s = 0.0

    def _set_materials(self, E_MPa: ArrayLike, nu: ArrayLike, eps0: ArrayLike,
                       E_f: ArrayLike, fibre_directions: Any) -> None:
        if np.any(np.asarray(E_f, dtype=float) != 0.0):  # _material has no fibre term
            raise ValueError("`E_f` must be 0: the viscoelastic kernel has no fibres")
        super()._set_materials(E_MPa, nu, eps0, E_f, fibre_directions)

    def begin_step(self, dt_s: float) -> None:
        """Start a step of ``dt_s`` (s, >= 0) from the committed state."""
        _check(0.0, 1.0, dt_s)
        self.dt_s = float(dt_s)
        self._memo = None

    def commit(self, u: ArrayLike) -> None:
        """Take the converged displacement ``u`` (mm) as the step's end state."""
        F = self.deformation_gradient(u).reshape(-1, 3, 3)
        _, _, self.history = prony_neo_hookean_stress(
            F, self._C10, self._D1, self.g1, self.tau_s, self.dt_s, self.history)
        self.time_s += self.dt_s
        self.dt_s = 0.0
        self._memo = None

    def solve_step(self, u: ArrayLike, free: ArrayLike, dt_s: float,
                   settings: NewtonSettings, stats: NewtonStats) -> Array:
        """One step of ``dt_s`` (s): Newton from ``u`` (mm; the prescribed dofs, all but
        ``free``, at the step's end values) on the step's potential, then :meth:`commit`.

        Raises:
            NewtonFailure: as :func:`physics.solver.newton.newton` (nothing committed).
        """
        self.begin_step(dt_s)
        free = np.asarray(free)
        fixed = np.setdiff1d(np.arange(self.ndofs), free)

        def evaluate(v: np.ndarray, want: bool) -> tuple[float, np.ndarray, Any]:
            if want:
                K, R = self.tangent(v)
                return self.energy(v), R, K
            return self.energy(v), self.residual(v), None

        out = newton(np.asarray(u, dtype=float), free, evaluate,
                     lambda v: self.min_jacobian(v) > 0.0,
                     lambda v: float(np.abs(self.residual(v)[fixed]).sum()), settings, stats)
        self.commit(out)
        return out

    def _material(self, F: Array, e0: int, e1: int, tangent: bool
                  ) -> tuple[Array, Array, Array | None]:
        q = slice(e0 * self._nq, e1 * self._nq)
        args: tuple[Any, ...] = (F, self._C10[q], self._D1[q], self.g1[q], self.tau_s[q],
                                 self.dt_s, self.history[q])
        if tangent:
            W, P, A, _ = prony_neo_hookean(*args, components=self._comps)
            return W, P, A
        W, P, _ = prony_neo_hookean_stress(*args)
        return W, P, None
