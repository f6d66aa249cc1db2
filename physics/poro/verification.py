"""The verification problems of the porohyperelastic formulation, shared by the tests and
``benchmarks.bench_poro``: meshes, conditions, probes and errors against the references
of :mod:`physics.poro.closed_forms`. Records: docs/validation.md, Porohyperelastic core.

* :func:`column`: a laterally confined column (plane strain or 3D), drained and loaded at
  its top: Terzaghi's consolidation, the confined-compression creep, and with a solid
  (not porous) base layer the two-region check of an impermeable interface.
* :func:`mandel`: Mandel's problem on the quarter slab, the plates as tied DOFs.
* :func:`block`: a bonded block compressed at finite strain, for the drained and undrained
  limits against the project's single-phase hyperelastic kernel (:func:`single_phase`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from skfem import CellBasis, ElementTetP2, ElementVector, MeshTet, MeshTri

from tissuebench.physics.poro import closed_forms as cf
from tissuebench.physics.poro.formulation import PoroKernel
from tissuebench.physics.poro.laws import (
    HolmesMow, NeoHookean, Region, consolidation_coefficient, permeability,
)
from tissuebench.physics.poro.stepping import (
    Fixed, Load, Plate, PorePressure, PoroProblem, PoroRun, PoroState,
)
from tissuebench.physics.solver.kernel import HyperelasticKernel
from tissuebench.physics.solver.newton import NewtonSettings, NewtonStats, newton

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

_TOL = 1e-9


def graded(length_mm: float, cells: int, ratio: float) -> Array:
    """``cells + 1`` coordinates from 0 to ``length_mm`` whose cells shrink geometrically
    by ``ratio`` (0, 1] towards ``length_mm`` (the drained end's boundary layer)."""
    sizes = ratio ** np.arange(cells)
    x = np.concatenate([[0.0], np.cumsum(sizes / sizes.sum() * length_mm)])
    x[-1] = length_mm
    return x


def constrained_modulus(E_MPa: float, nu: float) -> float:
    """``M = E (1 - nu) / ((1 + nu) (1 - 2 nu))`` (MPa)."""
    return E_MPa * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))


@dataclass(frozen=True, eq=False)
class ColumnCase:
    """A confined column (:func:`column`) and its reference.

    Attributes:
        problem: the poro problem.
        height_mm: porous height (the drainage length), mm.
        solid_mm: height of the solid base layer (0: none), mm.
        load_MPa: the load, MPa.
        ramp_s: its rise time, s (0: a step).
        c_mm2_per_s: consolidation coefficient of the porous layer.
        modulus_MPa: constrained modulus of the porous layer; ``solid_modulus_MPa`` that
            of the base layer.
        top_dofs: vertical displacement DOFs of the top.
        axis_vertices: vertices on the column's axis line in the porous layer and their
            depth below the top (mm).
    """

    problem: PoroProblem
    height_mm: float
    solid_mm: float
    load_MPa: float
    ramp_s: float
    c_mm2_per_s: float
    modulus_MPa: float
    solid_modulus_MPa: float
    top_dofs: IntArray
    axis_vertices: IntArray
    axis_depth_mm: Array

    @property
    def time_scale_s(self) -> float:
        """``H^2 / c``, s."""
        return self.height_mm**2 / self.c_mm2_per_s

    def settlement(self, state: PoroState) -> float:
        """Mean downward displacement of the top, mm."""
        return float(-state.x[self.top_dofs].mean())

    def reference_settlement(self, t_s: Array) -> Array:
        """Series settlement (mm): the solid base's instantaneous compression plus
        Terzaghi's consolidation of the porous layer."""
        instant: Array | float = self.load_MPa * self.solid_mm / self.solid_modulus_MPa
        if self.ramp_s > 0:
            instant = instant * np.minimum(np.asarray(t_s) / self.ramp_s, 1.0)
        return instant + cf.terzaghi_settlement(t_s, self.height_mm, self.c_mm2_per_s,
                                                self.load_MPa, self.modulus_MPa, self.ramp_s)

    def errors(self, result: PoroRun, pressures: dict[float, Array] | None = None
               ) -> dict[str, float]:
        """``settlement_error``: max over the records of ``|s - s_ref| / s_inf``;
        ``pressure_error``: max over the given ``{t: nodal p}`` (t > 0) of
        ``|p - p_ref| / load`` on the axis vertices."""
        r = result.records
        s_inf = self.load_MPa * (self.height_mm / self.modulus_MPa
                                 + self.solid_mm / self.solid_modulus_MPa)
        s = r["settlement_mm"].to_numpy()
        err = np.abs(s - self.reference_settlement(r["t_s"].to_numpy())) / s_inf
        out = {"settlement_error": float(err.max())}
        if pressures:
            pe = 0.0
            for t, p in pressures.items():
                ref = cf.terzaghi_pressure(self.axis_depth_mm, t, self.height_mm,
                                           self.c_mm2_per_s, self.load_MPa)
                pe = max(pe, float(np.abs(p[self.axis_vertices] - ref).max()) / self.load_MPa)
            out["pressure_error"] = pe
        return out


