"""The conditions of a porohyperelastic problem and the instants it is stepped through.

A :class:`PoroProblem` is a :class:`formulation.PoroKernel` with its conditions, each a
function of the time ``t`` (s): prescribed displacements (:class:`Fixed`), rigid
frictionless plates whose DOFs share one displacement under a force history
(:class:`Plate`), dead surface loads (:class:`Load`), prescribed pore pressures
(:class:`PorePressure`: ``p = 0`` is free drainage; every other boundary is impermeable)
and an optional extra term on the displacement (contact, follower loads). A
:class:`Schedule` lists the instants and how the steps reach them
(:func:`stepping.run`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray

from tissuebench.designspace.errors import DesignError, check_range
from tissuebench.physics.poro.formulation import PoroKernel

Array = NDArray[np.float64]
History = Union[float, Callable[[float], float]]
"""A value or a function of the time (s)."""
Extra = Callable[[float, Array], tuple[Array, Union[sp.spmatrix, None]]]
"""``(t_s, u_mm) -> (forces N (ndofs_u,), their tangent N/mm or None)``: a term added to
the displacement residual (contact penalty, a follower pressure...)."""


def value_at(h: History, t: float) -> float:
    """The value of ``h`` at ``t`` (s)."""
    return float(h(t)) if callable(h) else float(h)


@dataclass(frozen=True)
class Fixed:
    """Prescribed displacement ``value_mm(t)`` (mm) on ``dofs`` (displacement DOFs, e.g.
    ``kernel.facet_displacement_dofs``); ``name``: report its reaction (N) as
    ``<name>_reaction_N``."""

    dofs: ArrayLike
    value_mm: History = 0.0
    name: str = ""


@dataclass(frozen=True)
class Plate:
    """A rigid frictionless plate: the displacement DOFs ``dofs`` (one component) move
    together, loaded by ``force_N(t)`` (N; plane strain N/mm) along that component's
    positive direction; its displacement is reported as ``<name>_mm``."""

    dofs: ArrayLike
    force_N: History
    name: str = "plate"


@dataclass(frozen=True)
class Load:
    """A dead load ``factor(t) * vector``: ``vector`` the nodal forces of a unit load
    (``kernel.surface_load``: N per MPa), ``factor`` in MPa."""

    vector: ArrayLike
    factor: History


@dataclass(frozen=True)
class PorePressure:
    """Prescribed pore pressure ``value_MPa(t)`` (MPa) on pressure DOFs (e.g.
    ``kernel.facet_pressure_dofs``); 0 is free drainage."""

    dofs: ArrayLike
    value_MPa: History = 0.0


@dataclass(frozen=True, eq=False)
class PoroProblem:
    """A kernel with its conditions (module docstring); ``extra``: see :data:`Extra`."""

    kernel: PoroKernel
    fixed: Sequence[Fixed] = ()
    plates: Sequence[Plate] = ()
    loads: Sequence[Load] = ()
    pore_pressure: Sequence[PorePressure] = ()
    extra: Extra | None = None

    def __post_init__(self) -> None:
        k = self.kernel
        seen = np.zeros(k.ndofs, dtype=bool)
        groups: tuple[tuple[str, Sequence[Fixed | Plate | PorePressure], int, int], ...] = (
            ("fixed", self.fixed, 0, k.ndofs_u), ("plates", self.plates, 0, k.ndofs_u),
            ("pore_pressure", self.pore_pressure, k.ndofs_u, k.ndofs))
        for what, items, lo, hi in groups:
            for i, c in enumerate(items):
                d = np.asarray(c.dofs, dtype=np.int64)
                if d.ndim != 1 or d.size == 0 or d.min() < lo or d.max() >= hi:
                    raise DesignError(f"{what}[{i}].dofs", f"{d.size} DOFs",
                                      f"a non-empty set of DOFs in [{lo}, {hi})")
                if np.any(seen[d]):
                    raise DesignError(f"{what}[{i}].dofs", f"{int(seen[d].sum())} DOFs",
                                      "DOFs under no other condition")
                seen[d] = True
        for i, load in enumerate(self.loads):
            if np.shape(load.vector) != (k.ndofs_u,):
                raise DesignError(f"loads[{i}].vector", np.shape(load.vector),
                                  f"nodal forces of shape ({k.ndofs_u},)")

    def describe(self) -> dict[str, Any]:
        """The conditions' layout (not their histories) as JSON-able values."""
        return {"fixed": [c.name for c in self.fixed], "plates": [c.name for c in self.plates],
                "loads": len(self.loads), "pore_pressure": len(self.pore_pressure),
                "extra": self.extra is not None}

    def arrays(self) -> list[np.ndarray]:
        """The DOF sets and load vectors (a checkpoint's key)."""
        sets: list[Fixed | Plate | PorePressure] = [*self.fixed, *self.plates,
                                                    *self.pore_pressure]
        out = [np.asarray(c.dofs) for c in sets]
        return out + [np.asarray(load.vector, dtype=float) for load in self.loads]


