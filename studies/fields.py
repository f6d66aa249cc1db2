"""Field output for ParaView (``--fields DIR``): a ``.vtu`` file per converged load step
and a ParaView collection (``.pvd``) indexing them, written through meshio.

Per step, ``body_NNNN.vtu`` holds the deformed mesh (points at ``X + u``) on its own P2
cells (``triangle6`` in the (r, z) plane of the axisymmetric model, ``tetra10`` in 3D,
scikit-fem's node order being VTK's) with

- point data ``displacement_mm`` (3 components; the meridian's third is 0);
- cell data per element of its quadrature-point values (no projection to nodes: the
  values at the points are the solver's own, and an element's maximum is what
  ``result.json``'s layer peaks take): ``von_mises_kPa_elem_max`` /
  ``von_mises_kPa_elem_mean`` (Cauchy von Mises stress, kPa) and
  ``log_strain_max_principal_elem_max`` / ``..._elem_mean`` (largest principal Hencky
  strain), means weighted by the points' reference volumes; ``layer`` (:data:`LAYER_CODES`);

The contact pressure lives on its own surface mesh, ``contact_NNNN.vtu``: the skin facets
of the model's contact search (linear ``line`` / ``triangle`` cells at the deformed
vertices) with cell data ``contact_pressure_kPa_mean`` (the facet's contact points,
weighted by reference area) and ``contact_pressure_kPa_max``, with friction also
``tangential_traction_kPa_mean`` / ``_max`` (the magnitude of the step's committed
friction traction, per reference area). The index lists both as
parts of each time step (ParaView shows them as two blocks). The axisymmetric model also
writes ``revolved_NNNN.vtu`` / ``revolved_contact_NNNN.vtu`` and ``revolved.pvd``: the
meridian revolved about the axis over :data:`REVOLVED_DEGREES` in
:data:`REVOLVED_SECTORS` linear wedges (quads on the contact surface) per triangle, the
P2 mid-side nodes dropped (a view; the cell values are the meridian's). Time steps are
the curve's row numbers (a suction curve's pressure is not increasing through its
pre-compression); ``steps.csv`` gives each step's files with its curve row (descent or
pressure, forces: meshio writes no field data into ``.vtu``). A 3D half or quarter model is
written as modelled (ParaView's Reflect filter mirrors it).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from tissuebench.meshing.tagged import LAYERS

LAYER_CODES: dict[str, int] = {name: i for i, name in enumerate(LAYERS)}
"""Cell data ``layer``: skin 0, adipose 1, muscle 2 (other subdomains follow; -1: none)."""

INDEX = "fields.pvd"
"""The time-series index of the body and contact files."""

REVOLVED_INDEX = "revolved.pvd"
"""The axisymmetric model's revolved view."""

REVOLVED_DEGREES = 270.0
"""The revolved view's sweep: three quarters, so that the cut shows the meridian inside."""

REVOLVED_SECTORS = 27
"""Wedges per meridian triangle in the revolved view (10 degrees each)."""

STEPS = "steps.csv"
"""Per step: its number, files and curve row."""


