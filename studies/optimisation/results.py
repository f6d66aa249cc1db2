"""What a study found, as tables and files: every trial, the Pareto set, the CAD export of
chosen designs, and the stored answers a dashboard reads.

``write_results`` writes into one directory:

* ``trials.csv`` / ``trials.parquet``: one row per trial, every parameter, objective,
  constraint and reading with units in the column names, ``fail_reason`` of a failed
  trial and ``notes`` of a completed one whose sensitivities are less accurate than they
  should be (per scenario; e.g. a local derivative whose contact polish failed); in a
  multi-fidelity study the objective, constraint and reading columns are the screened
  values (what the sampler saw), ``fidelity`` says whether a complete trial was confirmed
  and ``confirmed_<column>`` holds the confirmed values (``confirm_fail_reason`` where
  that failed);
* ``pareto.csv``: the feasible non-dominated trials (of a multi-fidelity study: in
  confirmed values, :func:`study_front`);
* ``fidelity.csv`` and ``fidelity-agreement.csv`` (multi-fidelity studies): each
  confirmed design's objectives on both models, and how well the two agree
  (:func:`studies.optimisation.fidelity.fidelity_tables`);
* ``pareto/trial-<N>/``: each Pareto design's dimension table, STEP solid and drawing
  (:func:`meshing.export.export_design`) and ``trial.csv`` with its readings, objectives
  and constraints next to them;
* ``bundle/``: the dashboard's data, a :class:`dashboards.bundle.StudyBundle`
  (:func:`study_bundle`) written by :func:`dashboards.bundle.save_bundle` (atomically)
  and read by :func:`dashboards.load_bundle`. The Pareto designs' tornado (every tissue
  parameter at 50 %/200 %) and loading curve are computed here, through the result
  cache.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
from optuna.trial import FrozenTrial, TrialState

from tissuebench.designspace.dimensions import dimension_table
from tissuebench.designspace.serial import from_json
from tissuebench.designspace.vocabulary import LAYER_NAMES
from tissuebench.studies.optimisation import fidelity as fd
from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.design_grid import PARAMETER_LABELS
from tissuebench.studies.optimisation.objectives import CONSTRAINT_WORDS, describe_objectives
from tissuebench.studies.optimisation.launcher import feasible, pareto_numbers
from tissuebench.studies.optimisation.spec import StudySpec, reference_design, spec
from tissuebench.dashboards.bundle import StudyBundle, save_bundle
from tissuebench.dashboards.data import REFERENCE_TRIAL
from tissuebench.studies.outputs import json_text, write_files, write_parquet
from tissuebench.studies.provenance import provenance, with_columns
from tissuebench.studies.optimisation.sampling import WAIT_ATTR, WAITED_ATTR

def readings_meta(s: StudySpec) -> list[dict[str, str]]:
    """The reading columns of the trials table."""
    return [dict(r) for r in s.device.readings]


def _design(t: FrozenTrial) -> Any:
    return from_json(t.user_attrs["design"]) if "design" in t.user_attrs else None


def trials_table(study: optuna.Study, s: StudySpec) -> pd.DataFrame:
    """One row per trial (module docstring); retried originals say ``retried_by``."""
    trials = study.get_trials(deepcopy=False)
    multi = s["fidelity"] == "multi"
    records = confirmation_records(study) if multi else {}
    pareto = set(study_front(study, s, records))
    retry_of = {int(t.system_attrs["failed_trial"]): t.number for t in trials
                if "failed_trial" in t.system_attrs}
    objectives = describe_objectives(s)
    reads = [r["column"] for r in readings_meta(s)]
    rows = []
    for t in trials:
        cols = dict(t.user_attrs.get("columns") or {})
        row: dict[str, Any] = {
            "trial": t.number, "state": t.state.name,
            "fail_reason": str(t.user_attrs.get(st.FAIL_ATTR, "")),
            "feasible": feasible(t), "pareto": t.number in pareto,
            "datetime_start": t.datetime_start, "datetime_complete": t.datetime_complete,
            "duration_s": (t.duration.total_seconds() if t.duration is not None else math.nan),
            "design_label": str(t.user_attrs.get("design_label", "")),
            "worker": str(t.user_attrs.get(st.WORKER_ATTR, "")),
            "retry_of": t.system_attrs.get("failed_trial", math.nan),
            "retried_by": retry_of.get(t.number, math.nan),
        }
        for name, _, _ in s.device.params:
            v = cols.get(name, t.params.get(name))
            row[name] = math.nan if v is None else v
        for obj, meta in zip(s["objectives"], objectives):
            row[meta["column"]] = (t.values[s["objectives"].index(obj)]
                                   if t.state == TrialState.COMPLETE and t.values else math.nan)
        for name, g in st.constraints_of(t).items():
            row[f"g_{name}"] = g
        values = [t.user_attrs.get("reading_nominal"), t.user_attrs.get("reading_max"),
                  t.user_attrs.get("max_skin_log_strain")]
        for c, v in zip(reads, values):
            row[c] = math.nan if v is None else float(v)
        row["wall_s"] = float(t.user_attrs.get("wall_s", math.nan))
        # Worker time spent waiting for the sampling window (studies.optimisation.sampling), and
        # whether the window was given up on.
        row["sampling_wait_s"] = float(t.user_attrs.get(WAIT_ATTR, 0.0))
        row["sampling_window_timed_out"] = WAITED_ATTR in t.user_attrs
        # Why a completed trial's sensitivities are less accurate than they should be
        # (e.g. a local derivative at an unpolished contact), per scenario.
        row["notes"] = "; ".join(dict.fromkeys(
            f"{d.get('scenario')}: {d['note']}" for d in t.user_attrs.get("scenarios", [])
            if d.get("note")))
        if multi:
            row.update(_confirmed_columns(s, records.get(t.number), objectives, reads))
            if t.state != TrialState.COMPLETE:
                row["fidelity"] = ""  # no objectives to confirm
        rows.append(row)
    df = pd.DataFrame(rows) if rows else _no_trials(s, objectives, reads)
    if len(df):
        df["datetime_start"] = pd.to_datetime(df["datetime_start"])
        df["datetime_complete"] = pd.to_datetime(df["datetime_complete"])
    return df


def _no_trials(s: StudySpec, objectives: list[dict[str, str]], reads: list[str]
               ) -> pd.DataFrame:
    """The trials table of a study without trials: its columns, no rows (a study is
    shown before its first trial, :func:`dashboards.render_study_html`)."""
    cols = ["trial", "state", "fail_reason", "feasible", "pareto", "datetime_start",
            "datetime_complete", "duration_s", "design_label", "worker", "retry_of",
            "retried_by", *(name for name, _, _ in s.device.params),
            *(m["column"] for m in objectives), *reads, "wall_s", "sampling_wait_s",
            "sampling_window_timed_out", "notes"]
    if s["fidelity"] == "multi":
        cols += ["fidelity", "confirm_fail_reason",
                 *(f"confirmed_{m['column']}" for m in objectives), "confirmed_feasible",
                 *(f"confirmed_{c}" for c in reads), "confirm_wall_s"]
    return pd.DataFrame(columns=cols)


def confirmation_records(study: optuna.Study) -> dict[int, dict[str, Any]]:
    """The confirmation record of every complete trial that has one (trial number ->
    :func:`studies.optimisation.fidelity.blank_record` keys)."""
    attrs = study.user_attrs
    out = {}
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)):
        record = fd.record_of(t.number, attrs)
        if record is not None:
            out[t.number] = record
    return out


def study_front(study: optuna.Study, s: StudySpec,
                records: dict[int, dict[str, Any]] | None = None) -> list[int]:
    """The study's Pareto front: of a multi-fidelity study, in confirmed values only
    (:func:`studies.optimisation.fidelity.confirmed_front`; ``records`` from
    :func:`confirmation_records`), else the feasible non-dominated trials."""
    if s["fidelity"] == "multi":
        return fd.confirmed_front(confirmation_records(study) if records is None
                                  else records, s)
    return pareto_numbers(study.get_trials(deepcopy=False), s.directions)


def confirm_candidates(study: optuna.Study, s: StudySpec, say: Callable[[str], None]) -> int:
    """Confirm every candidate of the final screened front that has no confirmation
    (e.g. one whose worker was killed while confirming it), storing each record in the
    study's user attributes; returns how many were confirmed or tried."""
    ok = [t for t in study.get_trials(deepcopy=False) if feasible(t) and t.values is not None]
    mask = fd.candidates([t.values for t in ok], s.directions,
                         float(s["confirm"]["front_slack"]))
    records = confirmation_records(study)
    pending = [(t.number, _design(t)) for t, keep in zip(ok, mask)
               if keep and (records.get(t.number) or {}).get(fd.FIDELITY_ATTR) != fd.CONFIRMED
               and not (records.get(t.number) or {}).get("confirm_fail_reason")]
    fd.confirm_pending(pending, s, lambda n, r: study.set_user_attr(fd.STUDY_ATTR.format(n), r),
                       say)
    return len(pending)


