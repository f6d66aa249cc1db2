"""The cylindrical forearm of the 3D models (docs/model.md, Tissues), as a tetrahedral mesh.

Coordinates as in :class:`designspace.forearm.ForearmGeometry`: the forearm axis is ``y``,
the device footprint is centred on top at ``(0, 0, skin_radius_mm)``, ``x`` runs across.
Symmetry: the mid-length plane ``y = 0`` always (``y >= 0`` kept, SYM_Y), and ``x = 0``
too (``x >= 0`` kept, SYM_X) when the bones mirror each other, or when asked for with
unequal bones (``symmetry="quarter"``: both bones at their mean radius,
:meth:`~designspace.forearm.ForearmGeometry.mirrored_bones`); a quarter model then holds
only the ulna (``x > 0``), the radius bone being its mirror image. ``symmetry="half-x"``
keeps ``x >= 0`` over the whole length (a device moving along the arm): the bones
mirrored as for ``"quarter"``.

How it is built. Skin and adipose are thin shells (1.6 and 3.1 mm on a 300 mm
segment): isotropic tetrahedra with two elements through the skin would cost ~20k
vertices. Instead gmsh meshes only the muscle (a cylinder with the bones as holes, cut
by the symmetry planes); its outer surface triangulation is then extruded radially
outwards in ``adipose_elements + skin_elements`` layers of prisms, each split into three
tetrahedra by the vertex-numbering rule (the diagonal of every quad runs from its
lower-numbered base vertex upwards), which keeps neighbouring prisms conformal. So the
layers conform by construction, every surface vertex lies exactly on its cylinder, and
there are exactly ``skin_elements`` elements through the skin everywhere.

Size field of the muscle (which sets the in-plane size of the shells): the minimum of
zone sizes, each growing by ``grading - 1`` mm per mm of distance from its zone, capped
by ``h_far_mm``:

- the footprint (semi-axes plus margin, in the ``(x, y)`` plane) at ``h_fine_mm``;
- optionally a finer ``core_zone`` disc at the top (an indenter pin inside its plate);
- the muscle surface at ``layer_aspect`` times the thinnest shell layer, but not below
  ``far_shell_min_mm`` (bounded flatness of the far-field prisms, at bounded cost when the
  skin is very thin);
- each bone surface at ``2 pi r / circle_elements``, and each gap narrower than that
  (between the bones, to the plane x = 0, to the muscle surface) at its width, but no
  size below ``min(h_fine_mm, thinnest shell layer)``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from tissuebench.designspace.errors import DesignError, check_choice, check_range
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.meshing.session import MeshingError, gmsh_model
from tissuebench.meshing.tagged import (
    ADIPOSE, BONE_RADIUS, BONE_ULNA, ENDS, MUSCLE, SKIN, SURFACE, SYM_X, SYM_Y, IntArray,
    TaggedMesh, add_group, add_min_size_field, assemble, mathex_float, read_gmsh,
)

Symmetry = Literal["auto", "quarter", "half", "half-x", "full"]
SYMMETRIES: tuple[str, ...] = ("auto", "quarter", "half", "half-x", "full")
_OUTER = "_muscle_outer"  # helper group: outer muscle surface, the base of the extrusion


@dataclass(frozen=True)
class ForearmMeshSizes:
    """Mesh sizes of the 3D forearm, mm.

    Attributes:
        h_fine_mm: element size under the footprint (in-plane in skin and adipose, and
            at the muscle surface), mm.
        h_far_mm: largest element size, mm.
        margin_mm: the refined zone extends this far beyond the footprint ellipse, mm
            (covers a suction rim and the bulge around the device).
        grading: size growth away from each refined zone, ``grading - 1`` mm per mm.
        skin_elements: elements through the skin (everywhere).
        adipose_elements: elements through the adipose layer; None: about ``h_fine_mm``
            thick each (rounded), at least ``skin_elements`` and at most 4.
        layer_aspect: in-plane size of the shells at most this many times their thinnest
            layer (caps the flatness of far-field elements).
        far_shell_min_mm: the far-field in-plane size of the shells never drops below
            this, mm (a very thin skin then gets flatter far-field elements rather than
            10^5 vertices).
        circle_elements: at least this many elements around each bone.
    """

    h_fine_mm: float = 1.5
    h_far_mm: float = 12.0
    margin_mm: float = 5.0
    grading: float = 1.4
    skin_elements: int = 2
    adipose_elements: int | None = None
    layer_aspect: float = 10.0
    far_shell_min_mm: float = 6.0
    circle_elements: int = 12

    def __post_init__(self) -> None:
        fine = check_range("h_fine_mm", self.h_fine_mm, 0.05, 20.0, "mm")
        check_range("h_far_mm", self.h_far_mm, fine, 200.0, "mm")
        check_range("margin_mm", self.margin_mm, 0.0, 100.0, "mm")
        check_range("grading", self.grading, 1.0, 3.0, low_open=True)
        check_range("layer_aspect", self.layer_aspect, 1.0, 50.0)
        check_range("far_shell_min_mm", self.far_shell_min_mm, 0.0, 200.0, "mm")
        for name, low, high in (("skin_elements", 1, 10), ("adipose_elements", 1, 20),
                                ("circle_elements", 6, 200)):
            value = getattr(self, name)
            if value is None and name == "adipose_elements":
                continue
            if isinstance(value, bool) or not isinstance(value, int):
                raise DesignError(name, value, f"an integer in [{low}, {high}]")
            check_range(name, value, low, high)

    def adipose_layers(self, adipose_thickness_mm: float) -> int:
        """Elements through an adipose layer of the given thickness (mm)."""
        if self.adipose_elements is not None:
            return self.adipose_elements
        auto = min(math.floor(adipose_thickness_mm / self.h_fine_mm + 0.5), 4)
        return max(self.skin_elements, auto)


DEFAULT_FOREARM_SIZES = ForearmMeshSizes()
"""~9k vertices (~200k P2 DOFs) for the nominal half model."""
BUDGET_FOREARM_SIZES = ForearmMeshSizes(h_fine_mm=3.0, h_far_mm=20.0, margin_mm=3.0,
                                        grading=1.5, layer_aspect=25.0,
                                        far_shell_min_mm=20.0, circle_elements=8)
"""~2.7k vertices (~60k P2 DOFs) for the nominal half model: coarse aperture, flat
far-field prisms (radius ratio down to ~0.08); for quick solves and tests."""
SUCTION_FOOTPRINT_MM = (21.75, 14.0)
"""Semi-axes (along y, across x) of the as-built suction aperture, mm."""

MAX_ESTIMATED_NODES = 400_000
"""Refuse size settings whose refined zone alone would need more vertices than this."""


def build_forearm_mesh(forearm: ForearmGeometry,
                       footprint_semi_axes_mm: tuple[float, float] = SUCTION_FOOTPRINT_MM,
                       sizes: ForearmMeshSizes = DEFAULT_FOREARM_SIZES,
                       symmetry: Symmetry = "auto",
                       core_zone: tuple[float, float] | None = None) -> TaggedMesh:
    """Mesh the forearm segment, refined under an elliptical device footprint.

    Args:
        forearm: the geometry (radii, bones, length; mm).
        footprint_semi_axes_mm: (a along the axis y, b across x) of the footprint
            centred at the top, mm.
        sizes: mesh sizes.
        symmetry: ``"auto"``: quarter model (``x, y >= 0``) if the bones are symmetric,
            else half (``y >= 0``); ``"quarter"``: quarter model always, unequal bones
            both at their mean radius (``ForearmGeometry.mirrored_bones``, recorded as
            ``info["bones_mirrored"]``); ``"half"``: half model always; ``"half-x"``:
            ``x >= 0`` over ``|y| <= L/2``, bones mirrored as for ``"quarter"``;
            ``"full"``: no symmetry (``|y| <= L/2``, both sides).
        core_zone: ``(radius_mm, h_mm)``: a second, finer zone, a disc of that plan
            radius centred at the top (through skin and adipose), meshed at ``h_mm`` and
            graded out like the footprint (an indenter pin inside a plate footprint).
            None (default): no such zone; the mesh is then exactly as without it.

    Returns:
        Linear tetrahedra with subdomains SKIN/ADIPOSE/MUSCLE and boundaries SURFACE,
        ENDS, the bone surfaces present (BONE_RADIUS at x < 0, BONE_ULNA at x > 0) and the
        symmetry planes used (SYM_Y, SYM_X). ``info["symmetry"]`` is ``"quarter"``,
        ``"half"``, ``"half-x"`` or ``"full"``; ``info["layers"]`` the elements through each shell.

    Raises:
        DesignError: on a bad footprint or symmetry, or a refined zone that would need more
            than :data:`MAX_ESTIMATED_NODES` vertices.
        MeshingError: if gmsh fails.
    """
    check_choice("symmetry", symmetry, SYMMETRIES)
    mirrored = symmetry in ("quarter", "half-x") and not forearm.bones_symmetric
    if symmetry in ("quarter", "half-x"):
        forearm = forearm.mirrored_bones()
    rs, ra, rm = forearm.skin_radius_mm, forearm.adipose_radius_mm, forearm.muscle_radius_mm
    a = check_range("footprint_semi_axes_mm[0]", footprint_semi_axes_mm[0], 0.0,
                    forearm.length_mm / 2, "mm", low_open=True)
    b = check_range("footprint_semi_axes_mm[1]", footprint_semi_axes_mm[1], 0.0, rs, "mm",
                    low_open=True)
    kind = symmetry if symmetry in ("full", "half-x") else (
        "quarter" if symmetry in ("auto", "quarter") and forearm.bones_symmetric else "half")
    sym_x, full_y = kind in ("quarter", "half-x"), kind in ("full", "half-x")
    ts, ta = forearm.skin_thickness_mm, forearm.adipose_thickness_mm
    n_skin, n_adipose = sizes.skin_elements, sizes.adipose_layers(ta)
    A, B = a + sizes.margin_mm, b + sizes.margin_mm
    share = {"full": 1.0, "half": 0.5, "half-x": 0.5, "quarter": 0.25}[kind]
    estimate = share * math.pi * A * B / (0.866 * sizes.h_fine_mm ** 2) * (1 + n_skin + n_adipose)
    h_min = sizes.h_fine_mm
    if core_zone is not None:
        rc = check_range("core_zone[0]", core_zone[0], 0.0, min(A, B), "mm", low_open=True)
        h_min = check_range("core_zone[1]", core_zone[1], 0.01, sizes.h_fine_mm, "mm")
        estimate += share * math.pi * rc * rc / (0.866 * h_min ** 2) * (1 + n_skin + n_adipose)
    if estimate > MAX_ESTIMATED_NODES:
        raise DesignError("h_fine_mm" if core_zone is None else "core_zone[1]", h_min,
                          "a coarser size",
                          f"the refined zone would need about {estimate:.3g} vertices")

    half_length = forearm.length_mm / 2
    y0 = -half_length if full_y else 0.0
    bones = [(BONE_RADIUS, -forearm.bone_half_spacing_mm, forearm.radius_bone_radius_mm),
             (BONE_ULNA, forearm.bone_half_spacing_mm, forearm.ulna_radius_mm)]
    if sym_x:
        bones = bones[1:]
    zb = -forearm.bone_depth_mm
    slope = sizes.grading - 1.0
    thinnest = min(ts / n_skin, ta / n_adipose)
    far_shell = max(sizes.layer_aspect * thinnest, sizes.far_shell_min_mm)
    terms = [
        _footprint(sizes.h_fine_mm, A, B, rs, ts + ta, slope),
        f"{mathex_float(far_shell)}+{mathex_float(slope)}"
        f"*max(0,{mathex_float(rm)}-{_R_AXIS})",
        *(_bone(2 * math.pi * rb / sizes.circle_elements, xb, zb, rb, slope)
          for _, xb, rb in bones),
        *(_bone(width, xg, zg, 0.0, slope) for xg, zg, width in _gap_lines(forearm, bones, kind)
          if width < 2 * math.pi * min(rb for _, _, rb in bones) / sizes.circle_elements),
    ]
    if core_zone is not None:
        terms.append(_footprint(h_min, core_zone[0], core_zone[0], rs, ts + ta, slope))
    radii = [rm + (ra - rm) * k / n_adipose for k in range(1, n_adipose)] + [ra] + \
            [ra + (rs - ra) * k / n_skin for k in range(1, n_skin)] + [rs]
    info: dict[str, Any] = {"sizes": dataclasses.asdict(sizes), "symmetry": kind,
                            "bones_mirrored": mirrored,
                            "footprint_semi_axes_mm": (a, b),
                            **({} if core_zone is None else {"core_zone": tuple(core_zone)}),
                            "layers": {SKIN: n_skin, ADIPOSE: n_adipose},
                            "far_shell_mm": far_shell,
                            "y_range_mm": (y0, half_length),
                            "x_min_mm": 0.0 if sym_x else -rs}
    # Only the background field sets sizes; Frontal-Delaunay surfaces, Delaunay volume
    # (Netgen optimisation tripled the time for no gain in the 1 % quality quantile).
    # The floor matters: letting a 0.25 mm bone gap set 0.25 mm sizes gave a sliver of
    # radius ratio 0.007; floored at the thinnest layer it gave 0.16.
    options: dict[str, float | str] = {
        "Mesh.MeshSizeExtendFromBoundary": 0, "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeFromCurvature": 0, "Mesh.Algorithm": 6, "Mesh.Algorithm3D": 1,
        "Mesh.MeshSizeMax": sizes.h_far_mm, "Mesh.MeshSizeMin": min(h_min, thinnest)}
    with gmsh_model("forearm", options) as model:
        occ = model.occ
        length = half_length - y0
        muscle = (3, occ.addCylinder(0.0, y0, 0.0, 0.0, length, 0.0, rm))
        holes = [(3, occ.addCylinder(xb, y0, zb, 0.0, length, 0.0, rb)) for _, xb, rb in bones]
        pieces, _ = occ.cut([muscle], holes)
        if sym_x:
            box = (3, occ.addBox(0.0, y0 - 1.0, -rm - 1.0, rm + 1.0, length + 2.0, 2 * rm + 2.0))
            pieces, _ = occ.intersect(pieces, [box])
        if len(pieces) != 1:
            raise MeshingError(f"the muscle came out of the boolean cuts in {len(pieces)} pieces")
        occ.synchronize()
        add_group(model, 3, [pieces[0][1]], MUSCLE)
        surfaces = _classify_surfaces(model, forearm, bones, kind, y0, half_length)
        for name, tags in surfaces.items():
            add_group(model, 2, tags, name)
        edges = _classify_edges(model, surfaces[_OUTER], kind, y0, half_length, rm)
        for name, tags in edges.items():
            add_group(model, 1, tags, "_edges_" + name)
        add_min_size_field(model, terms)
        model.mesh.generate(3)
        groups = {**{name: 2 for name in surfaces}, **{"_edges_" + n: 1 for n in edges}}
        arrays = read_gmsh(model, 3, (MUSCLE,), groups)
    p, cells, top, sides = _extrude(arrays.p, arrays.groups[_OUTER], radii, n_adipose,
                                    {n: arrays.groups["_edges_" + n] for n in edges})
    boundaries = {SURFACE: top}
    for name in surfaces:
        if name != _OUTER:
            boundaries[name] = np.concatenate([arrays.groups[name], *sides.get(name, [])])
    return assemble(p, {SKIN: cells[SKIN], ADIPOSE: cells[ADIPOSE],
                        MUSCLE: arrays.cells[MUSCLE]}, boundaries, info)


def _extrude(p: np.ndarray, base: IntArray, radii: list[float], n_adipose: int,
             edges: dict[str, IntArray]
             ) -> tuple[np.ndarray, dict[str, IntArray], IntArray, dict[str, list[IntArray]]]:
    """Radial prism layers on the muscle surface triangles ``base``, split into tets.

    Returns the extended vertex array, the adipose and skin tets, the outer (skin
    surface) triangles and, per edge group, the side triangles of the extruded edges.
    """
    nodes = np.unique(base)
    n0, nb = p.shape[1], nodes.size
    x, y, z = p[:, nodes]
    r = np.hypot(x, z)
    layers = [np.vstack([x * rk / r, y, z * rk / r]) for rk in radii]
    p_all = np.hstack([p, *layers])

    def level(local: IntArray, k: int) -> IntArray:
        return nodes[local] if k == 0 else n0 + (k - 1) * nb + local

    # Local (sorted) vertex numbers: sorting each triangle and edge by them fixes the
    # quad diagonals from the lower-numbered vertex, the same from both sides.
    tri = np.sort(np.searchsorted(nodes, base), axis=1)
    ia, ib, ic = tri.T
    tets = []
    for k in range(len(radii)):
        a0, b0, c0 = level(ia, k), level(ib, k), level(ic, k)
        a1, b1, c1 = level(ia, k + 1), level(ib, k + 1), level(ic, k + 1)
        tets.append(np.vstack([np.column_stack([a0, b0, c0, c1]),
                               np.column_stack([a0, b0, c1, b1]),
                               np.column_stack([a0, b1, c1, a1])]))
    cells = {ADIPOSE: np.vstack(tets[:n_adipose]), SKIN: np.vstack(tets[n_adipose:])}
    top_k = len(radii)
    top = np.column_stack([level(ia, top_k), level(ib, top_k), level(ic, top_k)])
    sides: dict[str, list[IntArray]] = {}
    for name, e in edges.items():
        local = np.searchsorted(nodes, e)
        if np.any(nodes[np.minimum(local, nb - 1)] != e):
            raise MeshingError(f"edges of {name!r} are not on the muscle surface")
        ip, iq = np.sort(local, axis=1).T
        sides[name] = [
            np.vstack([np.column_stack([level(ip, k), level(iq, k), level(iq, k + 1)]),
                       np.column_stack([level(ip, k), level(iq, k + 1), level(ip, k + 1)])])
            for k in range(top_k)]
    return p_all, cells, top, sides


def _classify_surfaces(model: Any, forearm: ForearmGeometry,
                       bones: list[tuple[str, float, float]], kind: str,
                       y0: float, y1: float) -> dict[str, list[int]]:
    """The muscle's boundary surfaces by kind and position."""
    tol = 1e-6 * forearm.skin_radius_mm
    sym_x, full_y = kind in ("quarter", "half-x"), kind in ("full", "half-x")
    groups: dict[str, list[int]] = {_OUTER: [], ENDS: []}
    if not full_y:
        groups[SYM_Y] = []
    if sym_x:
        groups[SYM_X] = []
    groups.update({name: [] for name, _, _ in bones})
    zb = -forearm.bone_depth_mm
    for _, tag in model.getEntities(2):
        x, y, z = _midpoint(model, 2, tag)
        surface_type = model.getType(2, tag)
        if surface_type == "Plane":
            if abs(y - y1) < tol or (full_y and abs(y - y0) < tol):
                groups[ENDS].append(tag)
            elif abs(y - y0) < tol:
                groups[SYM_Y].append(tag)
            elif sym_x and abs(x) < tol:
                groups[SYM_X].append(tag)
            else:
                raise MeshingError(f"unexpected plane surface {tag} at {(x, y, z)}")
        elif surface_type == "Cylinder":
            if abs(math.hypot(x, z) - forearm.muscle_radius_mm) < tol:
                groups[_OUTER].append(tag)
                continue
            for name, xb, rb in bones:
                if abs(math.hypot(x - xb, z - zb) - rb) < tol:
                    groups[name].append(tag)
                    break
            else:
                raise MeshingError(f"unexpected cylinder surface {tag} at {(x, y, z)}")
        else:
            raise MeshingError(f"unexpected surface type {surface_type!r} (surface {tag})")
    return groups


