"""Local sensitivity of the stiffness meter's reading to the tissue parameters.

``d ln R / d ln p`` by direct differentiation of the converged equilibrium,
:func:`indentation_local_sensitivities`. At the reading the residual ``R(u, d; p) = 0``
holds with the total force ``F(u, d) = 3.93 N``. With the tangent ``K`` factorised once at
that state, each parameter costs one back-substitution ``u_p = -K^-1 dR/dln p`` and the
descent one more, ``u_d = -K^-1 dR/dd``. Holding the total force moves the rigid descent
by ``dd/dln p = -F_u u_p / (F_u u_d + F_d)``, and the reading (indenter force ``G``)
changes by ``dG/dln p = G_u u_p + (G_u u_d + G_d) dd/dln p``. ``dR/dln p`` at fixed ``u``
is a central difference of the internal-force vector
(:func:`physics.sensitivity.local.residual_derivative`). The contact is linearised with
its active set and pressures at the converged state (polished to
:data:`LOCAL_GAP_TOL_MM` first) and a penalty :data:`HARD_CONTACT_FACTOR` times the
solve's, the limit of hard contact (the penalty is a numerical device, not part of the
tissue). A frozen active set is the derivative of the discrete contact, which moves more
between nearby meshes than the finite metric does: compare designs by the finite metric
(:mod:`physics.sensitivity.finite`), use the local one for trends (docs/validation.md,
Local sensitivity across meshes).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from tissuebench.designspace.tissue import TissueStack
from tissuebench.physics.sensitivity.finite import applicable_parameters, check_parameter
from tissuebench.physics.sensitivity.local import LocalSensitivity, hard_contact, residual_derivative
from tissuebench.physics.solver.newton import NewtonFailure

HARD_CONTACT_FACTOR = 100.0
"""The sensitivity tangent's penalty relative to the solve's: the derivative of the
frictionless contact problem itself, not of its penalty regularisation. 100x agrees with
a central difference of full solves to 0.1 %; 1000x is ill-conditioned
(docs/validation.md, Hard-contact penalty of the local sensitivities)."""

LOCAL_GAP_TOL_MM = 2e-4
"""Largest penetration (mm) of the state the local sensitivities linearise, tighter than
a reading's ``gap_tol_mm`` (2e-3 mm): the hard-contact linearisation freezes the active
set, and at 2e-3 mm the points at the pin's contact edge are not settled. The polish
costs one descent-controlled equilibrium from the reading's state
(:func:`polished_contact`; docs/validation.md, Contact polish tolerance)."""

POLISH_PENALTY_FACTOR = 10.0
"""The penalty of the contact polish (:func:`polished_contact`) relative to the solve's.
At the solve's own penalty the updates stall where a pressure holds a point across an
open gap (each update lowers it by ``eps g`` of a gap of 1e-4 mm), even with the loop's
own stiffening at held-open points (``RigidContact.end_test_update``); at 10x the polish
converges on the published scenarios (docs/validation.md, Contact polish penalty)."""


def polished_contact(model: Any, gap_tol_mm: float = LOCAL_GAP_TOL_MM
                     ) -> tuple[np.ndarray, float, np.ndarray]:
    """The converged reading of ``model`` with its contact multipliers updated until no
    pressed point is open or penetrates by more than ``gap_tol_mm`` (mm), at the same
    descent: (displacement mm, descent mm, multipliers MPa). The model's own state is left
    as it was; the reading's state itself is returned if it is within the tolerance
    already.

    At a fixed descent, not force: the descent-controlled equilibrium is the load steps'
    own, robust where a force-controlled one from the same state failed, and the total
    force moves by the penalty's share only, which changes the derivative by far less than
    the bias the polish removes (docs/validation.md, Contact polish tolerance).

    The multiplier updates run on a penalty :data:`POLISH_PENALTY_FACTOR` times the
    solve's, the multipliers shifted so that the pressures at the reading's gaps are
    unchanged (as in :func:`hard_contact`): the augmented Lagrangian converges to the same
    contact state for any penalty, in fewer updates for a stiffer one. The multipliers
    returned are those of the same pressures at the solve's own penalty.

    Raises:
        NewtonFailure: the tighter equilibrium did not converge.
    """
    import dataclasses

    from tissuebench.physics.solver.newton import NewtonStats

    u, d, lam = model.u, float(model.descent_mm), model.converged_lam
    contact, gap_fn = model.contact, model._gap_fn(d)
    eps = contact.eps.copy()
    # The shifted multipliers leave the reading's pressures, so its end test, unchanged.
    with hard_contact(contact, lam, gap_fn(contact.positions(u))[0], POLISH_PENALTY_FACTOR):
        # the end test of the equilibria themselves: no penetration, and no pressure
        # across an open gap (ContactState.max_violation_mm)
        if contact.evaluate(u, gap_fn, False).max_violation_mm <= gap_tol_mm:
            return u, d, lam
        settings = model.settings
        model.settings = dataclasses.replace(settings, contact=dataclasses.replace(
            settings.contact, gap_tol_mm=gap_tol_mm))
        try:
            u_p, state = model.equilibrium(u, d, NewtonStats(linear=model._linear))
            # equilibrium may have stiffened the penalty further at some points
            return u_p, d, model.converged_lam + (eps - contact.eps) * state.gap
        finally:
            model.settings, model.converged_lam = settings, lam


def indentation_local_sensitivities(model: Any, names: Sequence[str],
                                    rel_step: float = 1e-4) -> list[LocalSensitivity]:
    """Local sensitivities of an :class:`~physics.indentation.AxisymIndentationModel` that
    has just solved to its target total force (module docstring), at the state with its
    contact polished to :data:`LOCAL_GAP_TOL_MM` (:func:`polished_contact`); where the
    polish does not converge, at the reading's own state, with a ``note`` on each result.

    One factorisation of the tangent at that state, then one back-substitution for the
    descent and one per parameter.

    Raises:
        ValueError: the model has not been solved, its contact has friction, or a
            parameter does not apply.
    """
    if getattr(model, "u", None) is None or getattr(model, "converged_lam", None) is None:
        raise ValueError("solve the model before asking for local sensitivities")
    if getattr(model.contact, "mu", 0.0) > 0:
        raise ValueError(f"friction = {model.contact.mu:g}: local sensitivities of a "
                         "frictional reading are not defined here (they would hold the "
                         "stick history fixed); use the finite metric")
    tissue: TissueStack = model.tissue
    refs = {name: check_parameter(tissue, name) for name in names}
    note = ""
    try:
        u, d, lam = polished_contact(model)
    except NewtonFailure as exc:
        # The multiplier updates can cycle at a coarse contact edge (docs/validation.md,
        # Contact polish tolerance): linearise the reading's own state and say so.
        u, d, lam = model.u, float(model.descent_mm), model.converged_lam
        note = (f"contact not polished to {LOCAL_GAP_TOL_MM:g} mm ({exc}): linearised at "
                f"the reading's gap tolerance (on the default as-built model that biased "
                f"d ln R / d ln E_skin by +6.5 %)")
    free = model.free
    contact = model.contact
    gap_fn = model._gap_fn(d)
    gap = gap_fn(contact.positions(u))[0]
    with hard_contact(contact, lam, gap, HARD_CONTACT_FACTOR):
        K, _ = model.kernel.tangent(u)
        state = contact.evaluate(u, gap_fn, True)
        assert state.tangent is not None
        solve = model._linear.factorise((K + state.tangent)[free][:, free])
        sensing = model.profile.label_mask(state.segment, model._sensing)
        axis = model._axis  # the device's axis: z of (r, z), or z of the 3D forearm
        reading = float(-state.force[sensing, axis].sum())

        def forces(du: np.ndarray, dd: float) -> tuple[float, float]:
            dfz = -contact.force_variation(u, du, dd, gap_fn, axis=axis)[:, axis]
            return float(dfz.sum()), float(dfz[sensing].sum())

        dR_dd, _ = contact.descent_derivative(u, gap_fn, axis=axis)
        u_d = np.zeros_like(u)
        u_d[free] = -solve(dR_dd[free])
        total_d, ind_d = forces(u_d, 1.0)
        out = []
        for name in names:
            dR = residual_derivative(model, tissue, name, refs[name], u, rel_step)
            u_p = np.zeros_like(u)
            u_p[free] = -solve(dR[free])
            total_p, ind_p = forces(u_p, 0.0)
            dd = -total_p / total_d
            out.append(LocalSensitivity(name, (ind_p + ind_d * dd) / reading, dd, note))
        return out
