"""physics.solver.materials: derivatives, closed-form homogeneous states, fibre toe and smoothing."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq

from tissuebench.physics.solver.materials import (
    DEFAULT_SMOOTHING,
    c10_d1,
    cauchy,
    deformation_gradient_axisym,
    fibres,
    fibres_stress,
    log_strain_max,
    neo_hookean,
    neo_hookean_stress,
    von_mises,
)
from tests.support.finite_differences import fd_dF

E_SKIN, NU = 0.21, 0.4  # MPa, -: the indent-axisym skin
E_F = 4400.0  # MPa: the source's fibril network modulus
DIRS = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # radial and hoop, order (r, z, theta)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _large_strain_F(rng: np.random.Generator, n: int) -> np.ndarray:
    """F = Q1 diag(stretches in [0.7, 1.6]) Q2: principal stretches up to 1.6."""
    out = np.empty((n, 3, 3))
    for i in range(n):
        out[i] = _rotation(rng) @ np.diag(rng.uniform(0.7, 1.6, 3)) @ _rotation(rng)
    return out


def _set_fibre_stretch(F: np.ndarray, a: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Rescale F along the unit vector a so that |F a| = lam (leaves F b alone for b ⊥ a)."""
    Fa = np.einsum("nij,j->ni", F, a)
    scale = lam / np.linalg.norm(Fa, axis=-1) - 1.0
    return F + scale[:, None, None] * Fa[:, :, None] * a[None, None, :]


def _states(kind: str) -> np.ndarray:
    rng = np.random.default_rng(7)
    if kind == "near_identity":
        return np.eye(3) + 0.02 * rng.standard_normal((12, 3, 3))
    return _large_strain_F(rng, 12)


def _fibre_states(kind: str, eps0: float) -> np.ndarray:
    """States whose two fibres sit in every regime of the ramp, away from its kinks by >> h.

    x = lambda - 1 - eps0 per fibre: compression, just below the toe, inside the smoothing
    band, just above it and far above it.
    """
    F = _states(kind)
    d = DEFAULT_SMOOTHING
    x1 = np.array([-0.3, -0.1 * d, 0.3 * d, 0.7 * d, 1.2 * d, 0.05, 0.4, -0.05, 0.5 * d, 2 * d,
                   0.2, -0.5 * d])
    x2 = x1[::-1].copy()
    F = _set_fibre_stretch(F, DIRS[0], 1.0 + eps0 + x1)
    return _set_fibre_stretch(F, DIRS[1], 1.0 + eps0 + x2)


# -- derivatives -------------------------------------------------------------------------
@pytest.mark.parametrize("kind", ["near_identity", "large_strain"])
def test_neo_hookean_tangent_and_stress_match_finite_differences(kind: str) -> None:
    C10, D1 = c10_d1(E_SKIN, NU)
    F = _states(kind)
    W, P, A = neo_hookean(F, C10, D1)
    A_fd = fd_dF(lambda G: neo_hookean_stress(G, C10, D1)[1], F, 1e-6)
    P_fd = fd_dF(lambda G: neo_hookean_stress(G, C10, D1)[0], F, 1e-5)
    # Central differences: truncation ~h^2 |P'''| ~ 1e-12 (h = 1e-6) and round-off
    # ~eps |P| / h ~ 1e-10 relative; 1e-7 leaves margin yet catches any missing term (a
    # wrong coefficient shows up at O(1)). For P from W the round-off is eps |W| / h with
    # h = 1e-5 (cancellation in I1bar - 3 near F = I): 1e-7 relative still holds.
    assert np.abs(A - A_fd).max() < 1e-7 * np.abs(A).max()
    assert np.abs(P - P_fd).max() < 1e-7 * np.abs(P).max()


