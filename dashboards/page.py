"""The self-contained HTML page: one inlined copy of plotly.js, the figures as JSON in one
data block, the page's own script, no network.

Figures are not written as ``pio.to_html`` snippets: the page script plots them all from
the data block, so it knows when every figure is drawn (``document.body.dataset.ready``)
and can switch the per-design figures with ``Plotly.react``.
"""

from __future__ import annotations

import html
import json
from pathlib import Path
from typing import Any

import plotly.graph_objects as go
import plotly.io as pio
from plotly.offline import get_plotlyjs

CSS = """
:root { --ink: #222; --muted: #555; --line: #DDD; --panel: #F7F7F7; --accent: #D55E00; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.45 "Segoe UI", Helvetica, Arial, sans-serif; color: var(--ink); }
header { padding: 14px 22px 10px; border-bottom: 1px solid var(--line); }
h1 { font-size: 21px; margin: 0 0 4px; }
h2 { font-size: 17px; margin: 18px 0 6px; }
h3 { font-size: 16px; margin: 4px 0 6px; }
h4 { font-size: 14px; margin: 12px 0 4px; }
.sub { color: var(--muted); margin: 0; }
.counts { margin: 6px 0 0; font-weight: 600; }
main { padding: 0 22px 30px; }
.legend { display: grid; grid-template-columns: 1fr 1fr; gap: 4px 26px; margin: 10px 0 0;
          padding: 10px 14px; background: var(--panel); border: 1px solid var(--line); }
.legend h4 { margin: 2px 0; } .legend ul { margin: 0; padding-left: 18px; }
.legend li { margin: 1px 0; }
.cols { display: grid; grid-template-columns: minmax(0, 1fr) 430px; gap: 18px;
        align-items: start; }
.grid2 { display: grid; grid-template-columns: minmax(0, 1fr) minmax(0, 1fr); gap: 12px; }
.fig { min-width: 0; border: 1px solid var(--line); margin: 8px 0; }
.panel { padding: 10px 14px; margin-top: 8px; background: var(--panel);
         border: 1px solid var(--line); }
.pad { padding: 14px; font-size: 14px; }
.panel select { width: 100%; font-size: 14px; padding: 4px; margin: 2px 0 8px; }
table { border-collapse: collapse; width: 100%; font-size: 13px; }
th, td { text-align: left; padding: 2px 6px; border-bottom: 1px solid var(--line);
         vertical-align: top; }
td.num, th.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.ok { color: #009E73; font-weight: 700; } .bad { color: var(--accent); font-weight: 700; }
.badge { display: inline-block; padding: 1px 8px; border-radius: 9px; font-size: 12px;
         background: #fff; border: 1px solid var(--ink); }
.note { color: var(--muted); font-size: 12px; }
.drawing img { width: 100%; height: auto; background: #fff; border: 1px solid var(--line); }
button { font-size: 13px; padding: 3px 10px; margin-top: 6px; cursor: pointer; }
@media (max-width: 1150px) { .cols, .grid2, .legend { grid-template-columns: 1fr; }
}
"""


def figure_json(fig: go.Figure) -> Any:
    """The figure as JSON data (plotly's encoder: numpy arrays as base64 typed arrays)."""
    return json.loads(pio.to_json(fig, validate=False))


def script_json(payload: Any) -> str:
    """JSON for a ``<script type="application/json">`` block: ``</`` escaped so no string
    can close the block."""
    return json.dumps(payload, separators=(",", ":"), allow_nan=False,
                      default=_json_default).replace("</", "<\\/")


def _json_default(value: Any) -> Any:
    if hasattr(value, "item"):
        return value.item()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def div(fig_id: str, cls: str = "fig") -> str:
    """An empty figure container that the page script plots into."""
    return f'<div id="{fig_id}" class="{cls}"></div>'


def esc(text: Any) -> str:
    """HTML-escaped text."""
    return html.escape(str(text))


def write_page(out_path: str | Path, title: str, header: str, body: str, payload: Any,
               script: str) -> Path:
    """Write the page: head with plotly.js (once), ``header`` and ``body`` HTML, the data
    block ``tb-data`` and the page ``script``. Returns the path."""
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    parts = [
        "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        '<link rel="icon" href="data:,">', f"<title>{esc(title)}</title>",
        f"<style>{CSS}</style>",
        f'<script type="text/javascript">{get_plotlyjs()}</script>', "</head><body>",
        f"<header>{header}</header>", f"<main>{body}</main>",
        f'<script id="tb-data" type="application/json">{script_json(payload)}</script>',
        f"<script>{script}</script>", "</body></html>",
    ]
    out.write_text("\n".join(parts), encoding="utf-8")
    return out
