"""``physics.therapy.protocol``: the presets' phases and times, the timeline's conditions,
one-line refusals of bad fields; the visco law as an effective stress (its tangent)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tissuebench.designspace.errors import DesignError
from tissuebench.physics.poro.laws import ViscoNeoHookean
from tissuebench.physics.solver.materials import c10_d1, neo_hookean
from tissuebench.physics.therapy.protocol import (
    CONTINUOUS, CYCLIC, LIFT_FRACTION, Protocol, protocol,
)
from tests.support.finite_differences import fd_dF


def test_cyclic_preset_phases_and_times() -> None:
    tl = CYCLIC.timeline(0.2, 2.0)
    names = [s.phase for s in tl.segments]
    assert names[0] == "seal" and names[-1] == "relaxation"
    assert names.count("ramp") == 5 and names.count("release") == 5
    assert names.count("move") == 4 and "travel" not in names
    ramps = [s for s in tl.segments if s.phase == "ramp"]
    # Ramp 1 s, release 0.01 s, 1 s dwell: a pressurisation every 2.01 s after the seal.
    np.testing.assert_allclose([s.t0_s for s in ramps], 1.0 + 2.01 * np.arange(5))
    assert all(s.t1_s - s.t0_s == pytest.approx(1.0) for s in ramps)
    rel = [s for s in tl.segments if s.phase == "release"]
    assert all(s.t1_s - s.t0_s == pytest.approx(0.01) for s in rel)
    moves = [s for s in tl.segments if s.phase == "move"]
    assert [s.y1_mm - s.y0_mm for s in moves] == [10.0] * 4
    assert tl.y_head_mm(0.0) == -20.0 and tl.y_head_mm(tl.end_s) == 20.0
    assert CYCLIC.total_travel_mm == 40.0 and CYCLIC.treatment_s == pytest.approx(9.05)
    # Full pressure at the end of each ramp, none during the dwell, the rim lifted there.
    assert tl.pressure_MPa(ramps[2].t1_s) == pytest.approx(13.3e-3)
    assert tl.pressure_MPa(ramps[2].t0_s + 0.5) == pytest.approx(0.5 * 13.3e-3)
    mid = 0.5 * (moves[0].t0_s + moves[0].t1_s)
    assert tl.pressure_MPa(mid) == 0.0 and tl.descent_mm(mid) == -2.0
    assert tl.y_head_mm(mid) == pytest.approx(-15.0)
    assert moves[0].t0_s - rel[0].t1_s == pytest.approx(LIFT_FRACTION * 1.0)
    assert tl.descent_mm(ramps[1].t0_s) == pytest.approx(0.2)


def test_continuous_preset_phases_and_times() -> None:
    tl = CONTINUOUS.timeline(1.2, 2.0)
    assert [s.phase for s in tl.segments] == ["seal", "ramp", "travel", "release",
                                              "relaxation"]
    seal, ramp, travel, release, relax = tl.segments
    assert (ramp.t0_s, ramp.t1_s, travel.t1_s, release.t1_s) == pytest.approx(
        (1.0, 2.0, 6.0, 6.01))
    assert (travel.y0_mm, travel.y1_mm) == (-20.0, 20.0)
    assert tl.y_head_mm(4.0) == pytest.approx(0.0)  # 10 mm/s
    assert tl.pressure_MPa(4.0) == pytest.approx(13.3e-3)
    assert tl.descent_mm(4.0) == pytest.approx(1.2)
    assert relax.t1_s - relax.t0_s == CONTINUOUS.relaxation_s
    assert CONTINUOUS.treatment_s == pytest.approx(5.01)


def test_instants_land_on_every_phase_end() -> None:
    tl = CYCLIC.timeline(0.2, 2.0)
    steps = {"seal": 2, "ramp": 4, "travel": 1, "release": 2, "lift": 1, "move": 1,
             "reseal": 1, "relaxation": 10}
    t = np.asarray(tl.instants(steps, 0.01, 1.0))
    assert np.all(np.diff(t) > 0)
    for s in tl.segments:
        assert np.min(np.abs(t - s.t1_s)) < 1e-12
    moves = [s for s in tl.segments if s.phase == "move"][0]
    inside = t[(t > moves.t0_s + 1e-12) & (t <= moves.t1_s + 1e-12)]
    assert inside.size == 10  # 10 mm in steps of at most 1 mm


@pytest.mark.parametrize("field, value", [
    ("pressure_kPa", 0.0), ("pressure_kPa", 200.0), ("count", 0), ("count", 2.5),
    ("count", True), ("ramp_s", -1.0), ("release_s", 0.0), ("dwell_s", float("nan")),
    ("step_mm", -1.0), ("travel_mm", 500.0), ("speed_mm_per_s", 0.0),
    ("relaxation_s", 0.0), ("seal_s", 1e9),
])
def test_bad_protocol_fields_are_refused_in_one_line(field: str, value: object) -> None:
    with pytest.raises(DesignError) as exc:
        dataclasses.replace(CYCLIC, **{field: value})
    assert exc.value.field == field
    assert "\n" not in str(exc.value) and field in str(exc.value)


def test_total_travel_is_bounded_and_presets_are_named() -> None:
    with pytest.raises(DesignError) as exc:
        Protocol(count=30, step_mm=10.0)
    assert exc.value.field == "travel_mm" and "\n" not in str(exc.value)
    with pytest.raises(DesignError) as exc:
        protocol("pulsed")
    assert exc.value.field == "protocol"
    with pytest.raises(DesignError) as exc:
        protocol("cyclic", speed=3.0)
    assert exc.value.field == "speed"
    assert protocol("cyclic", pressure_kPa=10.0).pressure_MPa == pytest.approx(0.01)


def test_visco_effective_stress_tangent_and_history() -> None:
    law = ViscoNeoHookean(0.84e-3, 0.4, 0.39, 700.0)
    rng = np.random.default_rng(3)
    F0 = np.eye(3) + 0.05 * rng.standard_normal((4, 3, 3))
    F1 = F0 + 0.03 * rng.standard_normal((4, 3, 3))
    x = np.zeros((3, 4))
    _, _, h = law(F0, x, np.zeros((4, 18)), 0.0)
    assert h.shape == (4, 18)
    P, A, h1 = law(F1, x, h, 50.0)
    A_fd = fd_dF(lambda G: law(G, x, h, 50.0)[0], F1, 1e-7)
    np.testing.assert_allclose(A, A_fd, atol=1e-8 * np.abs(A).max())
    # The first step from rest (dt = 0) is the instantaneous neo-Hookean law.
    C10, D1 = c10_d1(0.84e-3, 0.4)
    P0, _, _ = law(F0, x, np.zeros((4, 18)), 0.0)
    np.testing.assert_allclose(P0, neo_hookean(F0, C10, D1)[1], rtol=1e-10, atol=1e-16)
    # Held for t >> tau1 the shear has relaxed by g1: the stress falls.
    P_late, _, _ = law(F1, x, h1, 1e7)
    assert np.all(np.abs(P_late - P).max(axis=(1, 2)) > 0)
    with pytest.raises(DesignError):
        ViscoNeoHookean(0.84e-3, 0.4, 1.0, 700.0)
