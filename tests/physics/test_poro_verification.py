"""``physics.poro``: the porohyperelastic formulation against its references (Terzaghi,
confined-compression creep, a solid base layer, Mandel, the drained and undrained limits
of the project's single-phase kernel, a finite-strain column), and its time stepper
(adaptive steps, history, checkpoint and resume, divergence). Every tolerance is the
measured error of the default-suite settings with a margin; the convergence studies
behind them: docs/validation.md, Porohyperelastic core."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tissuebench.physics.poro import closed_forms as cf
from tissuebench.physics.poro import verification as v
from tissuebench.physics.poro.laws import HolmesMow, NeoHookean, permeability, porosity
from tissuebench.physics.poro.stepping import PoroProblem, PoroSettings, Schedule, run
from tissuebench.physics.solver.checkpoint import Checkpoint
from tissuebench.physics.solver.errors import SolverDivergence
from tissuebench.physics.solver.materials import c10_d1, neo_hookean

pytestmark = pytest.mark.fe


def _with_instants(schedule: Schedule, instants: list[float]) -> Schedule:
    times = tuple(sorted(set(schedule.times_s) | set(instants)))
    return Schedule(times, undrained_start=schedule.undrained_start)


def _pressures_at(instants: list[float], store: dict[float, np.ndarray]):  # type: ignore[no-untyped-def]
    def on_step(state, row) -> None:  # type: ignore[no-untyped-def]
        for t in instants:
            if abs(state.t_s - t) <= 1e-9 * t:
                store[t] = state.p_MPa
    return on_step


def test_terzaghi_consolidation_within_one_percent() -> None:
    """Plane strain, muscle constants, drained loaded top: settlement history and pore
    pressure on the axis at T = 0.01, 0.1, 0.5, 1 against the series (measured 0.16 %
    and 0.61 % of the final settlement and the load)."""
    case = v.column()
    T = case.time_scale_s
    instants = [0.01 * T, 0.1 * T, 0.5 * T, 1.0 * T]
    sched = _with_instants(Schedule.geometric(T, 1e-4 * T, 100, max_step_s=0.01 * T,
                                              undrained_start=True), instants)
    p: dict[float, np.ndarray] = {}
    result = run(case.problem, sched, probes={"settlement_mm": case.settlement},
                 on_step=_pressures_at(instants, p))
    err = case.errors(result, p)
    assert set(p) == set(instants)
    assert err["settlement_error"] < 0.005
    assert err["pressure_error"] < 0.01
    # Undrained start: at t = 0 the load is all in the pore pressure.
    assert result.records["t_s"].iloc[0] == 0.0
    p0 = p[instants[0]][case.axis_vertices]
    assert p0.max() == pytest.approx(case.load_MPa, rel=0.01)


def test_confined_creep_of_the_skin_in_3d_within_one_percent() -> None:
    """P2-P1 tetrahedra, the skin's constants (K 1e-6 m/s, e 0.86), a 2 mm sample under a
    load ramped over 0.05 H^2/c: settlement history against the superposed series
    (measured 0.60 %)."""
    kw = dict(kinematics="3d", cells=12, lateral_cells=1, height_mm=2.0, width_mm=0.5,
              E_MPa=0.93, nu=0.4, conductivity_m_per_s=1e-6, void_ratio=0.86,
              load_MPa=1e-4)
    T = v.column(**kw).time_scale_s
    case = v.column(ramp_s=0.05 * T, **kw)
    ramp = Schedule.uniform(0.05 * T, 10).times_s
    after = Schedule.geometric(T, 0.05 * T, 40, max_step_s=0.02 * T).times_s
    result = run(case.problem, Schedule(tuple(sorted(set(ramp) | set(after)))),
                 probes={"settlement_mm": case.settlement})
    assert case.errors(result)["settlement_error"] < 0.01
    s = result.records["settlement_mm"].to_numpy()
    assert s[-1] > 0.9 * case.load_MPa * case.height_mm / case.modulus_MPa


def test_solid_base_layer_is_impermeable_and_compresses_at_once() -> None:
    """A porous column on a solid (not porous) base 4 mm thick: no pressure unknowns
    below the interface, the base compresses at t = 0, the porous part consolidates as
    a column drained at its top only (measured 0.091 % and 0.61 %)."""
    case = v.column(solid_mm=4.0, solid_E_MPa=0.05)
    kern = case.problem.kernel
    assert kern.ndofs_p == np.unique(kern.mesh.t[:, kern.subdomains["porous"]]).size
    assert kern.mesh.p[1, kern.pressure_vertices].min() == pytest.approx(4.0)
    T = case.time_scale_s
    instants = [0.01 * T, 0.1 * T, 0.5 * T, 1.0 * T]
    p: dict[float, np.ndarray] = {}
    sched = _with_instants(Schedule.geometric(T, 1e-4 * T, 100, max_step_s=0.01 * T,
                                              undrained_start=True), instants)
    result = run(case.problem, sched, probes={"settlement_mm": case.settlement},
                 on_step=_pressures_at(instants, p))
    err = case.errors(result, p)
    assert err["settlement_error"] < 0.005
    assert err["pressure_error"] < 0.01
    instant = case.load_MPa * case.solid_mm / case.solid_modulus_MPa
    assert result.records["settlement_mm"].iloc[0] == pytest.approx(instant, rel=0.02)


def test_mandel_cryer_effect_and_series() -> None:
    """Mandel's slab (plane strain, plate as tied DOFs): the centre pressure rises above
    its undrained value before it decays, as the series says; pressure on y = 0 within
    1 % of p0 at T = 0.01-1, plate settlement within 0.5 % (measured 0.77 % and 0.06 %)."""
    case = v.mandel()
    T = case.time_scale_s
    instants = [0.01 * T, 0.05 * T, 0.1 * T, 0.5 * T, 1.0 * T]
    sched = _with_instants(Schedule.geometric(1.5 * T, 1e-4 * T, 80, max_step_s=0.01 * T,
                                              undrained_start=True), instants)
    p: dict[float, np.ndarray] = {}
    result = run(case.problem, sched, on_step=_pressures_at(instants, p))
    p0 = case.undrained_pressure_MPa
    r = result.records
    plate = case.reference_plate(r["t_s"].to_numpy())
    final = case.reference_plate(np.array([1e3 * T]))[0]
    assert np.abs(r["plate_mm"].to_numpy() - plate).max() < 0.005 * abs(final)
    centre = []
    for t in instants:
        fe, ref = p[t][case.axis_vertices], case.reference_pressure(t)
        assert np.abs(fe - ref).max() < 0.01 * p0, t
        centre.append(fe[0] / p0)
    assert centre[1] > 1.03  # the Mandel-Cryer rise (series: 1.0403 at T = 0.05)
    assert centre[1] > centre[0] and centre[-1] < 0.2


def test_drained_limit_is_the_single_phase_solution_with_fibres() -> None:
    """A bonded skin block compressed 15 % (barrelling engages the fibres), drained
    through its sides: long after the ramp the pore pressure is gone and the state is the
    project's single-phase hyperelastic solution on the same mesh (to Newton's
    tolerance)."""
    case = v.block()
    T = case.time_scale_s
    times = np.concatenate([np.linspace(0.2, 1.0, 5), np.geomspace(1.5, 40.0, 12)]) * T
    result = run(case.problem, Schedule(tuple(times)))
    kern = case.problem.kernel
    u_ref, R = v.single_phase(case.problem, case.law, times[-1])
    top = np.asarray(case.problem.fixed[-1].dofs)
    u = result.state.u_mm
    assert np.abs(u - u_ref).max() <= 1e-8 * np.abs(u_ref).max()
    assert result.records["top_reaction_N"].iloc[-1] == pytest.approx(R[top].sum(), rel=1e-8)
    assert np.abs(result.state.x[kern.ndofs_u:]).max() < 1e-12
    # Without fibres the reaction is lower: the comparison did include them.
    _, R_plain = v.single_phase(case.problem, NeoHookean(case.law.E_MPa, case.law.nu),
                                times[-1])
    assert abs(R_plain[top].sum()) < 0.9 * abs(R[top].sum())


def test_undrained_limit_is_the_incompressible_single_phase_limit() -> None:
    """The instantaneous response (a step of dt = 0) of a sealed block in uniaxial
    compression (15 %) is the incompressible neo-Hookean one: the closed form
    ``2 C10 (lam - lam^-2)`` exactly, and the limit as nu -> 1/2 (same shear modulus)
    of the project's single-phase kernel, whose difference falls as 1 - 2 nu."""
    law = NeoHookean(0.93, 0.4)
    case = v.block(law=law, supports="rollers", drained=False, ramp_s=0.0)
    result = run(case.problem, Schedule((1e-9 * case.time_scale_s,), undrained_start=True))
    f_u = result.records["top_reaction_N"].iloc[0]
    lam = 1.0 - 0.15
    C10, _ = c10_d1(law.E_MPa, law.nu)
    assert f_u == pytest.approx(2 * C10 * (lam - lam**-2), rel=1e-10)
    J = case.problem.kernel.volume_ratio(result.state.x)
    assert np.abs(J - 1.0).max() < 1e-12
    top = np.asarray(case.problem.fixed[-1].dofs)
    f = {nu: v.single_phase(case.problem, law, 0.0, nu=nu, increments=10)[1][top].sum()
         for nu in (0.49, 0.495)}
    d = {nu: f[nu] / f_u - 1.0 for nu in f}
    assert d[0.49] == pytest.approx(2.0 * d[0.495], rel=0.01)  # linear in 1 - 2 nu
    assert 2.0 * f[0.495] - f[0.49] == pytest.approx(f_u, rel=1e-4)  # extrapolated


