"""The axisymmetric indentation model as an input deck (``CAX6``, rigid device, contact).

What is written (``physics.indentation.model``, as solved): the P2 triangles as ``CAX6``
(``x`` = r, ``y`` = z, forces for the whole circumference), one neo-Hookean material per
layer, ``u_r = 0`` on the axis, the bottom's support (roller or bonded), the device as a
strip of ``CAX4`` elements one per chord of its profile (arcs cut into chords of at most
:data:`ARC_STEP_RAD`), the pin's and the plate's strips apart so that each one's force is
its own node set's reaction total. Every device node is prescribed (``u_r = 0``, ``u_z =
-descent``): a rigid body without rigid-body constraints, which both solvers read alike.
Contact: the skin surface (slave, element faces) on the device strips (master),
face-to-face penalty, frictionless (no ``*FRICTION``), a linear pressure-overclosure of
slope :data:`PENALTY_FACTOR` times skin E over the finest facet.

Load: displacement control to the descent tissuebench's force-controlled solve ended at
(its reading is the pin force at 3.93 N total); the deck's pin force at that descent is the
comparison, and its total force shows how far the two solvers' force-descent curves part.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np

from tissuebench.meshing.profile import PIN_LABELS, Profile, Segment
from tissuebench.meshing.tagged import LAYERS
from tissuebench.physics.deck.calculix import meta_lines
from tissuebench.physics.deck.inp import FINAL_ONLY, DeckWriter, check_no_fibres, num, p2_nodes

ARC_STEP_RAD = math.radians(0.5)
"""Largest angle of an arc chord of the device profile: its sagitta is below 1e-5 times the
arc's radius (1e-5 mm on the 1 mm Hertz sphere, 0.05 % of its 0.02 mm descent)."""

AXISYM_FORCE_FACTOR = 180.0
"""CalculiX prints an axisymmetric model's reactions for its 2 degree expansion: times 180
for the whole ring (its applied forces, in contrast, are for the whole ring)."""

PENALTY_FACTOR = 1000.0
"""Contact stiffness (MPa/mm) = this times skin E (MPa) over the finest contact facet (mm).
Against 100: the stiffness meter's pin force on the coarse mesh moved from -0.66 % to
-0.35 % of tissuebench's (docs/validation.md, Input decks)."""

PLATE_INCREMENT = 0.05
"""Largest load increment (fraction of the descent) with a plate: CalculiX's contact
iterations diverge where the plate lands in larger ones."""

BARE_INCREMENT = 0.5
"""Largest load increment of a bare profile (a sphere, a punch: no landing)."""

AXIS_OFFSET_MM = 2e-3
"""The device strip starts this far off the axis: a master face with a node on the axis of
an axisymmetric model has no normal in CalculiX's expansion."""

STRIP_FRACTION = 0.1
"""Thickness of the device strip, as a fraction of the pin radius (any thickness is exact:
every device node is prescribed)."""


def chord_runs(profile: Profile, labels: tuple[str, ...],
               pieces: Callable[[Segment], int]) -> list[np.ndarray]:
    """The runs of consecutive segments with ``labels``, each as its chord points (n, 2),
    every segment cut into ``pieces(segment)`` equal chords."""
    runs: list[list[np.ndarray]] = []
    previous = False
    for seg in profile.segments:
        inside = seg.label in labels
        if inside:
            pts = seg.sample(pieces(seg) + 1)
            if previous:
                runs[-1].append(pts[1:])
            else:
                runs.append([pts])
        previous = inside
    return [np.vstack(run) for run in runs]


def inward(points: np.ndarray, thickness: float) -> np.ndarray:
    """Chord points (n, 2) moved ``thickness`` (mm) into the device: left of the
    direction of travel, along the mean of the adjacent chords' normals."""
    t = np.diff(points, axis=0)
    t /= np.linalg.norm(t, axis=1)[:, None]
    left = np.column_stack([-t[:, 1], t[:, 0]])
    normal = np.vstack([left[:1], left[:-1] + left[1:], left[-1:]])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    return np.asarray(points + thickness * normal)


def _arc_pieces(seg: Segment) -> int:
    """Chords of at most :data:`ARC_STEP_RAD` on an arc, one on a line."""
    if not seg.is_arc:
        return 1
    a0, a1 = seg.angles()
    return max(1, math.ceil(abs(a1 - a0) / ARC_STEP_RAD))


def _chords(profile: Profile, labels: tuple[str, ...]) -> list[np.ndarray]:
    """The runs of consecutive segments with ``labels``, each as its chord points (n, 2),
    the first point kept :data:`AXIS_OFFSET_MM` off the axis."""
    out = chord_runs(profile, labels, _arc_pieces)
    for pts in out:
        pts[0, 0] = max(pts[0, 0], AXIS_OFFSET_MM)
    return out


