"""The dashboard that ``tissuebench optimise`` wrote for a tiny real study, opened in
headless Chromium with the network off, and ``tissuebench dashboard``/``export --study``
on the same study."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import Select

from tissuebench.dashboards import load_bundle
from tests.support.study_fixture import REPO
from tests.dashboards.test_dashboard_browser import FIGURES_JS, driver, expected_fronts, load, screenshot

pytestmark = [pytest.mark.browser, pytest.mark.fe]
__all__ = ["driver"]  # the module-scoped Chromium fixture


def test_the_study_dashboard_shows_the_real_trials(driver, tiny_study):  # type: ignore[no-untyped-def]
    page = tiny_study.out / "dashboard.html"
    bundle = load_bundle(tiny_study.out / "results" / "bundle")
    assert page.is_file() and page.stat().st_size < 8e6
    logs = load(driver, page)
    assert [e for e in logs if e["level"] == "SEVERE"] == []
    figs = driver.execute_script(FIGURES_JS)
    for fid in ("front-0", "front-1", "front-2"):
        got = [(t["name"], t["n"]) for t in figs[fid]]
        assert [(g[0][:len(w[0])], g[1]) for g, w in zip(got, expected_fronts(bundle))] == \
            expected_fronts(bundle)
    assert [t["type"] for t in figs["front3d"]][0] == "scatter3d"
    # Tornado: one bar per tissue parameter of the tissue set, for 50 % and 200 %, and
    # the friction row's bar at its coefficient; the as-built device's bar pair (the
    # target's modulus) and heatmap row (nominal).
    n_rows = bundle.tornado[bundle.tornado.trial == bundle.pareto_trials[0]].parameter.nunique()
    assert [t["n"] for t in figs["fig-tornado"]] == [n_rows, 1, n_rows, 1, n_rows]
    assert figs["fig-heatmap"][0]["n"] == (len(bundle.meta["scenarios"]) + 1) * 3
    ref = bundle.meta["reference"]  # read like a trial: the as-built stiffness meter
    assert (ref["source"], ref["name"], ref["state"]) == ("as-built", "stiffness-meter",
                                                          "COMPLETE")
    assert all(v == v for v in (ref["values"][o["column"]] for o in bundle.meta["objectives"]))
    assert bundle.meta["scenario_thickness_mm"][0]["skin_mm"] > 0
    assert "mm:" in driver.find_element(By.ID, "context").text
    selected = int(driver.execute_script("return window.tbSelected"))
    assert figs["fig-curve"][1]["n"] == int((bundle.curves.trial == selected).sum()) > 3
    # Choosing each Pareto design shows its own dimension table.
    for n in bundle.pareto_trials:
        Select(driver.find_element(By.ID, "design-select")).select_by_value(str(n))
        dims = driver.find_element(By.ID, "dims-table").text
        d = pd.read_csv(tiny_study.out / "results" / "pareto" / f"trial-{n}" / "dimensions.csv")
        diameter = d.set_index("name").loc["pin_diameter", "value"]
        assert f"{diameter:g}" in dims
        assert driver.find_element(By.ID, "details-title").text.startswith(f"Trial {n} ")
    screenshot(driver, "dashboard-real-study")


def test_dashboard_and_export_commands_on_the_study(tiny_study, tmp_path):  # type: ignore[no-untyped-def]
    cli = [sys.executable, "-m", "tissuebench"]
    out = subprocess.run(cli + ["dashboard", "--study", tiny_study.name, "--storage",
                                tiny_study.url, "--out", str(tmp_path / "report.html")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "report.html").stat().st_size > 4e6
    pareto = pd.read_csv(tiny_study.out / "results" / "pareto.csv")
    n = int(pareto.trial.iloc[0])
    out = subprocess.run(cli + ["export", "--study", tiny_study.name, "--storage",
                                tiny_study.url, "--trial", str(n), "--out", str(tmp_path / "x")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    d = tmp_path / "x" / f"trial-{n}"
    assert (d / "indenter.step").is_file() and (d / "dimensions.csv").is_file()
    row = pareto.set_index("trial").loc[n]
    readings = pd.read_csv(d / "trial.csv").set_index("name")
    assert readings.loc["selectivity_ratio", "value"] == pytest.approx(row.selectivity_ratio,
                                                                        rel=1e-5)
    assert readings.loc["reading_N", "value"] == pytest.approx(row.reading_N, rel=1e-5)
    out = subprocess.run(cli + ["export", "--study", tiny_study.name, "--storage",
                                tiny_study.url, "--pareto", "--out", str(tmp_path / "all")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert sorted(p.name for p in (tmp_path / "all").iterdir()) == sorted(
        f"trial-{t}" for t in pareto.trial)
    # A trial that does not exist is refused, naming what does.
    bad = subprocess.run(cli + ["export", "--study", tiny_study.name, "--storage",
                                tiny_study.url, "--trial", "999", "--out", str(tmp_path / "y")],
                         cwd=REPO, capture_output=True, text=True, timeout=600)
    assert bad.returncode == 2 and "--trial 999" in bad.stderr
    assert not (tmp_path / "y").exists()
