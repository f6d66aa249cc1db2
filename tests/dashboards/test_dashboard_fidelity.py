"""The dashboard of a multi-fidelity study, checked on data: confirmed trials shown at
their confirmed values, screened-only ones marked, both fidelities per objective with the
identity line, the agreement table, and a single-fidelity bundle left as it was."""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tissuebench.dashboards import (
    StudyBundle, load_bundle, non_dominated, render_study_html, save_bundle,
)
from tissuebench.dashboards.data import (
    agreement_rows, display_trials, fidelity_points, front_points, hover_text,
    identity_range, trial_categories, trial_counts,
)
from tissuebench.dashboards.design_data import pareto_details
from tissuebench.studies.optimisation.fidelity import fidelity_tables
from tests.support.dashboard_fixture import demo_bundle

FIDELITY = {"mode": "multi", "screen": "flat block, coarse mesh",
            "confirm": "3D forearm forearm-nominal, default mesh", "front_slack": 0.05}


def multi_bundle() -> StudyBundle:
    """The demo bundle as a multi-fidelity study: its Pareto trials and every third
    feasible one confirmed, each objective moved by a few % on the confirming model."""
    single = demo_bundle(n_trials=40, n_objectives=2)
    m = {**single.meta, "fidelity": FIDELITY}
    t = single.trials.copy()
    confirmed = t.pareto | (t.feasible & (t.trial % 3 == 0))
    t["fidelity"] = np.where(t.state == "COMPLETE",
                             np.where(confirmed, "confirmed", "screened"), "")
    t["confirm_fail_reason"] = ""
    shift = 1.0 + 0.04 * np.sin(t.trial.to_numpy(float))
    for item in [*m["objectives"], *m["readings"], *m["constraints"]]:
        c = item["column"]
        t[f"confirmed_{c}"] = np.where(confirmed, t[c] * shift, np.nan)
    t["confirmed_feasible"] = confirmed & t.feasible
    ok = t.confirmed_feasible.to_numpy()
    cols = [f"confirmed_{o['column']}" for o in m["objectives"]]
    pareto = np.zeros(len(t), dtype=bool)
    pareto[ok] = non_dominated(t.loc[ok, cols].to_numpy(),
                               [o["direction"] for o in m["objectives"]])
    t["pareto"] = pareto
    per_design, agreement = fidelity_tables(t, m["objectives"])
    return dataclasses.replace(single, meta=m, trials=t, fidelity=per_design,
                               agreement=agreement)


@pytest.fixture(scope="module")
def bundle() -> StudyBundle:
    return multi_bundle()


def test_confirmed_trials_are_shown_at_their_confirmed_values(bundle: StudyBundle) -> None:
    m, t = bundle.meta, bundle.trials
    shown = display_trials(t, m)
    col = m["objectives"][0]["column"]
    confirmed = t.fidelity == "confirmed"
    assert shown.loc[confirmed, col].tolist() == t.loc[confirmed, f"confirmed_{col}"].tolist()
    assert shown.loc[~confirmed, col].equals(t.loc[~confirmed, col])
    assert shown[f"screened_{col}"].equals(t[col])
    g = m["constraints"][0]["column"]
    assert shown.loc[confirmed, g].tolist() == t.loc[confirmed, f"confirmed_{g}"].tolist()
    cat = trial_categories(shown, m)
    assert set(cat[(t.state == "COMPLETE") & ~confirmed]) == {"screened"}
    assert set(cat[confirmed]) <= {"pareto", "feasible", "infeasible"}
    assert (cat == "pareto").sum() == t.pareto.sum() > 0
    c = trial_counts(shown, m)
    assert c["confirmed"] == confirmed.sum() and c["screened"] == (
        (t.state == "COMPLETE") & ~confirmed).sum() > 0
    pts = front_points(shown, m)
    assert pts.category.iloc[0] == "screened" and pts.category.iloc[-1] == "pareto"
    row = shown.assign(category=cat)[confirmed].iloc[0]
    assert "values on the confirming model (3D forearm" in hover_text(row, m)


def test_the_single_fidelity_views_are_unchanged() -> None:
    single = demo_bundle(n_trials=40, n_objectives=2)
    assert not single.multi_fidelity
    assert display_trials(single.trials, single.meta) is single.trials
    assert "confirmed" not in trial_counts(single.trials, single.meta)
    assert "screened" not in set(trial_categories(single.trials, single.meta))