def _atomic_write(mesh: Any, path: Path) -> None:
    import meshio

    tmp = path.with_name(f".{path.name}.tmp")
    try:
        meshio.write(tmp, mesh, file_format="vtu")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def write_index(path: Path, steps: list[tuple[int, list[tuple[str, str]]]]) -> Path:
    """A ParaView collection at ``path``: per time step (its curve row number) the (part
    name, file name) pairs of that step, files relative to the index. Written atomically."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
             "  <Collection>"]
    for step, parts in steps:
        for part, (name, file) in enumerate(parts):
            lines.append(f'    <DataSet timestep="{step}" group="" part="{part}" '
                         f'name={quoteattr(name)} file={quoteattr(file)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text("\n".join(lines), encoding="utf-8")
    os.replace(tmp, path)
    return path


class FieldWriter:
    """The ``states`` callback of a solve (``physics.indentation.stepping.StateCallback``)
    that writes each converged step's files into ``out`` as it comes; :meth:`finish`
    writes the index. Build it with :meth:`for_model`.

    Args:
        out: the directory (made if missing; checked beforehand by ``check_out_dir``).
        basis: the vector P2 displacement basis (2D meridian or 3D).
        kernel: the material kernel (``fields(u)``: the quadrature-point stress, strain).
        subdomains: layer name -> cell indices.
        contact_basis: the contact facet basis, or None (no contact surface).
        contact: the ``RigidContact`` on it (its point weights), or None.
        axisymmetric: also write the revolved view.
        first_step: the row number of the first step handed over (a resumed solve's
            restored rows keep the files of the run that computed them).
    """

    def __init__(self, out: Path, basis: Any, kernel: Any, subdomains: Mapping[str, np.ndarray],
                 contact_basis: Any = None, contact: Any = None, axisymmetric: bool = False,
                 first_step: int = 0) -> None:
        from skfem import CellBasis, ElementTetP2, ElementTriP2

        self.out, self.kernel, self.axisymmetric = Path(out), kernel, axisymmetric
        self.out.mkdir(parents=True, exist_ok=True)
        m = basis.mesh
        self.dim = int(m.dim())
        scalar = CellBasis(m, ElementTriP2() if self.dim == 2 else ElementTetP2(), intorder=1)
        if scalar.N * self.dim != basis.N:
            raise ValueError("field output needs a vector P2 displacement basis")
        # The DOF of each component at each P2 node: the vector element numbers the
        # components of every vertex's, edge's and facet's DOFs in turn (rows).
        self._node_dofs = np.zeros((scalar.N, self.dim), dtype=np.int64)
        for kind in ("nodal_dofs", "edge_dofs", "facet_dofs", "interior_dofs"):
            s_dofs, v_dofs = getattr(scalar, kind), getattr(basis, kind)
            if s_dofs.size:
                for c in range(self.dim):
                    self._node_dofs[s_dofs[0], c] = v_dofs[c]
        self._X = scalar.doflocs.T  # (nodes, dim), mm
        self._cells = scalar.element_dofs.T  # (nel, 6 or 10), VTK's order
        self._vertex_node = scalar.nodal_dofs[0]  # mesh vertex -> P2 node
        nel = m.t.shape[1]
        self.layer = np.full(nel, -1, dtype=np.int32)
        codes = dict(LAYER_CODES)
        for name, idx in subdomains.items():
            self.layer[idx] = codes.setdefault(name, len(codes))
        self._contact = None
        self._rigid = contact
        if contact_basis is not None and contact is not None:
            facets = m.facets[:, contact_basis.find]  # (2 or 3 vertices, nf)
            verts, local = np.unique(facets, return_inverse=True)
            nq = contact.n_points // facets.shape[1]
            self._contact = (verts, local.reshape(facets.shape).T,
                             np.asarray(contact.weight).reshape(-1, nq))
        if axisymmetric:
            t = m.t.copy()
            p = m.p
            area = ((p[0, t[1]] - p[0, t[0]]) * (p[1, t[2]] - p[1, t[0]])
                    - (p[0, t[2]] - p[0, t[0]]) * (p[1, t[1]] - p[1, t[0]]))
            t[[1, 2]] = np.where(area < 0, t[[2, 1]], t[[1, 2]])  # counter-clockwise in (r, z)
            self._tri = t.T
            self._theta = np.radians(np.linspace(0.0, REVOLVED_DEGREES, REVOLVED_SECTORS + 1))
        self.step = first_step
        self.written: dict[int, list[tuple[str, str]]] = {}
        self.revolved: dict[int, list[tuple[str, str]]] = {}

    @classmethod
    def for_model(cls, out: Path, model: Any, first_step: int = 0) -> "FieldWriter":
        """The writer of an indentation model (axisymmetric or 3D forearm) or a suction
        model."""
        tagged = model.mesh if hasattr(model, "mesh") else model.body.mesh
        contact = getattr(model, "contact", None)  # None: suction without a contact rim
        contact_basis = getattr(model, "facet_basis", None)  # indentation's
        if contact_basis is None:
            contact_basis = getattr(model, "contact_basis", None)  # suction's
        return cls(out, model.basis, model.kernel, tagged.subdomains,
                   contact_basis if contact is not None else None, contact,
                   bool(getattr(model, "axisymmetric", False)), first_step)

    # ------------------------------------------------------------------------------------
    def _pad(self, a: np.ndarray) -> np.ndarray:
        return a if a.shape[1] == 3 else np.column_stack([a, np.zeros(len(a))])

    def __call__(self, row: Mapping[str, Any], u: np.ndarray,
                 contact_MPa: np.ndarray | None) -> None:
        """Write the files of the converged step with curve ``row``, displacement ``u``
        (mm) and contact pressure ``contact_MPa`` (MPa per contact point, or None)."""
        import meshio

        step = self.step
        self.step += 1
        U = np.asarray(u)[self._node_dofs]  # (nodes, dim), mm
        f = self.kernel.fields(u)
        w = f["weight_mm3"]
        cell = {
            "von_mises_kPa_elem_max": f["von_mises_MPa"].max(axis=1) * 1e3,
            "von_mises_kPa_elem_mean": np.average(f["von_mises_MPa"], axis=1, weights=w) * 1e3,
            "log_strain_max_principal_elem_max": f["log_strain_max"].max(axis=1),
            "log_strain_max_principal_elem_mean": np.average(f["log_strain_max"], axis=1,
                                                             weights=w),
            "layer": self.layer,
        }
        cell_type = "triangle6" if self.dim == 2 else "tetra10"
        name = f"body_{step:04d}.vtu"
        _atomic_write(meshio.Mesh(self._pad(self._X + U), [(cell_type, self._cells)],
                                  point_data={"displacement_mm": self._pad(U)},
                                  cell_data={k: [v] for k, v in cell.items()}), self.out / name)
        parts = [("body", name)]
        surface = None
        if self._contact is not None:
            verts, local, weight = self._contact
            p = np.zeros_like(weight) if contact_MPa is None else \
                np.asarray(contact_MPa).reshape(weight.shape)
            total = weight.sum(axis=1)
            mean = np.where(total > 0, (p * weight).sum(axis=1) / np.where(total > 0, total, 1),
                            p.mean(axis=1))
            surface = {"contact_pressure_kPa_mean": mean * 1e3,
                       "contact_pressure_kPa_max": p.max(axis=1) * 1e3}
            if getattr(self._rigid, "mu", 0.0) > 0:  # the step's committed friction traction
                t = np.linalg.norm(self._rigid.traction_hist, axis=1).reshape(weight.shape)
                surface["tangential_traction_kPa_mean"] = np.where(
                    total > 0, (t * weight).sum(axis=1) / np.where(total > 0, total, 1),
                    t.mean(axis=1)) * 1e3
                surface["tangential_traction_kPa_max"] = t.max(axis=1) * 1e3
            nodes = self._vertex_node[verts]
            cname = f"contact_{step:04d}.vtu"
            _atomic_write(meshio.Mesh(self._pad(self._X[nodes] + U[nodes]),
                                      [("line" if self.dim == 2 else "triangle", local)],
                                      point_data={"displacement_mm": self._pad(U[nodes])},
                                      cell_data={k: [v] for k, v in surface.items()}), self.out / cname)
            parts.append(("contact", cname))
        self.written[step] = parts
        if self.axisymmetric:
            self.revolved[step] = self._write_revolved(step, U, cell, surface)

    def _revolve(self, rz: np.ndarray) -> np.ndarray:
        """(n, 2) meridian points -> (sectors + 1) * n points, sector-major, axis ``z``."""
        c, s = np.cos(self._theta)[:, None], np.sin(self._theta)[:, None]
        return np.stack([rz[None, :, 0] * c, rz[None, :, 0] * s,
                         np.broadcast_to(rz[None, :, 1], c.shape[:1] + rz.shape[:1])],
                        axis=-1).reshape(-1, 3)

    def _write_revolved(self, step: int, U: np.ndarray, cell: Mapping[str, np.ndarray],
                        surface: Mapping[str, np.ndarray] | None) -> list[tuple[str, str]]:
        import meshio

        vn = self._vertex_node
        X, Uv = self._X[vn], U[vn]  # the vertices, (nv, 2)
        nv, K = len(vn), REVOLVED_SECTORS
        x0 = self._revolve(X)
        x1 = self._revolve(X + Uv)
        disp = x1 - x0
        k = np.arange(K)[:, None, None] * nv
        wedges = np.concatenate([self._tri[None] + k, self._tri[None] + k + nv],
                                axis=2).reshape(-1, 6)
        name = f"revolved_{step:04d}.vtu"
        _atomic_write(meshio.Mesh(x1, [("wedge", wedges)], point_data={"displacement_mm": disp},
                                  cell_data={n: [np.tile(v, K)] for n, v in cell.items()}), self.out / name)
        parts = [("body", name)]
        if surface is not None and self._contact is not None:
            verts, local, _ = self._contact
            a, b = verts[local[:, 0]], verts[local[:, 1]]  # mesh vertices = revolved points
            quads = np.stack([a + k[:, :, 0], b + k[:, :, 0], b + k[:, :, 0] + nv,
                              a + k[:, :, 0] + nv], axis=-1).reshape(-1, 4)
            cname = f"revolved_contact_{step:04d}.vtu"
            _atomic_write(meshio.Mesh(x1, [("quad", quads)], point_data={"displacement_mm": disp},
                                      cell_data={n: [np.tile(v, K)] for n, v in surface.items()}), self.out / cname)
            parts.append(("contact", cname))
        return parts

    # ------------------------------------------------------------------------------------
    def finish(self, rows: list[Mapping[str, Any]]) -> tuple[list[Path], list[int]]:
        """Write the index of the curve's ``rows`` (and the revolved view's) and
        :data:`STEPS`; returns the paths written and the row numbers with no files in
        ``out`` (a resumed solve's rows computed without ``--fields``), left out."""
        import csv
        import io

        steps: list[tuple[int, list[tuple[str, str]]]] = []
        revolved: list[tuple[int, list[tuple[str, str]]]] = []
        missing: list[int] = []
        for step in range(len(rows)):
            parts = self.written.get(step) or self._on_disk(step, ("body", "contact"))
            if not parts:
                missing.append(step)
                continue
            steps.append((step, parts))
            if self.axisymmetric:
                revolved.append((step, self.revolved.get(step)
                                 or self._on_disk(step, ("revolved", "revolved_contact"))))
        buf = io.StringIO()
        names = ["step", "files", *rows[0]] if rows else ["step", "files"]
        writer = csv.DictWriter(buf, fieldnames=names, lineterminator="\n")
        writer.writeheader()
        for step, parts in steps:
            files = " ".join(f for _, f in parts + dict(revolved).get(step, []))
            writer.writerow({"step": step, "files": files, **rows[step]})
        tmp = self.out / f".{STEPS}.tmp"
        tmp.write_text(buf.getvalue(), encoding="utf-8")
        os.replace(tmp, self.out / STEPS)
        paths = [write_index(self.out / INDEX, steps)]
        if self.axisymmetric:
            paths.append(write_index(self.out / REVOLVED_INDEX, revolved))
        return [*paths, self.out / STEPS], missing

    def _on_disk(self, step: int, stems: tuple[str, str]) -> list[tuple[str, str]]:
        """The parts of ``step`` that a run before a resume wrote into ``out``."""
        names = [(part, f"{stem}_{step:04d}.vtu") for part, stem in zip(("body", "contact"),
                                                                       stems)]
        return [(part, name) for part, name in names if (self.out / name).exists()]
