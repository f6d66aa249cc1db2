"""Benchmark: both therapy protocols on the porohyperelastic forearm (``physics.therapy``).

Builds the therapy model at a mesh level and runs the cyclic and the continuous protocol
(or one), printing the DOFs, the steps, the Newton iterations and the CPU time per phase,
then the summary numbers. ``--checkpoint DIR`` keeps each run's state after every step
(a killed benchmark continues where it stopped); ``--out DIR`` writes each protocol's
table (CSV) and summary (JSON). A benchmark, not a test (records: docs/performance.md,
Therapy model).

Run: ``.venv/bin/python -m benchmarks.bench_therapy [--protocol both|cyclic|continuous]
[--mesh coarse|default] [--precompression-mm 0.2] [--time-refine 1] [--relaxation-s S]
[--checkpoint DIR] [--out DIR]``
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

from tissuebench.physics.solver.checkpoint import Checkpoint  # noqa: E402
from tissuebench.physics.therapy import (  # noqa: E402
    MESH_LEVELS, PROTOCOLS, TherapyModel, TherapySettings, protocol, run_protocol,
)
from tissuebench.physics.therapy.run import cpu_by_phase  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--protocol", choices=("both", *PROTOCOLS), default="both")
    ap.add_argument("--mesh", choices=tuple(MESH_LEVELS), default="coarse")
    ap.add_argument("--precompression-mm", type=float, default=0.2)
    ap.add_argument("--time-refine", type=int, default=1)
    ap.add_argument("--relaxation-s", type=float, default=None,
                    help="relaxation length, s (default: the preset's)")
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    c0, w0 = time.process_time(), time.perf_counter()
    model = TherapyModel(settings=TherapySettings(mesh=args.mesh,
                                                  precompression_mm=args.precompression_mm,
                                                  time_refine=args.time_refine))
    print(f"model: {args.mesh} mesh, forearm {model.forearm.length_mm:g} mm, "
          f"{model.mesh.mesh.p.shape[1]} vertices, {model.mesh.mesh.t.shape[1]} tets, "
          f"{model.dofs} DOFs ({model.kernel.ndofs_u} u + {model.kernel.ndofs_p} p); "
          f"set-up {time.process_time() - c0:.1f} s CPU", flush=True)
    names = list(PROTOCOLS) if args.protocol == "both" else [args.protocol]
    for name in names:
        changes = {} if args.relaxation_s is None else {"relaxation_s": args.relaxation_s}
        prot = protocol(name, **changes)
        ck = None if args.checkpoint is None else Checkpoint(args.checkpoint / f"{name}.npz")
        c1 = time.process_time()

        def progress(d: dict) -> None:
            print(f"  {name} t={d['t_s']:.4g} s {d['phase']} newton={d['newton_iterations']} "
                  f"elapsed={d['elapsed_s']:.0f} s", flush=True)

        r = run_protocol(model, prot, checkpoint=ck, progress=progress)
        t = r.table
        print(f"{name}: {len(t) - 1} steps, {int(t['newton_iterations'].sum())} Newton "
              f"iterations, {time.process_time() - c1:.1f} s CPU (steps' own: "
              f"{t['cpu_s'].sum():.1f} s)" + ("" if r.resumed_from_s is None else
                                               f", resumed from t = {r.resumed_from_s:g} s"))
        print(cpu_by_phase(t).to_string())
        print(json.dumps(r.summary, indent=1))
        if args.out is not None:
            args.out.mkdir(parents=True, exist_ok=True)
            t.to_csv(args.out / f"{name}.csv", index=False)
            (args.out / f"{name}.json").write_text(json.dumps(r.summary, indent=1))
    print(f"total: {time.process_time() - c0:.1f} s CPU, {time.perf_counter() - w0:.1f} s wall")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
