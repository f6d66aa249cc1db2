"""Benchmark: the porohyperelastic core on Terzaghi's column and Mandel's slab.

Runs the verification problems of ``physics.poro.verification`` at a chosen mesh and step
count and prints, per problem, the errors against the series (settlement, pore pressure
at T = c t / L^2 of 0.01, 0.1, 0.5 and 1), the DOFs, the steps and Newton iterations and
the CPU time of the run. ``--study dt`` / ``--study mesh``: the time-step and mesh
convergence of Terzaghi's column (orders between successive refinements). ``--study
tangent``: the largest difference of the consistent tangent from central differences.
A benchmark, not a test (records: docs/validation.md, Porohyperelastic core).

Run: ``.venv/bin/python -m benchmarks.bench_poro [--case terzaghi|mandel|creep|both]
[--cells 20] [--steps 100] [--max-step 0.01] [--study none|dt|mesh|tangent]``
"""

from __future__ import annotations

import argparse
import os
import time
from typing import Any

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from tissuebench.physics.poro import verification as v  # noqa: E402
from tissuebench.physics.poro.stepping import Schedule, run  # noqa: E402

INSTANTS = (0.01, 0.1, 0.5, 1.0)
"""Dimensionless times ``c t / L^2`` at which the pore pressure is compared."""


def _schedule(T: float, steps: int, max_step: float, end: float, undrained: bool = True
              ) -> Schedule:
    base = Schedule.geometric(end * T, 1e-4 * T, steps, max_step_s=max_step * T)
    times = sorted(set(base.times_s) | {f * T for f in INSTANTS if f <= end})
    return Schedule(tuple(times), undrained_start=undrained)


def _pressures(T: float, store: dict[float, np.ndarray]):  # type: ignore[no-untyped-def]
    def on_step(state, row) -> None:  # type: ignore[no-untyped-def]
        for f in INSTANTS:
            if abs(state.t_s - f * T) <= 1e-9 * f * T:
                store[f] = state.p_MPa
    return on_step


def terzaghi(cells: int, steps: int, max_step: float, grading: float, end: float = 1.0,
             kinematics: str = "plane_strain") -> dict[str, Any]:
    """Terzaghi's column (``verification.column``): errors, size and cost."""
    kw: dict[str, Any] = {}
    if kinematics == "3d":  # the skin sample of the creep test, one element across
        kw = dict(lateral_cells=1, height_mm=2.0, width_mm=0.5, E_MPa=0.93,
                  conductivity_m_per_s=1e-6, void_ratio=0.86, load_MPa=1e-4)
    case = v.column(kinematics=kinematics, cells=cells, grading=grading, **kw)
    T = case.time_scale_s
    p: dict[float, np.ndarray] = {}
    c0 = time.process_time()
    result = run(case.problem, _schedule(T, steps, max_step, end),
                 probes={"settlement_mm": case.settlement}, on_step=_pressures(T, p))
    cpu = time.process_time() - c0
    out: dict[str, Any] = {"dofs": case.problem.kernel.ndofs, "steps": len(result.records) - 1,
                           "newton": int(result.records["newton_iterations"].sum()),
                           "cpu_s": cpu,
                           "settlement_error": case.errors(result)["settlement_error"]}
    for f, pf in sorted(p.items()):
        out[f"p_error_T{f:g}"] = case.errors(result, {f * T: pf})["pressure_error"]
    return out


def mandel(cells: int, steps: int, max_step: float, grading: float) -> dict[str, Any]:
    """Mandel's slab (``verification.mandel``): errors, the centre's rise, cost."""
    case = v.mandel(cells_x=cells, grading=grading)
    T = case.time_scale_s
    p: dict[float, np.ndarray] = {}
    c0 = time.process_time()
    result = run(case.problem, _schedule(T, steps, max_step, 1.5), on_step=_pressures(T, p))
    cpu = time.process_time() - c0
    r = result.records
    final = abs(case.reference_plate(np.array([1e3 * T]))[0])
    plate = np.abs(r["plate_mm"].to_numpy() - case.reference_plate(r["t_s"].to_numpy()))
    p0 = case.undrained_pressure_MPa
    out: dict[str, Any] = {"dofs": case.problem.kernel.ndofs, "steps": len(r) - 1,
                           "newton": int(r["newton_iterations"].sum()), "cpu_s": cpu,
                           "plate_error": float(plate.max() / final)}
    for f, pf in sorted(p.items()):
        fe, ref = pf[case.axis_vertices], case.reference_pressure(f * T)
        out[f"p_error_T{f:g}"] = float(np.abs(fe - ref).max() / p0)
        out[f"centre_T{f:g}"] = f"{fe[0] / p0:.4f} (series {ref[0] / p0:.4f})"
    return out