def _confirmed_columns(s: StudySpec, record: dict[str, Any] | None,
                       objectives: list[dict[str, str]], reads: list[str]) -> dict[str, Any]:
    """The multi-fidelity columns of one trial's row (NaN where not confirmed)."""
    r = record or fd.blank_record()
    confirmed = r.get(fd.FIDELITY_ATTR) == fd.CONFIRMED
    out: dict[str, Any] = {"fidelity": str(r.get(fd.FIDELITY_ATTR) or fd.SCREENED),
                           "confirm_fail_reason": str(r.get("confirm_fail_reason") or "")}
    for obj, meta in zip(s["objectives"], objectives):
        v = r.get(f"confirmed_{obj}")
        out[f"confirmed_{meta['column']}"] = math.nan if v is None else float(v)
    cons = r.get("confirmed_constraints") or {}
    for name, g in cons.items():
        out[f"confirmed_g_{name}"] = float(g)
    out["confirmed_feasible"] = confirmed and all(g <= 0 for g in cons.values())
    values = [r.get("confirmed_reading_nominal"), r.get("confirmed_reading_max"),
              r.get("confirmed_max_skin_log_strain")]
    for c, v in zip(reads, values):
        out[f"confirmed_{c}"] = math.nan if v is None else float(v)
    wall = r.get("confirm_wall_s")
    out["confirm_wall_s"] = math.nan if wall is None else float(wall)
    return out


