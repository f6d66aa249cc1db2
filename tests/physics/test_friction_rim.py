"""Coulomb friction on the suction head's contact rim (docs/model.md, Friction).

The tests' small suction model (``tests.support.suction_fixtures``: the coarse quarter
forearm, one skin element, a 24 x 16 mm aperture) on a 60 mm segment (6,948 DOFs), 1 kPa
in one increment: the frictionless path untouched, friction lowering the rise between the
frictionless and the full-stick rim, the traction inside the cone and in the tangent
plane, the friction history committed per increment and checkpointed, the refusals.
Figures and tolerances: docs/validation.md, Friction on the suction rim.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError
from tissuebench.physics.solver.checkpoint import Checkpoint
from tissuebench.physics.solver.contact import RigidContact, device_of
from tissuebench.physics.solver.newton import NewtonSettings
from tissuebench.physics.suction import SuctionModel, SuctionResult, SuctionSettings, suction_model
from tests.support.suction_fixtures import SMALL_DESIGN, SMALL_FOREARM, small_settings

SHORT_FOREARM = dataclasses.replace(SMALL_FOREARM, length_mm=60.0)
STICK_MU = 1e3  # full stick: mu p far above any traction the rim needs


def rim_settings(mu: float, pressure_kPa: float = 1.0, **changes: Any) -> SuctionSettings:
    """The small model's settings (1 kPa in one increment, tight tolerances) with the rim's
    friction ``mu`` and the suction defaults' natural monotonicity test."""
    s = small_settings("contact", pressure_kPa)
    return dataclasses.replace(
        s, contact=dataclasses.replace(s.contact, friction=mu),
        newton=dataclasses.replace(s.newton, unsymmetric_merit="natural"), **changes)


def solve(mu: float, mesh: Any = None, **changes: Any) -> tuple[SuctionModel, SuctionResult]:
    model = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SHORT_FOREARM,
                          rim_settings(mu, **changes), mesh=mesh)
    return model, model.solve()


@pytest.fixture(scope="module")
def solved() -> dict[float, tuple[SuctionModel, SuctionResult]]:
    """The frictionless rim (its friction code made to fail if it ran), mu = 0.5 and full
    stick, on one mesh (3 + 6 + 6 s)."""
    with pytest.MonkeyPatch.context() as mp:
        def never(*args: Any, **kwargs: Any) -> None:
            raise AssertionError("the friction code ran with mu = 0")

        mp.setattr(RigidContact, "_friction", never)
        mp.setattr(RigidContact, "friction_history", never)
        plain = solve(0.0)
    mesh = plain[0].body.mesh
    return {0.0: plain, 0.5: solve(0.5, mesh), STICK_MU: solve(STICK_MU, mesh)}


