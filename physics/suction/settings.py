"""Settings of the suction model: SuctionSettings, its choices and constants, mesh levels.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from tissuebench.designspace.errors import DesignError, check_choice, check_order, check_range
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.designspace.units import KPA
from tissuebench.meshing.forearm3d import ForearmMeshSizes, Symmetry
from tissuebench.physics.solver.contact import ContactSettings
from tissuebench.physics.solver.kernel import TET_ORDERS, TRI_ORDERS
from tissuebench.physics.solver.linsolve import PRECISIONS
from tissuebench.physics.solver.materials import DEFAULT_SMOOTHING
from tissuebench.physics.solver.newton import NewtonSettings

__all__ = [
    "AS_BUILT_SEMI_MINOR_MM", "DESCENT_SHIFT", "MESH_LEVELS", "PROFILES", "RIM_CONDITIONS",
    "STEPPINGS", "SUCTION_FOREARM_SIZES", "SUCTION_KRYLOV_ITERATIONS", "SUCTION_PRESSURE_MPA",
    "SuctionSettings", "aperture_mesh_sizes",
]

SUCTION_PRESSURE_MPA = 13.3 * KPA
"""The protocol's negative pressure, 13.3 kPa (100 mmHg), MPa."""
PROFILES: tuple[str, ...] = ("cap", "uniform")
RIM_CONDITIONS: tuple[str, ...] = ("contact", "slide", "bonded", "none")
STEPPINGS: tuple[str, ...] = ("adaptive", "direct")
"""``SuctionSettings.stepping``: a loading curve, or the reading alone."""

SUCTION_FOREARM_SIZES = ForearmMeshSizes(h_fine_mm=3.0, h_far_mm=16.0, margin_mm=4.0,
                                         grading=1.5, skin_elements=1, layer_aspect=25.0,
                                         far_shell_min_mm=16.0, circle_elements=8)
"""Default forearm mesh of the suction model (43,458 DOFs with quadrature order 6): 1
element through the skin and 1 through the adipose, h_fine 3 mm, 8 elements around each
bone; within 2 % of the finer meshes of ``benchmarks.convergence_suction``. Mesh study:
docs/validation.md, Suction mesh convergence."""

SUCTION_KRYLOV_ITERATIONS = 20
"""CG iterations a Newton step of the suction model may take on the kept factor of an
earlier tangent before that tangent is factorised (``NewtonSettings.krylov_iterations``).
Timings: docs/performance.md, Suction solver levers."""

AS_BUILT_SEMI_MINOR_MM = 14.0
"""Semi-minor axis of the as-built head's aperture (28 mm wide), the aperture
:data:`SUCTION_FOREARM_SIZES` was converged on, mm."""


