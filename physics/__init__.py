"""physics: the device models and what they share. Units: mm, N, MPa.

Subpackages: ``solver`` (constitutive laws, the batched finite-strain kernel, Newton,
linear solves, rigid contact, solved states), ``indentation`` (the stiffness meter on the
layered block and on the 3D forearm), ``suction`` (the suction head), ``calibration``
(fitting tissue parameters to measurements) and ``sensitivity`` (finite and local
sensitivities of a reading to the tissue parameters)."""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.physics.body import SuctionBody, block_body, forearm_body
    from tissuebench.physics.calibration import (
        CalibrationError, MeasuredCurve, MeasuredRise, NotIdentifiable, calibrate_indentation,
        calibrate_suction, fit,
    )
    from tissuebench.physics.indentation.folds import (
        FoldedState, SurfaceCurve, SurfacePatch, polyline_crosses_itself, triangles_cross,
    )
    from tissuebench.physics.indentation.forearm3d import (
        FOREARM_INDENT_MESHES, FOREARM_INDENT_SETTINGS, ForearmIndentationMesh,
        ForearmIndentationModel, RevolvedProfileGap, forearm_indent,
    )
    from tissuebench.physics.indentation.model import AxisymIndentationModel, indent
    from tissuebench.physics.indentation.settings import (
        TARGET_TOTAL_FORCE_N, IndentationResult, IndentationSettings, replace_settings,
        settings_with_mesh,
    )
    from tissuebench.physics.sensitivity import (
        FiniteSensitivity, LocalSensitivity, finite_sensitivity, indentation_local_sensitivities,
        perturbed_value, suction_local_sensitivities,
    )
    from tissuebench.physics.solver.contact import ContactSettings, RigidContact
    from tissuebench.physics.solver.errors import SolverDivergence
    from tissuebench.physics.solver.kernel import AXISYM_SKIN_FIBRES, HyperelasticKernel
    from tissuebench.physics.solver.linsolve import SingularTangent, SymmetricSolver
    from tissuebench.physics.solver.materials import (
        DEFAULT_SMOOTHING, c10_d1, cauchy, deformation_gradient_axisym, fibres, fibres_stress,
        log_strain_max, neo_hookean, neo_hookean_stress, von_mises,
    )
    from tissuebench.physics.solver.newton import NewtonFailure, NewtonSettings
    from tissuebench.physics.suction.load import cap_profile
    from tissuebench.physics.suction.model import SuctionModel, suck, suction_model
    from tissuebench.physics.suction.probe import SurfaceProbe
    from tissuebench.physics.suction.result import SuctionResult
    from tissuebench.physics.suction.rim import RimGap
    from tissuebench.physics.suction.settings import SUCTION_PRESSURE_MPA, SuctionSettings

__all__ = [
    "AXISYM_SKIN_FIBRES",
    "AxisymIndentationModel",
    "CalibrationError",
    "ContactSettings",
    "FOREARM_INDENT_MESHES",
    "FOREARM_INDENT_SETTINGS",
    "ForearmIndentationMesh",
    "FoldedState",
    "ForearmIndentationModel",
    "RevolvedProfileGap",
    "forearm_indent",
    "IndentationResult",
    "IndentationSettings",
    "MeasuredCurve",
    "NewtonFailure",
    "NewtonSettings",
    "NotIdentifiable",
    "RigidContact",
    "SolverDivergence",
    "SurfaceCurve",
    "SurfacePatch",
    "TARGET_TOTAL_FORCE_N",
    "calibrate_indentation",
    "fit",
    "polyline_crosses_itself",
    "triangles_cross",
    "indent",
    "replace_settings",
    "settings_with_mesh",
    "DEFAULT_SMOOTHING",
    "HyperelasticKernel",
    "c10_d1",
    "cauchy",
    "deformation_gradient_axisym",
    "fibres",
    "fibres_stress",
    "log_strain_max",
    "neo_hookean",
    "neo_hookean_stress",
    "von_mises",
    "RimGap",
    "SUCTION_PRESSURE_MPA",
    "SuctionBody",
    "SuctionModel",
    "SuctionResult",
    "SuctionSettings",
    "SurfaceProbe",
    "block_body",
    "cap_profile",
    "forearm_body",
    "suck",
    "suction_model",
    "MeasuredRise",
    "calibrate_suction",
    "SingularTangent",
    "SymmetricSolver",
    "FiniteSensitivity",
    "LocalSensitivity",
    "finite_sensitivity",
    "indentation_local_sensitivities",
    "perturbed_value",
    "suction_local_sensitivities",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