def _print(name: str, out: dict[str, Any]) -> None:
    print(f"{name}: {out['dofs']} DOFs, {out['steps']} steps, {out['newton']} Newton "
          f"iterations, CPU {out['cpu_s']:.2f} s")
    for k, val in out.items():
        if k not in ("dofs", "steps", "newton", "cpu_s"):
            print(f"  {k}: {val:.2e}" if isinstance(val, float) else f"  {k}: {val}")


def study_dt(cells: int) -> None:
    """Uniform steps to T = 0.5 on a graded mesh: at T = 0.5, each step against the next
    halved one on the same mesh (the time error) and against the series."""
    case = v.column(cells=cells, grading=0.85)
    T = case.time_scale_s
    sinf = case.load_MPa * case.height_mm / case.modulus_MPa
    ref = case.reference_settlement(np.array([0.5 * T]))[0]
    print(f"time-step study: Terzaghi, {case.problem.kernel.ndofs} DOFs, uniform steps to "
          "T = 0.5, at T = 0.5: settlement / s_inf, pressure / load")
    runs = []
    for n in (10, 20, 40, 80, 160, 320):
        p: dict[float, np.ndarray] = {}
        res = run(case.problem, Schedule.uniform(0.5 * T, n, undrained_start=True),
                  probes={"settlement_mm": case.settlement}, on_step=_pressures(T, p))
        runs.append((n, res.records["settlement_mm"].iloc[-1], p[0.5],
                     case.errors(res, {0.5 * T: p[0.5]})["pressure_error"]))
    prev = None
    for (n, s, p, pe), (_, s2, p2, _) in zip(runs[:-1], runs[1:]):
        ds = abs(s - s2) / sinf
        dp = float(np.abs(p - p2).max()) / case.load_MPa
        order = "" if prev is None else (f"  orders {np.log2(prev[0] / ds):.2f} / "
                                         f"{np.log2(prev[1] / dp):.2f}")
        print(f"  dt = T/{2 * n} -> T/{4 * n}: settlement {ds:.3e}, pressure {dp:.3e}; "
              f"against the series {abs(s - ref) / sinf:.3e} / {pe:.3e}{order}")
        prev = (ds, dp)


def study_mesh(steps: int) -> None:
    """Uniform meshes, the same time steps: each against the next finer mesh (the spatial
    error at that dt) and against the series, at T = 0.1."""
    print(f"mesh study: Terzaghi, uniform meshes, {steps} geometric steps to T = 0.1, "
          "settlement and pressure at T = 0.1")
    results = {}
    for cells in (4, 8, 16, 32, 64):
        case = v.column(cells=cells, grading=1.0)
        T = case.time_scale_s
        base = Schedule.geometric(0.1 * T, 1e-4 * T, steps)
        p: dict[float, np.ndarray] = {}
        res = run(case.problem, Schedule(base.times_s, undrained_start=True),
                  probes={"settlement_mm": case.settlement}, on_step=_pressures(T, p))
        depth = np.linspace(0.0, case.height_mm, 41)
        z = case.problem.kernel.mesh.p[1, case.axis_vertices]
        prof = np.interp(case.height_mm - depth, z, p[0.1][case.axis_vertices])
        results[cells] = (res.records["settlement_mm"].iloc[-1], prof, case)
    cells_list = sorted(results)
    prev = None
    for c, c2 in zip(cells_list[:-1], cells_list[1:]):
        s, prof, case = results[c]
        s2, prof2, _ = results[c2]
        sinf = case.load_MPa * case.height_mm / case.modulus_MPa
        ds, dp = abs(s - s2) / sinf, float(np.abs(prof - prof2).max()) / case.load_MPa
        ref = case.reference_settlement(np.array([0.1 * case.time_scale_s]))[0]
        order = "" if prev is None else (f"  orders {np.log2(prev[0] / ds):.2f} / "
                                         f"{np.log2(prev[1] / dp):.2f}")
        print(f"  {c} -> {c2} cells: settlement {ds:.3e}, pressure {dp:.3e} "
              f"(series: settlement {abs(s - ref) / sinf:.3e}){order}")
        prev = (ds, dp)


