"""Result directories written all at once: a reader never sees a partial set of files."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd


def check_out_dir(out: str | Path) -> Path:
    """Validate an output directory before any work: it is a directory or can be made one.

    Writability is probed by making and removing an empty temporary directory in the
    nearest existing ancestor (permission bits say little when running as root, or on
    /proc). Returns the absolute path; raises ``ValueError`` naming the problem.
    """
    p = Path(out).absolute()
    if p.exists() and not p.is_dir():
        raise ValueError(f"--out {p} exists and is not a directory")
    ancestor = p
    while not ancestor.exists():
        ancestor = ancestor.parent
    try:
        if not ancestor.is_dir():
            raise OSError("not a directory")
        os.rmdir(tempfile.mkdtemp(prefix=".probe.", dir=ancestor))
    except OSError as exc:
        raise ValueError(f"--out {p}: {ancestor} is not a writable directory ({exc})") from None
    return p


def json_text(payload: Mapping[str, Any]) -> str:
    """Pretty JSON; non-finite floats become ``null`` (JSON has no NaN or Infinity)."""
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, Mapping):
            return {str(k): clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if hasattr(v, "item") and callable(v.item):  # numpy scalars
            return clean(v.item())
        return v

    return json.dumps(clean(payload), indent=2, allow_nan=False) + "\n"


def write_files(out_dir: str | Path, files: Mapping[str, str]) -> dict[str, Path]:
    """Write ``{file name: text}`` into ``out_dir`` atomically; return the paths.

    The files are written into a temporary sibling directory first. A new ``out_dir`` is
    that directory renamed (one atomic step); into an existing one each file is moved by
    an atomic rename, replacing files of the same names and leaving others alone. On any
    failure nothing is left behind.
    """
    out = Path(out_dir).absolute()
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        tmp.chmod(0o755)  # mkdtemp makes it 0700; it may become out_dir itself
        for name, text in files.items():
            with open(tmp / name, "w", encoding="utf-8", newline="") as fh:
                fh.write(text)
        if not out.exists():
            os.replace(tmp, out)
        else:
            for name in files:
                os.replace(tmp / name, out / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {name: out / name for name in files}


def write_parquet(out_dir: str | Path, name: str, table: pd.DataFrame) -> Path:
    """Write ``table`` as Parquet file ``name`` in ``out_dir`` atomically (temp + rename)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
    os.close(fd)
    try:
        table.to_parquet(tmp, index=False)
        os.replace(tmp, out / name)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return out / name


def merge_config(defaults: Mapping[str, Any], config: Mapping[str, Any] | None) -> dict[str, Any]:
    """``defaults`` updated by ``config``; an unknown key is a ValueError naming it."""
    cfg = dict(defaults)
    for key, value in (config or {}).items():
        if key not in defaults:
            raise ValueError(f"unknown config key {key!r}; allowed: {', '.join(defaults)}")
        cfg[key] = value
    return cfg


def progress_printer(verbose: bool) -> Callable[[str], None]:
    """A line printer that flushes (progress through a pipe), or a no-op."""
    if not verbose:
        return lambda _: None
    return lambda text: print(text, flush=True)


def write_study(out_dir: str | Path, tables: Mapping[str, pd.DataFrame], parquet: Sequence[str],
                summary_md: str, cfg: Mapping[str, Any]) -> None:
    """Write a study's tables: ``NAME.csv`` for each table, ``NAME.parquet`` for those in
    ``parquet``, ``summary.md`` and ``config.json`` (the config without ``verbose``)."""
    files = {f"{name}.csv": t.to_csv(index=False) for name, t in tables.items()}
    files["summary.md"] = summary_md
    files["config.json"] = json_text({k: v for k, v in cfg.items() if k != "verbose"})
    write_files(out_dir, files)
    for name in parquet:
        write_parquet(out_dir, f"{name}.parquet", tables[name])
