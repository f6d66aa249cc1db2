"""Friction against closed forms and its solver contracts (docs/model.md, Friction).

Full stick under a rigid flat punch (radius a, edge fillet 2 % of a, as the frictionless
punch check of ``test_indentation_validation``) on the 36 x 100 mm "half-space" block,
nu = 0.2, against Mossakovskii's bonded punch; finite mu between the frictionless and
the full-stick limits; the frictionless code path unchanged; the as-built meter's
reading converging in the step size. Tolerances: docs/validation.md, Friction.
"""

from __future__ import annotations

import math

import pytest

from tissuebench.designspace import presets
from tissuebench.designspace.tissue import Layer, TissueStack
from tissuebench.meshing.axisym import AxisymMeshSizes, build_axisym_mesh
from tissuebench.meshing.profile import flat_punch_profile
from tissuebench.physics.indentation import (
    MESH_LEVELS, AxisymIndentationModel, IndentationResult, IndentationSettings,
    replace_settings, settings_with_mesh,
)

NU = 0.2  # compressible: the bonded punch is 5.1 % stiffer (0.9 % at the project's 0.4)
PUNCH_A_MM, PUNCH_D_MM, PUNCH_EDGE_MM = 1.0, 0.01, 0.02
STICK_MU = 1e3  # full stick: mu p far above any tangential traction the punch needs


def bonded_punch_factor(nu: float) -> float:
    """F_bonded / F_frictionless of a rigid flat punch on a half-space, fully adhered:
    ``(1 - nu) ln(3 - 4 nu) / (1 - 2 nu)`` (Mossakovskii 1954; Spence 1968); 1 at
    nu = 1/2, where the normal and tangential problems uncouple."""
    return (1 - nu) * math.log(3 - 4 * nu) / (1 - 2 * nu)


def sneddon_force_N(a_mm: float, d_mm: float, nu: float, E_MPa: float = 1.0) -> float:
    """Frictionless rigid flat punch on a half-space: ``F = 2 a E d / (1 - nu^2)``, N."""
    return 2.0 * a_mm * E_MPa / (1 - nu ** 2) * d_mm


def solve_punch(mu: float, h_fine_mm: float = 0.05) -> IndentationResult:
    stack = TissueStack(Layer(2.0, 1.0, NU), Layer(4.0, 1.0, NU), Layer(30.0, 1.0, NU),
                        name="homogeneous")
    sizes = AxisymMeshSizes(h_fine_mm=h_fine_mm, h_contact_mm=max(h_fine_mm, 0.2),
                            h_far_mm=10.0, block_radius_mm=100.0, fine_radius_mm=0.5)
    mesh = build_axisym_mesh(stack, sizes, PUNCH_A_MM, PUNCH_A_MM + 0.5)
    settings = replace_settings(
        IndentationSettings(mesh=sizes, first_step_mm=PUNCH_D_MM / 4,
                            max_step_mm=PUNCH_D_MM / 2, contact_margin_mm=0.5),
        contact__gap_tol_mm=1e-5, contact__friction=mu)
    model = AxisymIndentationModel(None, stack, settings, mesh,
                                   profile=flat_punch_profile(PUNCH_A_MM, PUNCH_EDGE_MM))
    return model.solve(descent_mm=PUNCH_D_MM)


def test_bonded_punch_factor_limits() -> None:
    assert bonded_punch_factor(0.5 - 1e-9) == pytest.approx(1.0, abs=1e-6)
    assert bonded_punch_factor(1e-12) == pytest.approx(math.log(3.0), rel=1e-9)
    assert bonded_punch_factor(0.2) == pytest.approx(1.0513, abs=1e-4)


@pytest.fixture(scope="module")
def punch() -> dict[float, float]:
    """Total force (N) of the punch at mu = 0, 0.1, 0.3 and full stick."""
    return {mu: solve_punch(mu).total_force_N for mu in (0.0, 0.1, 0.3, STICK_MU)}


