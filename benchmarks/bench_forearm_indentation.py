"""Benchmark: the stiffness meter on the 3D forearm with the fibre set, one reading.

Prints, per run, the reading and the solve's wall and CPU time, then the medians with the
sizes: DOFs, tetrahedra, load steps, Newton iterations, factorisations, and the split
between assembly and factorise + solve. The mesh is built once (as a study reuses it per
thickness scenario); every run solves from zero on a fresh model state. The host
reference (``benchmarks.hostspeed``) is printed before and after. A benchmark, not a test:
nothing here asserts a time.

Run: ``python -m benchmarks.bench_forearm_indentation [--mesh coarse] [--runs 3]
[--precision double|mixed] [--length-mm 300] [--tissue indent-3d] [--symmetry quarter]``
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")


def main(argv: list[str] | None = None) -> dict[str, float]:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--preset", default="stiffness-meter", help="indenter preset")
    ap.add_argument("--tissue", default="indent-3d", help="tissue preset")
    ap.add_argument("--forearm", default="forearm-nominal", help="forearm preset")
    ap.add_argument("--length-mm", type=float, default=None,
                    help="forearm length, mm (default: the preset's)")
    ap.add_argument("--mesh", default="default", choices=("coarse", "default", "fine"))
    ap.add_argument("--precision", default=None, choices=("double", "mixed"),
                    help="Cholesky precision (default: the model's settings)")
    ap.add_argument("--symmetry", default=None, choices=("auto", "quarter", "half"),
                    help="forearm mesh symmetry (default: the mesh level's; quarter mirrors "
                         "unequal bones)")
    args = ap.parse_args(argv)

    from benchmarks.bench_indentation import timed_solves
    from benchmarks.hostspeed import host_reference_ms
    from tissuebench.designspace import presets
    from tissuebench.designspace.indenter import IndenterDesign
    from tissuebench.physics.indentation.forearm3d import (
        FOREARM_INDENT_MESHES, FOREARM_INDENT_SETTINGS, ForearmIndentationModel)

    design, tissue = presets.device(args.preset), presets.tissue(args.tissue)
    if not isinstance(design, IndenterDesign):
        raise SystemExit(f"--preset {args.preset} is not an indenter")
    forearm = presets.forearm(args.forearm)
    if args.length_mm is not None:
        forearm = dataclasses.replace(forearm, length_mm=args.length_mm)
    settings = FOREARM_INDENT_SETTINGS
    if args.precision is not None:
        settings = dataclasses.replace(settings, precision=args.precision)
    print(f"host reference before: {host_reference_ms():.1f} ms (benchmarks.hostspeed)",
          flush=True)
    t0 = time.perf_counter()
    sizes = FOREARM_INDENT_MESHES[args.mesh]
    if args.symmetry is not None:
        sizes = dataclasses.replace(sizes, symmetry=args.symmetry)
    model = ForearmIndentationModel(design, tissue, forearm, settings, sizes)
    setup_s = time.perf_counter() - t0
    print(f"{args.preset} on {args.tissue}, {forearm.length_mm:g} mm forearm, {args.mesh} "
          f"mesh: {model.ndofs} DOFs, {model.mesh.mesh.t.shape[1]} tetrahedra, "
          f"{model.mesh.info['symmetry']} model, precision {settings.precision}; set-up {setup_s:.1f} s", flush=True)
    walls, cpus, last = timed_solves(
        model, tissue, args.runs, 1,
        lambda r: (f"reading {r.indenter_force_N:.6f} N at {r.descent_mm:.4f} mm; "
                   f"{int(r.stats['newton_iterations'])} Newton iterations"))
    st = last.stats
    out = {"median_wall_s": statistics.median(walls), "median_cpu_s": statistics.median(cpus),
           "setup_s": setup_s, "dofs": st["dofs"], "steps": st["steps"],
           "newton_iterations": st["newton_iterations"],
           "factorisations": st["factorisations"], "assembly_s": st["assembly_s"],
           "solve_s": st["solve_s"], "indenter_force_N": last.indenter_force_N}
    print(f"median {out['median_wall_s']:.1f} s wall, {out['median_cpu_s']:.1f} s CPU over "
          f"{args.runs} runs; {int(st['dofs'])} DOFs, {int(st['steps'])} load steps, "
          f"{int(st['newton_iterations'])} Newton iterations, {int(st['factorisations'])} "
          f"factorisations; last run: assembly {st['assembly_s']:.1f} s, factorise+solve "
          f"{st['solve_s']:.1f} s; reading {last.indenter_force_N:.6f} N", flush=True)
    print(f"host reference after: {host_reference_ms():.1f} ms", flush=True)
    return out


if __name__ == "__main__":
    main()
