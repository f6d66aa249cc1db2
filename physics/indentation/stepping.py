"""Load stepping to the protocol's total force and the end-point search.

The descent grows in adaptive steps (halved on failure, grown when Newton is quick), each
started from the Euler prediction of the last converged state. Once a step carries
``IndentationSettings.force_jump_fraction`` of the target, one force-controlled
equilibrium (:mod:`physics.indentation.force_control`) goes to the target; a step that
overshoots the target ends in :func:`root`. With friction every converged step is
committed as the origin of the next step's slip (``RigidContact.commit_friction``), no
force jump is taken and the end point is found by regula falsi from the last committed
step: the reading follows the loading path. Functions of the model: its ``solve`` and
``_at_force`` delegate here, and every call back into the model goes through its methods
(the 3D forearm model overrides some of them).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from tissuebench.physics.indentation.folds import FoldedState
from tissuebench.physics.indentation.force_control import force_equilibrium
from tissuebench.physics.indentation.settings import IndentationResult
from tissuebench.physics.solver.contact import ContactState, converged_pressure
from tissuebench.physics.solver.errors import (
    NonPhysicalReading, SolverDivergence, check_finite_reading,
)
from tissuebench.physics.solver.newton import NewtonFailure, NewtonStats

if TYPE_CHECKING:
    from tissuebench.physics.indentation.model import AxisymIndentationModel

ROOT_RETRIES = 4
"""End-point search: times a failed trial descent is pulled towards the converged end."""

JUMP_RETRY_FRACTION = 0.25
"""After a failed force jump (``IndentationSettings.force_jump_fraction``) the next one is
tried once a load step carries 4 times the force of the failed one and at least this
fraction of the target: a jump that fails from a small force fails again from a few times
it, and each failure costs the force control's iteration budget
(:data:`physics.indentation.force_control.FORCE_MAX_ITERATIONS`). Survey:
docs/validation.md, Indentation force jumps."""


def load(model: AxisymIndentationModel, u: np.ndarray, lam: np.ndarray,
         start: dict[str, float] | None, stats: NewtonStats, t_start: float,
         descent_mm: float | None = None,
         progress: Callable[[dict[str, float]], None] | None = None,
         warm: bool = False, states: StateCallback | None = None) -> IndentationResult:
    """Adaptive descent steps from the equilibrium ``u`` (mm; multipliers ``lam``, MPa)
    whose curve row is ``start`` (None: the unloaded state) to the target total force, or
    to ``descent_mm`` if given (see ``AxisymIndentationModel.solve``). ``states``, if
    given, is called with every curve row, the start's included, its displacement and
    its contact pressure (:data:`StateCallback`)."""
    s = model.settings
    target = s.total_force_N
    model.contact.lam = lam.copy()
    rate: tuple[np.ndarray, ...] | None = None
    rows = [start or {"descent_mm": 0.0, "total_force_N": 0.0, "plate_force_N": 0.0,
                      "indenter_force_N": 0.0, "contact_radius_mm": 0.0,
                      "pin_contact_radius_mm": 0.0, "newton_iterations": 0}]
    if model.contact.mu > 0:  # every row carries the friction (``model._record``)
        rows[0] = {**rows[0], "friction": model.contact.mu}
    d = d_prev = float(rows[0]["descent_mm"])
    f_total = float(rows[0]["total_force_N"])
    # Friction: descent steps to the end (the force jump would skip the loading path).
    jump = None if model.contact.mu > 0 else s.force_jump_fraction
    jump_at = None if jump is None else max(jump * target, f_total * (1 + 1e-9))
    step = s.first_step_mm

    def report(rec: dict[str, float], u_rec: np.ndarray) -> None:
        if progress:
            progress(rec)
        if states is not None:
            states(rec, u_rec, converged_pressure(model, u_rec, rec["descent_mm"]))

    if states is not None:
        states(rows[0], u, model.contact.pressure(u, model._gap_fn(d), lam))
    folded_at: float | None = None  # the last descent whose equilibrium folded
    if start is not None:  # continuing from an equilibrium: predict from its rates
        rate = model.rates(u, d, stats)
        dfz = -model.contact.force_variation(u, rate[0], 1.0, model._gap_fn(d),
                                             axis=model._axis)[:, model._axis]
        slope = float(dfz.sum()) * model._force_factor
        step = s.max_step_mm
        if slope > 0 and descent_mm is None:  # aim just past the target
            step = min(step, max(1.05 * (target - f_total) / slope, 2 * s.min_step_mm))
    while True:
        if rate is not None:
            step = min(step, _event_step(model, rate[2], rate[3]))
        if descent_mm is not None:
            step = min(step, descent_mm - d)
        if d + step > s.max_descent_mm:
            raise SolverDivergence(f"target {target} N not reached by descent "
                                   f"{s.max_descent_mm} mm", f_total, d)
        d_try = d + step
        u0, lam0 = _predict(model, u, rate, lam, step)
        it0 = stats.iterations
        final = descent_mm is not None and d_try >= descent_mm - 1e-12
        try:
            model.contact.lam = lam0
            u_try, state = model.equilibrium(u0, d_try, stats, intermediate=not final)
        except NewtonFailure as exc:
            folded_at = d_try if isinstance(exc, FoldedState) else folded_at
            step *= 0.5
            if step < s.min_step_mm:
                why = f"load step below {s.min_step_mm} mm ({exc})"
                if folded_at is not None:
                    why += (f"; the skin surface folded over itself at descent "
                            f"{folded_at:.4g} mm (no self-contact in the model)")
                raise SolverDivergence(why, f_total, d) from exc
            continue
        iters = stats.iterations - it0
        rec = model._record(u_try, d_try, state, iters)
        if final:
            u_end = u_try
            model.contact.commit_friction(u_end, model._gap_fn(d_try), state)
            rows.append(rec)
            report(rec, u_end)
            break
        if descent_mm is None and rec["total_force_N"] >= target * (1 - s.force_rtol):
            u_end, state_end, rec = root(model, u, lam, d, f_total, u_try, d_try, rec, stats)
            model.contact.commit_friction(u_end, model._gap_fn(rec["descent_mm"]), state_end)
            rows.append(rec)
            report(rec, u_end)
            break
        # The next step's origin, committed before the report: field output reads the
        # committed traction (a no-op when frictionless, the only case with a jump).
        model.contact.commit_friction(u_try, model._gap_fn(d_try), state)
        rows.append(rec)
        report(rec, u_try)
        if jump_at is not None and descent_mm is None and rec["total_force_N"] >= jump_at:
            try:
                jumped = model._at_force(u_try, model.contact.lam, d_try, stats, t_start,
                                        rows, warm=warm)
            except NewtonFailure:
                jump_at = max(4.0 * jump_at, JUMP_RETRY_FRACTION * target)
            else:
                report(dict(jumped.curve_rows[-1]), model.u)
                return jumped
        d_prev = d
        u, d, f_total = u_try, d_try, rec["total_force_N"]
        lam = state.pressure.copy()
        model.contact.lam = lam.copy()
        rate = model.rates(u, d, stats)
        step = min(step * (2.0 if iters <= 4 else 1.5 if iters <= 6 else 1.0), s.max_step_mm)
        # Do not overshoot the target by much: aim the next step at it linearly.
        slope = (rec["total_force_N"] - rows[-2]["total_force_N"]) / max(d - d_prev, 1e-12)
        if slope > 0 and descent_mm is None:
            step = min(step, max(1.05 * (target - f_total) / slope, s.min_step_mm * 2))
    return result(model, u_end, rows, rec, stats, t_start, warm=warm)


StateCallback = Callable[[dict[str, Any], np.ndarray, np.ndarray], None]
"""``solve(states=...)``: called with a converged step's curve row, its displacement (mm,
the model's DOF vector) and its contact pressure (MPa, per contact point of the model's
contact facet basis, facet-major), in the order of the curve: field output keeps them
(``studies.fields``). Not given, nothing is computed or kept."""


def result(model: AxisymIndentationModel, u_end: np.ndarray, rows: list[dict[str, float]],
           rec: dict[str, float], stats: NewtonStats, t_start: float, warm: bool = False
           ) -> IndentationResult:
    """Keep the end state ``u_end`` on the model and build the result: ``rows`` the
    curve, ``rec`` its end row, ``stats`` the Newton counters since ``t_start``.

    Raises:
        NonPhysicalReading: the end row's forces or descent are not finite, or its
            indenter force is not positive at a positive total force (no pin contact).
    """
    check_indentation_reading(rec)
    model.u = u_end
    model.descent_mm = float(rec["descent_mm"])
    fields = model.kernel.fields(u_end)
    layers = model._layer_summary(fields)
    if model.contact.mu > 0:
        layers = contact_peaks(model, u_end, float(rec["descent_mm"]), layers)
    wall = time.perf_counter() - t_start
    result_stats = {
        "dofs": float(model.ndofs), "steps": float(len(rows) - 1),
        "newton_iterations": float(stats.iterations),
        "factorisations": float(stats.factorisations), "wall_s": wall,
        "assembly_s": stats.assembly_s, "solve_s": stats.solve_s,
        "warm_start": float(warm),
    }
    return IndentationResult(
        indenter_force_N=rec["indenter_force_N"], total_force_N=rec["total_force_N"],
        plate_force_N=rec["plate_force_N"], descent_mm=rec["descent_mm"],
        curve_rows=tuple(rows), layer_rows=tuple(layers), stats=result_stats,
    )


def contact_peaks(model: AxisymIndentationModel, u_end: np.ndarray, descent: float,
                  layers: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``layers`` with the skin's row carrying the contact's peaks at the end state
    ``u_end`` (mm; device at ``descent``, mm): ``max_contact_pressure_kPa`` and
    ``max_tangential_traction_kPa`` (the magnitude of the committed friction traction,
    per reference area) with the current radius ``tangential_traction_r_mm`` of its peak.
    Friction only (the frictionless rows stay as they were)."""
    c = model.contact
    p = converged_pressure(model, u_end, descent)
    t = np.linalg.norm(c.traction_hist, axis=1)
    i = int(np.argmax(t))
    r = model._device_radius(c.positions(u_end))
    peaks = {"max_contact_pressure_kPa": float(p.max(initial=0.0)) * 1e3,
             "max_tangential_traction_kPa": float(t[i]) * 1e3,
             "tangential_traction_r_mm": float(r[i])}
    return [row | peaks if row["layer"] == "skin" else row for row in layers]


