"""Central differences of a material law in F (the derivative checks of the laws in
physics.solver): of its stress for the tangent, of its energy for the stress."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def fd_dF(f: Callable[[np.ndarray], np.ndarray], F: np.ndarray, h: float) -> np.ndarray:
    """``d f / dF_kL`` of shape ``f(F).shape + (3, 3)`` by central differences of step ``h``
    at ``F`` (..., 3, 3): the tangent ``dP_iJ/dF_kL`` of a stress, the stress of an energy."""
    out = np.empty(np.shape(f(F)) + (3, 3))
    for k in range(3):
        for m in range(3):
            dF = np.zeros((3, 3))
            dF[k, m] = h
            out[..., k, m] = (f(F + dF) - f(F - dF)) / (2.0 * h)
    return out
