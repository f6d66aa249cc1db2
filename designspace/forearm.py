"""The cylindrical forearm of the 3D models (docs/model.md, Tissues).

Coordinates: the forearm axis is ``y``; the device sits on top, centred at
``(0, 0, skin_radius_mm)``; ``x`` runs across the forearm. The two bones are parallel to
the axis, centred at ``x = -/+ bone_half_spacing_mm`` and ``z = -bone_depth_mm`` relative
to the axis, so that they lie side by side below the device and symmetric about the plane
``x = 0``. Bone positions are not recorded in the source; they are parameters here.
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass, field
from typing import Literal

from tissuebench.designspace.errors import DesignError, check_name, check_range


@dataclass(frozen=True)
class ForearmGeometry:
    """Concentric skin/adipose/muscle cylinder with two rigid bones.

    Attributes:
        skin_radius_mm: outer radius of the skin, mm.
        adipose_radius_mm: outer radius of the adipose layer, mm.
        muscle_radius_mm: outer radius of the muscle, mm.
        radius_bone_radius_mm: radius of the radius bone (at ``x < 0``), mm.
        ulna_radius_mm: radius of the ulna (at ``x > 0``), mm.
        bone_half_spacing_mm: lateral offset of each bone centre from ``x = 0``, mm.
        bone_depth_mm: depth of the bone centres below the forearm axis, mm.
        length_mm: length of the modelled forearm segment, mm; both muscle ends fixed.
        name: preset name or free label.
    """

    skin_radius_mm: float = 40.9
    adipose_radius_mm: float = 39.3
    muscle_radius_mm: float = 36.2
    radius_bone_radius_mm: float = 6.8
    ulna_radius_mm: float = 7.1
    bone_half_spacing_mm: float = 11.0
    bone_depth_mm: float = 0.0
    length_mm: float = 300.0
    name: str = ""
    kind: Literal["forearm"] = field(default="forearm", init=False)

    def __post_init__(self) -> None:
        check_name("name", self.name)
        rs = check_range("skin_radius_mm", self.skin_radius_mm, 5.0, 200.0, "mm")
        ra = check_range("adipose_radius_mm", self.adipose_radius_mm, 1.0, rs, "mm", high_open=True)
        rm = check_range("muscle_radius_mm", self.muscle_radius_mm, 1.0, ra, "mm", high_open=True)
        rr = check_range("radius_bone_radius_mm", self.radius_bone_radius_mm, 0.5, rm, "mm")
        ru = check_range("ulna_radius_mm", self.ulna_radius_mm, 0.5, rm, "mm")
        s = check_range("bone_half_spacing_mm", self.bone_half_spacing_mm, 0.0, rm, "mm")
        depth = check_range("bone_depth_mm", self.bone_depth_mm, -rm, rm, "mm")
        check_range("length_mm", self.length_mm, 10.0, 2000.0, "mm")
        # Bones must not touch each other and must leave muscle around them (0.5 mm).
        if s - rr < 0.25 or s - ru < 0.25:
            raise DesignError("bone_half_spacing_mm", s, f">= {max(rr, ru) + 0.25:g} mm",
                              "the bones would overlap the mid-plane or each other")
        for name, rb in (("radius_bone_radius_mm", rr), ("ulna_radius_mm", ru)):
            reach = (s * s + depth * depth) ** 0.5 + rb
            if reach > rm - 0.5:
                raise DesignError(name, rb, f"<= {rm - 0.5 - (s * s + depth * depth) ** 0.5:.2f} mm",
                                  "the bone must stay 0.5 mm inside the muscle surface")

    @property
    def bones_symmetric(self) -> bool:
        """Whether the bones mirror each other about ``x = 0`` (quarter model allowed)."""
        return abs(self.radius_bone_radius_mm - self.ulna_radius_mm) < 1e-12

    def mirrored_bones(self) -> ForearmGeometry:
        """This forearm with both bones at their mean radius (mm), mirror images about
        ``x = 0``: the geometry a quarter model of an arm with unequal bones solves
        (``meshing.forearm3d``, ``symmetry="quarter"``). The bones are rigid and lie
        about 30 mm below the skin of the nominal arm; what the mirroring moves:
        docs/validation.md, Forearm symmetry."""
        if self.bones_symmetric:
            return self
        mean = 0.5 * (self.radius_bone_radius_mm + self.ulna_radius_mm)
        return dataclasses.replace(self, radius_bone_radius_mm=mean, ulna_radius_mm=mean)

    @property
    def skin_thickness_mm(self) -> float:
        return self.skin_radius_mm - self.adipose_radius_mm

    @property
    def adipose_thickness_mm(self) -> float:
        return self.adipose_radius_mm - self.muscle_radius_mm
