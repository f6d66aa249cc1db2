"""What one suction solve produced: the reading, its loading curve, the dome and the layers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pandas as pd

from tissuebench.designspace.units import KPA

__all__ = ["SuctionResult", "curve_sealed_rise_mm"]


def curve_sealed_rise_mm(curve: pd.DataFrame) -> float:
    """The rise (mm) of a loading curve (``SuctionResult.curve``) at its last state before
    the pressure: the sealed state after the rim's pre-compression (0 without one)."""
    sealed = curve[curve.phase != "pressure"].rise_mm
    return float(sealed.iloc[-1]) if len(sealed) else 0.0


@dataclass(frozen=True)
class SuctionResult:
    """What one suction solve produced.

    Attributes:
        rise_mm: the reading: rise of the skin at the aperture centre at full pressure, mm.
        pressure_MPa: the pressure reached (the target), MPa.
        curve: one row per converged increment: ``phase`` (precompression or pressure),
            ``pressure_kPa, rise_mm, rim_descent_mm, rim_force_N`` (whole device),
            ``max_penetration_mm, newton_iterations, negative_eigenvalues`` (of the
            tangent at that state, NaN where not checked; see
            ``SuctionSettings.stability_check``), with friction ``friction`` (mu).
        profiles: the dome per increment: ``pressure_kPa, axis`` (major along the arm,
            minor across), ``s_mm`` (distance from the centre along that axis),
            ``rise_mm``.
        layers: per layer ``max_von_mises_kPa`` and ``max_log_strain`` with the
            reference (x, y, z) in mm where each occurs; with friction the skin's row
            carries the rim's peaks too (``physics.suction.stepping.rim_peaks``).
        stats: ``dofs, increments, newton_iterations, factorisations, wall_s,
            assembly_s, solve_s, symmetry_factor, resumed_rows`` (curve rows restored from
            a checkpoint, 0 for a solve from the start).
    """

    rise_mm: float
    pressure_MPa: float
    curve: pd.DataFrame
    profiles: pd.DataFrame
    layers: pd.DataFrame
    stats: dict[str, float]

    @property
    def sealed_rise_mm(self) -> float:
        """Rise at the aperture centre when the head has sealed (after the rim's
        pre-compression, before any pressure), mm: negative where the skin sinks with the
        rim."""
        return curve_sealed_rise_mm(self.curve)

    @property
    def suction_rise_mm(self) -> float:
        """The rise the pressure produced, from the sealed state, mm."""
        return self.rise_mm - self.sealed_rise_mm

    def summary(self) -> dict[str, Any]:
        """Flat JSON-able summary (result.json)."""
        out: dict[str, Any] = {"rise_mm": self.rise_mm,
                               "sealed_rise_mm": self.sealed_rise_mm,
                               "suction_rise_mm": self.suction_rise_mm,
                               "pressure_kPa": self.pressure_MPa / KPA}
        out.update(self.stats)
        out["layers"] = self.layers.to_dict(orient="records")
        return out
