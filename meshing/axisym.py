"""The axisymmetric layered block of the indentation model (BRIEF section 3).

Coordinates of the mesh: ``p[0] = r`` (radius, mm, from the probe axis) and ``p[1] = z``
(mm, skin surface at ``z = 0``, tissue below). Skin, adipose and muscle are three
rectangles fragmented so that their interfaces conform. The size field is the minimum of
a few "box" sizes, each growing linearly with the distance ``d`` from its box,
``h = h_box + (grading - 1) d`` (so neighbouring elements differ by at most a factor of
about ``grading``), capped by ``h_far_mm``:

- the pin zone ``r <= pin_radius + fine_radius``, ``-fine_radius <= z <= 0`` at
  ``h_fine_mm`` (the contact front under the tip and the gap opening at the pin edge);
- the skin under the plate, out past the plate edge, at ``min(h_contact_mm,
  t_skin / skin_elements)`` (resolves the plate contact and the skin through its thickness);
- each layer at most its own thickness (no flat elements in thin layers far away).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from designspace.errors import DesignError, check_range
from designspace.tissue import TissueStack
from meshing.session import gmsh_model
from meshing.tagged import (
    ADIPOSE, AXIS, BOTTOM, FAR, LAYERS, MUSCLE, SKIN, SURFACE, TaggedMesh, add_group,
    add_min_size_field, from_gmsh, mathex_float,
)

PLATE_EDGE_ZONE_MM = 1.0
"""Radial reach (mm) inside the plate radius of the refined zone at the plate's edge
(:attr:`AxisymMeshSizes.h_plate_edge_mm`)."""

MAX_ESTIMATED_ELEMENTS = 1_000_000
"""Refuse size settings whose pin zone alone would need more triangles than this."""


@dataclass(frozen=True)
class AxisymMeshSizes:
    """Mesh sizes of the axisymmetric block, mm.

    Attributes:
        h_fine_mm: element size in the pin zone (contact front and pin edge), mm. The
            default 0.2 mm (with ``h_contact_mm`` 2.0, capped by the skin thickness, and
            ``h_plate_edge_mm`` 0.4) reads the as-built corner tip within 0.013 % and the
            hemispherical 2 mm pin within 0.037 % of the finest mesh run, 0.025 mm (50,270
            DOFs; every size scaled with h_fine), on ``indent-3d``; the levels 0.2-0.025
            mm agree within 0.04 % (``studies.convergence_indentation`` with ``{"cases":
            [["stiffness-meter", "indent-3d"], ["grid-d2.0-L1.0-sphere", "indent-3d"]],
            "h_fine_mm": [0.4, 0.2, 0.1, 0.05, 0.025], "truncation_radii_mm": []}``, 1 min).
        h_contact_mm: element size in the skin under the plate, out past its edge, mm.
        h_plate_edge_mm: element size at the plate's outer edge, mm: in the box from
            :data:`PLATE_EDGE_ZONE_MM` inside the plate radius to half that outside it,
            half that deep. The plate carries about 92 % of the 3.93 N, much of it on its
            edge fillet (0.5 mm as built), and the pin's reading is the rest. With the
            edge meshed like the skin under the plate (0.6 mm), its resolution moved the
            as-built reading by up to 2.7 % between nearby meshes (h_fine 0.18 / 0.19 /
            0.2 / 0.21 mm: 0.2980 / 0.2929 / 0.3010 / 0.2957 N; the finite metric of E_skin
            29.8-31.7 %, of eps0 19.4-22.6 %, of E_muscle 3.83-4.33 %). At 0.4 mm the same
            meshes read 0.29623-0.29661 N (0.13 %), E_skin 30.64-30.87 %, eps0
            20.23-20.52 %, E_muscle 4.00-4.18 %, for 3.5 % more DOFs (5,316 -> 5,506 as
            built). Against 0.05 mm (11,264 DOFs): the as-built reading -0.03 % and its
            E_skin metric -0.6 %, the hemispherical 2 mm pin +0.07 % and -0.4 %; 0.2 mm
            agrees with 0.05 mm to 0.03 % / 0.13 % for 19 % more DOFs.
        h_far_mm: largest element size (far field), mm.
        block_radius_mm: outer radius of the block, mm.
        fine_radius_mm: the pin zone reaches this far beyond the pin radius, and this
            deep, mm.
        grading: growth of the element size away from each refined zone: the size grows
            by ``grading - 1`` mm per mm of distance (neighbour size ratio about
            ``grading``).
        skin_elements: at least this many elements through the skin under the plate.
    """

    h_fine_mm: float = 0.2
    h_contact_mm: float = 2.0
    h_plate_edge_mm: float = 0.4
    h_far_mm: float = 10.0
    block_radius_mm: float = 150.0
    fine_radius_mm: float = 1.0
    grading: float = 1.25
    skin_elements: int = 2

    def __post_init__(self) -> None:
        fine = check_range("h_fine_mm", self.h_fine_mm, 1e-3, 5.0, "mm")
        contact = check_range("h_contact_mm", self.h_contact_mm, fine, 20.0, "mm")
        check_range("h_plate_edge_mm", self.h_plate_edge_mm, 1e-3, 20.0, "mm")
        check_range("h_far_mm", self.h_far_mm, contact, 200.0, "mm")
        check_range("block_radius_mm", self.block_radius_mm, 1.0, 2000.0, "mm")
        check_range("fine_radius_mm", self.fine_radius_mm, 0.0, 100.0, "mm", low_open=True)
        check_range("grading", self.grading, 1.0, 3.0, low_open=True)
        if isinstance(self.skin_elements, bool) or not isinstance(self.skin_elements, int):
            raise DesignError("skin_elements", self.skin_elements, "an integer in [1, 10]")
        check_range("skin_elements", self.skin_elements, 1, 10)


DEFAULT_AXISYM_SIZES = AxisymMeshSizes()


def build_axisym_mesh(stack: TissueStack, sizes: AxisymMeshSizes = DEFAULT_AXISYM_SIZES,
                      pin_radius_mm: float = 1.0, plate_radius_mm: float = 15.25) -> TaggedMesh:
    """Mesh the layered block under a pin of radius ``pin_radius_mm`` in a plate.

    Args:
        stack: the tissue layers; only their thicknesses (mm) are used.
        sizes: mesh sizes.
        pin_radius_mm: pin radius, mm (the as-built pin is 1.0).
        plate_radius_mm: reference plate radius, mm (as built 15.25).

    Returns:
        Linear triangles with subdomains SKIN/ADIPOSE/MUSCLE and boundaries SURFACE
        (z = 0), BOTTOM, AXIS (r = 0) and FAR (r = block radius).

    Raises:
        DesignError: if the probe does not fit in the block or the pin zone would need
            more than :data:`MAX_ESTIMATED_ELEMENTS` triangles.
        MeshingError: if gmsh fails.
    """
    R = sizes.block_radius_mm
    pin = check_range("pin_radius_mm", pin_radius_mm, 0.0, R / 2, "mm", low_open=True)
    margin = 2 * sizes.h_contact_mm
    plate = check_range("plate_radius_mm", plate_radius_mm, pin, R / 2 - margin, "mm",
                        low_open=True)
    fine_r = pin + sizes.fine_radius_mm
    estimate = fine_r * sizes.fine_radius_mm / (0.433 * sizes.h_fine_mm ** 2)
    if estimate > MAX_ESTIMATED_ELEMENTS:
        smallest = (fine_r * sizes.fine_radius_mm / 0.433 / MAX_ESTIMATED_ELEMENTS) ** 0.5
        raise DesignError("h_fine_mm", sizes.h_fine_mm, f">= {smallest:.3g} mm",
                          f"the pin zone would need about {estimate:.3g} triangles")
    ts, ta, tm = (layer.thickness_mm for _, layer in stack.layers())
    total = ts + ta + tm
    h_skin = min(sizes.h_contact_mm, ts / sizes.skin_elements)
    slope = sizes.grading - 1.0
    boxes = [
        (sizes.h_fine_mm, (0.0, fine_r), (-min(sizes.fine_radius_mm, total), 0.0)),
        (h_skin, (0.0, plate + margin), (-ts, 0.0)),
        (ts, (0.0, R), (-ts, 0.0)),
        (ta, (0.0, R), (-ts - ta, -ts)),
        (tm, (0.0, R), (-total, -ts - ta)),
        (sizes.h_plate_edge_mm, (plate - PLATE_EDGE_ZONE_MM, plate + PLATE_EDGE_ZONE_MM / 2),
         (-PLATE_EDGE_ZONE_MM / 2, 0.0)),
    ]
    info: dict[str, Any] = {"sizes": dataclasses.asdict(sizes), "pin_radius_mm": pin,
                            "plate_radius_mm": plate, "h_skin_mm": h_skin,
                            "thickness_mm": {SKIN: ts, ADIPOSE: ta, MUSCLE: tm}}
    # Only the background field sets sizes (no extension from points or curvature);
    # Frontal-Delaunay (6) gives the best-shaped triangles.
    options: dict[str, float | str] = {
        "Mesh.MeshSizeExtendFromBoundary": 0, "Mesh.MeshSizeFromPoints": 0,
        "Mesh.MeshSizeFromCurvature": 0, "Mesh.Algorithm": 6,
        "Mesh.MeshSizeMax": sizes.h_far_mm,
        "Mesh.MeshSizeMin": min(sizes.h_fine_mm, sizes.h_plate_edge_mm)}
    with gmsh_model("axisym", options) as model:
        occ = model.occ
        rects = [occ.addRectangle(0.0, -ts, 0.0, R, ts),
                 occ.addRectangle(0.0, -ts - ta, 0.0, R, ta),
                 occ.addRectangle(0.0, -total, 0.0, R, tm)]
        _, pieces = occ.fragment([(2, rects[0])], [(2, rects[1]), (2, rects[2])])
        occ.synchronize()
        for name, piece in zip(LAYERS, pieces):
            add_group(model, 2, [tag for _, tag in piece], name)
        eps = 1e-6 * max(R, total)
        lines = {
            SURFACE: (-eps, -eps, R + eps, eps),
            BOTTOM: (-eps, -total - eps, R + eps, -total + eps),
            AXIS: (-eps, -total - eps, eps, eps),
            FAR: (R - eps, -total - eps, R + eps, eps),
        }
        for name, (x0, y0, x1, y1) in lines.items():
            found = model.getEntitiesInBoundingBox(x0, y0, -eps, x1, y1, eps, 1)
            add_group(model, 1, [tag for _, tag in found], name)
        add_min_size_field(model, [_box_size(h, xs, ys, slope) for h, xs, ys in boxes])
        model.mesh.generate(2)
        return from_gmsh(model, 2, LAYERS, tuple(lines), info)


def _box_size(h: float, xs: tuple[float, float], ys: tuple[float, float], slope: float) -> str:
    """mathex expression of ``h + slope * distance((x, y), box)``."""
    dx = f"max(0,{mathex_float(xs[0])}-x,x-{mathex_float(xs[1])})"
    dy = f"max(0,{mathex_float(ys[0])}-y,y-{mathex_float(ys[1])})"
    return f"{mathex_float(h)}+{mathex_float(slope)}*sqrt({dx}*{dx}+{dy}*{dy})"
