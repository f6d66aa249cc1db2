"""The suction model on the 3D forearm as an input deck (``C3D10``, rim, dead pressure).

What is written (``physics.suction.model``, as solved): the P2 tetrahedra as ``C3D10``, one
neo-Hookean material per layer, every held DOF of the model (bones, muscle ends, symmetry
planes, and with ``rim="bonded"`` the skin under the rim) as a zero ``*BOUNDARY``, and the
pressure as the model's own consistent nodal forces (``*CLOAD``, the spherical cap over the
aperture per unit reference area along the fixed normal ``+z``: a dead load, as
tissuebench's), raised linearly in a ``*STATIC`` step. The rise is the displacement along
``+z`` at the aperture centre, as tissuebench's probe weights it. Forces of a symmetric
model are printed for the modelled part; the metadata's factor makes them the whole
device's.

The contact rim (``rim="contact"``): the rim body of ``physics.suction.rim.RimGap`` (the
saddle face between the aperture ellipse and the outer edge, both edges rounded, the
aperture wall and the outer wall above them) as a rigid layer (``physics.deck.rigid``) on
a grid of points exactly on its surface (:func:`rim_layer`), every rim node prescribed;
frictionless face-to-face penalty contact of the skin facets tissuebench's contact may use
(slave) on it (master). Two steps, as tissuebench loads it: the rim lowered by the
pre-compression along ``-z`` (the sealed state), then the pressure. The slide rim is not
written (docs/model.md, Input decks).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.units import KPA
from tissuebench.meshing.tagged import LAYERS
from tissuebench.physics.deck.axisym import PENALTY_FACTOR
from tissuebench.physics.deck.calculix import meta_lines
from tissuebench.physics.deck.inp import FINAL_ONLY, DeckWriter, check_no_fibres, num, p2_nodes
from tissuebench.physics.deck.rigid import (
    RigidLayer, arc_pieces, layer, min_facet_edge_mm, modelled_range,
    rigid_material, sagitta_step, spaced, tet_faces, write_layer,
)

DECK_RIMS = ("contact", "bonded")
"""The rim conditions a suction deck is written for."""

RIM_SAGITTA_MM = 2e-4
"""Largest sagitta of the rim's chords (on the saddle's radius and the edges' rounding),
mm: 1e-3 of the default 0.2 mm pre-compression."""

RIM_PLAN_FRACTION = 0.05
"""Longest chord along the rim, as a fraction of the semi-minor axis: on the ellipse's
tightest plan curvature (radius b^2 / a) the rounded edges then stay within a / 3200 of
their plan position (below 0.01 mm for any aperture up to 64 mm long); the saddle's
sagitta (:data:`RIM_SAGITTA_MM`) is the other bound."""

RIM_LAYER_FRACTION = 0.4
"""Thickness of the rigid rim layer, as a fraction of the edge radius (below 1: the
layer's inner side stays clear of the rounding's centre)."""

RIM_PRESSURE_INCREMENT_KPA = 0.266
"""Largest pressure increment with the contact rim, kPa (0.02 of 13.3 kPa; at most a
quarter of the target): CalculiX matches the skin's faces to the rim's once an
increment, and skin sliding over the rim's rounded edge within one reads the rise low,
by an amount set by the pressure the increment adds. On the tests' small model at 13.3
kPa, increments of 3.3 / 0.67 / 0.27 kPa read 1.67 / 0.59 / 0.31 % below tissuebench; at
1 kPa, 0.25 kPa increments read the rise of 0.02 kPa ones within 1e-5 mm
(docs/validation.md, Input decks: the pressure's increments); the pre-compression's
increments (at most 0.5) changed nothing."""


def rim_pressure_increment(pressure_MPa: float) -> float:
    """The contact rim's largest pressure increment as a fraction of the target
    ``pressure_MPa`` (MPa): :data:`RIM_PRESSURE_INCREMENT_KPA`, at most 0.25."""
    return min(0.25, RIM_PRESSURE_INCREMENT_KPA * KPA / pressure_MPa)


WALL_STEP_MM = 1.0
"""Chord length along the walls (straight lines: any length is exact), mm."""


def suction_deck(model: Any, title: str = "tissuebench suction") -> str:
    """The deck of a ``SuctionModel`` at its target pressure, as text.

    Raises:
        DesignError: a layer with fibres, or a rim other than :data:`DECK_RIMS`.
    """
    check_no_fibres(model.materials)
    rim = model.settings.rim
    if rim not in DECK_RIMS:
        raise DesignError("rim", rim, " or ".join(DECK_RIMS) + " for an input deck",
                          "the deck has no sliding rim")
    tm = model.body.mesh
    nodes = p2_nodes(model.basis)
    pressure = float(model.pressure_MPa)
    descent = float(model.design.rim_precompression_mm) if rim == "contact" else 0.0
    row = model.probe.matrix.getrow(0).tocoo()
    rise = [[int(nodes.dof_node[d]), int(nodes.dof_comp[d]), float(v)]
            for d, v in sorted(zip(row.col, row.data)) if v != 0.0]
    # The forearm's layers in order, or a block's one subdomain.
    layers = [n for n in LAYERS if n in tm.subdomains] + sorted(
        n for n in tm.subdomains if n not in LAYERS)
    held = ("bonded rim (skin under the rim held)" if rim == "bonded" else
            "rigid contact rim (prescribed C3D8 layer), frictionless face-to-face contact")
    steps = (f"the rim lowered {num(descent)} mm, then {num(pressure / KPA)} kPa"
             if rim == "contact" else f"{num(pressure / KPA)} kPa in one static step")
    w = DeckWriter(title, [
        f"Model: {'3D forearm' if model.body.curved else 'flat block'}, P2 tetrahedra "
        f"(C3D10), {held}, dead pressure load as nodal "
        "forces along +z (spherical cap over the aperture).",
        f"Load: {steps}; reading: the rise, U3 of node set RISE (weights in the metadata)."])
    meta: dict[str, Any] = {"model": "suction-3d", "force_factor":
                            float(model.body.symmetry_factor), "rise": rise,
                            "pressure_kPa": pressure / KPA, "rim": rim, "layers": layers}
    w.nodes(nodes.x)
    for name in layers:
        idx = tm.subdomains[name]
        w.elements("C3D10", name.upper(), idx + 1, nodes.cells[idx])
    w.nset("RISE", sorted({int(n) for n, _, _ in rise}))
    if rim == "contact":
        part = rim_layer(model)
        ids, faces = write_layer(w, part, len(nodes.x) + 1, tm.mesh.t.shape[1] + 1, "RIM")
        w.nset("RIM", ids)
        meta.update(rim_sets=["RIM"], precompression_mm=descent, steps=2)
    w.lines[3:3] = meta_lines(meta)
    w.layer_materials({name: model.materials[name] for name in layers})
    w.held(np.asarray(model.fixed), nodes)
    prints = [(f"*NODE PRINT, NSET=RISE, FREQUENCY={FINAL_ONLY}", ["U"])]
    if rim == "contact":
        skin_facets = np.asarray(model.contact_basis.find)
        rigid_material(w, "RIM")
        w.card("*SURFACE, NAME=SKIN_TOP, TYPE=ELEMENT", tet_faces(tm.mesh, skin_facets))
        w.card("*SURFACE, NAME=RIM_FACE, TYPE=ELEMENT", faces)
        surface = model.materials.get("skin") or max(model.materials.values(),
                                                     key=lambda layer: layer.E_MPa)
        w.frictionless_contact("SKIN_TOP", "RIM_FACE", PENALTY_FACTOR * surface.E_MPa
                               / min_facet_edge_mm(tm.mesh, skin_facets))
        w.card("*BOUNDARY", ["RIM, 1, 2, 0.0"])
        prints.append((f"*NODE PRINT, NSET=RIM, TOTALS=ONLY, FREQUENCY={FINAL_ONLY}", ["RF"]))
        w.comment("Step 1: the pre-compression (the rim lowered along -z).")
        w.card("*STEP, NLGEOM, INC=1000", [
            "*STATIC", "0.25, 1.0, 1e-06, 0.5", "*BOUNDARY", f"RIM, 3, 3, {num(-descent)}"])
        for head, data in prints:
            w.card(head, data)
        w.card("*END STEP")
        w.comment("Step 2: the pressure (the rim held where step 1 left it).")
    f = pressure * np.asarray(model.load_unit)
    loaded = np.flatnonzero(f)
    order = np.lexsort((nodes.dof_comp[loaded], nodes.dof_node[loaded]))
    step = rim_pressure_increment(pressure) if rim == "contact" else 0.0
    inc = (f"{num(step)}, 1.0, 1e-05, {num(step)}" if rim == "contact"
           else "0.1, 1.0, 1e-05, 0.25")
    w.card("*STEP, NLGEOM, INC=1000", ["*STATIC", inc, "*CLOAD"] + [
        f"{nodes.dof_node[d]}, {nodes.dof_comp[d] + 1}, {num(f[d])}" for d in loaded[order]])
    for head, data in prints:
        w.card(head, data)
    for name in layers:
        w.card(f"*EL PRINT, ELSET={name.upper()}, FREQUENCY={FINAL_ONLY}", ["S, E"])
    w.card("*END STEP")
    return w.text()


def rim_layer(model: Any, sagitta_mm: float = RIM_SAGITTA_MM) -> RigidLayer:
    """The rigid layer of the contact rim of a ``SuctionModel`` at zero descent.

    A grid over the rim's plan angle (equal chords along the rim's mid-line, over the
    modelled part of the ellipse and a few beyond each symmetry plane)
    and its cross-section in ``physics.suction.rim``'s coordinates ``(d, v)``: the aperture
    wall from ``v = -b`` (b the semi-minor axis) down, the rounded inner edge, the face,
    the rounded outer edge and the outer wall up to ``v = -width``. A grid point with
    coordinates ``(d, v)`` is the point on the ray of the plan normal from the ellipse
    whose plan distance is ``d`` (solved by Newton) at the height whose depth below the
    face is ``v``: on tissuebench's zero gap.
    """
    rim = model.rim
    b, w = rim.semi_minor_mm, rim.width_mm
    re = rim.edge_radius_mm
    radius = rim.fit_radius_mm
    chord = RIM_PLAN_FRACTION * b
    if radius is not None:
        chord = min(chord, sagitta_step(radius, sagitta_mm))
    # The cross-section: points (d, v) and their unit directions into the rim body.
    dv: list[tuple[float, float, float, float]] = []

    def line(p0: tuple[float, float], p1: tuple[float, float], step: float,
             inward: tuple[float, float]) -> None:
        n = max(1, math.ceil(math.dist(p0, p1) / step))
        for t in np.linspace(0.0, 1.0, n + 1)[1 if dv else 0:]:
            dv.append((p0[0] + t * (p1[0] - p0[0]), p0[1] + t * (p1[1] - p0[1]), *inward))

    def arc(centre: tuple[float, float], a0: float, a1: float) -> None:
        n = arc_pieces(re, a1 - a0, sagitta_mm)
        for t in np.linspace(a0, a1, n + 1)[1:]:
            dv.append((centre[0] + re * math.cos(t), centre[1] + re * math.sin(t),
                       -math.cos(t), -math.sin(t)))

    line((0.0, -b), (0.0, -re), WALL_STEP_MM, (1.0, 0.0))
    arc((re, -re), math.pi, math.pi / 2)
    if w - 2 * re > 1e-9:
        line((re, 0.0), (w - re, 0.0), chord, (0.0, -1.0))
    arc((w - re, -re), math.pi / 2, 0.0)
    line((w, -re), (w, -w), WALL_STEP_MM, (-1.0, 0.0))
    prof = np.array(dv)
    theta, periodic = _rim_angles(model, chord)
    thickness = RIM_LAYER_FRACTION * re
    grids = [_rim_points(rim, theta, prof[:, 0] + s * prof[:, 2], prof[:, 1] + s * prof[:, 3])
             for s in (0.0, thickness)]
    return layer(grids[0], grids[1], periodic)


def _plan_points(rim: Any, theta: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Plan points (nt, nd, 2) at plan distance ``d`` (nd,) on the plan normals of the
    aperture ellipse at parameters ``theta`` (nt,) (point ``(b cos t, a sin t)``)."""
    a, b = rim.semi_major_mm, rim.semi_minor_mm
    T, D = np.meshgrid(theta, d, indexing="ij")
    e = np.stack([b * np.cos(T), a * np.sin(T)], axis=-1)
    n = np.stack([np.cos(T) / b, np.sin(T) / a], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    s = D.copy()
    for _ in range(50):
        p = (e + s[..., None] * n).reshape(-1, 2)
        value, grad = rim.plan_distance(np.column_stack([p, np.zeros(len(p))]))
        slope = np.einsum("ij,ij->i", grad[:, :2], n.reshape(-1, 2))
        ds = ((value - D.ravel()) / slope).reshape(D.shape)
        s -= ds
        if np.max(np.abs(ds)) < 1e-12:
            break
    return e + s[..., None] * n


def _rim_points(rim: Any, theta: np.ndarray, d: np.ndarray, v: np.ndarray) -> np.ndarray:
    """3D points (nt, nd, 3) with plan distance ``d`` and depth ``v`` below the rim face
    (``physics.suction.rim.RimGap``'s coordinates) at zero descent, mm."""
    xy = _plan_points(rim, theta, d)
    x = xy[..., 0]
    V = np.broadcast_to(v, x.shape)
    if rim.fit_radius_mm is None:
        z = rim.apex_z_mm - V
    else:
        R = rim.fit_radius_mm
        z = rim.apex_z_mm - R + np.sqrt((R - V) ** 2 - x ** 2)
    return np.concatenate([xy, z[..., None]], axis=-1)


def _rim_angles(model: Any, chord: float) -> tuple[np.ndarray, bool]:
    """Ellipse parameters of the rim grid: equal chords of at most ``chord`` (mm) along
    the rim's mid-line over the modelled part (``physics.deck.rigid.spaced``); and
    whether it closes."""
    rim = model.rim
    lo, hi, periodic = modelled_range(model.body.mesh.boundaries)
    dense = np.linspace(lo - math.pi / 4, hi + math.pi / 4, 20001)
    mid = _plan_points(rim, dense, np.array([rim.width_mm / 2]))[:, 0]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(mid, axis=0), axis=1))])
    s0, s1 = np.interp([lo, hi], dense, s)
    return np.interp(spaced(s0, s1, periodic, chord), s, dense), periodic
