"""Meshes of the axisymmetric block and the 3D forearm: geometry, tags, sizes, quality."""

from __future__ import annotations

import dataclasses
import hashlib
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from skfem import MeshTet, MeshTri

from tissuebench.designspace import presets
from tissuebench.designspace.errors import DesignError
from tissuebench.designspace.forearm import ForearmGeometry
from tissuebench.designspace.tissue import Layer, TissueStack
from tissuebench.meshing.axisym import FAR_MAX_ASPECT, AxisymMeshSizes, build_axisym_mesh
from tissuebench.meshing.forearm3d import BUDGET_FOREARM_SIZES, ForearmMeshSizes, build_forearm_mesh
from tissuebench.meshing.tagged import (
    ADIPOSE, AXIS, BONE_RADIUS, BONE_ULNA, BOTTOM, ENDS, FAR, LAYERS, MUSCLE, SKIN, SURFACE,
    SYM_X, SYM_Y, TaggedMesh, assemble, longest_edge, mirrored, radius_ratio,
)
from tissuebench.meshing.session import MeshingError

STACK = presets.tissue("indent-axisym")
AXI = AxisymMeshSizes()
PIN_MM, PLATE_MM = 1.0, 15.25                      # as-built stiffness meter
FOREARM = presets.forearm("forearm-nominal")        # bones 6.8 / 7.1 mm: half model
SYMMETRIC = dataclasses.replace(FOREARM, ulna_radius_mm=FOREARM.radius_bone_radius_mm)
FOOTPRINT = (21.75, 14.0)                           # suction aperture semi-axes (y, x)
FA = ForearmMeshSizes()
COARSE = ForearmMeshSizes(h_fine_mm=3.0, h_far_mm=20.0, layer_aspect=8.0)


def _volumes(mesh: MeshTri | MeshTet) -> np.ndarray:
    x = mesh.p[:, mesh.t]
    d = (x[:, 1:, :] - x[:, :1, :]).transpose(2, 1, 0)
    return np.linalg.det(d) / math.factorial(mesh.dim())


def _centroids(mesh: MeshTri | MeshTet) -> np.ndarray:
    return np.asarray(mesh.p[:, mesh.t].mean(axis=1))


def _facet_points(tm: TaggedMesh, name: str) -> np.ndarray:
    """Coordinates of every vertex of the named boundary's facets, shape (dim, n)."""
    return np.asarray(tm.mesh.p[:, tm.mesh.facets[:, tm.boundaries[name]].ravel()])


# ---------------------------------------------------------------------------- quality


def test_radius_ratio_is_one_for_regular_simplices_and_small_for_flat_ones() -> None:
    tri = MeshTri(np.array([[0.0, 1.0, 0.5], [0.0, 0.0, math.sqrt(3) / 2]]),
                  np.array([[0], [1], [2]]))
    tet = MeshTet(np.array([[1.0, -1, -1, 1], [1, -1, 1, -1], [1, 1, -1, -1]]),
                  np.array([[0], [1], [2], [3]]))
    flat = MeshTri(np.array([[0.0, 1.0, 0.5], [0.0, 0.0, 0.01]]), np.array([[0], [1], [2]]))
    assert radius_ratio(tri)[0] == pytest.approx(1.0, rel=1e-12)
    assert radius_ratio(tet)[0] == pytest.approx(1.0, rel=1e-12)
    assert radius_ratio(flat)[0] < 0.05


def test_assemble_orients_elements_and_insists_on_a_boundary_partition() -> None:
    p = np.array([[0.0, 1.0, 0.0, 1.0], [0.0, 0.0, 1.0, 1.0]])
    cells = {SKIN: np.array([[0, 2, 1], [1, 2, 3]])}         # first one clockwise
    square = {SURFACE: np.array([[0, 1], [1, 3], [3, 2], [2, 0]])}
    tm = assemble(p, cells, square, {})
    assert np.all(_volumes(tm.mesh) > 0)
    assert tm.info["n_nodes"] == 4 and tm.info["facets"] == {SURFACE: 4}
    with pytest.raises(MeshingError, match="partition"):
        assemble(p, cells, {SURFACE: square[SURFACE][:3]}, {})
    with pytest.raises(MeshingError, match="not mesh facets"):
        assemble(p, cells, {SURFACE: np.array([[0, 3]])}, {})
    with pytest.raises(MeshingError, match="degenerate"):
        assemble(np.array([[0.0, 1.0, 2.0], [0.0, 0.0, 0.0]]), {SKIN: np.array([[0, 1, 2]])},
                 {}, {})