def column(*, kinematics: str = "plane_strain", height_mm: float = 10.0,
           width_mm: float = 2.0, cells: int = 20, grading: float = 0.8,
           lateral_cells: int = 2,
           E_MPa: float = 0.1, nu: float = 0.4, conductivity_m_per_s: float = 1e-7,
           void_ratio: float = 0.13, load_MPa: float = 1e-5, solid_mm: float = 0.0,
           solid_cells: int = 4, solid_E_MPa: float | None = None,
           holmes_mow: HolmesMow | None = None, intorder: int | None = None,
           ramp_s: float = 0.0) -> ColumnCase:
    """A laterally confined column on rollers, drained and under a dead step load at its
    top (vertical axis: y in plane strain, z in 3D), its porous part graded towards the
    top (ramped over ``ramp_s`` s where > 0); optionally on a solid base layer
    ``solid_mm`` thick (not porous, modulus ``solid_E_MPa``, default ``E_MPa``). Defaults: the muscle (E 100 kPa, nu 0.4,
    K 1e-7 m/s, e 0.13), 10 mm, a load of 1e-4 of the modulus (small strain)."""
    base = np.linspace(0.0, solid_mm, solid_cells + 1) if solid_mm > 0 else np.zeros(1)
    axis = np.concatenate([base[:-1], solid_mm + graded(height_mm, cells, grading)])
    lateral = np.linspace(0.0, width_mm, lateral_cells + 1)
    if kinematics == "3d":
        mesh = MeshTet.init_tensor(lateral, lateral, axis)
    else:
        mesh = MeshTri.init_tensor(lateral, axis)
    d = mesh.dim()
    top_z = solid_mm + height_mm
    porous = Region(NeoHookean(E_MPa, nu), conductivity_m_per_s, void_ratio, holmes_mow)
    centres = mesh.p[d - 1, mesh.t].mean(axis=0)
    regions = {"porous": porous}
    subdomains = {"porous": np.flatnonzero(centres > solid_mm)}
    if solid_mm > 0:
        regions["solid"] = Region(NeoHookean(solid_E_MPa or E_MPa, nu))
        subdomains["solid"] = np.flatnonzero(centres <= solid_mm)
    kernel = PoroKernel(mesh, regions, subdomains, kinematics=kinematics, intorder=intorder)
    f = mesh.facets_satisfying
    fixed = []
    for c in range(d - 1):
        sides = np.concatenate([f(lambda x, c=c: x[c] < _TOL), f(lambda x, c=c: x[c] > width_mm - _TOL)])
        fixed.append(Fixed(kernel.facet_displacement_dofs(sides, c)))
    fixed.append(Fixed(kernel.facet_displacement_dofs(f(lambda x: x[d - 1] < _TOL), d - 1)))
    top = f(lambda x: x[d - 1] > top_z - _TOL)
    down = np.zeros(d)
    down[-1] = -1.0
    factor = (lambda t: load_MPa * min(t / ramp_s, 1.0)) if ramp_s > 0 else load_MPa
    problem = PoroProblem(kernel, fixed=fixed, loads=[Load(kernel.surface_load(top, down),
                                                           factor)],
                          pore_pressure=[PorePressure(kernel.facet_pressure_dofs(top))])
    on_axis = np.all(mesh.p[:d - 1] < _TOL, axis=0) & (mesh.p[d - 1] >= solid_mm - _TOL)
    verts = np.flatnonzero(on_axis)
    verts = verts[np.argsort(mesh.p[d - 1, verts])]
    k = permeability(conductivity_m_per_s)
    return ColumnCase(problem, height_mm, solid_mm, load_MPa, ramp_s,
                      consolidation_coefficient(E_MPa, nu, k), constrained_modulus(E_MPa, nu),
                      constrained_modulus(solid_E_MPa or E_MPa, nu),
                      kernel.facet_displacement_dofs(top, d - 1), verts,
                      top_z - mesh.p[d - 1, verts])


