"""The time stepper of a porohyperelastic problem (:mod:`physics.poro.conditions`).

The constraints reduce the unknowns ``x = T y + x_D(t)``: a free DOF is a column of
``T``, a plate's DOFs share one, a prescribed DOF has none. :func:`run` steps the problem
by backward Euler (:mod:`physics.poro.formulation`), with a monolithic Newton on
``(u, p)`` and the consistent, unsymmetric tangent, factorised by the project's solvers
(:mod:`physics.poro.linear`: PARDISO's unsymmetric type where MKL loaded, else SuperLU,
``linsolve.unsymmetric_lu``). Each step starts from a predictor that applies the
prescribed increments through the last tangent, so a boundary jump is spread over the
body before the first residual. Steps are prescribed or adaptive (grown after easy steps,
halved after a failure, always landing on the schedule's instants); a step cut below
``dt_min_s`` raises ``SolverDivergence`` with the last converged time. Every converged
step is a row of the returned records and, with a checkpoint, the state a killed run
resumes from.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import scipy.sparse as sp
from numpy.typing import NDArray

from tissuebench.designspace.errors import check_choice, check_range
from tissuebench.physics.poro.conditions import (
    Extra, Fixed, History, Load, Plate, PorePressure, PoroProblem, Schedule, value_at,
)
from tissuebench.physics.poro.formulation import Assembly, PoroKernel, StepData
from tissuebench.physics.poro.linear import UnsymmetricSolver
from tissuebench.physics.solver.checkpoint import Checkpoint, problem_key
from tissuebench.physics.solver.errors import SolverDivergence
from tissuebench.physics.solver.linsolve import SingularTangent, unsymmetric_lu
from tissuebench.physics.solver.newton import NewtonFailure, NewtonStats

Array = NDArray[np.float64]

__all__ = ["Extra", "Fixed", "History", "LINEAR_SOLVERS", "Load", "Plate", "PorePressure",
           "PoroProblem", "PoroRun", "PoroSettings", "PoroState", "Probe", "Schedule", "run"]

LINEAR_SOLVERS: tuple[str, ...] = ("auto", "superlu")
""":class:`PoroSettings` ``linear_solver`` choices."""


@dataclass(frozen=True)
class PoroSettings:
    """Newton settings of a step.

    Attributes:
        max_iterations: iterations of a step before it is cut.
        rtol: residual norm of each field relative to its scale (force rows: the
            internal and external force norms; pressure rows: the volume change and
            flux norms of the step).
        atol_N: absolute floor of the force residual, N (plane strain N/mm).
        atol_volume: absolute floor of the pressure rows as a fraction of the body's
            volume (-).
        max_backtracks: halvings of the Newton step in the line search.
        linear_solver: ``"auto"``: PARDISO's unsymmetric factorisation where MKL loaded,
            else SuperLU (:mod:`physics.poro.linear`); ``"superlu"``: SuperLU always.
    """

    max_iterations: int = 20
    rtol: float = 1e-8
    atol_N: float = 1e-12
    atol_volume: float = 1e-14
    max_backtracks: int = 8
    linear_solver: str = "auto"

    def __post_init__(self) -> None:
        check_range("max_iterations", self.max_iterations, 1, 1000)
        check_range("rtol", self.rtol, 0.0, 1e-2, low_open=True)
        check_range("atol_N", self.atol_N, 0.0, 1.0)
        check_range("atol_volume", self.atol_volume, 0.0, 1e-3)
        check_range("max_backtracks", self.max_backtracks, 0, 60)
        check_choice("linear_solver", self.linear_solver, LINEAR_SOLVERS)


@dataclass(frozen=True, eq=False)
class PoroState:
    """A converged state: time (s), unknowns ``x`` (mm, MPa), the laws' history."""

    t_s: float
    x: Array
    history: Mapping[str, Array]
    kernel: PoroKernel = field(repr=False)

    @property
    def u_mm(self) -> Array:
        """Displacement DOFs, mm."""
        return self.kernel.split(self.x)[0]

    @property
    def p_MPa(self) -> Array:
        """Pore pressure at every vertex (0 off the porous regions), MPa."""
        return self.kernel.split(self.x)[1]

    def fields(self) -> dict[str, Array]:
        """Per-point fields (:meth:`formulation.PoroKernel.fields`)."""
        return self.kernel.fields(self.x, self.history)


