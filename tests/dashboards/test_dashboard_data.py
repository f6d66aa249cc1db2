"""The dashboards' data builders, checked on data: dominance, counts, hover text with
units, parallel-coordinate coding, history, per-design orders, the bundle round trip."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tissuebench.dashboards import StudyBundle, load_bundle, non_dominated, save_bundle
from tissuebench.dashboards.data import (
    axis_title, fmt_value, front_points, history_frame, hover_text, importance_matrix,
    parcoords_columns, trial_categories, trial_counts,
)
from tissuebench.dashboards.design_data import (
    design_details, heatmap_matrix, pareto_details, tornado_order,
)
from tissuebench.designspace import SuctionHeadDesign, dimension_table
from tests.support.dashboard_fixture import demo_bundle


@pytest.fixture(scope="module")
def bundle() -> StudyBundle:
    return demo_bundle(n_trials=40, n_objectives=2)


@pytest.fixture(scope="module")
def bundle3() -> StudyBundle:
    return demo_bundle(n_trials=40, n_objectives=3)


def test_non_dominated_small_case() -> None:
    pts = np.array([[1.0, 1.0], [2.0, 0.0], [0.0, 2.0], [0.5, 0.5], [1.0, 1.0],
                    [np.nan, 5.0], [1.0, 0.9]])
    keep = non_dominated(pts, ["maximize", "maximize"])
    # equal points do not dominate each other; (0.5, 0.5) and (1, 0.9) are beaten by (1, 1)
    assert keep.tolist() == [True, True, True, False, True, False, False]
    # minimising the second column: (2, 0) is best in both and beats every other row
    keep = non_dominated(pts, ["maximize", "minimize"])
    assert keep.tolist() == [False, True, False, False, False, False, False]
    with pytest.raises(ValueError, match="3 columns but 2 directions"):
        non_dominated(np.ones((2, 3)), ["maximize", "minimize"])


def test_non_dominated_agrees_with_brute_force() -> None:
    rng = np.random.default_rng(3)
    v = rng.random((60, 3))
    dirs = ["maximize", "minimize", "maximize"]
    c = v * np.array([-1, 1, -1])
    brute = [not any((c[j] <= c[i]).all() and (c[j] < c[i]).any() for j in range(60))
             for i in range(60)]
    assert non_dominated(v, dirs).tolist() == brute
    assert 1 < sum(brute) < 60


def test_categories_and_counts(bundle: StudyBundle) -> None:
    t, m = bundle.trials, bundle.meta
    cat = trial_categories(t, m)
    assert set(cat[t.state != "COMPLETE"]) == {"failed"}
    assert (cat == "pareto").sum() == t.pareto.sum()
    c = trial_counts(t, m)
    assert c == {"trials": 40, "complete": 36, "feasible": int(t.feasible.sum()),
                 "pareto": int(t.pareto.sum()), "failed": 3, "other": 1}


def test_front_points_are_the_plotted_trials_pareto_last(bundle: StudyBundle) -> None:
    m = bundle.meta
    pts = front_points(bundle.trials, m)
    assert len(pts) == 36  # 3 failed and 1 running are not plotted
    assert pts.category.tolist() == sorted(pts.category, key=["infeasible", "feasible",
                                                              "pareto"].index)
    cols = [o["column"] for o in m["objectives"]]
    feas = pts[pts.category != "infeasible"]
    nd = non_dominated(feas[cols].to_numpy(), [o["direction"] for o in m["objectives"]])
    assert feas.trial[nd].tolist() == feas.trial[feas.category == "pareto"].tolist()


def test_hover_text_has_units_and_violations(bundle: StudyBundle) -> None:
    pts = front_points(bundle.trials, bundle.meta)
    t = bundle.trials.set_index("trial")
    infeasible = int(pts.trial[pts.category == "infeasible"].iloc[0])
    text = pts.hover[pts.trial == infeasible].iloc[0]
    row = t.loc[infeasible]
    assert f"<b>Trial {infeasible}</b>" in text
    assert f"Pin diameter: {row.pin_diameter_mm:.4g} mm" in text
    assert f"Indenter force at 3.93 N total: {row.reading_N:.4g} N" in text
    assert f"Robust skin sensitivity: {row.robust_sensitivity_dlnR_dlnp:.4g}" in text
    violated = [c for c in bundle.meta["constraints"] if row[c["column"]] > 0]
    assert violated and "Violated" in text
    for c in violated:  # plotly text: ">" escaped (plotly shows it as ">")
        assert f"{c['label']}: g = {row[c['column']]:.3g} &gt; 0" in text
    good = pts[pts.category == "pareto"].iloc[0]
    assert "Violated" not in good.hover and "Pareto-optimal" in good.hover
    # a parameter that does not apply reads n/a, not nan
    assert "nan" not in hover_text(t.reset_index().assign(category="pareto").iloc[0],
                                   bundle.meta)


def test_formatting() -> None:
    assert axis_title("Pin length", "mm") == "Pin length (mm)"
    assert axis_title("Selectivity", "1") == "Selectivity (-)"
    assert fmt_value(2.345678, "mm") == "2.346 mm"
    assert fmt_value(float("nan"), "mm") == "n/a"
    assert fmt_value(0.25, "1") == "0.25"
    assert fmt_value("corner") == "corner"


def test_parcoords_codes_tip_family_and_marks_missing(bundle: StudyBundle) -> None:
    pc = parcoords_columns(bundle.trials, bundle.meta)
    dims = {d["label"]: d for d in pc["dimensions"]}
    assert list(dims)[-2:] == ["Robust skin sensitivity (-)", "Skin selectivity (-)"]
    n = len(pc["trial"])
    assert n == 36 and all(len(d["values"]) == n for d in dims.values())
    tip = dims["Tip family"]
    assert tip["ticktext"] == ["corner", "oval", "sphere"]
    t = bundle.trials.set_index("trial").loc[pc["trial"]]
    assert [tip["ticktext"][int(v)] for v in tip["values"]] == t.tip_family.tolist()
    fillet = dims["Tip fillet radius (mm)"]
    na = fillet["tickvals"][0]
    assert fillet["ticktext"][0] == "n/a" and na < t.fillet_radius_mm.min()
    assert fillet["range"][0] == na
    assert [v == na for v in fillet["values"]] == t.fillet_radius_mm.isna().tolist()


def test_history_best_so_far_respects_direction(bundle: StudyBundle) -> None:
    h = history_frame(bundle.trials, bundle.meta)
    assert h.trial.is_monotonic_increasing
    col = bundle.meta["objectives"][0]["column"]
    feasible = h[h.category != "infeasible"]
    first = feasible.index[0]
    assert h.best_so_far.loc[: first - 1].isna().all()
    assert h.best_so_far.iloc[-1] == pytest.approx(feasible[col].max())
    assert (h.best_so_far.dropna().diff().dropna() >= 0).all()
    meta = copy.deepcopy(bundle.meta)
    meta["objectives"] = [dict(meta["objectives"][0], direction="minimize")]
    hm = history_frame(bundle.trials, meta)
    assert hm.best_so_far.iloc[-1] == pytest.approx(feasible[col].min())
    assert (hm.best_so_far.dropna().diff().dropna() <= 0).all()


def test_importance_matrix_order(bundle: StudyBundle) -> None:
    m = importance_matrix(bundle.importances, bundle.meta)
    assert list(m.columns) == ["Robust skin sensitivity", "Skin selectivity"]
    assert set(m.index) == {p["label"] for p in bundle.meta["params"]}
    assert m.mean(axis=1).is_monotonic_increasing  # most important last = top bar
    assert importance_matrix(bundle.importances.iloc[:0], bundle.meta).empty


def test_tornado_order_sorted_by_sensitivity(bundle: StudyBundle) -> None:
    trial = bundle.pareto_trials[0]
    order = tornado_order(bundle.tornado, trial)
    assert list(order.columns) == ["parameter", "parameter_label", "sensitivity_pct",
                                   "x0.5", "x2"]
    assert len(order) == 8 and order.sensitivity_pct.is_monotonic_decreasing
    raw = bundle.tornado[(bundle.tornado.trial == trial)
                         & (bundle.tornado.parameter == order.parameter[0])]
    assert order["x0.5"][0] == raw[raw.factor == 0.5].change_pct.iloc[0]
    assert order["x2"][0] == raw[raw.factor == 2.0].change_pct.iloc[0]
    with pytest.raises(ValueError, match="no rows for trial 9999"):
        tornado_order(bundle.tornado, 9999)


def test_tornado_order_keeps_the_friction_row_apart_from_the_factors() -> None:
    """A friction row's ``factor`` is its coefficient: 0.5 there is not the 50 % column."""
    from tissuebench.dashboards.design_figures import tornado_figure

    rows = pd.DataFrame({
        "trial": 3, "parameter": ["skin.E_MPa", "skin.E_MPa", "contact.friction"],
        "parameter_label": ["E_skin", "E_skin", "mu_friction"], "factor": [0.5, 2.0, 0.5],
        "change_pct": [-30.0, 40.0, -3.6], "sensitivity_pct": [35.0, 35.0, 3.6]})
    order = tornado_order(rows, 3)
    assert list(order.columns) == ["parameter", "parameter_label", "sensitivity_pct", "x0.5",
                                   "x2", "mu0.5"]
    skin, friction = order.iloc[0], order.iloc[1]
    assert (skin["x0.5"], skin["x2"]) == (-30.0, 40.0) and np.isnan(skin["mu0.5"])
    assert np.isnan(friction["x0.5"]) and friction["mu0.5"] == -3.6
    fig = tornado_figure(order, "t")
    assert [t.name for t in fig.data] == ["parameter at 50 %", "parameter at 200 %",
                                          "friction coefficient 0.5"]


