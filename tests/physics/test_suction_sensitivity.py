"""The suction head's local sensitivity d ln R / d ln p at a fixed pressure against central
finite differences of full solves, for every rim condition, and its study-engine rows.

The model is the small one of ``tests.support.suction_fixtures``: a quarter forearm
(symmetric bones, 120 mm long, one element through the skin, 4 mm under the aperture;
10.2k DOFs), a 24 x 16 mm aperture with the 3 mm rim, the suction-3d tissue, 1 kPa in one
increment (a full solve takes 1-8 s depending on the rim), Newton rtol 1e-9 and an AL gap
tolerance of 1e-4 mm so that the finite differences are not solver noise. Measured on it
(``python -m benchmarks.bench_suction_sensitivity --rim R``, ``ln p +- 0.01``; local /
finite difference):

=========  ===================  ===================  ===================
rim        skin.E_MPa           adipose.E_MPa        skin.nu
=========  ===================  ===================  ===================
contact    -1.70935 / -1.70960  -0.15921 / -0.15908  -0.76497 / -0.76535
slide      -1.70266 / -1.70273  -0.03820 / -0.03820  -0.72362 / -0.72402
bonded     -0.85873 / -0.85873  -0.08296 / -0.08296  -0.33425 / -0.33442
none       -0.46483 / -0.46483  -0.41526 / -0.41526  -0.11918 / -0.11923
=========  ===================  ===================  ===================

The largest difference is 0.08 % (contact, adipose). For ``nu`` it is the finite
difference's own truncation: bonded, steps 0.02 / 0.01 / 0.005 give -0.33492 / -0.33442 /
-0.33429 (errors falling 4x per halving, h^2), whose Richardson limit is -0.33425, the
local value. With the contact solve's own penalty instead of the hard-contact limit the
local values are -1.70046, -0.15289, -0.76125 (adipose 3.9 % off).

Why not tighter than 1e-4 mm: at a gap tolerance of 1e-5 mm the solve stopped in a state
whose four pressed rim points were open by up to 1.5e-3 mm (multipliers carried from the
previous increment push the skin away, and the AL test only bounds penetration), reading
0.6 % lower; finite differences of such solves are not derivatives of the model.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.tissue import Layer
from tissuebench.meshing.block3d import BlockMeshSizes, build_block_mesh
from tissuebench.meshing.forearm3d import build_forearm_mesh
from tissuebench.meshing.tagged import TaggedMesh
from tests.support.suction_fixtures import (
    SMALL_DESIGN as DESIGN, SMALL_FOREARM as FOREARM, small_settings,
)
from tests.support.suction_fixtures import finite_difference as _finite_difference
from tissuebench.physics.suction import SuctionModel, block_body, suction_model
from tissuebench.physics.sensitivity.suction import suction_local_sensitivities

TISSUE = presets.tissue("suction-3d")
NAMES = ("skin.E_MPa", "adipose.E_MPa", "skin.nu")
FD_STEP = 0.01


@pytest.fixture(scope="module")
def forearm_mesh() -> TaggedMesh:
    s = small_settings("bonded")
    return build_forearm_mesh(FOREARM, (DESIGN.semi_major_mm, DESIGN.semi_minor_mm), s.mesh,
                              s.symmetry)


def finite_difference(model: SuctionModel, name: str) -> float:
    """Central difference of ln(rise) over ln p +- FD_STEP by two full solves."""
    return _finite_difference(model, name, FD_STEP)


def test_refusals_name_what_is_missing(forearm_mesh: TaggedMesh) -> None:
    model = suction_model(DESIGN, TISSUE, FOREARM, small_settings("bonded"), mesh=forearm_mesh)
    with pytest.raises(ValueError, match="solve the model"):
        suction_local_sensitivities(model, ["skin.E_MPa"])
    no_fibres = model.with_tissue(presets.tissue("indent-axisym"))
    with pytest.raises(ValueError, match="skin.E_f_MPa"):
        suction_local_sensitivities(no_fibres, ["skin.E_f_MPa"])
    with pytest.raises(ValueError, match="allowed"):
        suction_local_sensitivities(model, ["skin.thickness_mm"])
    block = build_block_mesh(BlockMeshSizes(half_width_mm=40.0, depth_mm=40.0, h_fine_mm=8.0,
                                            h_far_mm=20.0, fine_radius_mm=20.0))
    flat = SuctionModel(DESIGN, block_body(block, Layer(40.0, 0.1, 0.4)), small_settings("none"))
    with pytest.raises(ValueError, match="skin, adipose and muscle"):
        suction_local_sensitivities(flat, ["skin.E_MPa"])


@pytest.mark.fe
def test_contact_rim_sensitivity_matches_finite_differences(forearm_mesh: TaggedMesh) -> None:
    """Measured (module docstring): <= 0.08 % apart. 1 % covers that and the AL gap
    tolerance's noise in the finite difference; the solve's own penalty (3.9 % off for
    adipose) fails it, so the hard-contact limit is what makes the derivative right."""
    names = ("skin.E_MPa", "adipose.E_MPa")  # nu: the held rims (each solve costs ~4 s)
    model = suction_model(DESIGN, TISSUE, FOREARM, small_settings("contact"), mesh=forearm_mesh)
    model.solve()
    local = {s.parameter: s.elasticity for s in suction_local_sensitivities(model, names)}
    soft = {s.parameter: s.elasticity
            for s in suction_local_sensitivities(model, names, hard_factor=1.0)}
    fd = {name: finite_difference(model, name) for name in names}
    for name in names:
        assert local[name] == pytest.approx(fd[name], rel=0.01), name
    assert soft["adipose.E_MPa"] != pytest.approx(fd["adipose.E_MPa"], rel=0.02)


@pytest.mark.fe
@pytest.mark.parametrize("rim,names", [("slide", ("skin.E_MPa", "skin.nu")),
                                       ("bonded", NAMES), ("none", NAMES)])
def test_held_rim_sensitivity_matches_finite_differences(
        rim: str, names: tuple[str, ...], forearm_mesh: TaggedMesh) -> None:
    """Measured (module docstring): <= 0.06 % apart, the finite difference's truncation in
    ``nu``. 0.3 % allows five times that; a sign, a factor or the unreduced tangent of the
    slide rim fails it. (The slide rim's solves are the slow ones: two parameters.)"""
    model = suction_model(DESIGN, TISSUE, FOREARM, small_settings(rim), mesh=forearm_mesh)
    model.solve()
    for s in suction_local_sensitivities(model, names):
        assert s.descent_elasticity_mm == 0.0  # the rim is held
        assert s.elasticity == pytest.approx(finite_difference(model, s.parameter),
                                             rel=3e-3), s.parameter


@pytest.mark.fe
def test_fibre_parameters_match_finite_differences(forearm_mesh: TaggedMesh) -> None:
    """eps0 lowered to 0.4 % so that the fibres engage at 1 kPa (largest skin log strain
    0.78 %), bonded rim. Measured: eps0 0.41162 local, 0.411609 / 0.411619 by finite
    differences at ln p +- 0.01 / 0.003; E_f -0.003387 both (the 4.4 GPa fibres lock in
    their toe band). 0.3 % as for the held rims; E_f with an absolute 2e-5 (1 % of it)."""
    tissue = TISSUE.with_parameter("skin.eps0", 0.004)
    model = suction_model(DESIGN, tissue, FOREARM, small_settings("bonded"), mesh=forearm_mesh)
    model.solve()
    local = {s.parameter: s.elasticity for s in suction_local_sensitivities(
        model, ["skin.eps0", "skin.E_f_MPa"])}
    assert local["skin.eps0"] == pytest.approx(finite_difference(model, "skin.eps0"), rel=3e-3)
    assert local["skin.E_f_MPa"] == pytest.approx(finite_difference(model, "skin.E_f_MPa"),
                                                  abs=2e-5)
    assert local["skin.E_f_MPa"] < 0  # stiffer fibres: a lower dome


@pytest.mark.fe
def test_engine_rows_are_the_local_sensitivities_and_are_computed_once(
        tmp_path: Path) -> None:
    """A suction group with a perturbed variant and two local parameters (bonded rim, the
    small model): the local rows equal a direct call on a fresh reference solve (the
    reference state is kept across the variant's solve), a rerun is served by the cache,
    and a group whose readings were cached without local rows solves the reference once
    for them."""
    from tissuebench.studies.engine import MeshGroup, Variant, cached_rows, run_group

    settings = small_settings("bonded")
    local = ("skin.E_MPa", "adipose.E_MPa")
    soft = Variant(TISSUE.with_parameter("skin.E_MPa", 0.5 * TISSUE.skin.E_MPa),
                   {"parameter": "skin.E_MPa", "factor": 0.5})
    plain = MeshGroup(DESIGN, TISSUE, (soft,), {"case": "plain"}, model="suction-3d",
                      forearm=FOREARM)
    with_local = dataclasses.replace(plain, local=local)
    model = suction_model(DESIGN, TISSUE, FOREARM, settings)
    model.solve()
    direct = {s.parameter: s.elasticity for s in suction_local_sensitivities(model, local)}

    rows = run_group(with_local, settings, str(tmp_path / "a"))
    loc = [r for r in rows if r["variant"] == "local"]
    assert [r["parameter"] for r in loc] == list(local)
    assert all(r["status"] == "ok" and not r["cached"] for r in rows)
    for r in loc:
        # the same mesh and solve path: equal to round-off
        assert r["elasticity"] == pytest.approx(direct[r["parameter"]], rel=1e-8)
    again = run_group(with_local, settings, str(tmp_path / "a"))
    assert all(r["cached"] for r in again)
    assert [r.get("elasticity") for r in again] == [r.get("elasticity") for r in rows]

    root = str(tmp_path / "b")
    run_group(plain, settings, root)
    assert cached_rows(with_local, settings, root) is None  # the local entry is missing
    later = run_group(with_local, settings, root)
    assert [r["cached"] for r in later] == [True, True, False, False]
    assert [r["elasticity"] for r in later[2:]] == pytest.approx([direct[n] for n in local],
                                                                 rel=1e-8)
    served = cached_rows(with_local, settings, root)
    assert served is not None and len(served) == 4

    # A reading killed mid-solve leaves its checkpoint under the cache's partial/; the
    # engine resumes it (and removes it) and reads what an uninterrupted solve reads.
    from tissuebench.studies.engine.cache import ResultCache
    from tissuebench.studies.engine import reading_keys

    root_c = tmp_path / "c"
    checkpoint = ResultCache(root_c).checkpoint(reading_keys(plain, settings)[0][0])

    def killed(row: dict[str, float]) -> None:
        raise _Stopped

    with pytest.raises(_Stopped):
        suction_model(DESIGN, TISSUE, FOREARM, settings).solve(progress=killed,
                                                               checkpoint=checkpoint)
    assert checkpoint.path.is_file()
    resumed = run_group(plain, settings, str(root_c))
    assert not checkpoint.path.exists()
    assert resumed[0]["status"] == "ok"
    assert resumed[0]["reading"] == pytest.approx(rows[0]["reading"], rel=1e-12)


class _Stopped(Exception):
    """A kill between two increments of a solve."""


def test_local_keys_follow_the_forearm() -> None:
    """Suction scenarios share the tissue stack and differ by the forearm: their local
    entries must not collide."""
    from tissuebench.studies.engine import MeshGroup, reading_keys

    settings = small_settings("bonded")
    group = MeshGroup(DESIGN, TISSUE, model="suction-3d", forearm=FOREARM, local=NAMES)
    thinner = dataclasses.replace(group, forearm=dataclasses.replace(FOREARM,
                                                                     skin_radius_mm=40.5))
    assert reading_keys(group, settings)[1] != reading_keys(thinner, settings)[1]


# The rise from the seal (the studies' reading, ``reading="suction_rise"``). Measured
# (docs/validation.md, Suction local sensitivities of the rise from the seal; tight_seal
# settings, ln p +- 0.01): the 24 x 16 mm aperture, contact rim, 1 kPa, skin E local
# -0.77260 against -0.77270 by finite differences (0.013 %); the 4 mm circle (a rise from
# the undeformed skin of -0.219 mm, sealed at -0.230 mm, 0.0115 mm from the seal) skin E
# -0.92575 against -0.95432 (3.0 %; -0.95923 at ln p +- 0.05), its rise and sealed rise
# each off by 1.9 % and 5.2 % (the rim's active set at a small aperture's edge moves with
# the tissue; a stiffer contact limit moves it by 0.6 % more, 1000x: -0.92034).


def test_the_sealed_state_is_kept_and_read(forearm_mesh: TaggedMesh) -> None:
    """The bonded rim is not lowered: its seal is the unloaded state (no rise, no
    derivative), so both readings' sensitivities agree; state() / restore() carry the
    sealed state across another solve."""
    model = suction_model(DESIGN, TISSUE, FOREARM, small_settings("bonded"), mesh=forearm_mesh)
    result = model.solve()
    assert model.sealed is not None and not model.sealed.u_mm.any()
    assert result.sealed_rise_mm == 0.0
    rise = suction_local_sensitivities(model, NAMES[:2])
    lift = suction_local_sensitivities(model, NAMES[:2], reading="suction_rise")
    assert [s.elasticity for s in lift] == pytest.approx([s.elasticity for s in rise],
                                                         rel=1e-12)
    kept = model.state()
    model.with_tissue(TISSUE.with_parameter("skin.E_MPa", 2 * TISSUE.skin.E_MPa)).solve()
    model.with_tissue(TISSUE).restore(kept)
    assert model.sealed is kept.sealed
    with pytest.raises(ValueError, match="allowed: rise, suction_rise"):
        suction_local_sensitivities(model, NAMES[:1], reading="lift")
    model.restore(dataclasses.replace(kept, sealed=None))
    with pytest.raises(ValueError, match="sealed state"):
        suction_local_sensitivities(model, NAMES[:1], reading="suction_rise")


@pytest.mark.fe
def test_rise_from_the_seal_matches_finite_differences(forearm_mesh: TaggedMesh) -> None:
    """Contact rim lowered 0.2 mm, 1 kPa: the sealed state is linearised at its own
    multipliers and penalties. Measured (above): 0.013 % apart; 1 % as for the contact
    rise. Without the sealed state's derivative (the rise's own dR/d ln p over the lift)
    it is off by a factor, so the test fails without it."""
    model = suction_model(DESIGN, TISSUE, FOREARM, small_settings("contact", tight_seal=True),
                          mesh=forearm_mesh)
    result = model.solve()
    assert result.sealed_rise_mm < 0 < result.rise_mm
    assert model.sealed is not None
    assert float(model.probe(model.sealed.u_mm)[0]) == result.sealed_rise_mm
    name = "skin.E_MPa"
    lift = suction_local_sensitivities(model, [name], reading="suction_rise")[0].elasticity
    rise = suction_local_sensitivities(model, [name])[0].elasticity
    fd = _finite_difference(model, name, FD_STEP, "suction_rise_mm")
    assert lift == pytest.approx(fd, rel=0.01)
    assert rise * result.rise_mm / result.suction_rise_mm != pytest.approx(fd, rel=0.1)


@pytest.fixture(scope="module")
def sinking() -> tuple[Any, Any]:
    """The 4 mm circle on the study's aperture-scaled mesh (16k DOFs, 12-25 s a solve),
    solved once: ``(model, result)``."""
    design = dataclasses.replace(DESIGN, major_axis_mm=4.0, minor_axis_mm=4.0)
    settings = dataclasses.replace(small_settings("contact", tight_seal=True),
                                   mesh_scale_semi_minor_mm=14.0)
    model = suction_model(design, TISSUE, FOREARM, settings)
    return model, model.solve()


@pytest.mark.fe
def test_a_sinking_aperture_has_a_positive_reading_and_a_meaningful_sensitivity(
        sinking: tuple[Any, Any]) -> None:
    """The 4 mm circle: the skin under it ends below the undeformed skin, so ``ln R`` of
    the rise from the undeformed skin is undefined there; the objectives' reading, the
    rise from the seal, is positive, and a stiffer skin lowers it (the elasticity of the
    rise itself has the wrong sign). Its agreement with finite differences: the slow test
    below."""
    model, result = sinking
    assert result.rise_mm < 0 < result.suction_rise_mm
    lift = suction_local_sensitivities(model, ["skin.E_MPa"], reading="suction_rise")[0]
    rise = suction_local_sensitivities(model, ["skin.E_MPa"])[0]
    assert np.isfinite(lift.elasticity) and lift.elasticity < 0 < rise.elasticity


@pytest.mark.slow
def test_rise_from_the_seal_of_a_sinking_aperture_matches_finite_differences(
        sinking: tuple[Any, Any]) -> None:
    """The 4 mm circle: its rise from the undeformed skin is negative, from the seal
    positive. Measured (above): 3.0 % apart, the contact's active set at the small
    aperture's edge; 5 % covers it, while the rise's own elasticity has the wrong sign."""
    model, result = sinking
    assert result.rise_mm < 0 < result.suction_rise_mm
    name = "skin.E_MPa"
    lift = suction_local_sensitivities(model, [name], reading="suction_rise")[0].elasticity
    rise = suction_local_sensitivities(model, [name])[0].elasticity
    fd = _finite_difference(model, name, FD_STEP, "suction_rise_mm")
    assert lift == pytest.approx(fd, rel=0.05)
    assert lift < 0 < rise  # d ln R of a negative R: a stiffer skin "raises" it
