"""Input decks (``physics.deck``): what they hold, their bytes, the reader, and CalculiX.

The unmarked tests need no CalculiX: among them the rigid layers of the suction rim and
of the revolved indenter lie on tissuebench's own rigid bodies and face the skin. The
``calculix`` ones run decks in Debian's ``ccx`` (``bash .ci/setup --test`` installs it)
and compare with tissuebench on the same mesh: the Hertz sphere in the default suite;
the stiffness meter, the suction head (bonded and contact rim) and the meter on the 3D
forearm ``slow`` (minutes each). Tolerances: the reading within 1 % (the issue's bar;
measured differences in docs/validation.md, Input decks: Hertz -0.14 %, stiffness meter
pin -0.35 %, bonded suction rise +0.02 % at 1 kPa and +0.22 % at 13.3 kPa, contact rim
at order 19 +0.34 % at 1 kPa and -0.31 % at 13.3 kPa, 3D meter pin +0.35 %).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from skfem import CellBasis, ElementTetP2, ElementTriP2, ElementVector, MeshTet, MeshTri

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.presets import device, tissue
from tissuebench.designspace.tissue import Layer, TissueStack
from tissuebench.meshing.axisym import AxisymMeshSizes, build_axisym_mesh
from tissuebench.meshing.profile import sphere_profile
from tissuebench.physics.deck.axisym import AXISYM_FORCE_FACTOR, axisym_deck
from tissuebench.physics.deck.calculix import (
    ccx_path, deck_result, meta_lines, read_dat, read_meta,
)
from tissuebench.physics.deck.inp import UNITS_HEADER, check_no_fibres, num, p2_nodes
from tissuebench.physics.deck.solid3d import suction_deck
from tissuebench.physics.indentation import (
    AxisymIndentationModel, IndentationSettings, replace_settings,
)
from tissuebench.studies import cli

needs_ccx = pytest.mark.skipif(ccx_path() is None, reason="CalculiX (ccx) not on PATH: "
                               "bash .ci/setup --test installs calculix-ccx")

E_MPA, NU = 1.0, 0.4
SPHERE_R_MM, SPHERE_D_MM = 1.0, 0.02


def hertz_model(h_mm: float = 0.02) -> AxisymIndentationModel:
    """A rigid 1 mm sphere on a homogeneous 6 mm block of radius 12 mm (E 1 MPa)."""
    a = math.sqrt(SPHERE_R_MM * SPHERE_D_MM)
    stack = TissueStack(Layer(2, E_MPA, NU), Layer(2, E_MPA, NU), Layer(2, E_MPA, NU), name="h")
    sizes = AxisymMeshSizes(h_fine_mm=h_mm, h_contact_mm=0.2, h_far_mm=2.0,
                            block_radius_mm=12.0, fine_radius_mm=0.65 * a)
    mesh = build_axisym_mesh(stack, sizes, 1.3 * a, 1.3 * a + 0.5)
    settings = replace_settings(
        IndentationSettings(mesh=sizes, first_step_mm=SPHERE_D_MM / 4,
                            max_step_mm=SPHERE_D_MM / 2, contact_margin_mm=0.5),
        contact__gap_tol_mm=1e-5)
    return AxisymIndentationModel(None, stack, settings, mesh, profile=sphere_profile(SPHERE_R_MM))


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ---------------------------------------------------------------------------------------
# What a deck holds (no CalculiX)
@pytest.mark.parametrize("dim", [2, 3])
def test_p2_nodes_put_each_midside_node_at_its_edge_midpoint(dim: int) -> None:
    # CAX6 / C3D10 order the midside nodes (1,2), (2,3), (3,1) [, (1,4), (2,4), (3,4)].
    mesh = MeshTri().refined(2) if dim == 2 else MeshTet().refined(1)
    element = ElementTriP2() if dim == 2 else ElementTetP2()
    nodes = p2_nodes(CellBasis(mesh, ElementVector(element)))
    pairs = [(0, 1), (1, 2), (2, 0)] + ([(0, 3), (1, 3), (2, 3)] if dim == 3 else [])
    x = nodes.x[nodes.cells - 1]  # (nel, nodes, dim)
    for k, (i, j) in enumerate(pairs):
        np.testing.assert_allclose(x[:, dim + 1 + k], 0.5 * (x[:, i] + x[:, j]), atol=1e-15)
    # Every DOF maps to a node and a component, each (node, component) once.
    keys = nodes.dof_node * 3 + nodes.dof_comp
    assert len(np.unique(keys)) == len(keys) == len(nodes.x) * dim


def test_numbers_fit_calculix_s_20_character_fields() -> None:
    # A 21-character field is cut by CalculiX without a word: 3.807693582869032e-05
    # became 3.8 (an inverted element).
    for v in (3.807693582869032e-05, -1.2345678901234567e-300, 0.1 + 0.2, -0.0, 1e22, 7.0):
        text = num(v)
        assert len(text) <= 20
        assert float(text) == pytest.approx(v, rel=1e-11, abs=0.0)
    assert num(-0.0) == "0.0"


def test_axisym_deck_is_deterministic_and_states_its_units() -> None:
    model = hertz_model(0.04)
    first = axisym_deck(model, SPHERE_D_MM)
    assert axisym_deck(hertz_model(0.04), SPHERE_D_MM) == first  # a new mesh, same bytes
    assert UNITS_HEADER in first.splitlines()[:4]
    assert "*HYPERELASTIC, NEO HOOKE" in first and "*FRICTION" not in first
    c10, d1 = E_MPA / (4 * (1 + NU)), 6 * (1 - 2 * NU) / E_MPA
    assert f"{num(c10)}, {num(d1)}" in first
    meta = read_meta(first)
    assert meta["force_factor"] == AXISYM_FORCE_FACTOR and meta["parts"] == ["PIN"]
    assert f"PIN, 2, 2, {num(-SPHERE_D_MM)}" in first
    elements = sum(1 for line in first.splitlines() if line[:1].isdigit() and line.count(",") == 6)
    assert elements == model.mesh.mesh.t.shape[1]  # every triangle as a CAX6 line


def test_a_deck_refuses_fibres() -> None:
    with pytest.raises(DesignError, match=r"skin\.eps0 = 0\.0278.*--set skin\.eps0=none"):
        check_no_fibres(dict(tissue("suction-3d").layers()))
    check_no_fibres(dict(tissue("indent-axisym").layers()))  # no fibres: written


def test_meta_lines_round_trip_and_stay_short() -> None:
    meta = {"model": "suction-3d", "rise": [[1, 2, 0.5]] * 40, "force_factor": 4.0}
    lines = meta_lines(meta)
    assert all(len(line) <= 132 for line in lines)
    assert read_meta("*HEADING\n" + "\n".join(lines) + "\n*NODE\n") == meta


def _small_suction(rim: str, pressure_kPa: float = 1.0, order: int | None = None) -> Any:
    """The tests' small suction model (``tests/support/suction_fixtures.py``), no fibres."""
    import dataclasses

    from tests.support.suction_fixtures import SMALL_DESIGN, SMALL_FOREARM, small_settings
    from tissuebench.physics.suction import suction_model

    settings = small_settings(rim, pressure_kPa)
    if order is not None:
        settings = dataclasses.replace(settings, surface_intorder=order)
    return suction_model(SMALL_DESIGN, tissue("suction-3d").with_parameter("skin.eps0", None),
                         SMALL_FOREARM, settings)


