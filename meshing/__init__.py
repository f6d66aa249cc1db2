"""meshing: parametric gmsh geometry, tagged scikit-fem meshes, exact device profiles.

gmsh is used only in this package, through :func:`meshing.session.gmsh_model`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.meshing.axisym import DEFAULT_AXISYM_SIZES, AxisymMeshSizes, build_axisym_mesh
    from tissuebench.meshing.drawing import indenter_drawing_svg, suction_drawing_svg
    from tissuebench.meshing.export import export_design
    from tissuebench.meshing.forearm3d import (
        BUDGET_FOREARM_SIZES, DEFAULT_FOREARM_SIZES, SUCTION_FOOTPRINT_MM, ForearmMeshSizes,
        build_forearm_mesh,
    )
    from tissuebench.meshing.profile import (
        GapResult, Profile, Segment, flat_punch_profile, indenter_profile, sphere_profile,
    )
    from tissuebench.meshing.session import MeshingError, gmsh_model
    from tissuebench.meshing.solids import (
        build_indenter_solids, build_suction_head_solid, indenter_part_volumes_mm3,
        suction_head_volume_mm3,
    )
    from tissuebench.meshing.tagged import (
        ADIPOSE, AXIS, BONE_RADIUS, BONE_ULNA, BOTTOM, ENDS, FAR, LAYERS, MUSCLE, SKIN, SURFACE,
        SYM_X, SYM_Y, TaggedMesh, longest_edge, radius_ratio,
    )

__all__ = [
    "ADIPOSE", "AXIS", "BONE_RADIUS", "BONE_ULNA", "BOTTOM", "BUDGET_FOREARM_SIZES",
    "DEFAULT_AXISYM_SIZES", "DEFAULT_FOREARM_SIZES", "ENDS", "FAR", "AxisymMeshSizes",
    "ForearmMeshSizes", "GapResult", "LAYERS", "MUSCLE", "MeshingError", "Profile", "SKIN",
    "SUCTION_FOOTPRINT_MM", "SURFACE", "SYM_X", "SYM_Y", "Segment", "TaggedMesh",
    "build_axisym_mesh", "build_forearm_mesh", "build_indenter_solids",
    "build_suction_head_solid", "export_design", "flat_punch_profile", "gmsh_model",
    "indenter_drawing_svg", "indenter_part_volumes_mm3", "indenter_profile", "longest_edge",
    "radius_ratio", "sphere_profile", "suction_drawing_svg", "suction_head_volume_mm3",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
