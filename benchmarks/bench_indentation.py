"""Benchmark: the as-built stiffness-meter reading on the default mesh.

Prints the median wall time of ``--runs`` full solves (mesh built once, as a study reuses
it), with DOFs, load steps, Newton iterations and the split between assembly and
factorisation. A benchmark, not a test: nothing here asserts a time.

Run: ``.venv/bin/python -m benchmarks.bench_indentation [--runs 5] [--tissue indent-axisym]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from tissuebench.designspace import presets  # noqa: E402
from tissuebench.designspace.indenter import IndenterDesign  # noqa: E402
from tissuebench.physics.indentation import AxisymIndentationModel, IndentationSettings  # noqa: E402


def timed_solves(model: Any, tissue: Any, runs: int, digits: int,
                 describe: Callable[[Any], str]) -> tuple[list[float], list[float], Any]:
    """``runs`` solves of ``model`` from zero with the materials of ``tissue``, a line per
    run (wall and CPU time to ``digits`` decimals, then ``describe(result)``); returns the
    wall times (s), CPU times (s) and the last result."""
    walls: list[float] = []
    cpus: list[float] = []
    last = None
    for k in range(runs):
        t0, c0 = time.perf_counter(), time.process_time()
        last = model.with_tissue(tissue).solve()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        print(f"run {k + 1}: {walls[-1]:.{digits}f} s wall, {cpus[-1]:.{digits}f} s CPU, "
              f"{describe(last)}", flush=True)
    if last is None:
        raise SystemExit("--runs must be at least 1")
    return walls, cpus, last


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--preset", default="stiffness-meter")
    ap.add_argument("--tissue", default="indent-axisym")
    args = ap.parse_args(argv)
    design, tissue = presets.device(args.preset), presets.tissue(args.tissue)
    if not isinstance(design, IndenterDesign):
        raise SystemExit(f"--preset {args.preset} is not an indenter")
    t0 = time.perf_counter()
    model = AxisymIndentationModel(design, tissue, IndentationSettings())
    setup_s = time.perf_counter() - t0
    walls, cpus, last = timed_solves(
        model, tissue, args.runs, 2, lambda r: f"indenter force {r.indenter_force_N:.5f} N")
    st = last.stats
    out = {"median_wall_s": statistics.median(walls), "median_cpu_s": statistics.median(cpus),
           "setup_s": setup_s,
           "dofs": st["dofs"], "steps": st["steps"], "newton_iterations": st["newton_iterations"],
           "factorisations": st["factorisations"], "assembly_s": st["assembly_s"],
           "solve_s": st["solve_s"], "indenter_force_N": last.indenter_force_N}
    print(f"median {out['median_wall_s']:.2f} s wall, {out['median_cpu_s']:.2f} s CPU over "
          f"{args.runs} runs (mesh+basis set-up "
          f"{setup_s:.2f} s, once); {int(st['dofs'])} DOFs, {int(st['steps'])} load steps, "
          f"{int(st['newton_iterations'])} Newton iterations, {int(st['factorisations'])} "
          f"factorisations; last run: assembly {st['assembly_s']:.2f} s, factorise+solve "
          f"{st['solve_s']:.2f} s; reading {last.indenter_force_N:.5f} N")
    return out


if __name__ == "__main__":
    main()
