"""Sheet materials and the sheet a model is cut from (SI units: this is inside ``sim/``).

A small table of nominal values — enough to size a crease's plastic moment and a
panel's mass, not a substitute for the supplier's data sheet:

========== ============ ============== ===============
name       density      yield stress   Young's modulus
========== ============ ============== ===============
steel      7850 kg/m³   250 MPa        200 GPa  (mild steel, S235/A36-like)
stainless  8000 kg/m³   215 MPa        193 GPa  (304 annealed)
aluminium  2700 kg/m³   95 MPa         69 GPa   (5005-H14-like sheet)
card       700 kg/m³    15 MPa         3 GPa    (folding boxboard, order of magnitude)
paper      800 kg/m³    25 MPa         4 GPa    (80 g/m² office paper, order of magnitude)
========== ============ ============== ===============

``aluminum`` is accepted for ``aluminium``.

>>> material("steel").density_kg_m3
7850.0
>>> s = Sheet(thickness_mm=1.0, material=material("steel"))
>>> round(s.plastic_moment_nm(50.0), 3)      # sigma_y t^2 l / 4 = 250e6 * 1e-6 * 0.05 / 4
3.125
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rigidfold.errors import InputError

__all__ = ["Material", "MATERIALS", "material", "Sheet"]


@dataclass(frozen=True)
class Material:
    """Nominal material constants (SI)."""

    name: str
    density_kg_m3: float
    yield_stress_pa: float
    youngs_modulus_pa: float


MATERIALS: dict[str, Material] = {m.name: m for m in (
    Material("steel", 7850.0, 250e6, 200e9),
    Material("stainless", 8000.0, 215e6, 193e9),
    Material("aluminium", 2700.0, 95e6, 69e9),
    Material("card", 700.0, 15e6, 3e9),
    Material("paper", 800.0, 25e6, 4e9),
)}
_ALIASES = {"aluminum": "aluminium", "al": "aluminium", "mild-steel": "steel"}


def material(name: str | Material) -> Material:
    """The material called ``name`` (case-insensitive), or ``name`` itself if given one.

    Raises
    ------
    InputError
        An unknown name; the message lists the known ones.
    """
    if isinstance(name, Material):
        return name
    key = str(name).strip().lower()
    key = _ALIASES.get(key, key)
    if key not in MATERIALS:
        raise InputError(f"unknown material {name!r}: expected one of "
                         f"{', '.join(MATERIALS)}")
    return MATERIALS[key]


@dataclass(frozen=True)
class Sheet:
    """The sheet the panels are cut from.

    Attributes
    ----------
    thickness_mm : float
        Sheet thickness ``t`` in mm (the pattern's unit), > 0.
    material : Material
    bend_width_factor : float
        Width of a crease's bend zone as a multiple of ``t``. The crease's elastic
        rotational stiffness is that of a strip of that width,
        ``k = E I / w = E l t^3 / (12 w)``; with ``w = 4 t`` a steel crease springs back
        elastically by ``M_p / k = 3 sigma_y w / (E t) = 0.86°`` before it yields.
    fold_limit : float
        Largest |fold angle| a crease may reach (radians, in (0, pi]).
    """

    thickness_mm: float
    material: Material
    bend_width_factor: float = 4.0
    fold_limit: float = math.pi

    def __post_init__(self) -> None:
        t = self.thickness_mm
        if not (isinstance(t, (int, float)) and math.isfinite(t) and t > 0.0):
            raise InputError(f"thickness must be a finite length > 0 mm, got {t!r}")
        if not (math.isfinite(self.bend_width_factor) and self.bend_width_factor > 0.0):
            raise InputError(f"bend_width_factor must be > 0, got {self.bend_width_factor}")
        if not 0.0 < self.fold_limit <= math.pi:
            raise InputError(f"fold_limit must lie in (0, pi], got {self.fold_limit}")
        object.__setattr__(self, "material", material(self.material))

    @property
    def thickness_m(self) -> float:
        return self.thickness_mm * 1e-3

    def plastic_moment_nm(self, length_mm: float) -> float:
        """Fully plastic moment ``M_p = sigma_y t^2 l / 4`` (N·m) of a crease of length
        ``length_mm`` (rectangular section ``l × t``; the elastic limit is ``t^2 l / 6``)."""
        return self.material.yield_stress_pa * self.thickness_m ** 2 * length_mm * 1e-3 / 4.0

    def crease_stiffness_nm_rad(self, length_mm: float) -> float:
        """Elastic rotational stiffness ``k = E l t^3 / (12 w)``, ``w = bend_width_factor t``
        (N·m/rad)."""
        t = self.thickness_m
        return (self.material.youngs_modulus_pa * length_mm * 1e-3 * t ** 3
                / (12.0 * self.bend_width_factor * t))
