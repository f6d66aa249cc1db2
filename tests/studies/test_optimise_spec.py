"""Study spec, search space, objectives and the ticket queue (no finite elements)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import optuna
import pytest
from optuna.trial import TrialState

from tissuebench.designspace.indenter import CornerTip, OvalTip, SphereTip
from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.optimisation.objectives import (
    ObjectiveUndefined, ScenarioReading, aggregate, constraint_values, describe_objectives,
    non_dominated, objective_values, signed_for_minimisation,
)
from tissuebench.studies.optimisation.spec import DEFAULT_SPEC, spec
from tissuebench.studies.devices import seal_half_angle_deg
from tissuebench.studies.optimisation.searchspace import suggest


@pytest.mark.parametrize("config, field", [
    ({"device": "stapler"}, "device"),
    ({"target": "bone"}, "target"),
    ({"objectives": []}, "objectives"),
    ({"objectives": ["selectivity", "selectivity"]}, "objectives"),
    ({"objectives": ["speed"]}, "objectives"),
    ({"robust": "best"}, "robust"),
    ({"quantile": 0.9}, "quantile"),
    ({"sampler": "grid"}, "sampler"),
    ({"bounds": {"pin_diameter_mm": [0.5, 3.0]}}, "bounds.pin_diameter_mm"),
    ({"bounds": {"pin_diameter_mm": [2.0, 2.0]}}, "bounds.pin_diameter_mm"),
    ({"bounds": {"rod_diameter_mm": [5.0, 6.0]}}, "bounds.rod_diameter_mm"),
    ({"scenarios": "all"}, "scenarios"),
    ({"scenarios": [[1.0, 2.0]]}, "scenarios[0]"),
    ({"trials": 0}, "trials"),
    ({"workers": 1.5}, "workers"),
    ({"constraints": {"max_skin_log_strain": -1}}, "constraints.max_skin_log_strain"),
    ({"constraints": {"speed": 1}}, "constraints.speed"),
    ({"name": "a b"}, "name"),
    ({"colour": "red"}, "colour"),
    ({"tip_families": ["square"]}, "tip_families"),
])
def test_bad_spec_names_the_field(config, field):
    with pytest.raises(ValueError) as info:
        spec(config)
    assert str(info.value).startswith(f"{field} = "), str(info.value)
    assert "allowed" in str(info.value)


def test_default_spec_is_valid_and_grid_has_nine_scenarios():
    s = spec()
    # Stored absolute, so that `results` run from another folder finds them.
    assert s["output_dir"] == str(Path("tissuebench-out/optimise/skin-indenter").absolute())
    assert s["cache_dir"] == str(Path("tissuebench-out/cache").absolute())
    names = [sc.name for sc in s.scenarios()]
    assert len(names) == 9 and names[0] == "nominal" and len(set(names)) == 9
    assert s.parameters == ("skin.E_MPa", "adipose.E_MPa", "muscle.E_MPa")
    assert spec({"target": "muscle"}).parameters[0] == "muscle.E_MPa"
    assert set(DEFAULT_SPEC) >= {"objectives", "constraints", "bounds", "scenarios", "trials"}


def test_population_scenarios_are_seeded():
    a = spec({"scenarios": "population", "population": {"n": 4, "seed": 3}}).scenarios()
    b = spec({"scenarios": "population", "population": {"n": 4, "seed": 3}}).scenarios()
    c = spec({"scenarios": "population", "population": {"n": 4, "seed": 4}}).scenarios()
    assert a == b and a != c and len(a) == 5


def _fixed(params):
    return optuna.trial.FixedTrial(params)


def test_search_space_snaps_to_the_manufacturing_grid_and_builds_valid_tips():
    s = spec()
    d, cols = suggest(_fixed({"pin_diameter_mm": 2.0, "pin_length_mm": 0.6,
                              "tip_family": "corner", "fillet_ratio": 0.5}), s)
    assert isinstance(d.tip, CornerTip)
    assert d.tip.fillet_radius_mm == pytest.approx(0.3)  # 0.5 x min(1.0, 0.6)
    assert cols["fillet_radius_mm"] == pytest.approx(0.3) and math.isnan(cols["sphere_radius_mm"])
    # Full ratio never exceeds min(r, L), even after snapping.
    d, _ = suggest(_fixed({"pin_diameter_mm": 1.55, "pin_length_mm": 2.0,
                           "tip_family": "corner", "fillet_ratio": 1.0}), s)
    assert d.tip.fillet_radius_mm <= 1.55 / 2
    d, cols = suggest(_fixed({"pin_diameter_mm": 2.0, "pin_length_mm": 1.0,
                              "tip_family": "oval", "sphere_ratio": 1.05}), s)
    assert isinstance(d.tip, OvalTip) and d.tip.sphere_radius_mm > 1.0
    d, _ = suggest(_fixed({"pin_diameter_mm": 2.0, "pin_length_mm": 1.0,
                           "tip_family": "sphere"}), s)
    assert isinstance(d.tip, SphereTip)
    # The unsearched fields stay as built.
    assert d.plate_diameter_mm == 30.5 and d.rod_diameter_mm == 6.6


def test_tpe_makes_the_radius_conditional_nsga2_does_not():
    both = {"pin_diameter_mm": 2.0, "pin_length_mm": 1.0, "tip_family": "corner",
            "fillet_ratio": 0.5, "sphere_ratio": 2.0}
    for sampler, expect in (("tpe", {"fillet_ratio"}), ("nsga2", {"fillet_ratio", "sphere_ratio"})):
        t = _fixed(both)
        suggest(t, spec({"sampler": sampler}))
        assert {k for k in t.params if k.endswith("_ratio")} == expect, sampler


def test_suction_search_keeps_minor_below_major():
    s = spec({"device": "suction", "sensitivity": "finite", "tissue": "suction-3d"})
    d, cols = suggest(_fixed({"minor_axis_mm": 20.0, "aspect_ratio": 1.5, "rim_width_mm": 3.0}), s)
    assert d.major_axis_mm == pytest.approx(30.0) and d.minor_axis_mm == 20.0
    assert seal_half_angle_deg(20.0, 3.0, 40.9) == pytest.approx(
        math.degrees(math.asin(13.0 / 40.9)))
    assert seal_half_angle_deg(100.0, 3.0, 40.9) == 90.0


def _rows(values):
    """ScenarioReadings from (reading, S_skin, S_adipose, S_muscle, strain) tuples."""
    return [ScenarioReading(f"s{i}", r, {"skin.E_MPa": a, "adipose.E_MPa": b,
                                        "muscle.E_MPa": c}, e)
            for i, (r, a, b, c, e) in enumerate(values)]


def test_objectives_by_hand():
    s = spec({"objectives": ["robust_sensitivity", "selectivity", "confounding"]})
    rows = _rows([(0.30, 0.60, -0.10, 0.20, 0.30), (0.25, 0.40, -0.20, 0.05, 0.35),
                  (0.36, 0.50, -0.05, 0.25, 0.25)])
    obj = objective_values(s, rows)
    assert obj["robust_sensitivity"] == pytest.approx(0.40)
    assert obj["selectivity"] == pytest.approx(min(0.6 / 0.2, 0.4 / 0.2, 0.5 / 0.25))
    assert obj["confounding"] == pytest.approx(math.log(0.36 / 0.25) / 0.60)
    q = spec({"robust": "quantile", "quantile": 0.5})
    assert objective_values(q, rows)["robust_sensitivity"] == pytest.approx(0.50)
    f = spec({"sensitivity": "finite"})
    assert objective_values(f, rows)["confounding"] == pytest.approx(
        100 * (0.36 - 0.25) / 0.30 / 0.60)
    assert aggregate([3.0, 1.0, 2.0], "worst", 0.1) == 1.0


def test_signal_by_hand():
    """The reading's change (N) for E_skin halved or doubled: ln 2 |S| R (local), the finite
    metric in % times R / 100; the worst scenario is the smallest change, not the one of
    the smallest |S|."""
    s = spec({"objectives": ["robust_sensitivity", "signal"]})
    rows = _rows([(0.30, 0.60, -0.10, 0.20, 0.30), (0.25, 0.40, -0.20, 0.05, 0.35),
                  (0.10, 0.50, -0.05, 0.25, 0.25)])
    assert objective_values(s, rows)["signal"] == pytest.approx(math.log(2) * 0.50 * 0.10)
    f = spec({"objectives": ["signal"], "sensitivity": "finite"})
    assert objective_values(f, _rows([(0.30, 40.0, 1, 1, 0.3), (0.25, 50.0, 1, 1, 0.3)])
                            )["signal"] == pytest.approx(0.40 * 0.30)
    q = spec({"objectives": ["signal"], "robust": "quantile", "quantile": 0.5})
    assert objective_values(q, rows)["signal"] == pytest.approx(math.log(2) * 0.40 * 0.25)
    assert s.directions == ["maximize", "maximize"]
    (unit,) = [m["unit"] for m in describe_objectives(s) if m["column"] == "signal_N"]
    assert unit == "N"
    suction = spec({"device": "suction", "tissue": "suction-3d", "objectives": ["signal"]})
    assert [m["column"] for m in describe_objectives(suction)] == ["signal_mm"]


def test_a_signal_of_nothing_fails_the_trial_only_where_the_study_asks_for_it():
    rows = _rows([(0.30, 0.60, -0.10, 0.20, 0.30), (0.25, 0.0, -0.20, 0.05, 0.35)])
    with pytest.raises(ObjectiveUndefined, match=r"^signal = 0 N: the target's modulus"):
        objective_values(spec({"objectives": ["selectivity", "signal"]}), rows)
    assert objective_values(spec(), rows)["signal"] == 0.0  # not asked for: recorded only


def test_constraints_by_hand():
    s = spec({"constraints": {"load_cell_N": 1.0, "min_pin_length_mm": 2.0,
                              "max_skin_log_strain": 0.5}})
    d, _ = suggest(_fixed({"pin_diameter_mm": 2.0, "pin_length_mm": 1.0, "tip_family": "sphere"}),
                   s)
    g = constraint_values(s, d, _rows([(0.5, 1, 1, 1, 0.25), (1.5, 1, 1, 1, 0.6)]))
    assert g == pytest.approx({"load_cell": 0.5, "min_pin_length": 0.5, "skin_strain": 0.2})


def test_non_dominated():
    pts = np.array([[1.0, 1.0], [0.0, 2.0], [2.0, 0.0], [2.0, 2.0], [1.0, 1.0], [0.5, 3.0]])
    assert non_dominated(pts).tolist() == [True, True, True, False, True, False]
    assert signed_for_minimisation([1.0, 2.0], ["maximize", "minimize"]).tolist() == [-1.0, 2.0]


def test_ticket_queue_is_exact_and_requeues_dead_workers(tmp_path):
    s = spec({"name": "queue", "objectives": ["selectivity"]})
    url = f"sqlite:///{tmp_path / 'q.db'}"
    study = st.create_or_load(s, st.open_storage(url))
    assert st.top_up(study, 3) == 3 and st.top_up(study, 3) == 0
    a = st.take_ticket(study)
    b = st.take_ticket(study)
    assert a is not None and b is not None and a.number != b.number
    a.suggest_float("x", 0.0, 1.0)
    study.tell(a, [1.0])
    # b's worker dies: it is failed and its parameters re-queued, not a new ticket.
    b.suggest_float("x", 0.0, 1.0)
    b.set_user_attr(st.WORKER_ATTR, "elsewhere:1")
    assert st.requeue_dead(study, dead=["elsewhere:1"]) == [b.number]
    trials = study.get_trials(deepcopy=False)
    assert st.budget_used(trials) == 3
    retry = [t for t in trials if t.system_attrs.get("failed_trial") == b.number]
    assert len(retry) == 1 and retry[0].state == TrialState.WAITING
    assert retry[0].params == study.trials[b.number].params
    assert st.top_up(study, 3) == 0 and st.top_up(study, 4) == 1
    # Resuming with another question is refused, naming the key.
    with pytest.raises(ValueError, match="target"):
        st.create_or_load(spec({"name": "queue", "objectives": ["selectivity"],
                                "target": "adipose"}), st.open_storage(url))


@pytest.mark.parametrize("kind", ["sqlite", "journal"])
def test_age_fails_a_trial_only_where_there_is_no_heartbeat(tmp_path, kind):
    s = spec({"name": "aged", "objectives": ["selectivity"]})
    url = (f"sqlite:///{tmp_path / 'a.db'}" if kind == "sqlite"
           else f"journal:{tmp_path / 'a.journal'}")
    study = st.create_or_load(s, st.open_storage(url))
    st.top_up(study, 1)
    t = st.take_ticket(study)
    assert t is not None
    # A live worker on another host, whose trial started two hours ago.
    t.set_user_attr(st.WORKER_ATTR, "elsewhere:1")
    t.set_user_attr(st.STARTED_ATTR, 0.0)
    got = st.requeue_dead(study, stale_after_s=3600.0)
    assert got == ([] if kind == "sqlite" else [t.number])


def test_a_local_note_reaches_the_sensitivity_table_and_the_trials_table(tmp_path):
    """A local derivative taken at an unpolished contact (the engine's row ``reason`` of
    an ``ok`` entry) is named per scenario in the trial's sensitivities and in
    ``trials.csv``'s ``notes``; a clean trial's notes are empty."""
    import pandas as pd

    from tissuebench.studies.optimisation.evaluation import sensitivities
    from tissuebench.studies.optimisation.results import trials_table

    s = spec({"sensitivity": "local"})
    ref = {"variant": "reference", "status": "ok", "reason": "", "reading": 0.3,
           "skin_scale": 1.0, "adipose_scale": 1.0, "muscle_scale": 1.0,
           "max_log_strain_skin": 0.1, "parameter": None, "elasticity": math.nan}
    rows = []
    for scenario, reason in (("nominal", ""), ("skin200", "contact not polished")):
        rows.append({**ref, "scenario": scenario})
        rows += [{**ref, "scenario": scenario, "variant": "local", "parameter": p,
                  "elasticity": 0.5, "reason": reason} for p in s.parameters]
    sens = sensitivities(s, pd.DataFrame(rows))
    assert set(sens[sens.scenario == "skin200"].note) == {"contact not polished"}
    assert set(sens[sens.scenario == "nominal"].note) == {""}

    study = optuna.create_study(directions=s.directions,
                                storage=f"sqlite:///{tmp_path / 'notes.db'}")
    for attrs in (sens.to_dict(orient="records"), []):
        trial = study.ask()
        trial.set_user_attr("scenarios", attrs)
        study.tell(trial, [0.5] * len(s.directions))
    notes = trials_table(study, s).notes.tolist()
    assert notes == ["skin200: contact not polished", ""]
