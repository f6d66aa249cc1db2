"""Colours, markers and the shared plotly layout of every dashboard figure.

The palette is Okabe-Ito (safe under the common colour-vision deficiencies); trial
categories differ by colour *and* marker shape, so they read in grey print too.
"""

from __future__ import annotations

from typing import Any

import plotly.graph_objects as go

OKABE_ITO = {"black": "#000000", "orange": "#E69F00", "sky_blue": "#56B4E9",
             "green": "#009E73", "yellow": "#F0E442", "blue": "#0072B2",
             "vermillion": "#D55E00", "purple": "#CC79A7"}
GREY = "#8C8C8C"
SERIES = [OKABE_ITO[k] for k in ("blue", "orange", "green", "vermillion", "purple",
                                 "sky_blue", "yellow", "black")]
"""Colours of successive series (objectives, parameters), in order."""

CATEGORY_STYLE: dict[str, dict[str, Any]] = {
    "pareto": {"color": OKABE_ITO["vermillion"], "symbol": "diamond", "size": 11,
               "line": {"color": "#000000", "width": 1}},
    "feasible": {"color": OKABE_ITO["blue"], "symbol": "circle", "size": 7, "opacity": 0.75,
                 "line": {"color": "#FFFFFF", "width": 0.5}},
    "infeasible": {"color": GREY, "symbol": "x", "size": 7, "opacity": 0.8},
    "screened": {"color": OKABE_ITO["sky_blue"], "symbol": "circle-open", "size": 7,
                 "opacity": 0.8, "line": {"width": 1.5}},
}
REFERENCE_STYLE: dict[str, Any] = {"color": OKABE_ITO["black"], "symbol": "star", "size": 16,
                                   "line": {"color": "#FFFFFF", "width": 1}}
"""The reference design (the as-built device) on every front: a black star."""
REFERENCE_COLOUR = "#444444"
"""The reference design's line on the parallel coordinates and its bars in the tornado."""
RANK_COLOURS = ("#D55E00", "#E69F00", "#F0E442", "#8FD175", "#009E73", "#2A9D8F", "#56B4E9",
                "#0072B2", "#3B4B9B", "#6A3D9A")
"""Pareto rank 1 (the front), 2, ... :data:`dashboards.data.RANK_CAP` and beyond, from the
front's vermillion to violet (ordered in hue and lightness, readable in grey print)."""
INFEASIBLE_LINE = "#C8C8C8"
"""Infeasible trials on the parallel coordinates: light grey, under the feasible ones."""
SELECTED_STYLE: dict[str, Any] = {"color": "#000000", "symbol": "circle-open", "size": 22,
                                  "line": {"width": 2.5}}
"""The ring around the selected design (an open symbol takes its colour from ``color``)."""
FACTOR_COLOURS = {0.5: OKABE_ITO["sky_blue"], 2.0: OKABE_ITO["orange"]}
FRICTION_COLOUR = OKABE_ITO["green"]
"""The tornado's friction bar (the reading at another friction coefficient)."""
HEAT_SCALE = "Cividis"
"""Sequential colour scale of the heatmaps (perceptually uniform, colour-blind safe)."""

FONT = {"family": "Segoe UI, Helvetica, Arial, sans-serif", "size": 13, "color": "#222"}
TEMPLATE = go.layout.Template(layout={
    "font": FONT, "paper_bgcolor": "#FFFFFF", "plot_bgcolor": "#FFFFFF",
    "colorway": SERIES, "hoverlabel": {"font": {"size": 12}, "align": "left"},
    "xaxis": {"gridcolor": "#E5E5E5", "zerolinecolor": "#BBBBBB", "linecolor": "#444",
              "showline": True, "ticks": "outside", "automargin": True},
    "yaxis": {"gridcolor": "#E5E5E5", "zerolinecolor": "#BBBBBB", "linecolor": "#444",
              "showline": True, "ticks": "outside", "automargin": True},
    "legend": {"bgcolor": "rgba(255,255,255,0.85)", "bordercolor": "#CCC", "borderwidth": 1},
})
"""A small explicit template: plotly's default one would be copied into every figure."""


def base_layout(title: str, height: int = 420, legend_below: bool = False,
                **extra: Any) -> dict[str, Any]:
    """Layout shared by the figures: the template, a left title, margins that fit a
    laptop-width column; ``legend_below`` puts a horizontal legend under the x-axis title."""
    margin = {"l": 70, "r": 20, "t": 50, "b": 115 if legend_below else 60}
    layout: dict[str, Any] = {"template": TEMPLATE, "height": height,
                              "title": {"text": title, "x": 0.01, "xanchor": "left",
                                        "font": {"size": 15}},
                              "margin": margin}
    if legend_below:  # 62 px below the plot area clears the tick labels and axis title
        plot_px = height - margin["t"] - margin["b"]
        layout["legend"] = {"orientation": "h", "x": 0, "xanchor": "left", "yanchor": "top",
                            "y": -62 / max(plot_px, 100)}
    layout.update(extra)
    return layout


def swatch(colour: str, text: str, mark: str = "\u25a0") -> str:
    """A coloured mark and its text, for annotations that act as a legend."""
    return f"<span style='color:{colour}'>{mark}</span> {text}"
