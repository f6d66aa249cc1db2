"""Treatment protocols of the moving suction head, as data, and their timelines.

A :class:`Protocol` is a sequence of ``count`` pressurisations at ``pressure_kPa``: each
ramped up linearly in ``ramp_s``, held while the head travels ``travel_mm`` along the arm
at ``speed_mm_per_s``, released linearly in ``release_s``; between two of them a
``dwell_s`` at zero pressure in which the head lifts, moves ``step_mm`` and seals again.
The run starts with the seal (the rim pressed in over ``seal_s``) and ends with a
``relaxation_s`` at zero pressure, the head sealed where it stopped.

:meth:`Protocol.timeline` turns it into :class:`Segment` s with the head's position, the
pressure and the rim's descent at their ends (linear in between), so every condition of
the model is a piecewise-linear function of time (:class:`Timeline`). The dwell is split
into lift (:data:`LIFT_FRACTION` of it: the rim rises from its pre-compression to
``lift_mm`` above the skin), move and seal (the same fraction, back down).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from tissuebench.designspace.errors import DesignError, check_name, check_range

PHASES: tuple[str, ...] = ("seal", "ramp", "travel", "release", "lift", "move", "reseal",
                           "relaxation")
"""Phase names of a timeline (``lift``, ``move``, ``reseal``: the dwell's parts)."""

LIFT_FRACTION = 0.1
"""Share of a dwell the rim takes to lift off (and, at its end, to seal again)."""

MAX_TRAVEL_MM = 200.0
"""Longest total travel a protocol may ask for, mm (most of a forearm)."""


@dataclass(frozen=True)
class Protocol:
    """A treatment protocol (module docstring); every field checked at construction.

    Attributes:
        name: label (``cyclic``, ``continuous`` or free).
        pressure_kPa: negative pressure of every pressurisation, kPa, in (0, 101.325].
        count: pressurisations, in [1, 100].
        ramp_s: rise time of each pressurisation, s, in (0, 600].
        release_s: fall time of each, s, in (0, 600].
        dwell_s: time at zero pressure between two, s, in (0, 3600] (unused for one).
        step_mm: head move during each dwell, mm, in [0, 200].
        travel_mm: head travel under full pressure in each pressurisation, mm, in [0, 200].
        speed_mm_per_s: head speed under pressure, mm/s, in (0, 1000].
        relaxation_s: zero-pressure time after the last release, s, in (0, 1e5].
        seal_s: time the rim takes to press in at the start, s, in (0, 600].
    """

    name: str = "protocol"
    pressure_kPa: float = 13.3
    count: int = 1
    ramp_s: float = 1.0
    release_s: float = 0.01
    dwell_s: float = 1.0
    step_mm: float = 0.0
    travel_mm: float = 0.0
    speed_mm_per_s: float = 10.0
    relaxation_s: float = 120.0
    seal_s: float = 1.0

    def __post_init__(self) -> None:
        check_name("name", self.name)
        check_range("pressure_kPa", self.pressure_kPa, 0.0, 101.325, "kPa", low_open=True)
        if isinstance(self.count, bool) or not isinstance(self.count, (int, np.integer)):
            raise DesignError("count", self.count, "an integer in [1, 100]")
        check_range("count", self.count, 1, 100)
        for name, high in (("ramp_s", 600.0), ("release_s", 600.0), ("dwell_s", 3600.0),
                           ("relaxation_s", 1e5), ("seal_s", 600.0)):
            check_range(name, getattr(self, name), 0.0, high, "s", low_open=True)
        check_range("step_mm", self.step_mm, 0.0, MAX_TRAVEL_MM, "mm")
        check_range("travel_mm", self.travel_mm, 0.0, MAX_TRAVEL_MM, "mm")
        check_range("speed_mm_per_s", self.speed_mm_per_s, 0.0, 1000.0, "mm/s", low_open=True)
        if self.total_travel_mm > MAX_TRAVEL_MM:
            raise DesignError("travel_mm", self.travel_mm, f"a total travel <= "
                              f"{MAX_TRAVEL_MM:g} mm", f"count, step_mm and travel_mm give "
                              f"{self.total_travel_mm:g} mm")

    @property
    def pressure_MPa(self) -> float:
        return self.pressure_kPa * 1e-3

    @property
    def total_travel_mm(self) -> float:
        """Distance the head covers, mm: ``count`` travels and ``count - 1`` steps."""
        return self.count * self.travel_mm + (self.count - 1) * self.step_mm

    @property
    def treatment_s(self) -> float:
        """From the first ramp to the end of the last release, s."""
        return (self.count * (self.ramp_s + self.travel_mm / self.speed_mm_per_s
                              + self.release_s) + (self.count - 1) * self.dwell_s)

    def describe(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def timeline(self, precompression_mm: float, lift_mm: float) -> Timeline:
        """The segments of this protocol with the rim pressed in ``precompression_mm``
        (mm) when sealed and raised to ``lift_mm`` (mm) above the undeformed skin when
        lifted, the head's travel centred on ``y = 0``."""
        P, d0, up = self.pressure_MPa, float(precompression_mm), -float(lift_mm)
        y = -0.5 * self.total_travel_mm
        t = 0.0
        segs: list[Segment] = []

        def add(phase: str, cycle: int, dt: float, y1: float, p1: float, d1: float) -> None:
            nonlocal t, y
            last = segs[-1] if segs else None
            p0 = last.p1_MPa if last else 0.0
            dd0 = last.d1_mm if last else 0.0
            segs.append(Segment(phase, cycle, t, t + dt, y, y1, p0, p1, dd0, d1))
            t, y = t + dt, y1

        add("seal", 0, self.seal_s, y, 0.0, d0)
        for i in range(1, self.count + 1):
            add("ramp", i, self.ramp_s, y, P, d0)
            if self.travel_mm > 0.0:
                add("travel", i, self.travel_mm / self.speed_mm_per_s, y + self.travel_mm, P, d0)
            add("release", i, self.release_s, y, 0.0, d0)
            if i < self.count:
                edge = LIFT_FRACTION * self.dwell_s
                add("lift", i, edge, y, 0.0, up)
                add("move", i, self.dwell_s - 2 * edge, y + self.step_mm, 0.0, up)
                add("reseal", i, edge, y, 0.0, d0)
        add("relaxation", self.count, self.relaxation_s, y, 0.0, d0)
        return Timeline(tuple(segs))


@dataclass(frozen=True)
class Segment:
    """One phase of a timeline: ``[t0_s, t1_s]`` (s) with the head's position along the
    arm (mm), the pressure (MPa) and the rim's descent (mm) at both ends, linear between."""

    phase: str
    cycle: int
    t0_s: float
    t1_s: float
    y0_mm: float
    y1_mm: float
    p0_MPa: float
    p1_MPa: float
    d0_mm: float
    d1_mm: float


@dataclass(frozen=True)
class Timeline:
    """Piecewise-linear conditions of a protocol (:meth:`Protocol.timeline`)."""

    segments: tuple[Segment, ...]

    @property
    def end_s(self) -> float:
        return self.segments[-1].t1_s

    def segment(self, t: float) -> Segment:
        """The segment holding ``t`` (s): the one ending at or after it (an instant on a
        boundary belongs to the phase it ends)."""
        for s in self.segments:
            if t <= s.t1_s * (1 + 1e-12) + 1e-12:
                return s
        return self.segments[-1]

    def _at(self, t: float, a: str, b: str) -> float:
        s = self.segment(t)
        span = s.t1_s - s.t0_s
        r = 0.0 if span <= 0 else min(max((t - s.t0_s) / span, 0.0), 1.0)
        return float(getattr(s, a) + r * (getattr(s, b) - getattr(s, a)))

    def y_head_mm(self, t: float) -> float:
        """Head centre along the arm at ``t`` (s), mm."""
        return self._at(t, "y0_mm", "y1_mm")

    def pressure_MPa(self, t: float) -> float:
        """Suction pressure at ``t`` (s), MPa."""
        return self._at(t, "p0_MPa", "p1_MPa")

    def descent_mm(self, t: float) -> float:
        """Rim descent below the undeformed skin at ``t`` (s), mm (negative: lifted)."""
        return self._at(t, "d0_mm", "d1_mm")

    def phase(self, t: float) -> str:
        return self.segment(t).phase

    def instants(self, steps: dict[str, int], relaxation_first_s: float,
                 travel_step_mm: float) -> tuple[float, ...]:
        """Step end times (s): ``steps[phase]`` equal steps per segment, a travel in steps
        of at most ``travel_step_mm`` (mm), the relaxation geometric from
        ``relaxation_first_s`` (s) in ``steps["relaxation"]`` steps."""
        out: list[float] = []
        for s in self.segments:
            span = s.t1_s - s.t0_s
            if s.phase == "relaxation":
                n = max(int(steps["relaxation"]), 2)
                first = min(relaxation_first_s, 0.5 * span)
                out.extend(s.t0_s + np.geomspace(first, span, n))
                continue
            n = max(int(steps[s.phase]), 1)
            if s.phase in ("travel", "move"):
                n = max(n, int(np.ceil(abs(s.y1_mm - s.y0_mm) / travel_step_mm - 1e-9)))
            out.extend(s.t0_s + span * np.arange(1, n + 1) / n)
        t = np.asarray(out)
        keep = np.concatenate([[True], np.diff(t) > 1e-12 * max(t[-1], 1.0)])
        return tuple(float(v) for v in t[keep])


CYCLIC = Protocol(name="cyclic", count=5, ramp_s=1.0, release_s=0.01, dwell_s=1.0,
                  step_mm=10.0, travel_mm=0.0)
"""Five pressurisations of 13.3 kPa (1 s up, 0.01 s down), 1 s between them in which the
head lifts, moves 10 mm and seals: 40 mm in all."""

CONTINUOUS = Protocol(name="continuous", count=1, ramp_s=1.0, release_s=0.01,
                      travel_mm=40.0, speed_mm_per_s=10.0)
"""One 13.3 kPa ramp in 1 s, then 40 mm along the arm in 4 s under full pressure."""

PROTOCOLS: dict[str, Protocol] = {"cyclic": CYCLIC, "continuous": CONTINUOUS}
"""The presets by name."""


def protocol(name: str, **changes: Any) -> Protocol:
    """A preset by name (:data:`PROTOCOLS`), with fields replaced by ``changes``
    (validated as at construction)."""
    if name not in PROTOCOLS:
        raise DesignError("protocol", name, " or ".join(PROTOCOLS))
    names = [f.name for f in dataclasses.fields(Protocol)]
    unknown = sorted(set(changes) - set(names))
    if unknown:
        raise DesignError(unknown[0], changes[unknown[0]],
                          f"a field of Protocol ({', '.join(names)})")
    return dataclasses.replace(PROTOCOLS[name], **changes)
