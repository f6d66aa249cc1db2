"""The stiffness meter on the 3D forearm: the plate does not sit flat on a curved arm.

Model. The forearm of ``meshing.forearm3d`` (concentric skin / adipose / muscle, rigid
bones, muscle ends fixed; quarter model by the planes ``x = 0`` and ``y = 0`` through the
device axis when the bones mirror each other) on P2 tetrahedra, the skin with axial and
circumferential fibres (``physics.suction.forearm_body``: the same body as the suction
model). The rigid device (pin, inner-rod face, plate: the exact axisymmetric profile of
``meshing.profile`` revolved about its axis) stands on the top of the arm with its axis
along the outward normal ``+z`` through ``(0, 0, skin_radius_mm)`` and descends along
``-z``; contact is frictionless, or Coulomb friction with ``contact.friction`` > 0
(:class:`RevolvedProfileGap` and ``physics.solver.contact``; the gap carries the device's
displacement, the frame the slip is measured in). In the quarter and half models the
symmetry planes hold the normal displacement only, so the skin slides along them freely,
with friction as without: a plane's in-plane slip is the mirrored model's too.
The mesh is refined under the plate footprint (``plate`` sizes) and finer still in a disc
about the pin (``pin_zone``, the mesher's ``core_zone``).

Loading and reading. Exactly those of :class:`physics.indentation.AxisymIndentationModel`,
which this model subclasses: adaptive descent steps, then one force-controlled
equilibrium to the target total force (3.93 N; ``physics.indentation.force_control``, with the
regula falsi on the descent as the fallback; with friction descent steps to the end and
the regula falsi, every step committed); the reading is the force on the
pin-labelled profile segments there. Forces are for the whole device (model forces
times the symmetry factor). The tissue stack gives the materials only: the forearm's radii set the
thicknesses (nominal forearm: skin 1.6 mm, adipose 3.1 mm, muscle 36.2 mm radius). The
nominal forearm's bones differ (radius 6.8, ulna 7.1 mm), so only the mid-length plane
is a symmetry plane there (half model, forces x 2) unless the mesh level mirrors them
(``ForearmIndentationMesh.symmetry``, quarter by default: forces x 4).

Quadrature order 6 on the tetrahedra (:data:`FOREARM_INDENT_SETTINGS`): order 2
under-enforces the skin fibres' strain limiter where the skin bends. Readings against the
flat block, mesh convergence and the quadrature study: docs/validation.md, Forearm
indentation.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np
from skfem import CellBasis, ElementTetP2, ElementVector, FacetBasis

from tissuebench.designspace.errors import check_choice, check_order, check_range
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.tissue import TissueStack
from tissuebench.meshing.forearm3d import SYMMETRIES, ForearmMeshSizes, Symmetry, build_forearm_mesh
from tissuebench.meshing.profile import PIN_LABELS, PLATE_LABELS, ROD_LABELS, Profile, indenter_profile
from tissuebench.meshing.tagged import LAYERS, SURFACE, SYM_X, SYM_Y, TaggedMesh
from tissuebench.physics.solver.contact import ContactSettings
from tissuebench.physics.indentation.model import AxisymIndentationModel, IndentationResult, IndentationSettings
from tissuebench.physics.indentation.folds import SurfacePatch
from tissuebench.physics.solver.kernel import TET_ORDERS, TRI_ORDERS
from tissuebench.physics.solver.linsolve import SymmetricSolver
from tissuebench.physics.solver.newton import NewtonSettings
from tissuebench.physics.body import forearm_body, forearm_fibres
from tissuebench.physics.suction.probe import layer_peaks

Gap3 = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True, eq=False)
class RevolvedProfileGap:
    """Signed gap from 3D points to a device profile revolved about the ``z`` axis.

    The device axis is the line ``x = y = 0``; the profile's apex (its origin) sits at
    ``z = apex_z_mm`` at zero descent. A point ``x`` has the profile coordinates ``r =
    hypot(x, y)`` and ``z_p = z - apex_z_mm``; the gap, normal and curvature are those of
    :meth:`Profile.signed_gap` there, rotated back: ``n = n_r e_r + n_z e_z`` and the
    Hessian ``g_rr e_r e_r + g_rz (e_r e_z + e_z e_r) + g_zz e_z e_z + (n_r / r) e_t e_t``
    (the last term is the hoop curvature of the revolved surface, ``e_t`` the tangential
    unit vector).

    Attributes:
        profile: the device profile in (r, z), mm, apex at the origin.
        apex_z_mm: height of the apex at zero descent (the undeformed skin top), mm.
    """

    profile: Profile
    apex_z_mm: float

    def gap(self, x: np.ndarray, descent_mm: float = 0.0) -> Gap3:
        """Gap (mm), normal (N, 3), Hessian (N, 3, 3, 1/mm) and segment id (N,) at current
        points ``x`` (N, 3), mm, with the device moved down (``-z``) by ``descent_mm``."""
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        r = np.hypot(x[:, 0], x[:, 1])
        safe = np.maximum(r, 1e-12)
        e_r = np.zeros_like(x)
        e_r[:, 0] = np.where(r > 1e-12, x[:, 0] / safe, 1.0)
        e_r[:, 1] = np.where(r > 1e-12, x[:, 1] / safe, 0.0)
        e_t = np.stack([-e_r[:, 1], e_r[:, 0], np.zeros(r.size)], axis=1)
        e_z = np.zeros_like(x)
        e_z[:, 2] = 1.0
        g2 = self.profile.signed_gap(np.column_stack([r, x[:, 2] - self.apex_z_mm]), descent_mm)
        n_r, n_z = g2.normal[:, 0], g2.normal[:, 1]
        normal = n_r[:, None] * e_r + n_z[:, None] * e_z

        def outer(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            return a[:, :, None] * b[:, None, :]

        h = g2.hessian
        hess = (h[:, 0, 0, None, None] * outer(e_r, e_r)
                + h[:, 0, 1, None, None] * (outer(e_r, e_z) + outer(e_z, e_r))
                + h[:, 1, 1, None, None] * outer(e_z, e_z)
                + (n_r / safe)[:, None, None] * outer(e_t, e_t))
        return g2.gap, normal, hess, g2.segment


@dataclass(frozen=True)
class ForearmIndentationMesh:
    """Mesh sizes of the forearm under a stiffness meter, mm.

    Attributes:
        plate: forearm sizes; ``h_fine_mm`` applies under the plate footprint (its radius
            plus ``margin_mm``).
        pin_zone_radius_mm: plan radius of the finer disc about the device axis, mm
            (covers the pin and the gap that opens around it).
        pin_h_mm: element size in that disc, mm (at most ``plate.h_fine_mm``).
        symmetry: the forearm mesh's symmetry (``meshing.forearm3d.build_forearm_mesh``):
            ``"auto"`` keeps unequal bones (a half model), ``"quarter"`` mirrors them.
    """

    plate: ForearmMeshSizes
    pin_zone_radius_mm: float = 3.0
    pin_h_mm: float = 0.4
    symmetry: Symmetry = "auto"

    def __post_init__(self) -> None:
        check_range("pin_zone_radius_mm", self.pin_zone_radius_mm, 0.1, 50.0, "mm")
        check_range("pin_h_mm", self.pin_h_mm, 0.01, self.plate.h_fine_mm, "mm")
        check_choice("symmetry", self.symmetry, SYMMETRIES)


def _plate_sizes(h_mm: float, far_mm: float, margin_mm: float, grading: float,
                 circle_elements: int) -> ForearmMeshSizes:
    return ForearmMeshSizes(h_fine_mm=h_mm, h_far_mm=far_mm, margin_mm=margin_mm,
                            grading=grading, layer_aspect=25.0, far_shell_min_mm=far_mm,
                            circle_elements=circle_elements)


FOREARM_INDENT_MESHES: dict[str, ForearmIndentationMesh] = {
    "coarse": ForearmIndentationMesh(_plate_sizes(4.0, 40.0, 1.0, 2.0, 6), 2.5, 0.8, "quarter"),
    "default": ForearmIndentationMesh(_plate_sizes(2.5, 40.0, 1.5, 1.8, 6), 3.0, 0.4, "quarter"),
    "fine": ForearmIndentationMesh(_plate_sizes(1.5, 24.0, 2.0, 1.5, 8), 3.0, 0.25, "quarter"),
}
"""``indent --model forearm3d --mesh`` levels. Quarter models: the nominal forearm's bones
(6.8 / 7.1 mm, about 30 mm below the skin) mirrored at their mean radius, which moves
the reading by less than the spread between solution paths and halves the DOFs (half
model with the bones as they are: ``symmetry="auto"``; docs/validation.md, Forearm
symmetry). The far field is graded fast (1 mm per mm at coarse) and sized by the bones'
6 elements around: the 300 mm segment at the suction model's grading 1.5 alone costs
~45k DOFs of a half model."""

FOREARM_INDENT_SETTINGS = IndentationSettings(
    intorder=6, contact_intorder=4, contact=ContactSettings(penalty_factor=100.0),
    force_jump_fraction=0.25, newton=NewtonSettings(unsymmetric_merit="natural"))
"""Solver settings of the 3D model: P2 tetrahedra at ``intorder=6`` (15 points: order 2,
exact for the linear stiffness and 3-4x cheaper to assemble, under-enforces the skin
fibres' strain limiter and read 2.3 % low, module docstring; scikit-fem's order 4 has a
negative weight), six contact points per skin triangle (degree 4), and a
stiffer penalty than the axisymmetric model's 10: on the coarse faceted skin the
multiplier updates then converge in few passes. Measured on a 60 mm forearm (plate 4 mm,
pin zone 0.8 mm, grading 1.5: 25.6k DOFs), as-built meter, indent-3d, to 1.2 mm descent:
penalty factor 10 / 100 / 1000 took 229 / 103 / 205 Newton iterations (1000: Newton
itself struggles), pin force 0.08337 / 0.08341 / 0.08342 N. With friction, Newton's
line search takes the natural monotonicity test (``NewtonSettings.unsymmetric_merit``):
on the short coarse forearm at mu = 0.5, 364 Newton iterations against the residual
test's 503, the pin force 8e-6 apart (docs/validation.md, Friction on the 3D meter).