def _value_of(i: int) -> Callable[[FrozenTrial], float]:
    def value(t: FrozenTrial) -> float:
        return float(t.values[i])
    return value


def importances(study: optuna.Study, s: StudySpec) -> pd.DataFrame:
    """Parameter importance for each objective (optuna's default evaluator); empty when
    too few trials are complete."""
    cols = describe_objectives(s)
    done = [t for t in study.get_trials(deepcopy=False) if t.state == TrialState.COMPLETE]
    rows = []
    if len(done) < 3:
        return pd.DataFrame(columns=["objective", "parameter", "importance"])
    for i, meta in enumerate(cols):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                imp = optuna.importance.get_param_importances(study, target=_value_of(i))
            except (RuntimeError, ValueError, ZeroDivisionError):
                continue
        rows += [{"objective": meta["column"], "parameter": p, "importance": float(v)}
                 for p, v in imp.items()]
    return pd.DataFrame(rows, columns=["objective", "parameter", "importance"])


def _trial_csv(row: pd.Series, s: StudySpec) -> str:
    """The trial's objectives, constraints and readings, beside its dimension table."""
    lines = ["name,value,unit,meaning"]
    for meta in describe_objectives(s):
        lines.append(f"{meta['column']},{row[meta['column']]:.6g},{meta['unit']},"
                     f"\"{meta['description']} ({meta['direction']}d)\"")
    for c in [c for c in row.index if c.startswith("g_")]:
        lines.append(f"{c},{row[c]:.6g},1,\"{CONSTRAINT_WORDS.get(c[2:], '')}; feasible <= 0\"")
    for meta in readings_meta(s):
        lines.append(f"{meta['column']},{row[meta['column']]:.6g},{meta['unit']},"
                     f"\"{meta['label']}\"")
    if s["fidelity"] == "multi":
        where = fd.describe_confirm(s)
        for meta in [*describe_objectives(s), *readings_meta(s)]:
            c = f"confirmed_{meta['column']}"
            lines.append(f"{c},{row[c]:.6g},{meta['unit']},\"{meta.get('label')} on the "
                         f"confirming model ({where})\"")
        for c in [c for c in row.index if c.startswith("confirmed_g_")]:
            lines.append(f"{c},{row[c]:.6g},1,\"{CONSTRAINT_WORDS.get(c[12:], '')}, "
                         f"confirming model; feasible <= 0\"")
    return "\n".join(lines) + "\n"