def check_indentation_reading(rec: dict[str, float]) -> None:
    """Refuse a reading that means nothing (:class:`NonPhysicalReading`): a curve row
    whose forces or descent are NaN/inf, or whose indenter force is not positive although
    the total force is (the pin, which touches first, would carry nothing)."""
    total, ind, d = rec["total_force_N"], rec["indenter_force_N"], rec["descent_mm"]
    check_finite_reading("indentation reading", {
        "indenter_force_N": ind, "total_force_N": total,
        "plate_force_N": rec["plate_force_N"], "descent_mm": d}, total, d, "N")
    if total > 0 and not ind > 0:
        raise NonPhysicalReading(
            f"non-physical indentation reading: indenter force {ind:.6g} N at a total force "
            f"of {total:.6g} N (the pin carries no load: no pin contact)", total, d)


def at_force(model: AxisymIndentationModel, u: np.ndarray, lam: np.ndarray, d: float,
             stats: NewtonStats, t_start: float, rows: list[dict[str, float]],
             warm: bool = True) -> IndentationResult:
    """The reading by one force-controlled equilibrium (:mod:`physics.indentation.force_control`)
    from displacement ``u`` at descent ``d`` with multipliers ``lam``; ``rows`` are
    the curve rows before it.

    Raises:
        NewtonFailure: the force-controlled Newton did not converge, or converged
            beyond ``max_descent_mm`` (the descent steps then go on and raise
            ``SolverDivergence`` at the limit with the last converged load).
    """
    it0 = stats.iterations
    model.contact.lam = lam.copy()
    u_end, d_end, state = force_equilibrium(model, u, d, stats)  # restores lam on failure
    if d_end > model.settings.max_descent_mm:
        model.contact.lam = lam.copy()
        raise NewtonFailure(f"force control converged at descent {d_end:.4g} mm, beyond "
                            f"max_descent_mm = {model.settings.max_descent_mm} mm")
    rec = model._record(u_end, d_end, state, stats.iterations - it0)
    return result(model, u_end, rows + [rec], rec, stats, t_start, warm=warm)


