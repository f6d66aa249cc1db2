"""The skin surface must not fold over itself (physics.injectivity), and a warm start
that would fold loads from zero instead (AxisymIndentationModel.check_unfolded)."""

import numpy as np
import pytest

from designspace import presets
from designspace.indenter import CornerTip, IndenterDesign
from meshing.tagged import SURFACE
from physics.indentation import AxisymIndentationModel, IndentationSettings, replace_settings
from physics.injectivity import FoldedState, SurfaceCurve, polyline_crosses_itself

COARSE = replace_settings(IndentationSettings(), mesh__h_fine_mm=0.4, mesh__h_contact_mm=4.0)


def test_a_graph_does_not_cross_itself() -> None:
    r = np.linspace(0.0, 5.0, 40)
    assert not polyline_crosses_itself(np.stack([r, np.sin(3 * r)], axis=1))


def test_an_overhang_that_does_not_cross_is_no_fold() -> None:
    # out, up and back over itself without touching, then out again (skin wrapped over a
    # ledge): r runs backwards, but the curve is simple
    pts = np.array([[0, 0], [1, 0], [1.5, 0.5], [1.0, 1.0], [0.8, 1.5], [2.0, 2.0], [3, 2]],
                   dtype=float)
    assert not polyline_crosses_itself(pts)


def test_a_tucked_fold_crosses() -> None:
    # the measured fold: out past the pin wall, back under the curve, out again
    pts = np.array([[0.0, 0.0], [0.4, 0.0], [0.9, 0.3], [0.6, -0.1], [0.5, 0.4], [1.2, 0.6]])
    assert polyline_crosses_itself(pts)


def test_touching_is_not_crossing() -> None:
    # out, up, back and down onto an earlier vertex: the skin meets itself (the onset of
    # self-contact) without passing through
    pts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    assert not polyline_crosses_itself(pts)
    # a little further on and down, it passes through the first stretch
    pts[-1] = [1.2, -0.1]
    assert polyline_crosses_itself(pts)


def test_bad_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        polyline_crosses_itself(np.zeros(3))


@pytest.fixture(scope="module")
def coarse_model() -> AxisymIndentationModel:
    return AxisymIndentationModel(presets.device("stiffness-meter"),
                                  presets.tissue("indent-axisym"), COARSE)


def test_surface_curve_follows_the_skin(coarse_model: AxisymIndentationModel) -> None:
    m = coarse_model
    curve = SurfaceCurve(m.basis, m.mesh.boundaries[SURFACE])
    p = curve.points(np.zeros(m.ndofs))
    assert p[0, 0] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(p[:, 0]) > 0) and np.allclose(p[:, 1], 0.0)
    assert p[-1, 0] == pytest.approx(COARSE.mesh.block_radius_mm)
    assert curve.n_nodes == p.shape[0]
    assert not curve.folded(np.zeros(m.ndofs))


def test_surface_curve_sees_a_swap_and_the_axis(coarse_model: AxisymIndentationModel) -> None:
    m = coarse_model
    curve = SurfaceCurve(m.basis, m.mesh.boundaries[SURFACE])
    p0 = curve.points(np.zeros(m.ndofs))
    # node 3 radially past node 5 and up by h; node 5 up by 2h: segment 2-3 passes
    # over node 4 and under node 5, so it crosses segment 4-5
    u = np.zeros(m.ndofs)
    h = 0.05
    u[curve._ur[3]] = p0[5, 0] - p0[3, 0] + 0.25 * (p0[6, 0] - p0[5, 0])
    u[curve._uz[3]] = h
    assert not curve.folded(u)  # a flap over nodes 4 and 5: r runs back, no crossing
    u[curve._uz[5]] = 2 * h
    assert curve.folded(u)
    # a surface point pushed through the axis
    v = np.zeros(m.ndofs)
    v[curve._ur[1]] = -1.5 * p0[1, 0]
    assert curve.folded(v)


@pytest.mark.fe
def test_a_warm_start_that_folds_loads_from_zero(monkeypatch: pytest.MonkeyPatch) -> None:
    """The case that showed it (session 13): 1.55 mm flat pin, 0.2 mm corner,
    ``indent-axisym``, default mesh, E_skin to 50 % from the reference state.

    Unchecked, the warm start converges to a folded surface, 0.1646 N against 0.1871 N
    from zero (-12.0 %). Checked, the reading is the one from zero, which is
    deterministic (the penalty is reset), so the two agree to round-off.
    """
    design = IndenterDesign(pin_diameter_mm=1.55, pin_length_mm=1.15, tip=CornerTip(0.2))
    base = presets.tissue("indent-axisym")
    soft = base.with_parameter("skin.E_MPa", 0.5 * base.skin.E_MPa)
    m = AxisymIndentationModel(design, base)
    m.solve()
    assert m._surface is not None and not m._surface.folded(m.u)
    start = (m.u.copy(), m.converged_lam.copy(), m.descent_mm)

    cold_model = AxisymIndentationModel(design, soft, mesh=m.mesh)
    cold = cold_model.solve()
    assert not m._surface.folded(cold_model.u)

    warm = m.with_tissue(soft).solve_warm(start=base)
    assert not m._surface.folded(m.u)
    assert warm.indenter_force_N == pytest.approx(cold.indenter_force_N, rel=1e-9)

    # the fold it avoided
    m.u, m.converged_lam, m.descent_mm = start
    m.with_tissue(base)
    monkeypatch.setattr(AxisymIndentationModel, "check_unfolded", lambda self, u: None)
    folded = m.with_tissue(soft).solve_warm(start=base)
    assert m._surface.folded(m.u)
    assert folded.indenter_force_N / cold.indenter_force_N - 1 < -0.10


def test_a_folded_end_state_is_refused(coarse_model: AxisymIndentationModel) -> None:
    m = coarse_model
    curve = m._surface
    assert curve is not None
    p0 = curve.points(np.zeros(m.ndofs))
    m.check_unfolded(np.zeros(m.ndofs))
    u = np.zeros(m.ndofs)
    u[curve._ur[1]] = -1.5 * p0[1, 0]
    with pytest.raises(FoldedState, match="folded over itself"):
        m.check_unfolded(u)
