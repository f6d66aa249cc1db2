"""Atomic ``.npz`` files, and the checkpoints a killed solve resumes from.

A long solve (the 3D suction reading takes 15-50 min) writes its state after every
converged load increment; a run killed at any moment leaves either the previous
checkpoint or the new one, never a torn file (a temporary file in the same directory,
then ``os.replace``). The checkpoint carries a key of everything that defines the
problem, so a checkpoint of another problem (design, materials, settings, mesh, or the
caller's ``tag``, e.g. a code fingerprint) is never resumed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


def atomic_savez(path: str | Path, **arrays: Any) -> None:
    """``np.savez(path, **arrays)`` atomically: a temporary file beside ``path`` (a unique
    name, so two writers never collide), then a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".npz", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(name, path)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return repr(value)


def problem_key(parts: Any, arrays: tuple[np.ndarray, ...] = ()) -> str:
    """SHA-256 of ``parts`` (dataclasses, dicts, lists and scalars, as sorted JSON) and
    the bytes of ``arrays`` (with their dtypes and shapes)."""
    h = hashlib.sha256(json.dumps(_plain(parts), sort_keys=True).encode())
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


@dataclass(frozen=True)
class Checkpoint:
    """Where a solve keeps its last converged increment.

    Attributes:
        path: the ``.npz`` file (its directory is created on the first write).
        tag: more identity of the problem than the model knows (e.g. the code's
            fingerprint); a checkpoint written under another tag is not resumed.
    """

    path: Path
    tag: str = ""

    def save(self, key: str, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Write the state (``meta``: JSON-able scalars and lists; ``arrays``: float
        arrays) under the problem ``key``."""
        payload = json.dumps({"key": key, "tag": self.tag, **meta}, allow_nan=True)
        atomic_savez(self.path, _meta=np.array(payload), **arrays)

    def load(self, key: str) -> tuple[dict[str, Any], dict[str, np.ndarray]] | None:
        """``(meta, arrays)`` of the checkpoint if it is there, readable and of this
        problem (``key`` and tag), else None."""
        if not self.path.is_file():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as f:
                meta = json.loads(str(f["_meta"]))
                arrays = {k: f[k] for k in f.files if k != "_meta"}
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
            return None
        if meta.get("key") != key or meta.get("tag") != self.tag:
            return None
        return meta, arrays

    def clear(self) -> None:
        """Remove the checkpoint (the solve it served has finished)."""
        self.path.unlink(missing_ok=True)