def test_fast_load_approaches_the_undrained_step() -> None:
    """t -> 0+: the bonded block compressed within 1e-6 of its drainage time by backward
    Euler reads the reaction of the dt = 0 step (measured 1.7e-6 apart)."""
    law = NeoHookean(0.93, 0.4)
    step = v.block(law=law, drained=False, ramp_s=0.0)
    T = step.time_scale_s
    undrained = run(step.problem, Schedule((1e-9 * T,), undrained_start=True))
    fast = v.block(law=law, drained=False, ramp_s=1e-6 * T)
    ramped = run(fast.problem, Schedule(tuple(np.linspace(0.2, 1.0, 5) * 1e-6 * T)))
    assert ramped.records["top_reaction_N"].iloc[-1] == pytest.approx(
        undrained.records["top_reaction_N"].iloc[0], rel=1e-5)


def _column_stress(E: float, nu: float):  # type: ignore[no-untyped-def]
    C10, D1 = c10_d1(E, nu)

    def stress(lam: np.ndarray):  # type: ignore[no-untyped-def]
        F = np.zeros((lam.size, 3, 3))
        F[:, 0, 0] = F[:, 1, 1] = 1.0
        F[:, 2, 2] = lam
        _, P, A = neo_hookean(F, C10, D1)
        return P[:, 2, 2], A[:, 2, 2, 2, 2]
    return stress


