"""The study file's keys as a typed model: one source for their defaults, their checks,
the commented default file (``tissuebench optimise --print-config``) and the JSON Schema
(``--schema``) an editor completes from.

Each key is a field of :class:`StudyModel` (or of a table: :class:`PopulationTable`,
:class:`ConstraintsTable`, :class:`ConfirmTable`) with its default, a description, its unit
and its allowed values; pydantic checks types and ranges (strict: no string read as a
number, no boolean as an integer, no NaN), :func:`validated` turns its first error into the
project's one-line form (``FIELD = VALUE is invalid; allowed: WHAT``). The checks that need
the presets and the device (a preset's kind, search bounds, scenario scales, the confirming
model) stay in :func:`studies.optimisation.spec.spec`. Adding a key is one field here.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.population import DRAWS
from tissuebench.designspace.vocabulary import DEVICES, TARGETS

LOAD_CELL_N = 1.0 * 9.80665
"""Full scale of the 1000 g indenter load cell (docs/model.md), N."""

MESH_LEVELS = ("coarse", "default", "fine")
SAMPLERS = ("tpe", "nsga2")
FIDELITIES = ("single", "multi")
DETAILS = ("pareto", "none")
"""``details``: the report reads each Pareto design's tornado (every tissue parameter at
50 % / 200 %) and loading curve, or none of them (a 3D suction design's tornado is 16
readings)."""
OBJECTIVE_NAMES = ("robust_sensitivity", "selectivity", "confounding", "signal")
"""Every objective a study may ask for (``studies.optimisation.spec.OBJECTIVES``)."""
DEFAULT_OBJECTIVES = ("robust_sensitivity", "selectivity", "confounding")
TIP_FAMILIES = ("corner", "sphere", "oval")


def key(default: Any, what: str, allowed: str, unit: str = "", **more: Any) -> Any:
    """A study key: its default, what it is (a line), what is allowed (as errors and the
    commented file say it), its unit; ``more``: pydantic constraints (``ge``, ``le``,
    ``pattern``) or ``enum`` (the choices of a string key)."""
    extra: dict[str, Any] = {"allowed": allowed}
    if unit:
        extra["unit"] = unit
    what = f"{what}{f' [{unit}]' if unit else ''}; allowed: {allowed}"
    if "enum" in more:
        extra["enum"] = list(more.pop("enum"))
    return Field(default, description=what, json_schema_extra=extra, **more)


def number(default: float, lo: float, hi: float, what: str, unit: str = "",
           integer: bool = False) -> Any:
    """A numeric key in ``[lo, hi]``."""
    span = f"an integer in [{lo}, {hi}]" if integer else f"a number in [{lo:g}, {hi:g}]"
    return key(default, what, span, unit, ge=lo, le=hi)


class Table(BaseModel):
    """A table of a study file: strict types, unknown keys refused, enums checked."""

    model_config = ConfigDict(strict=True, extra="forbid", allow_inf_nan=False,
                              validate_default=False)

    @field_validator("*", mode="after")
    @classmethod
    def _one_of(cls, value: Any, info: Any) -> Any:
        extra = cls.model_fields[info.field_name].json_schema_extra
        choices = extra.get("enum") if isinstance(extra, dict) else None
        if isinstance(choices, list) and value not in choices:
            raise ValueError("not one of the choices")
        return value


class PopulationTable(Table):
    """``[population]``: the draws of ``scenarios = "population"``."""

    n: int = number(9, 1, 1000, "number of sampled subjects (scenarios besides the "
                    "nominal one)", integer=True)
    seed: int = number(1, 0, 2**31 - 1, "seed of the draws", integer=True)
    data: str = key("", "CSV of measured subjects (skin_mm, adipose_mm, muscle_mm; optional "
                    "site, sex; docs/cli.md, Population from data); '' = draw from the "
                    "tissue preset's summary statistics", "'', or the path of a CSV file")
    draw: str = key("bootstrap", "how subjects are drawn from the CSV: its rows with "
                    "replacement, or a log-normal law fitted to them (keeps the layers' "
                    "correlation)", ", ".join(DRAWS), enum=DRAWS)
    site: str = key("", "keep only the CSV's rows of this site ('' = every row)",
                    "a string")
    sex: str = key("", "keep only the CSV's rows of this sex ('' = every row)", "a string")
    subjects: list[list[float]] = key([], "the subjects' [skin_mm, adipose_mm, muscle_mm] "
                                      "(read from data and stored resolved, or given inline)",
                                      "a list of three thicknesses each", "mm")


class ConstraintsTable(Table):
    """``[constraints]``: the feasibility limits of a design (docs/concepts.md)."""

    load_cell_N: float = number(LOAD_CELL_N, 0.01, 1000.0, "full scale of the load cell: "
                                "the reading's force must stay below it", "N")
    min_pin_length_mm: float = number(1.0, 0.0, 20.0, "shortest pin the housing can "
                                      "hold", "mm")
    max_skin_log_strain: float = number(0.5, 0.01, 5.0, "largest logarithmic strain "
                                        "allowed in the skin", "1")
    max_seal_half_angle_deg: float = number(60.0, 5.0, 60.0, "suction head: largest "
                                            "half-angle of the seal", "deg")


class ConfirmTable(Table):
    """``[confirm]``: the confirming model of ``fidelity = "multi"`` (defaults otherwise)."""

    model: str = key("", "confirming model of the device ('' = its first: forearm3d for "
                     "the indenter)", "'', or a confirming model of the device")
    mesh: str = key("default", "mesh level of the confirming model", ", ".join(MESH_LEVELS),
                    enum=MESH_LEVELS)
    forearm: str = key("forearm-nominal", "forearm preset the scenarios scale (3D "
                       "confirming models)", "a forearm preset")
    forearm_length_mm: float = key(0.0, "forearm length (0 = the preset's)",
                                   "0, or a number in [10, 2000]", "mm")
    front_slack: float = number(0.0, 0.0, 1.0, "relative distance to the screened front "
                                "within which a trial is still confirmed", "1")


class StudyModel(Table):
    """Every key of a study file (``tissuebench optimise --config study.toml``)."""

    name: str = key("skin-indenter", "study name (storage and output folder)",
                    "1-64 letters, digits, '_', '.', '-'",
                    pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
    device: str = key("indenter", "the device searched: the stiffness meter's pin or the "
                      "suction head's aperture", ", ".join(DEVICES), enum=DEVICES)
    target: str = key("skin", "the tissue layer whose stiffness the reading should follow",
                      ", ".join(TARGETS), enum=TARGETS)
    objectives: list[str] = key(list(DEFAULT_OBJECTIVES), "objectives (docs/concepts.md)",
                                "1 to 3 distinct of " + ", ".join(OBJECTIVE_NAMES),
                                min_length=1, max_length=3)
    robust: Literal["worst", "quantile"] = key("worst", "how the scenarios are aggregated: "
                                               "the worst, or a low quantile",
                                               "worst, quantile")
    quantile: float = number(0.1, 0.0, 0.5, "the quantile of robust = 'quantile'", "1")
    sensitivity: Literal["local", "finite"] = key(
        "local", "'local': d ln R / d ln E, one back-substitution per modulus; 'finite': "
        "the 50 %/200 % metric in %", "local, finite")
    tissue: str = key("indent-axisym", "tissue preset (`tissuebench presets`)",
                      "a tissue preset")
    state: str = key("rest", "tissue state applied to the preset", "a state of the preset")
    base_design: str = key("", "device preset the unsearched fields come from ('' = the "
                           "as-built device)", "'', or a preset of the study's device")
    search: list[str] = key([], "searched fields ([] = every searchable field of the "
                            "device)", "a list of the device's searchable fields")
    tip_families: list[str] = key(list(TIP_FAMILIES), "indenter tip families searched",
                                  "a non-empty list of " + ", ".join(TIP_FAMILIES),
                                  min_length=1)
    bounds: dict[str, Any] = key({}, "search bounds narrowed within the design space, "
                                 "{parameter = [low, high]}", "a table {parameter = "
                                 "[low, high]}", "the parameter's (mm, deg or 1)")
    scenarios: Any = key("grid", "thickness scenarios: 'grid' (published), 'nominal', "
                         "'population' ([population]), or [[skin, adipose, muscle], ...] "
                         "thickness scales", "'grid', 'nominal', 'population' or a list "
                         "of scales", "1 (thickness over nominal)")
    population: PopulationTable = Field(default_factory=PopulationTable,
                                        description="draws of scenarios = 'population'")
    mesh: str = key("coarse", "mesh level of the study's model", ", ".join(MESH_LEVELS),
                    enum=MESH_LEVELS)
    friction: float = number(0.0, 0.0, 1000.0, "Coulomb friction coefficient of the skin on "
                             "the indenter's pin and plate or the suction head's rim (0 = "
                             "frictionless; not with sensitivity = 'local')", "-")
    warm_start: bool = key(True, "indentation: start perturbed readings from the "
                           "reference one (a failed warm start is solved again from zero)",
                           "true or false")
    forearm: str = key("forearm-nominal", "suction: the forearm preset its scenarios "
                       "scale", "a forearm preset")
    constraints: ConstraintsTable = Field(default_factory=ConstraintsTable,
                                          description="feasibility limits")
    sampler: str = key("tpe", "optuna sampler", ", ".join(SAMPLERS), enum=SAMPLERS)
    seed: int = number(1, 0, 2**31 - 1, "seed of the study's draws", integer=True)
    startup_trials: int = number(10, 0, 10_000, "random trials before the sampler models "
                                 "(tpe)", integer=True)
    population_size: int = number(20, 2, 10_000, "population of nsga2", integer=True)
    trials: int = number(20, 1, 1_000_000, "total budget of trials", integer=True)
    workers: int = number(1, 1, 256, "local worker processes", integer=True)
    sampling_window: Any = key("workers", "trials sampled at once, so a rerun draws the "
                               "same designs ('workers' = the number of workers; 0 = "
                               "asynchronous)", "'workers' or an integer in [0, 256] "
                               "(0: asynchronous)")
    heartbeat_s: int = number(10, 1, 3600, "heartbeat interval of a trial on RDB storage",
                              "s", integer=True)
    stale_after_s: float = number(3600.0, 1.0, 1e7, "a running trial silent this long is "
                                  "retried", "s")
    output_dir: str = key("", "output folder ('' = tissuebench-out/optimise/<name>); "
                          "stored absolute", "a path")
    cache_dir: str = key("tissuebench-out/cache", "cache of readings; stored absolute",
                         "a path")
    report: bool = key(True, "write results, dimension tables and the dashboard at the "
                       "end", "true or false")
    details: str = key("pareto", "tornado and loading curve of each Pareto design, or "
                       "none", ", ".join(DETAILS), enum=DETAILS)
    reference: str = key("as-built", "the design the dashboard compares the Pareto designs "
                         "with (read once like a trial)", "'as-built', 'none' or the path of "
                         "a design JSON file")
    fidelity: str = key("single", "'multi': screen every trial, confirm the front's "
                        "candidates on the [confirm] model", ", ".join(FIDELITIES),
                        enum=FIDELITIES)
    confirm: ConfirmTable = Field(default_factory=ConfirmTable,
                                  description="confirming model (fidelity = 'multi' only)")


TABLES: dict[str, type[Table]] = {"population": PopulationTable,
                                  "constraints": ConstraintsTable, "confirm": ConfirmTable}
"""The keys of :class:`StudyModel` that are tables, and their models."""

DEFAULT_SPEC: dict[str, Any] = StudyModel().model_dump()
"""Every key of a study file, with its default."""


def allowed(path: tuple[str, ...]) -> str:
    """What a key (``("constraints", "load_cell_N")``) allows, as its field states it."""
    model: type[Table] = TABLES[path[0]] if len(path) == 2 else StudyModel
    extra = model.model_fields[path[-1]].json_schema_extra
    if isinstance(extra, dict) and "allowed" in extra:
        return str(extra["allowed"])
    return "a table with keys " + ", ".join(TABLES[path[-1]].model_fields)


def validated(config: dict[str, Any]) -> dict[str, Any]:
    """``config`` over the defaults, types and ranges checked; the first refusal as a
    DesignError naming the key, the value given and what is allowed."""
    try:
        return StudyModel.model_validate(config).model_dump()
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = tuple(str(p) for p in err["loc"])
        table = loc[0] in TABLES and len(loc) > 1
        path = loc[:2] if table else loc[:1]
        where: type[Table] = TABLES[loc[0]] if table else StudyModel
        value: Any = config
        for p in path:
            value = value.get(p) if isinstance(value, dict) else None
        field = ".".join(path)
        if err["type"] == "extra_forbidden":
            raise DesignError(field, value, "a key of " + ", ".join(where.model_fields)
                              ) from None
        if loc[0] in TABLES and len(loc) == 1:
            raise DesignError(field, value, "a table with keys "
                              + ", ".join(TABLES[loc[0]].model_fields)) from None
        what = allowed(path)
        extra = where.model_fields[path[-1]].json_schema_extra
        choices = isinstance(extra, dict) and "enum" in extra
        if err["type"] == "string_type" and not choices and not what.startswith("a string"):
            what = f"a string: {what}"  # e.g. a preset name given as a list
        raise DesignError(field, value, what) from None


def _toml_value(v: Any) -> str:
    """A default as TOML (strings, booleans, numbers, lists and inline tables)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)  # a TOML basic string for these plain defaults
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"no TOML form for {type(v).__name__}")