def test_heatmap_matrix_in_scenario_order(bundle: StudyBundle) -> None:
    trial = bundle.pareto_trials[-1]
    m = heatmap_matrix(bundle.robustness, trial, "dlnR_dlnp", bundle.meta["scenarios"])
    assert list(m.index) == bundle.meta["scenarios"] and m.shape == (9, 3)
    assert list(m.columns) == ["E_skin", "E_adipose", "E_muscle"]
    r = bundle.robustness
    cell = r[(r.trial == trial) & (r.scenario == "skin200-adipose50")
             & (r.parameter_label == "E_adipose")].dlnR_dlnp.iloc[0]
    assert m.loc["skin200-adipose50", "E_adipose"] == cell


def test_design_details_carry_the_real_dimension_table(bundle: StudyBundle) -> None:
    trial = bundle.pareto_trials[0]
    d = design_details(bundle, trial)
    row = bundle.trials.set_index("trial").loc[trial]
    assert d["trial"] == trial and d["category"] == "pareto"
    assert all(c["ok"] for c in d["constraints"])
    dims = bundle.dimensions[bundle.dimensions.trial == trial]
    assert [r["name"] for r in d["dimensions"]] == dims.name.tolist()
    pin = next(r for r in d["dimensions"] if r["name"] == "pin_diameter")
    assert float(pin["value"]) == pytest.approx(row.pin_diameter_mm)
    assert pin["tolerance"] == "0.05" and pin["unit"] == "mm"
    ref = next(r for r in d["dimensions"] if r["name"] == "tip_height")
    assert ref["tolerance"] == ""  # a REF dimension has no tolerance for CAD to hold
    params = {p["column"]: p["text"] for p in d["params"]}
    assert params["pin_diameter_mm"] == f"{row.pin_diameter_mm:.4g} mm"
    assert d["svg"].lstrip().startswith("<?xml") and "<svg" in d["svg"]
    json.dumps(d, allow_nan=False)  # JSON-ready: no NaN reaches the page


