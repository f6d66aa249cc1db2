"""Friction on the 3D models: readings against mu, and their convergence in the load step.

``rim``: the tests' small suction model (``tests.support.suction_fixtures``: the coarse
quarter forearm, 120 mm, one skin element, a 24 x 16 mm aperture, tight tolerances) at
``--pressure-kPa`` (13.3) with the contact rim's friction ``--mu`` (a list), the pressure
in fixed increments ``--steps`` (fractions of the target; a list: the increment study),
the rim lowered in ``--precompression-steps``. Prints per run the rise (from the
undeformed skin and from the seal), its change against the first mu, the Newton
iterations, the increments, the rim's largest tangential traction and the CPU time.

``head``: the as-built head (``lymphatouch-head``, ``suction-3d`` with its fibres) on the
nominal 300 mm forearm at ``--mesh`` (default), as ``tissuebench suction --friction MU``:
the pressure in the adaptive increments of the frictional path at each ``--mu`` (0: the
frictionless reading of that path), or in fixed increments ``--steps``.

``pin``: the stiffness meter on the short coarse 3D forearm (``forearm-short`` cut to
``--forearm-length-mm`` 60, ``--mesh coarse``, the ``indent-axisym`` tissue) to the
protocol's total force at each ``--mu``, the descent steps scaled by ``--step-scale``
(1: the defaults; 0.5 halves ``max_step_mm`` and ``touchdown_mm``).

Run ``python -m benchmarks.convergence_friction rim --mu 0,0.1,0.3,0.5,0.9`` (minutes a
run), ``... rim --mu 0.5 --steps 0.1,0.05,0.025`` (the increment study), ``... pin --mu
0,0.1,0.3,0.5,0.9`` (about 2 min a frictional run on one core), ``... head --mesh coarse``
(minutes a run), ``... head --mu 0.5 --steps 0.1,0.05`` (the default mesh: about 10
CPU-minutes a frictional run). Records:
docs/validation.md, Friction on the suction rim / on the 3D meter.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

if not __package__:  # run as a file: the repo root on the path, for `tests.support`
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v.strip()]


def rim(mus: list[float], steps: list[float], pressure_kPa: float, precompression: int
        ) -> list[dict[str, float]]:
    """One row per (mu, increment) of the small suction model (module docstring)."""
    from tests.support.suction_fixtures import SMALL_DESIGN, SMALL_FOREARM, small_settings
    from tissuebench.designspace import presets
    from tissuebench.physics.suction import suction_model

    rows: list[dict[str, float]] = []
    mesh = None
    for mu in mus:
        for step in steps:
            s = small_settings("contact", pressure_kPa)
            s = dataclasses.replace(
                s, contact=dataclasses.replace(s.contact, friction=mu),
                newton=dataclasses.replace(s.newton, unsymmetric_merit="natural"),
                first_step=step, max_step=step, min_step=min(s.min_step, step),
                precompression_steps=precompression)
            t0 = time.process_time()
            model = suction_model(SMALL_DESIGN, presets.tissue("suction-3d"), SMALL_FOREARM,
                                  s, mesh=mesh)
            mesh = model.body.mesh
            r = model.solve()
            skin = r.layers.set_index("layer").loc["skin"]
            rows.append(_row(mu, step, {"rise_mm": r.rise_mm,
                                        "suction_rise_mm": r.suction_rise_mm,
                                        "increments": r.stats["increments"]},
                             r.stats, skin, t0))
            _print(rows, "rise_mm")
    return rows


def head(mus: list[float], steps: list[float], mesh_level: str, symmetric: bool = False
         ) -> list[dict[str, float]]:
    """One row per (mu, increment) of the as-built head on the nominal forearm (module
    docstring); a step of 0 keeps ``tissuebench suction``'s adaptive increments;
    ``symmetric``: no stability check, so no branch switch (a frictionless solve then
    stays on the symmetric branch, a saddle past about 12 kPa on the default mesh)."""
    from tissuebench.designspace import presets
    from tissuebench.physics.suction import MESH_LEVELS, SuctionSettings, suction_model
    from tissuebench.studies.engine import friction_settings

    base = SuctionSettings()
    base = dataclasses.replace(base, mesh=dataclasses.replace(base.mesh,
                                                              **MESH_LEVELS[mesh_level]))
    rows: list[dict[str, float]] = []
    mesh = None
    for mu in mus:
        for step in steps:
            s = friction_settings(base, mu)  # mu = 0: the frictionless reading of that path
            if symmetric:
                s = dataclasses.replace(s, stability_check=False)
            if step > 0:
                s = dataclasses.replace(s, first_step=step, max_step=step,
                                        min_step=min(s.min_step, step))
            t0 = time.process_time()
            model = suction_model(presets.device("lymphatouch-head"),
                                  presets.tissue("suction-3d"),
                                  presets.forearm("forearm-nominal"), s, mesh=mesh)
            mesh = model.body.mesh
            r = model.solve()
            skin = r.layers.set_index("layer").loc["skin"]
            rows.append(_row(mu, step, {"rise_mm": r.rise_mm,
                                        "suction_rise_mm": r.suction_rise_mm,
                                        "increments": r.stats["increments"],
                                        "dofs": float(model.ndofs)},
                             r.stats, skin, t0))
            _print(rows, "rise_mm")
    return rows


def pin(mus: list[float], step_scale: float, length_mm: float) -> list[dict[str, float]]:
    """One row per mu of the short coarse 3D meter (module docstring)."""
    from tissuebench.designspace import presets
    from tissuebench.physics.indentation import forearm3d as fi
    from tissuebench.physics.indentation import replace_settings

    forearm = dataclasses.replace(presets.forearm("forearm-short"), length_mm=length_mm)
    base = fi.FOREARM_INDENT_SETTINGS
    rows: list[dict[str, float]] = []
    mesh = None
    for mu in mus:
        settings = replace_settings(base, contact__friction=mu,
                                    max_step_mm=base.max_step_mm * step_scale,
                                    touchdown_mm=base.touchdown_mm * step_scale)
        t0 = time.process_time()
        model = fi.ForearmIndentationModel(presets.device("stiffness-meter"),
                                           presets.tissue("indent-axisym"), forearm, settings,
                                           fi.FOREARM_INDENT_MESHES["coarse"], mesh=mesh)
        mesh = model.mesh
        r = model.solve()
        skin = next(row for row in r.layer_rows if row["layer"] == "skin")
        rows.append(_row(mu, step_scale, {"indenter_force_N": r.indenter_force_N,
                                          "descent_mm": r.descent_mm,
                                          "steps": r.stats["steps"]}, r.stats, skin, t0))
        _print(rows, "indenter_force_N")
    return rows


def _row(mu: float, step: float, reading: dict[str, float], stats: dict[str, float],
         skin: Any, t0: float) -> dict[str, float]:
    """A table row: mu, the step, the ``reading`` columns, the Newton iterations, the
    skin's (or rim's) largest tangential traction (kPa) and the CPU time since ``t0``."""
    return {"mu": mu, "step": step, **reading, "newton_iterations": stats["newton_iterations"],
            "max_tangential_traction_kPa": float(skin.get("max_tangential_traction_kPa", 0.0)),
            "cpu_s": time.process_time() - t0}


def _print(rows: list[dict[str, float]], reading: str) -> None:
    """The latest row, with its reading's change against the first row's (%)."""
    row = rows[-1]
    change = 100.0 * (row[reading] / rows[0][reading] - 1.0)
    print("  ".join(f"{k} {v:.7g}" for k, v in row.items()) + f"  change_pct {change:+.4f}",
          flush=True)


def main(argv: list[str] | None = None) -> list[dict[str, float]]:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("rim", help="the small suction model's rise")
    r.add_argument("--mu", default="0,0.1,0.3,0.5,0.9", help="friction coefficients")
    r.add_argument("--steps", default="0.1", help="pressure increments, fractions of the target")
    r.add_argument("--pressure-kPa", type=float, default=13.3)
    r.add_argument("--precompression-steps", type=int, default=2)
    h = sub.add_parser("head", help="the as-built suction head's rise on the nominal forearm")
    h.add_argument("--mu", default="0,0.1,0.3,0.5,0.9", help="friction coefficients")
    h.add_argument("--steps", default="0", help="fixed pressure increments, fractions of the "
                   "target; 0: tissuebench suction's adaptive increments")
    h.add_argument("--mesh", choices=("coarse", "default", "fine"), default="default")
    h.add_argument("--symmetric", action="store_true",
                   help="no stability check: no branch switch (the symmetric branch)")
    p = sub.add_parser("pin", help="the short coarse 3D meter's pin force")
    p.add_argument("--mu", default="0,0.1,0.3,0.5,0.9", help="friction coefficients")
    p.add_argument("--step-scale", type=float, default=1.0,
                   help="factor on max_step_mm and touchdown_mm")
    p.add_argument("--forearm-length-mm", type=float, default=60.0)
    args = ap.parse_args(argv)
    if args.what == "rim":
        return rim(_floats(args.mu), _floats(args.steps), args.pressure_kPa,
                   args.precompression_steps)
    if args.what == "head":
        return head(_floats(args.mu), _floats(args.steps), args.mesh, args.symmetric)
    return pin(_floats(args.mu), args.step_scale, args.forearm_length_mm)


if __name__ == "__main__":
    main()