@dataclass
class PoroRun:
    """What :func:`run` returns: the per-step records, the last state, Newton counters."""

    records: pd.DataFrame
    state: PoroState
    stats: NewtonStats
    resumed_from_s: float | None = None
    """The time the run resumed from a checkpoint at (None: it started at 0)."""


Probe = Callable[[PoroState], float]
"""A scalar of a converged state, reported in the records under its (unit-suffixed) name."""


class _Reduction:
    """``x = T y + x_D(t)``: the constraints of a problem (module docstring)."""

    def __init__(self, problem: PoroProblem) -> None:
        k = problem.kernel
        self.problem = problem
        n = k.ndofs
        col = np.full(n, -1, dtype=np.int64)
        self.prescribed = [np.asarray(c.dofs, dtype=np.int64) for c in problem.fixed]
        self.pressured = [np.asarray(c.dofs, dtype=np.int64) for c in problem.pore_pressure]
        fixed = np.zeros(n, dtype=bool)
        for d in (*self.prescribed, *self.pressured):
            fixed[d] = True
        plate_dofs = [np.asarray(c.dofs, dtype=np.int64) for c in problem.plates]
        tied = np.zeros(n, dtype=bool)
        for d in plate_dofs:
            tied[d] = True
        free = np.flatnonzero(~fixed & ~tied)
        free_u, free_p = free[free < k.ndofs_u], free[free >= k.ndofs_u]
        # Columns: free displacement DOFs, one per plate, free pressure DOFs.
        col[free_u] = np.arange(free_u.size)
        for i, d in enumerate(plate_dofs):
            col[d] = free_u.size + i
        col[free_p] = free_u.size + len(plate_dofs) + np.arange(free_p.size)
        self.ny = free_u.size + len(plate_dofs) + free_p.size
        self.nu_cols = free_u.size + len(plate_dofs)
        rows = np.flatnonzero(col >= 0)
        self.T = sp.csr_matrix((np.ones(rows.size), (rows, col[rows])), shape=(n, self.ny))
        self.Tt = self.T.T.tocsr()
        self.plate_cols = free_u.size + np.arange(len(plate_dofs))
        self.plate_dofs = plate_dofs
        self.volume_mm3 = float(k.weight_mm3.sum())

    def external(self, t: float) -> Array:
        """External nodal forces (N) at ``t``, ``(ndofs,)``."""
        k = self.problem.kernel
        f = np.zeros(k.ndofs)
        for load in self.problem.loads:
            f[:k.ndofs_u] += value_at(load.factor, t) * np.asarray(load.vector, dtype=float)
        return f

    def plate_forces(self, t: float) -> Array:
        return np.array([value_at(c.force_N, t) for c in self.problem.plates])

    def impose(self, x: Array, t: float) -> Array:
        """``x`` with the prescribed values of ``t``."""
        x = x.copy()
        for c, d in zip(self.problem.fixed, self.prescribed):
            x[d] = value_at(c.value_mm, t)
        for pc, d in zip(self.problem.pore_pressure, self.pressured):
            x[d] = value_at(pc.value_MPa, t)
        return x

    def reduce(self, R: Array, f: Array, t: float) -> Array:
        r = self.Tt @ (R - f)
        r[self.plate_cols] -= self.plate_forces(t)
        return np.asarray(r)


