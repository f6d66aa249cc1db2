"""The study file's ``friction`` key: validated, refused with local sensitivities, applied
to the indenter's (both models') and the suction head's solver settings, in the cache keys
and on the dashboard's context line."""

from __future__ import annotations

import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError
from tissuebench.dashboards.report import context_text
from tissuebench.studies.engine.cache import reading_key
from tissuebench.studies.engine.groups import INDENTATION, SUCTION
from tissuebench.studies.optimisation.evaluation import solver_settings
from tissuebench.studies.optimisation.spec import DEFAULT_SPEC, QUESTION_KEYS, spec
from tissuebench.studies.optimisation.specmodel import StudyModel, commented_toml


def test_friction_is_a_question_key_with_its_unit_and_bounds() -> None:
    assert DEFAULT_SPEC["friction"] == 0.0 and "friction" in QUESTION_KEYS
    field = StudyModel.model_fields["friction"]
    assert field.json_schema_extra["unit"] == "-"  # type: ignore[index]
    assert "[0, 1000]" in str(field.description)
    assert "\nfriction = 0.0\n" in commented_toml()


@pytest.mark.parametrize("value", [-0.1, 1000.5, True, "0.5", float("nan")])
def test_bad_friction_names_the_key(value: object) -> None:
    with pytest.raises(DesignError) as exc:
        spec({"friction": value})
    assert exc.value.field == "friction"
    assert "\n" not in str(exc.value)


def test_friction_is_refused_only_with_local_sensitivities() -> None:
    """Friction runs on the indenter's pin and plate (either model) and on the suction
    rim; the local derivative holds the stick history fixed, so it is refused there, for
    either device."""
    for device in ("indenter", "suction"):
        with pytest.raises(DesignError, match="sensitivity = 'local'") as exc:
            spec({"device": device, "friction": 0.5})
        assert exc.value.field == "friction" and "\n" not in str(exc.value)
        assert spec({"device": device, "friction": 0.5, "sensitivity": "finite"})[
            "friction"] == 0.5
    multi = spec({"fidelity": "multi", "friction": 0.5, "sensitivity": "finite"})
    assert multi["confirm"]["model"] == "forearm3d"
    assert spec({"device": "suction", "friction": 0})["friction"] == 0


def test_friction_reaches_the_suction_rim_and_the_3d_confirmation() -> None:
    """The suction study's direct stepping becomes adaptive with friction (the reading
    follows its loading path), its contact rim takes mu, and the reading's cache key
    changes; the 3D confirming meter's solver settings take it too."""
    plain = spec({"device": "suction"})
    rough = spec({"device": "suction", "friction": 0.5, "sensitivity": "finite"})
    assert solver_settings(plain).stepping == "direct"
    assert solver_settings(plain).contact.friction == 0.0
    settings = solver_settings(rough)
    assert settings.stepping == "adaptive" and settings.contact.friction == 0.5
    design, tissue = presets.device("lymphatouch-head"), presets.tissue("suction-3d")
    keys = {reading_key(SUCTION, design, tissue, solver_settings(s)) for s in (plain, rough)}
    assert len(keys) == 2
    multi = spec({"fidelity": "multi", "friction": 0.5, "sensitivity": "finite"})
    confirm = solver_settings(multi, confirm=True)
    assert confirm.solver.contact.friction == 0.5 and confirm.solver.newton.unsymmetric_merit \
        == "natural"
    assert solver_settings(spec({"fidelity": "multi"}), confirm=True).solver.contact.friction \
        == 0.0


def test_friction_reaches_the_solver_settings_and_the_cache_key() -> None:
    plain, rough = spec(), spec({"friction": 0.5, "sensitivity": "finite"})
    assert solver_settings(plain) == solver_settings(spec({"friction": 0.0}))
    assert solver_settings(plain).contact.friction == 0.0
    assert solver_settings(rough).contact.friction == 0.5
    confirm = spec({"friction": 0.5, "sensitivity": "finite", "fidelity": "multi",
                    "confirm": {"model": "axisym", "mesh": "default"}})
    assert solver_settings(confirm, confirm=True).contact.friction == 0.5
    design, tissue = presets.device("stiffness-meter"), presets.tissue("indent-axisym")
    keys = {reading_key(INDENTATION, design, tissue, solver_settings(s)) for s in (plain, rough)}
    assert len(keys) == 2


def test_context_line_carries_the_friction_only_where_there_is_some() -> None:
    meta = {"tissue": "indent-axisym", "state": "rest", "mesh": "coarse", "sampler": "tpe"}
    assert "friction" not in context_text({**meta, "friction": 0.0})
    assert context_text({**meta, "friction": 0.5}) == ("tissue indent-axisym (rest) \u00b7 "
                                                        "coarse mesh \u00b7 friction \u03bc = 0.5"
                                                        " \u00b7 sampler tpe")