def _strip(points: np.ndarray, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """Nodes (2n, 2) and ``CAX4`` cells (n - 1, 4; 0-based) of a strip on the chord
    points, offset into the device (left of the direction of travel)."""
    inner = inward(points, thickness)
    inner[:, 0] = np.maximum(inner[:, 0], AXIS_OFFSET_MM)  # no node on or past the axis
    n = len(points)
    k = np.arange(n - 1)
    cells = np.column_stack([k, k + 1, n + k + 1, n + k])
    return np.vstack([points, inner]), cells


def axisym_deck(model: Any, descent_mm: float, title: str = "tissuebench indentation") -> str:
    """The deck of an ``AxisymIndentationModel`` loaded to ``descent_mm`` (mm), as text.

    Raises:
        DesignError: a layer with fibres (``physics.deck.inp.check_no_fibres``).
    """
    tissue = model.tissue
    check_no_fibres(dict(tissue.layers()))
    tm = model.mesh
    m = tm.mesh
    nodes = p2_nodes(model.basis)
    n_tissue = len(nodes.x)
    nel = m.t.shape[1]
    w = DeckWriter(title, [
        "Model: axisymmetric P2 block (CAX6; x = r, y = z), rigid device (prescribed CAX4 "
        "strips), frictionless face-to-face penalty contact.",
        f"Load: device descent {num(descent_mm)} mm (displacement control); readings: the "
        "reaction totals of the node sets PIN and PLATE (N, whole circumference)."])
    w.nodes(nodes.x)
    for name in LAYERS:
        idx = tm.subdomains[name]
        w.elements("CAX6", name.upper(), idx + 1, nodes.cells[idx])
    # The device: the pin (with the rod face where it senses) and the plate, CAX4 strips
    # whose nodes are all prescribed (rigid); each part's force is its nodes' reaction total.
    sensing = getattr(model, "_sensing", PIN_LABELS)
    plate_labels = tuple(lab for lab in dict.fromkeys(model.profile.labels) if lab not in sensing)
    thickness = STRIP_FRACTION * float(model._pin_radius_mm)
    next_node, next_el = n_tissue + 1, nel + 1
    device_faces: list[int] = []
    parts: dict[str, list[int]] = {}
    for part, labels in (("PIN", sensing), ("PLATE", plate_labels)):
        runs = _chords(model.profile, labels)
        if not runs:
            continue
        parts[part] = []
        for chords in runs:
            xs, cells = _strip(chords, thickness)
            ids = np.arange(len(cells)) + next_el
            w.nodes(xs, next_node)
            w.elements("CAX4", f"DEV_{part}", ids, cells + next_node)
            parts[part] += list(range(next_node, next_node + len(xs)))
            device_faces += [int(i) for i in ids]
            next_node += len(xs)
            next_el += len(cells)
    for part, ids in parts.items():
        w.nset(part, ids)
    w.elset("DEVICE", range(nel + 1, next_el))
    w.lines[3:3] = meta_lines({"model": "indentation-axisym", "force_factor": AXISYM_FORCE_FACTOR,
                               "parts": list(parts), "descent_mm": float(descent_mm),
                               "layers": list(LAYERS)})
    # Skin surface facets that may touch (tissuebench's contact candidates).
    w.card("*SURFACE, NAME=SKIN_TOP, TYPE=ELEMENT",
           _facet_faces(m, np.asarray(model.facet_basis.find)))
    w.card("*SURFACE, NAME=DEVICE_FACE, TYPE=ELEMENT", [f"{e}, S1" for e in device_faces])
    w.layer_materials({name: getattr(tissue, name) for name in LAYERS})
    w.card("*MATERIAL, NAME=DEVICE", ["*ELASTIC", "1000000.0, 0.3"])
    w.card("*SOLID SECTION, ELSET=DEVICE, MATERIAL=DEVICE")
    h_min = float(np.min(model._facet_h))
    w.frictionless_contact("SKIN_TOP", "DEVICE_FACE", PENALTY_FACTOR * tissue.skin.E_MPa / h_min)
    w.held(model.fixed, nodes)
    w.comment("DOF 3 is CalculiX's circumferential direction of the expanded CAX elements "
              "(held, as the device does not turn); Abaqus's CAX nodes have no DOF 3.")
    w.card("*BOUNDARY", [line for part in parts for line in (
        f"{part}, 1, 1, 0.0", f"{part}, 3, 3, 0.0")])
    device_step(w, list(parts), descent_mm, 2, LAYERS)
    return w.text()


def device_step(w: DeckWriter, parts: list[str], descent_mm: float, dof: int,
                layers: Iterable[str]) -> None:
    """The loading step of an indentation deck: the device parts' DOF ``dof`` (the device
    axis) to ``-descent_mm`` (mm) in increments of at most :data:`PLATE_INCREMENT` with a
    plate (else :data:`BARE_INCREMENT`); each part's reaction total and every layer's
    stress and strain printed at the end."""
    inc = PLATE_INCREMENT if "PLATE" in parts else BARE_INCREMENT
    w.card("*STEP, NLGEOM, INC=1000", [
        "*STATIC", f"{num(inc)}, 1.0, 1e-06, {num(inc)}",
        "*BOUNDARY", *(f"{part}, {dof}, {dof}, {num(-descent_mm)}" for part in parts)])
    for part in parts:
        w.card(f"*NODE PRINT, NSET={part}, TOTALS=ONLY, FREQUENCY={FINAL_ONLY}", ["RF"])
    for name in layers:
        w.card(f"*EL PRINT, ELSET={name.upper()}, FREQUENCY={FINAL_ONLY}", ["S, E"])
    w.card("*END STEP")


def _facet_faces(m: Any, facets: np.ndarray) -> list[str]:
    """``element, Sk`` lines of boundary facets (2D: face k = local edge (k, k+1))."""
    out = []
    for f in np.sort(facets):
        e = int(m.f2t[0, f])
        k = int(np.flatnonzero(m.t2f[:, e] == f)[0])
        # scikit-fem's local edge order (0,1), (1,2), (0,2) is Abaqus's S1, S2, S3.
        out.append(f"{e + 1}, S{k + 1}")
    return out
