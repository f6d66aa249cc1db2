"""Data builders of the per-design views: tornado, robustness heatmap, reading curve, and
the details record shown when a Pareto design is selected. Pure functions over bundle
tables; :mod:`dashboards.design_figures` draws them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from tissuebench.dashboards.bundle import StudyBundle, meta_columns
from tissuebench.dashboards.data import fmt_value, trial_categories


def _rows(table: pd.DataFrame, trial: int, name: str) -> pd.DataFrame:
    rows = table[table.trial.astype(int) == int(trial)]
    if rows.empty:
        have = sorted(int(t) for t in table.trial.unique())
        raise ValueError(f"{name}: no rows for trial {trial}; trials present: {have}")
    return rows


def factor_column(factor: float) -> str:
    """Column of the tornado order holding the change at ``factor``, e.g. ``x0.5``."""
    return f"x{float(factor):g}"


FRICTION_PARAMETER = "contact.friction"
"""The tornado's contact row (``studies.engine.FRICTION_PARAMETER``): its ``factor`` is the
friction coefficient the reading was taken at."""


def friction_column(mu: float) -> str:
    """Column of the tornado order holding the change at friction ``mu``, e.g. ``mu0.5``."""
    return f"mu{float(mu):g}"


def tornado_order(tornado: pd.DataFrame, trial: int) -> pd.DataFrame:
    """One row per tissue parameter of ``trial`` (and the contact's friction where it was
    read), the most sensitive first.

    Columns: ``parameter, parameter_label, sensitivity_pct``, one ``x<factor>`` column per
    perturbation factor with the signed change of the reading, %, and a ``mu<coefficient>``
    column for the friction row's change (empty in the tissue rows).
    """
    rows = _rows(tornado, trial, "tornado")
    column = [friction_column(f) if p == FRICTION_PARAMETER else factor_column(f)
              for p, f in zip(rows.parameter, rows.factor)]
    wide = rows.assign(column=column).pivot_table(
        index=["parameter", "parameter_label"], columns="column", values="change_pct",
        aggfunc="first", sort=False)
    wide.columns = list(wide.columns)
    sens = rows.groupby(["parameter", "parameter_label"], sort=False).sensitivity_pct.first()
    out = wide.join(sens).reset_index()
    cols = ["parameter", "parameter_label", "sensitivity_pct",
            *sorted((c for c in wide.columns if c.startswith("x")), key=lambda c: float(c[1:])),
            *sorted((c for c in wide.columns if c.startswith("mu")), key=lambda c: float(c[2:]))]
    return out[cols].sort_values("sensitivity_pct", ascending=False, kind="stable"
                                 ).reset_index(drop=True)


def heatmap_matrix(robustness: pd.DataFrame, trial: int, column: str,
                   scenarios: list[str] | None = None) -> pd.DataFrame:
    """Sensitivity (``column``) of ``trial``: one row per thickness scenario (in the order
    of ``scenarios``, then any others), one column per parameter label."""
    rows = _rows(robustness, trial, "robustness")
    m = rows.pivot_table(index="scenario", columns="parameter_label", values=column,
                         aggfunc="first", sort=False)
    order = [s for s in (scenarios or []) if s in m.index]
    m = m.loc[order + [s for s in m.index if s not in order]]
    m.columns.name, m.index.name = None, "scenario"
    return m


def curve_points(curves: pd.DataFrame, trial: int, x: str, y: str) -> pd.DataFrame:
    """The loading curve of ``trial`` (columns ``x``, ``y``), in increasing ``x``."""
    rows = _rows(curves, trial, "curves")
    return rows[[x, y]].astype(float).sort_values(x).reset_index(drop=True)


def dimension_rows(dimensions: pd.DataFrame, trial: int) -> list[dict[str, str]]:
    """The CAD dimension table of ``trial`` as display strings (tolerance: the +/- value,
    empty for a reference dimension)."""
    rows = dimensions[dimensions.trial.astype(int) == int(trial)]
    out = []
    for _, r in rows.iterrows():
        tol = r["tolerance"]
        has_tol = tol is not None and not (isinstance(tol, float) and math.isnan(tol))
        out.append({"name": str(r["name"]), "value": f"{float(r['value']):.6g}",
                    "unit": str(r["unit"]), "tolerance": f"{float(tol):g}" if has_tol else "",
                    "reference": str(r["reference"]), "note": str(r["note"])})
    return out


def _entries(items: list[dict[str, Any]], row: pd.Series) -> list[dict[str, Any]]:
    out = []
    for it in items:
        v = row[it["column"]]
        number = isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, bool)
        out.append({"column": it["column"], "label": it["label"], "unit": it.get("unit", ""),
                    "value": float(v) if number and math.isfinite(float(v)) else None,
                    "text": fmt_value(v, it.get("unit", ""))})
    return out


def design_details(bundle: StudyBundle, trial: int) -> dict[str, Any]:
    """Everything the details panel shows for one trial, JSON-ready: objectives, design
    parameters, readings, constraints (each with ``ok``), dimension rows and the SVG, and
    ``screened``: a multi-fidelity study's confirmed trial's screened objectives (else
    empty)."""
    m = bundle.meta
    t = bundle.trials.assign(category=trial_categories(bundle.trials, m))
    row = _rows(t, trial, "trials").iloc[0]
    constraints = []
    for c in m["constraints"]:
        g = float(row[c["column"]])
        constraints.append({"label": c["label"], "value": g, "text": f"{g:.3g}",
                            "ok": bool(g <= 0)})
    # a multi-fidelity study's confirmed trial also shows its screened objectives
    # (dashboards.data.display_trials keeps them as screened_<column>)
    screened = [{**o, "column": f"screened_{o['column']}"} for o in m["objectives"]]
    shown = all(o["column"] in row.index for o in screened) and row.get("fidelity") == "confirmed"
    return {
        "trial": int(trial), "design_label": str(row["design_label"]),
        "category": str(row["category"]), "state": str(row["state"]),
        "objectives": _entries(m["objectives"], row), "params": _entries(m["params"], row),
        "screened": _entries(screened, row) if shown else [],
        "readings": _entries(m["readings"], row), "constraints": constraints,
        "dimensions": dimension_rows(bundle.dimensions, trial),
        "svg": bundle.drawings.get(int(trial), ""),
    }


def pareto_details(bundle: StudyBundle) -> dict[str, dict[str, Any]]:
    """:func:`design_details` of every Pareto trial, keyed by the trial number as text
    (JSON object keys), best first objective first."""
    first = bundle.meta["objectives"][0]
    t = bundle.trials[bundle.trials.pareto.astype(bool)]
    t = t.sort_values(first["column"], ascending=first["direction"] == "minimize")
    return {str(int(k)): design_details(bundle, int(k)) for k in t.trial}


def objective_point(details: dict[str, Any], meta: dict[str, Any]) -> list[float | None]:
    """The objective values of a details record, in meta order (for the highlight)."""
    by = {e["column"]: e["value"] for e in details["objectives"]}
    return [by.get(c) for c in meta_columns(meta, "objectives")]
