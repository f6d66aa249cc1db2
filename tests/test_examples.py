"""Every example study file loads through the spec validator as it is; the commented
default file and the JSON Schema of ``tissuebench optimise`` agree with the spec."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import pytest

from tissuebench.studies.optimisation import specmodel
from tissuebench.studies.optimisation.spec import DEFAULT_SPEC, spec
from tests.support.cli import run

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))


def _config(path: Path) -> dict:
    return tomllib.loads(path.read_text(encoding="utf-8"))


def test_there_are_examples_of_each_kind_of_study() -> None:
    kinds = set()
    for p in EXAMPLES:
        c = _config(p)
        kinds.add((c.get("device", "indenter"), c.get("target", "skin")))
        if c.get("scenarios") == "population":
            kinds.add("population")
        if c.get("fidelity") == "multi":
            kinds.add("multi-fidelity")
    assert {("indenter", "skin"), ("indenter", "adipose"), ("suction", "skin"),
            ("suction", "adipose"), "population", "multi-fidelity"} <= kinds, kinds


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_is_a_valid_study(path: Path) -> None:
    config = _config(path)
    s = spec(config)  # raises, naming the key, on anything the validator refuses
    assert s["name"] == path.stem
    assert s.scenarios()[0].name == "nominal"
    for k in config:  # every key it gives is a key of the schema
        assert k in specmodel.json_schema()["properties"], k


def test_print_config_is_the_default_spec_with_a_comment_on_every_key(capsys) -> None:
    code, out, err = run(["optimise", "--print-config"], capsys)
    assert code == 0 and err == ""
    assert tomllib.loads(out) == DEFAULT_SPEC
    assert spec(tomllib.loads(out)).data == spec().data
    lines = out.splitlines()
    for i, line in enumerate(lines):  # every key line follows its comment
        if " = " in line and not line.startswith("#"):
            assert lines[i - 1].startswith("# ") and "allowed: " in lines[i - 1], line
    assert "# full scale of the load cell" in out and "[N]" in out


def test_schema_describes_every_key_with_its_default(capsys) -> None:
    code, out, err = run(["optimise", "--schema"], capsys)
    assert code == 0 and err == ""
    schema = json.loads(out)
    props = schema["properties"]
    assert list(props) == list(DEFAULT_SPEC)
    assert schema["additionalProperties"] is False
    assert props["device"]["enum"] == ["indenter", "suction"]
    assert props["workers"]["minimum"] == 1 and props["workers"]["maximum"] == 256
    for name, p in props.items():
        if name not in specmodel.TABLES:
            assert "allowed: " in p["description"], name
            assert p["default"] == DEFAULT_SPEC[name], name
    limits = schema["$defs"]["ConstraintsTable"]["properties"]["load_cell_N"]
    assert limits["unit"] == "N" and limits["default"] == DEFAULT_SPEC["constraints"]["load_cell_N"]


@pytest.mark.parametrize("config, field, words", [
    ({"workers": True}, "workers", "an integer in [1, 256]"),
    ({"workers": "2"}, "workers", "an integer in [1, 256]"),
    ({"quantile": float("nan")}, "quantile", "a number in [0, 0.5]"),
    ({"population": {"n": 0}}, "population.n", "an integer in [1, 1000]"),
    ({"population": 3}, "population", "a table with keys n, seed"),
    ({"confirm": {"mesh": "ultra"}}, "confirm.mesh", "coarse, default, fine"),
    ({"mesh": 3}, "mesh", "coarse, default, fine"),
    ({"tip_families": []}, "tip_families", "a non-empty list"),
    ({"report": "yes"}, "report", "true or false"),
])
def test_the_model_s_refusals_are_one_line_naming_field_and_allowed(config, field, words):
    with pytest.raises(ValueError) as info:
        spec(config)
    msg = str(info.value)
    assert msg.startswith(f"{field} = ") and "\n" not in msg, msg
    assert f"allowed: {words}" in msg, msg


def test_the_quick_example_is_the_embedded_quick_study() -> None:
    from tissuebench.studies.cli.optimise import QUICK_STUDY

    example = _config(Path(__file__).resolve().parents[1] / "examples" / "quick-skin-indenter.toml")
    assert spec(example).data == spec(dict(QUICK_STUDY)).data