class _Stepper:
    """One run's Newton solves (:func:`run`)."""

    def __init__(self, problem: PoroProblem, settings: PoroSettings) -> None:
        self.problem, self.kernel, self.settings = problem, problem.kernel, settings
        self.red = _Reduction(problem)
        self.stats = NewtonStats()
        self.linear = UnsymmetricSolver()

    def assemble(self, x: Array, t: float, step: StepData, tangent: bool = True
                 ) -> tuple[Assembly, Array, sp.csr_matrix | None]:
        a = self.kernel.assemble(x, step, tangent)
        R, K = a.residual, a.tangent
        extra = self.problem.extra
        if extra is not None:
            nu = self.kernel.ndofs_u
            fe, Ke = extra(t, x[:nu])
            R = R.copy()
            R[:nu] += fe
            if K is not None and Ke is not None:
                Ke = sp.csr_matrix(Ke)
                if Ke.shape != (nu, nu):
                    raise ValueError(f"the extra term's tangent must be ({nu}, {nu}), "
                                     f"not {Ke.shape}")
                # Its rows and columns are the first ndofs_u of the unknowns.
                indptr = np.concatenate([Ke.indptr, np.full(K.shape[0] - nu, Ke.indptr[-1])])
                K = K + sp.csr_matrix((Ke.data, Ke.indices, indptr), shape=K.shape)
        return a, R, K

    def _merit(self, x: Array, t: float, step: StepData, f: Array, tangent: bool = False
               ) -> tuple[float, Assembly, Array, sp.csr_matrix | None, Array]:
        """(merit, assembly, residual with the extra term, tangent or None, reduced
        residual) at ``x``; the merit is the larger of the two fields' residuals over
        their tolerances (converged where <= 1), inf where ``x`` is not admissible."""
        a, R, K = self.assemble(x, t, step, tangent)
        r = self.red.reduce(R, f, t)
        if not a.admissible:
            return math.inf, a, R, K, r
        s = self.settings
        nu = self.kernel.ndofs_u
        # The extra term's forces (contact, a moving load) count as external forces:
        # without them a problem loaded only through it has a scale of its own residual.
        scale_u = float(np.linalg.norm(a.residual[:nu]) + np.linalg.norm(R[:nu] - a.residual[:nu])
                        + np.linalg.norm(f[:nu]))
        tol_u = s.atol_N + s.rtol * scale_u
        tol_p = s.atol_volume * self.red.volume_mm3 + s.rtol * a.fluid_scale_mm3
        ru = float(np.linalg.norm(r[:self.red.nu_cols]))
        rp = float(np.linalg.norm(r[self.red.nu_cols:]))
        return max(ru / tol_u, rp / tol_p), a, R, K, r

    def solve_step(self, x_n: Array, t: float, step: StepData
                   ) -> tuple[Array, Assembly, Array, int]:
        """The converged unknowns at ``t``, their assembly (history, ``J``), their
        residual (N) and the Newton iterations.

        Raises:
            NewtonFailure: no convergence (the caller cuts the step).
        """
        red, s = self.red, self.settings
        f = red.external(t)
        # Predictor: the prescribed increments through the tangent at the last state.
        a, R, K = self.assemble(x_n, t, step)
        assert K is not None
        dxD = red.impose(x_n, t) - x_n
        dy = self._direction(K, red.reduce(R + K @ dxD, f, t))
        found = None
        for alpha in 0.5 ** np.arange(s.max_backtracks + 1):
            x = x_n + dxD + red.T @ (alpha * dy)
            found = self._merit(x, t, step, f)
            if math.isfinite(found[0]):
                break
        assert found is not None
        merit, a, R, _, r = found
        if not math.isfinite(merit):
            raise NewtonFailure("the predictor inverts an element at every step length")
        iterations = 1
        self.stats.iterations += 1
        while True:
            self.stats.history.append(merit)
            if merit <= 1.0:
                return x, a, R, iterations
            if iterations >= s.max_iterations:
                raise NewtonFailure(f"no convergence in {iterations} iterations "
                                    f"(residual {merit:.3e} x tolerance)")
            _, _, K = self.assemble(x, t, step)
            assert K is not None
            dy = self._direction(K, r)
            accepted = None
            for alpha in 0.5 ** np.arange(s.max_backtracks + 1):
                trial = x + red.T @ (alpha * dy)
                found = self._merit(trial, t, step, f)
                # A full step is taken near convergence even where round-off keeps the
                # merit from falling; otherwise the merit must fall.
                if found[0] < merit or (alpha == 1.0 and merit < 1e3
                                        and math.isfinite(found[0])):
                    accepted = trial
                    break
            if accepted is None:
                raise NewtonFailure(f"line search found no admissible decrease (residual "
                                    f"{merit:.3e} x tolerance)")
            x = accepted
            merit, a, R, _, r = found
            iterations += 1
            self.stats.iterations += 1

    def _direction(self, K: sp.csr_matrix, r: Array) -> Array:
        t0 = time.perf_counter()
        Kr = (self.red.Tt @ K @ self.red.T).tocsr()
        try:
            solve = (unsymmetric_lu(Kr) if self.settings.linear_solver == "superlu"
                     else self.linear.factorise(Kr))
            dy = -solve(r)
        except SingularTangent as exc:
            raise NewtonFailure(f"singular tangent ({exc})") from exc
        self.stats.factorisations += 1
        self.stats.solve_s += time.perf_counter() - t0
        if not np.all(np.isfinite(dy)):
            raise NewtonFailure("singular tangent (non-finite Newton step)")
        return np.asarray(dy)


