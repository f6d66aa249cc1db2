"""Figure builders of one design's views, from :mod:`dashboards.design_data`: sensitivity
tornado, thickness-robustness heatmap, reading curve. The study-table pages reuse them
(heatmap of design x scenario, tornado-like bars, curves per aperture).

Titles passed in are plotly text (a caller escapes the labels it puts in them with
:func:`dashboards.data.plain`); the labels taken from the data (parameter, scenario,
design and curve names, the matrices' rows and columns) are escaped here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
import pandas as pd
import plotly.graph_objects as go

from tissuebench.dashboards.data import plain, unit_text
from tissuebench.dashboards.style import (
    FACTOR_COLOURS, FRICTION_COLOUR, GREY, HEAT_SCALE, OKABE_ITO, SERIES, base_layout,
)


def _factor_name(factor: float) -> str:
    return f"parameter at {100 * factor:.0f} %"


def tornado_figure(order: pd.DataFrame, title: str,
                   x_title: str = "Change of the reading (%)",
                   reference_rows: int = 0) -> go.Figure:
    """Horizontal bars of the reading's change when each parameter is scaled (one trace per
    factor column ``x<factor>``), the most sensitive parameter on top; each tick label
    carries its sensitivity ``S``. The last ``reference_rows`` rows (the reference
    design's bar pair) are drawn as traces of their own, hatched in the same colours."""
    labels = [plain(f"{r.parameter_label}  S = {r.sensitivity_pct:.3g} %")
              for r in order.itertuples()]
    fig = go.Figure()
    split = len(order) - reference_rows
    for col in [c for c in order.columns if c.startswith(("x", "mu"))]:
        friction = col.startswith("mu")
        f = float(col[2:] if friction else col[1:])
        colour = FRICTION_COLOUR if friction else FACTOR_COLOURS.get(f, GREY)
        x = order[col].astype(float).tolist()
        for rows, ref in ((slice(0, split), False), (slice(split, None), True)):
            if not labels[rows] or all(math.isnan(v) for v in x[rows]):
                continue
            name = ("reference, " if ref else "") + (f"friction coefficient {f:g}" if friction
                                                     else _factor_name(f))
            fig.add_trace(go.Bar(y=labels[rows], x=x[rows], orientation="h", name=name,
                                 marker={"color": colour,
                                         "pattern": {"shape": "/" if ref else ""},
                                         "line": {"color": "#444" if ref else colour,
                                                  "width": 1}},
                                 hovertemplate="%{y}<br>%{x:.3g} %<extra>" + name
                                               + "</extra>"))
    fig.update_layout(**base_layout(title, height=190 + 34 * max(len(order), 3),
                                    barmode="overlay", legend_below=True),
                      xaxis_title=x_title,
                      yaxis={"autorange": "reversed", "title": None})
    fig.add_vline(x=0, line_color="#444", line_width=1)
    return fig


def heatmap_figure(matrix: pd.DataFrame, title: str, z_title: str,
                   x_title: str = "Tissue parameter", y_title: str = "Thickness scenario",
                   digits: int = 3, nan_text: str = "failed") -> go.Figure:
    """A labelled heatmap of ``matrix`` (rows on the y axis, columns on x), each cell's
    value written in it, ``nan_text`` in the cells without one."""
    z = matrix.astype(float).to_numpy()
    xs, ys = [plain(c) for c in matrix.columns], [plain(i) for i in matrix.index]
    fig = go.Figure(go.Heatmap(z=z.tolist(), x=xs, y=ys, colorscale=HEAT_SCALE,
                               texttemplate=f"%{{z:.{digits}g}}", textfont={"size": 12},
                               colorbar={"title": {"text": z_title, "side": "right"},
                                         "thickness": 14},
                               hovertemplate="%{y}<br>%{x}: %{z:.4g}<extra></extra>"))
    fig.update_layout(**base_layout(title, height=160 + 30 * max(len(matrix), 4)),
                      xaxis_title=x_title, yaxis_title=y_title,
                      yaxis={"autorange": "reversed", "type": "category"},
                      xaxis={"type": "category", "side": "bottom", "tickangle": 0})
    for i, row in enumerate(ys):
        for j, col in enumerate(xs):
            if not np.isfinite(z[i, j]):
                fig.add_annotation(x=col, y=row, text=nan_text, showarrow=False,
                                   font={"color": "#666", "size": 11})
    return fig


def context_trace(curves: Mapping[str, pd.DataFrame], x: str, y: str,
                  name: str = "other Pareto designs") -> go.Scatter:
    """Every curve of ``curves`` as one thin grey trace (curves separated by gaps)."""
    xs: list[float | None] = []
    ys: list[float | None] = []
    for df in curves.values():
        xs += df[x].astype(float).tolist() + [None]
        ys += df[y].astype(float).tolist() + [None]
    return go.Scatter(x=xs, y=ys, mode="lines", name=name, hoverinfo="skip",
                      line={"color": "#BBBBBB", "width": 1})


def curve_figure(curves: Mapping[str, pd.DataFrame], x: str, y: str, x_title: str,
                 y_title: str, title: str, context: go.Scatter | None = None) -> go.Figure:
    """Loading curves: one coloured line with markers per entry of ``curves`` (name ->
    frame with columns ``x``, ``y``), over an optional grey ``context`` trace."""
    fig = go.Figure([context] if context is not None else [])
    for k, (name, df) in enumerate(curves.items()):
        colour = OKABE_ITO["vermillion"] if len(curves) == 1 else SERIES[k % len(SERIES)]
        fig.add_trace(go.Scatter(x=df[x].astype(float).tolist(), y=df[y].astype(float).tolist(),
                                 mode="lines+markers", name=plain(name),
                                 line={"color": colour, "width": 2.5}, marker={"size": 5},
                                 hovertemplate=f"{x_title}: %{{x:.4g}}<br>{y_title}: "
                                               "%{y:.4g}<extra>" + plain(name) + "</extra>"))
    fig.update_layout(**base_layout(title, height=460, legend_below=True),
                      xaxis_title=x_title, yaxis_title=y_title)
    fig.update_xaxes(rangemode="tozero")
    fig.update_yaxes(rangemode="tozero")
    return fig


def depth_figure(curves: pd.DataFrame) -> go.Figure:
    """Sensitivity against aperture size (:func:`dashboards.tables.depth_curves`), log-log:
    one colour per parameter, solid at the highest pressure level and dashed at the
    lowest, the aperture's name in the hover."""
    fig = go.Figure()
    levels = sorted(curves.pressure_kPa.unique(), reverse=True)
    params = list(dict.fromkeys(curves.parameter))
    for (p, level), g in curves.groupby(["parameter", "pressure_kPa"], sort=False):
        colour = SERIES[params.index(p) % len(SERIES)]
        dash = "solid" if level == levels[0] else "dash"
        name = plain(f"{p}, {level:g} kPa")
        fig.add_trace(go.Scatter(
            x=g.diameter_mm.tolist(), y=g.sensitivity_pct.tolist(), mode="lines+markers",
            name=name, customdata=[plain(a) for a in g.aperture],
            line={"color": colour, "width": 2.5, "dash": dash}, marker={"size": 6},
            hovertemplate="%{customdata}<br>diameter %{x:.3g} mm<br>S %{y:.3g} %<extra>"
                          f"{name}</extra>"))
    fig.update_layout(**base_layout("Depth probed: each layer's stiffness sensitivity against "
                                    "aperture size", height=480, legend_below=True),
                      xaxis_title="Aperture, equivalent diameter sqrt(major x minor) (mm)",
                      yaxis_title="Sensitivity S (%)")
    fig.update_xaxes(type="log")
    fig.update_yaxes(type="log")
    return fig


def missing_figure(text: str, height: int = 300) -> go.Figure:
    """An empty figure that says what is missing."""
    fig = go.Figure()
    fig.update_layout(**base_layout("", height=height), xaxis={"visible": False},
                      yaxis={"visible": False})
    fig.add_annotation(text=text, showarrow=False, xref="paper", yref="paper", x=0.5, y=0.5)
    return fig


def grouped_bars_figure(matrix: pd.DataFrame, title: str, x_title: str,
                        unit: str = "%") -> go.Figure:
    """Horizontal grouped bars: one bar group per row of ``matrix`` (top to bottom in row
    order), one series per column."""
    fig = go.Figure()
    rows = [plain(i) for i in matrix.index]
    for k, col in enumerate(matrix.columns):
        fig.add_trace(go.Bar(y=rows, x=matrix[col].astype(float).tolist(), orientation="h",
                             name=plain(col), marker_color=SERIES[k % len(SERIES)],
                             hovertemplate=f"%{{y}}<br>{plain(col)}: %{{x:.3g}} "
                                           f"{plain(unit_text(unit))}<extra></extra>"))
    height = 230 + 11 * len(matrix) * max(1, len(matrix.columns))
    fig.update_layout(**base_layout(title, height=height, barmode="group", legend_below=True),
                      xaxis_title=x_title, yaxis={"autorange": "reversed", "title": None})
    return fig
