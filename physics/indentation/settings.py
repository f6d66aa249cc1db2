"""Settings and result of the stiffness meter's indentation models, and the named mesh
levels."""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
from dataclasses import dataclass, field
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from tissuebench.designspace.errors import check_choice, check_fields, check_order, check_range
from tissuebench.meshing.axisym import AxisymMeshSizes
from tissuebench.physics.solver.contact import ContactSettings
from tissuebench.physics.solver.kernel import TRI_ORDERS
from tissuebench.physics.solver.linsolve import PRECISIONS
from tissuebench.physics.solver.materials import DEFAULT_SMOOTHING
from tissuebench.physics.solver.newton import NewtonSettings

if TYPE_CHECKING:
    import pandas as pd

TARGET_TOTAL_FORCE_N = 3.93
"""The protocol's total force: the reading is the indenter force at 3.93 N total."""


@dataclass(frozen=True)
class IndentationSettings:
    """Solver settings of the axisymmetric indentation model.

    Attributes:
        total_force_N: total force at which the reading is taken, N (default 3.93).
        mesh: mesh sizes of the block.
        contact: contact penalty and gap tolerance.
        newton: Newton tolerances.
        first_step_mm: first descent increment, mm (small: a full first step into the
            undeformed skin inverts elements at the pin edge).
        touchdown_mm: steps are cut so that skin not yet in contact is predicted to
            penetrate by at most this much at the next step, mm. The problem is
            path-independent, so the load path needs only as many steps as Newton needs:
            0.3 mm lets the plate land in one step (docs/performance.md, Touchdown step).
        max_step_mm: largest descent increment, mm.
        min_step_mm: smallest increment before giving up, mm.
        force_rtol: relative tolerance on the total force at the end point (1e-4: 0.4 mN
            of 3.93 N; the reading changes by ~0.1 times that).
        intorder: quadrature order of the P2 triangles (4: 6 points, exact for the
            linear-elastic stiffness with the 2 pi r weight to one order more).
        contact_intorder: quadrature order on the skin-surface facets where the gap is
            enforced (7: 4 Gauss points per P2 facet, so the device cannot poke between
            contact points at a pin corner).
        fibre_smoothing: width of the C1 band that rounds the fibre toe, a strain (see
            ``physics.solver.materials``); the effective toe shifts by half of it.
        path_rtol: Newton tolerance (relative, as ``newton.rtol``) on the intermediate
            load steps and material stages: the problem is path-independent, so only the
            end point needs ``newton.rtol``; intermediate states seed the next predictor
            and are the curve's inner rows. Set it to ``newton.rtol`` where inner rows
            are data (calibration to a curve). Effect: docs/performance.md, Path tolerance.
        force_jump_fraction: once a load step carries this fraction of the target
            force, go to the target in one force-controlled equilibrium
            (:mod:`physics.indentation.force_control`); the curve then has no rows in
            between. On failure the steps go on, and the jump is tried again at 4 times
            the force and at least ``stepping.JUMP_RETRY_FRACTION`` of the target. None:
            descent steps to the end (a full curve: calibration, ``tissuebench indent``,
            the dashboards' loading curves). The default 1e-4 jumps from the first load
            step in contact: each descent step before the jump pays its own fibre
            engagement, the jump crosses it once (docs/performance.md, Force jump).
        contact_margin_mm: skin beyond plate radius + margin is not a contact candidate.
        max_descent_mm: stop (and raise) if the target is not reached by this descent.
        precision: Cholesky factors of the tangents, ``"double"`` or ``"mixed"`` (single
            precision, each solve refined in double: ``physics.solver.linsolve``). Mixed
            pays where the factorisation dominates, on the 3D forearm
            (docs/performance.md, Forearm indentation).
    """

    total_force_N: float = TARGET_TOTAL_FORCE_N
    mesh: AxisymMeshSizes = field(default_factory=AxisymMeshSizes)
    contact: ContactSettings = field(default_factory=ContactSettings)
    newton: NewtonSettings = field(default_factory=NewtonSettings)
    first_step_mm: float = 0.02
    touchdown_mm: float = 0.3
    max_step_mm: float = 1.0
    min_step_mm: float = 1e-4
    force_rtol: float = 1e-4
    intorder: int = 4
    contact_intorder: int = 7
    fibre_smoothing: float = DEFAULT_SMOOTHING
    path_rtol: float = 1e-3
    force_jump_fraction: float | None = 1e-4
    contact_margin_mm: float = 3.0
    max_descent_mm: float = 12.0
    precision: str = "double"

    def __post_init__(self) -> None:
        check_range("total_force_N", self.total_force_N, 0.0, 100.0, "N", low_open=True)
        check_range("first_step_mm", self.first_step_mm, 1e-5, 5.0, "mm")
        check_range("max_step_mm", self.max_step_mm, self.first_step_mm, 10.0, "mm")
        check_range("min_step_mm", self.min_step_mm, 1e-9, self.first_step_mm, "mm")
        check_range("force_rtol", self.force_rtol, 1e-10, 1e-2)
        check_order("intorder", self.intorder, TRI_ORDERS)
        check_range("path_rtol", self.path_rtol, self.newton.rtol, 0.1)
        if self.force_jump_fraction is not None:
            check_range("force_jump_fraction", self.force_jump_fraction, 0.0, 1.0,
                        low_open=True)
        check_range("max_descent_mm", self.max_descent_mm, 0.1, 100.0, "mm")
        check_choice("precision", self.precision, PRECISIONS)