def study_tangent() -> None:
    """Worst block difference of the tangent from central differences (h = 1e-6)."""
    from skfem import MeshTet, MeshTri

    from tissuebench.physics.poro.formulation import PoroKernel, StepData
    from tissuebench.physics.poro.laws import HolmesMow, NeoHookean, Region
    rng = np.random.default_rng(7)
    for kin in ("plane_strain", "axisymmetric", "3d"):
        mesh = (MeshTet.init_tensor(*[np.linspace(0, 1, 2)] * 2, np.linspace(0, 1, 3))
                if kin == "3d" else MeshTri.init_tensor(np.linspace(0.5, 1.5, 3),
                                                        np.linspace(0, 1, 4)))
        nel = mesh.t.shape[1]
        dirs = np.array([[1.0, 0, 0], [0, 0, 1.0]] if kin == "axisymmetric"
                        else [[1.0, 0, 0], [0, 1.0, 0]])
        regions = {"skin": Region(NeoHookean(0.93, 0.4, 0.01, 44.0, dirs), 1e-6, 0.86,
                                  HolmesMow(2.0, 1.5)),
                   "adipose": Region(NeoHookean(0.2, 0.3))}
        kern = PoroKernel(mesh, regions, {"skin": np.arange(nel // 2),
                                          "adipose": np.arange(nel // 2, nel)},
                          kinematics=kin)
        x = rng.normal(scale=0.01, size=kern.ndofs)
        x[:kern.ndofs_u:kern.dim] += 0.03 * kern.basis.doflocs[0, ::kern.dim]
        step = StepData(3e-3, 1 + 0.01 * rng.normal(size=(kern.nelems, kern.nqp)),
                        kern.initial_history())
        K = kern.assemble(x, step).tangent.toarray()
        fd = np.empty_like(K)
        for j in range(kern.ndofs):
            e = np.zeros(kern.ndofs)
            e[j] = 1e-6
            fd[:, j] = (kern.assemble(x + e, step, False).residual
                        - kern.assemble(x - e, step, False).residual) / 2e-6
        nu = kern.ndofs_u
        worst = max(float(np.abs(K[r, c] - fd[r, c]).max() / np.abs(fd[r, c]).max())
                    for r in (slice(0, nu), slice(nu, None)) for c in (slice(0, nu),
                                                                      slice(nu, None)))
        print(f"  {kin}: {kern.ndofs} DOFs, worst block difference {worst:.2e}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=("terzaghi", "mandel", "creep", "both"), default="both")
    ap.add_argument("--cells", type=int, default=None,
                    help="cells along the column / across the slab (default 20 / 16)")
    ap.add_argument("--steps", type=int, default=100, help="geometric steps from T = 1e-4")
    ap.add_argument("--max-step", type=float, default=0.01,
                    help="longest step as a fraction of the time scale L^2 / c")
    ap.add_argument("--grading", type=float, default=None,
                    help="cell ratio towards the drained boundary (default 0.8 / 0.85)")
    ap.add_argument("--study", choices=("none", "dt", "mesh", "tangent"), default="none")
    args = ap.parse_args(argv)
    if args.study == "dt":
        study_dt(args.cells or 40)
        return
    if args.study == "mesh":
        study_mesh(args.steps)
        return
    if args.study == "tangent":
        study_tangent()
        return
    if args.case in ("terzaghi", "both"):
        _print("Terzaghi (plane strain)", terzaghi(args.cells or 20, args.steps, args.max_step,
                                                   args.grading or 0.8))
    if args.case == "creep":
        _print("Terzaghi (3D, skin sample)", terzaghi(args.cells or 12, args.steps,
                                                      args.max_step, args.grading or 0.8,
                                                      kinematics="3d"))
    if args.case in ("mandel", "both"):
        _print("Mandel (plane strain)", mandel(args.cells or 16, args.steps, args.max_step,
                                               args.grading or 0.85))


if __name__ == "__main__":
    import sys as _sys
    from pathlib import Path as _Path

    if not __package__:  # run as a file: the repo root on the path
        _sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))
    main()
