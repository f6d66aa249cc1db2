"""The ``.inp`` text every deck shares: header, P2 nodes and elements, sets, materials.

Dialect: the keyword subset that Abaqus/Standard and CalculiX 2.x both read (``*NODE``,
``*ELEMENT``, ``*NSET``/``*ELSET`` at most 16 entries a line, ``*HYPERELASTIC, NEO HOOKE``,
``*SURFACE``, ``*CONTACT PAIR``, ``*BOUNDARY``, ``*CLOAD``, ``*STEP, NLGEOM``, ``*NODE
PRINT``/``*EL PRINT``); CalculiX 2.20 is the solver it is run with (where the two differ:
docs/model.md, Input decks). Numbers have 12 significant digits (CalculiX reads 20 characters of a field), so one
model gives the same bytes every time.

Nodes of a P2 mesh: the vertices (ids ``1..nv``), then one node per edge midpoint (a
triangle's facets, a tetrahedron's edges), in scikit-fem's order; ``CAX6`` and ``C3D10``
connectivity follows scikit-fem's local edge order, which is Abaqus's
(``(1,2), (2,3), (3,1)`` and then ``(1,4), (2,4), (3,4)``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.tissue import Layer

IntArray = NDArray[np.int64]

UNITS_HEADER = ("** Units: length mm, force N, stress MPa (N/mm^2), time s; C10 in MPa, "
                "D1 in 1/MPa.")

FINAL_ONLY = 100000
"""``FREQUENCY`` of the print requests: the step's last increment only (both solvers
always print a step's end)."""

PER_LINE = 16
"""Entries per data line of a set or an element (Abaqus's limit)."""


NUMBER_DIGITS = 12
"""Significant digits of a number in a deck: CalculiX reads at most 20 characters of a
field (``-1.23456789012e-05`` is 18), and cuts a longer one without a word."""


def num(value: float) -> str:
    """A float as at most 20 characters, :data:`NUMBER_DIGITS` significant digits
    (``-0.0`` written ``0``)."""
    text = format(float(value) + 0.0, f".{NUMBER_DIGITS}g")
    return text if any(c in text for c in ".en") else text + ".0"


def rows(values: Iterable[object], per_line: int = PER_LINE) -> list[str]:
    """Comma-separated lines of at most ``per_line`` entries."""
    items = [str(v) for v in values]
    return [", ".join(items[k:k + per_line]) for k in range(0, len(items), per_line)]


@dataclass(frozen=True, eq=False)
class P2Nodes:
    """The deck nodes of a P2 vector basis and the map from its DOFs to them.

    Attributes:
        x: node coordinates (n, dim), mm, in deck order (id = index + 1).
        cells: per element the deck node ids (nel, 6) or (nel, 10).
        dof_node: per DOF of the basis its node id (1-based).
        dof_comp: per DOF its component (0-based: x/r, y/z, z).
    """

    x: NDArray[np.float64]
    cells: IntArray
    dof_node: IntArray
    dof_comp: IntArray


def p2_nodes(basis: object) -> P2Nodes:
    """The deck nodes of a scikit-fem ``ElementVector(ElementTriP2 | ElementTetP2)`` basis
    on a linear mesh (straight edges: the midpoint nodes are the edge midpoints)."""
    mesh = basis.mesh  # type: ignore[attr-defined]
    p, t = mesh.p, mesh.t
    nv = p.shape[1]
    dim = p.shape[0]
    if dim == 2:
        mids, t2m, mid_dofs = mesh.facets, mesh.t2f, basis.facet_dofs  # type: ignore[attr-defined]
    else:
        mids, t2m, mid_dofs = mesh.edges, mesh.t2e, basis.edge_dofs  # type: ignore[attr-defined]
    x = np.vstack([p.T, 0.5 * (p[:, mids[0]] + p[:, mids[1]]).T])
    cells = np.vstack([t, nv + t2m]).T.astype(np.int64) + 1
    dof_node = np.full(basis.N, -1, dtype=np.int64)  # type: ignore[attr-defined]
    dof_comp = np.full(basis.N, -1, dtype=np.int64)  # type: ignore[attr-defined]
    for c in range(dim):
        dof_node[basis.nodal_dofs[c]] = np.arange(nv) + 1  # type: ignore[attr-defined]
        dof_node[mid_dofs[c]] = nv + np.arange(mids.shape[1]) + 1
        dof_comp[basis.nodal_dofs[c]] = c  # type: ignore[attr-defined]
        dof_comp[mid_dofs[c]] = c
    if np.any(dof_node < 0):
        raise ValueError("p2_nodes: a DOF on no vertex and no edge (not a P2 vector basis)")
    return P2Nodes(x, cells, dof_node, dof_comp)


