"""ParaView fields of the therapy model at chosen instants (``.vtu`` per instant, ``.pvd``).

Per instant ``therapy_NNNN.vtu``: the deformed mesh on its P2 cells (``tetra10``, points at
``X + u``) with point data ``displacement_mm`` and ``pore_pressure_kPa`` (P1: the edge
nodes carry their vertices' mean, exact for the linear field; 0 in the adipose, which has
none) and cell data, per element, the volume-weighted means of its quadrature points:
``fluid_velocity_mm_per_s`` (3 components), ``darcy_flux_mm_per_s``, ``log_strain_max``
and ``layer`` (skin 0, adipose 1, muscle 2). ``therapy.pvd`` indexes them by time (s).
The half model is written as modelled (ParaView's Reflect filter mirrors it about x = 0).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np
from skfem import CellBasis, ElementTetP2

from tissuebench.meshing.tagged import LAYERS

INDEX = "therapy.pvd"


class PoroFieldWriter:
    """Writes the fields of converged states of a :class:`model.TherapyModel` into
    ``out`` (made if missing); :meth:`finish` writes the index."""

    def __init__(self, out: Path, model: Any) -> None:
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        k = model.kernel
        m = k.mesh
        scalar = CellBasis(m, ElementTetP2(), intorder=1)
        vec = k.basis
        self._node_dofs = np.zeros((scalar.N, 3), dtype=np.int64)
        for kind in ("nodal_dofs", "edge_dofs", "facet_dofs", "interior_dofs"):
            s_dofs, v_dofs = getattr(scalar, kind), getattr(vec, kind)
            if s_dofs.size:
                for c in range(3):
                    self._node_dofs[s_dofs[0], c] = v_dofs[c]
        self._X = scalar.doflocs.T
        self._cells = scalar.element_dofs.T
        # Each P2 node's two mesh vertices (a vertex twice): the P1 pressure there.
        ends = np.zeros((scalar.N, 2), dtype=np.int64)
        ends[scalar.nodal_dofs[0]] = np.arange(m.p.shape[1])[:, None]
        ends[scalar.edge_dofs[0]] = m.edges.T
        self._ends = ends
        self.layer = np.full(m.t.shape[1], -1, dtype=np.int32)
        for i, name in enumerate(LAYERS):
            if name in model.mesh.subdomains:
                self.layer[model.mesh.subdomains[name]] = i
        self._index: list[tuple[float, str]] = []
        self._read_index()

    def _read_index(self) -> None:
        """Keep the instants a resumed run's earlier part wrote."""
        path = self.out / INDEX
        if not path.exists():
            return
        import re

        for t, name in re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', path.read_text()):
            if (self.out / name).exists():
                self._index.append((float(t), name))

    def write(self, state: Any, step: int, phase: str) -> Path:
        """The files of one converged state (``PoroState``) at stepper row ``step``."""
        import meshio

        x = state.x
        u, p = state.kernel.split(x)
        U = u[self._node_dofs]
        P = 0.5 * (p[self._ends[:, 0]] + p[self._ends[:, 1]]) * 1e3
        f = state.fields()
        w = f["weight_mm3"]
        wsum = w.sum(axis=1)

        def mean(a: np.ndarray) -> np.ndarray:
            return np.einsum("eq...,eq->e...", a, w) / (wsum if a.ndim == 2 else wsum[:, None])

        cell = {"fluid_velocity_mm_per_s": mean(f["fluid_velocity_mm_per_s"]),
                "darcy_flux_mm_per_s": mean(f["darcy_flux_mm_per_s"]),
                "log_strain_max": mean(f["log_strain_max"]), "layer": self.layer}
        name = f"therapy_{step:04d}.vtu"
        path = self.out / name
        tmp = path.with_name(f".{name}.tmp")
        try:
            meshio.write(tmp, meshio.Mesh(self._X + U, [("tetra10", self._cells)],
                                          point_data={"displacement_mm": U,
                                                      "pore_pressure_kPa": P},
                                          cell_data={k: [v] for k, v in cell.items()}),
                         file_format="vtu")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        self._index = [(t, n) for t, n in self._index if n != name]
        self._index.append((float(state.t_s), name))
        self.finish()
        return path

    def finish(self) -> Path:
        """Write the time index ``therapy.pvd`` (atomically)."""
        lines = ['<?xml version="1.0"?>',
                 '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
                 "  <Collection>"]
        for t, name in sorted(self._index):
            lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" '
                         f'file={quoteattr(name)}/>')
        lines += ["  </Collection>", "</VTKFile>", ""]
        path = self.out / INDEX
        tmp = path.with_name(f".{INDEX}.tmp")
        tmp.write_text("\n".join(lines), encoding="utf-8")
        os.replace(tmp, path)
        return path

    def files(self) -> list[Path]:
        return [self.out / n for _, n in sorted(self._index)]
