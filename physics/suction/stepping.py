"""The load stepping of the suction model: pre-compression, then the pressure to its target.

The rim is lowered in ``precompression_steps`` equal steps, then the pressure rises in
adaptive increments (grown after quick Newton solves, halved on failure), each started from
the last converged state, or with ``stepping="direct"`` in one increment (halved only if it
fails) on a descent-only Newton throughout (``SuctionSettings.stepping``). Every converged
increment is checked for stability and, where unstable, continued on the stable branch
(``physics.suction.stability``). After every converged increment the state can be
checkpointed, so a killed solve resumes where it stopped and ends as the uninterrupted one.

With friction on the contact rim (``contact.friction`` > 0) the reading depends on the
loading path, and the stepping follows it: the rim is pressed on in its pre-compression
steps, then the pressure rises in the adaptive increments (``stepping="direct"`` is
refused by the settings), each converged to the reading's tolerances and committed as the
next one's slip origin (``SuctionModel.commit_friction``) once its stability is checked;
a failed increment is retried from the same committed history. There is no branch
switching and no last-resort descent (both descend a potential, which friction has not):
an unstable frictional state is a typed failure. The friction history is checkpointed
with the state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from tissuebench.designspace.units import KPA
from tissuebench.meshing.tagged import LAYERS
from tissuebench.physics.solver.checkpoint import Checkpoint
from tissuebench.physics.solver.contact import converged_pressure
from tissuebench.physics.solver.errors import (
    SolverDivergence, UnstableEquilibrium, check_finite_reading,
)
from tissuebench.physics.solver.newton import KRYLOV_COUNTERS, NewtonFailure, NewtonStats
from tissuebench.physics.solver.state import SolvedState
from tissuebench.physics.suction.probe import layer_peaks
from tissuebench.physics.suction.result import SuctionResult

if TYPE_CHECKING:
    from tissuebench.physics.suction.model import SuctionModel

__all__ = ["solve"]


def solve(model: SuctionModel, progress: Callable[[dict[str, float]], None] | None = None,
          checkpoint: Checkpoint | None = None,
          states: Callable[[dict[str, Any], np.ndarray, np.ndarray | None], None] | None = None
          ) -> SuctionResult:
    """Pre-compress the rim of ``model``, then raise the pressure to the target.

    Args:
        model: the suction model; its converged state is left on it (``model.state()``),
            and its sealed state (``model.sealed``, ``model.sealed_penalty``).
        progress: called with each converged curve row (after its checkpoint).
        states: called before the checkpoint with each converged curve row, its
            displacement (mm) and its rim contact pressure (MPa per contact point of
            ``model.contact_basis``, None without a contact rim), as
            ``physics.indentation.stepping.StateCallback``; rows restored from a
            checkpoint are not handed over again. None: nothing is computed or kept.
        checkpoint: where to keep the last converged increment: written after every one
            (atomically), resumed from if it holds this problem
            (``SuctionModel.checkpoint_key``), removed when the solve has finished. A solve
            killed at any point and run again computes no converged increment twice and
            ends where the uninterrupted solve ends (the state, the multipliers and
            penalties, the step, the predictor's last two states and the branch switch are
            all restored; the counters and ``wall_s`` add up both runs).

    Raises:
        SolverDivergence: with the last converged pressure (MPa) and rise (mm) when an
            increment falls below ``min_step`` of the target, and the curve of the
            converged increments (``converged_curve``); :class:`UnstableEquilibrium` where
            a state cannot be stabilised.
    """
    s = model.settings
    t_start = time.perf_counter()
    stats = NewtonStats(linear=model._linear)
    model.newton_stats = stats  # read by a progress heartbeat while the solve runs
    model.u = model.converged_lam = model.solved_materials = None
    model.sealed = model.sealed_penalty = None
    model._switched = False  # a branch switch happened in this solve
    model._descending = False
    model._branch_shift = None
    if model.contact is not None:
        model.contact.lam = np.zeros(model.contact.n_points)
        model.contact.reset_penalty()
        model.contact.reset_friction()
    frictional = model.friction > 0
    u = np.zeros(model.ndofs)
    rows: list[dict[str, float]] = []
    profiles: list[pd.DataFrame] = []

    # With friction the count needs no inertia (SuctionModel.negative_eigenvalues).
    checked = s.stability_check and (frictional or model._linear.backend == "pardiso")

    def stabilised(uu: np.ndarray, descent: float, pressure: float, force: float,
                   pen: float) -> tuple[np.ndarray, float, float, float, float]:
        """The converged state, or the stable one it switches to (``restabilise``),
        with its rim force, penetration, negative eigenvalue count of the converged
        state (NaN: not checked) and whether it switched (0/1)."""
        if not checked:
            return uu, force, pen, float("nan"), 0.0
        count = model.negative_eigenvalues(uu, descent, pressure)
        if count == 0 or model.slide is not None:
            return uu, force, pen, float(count), 0.0
        if frictional:
            raise unstable_error(count, pressure, " and a frictional rim has no branch "
                                                  "switching (it descends a potential)")
        found = model.restabilise(uu, descent, pressure, count, stats)
        model._switched = True
        if found is None:
            raise unstable_error(count, pressure, " and no push along its unstable "
                                                  "mode reached a stable state")
        return *found, float(count), 1.0

    def stable_rows() -> list[dict[str, float]]:
        return [r for r in rows if not r["negative_eigenvalues"] > 0]

    def failed(exc: SolverDivergence) -> SolverDivergence:
        """``exc`` with the curve of the stable converged increments, so that what
        converged is not lost with the failure (``converged_curve``)."""
        exc.converged_curve = pd.DataFrame(stable_rows())
        return exc

    def unstable_error(count: int, pressure: float, why: str = "") -> SolverDivergence:
        """The typed error of an unstable state at ``pressure`` (MPa), carrying the
        last stable row's load (the unloaded start at least)."""
        last = stable_rows()[-1]
        return failed(UnstableEquilibrium(
            f"the state at {pressure / KPA:.4g} kPa is unstable ({count} negative "
            f"tangent eigenvalues){why}", count, last["pressure_kPa"] * KPA,
            last["rise_mm"], load_unit="MPa"))

    def record(phase: str, uu: np.ndarray, descent: float, pressure: float, force: float,
               pen: float, iters: int, unstable: float = float("nan"),
               switched: float = 0.0) -> None:
        values = model.probe(uu)
        row = {"phase": phase, "pressure_kPa": pressure / KPA, "rise_mm": float(values[0]),
               "rim_descent_mm": descent, "rim_force_N": force * model.body.symmetry_factor,
               "max_penetration_mm": pen, "newton_iterations": iters,
               "negative_eigenvalues": 0.0 if switched else unstable,
               "branch_switch": switched} | ({"friction": model.friction} if frictional else {})
        rows.append(row)  # type: ignore[arg-type]
        n = s.profile_points
        for k, (axis, s_) in enumerate(model._profile_s.items()):
            profiles.append(pd.DataFrame({
                "pressure_kPa": pressure / KPA, "axis": axis, "s_mm": s_,
                "rise_mm": values[1 + k * n: 1 + (k + 1) * n]}))

    key = model.checkpoint_key() if checkpoint is not None else ""
    resumed = checkpoint.load(key) if checkpoint is not None else None
    elapsed_before = 0.0

    def save(phase: str, **arrays: np.ndarray | None) -> None:
        """Hand over the state after a converged increment (``states``), checkpoint it,
        then report its row."""
        # The factor kept for CG steps (NewtonSettings.krylov_iterations) is not part of
        # a checkpoint: drop it at every increment, with or without one, so a resumed
        # solve takes the uninterrupted solve's steps bit for bit (the next increment's
        # first step factorises, as it mostly must: its load has changed).
        stats.preconditioner = None
        if states is not None:  # before the checkpoint: no checkpointed step lacks its files
            states(rows[-1], u, None if model.contact is None
                   else converged_pressure(model, u, descent))
        if checkpoint is not None:
            meta = {"phase": phase, "rows": rows,
                    "profiles": pd.concat(profiles, ignore_index=True).to_dict("list"),
                    "scalars": scalars(), "elapsed_s": elapsed_before
                    + time.perf_counter() - t_start}
            state = {"u": u, "contact_lam": None if model.contact is None else
                     model.contact.lam, "contact_eps": None if model.contact is None else
                     model.contact.eps, "converged_lam": model.converged_lam, **arrays}
            if frictional:  # the committed slip origin of the next increment
                assert model.contact is not None
                state["friction_anchor"], state["friction_traction"] = \
                    model.contact.friction_history()
            checkpoint.save(key, meta, {k: np.asarray(v) for k, v in state.items()
                                        if v is not None})
        if progress:
            progress(rows[-1])

    def scalars() -> dict[str, Any]:
        return {"descent": descent, "switched": model._switched,
                "descending": model._descending,
                "branch_shift": model._branch_shift, "pre_step": pre_step,
                "lam_p": lam_p, "lam_prev": lam_prev, "step": step,
                "step_prev": step_prev, "iterations": stats.iterations,
                "factorisations": stats.factorisations, "assembly_s": stats.assembly_s,
                "solve_s": stats.solve_s, "shifted_steps": stats.shifted_steps,
                **{k: getattr(stats, k) for k in KRYLOV_COUNTERS}}

    descent, pre_step = 0.0, None
    direct = s.stepping == "direct"
    lam_p, lam_prev, step_prev, step = 0.0, 0.0, 0.0, 1.0 if direct else s.first_step
    u_prev: np.ndarray = u
    mult_prev: np.ndarray | None = None
    # The sealed state (model.sealed): displacement, multipliers and penalties.
    sealed_u: np.ndarray | None = None
    sealed_lam: np.ndarray | None = None
    sealed_eps: np.ndarray | None = None
    pressure_started = False
    if resumed is None:
        if direct:  # descend from the start (SuctionSettings.stepping)
            model._descending = True
            model._branch_shift = model._descent_shift(u, 0.0, 0.0)
        record("start", u, 0.0, 0.0, 0.0, 0.0, 0)
        save("start")
    else:
        meta, arrays = resumed
        sc = meta["scalars"]
        rows.extend(meta["rows"])
        profiles.append(pd.DataFrame(meta["profiles"]))
        u = arrays["u"].copy()
        if model.contact is not None:
            model.contact.lam = arrays["contact_lam"].copy()
            model.contact.eps = arrays["contact_eps"].copy()
            if frictional:
                model.contact.set_friction_history((arrays["friction_anchor"],
                                                    arrays["friction_traction"]))
        model.converged_lam = arrays["converged_lam"].copy() if "converged_lam" in arrays \
            else None
        descent, pre_step = float(sc["descent"]), sc["pre_step"]
        model._switched, model._branch_shift = bool(sc["switched"]), sc["branch_shift"]
        model._descending = bool(sc.get("descending", False))
        stats.iterations, stats.factorisations = int(sc["iterations"]), int(
            sc["factorisations"])
        stats.assembly_s, stats.solve_s = float(sc["assembly_s"]), float(sc["solve_s"])
        stats.shifted_steps = int(sc["shifted_steps"])
        for k in KRYLOV_COUNTERS:
            setattr(stats, k, int(sc.get(k, 0)))
        elapsed_before = float(meta["elapsed_s"])
        pressure_started = meta["phase"] == "pressure"
        if pressure_started:
            lam_p, lam_prev = float(sc["lam_p"]), float(sc["lam_prev"])
            step, step_prev = float(sc["step"]), float(sc["step_prev"])
            u_prev = arrays["u_prev"].copy()
            mult_prev = arrays["mult_prev"].copy() if "mult_prev" in arrays else None
            if "sealed_u" in arrays:  # absent from a checkpoint of older code: unknown
                sealed_u = arrays["sealed_u"].copy()
                sealed_lam = arrays["sealed_lam"].copy() if "sealed_lam" in arrays else None
                sealed_eps = arrays["sealed_eps"].copy() if "sealed_eps" in arrays else None
    if (model.contact is not None or model.slide is not None) \
            and model.design.rim_precompression_mm > 0 and not pressure_started:
        target = model.design.rim_precompression_mm
        pre_step = target / s.precompression_steps if pre_step is None else pre_step
        while descent < target - 1e-12:
            d_try = min(descent + pre_step, target)
            it0 = stats.iterations
            lam = None if model.contact is None else model.contact.lam.copy()
            try:
                u_try, force, pen = model.equilibrium(u, d_try, 0.0, stats, final=False)
            except NewtonFailure as exc:
                if model.contact is not None and lam is not None:
                    model.contact.lam = lam
                pre_step *= 0.5
                if pre_step < s.min_step * target:
                    raise failed(SolverDivergence(
                        f"rim pre-compression stalled ({exc})", 0.0, 0.0,
                        load_unit="MPa")) from exc
                continue
            u_try, force, pen, unstable, switched = stabilised(u_try, d_try, 0.0, force, pen)
            u, descent = u_try, d_try
            model.commit_friction(u, descent)
            record("precompression", u, descent, 0.0, force, pen, stats.iterations - it0,
                   unstable, switched)
            save("precompression")
    target_p = model.pressure_MPa
    if not pressure_started:
        u_prev = u
        mult_prev = None if model.contact is None else model.contact.lam.copy()
        sealed_u = u
        if model.contact is not None and descent > 0.0:
            sealed_lam = None if model.converged_lam is None else model.converged_lam.copy()
            sealed_eps = model.contact.eps.copy()
    while lam_p < 1.0 - 1e-12:
        step = min(step, 1.0 - lam_p)
        u0 = u
        mult = None if model.contact is None else model.contact.lam.copy()
        if s.secant_predictor and step_prev > 0:  # from the last two converged states
            ratio = step / step_prev
            guess = u + ratio * (u - u_prev)
            if model._admissible(guess):
                u0 = guess
                if model.contact is not None and mult is not None and mult_prev is not None:
                    model.contact.lam = np.maximum(mult + ratio * (mult - mult_prev), 0.0)
        it0 = stats.iterations
        try:
            final = lam_p + step >= 1.0 - 1e-12
            u_try, force, pen = model.equilibrium(u0, descent, (lam_p + step) * target_p,
                                                 stats, final=final)
        except NewtonFailure as exc:
            if model.contact is not None and mult is not None:
                model.contact.lam = mult
            if step * 0.5 < s.min_step and s.branch_follow and not frictional and not (
                    model._switched or model._descending):
                # The last resort before giving up: the same increment again, and
                # every later one, as past a branch switch (descent-only Newton,
                # shifted where the tangent is indefinite, branch_iterations). Only
                # a solve that would otherwise fail comes here, so every other path
                # is unchanged. Measured on a nearly neutral state: docs/validation.md,
                # Suction stability and branch switching.
                model._descending = True
                if model._branch_shift is None:
                    model._branch_shift = model._descent_shift(u, descent, lam_p * target_p)
                continue
            step *= 0.5
            if step < s.min_step:
                rise = rows[-1]["rise_mm"]
                raise failed(SolverDivergence(
                    f"pressure increment below {s.min_step:g} of the target ({exc})",
                    lam_p * target_p, rise, load_unit="MPa")) from exc
            continue
        u_try, force, pen, unstable, switched = stabilised(
            u_try, descent, (lam_p + step) * target_p, force, pen)
        iters = stats.iterations - it0
        u_prev, lam_prev, step_prev, mult_prev = u, lam_p, step, mult
        if switched:  # no secant predictor across a branch switch
            step_prev, mult_prev = 0.0, None
        u, lam_p = u_try, lam_p + step
        model.commit_friction(u, descent)
        record("pressure", u, descent, lam_p * target_p, force, pen, iters, unstable,
               switched)
        step = min(step * (1.5 if iters <= 6 else 1.0), s.max_step)
        save("pressure", u_prev=u_prev, mult_prev=mult_prev, sealed_u=sealed_u,
             sealed_lam=sealed_lam, sealed_eps=sealed_eps)
    if rows[-1]["negative_eigenvalues"] > 0:  # the slide rim: no branch switching
        raise unstable_error(int(rows[-1]["negative_eigenvalues"]), target_p)
    model.u, model.descent_mm, model.solved_materials = u, descent, dict(model.materials)
    if sealed_u is not None:
        model.sealed = SolvedState(sealed_u, sealed_lam, descent, dict(model.materials))
        model.sealed_penalty = sealed_eps
    layers = layer_peaks(model.kernel.fields(u), model.body.mesh.subdomains,
                         [n for n in LAYERS if n in model.body.mesh.subdomains]
                         or list(model.body.mesh.subdomains))
    if frictional:
        layers = rim_peaks(model, u, descent, layers)
    wall = elapsed_before + time.perf_counter() - t_start
    result_stats = {
        "dofs": float(model.ndofs),
        "increments": float(sum(r["phase"] == "pressure" for r in rows)),
        "newton_iterations": float(stats.iterations),
        "factorisations": float(stats.factorisations), "wall_s": wall,
        "assembly_s": stats.assembly_s, "solve_s": stats.solve_s,
        **{k: float(getattr(stats, k)) for k in KRYLOV_COUNTERS},
        "symmetry_factor": model.body.symmetry_factor,
        "resumed_rows": float(0 if resumed is None else len(resumed[0]["rows"])),
    }
    sealed_rows = [r for r in rows if r["phase"] != "pressure"]
    check_finite_reading("suction reading", {
        "rise_mm": rows[-1]["rise_mm"],
        "sealed_rise_mm": sealed_rows[-1]["rise_mm"] if sealed_rows else 0.0,
        "rim_force_N": rows[-1]["rim_force_N"]}, target_p, rows[-1]["rise_mm"], "MPa")
    if checkpoint is not None:
        checkpoint.clear()
    return SuctionResult(rise_mm=rows[-1]["rise_mm"], pressure_MPa=target_p,
                         curve=pd.DataFrame(rows), profiles=pd.concat(profiles,
                                                                      ignore_index=True),
                         layers=layers, stats=result_stats)