def _split_prism_quality(aspect: float) -> float:
    """Worst radius ratio of a right prism (equilateral base, side/height = aspect) split
    into three tets the way forearm3d splits its shell prisms."""
    base = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3) / 2]])
    p = np.array([[*b, 0.0] for b in base] + [[*b, 1.0 / aspect] for b in base]).T
    t = np.array([[0, 1, 2, 5], [0, 1, 5, 4], [0, 4, 5, 3]]).T
    return float(radius_ratio(MeshTet(p, t)).min())


# ------------------------------------------------------------------------ axisymmetric


@pytest.fixture(scope="module")
def axi() -> TaggedMesh:
    return build_axisym_mesh(STACK, AXI, PIN_MM, PLATE_MM)


def _check_axisym(tm: TaggedMesh, stack: TissueStack, sizes: AxisymMeshSizes) -> None:
    """Checks that hold for every stack: tags, exact areas, volumes, bands, quality."""
    mesh = tm.mesh
    assert isinstance(mesh, MeshTri)
    assert set(tm.subdomains) == set(LAYERS)
    assert set(tm.boundaries) == {SURFACE, BOTTOM, AXIS, FAR}
    assert all(v.size > 0 for v in (*tm.subdomains.values(), *tm.boundaries.values()))
    R = sizes.block_radius_mm
    area = _volumes(mesh)
    assert np.all(area > 0), "elements must be positively oriented"
    r_c = _centroids(mesh)[0]
    top = 0.0
    for name, layer in stack.layers():
        e = tm.subdomains[name]
        t = layer.thickness_mm
        # Straight-sided triangles tile a rectangle exactly, and the centroid rule is exact
        # for the linear weight 2 pi r: only round-off (~1e-16 per element) remains.
        assert area[e].sum() == pytest.approx(R * t, rel=1e-10)
        assert (2 * np.pi * r_c[e] * area[e]).sum() == pytest.approx(np.pi * R**2 * t, rel=1e-10)
        z = mesh.p[1, mesh.t[:, e]]
        assert z.max() <= top + 1e-9 and z.min() >= top - t - 1e-9, f"{name} outside its band"
        top -= t
    # Frontal-Delaunay on a size field with gradient <= grading - 1 = 0.25 gives nearly
    # equilateral triangles; the worst sit where zone and layer caps meet (>= 0.52 seen
    # over the whole hypothesis range).
    far = tm.info["structured_far"]
    in_far = (np.zeros(mesh.t.shape[1], dtype=bool) if far is None
              else r_c > far["start_r_mm"])
    assert radius_ratio(mesh)[~in_far].min() >= 0.45
    if far is not None:
        # The structured far zone: right triangles (legs radial and axial) of side ratio
        # at most FAR_MAX_ASPECT, columns growing by at most `grading` outwards.
        assert in_far.any()
        x = mesh.p[:, mesh.t[:, in_far]]  # (2, 3, n)
        legs = np.abs(x[:, [1, 2, 0]] - x)  # (2, 3, n): |dr|, |dz| of each edge
        radial = legs[0][legs[1] < 1e-6 * R]  # edges along r (gmsh: ~1e-8 mm off)
        axial = legs[1][legs[0] < 1e-6 * R]
        assert radial.size + axial.size == 2 * int(in_far.sum()), "each triangle: two legs"
        width = legs[0].max(axis=0)
        height = legs[1].max(axis=0)
        aspect = np.maximum(width / height, height / width)
        assert aspect.max() <= FAR_MAX_ASPECT * (1 + 1e-9)
        cols = np.unique(mesh.p[0, mesh.p[0] >= far["start_r_mm"] - 1e-9])
        w = np.diff(cols)
        w = w[w > 1e-6 * R]  # gmsh places a line's nodes to ~1e-8 mm of the others'
        assert w.size == far["columns"]
        assert np.all(w[1:] <= sizes.grading * w[:-1] * (1 + 1e-6))  # nodes to ~1e-8 mm
        assert w.max() <= sizes.h_far_mm * (1 + 1e-9)
    # At least skin_elements across the skin under the plate: element edges there are at
    # most 1.5 (gmsh's overshoot) x min(h_contact, t_skin / skin_elements), and no element
    # touches both skin faces.
    ts = stack.skin.thickness_mm
    skin = mesh.t[:, tm.subdomains[SKIN]]
    under = mesh.p[0, skin].max(axis=0) <= PLATE_MM
    h_skin = min(sizes.h_contact_mm, ts / sizes.skin_elements)
    assert longest_edge(mesh)[tm.subdomains[SKIN]][under].max() <= 1.5 * h_skin
    z = mesh.p[1, skin][:, under]
    assert not np.any(np.isclose(z, 0.0, atol=1e-9).any(0) & np.isclose(z, -ts, atol=1e-9).any(0))