@pytest.mark.parametrize("holmes_mow", [None, HolmesMow(2.0, 1.0)], ids=["constant", "holmes-mow"])
def test_finite_strain_column_against_the_one_dimensional_reference(holmes_mow) -> None:  # type: ignore[no-untyped-def]
    """Confined compression of the skin to 17-23 % strain (0.5 MPa): the settlement
    history against the method-of-lines solution of the same balance laws (measured
    0.57 % and 0.48 % of the final settlement, constant and Holmes-Mow permeability)."""
    E, nu, K, e = 0.93, 0.4, 1e-6, 0.86
    case = v.column(height_mm=2.0, width_mm=0.5, cells=20, grading=0.85, E_MPa=E, nu=nu,
                    conductivity_m_per_s=K, void_ratio=e, load_MPa=0.5, holmes_mow=holmes_mow)
    T = case.time_scale_s
    result = run(case.problem, Schedule.geometric(T, 1e-4 * T, 40, max_step_s=0.02 * T,
                                                  undrained_start=True),
                 probes={"settlement_mm": case.settlement})
    k0, phi = permeability(K), 1.0 - porosity(e)
    kfun = ((lambda lam: k0 * holmes_mow.factor(lam, phi)[0]) if holmes_mow
            else (lambda lam: np.full_like(lam, k0)))
    t = result.records["t_s"].to_numpy()
    s_ref, _, _ = cf.confined_column(t, 2.0, 0.5, _column_stress(E, nu), kfun)
    s = result.records["settlement_mm"].to_numpy()
    assert s_ref[-1] / 2.0 > 0.17  # finite strain
    assert np.abs(s - s_ref).max() < 0.01 * s_ref[-1]