@pytest.mark.parametrize("kind", ["near_identity", "large_strain"])
def test_fibre_tangent_and_stress_match_finite_differences(kind: str) -> None:
    eps0 = 0.0278
    F = _fibre_states(kind, eps0)
    W, P, A = fibres(F, DIRS, eps0, E_F)
    # Steps far smaller than the distance of every fibre strain to a ramp kink (>= 1e-4),
    # so each difference sees one smooth branch of the piecewise-polynomial ramp.
    A_fd = fd_dF(lambda G: fibres_stress(G, DIRS, eps0, E_F)[1], F, 1e-8)
    P_fd = fd_dF(lambda G: fibres_stress(G, DIRS, eps0, E_F)[0], F, 1e-8)
    # Inside the band r' varies by E_f / delta = 4.4e6 MPa per unit strain, so truncation
    # is ~h^2 E_f/delta ~ 1e-10 relative and round-off ~eps/h ~ 1e-8: tolerance 1e-6.
    assert np.abs(A - A_fd).max() < 1e-6 * np.abs(A).max()
    assert np.abs(P - P_fd).max() < 1e-6 * np.abs(P).max()


def test_combined_law_derivatives_with_per_point_parameters() -> None:
    """Per-point fields broadcast: two layers, fibres only in one (E_f = 0 elsewhere)."""
    F = _fibre_states("large_strain", 0.01)
    E = np.where(np.arange(12) % 2 == 0, 0.21, 1.92e-3)  # skin / adipose, MPa
    Ef = np.where(np.arange(12) % 2 == 0, 50.0, 0.0)
    C10, D1 = c10_d1(E, NU)
    dirs = np.broadcast_to(DIRS, (12, 2, 3))

    def stress(G: np.ndarray) -> np.ndarray:
        return neo_hookean_stress(G, C10, D1)[1] + fibres_stress(G, dirs, 0.01, Ef)[1]

    A = neo_hookean(F, C10, D1)[2] + fibres(F, dirs, 0.01, Ef)[2]
    A_fd = fd_dF(stress, F, 1e-8)
    # Same reasoning as above: round-off eps/h ~ 1e-8 relative to the per-point scale.
    scale = np.abs(A).reshape(12, -1).max(axis=1)
    assert np.all(np.abs(A - A_fd).reshape(12, -1).max(axis=1) < 1e-6 * scale)


def test_tangent_components_subset_matches_full() -> None:
    F = _fibre_states("large_strain", 0.01)
    C10, D1 = c10_d1(E_SKIN, NU)
    comps = [0, 1, 3, 4, 8]
    full = neo_hookean(F, C10, D1)[2].reshape(-1, 9, 9)
    sub = neo_hookean(F, C10, D1, components=comps)[2]
    np.testing.assert_array_equal(sub, full[:, comps][:, :, comps])  # same arithmetic
    full_f = fibres(F, DIRS, 0.01, E_F)[2].reshape(-1, 9, 9)
    sub_f = fibres(F, DIRS, 0.01, E_F, components=comps)[2]
    np.testing.assert_allclose(sub_f, full_f[:, comps][:, :, comps], rtol=0, atol=1e-12 * E_F)


# -- identity and small strain -----------------------------------------------------------
def test_identity_is_stress_free_and_tangent_is_linear_elasticity() -> None:
    C10, D1 = c10_d1(E_SKIN, NU)
    W, P, A = neo_hookean(np.eye(3), C10, D1)
    assert W == 0.0 and np.all(P == 0.0)  # exact: F = I gives I1 / 3 = 1 and J = 1 exactly
    mu = E_SKIN / (2 * (1 + NU))
    lam = E_SKIN * NU / ((1 + NU) * (1 - 2 * NU))
    d = np.eye(3)
    C = lam * np.einsum("ij,kl->ijkl", d, d) + mu * (
        np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d)
    )
    np.testing.assert_allclose(A, C, rtol=0, atol=1e-14 * E_SKIN)  # round-off only
    Wf, Pf, Af = fibres(np.eye(3), DIRS, 0.0, E_F)
    assert Wf == 0.0 and np.all(Pf == 0.0) and np.all(Af == 0.0)


def test_small_strain_uniaxial_gives_young_modulus_and_poisson_ratio() -> None:
    """Independent of the closed form: the C10/D1 convention must reproduce E and nu."""
    C10, D1 = c10_d1(E_SKIN, NU)
    eps = 1e-6
    mu_lat = _solve_lateral(lambda m: np.diag([1 + eps, m, m]), C10, D1, 1)
    F = np.diag([1 + eps, mu_lat, mu_lat])
    sigma = cauchy(F, neo_hookean(F, C10, D1)[1])
    # Geometric non-linearity enters at O(eps) relative: 1e-5 tolerance.
    assert sigma[0, 0] / eps == pytest.approx(E_SKIN, rel=1e-5)
    assert -(mu_lat - 1) / eps == pytest.approx(NU, rel=1e-5)