def export_trials(study: optuna.Study, s: StudySpec, numbers: list[int], out_dir: Path
                  ) -> dict[int, Path]:
    """Dimension table, STEP, drawing and ``trial.csv`` of each trial in ``numbers``.

    Raises:
        ValueError: a trial number that does not exist or has no complete design.
    """
    from tissuebench.meshing.export import export_design

    table = trials_table(study, s).set_index("trial")
    by_number = {t.number: t for t in study.get_trials(deepcopy=False)}
    out = {}
    for n in numbers:
        t = by_number.get(n)
        if t is None or t.state != TrialState.COMPLETE:
            have = sorted(k for k, v in by_number.items() if v.state == TrialState.COMPLETE)
            raise ValueError(f"--trial {n}: no complete trial of that number; complete: {have}")
        d = out_dir / f"trial-{n}"
        export_design(_design(t), d)
        write_files(d, {"trial.csv": _trial_csv(table.loc[n], s),
                        "provenance.json": json_text(study_provenance(s))})
        out[n] = d
    return out


def bundle_tables(study: optuna.Study, s: StudySpec, numbers: list[int],
                  say: Callable[[str], None],
                  reference: tuple[Any, list[dict[str, Any]]] | None = None
                  ) -> dict[str, pd.DataFrame]:
    """The per-design tables of the dashboard for the trials in ``numbers``, and of the
    ``reference`` (its design and per-scenario rows, :func:`evaluate_reference`) as trial
    :data:`dashboards.data.REFERENCE_TRIAL`."""
    from tissuebench.studies.optimisation.evaluation import design_details

    by_number = {t.number: t for t in study.get_trials(deepcopy=False)}
    sens_col = "dlnR_dlnp" if s["sensitivity"] == "local" else "sensitivity_pct"
    tornado, robust, curves, dims = [], [], [], []
    designs = [_design(by_number[n]) for n in numbers]
    scenario_rows = [_scenarios(study, s, by_number[n]) for n in numbers]
    if reference is not None:
        numbers = [*numbers, REFERENCE_TRIAL]
        designs.append(reference[0])
        scenario_rows.append(reference[1])
    # evaluate_groups spawns no more workers than it has groups to solve (an indenter
    # design has two: its tornado and its loading curve).
    workers = max(1, int(s["workers"]))
    if s["details"] == "none":  # the dashboard goes without tornados and curves
        curve = s.device.curve
        all_details = [{"tornado": pd.DataFrame(columns=["parameter", "factor", "change_pct",
                                                         "sensitivity_pct"]),
                        "curve": pd.DataFrame(columns=[curve["x"], curve["y"]])}
                       for _ in designs]
    else:
        if designs:
            say(f"details of {len(designs)} design(s) (tornado and loading curve) "
                f"on up to {workers} worker(s): " + ", ".join(
                    f"design {k + 1} = trial {n} ({d.label})" if n != REFERENCE_TRIAL
                    else f"design {k + 1} = the reference ({d.label})"
                    for k, (n, d) in enumerate(zip(numbers, designs))))
        all_details = design_details(s, designs, workers=workers, say=say)
    for n, design, details, rows in zip(numbers, designs, all_details, scenario_rows):
        tor = details["tornado"].assign(trial=n)
        tor["parameter_label"] = tor.parameter.map(lambda p: PARAMETER_LABELS.get(p, p))
        tornado.append(tor)
        sc = pd.DataFrame(rows)
        if len(sc):
            sc = sc.rename(columns={"sensitivity": sens_col}).assign(trial=n)
            sc["parameter_label"] = sc.parameter.map(lambda p: PARAMETER_LABELS.get(p, p))
            robust.append(sc)
        curves.append(details["curve"].assign(trial=n))
        dims.append(dimension_table(design).assign(trial=n))

    def cat(frames: list[pd.DataFrame]) -> pd.DataFrame:
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame({"trial": []})

    return {"tornado": cat(tornado), "robustness": cat(robust), "curves": cat(curves),
            "dimensions": cat(dims)}


def _scenarios(study: optuna.Study, s: StudySpec, t: FrozenTrial) -> list[dict[str, Any]]:
    """A trial's per-scenario readings and sensitivities: the confirmed ones in a
    multi-fidelity study (its front is confirmed), else the trial's own."""
    if s["fidelity"] == "multi":
        record = fd.record_of(t.number, study.user_attrs) or {}
        if record.get("confirmed_scenarios"):
            return list(record["confirmed_scenarios"])
    return list(t.user_attrs.get("scenarios", []))


