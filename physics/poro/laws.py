"""The solid and fluid laws of a porohyperelastic region: effective stress, permeability.

Effective stress. The solid skeleton carries the Terzaghi effective stress; the total
Cauchy stress is ``sigma = sigma_eff - p I``, in the reference configuration
``P = P_eff - p J F^-T``. Any law of :mod:`physics.solver.materials` is an effective
stress: a region takes it through the :class:`EffectiveStress` protocol, a callable of the
deformation gradients, the reference points, the law's history and the time step. The
elastic laws keep no history; a history-dependent law (e.g. a Prony series on the shear
response) keeps ``history_size`` floats per quadrature point, which the time stepper
stores at every converged step and hands back at the next.

Permeability. Darcy's law with the permeability from the hydraulic conductivity,
``k = K / gamma_w`` (:func:`permeability`): ``K`` in m/s, ``gamma_w`` = 9820 N/m^3 the
specific weight of water, ``k`` in mm^4/(N s) (mm/s over N/mm^3). Constant by default;
:class:`HolmesMow` makes it depend on the volume ratio ``J`` through the porosity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, Union, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tissuebench.designspace.errors import DesignError, check_range
from tissuebench.designspace.tissue import Layer
from tissuebench.physics.solver.materials import DEFAULT_SMOOTHING, c10_d1, fibres, neo_hookean
from tissuebench.physics.solver.viscoelastic import prony_neo_hookean

Array = NDArray[np.float64]
Directions = Union[ArrayLike, Callable[[Array], ArrayLike]]

GAMMA_W_N_PER_MM3 = 9.82e-6
"""Specific weight of water, 9820 N/m^3, in N/mm^3."""


def permeability(conductivity_m_per_s: float) -> float:
    """Darcy permeability ``k = K / gamma_w`` (mm^4/(N s)) from the hydraulic conductivity
    ``K`` (m/s): skin 1e-6 m/s -> 101.8, muscle 1e-7 m/s -> 10.18 mm^4/(N s)."""
    K = check_range("conductivity_m_per_s", conductivity_m_per_s, 0.0, 1.0, "m/s",
                    low_open=True)
    return K * 1e3 / GAMMA_W_N_PER_MM3


def porosity(void_ratio: float) -> float:
    """Reference porosity ``n0 = e / (1 + e)`` (fluid volume fraction, -) of a void ratio
    ``e`` (-): skin 0.86 -> 0.462, muscle 0.13 -> 0.115."""
    e = check_range("void_ratio", void_ratio, 0.0, 100.0, low_open=True)
    return e / (1.0 + e)


@runtime_checkable
class EffectiveStress(Protocol):
    """A solid law as the effective stress of a region (module docstring).

    ``law(F, x, history, dt_s) -> (P, A, new_history)``: ``F`` (-) ``(n, 3, 3)`` at ``n``
    points, ``x`` their reference coordinates (mm, ``(dim, n)``), ``history`` the law's
    state at the last converged step ``(n, history_size)`` and ``dt_s`` the step (s, 0 for
    an instantaneous step). Returns the first Piola-Kirchhoff stress ``P`` (MPa,
    ``(n, 3, 3)``), its consistent tangent ``dP/dF`` at that history (MPa,
    ``(n, 3, 3, 3, 3)``) and the history the step ends with. Components in (x, y, z), or
    (r, z, theta) in axisymmetry, as in :mod:`physics.solver.materials`. ``describe()``:
    the law's parameters as JSON-able values (what a checkpoint is keyed on).
    """

    @property
    def history_size(self) -> int: ...

    def __call__(self, F: Array, x: Array, history: Array, dt_s: float
                 ) -> tuple[Array, Array, Array]: ...

    def describe(self) -> dict[str, Any]: ...


@dataclass(frozen=True)
class NeoHookean:
    """The project's compressible neo-Hookean law (:func:`materials.neo_hookean`), with
    tension-only fibres (:func:`materials.fibres`) where ``eps0`` is set.

    Attributes:
        E_MPa: small-strain Young's modulus, MPa.
        nu: small-strain Poisson's ratio (-), in (-1, 0.5).
        eps0: fibre toe-limit strain (-), None for no fibres.
        E_f_MPa: fibril network modulus, MPa (used with ``eps0``).
        fibre_directions: unit reference directions (-), broadcastable to
            ``(n, nfib, 3)``, or a callable of the reference points ``x`` (mm, ``(3, n)``
            in 3D) returning them (e.g. ``physics.body.forearm_fibres``); needed with
            ``eps0``.
        smoothing: width of the fibre ramp smoothing band (-, a strain).
    """

    E_MPa: float
    nu: float
    eps0: float | None = None
    E_f_MPa: float = 0.0
    fibre_directions: Directions | None = field(default=None, compare=False)
    smoothing: float = DEFAULT_SMOOTHING
    history_size: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        check_range("E_MPa", self.E_MPa, 0.0, 1e5, "MPa", low_open=True)
        check_range("nu", self.nu, -1.0, 0.5, low_open=True, high_open=True)
        if self.eps0 is not None:
            check_range("eps0", self.eps0, 0.0, 1.0, high_open=True)
            check_range("E_f_MPa", self.E_f_MPa, 0.0, 1e6, "MPa")
            if self.fibre_directions is None:
                raise DesignError("fibre_directions", None, "unit vectors or a callable of "
                                  "the reference points, where eps0 is set")

    def __call__(self, F: Array, x: Array, history: Array, dt_s: float
                 ) -> tuple[Array, Array, Array]:
        C10, D1 = c10_d1(self.E_MPa, self.nu)
        _, P, A = neo_hookean(F, C10, D1)
        if self.eps0 is not None and self.E_f_MPa > 0.0:
            d = self.fibre_directions
            dirs = np.asarray(d(x) if callable(d) else d, dtype=float)
            _, Pf, Af = fibres(F, dirs, self.eps0, self.E_f_MPa, self.smoothing)
            P, A = P + Pf, A + Af
        return P, A, history

    def describe(self) -> dict[str, Any]:
        d = self.fibre_directions
        dirs: Any = (getattr(d, "__qualname__", repr(d)) if callable(d) else
                     None if d is None else np.asarray(d, dtype=float).tolist())
        return {"law": "neo-Hookean", "E_MPa": self.E_MPa, "nu": self.nu, "eps0": self.eps0,
                "E_f_MPa": self.E_f_MPa, "fibre_directions": dirs,
                "smoothing": self.smoothing}

    @classmethod
    def of_layer(cls, layer: Layer, fibre_directions: Directions | None = None,
                 smoothing: float = DEFAULT_SMOOTHING) -> NeoHookean:
        """The law of a tissue layer (``designspace.tissue.Layer``): its E, nu and, where
        it has them (``eps0`` set) and ``fibre_directions`` are given, its fibres."""
        with_fibres = layer.eps0 is not None
        return cls(layer.E_MPa, layer.nu, layer.eps0 if with_fibres else None,
                   layer.E_f_MPa if with_fibres else 0.0,
                   fibre_directions if with_fibres else None, smoothing)


@dataclass(frozen=True)
class ViscoNeoHookean:
    """The viscohyperelastic law (:func:`physics.solver.viscoelastic.prony_neo_hookean`:
    neo-Hookean with a one-term Prony series on the shear) as an effective stress.

    History per point: ``Q_n`` and ``S_iso_n`` (MPa) flattened, 18 floats
    (``viscoelastic.HISTORY_SHAPE``); zeros is the unstrained state at rest. The tangent
    is the law's algorithmic one at the step's fixed history.

    Attributes:
        E_MPa: instantaneous small-strain Young's modulus, MPa.
        nu: instantaneous small-strain Poisson's ratio (-), in (-1, 0.5).
        g1: relaxing fraction of the instantaneous shear modulus (-), in [0, 1).
        tau_s: relaxation time, s, > 0.
    """

    E_MPa: float
    nu: float
    g1: float
    tau_s: float
    history_size: int = field(default=18, init=False)

    def __post_init__(self) -> None:
        check_range("E_MPa", self.E_MPa, 0.0, 1e5, "MPa", low_open=True)
        check_range("nu", self.nu, -1.0, 0.5, low_open=True, high_open=True)
        check_range("g1", self.g1, 0.0, 1.0, high_open=True)
        check_range("tau_s", self.tau_s, 0.0, 1e12, "s", low_open=True)

    def __call__(self, F: Array, x: Array, history: Array, dt_s: float
                 ) -> tuple[Array, Array, Array]:
        C10, D1 = c10_d1(self.E_MPa, self.nu)
        h = np.asarray(history, dtype=float).reshape(-1, 2, 3, 3)
        _, P, A, new = prony_neo_hookean(F, C10, D1, self.g1, self.tau_s, dt_s, h)
        return P, A, new.reshape(h.shape[0], 18)

    def describe(self) -> dict[str, Any]:
        return {"law": "prony-neo-Hookean", "E_MPa": self.E_MPa, "nu": self.nu,
                "g1": self.g1, "tau_s": self.tau_s}


@dataclass(frozen=True)
class HolmesMow:
    """Deformation-dependent permeability (Holmes and Mow 1990)::

        k(J) = k0 ((J - phi_s) / (1 - phi_s))^kappa exp(M (J^2 - 1) / 2)

    with ``phi_s = 1 - n0`` the solid volume fraction of the reference state (from the
    void ratio). ``k -> 0`` as the pores close (``J -> phi_s``); ``kappa = M = 0`` is the
    constant permeability.

    Attributes:
        kappa: exponent of the porosity term (-), >= 0.
        M: exponent of the exponential stiffening (-), >= 0.
    """

    kappa: float
    M: float

    def __post_init__(self) -> None:
        check_range("kappa", self.kappa, 0.0, 50.0)
        check_range("M", self.M, 0.0, 50.0)

    def factor(self, J: Array, solid_fraction: float) -> tuple[Array, Array]:
        """``k / k0`` (-) and its derivative in ``J`` at volume ratios ``J`` (-)."""
        phi = float(solid_fraction)
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = (J - phi) / (1.0 - phi)
            f = np.where(ratio > 0.0, np.abs(ratio) ** self.kappa, np.nan) * np.exp(
                0.5 * self.M * (J * J - 1.0))
            df = f * (self.kappa / (J - phi) + self.M * J)
        return f, df


@dataclass(frozen=True)
class Region:
    """The material of one subdomain of a porohyperelastic body.

    Attributes:
        law: the effective stress (:class:`EffectiveStress`), e.g. :class:`NeoHookean`.
        conductivity_m_per_s: hydraulic conductivity ``K`` (m/s); None: the region is
            not porous (a solid without pore pressure, impermeable to its neighbours).
        void_ratio: ``e`` (-) of a porous region: its porosity ``n0 = e / (1 + e)`` turns
            the Darcy flux into the fluid's velocity and sets the solid fraction of
            :class:`HolmesMow`.
        holmes_mow: deformation-dependent permeability; None: constant.
    """

    law: EffectiveStress
    conductivity_m_per_s: float | None = None
    void_ratio: float | None = None
    holmes_mow: HolmesMow | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.law, EffectiveStress):
            raise DesignError("law", self.law, "an effective stress law (physics.poro.laws)")
        if self.conductivity_m_per_s is not None:
            permeability(self.conductivity_m_per_s)
            if self.void_ratio is None:
                raise DesignError("void_ratio", None, "a positive number for a porous region")
            porosity(self.void_ratio)
        elif self.holmes_mow is not None:
            raise DesignError("holmes_mow", self.holmes_mow, "None for a region that is not "
                              "porous")

    @property
    def porous(self) -> bool:
        return self.conductivity_m_per_s is not None

    @property
    def permeability_mm4_per_Ns(self) -> float:
        """Reference permeability ``k0`` (mm^4/(N s)); 0 where not porous."""
        return 0.0 if self.conductivity_m_per_s is None else permeability(
            self.conductivity_m_per_s)

    @property
    def porosity(self) -> float:
        """Reference porosity ``n0`` (-); 0 where not porous."""
        return 0.0 if self.void_ratio is None else porosity(self.void_ratio)

    def permeability_of(self, J: Array) -> tuple[Array, Array]:
        """``k`` (mm^4/(N s)) and ``dk/dJ`` at volume ratios ``J`` (-)."""
        k0 = self.permeability_mm4_per_Ns
        if self.holmes_mow is None:
            return np.full_like(J, k0), np.zeros_like(J)
        f, df = self.holmes_mow.factor(J, 1.0 - self.porosity)
        return k0 * f, k0 * df

    def describe(self) -> dict[str, Any]:
        hm = self.holmes_mow
        return {"law": self.law.describe(), "K_m_per_s": self.conductivity_m_per_s,
                "void_ratio": self.void_ratio,
                "holmes_mow": None if hm is None else [hm.kappa, hm.M]}


def consolidation_coefficient(E_MPa: float, nu: float, k_mm4_per_Ns: float) -> float:
    """Small-strain consolidation coefficient ``c = k M`` (mm^2/s) of a porous solid with
    incompressible constituents: ``M = E (1 - nu) / ((1 + nu) (1 - 2 nu))`` its
    constrained (oedometric) modulus (MPa), ``k`` its permeability (mm^4/(N s))."""
    M = E_MPa * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return k_mm4_per_Ns * M