def rim_peaks(model: SuctionModel, u: np.ndarray, descent: float, layers: pd.DataFrame
              ) -> pd.DataFrame:
    """``layers`` with the surface layer's row (the skin's, else the first) carrying the
    rim contact's peaks at the end state ``u`` (mm; rim at ``descent``, mm):
    ``max_contact_pressure_kPa`` (the pressure ``p`` of the fields; the normal traction
    the Coulomb limit takes is ``p |n|``, a few % more at the rim's rounded edges:
    ``RigidContact._friction``) and ``max_tangential_traction_kPa`` (the magnitude of the
    committed friction traction, per reference area) with the reference ``(x, y, z)``
    (mm) of the contact point where it peaks, ``tangential_traction_{x,y,z}_mm``, as the
    indentation's ``physics.indentation.stepping.contact_peaks``. Friction only."""
    c = model.contact
    assert c is not None
    p = converged_pressure(model, u, descent)
    t = np.linalg.norm(c.traction_hist, axis=1)
    i = int(np.argmax(t))
    peaks: dict[str, float] = {"max_contact_pressure_kPa": float(p.max(initial=0.0)) / KPA,
                               "max_tangential_traction_kPa": float(t[i]) / KPA}
    for axis, label in enumerate("xyz"):
        peaks[f"tangential_traction_{label}_mm"] = float(c.X[i, axis])
    out = layers.copy()
    names = list(out["layer"])
    row = names.index("skin") if "skin" in names else 0
    for key, value in peaks.items():
        out[key] = np.nan
        out.loc[row, key] = value
    return out
