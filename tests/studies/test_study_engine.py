"""The result cache, mesh groups and the design-grid study on a tiny config."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.scenario import ThicknessScenario
from tissuebench.physics.indentation import IndentationSettings, replace_settings
from tissuebench.studies import design_grid
from tissuebench.studies.engine.cache import ResultCache, reading_key
from tissuebench.studies.engine import MeshGroup, Variant

DESIGN = presets.device("stiffness-meter")
TISSUE = presets.tissue("indent-axisym")


def test_cache_round_trip_and_torn_entries(tmp_path: Path) -> None:
    cache = ResultCache(tmp_path / "c")
    key = reading_key("indentation-axisym", DESIGN, TISSUE, IndentationSettings())
    assert cache.get(key) is None
    cache.put(key, {"status": "ok", "indenter_force_N": 0.33})
    assert cache.get(key) == {"status": "ok", "indenter_force_N": 0.33}
    assert len(cache) == 1
    assert not list((tmp_path / "c").rglob("*.tmp"))  # no temporary file left behind
    # a torn file (a kill mid-write of a non-atomic writer) is a miss, not an error
    path = next((tmp_path / "c").rglob(f"{key}.json"))
    path.write_text('{"status": "o')
    assert cache.get(key) is None
    assert ResultCache(None).get(key) is None


def test_keys_follow_what_decides_a_reading_and_ignore_labels() -> None:
    s = IndentationSettings()
    k = reading_key("indentation-axisym", DESIGN, TISSUE, s)
    assert k == reading_key("indentation-axisym", DESIGN, TISSUE, IndentationSettings())
    renamed = TISSUE.with_parameter("skin.E_MPa", TISSUE.skin.E_MPa)
    assert k == reading_key("indentation-axisym", DESIGN, renamed, s)
    assert k != reading_key("indentation-axisym", DESIGN,
                            TISSUE.with_parameter("skin.E_MPa", 0.3), s)
    assert k != reading_key("indentation-axisym", DESIGN, TISSUE,
                            replace_settings(s, mesh__h_fine_mm=0.4))
    thick = ThicknessScenario(skin_scale=2.0).apply(TISSUE)
    assert k != reading_key("indentation-axisym", DESIGN, thick, s)


def test_a_variant_key_records_its_start() -> None:
    """A warm-started variant never answers for the same tissue loaded from zero; one
    solved from zero does."""
    from tissuebench.studies.engine import reading_keys

    soft = TISSUE.with_parameter("skin.E_MPa", 0.5 * TISSUE.skin.E_MPa)
    s = IndentationSettings()
    alone = reading_keys(MeshGroup(DESIGN, soft), s)[0][0]
    warm = reading_keys(MeshGroup(DESIGN, TISSUE, (Variant(soft),)), s)[0]
    cold = reading_keys(MeshGroup(DESIGN, TISSUE, (Variant(soft),), variants_from_zero=True), s)[0]
    assert warm[1] != alone and cold[1] == alone
    assert warm[0] == cold[0] == reading_keys(MeshGroup(DESIGN, TISSUE), s)[0][0]
    # with a scenario warm start's hub too: the reference records the hub, a variant
    # solved from zero does not
    thick = ThicknessScenario(skin_scale=2.0)
    hubbed = MeshGroup(DESIGN, thick.apply(TISSUE), (Variant(thick.apply(soft)),),
                       warm_from=TISSUE, variants_from_zero=True)
    keys = reading_keys(hubbed, s)[0]
    assert keys[0] != reading_keys(MeshGroup(DESIGN, thick.apply(TISSUE)), s)[0][0]
    assert keys[1] == reading_keys(MeshGroup(DESIGN, thick.apply(soft)), s)[0][0]
    with pytest.raises(ValueError, match="variants_from_zero"):
        MeshGroup(presets.device("lymphatouch-head"), presets.tissue("suction-3d"),
                  model="suction-3d", forearm=presets.forearm("forearm-nominal"),
                  variants_from_zero=True)


def test_a_group_keeps_one_mesh() -> None:
    thick = ThicknessScenario(skin_scale=2.0).apply(TISSUE)
    with pytest.raises(ValueError, match="thicknesses"):
        MeshGroup(DESIGN, TISSUE, (Variant(thick),))
    with pytest.raises(ValueError, match="model"):
        MeshGroup(DESIGN, TISSUE, model="nope")


def test_design_grid_config_is_checked_before_any_solve() -> None:
    with pytest.raises(ValueError, match="designs"):
        design_grid.validate_config({"designs": ["lymphatouch-head"]})
    with pytest.raises(ValueError, match="skin.eps0"):
        design_grid.validate_config({"tissue": "indent-axisym", "parameters": ["skin.eps0"]})
    with pytest.raises(ValueError, match="unknown config key"):
        design_grid.validate_config({"desings": "grid"})
    with pytest.raises(ValueError, match="layer"):
        design_grid.validate_config({"thickness": [["bone", 2.0]]})
    with pytest.raises(ValueError, match="material_warm_start"):
        design_grid.validate_config({"material_warm_start": "no"})
    cfg = design_grid.validate_config({})
    assert len(cfg["designs"]) == 36 and cfg["tissue"] == "indent-3d"
    assert len(design_grid.build_groups(cfg)) == 36 * 5
    cfg = design_grid.validate_config({"states": ["rest", "flexor"], "thickness": []})
    assert [g.labels["state"] for g in design_grid.build_groups(cfg)[:2]] == ["rest", "flexor"]
    with pytest.raises(Exception, match="state"):
        design_grid.validate_config({"states": ["sleepy"]})
    # the curved-forearm model: its own mesh levels, no muscle scenarios, a real forearm
    with pytest.raises(ValueError, match="model"):
        design_grid.validate_config({"model": "forearm2d"})
    with pytest.raises(ValueError, match="forearm_mesh"):
        design_grid.validate_config({"model": "forearm3d", "forearm_mesh": "huge"})
    with pytest.raises(ValueError, match="forearm_mesh instead"):
        design_grid.validate_config({"model": "forearm3d", "mesh": {"h_fine_mm": 0.4}})
    with pytest.raises(ValueError, match="forearm_symmetry = 'eighth'; allowed: 'quarter', 'half'"):
        design_grid.validate_config({"model": "forearm3d", "forearm_symmetry": "eighth"})
    half = design_grid.validate_config({"model": "forearm3d", "forearm_symmetry": "half"})
    assert design_grid.study_settings(half).mesh.symmetry == "half"
    assert design_grid.study_settings(design_grid.validate_config(
        {"model": "forearm3d"})).mesh.symmetry == "quarter"
    with pytest.raises(ValueError, match="muscle"):
        design_grid.validate_config({"model": "forearm3d", "thickness": [["muscle", 2.0]]})
    with pytest.raises(Exception, match="forearm"):
        design_grid.validate_config({"model": "forearm3d", "forearm": "leg"})
    with pytest.raises(Exception, match="length_mm"):
        design_grid.validate_config({"model": "forearm3d", "forearm_length_mm": -5.0})
    cfg = design_grid.validate_config({"model": "forearm3d", "designs": ["stiffness-meter"]})
    groups = design_grid.build_groups(cfg)
    assert [g.model for g in groups] == ["indentation-forearm3d"] * 5
    skins = [g.forearm.skin_radius_mm - g.forearm.adipose_radius_mm for g in groups]
    assert skins[1] == pytest.approx(0.5 * skins[0]) and skins[2] == pytest.approx(2 * skins[0])
    assert groups[0].forearm.muscle_radius_mm == groups[3].forearm.muscle_radius_mm


@pytest.mark.fe
def test_tiny_design_grid_reads_sensitivities_and_resumes_from_cache(tmp_path: Path) -> None:
    """One corner-tip design, nominal thickness, E_skin at 50 %/200 %, coarse mesh.

    Measured on this config: reading 0.3281 N, S_E_skin 38.30 % warm-started (changes
    -32.4 % and +44.2 %); the default mesh reads 0.3281 N and 38.90 %. Before the
    structured far zone (meshing.axisym) this coarse mesh read 0.3264 N and 37.76 % with
    the perturbations solved cold, 37.79 % warm-started. The 1 % bounds cover that 0.1 %
    path difference and the solver tolerances, and catch a wrong perturbation or a
    reading taken at the wrong force.
    """
    cfg = {"designs": ["grid-d2.0-L1.0-corner0.2"], "tissue": "indent-axisym",
           "parameters": ["skin.E_MPa"], "thickness": [],
           "mesh": {"h_fine_mm": 0.4, "h_contact_mm": 4.0}, "workers": 1,
           "cache_dir": str(tmp_path / "cache"), "output_dir": str(tmp_path / "out"),
           "verbose": False}
    summary = design_grid.main(cfg)
    row = summary.iloc[0]
    assert row.reading_N == pytest.approx(0.3281, rel=0.01)
    assert row.S_E_skin_pct == pytest.approx(38.30, rel=0.01)
    readings = pd.read_csv(tmp_path / "out" / "readings.csv")
    assert len(readings) == 3 and (readings.status == "ok").all()
    assert not readings.cached.any()
    sens = pd.read_parquet(tmp_path / "out" / "sensitivities.parquet")
    assert list(sens.parameter) == ["skin.E_MPa"]
    assert json.loads((tmp_path / "out" / "config.json").read_text())["tissue"] == "indent-axisym"
    # a rerun computes nothing
    again = design_grid.main(cfg)
    assert again.S_E_skin_pct.iloc[0] == row.S_E_skin_pct
    assert pd.read_csv(tmp_path / "out" / "readings.csv").cached.all()
    # The command line draws the study's figure page from the same (cached) readings.
    from tissuebench.studies.cli import main
    from tests.support.study_fixture import toml

    (tmp_path / "grid.toml").write_text(toml({k: v for k, v in cfg.items() if k != "verbose"}))
    assert main(["study", "design-grid", "--config", str(tmp_path / "grid.toml"), "-q"]) == 0
    page = (tmp_path / "out" / "dashboard.html").read_text(encoding="utf-8")
    assert "grid-d2.0-L1.0-corner0.2" in page and page.count("<script") <= 4

    # material_warm_start = false: the perturbed readings are loaded from zero, as a
    # reference is, and cached under their own keys (the reference is reused)
    cold_cfg = {**cfg, "material_warm_start": False}
    design_grid.main(cold_cfg)
    cold = pd.read_csv(tmp_path / "out" / "readings.csv")
    assert list(cold.cached) == [True, False, False]
    from tissuebench.physics.indentation import AxisymIndentationModel

    settings = design_grid.study_settings(design_grid.validate_config(cold_cfg))
    design, tissue = presets.device("grid-d2.0-L1.0-corner0.2"), presets.tissue("indent-axisym")
    for row_cold, row_warm in zip(cold.iloc[1:].itertuples(), readings.iloc[1:].itertuples()):
        alone = AxisymIndentationModel(design, tissue.with_parameter(
            "skin.E_MPa", row_cold.value), settings).solve()
        assert row_cold.indenter_force_N == pytest.approx(alone.indenter_force_N, rel=1e-9)
        assert row_cold.indenter_force_N == pytest.approx(row_warm.indenter_force_N, rel=5e-3)


def test_study_cli_refuses_bad_input_and_writes_nothing(tmp_path: Path) -> None:
    from tissuebench.studies.cli import main

    out = tmp_path / "out"
    assert main(["study", "design-grid", "--designs", "lymphatouch-head", "--out", str(out)]) == 2
    assert main(["study", "design-grid", "--states", "sleepy", "--out", str(out)]) == 2
    bad = tmp_path / "bad.toml"
    bad.write_text("tissue = [")
    assert main(["study", "design-grid", "--config", str(bad), "--out", str(out)]) == 2
    assert not out.exists()


def test_parameter_table_config_and_groups() -> None:
    from tissuebench.studies import parameter_table as pt

    with pytest.raises(ValueError, match="nothing"):
        pt.validate_config({"indenter": None, "suction": None})
    with pytest.raises(ValueError, match="not a suction-head"):
        pt.validate_config({"suction": "stiffness-meter"})
    for bad in ([0.0], [-0.1], [0.5, 0.5], [True], "0.5", [2000.0]):
        with pytest.raises(ValueError, match="friction"):
            pt.validate_config({"friction": bad})
    groups = pt.build_groups(pt.validate_config({}))
    kinds = [g.model for g in groups]
    # each device's tissue group, then its friction groups (frictionless on the frictional
    # path, then the four coefficients): the meter's pin and plate and the suction rim
    assert kinds == ["indentation-axisym"] * 6 + ["suction-3d"] * 6
    # every applicable parameter at 50 % and 200 %: 8 parameters of the fibre sets
    assert [len(g.variants) for g in groups] == [16, 0, 0, 0, 0, 0] * 2
    assert groups[0].local and groups[0].local == groups[6].local  # both devices: local too
    for first in (1, 7):
        assert [g.labels.get("friction") for g in groups[first:first + 5]] == [
            0.0, 0.1, 0.3, 0.5, 0.9]
    from tissuebench.physics.suction import SuctionSettings

    settings = (pt.group_settings(groups[:6], pt.settings_with_mesh({}))
                + pt.group_settings(groups[6:], SuctionSettings()))
    assert [s.contact.friction for s in settings] == [0.0, 0.0, 0.1, 0.3, 0.5, 0.9] * 2
    # the tissue rows keep the jump; every friction row's reading is of descent steps (of
    # pressure increments: the suction head's default already)
    assert [s.force_jump_fraction is None for s in settings[:2]] == [False, True]
    assert all(s.stepping == "adaptive" for s in settings[6:])
    assert [g.model for g in pt.build_groups(pt.validate_config({"friction": []}))] == [
        "indentation-axisym", "suction-3d"]


@pytest.mark.fe
def test_tiny_parameter_table_on_the_stiffness_meter(tmp_path: Path) -> None:
    """E_skin on the coarse mesh: S 38.3 % (as in the design-grid test), the local
    elasticity 0.5490 (a central difference of full solves at E * exp(+-0.02), gap
    tolerance 1e-4 mm: 0.5517; the local one at that tolerance 0.5506; see
    test_sensitivity for the 3 % bound)."""
    from tissuebench.studies import parameter_table as pt

    tab = pt.main({"suction": None, "parameters": ["skin.E_MPa"],
                   "indenter_tissue": "indent-axisym", "friction": [0.5],
                   "mesh": {"h_fine_mm": 0.4, "h_contact_mm": 4.0}, "workers": 1,
                   "cache_dir": str(tmp_path / "c"), "output_dir": str(tmp_path / "o"),
                   "verbose": False})
    row = tab.iloc[0]
    assert row.sensitivity_pct == pytest.approx(38.30, rel=0.01)
    assert row.dlnR_dlnp == pytest.approx(0.5517, rel=0.03)
    assert row.change_50pct_pct < 0 < row.change_200pct_pct
    # Friction holds the skin under the plate: the pin's share falls, -3.60 % at mu 0.5
    # against the frictionless reading of descent steps, 0.327646 N (docs/validation.md,
    # Friction: the coarse mesh's readings; the jump's 0.328118 N is not the reference).
    fr = tab.set_index("parameter").loc["contact.friction"]
    assert fr.value_mu0p5 == 0.5 and fr.status == "ok"
    assert fr.reading_N == pytest.approx(0.327646, rel=1e-5)
    assert fr.change_mu0p5_pct == pytest.approx(-3.595, abs=0.05)
    assert fr.sensitivity_pct == pytest.approx(abs(fr.change_mu0p5_pct))
    assert (tmp_path / "o" / "parameter_table.parquet").is_file()


def test_aperture_sweep_config_groups_and_interpolation() -> None:
    from tissuebench.studies import aperture_sweep as sw

    cfg = sw.validate_config({})
    groups = sw.build_groups(cfg)
    assert len(groups) == 7 and all(g.model == "suction-3d" for g in groups)
    assert groups[0].design.minor_axis_mm == 2.0 and groups[5].design.major_axis_mm == 43.5
    with pytest.raises(ValueError, match="apertures"):
        sw.validate_config({"apertures": [[10.0, 80.0]]})  # minor > major
    with pytest.raises(ValueError, match="pressures_kPa"):
        sw.validate_config({"pressures_kPa": [20.0]})  # above the head's 13.3 kPa
    row = pd.Series({"status": "ok", "curve_pressure_kPa": [5.0, 10.0],
                     "curve_rise_mm": [1.0, 3.0]})
    assert sw.rise_at(row, 7.5) == pytest.approx(2.0)
    assert sw.rise_at(row, 2.5) == pytest.approx(0.5)  # from the unloaded state
    assert math.isnan(sw.rise_at(row, 12.0))  # beyond the curve: not extrapolated
    assert math.isnan(sw.sealed_rise(row))  # a reading without its sealed state
    sealed = pd.concat([row, pd.Series({"sealed_rise_mm": -0.5})])  # sunk with the rim
    assert sw.rise_at(sealed, 2.5) == pytest.approx(0.25)  # from the sealed state
    assert sw.rise_at(sealed, 7.5) == pytest.approx(2.0)
    # A failed reading is read up to its last converged increment, and not beyond it.
    stopped = pd.concat([sealed.drop("status"), pd.Series({"status": "failed"})])
    assert sw.rise_at(stopped, 7.5) == pytest.approx(2.0)
    assert math.isnan(sw.rise_at(stopped, 10.5))
    for curve in (math.nan, [], np.array([])):  # failed before any increment
        assert math.isnan(sw.rise_at(pd.Series({"status": "failed",
                                                "curve_pressure_kPa": curve}), 2.5))
    assert math.isnan(sw.rise_at(pd.Series({"status": "failed"}), 2.5))


def test_aperture_sweep_sensitivities_are_of_the_rise_from_the_seal() -> None:
    """A reading that sinks with the rim: the sensitivity is of what the pressure lifts."""
    from tissuebench.studies import aperture_sweep as sw

    def reading(variant: str, factor: float, sealed: float, top: float) -> dict[str, object]:
        return {"aperture": "a", "major_mm": 2.0, "minor_mm": 2.0, "variant": variant,
                "parameter": "" if variant == "reference" else "skin.E_MPa",
                "factor": factor, "status": "ok", "sealed_rise_mm": sealed,
                "curve_pressure_kPa": [13.3], "curve_rise_mm": [top]}

    readings = pd.DataFrame([reading("reference", 1.0, -0.2, -0.1),
                             reading("perturbed", 0.5, -0.3, -0.1),    # lift 0.2: +100 %
                             reading("perturbed", 2.0, -0.15, -0.1)])  # lift 0.05: -50 %
    rises, sweep = sw.sweep_tables(readings, [13.3])
    assert rises.suction_rise_mm.iloc[0] == pytest.approx(0.1)
    assert rises.rise_mm.iloc[0] == pytest.approx(-0.1)
    assert sweep.sensitivity_pct.iloc[0] == pytest.approx(75.0)  # mean |change| of the lift
    assert sweep.change_50pct_pct.iloc[0] == pytest.approx(100.0)
    summary = sw.markdown_summary(sweep)
    assert "rise -0.100 mm, of it 0.100 mm from the seal" in summary
    assert "not converged through the thickness" in summary  # a 2 mm aperture
    wide = sw.markdown_summary(sweep.assign(minor_mm=28.0))
    assert "not converged" not in wide
    # two solves seal 1.7e-4 mm apart: a change of a 0.1 mm lift resolves to 0.34 %
    assert sweep.resolution_pct.iloc[0] == pytest.approx(0.34)
    assert "Below what these solves resolve" not in summary
    faint = sw.markdown_summary(sweep.assign(sensitivity_pct=0.2))
    assert ("Below what these solves resolve (two solves of one aperture seal up to 0.00017 "
            "mm apart, a share of a small lift): skin.E_MPa for a (0.20 %, resolution "
            "0.34 %).") in faint


def test_an_aperture_sweep_of_no_parameters_reports_its_rises() -> None:
    """``parameters = []``: the references only; the tables hold the rises and the figure
    page draws them."""
    from tissuebench.studies import aperture_sweep as sw
    from tissuebench.studies.cli import study_figures

    readings = pd.DataFrame([
        {"aperture": "a", "major_mm": 16.0, "minor_mm": 16.0, "variant": "reference",
         "status": "ok", "sealed_rise_mm": -0.19, "curve_pressure_kPa": [6.65, 13.3],
         "curve_rise_mm": [0.82, 1.15]},
        {"aperture": "b", "major_mm": 21.75, "minor_mm": 14.0, "variant": "reference",
         "status": "failed", "sealed_rise_mm": -0.2, "curve_pressure_kPa": [6.65],
         "curve_rise_mm": [0.9]}])
    rises, sweep = sw.sweep_tables(readings, [6.65, 13.3])
    assert sweep.empty and len(rises) == 4
    assert rises.suction_rise_mm.iloc[1] == pytest.approx(1.34)
    summary = sw.markdown_summary(sweep, rises)
    assert ("No tissue parameter was perturbed, so there are no sensitivities. The rise at "
            "13.3 kPa (rises.csv has every level):") in summary
    assert "- **a**: rise 1.150 mm, of it 1.340 mm from the seal" in summary
    assert "- **b**: its reading failed (see readings.csv, column reason)" in summary
    assert study_figures("aperture-sweep", {"parameters": []}) == "rises.parquet"
    assert study_figures("aperture-sweep", {"parameters": ["skin.E_MPa"]}) == "sweep.parquet"


def test_aperture_sweep_summary_states_the_depth_trend_from_the_numbers() -> None:
    """The depth probed is computed, not asserted: the deeper layers' share of the
    stiffness sensitivities, per aperture in order of area; a trend that is not monotone
    is said so, and a failed reading leaves its share missing."""
    from tissuebench.studies import aperture_sweep as sw

    def rows(name: str, major: float, minor: float, level: float,
             s: tuple[float, float, float]) -> list[dict[str, object]]:
        return [{"aperture": name, "major_mm": major, "minor_mm": minor,
                 "pressure_kPa": level, "parameter": p, "rise_mm": 0.1,
                 "suction_rise_mm": 0.1, "sensitivity_pct": v}
                for p, v in zip(("skin.E_MPa", "adipose.E_MPa", "muscle.E_MPa"), s)]

    # listed out of order of size: the 20 x 10 ellipse (200 mm^2) lies between the circles
    sweep = pd.DataFrame(rows("big", 30.0, 30.0, 13.3, (30.0, 20.0, 10.0))
                         + rows("small", 2.0, 2.0, 13.3, (90.0, 9.0, 1.0))
                         + rows("mid", 20.0, 10.0, 13.3, (60.0, 15.0, 5.0))
                         + rows("big", 30.0, 30.0, 1.33, (30.0, 5.0, 5.0))
                         + rows("small", 2.0, 2.0, 1.33, (80.0, 10.0, 10.0))
                         + rows("mid", 20.0, 10.0, 1.33, (50.0, 5.0, math.nan))
                         + [{"aperture": "mid", "major_mm": 20.0, "minor_mm": 10.0,
                             "pressure_kPa": 13.3, "parameter": "skin.nu", "rise_mm": 0.1,
                             "suction_rise_mm": 0.1, "sensitivity_pct": 99.0}])
    shares = sw.depth_shares(sweep)
    assert list(shares.aperture) == ["small", "small", "mid", "mid", "big", "big"]
    top = shares[shares.pressure_kPa == 13.3].set_index("aperture")
    assert top.deep_share_pct.to_dict() == pytest.approx({"small": 10.0, "mid": 25.0,
                                                          "big": 50.0})  # nu left out
    assert math.isnan(shares.deep_share_pct.iloc[2])  # mid at 1.33 kPa: muscle failed
    summary = sw.markdown_summary(sweep)
    assert ("At 13.3 kPa the layers below the skin carry 10.0 % of the stiffness "
            "sensitivity for the smallest aperture (small) and 50.0 % for the largest (big): "
            "it grows with every step in size.") in summary
    assert ("At 1.33 kPa the layers below the skin carry 20.0 % of the stiffness "
            "sensitivity for the smallest aperture (small) and 25.0 % for the largest (big): "
            "it grows with every step in size.") in summary  # mid's missing share skipped
    assert ("Most sensitive at 13.3 kPa, per layer: skin: small (90.0 %); adipose: big "
            "(20.0 %); muscle: big (10.0 %).") in summary
    assert "No sensitivity" not in summary  # the top level is complete
    big = (sweep.aperture == "big") & (sweep.pressure_kPa == 13.3)
    text = sw.markdown_summary(sweep.assign(sensitivity_pct=np.where(
        big & (sweep.parameter == "adipose.E_MPa"), 2.0, np.where(
            big & (sweep.parameter == "muscle.E_MPa"), 1.0, sweep.sensitivity_pct))))
    assert ("not monotone in size: it falls from mid to big, and is largest for mid "
            "(25.0 %)") in text  # big: 3 / 33 = 9.1 %
    failed = sweep.assign(sensitivity_pct=np.where(
        (sweep.aperture == "big") & (sweep.parameter == "muscle.E_MPa"), math.nan,
        sweep.sensitivity_pct))
    assert "No sensitivity to muscle.E_MPa: a reading failed" in sw.markdown_summary(failed)
    no_reference = sw.markdown_summary(sweep.assign(rise_mm=np.where(
        sweep.aperture == "mid", math.nan, sweep.rise_mm)))
    assert ("- **mid**: its reference reading failed (see readings.csv, column reason), so "
            "it has no sensitivities at 13.3 kPa.") in no_reference
    # A reference that failed above 1.33 kPa: its lower level is still read.
    partial = sw.markdown_summary(sweep.assign(rise_mm=np.where(
        (sweep.aperture == "mid") & (sweep.pressure_kPa == 13.3), math.nan, sweep.rise_mm)))
    assert ("- **mid**: its reference reading failed (see readings.csv, column reason), so "
            "it has no sensitivities at 13.3 kPa; its levels up to 1.33 kPa are read from "
            "the increments that converged.") in partial
    assert sw.depth_shares(sweep[sweep.parameter == "skin.E_MPa"]).empty  # no deeper layer
    assert sw.depth_shares(pd.DataFrame()).empty  # a sweep of no parameters


@pytest.mark.slow
def test_design_grid_on_the_curved_forearm(tmp_path: Path) -> None:
    """The as-built meter on a 60 mm segment of the nominal 3D forearm (coarse mesh) with
    the fibre set (indent-3d), local mode, through the engine, cached: the curved-forearm
    reading at the protocol force and d ln R / d ln E_skin, on the half model with the
    bones as they are (``forearm_symmetry``, the measured model of the record).

    The 2 % bounds are a regression of the measured numbers (docs/validation.md,
    Curved-forearm indentation through the engine), wider than the spread between solution
    paths (0.45 %); a reading on the flat block, or a derivative taken along the wrong axis
    (the 3D device descends along z, not y), fails them.
    """
    cfg = {"designs": ["stiffness-meter"], "tissue": "indent-3d",
           "parameters": ["skin.E_MPa"], "thickness": [], "model": "forearm3d",
           "forearm_mesh": "coarse", "forearm_length_mm": 60.0, "forearm_symmetry": "half",
           "mode": "local", "workers": 1, "cache_dir": str(tmp_path / "cache"),
           "output_dir": str(tmp_path / "out"), "verbose": False}
    summary = design_grid.main(cfg)
    row = summary.iloc[0]
    assert row.reading_N == pytest.approx(0.33326, rel=0.02)
    assert row.dlnR_dln_E_skin == pytest.approx(0.42294, rel=0.02)
    readings = pd.read_csv(tmp_path / "out" / "readings.csv")
    assert list(readings.variant) == ["reference", "local"]
    assert (readings.status == "ok").all()
    ref = readings.iloc[0]
    assert ref.total_force_N == pytest.approx(3.93, rel=1e-6)
    assert ref.descent_mm == pytest.approx(4.1006, rel=0.02)
    assert ref.plate_force_N > 0.8 * ref.total_force_N  # the plate carries most
    md = (tmp_path / "out" / "summary.md").read_text(encoding="utf-8")
    assert "3D curved forearm" in md and "local sensitivity" in md and "finite" not in md
    assert design_grid.main(cfg).reading_N.iloc[0] == row.reading_N  # from the cache
    assert pd.read_csv(tmp_path / "out" / "readings.csv").cached.all()
    # The command line, from the cache: local mode has no finite metric for the figure
    # page, so it writes the tables and says so (it used to crash drawing the page).
    from tissuebench.studies.cli import main
    from tests.support.study_fixture import toml

    (tmp_path / "grid.toml").write_text(toml({k: v for k, v in cfg.items() if k != "verbose"}))
    assert main(["study", "design-grid", "--config", str(tmp_path / "grid.toml")]) == 0
    assert not (tmp_path / "out" / "dashboard.html").exists()


def test_each_model_kind_has_its_own_source_fingerprint() -> None:
    from tissuebench.studies.engine.cache import SOURCES, code_fingerprint, source_files

    root = Path(__file__).resolve().parents[2]
    for kind, names in SOURCES.items():
        assert all((root / f).exists() for f in names)  # no stale file names
        assert all((root / f).is_file() for f in source_files(kind))
    ind, suc = code_fingerprint("indentation-axisym"), code_fingerprint("suction-3d")
    assert ind != suc and code_fingerprint("indentation-axisym:local:skin.E_MPa") == ind
    assert not [f for f in source_files("indentation-axisym") if f.startswith("physics/suction")]
    with pytest.raises(ValueError, match="model kind"):
        code_fingerprint("nope")


def test_the_source_fingerprint_ignores_docstrings_and_comments_but_not_code() -> None:
    from tissuebench.studies.engine.cache import source_code_hash

    code = 'def f(x):\n    """Twice x."""\n    return 2 * x  # doubled\n'
    documented = ('"""Module."""\n\ndef f(x):\n    """Twice x, measured: 1.0 s."""\n'
                  '    # a comment\n    return 2 * x\n')
    assert source_code_hash(code) == source_code_hash(documented)
    assert source_code_hash(code) != source_code_hash(code.replace("2 * x", "3 * x"))
    assert source_code_hash(code) != source_code_hash(code.replace('"""Twice x."""',
                                                                   'x = "Twice x."'))


def test_group_settings_must_match_the_groups_one_for_one(tmp_path: Path) -> None:
    from tissuebench.studies.engine import evaluate_groups

    group = MeshGroup(presets.device("stiffness-meter"), presets.tissue("indent-axisym"))
    with pytest.raises(ValueError, match="group_settings: 1 for 2 groups"):
        evaluate_groups([group, group], IndentationSettings(), tmp_path,
                        group_settings=[IndentationSettings()])


def test_groups_of_different_settings_share_one_call_and_keep_their_own_keys(
        tmp_path: Path) -> None:
    """The cache answers each group under its own settings: one group solved with the
    force jump and one without, in one call, are the same rows as two calls give."""
    from tissuebench.studies.engine import evaluate_groups

    design, tissue = presets.device("stiffness-meter"), presets.tissue("indent-axisym")
    coarse = replace_settings(IndentationSettings(), mesh__h_fine_mm=0.4)
    plain = replace_settings(coarse, force_jump_fraction=None)
    a = MeshGroup(design, tissue, labels={"part": "jump"})
    b = MeshGroup(design, tissue, labels={"part": "plain"})
    both = evaluate_groups([a, b], coarse, tmp_path / "c1", group_settings=[coarse, plain])
    one = evaluate_groups([a], coarse, tmp_path / "c2")
    two = evaluate_groups([b], plain, tmp_path / "c2")
    assert list(both.key) == [one.key.iloc[0], two.key.iloc[0]]
    assert one.key.iloc[0] != two.key.iloc[0]  # the settings are in the key
    assert both.reading.tolist() == [one.reading.iloc[0], two.reading.iloc[0]]
    assert len(two.curve_total_force_N.iloc[0]) > len(one.curve_total_force_N.iloc[0])
