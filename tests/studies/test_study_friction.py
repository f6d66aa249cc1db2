"""The study file's ``friction`` key: validated, refused where the contact has no friction
yet, applied to the indenter's solver settings, in the cache keys and on the dashboard's
context line."""

from __future__ import annotations

import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError
from tissuebench.dashboards.report import context_text
from tissuebench.studies.engine.cache import reading_key
from tissuebench.studies.engine.groups import INDENTATION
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


def test_friction_is_refused_where_the_contact_has_none_yet() -> None:
    with pytest.raises(DesignError, match="suction head") as exc:
        spec({"device": "suction", "friction": 0.5})
    assert exc.value.field == "friction"
    with pytest.raises(DesignError, match="3D meter") as exc:
        spec({"fidelity": "multi", "friction": 0.5, "sensitivity": "finite"})
    assert exc.value.field == "friction"
    # the local derivative holds the stick history fixed: not a frictional reading's
    with pytest.raises(DesignError, match="sensitivity = 'local'") as exc:
        spec({"friction": 0.5})
    assert exc.value.field == "friction"
    assert spec({"device": "suction", "friction": 0})["friction"] == 0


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
