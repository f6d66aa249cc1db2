"""The full one-at-a-time sensitivity table: every tissue parameter, both devices as built.

For each device, its reading at the reference tissue and at 50 % and 200 % of each tissue
parameter that applies (E and nu of each layer, skin eps0 and E_f; nu perturbed towards
and away from incompressibility, see ``physics.sensitivity``), on one mesh per device.
Each device also gets the local elasticity d ln R / d ln p at the reference (at the
indenter's fixed total force, at the suction head's fixed pressure).

Devices (defaults): the stiffness meter on the axisymmetric block with the 3D
indentation fit (``indent-3d``), and the suction head on the nominal 3D forearm with the
3D suction fit (``suction-3d``). Either can be switched off.

The contact's Coulomb friction is a row too, ``contact.friction``, for each device (the
pin and plate, the suction rim): the reference tissue read at each
coefficient of ``friction`` (default ``engine.FRICTION_LEVELS``), each from zero along its
own loading path, against the frictionless reading of that path (``reading_<unit>`` of the
row; ``engine.friction_settings``); its metric is the mean |change| over
those coefficients (columns ``value_mu<c>``, ``reading_mu<c>_<unit>``, ``change_mu<c>_pct``,
``<c>`` with ``p`` for the decimal point: ``mu0p5``).

Run ``tissuebench study parameter-table [--config FILE.toml] [--out DIR]`` or call
:func:`main`. Writes ``parameter_table.csv`` / ``.parquet`` (one row per device and
parameter), ``readings.csv`` and ``summary.md``.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pandas as pd

from tissuebench.studies.engine.cache import settings_dict
from tissuebench.studies.provenance import study_provenance
from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError, shown
from tissuebench.designspace.vocabulary import DEVICES
from tissuebench.physics.indentation import settings_with_mesh
from tissuebench.physics.solver.contact import FRICTION_MAX
from tissuebench.physics.sensitivity import (
    FINITE_FACTORS, applicable_parameters, check_parameter, finite_metric_pct,
)
from tissuebench.studies.devices import device_adapter
from tissuebench.studies.engine import (
    FOREARM_KINDS, FRICTION_LEVELS, FRICTION_PARAMETER, INDENTATION,
    READING_UNITS, SUCTION, MeshGroup, default_workers, evaluate_groups, friction_settings,
    perturbations,
)
from tissuebench.studies.outputs import (
    check_out_dir, check_workers, merge_config, progress_printer, write_study,
)

DEFAULT_CONFIG: dict[str, Any] = {
    "indenter": "stiffness-meter",  # None to skip
    "indenter_tissue": "indent-3d",
    "suction": "lymphatouch-head",  # None to skip
    "suction_tissue": "suction-3d",
    "forearm": "forearm-nominal",
    "parameters": None,  # None: every parameter that applies to each tissue
    "factors": list(FINITE_FACTORS),
    "local": True,  # also d ln R / d ln p (one back-substitution per parameter)
    "friction": list(FRICTION_LEVELS),  # Coulomb coefficients of the friction row; [] skips it
    "mesh": {},  # AxisymMeshSizes overrides for the indentation model
    "workers": None,
    "cache_dir": "tissuebench-out/cache",
    "output_dir": "tissuebench-out/parameter-table",
    "verbose": True,
}


def validate_config(config: dict[str, Any] | None) -> dict[str, Any]:
    """Defaults updated by ``config``, every name checked before any solve."""
    cfg = merge_config(DEFAULT_CONFIG, config)
    if cfg["indenter"] is None and cfg["suction"] is None:
        raise ValueError("indenter = None and suction = None are invalid (nothing to tabulate); "
                         "allowed: a preset for at least one of them")
    for kind, words in (("indenter", "an indenter preset"), ("suction", "a suction-head preset")):
        if cfg[kind] is not None and not (isinstance(cfg[kind], str) and isinstance(
                presets.DEVICES.get(cfg[kind]), device_adapter(kind).design_class)):
            raise ValueError(f"{kind} = {shown(cfg[kind])} is invalid (not {words}); "
                             f"allowed: {words} name, or none to skip it")
    names = cfg["parameters"]
    if names is not None and not (isinstance(names, list) and all(isinstance(n, str)
                                                                   for n in names)):
        raise ValueError(f"parameters = {shown(names)} is invalid; allowed: a list of "
                         "parameter names, or none for every one that applies")
    for key in ("indenter_tissue", "suction_tissue"):
        tissue = presets.tissue(cfg[key])
        for p in cfg["parameters"] or []:
            check_parameter(tissue, p)
    levels = cfg["friction"]
    if not isinstance(levels, list) or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and 0 < v <= FRICTION_MAX
            for v in levels) or len(set(levels)) != len(levels):
        raise DesignError("friction", levels, f"a list of distinct coefficients in "
                          f"(0, {FRICTION_MAX:g}], or [] for no friction row")
    presets.forearm(cfg["forearm"])
    settings_with_mesh(cfg["mesh"])
    check_workers(cfg["workers"])
    return cfg


def build_groups(cfg: dict[str, Any]) -> list[MeshGroup]:
    """One group per device: the reference and every perturbation on one mesh."""
    groups = []
    for device_key in DEVICES:
        tissue_key, kind = f"{device_key}_tissue", device_adapter(device_key).study_model
        if cfg[device_key] is None:
            continue
        ref = presets.tissue(cfg[tissue_key])
        names = list(cfg["parameters"] or applicable_parameters(ref))
        variants = perturbations(ref, names, cfg["factors"])
        local = tuple(names) if cfg["local"] else ()
        forearm = presets.forearm(cfg["forearm"]) if kind in FOREARM_KINDS else None
        labels = {"device": cfg[device_key], "tissue": cfg[tissue_key], "model": kind}
        design = presets.device(cfg[device_key])
        groups.append(MeshGroup(design, ref, variants, {**labels, "part": "tissue"},
                                model=kind, local=local, forearm=forearm))
        # The frictionless reading of the frictional path first: the row's reference.
        levels = [0.0] + [float(mu) for mu in cfg["friction"]] if cfg["friction"] else []
        groups += [MeshGroup(design, ref, (), {**labels, "part": "friction", "friction": mu},
                             model=kind, forearm=forearm) for mu in levels]
    return groups


def group_settings(groups: list[MeshGroup], settings: Any) -> list[Any]:
    """Each group's solver settings: ``settings``, with a friction group's coefficient."""
    return [friction_settings(settings, g.labels["friction"]) if "friction" in g.labels
            else settings for g in groups]


def table(readings: pd.DataFrame) -> pd.DataFrame:
    """One row per (device, parameter): reference value and reading, the readings and
    signed changes at each factor, the finite metric, and the local elasticity."""
    rows = []
    for device, g_all in readings.groupby("device", sort=False):
        part = g_all["part"] if "part" in g_all else pd.Series("tissue", index=g_all.index)
        g, fr = g_all[part != "friction"], g_all[part == "friction"]
        ref = g[g.variant == "reference"].iloc[0]
        r0 = float(ref.reading) if ref.status == "ok" else math.nan
        unit = READING_UNITS[str(ref.model)]
        local = g[g.variant == "local"].set_index("parameter") if "elasticity" in g else None
        for p, gp in g[g.variant == "perturbed"].groupby("parameter", sort=False):
            ok = bool((gp.status == "ok").all()) and math.isfinite(r0)
            changes, metric = finite_metric_pct(r0, gp.reading.to_numpy())
            row: dict[str, Any] = {"device": device, "tissue": ref.tissue, "parameter": p,
                                   "reference_value": check_parameter(
                                       presets.tissue(str(ref.tissue)), str(p)),
                                   f"reading_{unit}": r0,
                                   "sensitivity_pct": metric if ok else math.nan,
                                   "status": "ok" if ok else "failed"}
            for f, v, r, c in zip(gp.factor, gp.value, gp.reading, changes):
                tag = f"{100 * f:.0f}pct"
                row[f"value_{tag}"] = float(v)
                row[f"reading_{tag}_{unit}"] = float(r)
                row[f"change_{tag}_pct"] = float(c)
            if local is not None and p in local.index:
                row["dlnR_dlnp"] = float(local.loc[p, "elasticity"])
            rows.append(row)
        if len(fr):
            rows.append(_friction_row(device, ref, unit, fr))
    return pd.DataFrame(rows)


def _friction_row(device: Any, ref: pd.Series, unit: str, fr: pd.DataFrame
                  ) -> dict[str, Any]:
    """The ``contact.friction`` row: the reading at each coefficient against the
    frictionless reading of the same path (``engine.friction_settings``)."""
    fr = fr.sort_values("friction")
    zero = fr[fr.friction == 0.0]
    r0 = float(zero.reading.iloc[0]) if len(zero) and zero.status.iloc[0] == "ok" else math.nan
    fr = fr[fr.friction > 0.0]
    ok = bool((fr.status == "ok").all()) and math.isfinite(r0)
    changes, metric = finite_metric_pct(r0, fr.reading.to_numpy())
    row: dict[str, Any] = {"device": device, "tissue": ref.tissue,
                           "parameter": FRICTION_PARAMETER, "reference_value": 0.0,
                           f"reading_{unit}": r0, "sensitivity_pct": metric if ok else math.nan,
                           "status": "ok" if ok else "failed"}
    for mu, r, c in zip(fr.friction, fr.reading, changes):
        tag = "mu" + f"{float(mu):g}".replace(".", "p")  # 0.5 -> mu0p5
        row[f"value_{tag}"] = float(mu)
        row[f"reading_{tag}_{unit}"] = float(r)
        row[f"change_{tag}_pct"] = float(c)
    return row


def markdown_summary(tab: pd.DataFrame) -> str:
    """The ranking of parameters per device, in words."""
    lines = ["# One-at-a-time sensitivity of each device's reading", ""]
    for device, g in tab.groupby("device", sort=False):
        ranked = g.sort_values("sensitivity_pct", ascending=False)
        top = ", ".join(f"{r.parameter} {r.sensitivity_pct:.1f} %" for r in ranked.itertuples()
                        if math.isfinite(r.sensitivity_pct))
        lines.append(f"- **{device}** on `{g.tissue.iloc[0]}`: {top}.")
        failed = g[g.status != "ok"]
        if len(failed):
            lines.append(f"  Failed perturbations: {', '.join(failed.parameter)} (see "
                         f"readings.csv).")
    lines += ["", "sensitivity_pct is the mean |relative change| of the reading at 50 % and "
              "200 % of the parameter (nu: of its distance to 0.5); for contact.friction, at "
              "each friction coefficient against the frictionless reading.", ""]
    return "\n".join(lines)


def main(config: dict[str, Any] | None = None) -> pd.DataFrame:
    """Run the table (cached readings reused); returns it."""
    cfg = validate_config(config)
    out_dir = check_out_dir(cfg["output_dir"])
    say = progress_printer(cfg["verbose"])
    groups = build_groups(cfg)
    settings_by_kind: dict[str, Any] = {INDENTATION: settings_with_mesh(cfg["mesh"])}
    t0 = time.perf_counter()
    frames = []
    for kind in (INDENTATION, SUCTION):
        mine = [g for g in groups if g.model == kind]
        if not mine:
            continue
        if kind == SUCTION:
            from tissuebench.physics.suction import SuctionSettings
            settings_by_kind[SUCTION] = SuctionSettings()
        frames.append(evaluate_groups(mine, settings_by_kind[kind], cfg["cache_dir"],
                                      workers=cfg["workers"] or default_workers(), say=say,
                                      group_settings=group_settings(mine,
                                                                    settings_by_kind[kind])))
    readings = pd.concat(frames, ignore_index=True)
    tab = table(readings)
    write_study(out_dir, {"parameter_table": tab, "readings": readings}, ["parameter_table"],
                markdown_summary(tab), cfg,
                study_provenance(groups, cfg.get("mesh"),
                                 {k: settings_dict(v) for k, v in settings_by_kind.items()}))
    say(f"{len(readings)} readings in {time.perf_counter() - t0:.1f} s; table in {out_dir}")
    return tab
