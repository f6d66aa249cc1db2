"""The published indenter design study (docs/model.md): which tip reads what.

For every geometry of the grid preset, at rest, on the 3D fibre-reinforced indentation
fit (``indent-3d``) by default: the reading (indenter force at 3.93 N total), the finite
50 %/200 % sensitivity to E_skin, E_adipose, E_muscle and the toe strain eps0, the ratio of
the skin sensitivity to each of the others, and the same with skin and with adipose at
50 % and 200 % of their nominal thickness.

Each (design, thickness) pair is one mesh group of ``1 + 2 x len(parameters)`` readings
(``studies.engine``): one mesh, the perturbations warm-started from the reference, every
reading cached on disk, groups spread over worker processes. On the flat block each
design's thickness scenarios start from its nominal-thickness reading
(``scenario_warm_start``, ``physics.indentation.warm_start``; readings within the fibre set's
end-point spread of cold ones, about 40 % fewer Newton iterations for those references).
``material_warm_start = false`` solves every perturbed reading from the unloaded state
instead, as the protocol loads a device: about twice the iterations, for designs whose
readings depend on the start (long pins on thin skin moved up to 3.2 % in
``benchmarks.audit_warm_starts``); such readings are cached under their own keys.

Run ``tissuebench study design-grid [--config FILE.toml] [--out DIR] [--workers K]`` or
call :func:`main` with a config dict. Writes ``readings.csv`` (one row per solve),
``sensitivities.csv`` and ``.parquet`` (one row per design, scenario and parameter),
``summary.csv`` / ``.parquet`` (one row per design and scenario, wide) and ``summary.md``.
``model = "forearm3d"`` reads every design on the 3D curved forearm instead
(``physics.indentation.forearm3d``; ``forearm`` preset, ``forearm_mesh`` level,
``forearm_symmetry``), its layer
thicknesses scaled by the same scenarios (radii moved, ``ThicknessScenario.apply_forearm``):
the high-fidelity check of the flat block, at minutes per reading.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
from typing import Any

import pandas as pd

from tissuebench.studies.engine.cache import settings_dict
from tissuebench.studies.provenance import study_provenance
from tissuebench.designspace import presets
from tissuebench.designspace.errors import is_finite_number, shown
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.scenario import NOMINAL, ThicknessScenario
from tissuebench.designspace.vocabulary import LAYER_NAMES
from tissuebench.physics.indentation import settings_with_mesh
from tissuebench.physics.sensitivity import FINITE_FACTORS, check_parameter, finite_metric_pct
from tissuebench.studies.engine import (
    FOREARM_INDENTATION, MeshGroup, default_workers, evaluate_groups, perturbations,
    scenario_warm_starts,
)
from tissuebench.studies.outputs import (
    check_out_dir, check_workers, merge_config, progress_printer, write_study,
)

PARAMETER_LABELS = {"skin.E_MPa": "E_skin", "adipose.E_MPa": "E_adipose",
                    "muscle.E_MPa": "E_muscle", "skin.eps0": "eps0",
                    "skin.nu": "nu_skin", "adipose.nu": "nu_adipose", "muscle.nu": "nu_muscle",
                    "skin.E_f_MPa": "E_f", "contact.friction": "mu_friction"}

DEFAULT_CONFIG: dict[str, Any] = {
    "designs": "grid",  # "grid" (the 36 presets) or a list of device preset names
    "tissue": "indent-3d",
    "states": ["rest"],  # physiological states: rest, flexor, extensor, occlusion
    "parameters": ["skin.E_MPa", "adipose.E_MPa", "muscle.E_MPa", "skin.eps0"],
    "factors": list(FINITE_FACTORS),
    "thickness": [["skin", 0.5], ["skin", 2.0], ["adipose", 0.5], ["adipose", 2.0]],
    "model": "axisym",  # "axisym" (flat layered block, fast) or "forearm3d" (3D curved arm)
    "forearm": "forearm-nominal",  # forearm3d: forearm preset
    "forearm_mesh": "default",  # forearm3d: "coarse", "default" or "fine"
    "forearm_length_mm": None,  # forearm3d: segment length override, mm (None: the preset's)
    "forearm_symmetry": "quarter",  # forearm3d: "quarter" (bones mirrored) or "half"
    "mode": "finite",  # "finite" (50 %/200 %), "local" (d ln R / d ln p) or "both"
    "mesh": {},  # AxisymMeshSizes overrides, e.g. {"h_fine_mm": 0.4}
    "scenario_warm_start": True,  # axisym: thickness scenarios start from the nominal reading
    "material_warm_start": True,  # perturbed readings start from their scenario's reading
    "workers": None,  # None: one per core
    "cache_dir": "tissuebench-out/cache",
    "output_dir": "tissuebench-out/design-grid",
    "verbose": True,
}
"""The full study. Every key may be overridden."""


def validate_config(config: dict[str, Any] | None) -> dict[str, Any]:
    """Defaults updated by ``config``, every name and number checked before any solve.

    Raises:
        ValueError: naming the key, the value and what is allowed.
    """
    cfg = merge_config(DEFAULT_CONFIG, config)
    names = list(presets.GRID_NAMES) if cfg["designs"] == "grid" else list(cfg["designs"])
    if not names:
        raise ValueError("designs = [] is invalid; allowed: 'grid' or at least one indenter preset")
    for n in names:
        if not isinstance(presets.DEVICES.get(n), IndenterDesign):
            raise ValueError(f"designs: {shown(n)} is not an indenter preset; allowed: 'grid' or "
                             f"names like {shown(presets.GRID_NAMES[0])}")
    cfg["designs"] = names
    tissue = presets.tissue(cfg["tissue"])
    if not cfg["states"]:
        raise ValueError("states = [] is invalid; allowed: at least one of rest, flexor, "
                         "extensor, occlusion")
    for st in cfg["states"]:
        presets.apply_state(tissue, st)  # DesignError naming the state if unknown
    for p in cfg["parameters"]:
        check_parameter(tissue, p)
    for f in cfg["factors"]:
        if not (is_finite_number(f) and 0 < f < 100 and f != 1):
            raise ValueError(f"factors: {shown(f)}; allowed: numbers in (0, 100) other than 1")
    for item in cfg["thickness"]:
        if not (isinstance(item, list) and len(item) == 2 and isinstance(item[0], str)
                and is_finite_number(item[1])):
            raise ValueError(f"thickness = {shown(item)} is invalid; allowed: [layer, scale] "
                             "pairs such as [\"skin\", 0.5]")
        layer, scale = item
        if layer not in LAYER_NAMES:
            raise ValueError(f"thickness: layer {shown(layer)}; allowed: skin, adipose, muscle")
        thickness_scenario(layer, float(scale))  # validates the range
    if cfg["mode"] not in ("finite", "local", "both"):
        raise ValueError(f"mode = {shown(cfg['mode'])}; allowed: 'finite', 'local', 'both'")
    if cfg["model"] not in MODELS:
        raise ValueError(f"model = {shown(cfg['model'])}; allowed: {', '.join(map(repr, MODELS))}")
    if cfg["model"] == "forearm3d":
        from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_MESHES

        if cfg["forearm_mesh"] not in FOREARM_INDENT_MESHES:
            raise ValueError(f"forearm_mesh = {shown(cfg['forearm_mesh'])}; allowed: "
                             f"{', '.join(map(repr, FOREARM_INDENT_MESHES))}")
        if cfg["mesh"]:
            raise ValueError(f"mesh = {shown(cfg['mesh'])} is invalid (it sizes the flat "
                             "block); allowed with model = 'forearm3d': {} (set forearm_mesh "
                             "instead)")
        base_forearm(cfg)  # DesignError naming the preset or the length
        if cfg["forearm_symmetry"] not in FOREARM_SYMMETRIES:
            raise ValueError(f"forearm_symmetry = {shown(cfg['forearm_symmetry'])}; allowed: "
                             f"{', '.join(map(repr, FOREARM_SYMMETRIES))}")
        if any(layer == "muscle" for layer, _ in cfg["thickness"]):
            raise ValueError("thickness: muscle scenarios do not apply to model = 'forearm3d' "
                             "(the bones fix the muscle radius); allowed layers: skin, adipose")
    settings_with_mesh(cfg["mesh"])
    for key in ("scenario_warm_start", "material_warm_start"):
        if not isinstance(cfg[key], bool):
            raise ValueError(f"{key} = {shown(cfg[key])}; allowed: true or false")
    check_workers(cfg["workers"])
    return cfg


MODELS = ("axisym", "forearm3d")
"""``model``: the flat layered block (axisymmetric) or the 3D curved forearm."""

FOREARM_SYMMETRIES = ("quarter", "half")
"""``forearm_symmetry``: a quarter model with the bones mirrored at their mean radius (the
mesh levels' own), or a half model with the bones as they are (docs/validation.md,
Forearm symmetry)."""


def base_forearm(cfg: dict[str, Any]) -> ForearmGeometry:
    """The config's forearm (preset, with ``forearm_length_mm`` if given); validated."""
    forearm = presets.forearm(cfg["forearm"])
    length = cfg["forearm_length_mm"]
    if length is not None:
        if isinstance(length, bool) or not isinstance(length, (int, float)):
            raise ValueError(f"forearm_length_mm = {shown(length)}; allowed: a number of mm or None")
        forearm = dataclasses.replace(forearm, length_mm=float(length))
    return forearm


