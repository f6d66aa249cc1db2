"""The stiffness meter's indentation models: the axisymmetric layered block and the 3D forearm,
load stepping to the protocol's total force, warm starts, force control and fold checks.

Modules: ``settings`` (settings, result, mesh levels), ``model`` (the axisymmetric model:
set-up and equilibrium), ``stepping`` (load stepping and end-point search),
``material_warm_start`` and ``warm_start`` (warm starts on new materials and on another
thickness scenario), ``force_control``, ``folds``, ``forearm3d``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.physics.indentation.model import (
        AxisymIndentationModel, TUNNEL_DEPTH_FRACTION, indent,
    )
    from tissuebench.physics.indentation.settings import (
        MESH_LEVELS, TARGET_TOTAL_FORCE_N, IndentationResult, IndentationSettings, replace_settings,
        settings_with_mesh,
    )
    from tissuebench.physics.indentation.stepping import JUMP_RETRY_FRACTION, ROOT_RETRIES
    from tissuebench.physics.indentation.warm_start import ConvergedState

__all__ = [
    "AxisymIndentationModel", "ConvergedState", "IndentationResult", "IndentationSettings",
    "JUMP_RETRY_FRACTION", "MESH_LEVELS", "ROOT_RETRIES", "TARGET_TOTAL_FORCE_N",
    "TUNNEL_DEPTH_FRACTION", "indent", "replace_settings", "settings_with_mesh",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
