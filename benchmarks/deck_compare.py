"""Suction rise and its skin / adipose sensitivities from tissuebench and from CalculiX.

For each pressure the bonded-rim suction model (fibres removed: the decks are the matrix)
is solved by tissuebench at the base materials and at skin E and adipose E times 0.5 and
2, and each state's deck (``physics.deck.solid3d``) is run in CalculiX. The table gives
both rises and the 50 % / 200 % sensitivities ``ln(rise(2E) / rise(E/2)) / ln 4`` with the
skin-to-adipose ratio. ``--model small``: the tests' short coarse forearm under a 24 x 16
mm aperture (10.2k DOFs, minutes); ``--model default``: the as-built head on the default
mesh of the nominal forearm (43k DOFs; about an hour on two cores).

Run ``python -m benchmarks.deck_compare [--model small|default] [--pressures-kPa 1,13.3]
[--out DIR]``. Records: docs/validation.md, Input decks.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path
from typing import Any

PARAMETERS = ("skin.E_MPa", "adipose.E_MPa")


def rises(model_name: str, pressure_kPa: float, work: Path) -> dict[str, tuple[float, float]]:
    """(tissuebench, CalculiX) rise (mm) per case: ``base`` and ``NAME*F``."""
    import dataclasses

    from tissuebench.designspace.presets import device, forearm, tissue
    from tissuebench.physics.deck.calculix import deck_result, run_calculix
    from tissuebench.physics.deck.solid3d import suction_deck
    from tissuebench.physics.suction import SuctionSettings, suction_model

    base = tissue("suction-3d").with_parameter("skin.eps0", None)
    if model_name == "small":
        from tests.support.suction_fixtures import SMALL_DESIGN, SMALL_FOREARM, small_settings

        model = suction_model(SMALL_DESIGN, base, SMALL_FOREARM,
                              small_settings("bonded", pressure_kPa))
    else:
        settings = dataclasses.replace(SuctionSettings(), rim="bonded",
                                       pressure_MPa=pressure_kPa * 1e-3)
        model = suction_model(device("lymphatouch-head"), base, forearm("forearm-nominal"),
                              settings)
    out: dict[str, tuple[float, float]] = {}
    cases: list[tuple[str, Any]] = [("base", base)] + [
        (f"{name}*{f}", base.with_parameter(name, base.get(name) * f))
        for name in PARAMETERS for f in (0.5, 2.0)]
    for label, stack in cases:
        t0 = time.perf_counter()
        model.with_tissue(stack)
        ours = model.solve().rise_mm
        t1 = time.perf_counter()
        text = suction_deck(model)
        deck = work / f"{model_name}_{pressure_kPa:g}_{len(out)}.inp"
        deck.write_text(text)
        theirs = deck_result(text, run_calculix(deck).read_text())["rise_mm"]
        out[label] = (ours, theirs)
        print(f"  {pressure_kPa:g} kPa {label}: tissuebench {ours:.5f} mm ({t1 - t0:.0f} s), "
              f"calculix {theirs:.5f} mm ({time.perf_counter() - t1:.0f} s)", flush=True)
    return out


def table(pressure_kPa: float, r: dict[str, tuple[float, float]]) -> list[str]:
    """Markdown rows of one pressure."""
    def s(name: str, k: int) -> float:
        return math.log(r[f"{name}*2.0"][k] / r[f"{name}*0.5"][k]) / math.log(4.0)

    rows = []
    for k, solver in enumerate(("tissuebench", "calculix")):
        skin, adipose = s(PARAMETERS[0], k), s(PARAMETERS[1], k)
        rows.append(f"| {pressure_kPa:g} | {solver} | {r['base'][k]:.4f} | {skin:+.4f} | "
                    f"{adipose:+.4f} | {skin / adipose:.4f} |")
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.deck_compare",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("--model", choices=("small", "default"), default="small")
    p.add_argument("--pressures-kPa", default="1,13.3", help="comma-separated, kPa")
    p.add_argument("--out", help="keep the decks and CalculiX's files here")
    args = p.parse_args(argv)
    pressures = [float(v) for v in args.pressures_kPa.split(",") if v.strip()]
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.out) if args.out else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        lines = ["| pressure kPa | solver | rise mm | S skin | S adipose | skin / adipose |",
                 "|---|---|---|---|---|---|"]
        for pressure in pressures:
            lines += table(pressure, rises(args.model, pressure, work))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
