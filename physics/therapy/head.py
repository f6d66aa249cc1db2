"""The moving suction head: its rim contact and its suction load, translated along the arm.

Both are those of the suction model, shifted by the head's position ``y_head(t)``:

- the rim (:class:`physics.suction.rim.RimGap`, the saddle of the head's fit cylinder with
  rounded edges) as the gap ``g(x - y_head e_y, descent(t))``, enforced by the frictionless
  penalty contact of :class:`physics.solver.contact.RigidContact` on the skin-surface
  facets along the travel path;
- the spherical-cap pressure (:func:`physics.suction.load.cap_profile`), per unit
  reference area along the fixed normal ``+z``, at ``rho`` of the reference point
  relative to the head's centre.

They enter the time stepping through the poro stepper's ``extra(t, u)`` hook
(:mod:`physics.poro.conditions`): at every residual the contact forces and the load
``-p(t) f(y_head(t))`` are evaluated at the step's end time. The load is dead within a
step (it does not depend on ``u``: no tangent), but moves with ``t``: its vector is
re-assembled for each new ``t`` (a sparse product on fixed quadrature points).

Shortcuts (stated): a pure penalty (no augmented-Lagrangian updates: the poro stepper's
Newton has no multiplier loop), so the rim penetrates by ``pressure / eps`` (``eps =
penalty_factor E_skin / h_fine``, the factor 100 times the suction model's starting one;
the penetration measured: docs/validation.md, Therapy model: rim penetration); the load
acts on the reference area along a fixed normal, as in the suction model.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from skfem import FacetBasis

from tissuebench.physics.solver.contact import RigidContact
from tissuebench.physics.suction.load import cap_profile
from tissuebench.physics.suction.rim import RimGap

Array = np.ndarray


class MovingHead:
    """The head's contact and load as an ``extra(t, u)`` term (module docstring).

    Args:
        contact_basis: vector P2 ``FacetBasis`` on the candidate rim facets (skin surface
            along the travel path).
        load_basis: vector P2 ``FacetBasis`` on the facets the aperture may cover.
        rim: the rim geometry, centred at ``y = 0``.
        penalty_MPa_per_mm: contact penalty, MPa/mm.
        y_head_mm, pressure_MPa, descent_mm: the head's position (mm), the pressure (MPa)
            and the rim's descent (mm, negative: lifted) as functions of the time (s).
        cap_height: normalised cap height of the profile (1: hemisphere).
        smoothing_MPa: contact ramp smoothing (``RigidContact``), MPa.
    """

    def __init__(self, contact_basis: FacetBasis, load_basis: FacetBasis, rim: RimGap,
                 penalty_MPa_per_mm: float, y_head_mm: Callable[[float], float],
                 pressure_MPa: Callable[[float], float], descent_mm: Callable[[float], float],
                 cap_height: float = 1.0, smoothing_MPa: float = 1e-4) -> None:
        self.rim, self.cap_height = rim, cap_height
        self.y_head_mm, self.pressure_MPa, self.descent_mm = y_head_mm, pressure_MPa, descent_mm
        self.contact = RigidContact(contact_basis, False, penalty_MPa_per_mm, smoothing_MPa)
        x = np.asarray(load_basis.global_coordinates())  # (3, nf, nq)
        self._Xload = x.reshape(3, -1)
        w = np.asarray(load_basis.dx).reshape(-1)
        rows, cols, vals = [], [], []
        dofs = np.asarray(load_basis.element_dofs)
        nf, nq = x.shape[1], x.shape[2]
        point = np.arange(nf * nq).reshape(nf, nq)
        for i, phi in enumerate(load_basis.basis):
            vz = np.asarray(phi[0])[2]
            nz = vz != 0.0
            if np.any(nz):
                rows.append(np.broadcast_to(dofs[i][:, None], (nf, nq))[nz])
                cols.append(point[nz])
                vals.append((vz * w.reshape(nf, nq))[nz])
        # Nodal z-forces (N) of a traction field (MPa) given at the load points.
        self._Mz = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows),
                                                         np.concatenate(cols))),
                                 shape=(int(load_basis.N), nf * nq))
        self._memo: tuple[float, Array] | None = None

    def gap_fn(self, t: float):  # type: ignore[no-untyped-def]
        """The rim's gap function at ``t`` (s): points (N, 3) -> (gap, normal, Hessian,
        segment), the rim translated to ``y_head(t)`` and lowered by ``descent(t)``."""
        shift = np.array([0.0, self.y_head_mm(t), 0.0])
        d = self.descent_mm(t)
        return lambda x: self.rim.gap(np.asarray(x) - shift, d)

    def unit_load(self, y_head: float) -> Array:
        """Nodal forces (N per MPa) of a unit suction pressure with the head at
        ``y_head`` (mm): the cap profile along ``+z`` per reference area."""
        a, b = self.rim.semi_major_mm, self.rim.semi_minor_mm
        X = self._Xload
        rho = np.sqrt((X[0] / b) ** 2 + ((X[1] - y_head) / a) ** 2)
        return np.asarray(self._Mz @ cap_profile(rho, self.cap_height))

    def load(self, t: float) -> Array:
        """The suction load's nodal forces at ``t`` (s), N (kept for the last ``t``)."""
        if self._memo is None or self._memo[0] != t:
            self._memo = (t, self.pressure_MPa(t) * self.unit_load(self.y_head_mm(t)))
        return self._memo[1]

    def __call__(self, t: float, u: Array) -> tuple[Array, sp.csr_matrix]:
        """``extra(t, u)``: forces on the displacement residual (N; the contact's minus
        the suction load) and their tangent (N/mm, the contact's)."""
        c = self.contact.evaluate(u, self.gap_fn(t), True)
        assert c.tangent is not None
        return c.residual - self.load(t), c.tangent

    def contact_state(self, t: float, u: Array):  # type: ignore[no-untyped-def]
        """The contact quantities (:class:`physics.solver.contact.ContactState`) at ``t``."""
        return self.contact.evaluate(u, self.gap_fn(t), False)
