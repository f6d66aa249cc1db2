"""2D engineering drawings of the devices as SVG text (to scale, hand-written SVG).

Sheets are ISO A4 landscape in paper millimetres (``viewBox`` 297 x 210): outlines
0.5 mm, thin lines 0.25 mm, dimension text 3.5 mm, unidirectional (all text horizontal),
closed filled arrowheads, section hatching at 45 degrees with adjacent parts hatched the
opposite way. The indenter sheet carries a full axial section of pin, inner rod and
plate, an enlarged detail of the pin tip and a title block; the suction sheet a plan view
of the rim face and a section across the forearm showing the saddle.

Profiles come from :mod:`tissuebench.meshing.profile` segment by segment (arcs as SVG arcs), so the
drawing is exactly the geometry that the STEP solids and the contact model use.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.meshing.drawing.indenter import indenter_drawing_svg
    from tissuebench.meshing.drawing.sheet import Sheet, chain_path
    from tissuebench.meshing.drawing.suction import suction_drawing_svg

__all__ = ["Sheet", "chain_path", "indenter_drawing_svg", "suction_drawing_svg"]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
