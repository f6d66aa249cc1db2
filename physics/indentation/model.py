"""The stiffness meter on the axisymmetric layered block: set-up, materials, contact and
the equilibrium at one descent.

Model. The flat skin/adipose/muscle block (``meshing.axisym``) is a finite-strain
compressible neo-Hookean solid (skin optionally fibre-reinforced, radial and hoop fibres),
P2 displacement triangles with the ``2 pi r`` weight and hoop stretch ``1 + u_r / r``
(``physics.solver.kernel``). The bottom cannot move vertically (``u_z = 0``), the axis has
``u_r = 0``, the far edge is free. The rigid device (pin, inner-rod face, plate; exact
profile from ``meshing.profile``) descends under displacement control and touches the
skin through unilateral contact (``physics.solver.contact``), frictionless by default,
Coulomb friction with ``ContactSettings.friction`` > 0.

Loading (:mod:`physics.indentation.stepping`). The descent grows in adaptive steps to the
protocol's total force; the reading is the indenter force there. Warm starts:
:mod:`physics.indentation.material_warm_start` (new materials, same mesh) and
:mod:`physics.indentation.warm_start` (another thickness scenario).

Over 400 lines as one concept: the model's set-up and its equilibrium; the rest of its
methods are one-line delegations to the modules above.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

import numpy as np
from skfem import CellBasis, ElementTriP2, ElementVector, FacetBasis

from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.tissue import TissueStack
from tissuebench.meshing.axisym import build_axisym_mesh
from tissuebench.meshing.profile import PIN_LABELS, PLATE_LABELS, ROD_LABELS, Profile, indenter_profile
from tissuebench.meshing.tagged import AXIS, BOTTOM, LAYERS, SURFACE, TaggedMesh
from tissuebench.physics.indentation import material_warm_start, stepping, warm_start
from tissuebench.physics.indentation.folds import FoldedState, SurfaceCurve, SurfacePatch
from tissuebench.physics.indentation.settings import (
    MESH_LEVELS, TARGET_TOTAL_FORCE_N, IndentationResult, IndentationSettings, replace_settings,
    settings_with_mesh,
)
from tissuebench.physics.indentation.stepping import JUMP_RETRY_FRACTION, ROOT_RETRIES
from tissuebench.physics.indentation.warm_start import ConvergedState
from tissuebench.physics.solver.contact import ContactState, RigidContact, remember_last
from tissuebench.physics.solver.kernel import AXISYM_SKIN_FIBRES, HyperelasticKernel
from tissuebench.physics.solver.linsolve import SymmetricSolver
from tissuebench.physics.solver.newton import NewtonFailure, NewtonStats, factorise, uzawa_stage
from tissuebench.physics.solver.state import SolvedState

__all__ = [
    "AxisymIndentationModel", "IndentationResult", "IndentationSettings", "JUMP_RETRY_FRACTION",
    "MESH_LEVELS", "ROOT_RETRIES", "TARGET_TOTAL_FORCE_N", "TUNNEL_DEPTH_FRACTION", "indent",
    "replace_settings", "settings_with_mesh",
]

TUNNEL_DEPTH_FRACTION = 0.5
"""A skin contact point deeper inside the device than this fraction of the pin radius
has tunnelled through it, and a Newton trial that puts one there is cut back
(:meth:`AxisymIndentationModel._admissible`). The penalty measures the gap to the
device's nearest surface, so past the pin's rounded tip a point inside the pin is pushed
sideways by its wall, not down by its tip, and such states can be equilibria of the
penalised equations. Half the radius: a pressed point's penetration is the pressure over
the penalty (a fraction of a millimetre), a tunnelled one is of the order of the radius.
Case: docs/validation.md, Tunnelling through the pin."""


class AxisymIndentationModel:
    """Mesh, bases, material kernel and contact of one design on one tissue stack.

    Build once per (design, thickness scenario); :meth:`with_tissue` swaps materials on
    the same mesh (material perturbations keep the mesh and its factorisation pattern).
    The load stepping and the end-point search serve the 3D forearm model too
    (``physics.indentation.forearm3d`` subclasses this with its own mesh, kernel and gap):
    they see the geometry only through the class attributes below, ``_gap_fn``,
    ``_device_radius`` and ``_skin_fibres``.

    Args:
        design: the indenter.
        tissue: the tissue stack (thicknesses set the mesh).
        settings: solver settings.
        mesh: a prebuilt mesh of this stack's thicknesses, to skip meshing.
        profile: a bare rigid profile instead of a design (give exactly one of the two).
        bottom: ``"roller"`` (``u_z = 0``, default) or ``"bonded"`` (all of ``u`` = 0).
    """

    _axis = 1
    """Mesh coordinate along the device axis (the device descends along ``-axis``)."""
    axisymmetric = True
    """Axisymmetric kernel; the contact area carries the ``2 pi r`` weight."""
    _force_factor = 1.0
    """Device forces = model forces times this (symmetry of a 3D model)."""
    newton_stats: NewtonStats | None = None
    """The counters of the solve in progress or last run (a study's progress lines read
    its iterations from another thread)."""

    def __init__(self, design: IndenterDesign | None, tissue: TissueStack,
                 settings: IndentationSettings | None = None, mesh: TaggedMesh | None = None,
                 *, profile: Profile | None = None, bottom: str = "roller") -> None:
        if (design is None) == (profile is None):
            raise ValueError("give exactly one of a design or a bare rigid profile")
        self.design = design
        self.settings = settings or IndentationSettings()
        if design is not None:
            self.profile = indenter_profile(design)
            pin_r, plate_r = design.pin_radius_mm, design.plate_diameter_mm / 2
            rod = design.sensing_face == "pin+rod"
        else:
            assert profile is not None
            self.profile = profile
            pin_r = max(s.end[0] for s in profile.segments if s.label in PIN_LABELS)
            plate_r = profile.plate_radius_mm
            rod = False
        if bottom not in ("roller", "bonded"):
            raise ValueError(f"bottom = {bottom!r}; allowed: 'roller' (u_z = 0) or 'bonded'")
        self._pin_radius_mm = pin_r  # the scale of tunnelled(): half the device's width
        self.mesh = mesh or build_axisym_mesh(tissue, self.settings.mesh, pin_r, plate_r)
        m = self.mesh.mesh
        element = ElementVector(ElementTriP2())
        self.basis = CellBasis(m, element, intorder=self.settings.intorder)
        self.ndofs = int(self.basis.N)
        facets = self.mesh.boundaries[SURFACE]
        self._surface: SurfaceCurve | SurfacePatch | None = SurfaceCurve(self.basis, facets)
        mid_r = m.p[0, m.facets[:, facets]].mean(axis=0)
        facets = facets[mid_r <= plate_r + self.settings.contact_margin_mm]
        self.facet_basis = FacetBasis(m, element, facets=facets,
                                      intorder=self.settings.contact_intorder)
        ends = m.p[:, m.facets[:, facets]]  # (2, 2, nf): coordinate, end, facet
        h_facet = np.linalg.norm(ends[:, 1] - ends[:, 0], axis=0)
        nq = self.facet_basis.X.shape[-1]
        self._facet_h = np.repeat(h_facet, nq)  # per contact point, facet-major, mm
        axis = self.basis.get_dofs(self.mesh.boundaries[AXIS]).all("u^1")
        bottom_dofs = self.basis.get_dofs(self.mesh.boundaries[BOTTOM])
        fixed_bottom = bottom_dofs.all() if bottom == "bonded" else bottom_dofs.all("u^2")
        self.fixed = np.unique(np.concatenate([axis, fixed_bottom]))
        self.free = np.setdiff1d(np.arange(self.ndofs), self.fixed)
        self._linear = SymmetricSolver(self.settings.precision)  # one per mesh: its symbolic analysis is reused
        self._linear_force = SymmetricSolver(self.settings.precision)  # the bordered system of physics.indentation.force_control
        self._sensing = PIN_LABELS + (ROD_LABELS if rod else ())
        self._plate = PLATE_LABELS + (() if rod else ROD_LABELS)
        self._h_ref = float(self.mesh.info.get("sizes", {}).get("h_fine_mm",
                                                                self.settings.mesh.h_fine_mm))
        self.with_tissue(tissue)

    # ------------------------------------------------------------------------------------
    def material_kernel(self, tissue: TissueStack) -> HyperelasticKernel:
        """The kernel of this mesh with the materials of ``tissue`` (thicknesses unused);
        after the first, kernels share the basis and sparsity pattern."""
        nel = self.mesh.mesh.t.shape[1]
        E = np.zeros(nel)
        nu = np.zeros(nel)
        eps0 = np.zeros(nel)
        E_f = np.zeros(nel)
        for name, layer in tissue.layers():
            idx = self.mesh.subdomains[name]
            E[idx], nu[idx] = layer.E_MPa, layer.nu
            if layer.eps0 is not None:
                eps0[idx], E_f[idx] = layer.eps0, layer.E_f_MPa
        dirs = self._skin_fibres() if np.any(E_f > 0) else None
        if hasattr(self, "kernel"):  # same mesh: keep the sparsity pattern
            return self.kernel.with_materials(E, nu, eps0=eps0, E_f=E_f, fibre_directions=dirs)
        return HyperelasticKernel(self.basis, E, nu, axisymmetric=self.axisymmetric, eps0=eps0,
                                  E_f=E_f, fibre_directions=dirs,
                                  smoothing=self.settings.fibre_smoothing)

    def _skin_fibres(self) -> Any:
        """The skin's fibre directions (``physics.solver.kernel``): radial and hoop."""
        return AXISYM_SKIN_FIBRES

    def with_tissue(self, tissue: TissueStack) -> "AxisymIndentationModel":
        """Set the materials (same thicknesses; the mesh is kept). Returns self."""
        for name, layer in tissue.layers():
            built = self.mesh.info.get("thickness_mm", {}).get(name)
            if built is not None and abs(built - layer.thickness_mm) > 1e-9:
                raise ValueError(f"{name}.thickness_mm = {layer.thickness_mm} differs from the "
                                 f"mesh's {built}; build a new model for a new thickness")
        self.tissue = tissue
        self.kernel: HyperelasticKernel = self.material_kernel(tissue)
        # The penalty scales with the local facet size (E / h), as a stiffness of the skin
        # element it acts on: stiff at the pin edge (fine facets), soft under the plate
        # (coarse facets), so that Newton does not chatter where the plate lands.
        eps = self.settings.contact.penalty_factor * tissue.skin.E_MPa / self._facet_h
        self.contact = RigidContact(self.facet_basis, self.axisymmetric, eps,
                                    self.settings.contact.smoothing_MPa,
                                    self.settings.contact.friction,
                                    self.settings.contact.stick_penalty_factor)
        return self

    # ------------------------------------------------------------------------------------
    def _device_gap(self, x: np.ndarray, descent: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Gap (mm), normal, Hessian and segment of current points ``x`` (mm) to the device
        lowered by ``descent`` (mm), as a ``physics.solver.contact.GapFunction`` returns them."""
        g = self.profile.signed_gap(x, descent)
        return g.gap, g.normal, g.hessian, g.segment

    def _gap_fn(self, descent: float):  # type: ignore[no-untyped-def]
        """The gap function at ``descent`` (mm). The same one while the descent stays, so
        that a query repeated at the same points (the energy, the residual scale and the
        multiplier update of one Newton iterate) is answered from the last result
        (:func:`physics.solver.contact.remember_last`; docs/performance.md, Gap memo)."""
        memo = self.__dict__.get("_gap_memo")
        if memo is None or memo[0] != descent:
            device = np.zeros(int(self.mesh.mesh.dim()))
            device[self._axis] = -descent  # the rigid body's displacement, mm
            memo = (descent, remember_last(lambda x: self._device_gap(x, descent), device))
            self._gap_memo = memo
        return memo[1]

    def _evaluate(self, descent: float):  # type: ignore[no-untyped-def]
        gap_fn = self._gap_fn(descent)

        def evaluate(u: np.ndarray, want_tangent: bool):  # type: ignore[no-untyped-def]
            c = self.contact.evaluate(u, gap_fn, want_tangent)
            if want_tangent:
                K, r = self.kernel.tangent(u)
                assert c.tangent is not None
                K = self.contact.add_to(K, c.tangent)
                return self.kernel.energy(u) + c.energy, r + c.residual, K
            r = self.kernel.residual(u)  # before energy(): it then recalls the sum
            return self.kernel.energy(u) + c.energy, r + c.residual, None

        return evaluate

    def _device_radius(self, x: np.ndarray) -> np.ndarray:
        """Distance of current points (N, dim) from the device axis, mm."""
        return np.asarray(x[:, 0])

    def _admissible(self, u: np.ndarray, descent: float | None = None) -> bool:
        """Every element upright, and (with the ``descent``, mm) no skin point tunnelled
        into the device (:data:`TUNNEL_DEPTH_FRACTION`): a Newton or line-search trial
        that is not admissible is cut back."""
        if not self.kernel.min_jacobian(u) > 0.0:
            return False
        return descent is None or not self.tunnelled(u, descent)

    def tunnelled(self, u: np.ndarray, descent: float) -> bool:
        """Whether a skin contact point at displacement ``u`` (mm) lies deeper inside the
        device at ``descent`` (mm) than :data:`TUNNEL_DEPTH_FRACTION` of the pin radius."""
        # The gap alone (no contact forces); the memoised gap function answers the
        # residual's query at the same trial point from this one.
        gap = self._gap_fn(descent)(self.contact.positions(u))[0]
        return bool(gap.min(initial=0.0) < -TUNNEL_DEPTH_FRACTION * self._pin_radius_mm)

    def check_unfolded(self, u: np.ndarray) -> None:
        """Refuse a converged state whose skin surface folds over itself
        (:mod:`physics.indentation.folds`: the surface curve here, the skin patch under the
        device on the 3D forearm). Every equilibrium calls it at its end point: load
        steps, material stages and the force-controlled jumps.

        Without self-contact a folded state can be a converged equilibrium of the
        equations. A refused state is handled as any failed equilibrium: the warm start
        loads from zero, the load stepping halves its step, the jump is retried at 4
        times the force. Only end states are tested, not Newton iterates (refusing folded
        iterates made the jump fail and retry). Case: docs/validation.md, Folds.

        Raises:
            FoldedState: a ``NewtonFailure``.
        """
        if self._surface is not None and self._surface.folded(u):
            raise FoldedState("converged to a state with the skin surface folded over "
                              "itself (no self-contact in the model)")

    def forces(self, state: ContactState) -> tuple[float, float, float]:
        """(total, plate, indenter) force on the device, N, upward positive."""
        fz = -state.force[:, self._axis] * self._force_factor
        ind = self.profile.label_mask(state.segment, self._sensing)
        plate = self.profile.label_mask(state.segment, self._plate)
        return float(fz.sum()), float(fz[plate].sum()), float(fz[ind].sum())

    def equilibrium(self, u0: np.ndarray, descent: float, stats: NewtonStats,
                    intermediate: bool = False) -> tuple[np.ndarray, ContactState]:
        """Converged displacement and contact state at one descent (AL loop around Newton).

        ``intermediate`` states (load steps and material stages on the way to the end
        point) are converged to ``settings.path_rtol`` instead of ``newton.rtol``.

        Raises:
            NewtonFailure: Newton or the multiplier updates did not converge.
        """
        evaluate = self._evaluate(descent)
        gap_fn = self._gap_fn(descent)
        lam0 = self.contact.lam.copy()
        # With friction an intermediate state is the history of the next step: converged
        # as tightly as the end point (docs/validation.md, Friction, Step convergence).
        loose = intermediate and self.contact.mu <= 0
        newton_settings = (dataclasses.replace(self.settings.newton, rtol=self.settings.path_rtol)
                           if loose else self.settings.newton)
        tight = intermediate  # inexact Uzawa (physics.solver.newton.uzawa_stage) at the end point
        u = u0
        tol = self.settings.contact.gap_tol_mm
        pen_prev = np.inf
        history: list[float] = []  # the end test's measure after each update, mm

        def scale(v: np.ndarray) -> float:
            st = self.contact.evaluate(v, gap_fn, False)
            return float(np.abs(st.force).sum()) + 1e-3 * self.settings.total_force_N

        try:
            for _ in range(self.settings.contact.max_updates):
                u, tight = uzawa_stage(
                    u, self.free, evaluate, lambda v: self._admissible(v, descent), scale,
                    newton_settings, stats,
                    lambda v: self.contact.evaluate(v, gap_fn, False).max_penetration_mm,
                    tol, self.settings.path_rtol, tight, unsymmetric=self.contact.mu > 0)
                state = self.contact.evaluate(u, gap_fn, False)
                history.append(state.max_violation_mm)
                if state.max_violation_mm <= tol:
                    self.check_unfolded(u)
                    self.converged_lam = self.contact.lam.copy()  # the state's multipliers
                    self.contact.update_multipliers(state.gap)  # carry pressures forward
                    return u, state
                self.contact.end_test_update(state, history, pen_prev, tol)
                pen_prev = state.max_penetration_mm
        except NewtonFailure:
            self.contact.lam = lam0
            raise
        self.contact.lam = lam0
        raise NewtonFailure(f"contact gap {state.max_violation_mm:.2e} mm above gap_tol_mm at a "
                            f"pressed point after {self.settings.contact.max_updates} "
                            "multiplier updates")

    def _record(self, u: np.ndarray, descent: float, state: ContactState, iters: int
                ) -> dict[str, float]:
        total, plate, ind = self.forces(state)
        r = self._device_radius(self.contact.positions(u))
        touching = state.pressure > 0
        on_pin = touching & self.profile.label_mask(state.segment, PIN_LABELS)
        return {
            "descent_mm": descent,
            "total_force_N": total,
            "plate_force_N": plate,
            "indenter_force_N": ind,
            "contact_radius_mm": float(r[touching].max()) if touching.any() else 0.0,
            "pin_contact_radius_mm": float(r[on_pin].max()) if on_pin.any() else 0.0,
            "newton_iterations": iters,
        } | ({} if self.contact.mu <= 0 else {"friction": self.contact.mu})

    # ------------------------------------------------------------------------------------
    def solve(self, descent_mm: float | None = None,
              progress: Callable[[dict[str, float]], None] | None = None,
              states: stepping.StateCallback | None = None) -> IndentationResult:
        """Load to the target total force; the reading is the indenter force there.

        Args:
            descent_mm: instead of a target force, load to exactly this rigid descent, mm
                (validation against closed forms is displacement controlled).
            progress: called with each converged curve row (for progress lines).
            states: called with each curve row, its displacement and contact pressure
                (:data:`stepping.StateCallback`; field output), None: nothing kept.

        Raises:
            SolverDivergence: with the last converged total force, if the load stepping
                cannot continue (step below ``min_step_mm``) or the target is not reached
                by ``max_descent_mm``.
        """
        t_start = time.perf_counter()
        stats = NewtonStats(linear=self._linear)
        self.newton_stats = stats  # read by a study's progress lines
        # From zero, whatever came before: a warm start that failed may have stiffened
        # the penalty (docs/performance.md, Penalty reset).
        self.contact.reset_penalty()
        self.contact.reset_friction()
        return stepping.load(self, np.zeros(self.ndofs), np.zeros(self.contact.n_points), None,
                             stats, t_start, descent_mm, progress, states=states)

    def _at_force(self, u: np.ndarray, lam: np.ndarray, d: float, stats: NewtonStats,
                  t_start: float, rows: list[dict[str, float]], warm: bool = True
                  ) -> IndentationResult:
        """The reading by one force-controlled equilibrium (:func:`stepping.at_force`);
        a method, so that a test can stand in for the jump."""
        return stepping.at_force(self, u, lam, d, stats, t_start, rows, warm)

    # ------------------------------------------------------------------------------------
    def solve_warm(self, start: TissueStack | None = None, max_updates: int = 8,
                   max_depth: int = 3) -> IndentationResult:
        """The reading of the current materials, started from the last converged reading
        (:func:`material_warm_start.solve_warm`); ``start``: the materials of that one.
        With friction, :meth:`solve` (from zero): changing the materials under a loaded
        device is not the loading path a frictional reading depends on."""
        if self.contact.mu > 0:
            return self.solve()
        return material_warm_start.solve_warm(self, start, max_updates, max_depth)

    def converged_state(self) -> ConvergedState:
        """The last reading's state, to seed another thickness scenario
        (:func:`warm_start.converged_state`)."""
        return warm_start.converged_state(self)

    def solve_from_scenario(self, state: ConvergedState, attempts: int = 2
                            ) -> IndentationResult:
        """The reading started from another scenario's converged ``state``
        (:func:`warm_start.solve_from_scenario`); with friction, :meth:`solve`, as
        :meth:`solve_warm`."""
        if self.contact.mu > 0:
            return self.solve()
        return warm_start.solve_from_scenario(self, state, attempts)

    def state(self) -> SolvedState:
        """The state of the last converged solve (restore it with :meth:`restore`)."""
        return SolvedState(self.u, self.converged_lam, self.descent_mm)

    def restore(self, state: SolvedState) -> "AxisymIndentationModel":
        """Put the model back at a state taken by :meth:`state` (same mesh); returns it."""
        if state.u_mm is None or state.contact_MPa is None:
            raise ValueError("restore() needs a state of a converged solve (u_mm and contact_MPa)")
        self.u, self.converged_lam, self.descent_mm = (state.u_mm, state.contact_MPa,
                                                       state.descent_mm)
        return self

    def rates(self, u: np.ndarray, descent: float, stats: NewtonStats, reuse: bool = False
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Tangent (Euler) rates of the converged state w.r.t. the descent.

        Solves ``K du/dd = -dR/dd`` on the free dofs at a converged state. With ``reuse``
        the last Newton factorisation (one iterate before convergence) stands in for
        ``K``: good enough for a step predictor, not for sensitivities.

        Returns:
            (du/dd (mm/mm), and per contact point dp/dd (MPa/mm), the gap g (mm) and
            dg/dd (mm/mm)).
        """
        gap_fn = self._gap_fn(descent)
        dR, _ = self.contact.descent_derivative(u, gap_fn, axis=self._axis)
        solve = stats.last_solve if reuse else None
        if solve is None:
            t0 = time.perf_counter()
            K, _ = self.kernel.tangent(u)
            c = self.contact.evaluate(u, gap_fn, True)
            assert c.tangent is not None
            K = self.contact.add_to(K, c.tangent)
            stats.assembly_s += time.perf_counter() - t0
            t0 = time.perf_counter()
            solve = factorise(stats.linear.free_block(K, self.free), stats,
                              unsymmetric=self.contact.mu > 0)
            stats.solve_s += time.perf_counter() - t0
        du = np.zeros(self.ndofs)
        du[self.free] = -solve(dR[self.free])
        g, dg, dp = self.contact.rates(u, du, gap_fn, axis=self._axis)
        return du, dp, g, dg

    def _layer_summary(self, fields: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        """The per-layer peaks of the end state (``IndentationResult.layer_rows``)."""
        x = fields["x_mm"]
        return [_max_at(name, fields, self.mesh.subdomains[name], x) for name in LAYERS]


def _max_at(name: str, fields: dict[str, np.ndarray], idx: np.ndarray, x: np.ndarray
            ) -> dict[str, float | str]:
    vm = fields["von_mises_MPa"][idx]
    le = fields["log_strain_max"][idx]
    i_vm = np.unravel_index(int(np.argmax(vm)), vm.shape)
    i_le = np.unravel_index(int(np.argmax(le)), le.shape)
    xr, xz = x[0][idx], x[1][idx]
    return {
        "layer": name,
        "max_von_mises_kPa": float(vm[i_vm]) * 1e3,
        "von_mises_r_mm": float(xr[i_vm]), "von_mises_z_mm": float(xz[i_vm]),
        "max_log_strain": float(le[i_le]),
        "log_strain_r_mm": float(xr[i_le]), "log_strain_z_mm": float(xz[i_le]),
    }


def indent(design: IndenterDesign, tissue: TissueStack,
           settings: IndentationSettings | None = None) -> IndentationResult:
    """Mesh, solve and read one design on one tissue stack (see module docstring)."""
    return AxisymIndentationModel(design, tissue, settings).solve()

