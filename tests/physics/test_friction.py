"""Coulomb friction in the rigid contact: the consistent tangent against finite differences
of the contact force (stick and slip points), the committed history, and the frictionless
identity (docs/model.md, Friction)."""

from __future__ import annotations

import numpy as np
import pytest

from tissuebench.designspace import presets
from tissuebench.meshing.axisym import AxisymMeshSizes
from tissuebench.physics.indentation import (
    AxisymIndentationModel, IndentationSettings, replace_settings,
)
from tests.physics.test_contact import _state as pressed_state

COARSE = replace_settings(IndentationSettings(), mesh=AxisymMeshSizes(
    h_fine_mm=0.2, h_contact_mm=1.0, h_far_mm=20.0), contact__friction=0.3)
DESCENT_MM = 1.2


@pytest.fixture(scope="module")
def model() -> AxisymIndentationModel:
    return AxisymIndentationModel(presets.device("stiffness-meter"), presets.tissue("indent-3d"),
                                  COARSE)


def _state(model: AxisymIndentationModel) -> np.ndarray:
    """A displacement pressing the surface on the pin and the plate, multipliers, and a
    committed history (anchors shifted, tangential tractions) giving stick and slip."""
    u = pressed_state(model, DESCENT_MM)  # the frictionless tangent test's state
    rng = np.random.default_rng(3)
    c = model.contact
    gap_fn = model._gap_fn(DESCENT_MM)
    y = c.positions(u) + np.array([0.0, DESCENT_MM])
    # Anchors 1 um to 0.2 mm from the current device-frame positions: the trial traction
    # (eps_t about 20 MPa/mm) falls inside the cone (mu p about 0.08 MPa) or outside it.
    c.anchor = y + rng.standard_normal(y.shape) * 10 ** rng.uniform(-3, -0.7, (len(y), 1))
    c.traction_hist = 1e-4 * rng.standard_normal(y.shape)
    state = c.evaluate(u, gap_fn, False)
    assert state.traction is not None
    return u


def _stick_and_slip(model: AxisymIndentationModel, u: np.ndarray) -> tuple[int, int]:
    c = model.contact
    st = c.evaluate(u, model._gap_fn(DESCENT_MM), False)
    assert st.traction is not None
    tn = np.linalg.norm(st.traction, axis=1)
    pressed = st.pressure > 0
    slip = pressed & np.isclose(tn, c.mu * st.pressure, rtol=1e-12)
    return int((pressed & ~slip).sum()), int(slip.sum())


def test_friction_tangent_matches_finite_differences(model: AxisymIndentationModel) -> None:
    u = _state(model)
    stick, slip = _stick_and_slip(model, u)
    assert stick > 5 and slip > 5  # both branches of the return mapping are checked
    gap_fn = model._gap_fn(DESCENT_MM)
    c = model.contact.evaluate(u, gap_fn, True)
    v = np.random.default_rng(0).standard_normal(model.ndofs) * 1e-3
    h = 1e-6
    fd = (model.contact.evaluate(u + h * v, gap_fn, False).residual
          - model.contact.evaluate(u - h * v, gap_fn, False).residual) / (2 * h)
    an = c.tangent @ v
    # Measured relative error 1.2e-7 with 70 stick and 15 slip points (central
    # differences at h = 1e-6 mm; about 2e-6 at 1e-7 mm: round-off).
    assert np.linalg.norm(fd - an) <= 1e-5 * np.linalg.norm(an)
    # The tangent is not symmetric any more.
    K = c.tangent
    assert abs(K - K.T).max() > 1e-3 * abs(K).max()


def test_friction_descent_derivative_matches_finite_differences(model: AxisymIndentationModel
                                                                ) -> None:
    u = _state(model)
    dR, _ = model.contact.descent_derivative(u, model._gap_fn(DESCENT_MM), axis=1)
    h = 1e-6
    rp = model.contact.evaluate(u, model._gap_fn(DESCENT_MM + h), False)
    rm = model.contact.evaluate(u, model._gap_fn(DESCENT_MM - h), False)
    fd = (rp.residual - rm.residual) / (2 * h)
    assert np.linalg.norm(fd - dR) <= 1e-5 * np.linalg.norm(dR)
    du = np.random.default_rng(1).standard_normal(model.ndofs) * 1e-3
    var = model.contact.force_variation(u, du, 0.5, model._gap_fn(DESCENT_MM), axis=1)
    fp = model.contact.evaluate(u + h * du, model._gap_fn(DESCENT_MM + 0.5 * h), False).force
    fm = model.contact.evaluate(u - h * du, model._gap_fn(DESCENT_MM - 0.5 * h), False).force
    fd_f = (fp - fm) / (2 * h)
    assert np.linalg.norm(fd_f - var) <= 1e-5 * np.linalg.norm(var)


def test_traction_lies_in_the_cone_and_the_tangent_plane(model: AxisymIndentationModel) -> None:
    u = _state(model)
    st = model.contact.evaluate(u, model._gap_fn(DESCENT_MM), False)
    assert st.traction is not None
    tn = np.linalg.norm(st.traction, axis=1)
    assert np.all(tn <= model.contact.mu * st.pressure * (1 + 1e-12) + 1e-300)
    assert np.abs(np.einsum("ni,ni->n", st.traction, st.normal)).max() <= 1e-12 * max(tn.max(), 1)


def test_commit_makes_the_converged_state_the_origin_of_the_slip(
        model: AxisymIndentationModel) -> None:
    u = _state(model)
    c = model.contact
    gap_fn = model._gap_fn(DESCENT_MM)
    st = c.evaluate(u, gap_fn, False)
    saved = c.friction_history()
    c.commit_friction(u, gap_fn, st)
    try:
        again = c.evaluate(u, gap_fn, False)
        # No slip since the commit: the trial traction is the committed one, kept (the
        # state is on the cone or inside it).
        assert again.traction is not None and st.traction is not None
        np.testing.assert_allclose(again.traction, st.traction, rtol=1e-12, atol=1e-16)
        c.reset_friction()
        np.testing.assert_array_equal(c.anchor, c.X)
        assert not c.traction_hist.any()
    finally:
        c.set_friction_history(saved)


def test_friction_without_the_device_displacement_is_refused(model: AxisymIndentationModel
                                                             ) -> None:
    u = _state(model)
    with pytest.raises(ValueError, match="device displacement"):
        model.contact.evaluate(u, lambda x: model._device_gap(x, DESCENT_MM), False)
