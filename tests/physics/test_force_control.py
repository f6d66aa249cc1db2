"""Force-controlled equilibrium (descent as an unknown): the bordered tangent against
finite differences, the end point against the descent-controlled equilibrium, warm
starts against cold solves, the warm starts' material predictor, and the contact penalty
stiffening that unstalls Uzawa."""

from __future__ import annotations

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.physics.solver.contact import RigidContact, stalled
from tissuebench.physics.indentation.force_control import augmented_evaluate, force_equilibrium
from tissuebench.physics.indentation import AxisymIndentationModel
from tissuebench.physics.indentation.material_warm_start import predict_material
from tissuebench.physics.solver.newton import NewtonStats
from tests.support.fe_models import coarse_settings, solved_stiffness_meter

FIBRES = presets.tissue("indent-3d")
COARSE = coarse_settings()


@pytest.fixture(scope="module")
def loaded() -> AxisymIndentationModel:
    return solved_stiffness_meter(FIBRES)


@pytest.mark.fe
def test_bordered_tangent_and_residual_match_finite_differences(
        loaded: AxisymIndentationModel) -> None:
    """Directional derivatives of the augmented potential and residual at the loaded
    state, in a random direction that moves the descent too (central differences). Both
    are checked at several steps and the smallest error counts: the state can end with a
    fibre or contact point within a step of its C1 kink, and a step across it errs by
    O(step), while the energy difference hits its round-off floor at small steps (at the
    equilibrium the gradient along v is only 4.3e-4 N mm). Measured relative errors on
    the coarse test mesh with the refined plate edge, seeds 7 / 8 / 9: gradient at steps
    1e-4 / 3e-5 / 1e-5: 1.1e-5 / 3.0e-5 / 6.5e-5, 1.0e-4 / 9.8e-6 / 5.8e-6, 1.5e-5 /
    1.4e-6 / 2.8e-5 (smallest at most 1.1e-5); residual at 1e-4 / 1e-5: 2.2e-5 / 3.4e-9,
    4.2e-6 / 3.8e-9, 1.0e-5 / 5.9e-9. The tolerances, 1e-4 and 1e-6, sit 9x and 170x
    above the worst smallest error; a wrong border term (k or k_dd) is off by order 1."""
    m = loaded
    m.contact.lam = m.converged_lam.copy()
    ev = augmented_evaluate(m, 3.93)
    z = np.concatenate([m.u, [m.descent_mm]])
    _, res, K = ev(z, True)
    v = np.random.default_rng(7).standard_normal(z.size) * 1e-3
    v[-1] = 1e-2
    grad_errors = []
    for step in (1e-4, 3e-5, 1e-5):
        e1, e2 = ev(z + step * v, False)[0], ev(z - step * v, False)[0]
        grad_errors.append(abs((e1 - e2) / (2 * step) - res @ v))
    assert min(grad_errors) <= 1e-4 * abs(res @ v)
    Kv = K @ v
    errors = []
    for step in (1e-4, 1e-5):
        r1, r2 = ev(z + step * v, False)[1], ev(z - step * v, False)[1]
        errors.append(np.linalg.norm((r1 - r2) / (2 * step) - Kv))
    assert min(errors) <= 1e-6 * np.linalg.norm(Kv)
    # The border really is the total force: its residual entry is F_total - F_t.
    assert res[-1] == pytest.approx(m.forces(m.contact.evaluate(
        m.u, m._gap_fn(m.descent_mm), False))[0] - 3.93, abs=1e-12)


@pytest.mark.fe
def test_force_controlled_end_point_is_the_descent_controlled_equilibrium(
        loaded: AxisymIndentationModel) -> None:
    """From the loaded state at 3.93 N, ask for 3.5 N by force control; the
    descent-controlled equilibrium at the descent it found must not move (Newton
    tolerance) and must carry 3.5 N."""
    m = loaded
    m.contact.lam = m.converged_lam.copy()
    stats = NewtonStats(linear=m._linear)
    u, d, state = force_equilibrium(m, m.u, m.descent_mm, stats, force_N=3.5)
    total, _, reading = m.forces(state)
    assert total == pytest.approx(3.5, rel=1e-6)
    assert 0 < d < m.descent_mm
    m.contact.lam = m.converged_lam.copy()
    u2, state2 = m.equilibrium(u, d, NewtonStats(linear=m._linear))
    total2, _, reading2 = m.forces(state2)
    assert total2 == pytest.approx(3.5, rel=1e-5)
    assert reading2 == pytest.approx(reading, rel=1e-5)


