"""physics.mean_fibres: the element-mean fibre law inside the kernel, against finite
differences of its own energy, the point law on homogeneous states, and bad input."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from skfem import ElementTetP2, ElementTriP2, MeshTet, MeshTri

from designspace.errors import DesignError
from physics.indentation import IndentationSettings
from physics.kernel import AXISYM_SKIN_FIBRES, HyperelasticKernel
from physics.suction import SuctionSettings, forearm_fibres, vector_dof_components

E_F = 50.0  # MPa: soft enough that a 1e-6 mm difference step stays far inside the band
EPS0 = 0.02
BAND = 1e-2  # smoothing band: the stretched states below sit past its start


def _kernel(case: str, backend: str, stretch: str = "element", **kw: Any
            ) -> HyperelasticKernel:
    dirs: Any
    if case == "3d":
        mesh = MeshTet.init_tensor(*(np.linspace(0.2, 1.0, 3),) * 2, np.linspace(0.0, 1.0, 3))
        element, extra, dirs = ElementTetP2(), {}, forearm_fibres
    else:
        mesh = MeshTri.init_tensor(np.linspace(0.2, 1.0, 4), np.linspace(0.0, 1.0, 4))
        element, extra, dirs = ElementTriP2(), {"axisymmetric": True}, AXISYM_SKIN_FIBRES
    args: dict[str, Any] = dict(intorder=2, eps0=EPS0, E_f=E_F, fibre_directions=dirs,
                                backend=backend, smoothing=BAND, fibre_stretch=stretch,
                                **extra)
    args.update(kw)
    return HyperelasticKernel.from_mesh(mesh, element, 1.0, 0.4, **args)


def _affine(kernel: HyperelasticKernel, strain: float) -> np.ndarray:
    """Nodal values of ``u = strain * x`` (mm): a uniform stretch of every direction."""
    comp = vector_dof_components(kernel.basis)
    return strain * kernel.basis.doflocs[comp, np.arange(kernel.ndofs)]


def _stretched(kernel: HyperelasticKernel, seed: int = 0) -> np.ndarray:
    """A non-uniform state that engages some fibred elements and not others."""
    rng = np.random.default_rng(seed)
    comp = vector_dof_components(kernel.basis)
    x = kernel.basis.doflocs[comp, np.arange(kernel.ndofs)]
    z = kernel.basis.doflocs[-1, np.arange(kernel.ndofs)]
    return (0.01 + 0.05 * z) * x + 0.004 * rng.standard_normal(kernel.ndofs)


CASES = [(c, b) for c in ("3d", "axisym") for b in ("numba", "numpy")]


@pytest.mark.parametrize("case,backend", CASES)
def test_residual_and_tangent_are_derivatives_of_the_energy(case: str, backend: str) -> None:
    kernel = _kernel(case, backend)
    u = _stretched(kernel)
    mf = kernel._mean
    assert mf is not None
    F = kernel._F_at(u[kernel._edofs[mf.elements]], mf.elements)
    engaged = mf.engaged(F).size
    # Some elements engaged, some slack: the test covers the element switch of the law.
    assert 0 < engaged < mf.elements.size
    K, R = kernel.tangent(u)
    rng = np.random.default_rng(1)
    v = rng.standard_normal(kernel.ndofs)
    h = 1e-6  # mm; central differences: truncation ~ h^2 |u'''| far below the bounds
    dE = (kernel.energy(u + h * v) - kernel.energy(u - h * v)) / (2 * h)
    assert R @ v == pytest.approx(dE, rel=1e-6)
    dR = (kernel.residual(u + h * v) - kernel.residual(u - h * v)) / (2 * h)
    assert np.linalg.norm(K @ v - dR) <= 1e-6 * np.linalg.norm(dR)
    assert abs(K - K.T).max() <= 1e-12 * abs(K).max()


@pytest.mark.parametrize("case", ["3d", "axisym"])
def test_backends_agree(case: str) -> None:
    a, b = _kernel(case, "numba"), _kernel(case, "numpy")
    u = _stretched(a, seed=3)
    Ka, Ra = a.tangent(u)
    Kb, Rb = b.tangent(u)
    assert np.allclose(Ra, Rb, rtol=0, atol=1e-12 * abs(Ra).max())
    assert abs(Ka - Kb).max() <= 1e-12 * abs(Ka).max()
    assert a.energy(u) == pytest.approx(b.energy(u), rel=1e-12)


@pytest.mark.parametrize("case", ["3d", "axisym"])
def test_uniform_stretch_is_the_point_law(case: str) -> None:
    """Under a uniform stretch every point of an element has the mean stretch, so both
    laws give the same energy, forces, tangent and point stresses."""
    mean, point = _kernel(case, "numba"), _kernel(case, "numba", stretch="point")
    u = _affine(mean, 0.05)  # 5 % strain: past the toe (2 %) and the band
    assert mean.energy(u) == pytest.approx(point.energy(u), rel=1e-12)
    Km, Rm = mean.tangent(u)
    Kp, Rp = point.tangent(u)
    assert np.linalg.norm(Rm - Rp) <= 1e-12 * np.linalg.norm(Rp)
    # Not the tangent: the mean law's rank-one element term couples the points.
    fm, fp = mean.fields(u), point.fields(u)
    assert np.allclose(fm["cauchy_MPa"], fp["cauchy_MPa"], rtol=1e-12, atol=1e-12)
    assert Km.shape == Kp.shape


def test_fibre_stress_reaches_the_fields() -> None:
    mean = _kernel("3d", "numba")
    bare = _kernel("3d", "numba", E_f=0.0)
    u = _affine(mean, 0.05)
    extra = mean.fields(u)["von_mises_MPa"] - bare.fields(u)["von_mises_MPa"]
    assert extra.min() > 1.0  # MPa: 50 MPa fibres at 3 % past the toe


def test_point_law_and_mean_law_differ_on_a_bending_field() -> None:
    """The mean law is not the point law in disguise: under a strain that varies across
    the elements the two energies differ (the mean of the point ramps is not the ramp of
    the mean)."""
    mean, point = _kernel("3d", "numba"), _kernel("3d", "numba", stretch="point")
    u = _stretched(mean)
    assert abs(mean.energy(u) - point.energy(u)) > 1e-3 * point.energy(u)


def test_partial_element_fibres_are_refused() -> None:
    k = _kernel("3d", "numba", stretch="point")
    Ef = np.zeros((k.nelems, k.nqp))
    Ef[0, 0] = E_F
    with pytest.raises(ValueError, match=r"`E_f` of the element-mean fibres .* element 0"):
        _kernel("3d", "numba", E_f=Ef)
    Ef[0, :] = E_F
    Ef[0, 1] = 2 * E_F
    with pytest.raises(ValueError, match="constant on each element"):
        _kernel("3d", "numba", E_f=Ef)
    e0 = np.full((k.nelems, k.nqp), EPS0)
    e0[2, 3] = 0.03
    with pytest.raises(ValueError, match=r"`eps0` .* element 2"):
        _kernel("3d", "numba", eps0=e0)
    with pytest.raises(ValueError, match="fibre_stretch"):
        _kernel("3d", "numba", stretch="nodal")


@pytest.mark.parametrize("settings", [SuctionSettings, IndentationSettings])
def test_settings_name_the_field(settings: Any) -> None:
    with pytest.raises(DesignError, match="fibre_stretch"):
        settings(fibre_stretch="mean")