def study_provenance(s: StudySpec) -> dict[str, Any]:
    """The provenance of a study's outputs (:mod:`studies.provenance`): its models, its
    mesh level and solver settings (and the confirming model's, multi-fidelity)."""
    from tissuebench.studies.engine.cache import settings_dict
    from tissuebench.studies.optimisation.evaluation import solver_settings

    multi = s["fidelity"] == "multi"
    solver = {"screen": settings_dict(solver_settings(s))}
    if multi:
        solver["confirm"] = settings_dict(solver_settings(s, confirm=True))
    kinds = list(s.device.model_kinds) if multi else [s.device.study_model]
    mesh = {"screen": s["mesh"], "confirm": s["confirm"]["mesh"]} if multi else s["mesh"]
    return provenance(kinds, mesh_level=mesh, solver=solver)


def design_columns(s: StudySpec, design: Any) -> dict[str, Any]:
    """The trials table's parameter columns of a design not drawn by optuna (the
    reference): each column's attribute of the design or of its tip, NaN where it has
    none (as a trial's columns: a sphere tip has no fillet radius)."""
    out: dict[str, Any] = {}
    for column, _, _ in s.device.params:
        for owner in (design, getattr(design, "tip", None)):
            if owner is not None and hasattr(owner, column):
                out[column] = getattr(owner, column)
                break
        else:
            out[column] = math.nan
    return out


def evaluate_reference(s: StudySpec, say: Callable[[str], None] = print
                       ) -> tuple[dict[str, Any] | None, tuple[Any, list[dict[str, Any]]] | None]:
    """The reference design (spec ``reference``) read like a trial: the same evaluation
    and result cache (:func:`studies.optimisation.evaluation.evaluate_design`; a
    multi-fidelity study's on the confirming model, as its front), not through optuna.

    Returns the bundle's ``meta["reference"]`` (``source, name, label, state,
    fail_reason, feasible, values``: the trials table's columns) and the design with its
    per-scenario rows for :func:`bundle_tables`; ``(None, None)`` when ``reference =
    "none"``; a failed reading is recorded with its reason (no rows)."""
    from tissuebench.studies.optimisation.evaluation import evaluate_design
    from tissuebench.studies.optimisation.objectives import constraint_values, objective_values

    design = reference_design(s.data)
    if design is None:
        return None, None
    src = str(s["reference"])
    name = (s["base_design"] or s.device.base_preset) if src == "as-built" else Path(src).name
    record: dict[str, Any] = {"source": "as-built" if src == "as-built" else "file",
                              "name": name, "label": design.label, "state": "FAIL",
                              "fail_reason": "", "feasible": False, "values": {}}
    say(f"reference design {name} ({design.label}): reading it like a trial")
    try:
        answers, sens, _ = evaluate_design(s, design, confirm=s["fidelity"] == "multi")
        objs = objective_values(s, answers)
        cons = constraint_values(s, design, answers)
    except Exception as exc:  # noqa: BLE001 - the dashboard says why, the report goes on
        record["fail_reason"] = f"{type(exc).__name__}: {exc}"
        say(f"reference design {name}: its reading failed ({record['fail_reason']})")
        return record, None
    values: dict[str, Any] = dict(design_columns(s, design))
    for obj, m in zip(s["objectives"], describe_objectives(s)):
        values[m["column"]] = float(objs[obj])
    values.update({f"g_{k}": float(g) for k, g in cons.items()})
    reads = [answers[0].reading, max(a.reading for a in answers),
             max(a.max_skin_log_strain for a in answers)]
    values.update({m["column"]: float(v) for m, v in zip(readings_meta(s), reads)})
    record.update(state="COMPLETE", feasible=all(g <= 0 for g in cons.values()),
                  values={k: (None if isinstance(v, float) and math.isnan(v) else v)
                          for k, v in values.items()})
    return record, (design, sens.to_dict(orient="records"))


def scenario_thicknesses(s: StudySpec) -> list[dict[str, Any]]:
    """Each thickness scenario's layer thicknesses in mm (the study's tissue set scaled):
    ``name, skin_mm, adipose_mm, muscle_mm``, for the dashboard's header."""
    from tissuebench.studies.optimisation.evaluation import reference_tissue

    base = reference_tissue(s)
    out = []
    for sc in s.scenarios():
        stack = sc.apply(base)
        out.append({"name": sc.name, **{f"{layer}_mm": float(getattr(stack, layer).thickness_mm)
                                        for layer in LAYER_NAMES}})
    return out


