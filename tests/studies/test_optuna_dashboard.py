"""optuna-dashboard, the real package, serving the tiny real study on 127.0.0.1, through its
HTTP API (``/api/studies``, ``/api/studies/{id}``): ``tissuebench optuna-dashboard`` shows
the metric names, every trial's constraints, and as ``best_trials`` ("Best Trials" card,
"Best Trial" chips) tissuebench's front, which ``study.best_trials`` and ``pareto.csv``
hold too. The plain ``optuna-dashboard`` (0.21) picks its ``best_trials`` ignoring the
constraints: the test pins that difference (docs/cli.md, optuna-dashboard), so that an
upstream fix is noticed."""

from __future__ import annotations

import numpy as np
import optuna
import pandas as pd
import pytest

from tissuebench.dashboards.data import non_dominated
from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.optimisation.results import study_front
from tissuebench.studies.optimisation.spec import spec
from tests.support.optuna_dashboard_server import (
    optuna_dashboard, study_detail, tissuebench_optuna_dashboard,
)

pytestmark = [pytest.mark.fe, pytest.mark.optuna_dashboard]


def test_tissuebench_optuna_dashboard_shows_the_names_constraints_and_front(tiny_study):  # type: ignore[no-untyped-def]
    study = optuna.load_study(study_name=tiny_study.name,
                              storage=st.open_storage(tiny_study.url, create=False))
    s = spec(st.spec_of(study))
    front = set(study_front(study, s))
    assert front == {t.number for t in study.best_trials}
    assert front == set(pd.read_csv(tiny_study.out / "results" / "pareto.csv").trial)
    with tissuebench_optuna_dashboard(tiny_study.url) as base:
        detail = study_detail(base, tiny_study.name)
    with optuna_dashboard(tiny_study.url) as base:
        plain = study_detail(base, tiny_study.name)
    assert detail["objective_names"] == st.metric_names(s) == plain["objective_names"]
    assert detail["objective_names"][0].startswith("robust sensitivity to E_skin")
    trials = [t for t in detail["trials"] if t["state"] == "Complete"]
    by_number = {t.number: t for t in study.trials}
    for t in trials:  # the dashboard's constraints are tissuebench's, in order
        assert t["constraints"] == list(st.constraints_of(by_number[t["number"]]).values())
        assert t["constraints"]
    values = np.array([t["values"] for t in trials], dtype=float)
    ok = np.array([all(g <= 0 for g in t["constraints"]) for t in trials])
    numbers = np.array([t["number"] for t in trials])
    assert not ok.all(), "the tiny study should hold an infeasible trial"
    # The "Best Trials" of tissuebench optuna-dashboard: tissuebench's front.
    assert {t["number"] for t in detail["best_trials"]} == front
    # Its Pareto-front plot (drawn in the browser from the trials and their constraints):
    # feasible trials that no feasible trial dominates.
    assert set(numbers[ok][non_dominated(values[ok], s.directions)]) == front
    # The plain optuna-dashboard: non-dominated among all complete trials, constraints
    # ignored. Should this fail, optuna-dashboard now reads the constraints: update
    # docs/cli.md (optuna-dashboard) and the README, which say it does not.
    blind = set(numbers[non_dominated(values, s.directions)])
    best_plain = {t["number"] for t in plain["best_trials"]}
    assert best_plain == blind != front
    assert best_plain - front <= set(numbers[~ok])