def study_settings(cfg: dict[str, Any]) -> Any:
    """The solver settings of the config's model (what the engine hashes with each key)."""
    if cfg["model"] == "forearm3d":
        from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_MESHES, ForearmIndentationSettings

        mesh = FOREARM_INDENT_MESHES[cfg["forearm_mesh"]]
        if cfg["forearm_symmetry"] != mesh.symmetry:
            mesh = dataclasses.replace(mesh, symmetry=cfg["forearm_symmetry"])
        return ForearmIndentationSettings(mesh=mesh)
    return settings_with_mesh(cfg["mesh"])


def thickness_scenario(layer: str, scale: float) -> ThicknessScenario:
    """One layer's thickness scaled by ``scale``, named e.g. ``skin50``."""
    kwargs: dict[str, Any] = {f"{layer}_scale": scale, "name": f"{layer}{100 * scale:.0f}"}
    return ThicknessScenario(**kwargs)


def scenarios(cfg: dict[str, Any]) -> list[ThicknessScenario]:
    """Nominal, then one scenario per (layer, scale) of the config."""
    out = [NOMINAL]
    for layer, scale in cfg["thickness"]:
        out.append(thickness_scenario(layer, float(scale)))
    return out


def build_groups(cfg: dict[str, Any]) -> list[MeshGroup]:
    """One mesh group per (design, state, thickness scenario). On the flat block with
    ``scenario_warm_start``, each (design, state)'s thickness scenarios start from its
    nominal-thickness reading (``studies.engine.scenario_warm_starts``)."""
    groups = []
    for name, state in itertools.product(cfg["designs"], cfg["states"]):
        design = presets.device(name)
        base = presets.apply_state(presets.tissue(cfg["tissue"]), state)
        own = []
        for sc in scenarios(cfg):
            ref = sc.apply(base)
            finite = cfg["mode"] in ("finite", "both")
            variants = perturbations(ref, cfg["parameters"] if finite else [], cfg["factors"])
            local = tuple(cfg["parameters"]) if cfg["mode"] in ("local", "both") else ()
            labels = {"design": name, "state": state, "scenario": sc.name}
            cold = not cfg["material_warm_start"]
            if cfg["model"] == "forearm3d":
                own.append(MeshGroup(design, ref, variants, labels, model=FOREARM_INDENTATION,
                                     local=local, forearm=sc.apply_forearm(base_forearm(cfg)),
                                     variants_from_zero=cold))
            else:
                own.append(MeshGroup(design, ref, variants, labels, local=local,
                                     variants_from_zero=cold))
        if cfg["model"] == "axisym" and cfg["scenario_warm_start"]:
            own = scenario_warm_starts(own, NOMINAL.apply(base))
        groups += own
    return groups


