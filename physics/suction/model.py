"""The suction head on the 3D forearm: the model's set-up and its equilibrium at one load.

Model. The tissue body (``physics.body``: the forearm's skin, adipose and muscle with
supports and fibres, or a flat block) is a finite-strain compressible neo-Hookean solid on
P2 tetrahedra (``intorder=6``: the fibres' strain limiter needs it, see
:class:`SuctionSettings`; ``physics.solver.kernel``). The rim of the head is a rigid body
(``physics.suction.rim``: the saddle face of the head's ``fit_radius_mm`` cylinder with
rounded edges) enforced by the penalty / augmented-Lagrangian contact of
``physics.solver.contact``, frictionless by default, with Coulomb friction where
``contact.friction`` > 0; it is first lowered by the pre-compression. (``rim="slide"``, a
bilateral frictionless rim without lift-off, and ``"bonded"`` are simpler, stiffer
alternatives.) The pressure is a dead load (``physics.suction.load``), raised by
``physics.suction.stepping``; unstable states are switched to the stable branch
(``physics.suction.stability``; with friction refused instead).

Reading. The rise is the displacement along ``N0`` of the skin's material point at the
aperture centre (interpolated in the P2 field), at full pressure; the curve is the rise per
increment, with the dome profile along both ellipse axes.

Shortcuts (stated): the load acts on the reference area, not the stretched one (the
source's load also did not follow the surface); the rim's plan outline is the first-order
offset of the aperture ellipse (``physics.suction.rim``); in the half and quarter models
forces are reported for the whole device (times 2 or 4).

Over 400 lines: the set-up and the equilibrium's contact multiplier loop share the
model's bases, rim and contact state; the stepping and the stability are split out.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import scipy.sparse as sp
from skfem import CellBasis, ElementTetP2, ElementVector, FacetBasis

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.designspace.tissue import Layer, TissueStack
from tissuebench.meshing.forearm3d import build_forearm_mesh
from tissuebench.meshing.tagged import ADIPOSE, LAYERS, MUSCLE, SKIN, SURFACE, TaggedMesh
from tissuebench.physics.body import SuctionBody, forearm_body, tissue_materials
from tissuebench.physics.solver.checkpoint import Checkpoint, problem_key
from tissuebench.physics.solver.contact import ContactState, RigidContact, remember_last, stalled
from tissuebench.physics.solver.kernel import HyperelasticKernel
from tissuebench.physics.solver.linsolve import SymmetricSolver
from tissuebench.physics.solver.newton import (
    NewtonFailure, NewtonSettings, NewtonStats, newton, uzawa_stage,
)
from tissuebench.physics.solver.state import SolvedState
from tissuebench.physics.suction import stability, stepping
from tissuebench.physics.suction.load import N0, pressure_load
from tissuebench.physics.suction.probe import SurfaceProbe
from tissuebench.physics.suction.result import SuctionResult
from tissuebench.physics.suction.rim import RimGap, SlideRim
from tissuebench.physics.suction.settings import SuctionSettings, aperture_mesh_sizes

__all__ = ["SuctionModel", "SuctionState", "suck", "suction_model", "vector_dof_components"]


def vector_dof_components(basis: CellBasis) -> np.ndarray:
    """The component (0, 1, 2 for x, y, z) of every DOF of a 3D vector basis: scikit-fem's
    vector element numbers the components of each vertex's, edge's, facet's and cell's
    DOFs in turn (rows of ``nodal_dofs`` etc.).

    Raises:
        RuntimeError: a DOF on none of them.
    """
    comp = np.full(basis.N, -1)
    for dofs in (basis.nodal_dofs, basis.edge_dofs, basis.facet_dofs, basis.interior_dofs):
        for row in range(dofs.shape[0]):
            comp[dofs[row]] = row % 3
    if np.any(comp < 0):
        raise RuntimeError("vector_dof_components: a DOF of no vertex, edge, facet or cell")
    return comp


@dataclasses.dataclass(frozen=True)
class SuctionState(SolvedState):
    """A suction model's converged state with its sealed state (``SuctionModel.sealed``:
    after the rim's pre-compression, before the pressure) and the contact penalties
    (MPa/mm per rim point) that the sealed state converged with (None: no contact rim)."""

    sealed: SolvedState | None = None
    sealed_penalty: np.ndarray | None = None


class SuctionModel:
    """Mesh, bases, kernel, rim and load of one suction head on one tissue body.

    Args:
        design: the suction head (aperture, rim width, pre-compression, pressure).
        body: the tissue; see :func:`forearm_body` (or build one for a flat block).
        settings: solver settings.
    """

    def __init__(self, design: SuctionHeadDesign, body: SuctionBody,
                 settings: SuctionSettings | None = None) -> None:
        self.design, self.body = design, body
        s = self.settings = settings or SuctionSettings()
        self.pressure_MPa = design.pressure_MPa if s.pressure_MPa is None else s.pressure_MPa
        m = body.mesh.mesh
        element = ElementVector(ElementTetP2())
        self.basis = CellBasis(m, element, intorder=s.intorder)
        self.ndofs = int(self.basis.N)
        a, b, w = design.semi_major_mm, design.semi_minor_mm, design.rim_width_mm
        self.rim = RimGap(a, b, w, min(s.rim_edge_radius_mm, w / 2), body.apex_z_mm,
                          design.fit_radius_mm if body.curved else None)
        surface = body.mesh.boundaries[SURFACE]
        fp = m.p[:, m.facets[:, surface]]  # (3, 3 vertices, nf)
        # The upper half of a forearm (its underside has the same plan coordinates).
        top = fp[2].mean(axis=0) > 0.0 if body.curved else np.ones(surface.size, bool)
        xy = fp.transpose(1, 2, 0).reshape(-1, 3)
        d, _ = self.rim.plan_distance(xy)
        d = d.reshape(3, -1)
        fixed = [self.basis.get_dofs(facets).all([f"u^{c + 1}" for c in comps])
                 for facets, comps in body.supports]
        self.contact: RigidContact | None = None
        self.slide: SlideRim | None = None
        if s.rim == "contact":
            near = top & (d.max(axis=0) >= -s.contact_margin_mm) & \
                (d.min(axis=0) <= w + s.contact_margin_mm)
            self.contact_basis = FacetBasis(m, element, facets=surface[near],
                                            intorder=s.surface_intorder)
        elif s.rim == "slide":
            self.slide = SlideRim(self.basis, surface[top], self.rim,
                                  design.rim_precompression_mm)
        elif s.rim == "bonded":
            # Every surface node (vertex or edge midpoint) under the rim footprint, so a
            # mesh coarser than the rim still holds the skin there.
            dofs = self.basis.get_dofs(surface[top]).all()
            d_dof, _ = self.rim.plan_distance(self.basis.doflocs[:, dofs].T)
            under = dofs[(d_dof >= 0.0) & (d_dof <= w)]
            if under.size == 0:
                raise DesignError("rim_width_mm", w, "wider than the mesh spacing",
                                  "no skin node lies under the bonded rim")
            fixed.append(under)
        self.fixed = np.unique(np.concatenate(fixed))
        self.free = np.setdiff1d(np.arange(self.ndofs), self.fixed)
        if self.slide is not None:
            self._free_q = np.setdiff1d(self.free, self.slide.removed)
        rho = np.sqrt((fp[0] / b) ** 2 + (fp[1] / a) ** 2)
        loaded = surface[top & (rho.min(axis=0) < 1.0)]
        self.load_unit = pressure_load(FacetBasis(m, element, facets=loaded,
                                                  intorder=max(s.surface_intorder, 6)),
                                       a, b, s.profile, s.cap_height)
        self._load_scale = float(np.abs(self.load_unit).sum()) * self.pressure_MPa
        # One per mesh: its symbolic analysis is reused.
        self._linear = SymmetricSolver(self.settings.precision)
        self._h_ref = float(body.mesh.info.get("sizes", {}).get("h_fine_mm", 1.0))
        n = s.profile_points
        self._profile_s = {"major": np.linspace(0.0, a + w, n),
                           "minor": np.linspace(0.0, b + w, n)}
        zero = np.zeros(n)
        xy = np.vstack([np.zeros((1, 2)), np.column_stack([zero, self._profile_s["major"]]),
                        np.column_stack([self._profile_s["minor"], zero])])
        self.probe = SurfaceProbe(self.basis, surface[top], xy, N0)
        self.with_materials(body.materials)
        # The converged state of the last solve (physics.sensitivity.suction): displacement
        # (mm), rim descent (mm), the contact multipliers it converged with (MPa) and the
        # materials it was solved for.
        self.u: np.ndarray | None = None
        self.descent_mm = 0.0
        self.converged_lam: np.ndarray | None = None
        self.solved_materials: dict[str, Layer] | None = None
        # The sealed state of the last solve (after the rim's pre-compression, before the
        # pressure; the unloaded state where the rim is not lowered), with the contact
        # penalties it converged with (MPa/mm per rim point; None without a contact rim):
        # the local sensitivity of the rise from the seal linearises it too.
        self.sealed: SolvedState | None = None
        self.sealed_penalty: np.ndarray | None = None
        # The Newton counters of the solve in progress (or the last one): a progress
        # heartbeat reads its iterations from another thread.
        self.newton_stats: NewtonStats | None = None
        self._switched = False
        self._descending = False  # the last-resort descent of SuctionSettings.branch_follow
        self._branch_shift: float | None = None  # convexify shift (N/mm) after a switch
        # With friction: the rim's contact state at the last converged equilibrium (the
        # multipliers it converged with), committed by the stepping (commit_friction).
        self._converged_contact: ContactState | None = None

    # ------------------------------------------------------------------------------------
    def material_kernel(self, tissue: TissueStack) -> HyperelasticKernel:
        """The kernel of this mesh with the materials of ``tissue`` (thicknesses unused;
        same basis and sparsity pattern); the model itself is not changed."""
        return self._kernel_for(tissue_materials(tissue))

    def _kernel_for(self, materials: Mapping[str, Layer]) -> HyperelasticKernel:
        mesh = self.body.mesh
        nel = mesh.mesh.t.shape[1]
        E, nu, eps0, E_f = (np.zeros(nel) for _ in range(4))
        for name, idx in mesh.subdomains.items():
            if name not in materials:
                raise DesignError("materials", sorted(materials), f"a layer for every subdomain "
                                  f"({', '.join(mesh.subdomains)})")
            layer = materials[name]
            E[idx], nu[idx] = layer.E_MPa, layer.nu
            if layer.eps0 is not None:
                eps0[idx], E_f[idx] = layer.eps0, layer.E_f_MPa
        dirs = self.body.fibre_directions if np.any(E_f > 0) else None
        if dirs is None and np.any(E_f > 0):
            raise DesignError("fibre_directions", None, "a callable for a body with fibres")
        if hasattr(self, "kernel"):
            return self.kernel.with_materials(E, nu, eps0=eps0, E_f=E_f, fibre_directions=dirs)
        return HyperelasticKernel(self.basis, E, nu, eps0=eps0, E_f=E_f, fibre_directions=dirs,
                                  smoothing=self.settings.fibre_smoothing)

    def state(self) -> SuctionState:
        """The state of the last converged solve, with its sealed state (restore it with
        :meth:`restore`)."""
        return SuctionState(self.u, self.converged_lam, self.descent_mm, self.solved_materials,
                            self.sealed, self.sealed_penalty)

    def restore(self, state: SolvedState) -> "SuctionModel":
        """Put the model back at a state taken by :meth:`state` (same mesh); returns it. A
        plain :class:`SolvedState` leaves no sealed state."""
        self.u, self.converged_lam = state.u_mm, state.contact_MPa
        self.descent_mm, self.solved_materials = state.descent_mm, state.materials
        sealed = state if isinstance(state, SuctionState) else None
        self.sealed = None if sealed is None else sealed.sealed
        self.sealed_penalty = None if sealed is None else sealed.sealed_penalty
        return self

    def with_materials(self, materials: Mapping[str, Layer]) -> "SuctionModel":
        """Set the materials per subdomain (same mesh and sparsity pattern). Returns self.

        ``tissue`` becomes the stack of the skin, adipose and muscle layers where the body
        has exactly those subdomains (the forearm), else None (a block)."""
        self.kernel: HyperelasticKernel = self._kernel_for(materials)
        self.materials = dict(materials)
        self.tissue: TissueStack | None = (
            TissueStack(materials[SKIN], materials[ADIPOSE], materials[MUSCLE])
            if set(materials) == set(LAYERS) else None)
        if self.settings.rim == "contact":
            surface_E = max(layer.E_MPa for layer in materials.values())
            if SKIN in materials:
                surface_E = materials[SKIN].E_MPa
            eps = self.settings.contact.penalty_factor * surface_E / self._h_ref
            c = self.settings.contact
            self.contact = RigidContact(self.contact_basis, False, eps, c.smoothing_MPa,
                                        c.friction, c.stick_penalty_factor)
        return self

    def with_tissue(self, tissue: TissueStack) -> "SuctionModel":
        """Swap the forearm's tissue materials (same mesh). Returns self."""
        return self.with_materials(tissue_materials(tissue))

    # ------------------------------------------------------------------------------------
    @property
    def friction(self) -> float:
        """The rim's Coulomb coefficient (0: frictionless, or no contact rim)."""
        return 0.0 if self.contact is None else self.contact.mu

    def _gap_fn(self, descent: float):  # type: ignore[no-untyped-def]
        """The rim's gap function at ``descent`` (mm); with friction it carries the rim's
        displacement ``(0, 0, -descent)`` (mm), the frame the slip is measured in
        (``physics.solver.contact.device_of``), and answers a repeated query from its last
        result (frictionless: the plain function, as before)."""
        if self.friction <= 0:
            return lambda x: self.rim.gap(x, descent)
        return remember_last(lambda x: self.rim.gap(x, descent), np.array([0.0, 0.0, -descent]))

    def commit_friction(self, u: np.ndarray, descent: float) -> None:
        """Make the converged increment ``u`` (mm; rim at ``descent``, mm) the origin of the
        next increment's slip (``RigidContact.commit_friction``, with the contact state of
        its equilibrium). The stepping calls it once per converged increment, after its
        stability check (which sees the increment's own tangent); frictionless, nothing."""
        if self.friction <= 0:
            return
        assert self.contact is not None and self._converged_contact is not None
        self.contact.commit_friction(u, self._gap_fn(descent), self._converged_contact)

    def _evaluate(self, descent: float, pressure: float):  # type: ignore[no-untyped-def]
        gap_fn = self._gap_fn(descent)
        f_ext = pressure * self.load_unit

        def evaluate(u: np.ndarray, want_tangent: bool):  # type: ignore[no-untyped-def]
            if want_tangent:
                K, r = self.kernel.tangent(u)
            else:
                K, r = None, self.kernel.residual(u)
            # After the assembly: the kernel recalls the energy of the state it just saw.
            energy = self.kernel.energy(u) - float(f_ext @ u)
            r = r - f_ext
            if self.contact is not None:
                c = self.contact.evaluate(u, gap_fn, want_tangent)
                energy += c.energy
                r = r + c.residual
                if K is not None:
                    assert c.tangent is not None
                    K = self.contact.add_to(K, c.tangent)
            return energy, r, K

        return evaluate

    def _admissible(self, u: np.ndarray) -> bool:
        return bool(self.kernel.min_jacobian(u) > 0.0)

    def equilibrium(self, u0: np.ndarray, descent: float, pressure: float,
                    stats: NewtonStats, final: bool = True, convexify: float | None = None
                    ) -> tuple[np.ndarray, float, float]:
        """Converged displacement at one rim descent (mm) and pressure (MPa), with the
        rim force on the model (N) and the largest penetration (mm). ``convexify``
        (N/mm): leave a saddle (``physics.solver.newton.newton``), with ``branch_iterations``.

        Raises:
            NewtonFailure: Newton or the multiplier updates did not converge.
        """
        evaluate = self._evaluate(descent, pressure)
        floor = 1e-3 * self._load_scale + 1e-12
        if convexify is None and (self._descending or (
                self._switched and self.settings.branch_follow)):
            # Past a branch switch the symmetric saddle stays within a fraction of a mm
            # of every later equilibrium, and a plain Newton step is attracted to it:
            # keep descending (see ``SuctionSettings.branch_follow``); likewise after
            # the last-resort descent of a failing increment (``solve``), and
            # throughout the direct stepping (``SuctionSettings.stepping``).
            convexify = self._branch_shift
        newton_settings = (self.settings.newton if final else
                           dataclasses.replace(self.settings.newton,
                                               rtol=self.settings.path_rtol))
        if convexify is not None:
            newton_settings = dataclasses.replace(
                newton_settings, max_iterations=self.settings.branch_iterations)
        if self.slide is not None:
            return self._slide_equilibrium(u0, descent, pressure, stats, floor,
                                           newton_settings)
        if self.contact is None:
            u = newton(u0, self.free, evaluate, self._admissible,
                       lambda v: pressure * float(np.abs(self.load_unit).sum()) + floor,
                       newton_settings, stats, convexify)
            return u, 0.0, 0.0
        contact, gap_fn = self.contact, self._gap_fn(descent)
        frictional = contact.mu > 0
        if frictional:
            # Every converged increment is the next one's slip origin: converged as the
            # reading is (docs/model.md, Friction), with the LU Newton of a tangent that
            # is not symmetric (no CG steps, no descent shifts: physics.solver.newton).
            final, newton_settings = True, self.settings.newton
        lam0 = contact.lam.copy()
        gap_tol = self.settings.contact.gap_tol_mm * (1.0 if final else
                                                      self.settings.increment_gap_factor)

        def scale(v: np.ndarray) -> float:
            st = contact.evaluate(v, gap_fn, False)
            return (float(np.abs(st.force).sum()) + pressure * float(np.abs(self.load_unit).sum())
                    + floor)

        tight = not final  # inexact Uzawa (physics.solver.newton.uzawa_stage) at the end point
        # The reading's state, at the target pressure: no pressed rim point penetrating
        # or held open (ContactState.max_violation_mm, as in indentation). The path's
        # states, a branch switch below the target among them, only seed the next
        # increment: their penetration alone is tested (with friction each is a history,
        # held open nowhere, as the reading).
        reading = frictional or (final and pressure >= self.pressure_MPa * (1.0 - 1e-12))

        def worst(st: Any) -> float:  # the end test's measure, mm
            return float(st.max_violation_mm if reading else st.max_penetration_mm)

        u = u0
        pen_prev = np.inf
        history: list[float] = []  # the end test's measure after each update, mm
        try:
            for _ in range(self.settings.contact.max_updates):
                u, tight = uzawa_stage(
                    u, self.free, evaluate, self._admissible, scale, newton_settings, stats,
                    lambda v: contact.evaluate(v, gap_fn, False).max_penetration_mm,
                    gap_tol, self.settings.path_rtol, tight, convexify,
                    unsymmetric=frictional)
                state = contact.evaluate(u, gap_fn, False)
                history.append(worst(state))
                if history[-1] <= gap_tol:
                    self.converged_lam = contact.lam.copy()  # the state's multipliers
                    if frictional:
                        self._converged_contact = state
                    contact.update_multipliers(state.gap)  # carry the pressures forward
                    return u, float(-(state.force @ N0).sum()), state.max_penetration_mm
                if convexify is not None or self._switched:
                    # Past the instability the largest penetration moves back and forth
                    # between the rim's two sides: stiffen where it does not halve (not
                    # before: it slows the stable loops). At the reading the end test
                    # counts points held open too, and end_test_update stiffens them on a
                    # stall (elsewhere it is the plain uzawa_update). Measured:
                    # docs/validation.md, Suction rim contact: stiffening rules.
                    contact.end_test_update(state, history, pen_prev, gap_tol)
                else:
                    contact.update_multipliers(state.gap)
                    if stalled(history):
                        # The measure has not halved in two updates (rim points at the
                        # aperture's edge taking the load in turn): stiffen there, as past
                        # a branch switch, but only on a stall. Where points penetrate; at
                        # the reading, where none does, at the points held open instead
                        # (not both). Measured: docs/validation.md, Suction rim contact:
                        # stiffening rules.
                        held = reading and state.max_penetration_mm <= gap_tol
                        contact.stiffen(state.gap, gap_tol,
                                        pressure=state.pressure if held else None)
                pen_prev = state.max_penetration_mm
        except NewtonFailure:
            contact.lam = lam0
            raise
        contact.lam = lam0
        raise NewtonFailure(f"rim {'gap at a pressed point' if reading else 'penetration'} "
                            f"{worst(state):.2e} mm above {gap_tol:.2e} mm after "
                            f"{self.settings.contact.max_updates} multiplier updates")

    def _slide_equilibrium(self, u0: np.ndarray, descent: float, pressure: float,
                           stats: NewtonStats, floor: float, newton_settings: NewtonSettings
                           ) -> tuple[np.ndarray, float, float]:
        """Newton in the slide rim's reduced coordinates ``q`` (:class:`SlideRim`)."""
        slide = self.slide
        assert slide is not None
        T, up = slide.T, slide.particular(descent)
        evaluate = self._evaluate(descent, pressure)
        load = pressure * float(np.abs(self.load_unit).sum())

        def evaluate_q(q: np.ndarray, want_tangent: bool):  # type: ignore[no-untyped-def]
            energy, r, K = evaluate(T @ q + up, want_tangent)
            return energy, T.T @ r, None if K is None else (T.T @ K @ T).tocsr()

        def scale(q: np.ndarray) -> float:
            _, r, _ = evaluate(T @ q + up, False)
            return load + float(np.abs(slide.normal_reactions(r)).sum()) + floor

        q = newton(slide.reduce(u0, up), self._free_q, evaluate_q,
                   lambda q: self._admissible(T @ q + up), scale, newton_settings, stats)
        u = T @ q + up
        _, r, _ = evaluate(u, False)
        # The rim pushes the skin with -(n . r) n per node; its force on the head along n0.
        force = -float(slide.normal_reactions(r) @ (slide.normals @ N0))
        return u, force, 0.0

    # ------------------------------------------------------------------------------------
    # Stability (physics.suction.stability).
    def negative_eigenvalues(self, u: np.ndarray, descent: float, pressure: float) -> int:
        """Number of negative eigenvalues of the free-dof tangent at a converged state
        (``u`` mm, rim descent mm, pressure MPa): 0 where it is stable. With friction, the
        eigenvalues with a negative real part near zero
        (:func:`physics.suction.stability.frictional_unstable_count`)."""
        if self.friction > 0:
            return stability.frictional_unstable_count(self, u, descent, pressure)
        return stability.negative_eigenvalues(self, u, descent, pressure)

    def _free_tangent(self, u: np.ndarray, descent: float, pressure: float
                      ) -> sp.csr_matrix:
        return stability.free_tangent_at(self, u, descent, pressure)

    def _descent_shift(self, u: np.ndarray, descent: float, pressure: float) -> float:
        return stability.descent_shift(self, u, descent, pressure)

    def free_tangent(self) -> sp.csr_matrix:
        """The free-dof tangent (N/mm) at the last solved state (its rim descent, the target
        pressure and the multipliers it converged with), as Newton factorises it (on the
        slide rim's reduced DOFs with ``rim="slide"``).

        Raises:
            RuntimeError: before a solve.
        """
        if self.u is None:
            raise RuntimeError("free_tangent: solve the model first")
        return self._free_tangent(self.u, self.descent_mm, self.pressure_MPa)

    def dof_components(self) -> np.ndarray:
        """The displacement component (0, 1, 2 for x, y, z) of every DOF
        (:func:`vector_dof_components` of the model's basis)."""
        return vector_dof_components(self.basis)

    def unstable_mode(self, u: np.ndarray, descent: float, pressure: float, count: int = 1
                      ) -> tuple[float, np.ndarray] | None:
        """The lowest eigenvalue (N/mm) and mode of an unstable converged state
        (:func:`physics.suction.stability.unstable_mode`)."""
        return stability.unstable_mode(self, u, descent, pressure, count)

    def restabilise(self, u: np.ndarray, descent: float, pressure: float, count: int,
                    stats: NewtonStats) -> tuple[np.ndarray, float, float] | None:
        """A stable equilibrium at the load of the unstable state ``u``, or None
        (:func:`physics.suction.stability.restabilise`: branch switching)."""
        return stability.restabilise(self, u, descent, pressure, count, stats)

    def checkpoint_key(self) -> str:
        """The key of this problem in a :class:`physics.solver.checkpoint.Checkpoint`: design,
        materials, settings, target pressure, body and mesh (a change of any of them makes
        an older checkpoint another problem's)."""
        m = self.body.mesh.mesh
        names = sorted(self.materials)
        return problem_key((self.design, names, *(self.materials[n] for n in names),
                            dataclasses.asdict(self.settings), self.pressure_MPa,
                            self.body.symmetry_factor, self.body.apex_z_mm, self.body.curved,
                            self.body.fibre_directions is not None), (m.p, m.t, self.fixed))

    # ------------------------------------------------------------------------------------
    def solve(self, progress: Callable[[dict[str, float]], None] | None = None,
              checkpoint: Checkpoint | None = None,
              states: Callable[[dict[str, Any], np.ndarray, np.ndarray | None], None] | None = None
              ) -> SuctionResult:
        """Pre-compress the rim, then raise the pressure to the target
        (:func:`physics.suction.stepping.solve`: ``progress``, ``checkpoint`` and
        ``states`` there)."""
        return stepping.solve(self, progress, checkpoint, states)


def suction_model(design: SuctionHeadDesign, tissue: TissueStack, forearm: ForearmGeometry,
                  settings: SuctionSettings | None = None,
                  mesh: TaggedMesh | None = None) -> SuctionModel:
    """The suction model of a design on a forearm: meshes it (unless ``mesh`` is given) on
    :func:`aperture_mesh_sizes`."""
    s = settings or SuctionSettings()
    footprint = (design.semi_major_mm, design.semi_minor_mm)
    tm = mesh or build_forearm_mesh(forearm, footprint, aperture_mesh_sizes(design, forearm, s),
                                    s.symmetry)
    return SuctionModel(design, forearm_body(forearm, tissue, tm), s)


def suck(design: SuctionHeadDesign, tissue: TissueStack, forearm: ForearmGeometry,
         settings: SuctionSettings | None = None) -> SuctionResult:
    """Mesh, solve and read one suction head on one tissue and forearm."""
    return suction_model(design, tissue, forearm, settings).solve()
