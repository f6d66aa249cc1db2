"""The elliptical aperture of a suction head, as the studies use it (:class:`SuctionAdapter`).

It is read on the 3D forearm (``suction-3d``) at the head's pressure (the reading: the
skin rise at the aperture centre from the sealed state, mm; ``studies.engine.suction``). The search draws the minor axis and the aspect
ratio (major = aspect x minor, which keeps ``minor <= major`` by construction) and the
rim width; the rim must seal on the arm (:func:`seal_half_angle_deg`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from tissuebench.designspace import presets
from tissuebench.designspace.bounds import Bound, bound_by_name
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.scenario import ThicknessScenario
from tissuebench.designspace.suction import SUCTION_BOUNDS, SUCTION_RATIO_BOUNDS, SuctionHeadDesign
from tissuebench.designspace.tissue import TissueStack
from tissuebench.physics.sensitivity import FINITE_FACTORS
from tissuebench.studies.devices.base import suggest_on_grid
from tissuebench.studies.engine.groups import SUCTION, MeshGroup, perturbations
from tissuebench.studies.engine.suction import run_suction_group

if TYPE_CHECKING:
    import optuna

    from tissuebench.studies.optimisation.objectives import ScenarioReading
    from tissuebench.studies.optimisation.spec import StudySpec

STUDY_FOREARM = "forearm-nominal"
"""The forearm preset a study's thickness scenarios scale by default (spec ``forearm``)."""


def seal_half_angle_deg(minor_axis_mm: float, rim_width_mm: float, radius_mm: float) -> float:
    """Half-angle of the forearm cylinder (radius ``radius_mm``) that the rim's outer edge
    wraps, degrees; 90 where it wraps past the side of the arm."""
    s = (minor_axis_mm / 2 + rim_width_mm) / radius_mm
    return 90.0 if s >= 1 else math.degrees(math.asin(s))


class SuctionAdapter:
    """The suction head (see :class:`studies.devices.base.DeviceAdapter` for each member)."""

    kind: str = "suction"
    design_class: type = SuctionHeadDesign
    design_words: str = "a suction head design"
    base_preset: str = "lymphatouch-head"
    model_kinds: tuple[str, ...] = (SUCTION,)
    study_model: str = SUCTION
    scenario_warm_start: bool = False
    search: tuple[str, ...] = ("minor_axis_mm", "aspect_ratio", "rim_width_mm")
    params: tuple[tuple[str, str, str], ...] = (("major_axis_mm", "major axis", "mm"), ("minor_axis_mm", "minor axis", "mm"),
              ("aspect_ratio", "aspect ratio", "1"), ("rim_width_mm", "rim width", "mm"))
    # The reading is the rise from the sealed state (studies.engine.rows.SUCTION_READING).
    readings: tuple[dict[str, str], ...] = ({"column": "suction_rise_mm", "label": "skin rise from the seal at nominal thickness", "unit": "mm"},
                {"column": "max_suction_rise_mm", "label": "largest rise from the seal over "
                 "the scenarios", "unit": "mm"},
                {"column": "max_skin_log_strain", "label": "peak skin log strain", "unit": "1"})
    curve: dict[str, str] = {"x": "pressure_kPa", "y": "rise_mm", "x_label": "suction pressure (kPa)",
             "y_label": "skin rise (mm)"}
    confirm_models: tuple[str, ...] = ("forearm3d",)

    def bounds(self) -> dict[str, Bound]:
        table = {b.name: b for b in SUCTION_BOUNDS + SUCTION_RATIO_BOUNDS}
        return {n: table[n] for n in self.search}

    def search_parameters(self, field: str) -> tuple[str, ...]:
        return (field,)

    def solver_settings(self, mesh_level: str) -> Any:
        from tissuebench.physics.suction import MESH_LEVELS, SuctionSettings

        # A study needs the reading, not the curve: one increment to the full pressure
        # (within 0.07 % of the adaptive reading and about half its cost;
        # docs/validation.md, Suction direct against adaptive stepping).
        base = SuctionSettings(stepping="direct")
        return dataclasses.replace(base, mesh=dataclasses.replace(
            base.mesh, **MESH_LEVELS[mesh_level]))

    def curve_settings(self, settings: Any) -> Any | None:
        # The plotted rise-pressure curve needs every increment: read once more, adaptive.
        return dataclasses.replace(settings, stepping="adaptive")

    def study_group(self, base: TissueStack, design: Any, scenario: ThicknessScenario,
                    names: tuple[str, ...], finite: bool, local: bool,
                    labels: dict[str, Any], forearm: str = STUDY_FOREARM) -> MeshGroup:
        arm = scenario.apply_forearm(presets.forearm(forearm))
        variants = perturbations(base, names, FINITE_FACTORS) if finite else ()
        return MeshGroup(design, base, variants, labels, model=SUCTION, forearm=arm,
                         local=names if local else ())

    def confirm_group(self, group: MeshGroup, scenario: ThicknessScenario, model: str,
                      forearm: ForearmGeometry) -> MeshGroup:
        return dataclasses.replace(group, forearm=scenario.apply_forearm(forearm))

    def confirm_settings(self, model: str, mesh_level: str) -> Any:
        return self.solver_settings(mesh_level)

    def suggest(self, trial: optuna.Trial, spec: StudySpec, bounds: dict[str, Bound],
                base: SuctionHeadDesign) -> tuple[SuctionHeadDesign, dict[str, Any]]:
        minor = suggest_on_grid(trial, "minor_axis_mm", bounds["minor_axis_mm"]) \
            if "minor_axis_mm" in bounds else base.minor_axis_mm
        aspect = suggest_on_grid(trial, "aspect_ratio", bounds["aspect_ratio"]) \
            if "aspect_ratio" in bounds else base.major_axis_mm / base.minor_axis_mm
        rim = suggest_on_grid(trial, "rim_width_mm", bounds["rim_width_mm"]) \
            if "rim_width_mm" in bounds else base.rim_width_mm
        major = bound_by_name(SUCTION_BOUNDS, "major_axis_mm").snap(max(aspect * minor, minor))
        cols = {"major_axis_mm": major, "minor_axis_mm": minor, "aspect_ratio": aspect,
                "rim_width_mm": rim}
        design = dataclasses.replace(base, major_axis_mm=major, minor_axis_mm=minor,
                                     rim_width_mm=rim, name="")
        return design, cols

    def constraints(self, limits: Mapping[str, float], design: Any,
                    rows: Sequence[ScenarioReading]) -> dict[str, float]:
        angle = seal_half_angle_deg(getattr(design, "minor_axis_mm"),
                                    getattr(design, "rim_width_mm"),
                                    getattr(design, "fit_radius_mm"))
        return {"seal": angle / limits["max_seal_half_angle_deg"] - 1.0}

    def new_model(self, group: MeshGroup, tissue: TissueStack, settings: Any) -> Any:
        from tissuebench.physics.suction import suction_model

        # both checked in MeshGroup
        assert group.forearm is not None and isinstance(group.design, SuctionHeadDesign)
        return suction_model(group.design, tissue, group.forearm, settings)

    def run_group(self, group: MeshGroup, settings: Any, cache_root: str | None,
                  state_root: str | None) -> list[dict[str, Any]]:
        return run_suction_group(group, settings, cache_root)  # its states are not kept

    def drawing(self, design: Any) -> str:
        from tissuebench.meshing.drawing import suction_drawing_svg

        return suction_drawing_svg(design)


SUCTION_HEAD = SuctionAdapter()