@dataclass(frozen=True)
class SuctionSettings:
    """Solver settings of the suction model: one line per field (unit; the default beside it).

    The problem is path-independent (hyperelastic, frictionless rim, dead pressure): the
    stepping, the tolerances and the solver levers change the path and its round-off, not
    what a converged state is. Near skin E 1160 kPa the full load has two families of stable
    states about 0.3 % apart in rise, and which one a reading ends in depends on its path.
    With ``contact.friction`` > 0 (the contact rim only, adaptive stepping only) the
    reading depends on the loading path itself: ``physics.suction.stepping``.
    Records: docs/validation.md (Suction mesh convergence, quadrature order, direct against
    adaptive stepping, path band, rim conditions, increment tolerances, stability and branch
    switching, secant predictor); timings: docs/performance.md (Suction).
    """

    #: target pressure, MPa; None: the design's ``pressure_MPa``
    pressure_MPa: float | None = None
    #: forearm mesh sizes, mm
    mesh: ForearmMeshSizes = SUCTION_FOREARM_SIZES
    #: forearm symmetry (``meshing.forearm3d``)
    symmetry: Symmetry = "auto"
    #: rim contact penalty and gap tolerance (mm)
    contact: ContactSettings = field(default_factory=ContactSettings)
    #: Newton tolerances; CG steps on a kept factor (:data:`SUCTION_KRYLOV_ITERATIONS`);
    #: with friction the natural monotonicity test (``NewtonSettings.unsymmetric_merit``)
    newton: NewtonSettings = field(
        default_factory=lambda: NewtonSettings(krylov_iterations=SUCTION_KRYLOV_ITERATIONS,
                                               unsymmetric_merit="natural"))
    #: pressure profile: ``cap`` (spherical cap, the source's) or ``uniform``
    profile: str = "cap"
    #: normalised height of the spherical cap, (0, 1]; 1 is a hemisphere
    cap_height: float = 1.0
    #: ``contact``, ``slide`` (16 % low: not a substitute), ``bonded`` or ``none``
    rim: str = "contact"
    #: rounding of the rim's edges, mm
    rim_edge_radius_mm: float = 0.5
    #: ``adaptive`` (increments, a curve) or ``direct`` (one descending increment)
    stepping: str = "adaptive"
    #: first pressure increment (adaptive), fraction of the target
    first_step: float = 0.1
    #: largest pressure increment (adaptive), fraction of the target
    max_step: float = 0.5
    #: smallest increment before giving up, fraction of the target
    min_step: float = 1e-3
    #: equal steps of the rim descent before the pressure
    precompression_steps: int = 2
    #: P2 tetrahedron quadrature order (``TET_ORDERS``): 6, as the fibres' strain limiter needs
    intorder: int = 6
    #: quadrature order on the skin facets (contact and load)
    surface_intorder: int = 4
    #: width of the C1 band rounding the fibre toe, a strain
    fibre_smoothing: float = DEFAULT_SMOOTHING
    #: skin within this plan distance of the rim is a contact candidate, mm
    contact_margin_mm: float = 2.0
    #: points of the dome profile along each axis
    profile_points: int = 11
    #: penetration allowed below the target, times ``contact.gap_tol_mm`` (final: 1)
    increment_gap_factor: float = 10.0
    #: Newton rtol below the target (the final increment uses ``newton.rtol``)
    path_rtol: float = 1e-3
    #: count negative tangent eigenvalues at every increment (PARDISO only); switch branch
    stability_check: bool = True
    #: push along the unstable mode (then 4 times it, both signs), mm
    branch_amplitude_mm: float = 0.05
    #: Newton iterations per multiplier update of a branch switch or descent
    branch_iterations: int = 80
    #: after a switch (or as the last resort), keep descending on the shifted tangent
    branch_follow: bool = True
    #: start increments from the secant of the last two states (off: it starts far off)
    secant_predictor: bool = False
    #: scale the refined zone in-plane below this semi-minor axis, mm (:func:`aperture_mesh_sizes`)
    mesh_scale_semi_minor_mm: float | None = AS_BUILT_SEMI_MINOR_MM
    #: Cholesky factors: ``mixed`` (single, refined in double) or ``double``
    precision: str = "mixed"

    def __post_init__(self) -> None:
        if self.pressure_MPa is not None:
            check_range("pressure_MPa", self.pressure_MPa, 0.0, 0.101325, "MPa", low_open=True)
        check_choice("profile", self.profile, PROFILES)
        check_range("cap_height", self.cap_height, 0.0, 1.0, low_open=True)
        check_choice("rim", self.rim, RIM_CONDITIONS)
        check_choice("stepping", self.stepping, STEPPINGS)
        check_choice("precision", self.precision, PRECISIONS)
        check_range("rim_edge_radius_mm", self.rim_edge_radius_mm, 0.01, 5.0, "mm")
        check_range("first_step", self.first_step, 1e-4, 1.0)
        check_range("max_step", self.max_step, self.first_step, 1.0)
        check_range("min_step", self.min_step, 1e-8, self.first_step)
        check_range("precompression_steps", self.precompression_steps, 1, 100)
        check_order("intorder", self.intorder, TET_ORDERS)
        check_order("surface_intorder", self.surface_intorder, TRI_ORDERS)
        check_range("contact_margin_mm", self.contact_margin_mm, 0.0, 50.0, "mm")
        check_range("profile_points", self.profile_points, 2, 200)
        check_range("increment_gap_factor", self.increment_gap_factor, 1.0, 1e3)
        check_range("path_rtol", self.path_rtol, self.newton.rtol, 0.1)
        check_range("branch_amplitude_mm", self.branch_amplitude_mm, 1e-4, 5.0, "mm")
        check_range("branch_iterations", self.branch_iterations, 1, 1000)
        if self.mesh_scale_semi_minor_mm is not None:
            check_range("mesh_scale_semi_minor_mm", self.mesh_scale_semi_minor_mm, 0.0,
                        100.0, "mm", low_open=True)
        mu = self.contact.friction
        if mu > 0 and self.rim != "contact":
            raise DesignError("friction", mu, "0 with rim = " + repr(self.rim),
                              "only the contact rim has friction")
        if mu > 0 and self.stepping != "adaptive":
            raise DesignError("friction", mu, "0 with stepping = " + repr(self.stepping),
                              "a frictional reading follows its loading path: the pressure "
                              "in adaptive increments, each the next one's slip origin")


