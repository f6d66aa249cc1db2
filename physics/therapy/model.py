"""The therapy model: the porohyperelastic forearm under the moving suction head.

Geometry (``meshing.forearm3d``): the suction model's forearm (skin, adipose, muscle, rigid
bones as holes), ``length = max_travel + 2 (a + w) + 2 end_margin`` long (``a`` the
aperture's semi-major axis, ``w`` the rim width: the head's footprint stays
``end_margin_mm`` from each held end at both ends of its travel), refined along the whole
travel path by one elongated footprint ellipse that holds the swept rim. The head moves
along ``y``, so only the plane ``x = 0`` is a symmetry: the model keeps ``x >= 0`` over the
whole length (``symmetry="half-x"``) with both bones at their mean radius, as the quarter
model of the stiffness meter does (the 0.3 mm difference lies ~30 mm below the skin).

Materials (``designspace.presets.tissue("suction-poro")`` for the solid constants): skin
fibre-reinforced porohyperelastic (K 1e-6 m/s, void ratio 0.86), adipose
viscohyperelastic and solid-only (:class:`physics.poro.laws.ViscoNeoHookean`, g1 0.39,
tau1 700 s: no pressure unknowns, so its interfaces are impermeable), muscle
porohyperelastic (K 1e-7 m/s, void ratio 0.13); constant, isotropic permeability.

Conditions: muscle nodes on the bone and on the muscle ends held, ``u_x = 0`` on the
symmetry plane, skin and adipose ends free; ``p = 0`` (free drainage) on the skin's and the
muscle's end faces, no flux elsewhere (skin surface, symmetry plane, bones). The head
(:mod:`physics.therapy.head`) enters through the stepper's ``extra(t, u)`` hook.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from skfem import ElementTetP2, ElementVector, FacetBasis

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError, check_choice, check_order, check_range
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.designspace.tissue import TissueStack
from tissuebench.meshing.forearm3d import ForearmMeshSizes, build_forearm_mesh
from tissuebench.meshing.tagged import (
    ADIPOSE, BONE_RADIUS, BONE_ULNA, ENDS, MUSCLE, SKIN, SURFACE, SYM_X, TaggedMesh,
)
from tissuebench.physics.body import forearm_fibres
from tissuebench.physics.poro import (
    Fixed, NeoHookean, PorePressure, PoroKernel, PoroProblem, PoroSettings, Region,
    ViscoNeoHookean,
)
from tissuebench.physics.solver.kernel import TET_ORDERS
from tissuebench.physics.solver.viscoelastic import ADIPOSE_G1, ADIPOSE_TAU_S
from tissuebench.physics.suction.load import N0
from tissuebench.physics.suction.probe import SurfaceProbe
from tissuebench.physics.suction.rim import RimGap
from tissuebench.physics.therapy.head import MovingHead
from tissuebench.physics.therapy.protocol import Timeline

MESH_LEVELS: dict[str, ForearmMeshSizes] = {
    "coarse": ForearmMeshSizes(h_fine_mm=6.0, h_far_mm=20.0, margin_mm=2.0, grading=1.5,
                               skin_elements=1, adipose_elements=1, layer_aspect=25.0,
                               far_shell_min_mm=20.0, circle_elements=6),
    "default": ForearmMeshSizes(h_fine_mm=3.0, h_far_mm=16.0, margin_mm=3.0, grading=1.5,
                                skin_elements=1, adipose_elements=1, layer_aspect=25.0,
                                far_shell_min_mm=16.0, circle_elements=8),
}
"""Mesh levels: ``coarse`` (tests, quick runs), ``default`` (the protocols: the suction
model's default in-plane size, 3 mm, one element through each shell)."""

SKIN_CONDUCTIVITY_M_PER_S, SKIN_VOID_RATIO = 1e-6, 0.86
MUSCLE_CONDUCTIVITY_M_PER_S, MUSCLE_VOID_RATIO = 1e-7, 0.13
"""The fluid constants of the porous layers (docs/model.md, Therapy model)."""

DEFAULT_STEPS: dict[str, int] = {"seal": 2, "ramp": 5, "travel": 1, "release": 2, "lift": 1,
                                 "move": 1, "reseal": 1, "relaxation": 16}
"""Steps per phase (a travel at least one per ``travel_step_mm``)."""


@dataclass(frozen=True)
class TherapySettings:
    """Settings of the therapy model (unit; default).

    Attributes:
        mesh: mesh level (:data:`MESH_LEVELS`) or explicit sizes; ``"default"``.
        max_travel_mm: travel the forearm is built for, mm; 40 (a protocol asking for
            more is refused).
        end_margin_mm: gap between the head's footprint at either end of its travel
            and the held end, mm; 15 (about five adipose thicknesses).
        precompression_mm: rim descent into the skin when sealed, mm, in [0, 3]; 0.2
            (the variants 1.2 and 2.2).
        lift_mm: height of the lifted rim above the undeformed skin, mm; 2.
        penalty_factor: contact penalty ``eps = factor E_skin / h_fine``; 100.
        intorder: tetrahedral quadrature order; 6 (the fibres' strain limiter, as the
            suction model).
        steps: steps per phase (:data:`DEFAULT_STEPS`), scaled by ``time_refine``.
        time_refine: multiply every phase's steps (time-step convergence); 1.
        travel_step_mm: largest head move in one step, mm; 1.
        relaxation_first_s: the relaxation's first step, s; 0.01 (geometric growth).
        symmetry: ``"half-x"`` (module docstring) or ``"full"``.
        poro: the stepper's Newton settings (at most 10 iterations a step: a step that
            needs more is cheaper cut, docs/performance.md, Therapy model).
    """

    mesh: str | ForearmMeshSizes = "default"
    max_travel_mm: float = 40.0
    end_margin_mm: float = 15.0
    precompression_mm: float = 0.2
    lift_mm: float = 2.0
    penalty_factor: float = 100.0
    intorder: int = 6
    steps: Mapping[str, int] = field(default_factory=lambda: dict(DEFAULT_STEPS))
    time_refine: int = 1
    travel_step_mm: float = 1.0
    relaxation_first_s: float = 0.01
    symmetry: str = "half-x"
    poro: PoroSettings = field(default_factory=lambda: PoroSettings(max_iterations=10))

    def __post_init__(self) -> None:
        if isinstance(self.mesh, str):
            check_choice("mesh", self.mesh, tuple(MESH_LEVELS))
        check_range("max_travel_mm", self.max_travel_mm, 0.0, 200.0, "mm")
        check_range("end_margin_mm", self.end_margin_mm, 1.0, 200.0, "mm")
        check_range("precompression_mm", self.precompression_mm, 0.0, 3.0, "mm")
        check_range("lift_mm", self.lift_mm, 0.1, 20.0, "mm")
        check_range("penalty_factor", self.penalty_factor, 0.0, 1e6, low_open=True)
        check_order("intorder", self.intorder, TET_ORDERS)
        check_range("time_refine", self.time_refine, 1, 100)
        check_range("travel_step_mm", self.travel_step_mm, 0.01, 100.0, "mm")
        check_range("relaxation_first_s", self.relaxation_first_s, 1e-6, 100.0, "s")
        check_choice("symmetry", self.symmetry, ("half-x", "full"))
        missing = sorted(set(DEFAULT_STEPS) - set(self.steps))
        if missing:
            raise DesignError("steps", sorted(self.steps), f"a count for every phase "
                              f"({', '.join(DEFAULT_STEPS)})")
        for k, v in self.steps.items():
            check_range(f"steps.{k}", v, 1, 10_000)

    @property
    def sizes(self) -> ForearmMeshSizes:
        return MESH_LEVELS[self.mesh] if isinstance(self.mesh, str) else self.mesh

    def phase_steps(self) -> dict[str, int]:
        return {k: int(v) * int(self.time_refine) for k, v in self.steps.items()}

    def describe(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["steps"] = dict(self.steps)
        d["poro"] = dict(self.poro.__dict__)
        return d


def therapy_regions(tissue: TissueStack) -> dict[str, Region]:
    """Skin, adipose and muscle regions of the therapy model (module docstring)."""
    return {
        SKIN: Region(NeoHookean.of_layer(tissue.skin, forearm_fibres),
                     SKIN_CONDUCTIVITY_M_PER_S, SKIN_VOID_RATIO),
        ADIPOSE: Region(ViscoNeoHookean(tissue.adipose.E_MPa, tissue.adipose.nu,
                                        ADIPOSE_G1, ADIPOSE_TAU_S)),
        MUSCLE: Region(NeoHookean.of_layer(tissue.muscle), MUSCLE_CONDUCTIVITY_M_PER_S,
                       MUSCLE_VOID_RATIO),
    }


class TherapyModel:
    """Mesh, kernel, conditions and the moving head of the therapy model.

    Args:
        design: the suction head (aperture, rim width, fit radius; its pressure and
            pre-compression are replaced by the protocol's and the settings').
        tissue: the solid constants (default ``suction-poro``).
        forearm: the radii and bones (its length is replaced, module docstring).
        settings: :class:`TherapySettings`.

    One protocol at a time: :meth:`problem` points the head at a protocol's timeline.
    """

    def __init__(self, design: SuctionHeadDesign | None = None,
                 tissue: TissueStack | None = None, forearm: ForearmGeometry | None = None,
                 settings: TherapySettings | None = None) -> None:
        self.design = design or SuctionHeadDesign()
        self.tissue = tissue or presets.tissue("suction-poro")
        s = self.settings = settings or TherapySettings()
        d = self.design
        a, b, w = d.semi_major_mm, d.semi_minor_mm, d.rim_width_mm
        length = s.max_travel_mm + 2.0 * (a + w) + 2.0 * s.end_margin_mm
        base = forearm or presets.forearm("forearm-nominal")
        self.forearm = dataclasses.replace(base, length_mm=round(length, 6))
        # One ellipse holding the rim at every head position: half-length T/2 + a + w,
        # half-width wide enough at y = +-T/2.
        A = 0.5 * s.max_travel_mm + a + w
        B = (b + w) / math.sqrt(max(1.0 - (0.5 * s.max_travel_mm / A) ** 2, 1e-6))
        self.footprint_mm = (A, min(B, self.forearm.skin_radius_mm))
        self.mesh: TaggedMesh = build_forearm_mesh(self.forearm, self.footprint_mm, s.sizes,
                                                   s.symmetry)  # type: ignore[arg-type]
        m = self.mesh.mesh
        self.kernel = PoroKernel(m, therapy_regions(self.tissue), self.mesh.subdomains,
                                 kinematics="3d", intorder=s.intorder)
        k = self.kernel
        self.fixed = self._supports()
        self.drained = PorePressure(k.facet_pressure_dofs(self.mesh.boundaries[ENDS]), 0.0)
        rs = self.forearm.skin_radius_mm
        self.rim = RimGap(a, b, w, min(0.5, w / 2), rs, d.fit_radius_mm)
        surface = self.mesh.boundaries[SURFACE]
        fp = m.p[:, m.facets[:, surface]]
        cx, cy, cz = (fp[i].mean(axis=0) for i in range(3))
        self.top_facets = surface[cz > 0.0]
        half = 0.5 * s.max_travel_mm
        reach = 2.0  # mm beyond the rim's outer edge
        near = (cz > 0.0) & (np.abs(cx) <= b + w + reach) & (np.abs(cy) <= half + a + w + reach)
        inside = (cz > 0.0) & (np.abs(cx) <= b + 1.0) & (np.abs(cy) <= half + a + 1.0)
        element = ElementVector(ElementTetP2())
        self.contact_basis = FacetBasis(m, element, facets=surface[near], intorder=4)
        load_basis = FacetBasis(m, element, facets=surface[inside], intorder=6)
        h = s.sizes.h_fine_mm
        self.penalty_MPa_per_mm = s.penalty_factor * self.tissue.skin.E_MPa / h
        zero: Callable[[float], float] = lambda t: 0.0  # noqa: E731
        self.head = MovingHead(self.contact_basis, load_basis, self.rim,
                               self.penalty_MPa_per_mm, zero, zero, zero)
        skin_elems = self.mesh.subdomains[SKIN]
        self.skin_vertices = np.unique(m.t[:, skin_elems])
        self.muscle_vertices = np.unique(m.t[:, self.mesh.subdomains[MUSCLE]])
        self.symmetry_factor = 2.0 if s.symmetry == "half-x" else 1.0
        self._probes: dict[float, SurfaceProbe] = {}

    def _supports(self) -> list[Fixed]:
        k, tm, m = self.kernel, self.mesh, self.mesh.mesh
        held_facets = [tm.boundaries[n] for n in (BONE_RADIUS, BONE_ULNA) if n in tm.boundaries]
        ends = tm.boundaries[ENDS]
        r = np.hypot(m.p[0, m.facets[:, ends]], m.p[2, m.facets[:, ends]]).max(axis=0)
        held_facets.append(ends[r <= self.forearm.muscle_radius_mm * (1 + 1e-9)])
        facets = np.concatenate(held_facets)
        held = np.unique(np.concatenate([k.facet_displacement_dofs(facets, c)
                                         for c in range(3)]))
        out = [Fixed(held, 0.0, "held")]
        if SYM_X in tm.boundaries:
            sym = np.setdiff1d(k.facet_displacement_dofs(tm.boundaries[SYM_X], 0), held)
            out.append(Fixed(sym, 0.0, "symmetry"))
        return out

    # ------------------------------------------------------------------------------
    def problem(self, timeline: Timeline) -> PoroProblem:
        """The conditions under a protocol's timeline (the head follows it)."""
        total = max(abs(sg.y1_mm) for sg in timeline.segments) * 2.0
        if total > self.settings.max_travel_mm * (1 + 1e-9) + 1e-9:
            raise DesignError("travel_mm", total, f"a total travel <= "
                              f"{self.settings.max_travel_mm:g} mm (TherapySettings."
                              f"max_travel_mm, the forearm built for it)")
        self.head.y_head_mm = timeline.y_head_mm
        self.head.pressure_MPa = timeline.pressure_MPa
        self.head.descent_mm = timeline.descent_mm
        self.head._memo = None
        return PoroProblem(self.kernel, self.fixed, (), (), (self.drained,), extra=self.head)

    def describe(self) -> dict[str, Any]:
        """Design, tissue, forearm and settings as JSON-able values (a run's identity)."""
        return {"design": dataclasses.asdict(self.design),
                "tissue": dataclasses.asdict(self.tissue),
                "forearm": dataclasses.asdict(self.forearm),
                "settings": self.settings.describe()}

    def rise_probe(self, y_mm: float) -> SurfaceProbe:
        """Skin displacement along ``+z`` (mm) at the top line ``x = 0``, ``y = y_mm``."""
        key = round(float(y_mm), 9)
        if key not in self._probes:
            if len(self._probes) > 512:
                self._probes.clear()
            self._probes[key] = SurfaceProbe(self.kernel.basis, self.top_facets,
                                             np.array([[0.0, key]]), N0)
        return self._probes[key]

    def rise_profile(self, u_mm: np.ndarray, y_mm: np.ndarray) -> np.ndarray:
        """Skin rise (mm, along ``+z``) on the top line ``x = 0`` at ``y_mm`` (mm)."""
        xy = np.column_stack([np.zeros(len(y_mm)), np.asarray(y_mm, dtype=float)])
        probe = SurfaceProbe(self.kernel.basis, self.top_facets, xy, N0)
        return probe(u_mm)

    @property
    def dofs(self) -> int:
        return int(self.kernel.ndofs)
