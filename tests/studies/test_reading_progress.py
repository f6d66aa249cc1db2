"""A slow reading says what it is doing: a heartbeat line every
``PROGRESS_INTERVAL_S`` with the trial, the scenario, the reading and its last converged
increment, Newton iterations and the time elapsed. The suction reading is a stand-in whose
solve sleeps in small steps and reports progress as the real one does, the indentation
reading a real one on the coarse test mesh; no solve is timed."""

from __future__ import annotations

import dataclasses
import re
import time
from types import SimpleNamespace
from typing import Any

import pandas as pd
import pytest

from tissuebench.designspace import presets
from tissuebench.physics.sensitivity import applicable_parameters
from tissuebench.physics.suction import SuctionResult, SuctionSettings
from tissuebench.studies.engine import progress as pool
from tissuebench.studies.engine.groups import SUCTION, MeshGroup, Variant
from tissuebench.studies.engine.suction import run_suction_group
from tests.support.models import patch_model

STEP_S = 0.02
INTERVAL_S = 0.05


class _SlowModel:
    """Sleeps ``steps`` x STEP_S per solve, counting Newton iterations as it goes and
    reporting a seal and two pressure increments."""

    def __init__(self, steps: int) -> None:
        self.steps = steps
        self.newton_stats: Any = None

    def with_tissue(self, tissue: Any) -> "_SlowModel":
        return self

    def state(self) -> None:
        return None

    def restore(self, state: Any) -> "_SlowModel":
        return self

    def solve(self, progress: Any = None, checkpoint: Any = None) -> SuctionResult:
        self.newton_stats = SimpleNamespace(iterations=0)
        rows = [{"phase": "precompression", "pressure_kPa": 0.0, "rise_mm": -0.03},
                {"phase": "pressure", "pressure_kPa": 6.65, "rise_mm": 2.0},
                {"phase": "pressure", "pressure_kPa": 13.3, "rise_mm": 4.5}]
        for k, row in enumerate(rows):
            for _ in range(self.steps):
                time.sleep(STEP_S)
                self.newton_stats.iterations += 1
            if progress is not None:
                progress(row)
        layers = pd.DataFrame({"layer": ["skin"], "max_log_strain": [0.1]})
        return SuctionResult(4.5, 0.0133, pd.DataFrame(rows), pd.DataFrame(), layers,
                             {"dofs": 10.0, "newton_iterations": 3.0 * self.steps,
                              "wall_s": 0.0})


def _group() -> MeshGroup:
    tissue = presets.tissue("suction-3d")
    soft = Variant(tissue.with_parameter("skin.E_MPa", 0.5 * tissue.skin.E_MPa),
                   {"parameter": "skin.E_MPa", "factor": 0.5})
    return MeshGroup(presets.device("lymphatouch-head"), tissue, (soft,),
                     {"scenario": "skin200-adipose50-muscle100"}, model=SUCTION,
                     forearm=presets.forearm("forearm-short"))


def test_slow_readings_say_trial_scenario_reading_and_elapsed(monkeypatch, capsys) -> None:
    patch_model(monkeypatch, "suction_model", lambda *a, **k: _SlowModel(steps=10))
    monkeypatch.setattr(pool, "PROGRESS_INTERVAL_S", INTERVAL_S)
    with pool.progress_labels(trial=7):
        rows = run_suction_group(_group(), SuctionSettings(), None)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    # The reading is the rise from the seal; the rise from the undeformed skin is kept.
    assert rows[0]["reading"] == pytest.approx(4.53) and rows[0]["rise_mm"] == 4.5
    beats = [line for line in capsys.readouterr().out.splitlines() if "elapsed" in line]
    # 0.6 s a reading at one line per 0.05 s: many lines for each, whatever the load.
    ref = [b for b in beats if "skin200-adipose50-muscle100, reference" in b]
    soft = [b for b in beats if "skin200-adipose50-muscle100, skin.E_MPa x 0.5" in b]
    assert len(ref) >= 3 and len(soft) >= 3, beats
    assert all(b.lstrip().startswith("... trial=7 scenario ") for b in beats)
    assert any("increment 1 converged at 6.65 kPa" in b for b in ref)
    assert any("sealed (rise -0.0300 mm)" in b for b in ref)
    iterations = [int(m.group(1)) for b in ref if (m := re.search(r"Newton iteration (\d+)", b))]
    assert iterations and iterations == sorted(iterations) and iterations[-1] > 0
    elapsed = [float(re.search(r"(\d+) s elapsed", b).group(1)) for b in ref]  # type: ignore[union-attr]
    assert elapsed == sorted(elapsed)


