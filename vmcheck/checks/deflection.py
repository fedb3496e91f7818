"""Tool deflection and machine stiffness: where the cutting force puts the tool centre point.

The paper's model (its eq. 4): the tool is a cantilever clamped at the holder face, loaded at the tip,

    u(x) = F l³ / (6 E I) · [2 − 3x/l + (x/l)³],    u(0) = F l³ / (3 E I)

with x measured up from the tip, l the stick-out, E the tool material's Young's modulus and I = π d_eff⁴ / 64
for an effective diameter of the fluted section (`EFFECTIVE_DIAMETER` × d: the flutes take material out of
the core). The machine is a spring per linear axis (`stiffness_n_um` in the machine file), in series with
the tool, so the displacements add. The tool centre point is displaced by tool + machine, and the as-cut
part is the stock cut by the path translated by that displacement segment by segment (a pure translation,
as in the paper: the tool's tilt under load is not modelled).

What comes out: `Deflection` (per segment forces and displacements, the report figures), the as-cut
stock's difference from the nominal cut, and `deflection` findings where the as-cut part leaves the
tolerance the nominal cut kept.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from vmcheck.checks.cutting_force import Engagement
from vmcheck.machine.model import MachineModel
from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.setup import Setup
from vmcheck.types import Finding, FindingKind, Severity

__all__ = [
    "EFFECTIVE_DIAMETER",
    "Deflection",
    "cantilever_mm",
    "deflection_findings",
    "displacements",
    "machine_compliance_mm_n",
    "nominal_difference",
    "tool_compliance_mm_n",
]

F64 = npt.NDArray[np.float64]

EFFECTIVE_DIAMETER = 0.8
"""d_eff / d of a fluted end mill (Kops and Vo 1990 find 0.8 d for two- to four-flute cutters)."""


def cantilever_mm(
    force_n: float, length_mm: float, e_gpa: float, inertia_mm4: float, x_mm: float = 0.0
) -> float:
    """Deflection (mm) at height `x_mm` above the tip of a cantilever of length `length_mm` with `force_n`
    at its tip: ``F l³ / (6 E I) · [2 − 3x/l + (x/l)³]``."""
    e = e_gpa * 1e3  # N/mm²
    s = x_mm / length_mm
    return force_n * length_mm**3 / (6.0 * e * inertia_mm4) * (2.0 - 3.0 * s + s**3)


def tool_compliance_mm_n(diameter_mm: float, length_mm: float, e_gpa: float) -> float:
    """Tip compliance of the tool, mm/N: ``l³ / (3 E I)`` with I of the effective flute diameter."""
    d = EFFECTIVE_DIAMETER * diameter_mm
    inertia = math.pi * d**4 / 64.0
    return length_mm**3 / (3.0 * e_gpa * 1e3 * inertia)


def machine_compliance_mm_n(machine: MachineModel) -> F64:
    """(3,) compliance of the X, Y and Z axes at the tool, mm/N (0 for an axis the machine lacks)."""
    out = np.zeros(3)
    for k, axis in enumerate("XYZ"):
        if axis in machine.axes:
            out[k] = 1.0 / (float(machine.stiffness_n_um[machine.axis_index(axis)]) * 1e3)
    return out


@dataclass(frozen=True)
class Deflection:
    """Forces and displacements per segment (mm and N, (S, 3) in the WCS) and their report figures."""

    engagement: Engagement
    tool_mm: F64
    machine_mm: F64

    @property
    def total_mm(self) -> F64:
        return self.tool_mm + self.machine_mm

    def displaced(self, path: ToolPath) -> ToolPath:
        """`path` with every segment translated by its total displacement (arcs about a moved centre)."""
        d = self.total_mm
        return replace(path, start=path.start + d, end=path.end + d, arc_centre=path.arc_centre + d)

    def summary(self) -> dict[str, float]:
        """The report's ``deflection`` object: largest force (N) and displacements (µm)."""

        def peak(a: F64) -> float:
            return float(np.linalg.norm(a, axis=1).max()) if a.shape[0] else 0.0

        return {
            "max_force_n": peak(self.engagement.force_n),
            "max_tool_um": peak(self.tool_mm) * 1e3,
            "max_machine_um": peak(self.machine_mm) * 1e3,
            "max_total_um": peak(self.total_mm) * 1e3,
        }


