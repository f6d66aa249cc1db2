"""The 3D tissue body a device is put on: the forearm (or a flat block) with its supports.

Both 3D models use it: the suction head (``physics.suction``) and the stiffness meter on
the forearm (``physics.indentation.forearm3d``). The forearm (``meshing.forearm3d``) is the
skin and adipose shells over the muscle with the rigid bones as holes: the muscle nodes on
the bones and the muscle ends are held (the skin and adipose ends are free), the symmetry
planes are rollers (``u_x = 0`` on SYM_X, ``u_y = 0`` on SYM_Y), and the skin carries
tension-only fibres along the forearm axis and around it (:func:`forearm_fibres`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.tissue import Layer, TissueStack
from tissuebench.meshing.tagged import (
    ADIPOSE, BONE_RADIUS, BONE_ULNA, BOTTOM, ENDS, FAR, MUSCLE, SKIN, SYM_X, SYM_Y, TaggedMesh,
)

__all__ = ["SuctionBody", "block_body", "forearm_body", "forearm_fibres", "tissue_materials"]


@dataclass(frozen=True, eq=False)
class SuctionBody:
    """The tissue a device is put on: a tagged 3D mesh with supports and materials.

    Attributes:
        mesh: linear tetrahedra, skin surface SURFACE, aperture centre at ``(0, 0,
            apex_z_mm)`` with outward normal ``+z``; mm.
        materials: subdomain name -> layer (its E, nu and fibres are used).
        supports: ``(facet indices, held components)``, e.g. ``(bone facets, (0, 1, 2))``.
        apex_z_mm: height of the undeformed skin at the aperture centre, mm.
        curved: the rim face follows the design's ``fit_radius_mm`` cylinder (forearm);
            False: a flat face (flat block).
        fibre_directions: callable of the reference coordinates (``physics.solver.kernel``).
        symmetry_factor: device forces = model forces times this (4, 2 or 1).
    """

    mesh: TaggedMesh
    materials: Mapping[str, Layer]
    supports: tuple[tuple[np.ndarray, tuple[int, ...]], ...]
    apex_z_mm: float
    curved: bool
    fibre_directions: Callable[[np.ndarray], np.ndarray] | None = None
    symmetry_factor: float = 1.0


def forearm_fibres(x: np.ndarray) -> np.ndarray:
    """Axial and circumferential unit fibre directions at reference points ``x`` (mm,
    ``(3, ...)``), shape ``(..., 2, 3)``."""
    r = np.hypot(x[0], x[2])
    axial = np.stack(np.broadcast_arrays(0.0 * r, 1.0 + 0.0 * r, 0.0 * r), axis=-1)
    hoop = np.stack([x[2] / r, 0.0 * r, -x[0] / r], axis=-1)
    return np.stack([axial, hoop], axis=-2)


def tissue_materials(tissue: TissueStack) -> dict[str, Layer]:
    """Subdomain name -> layer of a tissue stack on the forearm mesh."""
    return {SKIN: tissue.skin, ADIPOSE: tissue.adipose, MUSCLE: tissue.muscle}


def forearm_body(forearm: ForearmGeometry, tissue: TissueStack, mesh: TaggedMesh) -> SuctionBody:
    """Supports and materials of the forearm mesh (the tissue stack's thicknesses are
    ignored: the forearm's radii set them)."""
    m = mesh.mesh
    supports: list[tuple[np.ndarray, tuple[int, ...]]] = []
    for bone in (BONE_RADIUS, BONE_ULNA):
        if bone in mesh.boundaries:
            supports.append((mesh.boundaries[bone], (0, 1, 2)))
    ends = mesh.boundaries[ENDS]
    r = np.hypot(m.p[0, m.facets[:, ends]], m.p[2, m.facets[:, ends]]).max(axis=0)
    supports.append((ends[r <= forearm.muscle_radius_mm * (1 + 1e-9)], (0, 1, 2)))
    if SYM_X in mesh.boundaries:
        supports.append((mesh.boundaries[SYM_X], (0,)))
    if SYM_Y in mesh.boundaries:
        supports.append((mesh.boundaries[SYM_Y], (1,)))
    factor = {"quarter": 4.0, "half": 2.0, "half-x": 2.0, "full": 1.0}[mesh.info["symmetry"]]
    return SuctionBody(mesh, tissue_materials(tissue), tuple(supports), forearm.skin_radius_mm,
                       True, forearm_fibres if tissue.skin.has_fibres else None, factor)


def block_body(mesh: TaggedMesh, layer: Layer) -> SuctionBody:
    """A homogeneous flat block (``meshing.block3d``): bottom and far sides fixed, symmetry
    planes rollers, top at ``z = 0``, flat rim face."""
    supports: list[tuple[np.ndarray, tuple[int, ...]]] = [
        (mesh.boundaries[BOTTOM], (0, 1, 2)), (mesh.boundaries[FAR], (0, 1, 2))]
    if SYM_X in mesh.boundaries:
        supports.append((mesh.boundaries[SYM_X], (0,)))
    if SYM_Y in mesh.boundaries:
        supports.append((mesh.boundaries[SYM_Y], (1,)))
    factor = {"quarter": 4.0, "half": 2.0, "full": 1.0}[mesh.info["symmetry"]]
    return SuctionBody(mesh, {name: layer for name in mesh.subdomains}, tuple(supports), 0.0,
                       False, None, factor)