def _outward_s1(layer: Any) -> tuple[np.ndarray, np.ndarray]:
    """Centre (n, 3) and outward unit normal (n, 3) of face S1 of every brick and wedge
    of a rigid layer (S1 = nodes 1-2-3(-4); outward: away from the element)."""
    centres, normals = [], []
    for cells, k in ((layer.bricks, 4), (layer.wedges, 3)):
        p = layer.x[cells[:, :k]]
        n = -np.cross(p[:, 1] - p[:, 0], p[:, k - 1] - p[:, 0])
        centres.append(p.mean(axis=1))
        normals.append(n / np.linalg.norm(n, axis=1)[:, None])
    return np.vstack(centres), np.vstack(normals)


def _along_gap_gradient(gap: Any, x: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Cosine between ``normals`` and the gradient of a rigid body's ``gap`` (its outward
    direction) at points ``x``."""
    _, grad, _, _ = gap(x)
    return np.einsum("ij,ij->i", normals, grad / np.linalg.norm(grad, axis=1)[:, None])


def test_tet_faces_name_the_facet_s_corners() -> None:
    # Abaqus's C3D10 faces: S1 (1, 2, 3), S2 (1, 4, 2), S3 (2, 4, 3), S4 (3, 4, 1).
    from tissuebench.physics.deck.rigid import tet_faces

    corners = {1: (0, 1, 2), 2: (0, 3, 1), 3: (1, 3, 2), 4: (2, 3, 0)}
    mesh = MeshTet().refined(1)
    facets = mesh.boundary_facets()
    for f, line in zip(np.sort(facets), tet_faces(mesh, facets)):
        e, face = line.split(", S")
        nodes = {int(mesh.t[k, int(e) - 1]) for k in corners[int(face)]}
        assert nodes == {int(v) for v in mesh.facets[:, f]}


@pytest.mark.fe
def test_contact_rim_layer_lies_on_tissuebench_s_rim_and_faces_the_skin() -> None:
    from tissuebench.physics.deck.solid3d import RIM_LAYER_FRACTION, rim_layer

    model = _small_suction("contact")
    layer = rim_layer(model)
    n = len(layer.x) // 2  # the surface's nodes, then the inner side's
    gap, _, _, _ = model.rim.gap(layer.x[:n], 0.0)
    assert np.abs(gap).max() < 1e-9  # on the zero gap of physics.suction.rim
    inner, _, _, _ = model.rim.gap(layer.x[n:], 0.0)
    np.testing.assert_allclose(inner, -RIM_LAYER_FRACTION * model.rim.edge_radius_mm,
                               atol=1e-9)
    centres, normals = _outward_s1(layer)
    assert np.all(_along_gap_gradient(lambda x: model.rim.gap(x, 0.0), centres, normals)
                  > 0.999)  # to the skin
    # The quarter model's rim and a few chords past both symmetry planes.
    assert layer.x[:, 0].min() < 0.0 and layer.x[:, 1].min() < 0.0 and not layer.wedges.size


def test_contact_rim_pressure_increments_are_bounded_in_kpa() -> None:
    """The skin's sliding within an increment grows with the pressure it adds: 0.266 kPa
    at most (0.02 of 13.3 kPa), at most a quarter of the target."""
    from tissuebench.physics.deck.solid3d import rim_pressure_increment

    assert [num(rim_pressure_increment(p * 1e-3)) for p in (13.3, 2.0, 1.0, 0.1)] == [
        "0.02", "0.133", "0.25", "0.25"]


@pytest.mark.fe
def test_contact_rim_deck_lowers_the_rim_then_loads() -> None:
    model = _small_suction("contact")
    text = suction_deck(model)
    assert text == suction_deck(model)
    meta = read_meta(text)
    assert meta["steps"] == 2 and meta["rim_sets"] == ["RIM"]
    assert meta["precompression_mm"] == model.design.rim_precompression_mm == 0.2
    steps = text.split("*STEP, NLGEOM")
    assert len(steps) == 3
    assert "RIM, 3, 3, -0.2" in steps[1] and "*CLOAD" not in steps[1]
    assert "*CLOAD" in steps[2] and "RIM, 3" not in steps[2]
    assert "0.25, 1.0, 1e-05, 0.25" in steps[2]  # 1 kPa: a quarter of it at most
    assert "RIM, 1, 2, 0.0" in steps[0]
    assert "*CONTACT PAIR, INTERACTION=FRICTIONLESS, TYPE=SURFACE TO SURFACE" in text
    # Every contact facet of tissuebench is a slave face; the bonded deck has no rim.
    skin = text.split("*SURFACE, NAME=SKIN_TOP, TYPE=ELEMENT\n")[1].split("*")[0]
    assert len(skin.splitlines()) == len(model.contact_basis.find)
    bonded = suction_deck(_small_suction("bonded"))
    assert "*CONTACT PAIR" not in bonded and bonded.count("*STEP") == 1


def test_revolved_device_lies_on_the_profile_and_faces_the_skin() -> None:
    from tissuebench.meshing.profile import PIN_LABELS, indenter_profile
    from tissuebench.physics.deck.indent3d import profile_runs, revolved
    from tissuebench.physics.deck.rigid import modelled_range, spaced
    from tissuebench.physics.indentation.forearm3d import RevolvedProfileGap

    profile = indenter_profile(device("stiffness-meter"))
    gap = RevolvedProfileGap(profile, 40.9)
    lo, hi, periodic = modelled_range({"sym_x": None, "sym_y": None})
    assert (lo, hi, periodic) == (0.0, math.pi / 2, False)
    angles = spaced(lo, hi, periodic, math.radians(2.0))
    assert angles.min() < 0.0 and angles.max() > math.pi / 2
    plate = tuple(lab for lab in profile.labels if lab not in PIN_LABELS)
    for labels, pole in ((PIN_LABELS, True), (plate, False)):
        (run,) = profile_runs(profile, labels, 0.1)
        layer = revolved(run, angles, False, 40.9)
        assert bool(len(layer.wedges)) == pole  # the pin's tip closes on the axis
        n = len(layer.x) // 2
        g, _, _, _ = gap.gap(layer.x[:n])
        assert np.abs(g).max() < 1e-9
        centres, normals = _outward_s1(layer)
        assert np.all(_along_gap_gradient(gap.gap, centres, normals) > 0.999)


@pytest.mark.fe
def test_forearm_indentation_deck_holds_both_parts_along_z() -> None:
    import dataclasses

    from tissuebench.designspace.presets import forearm
    from tissuebench.physics.deck.indent3d import forearm_indent_deck
    from tissuebench.physics.indentation import forearm3d as fi

    short = dataclasses.replace(forearm("forearm-short"), length_mm=60.0)
    model = fi.ForearmIndentationModel(device("stiffness-meter"), tissue("indent-axisym"),
                                       short, mesh_sizes=fi.FOREARM_INDENT_MESHES["coarse"])
    text = forearm_indent_deck(model, 2.5)
    meta = read_meta(text)
    assert meta["model"] == "indentation-forearm3d" and meta["force_axis"] == 2
    assert meta["force_factor"] == 4.0 and meta["parts"] == ["PIN", "PLATE"]
    assert "PIN, 3, 3, -2.5" in text and "PLATE, 1, 2, 0.0" in text
    assert "TYPE=C3D6" in text and "0.05, 1.0, 1e-06, 0.05" in text
    with pytest.raises(DesignError, match="eps0"):
        forearm_indent_deck(model.with_tissue(tissue("indent-3d")), 2.5)


DAT = """
 total force (fx,fy,fz) for set PIN and time  0.5000000E+00

        1.0E-03 -2.000000E-03  0.0E+00

 total force (fx,fy,fz) for set PIN and time  0.1000000E+01

        2.0E-03 -2.500000E-03  0.0E+00

 stresses (elem, integ.pnt.,sxx,syy,szz,sxy,sxz,syz) for set SKIN and time  0.1000000E+01

         7   1  1.0E-03  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00
         9   2  0.0E+00  0.0E+00  0.0E+00  2.0E-03  0.0E+00  0.0E+00

 strains (elem, integ.pnt.,exx,eyy,ezz,exy,exz,eyz) forset SKIN and time  0.1000000E+01

         7   1  1.0E-01  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00
         9   2  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00
