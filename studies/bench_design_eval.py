"""Benchmark: one full design evaluation for indentation (issue: sensitivity engine).

The reading plus 4 parameters x 2 finite perturbations (E_skin, E_adipose, E_muscle,
eps0 at 50 % and 200 %) across the 9 published thickness scenarios: 81 solves in 9 mesh
groups over the worker processes. Timed three ways: cold (empty cache), again from the
cache, and the local-derivative mode (reference solve plus one back-substitution per
parameter) cold. Prints wall times, solve counts, DOFs and Newton iterations. A
benchmark, not a test.

Run: ``.venv/bin/python -m studies.bench_design_eval [--workers 2] [--tissue indent-3d]
[--preset stiffness-meter] [--h-fine-mm 0.2]``

Measured (2 workers, nothing else on the 2 cores, three runs, numba kernel, fixed
contact and border layouts): finite metric cold 24.1 / 24.6 / 24.3 s (2,628 Newton
iterations, 3,250-10,306 DOFs), from the cache 0.01 s, local mode cold 8.7 / 8.6 / 8.2 s
(808 iterations). The local mode's 36 derivatives take 1.8 s of worker time in all, the
finite metric's 72 perturbations about 40 s (measured before the last two speed-ups);
both pay for the 9 reference solves.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

from designspace import presets  # noqa: E402
from designspace.scenario import published_grid  # noqa: E402
from physics.indentation import IndentationSettings, replace_settings  # noqa: E402
from physics.sensitivity import FINITE_FACTORS  # noqa: E402
from studies.engine import MeshGroup, evaluate_groups, flush_say, perturbations  # noqa: E402

PARAMETERS = ("skin.E_MPa", "adipose.E_MPa", "muscle.E_MPa", "skin.eps0")


def groups(preset: str, tissue_name: str, mode: str) -> list[MeshGroup]:
    design = presets.device(preset)
    base = presets.tissue(tissue_name)
    names = [p for p in PARAMETERS if base.get(p) is not None]
    out = []
    for sc in published_grid():
        ref = sc.apply(base)
        variants = perturbations(ref, names if mode == "finite" else [], FINITE_FACTORS)
        out.append(MeshGroup(design, ref, variants, {"scenario": sc.name},
                             local=tuple(names) if mode == "local" else ()))
    return out


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--preset", default="stiffness-meter")
    ap.add_argument("--tissue", default="indent-3d")
    ap.add_argument("--h-fine-mm", type=float, default=IndentationSettings().mesh.h_fine_mm)
    args = ap.parse_args(argv)
    settings = replace_settings(IndentationSettings(), mesh__h_fine_mm=args.h_fine_mm,
                                mesh__h_contact_mm=10 * args.h_fine_mm)
    tmp = tempfile.mkdtemp(prefix="tb-bench-")
    out: dict[str, float] = {}
    quiet = (lambda _: None)
    try:
        for label, mode, cache in (("finite, cold", "finite", "a"),
                                   ("finite, from cache", "finite", "a"),
                                   ("local, cold", "local", "b")):
            t0 = time.perf_counter()
            table = evaluate_groups(groups(args.preset, args.tissue, mode), settings,
                                    os.path.join(tmp, cache), workers=args.workers,
                                    say=flush_say if "cold" in label else quiet)
            wall = time.perf_counter() - t0
            solved = table[~table.cached.astype(bool)]
            its = solved.newton_iterations.sum() if "newton_iterations" in solved else 0
            dofs = table.dofs.dropna().unique() if "dofs" in table else []
            print(f"{label}: {wall:.2f} s wall, {len(table)} rows, {len(solved)} computed, "
                  f"{int((table.status != 'ok').sum())} failed, {int(its)} Newton iterations, "
                  f"DOFs {sorted(int(d) for d in dofs)}", flush=True)
            out[label] = wall
        print(f"local mode is {out['finite, cold'] / out['local, cold']:.1f}x cheaper than the "
              f"finite metric; from cache {out['finite, from cache']:.2f} s")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


if __name__ == "__main__":
    main()