DESCENT_SHIFT = 1e-5
"""The descent's tangent shift (the last resort of ``SuctionModel.solve``, and
``SuctionSettings.stepping="direct"`` throughout), relative to the mean diagonal of the
free tangent at the last converged state (the unloaded one for the direct stepping):
where an iterate's tangent is indefinite, its step is taken on the tangent plus this
times that mean (the branch switch uses twice its unstable eigenvalue instead; there is
none here)."""


MESH_LEVELS: dict[str, dict[str, Any]] = {
    "coarse": {"h_fine_mm": 4.0, "h_far_mm": 24.0, "far_shell_min_mm": 24.0},
    "default": {},
    "fine": {"h_fine_mm": 2.0},
}
"""Named forearm mesh levels (``suction --mesh``, a study's ``mesh``): changes to the suction
model's forearm mesh sizes, mm. Their readings and errors: docs/validation.md."""


def aperture_mesh_sizes(design: SuctionHeadDesign, forearm: ForearmGeometry,
                        settings: SuctionSettings) -> ForearmMeshSizes:
    """The forearm mesh sizes for one aperture (``SuctionSettings.mesh_scale_semi_minor_mm``).

    An aperture with semi-minor axis ``b`` below the scale ``b0`` gets ``h_fine_mm`` times
    ``b / b0``, ``margin_mm`` times ``b / b0`` but at least the skin's thickness (and at
    most the unscaled margin), and the adipose the element count the unscaled sizes give
    it (its automatic count follows ``h_fine_mm`` and would reach 4 everywhere along the
    forearm). The far field and the layer counts are unchanged. Without the scaling the
    default 3 mm elements are wider than a small aperture (the aperture sweep's 2 mm
    circle has no surface edge inside it). The margin's floor: the skin bends from under
    the rim's inner edge into the dome over about its own thickness whatever the aperture.
    Measured: docs/validation.md, Suction aperture mesh scaling.
    """
    b0 = settings.mesh_scale_semi_minor_mm
    sizes = settings.mesh
    if b0 is None or design.semi_minor_mm >= b0:
        return sizes
    k = design.semi_minor_mm / b0
    margin = min(sizes.margin_mm, max(sizes.margin_mm * k, forearm.skin_thickness_mm))
    return dataclasses.replace(sizes, h_fine_mm=sizes.h_fine_mm * k, margin_mm=margin,
                               adipose_elements=sizes.adipose_layers(
                                   forearm.adipose_thickness_mm))