def displacements(path: ToolPath, engagement: Engagement, setup: Setup) -> Deflection:
    """Tool (cantilever, in XY: the force has no axial part) and machine (springs) displacement of every
    segment under `engagement.force_n`, in the force's direction."""
    s = len(path)
    comp = np.zeros(max(len(path.tools), 1))
    for i, shape in enumerate(path.tools):
        tool = setup.tools.get(shape.key) if shape is not None else None
        if tool is not None:
            comp[i] = tool_compliance_mm_n(tool.diameter_mm, tool.length_mm, tool.young_modulus_gpa)
    f = engagement.force_n
    c = np.where(path.tool >= 0, comp[np.clip(path.tool, 0, comp.shape[0] - 1)], 0.0) if s else np.zeros(0)
    tool_mm = f * c[:, None]
    tool_mm[:, 2] = 0.0
    machine_mm = f * machine_compliance_mm_n(setup.machine)[None, :]
    return Deflection(engagement, tool_mm, machine_mm)


def nominal_difference(as_cut: StockGrid, nominal: StockGrid) -> dict[str, float]:
    """Largest vertical difference of the as-cut stock from the nominal cut, mm: deeper and shallower."""
    diff = np.asarray(as_cut.top, np.float64) - np.asarray(nominal.top, np.float64)
    finite = diff[np.isfinite(diff)]
    deeper = float(max(0.0, -finite.min())) if finite.size else 0.0
    shallower = float(max(0.0, finite.max())) if finite.size else 0.0
    return {"max_deeper_than_nominal_mm": deeper, "max_shallower_than_nominal_mm": shallower}


def deflection_findings(
    as_cut: tuple[Finding, ...], nominal: tuple[Finding, ...], deflection: Deflection, path: ToolPath
) -> list[Finding]:
    """`deflection` findings: the as-cut part's gouges and leftovers the nominal cut does not have (or
    has shallower), each with its line, its depth and the displacement the line's segments saw."""
    worst: dict[tuple[str, str, int], float] = {}
    for f in nominal:
        key = (str(f.kind), f.file, f.line)
        worst[key] = max(worst.get(key, 0.0), f.depth_mm or 0.0)
    total_um = np.linalg.norm(deflection.total_mm, axis=1) * 1e3
    deepest: dict[tuple[str, str, int], Finding] = {}  # one finding per kind and line: its deepest region
    for f in as_cut:
        key = (str(f.kind), f.file, f.line)
        if key not in deepest or (f.depth_mm or 0.0) > (deepest[key].depth_mm or 0.0):
            deepest[key] = f
    out: list[Finding] = []
    for key, f in deepest.items():
        depth = f.depth_mm or 0.0
        before = worst.get(key, 0.0)
        if depth <= before + 1e-3:
            continue
        if f.line <= 0 and f.position is not None:
            # material left where no line cut: name the loaded segment passing closest to it
            k = _nearest_loaded_segment(path, deflection, f.position)
            if k >= 0:
                fi = int(path.file[k])
                name = path.files[fi] if 0 <= fi < len(path.files) else ""
                f = replace(f, line=int(path.line[k]), file=name)
        on_line = total_um[path.line == f.line] if f.line > 0 else total_um
        disp = float(on_line.max()) if on_line.size else 0.0
        what = "too deep" if f.kind == FindingKind.GOUGE else "material left"
        out.append(
            replace(
                f,
                kind=FindingKind.DEFLECTION,
                severity=Severity.ERROR,
                message=(
                    f"under cutting force the part comes out {depth:.3f} mm {what} "
                    f"(nominal {before:.3f} mm; tool centre point displaced up to {disp:.1f} µm)"
                ),
            )
        )
    return out


def _nearest_loaded_segment(path: ToolPath, deflection: Deflection, point: tuple[float, float, float]) -> int:
    """Index of the segment with a cutting force whose XY chord passes closest to `point`, −1 if none."""
    loaded = np.flatnonzero(np.linalg.norm(deflection.engagement.force_n, axis=1) > 0)
    if loaded.size == 0:
        return -1
    a, b = path.start[loaded, :2], path.end[loaded, :2]
    p = np.asarray(point[:2], dtype=np.float64)
    e = b - a
    l2 = np.maximum((e * e).sum(1), 1e-300)
    t = np.clip(((p - a) * e).sum(1) / l2, 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * e - p, axis=1)
    return int(loaded[int(np.argmin(d))])
