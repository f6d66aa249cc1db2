"""dashboards: plotly views of stored study results (read-only; nothing flows back up).

A study's stored answers arrive as a :class:`StudyBundle` (written by ``studies/``);
:func:`render_study_html` writes its offline dashboard, :func:`render_table_html` the page
of a design-grid or aperture-sweep study table. Data builders (:mod:`dashboards.data`,
:mod:`dashboards.design_data`, :mod:`dashboards.tables`) are pure and tested on data; the
figure builders only draw what they return.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.dashboards.bundle import StudyBundle, load_bundle, save_bundle
    from tissuebench.dashboards.data import non_dominated
    from tissuebench.dashboards.report import render_study_html
    from tissuebench.dashboards.table_report import render_table_html
    from tissuebench.dashboards.tables import KINDS as TABLE_KINDS
    from tissuebench.dashboards.tables import detect_kind

__all__ = ["StudyBundle", "TABLE_KINDS", "detect_kind", "load_bundle", "non_dominated",
           "render_study_html", "render_table_html", "save_bundle"]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
