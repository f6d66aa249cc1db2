"""The study dashboard: one offline HTML page of a :class:`StudyBundle`.

Header (study, device, target, trial counts), a legend in words of every objective and
constraint, the Pareto fronts, a details panel of the selected Pareto design with its
dimension table, that design's tornado, robustness heatmap, reading curve and drawing,
then parallel coordinates, history and importances. A multi-fidelity study's views show
its confirmed trials at their confirmed values and the others as screened only
(:func:`dashboards.data.display_trials`), and a section compares the two fidelities of
every confirmed design. A study with no Pareto design yet (no trial, none complete, none
feasible, every confirmation failed: the normal state early in a study) shows its trials
with a statement of why and, per trial, what keeps it off the front
(:func:`dashboards.data.trial_obstacles`) in place of the selected design.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pandas as pd
import plotly.graph_objects as go

from tissuebench.dashboards.bundle import StudyBundle, multi_fidelity
from tissuebench.dashboards.data import (
    REFERENCE_TRIAL, agreement_rows, axis_title, display_trials, fidelity_points, fmt_value,
    front_points, gain_text, gains, history_frame, hypervolume_history, importance_matrix,
    no_design_text, parcoords_columns, plain, reference_name, reference_of, reference_point,
    trial_counts, trial_obstacles, unit_text,
)
from tissuebench.dashboards.design_data import (
    FRICTION_PARAMETER, curve_points, heatmap_matrix, pareto_details, tornado_order,
)
from tissuebench.dashboards.design_figures import (
    context_trace, curve_figure, heatmap_figure, missing_figure, tornado_figure,
)
from tissuebench.dashboards.figures import (
    fidelity_figure, front3d_figure, front_figure, history_figure, hypervolume_figure,
    importance_figure, objective_pairs, parcoords_figure,
)
from tissuebench.dashboards.page import div, esc, figure_json, write_page
from tissuebench.dashboards.script import STUDY_SCRIPT
from tissuebench.dashboards.style import CATEGORY_STYLE
from tissuebench.designspace.vocabulary import DEVICE_WORDS

THREE_NOTE = ("<b>Reading the three panels.</b> Each shows two of the three objectives, each "
              "axis title says which way is better. A Pareto design (diamond) can look beaten "
              "in one panel: it wins on the objective that panel leaves out. The ring marks "
              "the selected design in every view.")


def _header(bundle: StudyBundle) -> str:
    # meta.json is written masked; a bundle of an older version may not be
    from tissuebench.studies.optimisation.storage import mask_url

    m, c = bundle.meta, trial_counts(bundle.trials, bundle.meta)
    other = f", {c['other']} running or pruned" if c["other"] else ""
    models, feasible = "", f"{c['feasible']} feasible"
    if bundle.multi_fidelity:
        f = m["fidelity"]
        models = (f"<p class='sub' id='fidelity-models'>Multi-fidelity: every trial screened "
                  f"on the {esc(f['screen'])}, the candidates for the front confirmed on the "
                  f"{esc(f['confirm'])}; the Pareto front is in confirmed values only</p>")
        feasible = (f"{c['confirmed']} confirmed ({c['feasible']} feasible), {c['screened']} "
                    f"screened only")
    return (f"<h1>tissuebench study <code>{esc(m['study'])}</code></h1>{_context(m)}"
            f"<p class='sub'>{esc(DEVICE_WORDS[m['device']])}, optimised for a reading "
            f"sensitive to <b>{esc(m['target'])}</b> stiffness across layer thicknesses "
            f"&middot; sampler {esc(m['sampler'])} &middot; storage "
            f"{esc(mask_url(str(m['storage'])))}</p>"
            f"{models}<p class='counts' id='counts'>{c['trials']} trials: {c['complete']} "
            f"complete, {feasible}, {c['pareto']} Pareto-optimal, "
            f"{c['failed']} failed (not plotted){other}</p>")


def context_text(m: dict[str, Any]) -> str:
    """The study's question in one line: tissue set and state, mesh level, the contact's
    friction coefficient (where not frictionless), each thickness scenario's
    skin/adipose/muscle thickness in mm, sampler and trial budget (the parts a bundle
    holds)."""
    parts = []
    if m.get("tissue"):
        parts.append(f"tissue {m['tissue']}" + (f" ({m['state']})" if m.get("state") else ""))
    if m.get("mesh"):
        parts.append(f"{m['mesh']} mesh")
    if m.get("friction"):
        parts.append(f"friction \u03bc = {float(m['friction']):g}")
    thick = m.get("scenario_thickness_mm") or []
    if thick:
        each = ", ".join(f"{t['skin_mm']:.3g}/{t['adipose_mm']:.3g}/{t['muscle_mm']:.3g}"
                         for t in thick)
        parts.append(f"{len(thick)} thickness scenario(s), skin/adipose/muscle mm: {each}")
    sampler = f"sampler {m['sampler']}"
    if m.get("budget"):
        sampler += f", budget {int(m['budget'])} trials"
    parts.append(sampler)
    return " \u00b7 ".join(parts)


def _context(m: dict[str, Any]) -> str:
    return f"<p class='sub' id='context'>{esc(context_text(m))}</p>"


def _legend(meta: dict[str, Any], selectable: bool = True) -> str:
    objs = "".join(
        f"<li><b>{esc(o['label'])}</b> ({esc(unit_text(o['unit']))}, "
        f"{'higher' if o['direction'] == 'maximize' else 'lower'} is better): "
        f"{esc(o['description'])}</li>" for o in meta["objectives"])
    cons = "".join(f"<li><b>{esc(k['label'])}</b>: {esc(k['description'])}</li>"
                   for k in meta["constraints"])
    mark = {c: f"<span style='color:{CATEGORY_STYLE[c]['color']}'>{s}</span>"
            for c, s in (("pareto", "\u25c6"), ("feasible", "\u25cf"), ("infeasible", "\u2716"),
                         ("screened", "\u25cb"))}
    pick = (" Click a diamond, or pick a design in the list on the right, to see its "
            "sensitivity, robustness, reading curve, drawing and dimensions." if selectable
            else "")
    screened = ""
    if multi_fidelity(meta):
        screened = (f" {mark['screened']} screened only: read on the screening model, not "
                    f"confirmed (their values are the screening model's; every other mark "
                    f"shows confirmed values).")
    return (f"<section class='legend' id='legend'><div><h4>Objectives</h4><ul>{objs}</ul></div>"
            f"<div><h4>Constraints (a design is feasible when all hold)</h4><ul>{cons}</ul>"
            f"<p class='note'>{mark['pareto']} Pareto-optimal: feasible, and no feasible design "
            f"is as good in every objective and better in one. {mark['feasible']} feasible but "
            f"dominated. {mark['infeasible']} infeasible.{screened}{pick}</p></div></section>")


def _front_figures(bundle: StudyBundle, selected: int | None, pts: pd.DataFrame
                   ) -> tuple[dict[str, Any], dict[str, Any]]:
    m = bundle.meta
    ref = reference_point(m)
    name = reference_name(reference_of(m) or {}) if len(ref) else ""
    figures, fronts = {}, {}
    if len(m["objectives"]) == 3:
        fig = front3d_figure(pts, m, selected, ref, name)
        figures["front3d"] = figure_json(fig)
        fronts["front3d"] = {"cols": [o["column"] for o in m["objectives"]],
                             "selected": len(fig.data) - 1}
    pairs = objective_pairs(m)
    if not pairs:  # one objective: against the trial number is the history figure
        return figures, fronts
    for k, (x, y) in enumerate(pairs):
        fig = front_figure(pts, m, x, y, selected, reference=ref, reference_label=name)
        figures[f"front-{k}"] = figure_json(fig)
        fronts[f"front-{k}"] = {"cols": [x["column"], y["column"]], "selected": len(fig.data) - 1}
    return figures, fronts


def _design_figures(bundle: StudyBundle) -> tuple[dict[str, Any], Any]:
    m = bundle.meta
    sens, curve = m["sensitivity"], m["curve"]
    z_title = axis_title(sens["label"], sens["unit"])
    # a multi-fidelity study's tornado and curve are read on the screening model, its
    # robustness on the confirming one
    screen = plain(f" ({m['fidelity']['screen']})") if bundle.multi_fidelity else ""
    confirm = plain(f" ({m['fidelity']['confirm']})") if bundle.multi_fidelity else ""
    curves = {str(t): curve_points(bundle.curves, t, curve["x"], curve["y"])
              for t in bundle.pareto_trials if (bundle.curves.trial == t).any()}
    ref = reference_of(m)
    ref_name = reference_name(ref) if ref else ""
    target = f"{m['target']}.E_MPa"
    ref_tornado = bundle.tornado[(bundle.tornado.trial == REFERENCE_TRIAL)
                                 & (bundle.tornado.parameter == target)]
    has_ref_rows = ref is not None and (bundle.robustness.trial == REFERENCE_TRIAL).any()
    out = {}
    for t in bundle.pareto_trials:
        label = bundle.trials.loc[bundle.trials.trial == t, "design_label"].iloc[0]
        name = f"trial {t} ({label})"
        per: dict[str, Any] = {}
        if (bundle.tornado.trial == t).any():
            order = tornado_order(bundle.tornado, t)
            if ref is not None and len(ref_tornado):  # the reference's pair, last
                row = tornado_order(ref_tornado, REFERENCE_TRIAL)
                row["parameter_label"] = f"{ref_name}: " + row.parameter_label
                order = pd.concat([order, row], ignore_index=True)
            what = ("each tissue parameter and to friction"
                    if (order.parameter == FRICTION_PARAMETER).any() else
                    "each tissue parameter")
            per["tornado"] = figure_json(tornado_figure(
                order, f"Sensitivity to {what}" + screen,
                reference_rows=1 if ref is not None and len(ref_tornado) else 0))
        if (bundle.robustness.trial == t).any():
            matrix = heatmap_matrix(bundle.robustness, t, sens["column"], m["scenarios"])
            if has_ref_rows:  # the reference at nominal thickness, last
                ref_m = heatmap_matrix(bundle.robustness, REFERENCE_TRIAL, sens["column"],
                                       m["scenarios"])
                rr = bundle.robustness[bundle.robustness.trial == REFERENCE_TRIAL]
                nominal = rr[(rr.skin_scale == 1) & (rr.adipose_scale == 1)
                             & (rr.muscle_scale == 1)].scenario
                at = str(nominal.iloc[0]) if len(nominal) else str(ref_m.index[0])
                ref_m = ref_m.loc[[at]]
                ref_m.index = [f"{ref_name}, " + ("nominal" if len(nominal) else at)]
                matrix = pd.concat([matrix, ref_m.reindex(columns=matrix.columns)])
            per["heatmap"] = figure_json(heatmap_figure(
                matrix, "Robustness across thicknesses" + confirm, z_title))
        if str(t) in curves:
            per["curve"] = figure_json(curve_figure(
                {name: curves[str(t)]}, curve["x"], curve["y"], plain(curve["x_label"]),
                plain(curve["y_label"]), "Reading curve, nominal thickness" + screen))
        for k in ("tornado", "heatmap", "curve"):  # what is not stored says so
            if k not in per:
                per[k] = figure_json(missing_figure(plain(f"No {k} stored for {name}")))
        out[str(t)] = per
    context = figure_json(go.Figure(context_trace(curves, curve["x"], curve["y"])))["data"]
    return out, context


def _fidelity_figures(bundle: StudyBundle) -> dict[str, Any]:
    """A multi-fidelity study's confirmed-against-screened figure of each objective."""
    if not bundle.multi_fidelity:
        return {}
    m = bundle.meta
    return {f"fidelity-{k}": figure_json(fidelity_figure(
        fidelity_points(bundle.fidelity, o, m), o, m["fidelity"]))
        for k, o in enumerate(m["objectives"])}