def run(problem: PoroProblem, schedule: Schedule, *, settings: PoroSettings | None = None,
        probes: Mapping[str, Probe] | None = None,
        on_step: Callable[[PoroState, dict[str, Any]], None] | None = None,
        checkpoint: Checkpoint | None = None, identity: Sequence[Any] = (),
        initial: PoroState | None = None) -> PoroRun:
    """Step ``problem`` through ``schedule`` (module docstring).

    Args:
        problem: the body and its conditions.
        schedule: the instants and the stepping.
        settings: Newton tolerances (default :class:`PoroSettings`).
        probes: name -> scalar of a converged state, one column each (name with its
            unit suffix, e.g. ``settlement_mm``).
        on_step: called after every converged step with the state and its record (a
            progress line, fields at chosen instants); not called again for the steps a
            resumed run restores.
        checkpoint: where the state is written after every converged step; a run of the
            same problem resumes from it and removes it when it ends.
        identity: JSON-able values of everything the conditions' histories depend on
            (the checkpoint's key has the mesh, the regions, the DOF sets, the load
            vectors and the schedule, but cannot see inside a callable).
        initial: the state to start from at its ``t_s`` (default: undeformed, p = 0, t = 0).

    Returns:
        :class:`PoroRun`: records with columns ``step``, ``t_s``, ``dt_s``,
        ``newton_iterations``, ``cuts``, ``cpu_s`` (the step's process time), the plates'
        ``<name>_mm``, the named fixed sets' ``<name>_reaction_N`` and the probes.

    Raises:
        SolverDivergence: a step cut below ``schedule.dt_min_s``; its
            ``last_converged_load`` is the last converged time (``load_unit`` "s") and
            ``converged_curve`` the records so far.
    """
    settings = settings or PoroSettings()
    probes = dict(probes or {})
    kernel = problem.kernel
    stepper = _Stepper(problem, settings)
    red = stepper.red
    t0_state = initial or PoroState(0.0, np.zeros(kernel.ndofs), kernel.initial_history(), kernel)
    key = problem_key([kernel.describe(), problem.describe(), schedule.describe(),
                       settings.__dict__, sorted(probes), list(identity), t0_state.t_s],
                      [kernel.mesh.p, kernel.mesh.t, *(kernel.subdomains[n] for n in
                                                       sorted(kernel.subdomains)),
                       *problem.arrays(), t0_state.x])
    rows: list[dict[str, Any]] = []
    state = t0_state
    # Adaptive: the next step's length. Prescribed: within an interval that was cut, the
    # next sub-step's (the length that converged, doubled after a sub-step without a
    # cut), not the whole remainder, which would fail again; None at an interval's start.
    dt_next = schedule.dt_initial_s if schedule.adaptive else None
    resumed = None
    saved = checkpoint.load(key) if checkpoint is not None else None
    if saved is not None:
        meta, arrays = saved
        rows = list(meta["rows"])
        dt_next = meta["dt_next_s"]
        state = PoroState(float(meta["t_s"]), arrays["x"],
                          {n: arrays[f"history:{n}"] for n in kernel.regions}, kernel)
        resumed = state.t_s
        for name in ("iterations", "factorisations"):
            setattr(stepper.stats, name, int(meta["stats"][name]))

    def record(st: PoroState, dt: float, its: int, cuts: int, cpu: float, R: Array) -> None:
        row: dict[str, Any] = {"step": len(rows), "t_s": st.t_s, "dt_s": dt,
                               "newton_iterations": its, "cuts": cuts, "cpu_s": cpu}
        for plate, d in zip(problem.plates, red.plate_dofs):
            row[f"{plate.name}_mm"] = float(st.x[d[0]])
        f = red.external(st.t_s)
        for c, d in zip(problem.fixed, red.prescribed):
            if c.name:
                row[f"{c.name}_reaction_N"] = float(np.sum((R - f)[d]))
        for name, probe in probes.items():
            row[name] = float(probe(st))
        rows.append(row)
        if checkpoint is not None:
            checkpoint.save(key, {"rows": rows, "t_s": st.t_s, "dt_next_s": dt_next,
                                  "stats": {"iterations": stepper.stats.iterations,
                                            "factorisations": stepper.stats.factorisations}},
                            {"x": st.x, **{f"history:{n}": h for n, h in st.history.items()}})
        if on_step is not None:
            on_step(st, row)

    def failed(reason: str, t_last: float) -> SolverDivergence:
        exc = SolverDivergence(reason, t_last, 0.0, "s")
        exc.converged_curve = pd.DataFrame(rows)
        return exc

    # J of the state steps start from (the mass balance's J_n).
    J_n = kernel.volume_ratio(state.x)
    if not rows:
        c0 = time.process_time()
        its = 0
        step = StepData(0.0, J_n, state.history)
        if schedule.undrained_start:
            try:
                x, a, R, its = stepper.solve_step(state.x, state.t_s, step)
            except NewtonFailure as exc:
                raise failed(f"undrained start: {exc}", state.t_s) from exc
            state, J_n = PoroState(state.t_s, x, a.history, kernel), a.J
        else:
            R = stepper.assemble(state.x, state.t_s, step, False)[1]
        record(state, 0.0, its, 0, time.process_time() - c0, R)

    targets = [t for t in schedule.times_s if t > state.t_s * (1 + 1e-12) + 1e-15]
    for target in targets:
        while state.t_s < target * (1 - 1e-12):
            remaining = target - state.t_s
            dt = min(remaining, dt_next or remaining) if not schedule.adaptive else min(
                remaining, schedule.dt_max_s, dt_next or remaining)
            if dt < remaining and remaining - dt < 1e-9 * remaining:
                dt = remaining
            cuts = 0
            c0 = time.process_time()
            while True:
                t_new = target if dt >= remaining else state.t_s + dt
                step = StepData(dt, J_n, state.history)
                try:
                    x, a, R, its = stepper.solve_step(state.x, t_new, step)
                    break
                except NewtonFailure as exc:
                    cuts += 1
                    dt *= 0.5
                    if dt < schedule.dt_min_s:
                        raise failed(f"step cut below {schedule.dt_min_s:g} s at "
                                     f"t = {state.t_s:.6g} s: {exc}", state.t_s) from exc
            if schedule.adaptive:
                grow = its <= schedule.easy_iterations and cuts == 0
                dt_next = dt * schedule.growth if grow else dt
            elif dt >= remaining:
                dt_next = None
            elif cuts:
                dt_next = dt
            elif dt_next is not None:
                dt_next = 2.0 * dt
            state, J_n = PoroState(t_new, x, a.history, kernel), a.J
            record(state, dt, its, cuts, time.process_time() - c0, R)
    if checkpoint is not None:
        checkpoint.clear()
    return PoroRun(pd.DataFrame(rows), state, stepper.stats, resumed)