def test_axisym_tags_areas_volumes_quality(axi: TaggedMesh) -> None:
    _check_axisym(axi, STACK, AXI)
    for name, elements in axi.subdomains.items():
        np.testing.assert_array_equal(axi.mesh.subdomains[name], elements)
    for name, facets in axi.boundaries.items():
        np.testing.assert_array_equal(axi.mesh.boundaries[name], facets)


def test_axisym_boundaries_lie_where_declared(axi: TaggedMesh) -> None:
    R, T = AXI.block_radius_mm, STACK.total_thickness_mm
    where = {SURFACE: (1, 0.0, R), BOTTOM: (1, -T, R), AXIS: (0, 0.0, T), FAR: (0, R, T)}
    for name, (coord, value, length) in where.items():
        assert np.allclose(_facet_points(axi, name)[coord], value, atol=1e-9), name
        f = axi.mesh.facets[:, axi.boundaries[name]]
        seg = np.linalg.norm(axi.mesh.p[:, f[0]] - axi.mesh.p[:, f[1]], axis=0)
        assert seg.sum() == pytest.approx(length, rel=1e-12), f"{name} not fully covered"
    # boundary_nodes is the vertex set of those facets
    assert np.allclose(axi.mesh.p[1, axi.boundary_nodes(SURFACE)], 0.0)


def test_axisym_refinement_where_declared(axi: TaggedMesh) -> None:
    mesh = axi.mesh
    h = longest_edge(mesh)
    r, z = _centroids(mesh)
    # gmsh's 2D edges overshoot the target size by up to ~1.4x: 1.5 h is the contract.
    pin_edge = np.hypot(r - PIN_MM, z) <= 3 * AXI.h_fine_mm
    pin_zone = (r <= PIN_MM + AXI.fine_radius_mm) & (z >= -AXI.fine_radius_mm)
    assert pin_edge.sum() > 20 and h[pin_edge].max() <= 1.5 * AXI.h_fine_mm
    assert h[pin_zone].max() <= 1.5 * AXI.h_fine_mm
    skin_under = np.zeros(mesh.nelements, bool)
    skin_under[axi.subdomains[SKIN]] = True
    skin_under &= r <= PLATE_MM
    h_skin = min(AXI.h_contact_mm, STACK.skin.thickness_mm / AXI.skin_elements)
    assert h[skin_under].max() <= 1.5 * h_skin
    far = r > 100.0
    # coarse far away: bounded there by the thinnest layer (the skin), not by the zones
    assert np.median(h[far]) >= 10 * AXI.h_fine_mm and np.median(h[far]) >= h_skin


def test_axisym_is_deterministic(axi: TaggedMesh) -> None:
    again = build_axisym_mesh(STACK, AXI, PIN_MM, PLATE_MM)
    _assert_same(axi, again)


_DIGEST = """
import hashlib, sys
from tissuebench.designspace import presets
from tissuebench.meshing.axisym import AxisymMeshSizes, build_axisym_mesh
tm = build_axisym_mesh(presets.tissue("indent-axisym"), AxisymMeshSizes(), 1.0, 15.25)
h = hashlib.sha256(tm.mesh.p.tobytes() + tm.mesh.t.tobytes())
for name in sorted(tm.boundaries):
    h.update(name.encode() + tm.boundaries[name].tobytes())
sys.stdout.write(h.hexdigest())
"""


def test_axisym_is_identical_in_another_process(axi: TaggedMesh) -> None:
    h = hashlib.sha256(axi.mesh.p.tobytes() + axi.mesh.t.tobytes())
    for name in sorted(axi.boundaries):
        h.update(name.encode() + axi.boundaries[name].tobytes())
    out = subprocess.run([sys.executable, "-c", _DIGEST], capture_output=True, text=True,
                         check=True, cwd=Path(__file__).resolve().parents[2])
    assert out.stdout == h.hexdigest()


