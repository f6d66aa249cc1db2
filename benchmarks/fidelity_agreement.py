"""How well a multi-fidelity study's screening model ranks designs as its confirming model.

For every confirmed trial of a stored study (``fidelity = "multi"``), pairs the screened
and the confirmed local sensitivity ``d ln R / d ln E`` of each layer's modulus in each
thickness scenario, and prints per layer: Spearman's rank correlation over the (design,
scenario) pairs and the largest relative difference; then the ratio of the target's
sensitivity to each other layer's on both models (medians and Spearman). Writes the pairs
to ``--csv`` if given. A report on stored results: it solves nothing.

Run: ``python -m benchmarks.fidelity_agreement --storage URL --study NAME [--csv FILE]``
(the storage is printed by ``tissuebench optimise``, e.g. ``journal:OUT/study.journal``).
"""

from __future__ import annotations

import argparse
from typing import Any


def _pairs(study: Any) -> Any:
    import pandas as pd

    from tissuebench.studies.optimisation import fidelity as fd

    rows = []
    for t in study.get_trials(deepcopy=False):
        record = fd.record_of(t.number, study.user_attrs) or {}
        confirmed = record.get("confirmed_scenarios") or []
        screened = t.user_attrs.get("scenarios") or []
        if not confirmed or not screened:
            continue
        conf = {(r["scenario"], r["parameter"]): r for r in confirmed}
        for r in screened:
            c = conf.get((r["scenario"], r["parameter"]))
            if c is None:
                continue
            rows.append({"trial": t.number, "design": t.user_attrs.get("design_label", ""),
                         "scenario": r["scenario"], "parameter": r["parameter"],
                         "screened_dlnR_dlnp": float(r["sensitivity"]),
                         "confirmed_dlnR_dlnp": float(c["sensitivity"])})
    return pd.DataFrame(rows)


def main(argv: list[str] | None = None) -> Any:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--storage", required=True, help="the study's storage URL")
    ap.add_argument("--study", required=True, help="the study's name")
    ap.add_argument("--csv", default=None, help="write the paired sensitivities here")
    args = ap.parse_args(argv)

    import numpy as np
    import optuna
    from scipy.stats import spearmanr

    from tissuebench.studies.optimisation import storage as st
    from tissuebench.studies.optimisation.spec import spec

    study = optuna.load_study(study_name=args.study, storage=st.open_storage(args.storage))
    s = spec(st.spec_of(study))
    pairs = _pairs(study)
    if pairs.empty:
        raise SystemExit(f"study {args.study}: no confirmed trial with sensitivities")
    n_designs = pairs.trial.nunique()
    print(f"{args.study}: {n_designs} confirmed designs, {pairs.scenario.nunique()} "
          f"scenario(s); screened on {s['mesh']} ({s['device']}), confirmed on "
          f"{s['confirm']['model']} {s['confirm']['mesh']}")
    for p, g in pairs.groupby("parameter", sort=False):
        rho = spearmanr(g.screened_dlnR_dlnp, g.confirmed_dlnR_dlnp).statistic
        rel = np.abs(g.screened_dlnR_dlnp / g.confirmed_dlnR_dlnp - 1.0).max() * 100
        print(f"  {p}: Spearman {rho:.3f} over {len(g)} pairs; largest difference "
              f"{rel:.1f} % of the confirmed value")
    target = s.parameters[0]
    wide = pairs.pivot_table(index=["trial", "scenario"], columns="parameter",
                             values=["screened_dlnR_dlnp", "confirmed_dlnR_dlnp"])
    for other in s.parameters[1:]:
        ratio = {f: (wide[(f"{f}_dlnR_dlnp", target)] / wide[(f"{f}_dlnR_dlnp", other)]).abs()
                 for f in ("screened", "confirmed")}
        rho = spearmanr(ratio["screened"], ratio["confirmed"]).statistic
        print(f"  |S {target}| / |S {other}|: median {ratio['screened'].median():.3g} "
              f"screened, {ratio['confirmed'].median():.3g} confirmed; Spearman {rho:.3f}")
    if args.csv:
        pairs.to_csv(args.csv, index=False)
        print(f"wrote {args.csv}")
    return pairs


if __name__ == "__main__":
    main()
