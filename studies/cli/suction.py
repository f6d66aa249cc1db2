"""``tissuebench suction``: a suction head on the 3D forearm, resumable from a checkpoint."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping
from typing import Any

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.serial import content_hash
from tissuebench.designspace.units import KPA
from tissuebench.studies.cli.calculix import add_deck_arg, deck_from_args, write_deck
from tissuebench.studies.cli.common import (
    DEFAULT_SUCTION_TISSUE, MESH_LEVEL_NAMES, SET_HELP, SUCTION_STEPPINGS, Progress, UsageError,
    add_device_args, add_fields_arg, add_forearm_args, diverged, fields_from_args,
    forearm_from_args, json_value, out_from_args, suction_from_args,
    suction_settings_from_args, tissue_from_args,
)
from tissuebench.studies.outputs import json_text, write_files

SUCTION_CHECKPOINT = "checkpoint.npz"
"""``suction --out DIR``: the solve's last converged increment, kept in DIR while it runs
(``physics.solver.checkpoint``); the same command run again resumes from it, and it is removed
when the solve ends."""


def suction_line(result: Any) -> str:
    """The one-line reading of a suction result."""
    st = result.stats
    return (f"rise {result.rise_mm:.3f} mm at {result.pressure_MPa / KPA:.3g} kPa "
            f"({result.suction_rise_mm:.3f} mm from the seal at "
            f"{result.sealed_rise_mm:.3f} mm); "
            f"{int(st['dofs'])} DOFs, {int(st['increments'])} increments, "
            f"{int(st['newton_iterations'])} Newton iterations, {st['wall_s']:.0f} s")


def _stability_text(negative_eigenvalues: float, branch_switch: float = 0.0) -> str:
    """``stable, `` / ``stable after a branch switch, `` / ``UNSTABLE (n negative
    eigenvalues), `` / nothing if not checked."""
    if not negative_eigenvalues >= 0:  # NaN: not checked
        return ""
    if negative_eigenvalues == 0:
        return "stable after a branch switch, " if branch_switch else "stable, "
    return f"UNSTABLE ({negative_eigenvalues:.0f} negative tangent eigenvalues), "


def cmd_suction(args: argparse.Namespace) -> int:
    from tissuebench.physics.solver.errors import SolverDivergence
    from tissuebench.physics.solver.newton import KRYLOV_COUNTERS
    from tissuebench.physics.suction import suction_model

    design = suction_from_args(args)
    tissue = tissue_from_args(args)
    forearm = forearm_from_args(args)
    settings = suction_settings_from_args(args)
    out = out_from_args(args)
    fields = fields_from_args(args)
    deck = deck_from_args(args, tissue)
    if deck is not None:
        from tissuebench.physics.deck.solid3d import DECK_RIMS

        if settings.rim not in DECK_RIMS:
            raise DesignError("--rim", settings.rim, " or ".join(DECK_RIMS) + " with --deck",
                              "the deck has no sliding rim")
        if settings.contact.friction > 0:
            raise UsageError("--deck writes frictionless contact only; drop --friction")
    progress = Progress(sys.stderr, args.quiet)
    t0 = time.perf_counter()
    progress(f"meshing {forearm.name} under {design.name or design.label} ({args.mesh} mesh)")
    model = suction_model(design, tissue, forearm, settings)
    h_fine = model.body.mesh.info["sizes"]["h_fine_mm"]  # scaled to a small aperture
    progress(f"solving: {model.ndofs} DOFs (h_fine {h_fine:.3g} mm), {tissue.name}, "
             f"to {model.pressure_MPa / KPA:g} kPa")
    count = [0]

    def on_row(row: Mapping[str, Any]) -> None:
        count[0] += 1
        progress(f"step {count[0]} ({row['phase']}): pressure {row['pressure_kPa']:.3f} kPa, "
                 f"rise {row['rise_mm']:.4f} mm, rim {row['rim_force_N']:.4f} N, "
                 f"{int(row['newton_iterations'])} Newton iterations, "
                 f"{_stability_text(row['negative_eigenvalues'], row.get('branch_switch', 0))}"
                 f"{time.perf_counter() - t0:.0f} s")

    checkpoint = None
    if out is not None:  # a rerun of the same command resumes a killed solve
        from tissuebench.physics.solver.checkpoint import Checkpoint
        from tissuebench.studies.engine.cache import code_fingerprint

        checkpoint = Checkpoint(out / SUCTION_CHECKPOINT, tag=code_fingerprint("suction-3d"))
        found = checkpoint.load(model.checkpoint_key())
        if found is not None:
            done = found[0]["rows"]
            count[0] = len(done)  # the steps go on numbering from the restored ones
            progress(f"resuming from {checkpoint.path} after step {len(done)} "
                     f"({done[-1]['phase']}, {done[-1]['pressure_kPa']:.3f} kPa)")
    writer = None
    if fields is not None:  # after a resume, the restored steps' files are kept from before
        from tissuebench.studies.fields import FieldWriter

        writer = FieldWriter.for_model(fields, model, first_step=count[0])
    try:
        result = model.solve(progress=on_row, checkpoint=checkpoint, states=writer)
    except SolverDivergence as exc:
        raise diverged(exc) from exc
    finally:
        progress.close()
    print(suction_line(result))
    if deck is not None:
        write_deck(deck, model, result)
    if writer is not None:
        paths, missing = writer.finish(result.curve.to_dict("records"))
        if missing:
            print(f"note: no field files for steps {missing[0]}-{missing[-1]} (solved before "
                  f"the resume without --fields {fields}); {paths[0].name} lists the others",
                  file=sys.stderr)
        for path in paths:
            print(f"wrote {path}")
    if out is not None:
        summary = result.summary()
        for key in ("dofs", "increments", "newton_iterations", "factorisations",
                    *KRYLOV_COUNTERS):
            summary[key] = int(summary[key])
        # The sizes the mesh was built on (scaled to a small aperture,
        # physics.suction.aperture_mesh_sizes), not only the level asked for.
        record = {"pressure_kPa": model.pressure_MPa / KPA, "mesh_level": args.mesh,
                  "rim": settings.rim, "stepping": settings.stepping,
                  "precision": settings.precision,
                  "krylov_iterations": settings.newton.krylov_iterations,
                  "mesh": dict(model.body.mesh.info["sizes"]),
                  "mesh_scale_semi_minor_mm": settings.mesh_scale_semi_minor_mm}
        if settings.contact.friction > 0:  # frictionless: the record (and its hash) as before
            record["friction"] = settings.contact.friction
        from tissuebench.studies.engine.cache import settings_dict
        from tissuebench.studies.provenance import provenance

        payload = {"command": "suction", **summary, "friction": settings.contact.friction,
                   "design": json_value(design),
                   "tissue": json_value(tissue), "forearm": json_value(forearm),
                   "settings": record,
                   "content_hash": content_hash(design, tissue, forearm, record),
                   "provenance": provenance(["suction-3d"], mesh_level=args.mesh,
                                            solver=settings_dict(settings))}
        written = write_files(out, {
            "result.json": json_text(payload),
            "curve.csv": result.curve.to_csv(index=False, lineterminator="\n"),
            "profiles.csv": result.profiles.to_csv(index=False, lineterminator="\n"),
        })
        for path in written.values():
            print(f"wrote {path}")
    return 0


def add_parser(sub: Any) -> None:
    """Register ``suction``."""
    p = sub.add_parser(
        "suction", help="solve the 3D forearm suction model of a suction head",
        description="Seal a suction head on the 3D forearm (rigid rim, frictionless unless "
        "--friction, pre-compressed), raise the negative pressure in the aperture and print the "
        "reading: the skin rise at the aperture centre. The default tissue is "
        f"{DEFAULT_SUCTION_TISSUE!r} (skin 1130 kPa with fibres, adipose 0.80 kPa).")
    add_device_args(p)
    p.add_argument("--tissue", default=DEFAULT_SUCTION_TISSUE,
                   help=f"tissue preset (default {DEFAULT_SUCTION_TISSUE})")
    add_forearm_args(p)
    p.add_argument("--set", action="append", metavar="LAYER.NAME=VALUE", help=SET_HELP)
    p.add_argument("--pressure-kPa", type=float, default=None,
                   help="suction pressure, kPa (default: the design's, 13.3 as built)")
    p.add_argument("--rim", choices=["contact", "slide", "bonded"], default=None,
                   help="rim condition: contact (rigid, frictionless, pre-compressed, "
                   "penalty contact with lift-off; the default), slide (frictionless, "
                   "pre-compressed, no lift-off) or bonded (skin under the rim held fixed)")
    p.add_argument("--stepping", choices=list(SUCTION_STEPPINGS), default=None,
                   help="adaptive (the default: the pressure in increments, a rise-pressure "
                   "curve in curve.csv) or direct (the reading alone: the target pressure "
                   "in one increment from the seal, descending the potential; several times "
                   "faster)")
    p.add_argument("--friction", type=float, default=0.0, metavar="MU",
                   help="Coulomb friction coefficient of the skin on the contact rim, >= 0 "
                   "(default 0: frictionless); the pressure then rises in adaptive "
                   "increments, each the next one's slip origin (not with --rim slide or "
                   "bonded, nor --stepping direct; docs/model.md, Friction)")
    p.add_argument("--mesh", choices=MESH_LEVEL_NAMES, default="default",
                   help="mesh level: coarse (aperture zone 4 mm, far field 24 mm; for "
                   "tests), default (3 mm), fine (2 mm); their errors: docs/validation.md")
    p.add_argument("--out", help="write result.json, curve.csv and profiles.csv here")
    add_fields_arg(p)
    add_deck_arg(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cmd_suction)
