"""The stiffness meter on the 3D forearm: the revolved gap, a solve, the CLI's refusals.

The gap test places points analytically around the device axis, so its expected values
come from the 2D profile alone; the solve uses a 60 mm forearm segment (the 300 mm far
field alone costs ~45k DOFs) on the coarse sizes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.meshing.profile import indenter_profile
from tissuebench.designspace.errors import DesignError
from tissuebench.physics.indentation.forearm3d import (
    FOREARM_INDENT_SETTINGS, ForearmIndentationModel, RevolvedProfileGap,
)
from tissuebench.studies import cli

APEX_Z = 40.9


def _points(rz: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """3D points at profile coordinates (r, z) rotated by ``angle`` about the axis."""
    r, z = rz[:, 0], rz[:, 1]
    return np.column_stack([r * np.cos(angle), r * np.sin(angle), z + APEX_Z])


def test_revolved_gap_is_the_profile_gap_rotated() -> None:
    """Gap and segment equal the 2D query at (r, z) for every azimuth; the normal is the
    2D normal rotated by the azimuth (exact: the same arithmetic, tolerances are
    round-off); the Hessian matches central differences of the normal (1e-5 mm steps,
    O(h^2) ~1e-8 relative; 1e-5 allows round-off of the differences)."""
    profile = indenter_profile(presets.device("stiffness-meter"))
    device = RevolvedProfileGap(profile, APEX_Z)
    rng = np.random.default_rng(7)
    n = 400
    # Around the pin end, its fillet and wall, the rod and plate faces; some penetrating.
    rz = np.column_stack([rng.uniform(0.05, 16.0, n), rng.uniform(-0.6, 1.6, n)])
    angle = rng.uniform(0.0, 2 * np.pi, n)
    for descent in (0.0, 0.7):
        g3, n3, h3, seg3 = device.gap(_points(rz, angle), descent)
        g2 = profile.signed_gap(rz, descent)
        np.testing.assert_allclose(g3, g2.gap, atol=1e-12)
        np.testing.assert_array_equal(seg3, g2.segment)
        expected = np.column_stack([g2.normal[:, 0] * np.cos(angle),
                                    g2.normal[:, 0] * np.sin(angle), g2.normal[:, 1]])
        np.testing.assert_allclose(n3, expected, atol=1e-12)
        assert np.all(g3[rz[:, 1] < -descent - 1e-3] > 0)  # below the lowered apex: open
    # Hessian against differences of the normal, away from segment switches.
    x = _points(rz, angle)
    step = 1e-5
    fd = np.zeros((n, 3, 3))
    same = np.ones(n, bool)
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        _, n_p, _, s_p = device.gap(x + e, 0.3)
        _, n_m, _, s_m = device.gap(x - e, 0.3)
        fd[:, :, j] = (n_p - n_m) / (2 * step)
        same &= s_p == s_m
    _, _, h, seg = device.gap(x, 0.3)
    same &= seg == s_p
    assert same.sum() > 0.8 * n
    np.testing.assert_allclose(h[same], fd[same], atol=1e-5 * max(1.0, np.abs(h).max()))


def test_revolved_gap_hoop_curvature_of_a_sphere() -> None:
    """On a rigid sphere the gap is |x - c| - R exactly, in any direction (closed form)."""
    from tissuebench.meshing.profile import sphere_profile

    R = 2.0
    device = RevolvedProfileGap(sphere_profile(R), APEX_Z)
    c = np.array([0.0, 0.0, APEX_Z + R])
    rng = np.random.default_rng(3)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    d = d[d[:, 2] < -0.2]  # the lower cap, where the profile is the sphere
    x = c + (R + rng.uniform(-0.3, 0.5, d.shape[0]))[:, None] * d
    g, n, h, _ = device.gap(x)
    dist = np.linalg.norm(x - c, axis=1)
    np.testing.assert_allclose(g, dist - R, atol=1e-12)
    np.testing.assert_allclose(n, d, atol=1e-12)
    expected = (np.eye(3) - d[:, :, None] * d[:, None, :]) / dist[:, None, None]
    np.testing.assert_allclose(h, expected, atol=1e-10)


@pytest.fixture
def no_model(monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.support.models import refuse_models

    refuse_models(monkeypatch, "AxisymIndentationModel", "ForearmIndentationModel")


BAD = [
    (["--preset", "stiffness-meter", "--model", "cube"], ["--model", "cube", "axisym"]),
    (["--preset", "lymphatouch-head", "--model", "forearm3d"],
     ["suction heads are solved by `tissuebench suction`"]),
    (["--preset", "stiffness-meter", "--model", "forearm3d", "--forearm", "no-such"],
     ["forearm", "allowed"]),
    (["--preset", "stiffness-meter", "--forearm", "forearm-nominal"],
     ["--forearm", "--model forearm3d"]),
    (["--preset", "stiffness-meter", "--forearm-length-mm", "60"],
     ["--forearm-length-mm", "--model forearm3d"]),
    (["--preset", "stiffness-meter", "--model", "forearm3d", "--forearm-length-mm", "3000"],
     ["length_mm = 3000.0", "[10, 2000] mm"]),
]


@pytest.mark.parametrize("args,words", BAD, ids=[" ".join(a) for a, _ in BAD])
def test_indent_model_bad_input_exits_2(args: list[str], words: list[str], tmp_path: Path,
                                        no_model: None, capsys: pytest.CaptureFixture[str]
                                        ) -> None:
    out = tmp_path / "out"
    try:
        code = cli.main(["indent", *args, "--out", str(out)])
    except SystemExit as exc:  # argparse's own refusals (a bad choice)
        code = exc.code  # type: ignore[assignment]
    _, err = capsys.readouterr()
    assert code == 2, err
    for word in words:
        assert word in err, (word, err)
    assert not out.exists()


@pytest.mark.fe
def test_forearm_meter_pin_only_matches_the_flat_block() -> None:
    """Before the plate lands (descent 0.3 mm < pin length 1 mm) only the pin is loaded:
    all the force is the indenter force, rising with the descent, and it must match the
    axisymmetric flat block with the forearm's skin and adipose thicknesses (1.6, 3.1
    mm): the pin's contact radius (~0.85 mm) is small against the arm's 40.9 mm, so the
    curvature (a 0.01 mm drop at the pin edge) and the depth to the bones hardly count.
    Measured: 0.018764 N (3D, coarse, 17,145 DOFs) against 0.018614 N (0.8 %;
    docs/validation.md, Forearm indentation). 3 % covers
    the 3D mesh's 0.8 mm pin zone against the axisymmetric default's 0.2 mm; a wrong
    symmetry factor (x2) or a lost hoop curvature would fail it, and the nominal block
    (skin 2.1, adipose 2.1 mm: 0.02916 N) is 56 % off."""
    from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_MESHES, ForearmIndentationModel
    from tissuebench.physics.indentation import AxisymIndentationModel

    forearm = dataclasses.replace(presets.forearm("forearm-nominal"), length_mm=60.0)
    tissue = presets.tissue("indent-3d")
    design = presets.device("stiffness-meter")
    model = ForearmIndentationModel(design, tissue, forearm,
                                    mesh_sizes=FOREARM_INDENT_MESHES["coarse"])
    result = model.solve(descent_mm=0.3)
    curve = result.curve
    assert model._surface is not None and not model._surface.folded(model.u)
    assert result.descent_mm == pytest.approx(0.3)
    assert result.plate_force_N == 0.0
    assert result.indenter_force_N == pytest.approx(result.total_force_N)
    assert np.all(np.diff(curve["total_force_N"]) > 0)
    # Bones of unequal radii (6.8, 7.1 mm), mirrored at their mean by the mesh level: a
    # quarter model, its forces x 4.
    assert not forearm.bones_symmetric and model.mesh.info["bones_mirrored"]
    assert result.stats["symmetry_factor"] == 4.0
    flat = (tissue.with_parameter("skin.thickness_mm", forearm.skin_thickness_mm)
            .with_parameter("adipose.thickness_mm", forearm.adipose_thickness_mm))
    reference = AxisymIndentationModel(design, flat).solve(descent_mm=0.3)
    assert result.total_force_N == pytest.approx(reference.total_force_N, rel=0.03)


@pytest.mark.slow
@pytest.mark.fe
def test_full_forearm_meter_with_skin_fibres_reaches_the_protocol_force() -> None:
    """The fibre set on the whole 300 mm nominal forearm, coarse sizes, half model with the
    bones as they are (28,665 DOFs): the
    jumps from 0.045 N fail and the descent steps carry the load past 2 mm, where a
    line search found no admissible descent before Newton's Levenberg-Marquardt fallback.
    Measured at quadrature order 6: 0.33843 N, 437 Newton iterations, 380 s on one core
    (at order 2: 0.3324 N at 4.158 mm, 14 steps, 710 iterations, 520 s; slow: run with
    ``-m slow``). The tolerance is that of the 60 mm segment's solve
    (``tests/test_study_engine.py::test_design_grid_on_the_curved_forearm``: 2 %, wider
    than the path spread of the fibre set's end points)."""
    from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_MESHES, ForearmIndentationModel

    half = dataclasses.replace(FOREARM_INDENT_MESHES["coarse"], symmetry="half")  # as measured
    model = ForearmIndentationModel(presets.device("stiffness-meter"), presets.tissue("indent-3d"),
                                    presets.forearm("forearm-nominal"), mesh_sizes=half)
    result = model.solve()
    assert result.total_force_N == pytest.approx(3.93, rel=1e-6)
    assert result.indenter_force_N == pytest.approx(0.33843, rel=0.02)
    assert result.descent_mm == pytest.approx(4.158, rel=0.02)


def test_the_curved_forearm_model_refuses_a_folded_skin() -> None:
    """The 3D model tests every converged state for a fold of the skin under the device
    (``physics.indentation.folds.SurfacePatch``; the flat block tests its surface curve): the
    skin tucked through itself across the pin, or pushed through the mid-length
    symmetry plane, is refused; the unloaded skin is not."""
    from tissuebench.physics.indentation.forearm3d import FOREARM_INDENT_MESHES, ForearmIndentationModel
    from tissuebench.physics.indentation.folds import FoldedState, SurfacePatch

    forearm = dataclasses.replace(presets.forearm("forearm-nominal"), length_mm=60.0)
    half = dataclasses.replace(FOREARM_INDENT_MESHES["coarse"], symmetry="half")  # x < 0 too
    model = ForearmIndentationModel(presets.device("stiffness-meter"), presets.tissue("indent-3d"),
                                    forearm, mesh_sizes=half)
    patch = model._surface
    assert isinstance(patch, SurfacePatch)
    model.check_unfolded(np.zeros(model.ndofs))
    X, dofs = model.basis.doflocs, patch._dofs  # (3, nodes) x, y, z dofs of the patch

    def ridge(curve: list[list[float]]) -> np.ndarray:
        """The skin for |x| <= 2 mm bent along x into ``curve`` ((x, z), ending at
        x = 1.2, scaled to 4 mm), the rest carried with its ends."""
        c = np.asarray(curve)
        cum = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
        x = X[0, dofs[0]]
        frac = np.clip((x + 2.0) / 4.0, 0.0, 1.0) * cum[-1]
        u = np.zeros(model.ndofs)
        u[dofs[0]] = np.where(np.abs(x) <= 2.0,
                              -2.0 + np.interp(frac, cum, c[:, 0]) / 0.3 - x, 0.0)
        u[dofs[2]] = np.interp(frac, cum, c[:, 1]) / 0.3
        return u

    # an overhang (out, up and back over itself, then on) turns triangles over in
    # projection without crossing: not a fold
    model.check_unfolded(ridge([[0, 0], [0.4, 0], [0.6, 0.2], [0.45, 0.45], [0.4, 0.6],
                                [1.0, 0.7], [1.2, 0.7]]))
    # a tuck through itself (the measured 2D fold's shape) is
    with pytest.raises(FoldedState, match="folded over itself"):
        model.check_unfolded(ridge([[0.0, 0.0], [0.4, 0.0], [0.9, 0.3], [0.6, -0.1],
                                    [0.5, 0.4], [1.2, 0.6]]))

    # a skin node pushed through the mid-length plane y = 0 (the model is the half y >= 0)
    v = np.zeros(model.ndofs)
    k = np.argmin(np.where(X[1, dofs[1]] > 0.1, X[1, dofs[1]], np.inf))
    v[dofs[1][k]] = -1.5 * X[1, dofs[1][k]]
    with pytest.raises(FoldedState):
        model.check_unfolded(v)


@pytest.mark.parametrize("field, value", [("intorder", 4), ("contact_intorder", 7)])
def test_a_tetrahedron_rule_with_a_negative_weight_is_refused_before_meshing(
        field: str, value: int, monkeypatch: pytest.MonkeyPatch) -> None:
    """The settings are shared with the axisymmetric model, whose triangles allow order 4;
    the 3D model's tetrahedra do not (``physics.solver.kernel.TET_ORDERS``)."""
    import tissuebench.physics.indentation.forearm3d as fi

    def no_mesh(*args: Any, **kwargs: Any) -> Any:
        raise AssertionError("meshed an invalid design")

    monkeypatch.setattr(fi, "build_forearm_mesh", no_mesh)
    settings = dataclasses.replace(FOREARM_INDENT_SETTINGS, **{field: value})
    with pytest.raises(DesignError, match=field):
        ForearmIndentationModel(presets.device("stiffness-meter"), presets.tissue("indent-3d"),
                                presets.forearm("forearm-nominal"), settings)
