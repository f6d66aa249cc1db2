"""One design's answers to a study's question: readings and sensitivities over the
thickness scenarios, through the sensitivity engine (one mesh per scenario, warm starts
unless the spec's ``warm_start`` is false, the on-disk cache), and the details of a
chosen design for the dashboard.

Everything goes through :func:`studies.engine.evaluate_groups` with its
:class:`~studies.engine.cache.ResultCache`: a trial re-run after a kill (its parameters
re-queued) reads what it had already computed from the cache and computes nothing twice.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import pandas as pd

from tissuebench.designspace import presets
from tissuebench.designspace.scenario import NOMINAL, ThicknessScenario
from tissuebench.designspace.tissue import TissueStack
from tissuebench.physics.sensitivity import applicable_parameters, finite_metric_pct
from tissuebench.studies.engine import (
    FRICTION_PARAMETER, INDENTATION_KINDS, MeshGroup, evaluate_groups,
    friction_settings, scenario_warm_starts, tornado_friction,
)
from tissuebench.studies.optimisation.objectives import ScenarioReading
from tissuebench.studies.optimisation.spec import StudySpec, confirm_forearm, with_friction


class EvaluationFailed(Exception):
    """A reading of the trial failed (meshing or solve); the message says which and why.

    Attributes:
        counts: cache entries ``computed`` and ``cached`` before the failure was known.
    """

    def __init__(self, message: str, counts: dict[str, int] | None = None) -> None:
        super().__init__(message)
        self.counts = counts or {"computed": 0, "cached": 0}


def reference_tissue(spec: StudySpec) -> TissueStack:
    """The study's tissue preset in its physiological state."""
    return presets.apply_state(presets.tissue(spec["tissue"]), spec["state"])


def solver_settings(spec: StudySpec, confirm: bool = False) -> Any:
    """The model's solver settings at the study's mesh level, or (``confirm``) those of
    the confirming model of a multi-fidelity study at its ``confirm.mesh`` level."""
    if confirm:
        c = spec["confirm"]
        return with_friction(spec.device.confirm_settings(c["model"], c["mesh"]), spec.data)
    return with_friction(spec.device.solver_settings(spec["mesh"]), spec.data)


def _group(spec: StudySpec, design: Any, sc: ThicknessScenario, names: tuple[str, ...],
           finite: bool, local: bool) -> MeshGroup:
    labels = {"scenario": sc.name, "skin_scale": sc.skin_scale,
              "adipose_scale": sc.adipose_scale, "muscle_scale": sc.muscle_scale}
    group = spec.device.study_group(reference_tissue(spec), design, sc, names, finite, local,
                                    labels, forearm=spec["forearm"])
    return _without_warm_starts(spec, group)


def _without_warm_starts(spec: StudySpec, group: MeshGroup) -> MeshGroup:
    """``group`` with every reading from the unloaded state where the spec turns warm
    starts off (``warm_start = false``; indentation groups: suction reads from zero)."""
    if spec["warm_start"] or group.model not in INDENTATION_KINDS:
        return group
    return dataclasses.replace(group, variants_from_zero=True)


def reading_text(row: pd.Series, layers: dict[str, str] | None = None) -> str:
    """Which reading a row of the engine is, in words: its scenario with the layer
    thicknesses (``layers``: scenario -> :meth:`MeshGroup.layers_text`) and the tissue
    parameter it varies, e.g. ``scenario skin50 (skin 0.6 mm, adipose 4 mm, muscle 10
    mm), skin.E_MPa x 2``."""
    scenario = str(row.get("scenario"))
    where = f"scenario {scenario}"
    if layers and scenario in layers:
        where += f" ({layers[scenario]})"
    variant = row.get("variant")
    if variant == "perturbed":
        what = f"{row.get('parameter')} x {float(row.get('factor')):g}"
    elif variant == "local":
        what = f"local sensitivity d ln R / d ln {row.get('parameter')}"
    else:
        what = str(variant)
    return f"{where}, {what}"


def _check(rows: pd.DataFrame, counts: dict[str, int],
           layers: dict[str, str] | None = None) -> None:
    bad = rows[rows.status != "ok"]
    if len(bad):
        first = bad.iloc[0]
        raise EvaluationFailed(f"{len(bad)} of {len(rows)} readings failed; first: "
                               f"{reading_text(first, layers)}: {first.reason}", counts)