def test_a_quick_reading_says_nothing_and_labels_are_scoped(monkeypatch, capsys) -> None:
    patch_model(monkeypatch, "suction_model", lambda *a, **k: _SlowModel(steps=0))
    monkeypatch.setattr(pool, "PROGRESS_INTERVAL_S", 5.0)
    with pool.progress_labels(trial=1):
        run_suction_group(_group(), SuctionSettings(), None)
    assert "elapsed" not in capsys.readouterr().out
    beat = pool.ReadingHeartbeat("scenario nominal, reference", lambda: "working")
    assert "trial=" not in beat.line() and "working" in beat.line()


def test_local_sensitivities_in_progress_are_named(monkeypatch, capsys) -> None:
    """The local sensitivities' heartbeat names them (a fake that sleeps)."""
    import tissuebench.physics.sensitivity.suction as sens

    def slow_local(model: Any, names: Any, **kwargs: Any) -> list[Any]:
        assert kwargs.get("reading") == "suction_rise"
        time.sleep(10 * STEP_S)
        return [SimpleNamespace(parameter=n, elasticity=-0.5, note="") for n in names]

    patch_model(monkeypatch, "suction_model", lambda *a, **k: _SlowModel(steps=0))
    monkeypatch.setattr(sens, "suction_local_sensitivities", slow_local)
    monkeypatch.setattr(pool, "PROGRESS_INTERVAL_S", INTERVAL_S)
    names = tuple(applicable_parameters(presets.tissue("suction-3d")))[:2]
    group = dataclasses.replace(_group(), variants=(), local=names)
    rows = run_suction_group(group, SuctionSettings(), None)
    assert [r["elasticity"] for r in rows if r["variant"] == "local"] == [-0.5, -0.5]
    out = capsys.readouterr().out
    assert f"reference, local sensitivities of {', '.join(names)}" in out


@pytest.mark.fe
def test_indentation_readings_beat_too(monkeypatch, capsys) -> None:
    """The stiffness meter's readings (minutes each on the 3D forearm) say the same: a
    real flat-block reading on the coarse test mesh lasts many heartbeat intervals."""
    from tissuebench.studies.engine.groups import INDENTATION
    from tissuebench.studies.engine.indentation import run_indentation_group
    from tests.support.fe_models import coarse_settings

    monkeypatch.setattr(pool, "PROGRESS_INTERVAL_S", INTERVAL_S)
    group = MeshGroup(presets.device("stiffness-meter"), presets.tissue("indent-axisym"), (),
                      {"scenario": "nominal"}, model=INDENTATION)
    with pool.progress_labels(trial=2):
        rows = run_indentation_group(group, coarse_settings(), None)
    assert [r["status"] for r in rows] == ["ok"]
    beats = [line for line in capsys.readouterr().out.splitlines() if "elapsed" in line]
    assert beats and all(b.lstrip().startswith("... trial=2 scenario nominal, reference")
                         for b in beats), beats
    assert any(re.search(r"Newton iteration \d+", b) for b in beats), beats


def test_the_launcher_relays_each_workers_latest_progress_line(tmp_path) -> None:
    """``optimise``'s terminal shows what each worker is doing: the last heartbeat line
    of each worker log written since the last look, and nothing when none is new."""
    from tissuebench.studies.optimisation.launcher import HeartbeatRelay

    a, b = tmp_path / "worker-0.log", tmp_path / "worker-1.log"
    a.write_text("trial 0 ...\n  ... trial=0 scenario nominal, reference: 10 s elapsed\n"
                 "  ... trial=0 scenario nominal, reference: 20 s elapsed\n")
    b.write_text("  scenario=nominal: ok, rise 1.2 mm, 4 s\n")
    relay = HeartbeatRelay(tmp_path)
    assert relay.latest() == ["worker-0: ... trial=0 scenario nominal, reference: 20 s elapsed"]
    assert relay.latest() == []
    with open(b, "a") as f:
        f.write("  ... trial=1 scenario nominal, reference: 10 s elapsed\n")
    assert relay.latest() == ["worker-1: ... trial=1 scenario nominal, reference: 10 s elapsed"]
