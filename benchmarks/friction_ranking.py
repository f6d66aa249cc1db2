"""Whether friction reorders a study's Pareto designs.

Runs the embedded quick study (``tissuebench optimise --no-report``) into ``--out`` unless
a finished one is there, takes its Pareto designs and reads each again on every scenario
of the study with the finite metric (whole solves at 50 % and 200 % of each modulus),
frictionless and at each ``--mu``; prints each design's objectives and, per objective,
Spearman's rank correlation of the designs' values at each mu against the frictionless
ones, with the reading's change at nominal thickness.

Both sides use the finite metric because a frictional reading refuses local
sensitivities (the local derivative holds the committed stick history fixed: it is not
the derivative of a path-dependent reading). Frictional readings take descent steps to
the end (``engine.friction_settings``); the frictionless ones the study's force jump,
whose reading differs from the stepped path's by 0.14 % on the coarse meter.

Run ``python -m benchmarks.friction_ranking [--out DIR] [--mu 0.5] [--workers 2]``
(about 15 CPU-minutes at mu 0.5 on the quick study's five or so Pareto designs; readings
are cached in ``DIR/cache``, so a rerun costs seconds). Records: docs/validation.md,
Friction: the quick study's Pareto designs.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

OBJECTIVES = ("robust_sensitivity", "selectivity", "signal")


def _study_dir(out: Path) -> Path:
    """A finished quick study in ``out`` (run here if there is none)."""
    journal = out / "study.journal"
    if not journal.is_file():
        print(f"running the quick study into {out}", flush=True)
        subprocess.run([sys.executable, "-m", "tissuebench", "optimise", "--out",
                        str(out), "--no-report"], check=True)
    return journal


def pareto_designs(journal: Path) -> list[tuple[int, Any]]:
    """``(trial number, design)`` of the quick study's Pareto trials in ``journal``."""
    from tissuebench.designspace.serial import from_json
    from tissuebench.studies.cli.optimise import QUICK_STUDY
    from tissuebench.studies.optimisation import storage
    from tissuebench.studies.optimisation.launcher import pareto_numbers
    from tissuebench.studies.optimisation.spec import spec

    study = storage.open_study(QUICK_STUDY["name"], f"journal:{journal}")
    trials = {t.number: t for t in study.get_trials(deepcopy=False)}
    front = pareto_numbers(list(trials.values()), spec(dict(QUICK_STUDY)).directions)
    return [(n, from_json(trials[n].user_attrs["design"])) for n in sorted(front)]


def read(task: tuple[int, Any, float, str]) -> dict[str, Any]:
    """One design's objectives at ``mu`` with the finite metric (a worker's task)."""
    from tissuebench.studies.cli.optimise import QUICK_STUDY
    from tissuebench.studies.optimisation.evaluation import evaluate_design
    from tissuebench.studies.optimisation.objectives import objective_values
    from tissuebench.studies.optimisation.spec import spec

    number, design, mu, cache = task
    s = spec({**QUICK_STUDY, "sensitivity": "finite", "friction": mu, "cache_dir": cache})
    t0 = time.process_time()
    rows, _, counts = evaluate_design(s, design)
    values = objective_values(s, rows)
    return {"trial": number, "design": design.label, "mu": mu, **{k: values[k] for k in OBJECTIVES},
            "reading_N": float(rows[0].reading), "cpu_s": time.process_time() - t0,
            "computed": counts["computed"]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", help="the quick study's folder (kept; a finished study there is "
                   "reused)")
    p.add_argument("--mu", default="0.5", help="friction coefficients, comma-separated")
    p.add_argument("--workers", type=int, default=2, help="designs read at once")
    args = p.parse_args(argv)
    mus = [float(v) for v in args.mu.split(",") if v.strip()]
    if any(not 0 < mu <= 1000 for mu in mus):
        p.error(f"--mu {args.mu}: each in (0, 1000]")
    if args.workers < 1:
        p.error(f"--workers {args.workers}: at least 1")
    import pandas as pd
    from scipy.stats import spearmanr

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out or tmp).resolve()
        out.mkdir(parents=True, exist_ok=True)
        designs = pareto_designs(_study_dir(out))
        print(f"{len(designs)} Pareto designs: trials {[n for n, _ in designs]}", flush=True)
        tasks = [(n, d, mu, str(out / "cache")) for mu in [0.0] + mus for n, d in designs]
        rows, t0 = [], time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for k, row in enumerate(pool.map(read, tasks), start=1):
                rows.append(row)
                elapsed = time.perf_counter() - t0
                eta = elapsed / k * (len(tasks) - k)
                print(f"  [{k}/{len(tasks)}] trial {row['trial']} mu {row['mu']:g}: "
                      f"reading {row['reading_N']:.6f} N, {row['cpu_s']:.0f} s CPU "
                      f"({row['computed']} solved); elapsed {elapsed:.0f} s, ETA {eta:.0f} s",
                      flush=True)
    table = pd.DataFrame(rows)
    wide = table.pivot(index="trial", columns="mu", values=list(OBJECTIVES) + ["reading_N"])
    lines = ["| trial | design | " + " | ".join(f"{k} mu {mu:g}" for k in OBJECTIVES + (
        "reading_N",) for mu in [0.0] + mus) + " |"]
    lines.append("|---" * (2 + 4 * (1 + len(mus))) + "|")
    labels = table.drop_duplicates("trial").set_index("trial").design
    for n in wide.index:
        lines.append(f"| {n} | {labels[n]} | " + " | ".join(
            f"{wide.loc[n, (k, mu)]:.4g}" for k in OBJECTIVES + ("reading_N",)
            for mu in [0.0] + mus) + " |")
    print("\n".join(lines))
    for mu in mus:
        change = 100 * (wide["reading_N"][mu] / wide["reading_N"][0.0] - 1)
        rho = {k: spearmanr(wide[k][0.0], wide[k][mu]).statistic for k in OBJECTIVES}
        print(f"mu {mu:g} against 0 over {len(wide)} designs: Spearman " + ", ".join(
            f"{k} {v:+.2f}" for k, v in rho.items())
            + f"; nominal reading change {change.min():+.2f} to {change.max():+.2f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
