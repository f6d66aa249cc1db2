"""``tissuebench optuna-dashboard``: the real optuna-dashboard app (the PyPI package, extra
``optuna-dashboard``) serving a storage, with its best trials chosen as optuna chooses them.

optuna-dashboard 0.21 picks a study's best trials (the "Best Trials" card, the "Best
Trial" marks of its trial list, ``best_trials`` of ``/api/studies/ID``) among all complete
trials, constraints ignored, so it lists an infeasible trial as best where
``study.best_trials`` and tissuebench's front do not. This command, in its own process
only, replaces the name ``get_pareto_front_trials`` of the module ``optuna_dashboard._app``
(what that app calls for a study of several objectives) with :func:`best_trials`, optuna's
own rule, and makes the ``get_best_trial`` of the storage object it serves (what the app
calls for one objective) the best feasible trial by that rule. The app is then built by
optuna-dashboard's public ``wsgi(storage)`` and served on a threaded wsgiref server, as
``optuna-dashboard`` serves it; nothing else of it changes (its own writes, e.g. notes,
go through tissuebench's journal lock). The start checks that the replaced name is there,
so an optuna-dashboard that renames it fails with one line instead of serving
constraint-blind best trials (docs/cli.md, optuna-dashboard).
"""

from __future__ import annotations

import argparse
import inspect
import sys
from collections.abc import Callable, Sequence
from typing import Any, TextIO

from tissuebench.designspace.errors import DesignError
from tissuebench.studies.cli.common import UsageError

EXTRA = "optuna-dashboard"
"""The extra of tissuebench that installs optuna-dashboard (pyproject.toml)."""
TESTED = ">=0.21,<0.22"
"""The optuna-dashboard versions this command is tested with (the extra's range)."""
REPLACED = "get_pareto_front_trials"
"""The name of ``optuna_dashboard._app`` this command replaces."""


def best_trials(trials: Sequence[Any], directions: Sequence[Any]) -> list[Any]:
    """The best trials of a study's ``trials`` (optuna ``FrozenTrial``) by optuna's rule for
    ``Study.best_trials``: the complete trials that no other dominates, among the feasible
    ones (every constraint ``<= 0``) when any trial has constraints. Calls optuna's own
    functions (private in optuna 5.x, which pyproject.toml pins) rather than a copy."""
    from optuna.study._constrained_optimization import _is_constrained_optimization
    from optuna.study._multi_objective import _get_pareto_front_trials_by_trials

    return _get_pareto_front_trials_by_trials(
        trials, directions, consider_constraint=_is_constrained_optimization(trials))


def _feasible_best_trial(storage: Any) -> Callable[[int], Any]:
    """``storage.get_best_trial`` as optuna's ``Study.best_trial`` chooses: the first of
    :func:`best_trials`; with no feasible complete trial the storage's own answer (the
    app would fail the study's page on none)."""
    own = storage.get_best_trial

    def get_best_trial(study_id: int) -> Any:
        front = best_trials(storage.get_all_trials(study_id, deepcopy=False),
                            storage.get_study_directions(study_id))
        return front[0] if front else own(study_id)

    return get_best_trial


def dashboard_module() -> Any:
    """The ``optuna_dashboard`` package, checked to hold what this command replaces.

    Raises:
        UsageError: optuna-dashboard is not installed, or has no
            ``optuna_dashboard._app.get_pareto_front_trials(trials, directions)``.
    """
    try:
        import optuna_dashboard
        from optuna_dashboard import _app
    except ImportError:
        raise UsageError(f"optuna-dashboard is not installed: pip install "
                         f"'tissuebench[{EXTRA}]' (optuna-dashboard{TESTED})") from None
    found = getattr(_app, REPLACED, None)
    if not callable(found) or list(inspect.signature(found).parameters)[:2] != [
            "trials", "directions"]:
        raise UsageError(f"optuna-dashboard {getattr(optuna_dashboard, '__version__', '?')} "
                         f"has no optuna_dashboard._app.{REPLACED}(trials, directions), which "
                         f"this command replaces to show feasible best trials; install "
                         f"optuna-dashboard{TESTED}")
    return optuna_dashboard


