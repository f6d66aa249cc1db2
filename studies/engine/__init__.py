"""Evaluate many readings efficiently: one mesh per thickness scenario, warm starts, an
on-disk cache and worker processes.

The unit of work is a :class:`MeshGroup` (:mod:`studies.engine.groups`): one design on
one set of layer thicknesses, with a list of material variants (the reference first, then
e.g. the 50 %/200 % perturbations). A group builds its mesh, bases and sparsity pattern
once, solves the reference from zero, and starts every indentation variant from the
reference's converged state (:mod:`studies.engine.indentation`; suction variants are
solved cold, :mod:`studies.engine.suction`). Each reading is looked up in, and written
to, a :class:`ResultCache` (:mod:`studies.engine.cache`) as soon as it exists, so a
killed study loses at most the solve in progress.

Scenario warm starts (:attr:`MeshGroup.warm_from`, :func:`scenario_warm_starts`): the
reference of a thickness scenario can start from the converged reading of the same
design on a hub scenario's mesh (``physics.indentation.warm_start``). The hub is solved
from the unloaded state first (once, whoever needs it), its state kept beside the cache;
each reference's state is kept too, so a resumed group reads its variants without
solving its reference again.

Groups run in worker processes (:func:`evaluate_groups`, :mod:`studies.engine.pool`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

if TYPE_CHECKING:
    from tissuebench.studies.engine.cache import (
        SOURCES, ResultCache, code_fingerprint, known_fingerprints, reading_key,
        seed_fingerprints, settings_dict, source_code_hash, source_files,
    )
    from tissuebench.studies.engine.groups import (
        FOREARM_INDENTATION, FOREARM_KINDS, FRICTION_LEVELS, FRICTION_PARAMETER,
        INDENTATION, INDENTATION_KINDS, MODEL_KINDS, READING_UNITS, SUCTION, TORNADO_FRICTION,
        MeshGroup, Variant, friction_settings, perturbations, scenario_warm_starts,
        tornado_friction,
    )
    from tissuebench.studies.engine.indentation import hub_state, run_indentation_group
    from tissuebench.studies.engine.pool import default_workers, evaluate_groups, run_group
    from tissuebench.studies.engine.rows import cached_rows, flush_say, reading_keys
    from tissuebench.studies.engine.suction import run_suction_group

__all__ = [
    "FOREARM_INDENTATION", "FOREARM_KINDS", "FRICTION_LEVELS",
    "FRICTION_PARAMETER", "INDENTATION", "INDENTATION_KINDS", "MODEL_KINDS",
    "READING_UNITS", "SOURCES", "SUCTION", "TORNADO_FRICTION", "MeshGroup", "ResultCache",
    "Variant", "cached_rows", "code_fingerprint", "default_workers", "evaluate_groups",
    "flush_say", "friction_settings", "tornado_friction",
    "hub_state", "known_fingerprints", "perturbations", "reading_key", "reading_keys",
    "run_group", "run_indentation_group", "run_suction_group", "scenario_warm_starts",
    "seed_fingerprints", "settings_dict", "source_code_hash", "source_files",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
