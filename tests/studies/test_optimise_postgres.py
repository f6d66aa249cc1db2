"""Distributed optimisation against a real PostgreSQL server: two worker processes share
one study; the budget is exact, no trial is duplicated or lost, and a worker killed
mid-trial has its trial failed by the heartbeat and retried by the other worker. The
README's plain ``postgresql://`` URL works as written, and a password reaches no output,
no file and no process list."""

from __future__ import annotations

import os
import secrets
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import optuna
import pytest
from optuna.trial import TrialState

from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.optimisation.spec import spec
from tests.support.postgres_server import postgres_server
from tissuebench.studies.cli import main
from tests.support.study_fixture import REPO, TINY, toml

pytestmark = [pytest.mark.fe, pytest.mark.postgres]

BUDGET = 5


def _worker(url: str, name: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "tissuebench", "worker", "--study", name,
                             "--storage", url],
                            cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def test_two_workers_share_a_study_and_a_killed_trial_is_retried(tmp_path):
    with postgres_server() as url:
        s = spec({**TINY, "name": "shared", "trials": BUDGET, "heartbeat_s": 1,
                  "cache_dir": str(tmp_path / "cache"), "output_dir": str(tmp_path / "out")})
        # Created once, before any worker starts (concurrent creation races on the schema).
        study = st.create_or_load(s, st.open_storage(url, 1))
        assert st.top_up(study, BUDGET) == BUDGET
        a, b = _worker(url, "shared"), _worker(url, "shared")
        victim_id = st.worker_id(a.pid)
        victim = None
        try:
            deadline = time.monotonic() + 600
            while time.monotonic() < deadline and victim is None and a.poll() is None:
                time.sleep(0.1)
                trials = study.get_trials(deepcopy=False)
                mine = [t for t in trials if t.user_attrs.get(st.WORKER_ATTR) == victim_id]
                done = [t for t in mine if t.state == TrialState.COMPLETE]
                running = [t for t in mine if t.state == TrialState.RUNNING]
                # Kill worker a in the middle of its second trial.
                if done and running:
                    os.kill(a.pid, signal.SIGKILL)
                    victim = running[0].number
            if victim is None:  # worker a ended on its own: say how, with its output
                out_a = a.communicate(timeout=60)[0].decode(errors="replace")
                raise AssertionError(f"worker a ended (exit {a.returncode}) before it could "
                                     f"be killed; its output ends:\n{out_a[-3000:]}")
            out_b, _ = b.communicate(timeout=900)
            assert b.returncode == 0, out_b.decode(errors="replace")
        finally:
            for p in (a, b):
                if p.poll() is None:
                    p.kill()
                p.wait()
        trials = study.get_trials(deepcopy=False)
        by_number = {t.number: t for t in trials}
        # Exact budget: BUDGET tickets, plus the killed original, now failed and retried.
        assert len(trials) == BUDGET + 1
        assert st.budget_used(trials) == BUDGET
        assert len({t.number for t in trials}) == len(trials)
        assert all(t.state in (TrialState.COMPLETE, TrialState.FAIL) for t in trials)
        assert by_number[victim].state == TrialState.FAIL
        retry = [t for t in trials if t.system_attrs.get("failed_trial") == victim]
        assert len(retry) == 1 and retry[0].state.is_finished()
        # The retry keeps every parameter the killed trial had drawn (it may have died
        # before drawing them all; the retry draws the rest).
        assert retry[0].params.items() >= by_number[victim].params.items()
        assert retry[0].user_attrs[st.WORKER_ATTR] == st.worker_id(b.pid)
        # Both workers did real trials.
        workers = {t.user_attrs.get(st.WORKER_ATTR) for t in trials
                   if t.state == TrialState.COMPLETE}
        assert workers == {victim_id, st.worker_id(b.pid)}
        # Every ticket ran exactly once: each finished under one worker, and only the killed
        # one has a retry.
        assert all(st.WORKER_ATTR in t.user_attrs for t in trials)
        assert sum("failed_trial" in t.system_attrs for t in trials) == 1
        reloaded = optuna.load_study(study_name="shared", storage=st.open_storage(url))
        assert len(reloaded.get_trials(deepcopy=False)) == BUDGET + 1