def _assert_same(a: TaggedMesh, b: TaggedMesh) -> None:
    np.testing.assert_array_equal(a.mesh.p, b.mesh.p)
    np.testing.assert_array_equal(a.mesh.t, b.mesh.t)
    assert a.subdomains.keys() == b.subdomains.keys() and a.boundaries.keys() == b.boundaries.keys()
    for k in a.subdomains:
        np.testing.assert_array_equal(a.subdomains[k], b.subdomains[k])
    for k in a.boundaries:
        np.testing.assert_array_equal(a.boundaries[k], b.boundaries[k])


thickness = st.floats


@settings(max_examples=8, deadline=None)
@given(skin=thickness(0.5, 5.0), adipose=thickness(0.2, 10.0), muscle=thickness(4.0, 15.0))
@example(skin=0.5, adipose=0.2, muscle=4.0)      # thinnest corner
@example(skin=0.5, adipose=10.0, muscle=4.0)     # only the skin rule makes the skin fine
@example(skin=5.0, adipose=10.0, muscle=15.0)
def test_axisym_meshes_every_plausible_stack(skin: float, adipose: float, muscle: float) -> None:
    stack = TissueStack(Layer(skin, 0.2), Layer(adipose, 0.002), Layer(muscle, 0.1))
    _check_axisym(build_axisym_mesh(stack, AXI, PIN_MM, PLATE_MM), stack, AXI)


_BAD_AXISYM = st.one_of(
    st.sampled_from([0.0, -0.1, 1e-4, math.nan, math.inf, 6.0]).map(lambda v: {"h_fine_mm": v}),
    st.floats(0.0, 0.049).map(lambda v: {"h_contact_mm": v}),           # below h_fine
    st.floats(0.0, 0.49).map(lambda v: {"h_far_mm": v}),                # below h_contact
    st.floats(-10.0, 1.0, exclude_max=True).map(lambda v: {"block_radius_mm": v}),
    st.floats(-1.0, 0.0).map(lambda v: {"fine_radius_mm": v}),
    st.floats(-1.0, 1.0).map(lambda v: {"grading": v}),
    st.sampled_from([0, 11, 2.5, True, "2"]).map(lambda v: {"skin_elements": v}),
)


@settings(max_examples=30, deadline=None)
@given(bad=_BAD_AXISYM)
def test_axisym_invalid_sizes_raise(bad: dict[str, object]) -> None:
    with pytest.raises(DesignError):
        AxisymMeshSizes(**bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("pin", "plate", "sizes"), [
    (0.0, PLATE_MM, AXI),                                   # no pin
    (PIN_MM, PIN_MM, AXI),                                  # plate not wider than the pin
    (PIN_MM, 80.0, AXI),                                    # plate does not fit the block
    (PIN_MM, PLATE_MM, AxisymMeshSizes(h_fine_mm=1e-3)),    # pin zone would be ~5e6 triangles
])
def test_axisym_rejects_probes_that_do_not_fit(pin: float, plate: float,
                                                sizes: AxisymMeshSizes) -> None:
    with pytest.raises(DesignError):
        build_axisym_mesh(STACK, sizes, pin, plate)


# ----------------------------------------------------------------------------- forearm


@pytest.fixture(scope="module")
def half() -> TaggedMesh:
    return build_forearm_mesh(FOREARM, FOOTPRINT, FA)


@pytest.fixture(scope="module")
def quarter() -> TaggedMesh:
    return build_forearm_mesh(SYMMETRIC, FOOTPRINT, FA)


@pytest.fixture(scope="module")
def full() -> TaggedMesh:
    return build_forearm_mesh(FOREARM, FOOTPRINT, COARSE, "full")


@pytest.fixture(scope="module")
def forced_half() -> TaggedMesh:
    return build_forearm_mesh(SYMMETRIC, FOOTPRINT, COARSE, "half")


_MODELS = {
    # fixture: (forearm, sizes, symmetry kind, boundary tags)
    "half": (FOREARM, FA, "half", {SURFACE, ENDS, SYM_Y, BONE_RADIUS, BONE_ULNA}),
    "quarter": (SYMMETRIC, FA, "quarter", {SURFACE, ENDS, SYM_Y, SYM_X, BONE_ULNA}),
    "full": (FOREARM, COARSE, "full", {SURFACE, ENDS, BONE_RADIUS, BONE_ULNA}),
    "forced_half": (SYMMETRIC, COARSE, "half", {SURFACE, ENDS, SYM_Y, BONE_RADIUS, BONE_ULNA}),
}


