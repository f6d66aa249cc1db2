"""``tissuebench optuna-dashboard`` without a solve: the app it serves (called in-process
through WSGI on small synthetic studies) lists as best trials optuna's ``best_trials`` /
``best_trial`` where the plain app lists an infeasible one, and its refusals are one line
with exit status 2 (no optuna-dashboard, an optuna-dashboard without the replaced name, a
bad port, a missing or unreachable storage, a port in use), passwords masked. The served
tiny real study over HTTP: tests/studies/test_optuna_dashboard.py."""

from __future__ import annotations

import io
import json
import socket
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any
from wsgiref.util import setup_testing_defaults

import optuna
import pytest

from tissuebench.studies.cli import main
from tissuebench.studies.cli import optuna_dashboard as od
from tissuebench.studies.optimisation import storage as st

pytestmark = pytest.mark.optuna_dashboard

optuna.logging.set_verbosity(optuna.logging.WARNING)


@pytest.fixture
def dashboard_app(monkeypatch):  # type: ignore[no-untyped-def]
    """``od.constraint_aware_app``, with optuna-dashboard's replaced name restored after."""
    from optuna_dashboard import _app

    monkeypatch.setattr(_app, od.REPLACED, getattr(_app, od.REPLACED))
    return od.constraint_aware_app


def _get(app: Callable[..., Any], path: str) -> Any:
    environ: dict[str, Any] = {"PATH_INFO": path}
    setup_testing_defaults(environ)
    status: list[str] = []
    body = b"".join(app(environ, lambda s, headers, exc=None: status.append(s)))
    assert status[0].startswith("200"), (status, body[:300])
    return json.loads(body)


def _study(path: Path, directions: list[str],
           trials: list[tuple[dict[str, float], list[float]]]) -> tuple[str, optuna.Study]:
    url = f"sqlite:///{path}"
    study = optuna.create_study(study_name="s", storage=url,
                                directions=directions)
    for cons, values in trials:
        trial = study.ask()
        st.set_constraints(trial, cons)
        study.tell(trial, values)
    return url, study


def _best(app: Callable[..., Any]) -> set[int]:
    (sid,) = [s["study_id"] for s in _get(app, "/api/studies")["study_summaries"]]
    return {t["number"] for t in _get(app, f"/api/studies/{sid}")["best_trials"]}


OK, BAD = {"skin_strain": -0.2}, {"skin_strain": 0.3}


@pytest.mark.parametrize("n_objectives", [2, 3])
def test_best_trials_are_optunas_among_feasible_trials(tmp_path, dashboard_app, n_objectives):  # type: ignore[no-untyped-def]
    import optuna_dashboard

    # Trial 1 is infeasible and dominates trial 0; trial 2 trades with trial 0.
    rows = [(OK, [1.0, 1.0, 1.0]), (BAD, [2.0, 2.0, 2.0]), (OK, [0.5, 3.0, 0.5])]
    url, study = _study(tmp_path / "s.db", ["maximize"] * n_objectives,
                        [(c, v[:n_objectives]) for c, v in rows])
    assert {t.number for t in study.best_trials} == {0, 2}
    plain = optuna_dashboard.wsgi(st.open_storage(url, create=False))
    assert _best(plain) == {1, 2}  # constraint-blind (optuna-dashboard 0.21)
    assert _best(dashboard_app(st.open_storage(url, create=False))) == {0, 2}
    assert od.best_trials(study.trials, study.directions) == study.best_trials


def test_one_objective_best_trial_is_the_best_feasible(tmp_path, dashboard_app):  # type: ignore[no-untyped-def]
    url, study = _study(tmp_path / "s.db", ["minimize"],
                        [(OK, [3.0]), (BAD, [1.0]), (OK, [2.0])])
    assert study.best_trial.number == 2
    assert _best(dashboard_app(st.open_storage(url, create=False))) == {2}
    # No feasible trial: the app's own choice (it would fail the study's page on none).
    url, _ = _study(tmp_path / "none.db", ["minimize"], [(BAD, [3.0]), (BAD, [1.0])])
    assert _best(dashboard_app(st.open_storage(url, create=False))) == {1}


