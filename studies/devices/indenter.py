"""The indenter pin of a stiffness meter, as the studies use it (:class:`IndenterAdapter`).

It is read at a fixed total force (the reading: the indenter's share of it, N) on the
axisymmetric flat block (``indentation-axisym``) or the 3D forearm
(``indentation-forearm3d``). The search draws the pin diameter and length on their
manufacturing grids and the tip: its family, and its radius in a fixed-range form, a
ratio (:func:`IndenterAdapter.suggest`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

from tissuebench.designspace.bounds import Bound, bound_by_name
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.indenter import (
    INDENTER_BOUNDS, INDENTER_RATIO_BOUNDS, CornerTip, IndenterDesign, OvalTip, SphereTip,
    corner_from_ratio, oval_from_ratio,
)
from tissuebench.designspace.scenario import ThicknessScenario
from tissuebench.designspace.tissue import TissueStack
from tissuebench.physics.sensitivity import FINITE_FACTORS
from tissuebench.studies.devices.base import suggest_on_grid
from tissuebench.studies.engine.groups import (
    FOREARM_INDENTATION, INDENTATION, MeshGroup, perturbations,
)
from tissuebench.studies.engine.indentation import run_indentation_group

if TYPE_CHECKING:
    import optuna

    from tissuebench.studies.optimisation.objectives import ScenarioReading
    from tissuebench.studies.optimisation.spec import StudySpec


class IndenterAdapter:
    """The indenter (see :class:`studies.devices.base.DeviceAdapter` for each member)."""

    kind: str = "indenter"
    design_class: type = IndenterDesign
    design_words: str = "an indenter design"
    base_preset: str = "stiffness-meter"
    model_kinds: tuple[str, ...] = (INDENTATION, FOREARM_INDENTATION)
    study_model: str = INDENTATION
    scenario_warm_start: bool = True
    search: tuple[str, ...] = ("pin_diameter_mm", "pin_length_mm", "tip")
    params: tuple[tuple[str, str, str], ...] = (("tip_family", "tip family", ""), ("pin_diameter_mm", "pin diameter", "mm"),
              ("pin_length_mm", "pin length", "mm"),
              ("fillet_radius_mm", "corner fillet radius", "mm"),
              ("sphere_radius_mm", "oval sphere radius", "mm"))
    readings: tuple[dict[str, str], ...] = ({"column": "reading_N", "label": "indenter force at 3.93 N total, nominal "
                 "thickness", "unit": "N"},
                {"column": "max_reading_N", "label": "largest indenter force over the "
                 "scenarios", "unit": "N"},
                {"column": "max_skin_log_strain", "label": "peak skin log strain", "unit": "1"})
    curve: dict[str, str] = {"x": "total_force_N", "y": "indenter_force_N", "x_label": "total force (N)",
             "y_label": "indenter force (N)"}
    confirm_models: tuple[str, ...] = ("forearm3d", "axisym")

    def bounds(self) -> dict[str, Bound]:
        table = {b.name: b for b in INDENTER_BOUNDS + INDENTER_RATIO_BOUNDS}
        return {"pin_diameter_mm": table["pin_diameter_mm"],
                "pin_length_mm": table["pin_length_mm"],
                "fillet_ratio": table["tip.fillet_ratio"],
                "sphere_ratio": table["tip.sphere_ratio"]}

    def search_parameters(self, field: str) -> tuple[str, ...]:
        return ("fillet_ratio", "sphere_ratio") if field == "tip" else (field,)

    def solver_settings(self, mesh_level: str) -> Any:
        from tissuebench.physics.indentation import MESH_LEVELS, settings_with_mesh

        return settings_with_mesh(MESH_LEVELS[mesh_level])

    def curve_settings(self, settings: Any) -> Any | None:
        # The study's readings jump to the target force once loaded; the plotted curve
        # needs every load step, so it is read once more without the jump.
        return dataclasses.replace(settings, force_jump_fraction=None)

    def study_group(self, base: TissueStack, design: Any, scenario: ThicknessScenario,
                    names: tuple[str, ...], finite: bool, local: bool,
                    labels: dict[str, Any], forearm: str = "forearm-nominal") -> MeshGroup:
        ref = scenario.apply(base)  # the flat block: no forearm
        variants = perturbations(ref, names, FINITE_FACTORS) if finite else ()
        return MeshGroup(design, ref, variants, labels, model=INDENTATION,
                         local=names if local else ())

    def confirm_group(self, group: MeshGroup, scenario: ThicknessScenario, model: str,
                      forearm: ForearmGeometry) -> MeshGroup:
        if model == "axisym":
            return group  # the flat block at another mesh level: the settings differ
        return dataclasses.replace(group, model=FOREARM_INDENTATION, warm_from=None,
                                   forearm=scenario.apply_forearm(forearm))

    def confirm_settings(self, model: str, mesh_level: str) -> Any:
        if model == "axisym":
            return self.solver_settings(mesh_level)
        from tissuebench.physics.indentation.forearm3d import (
            FOREARM_INDENT_MESHES, ForearmIndentationSettings,
        )

        return ForearmIndentationSettings(mesh=FOREARM_INDENT_MESHES[mesh_level])

    def suggest(self, trial: optuna.Trial, spec: StudySpec, bounds: dict[str, Bound],
                base: IndenterDesign) -> tuple[IndenterDesign, dict[str, Any]]:
        """The pin's diameter and length, and its tip. The tip radius is searched as a
        ratio so that its range never depends on other parameters: the corner fillet as
        a fraction of the largest the pin allows, ``min(pin radius, pin length)``, the
        oval cap's sphere radius as a multiple of the pin radius; the radius is snapped to
        its own resolution. TPE (``group=True``) draws a ratio only with its family;
        other samplers draw both ratios on every trial, so that every sampler really
        optimises the radii."""
        d = suggest_on_grid(trial, "pin_diameter_mm", bounds["pin_diameter_mm"]) \
            if "pin_diameter_mm" in bounds else base.pin_diameter_mm
        length = suggest_on_grid(trial, "pin_length_mm", bounds["pin_length_mm"]) \
            if "pin_length_mm" in bounds else base.pin_length_mm
        cols: dict[str, Any] = {"pin_diameter_mm": d, "pin_length_mm": length,
                                "tip_family": base.tip_family, "fillet_radius_mm": math.nan,
                                "sphere_radius_mm": math.nan}
        tip = base.tip
        if "fillet_ratio" in bounds:
            families = list(spec["tip_families"])
            family = trial.suggest_categorical("tip_family", families) if len(families) > 1 \
                else families[0]
            every = spec["sampler"] != "tpe"  # samplers that cannot optimise conditionals
            ratios = {}
            for fam, name in (("corner", "fillet_ratio"), ("oval", "sphere_ratio")):
                if fam in families and (every or family == fam):
                    ratios[fam] = suggest_on_grid(trial, name, bounds[name])
            fillet_res = bound_by_name(INDENTER_BOUNDS, "tip.fillet_radius_mm").resolution
            sphere_res = bound_by_name(INDENTER_BOUNDS, "tip.sphere_radius_mm").resolution
            if family == "corner":
                raw = corner_from_ratio(d, length, ratios["corner"]).fillet_radius_mm
                # Snap down so the fillet never exceeds min(r, L), and keep one step at least.
                radius = max(fillet_res, math.floor(raw / fillet_res + 1e-9) * fillet_res)
                tip = CornerTip(round(radius, 4))
                cols["fillet_radius_mm"] = tip.fillet_radius_mm
            elif family == "oval":
                raw = oval_from_ratio(d, ratios["oval"]).sphere_radius_mm
                radius = max(math.ceil(raw / sphere_res - 1e-9) * sphere_res,
                             d / 2 + sphere_res)
                tip = OvalTip(round(radius, 4))
                cols["sphere_radius_mm"] = tip.sphere_radius_mm
            else:
                tip = SphereTip()
            cols["tip_family"] = family
        design = dataclasses.replace(base, pin_diameter_mm=d, pin_length_mm=length, tip=tip,
                                     name="")
        return design, cols

    def constraints(self, limits: Mapping[str, float], design: Any,
                    rows: Sequence[ScenarioReading]) -> dict[str, float]:
        out = {"load_cell": max(r.reading for r in rows) / limits["load_cell_N"] - 1.0}
        length = getattr(design, "pin_length_mm")
        if limits["min_pin_length_mm"] > 0:
            out["min_pin_length"] = 1.0 - length / limits["min_pin_length_mm"]
        return out

    def new_model(self, group: MeshGroup, tissue: TissueStack, settings: Any) -> Any:
        assert isinstance(group.design, IndenterDesign)  # checked in MeshGroup
        if group.model == FOREARM_INDENTATION:
            from tissuebench.physics.indentation.forearm3d import ForearmIndentationModel

            assert group.forearm is not None  # checked in MeshGroup
            return ForearmIndentationModel(group.design, tissue, group.forearm,
                                           settings.solver, settings.mesh)
        from tissuebench.physics.indentation import AxisymIndentationModel

        return AxisymIndentationModel(group.design, tissue, settings)

    def run_group(self, group: MeshGroup, settings: Any, cache_root: str | None,
                  state_root: str | None) -> list[dict[str, Any]]:
        return run_indentation_group(group, settings, cache_root, state_root)

    def drawing(self, design: Any) -> str:
        from tissuebench.meshing.drawing import indenter_drawing_svg

        return indenter_drawing_svg(design)


INDENTER = IndenterAdapter()
