"""Run a protocol on the therapy model: the per-step table, the summary, fields, resume.

Every converged step is a row of a tidy table (:data:`COLUMNS`; units in the names). The
state quantities are the stepper's probes, so they are written into its checkpoint with
the row: a killed run resumed from the checkpoint returns the same table. The fluid
quantities are those of the skin (the treated layer): the fluid's velocity relative to the
solid, ``q / n`` (``PoroKernel.fields``), its peak over the skin's quadrature points and
the components there, and its mean along the arm ``int v_y J dV / int J dV`` over the
skin's current volume (by symmetry that of the whole skin in the half model). The mean
fluid displacement along the arm is that mean velocity integrated in time as backward
Euler does (each step's end-of-step velocity times its length).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from tissuebench.meshing.tagged import MUSCLE, SKIN
from tissuebench.physics.poro import PoroState, Schedule, run
from tissuebench.physics.solver.checkpoint import Checkpoint
from tissuebench.physics.solver.newton import NewtonStats
from tissuebench.physics.therapy.fields import PoroFieldWriter
from tissuebench.physics.therapy.model import TherapyModel
from tissuebench.physics.therapy.protocol import Protocol, Timeline

COLUMNS: tuple[str, ...] = (
    "step", "t_s", "dt_s", "phase", "cycle", "y_head_mm", "pressure_kPa", "rim_descent_mm",
    "skin_pore_pressure_min_kPa", "skin_pore_pressure_max_kPa",
    "muscle_pore_pressure_min_kPa", "muscle_pore_pressure_max_kPa",
    "fluid_velocity_peak_mm_per_s", "fluid_velocity_x_mm_per_s",
    "fluid_velocity_y_mm_per_s", "fluid_velocity_z_mm_per_s",
    "skin_fluid_velocity_mean_y_mm_per_s", "skin_fluid_displacement_mean_y_mm",
    "skin_rise_under_head_mm", "skin_strain_peak", "porous_volume_change_mm3",
    "newton_iterations", "cuts", "cpu_s",
)
"""The table's columns, in order (``fluid_velocity_{x,y,z}``: the components of the peak;
``porous_volume_change_mm3``: ``int (J - 1) dV`` over skin and muscle in the model)."""

Progress = Callable[[dict[str, Any]], None]
"""Called after every converged step with ``t_s``, ``phase``, ``newton_iterations`` and
``elapsed_s`` (wall time since the run started)."""


@dataclass
class TherapyResult:
    """A protocol's run: its table (:data:`COLUMNS`), summary (:func:`summarise`), the
    last state, the Newton counters and where it resumed from (None: from the start)."""

    protocol: Protocol
    table: pd.DataFrame
    summary: dict[str, Any]
    state: PoroState
    stats: NewtonStats
    resumed_from_s: float | None = None
    fields: list[Path] = field(default_factory=list)


class _Probes:
    """The per-state columns, computed once per state (one fields evaluation)."""

    def __init__(self, model: TherapyModel, timeline: Timeline) -> None:
        self.model, self.timeline = model, timeline
        self._x: np.ndarray | None = None  # the state the values are of (held: no id reuse)
        self._values: dict[str, float] = {}
        k = model.kernel
        self._skin = model.mesh.subdomains[SKIN]
        self._porous = np.concatenate([model.mesh.subdomains[SKIN],
                                       model.mesh.subdomains[MUSCLE]])
        self._w = k.weight_mm3

    def values(self, st: PoroState) -> dict[str, float]:
        if self._x is st.x:
            return self._values
        m, e = self.model, self._skin
        f = st.fields()
        v = f["fluid_velocity_mm_per_s"][e].reshape(-1, 3)
        mag = np.linalg.norm(v, axis=1)
        i = int(np.argmax(mag))
        J = f["J"][e].reshape(-1)
        w = self._w[e].reshape(-1)
        p = st.p_MPa
        out = {
            "skin_pore_pressure_min_kPa": 1e3 * float(p[m.skin_vertices].min()),
            "skin_pore_pressure_max_kPa": 1e3 * float(p[m.skin_vertices].max()),
            "muscle_pore_pressure_min_kPa": 1e3 * float(p[m.muscle_vertices].min()),
            "muscle_pore_pressure_max_kPa": 1e3 * float(p[m.muscle_vertices].max()),
            "fluid_velocity_peak_mm_per_s": float(mag[i]),
            "fluid_velocity_x_mm_per_s": float(v[i, 0]),
            "fluid_velocity_y_mm_per_s": float(v[i, 1]),
            "fluid_velocity_z_mm_per_s": float(v[i, 2]),
            "skin_fluid_velocity_mean_y_mm_per_s": float(np.sum(v[:, 1] * J * w)
                                                         / np.sum(J * w)),
            "skin_rise_under_head_mm": float(m.rise_probe(self.timeline.y_head_mm(st.t_s))(
                st.u_mm)[0]),
            "skin_strain_peak": float(f["log_strain_max"][e].max()),
            "porous_volume_change_mm3": float(np.sum((f["J"][self._porous] - 1.0)
                                                     * self._w[self._porous])),
        }
        self._x, self._values = st.x, out
        return out

    def probes(self) -> dict[str, Callable[[PoroState], float]]:
        names = [c for c in COLUMNS if c.startswith(("skin_", "muscle_", "fluid_", "porous_"))
                 and c != "skin_fluid_displacement_mean_y_mm"]
        return {n: self._probe(n) for n in names}

    def _probe(self, name: str) -> Callable[[PoroState], float]:
        return lambda st: self.values(st)[name]


def schedule_of(model: TherapyModel, timeline: Timeline) -> Schedule:
    """The step instants of a timeline under the model's settings (prescribed steps,
    halved where Newton fails)."""
    s = model.settings
    times = timeline.instants(s.phase_steps(), s.relaxation_first_s / s.time_refine,
                              s.travel_step_mm / s.time_refine)
    return Schedule(times, dt_min_s=1e-6)


def run_protocol(model: TherapyModel, protocol: Protocol, *,
                 checkpoint: Checkpoint | None = None, progress: Progress | None = None,
                 fields_dir: str | Path | None = None,
                 field_times_s: Sequence[float] | None = None,
                 on_state: Callable[[PoroState, dict[str, Any]], None] | None = None
                 ) -> TherapyResult:
    """Step ``protocol`` on ``model`` from the undeformed, drained state.

    Args:
        model: the therapy model.
        protocol: the protocol (its total travel within ``max_travel_mm``).
        checkpoint: the state after every step; a run of the same model and protocol
            resumes from it (and removes it at the end).
        progress: :data:`Progress`, per converged step.
        fields_dir: write ParaView fields there (:class:`fields.PoroFieldWriter`) at the
            steps nearest ``field_times_s`` (s; default :func:`key_instants`).
        on_state: called with every newly converged state and its stepper record.

    Returns:
        :class:`TherapyResult`.

    Raises:
        DesignError: a travel the model is not built for.
        SolverDivergence: a step cut below 1e-6 s (its last converged time).
    """
    s = model.settings
    timeline = protocol.timeline(s.precompression_mm, s.lift_mm)
    problem = model.problem(timeline)
    schedule = schedule_of(model, timeline)
    probes = _Probes(model, timeline)
    writer = None
    wanted: set[float] = set()
    if fields_dir is not None:
        writer = PoroFieldWriter(Path(fields_dir), model)
        times = np.asarray(schedule.times_s)
        for t in (key_instants(timeline) if field_times_s is None else field_times_s):
            wanted.add(float(times[int(np.argmin(np.abs(times - t)))]))
    start = time.perf_counter()

    def on_step(st: PoroState, row: dict[str, Any]) -> None:
        if writer is not None and (st.t_s in wanted or row["step"] == 0):
            writer.write(st, row["step"], timeline.phase(st.t_s))
        if on_state is not None:
            on_state(st, row)
        if progress is not None:
            progress({"t_s": st.t_s, "phase": timeline.phase(st.t_s),
                      "newton_iterations": row["newton_iterations"],
                      "elapsed_s": time.perf_counter() - start})

    result = run(problem, schedule, settings=s.poro, probes=probes.probes(), on_step=on_step,
                 checkpoint=checkpoint, identity=[model.describe(), protocol.describe()])
    table = tidy_table(result.records, timeline)
    if writer is not None:
        writer.finish()
    return TherapyResult(protocol, table, summarise(table, timeline), result.state,
                         result.stats, result.resumed_from_s,
                         [] if writer is None else writer.files())


def tidy_table(records: pd.DataFrame, timeline: Timeline) -> pd.DataFrame:
    """The stepper's records with the timeline's columns and the fluid displacement."""
    df = records.copy()
    t = df["t_s"].to_numpy()
    df["phase"] = [timeline.phase(v) for v in t]
    df["cycle"] = [timeline.segment(v).cycle for v in t]
    df["y_head_mm"] = [timeline.y_head_mm(v) for v in t]
    df["pressure_kPa"] = [1e3 * timeline.pressure_MPa(v) for v in t]
    df["rim_descent_mm"] = [timeline.descent_mm(v) for v in t]
    df["skin_fluid_displacement_mean_y_mm"] = np.cumsum(
        df["dt_s"].to_numpy() * df["skin_fluid_velocity_mean_y_mm_per_s"].to_numpy())
    df.loc[0, "phase"] = "start"
    return df[list(COLUMNS)]


def key_instants(timeline: Timeline) -> list[float]:
    """The end of every pressurisation (the start of its release), the start of the
    relaxation and the end of the run, s."""
    out = [sg.t0_s for sg in timeline.segments if sg.phase == "release"]
    relax = [sg for sg in timeline.segments if sg.phase == "relaxation"][0]
    return out + [relax.t0_s, relax.t1_s]


def _at(table: pd.DataFrame, t: float) -> pd.Series:
    i = int(np.argmin(np.abs(table["t_s"].to_numpy() - t)))
    return table.iloc[i]


def decay_time(t: np.ndarray, values: np.ndarray, fraction: float = 0.1) -> float:
    """Time (s, from ``t[0]``) for ``|values|`` to fall to ``fraction`` of ``|values[0]|``
    (linear between the rows; NaN if it never does, 0 where it starts at 0)."""
    v = np.abs(np.asarray(values, dtype=float))
    if v[0] == 0.0:
        return 0.0
    target = fraction * v[0]
    below = np.flatnonzero(v <= target)
    if below.size == 0:
        return math.nan
    j = int(below[0])
    t0, t1, v0, v1 = t[j - 1], t[j], v[j - 1], v[j]
    return float(t0 + (v0 - target) / (v0 - v1) * (t1 - t0) - t[0])


def summarise(table: pd.DataFrame, timeline: Timeline) -> dict[str, Any]:
    """The summary numbers of a run (JSON-able; kPa, mm/s, mm, s).

    ``pore_pressure_end_of_pressurisation_kPa``: ``[min, max]`` of the skin's pore
    pressure at the end of each pressurisation; ``..._start_of_relaxation_kPa`` likewise;
    ``decay_to_10pct_s``: the time after the start of the relaxation for the minimum and
    the maximum each to fall to 10 % of their value there (NaN: not within the run);
    ``peak_fluid_velocity_mm_per_s`` and the time of it; ``mean_velocity_y_mm_per_s``:
    per phase, the time average of the skin's mean fluid velocity along the arm, and
    over the ``treatment`` (first ramp to last release); ``fluid_displacement_y_mm`` at
    the end of the treatment and of the run.
    """
    segs = timeline.segments
    ends = [sg.t0_s for sg in segs if sg.phase == "release"]
    relax = [sg for sg in segs if sg.phase == "relaxation"][0]
    lo, hi = "skin_pore_pressure_min_kPa", "skin_pore_pressure_max_kPa"
    rng = [[float(_at(table, t)[lo]), float(_at(table, t)[hi])] for t in ends]
    start = _at(table, relax.t0_s)
    rel = table[table["t_s"] >= relax.t0_s * (1 - 1e-12)]
    t_rel = rel["t_s"].to_numpy()
    vel = table["skin_fluid_velocity_mean_y_mm_per_s"].to_numpy()
    dt = table["dt_s"].to_numpy()
    phases = table["phase"].to_numpy()
    per_phase = {}
    for ph in dict.fromkeys(phases):
        if ph == "start":
            continue
        sel = phases == ph
        per_phase[ph] = float(np.sum(vel[sel] * dt[sel]) / np.sum(dt[sel]))
    first_ramp = [sg.t0_s for sg in segs if sg.phase == "ramp"][0]
    t = table["t_s"].to_numpy()
    treat = (t > first_ramp * (1 + 1e-12)) & (t <= relax.t0_s * (1 + 1e-12))
    per_phase["treatment"] = float(np.sum(vel[treat] * dt[treat]) / np.sum(dt[treat]))
    i_peak = int(np.argmax(table["fluid_velocity_peak_mm_per_s"].to_numpy()))
    disp = table["skin_fluid_displacement_mean_y_mm"].to_numpy()
    return {
        "pore_pressure_end_of_pressurisation_kPa": rng,
        "pore_pressure_start_of_relaxation_kPa": [float(start[lo]), float(start[hi])],
        "decay_to_10pct_s": {"min": decay_time(t_rel, rel[lo].to_numpy()),
                             "max": decay_time(t_rel, rel[hi].to_numpy())},
        "peak_fluid_velocity_mm_per_s": float(table["fluid_velocity_peak_mm_per_s"].iloc[i_peak]),
        "peak_fluid_velocity_t_s": float(t[i_peak]),
        "mean_velocity_y_mm_per_s": per_phase,
        "fluid_displacement_y_mm": {"treatment": float(_at(table, relax.t0_s)[
            "skin_fluid_displacement_mean_y_mm"]), "end": float(disp[-1])},
        "peak_skin_strain": float(table["skin_strain_peak"].max()),
        "peak_rise_under_head_mm": float(table["skin_rise_under_head_mm"].max()),
        "treatment_s": float(relax.t0_s - first_ramp),
        "steps": int(len(table) - 1),
        "newton_iterations": int(table["newton_iterations"].sum()),
        "cpu_s": float(table["cpu_s"].sum()),
    }


def cpu_by_phase(table: pd.DataFrame) -> pd.DataFrame:
    """Steps, Newton iterations and CPU seconds per phase name."""
    g = table.groupby("phase", sort=False)
    return pd.DataFrame({"steps": g.size(), "newton_iterations": g["newton_iterations"].sum(),
                         "cpu_s": g["cpu_s"].sum()})
