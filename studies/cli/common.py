"""What every ``tissuebench`` command shares: exit codes and errors, the device, tissue,
forearm and output arguments, and progress lines.

Every subcommand validates its whole input before it meshes, solves or writes anything;
invalid input exits with status 2 (:data:`EXIT_BAD_INPUT`) and one line naming the field
and the allowed range. A solver divergence exits with status 3 (:data:`EXIT_DIVERGED`),
naming the reason and the last converged load. Heavy imports (gmsh, scikit-fem) happen
inside the subcommands that need them.
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TextIO

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError, shown
from tissuebench.designspace.indenter import IndenterDesign
from tissuebench.designspace.serial import load, to_json
from tissuebench.designspace.tissue import LAYER_NAMES, TissueStack
from tissuebench.designspace.units import GPA, KPA, PERCENT
from tissuebench.designspace.suction import SuctionHeadDesign
from tissuebench.studies.outputs import check_out_dir

EXIT_BAD_INPUT = 2

EXIT_DIVERGED = 3

SET_NAMES: dict[str, tuple[str, float]] = {
    "E_kPa": ("E_MPa", KPA),
    "E_MPa": ("E_MPa", 1.0),
    "nu": ("nu", 1.0),
    "eps0_percent": ("eps0", PERCENT),
    "eps0": ("eps0", 1.0),
    "E_f_MPa": ("E_f_MPa", 1.0),
    "E_f_GPa": ("E_f_MPa", GPA),
    "thickness_mm": ("thickness_mm", 1.0),
}
"""``--set layer.NAME=value``: NAME -> (Layer field, factor to internal units)."""

DEFAULT_INDENT_TISSUE = "indent-axisym"

DEFAULT_SUCTION_TISSUE = "suction-3d"

DEFAULT_FOREARM = "forearm-nominal"

SUCTION_STEPPINGS = ("adaptive", "direct")
"""``physics.suction.STEPPINGS``, spelled here so that the parser needs no physics import
(``tests/test_suction_cli.py`` checks that the two agree)."""

MESH_LEVEL_NAMES = ("coarse", "default", "fine")
"""``--mesh``: the keys of ``physics.indentation.MESH_LEVELS`` and of
``physics.suction.MESH_LEVELS``, spelled here for the same reason (``tests/test_startup.py``
checks that the three agree)."""


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class SolveFailed(Exception):
    """The solver diverged (exit status 3); the message names reason and last load."""


def read_toml(path: str, flag: str = "--config") -> dict[str, Any]:
    """The table of a TOML file given as ``flag``, read as every input file is
    (:func:`designspace.inputs.read_input_text`: size, encoding, permissions) and nested
    at most :data:`designspace.inputs.MAX_NESTING` deep; invalid TOML (tomllib's message,
    with line and column) and integers past Python's 4300-digit limit are refused too."""
    import tomllib

    from tissuebench.designspace.inputs import MAX_NESTING, check_nesting, read_input_text

    text = read_input_text(path, flag, "a TOML file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise DesignError(flag, path, "a valid TOML file", str(exc)) from None
    except RecursionError:
        raise DesignError(flag, path, f"at most {MAX_NESTING} levels of nested tables or "
                          "arrays", "nested too deep") from None
    except ValueError:  # int() past Python's limit of 4300 digits
        raise DesignError(flag, path, "a valid TOML file",
                          "it has an integer of more than 4300 digits") from None
    check_nesting(data, flag)
    return data


def device_from_args(args: argparse.Namespace) -> IndenterDesign | SuctionHeadDesign:
    """The device named by ``--preset`` or read from ``--design``."""
    if bool(args.preset) == bool(args.design):
        raise UsageError("give exactly one of --preset NAME or --design FILE.json")
    if args.preset:
        return presets.device(args.preset)
    from tissuebench.studies.devices import DESIGN_CLASSES

    value = load(args.design, kinds=("indenter", "suction"))
    if not isinstance(value, DESIGN_CLASSES):
        raise DesignError("kind", getattr(value, "kind", None), "'indenter' or 'suction'")
    return value  # type: ignore[return-value]  # one of DESIGN_CLASSES


def add_device_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", help="device preset name (see `tissuebench presets`)")
    p.add_argument("--design", help="design JSON file (as written by export: design.json)")


def indenter_from_args(args: argparse.Namespace) -> IndenterDesign:
    """The indenter of ``--preset`` / ``--design``."""
    design = device_from_args(args)
    if not isinstance(design, IndenterDesign):
        what = f"--preset {args.preset}" if args.preset else f"--design {args.design}"
        raise UsageError(f"{what} is a suction head; suction heads are solved by "
                         "`tissuebench suction`")
    return design


def suction_from_args(args: argparse.Namespace) -> SuctionHeadDesign:
    """The suction head of ``--preset`` / ``--design`` (default the as-built head)."""
    if not args.preset and not args.design:
        from tissuebench.studies.devices import SUCTION_HEAD

        args.preset = SUCTION_HEAD.base_preset
    design = device_from_args(args)
    if not isinstance(design, SuctionHeadDesign):
        what = f"--preset {args.preset}" if args.preset else f"--design {args.design}"
        raise UsageError(f"{what} is an indenter; indenters are solved by `tissuebench indent`")
    return design


def parse_set(item: str) -> tuple[str, float | None]:
    """``skin.E_kPa=130`` -> (``skin.E_MPa``, 0.13); ``skin.eps0=none`` removes the fibres."""
    allowed = (f"layer.NAME=value with layer in {', '.join(LAYER_NAMES)} and NAME in "
               + ", ".join(SET_NAMES))
    path, sep, text = item.partition("=")
    layer, dot, name = path.strip().partition(".")
    if not sep or not dot or layer not in LAYER_NAMES or name not in SET_NAMES:
        raise DesignError("--set", item, allowed)
    attr, factor = SET_NAMES[name]
    if attr == "eps0" and text.strip().lower() == "none":
        return f"{layer}.eps0", None
    try:
        value = float(text)
    except ValueError:
        raise DesignError(f"--set {path}", text, "a number" + (
            " or none" if attr == "eps0" else "")) from None
    return f"{layer}.{attr}", value * factor


def tissue_from_args(args: argparse.Namespace) -> TissueStack:
    stack = presets.tissue(args.tissue)
    for item in args.set or []:
        path, value = parse_set(item)
        try:
            stack = stack.with_parameter(path, value)
        except DesignError as exc:
            raise DesignError(f"--set {exc.field}", exc.value, exc.allowed,
                              f"given as {shown(item)}") from None
    if args.set:
        stack = dataclasses.replace(stack, name=f"{args.tissue}+" + ",".join(args.set))
    return stack


def settings_from_args(args: argparse.Namespace, total_force_N: float) -> Any:
    from tissuebench.physics.indentation import MESH_LEVELS, IndentationSettings, settings_with_mesh

    # The command writes the loading curve: descent steps all the way (no force jump).
    return settings_with_mesh(MESH_LEVELS[args.mesh], IndentationSettings(
        total_force_N=total_force_N, force_jump_fraction=None))


def suction_settings_from_args(args: argparse.Namespace) -> Any:
    from tissuebench.physics.suction import MESH_LEVELS as SUCTION_MESH_LEVELS
    from tissuebench.physics.suction import SuctionSettings

    base = SuctionSettings()
    mesh = dataclasses.replace(base.mesh, **SUCTION_MESH_LEVELS[args.mesh])
    pressure = None if args.pressure_kPa is None else args.pressure_kPa * KPA
    rim = base.rim if args.rim is None else args.rim
    stepping = getattr(args, "stepping", None) or base.stepping
    friction = getattr(args, "friction", 0.0)
    contact = base.contact if friction == 0.0 else dataclasses.replace(  # NaN is refused
        base.contact, friction=friction)
    return dataclasses.replace(base, mesh=mesh, rim=rim, pressure_MPa=pressure,
                               stepping=stepping, contact=contact)


def forearm_from_args(args: argparse.Namespace) -> Any:
    """The forearm of ``--forearm`` (default the nominal one), shortened to
    ``--forearm-length-mm`` if given (validated: the field, value and range on error)."""
    forearm = presets.forearm(args.forearm or DEFAULT_FOREARM)
    if args.forearm_length_mm is not None:
        forearm = dataclasses.replace(forearm, length_mm=args.forearm_length_mm)
    return forearm


def add_forearm_args(p: argparse.ArgumentParser, what: str = "") -> None:
    p.add_argument("--forearm", default=None,
                   help=f"{what}forearm preset (default {DEFAULT_FOREARM})")
    p.add_argument("--forearm-length-mm", type=float, default=None,
                   help=f"{what}length of the modelled forearm segment, mm (default the "
                   "preset's 300; a shorter segment is cheaper but its held ends change "
                   "the reading: with the contact rim the as-built head loses stability "
                   "at 6 kPa on 120 mm, near 10 kPa on 300 mm)")


def out_from_args(args: argparse.Namespace) -> Path | None:
    if args.out is None:
        return None
    try:
        return check_out_dir(args.out)
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def fields_from_args(args: argparse.Namespace) -> Path | None:
    """``--fields DIR``, validated as ``--out`` is (before anything is meshed or solved)."""
    if getattr(args, "fields", None) is None:
        return None
    try:
        return check_out_dir(args.fields, "--fields")
    except ValueError as exc:
        raise UsageError(str(exc)) from None


def add_fields_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--fields", metavar="DIR",
                   help="write the fields of every converged load step for ParaView into "
                   "DIR (deformed mesh, displacement, von Mises stress, log strain, layers, "
                   "contact pressure; open DIR/fields.pvd; docs/cli.md, Field output)")


