"""Real optimisation studies on SQLite: a tiny study end to end, and resume after kill -9."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import optuna
import pandas as pd
import pytest
from optuna.trial import TrialState

from tissuebench.studies.optimisation import storage as st
from tissuebench.studies.optimisation.objectives import non_dominated, signed_for_minimisation
from tests.support.study_fixture import REPO, TINY, run_tiny_study, toml

pytestmark = pytest.mark.fe


def _load(url: str, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=st.open_storage(url))


def test_tiny_study_budget_pareto_and_constraints(tiny_study):
    study = _load(tiny_study.url, tiny_study.name)
    trials = study.get_trials(deepcopy=False)
    assert len(trials) == TINY["trials"]
    assert all(t.state in (TrialState.COMPLETE, TrialState.FAIL) for t in trials)
    done = [t for t in trials if t.state == TrialState.COMPLETE]
    assert len(done) >= 3, [t.user_attrs.get("fail_reason") for t in trials]
    # The progress lines: one per trial and the final bar.
    assert tiny_study.stdout.count("trial ") >= TINY["trials"]
    table = pd.read_csv(tiny_study.out / "results" / "trials.csv")
    assert len(table) == TINY["trials"]
    for col in ("pin_diameter_mm", "pin_length_mm", "robust_sensitivity_dlnR_dlnE",
                "selectivity_ratio", "confounding_ratio", "g_load_cell", "g_min_pin_length",
                "g_skin_strain", "reading_N", "max_skin_log_strain"):
        assert col in table, col
    # Feasible designs meet every constraint, and only they can be on the front.
    g = table[[c for c in table if c.startswith("g_")]]
    assert ((g.max(axis=1) <= 0) == table.feasible).all()
    assert not (table.pareto & ~table.feasible).any()
    # The front is exactly the non-dominated feasible set (brute force).
    ok = table[table.feasible & (table.state == "COMPLETE")]
    cols = ["robust_sensitivity_dlnR_dlnE", "selectivity_ratio", "confounding_ratio"]
    pts = np.array([signed_for_minimisation(r, ["maximize", "maximize", "minimize"])
                    for r in ok[cols].to_numpy()])
    for i, p in enumerate(pts):
        dominated = any(np.all(q <= p) and np.any(q < p) for q in pts)
        assert dominated != bool(ok.pareto.iloc[i])
    assert non_dominated(pts).tolist() == ok.pareto.tolist()
    # Every Pareto design has its dimension table, STEP and readings next to them.
    for n in ok[ok.pareto].trial:
        d = tiny_study.out / "results" / "pareto" / f"trial-{n}"
        assert (d / "dimensions.csv").is_file() and (d / "indenter.step").is_file()
        readings = pd.read_csv(d / "trial.csv")
        assert set(cols) <= set(readings.name)
    # Each Pareto design's details (solved together across the designs) are its own: its
    # loading curve ends at its own nominal reading. Measured on this study: -0.10 /
    # +0.13 / +0.10 % apart (the main job: 0.09 / 0.16 %), the curve being read without
    # the study's jump to the target force; 0.5 % is 3.8x the largest, and another
    # design's curve is off by far more.
    bundle = tiny_study.out / "results" / "bundle"
    curves = pd.read_parquet(bundle / "curves.parquet").groupby("trial").tail(1)
    robust = pd.read_parquet(bundle / "robustness.parquet")
    nominal = robust[robust.scenario == "nominal"].groupby("trial").reading.first()
    # the per-design tables hold the Pareto designs and the as-built reference (trial -1)
    assert sorted(curves.trial) == sorted([*ok[ok.pareto].trial, -1]) == sorted(nominal.index)
    for _, c in curves.iterrows():
        assert c.total_force_N == pytest.approx(3.93)
        assert c.indenter_force_N == pytest.approx(nominal[c.trial], rel=5e-3)
    tornado = pd.read_parquet(bundle / "tornado.parquet")
    # E, nu of 3 layers, and the contact's friction: the reading at mu 0.5 against the
    # frictionless reading of the same path; friction holds the skin under the plate, so
    # the pin's share falls (-3.6 % on the coarse as-built meter, docs/validation.md,
    # Friction)
    assert (tornado.groupby("trial").parameter.nunique() == 7).all()
    fr = tornado[tornado.parameter == "contact.friction"]
    assert (fr.factor == 0.5).all() and (fr.change_pct < 0).all()
    assert (fr.sensitivity_pct == fr.change_pct.abs()).all()
    # The physics: at these loads every reading is well inside the 1000 g cell. Measured
    # (evaluate_design on TINY's spec, coarse mesh, nominal scenario) at the corners of its
    # design box: the reading grows with pin length, diameter and tip sharpness, from
    # 0.179 N (sphere, 1.8 x 0.8 mm) to 0.524 N (corner, fillet ratio 0.05, 2.4 x 1.4 mm);
    # the robust sensitivity runs from 0.475 (full fillet, 1.8 x 0.8 mm) down to 0.322
    # (that sharp 2.4 x 1.4 mm corner). Seven designs inside the box fell between
    # (0.235-0.476 N, 0.349-0.459), as did this study's (0.218-0.313 N, 0.424-0.471). The
    # bounds sit 10-16 % outside the corners' range, so they hold for any design the sampler
    # may draw in the box, not only for seed 7's; the coarse-mesh reading itself repeats to
    # about 1e-10 N, so the margin is for the trend between corners, not for noise.
    assert (ok.reading_N > 0.15).all() and (ok.reading_N < 0.6).all()
    assert (ok.robust_sensitivity_dlnR_dlnE > 0.28).all()
    assert (ok.robust_sensitivity_dlnR_dlnE < 0.52).all()


def _cache_files(root) -> int:
    return sum(1 for _ in root.rglob("*.json")) if root.exists() else 0


def _counts(url: str, name: str) -> tuple[int, list[optuna.trial.FrozenTrial]]:
    trials = _load(url, name).get_trials(deepcopy=False)
    finished = sum(int(t.user_attrs.get("readings_computed", 0)) for t in trials
                   if t.state.is_finished())
    return finished, trials


def test_resume_after_kill_loses_nothing_and_computes_nothing_twice(tmp_path):
    cfg = {**TINY, "name": "killed", "trials": 3, "report": False,
           "scenarios": [[0.5, 2.0, 1.0], [2.0, 0.5, 1.0]],
           "output_dir": str(tmp_path / "study"), "cache_dir": str(tmp_path / "cache")}
    path = tmp_path / "study.toml"
    path.write_text(toml(cfg), encoding="utf-8")
    url = f"sqlite:///{tmp_path / 'study' / 'study.db'}"
    cmd = [sys.executable, "-m", "tissuebench", "optimise", "--config", str(path)]
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, bufsize=1, start_new_session=True)
    cache = tmp_path / "cache"
    killed_at = None
    first_done = threading.Event()

    def read_lines() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:  # "trial N STATE" once a trial is finished and stored
            if re.match(r"trial \d+ ", line):
                first_done.set()

    reader = threading.Thread(target=read_lines, daemon=True)
    reader.start()
    try:
        # Wait for the first trial's line on stdout (immediate: the database poll of
        # earlier versions could take longer than a reading and miss the second trial),
        # then poll the cache directory, which is cheap, and kill at the first reading the
        # next trial writes: a reading takes ~0.1-0.5 s, so the kill lands inside it.
        deadline = time.monotonic() + 600
        computed = None
        if first_done.wait(timeout=600) and proc.poll() is None:
            computed = _cache_files(cache)
        while computed is not None and time.monotonic() < deadline and proc.poll() is None:
            if _cache_files(cache) > computed:
                os.killpg(proc.pid, signal.SIGKILL)
                break
            time.sleep(0.005)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        reader.join(timeout=10)
    if computed is not None and proc.returncode == -signal.SIGKILL:
        done, trials = _counts(url, "killed")
        running = [t for t in trials if t.state == TrialState.RUNNING]
        if running:
            killed_at = (done, _cache_files(cache), running[0].number)
    assert killed_at is not None, "the study ended before it could be killed mid-trial"
    computed_before, files_at_kill, victim = killed_at
    partial = files_at_kill - computed_before
    assert partial >= 1
    # Restart: the dead worker's trial is failed, re-queued with its parameters, and run.
    out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=900)
    assert out.returncode == 0, out.stdout + out.stderr
    assert f"re-queued trials [{victim}]" in out.stdout
    computed_total, trials = _counts(url, "killed")
    by_number = {t.number: t for t in trials}
    assert st.budget_used(trials) == 3
    assert sum(t.state == TrialState.COMPLETE for t in trials) + sum(
        t.state == TrialState.FAIL and t.number != victim for t in trials) == 3
    assert by_number[victim].state == TrialState.FAIL
    retry = [t for t in trials if t.system_attrs.get("failed_trial") == victim]
    # The retry keeps every parameter the killed trial had drawn (all of them here: it
    # was killed after it had cached readings).
    assert len(retry) == 1 and retry[0].params == by_number[victim].params
    # Nothing computed twice: every cache entry was computed exactly once, and the retry
    # read from the cache what its killed original had finished.
    assert _cache_files(cache) == computed_total + partial
    assert int(retry[0].user_attrs["readings_cached"]) == partial
    # No finished trial was lost: the first trial is untouched.
    assert by_number[0].state.is_finished() and 0 != victim


def test_journal_launcher_requeues_the_trial_of_a_killed_worker(tmp_path):
    """Several local workers share optuna's journal file (no heartbeat): the launcher sees
    its worker die, fails that trial, re-queues its parameters and starts a new worker."""
    cfg = {**TINY, "name": "journal", "trials": 4, "workers": 2, "report": False,
           "output_dir": str(tmp_path / "study"), "cache_dir": str(tmp_path / "cache")}
    path = tmp_path / "study.toml"
    path.write_text(toml(cfg), encoding="utf-8")
    url = f"journal:{tmp_path / 'study' / 'study.journal'}"
    proc = subprocess.Popen([sys.executable, "-m", "tissuebench", "optimise", "--config",
                             str(path)], cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    victim = None
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and victim is None and proc.poll() is None:
            time.sleep(0.2)
            if not (tmp_path / "study" / "study.journal").exists():
                continue
            try:
                trials = _load(url, "journal").get_trials(deepcopy=False)
            except KeyError:  # the study is being created
                continue
            running = [t for t in trials if t.state == TrialState.RUNNING
                       and st.WORKER_ATTR in t.user_attrs]
            if running:
                pid = int(str(running[0].user_attrs[st.WORKER_ATTR]).rpartition(":")[2])
                os.kill(pid, signal.SIGKILL)
                victim = running[0].number
        out, _ = proc.communicate(timeout=900)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert victim is not None, "no trial was seen running"
    assert proc.returncode == 0, out.decode(errors="replace")
    trials = _load(url, "journal").get_trials(deepcopy=False)
    assert st.budget_used(trials) == 4 and len(trials) == 5
    assert all(t.state.is_finished() for t in trials)
    failed = next(t for t in trials if t.number == victim)
    assert failed.state == TrialState.FAIL and "died" in failed.user_attrs[st.FAIL_ATTR]
    retry = [t for t in trials if t.system_attrs.get("failed_trial") == victim]
    # The worker may have died before drawing every parameter: the retry keeps those drawn.
    assert len(retry) == 1 and retry[0].params.items() >= failed.params.items()
    # The replacement ran under another worker process.
    assert retry[0].user_attrs[st.WORKER_ATTR] != failed.user_attrs[st.WORKER_ATTR]