def _fidelity_section(bundle: StudyBundle, figures: dict[str, Any]) -> str:
    """Both fidelities of every confirmed design, and how well they agree."""
    if not bundle.multi_fidelity:
        return ""
    m, f = bundle.meta, bundle.meta["fidelity"]
    plots = "".join(div(k) for k in figures if k.startswith("fidelity-"))
    agree = "".join(
        f"<tr><td>{esc(r['objective'])}</td><td class='num'>{r['n']}</td>"
        f"<td class='num'>{esc(r['rho'])}</td><td class='num'>{esc(r['abs'])}</td>"
        f"<td class='num'>{esc(r['rel'])}</td></tr>" for r in agreement_rows(bundle.agreement))
    cols = m["objectives"]
    head = "".join(f"<th class='num'>{esc(o['label'])}, screened</th>"
                   f"<th class='num'>confirmed</th>" for o in cols)
    body = ""
    for _, r in bundle.fidelity.sort_values("trial").iterrows():
        cells = "".join(f"<td class='num'>{esc(fmt_value(r[k + o['column']], o['unit']))}</td>"
                        for o in cols for k in ("screened_", "confirmed_"))
        body += (f"<tr><td>{int(r['trial'])}</td><td>{esc(r['design_label'])}</td>"
                 f"<td>{'yes' if r['pareto'] else ''}</td>{cells}</tr>")
    slack = float(f["front_slack"])
    which = (f"Trials within {100 * slack:g} % of the screened front" if slack > 0
             else "The trials on the screened front")
    return (f"<h2 id='fidelity'>Screening against confirmation</h2><p class='note'>Each "
            f"confirmed design's objectives on the screening model ({esc(f['screen'])}) and "
            f"on the confirming model ({esc(f['confirm'])}), over the same thickness "
            f"scenarios; on the dashed line the two agree. {which} (when they finished) "
            f"were confirmed.</p>"
            f"<div class='grid2'>{plots}</div><h4>Agreement</h4>"
            f"<table id='agreement-table'><tr><th>objective</th><th class='num'>designs</th>"
            f"<th class='num'>Spearman rank correlation</th><th class='num'>largest "
            f"difference</th><th class='num'>largest relative difference</th></tr>{agree}"
            f"</table><h4>Confirmed designs</h4><table id='fidelity-table'><tr><th>trial</th>"
            f"<th>design</th><th>Pareto</th>{head}</tr>{body}</table>")