def _classify_edges(model: Any, outer: list[int], kind: str, y0: float, y1: float,
                    rm: float) -> dict[str, list[int]]:
    """Curves bounding the outer muscle surface, by the plane they lie in (seams skipped)."""
    tol = 1e-6 * rm
    sym_x, full_y = kind in ("quarter", "half-x"), kind in ("full", "half-x")
    groups: dict[str, list[int]] = {}
    boundary = model.getBoundary([(2, t) for t in outer], combined=False, oriented=False)
    for tag in sorted({abs(t) for _, t in boundary}):
        x, y, _ = _midpoint(model, 1, tag)
        box = model.getBoundingBox(1, tag)  # padded by ~1e-7 by OCC
        flat_y = abs(box[4] - box[1]) < tol
        if flat_y and (abs(y - y1) < tol or (full_y and abs(y - y0) < tol)):
            name = ENDS
        elif flat_y and abs(y - y0) < tol:
            name = SYM_Y
        elif sym_x and abs(x) < tol:
            name = SYM_X
        else:
            continue  # the cylinder's seam line
        groups.setdefault(name, []).append(tag)
    return groups


def _gap_lines(forearm: ForearmGeometry, bones: list[tuple[str, float, float]],
               kind: str) -> list[tuple[float, float, float]]:
    """(x, z, width) of the narrow gaps next to the bones, as lines parallel to the axis.

    Gaps between the two bones, between a bone and the plane x = 0 (quarter model) and
    between a bone and the muscle surface; elements there must not be wider than the gap.
    """
    zb = -forearm.bone_depth_mm
    lines = []
    for _, xb, rb in bones:
        centre = math.hypot(xb, zb)
        width = forearm.muscle_radius_mm - centre - rb
        mid = (centre + rb + forearm.muscle_radius_mm) / 2
        lines.append((mid * xb / centre, mid * zb / centre, width))
        if kind in ("quarter", "half-x"):
            lines.append(((xb - rb) / 2, zb, xb - rb))
    if kind not in ("quarter", "half-x"):
        rr, ru = forearm.radius_bone_radius_mm, forearm.ulna_radius_mm
        width = 2 * forearm.bone_half_spacing_mm - rr - ru
        lines.append(((rr - ru) / 2, zb, width))
    return lines