def _event_step(model: AxisymIndentationModel, gap: np.ndarray, gap_rate: np.ndarray
                ) -> float:
    """Largest step after which no open skin point is predicted to penetrate by more
    than ``touchdown_mm`` (new contact, e.g. the plate landing, comes in gently)."""
    s = model.settings
    closing = (gap > 0) & (gap_rate < 0)
    if not np.any(closing):
        return s.max_step_mm
    limit = float(np.min((gap[closing] + s.touchdown_mm) / -gap_rate[closing]))
    return max(limit, 2 * s.min_step_mm)


def _predict(model: AxisymIndentationModel, u: np.ndarray,
             rate: tuple[np.ndarray, ...] | None, p: np.ndarray, step: float
             ) -> tuple[np.ndarray, np.ndarray]:
    """Euler predictor of displacement and contact multipliers for the next step."""
    if rate is None:
        return u, p
    guess = u + step * rate[0]
    lam = np.maximum(p + step * rate[1], 0.0)
    return (guess, lam) if model._admissible(guess) else (u, p)


def root(model: AxisymIndentationModel, u_lo: np.ndarray, lam_lo: np.ndarray, d_lo: float,
         f_lo: float, u_hi: np.ndarray, d_hi: float, rec_hi: dict[str, float],
         stats: NewtonStats) -> tuple[np.ndarray, ContactState, dict[str, float]]:
    """The end point between a converged step below the target force and one above:
    one force-controlled equilibrium (:mod:`physics.indentation.force_control`) from the end
    nearer in force, else (if it fails) Illinois regula falsi on the descent."""
    s = model.settings
    target = s.total_force_N
    f_hi = rec_hi["total_force_N"]
    lam_now = model.contact.lam.copy()
    hi_nearer = abs(f_hi - target) <= abs(f_lo - target)
    u0, lam0, d0 = (u_hi, lam_now, d_hi) if hi_nearer else (u_lo, lam_lo, d_lo)
    it0 = stats.iterations
    # With friction, regula falsi only: each trial is one load step from the committed
    # lower end (the force control's bordered system is symmetric).
    if model.contact.mu <= 0:
        try:
            model.contact.lam = lam0.copy()
            u_f, d_f, state_f = force_equilibrium(model, u0, d0, stats)
            return u_f, state_f, model._record(u_f, d_f, state_f, stats.iterations - it0)
        except NewtonFailure:
            model.contact.lam = lam_now
    if abs(f_hi - target) <= s.force_rtol * target:
        # The load step was converged only to path_rtol: polish it as the end point.
        u_hi, state_hi = model.equilibrium(u_hi, d_hi, stats)
        rec_hi = model._record(u_hi, d_hi, state_hi, int(rec_hi["newton_iterations"]))
        f_hi = rec_hi["total_force_N"]
    lam_hi = model.contact.lam.copy()
    side = 0
    it0 = stats.iterations
    best: tuple[np.ndarray, ContactState | None, dict[str, float]] = (u_hi, None, rec_hi)
    for _ in range(40):
        if abs(f_hi - target) <= s.force_rtol * target:
            break
        d_mid = d_hi - (f_hi - target) * (d_hi - d_lo) / (f_hi - f_lo)
        # Newton may fail from the interpolated guess when the bracket is wide (a
        # stiffening curve overshoots); move the trial point towards the converged
        # lower end, where the guess is good, and try again.
        for attempt in range(ROOT_RETRIES + 1):
            w = (d_mid - d_lo) / (d_hi - d_lo)
            guess = u_lo + w * (u_hi - u_lo)
            if not model._admissible(guess):
                guess = u_lo
            model.contact.lam = lam_lo + w * (lam_hi - lam_lo)
            try:
                u_mid, state_mid = model.equilibrium(guess, d_mid, stats)
                break
            except NewtonFailure as exc:
                if attempt == ROOT_RETRIES or d_mid - d_lo < s.min_step_mm:
                    raise SolverDivergence(f"end-point search failed at {d_mid:.6g} mm "
                                           f"({exc})", f_lo, d_lo) from exc
                d_mid = d_lo + 0.25 * (d_mid - d_lo)
        rec_mid = model._record(u_mid, d_mid, state_mid, stats.iterations - it0)
        f_mid = rec_mid["total_force_N"]
        best = (u_mid, state_mid, rec_mid)
        if abs(f_mid - target) <= s.force_rtol * target:
            return u_mid, state_mid, rec_mid
        if f_mid > target:
            u_hi, d_hi, f_hi, lam_hi = u_mid, d_mid, f_mid, model.contact.lam.copy()
            if side == 1:
                f_lo = target + (f_lo - target) / 2  # Illinois: halve the stale end
            side = 1
        else:
            u_lo, d_lo, f_lo, lam_lo = u_mid, d_mid, f_mid, model.contact.lam.copy()
            if side == -1:
                f_hi = target + (f_hi - target) / 2
            side = -1
    u_b, state_b, rec_b = best
    if state_b is None:  # the overshooting step itself was within tolerance
        state_b = model.contact.evaluate(u_b, model._gap_fn(rec_b["descent_mm"]), False)
    if abs(rec_b["total_force_N"] - target) > s.force_rtol * target:
        raise SolverDivergence("end-point search did not reach the target force",
                               f_lo, d_lo)
    return u_b, state_b, rec_b

