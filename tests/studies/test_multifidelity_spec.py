"""Multi-fidelity studies without finite elements: the spec's ``fidelity`` and ``confirm``
keys, the candidates for confirmation, the confirmed front, the agreement tables, and a
failed confirmation recorded on its trial while the study goes on."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import optuna
import pandas as pd
import pytest
from optuna.trial import TrialState

from tissuebench.studies.optimisation import fidelity as fd
from tissuebench.studies.optimisation import launcher
from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.optimisation.evaluation import EvaluationFailed
from tissuebench.studies.optimisation.objectives import ScenarioReading
from tissuebench.studies.optimisation.sampling import make_sampler
from tissuebench.studies.optimisation.spec import DEFAULT_SPEC, QUESTION_KEYS, spec

SUCTION = {"device": "suction", "sensitivity": "finite", "tissue": "suction-3d"}


def test_the_confirming_model_defaults_per_device_and_is_stored_resolved() -> None:
    assert spec()["fidelity"] == "single" and spec()["confirm"] == DEFAULT_SPEC["confirm"]
    meter = spec({"fidelity": "multi"})
    assert meter["confirm"]["model"] == "forearm3d" and meter["confirm"]["mesh"] == "default"
    head = spec({**SUCTION, "fidelity": "multi"})
    assert head["confirm"]["model"] == "forearm3d"
    # the stored spec validates to itself: a worker or a resume reads the same question
    assert spec(meter.data).data == meter.data
    assert {"fidelity", "confirm"} <= set(QUESTION_KEYS)


def test_a_resumed_study_keeps_its_confirming_model(tmp_path: Any) -> None:
    storage = st.open_storage(f"sqlite:///{tmp_path / 'q.db'}")
    st.create_or_load(spec({"name": "q", "fidelity": "multi"}), storage)
    with pytest.raises(ValueError, match=r"exists with confirm = .*'forearm3d'"):
        st.create_or_load(spec({"name": "q", "fidelity": "multi",
                                "confirm": {"model": "axisym"}}), storage)
    with pytest.raises(ValueError, match="exists with fidelity = 'multi', not 'single'"):
        st.create_or_load(spec({"name": "q"}), storage)


def test_a_study_stored_before_the_fidelity_keys_resumes_as_single_fidelity(tmp_path: Any
                                                                            ) -> None:
    storage = st.open_storage(f"sqlite:///{tmp_path / 'old.db'}")
    old = {k: v for k, v in spec({"name": "old"}).data.items()
           if k not in ("fidelity", "confirm")}
    study = optuna.create_study(study_name="old", storage=storage,
                                directions=["maximize", "maximize", "minimize"])
    study.set_user_attr(st.SPEC_ATTR, old)
    assert st.create_or_load(spec({"name": "old"}), storage).study_name == "old"
    with pytest.raises(ValueError, match="exists with fidelity = 'single', not 'multi'"):
        st.create_or_load(spec({"name": "old", "fidelity": "multi"}), storage)


def test_candidates_within_the_slack_of_the_front() -> None:
    dirs = ["maximize", "minimize"]
    pts = [[1.0, 1.0], [0.99, 1.005], [0.9, 1.1], [1.0, 1.0], [2.0, 3.0]]
    assert fd.candidates(pts, dirs).tolist() == [True, False, False, True, True]
    # 2 % slack: [0.99, 1.005] improved to [1.0098, 0.9849] is no longer beaten by
    # [1, 1]; [0.9, 1.1] (10 % worse in both) still is.
    assert fd.candidates(pts, dirs, 0.02).tolist() == [True, True, False, True, True]
    assert fd.candidates(pts, dirs, 1.0).all()
    assert fd.candidates([], dirs).tolist() == []


def _record(values: tuple[float, float], g: float, fidelity: str = fd.CONFIRMED
            ) -> dict[str, Any]:
    return {**fd.blank_record(), fd.FIDELITY_ATTR: fidelity,
            "confirmed_robust_sensitivity": values[0], "confirmed_selectivity": values[1],
            "confirmed_constraints": {"load_cell": g}}


def test_the_front_is_the_non_dominated_feasible_confirmed_trials() -> None:
    s = spec({"objectives": ["robust_sensitivity", "selectivity"], "fidelity": "multi"})
    records = {0: _record((0.5, 2.0), -0.1), 1: _record((0.6, 1.0), -0.1),
               2: _record((0.9, 9.0), 0.2),  # best, but infeasible on the accurate model
               3: _record((0.4, 1.5), -0.1),  # dominated by trial 0
               4: {**_record((0.95, 9.5), -0.1), fd.FIDELITY_ATTR: fd.SCREENED},
               5: _record((0.5, 2.0), -0.5)}  # equal to trial 0: both kept
    assert fd.confirmed_front(records, s) == [0, 1, 5]
    assert fd.confirmed_front({}, s) == []


def test_fidelity_tables_by_hand() -> None:
    objectives = [{"column": "a_ratio", "label": "a", "unit": "1", "direction": "maximize"},
                  {"column": "b_pct", "label": "b", "unit": "%", "direction": "minimize"}]
    table = pd.DataFrame({
        "trial": [0, 1, 2, 3], "design_label": ["p", "q", "r", "s"],
        "pareto": [True, False, True, False],
        "fidelity": ["confirmed", "confirmed", "confirmed", "screened"],
        "a_ratio": [1.0, 2.0, 3.0, 9.0], "confirmed_a_ratio": [1.1, 2.4, 2.7, math.nan],
        "b_pct": [5.0, 4.0, 1.0, 0.0], "confirmed_b_pct": [5.0, 5.0, 0.0, math.nan]})
    rows, agree = fd.fidelity_tables(table, objectives)
    assert rows.trial.tolist() == [0, 1, 2]
    assert rows.diff_a_ratio.tolist() == pytest.approx([0.1, 0.4, -0.3])
    assert rows.rel_diff_a_ratio_pct.tolist() == pytest.approx(
        [100 * 0.1 / 1.1, 100 * 0.4 / 2.4, -100 * 0.3 / 2.7])
    assert math.isnan(rows.rel_diff_b_pct_pct.iloc[2])  # confirmed 0: no relative difference
    a, b = agree.set_index("objective").loc["a_ratio"], agree.set_index("objective").loc["b_pct"]
    assert a.spearman_rho == pytest.approx(1.0) and a.n_designs == 3
    assert a.max_abs_diff == pytest.approx(0.4) and a.max_rel_diff_pct == pytest.approx(
        100 * 0.4 / 2.4)
    # ranks (3, 2, 1) against (2.5, 2.5, 1): rho = 0.866
    assert b.spearman_rho == pytest.approx(math.sqrt(3) / 2) and b.unit == "%"
    assert b.max_abs_diff == pytest.approx(1.0) and b.max_rel_diff_pct == pytest.approx(20.0)
    empty_rows, empty = fd.fidelity_tables(table.assign(fidelity="screened"), objectives)
    assert len(empty_rows) == 0 and empty.n_designs.tolist() == [0, 0]
    assert np.isnan(empty.spearman_rho).all()


def _answers(scale: float) -> tuple[list[ScenarioReading], pd.DataFrame, dict[str, int]]:
    sens = {"skin.E_MPa": 0.5 * scale, "adipose.E_MPa": 0.1, "muscle.E_MPa": 0.05}
    answers = [ScenarioReading("nominal", 0.3, sens, 0.2),
               ScenarioReading("skin50", 0.25, sens, 0.3)]
    table = pd.DataFrame([{"scenario": a.scenario, "reading": a.reading, "parameter": p,
                           "sensitivity": v, "note": ""}
                          for a in answers for p, v in a.sensitivity.items()])
    return answers, table, {"computed": 2, "cached": 0}


def test_a_failed_confirmation_is_recorded_and_the_study_goes_on(
        monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[bool] = []

    def evaluate(spec: Any, design: Any, say: Any = None, confirm: bool = False) -> Any:
        calls.append(confirm)
        if confirm and len(calls) == 2:
            raise EvaluationFailed("1 of 2 readings failed; first: scenario skin50, "
                                   "reference: SolverDivergence", {"computed": 1, "cached": 0})
        return _answers(1.0 + 0.1 * len(calls))

    monkeypatch.setattr(launcher, "evaluate_design", evaluate)
    monkeypatch.setattr(fd, "evaluate_design", evaluate)
    # every design feasible (no pin length limit; the fake readings meet the others)
    s = spec({"name": "fails", "fidelity": "multi", "trials": 2,
              "constraints": {"min_pin_length_mm": 0.0}, "confirm": {"front_slack": 1.0}})
    study = st.create_or_load(s, optuna.storages.InMemoryStorage())
    study.sampler = make_sampler(s)
    st.top_up(study, 2)
    for _ in range(2):
        trial = st.take_ticket(study)
        assert trial is not None
        assert launcher.run_trial(study, trial, s) == TrialState.COMPLETE
    assert calls == [False, True, False, True]
    assert [t.state for t in study.get_trials()] == [TrialState.COMPLETE] * 2
    first, second = (fd.record_of(n, study.user_attrs) for n in (0, 1))
    assert first is not None and second is not None
    assert first["fidelity"] == fd.SCREENED
    assert first["confirm_fail_reason"].startswith("EvaluationFailed: 1 of 2")
    assert first["confirm_readings_computed"] == 1
    assert first["confirmed_robust_sensitivity"] is None
    assert second["fidelity"] == fd.CONFIRMED and second["confirm_fail_reason"] == ""
    assert second["confirmed_robust_sensitivity"] == pytest.approx(0.5 * 1.4)
    # optuna keeps the screened value
    assert study.get_trials()[1].values[0] == pytest.approx(0.5 * 1.3)


def test_the_adapters_confirming_groups_and_settings() -> None:
    import dataclasses

    from tissuebench.designspace import presets
    from tissuebench.designspace.scenario import ThicknessScenario
    from tissuebench.physics.indentation.forearm3d import (
        FOREARM_INDENT_MESHES, ForearmIndentationSettings,
    )
    from tissuebench.studies.devices import INDENTER, SUCTION_HEAD
    from tissuebench.studies.engine import FOREARM_INDENTATION, INDENTATION, SUCTION

    thin = ThicknessScenario(0.5, 2.0, 1.0, name="thin")
    arm = dataclasses.replace(presets.forearm("forearm-nominal"), length_mm=60.0)
    tissue = presets.tissue("indent-3d")
    names = ("skin.E_MPa", "adipose.E_MPa", "muscle.E_MPa")
    meter = INDENTER.study_group(tissue, presets.device("stiffness-meter"), thin, names,
                                 False, True, {"scenario": "thin"})
    on_arm = INDENTER.confirm_group(meter, thin, "forearm3d", arm)
    assert meter.model == INDENTATION and on_arm.model == FOREARM_INDENTATION
    assert on_arm.forearm == thin.apply_forearm(arm) and on_arm.local == meter.local
    assert on_arm.reference == meter.reference and on_arm.labels == meter.labels
    assert INDENTER.confirm_group(meter, thin, "axisym", arm) is meter
    assert INDENTER.confirm_settings("forearm3d", "coarse") == ForearmIndentationSettings(
        mesh=FOREARM_INDENT_MESHES["coarse"])
    assert INDENTER.confirm_settings("axisym", "default") == INDENTER.solver_settings("default")
    head = SUCTION_HEAD.study_group(presets.tissue("suction-3d"),
                                    presets.device("lymphatouch-head"), thin, names, True,
                                    False, {})
    confirmed = SUCTION_HEAD.confirm_group(head, thin, "forearm3d", arm)
    assert head.model == confirmed.model == SUCTION and confirmed.forearm == \
        thin.apply_forearm(arm) != head.forearm
    assert confirmed.variants == head.variants
    assert SUCTION_HEAD.confirm_settings("forearm3d", "coarse") == \
        SUCTION_HEAD.solver_settings("coarse")


def test_the_example_multi_fidelity_study_is_valid() -> None:
    import tomllib

    from tests.support.study_fixture import REPO

    path = REPO / "examples" / "multi-fidelity-skin-indenter.toml"
    s = spec(tomllib.loads(path.read_text(encoding="utf-8")))
    assert s["fidelity"] == "multi" and s["confirm"]["model"] == "forearm3d"
    assert s["tissue"] == "indent-3d" and s["confirm"]["forearm_length_mm"] == 0.0