# ----------------------------------------------------------------------- the stepper
def test_adaptive_steps_grow_and_land_on_the_instants() -> None:
    case = v.column(cells=6)
    T = case.time_scale_s
    sched = Schedule((0.3 * T, T), adaptive=True, dt_initial_s=1e-3 * T, growth=1.5,
                     undrained_start=True)
    result = run(case.problem, sched, probes={"settlement_mm": case.settlement})
    t = result.records["t_s"].to_numpy()
    assert 0.3 * T in t and t[-1] == T
    dt = result.records["dt_s"].to_numpy()[1:]
    assert dt[1] == pytest.approx(1.5 * dt[0]) and len(t) < 40


class _Clock(NeoHookean):
    """A test law whose history counts the converged time of each point (s)."""

    def __init__(self) -> None:
        super().__init__(0.1, 0.4)
        object.__setattr__(self, "history_size", 1)

    def __call__(self, F, x, history, dt_s):  # type: ignore[no-untyped-def]
        P, A, _ = super().__call__(F, x, history, dt_s)
        return P, A, history + dt_s


def test_law_history_advances_once_per_converged_step() -> None:
    case = v.column(cells=4)
    kern = case.problem.kernel
    kern.regions["porous"] = v.Region(_Clock(), 1e-7, 0.13)
    T = case.time_scale_s
    result = run(PoroProblem(kern, case.problem.fixed, (), case.problem.loads,
                             case.problem.pore_pressure), Schedule.uniform(T, 5))
    # Newton iterated more than once a step (the predictor and a check), but each
    # step's history starts from the last converged one.
    assert result.stats.factorisations >= 5
    np.testing.assert_allclose(result.state.history["porous"], T, rtol=1e-12)


def test_a_killed_run_resumes_from_its_checkpoint(tmp_path: Path) -> None:
    case = v.column(cells=6)
    T = case.time_scale_s
    sched = Schedule.geometric(T, 1e-3 * T, 12, undrained_start=True)
    probes = {"settlement_mm": case.settlement}
    whole = run(case.problem, sched, probes=probes)
    ck = Checkpoint(tmp_path / "poro.npz")

    class Killed(Exception):
        pass

    def kill_at_six(state, row) -> None:  # type: ignore[no-untyped-def]
        if row["step"] == 6:
            raise Killed

    with pytest.raises(Killed):
        run(case.problem, sched, probes=probes, checkpoint=ck, on_step=kill_at_six)
    assert ck.path.is_file()
    seen: list[int] = []
    resumed = run(case.problem, sched, probes=probes, checkpoint=ck,
                  on_step=lambda s, row: seen.append(row["step"]))
    assert resumed.resumed_from_s == whole.records["t_s"].iloc[6]
    assert seen == list(range(7, len(whole.records)))
    cols = ["t_s", "dt_s", "settlement_mm"]
    np.testing.assert_allclose(resumed.records[cols].to_numpy(), whole.records[cols].to_numpy(),
                               rtol=1e-12, atol=0.0)
    assert not ck.path.exists()  # the finished run removed it
    # Another problem (another load) does not resume from a checkpoint of this one.
    with pytest.raises(Killed):
        run(case.problem, sched, probes=probes, checkpoint=ck, on_step=kill_at_six)
    other = v.column(cells=6, load_MPa=2e-5)
    fresh = run(other.problem, sched, probes=probes, checkpoint=ck, identity=["load 2e-5"])
    assert fresh.resumed_from_s is None