def sensitivity_table(readings: pd.DataFrame) -> pd.DataFrame:
    """One row per (design, scenario, parameter): the finite metric and its parts, and the
    local elasticity ``dlnR_dlnp`` where it was asked for."""
    rows = []
    for (design, state, scenario), g in readings.groupby(["design", "state", "scenario"],
                                                         sort=False):
        ref = g[g.variant == "reference"].iloc[0]
        r0 = float(ref.indenter_force_N) if ref.status == "ok" else math.nan
        local = g[g.variant == "local"].set_index("parameter") if "elasticity" in g else None
        params = list(dict.fromkeys(g[g.variant != "reference"].parameter))
        for p in params:
            gp = g[(g.variant == "perturbed") & (g.parameter == p)]
            # mode "local" reads no perturbations: no finite metric then
            changes: Any = []
            metric = math.nan
            if len(gp):
                changes, metric = finite_metric_pct(r0, gp.indenter_force_N.to_numpy())
            ok = bool((gp.status == "ok").all()) and math.isfinite(r0)
            row: dict[str, Any] = {
                "design": design, "state": state, "scenario": scenario, "parameter": p,
                "parameter_label": PARAMETER_LABELS.get(p, p),
                "reading_N": r0,
                "sensitivity_pct": metric if ok else math.nan,
                "status": "ok" if ok else "failed",
            }
            for f, c in zip(gp.factor if len(gp) else [], changes):
                row[f"change_{100 * f:.0f}pct_pct"] = float(c)
            if local is not None and p in local.index:
                row["dlnR_dlnp"] = float(local.loc[p, "elasticity"])
                if local.loc[p, "status"] != "ok":
                    row["status"] = "failed"
            rows.append(row)
    return pd.DataFrame(rows)


