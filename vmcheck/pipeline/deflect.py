"""`verify --deflection`: the part as it comes out under cutting forces, beside the nominal cut.

Forces come from the engagement with the stock as the path cuts it (`vmcheck.checks.cutting_force`), the
displacements from the tool's cantilever and the machine's springs (`vmcheck.checks.deflection`); a second
heightfield remover then cuts the displaced path from the same raw stock. The as-cut part is compared with
the nominal cut and, with a target, with the target: its gouges and leftovers that the nominal cut does not
have become `deflection` findings.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import trimesh

from vmcheck.checks.cutting_force import cutting_forces
from vmcheck.checks.deflection import Deflection, deflection_findings, displacements, nominal_difference
from vmcheck.checks.deviation import DeviationResult, compare
from vmcheck.errors import UsageError
from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.removal.heightfield import HeightfieldRemover
from vmcheck.setup import Setup
from vmcheck.types import Finding

__all__ = ["AsCut", "as_cut"]


@dataclass(frozen=True)
class AsCut:
    """The deflected run: displacements, the as-cut stock, its deviation and findings, report figures."""

    deflection: Deflection
    grid: StockGrid
    deviation: DeviationResult | None
    findings: list[Finding] = field(default_factory=list)
    figures: dict[str, float] = field(default_factory=dict)


def as_cut(
    path: ToolPath,
    setup: Setup,
    nominal: StockGrid,
    *,
    resolution_mm: float,
    mesh: trimesh.Trimesh | None = None,
    nominal_deviation: DeviationResult | None = None,
    gouge_tol_mm: float = 0.05,
    leftover_tol_mm: float = 0.05,
) -> AsCut:
    """Cut `path` displaced by its cutting forces from the setup's raw stock; compare with `nominal`
    (the stock the undisplaced path left) and, given `mesh`, with the target.

    Raises:
        UsageError: when the setup has no stock or no ``[material]`` (the force needs kc1.1 and mc).
    """
    if setup.stock is None:
        raise UsageError("--deflection needs a [stock] in the setup: forces come from the material cut")
    if setup.material is None:
        raise UsageError(
            '--deflection needs [material] in the setup: name = "C45" (a bundled material) or kc11 and mc'
        )
    hf = HeightfieldRemover(setup.stock, resolution_mm=resolution_mm)
    engagement = cutting_forces(path, hf.stock_grid(), setup, setup.material)
    defl = displacements(path, engagement, setup)
    hf.cut(defl.displaced(path))
    grid = hf.stock_grid(copy=False)
    figures = {**defl.summary(), **nominal_difference(grid, nominal)}
    deviation = None
    findings: list[Finding] = []
    if mesh is not None:
        deviation = compare(
            grid, mesh, gouge_tol_mm=gouge_tol_mm, leftover_tol_mm=leftover_tol_mm, files=path.files
        )
        before = nominal_deviation.findings if nominal_deviation is not None else ()
        findings = deflection_findings(deviation.findings, before, defl, path)
        figures["as_cut_max_gouge_mm"] = deviation.max_gouge_mm
        figures["as_cut_max_leftover_mm"] = deviation.max_leftover_mm
    return AsCut(defl, grid, deviation, findings, figures)
