"""Design optimisation with optuna: what a study asks (:mod:`~studies.optimisation.spec`),
the design space (:mod:`~studies.optimisation.searchspace`), reproducible sampling
(:mod:`~studies.optimisation.sampling`), where a study lives and its trial queue
(:mod:`~studies.optimisation.storage`), the objectives and constraints
(:mod:`~studies.optimisation.objectives`), one design's evaluation
(:mod:`~studies.optimisation.evaluation`), the launcher and workers
(:mod:`~studies.optimisation.launcher`) and the results (:mod:`~studies.optimisation.results`).

optuna is imported here and in no other package of tissuebench.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tissuebench._lazy import attach

# Imported now: the function ``spec`` shares its name with its module, which importing
# the module would otherwise put in its place here (the module is light: no optuna).
from tissuebench.studies.optimisation.spec import (
    DEFAULT_SPEC, OBJECTIVES, QUESTION_KEYS, StudySpec, spec,
)

if TYPE_CHECKING:
    from tissuebench.studies.optimisation.evaluation import (
        EvaluationFailed, design_details, evaluate_design, sensitivities,
    )
    from tissuebench.studies.optimisation.launcher import (
        feasible, optimise, pareto_numbers, run_trial, run_worker,
    )
    from tissuebench.studies.optimisation.objectives import (
        CONSTRAINT_WORDS, ScenarioReading, constraint_values, describe_objectives, non_dominated,
        objective_values, signed_for_minimisation,
    )
    from tissuebench.studies.optimisation.results import (
        bundle_meta, export_trials, study_bundle, trials_table, write_results,
    )
    from tissuebench.studies.optimisation.sampling import make_sampler, sampling_study
    from tissuebench.studies.optimisation.searchspace import suggest

__all__ = [
    "CONSTRAINT_WORDS", "DEFAULT_SPEC", "OBJECTIVES", "QUESTION_KEYS", "EvaluationFailed",
    "ScenarioReading", "StudySpec", "bundle_meta", "constraint_values", "describe_objectives",
    "design_details", "evaluate_design", "export_trials", "feasible", "make_sampler",
    "non_dominated", "objective_values", "optimise", "pareto_numbers", "run_trial",
    "run_worker", "sampling_study", "sensitivities",
    "signed_for_minimisation", "spec", "study_bundle", "suggest", "trials_table",
    "write_results",
]

if not TYPE_CHECKING:
    __getattr__, __dir__ = attach(__name__, __file__)