@pytest.fixture(params=list(_MODELS))
def model(request: pytest.FixtureRequest) -> tuple[TaggedMesh, str]:
    return request.getfixturevalue(request.param), request.param


def test_forearm_symmetry_and_tags(model: tuple[TaggedMesh, str]) -> None:
    tm, key = model
    _, _, kind, tags = _MODELS[key]
    assert isinstance(tm.mesh, MeshTet)
    assert tm.info["symmetry"] == kind
    assert set(tm.subdomains) == set(LAYERS) and set(tm.boundaries) == tags
    assert all(v.size > 0 for v in (*tm.subdomains.values(), *tm.boundaries.values()))
    assert np.all(_volumes(tm.mesh) > 0), "elements must be positively oriented"
    tagged = np.concatenate(list(tm.boundaries.values()))
    np.testing.assert_array_equal(np.sort(tagged), tm.mesh.boundary_facets())


def test_forearm_boundaries_lie_where_declared(model: tuple[TaggedMesh, str]) -> None:
    tm, key = model
    forearm, _, kind, _ = _MODELS[key]
    x, y, z = tm.mesh.p
    tol = 1e-9 * forearm.skin_radius_mm
    half_length = forearm.length_mm / 2
    y_min = -half_length if kind == "full" else 0.0
    assert y.min() == pytest.approx(y_min, abs=tol) and y.max() == pytest.approx(half_length)
    assert x.min() >= (-tol if kind == "quarter" else -forearm.skin_radius_mm - tol)
    fx, fy, fz = _facet_points(tm, SURFACE)
    assert np.allclose(np.hypot(fx, fz), forearm.skin_radius_mm, rtol=0, atol=tol)
    assert np.allclose(np.abs(_facet_points(tm, ENDS)[1]), half_length, rtol=0, atol=tol)
    if SYM_Y in tm.boundaries:
        assert np.allclose(_facet_points(tm, SYM_Y)[1], 0.0, atol=tol)
    if SYM_X in tm.boundaries:
        assert np.allclose(_facet_points(tm, SYM_X)[0], 0.0, atol=tol)
    zb = -forearm.bone_depth_mm
    for name, xb, rb in _bones(forearm, kind):
        bx, _, bz = _facet_points(tm, name)
        assert np.allclose(np.hypot(bx - xb, bz - zb), rb, rtol=0, atol=tol), name
        # no element inside a bone: every vertex on or outside it, every centroid outside
        assert np.hypot(x - xb, z - zb).min() >= rb - tol
        cx, _, cz = _centroids(tm.mesh)
        assert np.hypot(cx - xb, cz - zb).min() > rb


def _bones(forearm: ForearmGeometry, kind: str) -> list[tuple[str, float, float]]:
    bones = [(BONE_RADIUS, -forearm.bone_half_spacing_mm, forearm.radius_bone_radius_mm),
             (BONE_ULNA, forearm.bone_half_spacing_mm, forearm.ulna_radius_mm)]
    return bones[1:] if kind == "quarter" else bones


def _sagitta_ratio(tm: TaggedMesh, on: np.ndarray, radius: float) -> float:
    """(1 - s/R)^2 for the widest chord, in the cross-section, between vertices on a circle.

    Every vertex lies on the exact cylinder, so each mesh face on it is a polygon inscribed
    in the circle with chords <= c, and the mesh boundary stays inside the shell
    ``R - s <= r <= R`` with s = R - sqrt(R^2 - c^2/4): the lost cross-section area is at
    most the fraction ``1 - (1 - s/R)^2`` of the disk (O(h^2)).
    """
    e = tm.mesh.edges[:, on[tm.mesh.edges[0]] & on[tm.mesh.edges[1]]]
    d = tm.mesh.p[:, e[0]] - tm.mesh.p[:, e[1]]
    c = float(np.hypot(d[0], d[2]).max())
    return (math.sqrt(radius**2 - c**2 / 4) / radius) ** 2


