"""Coulomb friction on the stiffness meter's pin and plate on the 3D forearm
(docs/model.md, Friction): the short coarse quarter forearm (``forearm-short`` cut to 60
mm, ``--mesh coarse``, 10,206 DOFs) with the ``indent-axisym`` tissue.

The default suite presses the pin alone 0.15 mm in (before the plate lands): friction
stiffens the pin as it stiffens the bonded punch, finite mu between the frictionless and
the full-stick pin. The slow test loads to the protocol's total force, where the plate's
friction holds the skin and the pin reads less (mu = 0.5 and 0.9: full stick does not
converge where the plate lands). Figures: docs/validation.md, Friction on
the 3D meter.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.physics.indentation import IndentationResult, replace_settings
from tissuebench.physics.indentation import forearm3d as fi
from tissuebench.physics.solver.contact import device_of

SHORT = dataclasses.replace(presets.forearm("forearm-short"), length_mm=60.0)
STICK_MU = 1e3
PIN_DESCENT_MM = 0.15  # the pin alone (length 1 mm): the plate has not landed


def meter(mu: float, mesh: Any = None, **changes: Any) -> fi.ForearmIndentationModel:
    settings = replace_settings(fi.FOREARM_INDENT_SETTINGS, contact__friction=mu, **changes)
    return fi.ForearmIndentationModel(presets.device("stiffness-meter"),
                                      presets.tissue("indent-axisym"), SHORT, settings,
                                      fi.FOREARM_INDENT_MESHES["coarse"], mesh=mesh)


@pytest.fixture(scope="module")
def pressed() -> dict[float, tuple[fi.ForearmIndentationModel, IndentationResult]]:
    """The pin pressed in by :data:`PIN_DESCENT_MM` at mu = 0, 0.5 and full stick, one mesh
    (about 17 s in all)."""
    out = {}
    mesh = None
    for mu in (0.0, 0.5, STICK_MU):
        model = meter(mu, mesh)
        mesh = model.mesh
        out[mu] = (model, model.solve(descent_mm=PIN_DESCENT_MM))
    return out


@pytest.mark.fe
def test_finite_friction_lies_between_the_frictionless_and_the_full_stick_pin(
        pressed: dict[float, tuple[fi.ForearmIndentationModel, IndentationResult]]) -> None:
    """Measured pin forces 0.0106347 / 0.0109170 / 0.0110813 N at mu = 0 / 0.5 / stick
    (+2.7 % / +4.2 %); the pin carries all of it (no plate contact yet)."""
    forces = [pressed[mu][1].indenter_force_N for mu in (0.0, 0.5, STICK_MU)]
    assert forces[0] < forces[1] < forces[2]
    for _, r in pressed.values():
        assert r.plate_force_N == 0.0 and r.descent_mm == pytest.approx(PIN_DESCENT_MM)
    assert "friction" not in pressed[0.0][1].curve_rows[-1]
    assert all(row["friction"] == 0.5 for row in pressed[0.5][1].curve_rows)


@pytest.mark.fe
def test_the_3d_pin_traction_lies_in_the_cone_and_the_slip_frame_is_the_device(
        pressed: dict[float, tuple[fi.ForearmIndentationModel, IndentationResult]]) -> None:
    """The revolved profile's gap carries the device's displacement (the frame the slip is
    measured in, or friction is refused); the committed traction at the end state is
    tangential and inside the cone, on it where the skin slips; the skin's row of the
    layer peaks carries its largest value."""
    model, result = pressed[0.5]
    gap_fn = model._gap_fn(PIN_DESCENT_MM)
    assert np.array_equal(device_of(gap_fn), [0.0, 0.0, -PIN_DESCENT_MM])
    c = model.contact
    assert model.u is not None
    c.lam = model.converged_lam.copy()
    state = c.evaluate(model.u, gap_fn, False)
    t = np.linalg.norm(c.traction_hist, axis=1)
    assert np.all(t <= 0.5 * state.pressure * (1 + 1e-12) + 1e-15)
    assert np.all(np.abs(np.einsum("ni,ni->n", c.traction_hist, state.normal)) <= 1e-9 * t + 1e-15)
    # At mu = 0.5 the skin slips over the pin's tip; in full stick no point slips, and
    # some hold more than 0.5 times their pressure (measured up to 5 times, at the edge of
    # the contact).
    assert np.isclose(t, 0.5 * state.pressure, rtol=1e-9)[state.pressure > 0].any()
    stick_model, _ = pressed[STICK_MU]
    assert stick_model.u is not None
    stick_model.contact.lam = stick_model.converged_lam.copy()
    stuck = stick_model.contact.evaluate(stick_model.u, stick_model._gap_fn(PIN_DESCENT_MM),
                                         False)
    on = stuck.pressure > 0
    ratio = np.linalg.norm(stick_model.contact.traction_hist, axis=1)[on] / stuck.pressure[on]
    assert np.all(ratio < STICK_MU * (1 - 1e-9)) and ratio.max() > 0.5
    skin = next(row for row in result.layer_rows if row["layer"] == "skin")
    assert skin["max_tangential_traction_kPa"] == pytest.approx(t.max() * 1e3)
    assert 0 < skin["tangential_traction_r_mm"] < model.design.pin_radius_mm + 0.5


@pytest.mark.slow
@pytest.mark.fe
def test_the_3d_meter_reading_with_friction_at_the_protocol_force() -> None:
    """To the protocol's 3.93 N (descent steps to the end, regula falsi end point): the
    plate's friction holds the skin, so the pin reads less. Measured 0.342810 N
    frictionless, 0.336317 N at mu = 0.5 (-1.89 %; 364 Newton iterations, 117 s CPU),
    0.335792 N at mu = 0.9 (-2.05 %; 402, 118 s). Full stick (mu = 1000) does not reach the
    force: its load steps fall below the smallest where the plate lands (1.6 mm;
    docs/validation.md, Friction on the 3D meter), so mu = 0.9 is the upper end here."""
    plain = meter(0.0)
    frictionless = plain.solve()
    rough = meter(0.5, plain.mesh).solve()
    rougher = meter(0.9, plain.mesh).solve()
    assert rougher.indenter_force_N < rough.indenter_force_N < frictionless.indenter_force_N
    for r in (rough, rougher):
        assert r.total_force_N == pytest.approx(3.93, rel=1e-4)
        assert all(row["friction"] > 0 for row in r.curve_rows)