"""


def test_reader_takes_the_last_block_and_the_whole_ring() -> None:
    deck = "\n".join(meta_lines({"model": "indentation-axisym", "force_factor": 180.0,
                                 "parts": ["PIN"], "descent_mm": 0.5, "layers": ["skin"]}))
    blocks = read_dat(DAT)
    assert blocks[("total force", "PIN")][-1][1] == -2.5e-3  # the step's end, not t = 0.5
    out = deck_result(deck, DAT)
    assert out["indenter_force_N"] == pytest.approx(180 * 2.5e-3)  # upward on the device
    skin = out["layers"][0]
    # Uniaxial 1 kPa in element 7, pure shear 2 kPa (von Mises sqrt(3) * 2) in element 9.
    assert skin["max_von_mises_kPa"] == pytest.approx(2 * math.sqrt(3))
    assert skin["von_mises_element"] == 9
    # Lagrange strain 0.1: stretch sqrt(1.2), log strain 0.5 ln 1.2.
    assert skin["max_log_strain"] == pytest.approx(0.5 * math.log(1.2))


DAT_TWO_STEPS = """
 displacements (vx,vy,vz) for set RISE and time  0.1000000E+01

         5  0.000000E+00  0.000000E+00 -1.000000E-01
         8  1.000000E-03  0.000000E+00 -3.000000E-01

 total force (fx,fy,fz) for set RIM and time  0.1000000E+01

       -1.0E-03  0.0E+00 -2.000000E-02

 displacements (vx,vy,vz) for set RISE and time  0.2000000E+01

         5  0.000000E+00  0.000000E+00  2.000000E-01
         8  0.000000E+00  0.000000E+00  4.000000E-01

 total force (fx,fy,fz) for set RIM and time  0.2000000E+01

       -1.0E-03  0.0E+00 -5.000000E-02

 stresses (elem, integ.pnt.,sxx,syy,szz,sxy,sxz,syz) for set SKIN and time  0.2000000E+01

         7   1  1.0E-03  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00

 strains (elem, integ.pnt.,exx,eyy,ezz,exy,exz,eyz) for set SKIN and time  0.2000000E+01

         7   1  1.0E-01  0.0E+00  0.0E+00  0.0E+00  0.0E+00  0.0E+00
