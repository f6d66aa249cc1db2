"""``tissuebench calculix``: run a deck written by ``indent --deck`` / ``suction --deck`` in
CalculiX, write its reading as result.json and compare it with tissuebench's.

Also ``--deck`` of ``indent`` and ``suction`` (:func:`add_deck_arg`, :func:`deck_from_args`,
:func:`write_deck`): the model as solved, written as an input deck
(``physics.deck``; docs/model.md, Input decks).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from tissuebench.designspace.errors import DesignError
from tissuebench.studies.cli.common import UsageError
from tissuebench.studies.outputs import check_out_dir, check_out_file, json_text, write_files

COMPARED = {
    "indentation-axisym": ("indenter_force_N", "total_force_N", "plate_force_N"),
    "indentation-forearm3d": ("indenter_force_N", "total_force_N", "plate_force_N"),
    "suction-3d": ("rise_mm", "sealed_rise_mm", "suction_rise_mm", "rim_force_N"),
}
"""The readings ``calculix --compare`` sets side by side, per model kind."""


def add_deck_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument("--deck", metavar="FILE.inp",
                   help="also write the model as solved as a CalculiX/Abaqus input deck "
                   "(run it with `tissuebench calculix FILE.inp`; the matrix only: give a "
                   "skin with fibres --set skin.eps0=none; docs/model.md, Input decks)")


def deck_from_args(args: argparse.Namespace, tissue: Any) -> Path | None:
    """``--deck``, validated before anything is meshed: a ``.inp`` path in a writable
    folder, and a tissue without fibres."""
    if getattr(args, "deck", None) is None:
        return None
    path = check_out_file(args.deck, "--deck")
    if path.suffix != ".inp":
        raise DesignError("--deck", str(args.deck), "a file name ending in .inp")
    from tissuebench.physics.deck.inp import check_no_fibres

    check_no_fibres(dict(tissue.layers()))
    return path


def write_deck(path: Path, model: Any, result: Any) -> None:
    """Write the deck of ``model`` as ``result`` solved it to ``path``; prints the path."""
    from tissuebench.physics.deck import model_deck

    write_files(path.parent, {path.name: model_deck(model, result)})
    print(f"wrote {path}")


def _compare(ours: dict[str, Any], theirs: dict[str, Any]) -> list[str]:
    """Lines of a table: each reading and layer peak from both, and their difference."""
    lines = [f"{'quantity':<34} {'tissuebench':>13} {'calculix':>13} {'difference':>11}"]

    def row(name: str, a: Any, b: Any) -> None:
        if not isinstance(a, (int, float)) or not isinstance(b, (int, float)):
            return
        rel = f"{(b - a) / abs(a):+.2%}" if a else "-"
        lines.append(f"{name:<34} {a:>13.6g} {b:>13.6g} {rel:>11}")

    for key in COMPARED.get(theirs["model"], ()):
        row(key, ours.get(key), theirs.get(key))
    mine = {layer.get("layer"): layer for layer in ours.get("layers", [])}
    for layer in theirs["layers"]:
        other = mine.get(layer["layer"], {})
        for key in ("max_von_mises_kPa", "max_log_strain"):
            row(f"{layer['layer']}.{key}", other.get(key), layer[key])
    return lines


def cmd_calculix(args: argparse.Namespace) -> int:
    from tissuebench.physics.deck.calculix import CalculixError, deck_result, run_calculix

    deck = Path(args.deck_file)
    if deck.suffix != ".inp" or not deck.is_file():
        raise DesignError("DECK", str(args.deck_file), "an existing .inp file")
    out = check_out_dir(args.out) if args.out else deck.parent.absolute()
    ours = None
    if args.compare:
        try:
            ours = json.loads(Path(args.compare).read_text())
        except (OSError, ValueError) as exc:
            raise DesignError("--compare", args.compare, "a result.json of tissuebench indent "
                              "or suction", str(exc)) from None
    text = deck.read_text()
    try:
        dat = run_calculix(deck.absolute())
        result = deck_result(text, dat.read_text())
    except CalculixError as exc:
        raise UsageError(str(exc)) from None
    written = write_files(out, {"result.json": json_text({"command": "calculix",
                                                          "deck": deck.name, **result})})
    for key in COMPARED.get(result["model"], ()):
        if key in result:
            print(f"{key}: {result[key]:.6g}")
    if ours is not None:
        print("\n".join(_compare(ours, result)))
    print(f"wrote {written['result.json']}", file=sys.stderr if args.quiet else sys.stdout)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``calculix``."""
    p = sub.add_parser(
        "calculix", help="run an input deck written by indent/suction --deck in CalculiX "
        "and compare its reading with tissuebench's",
        description="Run DECK (written by `indent --deck` or `suction --deck`) in CalculiX "
        "(Debian's calculix-ccx, `ccx` on PATH), write its reading and per-layer peaks as "
        "result.json (the keys tissuebench writes) and, with --compare, print both side by "
        "side.")
    p.add_argument("deck_file", metavar="DECK", help="the .inp file")
    p.add_argument("--out", help="write result.json here (default: the deck's folder)")
    p.add_argument("--compare", metavar="RESULT.json",
                   help="tissuebench's result.json of the same model (indent/suction --out)")
    p.add_argument("-q", "--quiet", action="store_true", help="the written path on stderr")
    p.set_defaults(func=cmd_calculix)
