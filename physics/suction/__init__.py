"""The suction head on the 3D forearm: settings, the model, its load, stepping and stability,
the contact rim, and the tissue body it shares with the forearm stiffness meter.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.designspace.units import KPA
    from tissuebench.physics.body import (
        SuctionBody, block_body, forearm_body, forearm_fibres, tissue_materials,
    )
    from tissuebench.physics.suction.load import N0, cap_profile, pressure_load
    from tissuebench.physics.suction.model import (
        SuctionModel, SuctionState, suck, suction_model, vector_dof_components,
    )
    from tissuebench.physics.suction.result import SuctionResult, curve_sealed_rise_mm
    from tissuebench.physics.suction.settings import (
        AS_BUILT_SEMI_MINOR_MM, DESCENT_SHIFT, MESH_LEVELS, PROFILES, RIM_CONDITIONS, STEPPINGS,
        SUCTION_FOREARM_SIZES, SUCTION_KRYLOV_ITERATIONS, SUCTION_PRESSURE_MPA, SuctionSettings,
        aperture_mesh_sizes,
    )

__all__ = [
    "AS_BUILT_SEMI_MINOR_MM", "DESCENT_SHIFT", "KPA", "MESH_LEVELS", "N0", "PROFILES",
    "RIM_CONDITIONS", "STEPPINGS", "SUCTION_FOREARM_SIZES", "SUCTION_KRYLOV_ITERATIONS",
    "SUCTION_PRESSURE_MPA", "SuctionBody", "SuctionModel", "SuctionResult",
    "SuctionSettings", "SuctionState", "aperture_mesh_sizes", "block_body", "cap_profile",
    "curve_sealed_rise_mm", "forearm_body", "forearm_fibres", "pressure_load", "suck",
    "suction_model", "tissue_materials", "vector_dof_components",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
