"""``tissuebench indent`` and ``calibrate``: input validation, exit codes, outputs.

Bad input must exit 2 with one line naming the field and the allowed range, before
anything is meshed, solved or written: the model class is replaced by one that fails on
construction, so a test passes only if validation happened first.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import pandas as pd
import pytest

from tissuebench.studies import cli
from tissuebench.studies.outputs import write_files


@pytest.fixture
def no_model(monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.support.models import refuse_models

    refuse_models(monkeypatch, "AxisymIndentationModel")


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


BAD_INDENT = [
    (["--preset", "no-such-device"], ["preset", "'no-such-device'", "allowed"]),
    (["--preset", "stiffness-meter", "--set", "skin.nu=0.7"], ["skin.nu", "(0, 0.5)"]),
    (["--preset", "stiffness-meter", "--set", "bad.param=1"],
     ["bad.param=1", "skin, adipose, muscle", "E_kPa", "eps0_percent", "thickness_mm"]),
    (["--preset", "stiffness-meter", "--set", "skin.E_Pa=1"], ["skin.E_Pa=1", "E_kPa"]),
    (["--preset", "stiffness-meter", "--set", "skin.E_kPa=soft"], ["skin.E_kPa", "a number"]),
    (["--preset", "stiffness-meter", "--set", "skin.E_kPa=-5"], ["skin.E_MPa", "(0, 1000] MPa"]),
    (["--preset", "lymphatouch-head"], ["suction heads are solved by `tissuebench suction`"]),
    (["--preset", "stiffness-meter", "--total-force-N", "0"], ["total_force_N", "(0, 100] N"]),
    (["--preset", "stiffness-meter", "--total-force-N", "250"], ["total_force_N", "(0, 100] N"]),
    (["--preset", "stiffness-meter", "--tissue", "no-such-tissue"], ["tissue", "allowed"]),
    ([], ["exactly one of --preset"]),
    (["--design", "missing.json"], ["design file", "existing JSON file"]),
    (["--preset", "stiffness-meter", "--friction", "-0.1"], ["friction", "-0.1", "[0, 1000]"]),
    (["--preset", "stiffness-meter", "--friction", "nan"], ["friction", "nan", "finite"]),
    (["--preset", "stiffness-meter", "--friction", "-1", "--model", "forearm3d"],
     ["friction", "-1.0", "[0, 1000]"]),
    (["--preset", "stiffness-meter", "--friction", "inf", "--model", "forearm3d"],
     ["friction", "inf"]),
    (["--preset", "stiffness-meter", "--friction", "0.3", "--deck", "x.inp"],
     ["--deck", "frictionless"]),
]


@pytest.mark.parametrize("args,words", BAD_INDENT, ids=[" ".join(a) for a, _ in BAD_INDENT])
def test_indent_bad_input_exits_2_and_writes_nothing(
        args: list[str], words: list[str], tmp_path: Path, no_model: None,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    code, stdout, err = run(["indent", *args, "--out", str(out)], capsys)
    assert code == 2
    assert stdout == ""
    assert err.count("\n") == 1 and err.startswith("tissuebench indent: error: ")
    for w in words:
        assert w in err
    assert list(tmp_path.iterdir()) == []


def test_out_must_be_a_writable_directory(tmp_path: Path, no_model: None,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(["indent", "--preset", "stiffness-meter", "--out", str(f)], capsys)
    assert code == 2 and "not a directory" in err


BAD_CALIBRATE = [
    (["--endpoint", "0.33", "--fit", "skin.E_MPa,adipose.E_MPa"],
     ["not identifiable", "1 independent data point", "2 parameters"]),
    (["--endpoint", "0.33", "--fit", "skin.nu"], ["fit", "skin.E_MPa, adipose.E_MPa, skin.eps0"]),
    (["--endpoint", "5", "--fit", "skin.E_MPa"], ["data.indenter_force_N[0]", "[0, 3.93] N"]),
    (["--endpoint", "0.33", "--fit", "skin.E_MPa", "--set", "skin.E_kPa=9000"],
     ["start[skin.E_MPa]", "[0.01, 5]"]),
    (["--fit", "skin.E_MPa"], ["exactly one of --data"]),
    (["--data", "nope.csv", "--fit", "skin.E_MPa"], ["data file", "existing CSV"]),
    (["--preset", "lymphatouch-head", "--endpoint", "0.33", "--fit", "skin.E_MPa"],
     ["--endpoint does not apply to a suction head", "--rise-mm"]),
]


@pytest.mark.parametrize("args,words", BAD_CALIBRATE,
                         ids=[" ".join(a) for a, _ in BAD_CALIBRATE])
def test_calibrate_bad_input_exits_2(args: list[str], words: list[str], tmp_path: Path,
                                     no_model: None, capsys: pytest.CaptureFixture[str]) -> None:
    code, stdout, err = run(["calibrate", *args, "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and stdout == ""
    assert err.count("\n") == 1
    for w in words:
        assert w in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("item,path,value", [
    ("skin.E_kPa=130", "skin.E_MPa", 0.13),
    ("adipose.E_MPa=0.002", "adipose.E_MPa", 0.002),
    ("skin.eps0_percent=7.19", "skin.eps0", 0.0719),
    ("skin.eps0=0.05", "skin.eps0", 0.05),
    ("skin.eps0=none", "skin.eps0", None),
    ("skin.E_f_GPa=4.4", "skin.E_f_MPa", 4400.0),
    ("muscle.thickness_mm=6.4", "muscle.thickness_mm", 6.4),
    ("muscle.nu=0.45", "muscle.nu", 0.45),
])
def test_set_converts_units(item: str, path: str, value: float | None) -> None:
    got_path, got = cli.parse_set(item)
    assert got_path == path
    assert got == (None if value is None else pytest.approx(value, rel=1e-12))


class FakeResult:
    indenter_force_N, total_force_N, plate_force_N, descent_mm = 0.3, 3.93, 3.63, 2.5
    stats = {"dofs": 10.0, "steps": 2.0, "newton_iterations": 9.0, "factorisations": 9.0,
             "wall_s": 1.0}
    curve = pd.DataFrame({"total_force_N": [0.0, 3.93], "indenter_force_N": [0.0, 0.3]})

    def summary(self) -> dict[str, Any]:
        return {"indenter_force_N": 0.3, "total_force_N": 3.93, **self.stats, "layers": []}


def fake_model(solve: Any) -> type:
    class Fake:
        ndofs = 10

        def __init__(self, *a: Any, **k: Any) -> None:
            pass

        def solve(self, progress: Any = None) -> Any:
            return solve(progress)
    return Fake


def test_divergence_exits_3_and_writes_nothing(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from tests.support.models import patch_model
    from tissuebench.physics.solver.errors import SolverDivergence

    def diverge(progress: Any) -> Any:
        raise SolverDivergence("load step below 0.0001 mm (Newton stalled)", 1.234, 0.9)

    patch_model(monkeypatch, "AxisymIndentationModel", fake_model(diverge))
    out = tmp_path / "out"
    code, stdout, err = run(["indent", "--preset", "stiffness-meter", "--out", str(out),
                             "--quiet"], capsys)
    assert code == 3 and stdout == ""
    assert "solver diverged: load step below" in err
    assert "last converged load 1.234 N at 0.9 mm" in err
    assert list(tmp_path.iterdir()) == []


def test_progress_one_line_per_step_when_not_a_terminal(
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    from tests.support.models import patch_model

    def solve(progress: Any) -> Any:
        for d in (0.1, 0.2, 0.3):
            progress({"descent_mm": d, "total_force_N": 10 * d, "indenter_force_N": d,
                      "newton_iterations": 4})
        return FakeResult()

    patch_model(monkeypatch, "AxisymIndentationModel", fake_model(solve))
    code, stdout, err = run(["indent", "--preset", "stiffness-meter"], capsys)
    assert code == 0
    steps = [ln for ln in err.splitlines() if ln.startswith("step ")]
    assert len(steps) == 3 and "total 3.0000 N" in steps[-1]
    assert stdout.startswith("indenter force 0.300 N at total 3.930 N (plate 3.630 N)")


def test_progress_on_a_terminal_overwrites_one_line() -> None:
    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    s = Tty()
    p = cli.Progress(s)
    p("a")
    p("b")
    p.close()
    assert s.getvalue() == "\r\033[Ka\r\033[Kb\n"


def test_solver_without_progress_keyword_still_solves() -> None:
    class Old:
        def solve(self) -> str:
            return "done"

    assert cli.solve_with_progress(Old(), lambda row: None) == "done"


def test_write_files_is_all_or_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out"
    write_files(out, {"a.txt": "1", "b.txt": "2"})
    assert (out / "a.txt").read_text() == "1"
    (out / "keep.txt").write_text("k")
    with pytest.raises(TypeError):
        write_files(out, {"a.txt": "new", "b.txt": 3})  # type: ignore[dict-item]
    assert (out / "a.txt").read_text() == "1"  # untouched by the failed write
    write_files(out, {"a.txt": "new"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]  # no temp dirs left
    assert (out / "a.txt").read_text() == "new" and (out / "keep.txt").read_text() == "k"


@pytest.mark.fe
def test_indent_coarse_run_writes_result_and_curve(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    """Coarse mesh (pin zone 0.2 mm, ~6.8k DOFs): ~20 s."""
    out = tmp_path / "run"
    code, stdout, err = run(["indent", "--preset", "stiffness-meter", "--mesh", "coarse",
                             "--set", "skin.E_kPa=250", "--out", str(out)], capsys)
    assert code == 0, err
    assert stdout.startswith("indenter force ") and "DOFs" in stdout
    steps = [ln for ln in err.splitlines() if ln.startswith("step ")]
    assert steps, err  # one progress line per converged load step (stderr is not a tty)
    result = json.loads((out / "result.json").read_text())
    for key in ("indenter_force_N", "total_force_N", "plate_force_N", "dofs",
                "newton_iterations", "wall_s", "design", "tissue", "layers", "settings"):
        assert key in result, key
    assert result["tissue"]["skin"]["E_MPa"] == pytest.approx(0.25)
    assert result["design"]["kind"] == "indenter"
    assert result["settings"]["mesh"]["h_fine_mm"] == 0.4
    prov = result["provenance"]  # what produced it: version, code, mesh, solver settings
    assert prov["models"] == ["indentation-axisym"] and prov["mesh_level"] == "coarse"
    from tissuebench.studies.engine.cache import code_fingerprint

    assert prov["code_fingerprint"] == code_fingerprint("indentation-axisym")
    assert prov["solver"]["total_force_N"] == pytest.approx(3.93)
    assert [row["layer"] for row in result["layers"]] == ["skin", "adipose", "muscle"]
    assert result["total_force_N"] == pytest.approx(
        result["plate_force_N"] + result["indenter_force_N"], rel=1e-9)
    with open(out / "curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert float(rows[-1]["total_force_N"]) == pytest.approx(3.93, rel=1e-4)
    assert float(rows[-1]["indenter_force_N"]) == pytest.approx(result["indenter_force_N"])
    # Written from the result's rows without pandas, as pandas writes the same table.
    import pandas as pd

    text = (out / "curve.csv").read_text()
    assert pd.read_csv(out / "curve.csv").to_csv(index=False, lineterminator="\n") == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


@pytest.mark.fe
def test_indent_friction_is_recorded_in_result_and_curve(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    """Coarse mesh, mu = 0.5: a few seconds. The skin's peaks and the contact surface's
    fields carry the tangential traction, inside the Coulomb cone."""
    import meshio
    import numpy as np

    out, fields = tmp_path / "run", tmp_path / "fields"
    code, stdout, err = run(["indent", "--preset", "stiffness-meter", "--mesh", "coarse",
                             "--friction", "0.5", "--out", str(out), "--fields", str(fields),
                             "-q"], capsys)
    assert code == 0, err
    result = json.loads((out / "result.json").read_text())
    assert result["friction"] == 0.5 and result["settings"]["friction"] == 0.5
    with open(out / "curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert all(float(row["friction"]) == 0.5 for row in rows)
    assert float(rows[-1]["indenter_force_N"]) == pytest.approx(result["indenter_force_N"])
    skin = next(r for r in result["layers"] if r["layer"] == "skin")
    assert 0 < skin["max_tangential_traction_kPa"] <= 0.5 * skin["max_contact_pressure_kPa"]
    assert 0 <= skin["tangential_traction_r_mm"] < 20
    assert all("max_tangential_traction_kPa" not in r for r in result["layers"]
               if r["layer"] != "skin")
    first, last = sorted(fields.glob("contact_*.vtu"))[::len(rows) - 1]
    assert np.all(meshio.read(first).cell_data["tangential_traction_kPa_max"][0] == 0)
    cells = meshio.read(last).cell_data
    t, p = cells["tangential_traction_kPa_max"][0], cells["contact_pressure_kPa_max"][0]
    assert t.max() == pytest.approx(skin["max_tangential_traction_kPa"])
    assert np.all(t <= 0.5 * p * (1 + 1e-9) + 1e-12)


def test_indent_forearm3d_friction_reaches_the_model_and_the_record(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """``--model forearm3d --friction MU``: the 3D meter's contact takes mu (the model's
    own settings otherwise), and result.json records it; frictionless, the record is as
    before (no ``settings.friction``, so its content hash is unchanged)."""
    from tests.support.models import patch_model

    seen: list[Any] = []

    class Fake:
        ndofs = 10

        def __init__(self, design: Any, tissue: Any, forearm: Any, settings: Any,
                     mesh_sizes: Any) -> None:
            seen.append(settings)

        def solve(self, progress: Any = None) -> Any:
            result = FakeResult()
            result.curve_csv = lambda: "descent_mm\n0.0\n"  # type: ignore[attr-defined]
            return result

    patch_model(monkeypatch, "ForearmIndentationModel", Fake)
    records = {}
    for mu in ("0.5", "0"):
        out = tmp_path / mu
        code, _, err = run(["indent", "--preset", "stiffness-meter", "--model", "forearm3d",
                            "--mesh", "coarse", "--friction", mu, "--out", str(out), "-q"],
                           capsys)
        assert code == 0, err
        records[mu] = json.loads((out / "result.json").read_text())
    from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_SETTINGS

    assert seen[0].contact.friction == 0.5 and seen[1] == FOREARM_INDENT_SETTINGS
    assert seen[0].contact.penalty_factor == FOREARM_INDENT_SETTINGS.contact.penalty_factor
    assert records["0.5"]["friction"] == 0.5 and records["0.5"]["settings"]["friction"] == 0.5
    assert records["0"]["friction"] == 0.0 and "friction" not in records["0"]["settings"]
