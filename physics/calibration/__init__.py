"""Calibration: fitting tissue parameters to a measured indentation curve or suction rise.

Modules: ``fitting`` (measured data, the least-squares / root driver, identifiability),
``indentation`` (the stiffness meter's curve), ``suction`` (the suction head's rise).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.physics.calibration.fitting import (
        DISPLAY, CalibrationError, CalibrationResult, Measured, NotIdentifiable, check_problem, fit,
        model_at,
    )
    from tissuebench.physics.calibration.indentation import (
        DEFAULT_EPS0_START, PROTOCOL_TOTAL_FORCE_N, MeasuredCurve, TissueCurveModel,
        apply_parameters, calibrate_indentation, check_fit_names, start_values,
    )
    from tissuebench.physics.calibration.suction import (
        MeasuredRise, calibrate_suction, check_suction_fit,
    )

__all__ = [
    "CalibrationError", "CalibrationResult", "DEFAULT_EPS0_START", "DISPLAY", "Measured",
    "MeasuredCurve", "MeasuredRise", "NotIdentifiable", "PROTOCOL_TOTAL_FORCE_N",
    "TissueCurveModel", "apply_parameters", "calibrate_indentation", "calibrate_suction",
    "check_fit_names", "check_problem", "check_suction_fit", "fit", "model_at", "start_values",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