"""


def test_reader_takes_the_sealed_state_from_the_first_step() -> None:
    # The rise 0.25 / 0.75 on nodes 5 / 8 (U3); step 2's total time is 2.
    deck = "\n".join(meta_lines({"model": "suction-3d", "force_factor": 4.0, "layers": ["skin"],
                                 "rise": [[5, 2, 0.25], [8, 2, 0.75]], "pressure_kPa": 1.0,
                                 "rim": "contact", "rim_sets": ["RIM"], "steps": 2}))
    out = deck_result(deck, DAT_TWO_STEPS)
    assert out["sealed_rise_mm"] == pytest.approx(0.25 * -0.1 + 0.75 * -0.3)
    assert out["rise_mm"] == pytest.approx(0.25 * 0.2 + 0.75 * 0.4)
    assert out["suction_rise_mm"] == pytest.approx(out["rise_mm"] - out["sealed_rise_mm"])
    # The rim pushes the skin down: the skin's force on the whole rim is 4 * 0.05 N up.
    assert out["rim_force_N"] == pytest.approx(0.2)
    assert read_dat(DAT_TWO_STEPS, until=1.0)[("total force", "RIM")][0][2] == -0.02


# ---------------------------------------------------------------------------------------
# The command line (no CalculiX)
@pytest.fixture
def no_model(monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.support.models import refuse_models

    # The forearm model first: its module subclasses the axisymmetric one on import.
    refuse_models(monkeypatch, "ForearmIndentationModel", "AxisymIndentationModel",
                  "suction_model")


@pytest.mark.parametrize(("argv", "words"), [
    (["suction", "--preset", "lymphatouch-head", "--deck", "{tmp}/a.inp"],
     ["skin.eps0 = 0.0278", "--set skin.eps0=none"]),
    (["suction", "--preset", "lymphatouch-head", "--set", "skin.eps0=none", "--rim", "slide",
      "--deck", "{tmp}/a.inp"], ["--rim = 'slide'", "contact or bonded"]),
    (["indent", "--preset", "stiffness-meter", "--deck", "{tmp}/a.txt"], ["--deck", ".inp"]),
    (["indent", "--preset", "stiffness-meter", "--model", "forearm3d", "--tissue",
      "suction-3d", "--deck", "{tmp}/a.inp"], ["skin.eps0", "--set skin.eps0=none"]),
    (["calculix", "{tmp}/none.inp"], ["DECK", "an existing .inp file"]),
])
def test_deck_input_is_refused_before_any_model(argv: list[str], words: list[str],
                                                tmp_path: Path, no_model: None,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run([a.replace("{tmp}", str(tmp_path)) for a in argv], capsys)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    for word in words:
        assert word in err
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------------------------------
# CalculiX against tissuebench
@needs_ccx
@pytest.mark.calculix
@pytest.mark.fe
def test_hertz_deck_in_calculix_reads_tissuebench_s_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    model = hertz_model(0.04)
    ours = model.solve(descent_mm=SPHERE_D_MM)
    deck = tmp_path / "hertz.inp"
    deck.write_text(axisym_deck(model, SPHERE_D_MM))
    (tmp_path / "ours.json").write_text(json.dumps(ours.summary()))
    code, out, _ = run(["calculix", str(deck), "--compare", str(tmp_path / "ours.json")], capsys)
    assert code == 0, out
    theirs = json.loads((tmp_path / "result.json").read_text())
    # Measured -0.14 % on the 0.02 mm mesh (docs/validation.md, Input decks).
    assert theirs["indenter_force_N"] == pytest.approx(ours.indenter_force_N, rel=0.01)
    assert "indenter_force_N" in out and "skin.max_von_mises_kPa" in out


def _indent_against_calculix(argv: list[str], tmp_path: Path,
                             capsys: pytest.CaptureFixture[str]) -> tuple[dict[str, Any],
                                                                         dict[str, Any]]:
    """``indent ARGV --deck``, then ``calculix`` on its deck: (tissuebench's, CalculiX's)
    result.json."""
    code, _, err = run(["indent", *argv, "-q", "--out", str(tmp_path / "tb"),
                        "--deck", str(tmp_path / "m.inp")], capsys)
    assert code == 0, err
    code, _, err = run(["calculix", str(tmp_path / "m.inp"), "--out", str(tmp_path / "ccx"),
                        "--compare", str(tmp_path / "tb" / "result.json")], capsys)
    assert code == 0, err
    return (json.loads((tmp_path / "tb" / "result.json").read_text()),
            json.loads((tmp_path / "ccx" / "result.json").read_text()))


@needs_ccx
@pytest.mark.calculix
@pytest.mark.slow
def test_stiffness_meter_deck_on_the_coarse_mesh(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    ours, theirs = _indent_against_calculix(["--preset", "stiffness-meter", "--mesh",
                                             "coarse"], tmp_path, capsys)
    # Pin -0.35 %, total -0.03 % measured (docs/validation.md, Input decks).
    assert theirs["indenter_force_N"] == pytest.approx(ours["indenter_force_N"], rel=0.01)
    assert theirs["total_force_N"] == pytest.approx(ours["total_force_N"], rel=0.01)


def _suction_rises(pressure_kPa: float, tmp_path: Path, rim: str = "bonded",
                   order: int | None = None) -> dict[str, dict[str, tuple[float, float]]]:
    """(tissuebench, CalculiX) readings of the small model with ``rim`` (contact
    quadrature ``order`` on the skin facets; None: the model's) at the base materials and
    at skin / adipose E times 0.5 and 2: per reading (``rise_mm``, ``suction_rise_mm``:
    from the sealed state) and case, mm."""
    from tissuebench.physics.deck.calculix import run_calculix

    model = _small_suction(rim, pressure_kPa, order)
    base = model.tissue
    assert base is not None
    out: dict[str, dict[str, tuple[float, float]]] = {"rise_mm": {}, "suction_rise_mm": {}}
    cases: list[tuple[str, Any]] = [("base", base)] + [
        (f"{name}*{f}", base.with_parameter(name, base.get(name) * f))
        for name in ("skin.E_MPa", "adipose.E_MPa") for f in (0.5, 2.0)]
    for k, (label, stack) in enumerate(cases):
        ours = model.with_tissue(stack).solve()
        text = suction_deck(model)
        deck = tmp_path / f"s{k}.inp"
        deck.write_text(text)
        theirs = deck_result(text, run_calculix(deck).read_text())
        for reading in out:
            out[reading][label] = (getattr(ours, reading),
                                   theirs.get(reading, theirs["rise_mm"]))
    return out


def _check_sensitivities(rises: dict[str, tuple[float, float]]) -> None:
    """Both solvers: the reading falls with skin and with adipose E (50 % / 200 %), and
    the skin-to-adipose ratio of those sensitivities agrees within 10 % (the issue's
    bar)."""
    def sensitivity(name: str, k: int) -> float:  # d ln reading / d ln E over 0.5 .. 2
        return math.log(rises[f"{name}*2.0"][k] / rises[f"{name}*0.5"][k]) / math.log(4.0)

    for k in (0, 1):
        assert sensitivity("skin.E_MPa", k) < 0 and sensitivity("adipose.E_MPa", k) < 0
    ratio = [sensitivity("skin.E_MPa", k) / sensitivity("adipose.E_MPa", k) for k in (0, 1)]
    assert ratio[1] == pytest.approx(ratio[0], rel=0.10)


@needs_ccx
@pytest.mark.calculix
@pytest.mark.slow
@pytest.mark.parametrize("pressure_kPa", [1.0, 13.3])
def test_suction_rise_and_its_sensitivities_agree(pressure_kPa: float, tmp_path: Path) -> None:
    rises = _suction_rises(pressure_kPa, tmp_path)["rise_mm"]
    ours, theirs = rises["base"]
    assert theirs == pytest.approx(ours, rel=0.01)  # +0.02 % / +0.22 % measured
    _check_sensitivities(rises)


@needs_ccx
@pytest.mark.calculix
@pytest.mark.slow
@pytest.mark.parametrize("pressure_kPa", [1.0, 13.3])
def test_contact_rim_rise_and_sensitivities_agree_at_a_fine_contact_quadrature(
        pressure_kPa: float, tmp_path: Path) -> None:
    # CalculiX integrates the rim's contact over the faces' overlaps; tissuebench's order
    # 19 (73 points a skin facet) comes closest. At the default order 4 the small coarse
    # model reads its rise 13 % above it (docs/validation.md, Input decks: the contact
    # rim). The sensitivities are of the rise from the seal: with the rim pre-compressed
    # the centre's rise at 1 kPa is near 0 with the stiffer skin.
    readings = _suction_rises(pressure_kPa, tmp_path, "contact", order=19)
    ours, theirs = readings["rise_mm"]["base"]
    assert theirs == pytest.approx(ours, rel=0.01)  # +0.34 % / -0.31 % measured
    _check_sensitivities(readings["suction_rise_mm"])


@needs_ccx
@pytest.mark.calculix
@pytest.mark.slow
def test_forearm_indentation_deck_reads_tissuebench_s_pin_force(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    ours, theirs = _indent_against_calculix(
        ["--preset", "stiffness-meter", "--model", "forearm3d", "--mesh", "coarse",
         "--forearm", "forearm-short", "--forearm-length-mm", "60"], tmp_path, capsys)
    # Pin +0.35 %, total +0.77 % measured (docs/validation.md, Input decks).
    assert theirs["indenter_force_N"] == pytest.approx(ours["indenter_force_N"], rel=0.01)
    assert theirs["total_force_N"] == pytest.approx(ours["total_force_N"], rel=0.01)


def test_as_built_meter_deck_has_pin_and_plate() -> None:
    # The coarse stiffness meter, not solved: both parts, a plate's small increments.
    from tissuebench.physics.indentation import MESH_LEVELS, settings_with_mesh

    model = AxisymIndentationModel(device("stiffness-meter"), tissue("indent-axisym"),
                                   settings_with_mesh(MESH_LEVELS["coarse"]))
    text = axisym_deck(model, 2.66)
    assert read_meta(text)["parts"] == ["PIN", "PLATE"]
    assert "*CONTACT PAIR, INTERACTION=FRICTIONLESS, TYPE=SURFACE TO SURFACE" in text
    assert "0.05, 1.0, 1e-06, 0.05" in text