def test_an_unconstrained_study_keeps_every_non_dominated_trial(tmp_path, dashboard_app):  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'u.db'}"
    study = optuna.create_study(study_name="u", storage=url,
                                directions=["minimize", "minimize"])
    for v in ([1.0, 2.0], [2.0, 1.0], [3.0, 3.0]):
        study.tell(study.ask(), v)
    assert _best(dashboard_app(st.open_storage(url, create=False))) == {0, 1}


def _run(capsys, *argv: str) -> tuple[int, str]:  # type: ignore[no-untyped-def]
    code = main(["optuna-dashboard", *argv])
    out = capsys.readouterr()
    return code, out.out + out.err


def _refused(code: int, text: str, *words: str) -> None:
    assert code == 2, text
    assert text.count("\n") == 1 and text.startswith("tissuebench optuna-dashboard: error: ")
    for w in words:
        assert w in text, text


def test_without_optuna_dashboard_it_names_the_extra(tmp_path, capsys, monkeypatch):  # type: ignore[no-untyped-def]
    url, _ = _study(tmp_path / "s.db", ["minimize"], [(OK, [1.0])])
    monkeypatch.setitem(sys.modules, "optuna_dashboard", None)  # import fails
    _refused(*_run(capsys, "--storage", url), "not installed",
             "pip install 'tissuebench[optuna-dashboard]'")


def test_an_optuna_dashboard_without_the_replaced_name_is_refused(tmp_path, capsys, monkeypatch):  # type: ignore[no-untyped-def]
    from optuna_dashboard import _app

    url, _ = _study(tmp_path / "s.db", ["minimize"], [(OK, [1.0])])
    monkeypatch.delattr(_app, od.REPLACED)
    _refused(*_run(capsys, "--storage", url), f"optuna_dashboard._app.{od.REPLACED}",
             f"optuna-dashboard{od.TESTED}")


@pytest.mark.parametrize(("argv", "words"), [
    (["--port", "0"], ["--port = 0", "[1, 65535]"]),
    (["--port", "65536"], ["--port = 65536"]),
    (["--port", "x"], ["invalid int value"]),
    ([], ["give --storage URL or set TISSUEBENCH_STORAGE"]),
    (["--storage", "journal:{tmp}/none.journal"], ["no such file"]),
    (["--storage", "sqlite:///{tmp}/none.db"], ["no such file"]),
])
def test_bad_input_is_one_line(tmp_path, capsys, monkeypatch, argv, words):  # type: ignore[no-untyped-def]
    monkeypatch.delenv(st.STORAGE_ENV, raising=False)
    argv = [a.format(tmp=tmp_path) for a in argv]
    if argv[:1] == ["--port"]:
        argv += ["--storage", "sqlite:///x.db"]
    try:
        code, text = _run(capsys, *argv)
    except SystemExit as exc:  # argparse's refusal
        code, text = int(exc.code or 0), capsys.readouterr().err
    _refused(code, text, *words)
    assert not (tmp_path / "none.journal").exists() and not (tmp_path / "none.db").exists()


def test_an_unreachable_server_is_one_line_with_the_password_masked(capsys, monkeypatch):  # type: ignore[no-untyped-def]
    with socket.socket() as s:  # a closed port on the loopback
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    monkeypatch.setenv(st.STORAGE_ENV, f"postgresql://tb:pw-s3cret-1@127.0.0.1:{port}/tb")
    code, text = _run(capsys)
    _refused(code, text, "storage = ", "tb:***@127.0.0.1")
    assert "pw-s3cret-1" not in text


def test_a_port_in_use_is_one_line(tmp_path, capsys):  # type: ignore[no-untyped-def]
    url, _ = _study(tmp_path / "s.db", ["minimize"], [(OK, [1.0])])
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        _refused(*_run(capsys, "--storage", url, "--port", str(port)),
                 f"--host 127.0.0.1 --port {port}: cannot listen there")


def test_what_it_prints_while_serving_is_masked() -> None:
    st.remember_secret("postgresql://tb:pw-s3cret-2@db/tb")
    inner = io.StringIO()
    od._Masked(inner).write("OperationalError: password pw-s3cret-2 refused\n")
    assert inner.getvalue() == "OperationalError: password *** refused\n"