def constraint_aware_app(storage: Any) -> Any:
    """optuna-dashboard's WSGI app of ``storage`` (an optuna storage, whose
    ``get_best_trial`` this sets) with its best trials from :func:`best_trials`; raises
    as :func:`dashboard_module`."""
    optuna_dashboard = dashboard_module()
    setattr(optuna_dashboard._app, REPLACED, best_trials)  # noqa: SLF001 - the module docstring
    storage.get_best_trial = _feasible_best_trial(storage)
    return optuna_dashboard.wsgi(storage)


class _Masked:
    """A text stream that writes ``mask_url(text)`` to ``inner``: what the server, bottle
    and logging print while serving shows no password."""

    def __init__(self, inner: TextIO) -> None:
        self._inner = inner

    def write(self, text: str) -> int:
        from tissuebench.studies.optimisation.storage import mask_url

        return self._inner.write(mask_url(text))

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


def _server(host: str, port: int, app: Any) -> Any:
    """A threaded wsgiref server of ``app`` bound to ``host:port``, without request lines."""
    from socketserver import ThreadingMixIn
    from wsgiref.simple_server import WSGIRequestHandler, WSGIServer, make_server

    class Server(ThreadingMixIn, WSGIServer):
        daemon_threads = True

    class Quiet(WSGIRequestHandler):
        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - wsgiref's
            pass

    return make_server(host, port, app, server_class=Server, handler_class=Quiet)


def cmd_optuna_dashboard(args: argparse.Namespace) -> int:
    from tissuebench.studies.cli.optimise import _storage

    if not 1 <= args.port <= 65535:
        raise DesignError("--port", args.port, "an integer in [1, 65535]")
    optuna_dashboard = dashboard_module()
    url = _storage(args)
    from tissuebench.studies.optimisation import storage as st

    with st.storage_errors(url):
        storage = st.open_storage(url, create=False)
        app = constraint_aware_app(storage)
        names = sorted(s.study_name for s in storage.get_all_studies())
    try:
        server = _server(args.host, args.port, app)
    except OSError as exc:
        raise UsageError(f"--host {args.host} --port {args.port}: cannot listen there "
                         f"({exc.strerror or type(exc).__name__})") from None
    host = f"[{args.host}]" if ":" in args.host else args.host
    print(f"optuna-dashboard {optuna_dashboard.__version__} of {st.mask_url(url)} on "
          f"http://{host}:{args.port}/ (studies there: {', '.join(names) or 'none'}); best "
          "trials: feasible ones only, as study.best_trials; Ctrl-C stops", file=sys.stderr,
          flush=True)
    saved = sys.stdout, sys.stderr
    sys.stdout, sys.stderr = _Masked(sys.stdout), _Masked(sys.stderr)  # type: ignore[assignment]
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        sys.stdout, sys.stderr = saved
        server.server_close()
    print("optuna-dashboard stopped", file=sys.stderr, flush=True)
    return 0


def add_parser(sub: Any) -> None:
    """Register ``optuna-dashboard``."""
    from tissuebench.studies.cli.optimise import STORAGE_ENV

    p = sub.add_parser(
        "optuna-dashboard", help="serve a storage's studies in optuna-dashboard, best "
        "trials feasible only",
        description="Serve the studies of a storage in optuna-dashboard (pip install "
        f"'tissuebench[{EXTRA}]'), the app as released except that its best trials are "
        "chosen among feasible trials only, as optuna's study.best_trials and tissuebench's "
        "front choose them (the plain optuna-dashboard ignores constraints there). Stop "
        "with Ctrl-C.")
    p.add_argument("--storage", help=f"storage URL (default ${STORAGE_ENV}), as given to "
                   "optimise")
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default "
                   "127.0.0.1: this computer only)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    p.set_defaults(func=cmd_optuna_dashboard)