def _pareto_table(bundle: StudyBundle, details: dict[str, Any]) -> str:
    """Every Pareto design's objectives and, when the study has a reference design, its
    gain over it in % (positive: better, whichever the direction)."""
    m = bundle.meta
    ref = reference_of(m)
    objs = m["objectives"]
    head = "".join(f"<th class='num'>{esc(o['label'])} ({esc(unit_text(o['unit']))})</th>"
                   + (f"<th class='num'>gain</th>" if ref else "") for o in objs)
    rows = ""
    if ref is not None:
        vals = "".join(f"<td class='num'>{esc(fmt_value(ref['values'].get(o['column']), o['unit']))}"
                       f"</td><td></td>" for o in objs)
        rows += (f"<tr class='ref'><td>{esc(reference_name(ref))}</td><td>"
                 f"{esc(ref.get('label', ''))}</td>{vals}</tr>")
    by = bundle.trials.set_index("trial")
    for k, d in details.items():
        row = by.loc[int(k)]
        g = gains(row, m)
        cells = "".join(f"<td class='num'>{esc(e['text'])}</td>"
                        + (f"<td class='num'>{esc(gain_text(g[o['column']]))}</td>" if ref
                           else "") for o, e in zip(objs, d["objectives"]))
        rows += f"<tr><td>Trial {esc(k)}</td><td>{esc(d['design_label'])}</td>{cells}</tr>"
    note = (f"Gain: how much better than {esc(reference_name(ref))}, in % of its value "
            f"(+ is better for every objective)." if ref else
            "The study has no reference design (spec <code>reference = \"none\"</code>)." if not
            m.get("reference") else f"The reference design's reading failed: "
            f"{esc(m['reference'].get('fail_reason', ''))}")
    return (f"<h2 id='pareto'>Pareto designs</h2><p class='note'>{note}</p>"
            f"<table id='pareto-table'><tr><th>trial</th><th>design</th>{head}</tr>{rows}"
            f"</table>")