def _scan_process_list(secret: str, stop: threading.Event, seen: list[str],
                       leaks: list[str]) -> None:
    """Read every process's command line (what ``ps -eo args`` shows any user) until
    ``stop``; ``seen``: the tissuebench ones, ``leaks``: those holding ``secret``."""
    while not stop.is_set():
        for cmdline in Path("/proc").glob("[0-9]*/cmdline"):
            try:
                args = cmdline.read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if "tissuebench" in args and args not in seen:
                seen.append(args)
            if secret in args:
                leaks.append(args)
        stop.wait(0.05)


def _optimise(argv: list[str], env: dict[str, str], secret: str
              ) -> tuple[subprocess.CompletedProcess[str], list[str]]:
    """``tissuebench optimise`` in a process, with the process list scanned while it runs;
    returns it and the tissuebench command lines seen."""
    stop = threading.Event()
    seen: list[str] = []
    leaks: list[str] = []
    scanner = threading.Thread(target=_scan_process_list, args=(secret, stop, seen, leaks))
    scanner.start()
    try:
        proc = subprocess.run([sys.executable, "-m", "tissuebench", "optimise", *argv],
                              cwd=REPO, env=env, capture_output=True, text=True, timeout=1200)
    finally:
        stop.set()
        scanner.join()
    assert leaks == [], leaks
    return proc, seen


def test_the_readme_url_works_and_the_password_appears_nowhere(tmp_path, capsys, monkeypatch):
    """The plain ``postgresql://`` URL of the README (SQLAlchemy gives that scheme to
    psycopg 3; the ``postgresql`` extra installs psycopg2) runs a two-worker study, with a
    password; the password is in no process's command line while the launcher and its
    workers run, in no line they print or log, and in no page or bundle file of the
    dashboard (the issue's repro). Then the README's commands as written: the URL without
    a password (libpq takes it from ``PGPASSWORD``) on the command line."""
    password = "pw-" + secrets.token_hex(8)
    with postgres_server(password=password) as driver_url:
        url = driver_url.replace("postgresql+psycopg2://", "postgresql://")
        cfg = {**TINY, "name": "secret", "trials": 2, "workers": 2, "details": "none",
               "report": False, "output_dir": str(tmp_path / "out"),
               "cache_dir": str(tmp_path / "cache")}
        config = tmp_path / "study.toml"
        config.write_text(toml(cfg), encoding="utf-8")
        env = {**os.environ, st.STORAGE_ENV: url}
        proc, seen = _optimise(["--config", str(config)], env, password)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert any(" worker " in args for args in seen), seen  # the scan saw the workers
        assert "storage postgresql://postgres:***@127.0.0.1:" in proc.stdout
        texts = [proc.stdout, proc.stderr]
        monkeypatch.setenv(st.STORAGE_ENV, url)
        assert main(["dashboard", "--study", "secret", "--out", str(tmp_path / "x.html")]) == 0
        monkeypatch.delenv(st.STORAGE_ENV)
        # the repro: the driver URL with its password on the dashboard's command line
        assert main(["dashboard", "--study", "secret", "--storage", driver_url,
                     "--out", str(tmp_path / "y.html")]) == 0
        captured = capsys.readouterr()
        texts += [captured.out, captured.err]
        meta = (tmp_path / "x-results" / "bundle" / "meta.json").read_text()
        assert '"storage": "postgresql://postgres:***@127.0.0.1:' in meta
        files = [p for p in tmp_path.rglob("*") if p.is_file()]
        assert {tmp_path / "x.html", tmp_path / "y.html"} <= set(files)
        assert len(list((tmp_path / "out" / "workers").glob("worker-*.log"))) == 2
        leaked = [str(p) for p in files if password.encode() in p.read_bytes()]
        leaked += [t for t in texts if password in t]
        assert leaked == []

        # README, as written: --storage postgresql://USER@HOST/DB --trials N, then a worker
        plain = url.replace(f"postgres:{password}@", "postgres@")
        env = {**os.environ, "PGPASSWORD": password}
        env.pop(st.STORAGE_ENV, None)
        proc, _ = _optimise(["--config", str(config), "--storage", plain, "--trials", "3"],
                            env, password)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        worker = subprocess.run([sys.executable, "-m", "tissuebench", "worker", "--study",
                                 "secret", "--storage", plain], cwd=REPO, env=env,
                                capture_output=True, text=True, timeout=300)
        assert worker.returncode == 0 and "worker done: 0 trials" in worker.stdout, (
            worker.stdout + worker.stderr)
        study = optuna.load_study(study_name="secret", storage=st.open_storage(driver_url))
        trials = study.get_trials(deepcopy=False)
        assert st.budget_used(trials) == 3 and all(t.state.is_finished() for t in trials)
