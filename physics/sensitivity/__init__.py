"""Sensitivities of a reading to the tissue parameters: finite (50 % / 200 %) and local.

Modules: ``finite`` (the parameters and the finite metric, device-independent), ``local``
(the local result and its shared pieces), ``indentation`` and ``suction`` (each device's
local sensitivities).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.physics.sensitivity.finite import (
        FINITE_FACTORS, NU_LIMIT, FiniteSensitivity, applicable_parameters, check_parameter,
        finite_from_readings, finite_metric_pct, finite_sensitivity, perturbed_value,
    )
    from tissuebench.physics.sensitivity.indentation import (
        HARD_CONTACT_FACTOR, LOCAL_GAP_TOL_MM, POLISH_PENALTY_FACTOR,
        indentation_local_sensitivities, polished_contact,
    )
    from tissuebench.physics.sensitivity.local import (
        LocalSensitivity, hard_contact, residual_derivative,
    )
    from tissuebench.physics.sensitivity.suction import suction_local_sensitivities

__all__ = [
    "FINITE_FACTORS", "FiniteSensitivity", "HARD_CONTACT_FACTOR", "LOCAL_GAP_TOL_MM",
    "LocalSensitivity", "NU_LIMIT", "POLISH_PENALTY_FACTOR", "applicable_parameters",
    "check_parameter", "finite_from_readings", "finite_metric_pct", "finite_sensitivity",
    "hard_contact", "indentation_local_sensitivities", "perturbed_value",
    "polished_contact", "residual_derivative", "suction_local_sensitivities",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