def test_forearm_layer_volumes_match_the_cylinders(model: tuple[TaggedMesh, str]) -> None:
    tm, key = model
    forearm, _, kind, _ = _MODELS[key]
    rs, ra, rm = forearm.skin_radius_mm, forearm.adipose_radius_mm, forearm.muscle_radius_mm
    share = 0.5 if kind == "quarter" else 1.0       # of the cross-section
    length = forearm.length_mm / (1 if kind == "full" else 2)
    vol = _volumes(tm.mesh)
    x, _, z = tm.mesh.p
    tol = 1e-9 * rs
    r = np.hypot(x, z)
    # Skin and adipose are radial extrusions of the muscle-surface polygon, so in every
    # cross-section each shell's area is its exact area times the polygon's area ratio
    # A_poly / (pi rm^2) in [(1 - s/rm)^2, 1]. Both bounds are sharp, not a fudge factor.
    lower = _sagitta_ratio(tm, np.abs(r - rm) < tol, rm)
    assert lower > 0.97, "the bound would be too loose to mean anything"
    for name, (r_out, r_in) in {SKIN: (rs, ra), ADIPOSE: (ra, rm)}.items():
        exact = share * math.pi * (r_out**2 - r_in**2) * length
        ratio = vol[tm.subdomains[name]].sum() / exact
        assert lower <= ratio <= 1 + 1e-12, f"{name}: {ratio}"
    # Muscle: the outer polygon loses at most (1 - lower) of its disk; the bone holes are
    # inscribed polygons too, so the mesh gains at most their lost share.
    disk = share * math.pi * rm**2 * length
    zb = -forearm.bone_depth_mm
    holes = gained = 0.0
    for _, xb, rb in _bones(forearm, kind):
        hole = math.pi * rb**2 * length
        holes += hole
        gained += hole * (1 - _sagitta_ratio(tm, np.abs(np.hypot(x - xb, z - zb) - rb) < tol, rb))
    got = vol[tm.subdomains[MUSCLE]].sum()
    assert disk - holes - disk * (1 - lower) <= got <= disk - holes + gained + 1e-9 * disk


def _quality_bound(tm: TaggedMesh, forearm: ForearmGeometry) -> float:
    """The flattest elements are far-field shell prisms: in-plane target ``far_shell_mm``
    over the thinnest layer, and gmsh's surface edges overshoot their target by up to
    ~1.4x, so the aspect reaches ~1.5 times that; 0.8 of that split prism's radius ratio
    leaves room for non-equilateral bases."""
    layers = tm.info["layers"]
    thinnest = min(forearm.skin_thickness_mm / layers[SKIN],
                   forearm.adipose_thickness_mm / layers[ADIPOSE])
    return 0.8 * _split_prism_quality(1.5 * tm.info["far_shell_mm"] / thinnest)


def test_forearm_quality(model: tuple[TaggedMesh, str]) -> None:
    tm, key = model
    forearm, sizes, _, _ = _MODELS[key]
    q = radius_ratio(tm.mesh)
    assert q.min() >= _quality_bound(tm, forearm) >= 0.12
    # Under the footprint the prisms are nearly isotropic and the muscle tets are gmsh's.
    cx, cy, cz = _centroids(tm.mesh)
    a, b = FOOTPRINT
    under = ((cx / b) ** 2 + (cy / a) ** 2 <= 1) & (cz > 0)
    assert q[under].min() >= 0.25


def test_forearm_skin_has_the_declared_layers(model: tuple[TaggedMesh, str]) -> None:
    tm, key = model
    forearm, sizes, _, _ = _MODELS[key]
    x, _, z = tm.mesh.p
    r = np.hypot(x, z)
    skin = tm.mesh.t[:, tm.subdomains[SKIN]]
    levels = np.unique(np.round(r[skin], 9))
    assert levels.size == sizes.skin_elements + 1
    assert levels[0] == pytest.approx(forearm.adipose_radius_mm)
    assert levels[-1] == pytest.approx(forearm.skin_radius_mm)
    # every skin tet spans exactly one layer, so none touches both faces
    step = (forearm.skin_radius_mm - forearm.adipose_radius_mm) / sizes.skin_elements
    span = r[skin].max(axis=0) - r[skin].min(axis=0)
    assert np.allclose(span, step, rtol=1e-9)
    assert tm.info["layers"][SKIN] == sizes.skin_elements


def test_forearm_refinement_where_declared(half: TaggedMesh) -> None:
    mesh = half.mesh
    f = mesh.facets[:, half.boundaries[SURFACE]]
    centre = mesh.p[:, f].mean(axis=1)
    edge = np.max([np.linalg.norm(mesh.p[:, f[i]] - mesh.p[:, f[j]], axis=0)
                   for i, j in ((0, 1), (1, 2), (0, 2))], axis=0)
    a, b = FOOTPRINT
    inside = ((centre[0] / b) ** 2 + (centre[1] / a) ** 2 <= 1) & (centre[2] > 0)
    # h_fine holds on the muscle surface; the skin surface is its radial image (x Rs/Rm);
    # 1.5 for gmsh's edge overshoot.
    scale = FOREARM.skin_radius_mm / FOREARM.muscle_radius_mm
    assert inside.sum() > 200 and edge[inside].max() <= 1.5 * FA.h_fine_mm * scale
    far = np.abs(centre[1]) > 100.0
    assert np.median(edge[far]) >= 4 * FA.h_fine_mm


