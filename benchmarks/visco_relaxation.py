"""Time-step convergence of the viscohyperelastic adipose against its closed forms.

Material-point relaxation of the Prony-series neo-Hookean law (``physics.solver.viscoelastic``,
adipose E 0.84 kPa, nu 0.4, g1 0.39, tau1 700 s), error against step length, with the
observed order of each halving:

- uniaxial step, traction-free sides, 1e-8 strain: against the linear closed form
  (one exponential of time tau_E); and at 20 % stretch against the same path at 3.125 s;
- simple shear ramp over 10 s to gamma 0.5, held: against the hereditary integral by
  quadrature (``held_after_path``), against the number of ramp steps;
- small oscillations in shear: the loss tangent against ``loss_tangent``, against the
  steps per period.

``--fe`` adds the body check: a unit cube of P2 tetrahedra and a unit axisymmetric cylinder,
stretched over 1 s and held (``uniaxial_body_path``), the reaction against the material
point and the closed form.

``--midpoint`` runs the same with the midpoint recursion (``exp(-dt / 2 tau)`` on the
increment, Simo's and Holzapfel's form) in place of the law's exponential one, for
comparison. Errors are relative to the instantaneous stress. Seconds.

Run: ``python -m benchmarks.visco_relaxation [--midpoint] [--fe]``
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np


def _orders(errors: list[float]) -> list[str]:
    return [""] + [f"{np.log2(a / b):.2f}" for a, b in zip(errors, errors[1:])]


def _table(title: str, head: str, rows: list[tuple[Any, float]]) -> None:
    print(f"\n{title}\n  {head:>14}  {'max error':>10}  order")
    for (x, err), order in zip(rows, _orders([e for _, e in rows])):
        print(f"  {x:>14}  {err:10.3e}  {order}")


def _fe(E: float, nu: float, g1: float, tau: float) -> None:
    """The body check (module docstring): errors, Newton iterations and CPU per run."""
    from skfem import CellBasis, ElementTetP2, ElementTriP2, ElementVector, MeshTet, MeshTri

    from tissuebench.physics.solver import viscoelastic as ve
    from tissuebench.physics.solver.materials import c10_d1

    C10, D1 = c10_d1(E, nu)
    E0, E_inf, tau_E = ve.uniaxial_moduli(E, nu, g1, tau)
    t = np.concatenate([[0.0, 0.5, 1.0], 1.0 + 100.0 * np.arange(1, 36)])
    print("\nbody, stretched over 1 s, held to 3501 s in 100 s steps (37 steps)")
    print(f"  {'body':>22} {'strain':>7} {'vs point':>10} {'vs closed':>10} {'Newton':>7}"
          f" {'CPU s':>6}")
    for name, axisym in (("cube, P2 tets", False), ("cylinder, axisym P2", True)):
        if axisym:
            basis = CellBasis(MeshTri.init_tensor(*(np.linspace(0.0, 1.0, 3),) * 2),
                              ElementVector(ElementTriP2()), intorder=4)
        else:
            basis = CellBasis(MeshTet.init_tensor(*(np.linspace(0.0, 1.0, 3),) * 3),
                              ElementVector(ElementTetP2()), intorder=2)
        for eps in (1e-3, 0.2):
            stretch = 1.0 + eps * np.minimum(t, 1.0)
            cpu = time.process_time()
            P, stats = ve.uniaxial_body_path(basis, stretch, t, E, nu, g1, tau,
                                             axisymmetric=axisym)
            cpu = time.process_time() - cpu
            P_mp = ve.uniaxial_path(stretch, t, C10, D1, g1, tau)[0]
            ref = ve.ramp_response(t, 1.0, 1.0 - E_inf / E0, tau_E) * E0 * eps
            print(f"  {name:>22} {eps:7g} {np.abs(P - P_mp).max() / np.abs(P_mp).max():10.2e}"
                  f" {np.abs(P[1:] - ref[1:]).max() / (E0 * eps):10.2e}"
                  f" {stats.iterations:7d} {cpu:6.2f}")


def run(midpoint: bool = False) -> None:
    """Print the error tables (module docstring)."""
    from tissuebench.physics.solver import viscoelastic as ve
    from tissuebench.physics.solver.materials import c10_d1, cauchy

    if midpoint:
        exponential = ve.step_factors

        def midpoint_factors(g1: Any, tau_s: Any, dt_s: Any) -> Any:
            decay, _ = exponential(g1, tau_s, dt_s)
            return decay, np.asarray(g1, dtype=float) * np.sqrt(decay)

        ve.step_factors = midpoint_factors  # type: ignore[assignment]
    E, nu, g1, tau = 0.84e-3, 0.4, ve.ADIPOSE_G1, ve.ADIPOSE_TAU_S
    C10, D1 = c10_d1(E, nu)
    G0 = 2.0 * C10
    E0, E_inf, tau_E = ve.uniaxial_moduli(E, nu, g1, tau)
    print(f"recursion: {'midpoint' if midpoint else 'exponential'}; "
          f"uniaxial E_0 {E0 * 1e3:.4f} kPa, E_inf {E_inf * 1e3:.4f} kPa, "
          f"tau_E {tau_E:.3f} s, relaxed fraction {1 - E_inf / E0:.4f} (g1 {g1})")
    cpu0 = time.process_time()

    def uniaxial(eps: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
        t = dt * np.arange(int(round(3200.0 / dt)) + 1)
        return t, ve.uniaxial_path(np.full(t.size, 1.0 + eps), t, C10, D1, g1, tau)[0]

    dts = [800.0, 400.0, 200.0, 100.0, 50.0]
    rows: list[tuple[Any, float]] = []
    for dt in dts:
        t, P = uniaxial(1e-8, dt)
        ref = ve.ramp_response(t, 0.0, 1.0 - E_inf / E0, tau_E) * E0 * 1e-8
        rows.append((f"dt {dt:g} s", float(np.abs(P - ref).max() / (E0 * 1e-8))))
    _table("uniaxial step 1e-8, sides free, vs closed form (t <= 3200 s)", "step", rows)
    tf, Pf = uniaxial(0.2, 3.125)
    rows = []
    for dt in dts:
        t, P = uniaxial(0.2, dt)
        rows.append((f"dt {dt:g} s", float(np.abs(P - Pf[np.searchsorted(tf, t)]).max() / P[0])))
    _table("uniaxial step 20 %, sides free, vs dt 3.125 s", "step", rows)

    t_ramp, gamma = 10.0, 0.5

    def shear(g: np.ndarray) -> np.ndarray:
        F = np.tile(np.eye(3), (g.size, 1, 1))
        F[:, 0, 1] = g
        return F

    rows = []
    for steps in (1, 2, 4, 8, 16, 32):
        t = np.concatenate([np.linspace(0.0, t_ramp, steps + 1),
                            t_ramp + np.linspace(0.0, 3500.0, 36)[1:]])
        F = shear(gamma * np.minimum(t, t_ramp) / t_ramp)
        sig = cauchy(F, ve.strain_path(F, t, C10, D1, g1, tau)[0])
        hold = t >= t_ramp
        ref = cauchy(F[-1], ve.held_after_path(
            lambda s: shear(np.array([gamma * min(s, t_ramp) / t_ramp]))[0], t_ramp, t[hold],
            C10, D1, g1, tau))
        rows.append((f"{steps} ramp steps", float(np.abs(sig[hold] - ref).max() / (G0 * gamma))))
    _table("shear ramp 10 s to 0.5, held (dt 100 s), vs hereditary integral", "ramp", rows)

    for wt in (0.1, float(np.sqrt(1.0 - g1)), 10.0):
        w, rows = wt / tau, []
        for n in (25, 50, 100, 200, 400):
            t = np.linspace(0.0, 4.0 * np.pi / w, 2 * n + 1)
            F = shear(1e-4 * np.sin(w * t))
            s = cauchy(F, ve.strain_path(F, t, C10, D1, g1, tau)[0])[:, 0, 1] / (G0 * 1e-4)
            basis = np.stack([np.sin(w * t), np.cos(w * t), np.exp(-t / tau)], axis=1)
            (storage, loss, _), *_ = np.linalg.lstsq(basis, s, rcond=None)
            ref = float(ve.loss_tangent(w, g1, tau))
            rows.append((f"{n} per period", abs(loss / storage - ref) / ref))
        _table(f"loss tangent, w tau = {wt:.3f} (closed form {ref:.6f})", "steps", rows)
    print(f"\nCPU {time.process_time() - cpu0:.2f} s")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--midpoint", action="store_true",
                    help="use the midpoint recursion instead of the law's exponential one")
    ap.add_argument("--fe", action="store_true",
                    help="add the body check (a P2 cube and an axisymmetric cylinder)")
    args = ap.parse_args(argv)
    run(midpoint=args.midpoint)
    if args.fe:
        from tissuebench.physics.solver import viscoelastic as ve

        _fe(0.84e-3, 0.4, ve.ADIPOSE_G1, ve.ADIPOSE_TAU_S)


if __name__ == "__main__":
    main()
