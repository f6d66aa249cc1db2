"""The unit of work of the engine: a :class:`MeshGroup` (one design on one set of layer
thicknesses, with the material :class:`Variant` s to read on its mesh), the model kinds a
group can be read with, and the helpers that build groups (:func:`perturbations`,
:func:`scenario_warm_starts`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from tissuebench.designspace import DeviceDesign
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.tissue import TissueStack

if TYPE_CHECKING:  # the physics settings, for annotations only (imported where solved)
    from tissuebench.physics.indentation import IndentationSettings
    from tissuebench.physics.indentation.forearm3d import ForearmIndentationSettings
    from tissuebench.physics.suction import SuctionSettings

    SolverSettings = IndentationSettings | ForearmIndentationSettings | SuctionSettings

INDENTATION = "indentation-axisym"
"""Model kind: the stiffness meter on the axisymmetric layered block."""
FOREARM_INDENTATION = "indentation-forearm3d"
"""Model kind: the stiffness meter on the 3D forearm."""
SUCTION = "suction-3d"
"""Model kind: the suction head on the 3D forearm."""
MODEL_KINDS = (INDENTATION, FOREARM_INDENTATION, SUCTION)


READING_UNITS = {INDENTATION: "N", FOREARM_INDENTATION: "N", SUCTION: "mm"}
"""The reading of each model kind: indenter force at 3.93 N total (N), skin rise (mm)."""


INDENTATION_KINDS = (INDENTATION, FOREARM_INDENTATION)
"""The stiffness meter on the flat block (fast) and on the 3D forearm (high fidelity;
settings are a ``physics.indentation.forearm3d.ForearmIndentationSettings``)."""


FOREARM_KINDS = (FOREARM_INDENTATION, SUCTION)
"""Model kinds on the 3D forearm: their groups carry the forearm geometry."""


FRICTION_PARAMETER = "contact.friction"
"""The contact parameter of the sensitivity tables: the Coulomb coefficient of the skin on
the device (-), a solver setting, not a tissue parameter."""

FRICTION_LEVELS = (0.1, 0.3, 0.5, 0.9)
"""Friction coefficients the parameter table reads each device at (-), against its
frictionless reading."""

TORNADO_FRICTION = 0.5
"""The coefficient a design's tornado reads friction at (-), against the study's own
readings: a frictionless study's bar is the change at this coefficient; a frictional
study's bar is the change to frictionless."""


def friction_settings(settings: Any, mu: float) -> Any:
    """``settings`` with the contact's Coulomb coefficient ``mu`` (-) on the loading path
    every frictional reading takes: the indenter pressed on in descent steps to the end
    (no force jump), the suction head's pressure in increments (no direct stepping); the
    3D meter's settings get it in their ``solver``. So ``mu = 0`` here is the
    frictionless reading of that path: the friction rows compare readings of one path
    (the jump's reading differs by the path tolerance, 0.14 % on the coarse as-built
    meter: docs/validation.md, Friction)."""
    if hasattr(settings, "solver"):  # ForearmIndentationSettings
        return dataclasses.replace(settings, solver=friction_settings(settings.solver, mu))
    changes: dict[str, Any] = {"contact": dataclasses.replace(settings.contact,
                                                              friction=float(mu))}
    if getattr(settings, "force_jump_fraction", None) is not None:
        changes["force_jump_fraction"] = None
    if getattr(settings, "stepping", None) == "direct":
        changes["stepping"] = "adaptive"
    return dataclasses.replace(settings, **changes)


def tornado_friction(mu: float) -> float:
    """The coefficient of a tornado's friction bar for a study at ``mu`` (-)
    (:data:`TORNADO_FRICTION`)."""
    return TORNADO_FRICTION if mu == 0 else 0.0


@dataclass(frozen=True)
class Variant:
    """One material state to read on a group's mesh.

    Attributes:
        tissue: the tissue stack (same thicknesses as the group's reference).
        labels: columns copied into the result row (scenario, parameter, factor...).
    """

    tissue: TissueStack
    labels: dict[str, Any] = field(default_factory=dict)


def perturbations(reference: TissueStack, names: Sequence[str],
                  factors: Sequence[float]) -> tuple[Variant, ...]:
    """The finite metric's variants: each parameter of ``names`` at each factor
    (``physics.sensitivity.perturbed_value``), labelled ``parameter, factor, value``."""
    from tissuebench.physics.sensitivity import check_parameter, perturbed_value

    out = []
    for p in names:
        v0 = check_parameter(reference, p)
        for f in factors:
            value = perturbed_value(p, v0, f)
            out.append(Variant(reference.with_parameter(p, value),
                               {"parameter": p, "factor": float(f), "value": value}))
    return tuple(out)