The force-controlled jump waits for a quarter of the target (0.98 N), not the flat
block's 1e-4: from early contact the 3D jump can land on another equilibrium than the
loading path's (the descent steps to the end). On the whole forearm with the fibre set the
jump from 1 % read 2.9 % off the loading path, the jump from 25 % 0.05 % (docs/validation.md,
Force jump on the 3D forearm)."""


@dataclass(frozen=True)
class ForearmIndentationSettings:
    """The 3D stiffness meter's solver settings and mesh sizes as one value: what the
    study engine passes to each mesh group and hashes into its cache keys.

    Attributes:
        solver: load stepping, contact and Newton settings (its ``mesh`` is unused).
        mesh: forearm mesh sizes under the device (``FOREARM_INDENT_MESHES`` levels).
    """

    solver: IndentationSettings = FOREARM_INDENT_SETTINGS
    mesh: ForearmIndentationMesh = dataclasses.field(
        default_factory=lambda: FOREARM_INDENT_MESHES["default"])


class ForearmIndentationModel(AxisymIndentationModel):
    """The stiffness meter pressed radially onto the top of the 3D forearm.

    Args:
        design: the indenter.
        tissue: materials of skin, adipose and muscle (thicknesses unused).
        forearm: the geometry (radii, bones, length; mm).
        settings: solver settings (its ``mesh`` field is unused; see ``mesh_sizes``).
        mesh_sizes: forearm mesh sizes under the device.
        mesh: a prebuilt forearm mesh, to skip meshing.
    """

    _axis = 2
    axisymmetric = False

    def __init__(self, design: IndenterDesign, tissue: TissueStack, forearm: ForearmGeometry,
                 settings: IndentationSettings | None = None,
                 mesh_sizes: ForearmIndentationMesh | None = None,
                 mesh: TaggedMesh | None = None) -> None:
        self.design, self.forearm = design, forearm
        self._pin_radius_mm = design.pin_radius_mm  # as AxisymIndentationModel's
        self.settings = settings or FOREARM_INDENT_SETTINGS
        # Here the cells are tetrahedra and the contact facets triangles.
        check_order("intorder", self.settings.intorder, TET_ORDERS)
        check_order("contact_intorder", self.settings.contact_intorder, TRI_ORDERS)
        self.mesh_sizes = mesh_sizes or FOREARM_INDENT_MESHES["default"]
        self.profile = indenter_profile(design)
        plate_r = design.plate_diameter_mm / 2
        ms = self.mesh_sizes
        self.mesh = mesh or build_forearm_mesh(
            forearm, (plate_r, plate_r), ms.plate, ms.symmetry,
            core_zone=(ms.pin_zone_radius_mm, ms.pin_h_mm))
        self.body = forearm_body(forearm, tissue, self.mesh)
        self._force_factor = self.body.symmetry_factor
        self.device = RevolvedProfileGap(self.profile, forearm.skin_radius_mm)
        m = self.mesh.mesh
        element = ElementVector(ElementTetP2())
        self.basis = CellBasis(m, element, intorder=self.settings.intorder)
        self.ndofs = int(self.basis.N)
        facets = self.mesh.boundaries[SURFACE]
        ends = m.p[:, m.facets[:, facets]]  # (3, 3 vertices, nf)
        mid = ends.mean(axis=1)
        near = (mid[2] > 0.0) & (np.hypot(mid[0], mid[1])
                                 <= plate_r + self.settings.contact_margin_mm)
        facets = facets[near]
        self.facet_basis = FacetBasis(m, element, facets=facets,
                                      intorder=self.settings.contact_intorder)
        ends = ends[:, :, near]
        h_facet = np.mean([np.linalg.norm(ends[:, i] - ends[:, (i + 1) % 3], axis=0)
                           for i in range(3)], axis=0)
        self._facet_h = np.repeat(h_facet, self.facet_basis.X.shape[-1])
        fixed = [self.basis.get_dofs(f).all([f"u^{c + 1}" for c in comps])
                 for f, comps in self.body.supports]
        self.fixed = np.unique(np.concatenate(fixed))
        self.free = np.setdiff1d(np.arange(self.ndofs), self.fixed)
        self._linear = SymmetricSolver(self.settings.precision)
        self._linear_force = SymmetricSolver(self.settings.precision)  # the bordered system of physics.indentation.force_control
        rod = design.sensing_face == "pin+rod"
        self._sensing = PIN_LABELS + (ROD_LABELS if rod else ())
        self._plate = PLATE_LABELS + (() if rod else ROD_LABELS)
        self._h_ref = ms.pin_h_mm
        # The fold test of every converged state (check_unfolded): the skin under the
        # device, seen along its axis, on the model's side of each symmetry plane.
        X = self.basis.doflocs
        half = tuple((k, 1.0 if X[k].min() >= -1e-9 else -1.0)
                     for k, tag in ((0, SYM_X), (1, SYM_Y)) if tag in self.mesh.boundaries)
        self._surface = SurfacePatch(self.basis, facets, axis=self._axis, half_spaces=half)
        self.with_tissue(tissue)

    def _skin_fibres(self) -> Any:
        """Axial and circumferential skin fibres (``physics.suction.forearm_fibres``)."""
        return forearm_fibres

    def _device_gap(self, x: np.ndarray, descent: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        return self.device.gap(x, descent)  # type: ignore[no-any-return]

    def _device_radius(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(np.hypot(x[:, 0], x[:, 1]))

    def _layer_summary(self, fields: dict[str, np.ndarray]) -> list[dict[str, Any]]:
        return list(layer_peaks(fields, self.mesh.subdomains, list(LAYERS)).to_dict(orient="records"))

    def solve(self, descent_mm: float | None = None, progress=None,  # type: ignore[no-untyped-def]
              states=None) -> IndentationResult:
        """Load to the target total force (or to ``descent_mm``); see the base class.

        The result's ``stats`` carry ``symmetry_factor`` too.

        Raises:
            SolverDivergence: with the last converged total force (N) and descent (mm).
        """
        result = super().solve(descent_mm, progress, states)
        stats = {**result.stats, "symmetry_factor": self._force_factor}
        return dataclasses.replace(result, stats=stats)


def forearm_indent(design: IndenterDesign, tissue: TissueStack, forearm: ForearmGeometry,
                   settings: IndentationSettings | None = None,
                   mesh_sizes: ForearmIndentationMesh | None = None) -> IndentationResult:
    """Mesh, solve and read one indenter on the 3D forearm (module docstring)."""
    return ForearmIndentationModel(design, tissue, forearm, settings, mesh_sizes).solve()
