"""designspace: the vocabulary of tissuebench designs, as validated frozen values.

Devices (:class:`IndenterDesign`, :class:`SuctionHeadDesign`), tissues
(:class:`TissueStack`), forearms (:class:`ForearmGeometry`) and thickness scenarios, their
search bounds, presets, JSON round trip, content hashes and dimension tables. Units: mm,
N, MPa.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.suction import SuctionHeadDesign

if TYPE_CHECKING:
    from tissuebench.designspace import presets, units
    from tissuebench.designspace.bounds import Bound, bound_by_name
    from tissuebench.designspace.dimensions import dimension_table
    from tissuebench.designspace.errors import DesignError
    from tissuebench.designspace.forearm import ForearmGeometry
    from tissuebench.designspace.indenter import (
        INDENTER_BOUNDS, INDENTER_RATIO_BOUNDS, SENSING_FACES, TIP_FAMILIES, CornerTip,
        OvalTip, SphereTip, Tip, corner_from_ratio, oval_from_ratio, tip_height_mm,
    )
    from tissuebench.designspace.scenario import NOMINAL, ThicknessScenario, published_grid
    from tissuebench.designspace.serial import (
        content_hash, from_dict, from_json, load, to_dict, to_json,
    )
    from tissuebench.designspace.suction import SUCTION_BOUNDS, SUCTION_RATIO_BOUNDS
    from tissuebench.designspace.vocabulary import DEVICE_WORDS, DEVICES, TARGETS
    from tissuebench.designspace.tissue import (
        LAYER_NAMES, TISSUE_BOUNDS, TISSUE_PARAMETERS, Layer, TissueStack,
    )

DeviceDesign = IndenterDesign | SuctionHeadDesign
"""A design of either device (the union the studies pass around)."""

__all__ = [
    "Bound", "CornerTip", "DEVICES", "DEVICE_WORDS", "DesignError", "DeviceDesign", "ForearmGeometry", "INDENTER_BOUNDS",
    "INDENTER_RATIO_BOUNDS", "IndenterDesign", "LAYER_NAMES", "Layer", "NOMINAL", "OvalTip",
    "SENSING_FACES", "SUCTION_BOUNDS", "SUCTION_RATIO_BOUNDS", "SphereTip", "SuctionHeadDesign",
    "TARGETS", "TIP_FAMILIES", "TISSUE_BOUNDS", "TISSUE_PARAMETERS", "ThicknessScenario", "Tip",
    "TissueStack", "bound_by_name", "content_hash", "corner_from_ratio", "dimension_table",
    "from_dict", "from_json", "load", "oval_from_ratio", "presets", "published_grid", "tip_height_mm",
    "to_dict", "to_json", "units",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