def _no_design_section(bundle: StudyBundle) -> str:
    """Why there is no Pareto design yet, and per trial what keeps it off the front."""
    rows = "".join(
        f"<tr><td class='num'>{r.trial}</td><td>{esc(r.design_label)}</td>"
        f"<td>{esc(r.state)}</td><td>{esc(r.obstacle)}</td></tr>"
        for r in trial_obstacles(bundle.trials, bundle.meta).itertuples())
    return (f"<section id='no-design'><h2>No feasible design yet</h2>"
            f"<p class='bad' id='no-design-text'>"
            f"{esc(no_design_text(bundle.trials, bundle.meta))}</p>"
            f"<table id='obstacles'><tr><th class='num'>trial</th><th>design</th>"
            f"<th>state</th><th>what keeps it off the front</th></tr>{rows}</table>"
            f"</section>")


def _body(bundle: StudyBundle, figures: dict[str, Any], details: dict[str, Any]) -> str:
    fronts = [k for k in figures if k.startswith("front")]
    pairs = "".join(div(k) for k in fronts if k != "front3d")
    front_html = pairs
    if "front3d" in fronts:  # the three pairs and a note fill a 2 x 2 grid under the 3D view
        front_html = (div("front3d") + f"<div class='grid2'>{pairs}<div class='fig note "
                      f"pad'>{THREE_NOTE}</div></div>")
    rest = (f"{_fidelity_section(bundle, figures)}"
            f"<h2>How the design parameters drive the objectives</h2>{div('parcoords')}"
            f"<h2>The optimisation</h2><div class='grid2'>{div('fig-history')}"
            f"{div('fig-importance')}{div('fig-hypervolume')}</div>")
    if not details:  # no design to select: the trials and what keeps each off the front
        return (_legend(bundle.meta, selectable=False) + _no_design_section(bundle)
                + f"<h2>Trade-offs between the objectives</h2>{front_html}" + rest)
    options = "".join(
        f"<option value='{k}'>Trial {k}: {esc(d['design_label'])} \u2014 "
        + esc(", ".join(f"{o['label']} {o['text']}" for o in d["objectives"])) + "</option>"
        for k, d in details.items())
    panel = (f"<aside class='panel'><label for='design-select'><b>Pareto design</b></label>"
             f"<select id='design-select'>{options}</select><p id='status' class='note'></p>"
             f"<div id='details'></div></aside>")
    design = (f"<h2>Selected design: <span class='sel-trial'></span></h2>"
              f"<div class='grid2'>{div('fig-tornado')}{div('fig-curve')}</div>"
              f"{div('fig-heatmap')}<h4>Drawing to scale, "
              f"<span class='sel-trial'></span></h4><div class='drawing'>"
              f"<img id='drawing-img' alt=''></div>")
    return (_legend(bundle.meta)
            + f"<div class='cols'><div><h2>Trade-offs between the objectives</h2>{front_html}"
            f"{_pareto_table(bundle, details)}{design}</div>{panel}</div>" + rest)


