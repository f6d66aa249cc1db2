"""physics.solver.viscoelastic: the Prony-series neo-Hookean law against its closed forms.

Tolerances are the measured errors of docs/validation.md, Viscohyperelastic adipose
(``python -m benchmarks.visco_relaxation`` prints them), with a margin of about 2.
"""

from __future__ import annotations

import numpy as np
import pytest
from skfem import CellBasis, ElementTetP2, ElementTriP2, ElementVector, MeshTet, MeshTri

from tissuebench.physics.solver.materials import c10_d1, cauchy, neo_hookean, neo_hookean_stress
from tissuebench.physics.solver.viscoelastic import (
    ADIPOSE_G1,
    ADIPOSE_TAU_S,
    ViscoelasticKernel,
    held_after_path,
    loss_tangent,
    prony_neo_hookean,
    prony_neo_hookean_stress,
    ramp_response,
    relaxed_history,
    rest_history,
    step_factors,
    strain_path,
    uniaxial_body_path,
    uniaxial_moduli,
    uniaxial_path,
)
from tests.support.finite_differences import fd_dF

E, NU = 0.84e-3, 0.4  # MPa, -: the therapy model's adipose
G1, TAU = ADIPOSE_G1, ADIPOSE_TAU_S
C10, D1 = c10_d1(E, NU)
G0 = 2.0 * C10  # instantaneous shear modulus, MPa
AXI = np.array([0, 1, 3, 4, 8])  # rr, rz, zr, zz, tt in the order (r, z, theta)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _states(n: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Large-strain F (principal stretches in [0.7, 1.6]) and the history of a random
    earlier path (so Q and S_iso are those of real states, not arbitrary matrices)."""
    rng = np.random.default_rng(3)
    F = np.stack([_rotation(rng) @ np.diag(rng.uniform(0.7, 1.6, 3)) @ _rotation(rng)
                  for _ in range(n)])
    earlier = np.stack([np.eye(3) + s * (F - np.eye(3)) for s in (0.3, 0.8, 0.5)])
    _, h = strain_path(earlier, [0.0, 200.0, 900.0], C10, D1, G1, TAU)
    return F, h


def _shear(gamma: np.ndarray | float) -> np.ndarray:
    g = np.atleast_1d(np.asarray(gamma, dtype=float))
    F = np.tile(np.eye(3), (g.size, 1, 1))
    F[:, 0, 1] = g
    return F


# -- the step: tangent, potential, limits -------------------------------------------------
@pytest.mark.parametrize("dt", [0.0, 35.0, 700.0, 7e5])
def test_algorithmic_tangent_and_stress_match_central_differences(dt: float) -> None:
    F, h = _states()
    W, P, A, _ = prony_neo_hookean(F, C10, D1, G1, TAU, dt, h)
    A_fd = fd_dF(lambda G: prony_neo_hookean_stress(G, C10, D1, G1, TAU, dt, h)[1],
                       F, 1e-6)
    P_fd = fd_dF(lambda G: prony_neo_hookean_stress(G, C10, D1, G1, TAU, dt, h)[0],
                      F, 1e-6)
    # As for the elastic law (tests/physics/test_materials.py): central differences with
    # h = 1e-6 have truncation ~1e-12 and round-off ~1e-10 relative; measured at most
    # 1.9e-10 for A and 2.0e-10 for P (of the incremental potential). 1e-7 catches any
    # missing term.
    assert np.abs(A - A_fd).max() < 1e-7 * np.abs(A).max()
    assert np.abs(P - P_fd).max() < 1e-7 * np.abs(P).max()
    # Major symmetry (a potential at fixed history; measured 1.7e-16), and the
    # axisymmetric components.
    assert np.abs(A - A.transpose(0, 3, 4, 1, 2)).max() < 1e-15 * np.abs(A).max()
    _, _, A5, _ = prony_neo_hookean(F, C10, D1, G1, TAU, dt, h, components=AXI)
    np.testing.assert_array_equal(A5, A.reshape(-1, 9, 9)[:, AXI][:, :, AXI])


def test_elastic_limits_are_the_neo_hookean_law() -> None:
    """tau = inf, g1 = 0 and dt = 0 give the instantaneous law along any path, to
    round-off; dt >> tau the long-term one (C10 (1 - g1)), within g1 tau / dt."""
    F, _ = _states()
    path = np.stack([np.eye(3) + s * (F - np.eye(3)) for s in (0.2, 0.6, 1.0, 0.7)])
    t = np.array([0.0, 300.0, 1000.0, 5000.0])
    inst = neo_hookean(path, C10, D1)
    for g1, tau, times in ((G1, np.inf, t), (0.0, TAU, t), (G1, TAU, 0.0 * t)):
        h = rest_history(F.shape[:1])
        for n in range(t.size):
            dt = times[n] - (times[n - 1] if n else times[0])
            _, P, A, h = prony_neo_hookean(path[n], C10, D1, g1, tau, dt, h)
            scale = np.abs(inst[1][n]).max()
            assert np.abs(P - inst[1][n]).max() < 1e-13 * scale
            assert np.abs(A - inst[2][n]).max() < 1e-13 * np.abs(inst[2][n]).max()
    h = rest_history(F.shape[:1])
    for n in range(t.size):
        _, P, A, h = prony_neo_hookean(path[n], C10, D1, G1, TAU, 1e14 * TAU, h)
        _, P_inf, A_inf = neo_hookean(path[n], (1.0 - G1) * C10, D1)
        assert np.abs(P - P_inf).max() < 1e-13 * np.abs(P_inf).max()
        assert np.abs(A - A_inf).max() < 1e-13 * np.abs(A_inf).max()


def test_step_factors_limits() -> None:
    decay, gg = step_factors(G1, TAU, np.array([0.0, 1e-300, 1e-8, 1.0, 1e300]))
    np.testing.assert_allclose(gg[:3], G1, rtol=1e-8)
    assert gg[4] == pytest.approx(G1 * TAU / 1e300) and decay[4] == 0.0 and decay[0] == 1.0
    assert gg[3] == pytest.approx(G1 * -np.expm1(-1.0 / TAU) * TAU, rel=1e-15)


def test_relaxed_history_is_a_fixed_point() -> None:
    """A state held long enough: any further step at the same F gives the long-term stress."""
    F, _ = _states()
    h = relaxed_history(F, C10)
    _, P_inf, _ = neo_hookean(F, (1.0 - G1) * C10, D1)
    for dt in (0.0, 10.0, 1e4):
        _, P, new = prony_neo_hookean_stress(F, C10, D1, G1, TAU, dt, h)
        assert np.abs(P - P_inf).max() < 1e-13 * np.abs(P_inf).max()
        np.testing.assert_allclose(new, h, rtol=0.0, atol=1e-14 * np.abs(h).max())


def test_inverted_states_are_nan() -> None:
    F = np.stack([np.diag([1.0, 1.0, -1.0]), np.zeros((3, 3)), np.eye(3)])
    with np.errstate(all="raise"):
        W, P, A, new = prony_neo_hookean(F, C10, D1, G1, TAU, 1.0, rest_history((3,)))
    assert np.all(np.isnan(P[:2])) and np.all(np.isnan(A[:2])) and np.all(np.isnan(new[:2]))
    assert np.all(np.isfinite(P[2])) and np.isnan(W[:2]).all()


@pytest.mark.parametrize("bad", [{"g1": 1.0}, {"g1": -0.1}, {"tau_s": 0.0}, {"dt_s": -1.0},
                                 {"dt_s": np.inf}, {"history": np.zeros((2, 3))}])
def test_invalid_inputs_are_refused(bad: dict[str, object]) -> None:
    args: dict[str, object] = {"g1": G1, "tau_s": TAU, "dt_s": 1.0, "history": rest_history()}
    args.update(bad)
    with pytest.raises(ValueError, match=next(iter(bad))):
        prony_neo_hookean(np.eye(3), C10, D1, args["g1"], args["tau_s"], args["dt_s"],
                          args["history"])


# -- relaxation against the closed forms --------------------------------------------------
@pytest.mark.parametrize("dt", [TAU / 10.0, TAU, 5.0 * TAU])
def test_step_shear_relaxes_exactly_and_by_g1(dt: float) -> None:
    """After a step the stress is sigma_inf + (sigma_0 - sigma_inf) exp(-t / tau) at finite
    strain, every component, at any step (the exponential recursion is exact at fixed F)."""
    gamma = 0.5
    t = np.concatenate([dt * np.arange(int(round(10 * TAU / dt)) + 1), [50.0 * TAU]])
    F = _shear(np.full(t.size, gamma))
    P, _ = strain_path(F, t, C10, D1, G1, TAU)
    sig = cauchy(F, P)
    s0 = cauchy(F[0], neo_hookean_stress(F[0], C10, D1)[1])
    s_inf = cauchy(F[0], neo_hookean_stress(F[0], (1.0 - G1) * C10, D1)[1])
    ref = s_inf + (s0 - s_inf) * np.exp(-t / TAU)[:, None, None]
    # Round-off only (measured at most 3.6e-16 of G0 gamma, and 1.1e-16 on the fraction).
    assert np.abs(sig - ref).max() < 1e-13 * G0 * gamma
    assert 1.0 - sig[-1, 0, 1] / sig[0, 0, 1] == pytest.approx(G1, abs=1e-13)


def _shear_ramp(gamma: float, t_ramp: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.concatenate([np.linspace(0.0, t_ramp, steps + 1),
                        t_ramp + np.linspace(0.0, 5.0 * TAU, 36)[1:]])
    F = _shear(gamma * np.minimum(t, t_ramp) / t_ramp)
    P, _ = strain_path(F, t, C10, D1, G1, TAU)
    return t, cauchy(F, P)


def test_shear_ramp_relaxation_matches_the_convolution() -> None:
    t_ramp = 10.0
    # Small strain: the closed form of the linear law, exact at any step (S_iso linear in
    # t over each step). Measured 3.4e-16 of G0 gamma.
    t, sig = _shear_ramp(1e-6, t_ramp, 4)
    ref = ramp_response(t, t_ramp, G1, TAU) * G0 * 1e-6
    assert np.abs(sig[:, 0, 1] - ref).max() < 1e-12 * G0 * 1e-6
    # Finite strain: S_iso is no longer linear in t over the ramp's steps; second order.
    errors = []
    for steps in (4, 8, 16):
        t, sig = _shear_ramp(0.5, t_ramp, steps)
        hold = t >= t_ramp
        ref3 = cauchy(_shear(0.5)[0], held_after_path(
            lambda s: _shear(0.5 * min(s, t_ramp) / t_ramp)[0], t_ramp, t[hold],
            C10, D1, G1, TAU))
        errors.append(np.abs(sig[hold] - ref3).max() / (G0 * 0.5))
    # Measured 3.84e-5, 9.60e-6, 2.40e-6 (order 2.00).
    assert errors[-1] < 5e-6
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.9) & (orders < 2.1)), orders


def _uniaxial_step(eps: float, dt: float, t_end: float = 3200.0) -> tuple[np.ndarray, np.ndarray]:
    t = dt * np.arange(int(round(t_end / dt)) + 1)
    return t, uniaxial_path(np.full(t.size, 1.0 + eps), t, C10, D1, G1, TAU)[0]


def test_uniaxial_relaxation_matches_closed_form_at_second_order() -> None:
    """Traction-free sides: the force relaxes with tau_E = tau (3K + G0) / (3K + G_inf),
    not tau, and by 1 - E_inf / E_0, not g1 (uniaxial_moduli); the sides' slow
    contraction makes the recursion second order in dt, not exact."""
    E0, E_inf, tau_E = uniaxial_moduli(E, NU, G1, TAU)
    assert tau_E == pytest.approx(718.686, abs=1e-3)
    eps = 1e-8  # strain nonlinearity ~eps, far below the step errors
    errors = []
    for dt in (400.0, 200.0, 100.0):
        t, P = _uniaxial_step(eps, dt)
        ref = ramp_response(t, 0.0, 1.0 - E_inf / E0, tau_E) * E0 * eps
        errors.append(np.abs(P - ref).max() / (E0 * eps))
    # Measured 9.51e-5, 2.36e-5, 5.92e-6 (orders 2.01, 2.00).
    assert errors[-1] < 1.2e-5
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.9) & (orders < 2.1)), orders
    # Long after: the long-term state is the recursion's fixed point, reached at any dt
    # (measured 5.2e-8 off at dt = tau: the round-off of a 1e-8 strain, eps_mach / eps).
    t, P = _uniaxial_step(eps, TAU, 60.0 * TAU)
    assert 1.0 - P[-1] / P[0] == pytest.approx(1.0 - E_inf / E0, abs=1e-7)
    assert abs(1.0 - P[-1] / P[0] - G1) > 0.015


def test_uniaxial_finite_strain_converges_at_second_order() -> None:
    """At 20 % stretch against the same path at dt = 3.125 s (no closed form)."""
    tf, Pf = _uniaxial_step(0.2, 3.125)
    errors = []
    for dt in (400.0, 200.0, 100.0):
        t, P = _uniaxial_step(0.2, dt)
        errors.append(np.abs(P - Pf[np.searchsorted(tf, t)]).max() / P[0])
    # Measured 1.14e-4, 2.83e-5, 7.07e-6 (orders 2.01, 2.00).
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 1.9) & (orders < 2.1)), orders
    assert errors[-1] < 1.5e-5


@pytest.mark.parametrize("wt", [0.1, np.sqrt(1.0 - G1), 10.0])
def test_loss_tangent_of_small_oscillations(wt: float) -> None:
    """gamma0 sin(w t) from rest; the response is fitted exactly by the steady state plus the
    transient exp(-t / tau) of the linear law, so two periods suffice."""
    w, gamma0, per_period = wt / TAU, 1e-4, 200
    t = np.linspace(0.0, 4.0 * np.pi / w, 2 * per_period + 1)
    F = _shear(gamma0 * np.sin(w * t))
    P, _ = strain_path(F, t, C10, D1, G1, TAU)
    s = cauchy(F, P)[:, 0, 1] / (G0 * gamma0)
    basis = np.stack([np.sin(w * t), np.cos(w * t), np.exp(-t / TAU)], axis=1)
    (storage, loss, _), *_ = np.linalg.lstsq(basis, s, rcond=None)
    # Measured at 200 steps a period: 1.34e-4, 1.09e-4, 0.83e-4 (second order in w dt).
    assert loss / storage == pytest.approx(loss_tangent(w, G1, TAU), rel=2.5e-4)
    assert storage == pytest.approx((1.0 - G1 + wt**2) / (1.0 + wt**2), rel=2.5e-4)


# -- a finite-element body ----------------------------------------------------------------
def _held_stretch(axisymmetric: bool, eps: float, t: np.ndarray) -> np.ndarray:
    """Unit cube of P2 tets (or unit cylinder, axisymmetric P2) stretched along x (z) by
    eps over the first second and held: nominal stress P_xx (MPa)."""
    if axisymmetric:
        mesh = MeshTri.init_tensor(np.linspace(0.0, 1.0, 3), np.linspace(0.0, 1.0, 3))
        basis = CellBasis(mesh, ElementVector(ElementTriP2()), intorder=4)
    else:
        mesh = MeshTet.init_tensor(*(np.linspace(0.0, 1.0, 3),) * 3)
        basis = CellBasis(mesh, ElementVector(ElementTetP2()), intorder=2)
    stretch = 1.0 + eps * np.minimum(t, 1.0)
    return uniaxial_body_path(basis, stretch, t, E, NU, G1, TAU, axisymmetric=axisymmetric)[0]


@pytest.mark.fe
@pytest.mark.parametrize("axisymmetric", [False, True], ids=["cube-3d", "cylinder-axisym"])
def test_fe_held_stretch_reaction_relaxes_as_closed_form(axisymmetric: bool) -> None:
    t = np.concatenate([[0.0, 0.5, 1.0], 1.0 + 100.0 * np.arange(1, 36)])
    E0, E_inf, tau_E = uniaxial_moduli(E, NU, G1, TAU)
    P_fe = {eps: _held_stretch(axisymmetric, eps, t) for eps in (1e-3, 0.2)}
    for eps, P in P_fe.items():
        P_mp, _ = uniaxial_path(1.0 + eps * np.minimum(t, 1.0), t, C10, D1, G1, TAU)
        # The homogeneous state is in the P2 space: the body's reaction is the material
        # point's to Newton's tolerance (rtol 1e-10; measured at most 2.5e-10).
        assert np.abs(P - P_mp).max() < 1e-8 * np.abs(P_mp).max()
    # At 0.1 % strain against the linear closed form: the strain nonlinearity ~1.04 eps
    # (measured 1.04e-3 here, 1.05e-6 at eps = 1e-6) dominates the step error.
    ref = ramp_response(t, 1.0, 1.0 - E_inf / E0, tau_E) * E0 * 1e-3
    assert np.abs(P_fe[1e-3][1:] - ref[1:]).max() < 1.5e-3 * E0 * 1e-3


@pytest.mark.fe
def test_kernel_tangent_and_energy_at_a_history() -> None:
    """Mid-relaxation, mid-step: the kernel's tangent is the derivative of its residual and
    its residual that of its energy (the step's potential)."""
    mesh = MeshTet.init_tensor(*(np.linspace(0.0, 1.0, 2),) * 3)
    basis = CellBasis(mesh, ElementVector(ElementTetP2()), intorder=2)
    k = ViscoelasticKernel(basis, E, NU, g1=G1, tau_s=TAU)
    rng = np.random.default_rng(5)
    u1 = 0.04 * rng.standard_normal(k.ndofs)
    k.begin_step(0.0)
    k.commit(u1)
    k.begin_step(300.0)
    u = u1 + 0.02 * rng.standard_normal(k.ndofs)
    assert k.min_jacobian(u1) > 0.5 and k.min_jacobian(u) > 0.5
    K, R = k.tangent(u)
    v = rng.standard_normal(k.ndofs)
    h = 1e-6
    dR = (k.residual(u + h * v) - k.residual(u - h * v)) / (2 * h)
    dW = (k.energy(u + h * v) - k.energy(u - h * v)) / (2 * h)
    # Central differences, as in tests/physics/test_kernel.py.
    assert np.abs(K @ v - dR).max() < 1e-7 * np.abs(K @ v).max()
    assert dW == pytest.approx(R @ v, rel=1e-7)


def test_kernel_refuses_fibres_and_bad_steps() -> None:
    basis = CellBasis(MeshTet.init_tensor(*(np.linspace(0.0, 1.0, 2),) * 3),
                      ElementVector(ElementTetP2()), intorder=2)
    k = ViscoelasticKernel(basis, E, NU, g1=G1, tau_s=TAU)
    with pytest.raises(ValueError, match="E_f"):
        k.with_materials(E, NU, eps0=0.02, E_f=4400.0, fibre_directions=((1.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="dt_s"):
        k.begin_step(-1.0)
    with pytest.raises(ValueError, match="g1"):
        ViscoelasticKernel(basis, E, NU, g1=1.2, tau_s=TAU)
