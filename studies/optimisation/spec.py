"""What an optimisation study asks: device, target tissue, objectives, constraints, search
bounds, thickness scenarios and budget, as one validated value.

A study is described by a TOML file whose keys are those of :data:`DEFAULT_SPEC`
(``tissuebench optimise --config study.toml``); the CLI flags override it. Every key is
checked before anything is meshed, solved or stored, and an error names the key, the value
and what is allowed. The validated spec is stored with the study (as JSON in its user
attributes), so that a worker joining from another machine evaluates exactly the same
question.

The objectives (docs/model.md), over the thickness scenarios of the study:

* ``robust_sensitivity`` (maximised): the target's sensitivity ``|S_target|`` in the worst
  scenario (``robust = "worst"``) or at a low quantile (``robust = "quantile"``, ``quantile``).
  ``S`` is the local ``|d ln R / d ln E|`` (``sensitivity = "local"``, one
  back-substitution per parameter) or the finite 50 %/200 % metric in % (``"finite"``).
* ``selectivity`` (maximised): ``|S_target| / max |S_other|`` per scenario (others: the
  other two layers' moduli), aggregated like the sensitivity.
* ``confounding`` (minimised): how far thickness alone moves the reading relative to the
  change that the target's stiffness causes: ``ln(R_max / R_min)`` over the scenarios at the
  reference stiffness, divided by the nominal ``|d ln R / d ln E_target|`` (local), i.e. the
  change of ``ln E_target`` that would move the reading as much as the thickness spread; or
  the spread in % over the nominal finite metric in % (finite).
* ``signal`` (maximised): the absolute change of the reading (N for the indenter's force, mm
  for the suction head's rise) when the target's modulus halves or doubles, aggregated like
  the sensitivity: ``ln 2 * |d ln R / d ln E_target| * R`` (local, linearised) or the mean
  ``|R(E/2) - R|, |R(2E) - R|`` (finite, ``|S| / 100 * R``). A relative sensitivity of a
  small reading is a small change against the instrument's resolution: thin pins are
  relatively sensitive but carry little force (docs/concepts.md, Signal).

``scenarios = "population"`` draws ``population.n`` scenarios seeded by
``population.seed``: from the published summary statistics, or from measured subjects
(``population.data``, a CSV; ``draw`` bootstrap or lognormal; :mod:`designspace.population`),
whose rows the spec stores resolved in ``population.subjects``.

``seed`` fixes the study: a trial's draws depend on the seed and its number, and with
``sampling_window`` (default: the number of ``workers``) its sampler sees the same trials
however the workers are scheduled, so a rerun draws the same designs under the same
numbers (:mod:`studies.optimisation.sampling`; ``sampling_window = 0`` gives that up for workers that
never wait).

``warm_start`` (indentation; default true): each perturbed reading starts from its
scenario's reference reading and each thickness scenario's reference from the nominal
one (``studies.engine``); a warm start that fails is solved again from zero before the
reading fails. ``false`` solves every reading from zero: about twice the Newton
iterations, for designs whose readings depend on the start
(``benchmarks.audit_warm_starts``). Suction readings always start from zero.

``fidelity = "multi"`` screens every trial on the study's own model (``mesh``; the flat
block for the meter) and confirms the candidates for the front on the accurate model of
the ``confirm`` table (:mod:`studies.optimisation.fidelity`): ``model`` (the device's
:attr:`~studies.devices.base.DeviceAdapter.confirm_models`, the first by default), its
``mesh`` level, the ``forearm`` preset the scenarios scale (3D models) and its
``forearm_length_mm`` (0: the preset's), and ``front_slack``, the relative distance to the
screened front within which a trial is still confirmed. ``fidelity = "single"`` (the
default) reads every trial on the study's model only.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tissuebench.designspace import presets
from tissuebench.designspace.bounds import Bound
from tissuebench.designspace.errors import DesignError, is_finite_number
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.population import check_subjects, measured_scenarios, read_subjects
from tissuebench.designspace.scenario import NOMINAL, ThicknessScenario, population_samples, published_grid
from tissuebench.designspace.vocabulary import DEVICES, TARGETS
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.studies.devices import DeviceAdapter, device_adapter
from tissuebench.studies.optimisation import specmodel
from tissuebench.studies.optimisation.specmodel import (DETAILS, FIDELITIES, LOAD_CELL_N,
                                                        MESH_LEVELS, SAMPLERS, validated)

OBJECTIVES: dict[str, tuple[str, str]] = {
    "robust_sensitivity": ("maximize", "sensitivity of the reading to the target tissue's "
                           "stiffness in the worst (or a low-quantile) thickness scenario"),
    "selectivity": ("maximize", "target sensitivity over the largest other tissue's "
                    "sensitivity, worst (or low-quantile) scenario"),
    "confounding": ("minimize", "how far thickness variation alone moves the reading, as a "
                    "multiple of the change the target's stiffness causes"),
    "signal": ("maximize", "change of the reading, in its unit, when the target's modulus "
               "halves or doubles, worst (or low-quantile) scenario"),
}
"""Objective name -> (direction, what it means in words)."""

DEFAULT_SPEC = specmodel.DEFAULT_SPEC
"""Every key of a study file, with its default (:class:`specmodel.StudyModel`, where each
key's description, unit and allowed values are)."""

def _fail(key: str, value: Any, allowed: str) -> DesignError:
    return DesignError(key, value, allowed)


@dataclass(frozen=True)
class StudySpec:
    """A validated study description (see the module docstring); build with :func:`spec`."""

    data: dict[str, Any]

    def __getitem__(self, key: str) -> Any:
        return self.data[key]

    @property
    def directions(self) -> list[str]:
        return [OBJECTIVES[o][0] for o in self.data["objectives"]]

    @property
    def parameters(self) -> tuple[str, ...]:
        """The tissue moduli whose sensitivities the objectives need, target first."""
        target = self.data["target"]
        return tuple(f"{layer}.E_MPa" for layer in
                     [target] + [t for t in TARGETS if t != target])

    def bounds(self) -> dict[str, Bound]:
        """Search bound of each searched optuna parameter (overrides applied)."""
        return search_bounds(self.data)

    @property
    def device(self) -> DeviceAdapter:
        """The adapter of the study's device (``studies.devices``)."""
        return device_adapter(self.data["device"])

    def base(self) -> IndenterDesign | SuctionHeadDesign:
        name = self.data["base_design"] or self.device.base_preset
        return presets.device(name)  # type: ignore[return-value]

    def scenarios(self) -> tuple[ThicknessScenario, ...]:
        return thickness_scenarios(self.data)


def search_bounds(data: dict[str, Any]) -> dict[str, Bound]:
    """The searched parameters' bounds, with the study's overrides checked and applied."""
    from dataclasses import replace

    device = device_adapter(data["device"])
    every = device.bounds()
    searched = list(data["search"]) or list(device.search)
    names: list[str] = []
    for s in searched:
        names += device.search_parameters(s)
    out = {}
    for n in names:
        out[n] = every[n]
    for n, pair in data["bounds"].items():
        if n not in out:
            raise _fail(f"bounds.{n}", pair, "a searched parameter: " + ", ".join(out))
        b = out[n]
        if not (isinstance(pair, (list, tuple)) and len(pair) == 2
                and all(is_finite_number(v) for v in pair)):
            raise _fail(f"bounds.{n}", pair, f"[low, high] in {b.unit}, two finite numbers")
        lo, hi = float(pair[0]), float(pair[1])
        if not (b.low <= lo < hi <= b.high) or hi - lo < b.resolution:
            raise _fail(f"bounds.{n}", pair, f"low < high within [{b.low:g}, {b.high:g}] "
                        f"{b.unit}, at least one resolution step ({b.resolution:g}) apart")
        out[n] = replace(b, low=lo, high=hi)
    return out


def thickness_scenarios(data: dict[str, Any]) -> tuple[ThicknessScenario, ...]:
    """The study's thickness scenarios (nominal always first)."""
    sc = data["scenarios"]
    if sc == "grid":
        grid = published_grid()
        return (NOMINAL,) + tuple(s for s in grid if s.name != "skin100-adipose100")
    if sc == "nominal":
        return (NOMINAL,)
    if sc == "population":
        pop = data["population"]
        if pop["subjects"]:
            return (NOMINAL,) + measured_scenarios(pop["subjects"], pop["draw"], int(pop["n"]),
                                                   int(pop["seed"]), model_thicknesses(data))
        return (NOMINAL,) + population_samples(int(pop["n"]), int(pop["seed"]),
                                               presets.tissue(data["tissue"]))
    out = [NOMINAL]
    for i, item in enumerate(sc):
        s, a, m = (_scenario_scale(i, f, v) for f, v in zip(SCENARIO_SCALES, item))
        name = f"skin{100 * s:.0f}-adipose{100 * a:.0f}-muscle{100 * m:.0f}"
        if (s, a, m) != (1.0, 1.0, 1.0):
            try:
                out.append(ThicknessScenario(s, a, m, name=name))
            except DesignError as exc:
                raise DesignError(f"scenarios[{i}].{exc.field}", exc.value, exc.allowed) from None
    return tuple(out)


def model_thicknesses(data: dict[str, Any]) -> tuple[float, float, float]:
    """The nominal skin, adipose and muscle thickness (mm) the study's scenarios scale:
    the flat block's (the tissue preset's), or the ``forearm`` preset's skin and adipose
    where the device is read on a forearm (whose muscle the scenarios do not scale)."""
    stack = presets.tissue(data["tissue"])
    study = StudySpec(data)
    group = study.device.study_group(stack, study.base(), NOMINAL, (), False, False, {},
                                     forearm=data["forearm"])
    if group.forearm is not None:
        arm = group.forearm
        return arm.skin_thickness_mm, arm.adipose_thickness_mm, stack.muscle.thickness_mm
    s, a, m = group.reference.thicknesses_mm
    return s, a, m


def _population(data: dict[str, Any]) -> None:
    """Check the ``population`` table; with ``scenarios = "population"`` and ``data``
    given, read the subjects from the CSV (``population.subjects``, stored resolved, so
    that a worker or ``results`` elsewhere needs no file); rows given or stored are
    checked against the model's thickness range."""
    pop = data["population"]  # types, ranges and choices: specmodel.PopulationTable
    if not pop["data"] and not pop["subjects"]:
        for key, default in (("draw", "bootstrap"), ("site", ""), ("sex", "")):
            if pop[key] != default:
                raise _fail(f"population.{key}", pop[key], f"{default!r} (the default) unless "
                            "population.data names a CSV of measured subjects")
    if data["scenarios"] != "population":
        return
    reference = model_thicknesses(data)
    if pop["subjects"]:
        if (pop["site"] or pop["sex"]) and not pop["data"]:
            key = "site" if pop["site"] else "sex"
            raise _fail(f"population.{key}", pop[key], "'' with population.subjects given "
                        "inline (they have no site or sex column)")
        pop["subjects"] = check_subjects(pop["subjects"], reference, "population.subjects")
    elif pop["data"]:
        pop["subjects"] = read_subjects(pop["data"], reference,
                                        {"site": pop["site"], "sex": pop["sex"]})


SCENARIO_SCALES = ("skin_scale", "adipose_scale", "muscle_scale")
"""What each of a ``scenarios`` entry's three numbers is (``ThicknessScenario``'s fields)."""


def _scenario_scale(i: int, name: str, value: Any) -> float:
    if not is_finite_number(value):
        raise DesignError(f"scenarios[{i}].{name}", value, "a finite number, the layer's "
                          "thickness over its nominal")
    return float(value)


def _check_number(key: str, value: Any, low: float, high: float, integer: bool = False) -> None:
    kind = int if integer else (int, float)
    if not is_finite_number(value) or not isinstance(value, kind) or not low <= value <= high:
        what = "an integer" if integer else "a number"
        raise _fail(key, value, f"{what} in [{low:g}, {high:g}]")


def _str_list(value: Any) -> bool:
    """A list of strings (what the list-valued keys hold; a nested list is not hashable)."""
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def spec(config: dict[str, Any] | None = None) -> StudySpec:
    """Defaults updated by ``config``, every key and value checked.

    Raises:
        ValueError: naming the key, the value and what is allowed.
    """
    data = validated(dict(config or {}))
    objs = data["objectives"]
    if (not _str_list(objs) or not 1 <= len(objs) <= 3 or len(set(objs)) != len(objs)
            or any(o not in OBJECTIVES for o in objs)):
        raise _fail("objectives", objs, "1 to 3 distinct of " + ", ".join(OBJECTIVES))
    tissue = presets.tissue(data["tissue"])  # DesignError names an unknown preset
    presets.apply_state(tissue, data["state"])
    device = device_adapter(data["device"])
    base = StudySpec(data).base()
    if not isinstance(base, device.design_class):
        raise _fail("base_design", data["base_design"], f"a {data['device']} preset")
    allowed = device.search
    if not _str_list(data["search"]) or any(s not in allowed for s in data["search"]):
        raise _fail("search", data["search"], "a list of " + ", ".join(allowed))
    fams = data["tip_families"]
    if (not _str_list(fams) or not fams or len(set(fams)) != len(fams)
            or any(f not in ("corner", "sphere", "oval") for f in fams)):
        raise _fail("tip_families", fams, "a non-empty list of corner, sphere, oval")
    if not isinstance(data["bounds"], dict):
        raise _fail("bounds", data["bounds"], "a table {parameter = [low, high]}")
    search_bounds(data)
    sc = data["scenarios"]
    if isinstance(sc, list):
        if not sc:
            raise _fail("scenarios", sc, "a non-empty list of [skin, adipose, muscle] scales")
        for i, item in enumerate(sc):
            if not (isinstance(item, (list, tuple)) and len(item) == 3):
                raise _fail(f"scenarios[{i}]", item, "[skin, adipose, muscle] thickness scales")
    elif sc not in ("grid", "nominal", "population"):
        raise _fail("scenarios", sc, "'grid', 'nominal', 'population' or a list of scales")
    # The forearm of the 3D readings (the suction head's): a preset name.
    if not isinstance(data["forearm"], str) or data["forearm"] not in presets.FOREARMS:
        raise _fail("forearm", data["forearm"], ", ".join(presets.FOREARMS))
    if data["device"] != "suction" and data["forearm"] != DEFAULT_SPEC["forearm"]:
        raise _fail("forearm", data["forearm"], f"{DEFAULT_SPEC['forearm']!r} (only the "
                    "suction head is read on a forearm)")
    _population(data)
    thickness_scenarios(data)  # scale ranges (DesignError)
    if data["sampling_window"] == "workers":
        data["sampling_window"] = data["workers"]  # stored resolved: a resume keeps it
    w = data["sampling_window"]
    if isinstance(w, bool) or not isinstance(w, int) or not 0 <= w <= 256:
        raise _fail("sampling_window", w, "'workers' or an integer in [0, 256] (0: asynchronous)")
    if not data["output_dir"]:
        data["output_dir"] = f"tissuebench-out/optimise/{data['name']}"
    for k in ("output_dir", "cache_dir"):  # stored absolute: read from any folder
        data[k] = str(Path(data[k]).absolute())
    reference_design(data, device)
    _check_fidelity(data, device)
    _check_friction(data)
    return StudySpec(data)


def _check_friction(data: dict[str, Any]) -> None:
    """``friction``: the indenter's pin and plate (either model, the multi-fidelity 3D
    confirmation included) and the suction head's contact rim; never with local
    sensitivities."""
    mu = data["friction"]
    if mu == 0:
        return
    if data["sensitivity"] == "local":
        raise _fail("friction", mu, "0 with sensitivity = 'local' (the local derivative "
                    "holds the stick history fixed, so it is not the derivative of a "
                    "path-dependent reading; sensitivity = 'finite' re-solves each "
                    "perturbed tissue along its own loading path)")


def with_friction(settings: Any, data: dict[str, Any]) -> Any:
    """A model's solver ``settings`` with the study's ``friction`` on the frictional
    loading path (``engine.friction_settings``); ``settings`` themselves when it is 0 (the
    frictionless readings, their cache keys included, unchanged)."""
    mu = float(data.get("friction", 0.0))
    if mu == 0:
        return settings
    from tissuebench.studies.engine.groups import friction_settings

    return friction_settings(settings, mu)


def reference_design(data: dict[str, Any], device: DeviceAdapter | None = None
                     ) -> IndenterDesign | SuctionHeadDesign | None:
    """The design the dashboard compares the Pareto designs with (``reference``): the
    study's base design as built (``"as-built"``, :meth:`StudySpec.base`), none
    (``"none"``), or the design in a JSON file as ``export`` writes it (``design.json``)
    of the study's device. Not a question key: it changes no trial."""
    from tissuebench.designspace.serial import load

    ref = data["reference"]
    if ref == "none":
        return None
    if ref == "as-built":
        return StudySpec(data).base()
    if not isinstance(ref, str) or not ref:
        raise _fail("reference", ref, "'as-built', 'none' or the path of a design JSON file")
    device = device or device_adapter(data["device"])
    try:
        design = load(ref)
    except (DesignError, OSError, ValueError) as exc:
        raise _fail("reference", ref, f"'as-built', 'none' or a readable design JSON file "
                    f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    if not isinstance(design, device.design_class):
        raise _fail("reference", ref, f"a design JSON file of {device.design_words}")
    return design  # type: ignore[return-value]


def confirm_forearm(data: dict[str, Any]) -> ForearmGeometry:
    """The forearm of the confirming model (``confirm.forearm``, with
    ``confirm.forearm_length_mm`` if not 0), before the scenarios scale its layers."""
    c = data["confirm"]
    try:
        forearm = presets.forearm(c["forearm"])
    except DesignError:
        raise _fail("confirm.forearm", c["forearm"],
                    "a forearm preset: " + ", ".join(presets.FOREARMS)) from None
    length = c["forearm_length_mm"]
    return dataclasses.replace(forearm, length_mm=float(length)) if length else forearm


def _check_fidelity(data: dict[str, Any], device: DeviceAdapter) -> None:
    """``fidelity`` and the ``confirm`` table; ``confirm.model`` stored resolved."""
    c = data["confirm"]
    if data["fidelity"] == "single":
        for k, v in c.items():
            if v != DEFAULT_SPEC["confirm"][k]:
                raise _fail(f"confirm.{k}", v, f"{DEFAULT_SPEC['confirm'][k]!r} (the default) "
                            f"unless fidelity = 'multi': the confirming model is a "
                            f"multi-fidelity study's")
        return
    if c["model"] == "":
        c["model"] = device.confirm_models[0]  # stored resolved: a resume keeps it
    if c["model"] not in device.confirm_models:
        raise _fail("confirm.model", c["model"], f"for the {data['device']}: "
                    + ", ".join(device.confirm_models))
    length = c["forearm_length_mm"]
    if isinstance(length, bool) or length != 0:
        _check_number("confirm.forearm_length_mm", length, 10.0, 2000.0)
    forearm = confirm_forearm(data)
    study = StudySpec(data)
    screen = device.study_group(presets.tissue(data["tissue"]), study.base(), NOMINAL,
                                study.parameters, False, True, {})
    confirm = device.confirm_group(screen, NOMINAL, c["model"], forearm)
    if confirm.forearm is not None and screen.forearm is None:
        for sc in thickness_scenarios(data):
            if sc.muscle_scale != 1.0:
                raise _fail("scenarios", data["scenarios"], f"muscle scale 1 in every scenario "
                            f"with confirm.model = {c['model']!r} (the bones fix the muscle "
                            f"radius in 3D; scenario {sc.name} scales it by "
                            f"{sc.muscle_scale:g})")
    if confirm == screen and (device.confirm_settings(c["model"], c["mesh"])
                              == device.solver_settings(data["mesh"])):
        raise _fail("confirm", c, "a confirming model other than the screening model itself "
                    f"(mesh = {data['mesh']!r})")


QUESTION_KEYS = ("device", "target", "objectives", "robust", "quantile", "sensitivity",
                 "tissue", "state", "base_design", "search", "tip_families", "bounds",
                 "scenarios", "population", "mesh", "friction", "warm_start", "forearm", "constraints",
                 "sampler", "fidelity", "confirm")
"""The keys that define the question a study answers: a study resumed with different
values of these would mix answers to different questions, and is refused."""
