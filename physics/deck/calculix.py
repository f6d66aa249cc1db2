"""Run a deck in CalculiX and read its ``.dat`` into tissuebench's result.json form.

A deck carries what its reading needs in ``** tissuebench-meta`` comment lines (a JSON
object, :func:`meta_lines`): the kind of model, the force factor (CalculiX prints the
reactions of an axisymmetric model for its 2 degree expansion, 180 times less than the
whole ring; a symmetric 3D model's forces are times its symmetry factor) and, for the
suction head, the nodes and weights of the rise. The reader takes the last block of each
print request (``FREQUENCY`` = the step's end), and per layer the peak von Mises stress
(of the printed Cauchy stress) and the peak largest principal logarithmic strain
``0.5 ln(1 + 2 e1)`` of the printed Lagrange strain ``e`` (its largest eigenvalue ``e1``)
over the integration points, with the element where each occurs.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from tissuebench.physics.solver.materials import von_mises

META_PREFIX = "** tissuebench-meta "
META_CHUNK = 100
"""Characters of the JSON per comment line (Abaqus reads lines of at most 256)."""

_BLOCK = re.compile(r"^\s*(?P<what>.+?) \((?P<cols>[^)]*)\)\s*for ?set (?P<set>\S+) and time\s+"
                    r"(?P<time>\S+)\s*$")


class CalculixError(RuntimeError):
    """CalculiX is missing, failed, or its output lacks a reading."""


def meta_lines(meta: Mapping[str, Any]) -> list[str]:
    """``meta`` as ``** tissuebench-meta`` comment lines (sorted keys: deterministic)."""
    text = json.dumps(meta, sort_keys=True, separators=(",", ":"))
    return [META_PREFIX + text[k:k + META_CHUNK] for k in range(0, len(text), META_CHUNK)]


def read_meta(deck_text: str) -> dict[str, Any]:
    """The metadata of a deck written by tissuebench.

    Raises:
        CalculixError: no ``** tissuebench-meta`` lines.
    """
    parts = [line[len(META_PREFIX):] for line in deck_text.splitlines()
             if line.startswith(META_PREFIX)]
    if not parts:
        raise CalculixError("the deck has no tissuebench-meta lines (not written by "
                            "tissuebench)")
    meta: dict[str, Any] = json.loads("".join(parts))
    return meta


def ccx_path() -> str | None:
    """The CalculiX executable on ``PATH`` (Debian's ``ccx``), or None."""
    return shutil.which("ccx")


def run_calculix(deck: Path, timeout_s: float | None = None) -> Path:
    """Run CalculiX on ``deck`` (``NAME.inp``) in its folder, one thread; returns
    ``NAME.dat``. ``timeout_s``: give up after that long, s (None: wait; a deck of the
    3D models on the default mesh runs for an hour or more, docs/validation.md, Input
    decks).

    Raises:
        CalculixError: ``ccx`` not on PATH, a non-zero exit, no ``Job finished``, or the
            timeout.
    """
    exe = ccx_path()
    if exe is None:
        raise CalculixError("CalculiX (ccx) is not on PATH; on Debian: apt-get install "
                            "calculix-ccx")
    deck = Path(deck)
    env = {**os.environ, "OMP_NUM_THREADS": "1", "CCX_NPROC_STIFFNESS": "1",
           "CCX_NPROC_RESULTS": "1"}
    try:
        proc = subprocess.run([exe, "-i", deck.stem], cwd=deck.parent, capture_output=True,
                              text=True, env=env, timeout=timeout_s, check=False)
    except subprocess.TimeoutExpired:
        raise CalculixError(f"ccx ran past {timeout_s:g} s on {deck.name}") from None
    (deck.parent / f"{deck.stem}.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0 or "Job finished" not in proc.stdout:
        errors = [line.strip() for line in proc.stdout.splitlines() if "ERROR" in line]
        raise CalculixError(f"ccx failed (exit {proc.returncode}): "
                            f"{errors[0] if errors else 'no Job finished'}; log in "
                            f"{deck.stem}.log")
    return deck.parent / f"{deck.stem}.dat"


def read_dat(text: str, until: float | None = None) -> dict[tuple[str, str], np.ndarray]:
    """The last block of every print request of a ``.dat``: ``(what, SET)`` -> rows.

    ``what`` is the block's first words (``total force``, ``displacements``,
    ``stresses``, ``strains``, ``forces``); rows are the numbers of each line (node or
    element and integration point first). ``until``: the last block at or before that
    total time (CalculiX counts it on across steps: step 2 of unit steps ends at 2).
    """
    out: dict[tuple[str, str], np.ndarray] = {}
    key: tuple[str, str] | None = None
    rows: list[list[float]] = []

    def close() -> None:
        if key is not None:
            out[key] = np.array(rows, dtype=float)

    for line in text.splitlines():
        head = _BLOCK.match(line)
        if head:
            close()
            key, rows = (head["what"].strip(), head["set"].upper()), []
            if until is not None and float(head["time"]) > until * (1 + 1e-9):
                key = None
        elif key is not None and line.strip():
            rows.append([float(v) for v in line.split()])
    close()
    return out


def _peaks(stress: np.ndarray, strain: np.ndarray) -> dict[str, float]:
    """Peak von Mises (kPa) and largest principal log strain over integration points."""
    def tensors(b: np.ndarray) -> np.ndarray:
        t = np.empty((len(b), 3, 3))
        xx, yy, zz, xy, xz, yz = (b[:, k] for k in range(2, 8))
        t[:, 0, 0], t[:, 1, 1], t[:, 2, 2] = xx, yy, zz
        t[:, 0, 1] = t[:, 1, 0] = xy
        t[:, 0, 2] = t[:, 2, 0] = xz
        t[:, 1, 2] = t[:, 2, 1] = yz
        return t

    vm = von_mises(tensors(stress))
    e1 = np.linalg.eigvalsh(tensors(strain))[:, -1]
    log_strain = 0.5 * np.log1p(2.0 * e1)
    i, j = int(np.argmax(vm)), int(np.argmax(log_strain))
    return {"max_von_mises_kPa": float(vm[i]) * 1e3, "von_mises_element": int(stress[i, 0]),
            "max_log_strain": float(log_strain[j]), "log_strain_element": int(strain[j, 0])}


def deck_result(deck_text: str, dat_text: str) -> dict[str, Any]:
    """The reading and the per-layer peaks of a finished CalculiX run, in the keys of the
    result.json that ``tissuebench indent`` / ``suction`` write.

    Raises:
        CalculixError: a print block the deck's metadata names is missing.
    """
    meta = read_meta(deck_text)
    blocks = read_dat(dat_text)

    def block(what: str, name: str) -> np.ndarray:
        found = blocks.get((what, name))
        if found is None or not len(found):
            raise CalculixError(f"no '{what}' block for set {name} in the .dat")
        return found

    factor = float(meta["force_factor"])
    out: dict[str, Any] = {"solver": "calculix", "model": meta["model"]}
    if meta["model"].startswith("indentation-"):
        # The device's reactions hold it down: the skin's force on it, upward, is -RF
        # along the device axis (y of the axisymmetric model, z of the 3D one).
        axis = int(meta.get("force_axis", 1))
        force = {part: -factor * float(block("total force", part)[-1][axis])
                 for part in meta["parts"]}
        out["indenter_force_N"] = force.get("PIN", 0.0)
        out["plate_force_N"] = force.get("PLATE", 0.0)
        out["total_force_N"] = sum(force.values())
        out["descent_mm"] = float(meta["descent_mm"])
    else:
        def rise(u: np.ndarray) -> float:
            value = {(int(r[0]), c): r[1 + c] for r in u for c in range(3)}
            return float(sum(w * value[(int(n), int(c))] for n, c, w in meta["rise"]))

        out["rise_mm"] = rise(block("displacements", "RISE"))
        out["pressure_kPa"] = float(meta["pressure_kPa"])
        if meta.get("steps") == 2:  # the pre-compression, then the pressure
            sealed = read_dat(dat_text, until=1.0).get(("displacements", "RISE"))
            if sealed is None or not len(sealed):
                raise CalculixError("no 'displacements' block for set RISE at the end of "
                                    "step 1 in the .dat")
            out["sealed_rise_mm"] = rise(sealed)
            out["suction_rise_mm"] = out["rise_mm"] - out["sealed_rise_mm"]
        if meta.get("rim_sets"):
            # The rim's reactions hold it down: the skin's force on it, upward, is -RF_z.
            out["rim_force_N"] = float(sum(
                -factor * float(block("total force", name)[-1][2]) for name in meta["rim_sets"]))
    out["layers"] = [{"layer": name, **_peaks(block("stresses", name.upper()),
                                              block("strains", name.upper()))}
                     for name in meta["layers"]]
    return out