def test_pareto_details_best_first(bundle3: StudyBundle) -> None:
    details = pareto_details(bundle3)
    col = bundle3.meta["objectives"][0]["column"]
    values = bundle3.trials.set_index("trial").loc[[int(k) for k in details], col]
    assert values.is_monotonic_decreasing  # maximised: best first
    assert sorted(int(k) for k in details) == bundle3.pareto_trials


def test_bundle_round_trip(tmp_path: Path, bundle3: StudyBundle) -> None:
    out = save_bundle(bundle3, tmp_path / "b")
    back = load_bundle(out)
    assert back.meta == bundle3.meta
    assert back.drawings == bundle3.drawings
    for name in ("trials", "tornado", "robustness", "curves", "dimensions", "importances"):
        pd.testing.assert_frame_equal(getattr(back, name), getattr(bundle3, name),
                                      check_dtype=False)
    assert back.trials.datetime_complete.isna().sum() == 4  # NaT survives
    with pytest.raises(FileNotFoundError, match="meta.json"):
        load_bundle(tmp_path / "nowhere")


def test_saving_over_a_bundle_replaces_it_whole(tmp_path: Path, bundle3: StudyBundle) -> None:
    out = save_bundle(bundle3, tmp_path / "b")
    (out / "drawings" / "9999.svg").write_text("<svg/>")  # a trial the new bundle lacks
    keep = dict(list(bundle3.drawings.items())[:1])
    save_bundle(dataclasses.replace(bundle3, drawings=keep), out)
    assert load_bundle(out).drawings == keep
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b"]  # no temporary left beside


def test_bundle_contract_errors(bundle: StudyBundle) -> None:
    meta = copy.deepcopy(bundle.meta)
    meta["objectives"][0]["direction"] = "max"
    with pytest.raises(ValueError, match="direction = 'max'"):
        StudyBundle(meta=meta, trials=bundle.trials)
    with pytest.raises(ValueError, match=r"missing columns \['pin_length_mm'\]"):
        StudyBundle(meta=bundle.meta, trials=bundle.trials.drop(columns="pin_length_mm"))
    meta = {k: v for k, v in bundle.meta.items() if k != "curve"}
    with pytest.raises(ValueError, match=r"missing keys \['curve'\]"):
        StudyBundle(meta=meta, trials=bundle.trials)


def test_suction_bundle_details() -> None:
    b = demo_bundle(n_trials=24, device="suction")
    trial = b.pareto_trials[0]
    d = design_details(b, trial)
    names = [r["name"] for r in d["dimensions"]]
    assert names[:3] == ["aperture_major_axis", "aperture_minor_axis", "rim_width"]
    row = b.trials.set_index("trial").loc[trial]
    expected = dimension_table(SuctionHeadDesign(row.major_axis_mm, row.minor_axis_mm,
                                                 row.rim_width_mm))
    assert [r["value"] for r in d["dimensions"]] == [f"{v:.6g}" for v in expected.value]
    m = heatmap_matrix(b.robustness, trial, "sensitivity_pct", b.meta["scenarios"])
    assert np.isfinite(m.to_numpy()).all() and not math.isnan(m.iloc[0, 0])
