"""Suction rise and its skin / adipose sensitivities from tissuebench and from CalculiX.

For each pressure the suction model (fibres removed: the decks are the matrix) is solved
by tissuebench at the base materials and at skin E and adipose E times 0.5 and 2, and each
state's deck (``physics.deck.solid3d``) is run in CalculiX. The table gives both rises and
the 50 % / 200 % sensitivities ``ln(rise(2E) / rise(E/2)) / ln 4`` with the
skin-to-adipose ratio, of the rise and of the rise from the sealed state (the rim's
pre-compression sinks the centre first); a second table the single runs (rise, sealed rise, rim force, the
stability of tissuebench's state and whether it switched branch, wall times).
``--model small``: the tests' short coarse forearm under a 24 x 16 mm aperture (10.2k
DOFs); ``--model default``: the as-built head on the default mesh of the nominal forearm
(43k DOFs). ``--rim``: bonded (skin under the rim held) or contact (the rigid rim,
pre-compressed). ``--orders``: tissuebench's contact quadrature orders on the skin facets
(``SuctionSettings.surface_intorder``; the model's default is 4), each solved; the deck is
written from the last.

Run ``python -m benchmarks.deck_compare [--model small|default] [--rim bonded|contact]
[--pressures-kPa 1,13.3] [--orders 4,19] [--stepping adaptive|direct] [--jobs N] [--out DIR]``.
Records: docs/validation.md, Input decks.
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import Any

PARAMETERS = ("skin.E_MPa", "adipose.E_MPa")
CASES = ("base",) + tuple(f"{name}*{f}" for name in PARAMETERS for f in (0.5, 2.0))


def _model(model_name: str, rim: str, pressure_kPa: float, order: int, stepping: str) -> Any:
    import dataclasses

    from tissuebench.designspace.presets import device, forearm, tissue
    from tissuebench.physics.suction import SuctionSettings, suction_model

    base = tissue("suction-3d").with_parameter("skin.eps0", None)
    if model_name == "small":
        from tests.support.suction_fixtures import SMALL_DESIGN, SMALL_FOREARM, small_settings

        settings = dataclasses.replace(small_settings(rim, pressure_kPa),
                                       surface_intorder=order, stepping=stepping)
        return suction_model(SMALL_DESIGN, base, SMALL_FOREARM, settings)
    settings = dataclasses.replace(SuctionSettings(), rim=rim, pressure_MPa=pressure_kPa * 1e-3,
                                   surface_intorder=order, stepping=stepping)
    return suction_model(device("lymphatouch-head"), base, forearm("forearm-nominal"), settings)


def _calculix_row(case: str, pressure_kPa: float, text: str, deck: Path) -> dict[str, Any]:
    """The CalculiX row of one case: its deck run in ``deck``'s folder, or a finished run
    of the same deck there read back."""
    from tissuebench.physics.deck.calculix import deck_result, run_calculix

    t0 = time.perf_counter()
    log, dat = deck.with_suffix(".log"), deck.with_suffix(".dat")
    if not (deck.is_file() and deck.read_text() == text and log.is_file()
            and "Job finished" in log.read_text() and dat.is_file()):
        # A run of the same deck that finished in --out DIR is kept across restarts.
        deck.write_text(text)
        dat = run_calculix(deck)
    theirs = deck_result(text, dat.read_text())
    row = {"case": case, "solver": "calculix", "rise_mm": theirs["rise_mm"],
           "sealed_rise_mm": theirs.get("sealed_rise_mm", 0.0),
           "rim_force_N": theirs.get("rim_force_N", float("nan")),
           "negative_eigenvalues": float("nan"), "branch_switch": float("nan"),
           "wall_s": time.perf_counter() - t0}
    print(f"  {pressure_kPa:g} kPa {case} calculix: rise {row['rise_mm']:.5f} mm, "
          f"sealed {row['sealed_rise_mm']:.5f} mm ({row['wall_s']:.0f} s)", flush=True)
    return row


def _code() -> str:
    """The suction model's code fingerprint (``studies.engine.code_fingerprint``)."""
    from tissuebench.studies.engine import code_fingerprint

    return str(code_fingerprint("suction-3d"))


def _kept_row(path: Path) -> dict[str, Any] | None:
    """A tissuebench row kept in ``--out`` by a run of the same code, or None."""
    try:
        kept = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return kept["row"] if isinstance(kept, dict) and kept.get("code") == _code() else None