@dataclass(frozen=True)
class MeshGroup:
    """A design on one set of thicknesses with the material variants to read.

    Attributes:
        design: the device design.
        reference: the reference tissue (its thicknesses set the mesh); read first.
        variants: further material states on the same mesh.
        labels: columns copied into every row of the group.
        model: model kind (:data:`MODEL_KINDS`).
        local: parameters whose local sensitivity ``d ln R / d ln p`` is wanted at the
            reference (one back-substitution each on the reference's tangent): at a fixed
            total force (indentation) or a fixed pressure (suction).
        forearm: the forearm geometry of a 3D (suction) group, thicknesses applied; the
            tissue stack's thicknesses are then not used.
        warm_from: the hub of a scenario warm start (flat-block indentation only): a
            tissue stack of other thicknesses whose reading, solved from the unloaded
            state on its own mesh, seeds this group's reference
            (:mod:`physics.indentation.warm_start`). The hub's reading and state are solved once
            and kept in the cache; every key of the group records the hub, so a
            warm-started reading never answers for a cold one. None: the reference is
            solved from the unloaded state.
        variants_from_zero: indentation only: solve every variant from the unloaded state
            on the group's mesh, as the reference is, instead of from the reference's
            converged state (``solve_warm``). About twice the Newton iterations; for
            designs whose readings depend on the start (``benchmarks.audit_warm_starts``).
    """

    design: DeviceDesign
    reference: TissueStack
    variants: tuple[Variant, ...] = ()
    labels: dict[str, Any] = field(default_factory=dict)
    model: str = INDENTATION
    local: tuple[str, ...] = ()
    forearm: ForearmGeometry | None = None
    warm_from: TissueStack | None = None
    variants_from_zero: bool = False

    def __post_init__(self) -> None:
        if self.model not in MODEL_KINDS:
            raise ValueError(f"model = {self.model!r}; allowed: {', '.join(MODEL_KINDS)}")
        from tissuebench.studies.devices import model_device  # the devices build on groups

        device = model_device(self.model)
        if not isinstance(self.design, device.design_class):
            raise ValueError(f"model {self.model!r} needs {device.design_words}, got "
                             f"{type(self.design).__name__}")
        if self.variants_from_zero and self.model not in INDENTATION_KINDS:
            raise ValueError(f"variants_from_zero: indentation groups only, not "
                             f"{self.model!r} (suction variants are solved from zero)")
        if self.model in FOREARM_KINDS and self.forearm is None:
            raise ValueError(f"model {self.model!r} needs a forearm geometry")
        ref_t = self.reference.thicknesses_mm
        if self.warm_from is not None:
            if self.model != INDENTATION:
                raise ValueError(f"warm_from: scenario warm starts need model "
                                 f"{INDENTATION!r}, not {self.model!r}")
            if self.warm_from.thicknesses_mm == ref_t:
                raise ValueError("warm_from has the reference's own thicknesses: read "
                                 "material changes on one mesh as variants")
        for v in self.variants:
            if v.tissue.thicknesses_mm != ref_t:
                raise ValueError("every variant of a mesh group must keep the reference "
                                 "thicknesses (one mesh per thickness scenario)")

    def layers_text(self) -> str:
        """The layer thicknesses the group is read on, for messages: ``skin 1.2 mm,
        adipose 2 mm, muscle 10 mm`` (on the 3D forearm: skin and adipose thickness and
        the muscle radius, which the bones fix)."""
        f = self.forearm
        if f is not None:
            return (f"skin {f.skin_thickness_mm:.3g} mm, adipose {f.adipose_thickness_mm:.3g} "
                    f"mm, muscle radius {f.muscle_radius_mm:.3g} mm")
        return ", ".join(f"{name} {layer.thickness_mm:.3g} mm"
                         for name, layer in self.reference.layers())

    def hub(self) -> "MeshGroup | None":
        """The group of the hub's reading alone (None without ``warm_from``)."""
        if self.warm_from is None:
            return None
        return MeshGroup(self.design, self.warm_from, model=self.model)

    def tissues(self) -> list[tuple[TissueStack, dict[str, Any]]]:
        """(tissue, row labels) of the reference, then of each variant."""
        out = [(self.reference, {**self.labels, "variant": "reference"})]
        out += [(v.tissue, {**self.labels, "variant": "perturbed", **v.labels})
                for v in self.variants]
        return out


def scenario_warm_starts(groups: Sequence[MeshGroup], hub: TissueStack) -> list[MeshGroup]:
    """``groups`` with every flat-block indentation group whose thicknesses differ from
    ``hub``'s warm-started from the hub's reading (:attr:`MeshGroup.warm_from`); a group
    on the hub's thicknesses is the hub's own mesh and stays as it is."""
    out = []
    for g in groups:
        if g.model == INDENTATION and g.reference.thicknesses_mm != hub.thicknesses_mm:
            g = dataclasses.replace(g, warm_from=hub)
        out.append(g)
    return out