class Progress:
    """Progress lines on a stream: one line each when it is not a terminal, one
    overwritten status line when it is."""

    def __init__(self, stream: TextIO, quiet: bool = False) -> None:
        self.stream, self.quiet = stream, quiet
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._open = False

    def __call__(self, text: str) -> None:
        if self.quiet:
            return
        if self.tty:
            self.stream.write("\r\033[K" + text)
            self._open = True
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self._open:
            self.stream.write("\n")
            self.stream.flush()
            self._open = False


def solve_with_progress(model: Any, on_row: Callable[[Mapping[str, float]], None],
                        states: Callable[..., None] | None = None) -> Any:
    """``model.solve(progress=on_row)`` if the solver takes a progress callback, else
    ``model.solve()``; ``states`` (field output) is passed on as ``states=`` if given."""
    try:
        takes = "progress" in inspect.signature(model.solve).parameters
    except (TypeError, ValueError):
        takes = False
    extra = {} if states is None else {"states": states}
    return model.solve(progress=on_row, **extra) if takes else model.solve(**extra)


def diverged(exc: Any) -> SolveFailed:
    """The exit-3 error of a failed solve: a divergence (reason and last converged load)
    or a converged but non-physical reading (``NonPhysicalReading``: nothing is written)."""
    from tissuebench.physics.solver.errors import NonPhysicalReading

    if isinstance(exc, NonPhysicalReading):
        return SolveFailed(f"error: {exc.reason}; no result written")
    return SolveFailed(f"solver diverged: {exc.reason}; last converged load "
                       f"{exc.last_converged_load:.6g} {exc.load_unit} at "
                       f"{exc.last_converged_displacement_mm:.6g} mm")


def settings_record(settings: Any, mesh_level: str) -> dict[str, Any]:
    return {"total_force_N": settings.total_force_N, "mesh_level": mesh_level,
            "mesh": dataclasses.asdict(settings.mesh)}


def json_value(value: Any) -> Any:
    return json.loads(to_json(value))


SET_HELP = ("set a tissue parameter, layer.NAME=value, layer in skin/adipose/muscle, NAME "
            "in " + ", ".join(SET_NAMES) + " (eps0 may be none); repeatable")
MESH_HELP = ("mesh level: coarse (pin zone 0.4 mm, for tests), default (0.2 mm), "
             "fine (0.05 mm); their errors: docs/validation.md")