def test_divergence_names_the_last_converged_time() -> None:
    """Lowering the block's top by 120 % of its height must fail: the typed error carries
    the last converged time and the records up to it."""
    case = v.block(compression=1.2, cells=1)
    T = case.time_scale_s
    with pytest.raises(SolverDivergence) as exc:
        run(case.problem, Schedule.uniform(T, 4, dt_min_s=T / 64),
            settings=PoroSettings(max_iterations=10))
    err = exc.value
    assert err.load_unit == "s"
    curve = err.converged_curve
    assert curve is not None and len(curve) >= 1
    assert err.last_converged_load == curve["t_s"].iloc[-1] < T


def test_fields_give_darcy_flux_and_the_fluid_velocity_relative_to_the_solid() -> None:
    """Terzaghi's column at T = 0.1: the Darcy flux ``q = -k grad p`` against the series'
    gradient in the upper third, where the graded cells are at most 0.5 mm (measured
    within 3.7 % of its largest value: P1 pressures have piecewise constant gradients,
    and backward Euler lags 2 % at the top), the fluid's velocity ``q / n`` with the
    current porosity."""
    case = v.column(cells=20)
    T = case.time_scale_s
    result = run(case.problem, Schedule.geometric(0.1 * T, 1e-4 * T, 60, undrained_start=True))
    fields = result.state.fields()
    kern = case.problem.kernel
    region = kern.regions["porous"]
    q = fields["darcy_flux_mm_per_s"][..., 1]
    depth = case.height_mm - fields["x_mm"][1]
    H, s0 = case.height_mm, case.load_MPa
    M = (2 * np.arange(400) + 1) * np.pi / 2
    dp_ddepth = s0 * (2.0 / H * np.cos(np.multiply.outer(depth / H, M))
                      * np.exp(-M**2 * 0.1)).sum(axis=-1)
    k = region.permeability_mm4_per_Ns
    # Fluid flows up (towards the drained top): q_y = -k dp/dy = k dp/d(depth) > 0.
    expected = k * dp_ddepth
    upper = depth.max(axis=1) < H / 3
    assert np.abs(q - expected)[upper].max() < 0.05 * np.abs(expected).max()
    n = 1.0 - (1.0 - region.porosity) / fields["J"]
    np.testing.assert_allclose(fields["porosity"], n, rtol=1e-14)
    np.testing.assert_allclose(fields["fluid_velocity_mm_per_s"],
                               fields["darcy_flux_mm_per_s"] / n[..., None], rtol=1e-14)
    total = fields["cauchy_MPa"] - fields["effective_cauchy_MPa"]
    np.testing.assert_allclose(total[..., 0, 0], -fields["pore_pressure_MPa"], atol=1e-18)


def test_bad_schedules_and_overlapping_conditions_are_refused() -> None:
    from tissuebench.designspace.errors import DesignError
    from tissuebench.physics.poro.stepping import Fixed

    with pytest.raises(DesignError) as exc:
        Schedule((1.0, 0.5))
    assert exc.value.field == "times_s"
    with pytest.raises(DesignError):
        Schedule((1.0,), growth=0.5)
    case = v.column(cells=2)
    d = np.asarray(case.problem.fixed[0].dofs)
    with pytest.raises(DesignError) as exc:
        PoroProblem(case.problem.kernel, fixed=[Fixed(d), Fixed(d[:1])])
    assert exc.value.field == "fixed[1].dofs"


def test_both_linear_solvers_step_to_the_same_states() -> None:
    """PARDISO's unsymmetric factorisation (where MKL loaded) and SuperLU solve the same
    Newton steps: the Mandel slab's records agree to round-off."""
    case = v.mandel(cells_x=6, cells_y=2)
    T = case.time_scale_s
    sched = Schedule.geometric(T, 1e-3 * T, 8, undrained_start=True)
    a = run(case.problem, sched)
    b = run(case.problem, sched, settings=PoroSettings(linear_solver="superlu"))
    np.testing.assert_allclose(a.records["plate_mm"], b.records["plate_mm"], rtol=1e-9)
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=1e-8, atol=1e-16)


