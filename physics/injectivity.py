"""Global injectivity of an axisymmetric deformation: the free surface must not fold.

A positive Jacobian at every quadrature point (``HyperelasticKernel.min_jacobian``) only
says the deformation is locally one-to-one. A state can pass that test and still be
impossible: the skin surface folded over itself, two pieces of skin in the same place.
The model has no self-contact, so nothing stops Newton from converging to such a state.
It is a true equilibrium of the equations, but not of the tissue.

Measured (``tests/test_injectivity.py``, session 13): a 1.55 mm flat pin with a 0.2 mm
corner, ``indent-axisym``, default mesh, E_skin at 50 %. The warm start from the reference
reading converged to a fold: surface points from R = 0.46 and 0.78 mm met at the pin's
side wall. That reading was 0.1646 N, against 0.1871 N from zero (-12.0 %).

On a mesh whose elements all keep ``J > 0``, two pieces of the domain can overlap only
where the boundary crosses itself. The axis (``u_r = 0``) and the bottom (``u_z = 0``)
are held, and the outer edge, 150 mm from the device, barely moves. That leaves the free
surface as the boundary that can fold. The deformation is globally one-to-one when the
surface curve (P2 nodes in order of reference radius, deformed) is simple and stays at
``r >= 0``. The test is of the chain through the nodes: a crossing made only by the
quadratic bulge of an edge between its nodes is not seen. That would need a fold shorter
than one element, far below the folds measured, which spanned several nodes.
"""

from __future__ import annotations

import numpy as np
from skfem import CellBasis

from physics.newton import NewtonFailure

__all__ = ["FoldedState", "SurfaceCurve", "polyline_crosses_itself"]


class FoldedState(NewtonFailure):
    """Newton converged, but to a state whose skin surface folds over itself."""


def _orient(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Twice the signed area of the triangles (a, b, c), rows of (..., 2) arrays."""
    return ((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
            - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))


def polyline_crosses_itself(points: np.ndarray) -> bool:
    """True if the open polyline through ``points`` ((N, 2), (r, z) in mm) has two
    non-adjacent segments that cross properly (touching is not crossing).

    Fast path: a curve with ``r`` strictly increasing is a graph ``z(r)`` and cannot
    cross itself. Otherwise only segments that overlap, in ``r``, the span of the
    backward-running segments are tested. If the curve reaches some ``r*`` twice, it
    must run backwards over ``r*`` somewhere in between, so every crossing lies in that
    span.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points has shape {p.shape}; allowed: (N, 2)")
    dr = np.diff(p[:, 0])
    if np.all(dr > 0.0):
        return False
    back = dr <= 0.0
    seg_lo = np.minimum(p[:-1, 0], p[1:, 0])
    seg_hi = np.maximum(p[:-1, 0], p[1:, 0])
    lo, hi = float(seg_lo[back].min()), float(seg_hi[back].max())
    cand = np.flatnonzero((seg_hi >= lo) & (seg_lo <= hi))
    if cand.size < 2:
        return False
    i, j = np.triu_indices(cand.size, 1)
    i, j = cand[i], cand[j]
    keep = j > i + 1  # adjacent segments share an end point
    i, j = i[keep], j[keep]
    a, b, c, d = p[i], p[i + 1], p[j], p[j + 1]
    crosses = ((_orient(a, b, c) * _orient(a, b, d) < 0.0)
               & (_orient(c, d, a) * _orient(c, d, b) < 0.0))
    return bool(np.any(crosses))


class SurfaceCurve:
    """The free surface of an axisymmetric mesh as an ordered chain of P2 nodes.

    Args:
        basis: the displacement basis (vector P2, components ``u^1`` radial, ``u^2``
            axial).
        facets: the surface facets.
    """

    def __init__(self, basis: CellBasis, facets: np.ndarray) -> None:
        dofs = basis.get_dofs(facets)
        ur, uz = dofs.all("u^1"), dofs.all("u^2")
        X = basis.doflocs
        order = np.lexsort((X[1, ur], X[0, ur]))
        self._ur, self._uz = ur[order], uz[order]
        if not np.array_equal(X[:, self._ur], X[:, self._uz]):
            raise ValueError("the radial and axial surface dofs must pair node by node")
        self._R, self._Z = X[0, self._ur], X[1, self._uz]
        if np.any(np.diff(self._R) <= 0.0):
            raise ValueError("the surface must be a graph z(R) in the reference state")

    @property
    def n_nodes(self) -> int:
        return int(self._ur.size)

    def points(self, u: np.ndarray) -> np.ndarray:
        """Deformed node positions (N, 2), mm, in order along the surface."""
        return np.stack([self._R + u[self._ur], self._Z + u[self._uz]], axis=1)

    def folded(self, u: np.ndarray) -> bool:
        """True if displacement ``u`` (mm) crosses the surface over itself or moves a
        surface point to ``r < 0`` (through the axis)."""
        p = self.points(u)
        if not np.all(np.isfinite(p)):
            return True
        if np.any(p[:, 0] < 0.0):
            return True
        return polyline_crosses_itself(p)
