"""Rigid frictionless unilateral contact, by penalty with augmented-Lagrangian updates.

Why this method. The device is rigid and moves as one body, so the contact is a
one-sided constraint ``g(x) >= 0`` on the signed gap from each skin point to an exactly
known surface (``meshing.profile``). The stepped punch (plate plus protruding pin) makes
the active set change sharply where the skin lifts off around the pin and where it wraps
the pin edge; a pure active-set method chatters there, and a mortar method needs a
second mesh for a surface we know in closed form. A penalty on the gap, integrated at
the facet quadrature points of the skin surface, gives a smooth potential, a symmetric
tangent (the gap Hessian supplies the curvature terms at the tip arcs and corners) and
lets skin lift off anywhere. Augmented-Lagrangian (Uzawa) updates of the pointwise
pressure then drive the largest penetration below a stated gap tolerance without an
ill-conditioned penalty: :class:`ContactSettings` ``gap_tol_mm``.

Potential per unit reference area: ``psi = (Q(t) - lam^2 / 2) / eps`` with the trial
pressure ``t = lam - eps g``; the contact pressure is ``p = Q'(t) = ramp(t)`` (MPa),
pushing the skin along the gap gradient ``n`` (away from the device). ``ramp`` is the
positive part ``<t>_+`` with its kink rounded over a band of width ``delta``
(``smoothing_MPa``): 0 for ``t <= 0``, ``t^2 / (2 delta)`` inside the band, ``t - delta/2``
above it. The pressure is exactly zero wherever the skin is open (no adhesion), the
tangent is continuous, so Newton does not chatter where the skin lifts off the plate and
around the pin; the extra penetration it allows is at most ``delta / (2 eps)`` (about
1e-6 mm at the defaults), far below the gap tolerance. In the axisymmetric model the
area carries the ``2 pi r`` weight of the reference configuration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from tissuebench.designspace.errors import check_range
from tissuebench.physics.solver.linsolve import pattern_of, same_pattern

GapFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
"""Maps current points (N, dim) to (gap (N,), normal (N, dim), hessian (N, dim, dim),
segment id (N,))."""


class _Remembered:
    """A gap function with its last answer kept (:func:`remember_last`) and the rigid
    body's displacement it was made for (``device_mm``, mm, or None)."""

    def __init__(self, gap_fn: GapFunction, device_mm: np.ndarray | None) -> None:
        self._gap_fn = gap_fn
        self._last: list[Any] = [None, None]
        self.device_mm = device_mm

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        last = self._last
        if last[0] is not None and last[0].shape == x.shape and np.array_equal(last[0], x):
            return last[1]  # type: ignore[no-any-return]
        out = self._gap_fn(x)
        last[0], last[1] = np.array(x, copy=True), out
        return out


def remember_last(gap_fn: GapFunction, device_mm: np.ndarray | None = None) -> GapFunction:
    """``gap_fn`` answering a repeated query at the same points from its last result.

    One Newton evaluation of the force-controlled indentation asks the gap of the same
    positions three times (energy and tangent, ``dR/dd``, ``d^2 E/dd^2``); the profile
    projection took about 1 ms a call on the default axisymmetric mesh. The returned
    arrays are shared between such calls and must not be modified. ``device_mm``: the
    rigid body's displacement (dim,), mm, that the gap is taken at; friction measures the
    slip relative to it (:meth:`RigidContact.evaluate`).
    """
    return _Remembered(gap_fn, device_mm)


def device_of(gap_fn: GapFunction) -> np.ndarray:
    """The rigid body's displacement (mm) a gap function was made for; refuses one made
    without it (friction would then measure the slip against a body it thinks is still)."""
    device = getattr(gap_fn, "device_mm", None)
    if device is None:
        raise ValueError("friction needs the gap function's device displacement "
                         "(remember_last(..., device_mm=...))")
    return np.asarray(device, dtype=float)