def bundle_meta(study: optuna.Study, s: StudySpec, url: str) -> dict[str, Any]:
    cons = sorted({name for t in study.get_trials(deepcopy=False)
                   for name in st.constraints_of(t)})
    local = s["sensitivity"] == "local"
    curve = dict(s.device.curve)
    return {
        "study": s["name"], "device": s["device"], "target": s["target"],
        "sampler": s["sampler"], "storage": st.mask_url(url), "objectives": describe_objectives(s),
        "constraints": [{"column": f"g_{c}", "label": c.replace("_", " "),
                         "description": CONSTRAINT_WORDS.get(c, "")} for c in cons],
        "params": [{"column": c, "label": lab, "unit": u} for c, lab, u in s.device.params],
        "readings": readings_meta(s),
        "sensitivity": {"column": "dlnR_dlnp" if local else "sensitivity_pct",
                        "label": "d ln R / d ln E" if local else "finite sensitivity (50 %/200 %)",
                        "unit": "1" if local else "%"},
        "curve": curve, "scenarios": [sc.name for sc in s.scenarios()],
        "tissue": s["tissue"], "state": s["state"], "mesh": s["mesh"],
        "friction": float(s["friction"]),
        "provenance": study_provenance(s),
        "scenario_thickness_mm": scenario_thicknesses(s), "budget": int(s["trials"]),
        "fidelity": ({"mode": "multi", "screen": fd.describe_screen(s),
                      "confirm": fd.describe_confirm(s),
                      "front_slack": float(s["confirm"]["front_slack"])}
                     if s["fidelity"] == "multi" else {"mode": "single"}),
    }


def write_results(study_name: str, url: str, out_dir: str | Path,
                  say: Callable[[str], None] = print, writable: bool = False) -> Path:
    """Write every results file of the study into ``out_dir`` (module docstring). The
    storage is read-only unless ``writable`` (``optimise``'s report: a multi-fidelity
    confirmation computed here is then stored with the study)."""
    study = st.open_study(study_name, url, writable=writable)
    s = spec(st.spec_of(study))
    out = Path(out_dir)
    if s["fidelity"] == "multi":
        confirm_candidates(study, s, say)
    table = trials_table(study, s)
    prov = study_provenance(s)
    write_parquet(out, "trials.parquet", table, prov)
    tidy = with_columns(table, prov)
    if s["friction"] > 0:  # the contact's Coulomb coefficient, as the curve rows carry it
        tidy = tidy.assign(friction=float(s["friction"]))
    write_files(out, {"trials.csv": tidy.to_csv(index=False),
                      "pareto.csv": tidy[tidy.pareto].to_csv(index=False)
                      if len(table) else "",
                      "provenance.json": json_text(prov)})
    numbers = [int(n) for n in table[table.pareto].trial] if len(table) else []
    export_trials(study, s, numbers, out / "pareto")
    say(f"{len(table)} trials, {len(numbers)} on the Pareto front; designs in {out / 'pareto'}")
    bundle = study_bundle(study, s, url, table, numbers, say)
    if bundle.multi_fidelity:
        write_files(out, {"fidelity.csv": with_columns(bundle.fidelity, prov).to_csv(index=False),
                          "fidelity-agreement.csv": with_columns(bundle.agreement, prov)
                          .to_csv(index=False)})
    save_bundle(bundle, out / "bundle")
    return out


def study_bundle(study: optuna.Study, s: StudySpec, url: str, table: pd.DataFrame,
                 numbers: list[int], say: Callable[[str], None]) -> StudyBundle:
    """The dashboard's data of the study: the trials ``table``, the per-design tables and
    drawings of the Pareto trials ``numbers``, the importances and the meta."""
    reference, details = evaluate_reference(s, say)
    tables = bundle_tables(study, s, numbers, say, details)
    if s["fidelity"] == "multi":
        tables["fidelity"], tables["agreement"] = fd.fidelity_tables(
            table, describe_objectives(s))
    by_number = {t.number: t for t in study.get_trials(deepcopy=False)}
    drawings = {n: s.device.drawing(_design(by_number[n])) for n in numbers}
    # A per-design table of no rows is the bundle's empty one; the fidelity tables keep
    # their objective columns even without a confirmed design (every confirmation failed).
    meta = bundle_meta(study, s, url)
    if reference is not None:
        meta["reference"] = reference
    return StudyBundle(meta=meta, trials=table,
                       importances=importances(study, s), drawings=drawings,
                       **{name: df for name, df in tables.items()
                          if len(df) or name in ("fidelity", "agreement")})