def sensitivities(spec: StudySpec, rows: pd.DataFrame) -> pd.DataFrame:
    """One row per (scenario, parameter): the reading and the sensitivity (signed local
    elasticity ``dlnR_dlnp`` or finite ``sensitivity_pct``) from the engine's rows, and a
    ``note`` where a local value is less accurate than it should be (empty otherwise;
    :func:`physics.sensitivity.indentation_local_sensitivities`)."""
    out = []
    for scenario, g in rows.groupby("scenario", sort=False):
        ref = g[g.variant == "reference"].iloc[0]
        base = {"scenario": scenario, "skin_scale": ref.skin_scale,
                "adipose_scale": ref.adipose_scale, "muscle_scale": ref.muscle_scale,
                "reading": float(ref.reading),
                "max_skin_log_strain": float(ref.max_log_strain_skin)}
        for p in dict.fromkeys(g.parameter.dropna()):
            note = ""
            if spec["sensitivity"] == "local":
                loc = g[(g.variant == "local") & (g.parameter == p)]
                value = float(loc.elasticity.iloc[0])
                reason = loc.reason.iloc[0]  # "" where the value is as accurate as designed
                note = reason if isinstance(reason, str) else ""
            else:
                gp = g[(g.variant == "perturbed") & (g.parameter == p)]
                _, value = finite_metric_pct(float(ref.reading), gp.reading.to_numpy())
            out.append({**base, "parameter": p, "sensitivity": value, "note": note})
    return pd.DataFrame(out)


def evaluate_design(spec: StudySpec, design: Any, say: Any = None, confirm: bool = False
                    ) -> tuple[list[ScenarioReading], pd.DataFrame, dict[str, int]]:
    """The design read on every scenario of the study, with the objectives' sensitivities:
    on the study's model, or (``confirm``) on the confirming model of a multi-fidelity
    study (``spec["confirm"]``), over the same scenarios.

    Returns the per-scenario answers (nominal first), the long sensitivity table and the
    count of cache entries ``computed`` and ``cached`` (served from the cache).

    Raises:
        EvaluationFailed: any reading failed.
    """
    local = spec["sensitivity"] == "local"
    scenarios = spec.scenarios()
    groups = [_group(spec, design, sc, spec.parameters, not local, local) for sc in scenarios]
    if confirm:
        c, forearm = spec["confirm"], confirm_forearm(spec.data)
        groups = [spec.device.confirm_group(g, sc, c["model"], forearm)
                  for g, sc in zip(groups, scenarios)]
    hub = NOMINAL.apply(reference_tissue(spec))
    if (spec["warm_start"] and spec.device.scenario_warm_start
            and any(g.reference == hub for g in groups)):
        # The other thickness scenarios start from the nominal reading (a hub no scenario
        # reads would cost a reading of its own).
        groups = scenario_warm_starts(groups, hub)
    rows = evaluate_groups(groups, solver_settings(spec, confirm), spec["cache_dir"],
                           workers=1, say=say or (lambda _: None))
    keys = rows.drop_duplicates("key")  # the local rows of a group share one entry
    counts = {"computed": int((~keys.cached.astype(bool)).sum()),
              "cached": int(keys.cached.astype(bool).sum())}
    _check(rows, counts, {str(g.labels["scenario"]): g.layers_text() for g in groups})
    sens = sensitivities(spec, rows)
    answers = []
    for scenario, g in sens.groupby("scenario", sort=False):
        answers.append(ScenarioReading(
            str(scenario), float(g.reading.iloc[0]),
            {str(p): float(v) for p, v in zip(g.parameter, g.sensitivity)},
            float(g.max_skin_log_strain.iloc[0])))
    if any(not math.isfinite(v) for a in answers for v in a.sensitivity.values()):
        raise EvaluationFailed("a sensitivity is not finite", counts)
    return answers, sens, counts


