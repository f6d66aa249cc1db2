"""The stiffness meter on the 3D forearm as an input deck (``C3D10``, revolved rigid device).

What is written (``physics.indentation.forearm3d``, as solved): the P2 tetrahedra as
``C3D10``, one neo-Hookean material per layer, every held DOF (bones, muscle ends,
symmetry planes) as a zero ``*BOUNDARY``, and the device (the profile of
``meshing.profile``: pin, rod face, plate) revolved about its axis ``x = y = 0`` as rigid
layers (``physics.deck.rigid``), the pin (with the rod face where it senses) and the plate
apart so that each one's force is its own node set's reaction total: arcs of the profile
cut into chords within :data:`DEVICE_SAGITTA_MM`, lines into chords of at most
:data:`LINE_STEP_MM`, and the revolution into equal angles whose chord on the plate's
radius keeps that sagitta, over the modelled part and a few steps beyond each symmetry
plane. Every device node is prescribed (``u_x = u_y = 0``, ``u_z = -descent``).
Contact: the skin facets tissuebench's contact may use (slave) on the device's faces
(master), frictionless face-to-face penalty (slope as the axisymmetric deck's).

Load: displacement control to the descent at which tissuebench's force-controlled solve
reached its total force (``physics.deck.axisym.device_step``);
the compared reading is the pin force there.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tissuebench.meshing.profile import Profile, Segment
from tissuebench.meshing.tagged import LAYERS
from tissuebench.physics.deck.axisym import (
    PENALTY_FACTOR, STRIP_FRACTION, chord_runs, device_step, inward,
)
from tissuebench.physics.deck.calculix import meta_lines
from tissuebench.physics.deck.inp import DeckWriter, check_no_fibres, num, p2_nodes
from tissuebench.physics.deck.rigid import (
    RigidLayer, arc_pieces, layer, min_facet_edge_mm, modelled_range,
    rigid_material, sagitta_step, spaced, tet_faces, write_layer,
)

DEVICE_SAGITTA_MM = 2e-4
"""Largest sagitta of the device's chords (its arcs and the revolution), mm: under 1e-4 of
the as-built meter's 2.66 mm descent."""

LINE_STEP_MM = 1.0
"""Longest chord along a straight segment of the profile (exact at any length: it keeps
the faces' aspect moderate), mm."""


def forearm_indent_deck(model: Any, descent_mm: float,
                        title: str = "tissuebench forearm indentation") -> str:
    """The deck of a ``ForearmIndentationModel`` loaded to ``descent_mm`` (mm), as text.

    Raises:
        DesignError: a layer with fibres (``physics.deck.inp.check_no_fibres``).
    """
    tissue = model.tissue
    check_no_fibres(dict(tissue.layers()))
    tm = model.mesh
    nodes = p2_nodes(model.basis)
    layers = [n for n in LAYERS if n in tm.subdomains]
    w = DeckWriter(title, [
        "Model: 3D forearm, P2 tetrahedra (C3D10), the device revolved about x = y = 0 "
        "(prescribed C3D8 / C3D6 layers), frictionless face-to-face penalty contact.",
        f"Load: device descent {num(descent_mm)} mm along -z (displacement control); "
        "readings: the reaction totals of the node sets PIN and PLATE (N, times the "
        "metadata's factor for the whole device)."])
    w.nodes(nodes.x)
    for name in layers:
        idx = tm.subdomains[name]
        w.elements("C3D10", name.upper(), idx + 1, nodes.cells[idx])
    sensing = tuple(model._sensing)
    plate_labels = tuple(lab for lab in dict.fromkeys(model.profile.labels)
                         if lab not in sensing)
    thickness = STRIP_FRACTION * float(model._pin_radius_mm)
    lo, hi, periodic = modelled_range(tm.boundaries)
    radius = model.profile.plate_radius_mm
    angles = spaced(lo, hi, periodic, sagitta_step(radius, DEVICE_SAGITTA_MM) / radius)
    next_node, next_el = len(nodes.x) + 1, tm.mesh.t.shape[1] + 1
    faces: list[str] = []
    parts: dict[str, list[int]] = {}
    for part, labels in (("PIN", sensing), ("PLATE", plate_labels)):
        for run in profile_runs(model.profile, labels, thickness):
            rigid = revolved(run, angles, periodic, float(model.device.apex_z_mm))
            ids, run_faces = write_layer(w, rigid, next_node, next_el, f"DEV_{part}")
            parts.setdefault(part, []).extend(ids)
            faces += run_faces
            next_node += len(rigid.x)
            next_el += len(run_faces)
    for part, ids in parts.items():
        w.nset(part, ids)
    w.elset("DEVICE", range(tm.mesh.t.shape[1] + 1, next_el))
    w.lines[3:3] = meta_lines({"model": "indentation-forearm3d",
                               "force_factor": float(model._force_factor), "force_axis": 2,
                               "parts": list(parts), "descent_mm": float(descent_mm),
                               "layers": layers})
    contact = np.asarray(model.facet_basis.find)
    w.card("*SURFACE, NAME=SKIN_TOP, TYPE=ELEMENT", tet_faces(tm.mesh, contact))
    w.card("*SURFACE, NAME=DEVICE_FACE, TYPE=ELEMENT", faces)
    w.layer_materials({name: getattr(tissue, name) for name in layers})
    rigid_material(w, "DEVICE")
    w.frictionless_contact("SKIN_TOP", "DEVICE_FACE", PENALTY_FACTOR * tissue.skin.E_MPa
                           / min_facet_edge_mm(tm.mesh, contact))
    w.held(np.asarray(model.fixed), nodes)
    w.card("*BOUNDARY", [f"{part}, 1, 2, 0.0" for part in parts])
    device_step(w, list(parts), descent_mm, 3, layers)
    return w.text()


def profile_runs(profile: Profile, labels: tuple[str, ...], thickness_mm: float
                 ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The runs of consecutive profile segments with ``labels``: per run its chord points
    (n, 2) in (r, z) and the same points moved ``thickness_mm`` into the device, mm."""
    def pieces(seg: Segment) -> int:
        if seg.is_arc:
            a0, a1 = seg.angles()
            return arc_pieces(seg.radius, a1 - a0, DEVICE_SAGITTA_MM)
        return max(1, math.ceil(seg.length / LINE_STEP_MM))

    return [(pts, inward(pts, thickness_mm)) for pts in chord_runs(profile, labels, pieces)]


def revolved(run: tuple[np.ndarray, np.ndarray], angles: np.ndarray, periodic: bool,
             apex_z_mm: float) -> RigidLayer:
    """The rigid layer of a profile run revolved about the ``z`` axis over ``angles``
    (rad), its apex at height ``apex_z_mm`` (mm)."""
    def grid(rz: np.ndarray) -> np.ndarray:
        r = np.maximum(rz[:, 0], 0.0)
        c, s = np.cos(angles)[:, None], np.sin(angles)[:, None]
        return np.stack([r * c, r * s, np.broadcast_to(apex_z_mm + rz[:, 1], (len(angles),
                                                                            len(rz)))], axis=-1)
    return layer(grid(run[0]), grid(run[1]), periodic)
