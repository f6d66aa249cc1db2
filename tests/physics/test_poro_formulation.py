"""``physics.poro``: the laws, the DOF layout of porous and solid regions, and the u-p
residual's consistent tangent against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest
from skfem import MeshTet, MeshTri

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError
from tissuebench.physics.body import forearm_fibres
from tissuebench.physics.poro.formulation import PoroKernel, StepData
from tissuebench.physics.poro.laws import (
    HolmesMow, NeoHookean, Region, consolidation_coefficient, permeability, porosity,
)
from tissuebench.physics.solver.kernel import AXISYM_SKIN_FIBRES


def test_permeability_and_porosity_of_the_issue_s_layers() -> None:
    # k = K / gamma_w with gamma_w = 9820 N/m^3: 1e-6 m/s = 1e-3 mm/s over 9.82e-6 N/mm^3.
    assert permeability(1e-6) == pytest.approx(101.8330, rel=1e-6)
    assert permeability(1e-7) == pytest.approx(10.18330, rel=1e-6)
    assert porosity(0.86) == pytest.approx(0.86 / 1.86)
    assert porosity(0.13) == pytest.approx(0.13 / 1.13)
    # c = k M, M = E (1 - nu) / ((1 + nu) (1 - 2 nu)): muscle E 100 kPa, nu 0.4.
    assert consolidation_coefficient(0.1, 0.4, 10.0) == pytest.approx(10.0 * 0.1 * 0.6 / 0.28)


@pytest.mark.parametrize("kwargs, field", [
    ({"conductivity_m_per_s": -1e-6, "void_ratio": 0.5}, "conductivity_m_per_s"),
    ({"conductivity_m_per_s": 1e-6}, "void_ratio"),
    ({"holmes_mow": HolmesMow(1.0, 1.0)}, "holmes_mow"),
])
def test_region_refuses_bad_fluid_constants(kwargs: dict, field: str) -> None:
    with pytest.raises(DesignError) as exc:
        Region(NeoHookean(0.1, 0.4), **kwargs)
    assert exc.value.field == field


def test_law_of_a_layer_keeps_its_fibres_only_with_directions() -> None:
    skin = presets.tissue("suction-poro").skin
    law = NeoHookean.of_layer(skin, forearm_fibres)
    assert (law.E_MPa, law.nu, law.eps0, law.E_f_MPa) == (skin.E_MPa, skin.nu, skin.eps0,
                                                         skin.E_f_MPa)
    with pytest.raises(DesignError):
        NeoHookean(0.93, 0.4, eps0=0.02, E_f_MPa=4400.0)  # fibres without directions
    assert NeoHookean.of_layer(presets.tissue("suction-poro").muscle).eps0 is None


def _two_regions(mesh, kinematics: str, fibres: bool, holmes_mow: HolmesMow | None):
    nel = mesh.t.shape[1]
    centre = mesh.p[:, mesh.t].mean(axis=1)
    upper = np.flatnonzero(centre[-1] > np.median(centre[-1]))
    dirs = (np.array(AXISYM_SKIN_FIBRES) if kinematics == "axisymmetric"
            else np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    skin = NeoHookean(0.93, 0.4, 0.01 if fibres else None, 44.0 if fibres else 0.0,
                      dirs if fibres else None)
    regions = {"skin": Region(skin, 1e-6, 0.86, holmes_mow),
               "adipose": Region(NeoHookean(0.2, 0.3))}
    return PoroKernel(mesh, regions, {"skin": upper,
                                      "adipose": np.setdiff1d(np.arange(nel), upper)},
                      kinematics=kinematics)


CASES = [
    ("plane_strain", False, None),
    ("axisymmetric", True, HolmesMow(2.0, 1.5)),
    ("3d", True, HolmesMow(1.0, 2.0)),
]


@pytest.mark.parametrize("kinematics, fibres, holmes_mow", CASES,
                         ids=[c[0] for c in CASES])
def test_tangent_matches_central_differences(kinematics: str, fibres: bool,
                                             holmes_mow: HolmesMow | None) -> None:
    """Random state of both fields in a porous and a solid region, a step in progress
    (dt > 0, J_n != 1); the fibres stretched past their toe where present."""
    if kinematics == "3d":
        mesh = MeshTet.init_tensor(np.linspace(0, 1, 2), np.linspace(0, 1, 2),
                                   np.linspace(0, 1, 3))
    else:
        mesh = MeshTri.init_tensor(np.linspace(0.5, 1.5, 3), np.linspace(0.0, 1.0, 4))
    kern = _two_regions(mesh, kinematics, fibres, holmes_mow)
    rng = np.random.default_rng(7)
    x = np.zeros(kern.ndofs)
    nu = kern.ndofs_u
    x[:nu] = rng.normal(scale=0.01, size=nu)
    if fibres:  # a 3 % lateral stretch engages the fibres (toe 1 %)
        coords = kern.basis.doflocs
        x[:nu:kern.dim] += 0.03 * coords[0, ::kern.dim]
    x[nu:] = rng.normal(scale=0.01, size=kern.ndofs_p)
    step = StepData(3e-3, 1.0 + 0.01 * rng.normal(size=(kern.nelems, kern.nqp)),
                    kern.initial_history())
    K = kern.assemble(x, step).tangent.toarray()
    h = 1e-6
    fd = np.empty_like(K)
    for j in range(kern.ndofs):
        e = np.zeros(kern.ndofs)
        e[j] = h
        fd[:, j] = (kern.assemble(x + e, step, False).residual
                    - kern.assemble(x - e, step, False).residual) / (2 * h)
    # Blocks of both fields; central differences with h = 1e-6 agree to at most 1.0e-9 of
    # each block's largest entry (docs/validation.md, Porohyperelastic core: tangent).
    for rows, cols in ((slice(0, nu), slice(0, nu)), (slice(0, nu), slice(nu, None)),
                       (slice(nu, None), slice(0, nu)), (slice(nu, None), slice(nu, None))):
        block, ref = K[rows, cols], fd[rows, cols]
        assert np.abs(ref).max() > 0.0
        assert np.abs(block - ref).max() <= 1e-7 * np.abs(ref).max()
    if fibres:  # the fibres did contribute: the tangent without them differs
        plain = PoroKernel(mesh, {n: Region(NeoHookean(r.law.E_MPa, r.law.nu),
                                            r.conductivity_m_per_s, r.void_ratio, r.holmes_mow)
                                  for n, r in kern.regions.items()}, kern.subdomains,
                           kinematics=kinematics)
        assert np.abs(plain.assemble(x, step).tangent.toarray() - K).max() > 1e-3 * np.abs(K).max()


def test_pressure_unknowns_only_on_porous_elements() -> None:
    """A column of a porous upper half on a solid lower half: pressure DOFs on the
    vertices of porous elements (the interface included), none below."""
    mesh = MeshTri.init_tensor(np.linspace(0, 1, 3), np.linspace(0, 2, 5))
    kern = _two_regions(mesh, "plane_strain", False, None)
    porous_vertices = np.unique(mesh.t[:, kern.subdomains["skin"]])
    assert kern.ndofs_p == porous_vertices.size
    np.testing.assert_array_equal(kern.pressure_vertices, porous_vertices)
    assert np.all(mesh.p[1, kern.pressure_vertices] >= 1.0 - 1e-12)  # interface at y = 1
    assert np.any(np.isclose(mesh.p[1, kern.pressure_vertices], 1.0))
    # No pressure term reaches a displacement DOF of the solid region's interior.
    x = np.zeros(kern.ndofs)
    x[kern.ndofs_u:] = 1e-3
    R = kern.assemble(x, StepData(0.0, np.ones((kern.nelems, kern.nqp)),
                                  kern.initial_history()), False).residual
    solid_only = np.setdiff1d(kern.basis.element_dofs[:, kern.subdomains["adipose"]],
                              kern.basis.element_dofs[:, kern.subdomains["skin"]])
    assert np.all(R[solid_only] == 0.0)


def test_residual_vanishes_at_rest_and_under_a_rigid_rotation() -> None:
    mesh = MeshTet.init_tensor(*[np.linspace(0, 1, 2)] * 3)
    kern = _two_regions(mesh, "3d", True, HolmesMow(1.0, 1.0))
    step = StepData(1e-2, np.ones((kern.nelems, kern.nqp)), kern.initial_history())
    x = np.zeros(kern.ndofs)
    assert np.abs(kern.assemble(x, step, False).residual).max() == 0.0
    c, s = np.cos(0.7), np.sin(0.7)
    Q = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    X = kern.basis.doflocs[:, ::3]
    x[:kern.ndofs_u] = (Q @ X - X).T.ravel()
    assert np.abs(kern.assemble(x, step, False).residual).max() < 1e-13


def test_surface_load_totals_the_loaded_area() -> None:
    mesh = MeshTri.init_tensor(np.linspace(1.0, 3.0, 3), np.linspace(0.0, 1.0, 2))
    top = mesh.facets_satisfying(lambda p: p[1] > 1.0 - 1e-9)
    for kin, area in (("plane_strain", 2.0), ("axisymmetric", np.pi * (3.0**2 - 1.0**2))):
        kern = PoroKernel(mesh, {"a": Region(NeoHookean(0.1, 0.4), 1e-7, 0.1)},
                          kinematics=kin)
        f = kern.surface_load(top)  # unit pressure against the outward normal (+y)
        assert f[1::2].sum() == pytest.approx(-area, rel=1e-12)
        assert f[0::2].sum() == pytest.approx(0.0, abs=1e-12)
        g = kern.surface_load(top, [1.0, 0.0])
        assert g[0::2].sum() == pytest.approx(area, rel=1e-12)


def test_kernel_refuses_a_mesh_of_the_wrong_kind_and_a_partial_partition() -> None:
    tri = MeshTri.init_tensor(np.linspace(0, 1, 2), np.linspace(0, 1, 2))
    reg = {"a": Region(NeoHookean(0.1, 0.4), 1e-7, 0.1)}
    with pytest.raises(DesignError):
        PoroKernel(tri, reg, kinematics="3d")
    with pytest.raises(DesignError):
        PoroKernel(tri, reg, {"a": np.array([0])}, kinematics="plane_strain")
    with pytest.raises(DesignError):
        PoroKernel(tri, reg, kinematics="plane_strain", intorder=3)  # a negative weight