def summary_table(sens: pd.DataFrame) -> pd.DataFrame:
    """Wide: one row per (design, state, scenario) with each parameter's sensitivity and the
    ratios of the skin sensitivity to each other parameter's."""
    keys = ["design", "state", "scenario"]
    out = sens.groupby(keys, sort=False).reading_N.first().reset_index()
    for value, fmt in (("sensitivity_pct", "S_{}_pct"), ("dlnR_dlnp", "dlnR_dln_{}")):
        if value not in sens or sens[value].isna().all():
            continue
        wide = sens.pivot_table(index=keys, columns="parameter_label", values=value,
                                sort=False, dropna=False)
        wide.columns = [fmt.format(c) for c in wide.columns]
        out = out.merge(wide.reset_index(), on=keys)
    if "S_E_skin_pct" in out:
        for c in [c for c in out.columns if c.startswith("S_") and c != "S_E_skin_pct"]:
            label = c[2:-4]
            out[f"skin_over_{label}"] = out["S_E_skin_pct"] / out[c]
    return out


def markdown_summary(summary: pd.DataFrame, cfg: dict[str, Any]) -> str:
    """A short account of what the numbers say."""
    where = ("the flat layered block (axisymmetric)" if cfg["model"] == "axisym" else
             f"the 3D curved forearm `{cfg['forearm']}` ({cfg['forearm_mesh']} mesh)")
    metrics = []
    if cfg["mode"] in ("finite", "both"):
        metrics.append("finite sensitivity = mean |relative change| of the reading at "
                       f"{', '.join(f'{100 * f:.0f} %' for f in cfg['factors'])} of each "
                       "parameter")
    if cfg["mode"] in ("local", "both"):
        metrics.append("local sensitivity = d ln R / d ln p at the fixed total force "
                       "(direct differentiation, columns `dlnR_dln_*`)")
    lines = [f"# Design grid on `{cfg['tissue']}`", "", f"Model: {where}.", "",
             f"{summary.design.nunique()} designs x {summary.scenario.nunique()} thickness "
             f"scenarios; {'; '.join(metrics)}.", ""]
    nom = summary[(summary.scenario == "nominal") & (summary.state == cfg["states"][0])]
    if len(nom) and "S_E_skin_pct" not in nom and "dlnR_dln_E_skin" in nom:
        best = nom.sort_values("dlnR_dln_E_skin", ascending=False).iloc[0]
        lines.append(f"- Most skin-sensitive at nominal thickness: **{best.design}** "
                     f"(d ln R / d ln E_skin {best.dlnR_dln_E_skin:.3f}, reading "
                     f"{best.reading_N:.3f} N).")
    if len(nom) and "S_E_skin_pct" in nom:
        best = nom.sort_values("S_E_skin_pct", ascending=False).iloc[0]
        lines.append(f"- Most skin-sensitive at nominal thickness: **{best.design}** "
                     f"(S_E_skin {best.S_E_skin_pct:.1f} %, reading {best.reading_N:.3f} N).")
        if "skin_over_E_adipose" in nom:
            sel = nom.sort_values("skin_over_E_adipose", ascending=False).iloc[0]
            lines.append(f"- Most selective for skin over adipose: **{sel.design}** (ratio "
                         f"{sel.skin_over_E_adipose:.2f}).")
        if "S_E_adipose_pct" in nom:
            deep = nom.sort_values("S_E_adipose_pct", ascending=False).iloc[0]
            lines.append(f"- Most adipose-sensitive: **{deep.design}** (S_E_adipose "
                         f"{deep.S_E_adipose_pct:.1f} %).")
    if "S_E_skin_pct" in summary:
        spread = summary.groupby("design").S_E_skin_pct.agg(["min", "max"])
        worst = (spread["max"] - spread["min"]).sort_values(ascending=False)
        if len(worst):
            lines.append(f"- Thickness moves S_E_skin most for **{worst.index[0]}** "
                         f"({spread.loc[worst.index[0], 'min']:.1f}-"
                         f"{spread.loc[worst.index[0], 'max']:.1f} %) and least for "
                         f"**{worst.index[-1]}**.")
    lines += ["", "Tables: `summary.csv` (wide), `sensitivities.csv` (long), `readings.csv` "
              "(every solve, with Newton iterations and cache status).", ""]
    return "\n".join(lines)


def main(config: dict[str, Any] | None = None) -> pd.DataFrame:
    """Run the study (cached readings are reused); returns the summary table."""
    cfg = validate_config(config)
    out_dir = check_out_dir(cfg["output_dir"])
    say = progress_printer(cfg["verbose"])
    settings = study_settings(cfg)
    groups = build_groups(cfg)
    workers = cfg["workers"] or default_workers()
    say(f"design grid: {len(groups)} mesh groups x {1 + len(groups[0].variants)} readings, "
        f"{workers} worker(s), cache {cfg['cache_dir']}")
    t0 = time.perf_counter()
    readings = evaluate_groups(groups, settings, cfg["cache_dir"], workers=workers, say=say)
    sens = sensitivity_table(readings)
    summary = summary_table(sens)
    write_study(out_dir, {"readings": readings, "sensitivities": sens, "summary": summary},
                ["sensitivities", "summary"], markdown_summary(summary, cfg), cfg,
                study_provenance(groups, cfg.get("mesh"), settings_dict(settings)))
    failed = int((readings.status != "ok").sum())
    say(f"{len(readings)} readings ({int((~readings.cached).sum())} computed, {failed} failed) "
        f"in {time.perf_counter() - t0:.1f} s; tables in {out_dir}")
    return summary
