"""Input decks: tissuebench's models as CalculiX/Abaqus ``.inp`` files, and a reader of
CalculiX's results (docs/model.md, Input decks).

:func:`model_deck` writes the deck of a solved model; :mod:`physics.deck.calculix` runs it
and reads the ``.dat`` back into the result.json keys.
"""

from __future__ import annotations

from typing import Any

__all__ = ["model_deck"]


def model_deck(model: Any, result: Any) -> str:
    """The deck of ``model`` as ``result`` (its solve) left it: an indentation model
    (axisymmetric or on the 3D forearm) to the result's descent, the suction model to its
    pressure."""
    if getattr(model, "axisymmetric", False):
        from tissuebench.physics.deck.axisym import axisym_deck

        return axisym_deck(model, float(result.descent_mm))
    if hasattr(result, "descent_mm"):
        from tissuebench.physics.deck.indent3d import forearm_indent_deck

        return forearm_indent_deck(model, float(result.descent_mm))
    from tissuebench.physics.deck.solid3d import suction_deck

    return suction_deck(model)