@dataclass(frozen=True)
class Schedule:
    """The instants of a run (s) and how steps reach them.

    Attributes:
        times_s: increasing instants after 0; every step ends on one (prescribed) or the
            adaptive steps land on each (they are reported either way).
        adaptive: False: one step per interval (halved where Newton fails); True: steps
            grown by ``growth`` after an easy step (at most ``easy_iterations`` Newton
            iterations), halved after a failure, within ``[dt_min_s, dt_max_s]``.
        dt_initial_s: the first adaptive step, s (None: the first interval).
        dt_min_s: smallest step before the run gives up, s.
        dt_max_s: largest adaptive step, s.
        growth: adaptive step growth factor (> 1).
        easy_iterations: Newton iterations of a step that let the next one grow.
        undrained_start: first solve the instantaneous response at ``t = 0`` (a step of
            ``dt = 0``: no time for the fluid to move) under the conditions at ``t = 0``.
    """

    times_s: tuple[float, ...]
    adaptive: bool = False
    dt_initial_s: float | None = None
    dt_min_s: float = 1e-12
    dt_max_s: float = math.inf
    growth: float = 1.5
    easy_iterations: int = 4
    undrained_start: bool = False

    def __post_init__(self) -> None:
        t = np.asarray(self.times_s, dtype=float)
        if t.ndim != 1 or t.size == 0 or not np.all(np.isfinite(t)) or t[0] <= 0.0 \
                or np.any(np.diff(t) <= 0.0):
            raise DesignError("times_s", f"{t.size} instants", "increasing instants > 0 s")
        check_range("dt_min_s", self.dt_min_s, 0.0, float(t[-1]), "s", low_open=True)
        if not (isinstance(self.dt_max_s, (int, float)) and self.dt_max_s >= self.dt_min_s):
            raise DesignError("dt_max_s", self.dt_max_s, f"[{self.dt_min_s:g}, inf] s")
        check_range("growth", self.growth, 1.0, 10.0, low_open=True)
        check_range("easy_iterations", self.easy_iterations, 0, 100)
        if self.dt_initial_s is not None:
            check_range("dt_initial_s", self.dt_initial_s, self.dt_min_s, float(t[-1]), "s")

    @classmethod
    def uniform(cls, end_s: float, steps: int, **kw: Any) -> Schedule:
        """``steps`` equal steps to ``end_s``."""
        check_range("steps", steps, 1, 10**7)
        return cls(tuple(float(v) for v in np.linspace(0.0, end_s, int(steps) + 1)[1:]), **kw)

    @classmethod
    def geometric(cls, end_s: float, first_s: float, steps: int,
                  max_step_s: float | None = None, **kw: Any) -> Schedule:
        """``steps`` steps growing geometrically from ``first_s`` to end at ``end_s``
        (diffusion: the early response changes fastest), each longer than ``max_step_s``
        (s) split into equal ones (backward Euler's error on the slow late decay)."""
        check_range("steps", steps, 2, 10**7)
        check_range("first_s", first_s, 0.0, end_s, "s", low_open=True, high_open=True)
        t = np.geomspace(first_s, end_s, int(steps))
        if max_step_s is not None:
            check_range("max_step_s", max_step_s, 0.0, end_s, "s", low_open=True)
            edges = np.concatenate([[0.0], t])
            parts = [np.linspace(a, b, int(np.ceil((b - a) / max_step_s - 1e-9)) + 1)[1:]
                     for a, b in zip(edges[:-1], edges[1:])]
            t = np.concatenate(parts)
        return cls(tuple(float(v) for v in t), **kw)

    def describe(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["times_s"] = list(self.times_s)
        d["dt_max_s"] = None if math.isinf(self.dt_max_s) else self.dt_max_s
        return d
