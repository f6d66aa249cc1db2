"""studies: the questions tissuebench asks of many designs, and the command line.

* :mod:`studies.engine`: mesh groups, the per-device group runners, the worker pool and
  the result cache;
* :mod:`studies.devices`: one adapter per device kind (what the engine, the optimiser,
  the results and the CLI need to know of it);
* :mod:`studies.optimisation`: optuna studies of a probe design (optuna lives there and
  nowhere else);
* :mod:`studies.cli`: the console script ``tissuebench`` (not imported here, so that
  light imports of study modules stay light);
* the study scripts :mod:`studies.design_grid`, :mod:`studies.parameter_table` and
  :mod:`studies.aperture_sweep`, each with ``main(config)``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.studies.engine import (
        MeshGroup, ResultCache, Variant, evaluate_groups, reading_key,
    )

__all__ = ["MeshGroup", "ResultCache", "Variant", "evaluate_groups", "reading_key"]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
