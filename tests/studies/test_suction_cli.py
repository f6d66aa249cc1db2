"""``tissuebench suction``: input validation before meshing, exit codes, outputs.

The model factory is replaced by one that fails, so a bad-input test passes only if the
input was rejected before anything was meshed, solved or written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from tissuebench.physics.suction import SUCTION_KRYLOV_ITERATIONS
from tissuebench.studies import cli


@pytest.fixture
def no_model(monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.support.models import refuse_models

    refuse_models(monkeypatch, "suction_model")


BAD_SUCTION = [
    (["--preset", "stiffness-meter"], ["is an indenter", "`tissuebench indent`"]),
    (["--pressure-kPa", "0"], ["pressure_MPa", "(0, 0.101325] MPa"]),
    (["--pressure-kPa", "500"], ["pressure_MPa", "(0, 0.101325] MPa"]),
    (["--forearm", "forearm-huge"], ["forearm", "'forearm-huge'", "allowed"]),
    (["--forearm-length-mm", "5"], ["length_mm = 5.0", "[10, 2000] mm"]),
    (["--tissue", "no-such-tissue"], ["tissue", "allowed"]),
    (["--set", "adipose.E_kPa=-1"], ["adipose.E_MPa", "(0, 1000] MPa"]),
    (["--preset", "lymphatouch-head", "--design", "x.json"], ["exactly one of --preset"]),
    (["--friction", "-0.1"], ["friction", "-0.1", "[0, 1000]"]),
    (["--friction", "nan"], ["friction", "nan", "finite"]),
    (["--friction", "0.3", "--rim", "slide"], ["friction = 0.3", "rim = 'slide'"]),
    (["--friction", "0.3", "--rim", "bonded"], ["friction = 0.3", "rim = 'bonded'"]),
    (["--friction", "0.3", "--stepping", "direct"], ["friction = 0.3", "stepping = 'direct'",
                                                      "loading path"]),
    (["--friction", "0.3", "--set", "skin.eps0=none", "--deck", "x.inp"],
     ["--deck", "frictionless"]),
]


@pytest.mark.parametrize("args,words", BAD_SUCTION, ids=[" ".join(a) for a, _ in BAD_SUCTION])
def test_suction_bad_input_exits_2_and_writes_nothing(
        args: list[str], words: list[str], tmp_path: Path, no_model: None,
        capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["suction", *args, "--out", str(tmp_path / "out")])
    stdout, err = capsys.readouterr()
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1 and err.startswith("tissuebench suction: error: ")
    for w in words:
        assert w in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.fe
def test_suction_cli_writes_the_reading_curve_and_profiles(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Coarse mesh, 2 kPa, bonded rim, a 120 mm segment of the nominal forearm (half model,
    29,853 DOFs, 36 s; 74 s on the whole 300 mm): a cheap solve through the whole
    command."""
    out = tmp_path / "run"
    code = cli.main(["suction", "--mesh", "coarse", "--pressure-kPa", "2", "--rim", "bonded",
                     "--forearm-length-mm", "120", "--out", str(out), "-q"])
    stdout, _ = capsys.readouterr()
    assert code == 0
    assert stdout.startswith("rise ") and "at 2 kPa" in stdout
    result = json.loads((out / "result.json").read_text())
    curve = pd.read_csv(out / "curve.csv")
    profiles = pd.read_csv(out / "profiles.csv")
    assert result["command"] == "suction" and result["pressure_kPa"] == pytest.approx(2.0)
    assert result["forearm"]["length_mm"] == 120.0
    assert not (out / "checkpoint.npz").exists()  # kept only while the solve runs
    assert result["rise_mm"] == pytest.approx(curve.rise_mm.iloc[-1])
    assert result["sealed_rise_mm"] == 0.0  # the bonded rim: no pre-compression
    assert result["suction_rise_mm"] == pytest.approx(result["rise_mm"])
    assert result["settings"]["mesh"]["h_fine_mm"] == 4.0  # as built: not scaled
    # The linear algebra of the solve is recorded with it (SuctionSettings.precision).
    assert result["settings"]["precision"] == "mixed"
    prov = result["provenance"]
    assert prov["models"] == ["suction-3d"] and prov["mesh_level"] == "coarse"
    assert prov["solver"]["precision"] == "mixed" and len(prov["code_fingerprint"]) == 12
    assert result["settings"]["krylov_iterations"] == SUCTION_KRYLOV_ITERATIONS
    assert result["krylov_steps"] + result["factorisations"] >= result["newton_iterations"]
    assert result["rise_mm"] > 0 and curve.rise_mm.is_monotonic_increasing
    assert {"pressure_kPa", "rise_mm", "newton_iterations"} <= set(curve.columns)
    last = profiles[profiles.pressure_kPa == profiles.pressure_kPa.max()]
    for axis in ("major", "minor"):
        dome = last[last.axis == axis].sort_values("s_mm")
        # The dome is highest at the centre and falls to about zero under the rim.
        assert dome.rise_mm.iloc[0] == pytest.approx(result["rise_mm"], rel=1e-9)
        assert dome.rise_mm.iloc[-1] < 0.2 * dome.rise_mm.iloc[0]
    assert [row["layer"] for row in result["layers"]] == ["skin", "adipose", "muscle"]