# -- homogeneous finite-strain states (docs/model.md, Closed forms) -----------------------------------------
def _closed_form_cauchy(F: np.ndarray, C10: float | np.ndarray, D1: float | np.ndarray) -> np.ndarray:
    J = np.linalg.det(F)
    b = F @ F.T
    I1 = np.trace(b)
    return 2 * C10 * J ** (-5 / 3) * (b - I1 / 3 * np.eye(3)) + 2 / D1 * (J - 1) * np.eye(3)


def _solve_lateral(make_F, C10: float | np.ndarray, D1: float | np.ndarray, free: int) -> float:  # type: ignore[no-untyped-def]
    """Stretch that makes the closed-form Cauchy stress vanish in direction ``free``."""
    return float(brentq(lambda m: _closed_form_cauchy(make_F(m), C10, D1)[free, free],
                        0.3, 2.0, xtol=1e-15, rtol=1e-15))


@pytest.mark.parametrize("E", [1.92e-3, 0.21, 0.4])  # MPa: adipose to contracted muscle
@pytest.mark.parametrize("nu", [0.4, 0.49])
@pytest.mark.parametrize("stretch", [0.7, 1.1, 1.6])
def test_uniaxial_and_equibiaxial_match_closed_form(E: float, nu: float, stretch: float) -> None:
    C10, D1 = c10_d1(E, nu)
    for make_F, free, loaded in [
        (lambda m: np.diag([stretch, m, m]), 1, [0]),  # uniaxial along x
        (lambda m: np.diag([stretch, stretch, m]), 2, [0, 1]),  # equibiaxial in x-y
    ]:
        F = make_F(_solve_lateral(make_F, C10, D1, free))
        sigma = cauchy(F, neo_hookean(F, C10, D1)[1])
        ref = _closed_form_cauchy(F, C10, D1)
        # Two algebraically equal evaluations of the same stress: round-off ~1e-14 of the
        # loaded stress; 1e-8 is the project's bar and far from any modelling slip.
        scale = abs(ref[loaded[0], loaded[0]])
        for i in loaded:
            assert sigma[i, i] == pytest.approx(ref[i, i], rel=1e-8)
        assert abs(sigma[free, free]) < 1e-8 * scale
        assert np.abs(sigma - np.diag(np.diag(sigma))).max() < 1e-12 * scale


# -- fibres: tension only, toe and smoothing ---------------------------------------------
def test_fibres_carry_exactly_zero_stress_in_compression_and_below_the_toe() -> None:
    eps0 = 0.0278
    rng = np.random.default_rng(11)
    F = _large_strain_F(rng, 6)
    # (a stretch of exactly 1 + eps0 cannot be built through a rotated F without round-off)
    lam1 = np.array([0.5, 0.9, 1.0, 1.0 + eps0 - 1e-9, 1.0 + eps0 - 1e-12, 1.0 + 0.5 * eps0])
    F = _set_fibre_stretch(F, DIRS[0], lam1)
    F = _set_fibre_stretch(F, DIRS[1], lam1[::-1].copy())
    W, P, A = fibres(F, DIRS, eps0, E_F)
    assert np.all(W == 0.0) and np.all(P == 0.0) and np.all(A == 0.0)  # exact by design


@pytest.mark.parametrize("eps0", [0.0, 0.0222, 0.0719])
def test_fibre_nominal_stress_above_the_band(eps0: float) -> None:
    rng = np.random.default_rng(5)
    d = DEFAULT_SMOOTHING
    lam = 1.0 + eps0 + np.array([1.0001 * d, 0.01, 0.3])
    a = DIRS[:1]
    F = _set_fibre_stretch(_large_strain_F(rng, 3), a[0], lam)
    _, P, _ = fibres(F, a, eps0, E_F)
    nominal = np.linalg.norm(P @ a[0], axis=-1)  # |P a| is the fibre's nominal stress
    expected = E_F * (lam - 1.0 - eps0 - d / 2)
    np.testing.assert_allclose(nominal, expected, rtol=1e-12)  # one subtraction of round-off
    # and P a points along the deformed fibre F a
    Fa = F @ a[0]
    cos = np.einsum("ni,ni->n", P @ a[0], Fa) / (nominal * np.linalg.norm(Fa, axis=-1))
    np.testing.assert_allclose(cos, 1.0, rtol=1e-12)


