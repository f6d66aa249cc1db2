"""Where a study lives: optuna storages chosen by URL, study creation, and the trial queue.

* ``sqlite:///path.db`` (the default for one worker process): embedded, zero set-up.
* ``journal:path`` or a path ending in ``.journal``: optuna's journal file, for several
  worker processes on one machine (concurrent SQLite writers die with "database is
  locked").
* any other SQLAlchemy URL, in particular ``postgresql://user@host/db``: many workers on
  many machines.

RDB storages (SQLite, PostgreSQL) run with heartbeats: a trial whose worker stopped
beating for ``grace`` seconds is failed and re-queued with the same parameters by
optuna's ``RetryHeartbeatStaleTrialCallback``. The journal file has no heartbeat; there
the launcher fails and re-queues the trials of workers it saw die, and any RUNNING trial
older than ``stale_after_s`` (:func:`requeue_dead`).

The budget is a queue of tickets: ``N`` trials are enqueued as WAITING trials with no
fixed parameters (the sampler draws them when a worker takes one), and a worker takes a
ticket atomically (WAITING -> RUNNING) or stops. So ``N`` is exact however many workers
share the study, and a retried trial replaces its failed original instead of adding one.
"""

from __future__ import annotations

import os
import socket
import time
import warnings
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import optuna
from optuna.storages import RetryHeartbeatStaleTrialCallback
from optuna.trial import FrozenTrial, TrialState

from tissuebench.studies.optimisation.spec import DEFAULT_SPEC, QUESTION_KEYS, StudySpec

# Heartbeats, the retry callback and fail_stale_trials are marked experimental; they are
# what the trial queue relies on, and are pinned by the tests.
warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

SPEC_ATTR = "tissuebench_spec"
WORKER_ATTR = "worker"
STARTED_ATTR = "started_unix_s"
FAIL_ATTR = "fail_reason"
MAX_RETRY = 3
"""Times a trial whose worker died is re-run before it is left failed."""
GRACE_BEATS = 3
"""Heartbeats a trial may miss before it is stale (RDB storage)."""


# ------------------------------------------------------------------- optuna's private API
# The queue sets a trial's state and attributes by trial id through the study's storage,
# atomically, before there is a Trial object. optuna (5.x) has no public way to reach
# either: a Study's storage is ``Study._storage`` (``Trial.storage`` is public, but only
# once a Trial exists) and a trial's id is ``FrozenTrial._trial_id`` / ``Trial._trial_id``.
# ``Study.ask`` pops a WAITING trial with these same private calls, but creates a new trial
# when the queue is empty, which would overrun the exact budget. These three functions
# (set_heartbeat says why it is one) are the package's only uses of optuna's private or
# undocumented attributes; pyproject.toml pins optuna to the major version they are tested
# on.

def study_storage(study: optuna.Study) -> optuna.storages.BaseStorage:
    """The storage a study reads and writes through (optuna's private ``Study._storage``)."""
    storage: optuna.storages.BaseStorage = study._storage  # noqa: SLF001 - see above
    return storage


def trial_id(trial: FrozenTrial | optuna.Trial) -> int:
    """The storage's id of a trial (optuna's private ``_trial_id``; not its ``number``)."""
    return int(trial._trial_id)  # noqa: SLF001 - see above


def set_heartbeat(storage: optuna.storages.BaseStorage, heartbeat_s: int) -> None:
    """Give an RDB storage from :func:`open_storage` the heartbeat ``heartbeat_s`` and the
    grace of :data:`GRACE_BEATS` beats, as if it had been opened with them; other storages
    have no heartbeat.

    A worker learns its study's heartbeat from the spec stored in the study, so it opens
    the storage before it knows the heartbeat. optuna has no setter: ``RDBStorage``
    keeps the two in the attributes ``heartbeat_interval`` and ``grace_period`` it sets in
    its constructor and reads on every stale-trial check.
    """
    if isinstance(storage, optuna.storages.RDBStorage):
        storage.heartbeat_interval = heartbeat_s
        storage.grace_period = GRACE_BEATS * heartbeat_s