@pytest.mark.fe
def test_a_failed_refinement_after_the_forced_update_returns_the_polished_state_before_it(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The first stage stops at the loose tolerance (no polish before the forced
    multiplier update). If the Newton after the update fails, the state before it, within
    the gap tolerance, is polished at its own multipliers and returned: at the target
    force and every pressed point closed. Its pressures have not had the update, so it
    is the penalty solution: measured 8.8e-5 below the normal end point's reading on this
    coarse mesh. 1e-3 holds that and fails a state at another force or descent."""
    import tissuebench.physics.indentation.force_control as fc
    from tissuebench.physics.solver.newton import NewtonFailure

    m = solved_stiffness_meter(FIBRES)  # its own: the module's model is moved by others
    ref = (m.u.copy(), m.converged_lam.copy(), m.descent_mm)
    m.contact.lam = ref[1].copy()
    _, _, normal = force_equilibrium(m, ref[0], ref[2], NewtonStats(linear=m._linear))

    real, calls = fc.uzawa_stage, []

    def fail_after_the_first(*args, **kwargs):  # type: ignore[no-untyped-def]
        calls.append(kwargs.get("polish", True))
        if len(calls) > 1:  # every stage after the forced update
            raise NewtonFailure("refinement failed (test)")
        return real(*args, **kwargs)

    monkeypatch.setattr(fc, "uzawa_stage", fail_after_the_first)
    m.contact.lam = ref[1].copy()
    u, d, state = force_equilibrium(m, ref[0], ref[2], NewtonStats(linear=m._linear))
    assert calls == [False, True]  # the forced update's stage is not polished
    assert m.forces(state)[0] == pytest.approx(3.93, rel=1e-6)
    assert state.max_violation_mm <= m.settings.contact.gap_tol_mm
    assert m.forces(state)[2] == pytest.approx(m.forces(normal)[2], rel=1e-3)
    assert d == pytest.approx(ref[2], rel=1e-2)


@pytest.mark.fe
@pytest.mark.parametrize("name,factor", [("adipose.E_MPa", 2.0), ("skin.E_MPa", 0.5)])
def test_warm_reading_matches_a_cold_solve(loaded: AxisymIndentationModel, name: str,
                                           factor: float) -> None:
    """A material variant read by force control from the reference state against a cold
    solve on the same mesh. Measured on this coarse mesh, for the 7 variants whose warm
    start succeeds (E_skin, E_adipose, E_muscle, eps0 at 50/200 %): warm/cold - 1 between
    -0.28 % and +0.52 % (skin x0.5); on the default mesh adipose x2 gives +0.21 %, and six
    force-controlled starts from states along the reference path give 0.2964-0.2972 N.
    The few fibre points at the pin edge have more than one converged state, and the end
    point depends on the path at that level. 1 % covers it; a wrong force, descent or
    material would be off by the variant's effect (5-25 %)."""
    m = loaded
    ref = (m.u, m.converged_lam, m.descent_mm)
    variant = FIBRES.with_parameter(name, FIBRES.get(name) * factor)
    try:
        warm = m.with_tissue(variant).solve_warm(start=FIBRES)
        assert warm.stats["warm_start"] == 1.0
        cold = AxisymIndentationModel(m.design, variant, COARSE).solve()
    finally:
        m.with_tissue(FIBRES)
        m.u, m.converged_lam, m.descent_mm = ref
    assert warm.total_force_N == pytest.approx(3.93, rel=1e-6)
    assert warm.indenter_force_N == pytest.approx(cold.indenter_force_N, rel=1e-2)
    assert warm.descent_mm == pytest.approx(cold.descent_mm, rel=1e-2)


def test_stiffen_raises_the_penalty_only_where_it_penetrates() -> None:
    c = RigidContact.__new__(RigidContact)
    c.eps = np.array([1.0, 2.0, 3.0])
    c._eps0 = c.eps.copy()
    gap = np.array([-3e-3, -1e-3, 0.5])
    assert c.stiffen(gap, 2e-3) == 1
    assert c.eps.tolist() == [4.0, 2.0, 3.0]
    for _ in range(10):
        c.stiffen(gap, 2e-3)
    assert c.eps[0] == pytest.approx(1e4)  # capped at limit x the initial penalty
    # In the multiplier loop it acts only when the penetration is above tolerance and
    # has not halved since the last update.
    c.eps, c.lam, c.delta = c._eps0.copy(), np.zeros(3), 0.0
    c.uzawa_update(gap, 3e-3, 4e-3, 2e-3)  # halving fails: stiffened
    assert c.eps.tolist() == [4.0, 2.0, 3.0] and c.lam[0] == pytest.approx(3e-3)
    c.uzawa_update(gap, 3e-3, 1e-2, 2e-3)  # it more than halved: penalty kept
    c.uzawa_update(gap, 1.5e-3, 1.6e-3, 2e-3)  # within tolerance: penalty kept
    assert c.eps.tolist() == [4.0, 2.0, 3.0]
    # With the pressures, a point held open beyond the tolerance is stiffened too (the
    # last one: open by 0.5 mm and pressed); an open point without pressure is not.
    c.eps = c._eps0.copy()
    assert c.stiffen(gap, 2e-3, pressure=np.array([0.1, 0.1, 0.2])) == 2
    assert c.eps.tolist() == [4.0, 2.0, 12.0]
    assert c.stiffen(gap, 2e-3, pressure=np.array([0.1, 0.1, 0.0])) == 1


def test_a_multiplier_loop_has_stalled_when_it_has_not_halved_in_two_updates() -> None:
    # The 16 mm circle's end test at 13.3 kPa (physics.suction): period 2, stalled at the
    # third update.
    seen = [7.64e-3, 7.77e-3, 7.47e-3, 7.71e-3]
    assert [stalled(seen[:k]) for k in range(1, 5)] == [False, False, True, True]
    # Uzawa converging at 0.7 an update halves in two: never stalled.
    assert not any(stalled([0.7 ** k for k in range(n)]) for n in range(1, 12))
    assert stalled([1.0, 0.8, 0.55]) and not stalled([1.0, 0.8, 0.45])
    assert stalled([1.0, 0.9, 0.8, 0.45], window=3) is False


@pytest.mark.fe
def test_material_predictor_is_first_order() -> None:
    """The predicted state of a perturbed material against the converged one, on the
    fibre-free set (unique end points). Measured, adipose E x 1.05 / 1.1 / 1.2: descent
    error 0.68 / 1.40 / 2.50 % of the descent's change (second order: the relative error
    halves with the step), displacement 2.2 / 2.5 / 3.6 % (the prediction keeps the
    contact multipliers, which the end point updates). A wrong sign or a missing descent
    correction is off by 100 % or more."""
    base = presets.tissue("indent-axisym")
    m = solved_stiffness_meter(base)
    u0, lam0, d0 = m.u.copy(), m.converged_lam.copy(), m.descent_mm
    errors = []
    for factor in (1.05, 1.1):
        t = base.with_parameter("adipose.E_MPa", base.adipose.E_MPa * factor)
        m.with_tissue(t)
        guess = predict_material(m, base, t, u0, lam0, d0)
        assert guess is not None
        m.u, m.converged_lam, m.descent_mm = u0, lam0, d0
        m.solve_warm(start=base)
        e_d = abs(guess[1] - m.descent_mm) / abs(m.descent_mm - d0)
        e_u = np.linalg.norm(guess[0] - m.u) / np.linalg.norm(m.u - u0)
        assert e_d < 0.05 and e_u < 0.1
        errors.append(e_d)
        m.with_tissue(base)
        m.u, m.converged_lam, m.descent_mm = u0, lam0, d0
    assert errors[0] < 0.75 * errors[1]


def test_bordered_with_a_fixed_support_matches_the_plain_build() -> None:
    """A border pattern (support wider than k's non-zeros, reused for a second k) gives the
    same matrix as the plain insertion of k's non-zeros."""
    import scipy.sparse as sp

    from tissuebench.physics.indentation.force_control import BorderPattern, bordered

    rng = np.random.default_rng(2)
    A = sp.random(40, 40, density=0.2, random_state=3, format="csr") + sp.eye(40)
    A = sp.csr_matrix(A + A.T)
    pattern = BorderPattern(np.array([0, 3, 7, 8, 20, 39]))
    for _ in range(2):
        k = np.zeros(40)
        k[[3, 8, 39]] = rng.normal(size=3)
        got, want = bordered(A, k, 2.5, pattern), bordered(A, k, 2.5)
        assert np.array_equal(got.toarray(), want.toarray())
        assert got.nnz == want.nnz + 6  # the explicit zeros of the support (row and column)


def _pareto_pin_on_thick_skin() -> AxisymIndentationModel:
    """The README main job's Pareto design (d1.6-L1.4-sphere) on its skin 200 % /
    adipose 50 % scenario, as the study solves it (coarse mesh, ``indent-axisym``)."""
    import dataclasses

    from tissuebench.designspace.indenter import SphereTip
    from tissuebench.designspace.scenario import ThicknessScenario
    from tissuebench.physics.indentation import MESH_LEVELS
    from tissuebench.physics.indentation import settings_with_mesh

    design = dataclasses.replace(presets.device("stiffness-meter"), pin_diameter_mm=1.6,
                                 pin_length_mm=1.4, tip=SphereTip())
    tissue = ThicknessScenario(2.0, 0.5, 1.0).apply(presets.tissue("indent-axisym"))
    return AxisymIndentationModel(design, tissue, settings_with_mesh(MESH_LEVELS["coarse"]))


@pytest.mark.fe
def test_no_state_tunnels_into_the_pin_and_a_failed_jump_is_not_retried_from_far(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Before the tunnelling guard, 7 of this reading's 27 multiplier-loop states had the
    skin at the axis 1.3 mm above the pin's apex, 0.61 mm inside its wall (radius 0.8
    mm) at 13 MPa, and its force jumps failed at 0.0007, 0.004, 0.01, 0.03, 0.12 and 1.05
    N: 891 Newton iterations, reading 0.412124 N. Now no state is deeper inside than
    half the radius, a failed jump is tried again only from a quarter of the target,
    and the reading (224 iterations, 0.411890 N) is within 0.1 % of the old path's, the
    spread of end points of different paths (``IndentationSettings.force_jump_fraction``).
    With the guard alone: 437 iterations, 0.412124 N (a different path to the same end).
    """
    import tissuebench.physics.indentation.model as indentation

    model = _pareto_pin_on_thick_skin()
    deepest: list[float] = []
    jumps: list[tuple[float, bool]] = []
    update = RigidContact.end_test_update

    def recorded(self, state, history, pen_prev, tol):  # type: ignore[no-untyped-def]
        deepest.append(float(-state.gap.min()))
        return update(self, state, history, pen_prev, tol)

    at_force = AxisymIndentationModel._at_force

    def jump(self, u, lam, d, stats, t_start, rows, warm=True):  # type: ignore[no-untyped-def]
        force = rows[-1]["total_force_N"] if rows else 0.0
        try:
            out = at_force(self, u, lam, d, stats, t_start, rows, warm)
        except Exception:
            jumps.append((force, False))
            raise
        jumps.append((force, True))
        return out

    monkeypatch.setattr(RigidContact, "end_test_update", recorded)
    monkeypatch.setattr(AxisymIndentationModel, "_at_force", jump)
    result = model.solve()
    assert max(deepest) < indentation.TUNNEL_DEPTH_FRACTION * 0.8
    target = model.settings.total_force_N
    failed = [i for i, (_, ok) in enumerate(jumps) if not ok]
    assert failed, "the first jump of this reading fails (the case the retry rule is for)"
    assert all(f >= indentation.JUMP_RETRY_FRACTION * target for f, _ in jumps[failed[0] + 1:])
    assert result.indenter_force_N == pytest.approx(0.412124, rel=1e-3)
    # 224 measured; 437 with the guard alone, 891 with neither.
    assert result.stats["newton_iterations"] < 300


@pytest.mark.fe
def test_mixed_precision_factors_give_the_double_precision_reading() -> None:
    """Single-precision Cholesky factors refined in double (``precision="mixed"``) give
    the Newton steps of double precision to the refinement tolerance, so the same path and
    the same reading: on the 3D forearm the two read within 1e-9 relative
    (docs/validation.md, Mixed precision on the forearm). 1e-7 leaves room for the flat
    block's other tangents, while a different end state differs by 1e-3 or more."""
    design = presets.device("stiffness-meter")
    assert isinstance(design, IndenterDesign)
    a, b = (AxisymIndentationModel(design, FIBRES, coarse_settings(precision=p)).solve()
            .indenter_force_N for p in ("double", "mixed"))
    assert abs(a - b) <= 1e-7 * abs(a)


def test_precision_is_checked() -> None:
    with pytest.raises(ValueError, match="precision"):
        coarse_settings(precision="half")