def check_no_fibres(materials: Mapping[str, Layer]) -> None:
    """Refuse a layer with fibres: CalculiX 2.20 has no element or material for them
    (docs/model.md, Input decks: the fibres).

    Raises:
        DesignError: ``<layer>.eps0`` is set.
    """
    for name, layer in materials.items():
        if layer.eps0 is not None:
            raise DesignError(f"{name}.eps0", layer.eps0, "none for an input deck "
                              "(--set skin.eps0=none)", "the deck's solvers have no "
                              "tension-only fibre with a toe strain; the deck is the matrix")


class DeckWriter:
    """Lines of one deck, written in the order they are added."""

    def __init__(self, title: str, notes: Sequence[str] = ()) -> None:
        self.lines: list[str] = ["*HEADING", title, UNITS_HEADER]
        self.lines += [f"** {n}" for n in notes]

    def comment(self, text: str) -> None:
        self.lines.append(f"** {text}")

    def card(self, keyword: str, data: Iterable[str] = ()) -> None:
        self.lines.append(keyword)
        self.lines.extend(data)

    def nodes(self, x: NDArray[np.float64], first_id: int = 1, nset: str | None = None) -> None:
        """``*NODE`` lines of coordinates ``x`` (n, 2 or 3), mm."""
        head = "*NODE" if nset is None else f"*NODE, NSET={nset}"
        self.card(head, (", ".join([str(first_id + i), *map(num, xi)])
                         for i, xi in enumerate(x)))

    def elements(self, kind: str, elset: str, ids: Sequence[int], cells: IntArray) -> None:
        self.card(f"*ELEMENT, TYPE={kind}, ELSET={elset}",
                  (", ".join(str(int(v)) for v in (eid, *cell)) for eid, cell in zip(ids, cells)))

    def nset(self, name: str, ids: Iterable[int]) -> None:
        self.card(f"*NSET, NSET={name}", rows(sorted(int(i) for i in ids)))

    def elset(self, name: str, ids: Iterable[int]) -> None:
        self.card(f"*ELSET, ELSET={name}", rows(sorted(int(i) for i in ids)))

    def neo_hookean(self, name: str, layer: Layer) -> None:
        """``*MATERIAL`` with ``*HYPERELASTIC, NEO HOOKE``: ``U = C10 (I1bar - 3) +
        (J - 1)^2 / D1``, the law of ``physics.solver.materials`` term for term."""
        self.card(f"*MATERIAL, NAME={name}", [
            f"** E = {num(layer.E_MPa)} MPa, nu = {num(layer.nu)}: C10 = E / (4 (1 + nu)), "
            "D1 = 6 (1 - 2 nu) / E",
            "*HYPERELASTIC, NEO HOOKE",
            f"{num(layer.C10_MPa)}, {num(layer.D1_per_MPa)}"])

    def layer_materials(self, materials: Mapping[str, Layer]) -> None:
        """A neo-Hookean material and a solid section per element set (the upper-case
        layer name)."""
        for name, layer in materials.items():
            self.neo_hookean(name.upper(), layer)
            self.card(f"*SOLID SECTION, ELSET={name.upper()}, MATERIAL={name.upper()}")

    def held(self, fixed: IntArray, nodes: P2Nodes) -> None:
        """``*BOUNDARY`` of a model's fixed DOFs (zero), one node set per component."""
        for c in range(int(nodes.dof_comp.max()) + 1):
            on = fixed[nodes.dof_comp[fixed] == c]
            if on.size:
                self.nset(f"FIX{c + 1}", np.unique(nodes.dof_node[on]))
                self.card("*BOUNDARY", [f"FIX{c + 1}, {c + 1}, {c + 1}, 0.0"])

    def frictionless_contact(self, slave: str, master: str, slope_MPa_per_mm: float) -> None:
        """Face-to-face penalty contact of two element-face surfaces, no friction, a
        linear pressure-overclosure of ``slope_MPa_per_mm``."""
        self.card("*SURFACE INTERACTION, NAME=FRICTIONLESS", [
            "*SURFACE BEHAVIOR, PRESSURE-OVERCLOSURE=LINEAR", num(slope_MPa_per_mm)])
        self.card("*CONTACT PAIR, INTERACTION=FRICTIONLESS, TYPE=SURFACE TO SURFACE",
                  [f"{slave}, {master}"])

    def text(self) -> str:
        return "\n".join(self.lines) + "\n"
