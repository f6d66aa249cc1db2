"""Objectives, constraints and Pareto sets from per-scenario readings (pure functions).

The inputs are one :class:`ScenarioReading` per thickness scenario (nominal first): the
reading, the sensitivity of the reading to each layer modulus and the peak skin strain.
The meaning of each objective is in :mod:`studies.optimisation.spec`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tissuebench.studies.optimisation.spec import OBJECTIVES, StudySpec


@dataclass(frozen=True)
class ScenarioReading:
    """One thickness scenario's answer.

    Attributes:
        scenario: scenario name.
        reading: the device reading: indenter force (N), or the suction head's rise from
            the sealed state (mm; ``studies.engine.rows.SUCTION_READING``), positive for
            every design under suction where the rise from the undeformed skin need not be.
        sensitivity: parameter -> sensitivity (signed local ``d ln R / d ln p``, or the
            finite metric in %).
        max_skin_log_strain: largest logarithmic strain in the skin.
    """

    scenario: str
    reading: float
    sensitivity: Mapping[str, float]
    max_skin_log_strain: float


def aggregate(values: Sequence[float], robust: str, quantile: float) -> float:
    """The worst (smallest) value, or the ``quantile`` of the values."""
    arr = np.asarray(values, dtype=float)
    if robust == "worst":
        return float(arr.min())
    return float(np.quantile(arr, quantile))


class ObjectiveUndefined(ValueError):
    """A trial's objectives do not exist for its readings (the trial fails with this
    message): a reading that is not a finite positive number in some scenario."""


def check_readings(spec: StudySpec, rows: Sequence[ScenarioReading]) -> None:
    """Every scenario's reading must be finite and positive, else
    :class:`ObjectiveUndefined` names the reading, the scenarios and their values.

    Each objective is built on relative changes of the reading: ``d ln R / d ln E`` and
    ``ln(R_max / R_min)`` (local), or changes in % of ``R`` (finite). They mean something
    only for a reading of one sign away from zero: an indenter force (N) with the tip in
    contact, a suction head's rise from the seal (mm), which the pressure makes positive
    (docs/concepts.md, Suction reading). A zero or negative reading in a scenario is no
    reading of the device (no contact, or a rise the pressure did not produce), and
    across a change of sign the logarithm and the ratio have no value: the trial fails
    rather than be scored on numbers without meaning."""
    column = spec.device.readings[0]
    bad = [r for r in rows if not (math.isfinite(r.reading) and r.reading > 0)]
    if bad:
        values = ", ".join(f"{r.scenario} {r.reading:.4g}" for r in bad)
        raise ObjectiveUndefined(
            f"{column['column']} is not positive in {len(bad)} of {len(rows)} scenarios "
            f"({values} {column['unit']}); the objectives are relative changes of the "
            f"reading, defined for a positive reading only")


def objective_values(spec: StudySpec, rows: Sequence[ScenarioReading]) -> dict[str, float]:
    """Every objective of :data:`studies.optimisation.spec.OBJECTIVES` (not only the study's).

    Raises:
        ObjectiveUndefined: a reading is not finite and positive (:func:`check_readings`),
            or the study's ``signal`` is not positive (the target moves no reading).
    """
    check_readings(spec, rows)
    target, *others = spec.parameters
    s_target = [abs(r.sensitivity[target]) for r in rows]
    # The reading's change for E_target x 1/2 or x 2: ln 2 in ln E, linearised (local), or
    # the finite metric's mean relative change (%) times the reading.
    per_unit = math.log(2.0) if spec["sensitivity"] == "local" else 0.01
    signal = aggregate([per_unit * s * r.reading for s, r in zip(s_target, rows)],
                       spec["robust"], spec["quantile"])
    if "signal" in spec["objectives"] and not (math.isfinite(signal) and signal > 0):
        raise ObjectiveUndefined(
            f"signal = {signal:.4g} {spec.device.readings[0]['unit']}: the target's modulus "
            f"moves the reading by nothing in the worst scenario")
    selectivity = [abs(r.sensitivity[target]) / max(abs(r.sensitivity[o]) for o in others)
                   if max(abs(r.sensitivity[o]) for o in others) > 0 else math.inf
                   for r in rows]
    readings = np.array([r.reading for r in rows])
    nominal = rows[0]
    if spec["sensitivity"] == "local":
        spread = math.log(readings.max() / readings.min())
    else:
        spread = 100.0 * (readings.max() - readings.min()) / nominal.reading
    s_nom = abs(nominal.sensitivity[target])
    return {
        "robust_sensitivity": aggregate(s_target, spec["robust"], spec["quantile"]),
        "selectivity": aggregate(selectivity, spec["robust"], spec["quantile"]),
        "confounding": spread / s_nom if s_nom > 0 else math.inf,
        "signal": signal,
    }


def constraint_values(spec: StudySpec, design: object, rows: Sequence[ScenarioReading]
                      ) -> dict[str, float]:
    """Dimensionless constraints, feasible where ``g <= 0``."""
    c = spec["constraints"]
    out = spec.device.constraints(c, design, rows)
    out["skin_strain"] = max(r.max_skin_log_strain for r in rows) / c["max_skin_log_strain"] - 1.0
    return out


def signed_for_minimisation(values: Sequence[float], directions: Sequence[str]) -> np.ndarray:
    """Objective vector with maximised entries negated (so that smaller is better)."""
    return np.array([-v if d == "maximize" else v for v, d in zip(values, directions)])


def non_dominated(points: np.ndarray) -> np.ndarray:
    """Mask of the rows of ``points`` (minimised in every column) that no other row
    dominates (no worse in every column, better in one). Equal rows are all kept."""
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    keep = np.ones(n, dtype=bool)
    for i in range(n):
        no_worse = np.all(pts <= pts[i], axis=1)
        better = np.any(pts < pts[i], axis=1)
        if np.any(no_worse & better):
            keep[i] = False
    return keep


def objective_unit(spec: StudySpec, name: str) -> tuple[str, str]:
    """(column suffix, unit text) of an objective's value in this study."""
    if name == "robust_sensitivity":
        return ("dlnR_dlnE", "1") if spec["sensitivity"] == "local" else ("pct", "%")
    if name == "signal":  # the reading's own unit: N (indenter force) or mm (suction rise)
        unit = spec.device.readings[0]["unit"]
        return (unit, unit)
    return ("ratio", "1")


def objective_column(spec: StudySpec, name: str) -> str:
    """The results-table column of objective ``name``."""
    return f"{name}_{objective_unit(spec, name)[0]}"


def describe_objectives(spec: StudySpec) -> list[dict[str, str]]:
    """The study's objectives for tables and dashboards: column, label, direction, unit,
    description."""
    target = spec["target"]
    out = []
    for name in spec["objectives"]:
        direction, words = OBJECTIVES[name]
        label = {"robust_sensitivity": f"robust sensitivity to E_{target}",
                 "selectivity": f"selectivity for {target}",
                 "confounding": "thickness confounding",
                 "signal": f"signal for E_{target} halved or doubled"}[name]
        out.append({"column": objective_column(spec, name), "label": label,
                    "direction": direction, "unit": objective_unit(spec, name)[1],
                    "description": words})
    return out


CONSTRAINT_WORDS = {
    "load_cell": "largest indenter reading over the 1000 g load cell's range, minus 1",
    "min_pin_length": "1 minus pin length over the minimum usable pin length",
    "skin_strain": "peak skin log strain over the allowed limit, minus 1",
    "seal": "half-angle of the arm the rim wraps over the largest that seals, minus 1",
}
"""What each constraint value means (feasible where it is <= 0)."""
