"""A suction-head study end to end: ``tissuebench optimise`` on the short forearm
(``forearm-short``, a quarter model) with the coarse mesh, two trials, the nominal
scenario and one more, local sensitivities of the rise from the seal; it writes the
results table, the Pareto designs' dimension tables and the dashboard."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from tests.support.study_fixture import run_tiny_study

pytestmark = pytest.mark.fe

QUICK_SUCTION = {
    "name": "tiny-suction", "device": "suction", "tissue": "suction-3d",
    "forearm": "forearm-short", "mesh": "coarse", "sensitivity": "local",
    "scenarios": [[2.0, 0.5, 1.0]], "trials": 2, "startup_trials": 2, "seed": 3,
    # The Pareto designs' tornados (16 3D readings each) are left out: seconds, not minutes.
    "details": "none",
    "reference": "none",  # the as-built head's 3D readings would double the study's time
    "bounds": {"minor_axis_mm": [26.0, 30.0], "aspect_ratio": [1.0, 1.3],
               "rim_width_mm": [3.0, 4.0]},
}
"""Large apertures: the coarse mesh is not refined for them (``aperture_mesh_sizes``)."""


def test_suction_study_writes_results_dimensions_and_dashboard(tmp_path):
    study = run_tiny_study(tmp_path, **QUICK_SUCTION)
    table = pd.read_csv(study.out / "results" / "trials.csv")
    assert len(table) == 2
    assert (table.state == "COMPLETE").all(), table.fail_reason.tolist()
    for col in ("minor_axis_mm", "aspect_ratio", "rim_width_mm", "major_axis_mm",
                "robust_sensitivity_dlnR_dlnE", "selectivity_ratio", "confounding_ratio",
                "g_seal", "g_skin_strain", "suction_rise_mm", "max_suction_rise_mm"):
        assert col in table, col
    # The rise from the seal is the reading: positive, and the thin-adipose, thick-skin
    # scenario (stiffer under the aperture) rises less than the nominal forearm.
    assert (table.suction_rise_mm > 0).all()
    assert (table.max_suction_rise_mm >= table.suction_rise_mm).all()
    # A stiffer skin lowers the dome: the skin's elasticity is negative, its magnitude
    # the robust sensitivity (finite and positive for every trial).
    assert (table.robust_sensitivity_dlnR_dlnE > 0).all()
    assert all(math.isfinite(v) for v in table.confounding_ratio)
    for n in table[table.pareto].trial:
        d = study.out / "results" / "pareto" / f"trial-{n}"
        assert (d / "dimensions.csv").is_file()
    assert (study.out / "dashboard.html").is_file()
    # The worker's log has a line per reading (and, for a slow one, its heartbeat lines:
    # tests/studies/test_reading_progress.py).
    logs = "".join(p.read_text() for p in (study.out / "workers").glob("*.log"))
    assert "scenario=nominal" in logs and "scenario=skin200-adipose50-muscle100" in logs


def test_the_reports_curve_of_a_suction_design_is_read_on_its_forearm(monkeypatch):
    """The report's loading curve is a mesh group of its own (adaptive stepping), on the
    same forearm as the design's tornado: a group without one cannot be built."""
    from tissuebench.studies.optimisation import evaluation
    from tissuebench.studies.optimisation.spec import spec

    s = spec({k: v for k, v in QUICK_SUCTION.items() if k != "details"})
    seen = []

    def capture(groups, settings, cache_dir, workers, say, group_settings):
        seen.extend(zip(groups, group_settings))
        raise RuntimeError("stop")

    monkeypatch.setattr(evaluation, "evaluate_groups", capture)
    with pytest.raises(RuntimeError, match="stop"):
        evaluation.design_details(s, [s.base()])
    parts = {g.labels["part"]: (g, st) for g, st in seen}
    assert set(parts) == {"tornado", "friction", "curve"}
    assert parts["curve"][0].forearm == parts["tornado"][0].forearm is not None
    assert parts["tornado"][1].stepping == "direct"
    assert parts["curve"][1].stepping == "adaptive"
    # The rim's friction bar: mu 0.5 against the frictionless reading of the same
    # increments (the curve's own settings, so one solve serves both).
    friction = {g.labels["friction"]: st for g, st in seen if g.labels["part"] == "friction"}
    assert sorted(friction) == [0.0, 0.5]
    assert all(st.stepping == "adaptive" for st in friction.values())
    assert friction[0.0] == parts["curve"][1]
    assert friction[0.5].contact.friction == 0.5


@pytest.mark.slow
def test_a_suction_designs_tornado_has_the_rims_friction_bar(monkeypatch, tmp_path):
    """The tornado of a suction design, real solves on the quick study's short coarse
    forearm (one tissue parameter, to keep it to minutes): the rim's friction bar is the
    rise at mu 0.5 against the frictionless rise of the same increments, -3.17 %
    (docs/validation.md, The friction bar of a suction design; the rise converges in the
    increment to under 0.01 % a halving, so 0.05 points is round-off and path noise)."""
    from tissuebench.studies.optimisation import evaluation
    from tissuebench.studies.optimisation.spec import spec

    monkeypatch.setattr(evaluation, "applicable_parameters", lambda _: ("skin.E_MPa",))
    s = spec({**{k: v for k, v in QUICK_SUCTION.items() if k != "details"},
              "cache_dir": str(tmp_path / "cache")})
    design = s.base()
    (details,) = evaluation.design_details(s, [design])
    tornado = details["tornado"].set_index("parameter")
    assert list(tornado.index.unique()) == ["skin.E_MPa", "contact.friction"]
    fr = tornado.loc["contact.friction"]
    assert fr.factor == 0.5
    assert fr.change_pct == pytest.approx(-3.165, abs=0.05)
    assert fr.sensitivity_pct == pytest.approx(abs(fr.change_pct))
    # a stiffer skin lowers the dome, a softer one raises it
    skin = tornado.loc["skin.E_MPa"].set_index("factor").change_pct
    assert skin[2.0] < 0 < skin[0.5]