@dataclass(frozen=True, eq=False)
class MandelCase:
    """Mandel's problem on the quarter slab ``[0, a] x [0, b]`` (:func:`mandel`)."""

    problem: PoroProblem
    a_mm: float
    b_mm: float
    force_N_per_mm: float
    nu: float
    G_MPa: float
    c_mm2_per_s: float
    axis_vertices: IntArray
    """Vertices on ``y = 0``, by increasing ``x``."""

    @property
    def time_scale_s(self) -> float:
        """``a^2 / c``, s."""
        return self.a_mm**2 / self.c_mm2_per_s

    @property
    def undrained_pressure_MPa(self) -> float:
        """``p0 = F / (2 a)`` (B = 1, nu_u = 1/2)."""
        return self.force_N_per_mm / (2.0 * self.a_mm)

    def reference_pressure(self, t_s: float) -> Array:
        x = self.problem.kernel.mesh.p[0, self.axis_vertices]
        return cf.mandel_pressure(x, t_s, self.a_mm, self.force_N_per_mm, self.nu,
                                  self.c_mm2_per_s)

    def reference_plate(self, t_s: Array) -> Array:
        return cf.mandel_plate_displacement(t_s, self.a_mm, self.b_mm, self.force_N_per_mm,
                                            self.nu, self.G_MPa, self.c_mm2_per_s)


def mandel(*, a_mm: float = 10.0, b_mm: float = 2.0, cells_x: int = 16, cells_y: int = 3,
           grading: float = 0.85, E_MPa: float = 0.1, nu: float = 0.4,
           conductivity_m_per_s: float = 1e-7, void_ratio: float = 0.13,
           force_N_per_mm: float = 1e-5) -> MandelCase:
    """Mandel's problem (plane strain): rollers on ``x = 0`` and ``y = 0``, a rigid
    frictionless impermeable plate on ``y = b`` pressed by ``force_N_per_mm`` (N per mm
    of thickness, on the half-width), drained at ``x = a``; the mesh graded towards the
    drained side. Defaults: the muscle's constants, a load of 1e-4 of its modulus."""
    mesh = MeshTri.init_tensor(graded(a_mm, cells_x, grading), np.linspace(0.0, b_mm, cells_y + 1))
    kernel = PoroKernel(mesh, {"slab": Region(NeoHookean(E_MPa, nu), conductivity_m_per_s,
                                              void_ratio)}, kinematics="plane_strain")
    f = mesh.facets_satisfying
    problem = PoroProblem(
        kernel,
        fixed=[Fixed(kernel.facet_displacement_dofs(f(lambda x: x[0] < _TOL), 0)),
               Fixed(kernel.facet_displacement_dofs(f(lambda x: x[1] < _TOL), 1))],
        plates=[Plate(kernel.facet_displacement_dofs(f(lambda x: x[1] > b_mm - _TOL), 1),
                      -force_N_per_mm)],
        pore_pressure=[PorePressure(kernel.facet_pressure_dofs(f(lambda x: x[0] > a_mm - _TOL)))])
    axis = np.flatnonzero(mesh.p[1] < _TOL)
    axis = axis[np.argsort(mesh.p[0, axis])]
    k = permeability(conductivity_m_per_s)
    return MandelCase(problem, a_mm, b_mm, force_N_per_mm, nu, E_MPa / (2 * (1 + nu)),
                      consolidation_coefficient(E_MPa, nu, k), axis)


@dataclass(frozen=True, eq=False)
class BlockCase:
    """A block compressed at finite strain (:func:`block`)."""

    problem: PoroProblem
    law: NeoHookean
    compression_mm: float
    time_scale_s: float


