"""The small suction model shared by the suction tests and the sensitivity benchmark.

A quarter forearm with symmetric bones, 120 mm long, one element through the skin, 4 mm
under a 24 x 16 mm aperture (10.2k DOFs), the pressure in one increment (quarters above 2
kPa), tight solver tolerances (AL gap 1e-4 mm, Newton rtol 1e-9) so that finite
differences are not solver noise. ``study_mesh=True`` keeps the ``coarse`` suction mesh
of the CLI as it is (2 skin elements).
"""

from __future__ import annotations

import dataclasses
import math

from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.physics.solver.contact import ContactSettings
from tissuebench.physics.solver.newton import NewtonSettings
from tissuebench.physics.suction import SuctionModel, SuctionSettings

__all__ = ["SMALL_DESIGN", "SMALL_FOREARM", "finite_difference", "small_settings"]

SMALL_DESIGN = SuctionHeadDesign(major_axis_mm=24.0, minor_axis_mm=16.0)
SMALL_FOREARM = ForearmGeometry(radius_bone_radius_mm=7.0, ulna_radius_mm=7.0, length_mm=120.0)


def small_settings(rim: str, pressure_kPa: float = 1.0, study_mesh: bool = False,
                   gap_tol_mm: float = 1e-4, tight_seal: bool = False) -> SuctionSettings:
    """Settings of the small model (module docstring) with rim ``rim``; ``pressure_kPa`` in
    one increment, or in quarters above 2 kPa; ``gap_tol_mm`` the AL gap tolerance, mm.
    ``tight_seal``: the sealed state too converged to the final tolerances (the path's
    are looser), so that finite differences of the rise from the seal are not its noise."""
    base = SuctionSettings()
    # The CLI's ``coarse`` forearm mesh sizes (physics.suction.MESH_LEVELS), mm.
    mesh = dataclasses.replace(base.mesh, h_fine_mm=4.0, h_far_mm=24.0, far_shell_min_mm=24.0)
    if not study_mesh:
        mesh = dataclasses.replace(mesh, skin_elements=1)
    step = 1.0 if pressure_kPa <= 2.0 else 0.25
    # The small model's mesh is the coarse level as given: it checks derivatives and
    # plumbing on one discretisation, not the aperture's reading (no aperture scaling).
    tight = {"path_rtol": 1e-9, "increment_gap_factor": 1.0} if tight_seal else {}
    return dataclasses.replace(base, mesh=mesh, rim=rim, pressure_MPa=pressure_kPa * 1e-3,
                               mesh_scale_semi_minor_mm=None,
                               first_step=step, max_step=step, precompression_steps=1,
                               contact=ContactSettings(gap_tol_mm=gap_tol_mm),
                               newton=NewtonSettings(rtol=1e-9), **tight)


def finite_difference(model: SuctionModel, name: str, step: float,
                      reading: str = "rise_mm") -> float:
    """Central difference of ln(reading) over ``ln p +- step`` by two full solves (the
    model's tissue is restored, not its solved state); ``reading``: ``rise_mm`` or
    ``suction_rise_mm`` (a ``SuctionResult`` attribute, mm)."""
    tissue = model.tissue
    assert tissue is not None
    p = tissue.get(name)
    rises = [getattr(model.with_tissue(tissue.with_parameter(name, p * math.exp(s * step)))
                     .solve(), reading) for s in (1, -1)]
    model.with_tissue(tissue)
    return (math.log(rises[0]) - math.log(rises[1])) / (2 * step)