FRICTION_MAX = 1e3
"""Largest accepted Coulomb coefficient: far above any skin on steel or elastomer (0.1-1),
high enough to stand for full stick (a bonded contact) in the closed-form checks."""


@dataclass(frozen=True)
class ContactSettings:
    """Contact settings.

    Attributes:
        penalty_factor: penalty ``eps = penalty_factor * E_ref / h`` in MPa/mm, with ``h``
            the size of the skin facet each contact point lies on (a penalty as stiff as
            the element it acts on: 10 was the fastest of 1, 10, 30 and 100 in Newton
            iterations on the as-built reading, which changed by < 0.02 % across them).
        gap_tol_mm: largest penetration accepted at convergence, mm. 2e-3 mm (0.08 % of
            the as-built descent of 2.66 mm) moved the as-built reading by 0.006 % against
            5e-4 mm and saved a third of the Newton iterations (multiplier updates).
        max_updates: largest number of augmented-Lagrangian updates per load level.
        smoothing_MPa: width of the C1 ramp that replaces the kink of ``<t>_+`` at first
            contact, MPa (see the module docstring).
        friction: Coulomb coefficient ``mu`` >= 0 of the skin on the rigid body (0, the
            default: frictionless, the frictionless code path untouched). Law and
            regularisation: :meth:`RigidContact.evaluate`; docs/model.md, Friction.
        stick_penalty_factor: the stick penalty ``eps_t`` over the initial normal penalty
            (friction only). 10: at 1 the elastic slip ``t / eps_t`` of the stick (not
            corrected by the multiplier updates, as the gap is) moved the as-built reading
            by +0.6 % at mu = 0.9 and made it drift with the step size (docs/validation.md,
            Friction, Stick penalty).
    """

    penalty_factor: float = 10.0
    gap_tol_mm: float = 2e-3
    max_updates: int = 12
    smoothing_MPa: float = 1e-4
    friction: float = 0.0
    stick_penalty_factor: float = 10.0

    def __post_init__(self) -> None:
        check_range("penalty_factor", self.penalty_factor, 0.0, 1e8, low_open=True)
        check_range("gap_tol_mm", self.gap_tol_mm, 0.0, 1.0, "mm", low_open=True)
        check_range("max_updates", self.max_updates, 1, 1000)
        check_range("smoothing_MPa", self.smoothing_MPa, 0.0, 1.0, "MPa")
        check_range("friction", self.friction, 0.0, FRICTION_MAX)
        check_range("stick_penalty_factor", self.stick_penalty_factor, 0.0, 1e4, low_open=True)


