"""Data builders of the sensitivity-study tables (design grid, aperture sweep).

Every kind is brought to one long form, ``design, condition, parameter_label,
sensitivity_pct, reading`` (a condition is a thickness scenario of the design grid or a
pressure level of the aperture sweep), from which the same matrices and points as the
study dashboard's are built.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tissuebench.dashboards.data import non_dominated

KINDS: dict[str, tuple[str, ...]] = {
    "design-grid-sensitivities": ("design", "scenario", "parameter", "parameter_label",
                                  "reading_N", "sensitivity_pct"),
    "design-grid-summary": ("design", "scenario", "reading_N", "S_<label>_pct"),
    "aperture-sweep": ("aperture", "major_mm", "minor_mm", "pressure_kPa", "parameter",
                       "rise_mm", "sensitivity_pct"),
    "aperture-rises": ("aperture", "major_mm", "minor_mm", "pressure_kPa", "rise_mm"),
}
"""Table kinds, most specific first, and the columns that identify each."""
READING = {"design-grid-sensitivities": ("reading_N", "Indenter force at 3.93 N total", "N"),
           "design-grid-summary": ("reading_N", "Indenter force at 3.93 N total", "N"),
           "aperture-sweep": ("rise_mm", "Skin rise", "mm"),
           "aperture-rises": ("rise_mm", "Skin rise", "mm")}
TARGET = "E_skin"


def missing_columns(table: pd.DataFrame, kind: str) -> list[str]:
    """The identifying columns of ``kind`` that ``table`` lacks."""
    cols = set(table.columns)
    out = []
    for c in KINDS[kind]:
        if c == "S_<label>_pct":
            if not any(k.startswith("S_") and k.endswith("_pct") for k in cols):
                out.append(c)
        elif c not in cols:
            out.append(c)
    return out


def detect_kind(table: pd.DataFrame) -> str:
    """The kind of a study table, from its columns.

    Raises:
        ValueError: naming, for each known kind, the columns the table lacks.
    """
    for kind in KINDS:
        if not missing_columns(table, kind):
            return kind
    lacks = "; ".join(f"{k}: missing {missing_columns(table, k)}" for k in KINDS)
    raise ValueError(f"unknown study table with columns {list(table.columns)} ({lacks})")


def read_table(table: pd.DataFrame | str | Path) -> pd.DataFrame:
    """A study table, or read from a ``.parquet`` or ``.csv`` path."""
    if isinstance(table, pd.DataFrame):
        return table
    path = Path(table)
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    if path.suffix == ".csv":
        return pd.read_csv(path)
    raise ValueError(f"table {path}: suffix {path.suffix!r}; allowed: .parquet, .csv")


def parameter_label(parameter: str) -> str:
    """``skin.E_MPa`` -> ``E_skin``, ``muscle.nu`` -> ``nu_muscle``, ``skin.eps0`` ->
    ``eps0``, ``skin.E_f_MPa`` -> ``E_f``, ``contact.friction`` -> ``mu_friction`` (the
    labels the design-grid tables carry)."""
    if parameter == "contact.friction":
        return "mu_friction"
    layer, _, attr = parameter.partition(".")
    attr = attr.removesuffix("_MPa")
    return attr if attr in ("eps0", "E_f") else f"{attr}_{layer}"


def long_form(table: pd.DataFrame, kind: str) -> pd.DataFrame:
    """``design, condition, parameter_label, sensitivity_pct, reading`` of any kind with
    sensitivities (rows in table order)."""
    if kind == "design-grid-sensitivities":
        t = table.assign(condition=table.scenario)
    elif kind == "design-grid-summary":
        s_cols = [c for c in table.columns if c.startswith("S_") and c.endswith("_pct")]
        keys = [c for c in ("design", "state", "scenario", "reading_N") if c in table]
        t = table.melt(id_vars=keys, value_vars=s_cols, var_name="parameter_label",
                       value_name="sensitivity_pct")
        t = t.assign(parameter_label=t.parameter_label.str[2:-4], condition=t.scenario)
    elif kind == "aperture-sweep":
        t = table.assign(design=table.aperture,
                         condition=[f"{p:g} kPa" for p in table.pressure_kPa],
                         parameter_label=[parameter_label(p) for p in table.parameter])
    else:
        raise ValueError(f"table kind {kind!r} has no sensitivities")
    if "state" in t and t.state.nunique() > 1:
        t = t.assign(design=t.design + " (" + t.state + ")")
    t = t.assign(reading=t[READING[kind][0]].astype(float))
    return t[["design", "condition", "parameter_label", "sensitivity_pct", "reading"]
             ].reset_index(drop=True)


def reference_condition(long: pd.DataFrame, kind: str) -> str:
    """The condition the per-design bars show: nominal thickness, or the highest pressure."""
    if kind.startswith("design-grid"):
        return "nominal" if (long.condition == "nominal").any() else str(long.condition.iloc[0])
    return max(long.condition.unique(), key=lambda c: float(c.split()[0]))


def _wide(long: pd.DataFrame, index: str, columns: str, values: str) -> pd.DataFrame:
    m = long.pivot_table(index=index, columns=columns, values=values, aggfunc="first",
                         sort=False, dropna=False)
    m.index.name, m.columns.name = None, None
    return m


def sensitivity_matrix(long: pd.DataFrame, parameter: str = TARGET) -> pd.DataFrame:
    """Sensitivity to ``parameter``, %: one row per design, one column per condition (NaN
    where the reading failed)."""
    rows = long[long.parameter_label == parameter]
    if rows.empty:
        raise ValueError(f"no rows for parameter {parameter!r}; have "
                         f"{sorted(long.parameter_label.unique())}")
    return _wide(rows, "design", "condition", "sensitivity_pct")


def reading_matrix(long: pd.DataFrame) -> pd.DataFrame:
    """The reading of each design (rows) in each condition (columns)."""
    return _wide(long.drop_duplicates(["design", "condition"]), "design", "condition",
                 "reading")


def parameter_bars(long: pd.DataFrame, condition: str) -> pd.DataFrame:
    """Sensitivity, %, of each design (rows, most skin-sensitive first) to each parameter
    (columns) in ``condition``."""
    m = _wide(long[long.condition == condition], "design", "parameter_label", "sensitivity_pct")
    if TARGET in m:
        m = m.sort_values(TARGET, ascending=False, na_position="last", kind="stable")
    return m


def selectivity_points(long: pd.DataFrame, condition: str, target: str = TARGET
                       ) -> pd.DataFrame:
    """Per design in ``condition``: ``S_target_pct``, ``selectivity`` (target sensitivity over
    the largest other one) and ``non_dominated`` (both maximised; NaN never is)."""
    m = _wide(long[long.condition == condition], "design", "parameter_label", "sensitivity_pct")
    if target not in m:
        raise ValueError(f"no {target!r} sensitivity in condition {condition!r}")
    others = m.drop(columns=[target])
    worst = others.max(axis=1, skipna=False) if len(others.columns) else np.nan
    out = pd.DataFrame({"design": m.index, "S_target_pct": m[target].to_numpy(dtype=float),
                        "selectivity": (m[target] / worst).to_numpy(dtype=float)})
    out["non_dominated"] = non_dominated(out[["S_target_pct", "selectivity"]].to_numpy(),
                                         ["maximize", "maximize"])
    return out.reset_index(drop=True)


def rise_curves(table: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Aperture tables: aperture -> its rise (mm) at each pressure level (kPa), from the
    sealed state at zero pressure (``sealed_rise_mm``, the rim's pre-compression; 0 in a
    table without it)."""
    out: dict[str, pd.DataFrame] = {}
    rises = table.drop_duplicates(["aperture", "pressure_kPa"])
    for aperture, g in rises.groupby("aperture", sort=False):
        pts = g[["pressure_kPa", "rise_mm"]].astype(float).sort_values("pressure_kPa")
        sealed = float(g.sealed_rise_mm.iloc[0]) if "sealed_rise_mm" in g else 0.0
        sealed = sealed if math.isfinite(sealed) else 0.0
        out[str(aperture)] = pd.concat([pd.DataFrame({"pressure_kPa": [0.0],
                                                      "rise_mm": [sealed]}),
                                        pts], ignore_index=True)
    return out


