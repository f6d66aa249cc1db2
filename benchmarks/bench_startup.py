"""Benchmark: the command line's start-up and one axisymmetric reading, as whole processes.

Runs each command ``--runs`` times as its own process (after one warm-up run, so the OS
file cache, the bytecode caches and numba's on-disk cache are warm, as on a user's second
run: ``PYTHONDONTWRITEBYTECODE`` is dropped from the commands' environment unless
``--no-bytecode``) and prints per command the min / median /
max of its CPU time (user + sys of the process and the children it waited for, from
``os.wait4``) and of its wall time, between two host references
(:mod:`benchmarks.hostspeed`); then the same for the import of
``tissuebench.studies.cli`` alone (``python -X importtime``: the cumulative microseconds
of that module, and the whole ``python -c "import ..."`` process). The commands:
``tissuebench --version``, ``tissuebench --help`` and ``tissuebench indent --preset
stiffness-meter`` (one reading, 3864 DOFs; its reading line is printed once). A
benchmark, not a test: nothing here asserts a time. Figures: docs/performance.md,
Start-up.

Run: ``.venv/bin/python -m benchmarks.bench_startup [--runs 5] [--skip-indent] [--python-m]
[--no-bytecode]``
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

INDENT = ("indent", "--preset", "stiffness-meter")
"""The reading timed: the as-built stiffness meter on the axisymmetric block."""


def command_prefix(module: bool = False) -> list[str]:
    """How a user starts the command line: the ``tissuebench`` console script beside this
    interpreter, else (or with ``module``) ``python -m tissuebench``."""
    script = Path(sys.executable).with_name("tissuebench")
    if script.is_file() and not module:
        return [str(script)]
    return [sys.executable, "-m", "tissuebench"]


ENV: dict[str, str] | None = None
"""The commands' environment (None: this process's); set by :func:`main`."""


def run_once(argv: Sequence[str]) -> tuple[float, float, str, str]:
    """(CPU s = user + sys, wall s, stdout, stderr) of one process running ``argv``."""
    # Output to files, not pipes: the process is reaped by os.wait4 (its rusage), which
    # Popen.communicate would do first.
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t0 = time.perf_counter()
        proc = subprocess.Popen(list(argv), stdout=out, stderr=err, text=True, env=ENV)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        proc.returncode = code = os.waitstatus_to_exitcode(status)
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read(), err.read()
    if code != 0:
        raise SystemExit(f"{' '.join(argv)} exited {code}: {stderr.strip()[-500:]}")
    return usage.ru_utime + usage.ru_stime, wall, stdout, stderr


def spread(values: Sequence[float]) -> str:
    return f"{min(values):6.3f} {statistics.median(values):6.3f} {max(values):6.3f}"


def time_command(name: str, argv: Sequence[str], runs: int) -> dict[str, float]:
    """Warm-up, then ``runs`` timed processes; prints and returns the median CPU and wall."""
    _, _, first_out, _ = run_once(argv)
    cpus, walls = [], []
    for _ in range(runs):
        cpu, wall, _, _ = run_once(argv)
        cpus.append(cpu)
        walls.append(wall)
    print(f"{name:34s} CPU {spread(cpus)}   wall {spread(walls)}", flush=True)
    if name.startswith("indent"):
        print(f"  {first_out.strip().splitlines()[0]}", flush=True)
    return {"cpu_median_s": statistics.median(cpus), "wall_median_s": statistics.median(walls)}


def import_time_us(stderr: str, module: str) -> int:
    """The cumulative import time (us) of ``module`` in ``-X importtime`` output."""
    for line in stderr.splitlines():
        parts = line.split("|")
        if len(parts) == 3 and parts[2].strip() == module:
            return int(parts[1])
    raise ValueError(f"{module} not in the -X importtime output")


def time_import(module: str, runs: int) -> dict[str, float]:
    """``runs`` processes importing ``module`` under ``-X importtime``: prints its
    cumulative import time and the process's CPU and wall (min / median / max)."""
    argv = [sys.executable, "-X", "importtime", "-c", f"import {module}"]
    run_once(argv)
    imports, cpus, walls = [], [], []
    for _ in range(runs):
        cpu, wall, _, err = run_once(argv)
        imports.append(import_time_us(err, module) / 1e6)
        cpus.append(cpu)
        walls.append(wall)
    print(f"{'import ' + module:34s} CPU {spread(cpus)}   wall {spread(walls)}   "
          f"import {spread(imports)}", flush=True)
    return {"import_median_s": statistics.median(imports), "cpu_median_s": statistics.median(cpus)}


def main(argv: Sequence[str] | None = None) -> dict[str, dict[str, float]]:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs per command (default 5)")
    ap.add_argument("--skip-indent", action="store_true",
                    help="time --version, --help and the import only (no reading)")
    ap.add_argument("--python-m", action="store_true",
                    help="start the commands as `python -m tissuebench` (default: the console "
                    "script), e.g. to compare with a checkout that has another entry point")
    ap.add_argument("--no-bytecode", action="store_true",
                    help="keep PYTHONDONTWRITEBYTECODE if set: every process then compiles the "
                    "package's modules from source (about 0.07 s)")
    args = ap.parse_args(argv)
    if args.runs < 1:
        ap.error(f"--runs = {args.runs}; allowed: >= 1")
    global ENV
    set_here = "PYTHONDONTWRITEBYTECODE" in os.environ
    if set_here and not args.no_bytecode:
        ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    print(f"bytecode caches: {'off' if set_here and args.no_bytecode else 'on'} "
          f"(PYTHONDONTWRITEBYTECODE {'set' if set_here else 'not set'} here)")
    if not __package__:  # run as a file: the repo root on the path, for `benchmarks.*`
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from benchmarks.hostspeed import host_reference_ms

    prefix = command_prefix(args.python_m)
    print(f"host reference before: {host_reference_ms():.1f} ms (benchmarks.hostspeed)")
    print(f"command: {' '.join(prefix)}; {args.runs} runs each after one warm-up; "
          f"seconds, min median max", flush=True)
    results = {
        "--version": time_command("tissuebench --version", [*prefix, "--version"], args.runs),
        "--help": time_command("tissuebench --help", [*prefix, "--help"], args.runs),
    }
    if not args.skip_indent:
        results["indent"] = time_command(f"{' '.join(INDENT)}", [*prefix, *INDENT], args.runs)
    results["import"] = time_import("tissuebench.studies.cli", args.runs)
    print(f"host reference after: {host_reference_ms():.1f} ms", flush=True)
    return results


if __name__ == "__main__":
    main()
