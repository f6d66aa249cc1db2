"""Every example study file loads through the spec validator as it is."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from tissuebench.studies.optimisation.spec import spec

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))


def test_there_are_examples_of_both_devices() -> None:
    devices = {tomllib.loads(p.read_text(encoding="utf-8")).get("device") for p in EXAMPLES}
    assert {"indenter", "suction"} <= devices


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_example_is_a_valid_study(path: Path) -> None:
    config = tomllib.loads(path.read_text(encoding="utf-8"))
    s = spec(config)  # raises, naming the key, on anything the validator refuses
    assert s["name"] == path.stem
    assert s.scenarios()[0].name == "nominal"
