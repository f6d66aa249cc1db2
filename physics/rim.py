"""The rigid rim of a suction head as a gap function for :class:`physics.contact.RigidContact`.

Geometry. The rim is the face of the head between the aperture ellipse (semi-axes ``a``
along the forearm axis ``y``, ``b`` across it along ``x``) and an outer edge about
``width`` further out. Its face is either a plane (a flat block) or the saddle of a
cylinder of radius ``fit_radius`` about the forearm axis (``meshing.solids``: the rim is
cut by the forearm it is shaped to), lowered by ``descent`` (the pre-compression) below
the undeformed skin at the aperture centre, whose height is ``apex_z``.

Two smooth coordinates describe a skin point ``x``:

- ``v(x)``: depth below the rim face (mm, positive = open): ``apex_z - descent - z`` for
  the plane, ``R - |x - axis|`` for the cylinder whose top line is ``apex_z - descent``;
- ``d(x, y)``: plan-view distance outwards from the aperture ellipse (mm),
  ``(rho - 1) / |grad rho|`` with ``rho = sqrt((x/b)^2 + (y/a)^2)``: exact to first
  order at the ellipse, and equal to the true distance along both axes.

In the ``(d, v)`` plane the rim body is the strip ``0 <= d <= width``, ``v <= 0`` (the
head is above the face) with both lower edges rounded by ``edge_radius``; the gap is the
signed distance to that rounded strip: ``v`` under the flat of the rim, the distance to
the edge circle near the edges, the distance to the aperture wall (``-d``) for skin that
rises above the rim level inside the aperture. It is C1, so the contact potential is
smooth. Its gradient and Hessian in ``x`` follow by the chain rule; the Hessian of ``d``
is taken by central differences of its analytic gradient (relative error ~1e-9, far
below what Newton notices).

Shortcut (stated): with the plan coordinate ``d`` the outer edge is at ``d = width``,
which is the CAD outer ellipse (semi-axes ``a + w``, ``b + w``) on both axes and
slightly wider between them; the outer edge carries little load.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from designspace.errors import check_range

Array = np.ndarray

SEGMENT_FACE, SEGMENT_INNER_EDGE, SEGMENT_OUTER_EDGE, SEGMENT_WALL = 0, 1, 2, 3
"""Segment ids of :meth:`RimGap.gap`: under the rim face, at the rounded inner or outer
edge, beside a wall above the rim level."""

_FD_STEP_MM = 1e-5


@dataclass(frozen=True)
class RimGap:
    """Signed gap from skin points to a rigid suction-head rim (module docstring).

    Attributes:
        semi_major_mm: aperture semi-axis along the forearm (``y``), mm.
        semi_minor_mm: aperture semi-axis across the forearm (``x``), mm.
        width_mm: rim width, mm.
        edge_radius_mm: rounding radius of the rim's edges, mm.
        apex_z_mm: height of the undeformed skin at the aperture centre, mm.
        fit_radius_mm: radius of the cylinder the rim face follows, mm; None: flat face.
    """

    semi_major_mm: float
    semi_minor_mm: float
    width_mm: float
    edge_radius_mm: float
    apex_z_mm: float
    fit_radius_mm: float | None = None

    def __post_init__(self) -> None:
        check_range("semi_major_mm", self.semi_major_mm, 0.0, 1e4, "mm", low_open=True)
        check_range("semi_minor_mm", self.semi_minor_mm, 0.0, self.semi_major_mm, "mm",
                    low_open=True)
        w = check_range("width_mm", self.width_mm, 0.0, 1e3, "mm", low_open=True)
        check_range("edge_radius_mm", self.edge_radius_mm, 0.0, w / 2, "mm", low_open=True)
        if self.fit_radius_mm is not None:
            check_range("fit_radius_mm", self.fit_radius_mm, 0.0, 1e5, "mm", low_open=True)

    # ------------------------------------------------------------------ coordinates
    def plan_distance(self, x: Array) -> tuple[Array, Array]:
        """``d`` (mm) and its gradient (N, 3) at points ``x`` (N, 3), mm."""
        a, b = self.semi_major_mm, self.semi_minor_mm
        X, Y = x[:, 0], x[:, 1]
        q = (X / b) ** 2 + (Y / a) ** 2
        rho = np.sqrt(np.maximum(q, 1e-30))
        s = np.sqrt(np.maximum((X / b**2) ** 2 + (Y / a**2) ** 2, 1e-30))
        num = q - rho
        d = num / s
        dq = np.stack([2 * X / b**2, 2 * Y / a**2])
        drho = dq / (2 * rho)
        ds = np.stack([X / b**4, Y / a**4]) / s
        g2 = ((dq - drho) * s - num * ds) / s**2
        grad = np.zeros_like(x)
        grad[:, :2] = g2.T
        return d, grad

    def _plan_hessian(self, x: Array) -> Array:
        H = np.zeros((x.shape[0], 3, 3))
        for j in range(2):
            step = np.zeros(3)
            step[j] = _FD_STEP_MM
            _, gp = self.plan_distance(x + step)
            _, gm = self.plan_distance(x - step)
            H[:, :, j] = (gp - gm) / (2 * _FD_STEP_MM)
        return 0.5 * (H + H.transpose(0, 2, 1))

    def face_depth(self, x: Array, descent_mm: float) -> tuple[Array, Array, Array]:
        """``v`` (mm), gradient (N, 3) and Hessian (N, 3, 3) of the depth below the face."""
        top = self.apex_z_mm - descent_mm
        n = x.shape[0]
        if self.fit_radius_mm is None:
            grad = np.zeros((n, 3))
            grad[:, 2] = -1.0
            return top - x[:, 2], grad, np.zeros((n, 3, 3))
        R = self.fit_radius_mm
        e = np.zeros((n, 3))
        e[:, 0] = x[:, 0]
        e[:, 2] = x[:, 2] - (top - R)
        r = np.linalg.norm(e, axis=1)
        e /= r[:, None]
        proj = np.zeros((n, 3, 3))
        proj[:, 0, 0] = proj[:, 2, 2] = 1.0
        proj -= e[:, :, None] * e[:, None, :]
        return R - r, -e, -proj / r[:, None, None]

    # ------------------------------------------------------------------------- gap
    def gap(self, x: Array, descent_mm: float = 0.0) -> tuple[Array, Array, Array, Array]:
        """Gap (mm), its gradient (N, 3), Hessian (N, 3, 3) and segment id (N,) at current
        points ``x`` (N, 3), mm, with the rim lowered by ``descent_mm`` (mm)."""
        x = np.asarray(x, dtype=float)
        re, w = self.edge_radius_mm, self.width_mm
        d, gd = self.plan_distance(x)
        v, gv, Hv = self.face_depth(x, descent_mm)
        flat = (d >= re) & (d <= w - re)
        dc = np.clip(d, re, w - re)
        vc = np.minimum(v, -re)
        qd, qv = d - dc, v - vc
        qn = np.hypot(qd, qv)
        qn_safe = np.where(flat, 1.0, np.maximum(qn, 1e-300))
        g = np.where(flat, v, qn - re)
        g_d = np.where(flat, 0.0, qd / qn_safe)
        g_v = np.where(flat, 1.0, qv / qn_safe)
        corner = ~flat & (v > -re)
        curv = np.where(corner, 1.0 / qn_safe, 0.0)
        # Hessian of the distance to a circle: (I - q q^T) / |q| in the (d, v) plane.
        g_dd = curv * (1.0 - g_d * g_d)
        g_vv = curv * (1.0 - g_v * g_v)
        g_dv = -curv * g_d * g_v
        grad = g_d[:, None] * gd + g_v[:, None] * gv
        outer = lambda p, q: p[:, :, None] * q[:, None, :]  # noqa: E731
        H = (g_dd[:, None, None] * outer(gd, gd) + g_vv[:, None, None] * outer(gv, gv)
             + g_dv[:, None, None] * (outer(gd, gv) + outer(gv, gd))
             + g_v[:, None, None] * Hv)
        edge = ~flat & (g_d != 0.0)
        if np.any(edge):
            H[edge] += g_d[edge, None, None] * self._plan_hessian(x[edge])
        seg = np.full(x.shape[0], SEGMENT_FACE)
        seg[corner & (d < re)] = SEGMENT_INNER_EDGE
        seg[corner & (d > w - re)] = SEGMENT_OUTER_EDGE
        seg[~flat & ~corner] = SEGMENT_WALL
        return g, grad, H, seg