def block(*, size_mm: float = 1.0, cells: int = 2, compression: float = 0.15,
          law: NeoHookean | None = None, conductivity_m_per_s: float = 1e-6,
          void_ratio: float = 0.86, supports: str = "bonded", drained: bool = True,
          intorder: int = 2, ramp_s: float | None = None) -> BlockCase:
    """A cube of P2-P1 tetrahedra whose top is lowered by ``compression`` of its height,
    ramped over ``ramp_s`` (s; None: its drainage time ``size^2 / c``; 0: a step at
    ``t = 0``). ``supports="bonded"``: base fixed, top held laterally (a finite-strain
    barrelling, not homogeneous); ``"rollers"``: base, ``x = 0`` and ``y = 0`` on rollers,
    sides free (a homogeneous uniaxial compression). Drained through its sides where
    ``drained``, else sealed. Default law: the skin's matrix with fibres along x and y
    (``suction-poro``: E 930 kPa, nu 0.4, toe 2.22 %, 4.4 GPa)."""
    law = law or NeoHookean(0.93, 0.4, 0.0222, 4400.0, np.array([[1.0, 0, 0], [0, 1.0, 0]]))
    x = np.linspace(0.0, size_mm, cells + 1)
    mesh = MeshTet.init_tensor(x, x, x)
    kernel = PoroKernel(mesh, {"skin": Region(law, conductivity_m_per_s, void_ratio)},
                        kinematics="3d", intorder=intorder)
    f = mesh.facets_satisfying
    bottom, top = f(lambda p: p[2] < _TOL), f(lambda p: p[2] > size_mm - _TOL)
    sides = f(lambda p: (p[0] < _TOL) | (p[0] > size_mm - _TOL) | (p[1] < _TOL)
              | (p[1] > size_mm - _TOL))
    dz = compression * size_mm
    c = consolidation_coefficient(law.E_MPa, law.nu, permeability(conductivity_m_per_s))
    T = size_mm**2 / c
    if supports == "bonded":
        fixed = [Fixed(kernel.facet_displacement_dofs(bottom, i)) for i in range(3)]
        fixed += [Fixed(kernel.facet_displacement_dofs(top, i)) for i in range(2)]
    else:
        fixed = [Fixed(kernel.facet_displacement_dofs(bottom, 2)),
                 Fixed(kernel.facet_displacement_dofs(f(lambda p: p[0] < _TOL), 0)),
                 Fixed(kernel.facet_displacement_dofs(f(lambda p: p[1] < _TOL), 1))]
    ramp = T if ramp_s is None else float(ramp_s)
    fixed.append(Fixed(kernel.facet_displacement_dofs(top, 2),
                       (lambda t: -dz * min(t / ramp, 1.0)) if ramp > 0 else -dz, name="top"))
    pp = [PorePressure(kernel.facet_pressure_dofs(sides))] if drained else []
    return BlockCase(PoroProblem(kernel, fixed=fixed, pore_pressure=pp), law, dz, T)


def single_phase(problem: PoroProblem, law: NeoHookean, t_s: float,
                 nu: float | None = None, increments: int = 5) -> tuple[Array, Array]:
    """The project's single-phase hyperelastic solution of a poro problem's solid: the
    ``HyperelasticKernel`` on the same mesh and quadrature with ``law`` (where ``nu`` is
    given: that Poisson's ratio at the law's shear modulus, the undrained limit as
    ``nu -> 1/2``), the displacements of the problem's fixed
    sets at ``t_s`` prescribed in ``increments`` Newton solves (``physics.solver.newton``);
    no loads, plates or pore pressure. Returns (displacement DOFs mm, internal forces N)."""
    kp = problem.kernel
    elem = ElementVector(ElementTetP2()) if kp.kinematics == "3d" else kp.basis.elem
    basis = CellBasis(kp.mesh, elem, intorder=kp.intorder)
    # The same shear modulus 2 C10 = E / (2 (1 + nu)) at another Poisson's ratio.
    E = law.E_MPa if nu is None else law.E_MPa * (1.0 + nu) / (1.0 + law.nu)
    kern = HyperelasticKernel(basis, E, law.nu if nu is None else nu,
                              axisymmetric=kp.kinematics == "axisymmetric",
                              eps0=law.eps0 or 0.0, E_f=law.E_f_MPa if law.eps0 else 0.0,
                              fibre_directions=law.fibre_directions, smoothing=law.smoothing,
                              backend="numpy")
    held = np.concatenate([np.asarray(c.dofs, dtype=np.int64) for c in problem.fixed])
    target = np.concatenate([np.full(np.size(c.dofs), float(c.value_mm(t_s))
                                     if callable(c.value_mm) else float(c.value_mm))
                             for c in problem.fixed])
    free = np.setdiff1d(np.arange(kern.ndofs), held)
    u = np.zeros(kern.ndofs)
    stats = NewtonStats()

    def evaluate(v: Array, want: bool) -> tuple[float, Array, Any]:
        if want:
            K, r = kern.tangent(v)
            return kern.energy(v), r, K
        r = kern.residual(v)
        return kern.energy(v), r, None

    scale: Callable[[Array], float] = lambda v: float(np.linalg.norm(kern.residual(v)))
    for i in range(1, increments + 1):
        u[held] = target * i / increments
        u = newton(u, free, evaluate, lambda v: kern.min_jacobian(v) > 0.0, scale,
                   NewtonSettings(rtol=1e-10, atol_N=1e-13, max_iterations=50), stats)
    return u, kern.residual(u)