def design_details(spec: StudySpec, designs: Sequence[Any], workers: int = 1,
                   say: Callable[[str], None] | None = None) -> list[dict[str, pd.DataFrame]]:
    """The chosen designs' tornados (every tissue parameter at 50 %/200 %, nominal
    thickness) and loading curves at nominal thickness; cached like every reading, and
    solved in ``workers`` processes across the designs in one call (one mesh group per
    design for its tornado, and one per design for its curve, with its own settings), so
    a quick design's curve runs while a slow design's tornado is still solving.

    The tornado has a row ``contact.friction`` too (the pin and plate, or the rim): the
    reading at the coefficient ``engine.tornado_friction`` gives for the study's own (its
    ``factor`` column holds
    that coefficient, not a factor), its change against the study's reading on the same
    loading path, and that change's magnitude as its ``sensitivity_pct``.

    Returns, per design, ``{"tornado": parameter, factor, change_pct, sensitivity_pct;
    "curve": the loading curve columns}``.
    """
    if not designs:
        return []
    quiet: Callable[[str], None] = say if say is not None else (lambda _: None)
    names = applicable_parameters(reference_tissue(spec))
    groups = [dataclasses.replace(g, labels={**g.labels, "design": k}) for k, g in enumerate(
        _group(spec, d, NOMINAL, names, finite=True, local=False) for d in designs)]
    settings = solver_settings(spec)
    each = [settings] * len(groups)
    curve_settings = spec.device.curve_settings(settings)
    mu0 = float(spec.data.get("friction", 0.0))
    mu_bar = tornado_friction(mu0)
    # The friction bar: the nominal reading at another coefficient, against the reading
    # of the same loading path (a frictionless study's own readings take the force jump:
    # its bar's base is read again on the frictional path, engine.friction_settings).
    levels = [mu_bar] + ([0.0] if mu0 == 0 else [])
    frictional = [MeshGroup(g.design, g.reference, (), {**g.labels, "part": "friction",
                                                        "friction": mu},
                            model=g.model, forearm=g.forearm)
                  for g in groups for mu in levels]
    tornados = [dataclasses.replace(g, labels={**g.labels, "part": "tornado"})
                for g in groups]
    # The longest groups go first: the tornados, then the friction readings, the curves.
    groups = tornados + frictional
    each += [friction_settings(settings, g.labels["friction"]) for g in frictional]
    if curve_settings is not None:
        # The curve's own solve is for the curve only: the tornado compares readings
        # taken on the same path.
        curves = [MeshGroup(g.design, g.reference, (), {**g.labels, "part": "curve"},
                            model=g.model, forearm=g.forearm) for g in tornados]
        groups += curves
        each += [curve_settings] * len(curves)
    x, y = spec.device.curve["x"], spec.device.curve["y"]
    all_rows = evaluate_groups(groups, settings, spec["cache_dir"], workers=workers,
                               say=quiet, group_settings=each)
    rows = all_rows[all_rows.part == "tornado"]
    curve_rows = all_rows[all_rows.part == "curve"] if curve_settings is not None else rows
    friction_rows = all_rows[all_rows.part == "friction"]
    refs = rows[rows.variant == "reference"].set_index("design")
    curve_refs = curve_rows[curve_rows.variant == "reference"].set_index("design")
    out = []
    for k in range(len(designs)):
        ref = refs.loc[k]
        tornado = []
        for p in names:
            gp = rows[(rows.design == k) & (rows.variant == "perturbed") & (rows.parameter == p)]
            changes, metric = finite_metric_pct(float(ref.reading), gp.reading.to_numpy())
            for f, c in zip(gp.factor, changes):
                tornado.append({"parameter": p, "factor": float(f), "change_pct": float(c),
                                "sensitivity_pct": metric})
        mine = friction_rows[friction_rows.design == k].set_index("friction").reading
        if len(mine):
            base = float(ref.reading) if mu0 > 0 else float(mine.loc[0.0])
            changes, metric = finite_metric_pct(base, [float(mine.loc[mu_bar])])
            tornado.append({"parameter": FRICTION_PARAMETER, "factor": mu_bar,
                            "change_pct": float(changes[0]), "sensitivity_pct": metric})
        cref = curve_refs.loc[k]
        curve = pd.DataFrame({x: _listed(cref.get(f"curve_{x}")),
                              y: _listed(cref.get(f"curve_{y}"))})
        out.append({"tornado": pd.DataFrame(tornado), "curve": curve})
    return out


def _listed(value: Any) -> list[float]:
    """A cached curve column, or [] where the entry predates curves."""
    return [float(v) for v in value] if isinstance(value, (list, tuple)) else []
