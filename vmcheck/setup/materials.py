"""Workpiece materials: the Kienzle cutting-force constants a setup names or gives.

The specific cutting force is ``kc = kc11 * h ** -mc`` (N/mm², h the chip thickness in mm); the cutting
force on one edge is ``kc * b * h``. The bundled values are textbook figures for orientation (König and
Klocke, Sandvik's material groups), good enough to estimate tool deflection; give ``kc11`` and ``mc``
in the setup when a supplier's data are at hand.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, NamedTuple

__all__ = ["BUNDLED_MATERIALS", "MATERIAL_SOURCES", "Kienzle", "Material", "bundled_material"]


class Kienzle(NamedTuple):
    kc11_n_mm2: float  # specific cutting force at h = b = 1 mm
    mc: float  # exponent, dimensionless


BUNDLED_MATERIALS: Final[dict[str, Kienzle]] = {
    "S235JR": Kienzle(1780.0, 0.17),
    "C45": Kienzle(2220.0, 0.14),
    "16MnCr5": Kienzle(2100.0, 0.26),
    "42CrMo4": Kienzle(2500.0, 0.26),
    "X5CrNi18-10": Kienzle(2350.0, 0.21),
    "EN-GJL-250": Kienzle(1160.0, 0.26),
    "aluminium": Kienzle(700.0, 0.25),  # wrought alloys such as EN AW-6082, EN AW-5083
    "brass": Kienzle(780.0, 0.18),
}
"""Bundled materials by name; look names up with `bundled_material` (case does not matter)."""

_KIENZLE_TABLE = "Kienzle and Victor (1957), as tabulated in Tabellenbuch Metall and König/Klocke"
MATERIAL_SOURCES: Final[dict[str, str]] = {
    "S235JR": _KIENZLE_TABLE + " (St 37)",
    "C45": _KIENZLE_TABLE + " (Ck 45)",
    "16MnCr5": _KIENZLE_TABLE,
    "42CrMo4": _KIENZLE_TABLE,
    "X5CrNi18-10": "Sandvik Coromant material group M1 (austenitic stainless), kc1 and mc of its catalogue",
    "EN-GJL-250": _KIENZLE_TABLE + " (GG 25, grey cast iron)",
    "aluminium": "Sandvik Coromant material group N1 (wrought aluminium alloys), kc1 and mc of its catalogue",
    "brass": _KIENZLE_TABLE + " (CuZn alloys)",
}
"""Where each bundled material's constants come from (docs/deflection.md lists them)."""


def bundled_material(name: str) -> tuple[str, Kienzle] | None:
    """(canonical name, constants) of the bundled material `name`, or None."""
    for key, value in BUNDLED_MATERIALS.items():
        if key.casefold() == name.casefold():
            return key, value
    return None


@dataclass(frozen=True)
class Material:
    """The workpiece material.

    Attributes:
        name: as written in the setup, or None for a material given only by its constants.
        kc11_n_mm2: specific cutting force kc1.1, N/mm².
        mc: Kienzle exponent.
        bundled: True when the constants came from `BUNDLED_MATERIALS` rather than the setup file.
    """

    name: str | None
    kc11_n_mm2: float
    mc: float
    bundled: bool = False

    def specific_force_n_mm2(self, chip_thickness_mm: float) -> float:
        """kc at chip thickness `chip_thickness_mm` (> 0), N/mm²."""
        return self.kc11_n_mm2 * chip_thickness_mm**-self.mc

    def to_dict(self) -> dict[str, object]:
        """The ``[material]`` table: the name alone for a bundled material, the constants otherwise."""
        d: dict[str, object] = {}
        if self.name is not None:
            d["name"] = self.name
        if not self.bundled:
            d["kc11"] = self.kc11_n_mm2
            d["mc"] = self.mc
        return d
