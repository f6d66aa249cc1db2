"""Tension-only skin fibres on the element-mean stretch: a mixed (P2 / P0) fibre law.

The fibres of :mod:`physics.materials` act as a strain limiter: ``E_f = 4.4 GPa`` on a
matrix of about 1 MPa holds every engaged fibre within the 0.1 % smoothing band of its
toe. Evaluated at each quadrature point, that limit is a near-constraint on the stretch
*field* of each element, and a P2 element cannot hold a quadratic stretch field at its toe
at every point without stiffening: the reading then depends on the quadrature rule and
converges slowly through the skin's thickness (``studies.convergence_suction``: at 3.325
kPa, 1 skin element read 2.462 / 2.411 / 2.365 mm with quadrature orders 2 / 4 / 6, and
the series over 1-4 elements converged at order 0.5 from above). This is the fibre
analogue of volumetric locking.

The cure is the analogue of the mixed P2 / P0 treatment of incompressibility: an
independent stretch ``lambda_e`` of each fibre family, constant on each element, tied to
the displacement in the L2 sense (Hu-Washizu with a constant stretch and a constant
multiplier per element). Condensed element by element, the multiplier fixes
``lambda_e`` to the element mean of the point stretches, so the fibre energy is::

    W_e = V_e sum_fib E_f R(lambda_bar_ef - 1 - eps0),
    lambda_bar_ef = (1 / V_e) sum_q w_q |F_q a_qf|

with ``R`` the C1-smoothed ramp integral of :mod:`physics.materials`, ``V_e = sum_q w_q``
the element's reference volume (``2 pi r`` included in axisymmetry) and ``a_qf`` the unit
reference direction of family ``f`` at point ``q`` (it may turn within an element, as the
circumferential fibres of the forearm do). Each element has one fibre constraint per
family instead of one per point. The limit is the same continuum law; what changes is how
a discrete element enforces the limiter. The derivatives, with
``g_ef = sum_q w_q dlambda_qf/du``::

    residual  r_e = sum_f E_f r(x_ef) g_ef
    tangent   K_e = sum_f [E_f r'(x_ef) / V_e g_ef g_ef^T
                           + E_f r(x_ef) sum_q w_q d2lambda_qf/du2]

The first tangent term couples every DOF of the element (it is a rank-one element
matrix, not a sum over points) but stays inside the element's block, so the global
sparsity pattern is unchanged. Only elements with a family past its toe (``x > 0``)
contribute, so the pass costs little: at 3.325 kPa on the suction model's default mesh
about 1 % of the skin's points are engaged.

Requirements: the fibres cover whole elements, with one ``E_f`` and one ``eps0`` per
element (the tissue layers are element sets).

Units: displacement mm, weights mm^3, moduli MPa; energy N mm, residual N, tangent N/mm.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from physics.materials import _ramp

Array = NDArray[np.float64]
IntArray = NDArray[np.intp]

FIBRE_STRETCHES: tuple[str, ...] = ("point", "element")
"""Where the fibre law reads its stretch: at each quadrature point (``materials.fibres``)
or on the element mean (this module)."""


def element_sets(name: str, values: Array, nel: int, nq: int) -> tuple[IntArray, Array]:
    """Elements where per-point ``values`` (nel * nq,) are non-zero, and their values.

    Raises:
        ValueError: a value is non-zero at some but not all points of an element, or not
            the same at all its points (names the field and the first such element).
    """
    v = values.reshape(nel, nq)
    on = v != 0.0
    partial = np.flatnonzero(on.any(axis=1) & ~on.all(axis=1))
    if partial.size:
        raise ValueError(f"`{name}` of the element-mean fibres must be set on whole "
                         f"elements, but element {partial[0]} has it at some points only")
    elements = np.flatnonzero(on.all(axis=1))
    ve = v[elements]
    uneven = np.flatnonzero(np.ptp(ve, axis=1) > 1e-12 * np.abs(ve).max(axis=1))
    if uneven.size:
        raise ValueError(f"`{name}` of the element-mean fibres must be constant on each "
                         f"element, but element {elements[uneven[0]]} has values in "
                         f"[{ve[uneven[0]].min()}, {ve[uneven[0]].max()}]")
    return elements, np.ascontiguousarray(ve[:, 0])


class ElementMeanFibres:
    """The fibre term of a kernel on the element-mean stretch (module docstring).

    Args:
        elements: indices of the fibred elements, ``(m,)``.
        directions: unit reference fibre directions (-), ``(m, nq, nfib, 3)``.
        eps0: toe-limit strain (-) per element, ``(m,)``.
        E_f: fibril network modulus (MPa) per element, ``(m,)``, > 0.
        weights: reference volume of each point (mm^3), ``(m, nq)``.
        smoothing: width of the ramp's smoothing band (-, a strain).
        components: flat 3x3 components ``3 i + J`` of ``F`` the kernel's derivative
            operator covers (all nine in 3D; the five non-zero ones in axisymmetry).
    """

    def __init__(self, elements: IntArray, directions: Array, eps0: Array, E_f: Array,
                 weights: Array, smoothing: float, components: IntArray) -> None:
        self.elements = np.asarray(elements, dtype=np.intp)
        self.directions = np.ascontiguousarray(directions, dtype=float)
        self.eps0 = np.asarray(eps0, dtype=float)
        self.E_f = np.asarray(E_f, dtype=float)
        self.weights = np.ascontiguousarray(weights, dtype=float)
        self.volume = self.weights.sum(axis=1)
        self.smoothing = float(smoothing)
        self.components = np.asarray(components, dtype=np.intp)

    def mean_strain(self, F: Array) -> tuple[Array, Array, Array]:
        """Strain past the toe of the mean stretch ``x`` (m, nfib), point stretches
        ``lambda`` (m, nq, nfib) and current unit directions ``n`` (m, nq, nfib, 3), from
        the deformation gradients ``F`` (-) of the fibred elements, ``(m, nq, 3, 3)``."""
        Fa = np.einsum("eqij,eqfj->eqfi", F, self.directions)
        lam = np.sqrt(np.einsum("eqfi,eqfi->eqf", Fa, Fa))
        with np.errstate(divide="ignore", invalid="ignore"):
            n = np.where(lam[..., None] > 0.0, Fa / lam[..., None], 0.0)
        mean = np.einsum("eq,eqf->ef", self.weights, lam) / self.volume[:, None]
        return mean - 1.0 - self.eps0[:, None], lam, n

    def energy(self, F: Array) -> float:
        """Fibre energy (N mm) at the deformation gradients ``F`` of the fibred elements."""
        x, _, _ = self.mean_strain(F)
        R, _, _ = _ramp(x, self.smoothing)
        return float(np.sum(self.E_f[:, None] * self.volume[:, None] * R))

    def engaged(self, F: Array) -> IntArray:
        """Positions (into ``elements``) of the elements with a family past its toe."""
        x, _, _ = self.mean_strain(F)
        return np.flatnonzero(np.any(x > 0.0, axis=1))

    def point_stress(self, F: Array) -> Array:
        """First Piola-Kirchhoff fibre stress (MPa) at each point, ``(m, nq, 3, 3)``: the
        mean strain's fibre force along each point's current direction."""
        x, _, n = self.mean_strain(F)
        _, r, _ = _ramp(x, self.smoothing)
        s = self.E_f[:, None] * r  # (m, f)
        return np.einsum("ef,eqfi,eqfJ->eqiJ", s, n, self.directions)

    def local(self, F: Array, B: Array, sel: IntArray,
              tangent: bool) -> tuple[float, Array, Array | None]:
        """Energy (N mm), element vectors (N) and element matrices (N/mm) of the elements
        ``sel`` (positions into ``elements``).

        Args:
            F: their deformation gradients (-), ``(k, nq, 3, 3)``.
            B: their derivative operator ``dF_c / du_l`` (1/mm), ``(k, nq, nd, ncomp)``
                over ``components``.
            sel: positions into ``elements``, ``(k,)``.
            tangent: also return the element matrices ``(k, nd, nd)``.
        """
        a = self.directions[sel]
        w = self.weights[sel]
        V = self.volume[sel]
        Ef = self.E_f[sel][:, None]
        Fa = np.einsum("eqij,eqfj->eqfi", F, a)
        lam = np.sqrt(np.einsum("eqfi,eqfi->eqf", Fa, Fa))
        with np.errstate(divide="ignore", invalid="ignore"):
            n = np.where(lam[..., None] > 0.0, Fa / lam[..., None], 0.0)
        x = np.einsum("eq,eqf->ef", w, lam) / V[:, None] - 1.0 - self.eps0[sel][:, None]
        R, r, dr = _ramp(x, self.smoothing)
        energy = float(np.sum(Ef * V[:, None] * R))
        na = (n[..., :, None] * a[..., None, :]).reshape(n.shape[:-1] + (9,))
        na = na[..., self.components]  # dlambda/dF_c, (k, q, f, c)
        # sum_q w dlambda/du, (k, f, nd)
        g = np.einsum("eqlc,eqfc->efl", B * w[..., None, None], na, optimize=True)
        vec = np.einsum("ef,efl->el", Ef * r, g)
        if not tangent:
            return energy, vec, None
        K = np.einsum("ef,efl,efm->elm", Ef * dr / V[:, None], g, g)
        # d2 lambda / dF_iJ dF_kL = (delta_ik - n_i n_k) a_J a_L / lambda, weighted by the
        # mean strain's fibre force E_f r(x) and the point weight.
        with np.errstate(divide="ignore", invalid="ignore"):
            c = np.where(lam > 0.0, (Ef * r)[:, None, :] * w[..., None] / lam, 0.0)
        proj = np.eye(3) - n[..., :, None] * n[..., None, :]  # (k, q, f, i, k)
        M = np.einsum("eqf,eqfik,eqfJ,eqfL->eqiJkL", c, proj, a, a).reshape(
            F.shape[:2] + (9, 9))
        M = M[..., self.components[:, None], self.components[None, :]]
        K += np.sum(B @ M @ np.swapaxes(B, -1, -2), axis=1)
        return energy, vec, K
