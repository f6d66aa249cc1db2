"""``tissuebench indent``: an indenter on the axisymmetric block or the 3D forearm."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Callable, Mapping
from typing import Any

from tissuebench.designspace.serial import content_hash
from tissuebench.studies.cli.calculix import add_deck_arg, deck_from_args, write_deck
from tissuebench.studies.cli.common import (
    DEFAULT_INDENT_TISSUE, MESH_HELP, MESH_LEVEL_NAMES, SET_HELP, Progress, UsageError,
    add_device_args, add_fields_arg, add_forearm_args, diverged, fields_from_args,
    forearm_from_args, indenter_from_args, json_value, out_from_args, settings_from_args,
    settings_record, solve_with_progress, tissue_from_args,
)
from tissuebench.studies.outputs import json_text, write_files

INDENT_MODELS = ("axisym", "forearm3d")
"""``indent --model``: the axisymmetric flat block (fast) or the 3D forearm (high fidelity)."""


def reading_line(result: Any) -> str:
    """The one-line reading of an indentation result."""
    st = result.stats
    return (f"indenter force {result.indenter_force_N:.3f} N at total "
            f"{result.total_force_N:.3f} N (plate {result.plate_force_N:.3f} N), descent "
            f"{result.descent_mm:.3f} mm; {int(st['dofs'])} DOFs, {int(st['steps'])} steps, "
            f"{int(st['newton_iterations'])} Newton iterations, {st['wall_s']:.0f} s")


def _step_line(t0: float) -> Callable[[Mapping[str, float]], str]:
    count = [0]

    def line(row: Mapping[str, float]) -> str:
        count[0] += 1
        return (f"step {count[0]}: descent {row['descent_mm']:.4f} mm, total "
                f"{row['total_force_N']:.4f} N, indenter {row['indenter_force_N']:.4f} N, "
                f"{int(row['newton_iterations'])} Newton iterations, "
                f"{time.perf_counter() - t0:.0f} s")
    return line


def _indent_settings_from_args(args: argparse.Namespace) -> tuple[Any, dict[str, Any], Any]:
    """(settings, settings record, forearm or None) of ``indent --model``; validates all."""
    if args.friction != 0.0:  # refused by name before any model module is imported
        from tissuebench.physics.solver.contact import ContactSettings

        ContactSettings(friction=args.friction)
    if args.model != "forearm3d":
        for flag, value in (("--forearm", args.forearm),
                            ("--forearm-length-mm", args.forearm_length_mm),
                            ("--symmetry", args.symmetry)):
            if value is not None:
                raise UsageError(f"{flag} applies only to --model forearm3d")
        settings = settings_from_args(args, args.total_force_N)
        record = settings_record(settings, args.mesh)
        return *_with_friction(args, settings, record), None
    forearm = forearm_from_args(args)
    from tissuebench.physics.indentation import forearm3d as fi

    settings = dataclasses.replace(fi.FOREARM_INDENT_SETTINGS, total_force_N=args.total_force_N)
    record = {"total_force_N": args.total_force_N, "mesh_level": args.mesh,
              "model": "forearm3d", "forearm": json_value(forearm),
              "mesh": dataclasses.asdict(forearm_mesh(args))}
    return *_with_friction(args, settings, record), forearm


def _with_friction(args: argparse.Namespace, settings: Any, record: dict[str, Any]
                   ) -> tuple[Any, dict[str, Any]]:
    """``settings`` and ``record`` with ``--friction`` (validated: negative, NaN or above
    the bound is refused by name); frictionless, both as before (the record's hash too)."""
    if args.friction == 0.0:  # NaN is not: it goes on to be refused
        return settings, record
    from tissuebench.physics.indentation import replace_settings

    settings = replace_settings(settings, contact__friction=args.friction)
    return settings, {**record, "friction": settings.contact.friction}


def forearm_mesh(args: argparse.Namespace) -> Any:
    """The 3D meter's mesh sizes of ``--mesh``, with ``--symmetry`` if given."""
    from tissuebench.physics.indentation import forearm3d as fi

    sizes = fi.FOREARM_INDENT_MESHES[args.mesh]
    return sizes if args.symmetry is None else dataclasses.replace(sizes, symmetry=args.symmetry)


def cmd_indent(args: argparse.Namespace) -> int:
    from tissuebench.physics.solver.errors import SolverDivergence

    design = indenter_from_args(args)
    tissue = tissue_from_args(args)
    settings, record, forearm = _indent_settings_from_args(args)
    out = out_from_args(args)
    fields = fields_from_args(args)
    deck = deck_from_args(args, tissue)
    if deck is not None and settings.contact.friction > 0:
        raise UsageError("--deck writes frictionless contact only; drop --friction")
    progress = Progress(sys.stderr, args.quiet)
    t0 = time.perf_counter()
    progress(f"meshing {design.name or design.label} on {tissue.name} ({args.model}, "
             f"{args.mesh} mesh)")
    model: Any
    if forearm is None:
        from tissuebench.physics.indentation import AxisymIndentationModel

        model = AxisymIndentationModel(design, tissue, settings)
    else:
        from tissuebench.physics.indentation import forearm3d as fi

        model = fi.ForearmIndentationModel(design, tissue, forearm, settings,
                                           forearm_mesh(args))
    progress(f"solving: {model.ndofs} DOFs, to a total force of {settings.total_force_N:g} N")
    line = _step_line(t0)
    writer = None
    if fields is not None:
        from tissuebench.studies.fields import FieldWriter

        writer = FieldWriter.for_model(fields, model)
    try:
        result = solve_with_progress(model, lambda row: progress(line(row)), writer)
    except SolverDivergence as exc:
        raise diverged(exc) from exc
    finally:
        progress.close()
    print(reading_line(result))
    if deck is not None:
        write_deck(deck, model, result)
    if writer is not None:
        for path in writer.finish(list(result.curve_rows))[0]:
            print(f"wrote {path}")
    if out is not None:
        summary = result.summary()
        for key in ("dofs", "steps", "newton_iterations", "factorisations"):
            summary[key] = int(summary[key])
        from tissuebench.studies.engine.cache import settings_dict
        from tissuebench.studies.provenance import provenance

        kind = "indentation-axisym" if forearm is None else "indentation-forearm3d"
        payload = {"command": "indent", **summary, "friction": settings.contact.friction,
                   "design": json_value(design),
                   "tissue": json_value(tissue), "settings": record,
                   "content_hash": content_hash(design, tissue, record),
                   "provenance": provenance([kind], mesh_level=args.mesh,
                                            solver=settings_dict(settings))}
        written = write_files(out, {
            "result.json": json_text(payload),
            "curve.csv": result.curve_csv(),
        })
        for path in written.values():
            print(f"wrote {path}")
    return 0


def add_parser(sub: Any) -> None:
    """Register ``indent``."""
    p = sub.add_parser(
        "indent", help="solve the axisymmetric indentation model of an indenter design",
        description="Load an indenter onto the layered block (axisymmetric FE model) to a "
        "total force and print the reading: the indenter force there. The default tissue is "
        f"{DEFAULT_INDENT_TISSUE!r}, the no-fibre parameter set fitted with the "
        "axisymmetric model (skin 210 kPa, adipose 1.92 kPa, muscle 100 kPa).")
    add_device_args(p)
    p.add_argument("--tissue", default=DEFAULT_INDENT_TISSUE,
                   help=f"tissue preset (default {DEFAULT_INDENT_TISSUE}: the axisymmetric, "
                   "no-fibre fit)")
    p.add_argument("--set", action="append", metavar="LAYER.NAME=VALUE", help=SET_HELP)
    p.add_argument("--total-force-N", type=float, default=3.93,
                   help="total force of the reading, N (default 3.93)")
    p.add_argument("--mesh", choices=MESH_LEVEL_NAMES, default="default", help=MESH_HELP)
    p.add_argument("--model", choices=INDENT_MODELS, default="axisym",
                   help="axisym (default: the flat layered block, fast) or forearm3d (the "
                   "device pressed radially onto the 3D forearm cylinder; --mesh coarse / "
                   "default / fine: minutes to hours a reading; docs/performance.md)")
    add_forearm_args(p, "--model forearm3d: ")
    p.add_argument("--symmetry", choices=("quarter", "half"), default=None,
                   help="--model forearm3d: quarter model with the bones mirrored at their "
                   "mean radius, or half model with the bones as they are (default: the "
                   "mesh level's, quarter; docs/validation.md, Forearm symmetry)")
    p.add_argument("--friction", type=float, default=0.0, metavar="MU",
                   help="Coulomb friction coefficient of the skin on the pin, rod and plate, "
                   ">= 0 (default 0: frictionless), either model; the descent is then "
                   "stepped to the end (docs/model.md, Friction)")
    p.add_argument("--out", help="write result.json and curve.csv into this directory")
    add_fields_arg(p)
    add_deck_arg(p)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress lines on stderr")
    p.set_defaults(func=cmd_indent)