def is_journal(url: str) -> bool:
    return url.startswith("journal:") or url.endswith(".journal")


def default_url(output_dir: str | Path, workers: int) -> str:
    """SQLite for one worker process, the journal file for several."""
    out = Path(output_dir).absolute()
    return f"journal:{out / 'study.journal'}" if workers > 1 else f"sqlite:///{out / 'study.db'}"


def open_storage(url: str, heartbeat_s: int = 10) -> optuna.storages.BaseStorage:
    """The storage behind ``url`` (module docstring); on RDB storage with heartbeats every
    ``heartbeat_s`` seconds, stale after :data:`GRACE_BEATS` missed (:func:`set_heartbeat`
    changes the interval)."""
    if is_journal(url):
        from optuna.storages.journal import JournalFileBackend, JournalStorage

        path = Path(url.removeprefix("journal:"))
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path)))
    if "://" not in url:
        raise ValueError(f"storage = {url!r}; allowed: sqlite:///FILE, journal:FILE, "
                         f"FILE.journal or an SQLAlchemy URL such as postgresql://...")
    if url.startswith("sqlite:///"):
        Path(url.removeprefix("sqlite:///")).absolute().parent.mkdir(parents=True, exist_ok=True)
    engine: dict[str, Any] = ({"connect_args": {"timeout": 60}} if url.startswith("sqlite")
                              else {"pool_pre_ping": True})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.storages.RDBStorage(
            url, engine_kwargs=engine, heartbeat_interval=heartbeat_s,
            grace_period=GRACE_BEATS * heartbeat_s,
            heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY))


def has_heartbeat(storage: Any) -> bool:
    """Whether the storage records heartbeats (RDB storage opened by :func:`open_storage`,
    also behind the cache wrapper optuna puts around it in a study)."""
    interval = getattr(storage, "get_heartbeat_interval", None)
    return callable(interval) and interval() is not None


def spec_of(study: optuna.Study) -> dict[str, Any]:
    """The spec a study was created with."""
    data = study.user_attrs.get(SPEC_ATTR)
    if data is None:
        raise ValueError(f"study {study.study_name!r} was not created by tissuebench optimise "
                         f"(it has no {SPEC_ATTR!r} attribute)")
    return dict(data)


def create_or_load(spec: StudySpec, storage: optuna.storages.BaseStorage) -> optuna.Study:
    """Create the study (once, before any worker starts) or load it to resume.

    Raises:
        ValueError: the stored study asks a different question (a key of
            :data:`studies.optimisation.spec.QUESTION_KEYS` differs), naming the key.
    """
    name = spec["name"]
    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        study = optuna.create_study(study_name=name, storage=storage,
                                    directions=[optuna.study.StudyDirection.MAXIMIZE
                                                if d == "maximize" else
                                                optuna.study.StudyDirection.MINIMIZE
                                                for d in spec.directions])
        study.set_user_attr(SPEC_ATTR, spec.data)
        return study
    stored = spec_of(study)
    for key in QUESTION_KEYS:  # a key the study predates asks what its default asks
        have = stored.get(key, DEFAULT_SPEC.get(key))
        if have != spec[key]:
            raise ValueError(f"study {name!r} exists with {key} = {have!r}, not "
                             f"{spec[key]!r}; use another name or the stored value")
    return study


def _retried(trials: Iterable[FrozenTrial]) -> set[int]:
    """Numbers of failed trials that have a retry (their budget moved to the retry)."""
    return {int(t.system_attrs["failed_trial"]) for t in trials
            if "failed_trial" in t.system_attrs}


def budget_used(trials: list[FrozenTrial]) -> int:
    """Tickets spent or held: every trial but a failed one that was retried."""
    retried = _retried(trials)
    return sum(1 for t in trials if not (t.state == TrialState.FAIL and t.number in retried))