@dataclass(frozen=True)
class IndentationResult:
    """What one indentation solve produced.

    The curve and the layer peaks are kept as rows; :attr:`curve` and :attr:`layers` build
    their DataFrames on first use, so a single reading never imports pandas (start-up:
    docs/performance.md, Start-up).

    Attributes:
        indenter_force_N: the reading: indenter force at the target total force, N.
        total_force_N: total force reached (the target within ``force_rtol``), N.
        plate_force_N: plate force at the target, N.
        descent_mm: rigid descent of the device at the target, mm.
        curve_rows: one row per converged step: ``descent_mm, total_force_N,
            plate_force_N, indenter_force_N, contact_radius_mm, pin_contact_radius_mm,
            newton_iterations``.
        layer_rows: per layer: ``max_von_mises_kPa`` and ``max_log_strain`` with the
            reference (r, z) in mm where each occurs; with friction the skin's row also
            ``max_contact_pressure_kPa``, ``max_tangential_traction_kPa`` and
            ``tangential_traction_r_mm`` (:func:`stepping.contact_peaks`).
        stats: ``dofs, steps, newton_iterations, factorisations, wall_s, assembly_s,
            solve_s``.
    """

    indenter_force_N: float
    total_force_N: float
    plate_force_N: float
    descent_mm: float
    curve_rows: tuple[Mapping[str, float], ...]
    layer_rows: tuple[Mapping[str, Any], ...]
    stats: dict[str, float]

    @functools.cached_property
    def curve(self) -> pd.DataFrame:
        """:attr:`curve_rows` as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(list(self.curve_rows))

    @functools.cached_property
    def layers(self) -> pd.DataFrame:
        """:attr:`layer_rows` as a DataFrame."""
        import pandas as pd

        return pd.DataFrame(list(self.layer_rows))

    def curve_csv(self) -> str:
        """:attr:`curve_rows` as CSV text (header, then a line per step; floats as their
        shortest round-trip text, as ``DataFrame.to_csv`` writes them)."""
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(self.curve_rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(_plain(row) for row in self.curve_rows)
        return buf.getvalue()

    def summary(self) -> dict[str, Any]:
        """Flat JSON-able summary (result.json)."""
        out: dict[str, Any] = {
            "indenter_force_N": self.indenter_force_N,
            "total_force_N": self.total_force_N,
            "plate_force_N": self.plate_force_N,
            "descent_mm": self.descent_mm,
        }
        out.update(self.stats)
        out["layers"] = [_plain(row) for row in self.layer_rows]
        return out


def _plain(row: Mapping[str, Any]) -> dict[str, Any]:
    """``row`` with numpy scalars as Python numbers (their text and JSON are Python's)."""
    return {k: v.item() if hasattr(v, "item") else v for k, v in row.items()}


def replace_settings(settings: IndentationSettings, **changes: Any) -> IndentationSettings:
    """``dataclasses.replace`` that also accepts ``mesh__h_fine_mm=...`` style keys."""
    nested: dict[str, dict[str, Any]] = {}
    flat: dict[str, Any] = {}
    for key, value in changes.items():
        if "__" in key:
            outer, inner = key.split("__", 1)
            nested.setdefault(outer, {})[inner] = value
        else:
            flat[key] = value
    for outer, inner_changes in nested.items():
        flat[outer] = dataclasses.replace(getattr(settings, outer), **inner_changes)
    return dataclasses.replace(settings, **flat)


def settings_with_mesh(sizes: Mapping[str, Any],
                       settings: IndentationSettings | None = None) -> IndentationSettings:
    """``settings`` (default: the defaults) with the mesh sizes in ``sizes`` (field name
    of ``AxisymMeshSizes`` -> value, mm) replaced: a study's or the CLI's mesh level.

    Raises:
        DesignError: a name that is not a field of ``AxisymMeshSizes`` (``mesh.NAME``), or
            a size out of its range.
    """
    check_fields("mesh", sizes, AxisymMeshSizes)
    return replace_settings(settings or IndentationSettings(),
                            **{f"mesh__{k}": v for k, v in sizes.items()})


MESH_LEVELS: dict[str, dict[str, float]] = {
    "coarse": {"h_fine_mm": 0.4, "h_contact_mm": 4.0},
    "default": {},
    "fine": {"h_fine_mm": 0.05, "h_contact_mm": 0.5},
}
"""Named mesh levels (``--mesh``, a study's ``mesh``): changes to
:class:`tissuebench.meshing.axisym.AxisymMeshSizes`, mm; apply with :func:`settings_with_mesh`."""
