"""``physics.therapy``: the moving head's tangent and translation, the mass balance of the
drained faces, resume after a killed run, and a whole short protocol (slow), on a tiny
forearm (a 14 x 10 mm head, 2 mm of travel, 7 mm elements: ~4.5k DOFs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.meshing.forearm3d import ForearmMeshSizes
from tissuebench.meshing.tagged import SKIN
from tissuebench.physics.poro.formulation import StepData
from tissuebench.physics.solver.checkpoint import Checkpoint
from tissuebench.physics.therapy import Protocol, TherapyModel, TherapySettings, run_protocol
from tissuebench.physics.therapy.run import COLUMNS, cpu_by_phase

pytestmark = pytest.mark.fe

TINY_SIZES = ForearmMeshSizes(h_fine_mm=7.0, h_far_mm=20.0, margin_mm=1.0, grading=1.5,
                              skin_elements=1, adipose_elements=1, layer_aspect=25.0,
                              far_shell_min_mm=20.0, circle_elements=6)
ONE_STEP = {"seal": 1, "ramp": 1, "travel": 1, "release": 1, "lift": 1, "move": 1,
            "reseal": 1, "relaxation": 2}
SHORT = Protocol(name="short", pressure_kPa=5.0, count=1, ramp_s=0.2, release_s=0.01,
                 relaxation_s=0.5, seal_s=0.2)
"""One small pressurisation: 5 steps (seal, ramp, release, two of relaxation)."""


@pytest.fixture(scope="module")
def model() -> TherapyModel:
    design = SuctionHeadDesign(major_axis_mm=14.0, minor_axis_mm=10.0, rim_width_mm=2.0)
    settings = TherapySettings(mesh=TINY_SIZES, max_travel_mm=2.0, end_margin_mm=4.0,
                               intorder=2, steps=ONE_STEP, travel_step_mm=2.0)
    return TherapyModel(design, settings=settings)


@pytest.fixture(scope="module")
def short_run(model: TherapyModel):  # type: ignore[no-untyped-def]
    states = []
    result = run_protocol(model, SHORT, on_state=lambda st, row: states.append(st))
    return result, states


def _head_at(model: TherapyModel, y: float, p: float, d: float) -> None:
    model.head.y_head_mm = lambda t: y
    model.head.pressure_MPa = lambda t: p
    model.head.descent_mm = lambda t: d
    model.head._memo = None


def test_moving_head_tangent_matches_central_differences(model: TherapyModel) -> None:
    _head_at(model, 0.7, 0.01, 0.4)  # the rim pressed 0.4 mm in: points in contact
    rng = np.random.default_rng(5)
    n = model.kernel.ndofs_u
    u = 0.02 * rng.standard_normal(n)
    f, K = model.head(0.0, u)
    assert np.count_nonzero(model.head.contact_state(0.0, u).pressure) >= 5
    du = rng.standard_normal(n)
    h = 1e-6
    fd = (model.head(0.0, u + h * du)[0] - model.head(0.0, u - h * du)[0]) / (2 * h)
    err = np.linalg.norm(K @ du - fd) / np.linalg.norm(fd)
    # Measured 1.9e-9 (h 1e-6; 2.8e-10 at h 1e-5): docs/validation.md, Therapy model.
    assert err < 1e-6


def test_the_load_and_the_rim_move_with_the_head(model: TherapyModel) -> None:
    X = model.kernel.basis.doflocs  # (3, ndofs_u): each DOF's node position
    b = model.kernel.basis
    z_dofs = np.concatenate([b.nodal_dofs[2], b.edge_dofs[2]])  # the z-components
    totals, centres = [], []
    for y in (-1.0, 0.0, 1.0):
        fz = model.head.unit_load(y)[z_dofs]
        totals.append(fz.sum())
        centres.append(float(np.sum(fz * X[1, z_dofs]) / np.sum(fz)))
    # The resultant of a unit cap pressure over the half ellipse, pi a b / 3 (on the
    # plan area; the facets are nearly flat under the 5 mm half-width on the 40.9 mm
    # arm), and its centre at the head's: measured within 3.1 % and 0.074 mm on the 7 mm
    # facets (docs/validation.md, Therapy model).
    np.testing.assert_allclose(totals, np.pi * 7.0 * 5.0 / 3.0, rtol=0.05)
    np.testing.assert_allclose(centres, [-1.0, 0.0, 1.0], atol=0.1)
    # The rim: a skin point's gap is that of the same point relative to the head.
    x = np.array([[0.0, 8.5, model.forearm.skin_radius_mm]])
    _head_at(model, 1.5, 0.0, 0.2)
    g_moved = model.head.gap_fn(0.0)(x + [0.0, 1.5, 0.0])[0]
    assert g_moved == pytest.approx(model.rim.gap(x, 0.2)[0], abs=1e-12)


def test_fluid_leaving_the_drained_faces_is_the_porous_volume_change(
        model: TherapyModel, short_run) -> None:  # type: ignore[no-untyped-def]
    result, states = short_run
    k = model.kernel
    drained = np.asarray(model.drained.dofs)
    x0 = np.zeros(k.ndofs)
    prev_x, prev_h = x0, k.initial_history()
    prev_t, drained_total = 0.0, [0.0]
    for st in states[1:]:
        step = StepData(st.t_s - prev_t, k.volume_ratio(prev_x), prev_h)
        R = k.assemble(st.x, step, tangent=False).residual
        drained_total.append(drained_total[-1] + float(R[drained].sum()))
        prev_x, prev_h, prev_t = st.x, st.history, st.t_s
    change = result.table["porous_volume_change_mm3"].to_numpy()
    assert np.abs(change).max() > 1e-3  # the suction does move fluid
    # Equal to the solver's tolerance on the pressure rows (rtol 1e-8 of the step's
    # volume-change and flux norms): measured 2.7e-11 mm^3 against a change of 0.36 mm^3
    # (docs/validation.md, Therapy model).
    np.testing.assert_allclose(drained_total, change, rtol=0, atol=1e-7)


def test_the_table_has_its_columns_and_phases(short_run) -> None:  # type: ignore[no-untyped-def]
    result, _ = short_run
    t = result.table
    assert tuple(t.columns) == COLUMNS
    assert list(dict.fromkeys(t["phase"])) == ["start", "seal", "ramp", "release",
                                               "relaxation"]
    sealed, peak = (t[np.isclose(t["t_s"], v)].iloc[0] for v in (0.2, 0.4))
    assert peak["pressure_kPa"] == pytest.approx(5.0) and sealed["rim_descent_mm"] == 0.2
    # The rim presses the skin down, the suction draws it up.
    assert peak["skin_rise_under_head_mm"] > 0 > sealed["skin_rise_under_head_mm"]
    assert peak["skin_pore_pressure_max_kPa"] > 0.0
    s = result.summary
    assert len(s["pore_pressure_end_of_pressurisation_kPa"]) == 1
    assert set(s["mean_velocity_y_mm_per_s"]) >= {"ramp", "release", "relaxation",
                                                  "treatment"}
    assert cpu_by_phase(t)["steps"].sum() == len(t)


def test_a_killed_run_resumes_to_the_same_table(  # type: ignore[no-untyped-def]
        model: TherapyModel, short_run, tmp_path: Path) -> None:
    whole, _ = short_run
    ck = Checkpoint(tmp_path / "therapy.npz")

    class Killed(Exception):
        pass

    def kill(st, row):  # type: ignore[no-untyped-def]
        if row["step"] == 3:
            raise Killed

    with pytest.raises(Killed):
        run_protocol(model, SHORT, checkpoint=ck, on_state=kill)
    seen = []
    resumed = run_protocol(model, SHORT, checkpoint=ck,
                           progress=lambda d: seen.append(d["t_s"]))
    assert resumed.resumed_from_s == pytest.approx(whole.table["t_s"].iloc[3])
    assert len(seen) == len(whole.table) - 4  # progress only for the new steps
    a = whole.table.drop(columns=["cpu_s"])
    b = resumed.table.drop(columns=["cpu_s"])
    assert list(a["t_s"]) == list(b["t_s"]) and list(a["phase"]) == list(b["phase"])
    np.testing.assert_allclose(b.select_dtypes("number").to_numpy(),
                               a.select_dtypes("number").to_numpy(), rtol=1e-9, atol=1e-12)
    assert not ck.path.exists()


@pytest.mark.slow
def test_two_pressurisations_move_the_rise_with_the_head(model: TherapyModel,
                                                         tmp_path: Path) -> None:
    protocol = Protocol(name="two", pressure_kPa=13.3, count=2, ramp_s=0.2, dwell_s=0.2,
                        step_mm=2.0, relaxation_s=1.0, seal_s=0.2)
    at_peak = {}
    ends = [0.4, 0.81]  # the end of each ramp (seal 0.2, ramp 0.2, release, dwell 0.2)

    def keep(st, row):  # type: ignore[no-untyped-def]
        for t in ends:
            if abs(st.t_s - t) < 1e-9:
                at_peak[t] = st.u_mm.copy()

    r = run_protocol(model, protocol, on_state=keep, fields_dir=tmp_path / "fields")
    y = np.linspace(-8.0, 8.0, 161)
    first = model.rise_profile(at_peak[ends[0]], y)
    second = model.rise_profile(at_peak[ends[1]], y)

    def centre(rise: np.ndarray) -> float:
        w = np.maximum(rise, 0.0)
        return float(np.sum(w * y) / np.sum(w))

    # The dome is centred on the head (-1 mm, then +1 mm) and keeps its shape.
    c1, c2 = centre(first), centre(second)
    assert c2 - c1 == pytest.approx(2.0, abs=0.5), (c1, c2)
    assert c1 == pytest.approx(-1.0, abs=0.5) and c2 == pytest.approx(1.0, abs=0.5)
    shifted = model.rise_profile(at_peak[ends[1]], y + 2.0)
    assert np.abs(shifted - first).max() < 0.25 * first.max()
    assert (tmp_path / "fields" / "therapy.pvd").exists() and len(r.fields) >= 4
    assert r.table["skin_pore_pressure_max_kPa"].max() > 0
    assert model.mesh.subdomains[SKIN].size > 0


def test_drainage_on_the_end_faces_of_skin_and_muscle_only(model: TherapyModel) -> None:
    from tissuebench.meshing.tagged import ADIPOSE, MUSCLE

    m, k = model.mesh.mesh, model.kernel
    # The adipose has no pressure unknowns of its own: only its interface vertices do.
    adipose_only = np.setdiff1d(np.unique(m.t[:, model.mesh.subdomains[ADIPOSE]]),
                                np.union1d(model.skin_vertices, model.muscle_vertices))
    assert adipose_only.size == 0 or k.pressure_dofs(adipose_only).size == 0
    drained = np.asarray(model.drained.dofs) - k.ndofs_u
    vertices = k.pressure_vertices[drained]
    half = 0.5 * model.forearm.length_mm
    np.testing.assert_allclose(np.abs(m.p[1, vertices]), half, atol=1e-9)
    porous = np.union1d(model.skin_vertices,
                        np.unique(m.t[:, model.mesh.subdomains[MUSCLE]]))
    assert np.all(np.isin(vertices, porous))
    ends = np.flatnonzero(np.isclose(np.abs(m.p[1]), half))
    assert set(vertices) == set(np.intersect1d(ends, k.pressure_vertices))


def test_the_mesh_is_deterministic_and_the_travel_bounded(model: TherapyModel) -> None:
    again = TherapyModel(model.design, settings=model.settings)
    np.testing.assert_array_equal(again.mesh.mesh.p, model.mesh.mesh.p)
    np.testing.assert_array_equal(again.mesh.mesh.t, model.mesh.mesh.t)
    assert model.mesh.info["symmetry"] == "half-x"
    assert model.mesh.mesh.p[0].min() == pytest.approx(0.0, abs=1e-9)
    assert model.forearm.length_mm == pytest.approx(2.0 + 2 * (7.0 + 2.0) + 2 * 4.0)
    from tissuebench.designspace.errors import DesignError

    with pytest.raises(DesignError) as exc:
        model.problem(Protocol(count=2, step_mm=3.0).timeline(0.2, 2.0))
    assert exc.value.field == "travel_mm" and "\n" not in str(exc.value)