def test_suction_stepping_reaches_the_settings_and_defaults_to_the_curve() -> None:
    """Every stepping of the model is a choice of the command (whose parser lists them
    without importing the physics)."""
    from tissuebench.physics.suction import STEPPINGS

    assert cli.SUCTION_STEPPINGS == STEPPINGS
    parser = cli.build_parser()
    for stepping in STEPPINGS:
        chosen = cli.suction_settings_from_args(parser.parse_args(["suction", "--stepping",
                                                                    stepping]))
        assert chosen.stepping == stepping
    default = cli.suction_settings_from_args(parser.parse_args(["suction"]))
    assert default.stepping == "adaptive"


def test_suction_unknown_stepping_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        cli.main(["suction", "--stepping", "arc-length"])
    assert exc.value.code == 2
    assert "--stepping" in capsys.readouterr().err


def test_suction_friction_reaches_the_rim_and_the_record(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``suction --friction MU``: the contact rim takes mu, result.json records it (and
    ``settings.friction``), the curve its rows' ``friction``; frictionless, the record is
    as before. The model is a stand-in returning a frictional solve's curve (the physics:
    ``tests/physics/test_friction_rim.py``)."""
    from tests.support.models import patch_model
    from tissuebench.physics.suction import SuctionResult

    seen: list[Any] = []

    class Fake:
        ndofs = 10
        pressure_MPa = 1e-3
        body = type("Body", (), {"mesh": type("M", (), {"info": {"sizes": {"h_fine_mm": 4.0}}})})

        def __init__(self, settings: Any) -> None:
            self.settings = settings

        def checkpoint_key(self) -> str:
            return "fake"

        def solve(self, **kwargs: Any) -> Any:
            mu = self.settings.contact.friction
            curve = pd.DataFrame({"phase": ["start", "pressure"], "pressure_kPa": [0.0, 1.0],
                                  "rise_mm": [0.0, 0.2], "rim_force_N": [0.0, 0.1],
                                  "newton_iterations": [0, 5],
                                  "negative_eigenvalues": [float("nan"), 0.0],
                                  **({"friction": [mu, mu]} if mu else {})})
            layers = pd.DataFrame({"layer": ["skin"], "max_von_mises_kPa": [1.0]})
            return SuctionResult(0.2, 1e-3, curve, pd.DataFrame(), layers,
                                 {"dofs": 10.0, "increments": 1.0, "newton_iterations": 5.0,
                                  "factorisations": 5.0, "wall_s": 0.1, "krylov_steps": 0.0,
                                  "krylov_failures": 0.0, "krylov_iterations": 0.0})

    def factory(design: Any, tissue: Any, forearm: Any, settings: Any) -> Fake:
        seen.append(settings)
        return Fake(settings)

    patch_model(monkeypatch, "suction_model", factory)
    records = {}
    for mu in ("0.5", "0"):
        out = tmp_path / mu
        code = cli.main(["suction", "--friction", mu, "--out", str(out), "-q"])
        _, err = capsys.readouterr()
        assert code == 0, err
        records[mu] = json.loads((out / "result.json").read_text())
        curve = pd.read_csv(out / "curve.csv")
        assert ("friction" in curve.columns) == (mu == "0.5")
    assert seen[0].contact.friction == 0.5 and seen[0].rim == "contact"
    assert seen[0].stepping == "adaptive" and seen[1].contact.friction == 0.0
    assert records["0.5"]["friction"] == 0.5 and records["0.5"]["settings"]["friction"] == 0.5
    assert records["0"]["friction"] == 0.0 and "friction" not in records["0"]["settings"]
