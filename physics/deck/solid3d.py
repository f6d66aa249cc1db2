"""The suction model on the 3D forearm as an input deck (``C3D10``, dead pressure load).

What is written (``physics.suction.model``, as solved): the P2 tetrahedra as ``C3D10``, one
neo-Hookean material per layer, every held DOF of the model (bones, muscle ends, symmetry
planes, and with ``rim="bonded"`` the skin under the rim) as a zero ``*BOUNDARY``, and the
pressure as the model's own consistent nodal forces (``*CLOAD``, the spherical cap over the
aperture per unit reference area along the fixed normal ``+z``: a dead load, as
tissuebench's), raised linearly in one ``*STATIC`` step. The rise is the displacement
along ``+z`` at the aperture centre, as tissuebench's probe weights it (a node there: its
``U3``). Forces of a symmetric model are printed for the modelled part; the metadata's
factor makes them the whole device's.

The contact rim (``rim="contact"``, pre-compressed) and the slide rim are not written: only
the bonded rim is, which the decks' tests compare (docs/model.md, Input decks).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.units import KPA
from tissuebench.meshing.tagged import LAYERS
from tissuebench.physics.deck.calculix import meta_lines
from tissuebench.physics.deck.inp import FINAL_ONLY, DeckWriter, check_no_fibres, num, p2_nodes

DECK_RIMS = ("bonded",)
"""The rim conditions a suction deck is written for."""


def suction_deck(model: Any, title: str = "tissuebench suction") -> str:
    """The deck of a ``SuctionModel`` at its target pressure, as text.

    Raises:
        DesignError: a layer with fibres, or a rim other than :data:`DECK_RIMS`.
    """
    check_no_fibres(model.materials)
    rim = model.settings.rim
    if rim not in DECK_RIMS:
        raise DesignError("rim", rim, " or ".join(DECK_RIMS) + " for an input deck",
                          "the deck has no rigid rim yet")
    tm = model.body.mesh
    nodes = p2_nodes(model.basis)
    pressure = float(model.pressure_MPa)
    row = model.probe.matrix.getrow(0).tocoo()
    rise = [[int(nodes.dof_node[d]), int(nodes.dof_comp[d]), float(v)]
            for d, v in sorted(zip(row.col, row.data)) if v != 0.0]
    w = DeckWriter(title, [
        "Model: 3D forearm, P2 tetrahedra (C3D10), bonded rim (skin under the rim held), "
        "dead pressure load as nodal forces along +z (spherical cap over the aperture).",
        f"Load: {num(pressure / KPA)} kPa in one static step; reading: the rise, U3 of node "
        "set RISE (weights in the metadata)."])
    w.lines[3:3] = meta_lines({"model": "suction-3d", "force_factor":
                               float(model.body.symmetry_factor), "rise": rise,
                               "pressure_kPa": pressure / KPA, "rim": rim,
                               "layers": [n for n in LAYERS if n in tm.subdomains]})
    w.nodes(nodes.x)
    for name in LAYERS:
        if name in tm.subdomains:
            idx = tm.subdomains[name]
            w.elements("C3D10", name.upper(), idx + 1, nodes.cells[idx])
    w.nset("RISE", sorted({int(n) for n, _, _ in rise}))
    for name in LAYERS:
        if name in tm.subdomains:
            w.neo_hookean(name.upper(), model.materials[name])
            w.card(f"*SOLID SECTION, ELSET={name.upper()}, MATERIAL={name.upper()}")
    fixed = np.asarray(model.fixed)
    for c in range(3):
        held = fixed[nodes.dof_comp[fixed] == c]
        if held.size:
            w.nset(f"FIX{c + 1}", np.unique(nodes.dof_node[held]))
            w.card("*BOUNDARY", [f"FIX{c + 1}, {c + 1}, {c + 1}, 0.0"])
    f = pressure * np.asarray(model.load_unit)
    loaded = np.flatnonzero(f)
    order = np.lexsort((nodes.dof_comp[loaded], nodes.dof_node[loaded]))
    w.card("*STEP, NLGEOM, INC=1000", ["*STATIC", "0.1, 1.0, 1e-05, 0.25", "*CLOAD"] + [
        f"{nodes.dof_node[d]}, {nodes.dof_comp[d] + 1}, {num(f[d])}" for d in loaded[order]])
    w.card(f"*NODE PRINT, NSET=RISE, FREQUENCY={FINAL_ONLY}", ["U"])
    for name in LAYERS:
        if name in tm.subdomains:
            w.card(f"*EL PRINT, ELSET={name.upper()}, FREQUENCY={FINAL_ONLY}", ["S, E"])
    w.card("*END STEP")
    return w.text()