def test_fibre_ramp_is_c1_across_band_edges() -> None:
    """Stress and tangent continuous at x = 0 and x = delta (Newton-friendly at 4.4 GPa)."""
    d = DEFAULT_SMOOTHING
    tiny = 1e-12
    for x in (0.0, d):
        lam = 1.0 + np.array([x - tiny, x + tiny])
        F = _set_fibre_stretch(np.broadcast_to(np.eye(3), (2, 3, 3)).copy(), DIRS[0], lam)
        _, P, A = fibres(F, DIRS[:1], 0.0, E_F)
        # A jump in r' would differ by E_f = 4400 MPa; continuity leaves E_f * 2 tiny / d.
        assert abs(A[1, 0, 0, 0, 0] - A[0, 0, 0, 0, 0]) < 1e-6 * E_F
        assert abs(P[1, 0, 0] - P[0, 0, 0]) < 1e-9 * E_F
    # r' = 1/2 in the middle of the band: the tangent is half the network modulus there
    F = _set_fibre_stretch(np.eye(3)[None].copy(), DIRS[0], np.array([1.0 + d / 2]))
    assert fibres(F, DIRS[:1], 0.0, E_F)[2][0, 0, 0, 0, 0] == pytest.approx(E_F / 2, rel=1e-9)


def test_bad_smoothing_is_rejected() -> None:
    with pytest.raises(ValueError, match="smoothing"):
        fibres(np.eye(3), DIRS, 0.0, E_F, smoothing=0.0)


# -- objectivity and helpers -------------------------------------------------------------
def test_objectivity_and_symmetric_cauchy_stress() -> None:
    rng = np.random.default_rng(2)
    F = _fibre_states("large_strain", 0.01)
    Q = _rotation(rng)
    C10, D1 = c10_d1(E_SKIN, NU)

    def law(G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        W1, P1 = neo_hookean_stress(G, C10, D1)
        W2, P2 = fibres_stress(G, DIRS, 0.01, 50.0)
        return W1 + W2, P1 + P2

    W, P = law(F)
    WQ, PQ = law(Q @ F)
    # Rotating the deformed state is exact up to round-off (1e-12 relative).
    np.testing.assert_allclose(WQ, W, rtol=1e-12)
    np.testing.assert_allclose(PQ, Q @ P, rtol=0, atol=1e-12 * np.abs(P).max())
    sigma = cauchy(F, P)
    np.testing.assert_allclose(sigma, np.swapaxes(sigma, -1, -2), rtol=0,
                               atol=1e-12 * np.abs(sigma).max())


def test_inverted_state_is_nan_not_a_valid_energy() -> None:
    W, P, A = neo_hookean(np.diag([-1.0, 1.0, 1.0]), *c10_d1(E_SKIN, NU))
    assert np.isnan(W) and np.all(np.isnan(P))


def test_von_mises_and_log_strain() -> None:
    s = 0.3
    assert von_mises(np.diag([s, 0.0, 0.0])) == pytest.approx(s, rel=1e-14)
    assert von_mises(np.eye(3) * 5.0) == pytest.approx(0.0, abs=1e-14)
    tau = np.zeros((3, 3))
    tau[0, 1] = tau[1, 0] = s
    assert von_mises(tau) == pytest.approx(np.sqrt(3) * s, rel=1e-14)
    rng = np.random.default_rng(4)
    F = _rotation(rng) @ np.diag([1.6, 0.9, 1.2]) @ _rotation(rng)
    assert log_strain_max(F) == pytest.approx(np.log(1.6), rel=1e-12)
    assert log_strain_max(np.eye(3)) == 0.0


def test_axisymmetric_deformation_gradient_layout() -> None:
    grad = np.array([[0.1, 0.2], [0.3, 0.4]])[:, :, None]  # (2, 2, 1), grad[i, j] = du_i/dx_j
    F = deformation_gradient_axisym(grad, np.array([0.5]), np.array([2.0]))
    expected = np.array([[1.1, 0.2, 0.0], [0.3, 1.4, 0.0], [0.0, 0.0, 1.25]])
    np.testing.assert_array_equal(F[0], expected)