def test_screened_against_confirmed_points_and_agreement(bundle: StudyBundle) -> None:
    m = bundle.meta
    o = m["objectives"][1]
    pts = fidelity_points(bundle.fidelity, o, m)
    confirmed = bundle.trials[bundle.trials.fidelity == "confirmed"]
    assert pts.trial.tolist() == confirmed.trial.tolist()
    assert pts.screened.tolist() == confirmed[o["column"]].tolist()
    assert pts.confirmed.tolist() == confirmed[f"confirmed_{o['column']}"].tolist()
    assert pts.pareto.tolist() == confirmed.pareto.tolist()
    assert "screened (flat block, coarse mesh)" in pts.hover.iloc[0]
    lo, hi = identity_range(pts)
    both = np.concatenate([pts.screened, pts.confirmed])
    assert lo < both.min() and hi > both.max()
    assert identity_range(pts.iloc[:0]) == []
    single = identity_range(pd.DataFrame({"screened": [2.0], "confirmed": [2.0]}))
    assert single == pytest.approx([1.9, 2.1])
    rows = agreement_rows(bundle.agreement)
    assert [r["objective"] for r in rows] == [o["label"] for o in m["objectives"]]
    a = bundle.agreement.iloc[0]
    assert rows[0]["rho"] == f"{a.spearman_rho:.4g}" and rows[0]["n"] == str(len(pts))
    assert rows[0]["rel"] == f"{a.max_rel_diff_pct:.4g} %"
    # the shift is at most 4 % of the screened value: 4.17 % of the confirmed one
    assert 0 < a.max_rel_diff_pct <= 100 * 0.04 / 0.96


def test_the_page_shows_both_fidelities(bundle: StudyBundle, tmp_path: Path) -> None:
    path = save_bundle(bundle, tmp_path / "bundle")
    again = load_bundle(path)
    assert again.multi_fidelity
    pd.testing.assert_frame_equal(again.fidelity, bundle.fidelity, check_dtype=False)
    html = render_study_html(again, tmp_path / "dash.html").read_text(encoding="utf-8")
    assert "id='fidelity'" in html and "id='fidelity-models'" in html
    assert html.count("<tr><td>") >= len(bundle.fidelity) + len(bundle.agreement)
    data = json.loads(re.search(r'<script id="tb-data" type="application/json">(.*?)</script>',
                                html, re.S).group(1))
    fig = data["figures"]["fidelity-0"]
    names = [tr["name"] for tr in fig["data"]]
    assert names[0] == "confirmed = screened"
    n_front = int(bundle.fidelity.pareto.sum())
    assert f"On the confirmed front ({n_front})" in names
    front = [tr["name"] for tr in data["figures"]["front-0"]["data"]]
    assert any(n.startswith("Screened only") for n in front)
    details = pareto_details(dataclasses.replace(
        bundle, trials=display_trials(bundle.trials, bundle.meta)))
    assert set(data["details"]) == set(details)
    rec = next(iter(data["details"].values()))
    screened = {e["column"]: e["value"] for e in rec["screened"]}
    row = bundle.trials.set_index("trial").loc[rec["trial"]]
    for o in bundle.meta["objectives"]:
        assert screened[f"screened_{o['column']}"] == pytest.approx(row[o["column"]])
        value = next(e["value"] for e in rec["objectives"] if e["column"] == o["column"])
        assert value == pytest.approx(row[f"confirmed_{o['column']}"])


def test_a_multi_fidelity_bundle_needs_its_confirmed_columns(bundle: StudyBundle) -> None:
    with pytest.raises(ValueError, match="missing columns.*confirmed_feasible"):
        dataclasses.replace(bundle, trials=bundle.trials.drop(columns="confirmed_feasible"))
    col = bundle.meta["objectives"][0]["column"]
    with pytest.raises(ValueError, match=f"fidelity: missing columns.*screened_{col}"):
        dataclasses.replace(bundle, fidelity=bundle.fidelity.drop(columns=f"screened_{col}"))
    assert math.isfinite(float(bundle.agreement.spearman_rho.iloc[0]))