@pytest.mark.fe
def test_zero_friction_is_the_frictionless_rim(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """With mu = 0 no friction code runs (the fixture makes it fail) and nothing about
    friction is added; the readings and iteration counts of the starting code were diffed
    bit for bit (docs/validation.md, Friction on the suction rim)."""
    model, result = solved[0.0]
    assert model.friction == 0.0 and model.settings == dataclasses.replace(
        model.settings, contact=dataclasses.replace(model.settings.contact, friction=0.0))
    assert "friction" not in result.curve.columns
    assert "max_tangential_traction_kPa" not in result.layers.columns
    assert not hasattr(model._gap_fn(0.1), "device_mm")  # the plain gap, as before


@pytest.mark.fe
def test_finite_friction_lies_between_the_frictionless_and_the_full_stick_rim(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """Friction resists the skin drawn in from under the rim: the rise falls, most in full
    stick. Measured (60 mm, 1 kPa): 0.192607 mm frictionless, 0.178603 mm at mu = 0.5
    (-7.3 %), 0.168473 mm in full stick (-12.5 %). Every row of the curve carries mu."""
    (_, plain), (model, rough) = solved[0.0], solved[0.5]
    assert solved[STICK_MU][1].rise_mm < rough.rise_mm < plain.rise_mm
    assert (rough.curve["friction"] == 0.5).all()
    # The path is the loading path: pre-compression, then the pressure increment(s).
    assert list(rough.curve.phase[:2]) == ["start", "precompression"]
    assert rough.curve.phase.iloc[-1] == "pressure"
    # The stability count of a frictional state (eigenvalues near zero): found stable.
    assert (rough.curve.negative_eigenvalues.iloc[1:] == 0).all()
    # The rim moves with its descent: the frame the slip is measured in.
    assert np.array_equal(device_of(model._gap_fn(0.2)), [0.0, 0.0, -0.2])


@pytest.mark.fe
def test_the_rim_traction_lies_in_the_cone_and_the_tangent_plane(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """At the reading the committed traction of every rim point is tangential and at most
    mu times its normal traction ``p |n|`` (``n`` the rim gap's gradient, not a unit
    vector at the rounded edges: 0.86 there), slipping points on the cone; the skin's row
    of the layer peaks carries the largest traction and pressure."""
    model, result = solved[0.5]
    c = model.contact
    assert c is not None and model.u is not None and model.converged_lam is not None
    c.lam = model.converged_lam.copy()
    state = c.evaluate(model.u, model._gap_fn(model.descent_mm), False)
    # Committed at the reading: evaluated there again (no slip since) it is the same.
    assert np.allclose(state.traction, c.traction_hist, rtol=1e-9, atol=1e-15)
    t = np.linalg.norm(c.traction_hist, axis=1)
    length = np.linalg.norm(state.normal, axis=1)
    normal = 0.5 * state.pressure * length
    assert np.all(t <= normal * (1 + 1e-12) + 1e-15)
    assert np.all(np.abs(np.einsum("ni,ni->n", c.traction_hist, state.normal))
                  <= 1e-9 * t * length + 1e-15)
    slipping = (state.pressure > 0) & np.isclose(t, normal, rtol=1e-9)
    assert slipping.any()  # the cone is reached somewhere
    skin = result.layers.set_index("layer").loc["skin"]
    assert skin["max_tangential_traction_kPa"] == pytest.approx(t.max() * 1e3)
    assert skin["max_contact_pressure_kPa"] == pytest.approx(state.pressure.max() * 1e3)
    assert skin["max_tangential_traction_kPa"] > 0
    others = result.layers.set_index("layer").loc[["adipose", "muscle"]]
    assert others["max_tangential_traction_kPa"].isna().all()


@pytest.mark.fe
def test_the_rim_friction_tangent_matches_finite_differences(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """The unsymmetric tangent of the rim's friction, with the rim gap's non-unit normal
    and its curvature, against central differences of the contact force, at the reading
    with anchors moved so that rim points stick and slip."""
    model, _ = solved[0.5]
    c = model.contact
    assert c is not None and model.u is not None and model.converged_lam is not None
    history = c.friction_history()
    try:
        gap_fn = model._gap_fn(model.descent_mm)
        c.lam = model.converged_lam.copy()
        rng = np.random.default_rng(3)
        c.anchor = history[0] + rng.standard_normal(history[0].shape) * 10 ** rng.uniform(
            -5, -3, (len(history[0]), 1))
        state = c.evaluate(model.u, gap_fn, True)
        assert state.traction is not None and state.tangent is not None
        t = np.linalg.norm(state.traction, axis=1)
        cone = 0.5 * state.pressure * np.linalg.norm(state.normal, axis=1)
        pressed = state.pressure > 0
        slip = pressed & np.isclose(t, cone, rtol=1e-12)
        assert slip.sum() >= 2 and (pressed & ~slip).sum() >= 2
        v = rng.standard_normal(model.ndofs) * 1e-3
        h = 1e-5
        fd = (c.evaluate(model.u + h * v, gap_fn, False).residual
              - c.evaluate(model.u - h * v, gap_fn, False).residual) / (2 * h)
        an = state.tangent @ v
        # Measured 8e-8 with 4 slipping and 3 sticking points (h 1e-5 mm; 1e-6 at 1e-6
        # mm, 1.5e-5 at 1e-7 mm: round-off), as the axisymmetric model's 1.2e-7.
        assert np.linalg.norm(fd - an) <= 1e-5 * np.linalg.norm(an)
    finally:
        c.set_friction_history(history)


@pytest.mark.fe
def test_local_sensitivities_of_a_frictional_rim_are_refused(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    from tissuebench.physics.sensitivity.suction import suction_local_sensitivities

    with pytest.raises(ValueError, match="friction = 0.5: local sensitivities"):
        suction_local_sensitivities(solved[0.5][0], ["skin.E_MPa"])


class _Killed(Exception):
    """Stands for a kill between two increments (the checkpoint is already on disk)."""


@pytest.mark.fe
def test_a_killed_frictional_solve_resumes_with_its_friction_history(
        tmp_path: Path, solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """mu = 0.5, killed once the rim is pressed on (its friction holding the skin): the
    resumed solve restores the committed slip origin and tractions with the state and ends
    bit for bit where the uninterrupted one ends (without them its increment would start
    from the unloaded history and end elsewhere)."""
    mesh = solved[0.0][0].body.mesh
    whole = solved[0.5][1]
    checkpoint = Checkpoint(tmp_path / "ck.npz", tag="test")

    def kill_when_sealed(row: dict[str, float]) -> None:
        if row["phase"] == "precompression":
            raise _Killed

    model = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SHORT_FOREARM,
                          rim_settings(0.5), mesh=mesh)
    with pytest.raises(_Killed):
        model.solve(progress=kill_when_sealed, checkpoint=checkpoint)
    assert model.contact is not None and np.any(model.contact.traction_hist)
    resumed = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SHORT_FOREARM,
                            rim_settings(0.5), mesh=mesh).solve(checkpoint=checkpoint)
    assert resumed.stats["resumed_rows"] == 2  # start, pre-compression
    assert resumed.rise_mm == whole.rise_mm
    assert list(resumed.curve.rise_mm) == list(whole.curve.rise_mm)
    assert resumed.stats["newton_iterations"] == whole.stats["newton_iterations"]


@pytest.mark.fe
def test_each_frictional_increment_is_committed_and_the_rise_moves_little(
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """The fast form of :func:`test_the_frictional_rise_converges_in_the_pressure_increment`:
    1 kPa in two increments at mu = 0.5, each committed (the second starts from the
    first's slip origin). Measured 0.178182 mm against one increment's 0.178603 mm (-0.24
    %; four increments 0.178407 mm): at 1 kPa seven rim points carry the load and each
    one's stick or slip moves the rise, hence 0.5 %; at 13.3 kPa in increments of 10 % a
    halving moves it 0.006 % (docs/validation.md, Friction on the suction rim)."""
    _, halves = solve(0.5, solved[0.0][0].body.mesh, first_step=0.5, max_step=0.5)
    assert list(halves.curve.pressure_kPa[halves.curve.phase == "pressure"]) == [0.5, 1.0]
    assert halves.rise_mm == pytest.approx(solved[0.5][1].rise_mm, rel=5e-3)


@pytest.mark.parametrize("changes, allowed", [
    ({"rim": "slide"}, "rim = 'slide'"), ({"rim": "bonded"}, "rim = 'bonded'"),
    ({"rim": "none"}, "rim = 'none'"), ({"stepping": "direct"}, "stepping = 'direct'"),
])
def test_friction_is_refused_off_the_contact_rim_and_the_loading_path(
        changes: dict[str, str], allowed: str) -> None:
    with pytest.raises(DesignError) as exc:
        SuctionSettings(contact=dataclasses.replace(SuctionSettings().contact, friction=0.3),
                        **changes)  # type: ignore[arg-type]
    assert exc.value.field == "friction" and allowed in str(exc.value)
    assert "\n" not in str(exc.value)
    assert SuctionSettings(**changes).contact.friction == 0.0  # type: ignore[arg-type]


def test_the_suction_defaults_take_the_natural_test_for_frictional_steps() -> None:
    """Frictional Newton steps on the 3D suction model are accepted by the natural
    monotonicity test (the residual-norm test stalled its increments: docs/validation.md,
    Friction on the suction rim); the frictionless solves never use it."""
    assert SuctionSettings().newton.unsymmetric_merit == "natural"
    assert NewtonSettings().unsymmetric_merit == "residual"
    with pytest.raises(DesignError, match="unsymmetric_merit"):
        NewtonSettings(unsymmetric_merit="armijo")


@pytest.mark.slow
@pytest.mark.fe
def test_the_frictional_rise_converges_in_the_pressure_increment() -> None:
    """The tests' small model (120 mm, 10,206 DOFs) to 13.3 kPa at mu = 0.5, the pressure
    in fixed increments of 10 %, 5 % and 2.5 % of the target (about 3 min). Measured rise
    1.6117407 / 1.6116445 / 1.6115783 mm: -0.0060 % and -0.0041 % a halving (the rise
    from the seal -0.0054 % / -0.0037 %), so 0.02 % a halving bounds it with room; the
    frictionless rise is 1.714888 mm (docs/validation.md, Friction on the suction rim)."""
    rises = []
    mesh = None
    for step in (0.1, 0.05, 0.025):
        model = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SMALL_FOREARM,
                              rim_settings(0.5, 13.3, first_step=step, max_step=step,
                                           precompression_steps=2), mesh=mesh)
        mesh = model.body.mesh
        result = model.solve()
        assert result.stats["increments"] == round(1 / step)
        rises.append(result.rise_mm)
    changes = [abs(b / a - 1) for a, b in zip(rises, rises[1:])]
    assert all(c < 2e-4 for c in changes)


def _soft_short_model(mu: float) -> SuctionModel:
    """The branch-switching case of ``tests/physics/test_suction.py`` (a 40 mm half
    forearm, 8,643 DOFs, a 16 x 12 mm head, a quarter of the adipose modulus, 6 kPa in one
    increment), whose frictionless state is a saddle (the skin under the rim sliding
    sideways over the adipose), with the rim's friction ``mu``."""
    from tissuebench.designspace.suction import SuctionHeadDesign

    base = SuctionSettings()
    sizes = dataclasses.replace(base.mesh, h_fine_mm=4.0, h_far_mm=40.0, far_shell_min_mm=40.0)
    settings = SuctionSettings(mesh=sizes, pressure_MPa=6e-3, symmetry="half",
                               mesh_scale_semi_minor_mm=None, first_step=1.0, max_step=1.0,
                               precompression_steps=1, intorder=5,
                               contact=dataclasses.replace(base.contact, friction=mu))
    tissue = presets.tissue("suction-3d")
    soft = tissue.with_parameter("adipose.E_MPa", 0.25 * tissue.adipose.E_MPa)
    return suction_model(SuctionHeadDesign(major_axis_mm=16.0, minor_axis_mm=12.0), soft,
                         dataclasses.replace(SMALL_FOREARM, length_mm=40.0), settings)


@pytest.mark.fe
def test_the_frictional_stability_count_finds_the_frictionless_saddle() -> None:
    """The count that stands in for the inertia with friction (eigenvalues of negative real
    part among the 6 nearest zero, by Arnoldi on the LU) agrees with PARDISO's inertia at
    the frictionless saddle, where both are defined: one negative eigenvalue (measured
    -2.3e-4 N/mm against a mean diagonal of about 20 N/mm). About 5 s."""
    from tests.support.solver import require_pardiso
    from tissuebench.physics.suction import stability

    require_pardiso()
    model = _soft_short_model(0.0)
    counts: list[tuple[int, int]] = []
    switch = model.restabilise

    def recorded(u: np.ndarray, descent: float, pressure: float, count: int,
                 stats: Any) -> Any:
        counts.append((count, stability.frictional_unstable_count(model, u, descent,
                                                                  pressure)))
        return switch(u, descent, pressure, count, stats)

    model.restabilise = recorded  # type: ignore[method-assign]
    model.solve()
    assert counts == [(1, 1)]


@pytest.mark.fe
def test_friction_on_the_rim_holds_the_skin_against_the_sideways_slide() -> None:
    """With mu = 0.05 the same load's state is stable: no eigenvalue of negative real part
    near zero, no branch switch (measured the lowest +2.8e-4 N/mm against the saddle's
    -2.3e-4; rise 0.503238 mm against the saddle's 0.50299 mm). About 9 s. A frictional
    state found unstable would end the solve as a typed failure, the stepping having no
    switch for it (:func:`test_an_unstable_frictional_state_is_a_typed_failure`)."""
    result = _soft_short_model(0.05).solve()
    assert (result.curve.negative_eigenvalues.iloc[1:] == 0).all()
    assert result.curve.branch_switch.sum() == 0


@pytest.mark.fe
def test_an_unstable_frictional_state_is_a_typed_failure(
        monkeypatch: pytest.MonkeyPatch,
        solved: dict[float, tuple[SuctionModel, SuctionResult]]) -> None:
    """Where the count finds a negative eigenvalue at a frictional state (made to here),
    the solve stops with ``UnstableEquilibrium`` carrying the last stable load: no branch
    switch is tried (it descends a potential friction has not)."""
    from tissuebench.physics.solver.errors import UnstableEquilibrium
    from tissuebench.physics.suction import stability

    monkeypatch.setattr(stability, "frictional_unstable_count",
                        lambda model, u, descent, pressure: int(pressure > 0))
    model = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SHORT_FOREARM,
                          rim_settings(0.5), mesh=solved[0.0][0].body.mesh)
    monkeypatch.setattr(model, "restabilise", lambda *a: pytest.fail("switched"))
    with pytest.raises(UnstableEquilibrium, match="no branch switching") as exc:
        model.solve()
    assert exc.value.negative_eigenvalues == 1 and exc.value.last_converged_load == 0.0
