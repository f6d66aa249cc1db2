"""Finite-strain biphasic (u-p) residual and consistent tangent on Taylor-Hood elements.

Unknowns: the displacement ``u`` (mm) on P2 Lagrange elements and the pore pressure ``p``
(MPa) on P1 elements of the same simplices (``MeshTri`` in plane strain or axisymmetry,
``MeshTet`` in 3D). P2-P1 (Taylor-Hood) satisfies the inf-sup condition on meshes whose
every element has a vertex inside the body (Verfuerth 1984 in 2D, Boffi 1997 in 3D), so
the undrained (``dt -> 0``) limit, where ``p`` is the multiplier of the volume constraint
(``int dp (J - 1) = 0``, weakly: ``J`` itself varies within an element), neither locks nor
oscillates; the verification meshes include corner elements without one (their errors:
docs/validation.md, Porohyperelastic core).

Weak form in the reference configuration (total Lagrangian), backward Euler over a step
``dt`` from the converged state ``n``::

    R_u = int P : Grad du dV - f_ext,    P = P_eff(F) - p J F^-T
    R_p = int dp (J - J_n) dV + dt int k J (F^-T Grad dp) . (F^-T Grad p) dV

the second being ``dJ/dt + Div(Q) = 0`` with the reference Darcy flux
``Q = -k J C^-1 Grad p`` (spatially ``q = -k grad p``), multiplied by ``dt`` and tested;
no flux through a boundary without prescribed pressure (natural). Both constituents are
incompressible (Biot coefficient 1), so the porosity does not enter these equations.
The tangent is the exact derivative of ``(R_u, R_p)``; the ``dt`` term's derivative in
``u`` makes it unsymmetric.

Regions: every subdomain has its own :class:`laws.Region`. A region that is not porous
has no pressure terms; pressure unknowns sit only on the vertices of porous elements, so
an interface with a solid region is impermeable (no flux term across it) and carries the
pore pressure of the porous side. Plane strain: everything per mm of thickness (forces in
N/mm). Axisymmetric: components (r, z, theta), integrals over the full revolution.

Over 400 lines as one concept: the per-point kinematics, the region loop and the
pattern they scatter into share one set of precomputed arrays.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from skfem import (CellBasis, ElementTetP1, ElementTetP2, ElementTriP1, ElementTriP2,
                   ElementVector, FacetBasis, LinearForm, Mesh, MeshTet, MeshTri, asm)

from tissuebench.designspace.errors import DesignError, check_choice, check_order
from tissuebench.physics.poro.laws import Region
from tissuebench.physics.solver.kernel import TET_ORDERS, TRI_ORDERS
from tissuebench.physics.solver.materials import (
    _det_cof, cauchy, log_strain_max, von_mises,
)

Array = NDArray[np.float64]
IntArray = NDArray[np.int64]

KINEMATICS: tuple[str, ...] = ("plane_strain", "axisymmetric", "3d")
"""Kinematic models: plane strain (x, y) and axisymmetric (r, z) on triangles, 3D on
tetrahedra."""

DEFAULT_ORDER = {"plane_strain": 4, "axisymmetric": 4, "3d": 2}
"""Default quadrature orders (positive weights only): order 2 on tetrahedra integrates the
small-strain P2-P1 matrices exactly; the fibre-reinforced skin needs more (the suction
model takes 6)."""

_COMPS = {"plane_strain": np.array([0, 1, 3, 4]), "axisymmetric": np.array([0, 1, 3, 4, 8]),
          "3d": np.arange(9)}
_EYE9 = np.eye(3).ravel()


@dataclass(frozen=True)
class StepData:
    """What the residual of a step needs of the last converged state.

    Attributes:
        dt_s: the step, s (0: an instantaneous, undrained step).
        J_n: volume ratio (-) at every quadrature point at the start of the step,
            ``(nelems, nqp)``.
        history: region name -> the effective-stress laws' history at the start of the
            step, ``(points of the region, history_size)``.
    """

    dt_s: float
    J_n: Array
    history: Mapping[str, Array]


@dataclass(frozen=True)
class Assembly:
    """Residual, tangent and by-products of one assembly.

    Attributes:
        residual: ``(R_u, R_p)`` (N; mm^3 rows for the pressure), ``(ndofs,)``.
        tangent: its derivative (CSR) or None.
        history: region name -> the laws' history at this state.
        fluid_scale_mm3: norm of the volume-change vector ``int dp |J - J_n|`` plus that
            of the flux vector (the sizes the pressure rows balance), for a relative test.
        J: volume ratio (-) at every quadrature point, ``(nelems, nqp)``.
        margin: smallest ``J`` over the points, or of ``J - (1 - n0)`` in the regions
            whose permeability closes with the pores (:class:`laws.HolmesMow`); NaN where
            a stress is not finite. A state is admissible where it is > 0.
    """

    residual: Array
    tangent: sp.csr_matrix | None
    history: dict[str, Array]
    fluid_scale_mm3: float
    J: Array
    margin: float

    @property
    def admissible(self) -> bool:
        return bool(self.margin > 0.0)


class PoroKernel:
    """Residual and consistent tangent of a porohyperelastic body (module docstring).

    Args:
        mesh: linear ``MeshTri`` (plane strain: (x, y); axisymmetric: (r, z), r >= 0) or
            ``MeshTet`` (3D), mm.
        regions: subdomain name -> :class:`laws.Region`.
        subdomains: subdomain name -> element indices; every element in exactly one.
            None: the one region covers the mesh.
        kinematics: one of :data:`KINEMATICS`.
        intorder: quadrature order (positive weights only); None: :data:`DEFAULT_ORDER`.
        chunk_elements: elements per batch (bounds the temporary memory).

    DOF layout: the ``ndofs_u`` displacement DOFs of the P2 vector basis (scikit-fem's
    numbering, components interleaved), then one pressure DOF per vertex of a porous
    element, in vertex order (:attr:`pressure_vertices`).
    """

    def __init__(self, mesh: Mesh, regions: Mapping[str, Region],
                 subdomains: Mapping[str, ArrayLike] | None = None, *, kinematics: str,
                 intorder: int | None = None, chunk_elements: int = 2048) -> None:
        check_choice("kinematics", kinematics, KINEMATICS)
        tet = kinematics == "3d"
        if not isinstance(mesh, MeshTet if tet else MeshTri):
            raise DesignError("mesh", type(mesh).__name__,
                              f"{'MeshTet' if tet else 'MeshTri'} for {kinematics}")
        order = DEFAULT_ORDER[kinematics] if intorder is None else intorder
        check_order("intorder", order, TET_ORDERS if tet else TRI_ORDERS)
        self.mesh, self.kinematics, self.intorder = mesh, kinematics, order
        self.regions = dict(regions)
        self._chunk = max(1, int(chunk_elements))
        nel_mesh = mesh.t.shape[1]
        if subdomains is None:
            if len(self.regions) != 1:
                raise DesignError("subdomains", None, "element indices per region where "
                                  "there are several regions")
            subdomains = {next(iter(self.regions)): np.arange(nel_mesh)}
        if set(subdomains) != set(self.regions):
            raise DesignError("subdomains", sorted(subdomains),
                              f"the region names {sorted(self.regions)}")
        self.subdomains = {n: np.unique(np.asarray(e, dtype=np.int64))
                           for n, e in subdomains.items()}
        count = np.zeros(nel_mesh, dtype=np.int64)
        for e in self.subdomains.values():
            count[e] += 1
        if np.any(count != 1):
            raise DesignError("subdomains", f"{int(np.sum(count != 1))} elements",
                              "every element in exactly one subdomain")
        u_elem = ElementVector(ElementTetP2() if tet else ElementTriP2())
        self.basis = CellBasis(mesh, u_elem, intorder=order)
        self.pressure_basis = self.basis.with_element(ElementTetP1() if tet else ElementTriP1())
        self.dim = int(mesh.dim())
        self.ndofs_u = int(self.basis.N)
        self._comps = _COMPS[kinematics]
        self._set_up_points()
        porous_elems = [self.subdomains[n] for n, r in self.regions.items() if r.porous]
        pv = (np.unique(mesh.t[:, np.concatenate(porous_elems)]) if porous_elems
              else np.zeros(0, dtype=np.int64))
        self.pressure_vertices: IntArray = pv.astype(np.int64)
        """Vertices with a pressure unknown (those of porous elements), sorted."""
        self._pindex = np.full(mesh.p.shape[1], -1, dtype=np.int64)
        self._pindex[pv] = np.arange(pv.size)
        self.ndofs_p = int(pv.size)
        self.ndofs = self.ndofs_u + self.ndofs_p
        self._build_pattern()

    # ------------------------------------------------------------------ set-up
    def _set_up_points(self) -> None:
        b, d = self.basis, self.dim
        nel, nq = b.dx.shape
        self.nelems, self.nqp = nel, nq
        na = b.Nbfun // d
        # Interleaved vector DOFs: local DOF a d + c is component c of node a's function.
        self._Gu = np.stack([b.basis[a * d][0].grad[0] for a in range(na)]).transpose(2, 3, 0, 1)
        self._Nu = np.stack([np.asarray(b.basis[a * d][0])[0] for a in range(na)]).transpose(1, 2, 0)
        pb = self.pressure_basis
        self._Np = np.stack([np.asarray(pb.basis[m][0]) for m in range(pb.Nbfun)]).transpose(1, 2, 0)
        Gp = np.zeros((nel, nq, pb.Nbfun, 3))
        Gp[..., :d] = np.stack([pb.basis[m][0].grad for m in range(pb.Nbfun)]).transpose(2, 3, 0, 1)
        self._Gp = Gp
        self.x_mm: Array = np.array(b.global_coordinates())
        """Reference coordinates of the quadrature points, mm, ``(dim, nelems, nqp)``."""
        w = np.array(b.dx, dtype=float)
        if self.kinematics == "axisymmetric":
            if np.any(self.x_mm[0] <= 0.0):
                raise DesignError("mesh", "points at r <= 0", "an axisymmetric mesh in r >= 0")
            w = w * 2.0 * np.pi * self.x_mm[0]
        self.weight_mm3: Array = w
        """Reference volume of each quadrature point (mm^3; plane strain per mm of
        thickness, axisymmetric with ``2 pi r``), ``(nelems, nqp)``."""
        self._u_edofs = np.ascontiguousarray(b.element_dofs.T).astype(np.int64)
        # Scatter positions of B: local DOF (a, c) -> the components 3 c + J of F.
        pos = {int(f): i for i, f in enumerate(self._comps)}
        self._bmap = [(c, J, pos[3 * c + J]) for c in range(d) for J in range(d)]
        self._hoop = pos.get(8) if self.kinematics == "axisymmetric" else None

    def _B(self, e: IntArray) -> Array:
        """``dF / du`` of the local DOFs of elements ``e``: ``(m, nqp, ku, ncomp)``."""
        d, G = self.dim, self._Gu[e]
        m, nq, na, _ = G.shape
        B = np.zeros((m, nq, na * d, self._comps.size))
        for c, J, p in self._bmap:
            B[:, :, c::d, p] = G[..., J]
        if self._hoop is not None:
            B[:, :, 0::d, self._hoop] = self._Nu[e] / self.x_mm[0][e][..., None]
        return B

    def _local_dofs(self, name: str) -> IntArray:
        e = self.subdomains[name]
        ud = self._u_edofs[e]
        if not self.regions[name].porous:
            return ud
        return np.concatenate([ud, self.ndofs_u + self._pindex[self.mesh.t[:, e].T]], axis=1)

    def _build_pattern(self) -> None:
        keys, self._dofs = [], {}
        for name in self.regions:
            dofs = self._local_dofs(name)
            self._dofs[name] = dofs
            keys.append((dofs[:, :, None] * self.ndofs + dofs[:, None, :]).ravel())
        allk = np.concatenate(keys)
        uniq, inverse = np.unique(allk, return_inverse=True)
        rows = uniq // self.ndofs
        self._indices = (uniq % self.ndofs).astype(np.int32)
        self._indptr = np.concatenate(
            ([0], np.cumsum(np.bincount(rows, minlength=self.ndofs)))).astype(np.int32)
        self.nnz = int(uniq.size)
        self._slots: dict[str, IntArray] = {}
        start = 0
        for name, k in zip(self.regions, keys):
            d = self._dofs[name]
            self._slots[name] = inverse[start:start + k.size].reshape(d.shape[0], d.shape[1],
                                                                       d.shape[1])
            start += k.size

    # -------------------------------------------------------------- public set-up
    def initial_history(self) -> dict[str, Array]:
        """Region name -> zero history of its law, ``(points, history_size)``."""
        return {n: np.zeros((self.subdomains[n].size * self.nqp, r.law.history_size))
                for n, r in self.regions.items()}

    def split(self, x: ArrayLike) -> tuple[Array, Array]:
        """``(u, p)``: displacement DOFs (mm, ``(ndofs_u,)``) and the pore pressure at
        every mesh vertex (MPa, ``(nverts,)``; 0 at vertices of no porous element)."""
        x = self._check(x)
        p = np.zeros(self.mesh.p.shape[1])
        p[self.pressure_vertices] = x[self.ndofs_u:]
        return x[:self.ndofs_u], p

    def pressure_dofs(self, vertices: ArrayLike) -> IntArray:
        """Global pressure DOFs of the given vertices (those without one are skipped)."""
        idx = self._pindex[np.asarray(vertices, dtype=np.int64)]
        return (self.ndofs_u + idx[idx >= 0]).astype(np.int64)

    def facet_pressure_dofs(self, facets: ArrayLike) -> IntArray:
        """Global pressure DOFs on the given facets (e.g. a drained boundary)."""
        return self.pressure_dofs(np.unique(self.mesh.facets[:, np.asarray(facets)]))

    def facet_displacement_dofs(self, facets: ArrayLike, component: int) -> IntArray:
        """Displacement DOFs of one component (0, 1 or 2) on the given facets (their
        vertex and edge DOFs)."""
        if component not in range(self.dim):
            raise DesignError("component", component, f"0..{self.dim - 1}")
        name = f"u^{component + 1}"
        return np.sort(self.basis.get_dofs(np.asarray(facets)).all(name)).astype(np.int64)

    def surface_load(self, facets: ArrayLike, direction: ArrayLike | None = None) -> Array:
        """Nodal forces (N; plane strain N/mm) of a unit dead load on the given facets:
        1 MPa along ``direction`` (a vector of ``dim`` components, per reference area),
        or with ``direction=None`` a unit pressure against the reference outward normal."""
        fb = FacetBasis(self.mesh, self.basis.elem, facets=np.asarray(facets),
                        intorder=max(self.intorder, 4))
        axi = self.kinematics == "axisymmetric"
        vec = None if direction is None else np.asarray(direction, dtype=float)
        if vec is not None and vec.shape != (self.dim,):
            raise DesignError("direction", vec.tolist(), f"a vector of {self.dim} components")

        @LinearForm
        def load(v, w):  # type: ignore[no-untyped-def]
            t = -w.n if vec is None else vec[:, None, None] + 0.0 * w.n
            r = 2.0 * np.pi * w.x[0] if axi else 1.0
            return sum(t[i] * v[i] for i in range(self.dim)) * r

        return cast(Array, asm(load, fb))

    def describe(self) -> dict[str, Any]:
        """Kinematics, order and regions as JSON-able values (a checkpoint's key)."""
        return {"kinematics": self.kinematics, "intorder": self.intorder,
                "regions": {n: r.describe() for n, r in self.regions.items()}}

    def _check(self, x: ArrayLike) -> Array:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.ndofs,):
            raise ValueError(f"`x` must have shape ({self.ndofs},), but got {x.shape}")
        return x

    def _chunks(self, name: str) -> list[tuple[int, int]]:
        n = self.subdomains[name].size
        return [(s, min(s + self._chunk, n)) for s in range(0, n, self._chunk)]

    # ------------------------------------------------------------------ kinematics
    def _F(self, x: Array, e: IntArray, B: Array) -> Array:
        """Deformation gradients ``(m, nqp, 3, 3)`` of elements ``e``."""
        ul = x[self._u_edofs[e]]
        F = np.broadcast_to(_EYE9, B.shape[:2] + (9,)).copy()
        F[..., self._comps] += np.einsum("mk,mqkc->mqc", ul, B)
        return F.reshape(B.shape[:2] + (3, 3))

    def volume_ratio(self, x: ArrayLike) -> Array:
        """``J = det F`` (-) at every quadrature point, ``(nelems, nqp)``."""
        x = self._check(x)
        out = np.empty((self.nelems, self.nqp))
        for name in self.regions:
            e_all = self.subdomains[name]
            for s0, s1 in self._chunks(name):
                e = e_all[s0:s1]
                out[e] = np.linalg.det(self._F(x, e, self._B(e)))
        return out

    # ------------------------------------------------------------------ assembly
    def assemble(self, x: ArrayLike, step: StepData, tangent: bool = True) -> Assembly:
        """Residual (and tangent) at the state ``x`` (mm and MPa) of a step ``step``."""
        x = self._check(x)
        R = np.zeros(self.ndofs)
        data = np.zeros(self.nnz) if tangent else None
        histories: dict[str, Array] = {}
        mass = np.zeros(self.ndofs)
        flux = np.zeros(self.ndofs)
        J_all = np.empty((self.nelems, self.nqp))
        margin = np.inf
        nq = self.nqp
        for name, region in self.regions.items():
            e_all, hist = self.subdomains[name], step.history[name]
            out_hist = np.empty_like(hist)
            # Pores close at J = 1 - n0: a permeability that vanishes there bounds J.
            floor = 1.0 - region.porosity if region.holmes_mow is not None else 0.0
            for s0, s1 in self._chunks(name):
                e = e_all[s0:s1]
                B = self._B(e)
                h = hist[s0 * nq:s1 * nq]
                Rl, Kl, h_new, ml, fl, J = self._element(x, e, B, region, step, h, tangent)
                J_all[e] = J.reshape(-1, nq)
                margin = min(margin, float(np.min(J)) - floor)
                if not np.all(np.isfinite(Rl)):
                    margin = np.nan
                out_hist[s0 * nq:s1 * nq] = h_new
                dofs = self._dofs[name][s0:s1]
                R += np.bincount(dofs.ravel(), weights=Rl.ravel(), minlength=self.ndofs)
                if ml is not None and fl is not None:
                    pd = dofs[:, -ml.shape[1]:].ravel()
                    mass += np.bincount(pd, weights=ml.ravel(), minlength=self.ndofs)
                    flux += np.bincount(pd, weights=fl.ravel(), minlength=self.ndofs)
                if data is not None and Kl is not None:
                    data += np.bincount(self._slots[name][s0:s1].ravel(), weights=Kl.ravel(),
                                        minlength=self.nnz)
            histories[name] = out_hist
        K = None
        if data is not None:
            K = sp.csr_matrix((data, self._indices.copy(), self._indptr.copy()),
                              shape=(self.ndofs, self.ndofs))
        scale = float(np.linalg.norm(mass) + np.linalg.norm(flux))
        return Assembly(R, K, histories, scale, J_all, margin)

    def _element(self, x: Array, e: IntArray, B: Array, region: Region, step: StepData,
                 hist: Array, tangent: bool
                 ) -> tuple[Array, Array | None, Array, Array | None, Array | None, Array]:
        """Local residuals and matrices of elements ``e`` of one region: (R (m, L),
        K (m, L, L) or None, new history, |volume change| (m, kp), |flux| (m, kp), J at
        the points (m nqp,))."""
        m, nq, ku, nc = B.shape
        comps = self._comps
        F = self._F(x, e, B)
        pts = F.reshape(-1, 3, 3)
        xq = self.x_mm[:, e].reshape(self.dim, -1)
        P_full, A_full, h_new = region.law(pts, xq, hist, step.dt_s)
        P = P_full.reshape(m * nq, 9)[:, comps]
        A = A_full.reshape(m * nq, 9, 9)[:, comps][:, :, comps] if tangent else None
        w = self.weight_mm3[e]
        J, cof = _det_cof(pts)
        if not region.porous:
            Rl = np.einsum("mqkc,mqc->mk", B, (P * w.reshape(-1, 1)).reshape(m, nq, nc))
            Kl = None
            if A is not None:
                Kl = _bab(B, (A * w.reshape(-1, 1, 1)).reshape(m, nq, nc, nc))
            return Rl, Kl, h_new, None, None, J
        H = cof / J[:, None, None]
        pdofs = self.ndofs_u + self._pindex[self.mesh.t[:, e].T]  # (m, kp)
        pl = x[pdofs]
        Np, Gp = self._Np[e], self._Gp[e]
        kp = Np.shape[2]
        pq = np.einsum("mqi,mi->mq", Np, pl).reshape(-1)
        grad_p = np.einsum("mqid,mi->mqd", Gp, pl).reshape(-1, 3)
        cof9 = cof.reshape(-1, 9)[:, comps]
        Ptot = P - pq[:, None] * cof9
        k, dk = region.permeability_of(J)
        Jn = step.J_n[e].reshape(-1)
        dt = float(step.dt_s)
        a = np.einsum("nij,nmj->nmi", H, Gp.reshape(-1, kp, 3))  # H Grad N_m
        b = np.einsum("nij,nj->ni", H, grad_p)  # H Grad p = grad_x p
        ab = np.einsum("nmi,ni->nm", a, b)
        flux = (k * J)[:, None] * ab  # (n, kp)
        wf = w.reshape(-1)
        Npf = Np.reshape(-1, kp)
        mass_l = (Npf * (J - Jn)[:, None] * wf[:, None]).reshape(m, nq, kp).sum(axis=1)
        flux_l = (dt * flux * wf[:, None]).reshape(m, nq, kp).sum(axis=1)
        Ru = np.einsum("mqkc,mqc->mk", B, (Ptot * wf[:, None]).reshape(m, nq, nc))
        Rl = np.concatenate([Ru, mass_l + flux_l], axis=1)
        Kl = None
        if A is not None:
            # d(J F^-T)_iJ / dF_kL = J (H_iJ H_kL - H_iL H_kJ)
            dcof = J[:, None, None, None, None] * (
                np.einsum("niJ,nkL->niJkL", H, H) - np.einsum("niL,nkJ->niJkL", H, H))
            dcof = dcof.reshape(-1, 9, 9)[:, comps][:, :, comps]
            Atot = A - pq[:, None, None] * dcof
            Kuu = _bab(B, (Atot * wf[:, None, None]).reshape(m, nq, nc, nc))
            cofB = np.einsum("mqkc,mqc->mqk", B, cof9.reshape(m, nq, nc))  # (m, q, ku)
            NpW = Np * w[..., None]
            Kup = -np.einsum("mqk,mqi->mki", cofB, NpW)
            # d(k J a_m . b)/dF = (k' J + k) J (a_m . b) H - k J (a_m (x) C^-1 Grad p
            #                     + b (x) C^-1 Grad N_m)
            Cg = np.einsum("nji,nj->ni", H, b)  # H^T b = C^-1 Grad p
            Cn = np.einsum("nji,nmj->nmi", H, a)  # C^-1 Grad N_m
            H9 = H.reshape(-1, 9)[:, comps]
            outer = (np.einsum("nmk,nL->nmkL", a, Cg) + np.einsum("nk,nmL->nmkL", b, Cn))
            D = (((dk * J + k) * J)[:, None, None] * ab[:, :, None] * H9[:, None, :]
                 - (k * J)[:, None, None] * outer.reshape(-1, kp, 9)[:, :, comps])
            D = (dt * D * wf[:, None, None]).reshape(m, nq, kp, nc)
            Kpu = (np.einsum("mqi,mqk->mik", NpW, cofB)
                   + np.einsum("mqic,mqkc->mik", D, B))
            aa = np.einsum("nmi,nli->nml", a, a) * (dt * k * J * wf)[:, None, None]
            Kpp = aa.reshape(m, nq, kp, kp).sum(axis=1)
            Kl = np.block([[Kuu, Kup], [Kpu, Kpp]])
        return Rl, Kl, h_new, np.abs(mass_l), np.abs(flux_l), J

    # ------------------------------------------------------------------ fields
    def fields(self, x: ArrayLike, history: Mapping[str, Array] | None = None
               ) -> dict[str, Array]:
        """Per-quadrature-point fields at the state ``x``, each ``(nelems, nqp)`` (vectors
        ``(nelems, nqp, 3)``, tensors ``(nelems, nqp, 3, 3)``); the pressure terms are 0
        in regions that are not porous.

        Returns: ``pore_pressure_MPa``; ``darcy_flux_mm_per_s`` (``q = -k grad p``, the
        fluid volume through a unit current area of the mixture per second, spatial);
        ``fluid_velocity_mm_per_s`` (the fluid's velocity relative to the solid,
        ``q / n``); ``porosity`` (current ``n = 1 - (1 - n0) / J``); ``J``;
        ``effective_cauchy_MPa`` and ``cauchy_MPa`` (total, ``- p I`` included);
        ``von_mises_MPa`` (of the effective stress); ``log_strain_max``; ``x_mm``
        (reference, ``(dim, nelems, nqp)``) and ``weight_mm3``.
        """
        x = self._check(x)
        hist = self.initial_history() if history is None else history
        ne, nq = self.nelems, self.nqp
        out = {k: np.zeros((ne, nq)) for k in ("pore_pressure_MPa", "porosity", "J",
                                                "von_mises_MPa", "log_strain_max")}
        for k in ("darcy_flux_mm_per_s", "fluid_velocity_mm_per_s"):
            out[k] = np.zeros((ne, nq, 3))
        for k in ("effective_cauchy_MPa", "cauchy_MPa"):
            out[k] = np.zeros((ne, nq, 3, 3))
        for name, region in self.regions.items():
            e = self.subdomains[name]
            F = self._F(x, e, self._B(e)).reshape(-1, 3, 3)
            P, _, _ = region.law(F, self.x_mm[:, e].reshape(self.dim, -1), hist[name], 0.0)
            sig = cauchy(F, P)
            J = np.linalg.det(F)
            out["J"][e] = J.reshape(-1, nq)
            out["effective_cauchy_MPa"][e] = sig.reshape(-1, nq, 3, 3)
            out["von_mises_MPa"][e] = von_mises(sig).reshape(-1, nq)
            out["log_strain_max"][e] = log_strain_max(F).reshape(-1, nq)
            if not region.porous:
                out["cauchy_MPa"][e] = sig.reshape(-1, nq, 3, 3)
                continue
            pl = x[self.ndofs_u + self._pindex[self.mesh.t[:, e].T]]
            pq = np.einsum("mqi,mi->mq", self._Np[e], pl).reshape(-1)
            grad_p = np.einsum("mqid,mi->mqd", self._Gp[e], pl).reshape(-1, 3)
            H = np.linalg.inv(F).transpose(0, 2, 1)
            perm, _ = region.permeability_of(J)
            q = -perm[:, None] * np.einsum("nij,nj->ni", H, grad_p)
            n = 1.0 - (1.0 - region.porosity) / J
            out["pore_pressure_MPa"][e] = pq.reshape(-1, nq)
            out["porosity"][e] = n.reshape(-1, nq)
            out["darcy_flux_mm_per_s"][e] = q.reshape(-1, nq, 3)
            out["fluid_velocity_mm_per_s"][e] = (q / n[:, None]).reshape(-1, nq, 3)
            out["cauchy_MPa"][e] = (sig - pq[:, None, None] * np.eye(3)).reshape(-1, nq, 3, 3)
        out["x_mm"] = self.x_mm.copy()
        out["weight_mm3"] = self.weight_mm3.copy()
        return out


def _bab(B: Array, Aw: Array) -> Array:
    """``sum_q B_q A_q B_q^T``: local matrices ``(m, ku, ku)`` of ``B`` ``(m, q, ku, nc)``
    and weighted tangents ``Aw`` ``(m, q, nc, nc)``."""
    m, nq, ku, nc = B.shape
    BA = (B @ Aw).transpose(0, 2, 1, 3).reshape(m, ku, nq * nc)
    return cast(Array, BA @ B.transpose(0, 1, 3, 2).reshape(m, nq * nc, ku))
