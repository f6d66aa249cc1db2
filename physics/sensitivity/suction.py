"""Local sensitivity ``d ln R / d ln p`` of the suction reading at a fixed pressure.

The reading ``R`` is the rise of the skin at the aperture centre at the full pressure
(``SuctionResult.rise_mm``), a linear functional of the displacement: ``R = c . u`` with
``c`` the probe's row (``SurfaceProbe``). At the converged state the residual
``r(u; p) = f_int(u; p) - P f_ext + r_rim(u) = 0`` holds on the free dofs. The pressure
``P`` is held, and so is the rim (its pre-compression descent, or the held / prescribed
rim nodes), so differentiating the equilibrium gives ``K u_p = -dr/d ln p`` with no
correction term for a load or a descent (unlike indentation at a fixed total force,
:func:`physics.sensitivity.indentation_local_sensitivities`), and ``d ln R / d ln p = c .
u_p / R``. ``dr/d ln p`` at fixed ``u`` is a central difference of the internal-force
vector over ``ln p +- rel_step`` (:func:`physics.sensitivity.residual_derivative`); the
load and the rim do not depend on the tissue.

The rise from the seal. The studies read ``R - R_s`` (``SuctionResult.suction_rise_mm``),
``R_s`` the rise at the sealed state (the rim lowered by its pre-compression, no
pressure; ``SuctionModel.sealed``), which is positive for every design under suction
where ``R`` itself can be negative. The sealed state is a converged equilibrium of its own
at the same held descent, so ``d R_s / d ln p = c . u_s,p`` is one more factorisation and
back-substitution there (with its own multipliers and penalties), and ``d ln (R - R_s) /
d ln p = (c . u_p - c . u_s,p) / (R - R_s)``. Without a lowered rim (``bonded``, ``none``,
or no pre-compression) the seal is the unloaded state, ``R_s = 0`` for every tissue.

The tangent. The suction load is a dead load (fixed direction ``n0``, per unit reference
area; ``physics.suction``), so it has no load stiffness and the full tangent is the
material tangent plus the rim's linearisation: symmetric. It is factorised once with the
project's :class:`~physics.solver.linsolve.SymmetricSolver` (PARDISO Cholesky, LDL^T if
indefinite, or SuperLU), reusing the model's symbolic analysis; each parameter then costs
one back-substitution. Per rim (``SuctionSettings.rim``):

* ``contact``: material plus contact tangent at the converged multipliers and active set,
  in the hard-contact limit (:func:`physics.sensitivity.hard_contact`) with the penalty
  :data:`SUCTION_HARD_CONTACT_FACTOR` times the solve's;
* ``slide``: the reduced tangent ``T^T K T`` on the slide rim's coordinates (exact
  bilateral constraint; ``u_p = T q_p``, the prescribed normal part does not move);
* ``bonded`` and ``none``: the material tangent on the free dofs.

Cost: one factorisation and a back-substitution per parameter, against two full solves
per parameter for a central difference (docs/performance.md, Suction local sensitivities).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tissuebench.physics.sensitivity.finite import check_parameter
from tissuebench.physics.sensitivity.local import LocalSensitivity, hard_contact, residual_derivative

SUCTION_HARD_CONTACT_FACTOR = 100.0
"""The sensitivity tangent's contact penalty relative to the solve's: the derivative of
the frictionless rim contact, not of its penalty regularisation. It matters: the solve's own penalty is off by up to 3.9 %; 100x is
within 0.08 % of the finite differences, and 1000x moves it by <= 0.04 % more. The solve's
gap tolerance does not bias these derivatives (the rim's active set is settled at either
tolerance). Measured: docs/validation.md, Suction local sensitivities."""


READINGS = ("rise", "suction_rise")
"""The readings :func:`suction_local_sensitivities` differentiates: ``rise`` (from the
undeformed skin, ``SuctionResult.rise_mm``) or ``suction_rise`` (from the sealed state,
``SuctionResult.suction_rise_mm``)."""


def suction_local_sensitivities(model: Any, names: Sequence[str], rel_step: float = 1e-4,
                                hard_factor: float = SUCTION_HARD_CONTACT_FACTOR,
                                reading: str = "rise") -> list[LocalSensitivity]:
    """Local sensitivities of a :class:`~physics.suction.SuctionModel` that has just solved
    to its target pressure (module docstring): one factorisation, one back-substitution
    per parameter (twice that for ``suction_rise`` with a lowered rim).

    Args:
        model: the solved suction model (its ``u``, ``converged_lam``, ``descent_mm``, and
            for ``suction_rise`` its ``sealed`` state).
        names: dotted tissue parameters (``physics.sensitivity.applicable_parameters``).
        rel_step: step in ``ln p`` of the internal-force difference (-).
        hard_factor: contact rim only: the tangent's penalty over the solve's (-).
        reading: one of :data:`READINGS`.

    Raises:
        ValueError: the model has not been solved for its current materials, its body is
            not a skin / adipose / muscle stack, its rim has friction, a parameter does not
            apply, the reading is zero, or (``suction_rise``) the sealed state is unknown.
    """
    if reading not in READINGS:
        raise ValueError(f"reading = {reading!r}; allowed: {', '.join(READINGS)}")
    if getattr(model, "friction", 0.0) > 0:
        raise ValueError(f"friction = {model.friction:g}: local sensitivities of a "
                         "frictional reading are not defined here (they would hold the "
                         "stick history fixed); use the finite metric")
    tissue = model.tissue
    if tissue is None:
        raise ValueError("local sensitivities need a body of skin, adipose and muscle; this "
                         f"one has {', '.join(sorted(model.materials))}")
    refs = {name: check_parameter(tissue, name) for name in names}
    if model.u is None or model.solved_materials != model.materials:
        raise ValueError("solve the model (for its current materials) before asking for "
                         "local sensitivities")
    if model.contact is not None and model.converged_lam is None:
        raise ValueError("the contact rim's converged multipliers are missing")
    value = float(model.probe(model.u)[0])
    dvalue = _rise_derivatives(model, tissue, names, refs, model.u, model.converged_lam,
                               model.descent_mm, None, rel_step, hard_factor)
    if reading == "suction_rise":
        sealed = model.sealed
        if sealed is None or sealed.u_mm is None or sealed.materials != model.materials:
            raise ValueError("the sealed state of the model's last solve is unknown (a solve "
                             "resumed from a checkpoint of older code): solve it again")
        if not np.any(sealed.u_mm):  # the rim is not lowered: the seal is the unloaded state
            r_sealed, d_sealed = 0.0, {name: 0.0 for name in names}
        else:
            if model.contact is not None and sealed.contact_MPa is None:
                raise ValueError("the contact rim's multipliers at the sealed state are "
                                 "missing")
            r_sealed = float(model.probe(sealed.u_mm)[0])
            d_sealed = _rise_derivatives(model, tissue, names, refs, sealed.u_mm,
                                         sealed.contact_MPa, sealed.descent_mm,
                                         model.sealed_penalty, rel_step, hard_factor)
        value -= r_sealed
        dvalue = {name: dvalue[name] - d_sealed[name] for name in names}
    if not (np.isfinite(value) and value != 0.0):
        raise ValueError(f"{reading} = {value!r} mm: a relative sensitivity needs a non-zero "
                         "reading")
    return [LocalSensitivity(name, dvalue[name] / value, 0.0) for name in names]


def _rise_derivatives(model: Any, tissue: Any, names: Sequence[str], refs: dict[str, float],
                      u: np.ndarray, lam: np.ndarray | None, descent_mm: float,
                      penalty: np.ndarray | None, rel_step: float, hard_factor: float
                      ) -> dict[str, float]:
    """``d R / d ln p`` (mm) of the rise at the aperture centre of the converged state
    ``u`` (mm) at rim descent ``descent_mm`` with contact multipliers ``lam`` (MPa) and
    penalties ``penalty`` (MPa/mm; None: the contact's current ones), per parameter: one
    factorisation of the tangent there, one back-substitution each."""
    K, _ = model.kernel.tangent(u)
    T = None
    if model.slide is not None:
        T, free = model.slide.T, model._free_q
        K = (T.T @ K @ T).tocsr()
    else:
        free = model.free
    if model.contact is not None:
        assert lam is not None
        contact, gap_fn = model.contact, model._gap_fn(descent_mm)
        gap = gap_fn(contact.positions(u))[0]
        saved = contact.eps
        if penalty is not None:
            contact.eps = penalty
        try:
            with hard_contact(contact, lam, gap, hard_factor):
                tangent = contact.evaluate(u, gap_fn, True).tangent
        finally:
            contact.eps = saved
        assert tangent is not None
        K = K + tangent
    solve = model._linear.factorise(K[free][:, free])
    probe_row = np.asarray(model.probe.matrix[0].toarray()).ravel()
    out = {}
    for name in names:
        dR = residual_derivative(model, tissue, name, refs[name], u, rel_step)
        if T is not None:
            dR = T.T @ dR
        x = np.zeros(K.shape[0])
        x[free] = -solve(dR[free])
        u_p = x if T is None else T @ x
        out[name] = float(probe_row @ u_p)
    return out