def test_an_extra_term_loads_and_stiffens_the_displacement() -> None:
    """The extra term (contact, follower loads) on Terzaghi's column: its dead load as an
    extra force gives the states of the same Load, and a stiff spring holding the top
    down to 1 um with its tangent gives the prescribed-displacement states (to the
    spring's compliance) in as many Newton iterations."""
    import scipy.sparse as sp
    from tissuebench.physics.poro.stepping import Fixed

    case = v.column(cells=6)
    prob, kern = case.problem, case.problem.kernel
    T = case.time_scale_s
    sched = Schedule.geometric(T, 1e-3 * T, 6, undrained_start=True)
    f = np.asarray(prob.loads[0].vector) * case.load_MPa
    as_extra = PoroProblem(kern, prob.fixed, (), (), prob.pore_pressure,
                           extra=lambda t, u: (-f, None))
    a, b = run(prob, sched), run(as_extra, sched)
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=1e-10, atol=1e-18)
    top = case.top_dofs
    held = PoroProblem(kern, [*prob.fixed, Fixed(top, -1e-3)], (), (), prob.pore_pressure)
    stiff = 1e6
    spring = sp.csr_matrix((np.full(top.size, stiff), (top, top)),
                           shape=(kern.ndofs_u, kern.ndofs_u))

    def springs(t: float, u: np.ndarray):  # type: ignore[no-untyped-def]
        g = np.zeros(kern.ndofs_u)
        g[top] = stiff * (u[top] + 1e-3)
        return g, spring

    sprung = PoroProblem(kern, prob.fixed, (), (), prob.pore_pressure, extra=springs)
    c, d = run(held, sched), run(sprung, sched)
    np.testing.assert_allclose(d.state.x[top], -1e-3, rtol=1e-5)
    np.testing.assert_allclose(d.state.x[kern.ndofs_u:], c.state.x[kern.ndofs_u:], rtol=1e-4,
                               atol=1e-6 * np.abs(c.state.x[kern.ndofs_u:]).max())
    assert d.records["newton_iterations"].max() <= c.records["newton_iterations"].max() + 1


@pytest.mark.slow
def test_backward_euler_converges_at_first_order() -> None:
    """Terzaghi's column, uniform steps to T = 0.5: the change of the settlement and of
    the pore pressure at T = 0.5 as the step halves falls by 2 a halving (measured orders
    0.96-0.99: docs/validation.md, Porohyperelastic core)."""
    case = v.column(cells=40, grading=0.85)
    T = case.time_scale_s
    out = []
    for n in (40, 80, 160, 320):
        res = run(case.problem, Schedule.uniform(0.5 * T, n, undrained_start=True),
                  probes={"settlement_mm": case.settlement})
        out.append((res.records["settlement_mm"].iloc[-1], res.state.p_MPa))
    ds = [abs(a[0] - b[0]) for a, b in zip(out[:-1], out[1:])]
    dp = [np.abs(a[1] - b[1]).max() for a, b in zip(out[:-1], out[1:])]
    for e in (ds, dp):
        orders = np.log2(np.array(e[:-1]) / np.array(e[1:]))
        assert np.all((orders > 0.9) & (orders < 1.1)), orders


@pytest.mark.slow
def test_settlement_converges_at_second_order_in_the_mesh() -> None:
    """Uniform columns of 8 to 64 cells, the same steps: the settlement at T = 0.1 changes
    4 times less a refinement (measured order 2.00)."""
    s = []
    for cells in (8, 16, 32, 64):
        case = v.column(cells=cells, grading=1.0)
        T = case.time_scale_s
        sched = Schedule(Schedule.geometric(0.1 * T, 1e-4 * T, 200).times_s,
                         undrained_start=True)
        res = run(case.problem, sched, probes={"settlement_mm": case.settlement})
        s.append(res.records["settlement_mm"].iloc[-1])
    d = np.abs(np.diff(s))
    orders = np.log2(d[:-1] / d[1:])
    assert np.all(orders > 1.9), orders