def test_forearm_is_deterministic(forced_half: TaggedMesh) -> None:
    _assert_same(forced_half, build_forearm_mesh(SYMMETRIC, FOOTPRINT, COARSE, "half"))


def test_forearm_quarter_mirrors_unequal_bones() -> None:
    """``symmetry="quarter"`` on unequal bones meshes the arm with both at their mean radius:
    the same mesh as the forearm built with that radius, flagged as mirrored."""
    mean = 0.5 * (FOREARM.radius_bone_radius_mm + FOREARM.ulna_radius_mm)
    assert FOREARM.radius_bone_radius_mm != FOREARM.ulna_radius_mm
    mirrored = build_forearm_mesh(FOREARM, FOOTPRINT, COARSE, "quarter")
    assert mirrored.info["symmetry"] == "quarter" and mirrored.info["bones_mirrored"]
    equal = dataclasses.replace(FOREARM, radius_bone_radius_mm=mean, ulna_radius_mm=mean)
    built = build_forearm_mesh(equal, FOOTPRINT, COARSE, "auto")
    assert not built.info["bones_mirrored"]
    _assert_same(mirrored, built)
    assert FOREARM.mirrored_bones() == equal and equal.mirrored_bones() is equal


def test_forearm_default_stays_cheap(half: TaggedMesh) -> None:
    # the budget for the default 3D mesh: ~10-15k linear vertices
    assert half.mesh.nvertices <= 15_000


def test_forearm_budget_sizes_reach_60k_p2_dofs() -> None:
    tm = build_forearm_mesh(FOREARM, FOOTPRINT, BUDGET_FOREARM_SIZES)
    p2_dofs = 3 * (tm.mesh.nvertices + tm.mesh.nedges)
    assert p2_dofs <= 65_000
    assert tm.info["layers"][SKIN] == 2
    assert radius_ratio(tm.mesh).min() >= _quality_bound(tm, FOREARM)


@pytest.mark.parametrize("forearm", [
    presets.forearm("forearm-extreme-a"),
    presets.forearm("forearm-extreme-b"),
    # bones 0.25 mm from the symmetry plane (the closest allowed): the gap is refined
    ForearmGeometry(radius_bone_radius_mm=7.0, ulna_radius_mm=7.0, bone_half_spacing_mm=7.25),
    ForearmGeometry(bone_depth_mm=12.0),                                  # bones low down
    ForearmGeometry(skin_radius_mm=40.0, adipose_radius_mm=39.5),         # 0.5 mm skin
], ids=["extreme-a", "extreme-b", "narrow-gap", "deep-bones", "thin-skin"])
def test_forearm_geometries_mesh(forearm: ForearmGeometry) -> None:
    tm = build_forearm_mesh(forearm, FOOTPRINT, COARSE)
    kind = "quarter" if forearm.bones_symmetric else "half"
    assert tm.info["symmetry"] == kind
    assert {name for name, _, _ in _bones(forearm, kind)} <= set(tm.boundaries)
    assert radius_ratio(tm.mesh).min() >= _quality_bound(tm, forearm)