def top_up(study: optuna.Study, n_trials: int) -> int:
    """Enqueue tickets until the study's budget is ``n_trials``; returns how many."""
    trials = study.get_trials(deepcopy=False)
    missing = max(0, n_trials - budget_used(trials))
    for _ in range(missing):
        study.enqueue_trial({}, user_attrs={"ticket": True})
    return missing


def take_ticket(study: optuna.Study,
                view: Callable[[int], optuna.Study] | None = None) -> optuna.Trial | None:
    """Take a WAITING trial atomically (RUNNING now), or None when the queue is empty.
    ``view(number)``: the study the trial's sampler sees (``studies.optimisation.sampling``); None:
    ``study`` itself."""
    storage = study_storage(study)
    for t in study.get_trials(deepcopy=False, states=(TrialState.WAITING,)):
        try:
            if not storage.set_trial_state_values(trial_id(t), state=TrialState.RUNNING):
                continue
        except optuna.exceptions.UpdateFinishedTrialError:
            continue
        if has_heartbeat(storage):
            # At once: a worker killed before its first beat leaves a RUNNING trial that
            # optuna's stale check never sees (it only looks at trials that have beaten).
            storage.record_heartbeat(trial_id(t))  # type: ignore[attr-defined]
        # as Study.ask does with a popped trial
        trial = optuna.Trial(study if view is None else view(t.number), trial_id(t))
        trial.set_user_attr(WORKER_ATTR, worker_id())
        trial.set_user_attr(STARTED_ATTR, time.time())
        trial.set_user_attr(FAIL_ATTR, "")  # a retry inherits its original's attributes
        return trial
    return None


def worker_id(pid: int | None = None) -> str:
    return f"{socket.gethostname()}:{pid or os.getpid()}"


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this host. A zombie is dead: a worker whose launcher
    was killed is re-parented, and a parent that does not reap (PID 1 in a container)
    leaves it a zombie that ``kill(pid, 0)`` still finds."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii", errors="replace") as fh:
            state = fh.read().rpartition(")")[2].split()[0]
    except (OSError, IndexError):
        return True  # no /proc: trust kill(pid, 0)
    return state not in ("Z", "X")


ORPHAN_AFTER_S = 60.0
"""A RUNNING trial with no worker id this long after it started is orphaned: its worker
died between taking the ticket and writing its id (:func:`take_ticket` writes it within
milliseconds)."""


def requeue_dead(study: optuna.Study, dead: Iterable[str] = (), stale_after_s: float = 3600.0
                 ) -> list[int]:
    """Fail and re-queue RUNNING trials whose worker is gone; returns their numbers.

    A worker is gone when it is named in ``dead``, when it ran on this host and its
    process no longer exists, when its trial has had no worker id for ``ORPHAN_AFTER_S``,
    or, on storage without heartbeats (the journal file), when its trial started more
    than ``stale_after_s`` ago. On RDB storage the heartbeat is the judge of workers on
    other hosts (a long trial there is not failed by age). The re-queued trial keeps the
    parameters.
    """
    dead = set(dead)
    host = socket.gethostname()
    storage = study_storage(study)
    beating = has_heartbeat(storage)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        retry = RetryHeartbeatStaleTrialCallback(max_retry=MAX_RETRY)
    now = time.time()
    out = []
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        wid = str(t.user_attrs.get(WORKER_ATTR, ""))
        started = float(t.user_attrs.get(STARTED_ATTR, now))
        w_host, _, w_pid = wid.rpartition(":")
        start = t.datetime_start.timestamp() if t.datetime_start is not None else now
        gone = (wid in dead or (w_host == host and w_pid.isdigit() and not _alive(int(w_pid)))
                or (not wid and now - start > ORPHAN_AFTER_S)
                or (not beating and now - started > stale_after_s))
        if not gone:
            continue
        try:
            storage.set_trial_user_attr(trial_id(t), FAIL_ATTR, f"worker {wid} died; re-queued")
            if not storage.set_trial_state_values(trial_id(t), state=TrialState.FAIL):
                continue
        except optuna.exceptions.UpdateFinishedTrialError:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            retry(study, storage.get_trial(trial_id(t)))
        out.append(t.number)
    return out
