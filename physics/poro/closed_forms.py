"""Reference solutions the porohyperelastic formulation is verified against.

Small strain, incompressible constituents (Biot coefficient 1, Skempton B = 1, undrained
Poisson's ratio 1/2), consolidation coefficient ``c = k M`` with ``M`` the constrained
modulus (:func:`laws.consolidation_coefficient`):

* Terzaghi's one-dimensional consolidation (Terzaghi 1923; Verruijt, *Theory and
  Problems of Poroelasticity*, 2015, ch. 2): a column of height ``H`` drained at its
  loaded top, impermeable at its base, under a step load ``s0``; also the
  confined-compression creep of a biphasic sample (Mow et al. 1980), the same problem.
* Mandel's problem (Mandel 1953; Cheng and Detournay 1988; Abousleiman et al. 1996): a
  plane-strain slab ``|x| <= a`` squeezed by rigid frictionless impermeable plates under a
  force ``2 F`` (N per mm of thickness), drained at ``x = +-a``; its centre pressure first
  rises above the undrained value (Mandel-Cryer effect).

Finite strain: :func:`confined_column`, the one-dimensional confined compression of a
porohyperelastic column (any permeability law) by the method of lines on a fine grid:
an independent solution of the same balance laws, not a series.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

Array = NDArray[np.float64]

_DECAY = 40.0
"""Series terms are kept while ``exp(-lambda_n^2 T) > exp(-_DECAY)``."""


def _terms(T: Array, spacing: float, cap: int) -> int:
    """Terms of a series ``exp(-a_n^2 T)`` with ``a_n ~ n spacing`` to resolve the smallest
    positive ``T`` (at ``T = 0`` the callers return the undrained value)."""
    positive = np.asarray(T)[np.asarray(T) > 0.0]
    Tmin = float(positive.min()) if positive.size else 1.0
    return int(min(cap, max(50, np.sqrt(_DECAY / Tmin) / spacing + 2)))


def terzaghi_pressure(depth_mm: ArrayLike, t_s: ArrayLike, height_mm: float,
                      c_mm2_per_s: float, load_MPa: float, max_terms: int = 20000) -> Array:
    """Pore pressure (MPa) at ``depth_mm`` below the drained top (mm) and times ``t_s``
    (s, > 0), broadcast together: ``p = s0 sum 2 / M sin(M z / H) exp(-M^2 c t / H^2)``,
    ``M = (2 m + 1) pi / 2``."""
    z, t = np.broadcast_arrays(np.asarray(depth_mm, float), np.asarray(t_s, float))
    T = c_mm2_per_s * t / height_mm**2
    n = _terms(T, np.pi, max_terms)
    M = (2 * np.arange(n) + 1) * np.pi / 2
    terms = (2.0 / M) * np.sin(np.multiply.outer(z / height_mm, M)) * np.exp(
        -np.multiply.outer(T, M**2))
    return np.asarray(load_MPa * terms.sum(axis=-1))


def terzaghi_settlement(t_s: ArrayLike, height_mm: float, c_mm2_per_s: float,
                        load_MPa: float, modulus_MPa: float, ramp_s: float = 0.0,
                        max_terms: int = 20000) -> Array:
    """Settlement (mm, positive down) of the column at times ``t_s`` (s, >= 0) under a step
    load: ``s0 H / M_c (1 - sum 2 / M^2 exp(-M^2 c t / H^2))``, ``M_c`` (``modulus_MPa``)
    the constrained modulus, 0 at ``t = 0`` (undrained). With ``ramp_s`` > 0 the load
    rises linearly to ``s0`` over ``ramp_s`` (s) and stays (Duhamel's superposition of
    the step response: ``(1 / t_r) int_0^min(t, t_r) S(t - tau) dtau``)."""
    t = np.asarray(t_s, float)
    T = c_mm2_per_s * t / height_mm**2
    n = _terms(T, np.pi, max_terms)
    M = (2 * np.arange(n) + 1) * np.pi / 2
    s_inf = load_MPa * height_mm / modulus_MPa
    if ramp_s <= 0.0:
        U = 1.0 - (2.0 / M**2 * np.exp(-np.multiply.outer(T, M**2))).sum(axis=-1)
        U = np.where(T > 0.0, U, 0.0)  # the sum of 2 / M^2 is 1: no settlement at t = 0
        return np.asarray(s_inf * U)
    rate = M**2 * c_mm2_per_s / height_mm**2  # 1/s
    held = np.minimum(t, ramp_s)
    decay = (np.exp(-np.multiply.outer(t - held, rate)) - np.exp(-np.multiply.outer(t, rate)))
    integral = held - (2.0 / M**2 * decay / rate).sum(axis=-1)
    return np.asarray(s_inf * integral / ramp_s)


def mandel_roots(nu: float, count: int, nu_u: float = 0.5) -> Array:
    """The first ``count`` positive roots of ``tan(a) = (1 - nu) / (nu_u - nu) a``."""
    C = (1.0 - nu) / (nu_u - nu)
    out = np.empty(count)
    for i in range(count):
        # One root in (i pi, i pi + pi / 2), where tan runs from 0 to infinity.
        lo = i * np.pi + (1e-9 if i == 0 else 0.0)
        out[i] = so.brentq(lambda a: np.sin(a) - C * a * np.cos(a), lo, lo + np.pi / 2 - 1e-9,
                           xtol=1e-15, rtol=1e-15)
    return out


def _mandel_terms(t_s: ArrayLike, a_mm: float, c: float, nu: float, cap: int
                  ) -> tuple[Array, Array, Array]:
    t = np.asarray(t_s, float)
    T = c * t / a_mm**2
    alpha = mandel_roots(nu, _terms(T, np.pi, cap))
    decay = np.exp(-np.multiply.outer(T, alpha**2))
    return t, alpha, decay


def mandel_pressure(x_mm: ArrayLike, t_s: float, a_mm: float, force_N_per_mm: float,
                    nu: float, c_mm2_per_s: float, max_terms: int = 4000) -> Array:
    """Pore pressure (MPa) of Mandel's problem at ``x_mm`` (|x| <= a) and time ``t_s`` (s,
    > 0), for the force ``F`` (N/mm, compressive positive) on the half-width ``a``:
    ``p = 2 F B (1 + nu_u) / (3 a) sum sin a_n / (a_n - sin a_n cos a_n)
    (cos(a_n x / a) - cos a_n) exp(-a_n^2 c t / a^2)`` with ``B = 1``, ``nu_u = 1/2``."""
    _, al, decay = _mandel_terms(t_s, a_mm, c_mm2_per_s, nu, max_terms)
    x = np.asarray(x_mm, float)
    coef = np.sin(al) / (al - np.sin(al) * np.cos(al)) * decay
    shape = np.cos(np.multiply.outer(x / a_mm, al)) - np.cos(al)
    return np.asarray(force_N_per_mm / a_mm * (shape * coef).sum(axis=-1))


def mandel_plate_displacement(t_s: ArrayLike, a_mm: float, b_mm: float,
                              force_N_per_mm: float, nu: float, G_MPa: float,
                              c_mm2_per_s: float, max_terms: int = 4000) -> Array:
    """Vertical displacement (mm, negative: down) of the plate at ``y = b`` at times
    ``t_s`` (s, >= 0): ``u_y / b = -F (1 - nu) / (2 G a) + F (1 - nu_u) / (G a) sum
    sin a_n cos a_n / (a_n - sin a_n cos a_n) exp(-a_n^2 c t / a^2)``."""
    _, al, decay = _mandel_terms(t_s, a_mm, c_mm2_per_s, nu, max_terms)
    F, nu_u = force_N_per_mm, 0.5
    s = (np.sin(al) * np.cos(al) / (al - np.sin(al) * np.cos(al)) * decay).sum(axis=-1)
    # At t = 0 the series sums to (nu_u - nu) / (2 (1 - nu_u)) only slowly: the undrained value.
    s = np.where(np.asarray(t_s) > 0.0, s, (nu_u - nu) / (2.0 * (1.0 - nu_u)))
    return np.asarray(b_mm * (-F * (1 - nu) / (2 * G_MPa * a_mm)
                              + F * (1 - nu_u) / (G_MPa * a_mm) * s))


def confined_column(times_s: ArrayLike, height_mm: float, load_MPa: float,
                    stress: Callable[[Array], tuple[Array, Array]],
                    permeability: Callable[[Array], Array], cells: int = 200,
                    top_cell_ratio: float = 0.02, rtol: float = 1e-9
                    ) -> tuple[Array, Array, Array]:
    """Finite-strain confined compression of a column drained and loaded at its top
    (dead nominal stress ``load_MPa`` > 0 compressive), impermeable at its base, from the
    undrained state ``lambda = 1``.

    One dimension along the axis, reference coordinate ``Z`` (0 at the base): stretch
    ``lambda = J``, pore pressure ``p = P(lambda) + s0`` (equilibrium of the total nominal
    stress ``P - p = -s0``), mass balance ``d lambda/dt = d/dZ (k(lambda) / lambda
    dp/dZ)``, ``p = 0`` at the top. Cell-centred finite volumes on ``cells`` cells that
    shrink geometrically towards the top (its early boundary layer), BDF in time to
    ``rtol``; 200 cells are within 2.4e-5 of 1600 in the settlement (docs/validation.md,
    Porohyperelastic core).

    Args:
        times_s: output times (s, increasing, >= 0).
        height_mm: reference height, mm.
        load_MPa: applied nominal compressive stress, MPa.
        stress: ``lambda -> (P, dP/dlambda)``, the effective nominal stress along the axis
            of a laterally confined stretch (MPa).
        permeability: ``lambda -> k`` (mm^4/(N s)).
        cells: finite-volume cells.
        top_cell_ratio: size of the top cell over the bottom one, (0, 1].
        rtol: relative tolerance of the time integration.

    Returns:
        ``(settlement_mm (nt,), Z_mm (cells,), p_MPa (nt, cells))``, the settlement
        positive down and the pressure at the cell centres.
    """
    t = np.asarray(times_s, float)
    H, s0 = float(height_mm), float(load_MPa)
    sizes = top_cell_ratio ** (np.arange(cells) / max(cells - 1, 1))
    h = sizes / sizes.sum() * H
    faces = np.concatenate([[0.0], np.cumsum(h)])
    faces[-1] = H
    Z = 0.5 * (faces[1:] + faces[:-1])
    # Distances between neighbouring centres, and from the last centre to the top.
    gaps = np.concatenate([np.diff(Z), [H - Z[-1]]])
    top = so.brentq(lambda lam: float(stress(np.array([lam]))[0][0]) + s0, 0.05, 1.0)

    def rhs(_: float, lam: Array) -> Array:
        P, _dP = stress(lam)
        p = P + s0
        lam_face = np.concatenate([0.5 * (lam[1:] + lam[:-1]), [top]])
        k_face = permeability(lam_face) / lam_face
        p_ext = np.concatenate([p, [0.0]])
        q = k_face * (p_ext[1:] - p_ext[:-1]) / gaps  # (k / lambda) dp/dZ at the upper faces
        div = q - np.concatenate([[0.0], q[:-1]])
        return np.asarray(div / h)

    band = sp.diags([np.ones(cells - 1), np.ones(cells), np.ones(cells - 1)], [-1, 0, 1])
    sol = solve_ivp(rhs, (0.0, float(t[-1])), np.ones(cells), method="BDF", t_eval=t,
                    rtol=rtol, atol=rtol * 1e-3, jac_sparsity=band)
    if not sol.success:
        raise RuntimeError(f"the column reference did not integrate: {sol.message}")
    lam = sol.y.T
    settlement = -((lam - 1.0) * h).sum(axis=1)
    p = stress(lam.ravel())[0].reshape(lam.shape) + s0
    return settlement, Z, p