def share_hover(figures: dict[str, Any]) -> dict[str, str]:
    """Move the per-trial hover texts out of the front figures into one table (trial ->
    text) that the page script puts back (``tbHover``): the 3D view and the three pairs
    would otherwise carry four copies of every trial's text (a 10,000-trial page went
    from 29 MB to a third of that)."""
    table: dict[str, str] = {}
    for fid, fig in figures.items():
        if not fid.startswith("front"):
            continue
        for trace in fig["data"]:
            text, trials = trace.get("text"), trace.get("customdata")
            if isinstance(text, list) and isinstance(trials, list) and len(text) == len(trials):
                table.update((str(t), h) for t, h in zip(trials, text))
                del trace["text"]
                trace["tbHover"] = True
    return table


def render_study_html(bundle: StudyBundle, out_path: str | Path) -> Path:
    """Write the dashboard of ``bundle`` to ``out_path`` (one offline HTML file); a study
    without a Pareto design yet gets its page too (module docstring)."""
    m = bundle.meta
    bundle = dataclasses.replace(bundle, trials=display_trials(bundle.trials, m))
    details = pareto_details(bundle)
    ref = reference_of(m)
    for k, d in details.items():  # each Pareto design's gain over the reference
        row = bundle.trials.loc[bundle.trials.trial == int(k)].iloc[0]
        g = gains(row, m)
        d["gains"] = [{"label": o["label"], "value": g.get(o["column"]),
                       "text": gain_text(g[o["column"]])} for o in m["objectives"]] if g else []
        d["reference"] = reference_name(ref) if ref else ""
    default = next(iter(details), None)
    pts = front_points(bundle.trials, m)  # once: the hover texts are the cost at 10,000 trials
    figures, fronts = _front_figures(bundle, None if default is None else int(default), pts)
    figures["parcoords"] = figure_json(parcoords_figure(
        parcoords_columns(bundle.trials, m, pts), reference_name(ref) if ref else ""))
    figures["fig-history"] = figure_json(history_figure(history_frame(bundle.trials, m, pts),
                                                        m))
    complete = int((bundle.trials.state == "COMPLETE").sum())
    figures["fig-importance"] = figure_json(importance_figure(
        importance_matrix(bundle.importances, m), complete, len(m["params"])))
    figures["fig-hypervolume"] = figure_json(hypervolume_figure(
        hypervolume_history(bundle.trials, m, pts), len(m["objectives"])))
    figures.update(_fidelity_figures(bundle))
    designs, context = _design_figures(bundle)
    payload = {"study": m["study"], "hover": share_hover(figures), "figures": figures,
               "fronts": fronts, "designs": designs,
               "curve_context": context, "details": details, "default": default}
    return write_page(out_path, f"tissuebench {m['study']}", _header(bundle),
                      _body(bundle, figures, details), payload, STUDY_SCRIPT)