def _midpoint(model: Any, dim: int, tag: int) -> tuple[float, float, float]:
    lo, hi = model.getParametrizationBounds(dim, tag)
    x, y, z = model.getValue(dim, tag, [(u + v) / 2 for u, v in zip(lo, hi)])
    return float(x), float(y), float(z)


_R_AXIS = "sqrt(x*x+z*z)"


def _footprint(h: float, A: float, B: float, rs: float, depth: float, slope: float) -> str:
    """Size ``h`` over the footprint (x/B)^2 + (y/A)^2 <= 1 down to ``depth``, graded out.

    The lateral distance is the largest of lower bounds of the distance to the zone:
    ``(rho - 1) min(A, B)`` (homothetic ellipses are at least that far apart), ``|y| - A``,
    ``|x| - B`` and the height below the zone's lowest point; so the size grows no faster
    than declared.
    """
    rho = f"sqrt(x*x*{mathex_float(1 / B**2)}+y*y*{mathex_float(1 / A**2)})"
    z_low = math.sqrt(max(rs * rs - B * B, 0.0)) - depth
    d_lat = (f"max(0,(({rho})-1)*{mathex_float(min(A, B))},abs(y)-{mathex_float(A)},"
             f"abs(x)-{mathex_float(B)},{mathex_float(z_low)}-z)")
    d_dep = f"max(0,{mathex_float(rs - depth)}-{_R_AXIS})"
    return f"{mathex_float(h)}+{mathex_float(slope)}*sqrt({d_lat}*{d_lat}+{d_dep}*{d_dep})"


def _bone(h: float, xb: float, zb: float, rb: float, slope: float) -> str:
    """Size ``h`` on the cylinder of radius ``rb`` about (xb, zb) (a line if 0), graded out."""
    dx, dz = f"(x-{mathex_float(xb)})", f"(z-{mathex_float(zb)})"
    dist = f"sqrt({dx}*{dx}+{dz}*{dz})"
    return f"{mathex_float(h)}+{mathex_float(slope)}*max(0,{dist}-{mathex_float(rb)})"
