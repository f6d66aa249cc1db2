"""Rigid bodies of a 3D deck as meshed surfaces, and the tissue faces that touch them.

CalculiX has no analytic rigid surface, so a rigid device (a suction rim, a revolved
indenter) is written as a thin layer of solid elements on its surface: a grid of points on
the exact surface (``surface``, (ni, nj, 3)) and the same grid moved into the body
(``inner``), joined into ``C3D8`` bricks (``C3D6`` wedges where a row of the grid collapses
onto one point, the axis of a body of revolution), each brick's face ``S1`` on the surface
with its outward normal towards the tissue. Every node of the layer is prescribed, so the
layer is rigid whatever its material, and each part's force is its node set's reaction
total. The surface is faceted: its grid's chords stay within a sagitta the caller picks.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

MARGIN_STEPS = 3
"""Grid steps of a rigid surface beyond each symmetry plane (tissue on the plane may slide
past it)."""



@dataclass(frozen=True, eq=False)
class RigidLayer:
    """A rigid layer's nodes (0-based) and elements.

    Attributes:
        x: node coordinates (n, 3), mm.
        bricks: ``C3D8`` connectivity (nb, 8), node indices into ``x``; face ``S1`` on the
            surface.
        wedges: ``C3D6`` connectivity (nw, 6); face ``S1`` on the surface.
    """

    x: FloatArray
    bricks: NDArray[np.int64]
    wedges: NDArray[np.int64]


def sagitta_step(radius_mm: float, sagitta_mm: float) -> float:
    """The longest chord (mm) of a circle of ``radius_mm`` whose sagitta is ``sagitta_mm``."""
    return 2.0 * math.sqrt(max(2.0 * radius_mm * sagitta_mm - sagitta_mm ** 2, 0.0))


def arc_pieces(radius_mm: float, angle_rad: float, sagitta_mm: float) -> int:
    """Chords of an arc of ``radius_mm`` over ``angle_rad`` within ``sagitta_mm``."""
    if sagitta_mm >= radius_mm:
        return 1
    return max(1, math.ceil(abs(angle_rad) / (2.0 * math.acos(1.0 - sagitta_mm / radius_mm))))


def modelled_range(boundaries: Any) -> tuple[float, float, bool]:
    """The plan angles (rad, from ``+x`` towards ``+y``) of the modelled part of a 3D
    model with the boundaries ``boundaries`` (``x >= 0`` with a plane ``x = 0``, ``y >= 0``
    with a plane ``y = 0``), and whether that is the whole turn."""
    from tissuebench.meshing.tagged import SYM_X, SYM_Y

    if SYM_X in boundaries and SYM_Y in boundaries:
        return 0.0, math.pi / 2, False
    if SYM_Y in boundaries:
        return 0.0, math.pi, False
    if SYM_X in boundaries:
        return -math.pi / 2, math.pi / 2, False
    return 0.0, 2 * math.pi, True


def spaced(lo: float, hi: float, periodic: bool, step: float) -> FloatArray:
    """Equal steps of at most ``step`` over ``[lo, hi]``, with :data:`MARGIN_STEPS`
    beyond either end (``periodic``: over ``[lo, hi)``, the end being the start)."""
    n = max(4, math.ceil((hi - lo) / step))
    k = np.arange(n) if periodic else np.arange(-MARGIN_STEPS, n + MARGIN_STEPS + 1)
    return np.asarray(lo + k * (hi - lo) / n, dtype=float)


def layer(surface: FloatArray, inner: FloatArray, periodic: bool = False) -> RigidLayer:
    """The rigid layer between ``surface`` and ``inner`` (both (ni, nj, 3), mm).

    ``periodic``: the grid closes along ``i`` (a full revolution; the last column joins the
    first). A column ``j = 0`` whose points all coincide (a pole) gives wedges there.
    """
    ni, nj = surface.shape[:2]
    pole = bool(np.allclose(surface[:, 0], surface[0, 0], atol=1e-12, rtol=0.0))
    ids = np.arange(ni * nj).reshape(ni, nj)
    if pole:
        ids[:, 0] = 0
        ids[:, 1:] = 1 + np.arange(ni * (nj - 1)).reshape(ni, nj - 1)
    n_side = int(ids.max()) + 1
    x = np.zeros((2 * n_side, 3))
    x[ids.ravel()] = surface.reshape(-1, 3)
    x[n_side + ids.ravel()] = inner.reshape(-1, 3)
    i0 = np.arange(ni if periodic else ni - 1)
    i1 = (i0 + 1) % ni
    bricks, wedges = [], []
    for j in range(nj - 1):
        a, b, c, d = ids[i0, j], ids[i1, j], ids[i1, j + 1], ids[i0, j + 1]
        if pole and j == 0:
            cells = np.column_stack([a, b, c, d])[:, [0, 2, 3]]  # the pole, then the ring
            cells = np.hstack([cells, cells + n_side])
            wedges.append(_oriented(x, cells, 3))
        else:
            cells = np.column_stack([a, b, c, d])
            bricks.append(_oriented(x, np.hstack([cells, cells + n_side]), 4))
    out = RigidLayer(x, np.vstack(bricks) if bricks else np.zeros((0, 8), np.int64),
                     np.vstack(wedges) if wedges else np.zeros((0, 6), np.int64))
    if min(_corner_volumes(x, out.bricks, 4).min(initial=np.inf),
           _corner_volumes(x, out.wedges, 3).min(initial=np.inf)) <= 0.0:
        raise ValueError("rigid layer: an element is flat or inverted (the grid folds, or "
                         "the layer is thicker than the surface's curvature allows)")
    return out


def _corner_volumes(x: FloatArray, cells: NDArray[np.int64], k: int) -> FloatArray:
    """The Jacobian of every element's corner of a layer of bricks (``k`` = 4) or wedges
    (3): the triple product of its edges along the ring, the other ring and the
    layer, each corner (n, 2 k); positive in a well-shaped element."""
    p = x[cells]
    out = []
    for ring in (0, 1):
        for c in range(k):
            here, ahead, behind = ring * k + c, ring * k + (c + 1) % k, ring * k + (c - 1) % k
            across = (1 - ring) * k + c
            v = np.einsum("ij,ij->i", np.cross(p[:, ahead] - p[:, here], p[:, behind] - p[:, here]),
                          p[:, across] - p[:, here])
            out.append(v if ring == 0 else -v)
    return np.column_stack(out) if out and len(cells) else np.zeros((0, 2 * k))


def _oriented(x: FloatArray, cells: NDArray[np.int64], k: int) -> NDArray[np.int64]:
    """``cells`` (surface ring of ``k`` nodes, then the inner ring) reordered where needed
    so that each has a positive volume: then face ``S1`` faces away from the inner ring."""
    p = x[cells]
    v = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, k - 1] - p[:, 0]),
                  p[:, k] - p[:, 0])
    flipped = np.concatenate([[0], np.arange(k - 1, 0, -1)])
    order = np.concatenate([flipped, k + flipped])
    out = cells.copy()
    out[v < 0] = cells[v < 0][:, order]
    return out.astype(np.int64)


def rigid_material(w: Any, elset: str) -> None:
    """The rigid layers' material and section on ``elset`` (any material will do: every
    node is prescribed)."""
    w.card("*MATERIAL, NAME=RIGID", ["*ELASTIC", "1000000.0, 0.3"])
    w.card(f"*SOLID SECTION, ELSET={elset}, MATERIAL=RIGID")


def write_layer(w: Any, part: RigidLayer, first_node: int, first_element: int,
                elset: str) -> tuple[list[int], list[str]]:
    """Write ``part`` with node ids from ``first_node`` and element ids from
    ``first_element`` to the deck writer ``w``; returns its node ids and its surface's
    ``element, S1`` lines."""
    w.nodes(part.x, first_node)
    faces: list[str] = []
    next_el = first_element
    for kind, cells in (("C3D8", part.bricks), ("C3D6", part.wedges)):
        if len(cells):
            ids = np.arange(len(cells)) + next_el
            w.elements(kind, elset, ids, cells + first_node)
            faces += [f"{e}, S1" for e in ids]
            next_el += len(cells)
    return list(range(first_node, first_node + len(part.x))), faces


_TET_FACE = {3: 1, 2: 2, 0: 3, 1: 4}
"""Abaqus face of a tetrahedron by the local vertex it leaves out: S1 (1, 2, 3), S2 (1, 4,
2), S3 (2, 4, 3), S4 (3, 4, 1)."""


def tet_faces(mesh: Any, facets: NDArray[np.int64]) -> list[str]:
    """``element, Sk`` lines of boundary facets of a scikit-fem ``MeshTet``."""
    out = []
    for f in np.sort(np.asarray(facets)):
        e = int(mesh.f2t[0, f])
        on = set(int(v) for v in mesh.facets[:, f])
        left = [k for k in range(4) if int(mesh.t[k, e]) not in on]
        out.append(f"{e + 1}, S{_TET_FACE[left[0]]}")
    return out


def min_facet_edge_mm(mesh: Any, facets: NDArray[np.int64]) -> float:
    """The shortest edge of the boundary ``facets`` of a 3D mesh, mm."""
    p = mesh.p[:, mesh.facets[:, facets]]  # (3, 3 vertices, nf)
    return float(min(np.linalg.norm(p[:, i] - p[:, (i + 1) % 3], axis=0).min()
                     for i in range(3)))