@pytest.mark.fe
def test_full_stick_punch_is_mossakovskii(punch: dict[float, float]) -> None:
    F0 = sneddon_force_N(PUNCH_A_MM, PUNCH_D_MM, NU)
    # Against the bonded punch: measured +1.3 % at h 0.05 (+1.2 % at 0.1, +0.4 % at
    # 0.025), the same excess as the frictionless punch's over Sneddon on this block
    # (+1.3 %: its finite thickness less the fillet).
    assert punch[STICK_MU] / (F0 * bonded_punch_factor(NU)) == pytest.approx(1.0, abs=0.03)
    # Stick over frictionless on the same mesh, where the block's and the fillet's
    # errors cancel: measured 1.0517 against 1.0513 (h 0.1: 1.0412, h 0.025: 1.0530).
    assert punch[STICK_MU] / punch[0.0] == pytest.approx(bonded_punch_factor(NU), rel=0.005)


@pytest.mark.fe
def test_finite_friction_lies_between_the_limits(punch: dict[float, float]) -> None:
    # Measured F / F_Sneddon: 1.0128, 1.0271, 1.0511, 1.0651 at mu = 0, 0.1, 0.3, stick.
    forces = [punch[mu] for mu in (0.0, 0.1, 0.3, STICK_MU)]
    assert all(a < b for a, b in zip(forces, forces[1:]))


def _coarse_meter(**changes: object) -> AxisymIndentationModel:
    settings = settings_with_mesh(MESH_LEVELS["coarse"], replace_settings(
        IndentationSettings(force_jump_fraction=None), **changes))
    return AxisymIndentationModel(presets.device("stiffness-meter"),
                                  presets.tissue("indent-axisym"), settings)


@pytest.mark.fe
def test_zero_friction_is_the_frictionless_solve_to_the_last_digit() -> None:
    plain = _coarse_meter().solve()
    zero = _coarse_meter(contact__friction=0.0).solve()
    assert zero.indenter_force_N == plain.indenter_force_N
    assert zero.curve_rows == plain.curve_rows
    assert zero.stats["newton_iterations"] == plain.stats["newton_iterations"]
    assert "friction" not in zero.curve_rows[-1]


@pytest.mark.fe
def test_friction_reading_follows_the_path_and_converges_in_the_step() -> None:
    mu = 0.5
    base = _coarse_meter(contact__friction=mu, force_jump_fraction=1e-4)
    r = base.solve()
    # No force jump with friction: the jump setting is ignored, descent steps to the end.
    assert r.stats["steps"] > 3 and all(row["friction"] == mu for row in r.curve_rows)
    halved = _coarse_meter(contact__friction=mu, max_step_mm=0.5, touchdown_mm=0.15).solve()
    # Halving the steps: measured 0 % (the same 12 steps; docs/validation.md, Friction,
    # Step convergence: at most 0.08 % a halving over four, at mu 0.1, 0.5 and 0.9).
    assert halved.indenter_force_N == pytest.approx(r.indenter_force_N, rel=1e-3)
    # Two halvings at mu = 0.9: +0.18 % with the stick penalty at the normal one (the
    # drift of docs/validation.md, Friction, Stick penalty), measured -0.001 % now.
    rough = [_coarse_meter(contact__friction=0.9, max_step_mm=f, touchdown_mm=0.3 * f).solve()
             for f in (1.0, 0.25)]
    assert rough[1].indenter_force_N == pytest.approx(rough[0].indenter_force_N, rel=1e-3)
    frictionless = _coarse_meter().solve()
    # The plate's friction holds the skin: the pin reads less (measured -3.6 %).
    assert r.indenter_force_N < frictionless.indenter_force_N


@pytest.mark.fe
def test_local_sensitivities_of_a_frictional_reading_are_refused() -> None:
    """The local derivative holds the stick history fixed, so for a path-dependent reading
    it is not the derivative of the reading: refused with the friction named, where a
    number would be silently wrong (the finite metric re-solves along each path)."""
    from tissuebench.physics.sensitivity import indentation_local_sensitivities

    model = _coarse_meter(contact__friction=0.5)
    model.solve()
    with pytest.raises(ValueError, match="friction = 0.5: local sensitivities"):
        indentation_local_sensitivities(model, ["skin.E_MPa"])
