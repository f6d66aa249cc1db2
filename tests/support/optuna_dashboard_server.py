"""optuna-dashboard (the PyPI package, a test extra) serving a storage on 127.0.0.1 on a
free port, started as a user types it: the plain ``optuna-dashboard`` command, or
``tissuebench optuna-dashboard`` (its best trials feasible only); stopped at the end."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

START_TIMEOUT_S = 30.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as response:  # noqa: S310 - loopback only
        return json.loads(response.read().decode("utf-8"))


@contextmanager
def _served(argv: list[str], what: str) -> Iterator[str]:
    """Run ``argv --host 127.0.0.1 --port PORT``; yields its base URL once
    ``/api/studies`` answers."""
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    proc = subprocess.Popen([*argv, "--host", "127.0.0.1", "--port", str(port)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
                raise RuntimeError(f"{what} exited ({proc.returncode}): {out}")
            try:
                get_json(f"{base}/api/studies")
                break
            except (urllib.error.URLError, ConnectionError):
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{what} did not answer within "
                                       f"{START_TIMEOUT_S:g} s") from None
                time.sleep(0.2)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        if proc.stdout:
            proc.stdout.close()


@contextmanager
def optuna_dashboard(storage: str) -> Iterator[str]:
    """The plain ``optuna-dashboard STORAGE``."""
    command = Path(sys.executable).with_name("optuna-dashboard")
    if not command.exists():
        raise RuntimeError(f"{command.name} is not installed beside {sys.executable}; "
                           "run `bash .ci/setup --test` (a test extra)")
    with _served([str(command), storage], "optuna-dashboard") as base:
        yield base


@contextmanager
def tissuebench_optuna_dashboard(storage: str) -> Iterator[str]:
    """``tissuebench optuna-dashboard --storage STORAGE``."""
    with _served([sys.executable, "-m", "tissuebench", "optuna-dashboard", "--storage",
                  storage], "tissuebench optuna-dashboard") as base:
        yield base


def study_detail(base: str, name: str) -> Any:
    """``/api/studies/{id}`` of the study ``name``."""
    summaries = get_json(f"{base}/api/studies")["study_summaries"]
    (sid,) = [x["study_id"] for x in summaries if x["study_name"] == name]
    return get_json(f"{base}/api/studies/{sid}")