class RigidContact:
    """Contact of the skin-surface facets of a scikit-fem basis with a rigid body.

    Args:
        facet_basis: a ``skfem.FacetBasis`` of the displacement element on the candidate
            contact facets (the skin surface).
        axisymmetric: weight the reference area by ``2 pi r``.
        penalty_MPa_per_mm: the penalty ``eps``, MPa/mm: one value, or one per contact
            point (facet-major, ``n_facets * n_quadrature_points``).
        smoothing_MPa: ramp smoothing band ``delta``, MPa (0: the plain positive part).
        friction: Coulomb coefficient ``mu`` >= 0 (0: frictionless; see :meth:`evaluate`).
        stick_factor: the stick penalty ``eps_t`` over the initial normal penalty
            (``ContactSettings.stick_penalty_factor``).
    """

    def __init__(self, facet_basis: object, axisymmetric: bool,
                 penalty_MPa_per_mm: float | np.ndarray,
                 smoothing_MPa: float = 0.0, friction: float = 0.0,
                 stick_factor: float = 1.0) -> None:
        fb = facet_basis
        self.dim = int(fb.mesh.dim())  # type: ignore[attr-defined]
        x = np.asarray(fb.global_coordinates())  # type: ignore[attr-defined]
        nf, nq = x.shape[1], x.shape[2]
        self.n_points = nf * nq
        self.X = x.reshape(self.dim, -1).T.copy()  # reference coordinates (Nq, dim)
        w = np.asarray(fb.dx).reshape(-1)  # type: ignore[attr-defined]
        if axisymmetric:
            w = w * 2.0 * np.pi * self.X[:, 0]
        self.weight = w  # reference area per point, mm^2
        ndofs = int(fb.N)  # type: ignore[attr-defined]
        dofs = np.asarray(fb.element_dofs)  # type: ignore[attr-defined]  # (nloc, nf)
        rows, cols, vals = [], [], []
        point = np.arange(self.n_points).reshape(nf, nq)
        for i, phi in enumerate(fb.basis):  # type: ignore[attr-defined]
            v = np.asarray(phi[0])  # (dim, nf, nq)
            for c in range(self.dim):
                vc = v[c]
                nz = vc != 0.0
                if not np.any(nz):
                    continue
                rows.append((c * self.n_points + point)[nz])
                cols.append(np.broadcast_to(dofs[i][:, None], (nf, nq))[nz])
                vals.append(vc[nz])
        self.N = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(self.dim * self.n_points, ndofs),
        )
        # N^T once: scipy builds a new transposed matrix at each ``N.T`` (996 of them,
        # 3.6 % of 8 warm-started readings, as built)
        self._NT = sp.csr_matrix(self.N.T)
        eps = np.asarray(penalty_MPa_per_mm, dtype=float)
        if eps.ndim and eps.shape != (self.n_points,):
            raise ValueError(f"penalty_MPa_per_mm has shape {eps.shape}; expected a scalar or "
                             f"({self.n_points},)")
        if np.any(eps <= 0):
            raise ValueError("penalty_MPa_per_mm must be > 0")
        self.eps = np.broadcast_to(eps, (self.n_points,)).copy()
        self._eps0 = self.eps.copy()
        self.delta = float(smoothing_MPa)
        self.lam = np.zeros(self.n_points)  # augmented-Lagrangian pressures, MPa
        if not (friction >= 0 and np.isfinite(friction)):
            raise ValueError(f"friction = {friction}: expected a finite value >= 0")
        self.mu = float(friction)
        if not (stick_factor > 0 and np.isfinite(stick_factor)):
            raise ValueError(f"stick_factor = {stick_factor}: expected a finite value > 0")
        self.eps_t = stick_factor * self._eps0  # tangential (stick) penalty, MPa/mm
        self.anchor = self.X.copy()  # device-frame positions at the last commit, mm
        self.traction_hist = np.zeros((self.n_points, self.dim))  # committed traction, MPa
        self._block_map: tuple[sp.csr_matrix, np.ndarray, np.ndarray] | None = None
        self._add_memo: tuple[tuple[np.ndarray, np.ndarray], np.ndarray | None] | None = None

    def _ramp(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q(t), p = Q'(t), dp/dt) of the smoothed positive part."""
        d = self.delta
        if d <= 0:
            pos = t > 0
            return np.where(pos, 0.5 * t * t, 0.0), np.where(pos, t, 0.0), pos.astype(float)
        band = (t > 0) & (t < d)
        above = t >= d
        Q = np.where(band, t ** 3 / (6 * d), np.where(above, 0.5 * t * t - 0.5 * d * t + d * d / 6, 0.0))
        p = np.where(band, t * t / (2 * d), np.where(above, t - 0.5 * d, 0.0))
        dp = np.where(band, t / d, np.where(above, 1.0, 0.0))
        return Q, p, dp

    # ------------------------------------------------------------------------------------
    def positions(self, u: np.ndarray) -> np.ndarray:
        """Current positions of the contact points, (Nq, dim), mm."""
        return self.X + (self.N @ u).reshape(self.dim, -1).T

    def evaluate(self, u: np.ndarray, gap_fn: GapFunction, want_tangent: bool = True
                 ) -> "ContactState":
        """Energy, residual and tangent of the contact potential at ``u``.

        With friction (``mu > 0``) the tangential traction of :meth:`_friction` is added
        to the force and its (unsymmetric) linearisation to the tangent; the energy is
        then the normal potential alone (friction has none: a residual-norm line search,
        ``physics.solver.newton``).
        """
        x = self.positions(u)
        g, n, hess, seg = gap_fn(x)
        Q, p, dp = self._ramp(self.lam - self.eps * g)
        energy = float(np.sum(self.weight * (Q - 0.5 * self.lam * self.lam) / self.eps))
        # Residual: d(energy)/du = -N^T (w p n), laid out component-major like N.
        force = (self.weight * p)[:, None] * n  # force on the skin per point, N
        traction = dt = None
        if self.mu > 0:
            traction, dt = self._friction(x, gap_fn, n, hess, p, dp, want_tangent)
            force = force + self.weight[:, None] * traction
        residual = -(self._NT @ force.T.reshape(-1))
        tangent = None
        if want_tangent:
            d = self.dim
            blocks = (self.eps * dp * self.weight)[:, None, None] * np.einsum("ni,nj->nij", n, n)
            blocks -= (self.weight * p)[:, None, None] * hess
            if dt is not None:
                blocks -= self.weight[:, None, None] * dt
            vv = np.concatenate([blocks[:, i, j] for i in range(d) for j in range(d)])
            tangent = self._assemble_blocks(vv)
        return ContactState(energy, residual, tangent, g, p, n, seg, force, traction)

    def _friction(self, x: np.ndarray, gap_fn: GapFunction, n: np.ndarray, hess: np.ndarray,
                  p: np.ndarray, slope: np.ndarray, want_tangent: bool
                  ) -> tuple[np.ndarray, np.ndarray | None]:
        """Coulomb tangential traction on the skin per point (MPa, (Nq, dim)) and its
        derivative w.r.t. the point's position (MPa/mm, (Nq, dim, dim), or None).

        Regularised stick with a return mapping: the slip is measured from the last
        committed state (:meth:`commit_friction`) in the device's frame ``y = x - device``;
        the trial traction is the committed one less ``eps_t`` times the slip,
        projected onto the current tangent plane, ``s = P (t_n - eps_t (y - y_n))`` with
        ``P = I - m m``; stick where ``|s| < mu p_n``, else slip ``t = mu p_n s / |s|``.
        ``m = n / |n|`` is the unit normal and ``p_n = p |n|`` the normal traction: the
        normal force per area is ``p n`` (``n`` the gap's gradient), a unit vector for
        the exact profile gaps, not at the suction rim's rounded edges, whose plan
        distance is exact to first order only (``physics.suction.rim``). ``eps_t`` is a
        fixed multiple of the initial normal penalty (not of the stiffened one: the stick
        regularisation stays fixed through the multiplier updates).
        """
        y = x - device_of(gap_fn)[None, :]
        eps_t = self.eps_t[:, None]
        v = self.traction_hist - eps_t * (y - self.anchor)
        length = np.linalg.norm(n, axis=1)
        length = np.where(length > 0, length, 1.0)
        m = n / length[:, None]
        mv = np.einsum("ni,ni->n", m, v)
        s = v - m * mv[:, None]
        snorm = np.linalg.norm(s, axis=1)
        limit = self.mu * p * length
        stick = snorm < limit
        safe = np.where(snorm > 0, snorm, 1.0)
        ratio = np.where(stick, 1.0, np.where(snorm > 0, limit / safe, 0.0))
        t = s * ratio[:, None]
        if not want_tangent:
            return t, None
        eye = np.eye(self.dim)[None]
        proj = eye - np.einsum("ni,nj->nij", m, m)
        dm = np.einsum("nij,njk->nik", proj, hess) / length[:, None, None]  # dm/dx
        ds = (-eps_t[:, :, None] * proj - mv[:, None, None] * dm
              - np.einsum("ni,nj->nij", m, np.einsum("nk,nkj->nj", v, dm)))
        shat = s / safe[:, None]
        # d(p |n|)/dx: the pressure's slope along n, and |n|'s change (H m) at fixed p
        dpdx = (-(self.eps * slope * length)[:, None] * n
                + p[:, None] * np.einsum("nij,nj->ni", hess, m))
        dt_slip = (self.mu * np.einsum("ni,nj->nij", shat, dpdx)
                   + ratio[:, None, None] * np.einsum(
                       "nij,njk->nik", eye - np.einsum("ni,nj->nij", shat, shat), ds))
        return t, np.where(stick[:, None, None], ds, dt_slip)

    def _friction_jacobian(self, u: np.ndarray, gap_fn: GapFunction) -> np.ndarray:
        """``d(w t)/dx`` per point (N/mm, (Nq, dim, dim)) at ``u`` (zeros when frictionless)."""
        if self.mu <= 0:
            return np.zeros((self.n_points, self.dim, self.dim))
        x = self.positions(u)
        g, n, hess, _ = gap_fn(x)
        _, p, slope = self._ramp(self.lam - self.eps * g)
        dt = self._friction(x, gap_fn, n, hess, p, slope, True)[1]
        assert dt is not None
        return self.weight[:, None, None] * dt

    def commit_friction(self, u: np.ndarray, gap_fn: GapFunction, state: "ContactState"
                        ) -> None:
        """Make the converged load step ``u`` (mm; its contact ``state``) the origin of
        the next step's slip: the points' device-frame positions and their tangential
        tractions. The load steppers call it once per converged step, never otherwise."""
        if self.mu <= 0:
            return
        assert state.traction is not None
        self.anchor = self.positions(u) - device_of(gap_fn)[None, :]
        self.traction_hist = np.array(state.traction, copy=True)

    def reset_friction(self) -> None:
        """The unloaded history: points at their reference positions, no traction (a solve
        from zero starts from it)."""
        self.anchor = self.X.copy()
        self.traction_hist = np.zeros((self.n_points, self.dim))

    def friction_history(self) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the committed (anchor mm, traction MPa), to restore after a trial."""
        return self.anchor.copy(), self.traction_hist.copy()

    def set_friction_history(self, history: tuple[np.ndarray, np.ndarray]) -> None:
        """Restore a history taken by :meth:`friction_history`."""
        self.anchor, self.traction_hist = history[0].copy(), history[1].copy()

    def pressure(self, u: np.ndarray, gap_fn: GapFunction, lam: np.ndarray | None = None
                 ) -> np.ndarray:
        """Contact pressure per point (MPa) at ``u`` (mm) with the multipliers ``lam``
        (MPa; default the current ones): ``ramp(lam - eps g)``, as :meth:`evaluate`."""
        g = gap_fn(self.positions(u))[0]
        lam = self.lam if lam is None else lam
        return np.asarray(self._ramp(lam - self.eps * g)[1])

    def add_to(self, K: sp.csr_matrix, C: sp.csr_matrix) -> sp.csr_matrix:
        """``K + C`` for a body tangent ``K`` (CSR, changed in place and returned when the
        pattern of this contact's tangent ``C`` lies inside it, as for the skin facets of
        the body's own mesh) by adding ``C``'s data at positions found once per pattern;
        scipy's sum otherwise."""
        memo = self._add_memo
        if memo is None or not same_pattern(memo[0], K):
            n = K.shape[1]
            k_keys = np.repeat(np.arange(K.shape[0], dtype=np.int64), np.diff(K.indptr)) * n \
                + K.indices
            c_keys = np.repeat(np.arange(C.shape[0], dtype=np.int64), np.diff(C.indptr)) * n \
                + C.indices
            pos = np.searchsorted(k_keys, c_keys)
            inside = (bool(np.all(np.diff(k_keys) > 0)) and bool(np.all(pos < k_keys.size))
                      and bool(np.array_equal(k_keys[np.minimum(pos, k_keys.size - 1)],
                                              c_keys)))
            memo = (pattern_of(K), pos if inside else None)
            self._add_memo = memo
        if memo[1] is None:
            return sp.csr_matrix(K + C)
        K.data[memo[1]] += C.data
        return K

    def _assemble_blocks(self, vv: np.ndarray) -> sp.csr_matrix:
        """``N^T D N`` for the block-diagonal ``D`` whose ``(i, j)`` entry of point ``p`` is
        ``vv[(i dim + j) n_points + p]``, as one sparse mat-vec on a pattern built once
        (the two sparse products took about a third of the contact evaluation)."""
        if self._block_map is None:
            self._block_map = _block_map(self.N, self.dim, self.n_points)
        M, indices, indptr = self._block_map
        return sp.csr_matrix((M @ vv, indices.copy(), indptr.copy()),
                             shape=(self.N.shape[1],) * 2)

    def descent_derivative(self, u: np.ndarray, gap_fn: GapFunction, axis: int
                           ) -> tuple[np.ndarray, np.ndarray]:
        """Partial derivatives w.r.t. a rigid translation of the body along ``-axis``.

        The body moving down by ``d`` shifts every gap query point up by ``d``, so
        ``dg/dd = n[axis]`` and ``dn/dd = H[:, :, axis]``.

        Returns:
            (dR/dd at fixed u (N/mm), dp/dd at fixed u (MPa/mm) per point).
        """
        g, n, hess, _ = gap_fn(self.positions(u))
        _, p, slope = self._ramp(self.lam - self.eps * g)
        dp = -self.eps * slope * n[:, axis]
        dforce = self.weight[:, None] * (dp[:, None] * n + p[:, None] * hess[:, :, axis])
        if self.mu > 0:  # friction depends on x + d e_axis too
            dforce = dforce + self._friction_jacobian(u, gap_fn)[:, :, axis]
        return -(self._NT @ dforce.T.reshape(-1)), dp

    def rates(self, u: np.ndarray, du: np.ndarray, gap_fn: GapFunction, axis: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Gap, its rate and the pressure rate along a path ``u + d du`` (body descending).

        Returns:
            (gap mm, dg/dd (mm/mm), dp/dd (MPa/mm)) per point.
        """
        g, n, _, _ = gap_fn(self.positions(u))
        _, _, slope = self._ramp(self.lam - self.eps * g)
        dx = (self.N @ du).reshape(self.dim, -1).T
        dg = np.einsum("ni,ni->n", n, dx) + n[:, axis]
        return g, dg, -self.eps * slope * dg

    def force_variation(self, u: np.ndarray, du: np.ndarray, dd: float, gap_fn: GapFunction,
                        axis: int) -> np.ndarray:
        """First-order change of the force on the skin per point, (Nq, dim), N, for a change
        ``du`` (mm) of the displacement and ``dd`` (mm) of the body's descent along
        ``-axis``, at fixed multipliers: the linearisation of ``w p n`` with
        ``dp = -eps p'(t) dg``, ``dg = n . (dx + dd e)``, ``dn = H (dx + dd e)``."""
        g, n, hess, _ = gap_fn(self.positions(u))
        _, p, slope = self._ramp(self.lam - self.eps * g)
        dx = (self.N @ du).reshape(self.dim, -1).T
        dx[:, axis] += dd
        dg = np.einsum("ni,ni->n", n, dx)
        dn = np.einsum("nij,nj->ni", hess, dx)
        dp = -self.eps * slope * dg
        out = self.weight[:, None] * (dp[:, None] * n + p[:, None] * dn)
        if self.mu > 0:
            out = out + np.einsum("nij,nj->ni", self._friction_jacobian(u, gap_fn), dx)
        return out

    def stiffen(self, gap: np.ndarray, tol_mm: float, factor: float = 4.0,
                limit: float = 1e4, pressure: np.ndarray | None = None) -> int:
        """Raise the penalty ``factor``-fold at the points penetrating by more than
        ``tol_mm`` (at most ``limit`` times the initial penalty); returns their number.
        With ``pressure`` (MPa, per point), also at the points it holds open by more than
        ``tol_mm``: the multiplier update releases such a point by ``eps g`` at a time,
        and a stiffer penalty lowers its pressure ``ramp(lam - eps g)`` at once.

        For the multiplier loop when Uzawa updates stall: measured at a pin corner, two
        neighbouring points traded the largest penetration (2.6e-3 / 2.3e-3 mm, rising
        to 4.2e-3 mm over 12 updates) because each one's pressure pushed the other in.
        A stiffer penalty there damps the exchange; the augmented Lagrangian converges
        to the same contact state for any penalty, so the reading is unchanged.
        """
        hit = -gap > tol_mm
        if pressure is not None:
            hit |= (pressure > 0) & (gap > tol_mm)
        cap = self._eps0 * limit
        self.eps = np.where(hit, np.minimum(self.eps * factor, cap), self.eps)
        return int(hit.sum())

    def reset_penalty(self) -> None:
        """Undo :meth:`stiffen`: the initial penalty everywhere (a new solve starts from
        it, so its iterations do not depend on the solves before)."""
        self.eps = self._eps0.copy()

    def uzawa_update(self, gap: np.ndarray, pen: float, pen_prev: float, tol_mm: float
                     ) -> None:
        """One multiplier update of an augmented-Lagrangian loop; where the largest
        penetration ``pen`` (mm) is above ``tol_mm`` and has not halved since the last
        update's ``pen_prev`` (mm), the penalty is then raised there (:meth:`stiffen`)."""
        self.update_multipliers(gap)
        if pen > tol_mm and pen > 0.5 * pen_prev:
            self.stiffen(gap, tol_mm)

    def end_test_update(self, state: ContactState, history: list[float], pen_prev: float,
                        tol_mm: float) -> None:
        """The multiplier update of a loop whose end test is ``state.max_violation_mm`` (no
        point penetrating or held open by more than ``tol_mm``, mm; ``history``: that
        measure after each update so far, the latest last): :meth:`uzawa_update`, and
        where no point penetrates beyond ``tol_mm`` but the loop has :func:`stalled`, the
        penalty raised at the points held open (:meth:`stiffen` with the state's
        pressures).

        An update releases a point held open at gap ``g`` by ``eps g`` of its pressure,
        and the gap closes as the pressure falls, so a point can take many updates.
        Measured on the README main job's Pareto design (d1.6-L1.4-sphere, coarse mesh,
        ``indent-axisym``): the local derivatives' polish left one point held open at
        1.1e-3 mm, released by 12 % an update, 4.2e-4 mm after the 12th (tolerance 2e-4
        mm), so the derivatives fell back to the unpolished state in 2 of its 3
        scenarios; and the force-controlled reading of skin 200 % / adipose 50 % held
        one at 2.9e-3 mm (tolerance 2e-3 mm) through 12 updates, failed and was solved
        again from zero: 904 Newton iterations.
        """
        self.uzawa_update(state.gap, state.max_penetration_mm, pen_prev, tol_mm)
        if state.max_penetration_mm <= tol_mm and stalled(history):
            self.stiffen(state.gap, tol_mm, pressure=state.pressure)

    def update_multipliers(self, gap: np.ndarray) -> None:
        """Uzawa update ``lam <- ramp(lam - eps g)`` (the current pressure)."""
        self.lam = self._ramp(self.lam - self.eps * gap)[1]


def converged_pressure(model: Any, u: np.ndarray, descent: float) -> np.ndarray:
    """Contact pressure (MPa, per point of ``model.contact``) of the converged state ``u``
    (mm) at the device's or rim's ``descent`` (mm): ``ramp(lam - eps g)`` at the
    multipliers it converged with (``model.converged_lam``; the current ones before any
    equilibrium), as that state's own contact evaluation gave it."""
    return model.contact.pressure(  # type: ignore[no-any-return]
        u, model._gap_fn(descent), getattr(model, "converged_lam", None))


def stalled(history: list[float], window: int = 2) -> bool:
    """Whether a multiplier loop has stalled: its end-test measure (mm, one value per
    update, the latest last) has not halved over the last ``window`` updates.

    Two updates, not one: a loop converging at a rate of 0.5-0.7 an update (typical of
    Uzawa on a soft body) halves in two, while one that trades the load between
    neighbouring points (period 2) does not; see ``physics.suction``'s multiplier loop.
    """
    return len(history) > window and history[-1] > 0.5 * history[-1 - window]


def _block_map(N: sp.csr_matrix, dim: int, n_points: int
               ) -> tuple[sp.csr_matrix, np.ndarray, np.ndarray]:
    """The linear map from the point blocks ``vv`` (see ``RigidContact._assemble_blocks``)
    to the CSR data of ``N^T D N``, with that product's column indices and row pointer:
    ``(N^T D N)[k, l] = sum_p sum_ij N[i n + p, k] D_p[i, j] N[j n + p, l]``."""
    rows, cols, coef, src = [], [], [], []
    for i in range(dim):
        Ni = N[i * n_points:(i + 1) * n_points]
        for j in range(dim):
            Nj = N[j * n_points:(j + 1) * n_points]
            ci, cj = np.diff(Ni.indptr), np.diff(Nj.indptr)
            pairs = ci * cj
            point = np.repeat(np.arange(n_points), pairs)
            t = np.arange(int(pairs.sum())) - np.repeat(np.cumsum(pairs) - pairs, pairs)
            a = Ni.indptr[point] + t // cj[point]
            b = Nj.indptr[point] + t % cj[point]
            rows.append(Ni.indices[a])
            cols.append(Nj.indices[b])
            coef.append(Ni.data[a] * Nj.data[b])
            src.append((i * dim + j) * n_points + point)
    ndofs = N.shape[1]
    keys = np.concatenate(rows).astype(np.int64) * ndofs + np.concatenate(cols)
    uniq, slot = np.unique(keys, return_inverse=True)
    M = sp.csr_matrix((np.concatenate(coef), (slot, np.concatenate(src))),
                      shape=(uniq.size, dim * dim * n_points))
    indptr = np.concatenate(([0], np.cumsum(np.bincount(uniq // ndofs, minlength=ndofs))))
    return M, (uniq % ndofs).astype(np.int32), indptr.astype(np.int32)


@dataclass
class ContactState:
    """Contact quantities at one displacement.

    Attributes:
        energy: contact potential, N mm.
        residual: its gradient w.r.t. the displacement dofs, N.
        tangent: its Hessian (csr), N/mm, or None.
        gap: signed gap per point, mm.
        pressure: contact pressure per point (reference area), MPa.
        normal: gap gradient per point (away from the device).
        segment: closest device segment per point.
        force: force on the skin per point, (Nq, dim), N (normal and tangential).
        traction: tangential (friction) traction on the skin per point, (Nq, dim), MPa
            per reference area; None when frictionless.
    """

    energy: float
    residual: np.ndarray
    tangent: sp.csr_matrix | None
    gap: np.ndarray
    pressure: np.ndarray
    normal: np.ndarray
    segment: np.ndarray
    force: np.ndarray
    traction: np.ndarray | None = None

    @property
    def max_penetration_mm(self) -> float:
        """Largest penetration among the points in contact, mm (0 if none)."""
        pen = -self.gap[self.pressure > 0]
        return float(max(pen.max(), 0.0)) if pen.size else 0.0

    @property
    def max_violation_mm(self) -> float:
        """Largest ``|gap|`` among the points carrying pressure, mm (0 if none): the
        augmented-Lagrangian end test. A pressed point must be closed: neither
        penetrating nor held open by a pressure carried over from an earlier state.

        Without the open-gap half a warm start that keeps the reference reading's
        multipliers can push across an open gap (docs/validation.md, Pressed open gaps).
        """
        g = np.abs(self.gap[self.pressure > 0])
        return float(g.max()) if g.size else 0.0
