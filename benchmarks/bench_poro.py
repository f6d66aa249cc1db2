"""Benchmark: the porohyperelastic core on Terzaghi's column and Mandel's slab.

Runs the verification problems of ``physics.poro.verification`` at a chosen mesh and step
count and prints, per problem, the errors against the series (settlement, pore pressure
at T = c t / L^2 of 0.01, 0.1, 0.5 and 1), the DOFs, the steps and Newton iterations and
the CPU time of the run. ``--study dt`` / ``--study mesh``: the time-step and mesh
convergence of Terzaghi's column (orders between successive refinements). ``--study
tangent``: the largest difference of the consistent tangent from central differences;
``--study solver``: SuperLU against PARDISO on a 3D tangent.
A benchmark, not a test (records: docs/validation.md, Porohyperelastic core).

Run: ``.venv/bin/python -m benchmarks.bench_poro [--case both|all|terzaghi|mandel|creep|
base|finite|limits] [--cells 20] [--steps 100] [--max-step 0.01] [--study none|dt|mesh|tangent]``
(``--case all`` also the creep, solid base, finite-strain and limit checks of the tests).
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

CASES = ("terzaghi", "mandel", "creep", "base", "finite", "limits", "both", "all")

INSTANTS = (0.01, 0.1, 0.5, 1.0)
"""Dimensionless times ``c t / L^2`` at which the pore pressure is compared."""


MANDEL_INSTANTS = (0.01, 0.05, 0.1, 0.5, 1.0)
"""The same for Mandel's slab, with the centre pressure's peak (T = 0.05)."""


def _schedule(T: float, steps: int, max_step: float, end: float,
              instants: tuple[float, ...] = INSTANTS) -> Schedule:
    base = Schedule.geometric(end * T, 1e-4 * T, steps, max_step_s=max_step * T)
    times = sorted(set(base.times_s) | {f * T for f in instants if f <= end})
    return Schedule(tuple(times), undrained_start=True)


def _pressures(T: float, store: dict[float, np.ndarray],
               instants: tuple[float, ...] = INSTANTS):  # type: ignore[no-untyped-def]
    def on_step(state, row) -> None:  # type: ignore[no-untyped-def]
        for f in instants:
            if abs(state.t_s - f * T) <= 1e-9 * f * T:
                store[f] = state.p_MPa
    return on_step


def terzaghi(cells: int, steps: int, max_step: float, grading: float, end: float = 1.0,
             solid_mm: float = 0.0) -> dict[str, Any]:
    """Terzaghi's column (``verification.column``, plane strain; on a solid base layer
    ``solid_mm`` thick of half the modulus where > 0): errors, size and cost."""
    case = v.column(cells=cells, grading=grading, solid_mm=solid_mm,
                    solid_E_MPa=0.05 if solid_mm else None)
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


def creep(cells: int, steps: int, max_step: float, grading: float) -> dict[str, Any]:
    """The skin's confined-compression creep in 3D (one element across), the load ramped
    over 0.05 H^2/c in 10 steps, then ``steps`` geometric ones to T = 1."""
    kw: dict[str, Any] = dict(kinematics="3d", cells=cells, grading=grading, lateral_cells=1,
                              height_mm=2.0, width_mm=0.5, E_MPa=0.93,
                              conductivity_m_per_s=1e-6, void_ratio=0.86, load_MPa=1e-4)
    T = v.column(**kw).time_scale_s
    case = v.column(ramp_s=0.05 * T, **kw)
    times = set(Schedule.uniform(0.05 * T, 10).times_s)
    times |= set(Schedule.geometric(T, 0.05 * T, steps, max_step_s=max_step * T).times_s)
    c0 = time.process_time()
    result = run(case.problem, Schedule(tuple(sorted(times))),
                 probes={"settlement_mm": case.settlement})
    return {"dofs": case.problem.kernel.ndofs, "steps": len(result.records) - 1,
            "newton": int(result.records["newton_iterations"].sum()),
            "cpu_s": time.process_time() - c0,
            "settlement_error": case.errors(result)["settlement_error"]}


def finite(cells: int, steps: int, max_step: float, grading: float) -> dict[str, Any]:
    """The skin's column compressed by 0.5 MPa (17-23 % strain) against the
    one-dimensional finite-strain reference, constant and Holmes-Mow permeability."""
    from tissuebench.physics.poro import closed_forms as cf
    from tissuebench.physics.poro.laws import HolmesMow, permeability, porosity
    from tissuebench.physics.solver.materials import c10_d1, neo_hookean

    E, nu, K, e = 0.93, 0.4, 1e-6, 0.86
    C10, D1 = c10_d1(E, nu)

    def stress(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        F = np.zeros((lam.size, 3, 3))
        F[:, 0, 0] = F[:, 1, 1] = 1.0
        F[:, 2, 2] = lam
        _, P, A = neo_hookean(F, C10, D1)
        return P[:, 2, 2], A[:, 2, 2, 2, 2]

    out: dict[str, Any] = {"dofs": 0, "steps": 0, "newton": 0, "cpu_s": 0.0}
    for name, hm in (("constant", None), ("holmes_mow", HolmesMow(2.0, 1.0))):
        case = v.column(height_mm=2.0, width_mm=0.5, cells=cells, grading=grading, E_MPa=E,
                        nu=nu, conductivity_m_per_s=K, void_ratio=e, load_MPa=0.5,
                        holmes_mow=hm)
        T = case.time_scale_s
        c0 = time.process_time()
        result = run(case.problem, _schedule(T, steps, max_step, 1.0),
                     probes={"settlement_mm": case.settlement})
        out["cpu_s"] += time.process_time() - c0
        out["dofs"] = case.problem.kernel.ndofs
        out["steps"] += len(result.records) - 1
        out["newton"] += int(result.records["newton_iterations"].sum())
        k0, phi = permeability(K), 1.0 - porosity(e)
        kfun = ((lambda lam, hm=hm: k0 * hm.factor(lam, phi)[0]) if hm
                else (lambda lam: np.full_like(lam, k0)))
        t = result.records["t_s"].to_numpy()
        s_ref, _, _ = cf.confined_column(t, 2.0, 0.5, stress, kfun, cells=200)
        s_fine, _, _ = cf.confined_column(t, 2.0, 0.5, stress, kfun, cells=1600)
        out[f"{name}_reference_200_1600_difference"] = float(np.abs(s_ref - s_fine).max()
                                                          / s_fine[-1])
        s = result.records["settlement_mm"].to_numpy()
        out[f"{name}_strain"] = float(s_ref[-1] / 2.0)
        out[f"{name}_settlement_error"] = float(np.abs(s - s_ref).max() / s_ref[-1])
    return out


def limits() -> dict[str, Any]:
    """The drained limit (bonded skin block with fibres, 15 %) and the undrained one
    (sealed block in uniaxial compression) against the single-phase kernel."""
    from tissuebench.physics.poro.laws import NeoHookean

    case = v.block()
    T = case.time_scale_s
    times = np.concatenate([np.linspace(0.2, 1.0, 5), np.geomspace(1.5, 40.0, 12)]) * T
    c0 = time.process_time()
    res = run(case.problem, Schedule(tuple(times)))
    cpu = time.process_time() - c0
    u_ref, R = v.single_phase(case.problem, case.law, times[-1])
    top = np.asarray(case.problem.fixed[-1].dofs)
    out: dict[str, Any] = {
        "dofs": case.problem.kernel.ndofs, "steps": len(res.records) - 1,
        "newton": int(res.records["newton_iterations"].sum()), "cpu_s": cpu,
        "drained_u_difference": float(np.abs(res.state.u_mm - u_ref).max()
                                      / np.abs(u_ref).max()),
        "drained_reaction_difference": float(res.records["top_reaction_N"].iloc[-1]
                                             / R[top].sum() - 1.0),
        "drained_max_pressure_MPa": float(np.abs(res.state.x[case.problem.kernel.ndofs_u:]).max()),
        "reaction_without_fibres_ratio": float(
            v.single_phase(case.problem, NeoHookean(case.law.E_MPa, case.law.nu),
                           times[-1])[1][top].sum() / R[top].sum())}
    law = NeoHookean(0.93, 0.4)
    sealed = v.block(law=law, supports="rollers", drained=False, ramp_s=0.0)
    und = run(sealed.problem, Schedule((1e-9 * T,), undrained_start=True))
    f_u = und.records["top_reaction_N"].iloc[0]
    lam, C10 = 0.85, 0.93 / (4 * 1.4)
    out["undrained_closed_form_difference"] = float(f_u / (2 * C10 * (lam - lam**-2)) - 1)
    top = np.asarray(sealed.problem.fixed[-1].dofs)
    for nu in (0.49, 0.495, 0.499):
        f = v.single_phase(sealed.problem, law, 0.0, nu=nu, increments=10)[1][top].sum()
        out[f"single_phase_nu{nu:g}_difference"] = float(f / f_u - 1.0)
    bonded = v.block(law=law, drained=False, ramp_s=0.0)
    step = run(bonded.problem, Schedule((1e-9 * T,), undrained_start=True))
    fast = v.block(law=law, drained=False, ramp_s=1e-6 * T)
    ramped = run(fast.problem, Schedule(tuple(np.linspace(0.2, 1.0, 5) * 1e-6 * T)))
    out["fast_ramp_difference"] = float(ramped.records["top_reaction_N"].iloc[-1]
                                        / step.records["top_reaction_N"].iloc[0] - 1.0)
    J = bonded.problem.kernel.volume_ratio(step.state.x)
    out["bonded_undrained_J_range"] = f"{J.min():.3f} - {J.max():.3f}"
    return out


def mandel(cells: int, steps: int, max_step: float, grading: float) -> dict[str, Any]:
    """Mandel's slab (``verification.mandel``): errors, the centre's rise, cost."""
    case = v.mandel(cells_x=cells, grading=grading)
    T = case.time_scale_s
    p: dict[float, np.ndarray] = {}
    c0 = time.process_time()
    result = run(case.problem, _schedule(T, steps, max_step, 1.5, MANDEL_INSTANTS),
                 on_step=_pressures(T, p, MANDEL_INSTANTS))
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


def study_solver(cells: int, repeats: int = 3) -> None:
    """The reduced tangent of the drained skin block (``verification.block``, ``cells``
    per side) at dt = 0 and dt = 0.1 H^2/c: factorisation CPU time (median of
    ``repeats``) of SuperLU and of PARDISO's unsymmetric type, and the solve residual."""
    import scipy.sparse as sp

    from tissuebench.physics.poro.formulation import StepData
    from tissuebench.physics.poro.linear import UnsymmetricSolver
    from tissuebench.physics.poro.stepping import _Reduction
    from tissuebench.physics.solver import linsolve

    case = v.block(cells=cells)
    kern = case.problem.kernel
    rng = np.random.default_rng(0)
    x = np.zeros(kern.ndofs)
    x[:kern.ndofs_u] = 1e-3 * rng.normal(size=kern.ndofs_u)
    red = _Reduction(case.problem)
    for dt in (0.0, 0.1 * case.time_scale_s):
        a = kern.assemble(x, StepData(dt, np.ones((kern.nelems, kern.nqp)),
                                      kern.initial_history()))
        assert a.tangent is not None
        K = sp.csr_matrix(red.Tt @ a.tangent @ red.T)
        b = rng.normal(size=K.shape[0])
        print(f"dt = {dt:.3g} s: {K.shape[0]} unknowns, {K.nnz} non-zeros")
        pardiso = UnsymmetricSolver()
        pardiso.factorise(K)  # the analysis, once per pattern
        for name, fac in (("SuperLU", linsolve.unsymmetric_lu), ("PARDISO", pardiso.factorise)):
            if name == "PARDISO" and linsolve.backend() != "pardiso":
                print("  PARDISO: not available (no MKL)")
                continue
            times = []
            for _ in range(repeats):
                c0 = time.process_time()
                solve = fac(K)
                times.append(time.process_time() - c0)
            y = solve(b)
            res = float(np.linalg.norm(K @ y - b) / np.linalg.norm(b))
            print(f"  {name}: factorisation {np.median(times):.3f} s CPU (median of "
                  f"{repeats}), solve residual {res:.1e}")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", choices=CASES, default="both",
                    help="both: terzaghi and mandel; all: every case")
    ap.add_argument("--cells", type=int, default=None,
                    help="cells along the column / across the slab (default 20 / 16)")
    ap.add_argument("--steps", type=int, default=100, help="geometric steps from T = 1e-4")
    ap.add_argument("--max-step", type=float, default=0.01,
                    help="longest step as a fraction of the time scale L^2 / c")
    ap.add_argument("--grading", type=float, default=None,
                    help="cell ratio towards the drained boundary (default 0.8 / 0.85)")
    ap.add_argument("--study", choices=("none", "dt", "mesh", "tangent", "solver"),
                    default="none")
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
    if args.study == "solver":
        study_solver(args.cells or 6)
        return
    wanted = {"both": ("terzaghi", "mandel"), "all": CASES[:-2]}.get(args.case, (args.case,))
    for case in wanted:
        if case == "terzaghi":
            _print("Terzaghi (plane strain)", terzaghi(args.cells or 20, args.steps,
                                                       args.max_step, args.grading or 0.8))
        elif case == "base":
            _print("Terzaghi on a solid base layer (plane strain)",
                   terzaghi(args.cells or 20, args.steps, args.max_step, args.grading or 0.8,
                            solid_mm=4.0))
        elif case == "creep":
            _print("Creep of the skin (3D, load ramped)",
                   creep(args.cells or 12, args.steps, args.max_step, args.grading or 0.8))
        elif case == "mandel":
            _print("Mandel (plane strain)", mandel(args.cells or 16, args.steps,
                                                   args.max_step, args.grading or 0.85))
        elif case == "finite":
            _print("Finite-strain column (plane strain)",
                   finite(args.cells or 20, args.steps, args.max_step, args.grading or 0.85))
        elif case == "limits":
            _print("Drained and undrained limits (3D)", limits())


if __name__ == "__main__":
    import sys as _sys
    from pathlib import Path as _Path

    if not __package__:  # run as a file: the repo root on the path
        _sys.path.insert(0, str(_Path(__file__).resolve().parents[1]))
    main()
