"""The ``tissuebench`` command line: :func:`build_parser` and :func:`main`.

One module per command or command family (``export``, ``presets``, ``indent``,
``calibrate``, ``suction``, ``study``, ``calculix``, ``optuna_dashboard``; ``optimise`` holds
optimise, worker, results and dashboard); :mod:`studies.cli.common` holds what they share.
Invalid input exits with status 2, a solver divergence with status 3
(:mod:`studies.cli.common`).

Start-up: the command modules import only the light ``designspace`` modules at their
top; the physics, meshing, optimisation and dashboard modules (numba, pandas, gmsh,
optuna, plotly) are imported inside the command that runs, so building the parser,
``--help`` and ``--version`` load none of them (docs/performance.md, Start-up;
``tests/test_startup.py``).
"""

from __future__ import annotations

import argparse
import gc
import os
import signal
import sys
from collections.abc import Callable, Sequence
from typing import NoReturn

from tissuebench.designspace.errors import DesignError, one_line
from tissuebench.studies.cli import (
    calculix, calibrate, export, indent, optimise, optuna_dashboard, presets, study, suction,
)
from tissuebench.studies.cli.calibrate import cmd_calibrate
from tissuebench.studies.cli.common import (
    DEFAULT_FOREARM, DEFAULT_INDENT_TISSUE, DEFAULT_SUCTION_TISSUE, EXIT_BAD_INPUT,
    EXIT_DIVERGED, SET_NAMES, SUCTION_STEPPINGS, Progress, SolveFailed, UsageError, parse_set,
    solve_with_progress, suction_settings_from_args,
)
from tissuebench.studies.cli.export import cmd_export
from tissuebench.studies.cli.indent import INDENT_MODELS, cmd_indent, reading_line
from tissuebench.studies.cli.optimise import QUICK_STUDY
from tissuebench.studies.cli.presets import cmd_presets
from tissuebench.studies.cli.study import STUDIES, STUDY_FIGURES, cmd_study, study_config, study_figures
from tissuebench.studies.cli.suction import SUCTION_CHECKPOINT, cmd_suction, suction_line

__all__ = [
    "DEFAULT_FOREARM", "DEFAULT_INDENT_TISSUE", "DEFAULT_SUCTION_TISSUE", "EXIT_BAD_INPUT",
    "EXIT_DIVERGED", "INDENT_MODELS", "QUICK_STUDY", "SET_NAMES", "STUDIES", "STUDY_FIGURES",
    "SUCTION_CHECKPOINT", "SUCTION_STEPPINGS", "Progress", "SolveFailed", "UsageError",
    "build_parser", "cmd_calibrate", "cmd_export", "cmd_indent", "cmd_presets", "cmd_study",
    "cmd_suction", "main", "parse_set", "reading_line", "run", "solve_with_progress",
    "study_config", "study_figures", "suction_line", "suction_settings_from_args",
]


class _VersionAction(argparse.Action):
    """``--version``: prints ``tissuebench VERSION`` and exits; the version is read from
    the installed metadata only then (:data:`tissuebench.__version__`)."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 help: str = "show program's version number and exit") -> None:
        super().__init__(option_strings, dest=dest, default=argparse.SUPPRESS, nargs=0,
                         help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        import tissuebench

        print(f"tissuebench {tissuebench.__version__}")
        parser.exit()


class OneLineParser(argparse.ArgumentParser):
    """argparse's parser with a one-line refusal: ``tissuebench CMD: error: MESSAGE (see
    tissuebench CMD --help)`` on stderr and exit status 2 (``SystemExit``), in place of
    the usage dump. ``--help`` is argparse's own. Subcommand parsers are of this class too
    (argparse makes them of the parent's class)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line(message)} "
                  f"(see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every subcommand (each module's ``add_parser``, in help order)."""
    parser = OneLineParser(
        prog="tissuebench",
        description="Design the probes of hand-held soft-tissue meters (units: mm, N, MPa).",
    )
    parser.add_argument("--version", action=_VersionAction)
    sub = parser.add_subparsers(dest="command", required=True)
    for module in (export, indent, calibrate, study, suction, calculix):
        module.add_parser(sub)
    optimise.add_commands(sub)
    optuna_dashboard.add_parser(sub)
    presets.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    if hasattr(signal, "SIGPIPE"):  # `tissuebench presets | head` should not trace back
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    parser = build_parser()
    args = parser.parse_args(argv)
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (DesignError, UsageError) as exc:
        print(f"tissuebench {args.command}: error: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SolveFailed as exc:
        print(f"tissuebench {args.command}: {one_line(str(exc))}", file=sys.stderr)
        return EXIT_DIVERGED


def run() -> NoReturn:
    """The console script ``tissuebench`` and ``python -m tissuebench``: :func:`main` in a
    process that ends with the command (docs/performance.md, Start-up).

    OpenBLAS runs one thread unless the environment sets ``OPENBLAS_NUM_THREADS``, as in
    the tests, the benchmarks and the study workers: the sparse factorisations are MKL's
    (one thread, :mod:`physics.solver.linsolve`), and OpenBLAS's idle threads spin,
    CPU for nothing. At the end every object is frozen out of the collector
    (``gc.freeze``): the interpreter's exit then skips a full collection of numba's,
    pandas' and scipy's long-lived objects.
    """
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    code = main()
    gc.freeze()
    sys.exit(code)
