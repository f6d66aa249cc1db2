"""The optimisation subcommands of ``tissuebench``: optimise, worker, results, dashboard and
``export --study``.

``tissuebench optimise`` with no ``--config`` runs the embedded default study
(:data:`QUICK_STUDY`): the stiffness-meter pin optimised for skin on a coarse mesh over
three thickness scenarios, small enough to finish in minutes, and at the end writes the
results, the Pareto designs' dimension tables and STEP files, and the dashboard.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from tissuebench.designspace.errors import DesignError
from tissuebench.studies.cli.common import UsageError, read_toml
from tissuebench.studies.outputs import check_out_dir, check_out_file

QUICK_STUDY: dict[str, Any] = {
    "name": "quick-skin-indenter",
    # Relative sensitivity and selectivity favour thin, short pins; the absolute signal (N)
    # favours the wider and longer pins that carry more force: the front is that trade-off
    # (docs/concepts.md, Signal).
    "objectives": ["robust_sensitivity", "selectivity", "signal"],
    "scenarios": [[0.5, 2.0, 1.0], [2.0, 0.5, 1.0]],
    "mesh": "coarse",
    "trials": 10,
    "startup_trials": 6,
    "workers": 2,
    # Pins thinner than 1.5 mm and longer than 1.5 mm strain the skin so far that the
    # coarse-mesh solve often fails before 3.93 N; thin pins longer than 1.4 mm sit at the
    # skin-strain limit and read slowest, and pins shorter than 1 mm fail the
    # min_pin_length_mm constraint: the quick study keeps to the part of the space that
    # reads, can be built and fits its minute (docs/performance.md, Quick study: Pareto
    # designs).
    "bounds": {"pin_diameter_mm": [1.5, 3.0], "pin_length_mm": [1.0, 1.4]},
}
"""The embedded default: a small but real study (10 trials, 3 scenarios, coarse mesh)."""


def _usage(msg: str) -> Exception:
    return UsageError(msg)


def study_spec(args: argparse.Namespace) -> Any:
    """The spec from ``--config`` (or the embedded default) and the flags."""
    from tissuebench.studies.optimisation.spec import spec

    if args.config is not None:
        cfg = read_toml(args.config)
    else:
        cfg = dict(QUICK_STUDY)
    for key, flag in (("trials", args.trials), ("workers", args.workers),
                      ("output_dir", args.out), ("name", args.study)):
        if flag is not None:
            cfg[key] = flag
    if getattr(args, "no_warm_start", False):
        cfg["warm_start"] = False
    try:
        return spec(cfg)
    except ValueError as exc:
        raise _usage(str(exc)) from exc


STORAGE_ENV = "TISSUEBENCH_STORAGE"
"""``studies.optimisation.storage.STORAGE_ENV``, spelled here so that the parser needs no
optuna import (``tests/studies/test_storage_secrets.py`` checks that the two agree)."""

EXIT_STOPPED = 128
"""``optimise`` and ``worker`` stopped by a signal exit with 128 + its number (130 for
Ctrl-C, 143 for SIGTERM), as a shell reports a process a signal ended."""


def _storage(args: argparse.Namespace, default: str | None = None) -> str:
    """``--storage``, else :data:`STORAGE_ENV`, else ``default``; a usage error if none."""
    from tissuebench.studies.optimisation import storage as st

    url = st.storage_url(args.storage, default)
    if not url:
        raise _usage(f"give --storage URL or set {STORAGE_ENV}")
    return url


def _stopped(command: str, exc: KeyboardInterrupt) -> int:
    signum = int(getattr(exc, "signum", signal.SIGINT))
    print(f"tissuebench {command}: stopped by {signal.Signals(signum).name}; rerun the same "
          f"command to resume (finished trials and cached readings are kept)",
          file=sys.stderr, flush=True)
    return EXIT_STOPPED + signum


def cmd_optimise(args: argparse.Namespace) -> int:
    from tissuebench.studies.optimisation import storage as st
    from tissuebench.studies.optimisation.launcher import optimise

    if args.print_config or args.schema:
        import json

        from tissuebench.studies.optimisation import specmodel

        print(specmodel.commented_toml() if args.print_config
              else json.dumps(specmodel.json_schema(), indent=2))
        return 0
    if args.out is not None:  # "" would mean the config's default directory
        check_out_dir(args.out)
    s = study_spec(args)
    check_out_dir(s["output_dir"], "--out" if args.out is not None else "output_dir")
    check_out_dir(s["cache_dir"], "cache_dir")
    url = _storage(args, st.default_url(s["output_dir"], int(s["workers"])))
    if url.startswith("sqlite") and int(s["workers"]) > 1:
        raise _usage(f"--storage {st.mask_url(url)}: SQLite cannot take {s['workers']} "
                     f"concurrent workers (they die with 'database is locked'); use a journal "
                     f"file (journal:PATH) or PostgreSQL, or --workers 1")
    try:
        with st.storage_errors(url):
            st.open_storage(url)
            optimise(s, url, say=lambda t: print(t, flush=True), tty=sys.stdout.isatty())
    except KeyboardInterrupt as exc:  # launcher.Stopped (SIGTERM) too: workers are stopped
        return _stopped("optimise", exc)
    except ValueError as exc:
        if isinstance(exc, DesignError):
            raise
        raise _usage(st.mask_url(str(exc))) from exc
    if s["report"] and not args.no_report:
        with st.storage_errors(url):
            _report(s["name"], url, Path(s["output_dir"]))
    return 0


def _report(name: str, url: str, out: Path) -> None:
    from tissuebench.dashboards import load_bundle, render_study_html
    from tissuebench.studies.optimisation.results import write_results

    results = write_results(name, url, out / "results", say=lambda t: print(t, flush=True),
                            writable=True)
    html = render_study_html(load_bundle(results / "bundle"), out / "dashboard.html")
    print(f"results in {results}; dashboard {html}; dimension tables in "
          f"{results / 'pareto'}/trial-*/dimensions.csv", flush=True)


def cmd_worker(args: argparse.Namespace) -> int:
    from tissuebench.studies.optimisation import storage as st
    from tissuebench.studies.optimisation.launcher import run_worker, watch_launcher

    say = None if args.quiet else (lambda t: print(t, flush=True))
    if args.watch_fd is not None:
        try:
            os.fstat(args.watch_fd)
        except OSError:
            raise _usage(f"--watch-fd {args.watch_fd}: not an open file descriptor "
                         "(optimise passes its pipe to the workers it starts)") from None
        watch_launcher(args.watch_fd, lambda t: print(t, flush=True))
    url = _storage(args)
    try:
        with st.storage_errors(url):
            n = run_worker(args.study, url, say)
    except KeyboardInterrupt as exc:
        return _stopped("worker", exc)
    except (KeyError, ValueError) as exc:
        if isinstance(exc, DesignError):
            raise
        raise _usage(f"--study {args.study} --storage {st.mask_url(url)}: "
                     f"{st.mask_url(str(exc))}") from exc
    if say:
        say(f"worker done: {n} trials")
    return 0


@contextmanager
def _read_errors(url: str) -> Iterator[None]:
    """Reading a study: a missing study or a bad spec is a usage error, a storage failure
    a StorageError (both exit 2, the URL masked)."""
    from tissuebench.studies.optimisation import storage as st

    try:
        with st.storage_errors(url):
            yield
    except (KeyError, ValueError) as exc:
        if isinstance(exc, DesignError):
            raise
        raise _usage(st.mask_url(str(exc).strip("'\""))) from exc


@contextmanager
def _progress_on_stderr() -> Iterator[None]:
    """Inside: progress lines (also those of worker processes) go to stderr, so that
    stdout holds what the command wrote."""
    from tissuebench.studies.engine.rows import PROGRESS_STDERR_ENV

    saved = os.environ.get(PROGRESS_STDERR_ENV)
    os.environ[PROGRESS_STDERR_ENV] = "1"
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(PROGRESS_STDERR_ENV, None)
        else:
            os.environ[PROGRESS_STDERR_ENV] = saved


def _say_progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def cmd_results(args: argparse.Namespace) -> int:
    from tissuebench.studies.optimisation.results import write_results

    url = _storage(args)
    target = check_out_dir(args.out)
    with _read_errors(url), _progress_on_stderr():
        out = write_results(args.study, url, target, say=_say_progress)
    print(f"results in {out}")
    return 0


def cmd_dashboard(args: argparse.Namespace) -> int:
    from tissuebench.dashboards import load_bundle, render_study_html, render_table_html

    if bool(args.table) == bool(args.study):
        raise _usage("give exactly one of --study NAME (with --storage URL or "
                     f"${STORAGE_ENV}) or --table FILE")
    out = check_out_file(args.out)
    if args.table:
        try:
            path = render_table_html(Path(args.table), out)
        except (OSError, ValueError) as exc:
            raise _usage(f"--table {args.table}: {exc}") from exc
    else:
        from tissuebench.studies.optimisation.results import write_results

        url = _storage(args)
        results = check_out_dir(out.parent / f"{out.stem}-results")
        with _read_errors(url), _progress_on_stderr():
            write_results(args.study, url, results, say=_say_progress)
        path = render_study_html(load_bundle(results / "bundle"), out)
        print(f"dashboard: {path} ({path.stat().st_size / 1e6:.1f} MB)")
        print(f"its data: {results} (trials, Pareto designs and the dashboard's bundle, as "
              f"`tissuebench results` writes them)")
        return 0
    print(f"dashboard: {path} ({path.stat().st_size / 1e6:.1f} MB)")
    return 0


def export_from_study(args: argparse.Namespace) -> int:
    """``tissuebench export --study NAME --storage URL (--trial N | --pareto) --out DIR``."""
    from tissuebench.studies.optimisation import storage as st
    from tissuebench.studies.optimisation.spec import spec
    from tissuebench.studies.optimisation.results import export_trials, study_front

    url = _storage(args)
    if (args.trial is None) == (not args.pareto):
        raise _usage("give exactly one of --trial N or --pareto")
    out = check_out_dir(args.out)
    with _read_errors(url):
        study = st.open_study(args.study, url)
        s = spec(st.spec_of(study))
        numbers = [args.trial] if args.trial is not None else study_front(study, s)
        written = export_trials(study, s, numbers, out)
    for n, d in written.items():
        print(f"trial {n}: {d}")
    return 0


def add_commands(sub: Any) -> None:
    """Register the subcommands on the ``tissuebench`` parser."""
    p = sub.add_parser(
        "optimise", help="create or resume an optuna study of a probe design and run it",
        description="Search the design space for the probe whose reading is most sensitive "
        "and selective to the target tissue, robustly over thickness scenarios. The study is "
        "described by a TOML file (every key, commented: --print-config); without --config "
        "the embedded quick study runs. --trials is the study's total budget: rerunning "
        "resumes it (a killed run loses nothing) and a larger value extends it. At the end "
        "the results, the Pareto designs' dimension tables and the dashboard are written "
        "into the output directory.")
    p.add_argument("--config", help="study TOML file (default: the embedded quick study)")
    p.add_argument("--storage", help="sqlite:///FILE (default for 1 worker), journal:FILE "
                   "(default for several) or an SQLAlchemy URL such as postgresql://...; "
                   f"default ${STORAGE_ENV} if set (keeps a password out of the process "
                   "list)")
    p.add_argument("--trials", type=int, help="total number of trials of the study")
    p.add_argument("--workers", type=int, help="local worker processes")
    p.add_argument("--study", help="study name (overrides the config's name)")
    p.add_argument("--out", help="output directory (default tissuebench-out/optimise/NAME)")
    p.add_argument("--no-report", action="store_true",
                   help="do not write results and the dashboard at the end")
    p.add_argument("--no-warm-start", action="store_true",
                   help="solve every reading from zero (the spec's warm_start = false; "
                   "a study's question: a resumed study keeps its own)")
    what = p.add_mutually_exclusive_group()
    what.add_argument("--print-config", action="store_true",
                      help="print the default study file, every key with a comment (what, "
                      "unit, allowed values), and exit: `tissuebench optimise --print-config "
                      "> study.toml`")
    what.add_argument("--schema", action="store_true",
                      help="print the JSON Schema of a study file (for editor completion) "
                      "and exit")
    p.set_defaults(func=cmd_optimise)

    env_help = f"storage URL (default ${STORAGE_ENV})"
    p = sub.add_parser("worker", help="join an existing study as one worker process",
                       description="Take trials from the study's queue until it is empty.")
    p.add_argument("--study", required=True, help="study name")
    p.add_argument("--storage", help=f"{env_help}, as given to optimise")
    p.add_argument("-q", "--quiet", action="store_true", help="no line per trial")
    # The launcher's pipe: the worker stops when it reads end-of-file (launcher.watch_launcher).
    p.add_argument("--watch-fd", type=int, help=argparse.SUPPRESS)
    p.set_defaults(func=cmd_worker)

    p = sub.add_parser("results", help="write the trials, Pareto set and designs of a study")
    p.add_argument("--study", required=True, help="study name")
    p.add_argument("--storage", help=env_help)
    p.add_argument("--out", required=True, help="output directory")
    p.set_defaults(func=cmd_results)

    p = sub.add_parser("dashboard", help="write the interactive HTML dashboard of a study "
                       "or of a study table")
    p.add_argument("--study", help="study name")
    p.add_argument("--storage", help=env_help)
    p.add_argument("--table", help="a design-grid or aperture-sweep table (.parquet or .csv)")
    p.add_argument("--out", required=True, help="HTML file to write; with --study its "
                   "data (trials, Pareto designs, bundle) go to the folder OUT-results/ beside "
                   "it, and the output names it")
    p.set_defaults(func=cmd_dashboard)
