"""What a device adapter provides, and the helpers the adapters share.

A device adapter (one module per device kind of ``designspace.vocabulary.DEVICES``) is
everything the engine, the optimiser, the results and the CLI know of a device. A new
device needs one new module whose adapter provides every member of
:class:`DeviceAdapter`, and its entry in :data:`studies.devices.ADAPTERS`; the device
kind string stays what stored data (specs, bundles, JSON) name it by.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from tissuebench.designspace.bounds import Bound
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.scenario import ThicknessScenario
from tissuebench.designspace.tissue import TissueStack
from tissuebench.studies.engine.groups import MeshGroup

if TYPE_CHECKING:  # optuna is the optimiser's; adapters only draw through its trial
    import optuna

    from tissuebench.studies.optimisation.objectives import ScenarioReading
    from tissuebench.studies.optimisation.spec import StudySpec


class DeviceAdapter(Protocol):
    """One device kind, as the studies use it.

    Attributes:
        kind: the device kind (``designspace.vocabulary.DEVICES``).
        design_class: its design dataclass.
        design_words: the design in words, for messages ("an indenter design").
        base_preset: the as-built preset a study's unsearched fields come from.
        model_kinds: the engine model kinds that read it (:mod:`studies.engine.groups`).
        study_model: the model kind an optimisation study reads it with.
        scenario_warm_start: whether a study's thickness scenarios start from the
            nominal reading (``studies.engine.scenario_warm_starts``).
        search: the searchable fields (a spec's ``search``; all of them by default).
        params: (column, label, unit) of each design column of the trials table.
        readings: the trials table's reading columns (column, label, unit).
        curve: the loading curve's axes (x, y, x_label, y_label).
        confirm_models: the models a multi-fidelity study may confirm its front on (a
            spec's ``confirm.model``; the first is the default).
    """

    kind: str
    design_class: type
    design_words: str
    base_preset: str
    model_kinds: tuple[str, ...]
    study_model: str
    scenario_warm_start: bool
    search: tuple[str, ...]
    params: tuple[tuple[str, str, str], ...]
    readings: tuple[dict[str, str], ...]
    curve: dict[str, str]
    confirm_models: tuple[str, ...]

    def bounds(self) -> dict[str, Bound]:
        """Every search bound, keyed by its optuna parameter name."""

    def search_parameters(self, field: str) -> tuple[str, ...]:
        """The optuna parameters a searched field stands for."""

    def solver_settings(self, mesh_level: str) -> Any:
        """The study model's solver settings at a mesh level (coarse, default, fine)."""

    def curve_settings(self, settings: Any) -> Any | None:
        """Settings of a separate loading-curve solve for a design's details, or None
        where the reference's own solve gives the curve."""

    def study_group(self, base: TissueStack, design: Any, scenario: ThicknessScenario,
                    names: tuple[str, ...], finite: bool, local: bool,
                    labels: dict[str, Any], forearm: str = "forearm-nominal") -> MeshGroup:
        """One thickness scenario of a study as a mesh group; ``forearm``: the preset
        the scenario scales, where the device is read on a forearm."""

    def confirm_group(self, group: MeshGroup, scenario: ThicknessScenario, model: str,
                      forearm: ForearmGeometry) -> MeshGroup:
        """A study group (:meth:`study_group`) read on the confirming model ``model``
        instead; a 3D model reads ``forearm`` (mm) with the scenario's thicknesses."""

    def confirm_settings(self, model: str, mesh_level: str) -> Any:
        """The confirming model's solver settings at a mesh level."""

    def suggest(self, trial: optuna.Trial, spec: StudySpec, bounds: dict[str, Bound],
                base: Any) -> tuple[Any, dict[str, Any]]:
        """A trial's design and its parameter columns."""

    def constraints(self, limits: Mapping[str, float], design: Any,
                    rows: Sequence[ScenarioReading]) -> dict[str, float]:
        """The device's own constraints (feasible where ``g <= 0``)."""

    def new_model(self, group: MeshGroup, tissue: TissueStack, settings: Any) -> Any:
        """The model of a mesh group's reading of ``tissue``."""

    def run_group(self, group: MeshGroup, settings: Any, cache_root: str | None,
                  state_root: str | None) -> list[dict[str, Any]]:
        """Every reading of a mesh group (:func:`studies.engine.run_group`)."""

    def drawing(self, design: Any) -> str:
        """The design drawn to scale, SVG text."""


def suggest_on_grid(trial: optuna.Trial, name: str, b: Bound) -> float:
    """A continuous parameter on the bound's manufacturing grid (its resolution)."""
    # optuna requires (high - low) to be a multiple of step; the grid starts at low.
    steps = math.floor((b.high - b.low) / b.resolution + 1e-9)
    high = b.low + steps * b.resolution
    return b.snap(trial.suggest_float(name, b.low, high, step=b.resolution))