def runs(model_name: str, rim: str, pressure_kPa: float, orders: list[int], stepping: str,
         work: Path, pool: ThreadPoolExecutor) -> list[Any]:
    """One row per case and solver: ``case, solver, rise_mm, sealed_rise_mm, rim_force_N,
    negative_eigenvalues, branch_switch, wall_s``; tissuebench's rows solved here, one
    after another, the CalculiX rows as futures of ``pool`` (each deck is handed to it
    as soon as it is written)."""
    from tissuebench.physics.deck.solid3d import suction_deck

    models = {order: _model(model_name, rim, pressure_kPa, order, stepping) for order in orders}
    base = models[orders[0]].tissue
    out: list[Any] = []
    for k, case in enumerate(CASES):
        stack = base
        if case != "base":
            name, f = case.split("*")
            stack = base.with_parameter(name, base.get(name) * float(f))
        for order, model in models.items():
            model.with_tissue(stack)
            kept = work / f"{model_name}_{rim}_{pressure_kPa:g}_{k}_order{order}_{stepping}.json"
            row = _kept_row(kept)
            if row is None:
                t0 = time.perf_counter()
                result = model.solve()
                curve = result.curve
                row = {"case": case, "solver": f"tissuebench order {order}",
                       "rise_mm": result.rise_mm, "sealed_rise_mm": result.sealed_rise_mm,
                       "rim_force_N": float(curve.rim_force_N.iloc[-1]),
                       "negative_eigenvalues": float(curve.negative_eigenvalues.iloc[-1]),
                       "branch_switch": float(curve.get("branch_switch", curve.rise_mm * 0)
                                              .sum()),
                       "wall_s": time.perf_counter() - t0}
                kept.write_text(json.dumps({"code": _code(), "row": row}))
            out.append(row)
            print(f"  {pressure_kPa:g} kPa {case} {row['solver']}: rise "
                  f"{row['rise_mm']:.5f} mm, sealed {row['sealed_rise_mm']:.5f} mm "
                  f"({row['wall_s']:.0f} s)", flush=True)
        text = suction_deck(models[orders[-1]])
        deck = work / f"{model_name}_{rim}_{pressure_kPa:g}_{k}.inp"
        out.append(pool.submit(_calculix_row, case, pressure_kPa, text, deck))
    return out


def sensitivity(values: dict[str, float], name: str) -> float:
    """``ln(v(2E) / v(E/2)) / ln 4`` of a reading per case; NaN where one is not positive
    (with the rim pre-compressed, the centre's rise at a small pressure can be)."""
    hi, lo = values[f"{name}*2.0"], values[f"{name}*0.5"]
    return math.log(hi / lo) / math.log(4.0) if hi > 0 and lo > 0 else float("nan")


def tables(pressure_kPa: float, rows: list[dict[str, Any]]) -> tuple[list[str], list[str]]:
    """Markdown rows of one pressure: the sensitivities of the rise and of the rise from
    the seal (the suction rise), and the single runs."""
    summary, single = [], []
    for solver in dict.fromkeys(r["solver"] for r in rows):
        mine = [r for r in rows if r["solver"] == solver]
        rise = {r["case"]: r["rise_mm"] for r in mine}
        suction = {r["case"]: r["rise_mm"] - r["sealed_rise_mm"] for r in mine}
        cells = []
        for values in (rise, suction):
            skin, adipose = (sensitivity(values, name) for name in PARAMETERS)
            cells.append(f"{skin:+.4f} | {adipose:+.4f} | {skin / adipose:.3f}")
        summary.append(f"| {pressure_kPa:g} | {solver} | {rise['base']:.5f} | "
                       f"{suction['base']:.5f} | {' | '.join(cells)} |")
    for r in rows:
        single.append(f"| {pressure_kPa:g} | {r['case']} | {r['solver']} | {r['rise_mm']:.5f} | "
                      f"{r['sealed_rise_mm']:.5f} | {r['rim_force_N']:.4f} | "
                      f"{r['negative_eigenvalues']:.0f} | {r['branch_switch']:.0f} | "
                      f"{r['wall_s']:.0f} |")
    return summary, single


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.deck_compare",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--model", choices=("small", "default"), default="small")
    p.add_argument("--rim", choices=("bonded", "contact"), default="bonded")
    p.add_argument("--pressures-kPa", default="1,13.3", help="comma-separated, kPa")
    p.add_argument("--orders", default="4", help="tissuebench's contact quadrature orders on "
                   "the skin facets, comma-separated (the deck from the last)")
    p.add_argument("--stepping", choices=("adaptive", "direct"), default="adaptive",
                   help="tissuebench's load stepping (SuctionSettings.stepping)")
    p.add_argument("--out", help="keep the decks, CalculiX's files and tissuebench's readings "
                   "here (a finished run of the same deck, and a reading of the same code, "
                   "there is read, not run again)")
    p.add_argument("--jobs", type=int, default=1, help="CalculiX runs at once, each on one "
                   "thread, beside tissuebench's solves (default 1)")
    args = p.parse_args(argv)
    if args.jobs < 1:
        p.error(f"--jobs {args.jobs}: at least 1")
    pressures = [float(v) for v in args.pressures_kPa.split(",") if v.strip()]
    orders = [int(v) for v in args.orders.split(",") if v.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.out) if args.out else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        summary = ["| pressure kPa | solver | rise mm | rise from the seal mm | S skin | "
                   "S adipose | skin / adipose | S skin, from the seal | S adipose, from the "
                   "seal | skin / adipose, from the seal |", "|---|---|---|---|---|---|---|"
                   "---|---|---|"]
        single = ["| pressure kPa | case | solver | rise mm | sealed rise mm | rim force N | "
                  "negative eigenvalues | branch switches | wall s |",
                  "|---|---|---|---|---|---|---|---|---|"]
        with ThreadPoolExecutor(max_workers=args.jobs) as pool:
            pending = {pressure: runs(args.model, args.rim, pressure, orders, args.stepping,
                                      work, pool) for pressure in pressures}
            for pressure, rows in pending.items():
                a, b = tables(pressure, [r.result() if isinstance(r, Future) else r
                                         for r in rows])
                summary += a
                single += b
    print("\n".join(summary + [""] + single))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