@pytest.mark.parametrize("bad", [
    {"h_fine_mm": 0.0}, {"h_fine_mm": math.nan}, {"h_far_mm": 1.0},   # h_far < h_fine
    {"margin_mm": -1.0}, {"grading": 1.0}, {"layer_aspect": 0.5}, {"skin_elements": 0},
    {"skin_elements": 2.0}, {"adipose_elements": 0}, {"circle_elements": 4},
    {"far_shell_min_mm": -1.0},
])
def test_forearm_invalid_sizes_raise(bad: dict[str, object]) -> None:
    with pytest.raises(DesignError):
        ForearmMeshSizes(**bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(("footprint", "symmetry", "sizes"), [
    ((0.0, 14.0), "auto", FA),
    ((21.75, 50.0), "auto", FA),                          # wider than the forearm
    (FOOTPRINT, "eighth", FA),                            # not a symmetry option
    (FOOTPRINT, "auto", ForearmMeshSizes(h_fine_mm=0.05)),  # refined zone far too big
])
def test_forearm_rejects_bad_requests(footprint: tuple[float, float], symmetry: str,
                                      sizes: ForearmMeshSizes) -> None:
    with pytest.raises(DesignError):
        build_forearm_mesh(FOREARM, footprint, sizes, symmetry)  # type: ignore[arg-type]


def _box(nx: int = 3) -> TaggedMesh:
    """A unit-tagged box x in [0, 2], y in [-1, 1], z in [0, 1]: skin at z > 0.5, the
    plane x = 0 tagged SYM_X, the rest SURFACE."""
    m = MeshTet.init_tensor(np.linspace(0, 2, nx + 1), np.linspace(-1, 1, 3), np.linspace(0, 1, 3))
    mid = m.p[2, m.t].mean(axis=0)
    cells = {SKIN: m.t[:, mid > 0.5].T, MUSCLE: m.t[:, mid <= 0.5].T}
    outer = m.boundary_facets()
    at_plane = np.isclose(m.p[0, m.facets[:, outer]], 0.0).all(axis=0)
    boundaries = {SYM_X: m.facets[:, outer[at_plane]].T, SURFACE: m.facets[:, outer[~at_plane]].T}
    return assemble(m.p, cells, boundaries, {"symmetry": "quarter"})


def _volume(mesh: MeshTet) -> float:
    edges = (mesh.p[:, mesh.t[1:]] - mesh.p[:, mesh.t[:1]]).transpose(2, 1, 0)
    return float(np.abs(np.linalg.det(edges)).sum()) / 6.0


def test_mirrored_mesh_shares_the_plane_and_doubles_everything_else() -> None:
    box = _box()
    joined = mirrored(box, 0, SYM_X, symmetry="half")
    m, j = box.mesh, joined.mesh
    on_plane = np.unique(m.facets[:, box.boundaries[SYM_X]]).size
    assert j.nvertices == 2 * m.nvertices - on_plane and j.nelements == 2 * m.nelements
    assert np.allclose(j.p[:, :m.nvertices], m.p)  # the original nodes keep their indices
    assert j.p[0].min() == pytest.approx(-2.0) and j.p[0].max() == pytest.approx(2.0)
    assert SYM_X not in joined.boundaries  # the plane is interior now
    assert joined.boundaries[SURFACE].size == 2 * box.boundaries[SURFACE].size
    for name in (SKIN, MUSCLE):
        assert joined.subdomains[name].size == 2 * box.subdomains[name].size
    # Positively oriented (assemble refuses nothing less) and the volume doubles.
    assert _volume(j) == pytest.approx(2 * _volume(m), rel=1e-12)
    assert joined.info["symmetry"] == "half" and joined.info["n_elements"] == j.nelements
    # A swap gives the image its own name.
    renamed = mirrored(box, 0, SYM_X, {SURFACE: "image"})
    assert renamed.boundaries["image"].size == renamed.boundaries[SURFACE].size


def test_mirrored_refuses_a_boundary_off_the_plane() -> None:
    with pytest.raises(MeshingError, match="not in the plane"):
        mirrored(_box(), 0, SURFACE)
    with pytest.raises(MeshingError, match="no boundary 'nope'"):
        mirrored(_box(), 0, "nope")


@pytest.mark.parametrize("length, first, largest", [
    (114.75, 2.06, 10.0),   # as built: from the skin's row to h_far
    (114.75, 0.2, 4.0),     # a 0.2 mm layer: capped at FAR_MAX_ASPECT rows
    (114.75, 4.2, 1.25),    # far_zone_refinement 8 on a thick layer: below the first row
    (3.0, 2.0, 10.0),       # a zone shorter than the progression
])
def test_far_zone_columns_fill_the_zone_grow_gently_and_stay_capped(
        length: float, first: float, largest: float) -> None:
    from tissuebench.meshing.axisym import _far_columns

    w = np.array(_far_columns(length, first, 1.25, largest))
    assert w.sum() == pytest.approx(length, rel=1e-12)
    assert np.all(w > 0) and w.max() <= largest * (1 + 1e-9)
    assert np.all(w[1:] <= 1.25 * w[:-1] * (1 + 1e-9))
    assert np.all(w[1:] >= w[:-1] * (1 - 1e-9)), "columns never shrink outwards"