def _key_lines(model: type[Table], name: str, value: Any) -> list[str]:
    return [f"# {model.model_fields[name].description}", f"{name} = {_toml_value(value)}"]


def commented_toml() -> str:
    """The default study file, every key with its default and a comment (what, unit,
    allowed values): what ``tissuebench optimise --print-config`` writes."""
    lines = ["# A tissuebench study file: every key with its default "
             "(`tissuebench optimise --config FILE`).",
             "# Keys left out keep their defaults; docs/cli.md (optimise), "
             "docs/concepts.md.", ""]
    tables = []
    for name in StudyModel.model_fields:
        if name in TABLES:
            tables.append(name)
            continue
        lines += _key_lines(StudyModel, name, DEFAULT_SPEC[name]) + [""]
    for name in tables:
        lines += [f"# {StudyModel.model_fields[name].description}", f"[{name}]"]
        for sub in TABLES[name].model_fields:
            lines += _key_lines(TABLES[name], sub, DEFAULT_SPEC[name][sub])
        lines.append("")
    return "\n".join(lines)


def json_schema() -> dict[str, Any]:
    """The JSON Schema of a study file (``tissuebench optimise --schema``), for editors
    (e.g. Taplo or Even Better TOML in VS Code: ``#:schema FILE`` atop the study file)."""
    schema = StudyModel.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "tissuebench study file"
    return schema