def depth_curves(table: pd.DataFrame) -> pd.DataFrame:
    """Aperture sweep tables: how aperture size selects the depth probed. Each stiffness
    parameter's sensitivity against the aperture's equivalent diameter ``sqrt(major_mm *
    minor_mm)`` at the highest and the lowest pressure level: columns ``parameter``,
    ``pressure_kPa``, ``aperture``, ``diameter_mm``, ``sensitivity_pct``, the highest level
    first, then in order of size. Only ``*.E_MPa`` parameters; missing sensitivities
    (failed readings) are left out."""
    cols = ["parameter", "pressure_kPa", "aperture", "diameter_mm", "sensitivity_pct"]
    stiff = table[table.parameter.astype(str).str.endswith(".E_MPa")].dropna(
        subset=["sensitivity_pct"])
    if stiff.empty:
        return pd.DataFrame(columns=cols)
    stiff = stiff.assign(diameter_mm=np.sqrt(stiff.major_mm.astype(float)
                                             * stiff.minor_mm.astype(float)),
                         pressure_kPa=stiff.pressure_kPa.astype(float))
    levels = sorted(stiff.pressure_kPa.unique())
    parts = []
    for level in dict.fromkeys([levels[-1], levels[0]]):
        at = stiff[stiff.pressure_kPa == level]
        for _, g in at.groupby("parameter", sort=False):
            parts.append(g.sort_values("diameter_mm", kind="stable")[cols])
    return pd.concat(parts, ignore_index=True)


def table_counts(table: pd.DataFrame, kind: str) -> dict[str, Any]:
    """Designs, conditions and failed readings, for the page header."""
    key = "aperture" if kind.startswith("aperture") else "design"
    cond = "pressure_kPa" if kind.startswith("aperture") else "scenario"
    failed = int(table["status"].ne("ok").sum()) if "status" in table else int(
        table.get("sensitivity_pct", table[READING[kind][0]]).isna().sum())
    return {"rows": len(table), "designs": int(table[key].nunique()),
            "conditions": int(table[cond].nunique()), "failed": failed}
