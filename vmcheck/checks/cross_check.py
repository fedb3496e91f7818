"""Cross-check of the two removers: where the heightfield and the exact solid disagree about the stock.

Both engines cut the same path with the same cutters; the exact solid is sampled on the heightfield's
cells (the first surface a vertical ray from above meets at each cell centre; no hit: the stock floor).

The bound. The heightfield stamps every segment exactly at each cell centre (`hf_kernels`): its top is
the true lower envelope of the sweeps there, to float32 rounding. The exact solid's surface lies within
`facet_tol_mm` (polygonised cutter) plus `chord_tol_mm` (arc chords, merged runs) of the true one, normal
to the surface. On a slope of angle α a normal error e is a vertical error e / cos α, which grows without
limit at a wall; but it moves the wall sideways by at most e, less than a cell, so the exact top at a cell
centre always lies between the lowest and highest heightfield top of that cell's 3 × 3 neighbourhood,
widened by e. That is the heightfield's resolution bound: it knows the surface at the cell centres and
nowhere between. A cell is a disagreement when the sampled exact top leaves that range by more than

    bound = facet_tol_mm + chord_tol_mm + 1e-4 mm (float32 rounding of the tops, and the 1e-5·r
            interpolation of the heightfield's sampled ball and bull profiles)

— an undercut the heightfield cannot represent (it lowers a whole column where a side entry leaves
material above the flutes), or a real fault of one engine. Disagreeing cells are grouped into 8-connected
regions, one warning finding each, at the cell of the largest difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import ndimage  # type: ignore[import-untyped]  # no stubs installed; scipy ships none

from vmcheck.removal.base import StockGrid
from vmcheck.types import Finding, FindingKind, Severity

__all__ = ["FLOAT_SLACK_MM", "CrossCheckResult", "cross_check", "disagreement_bound"]

F32 = npt.NDArray[np.float32]

FLOAT_SLACK_MM = 1e-4
_EIGHT = np.ones((3, 3), dtype=bool)


def disagreement_bound(facet_tol_mm: float, chord_tol_mm: float) -> float:
    """The largest difference (beyond the 3 × 3 range) the two engines may show without a fault, mm."""
    return float(facet_tol_mm + chord_tol_mm + FLOAT_SLACK_MM)


@dataclass(frozen=True)
class CrossCheckResult:
    """The disagreement findings, the largest difference beyond the neighbourhood range (mm), the bound
    used, and the cells compared."""

    findings: tuple[Finding, ...]
    max_disagreement_mm: float
    bound_mm: float
    cells_compared: int
    heightfield_volume_mm3: float
    exact_volume_mm3: float


def _neighbourhood_range(top: F32) -> tuple[F32, F32]:
    filled_lo = np.where(np.isfinite(top), top, np.inf).astype(np.float32)
    filled_hi = np.where(np.isfinite(top), top, -np.inf).astype(np.float32)
    lo = ndimage.minimum_filter(filled_lo, size=3, mode="nearest")
    hi = ndimage.maximum_filter(filled_hi, size=3, mode="nearest")
    return lo, hi


def cross_check(
    heightfield: StockGrid,
    exact_top: F32,
    *,
    bound_mm: float,
    exact_volume_mm3: float = float("nan"),
    files: tuple[str, ...] = (),
) -> CrossCheckResult:
    """Compare the heightfield grid with the exact solid's tops sampled on its cells ((ny, nx), NaN: none).

    Returns one `remover_disagreement` finding (severity warning) per region of disagreeing cells.
    """
    top = heightfield.top
    floor = heightfield.floor
    inside = np.isfinite(top) & np.isfinite(floor)
    exact = np.where(np.isfinite(exact_top), exact_top, floor).astype(np.float32)
    exact = np.fmax(exact, floor)
    lo, hi = _neighbourhood_range(np.where(inside, top, np.nan).astype(np.float32))
    excess = np.where(
        inside, np.maximum(exact - hi, lo - exact), np.float32(-np.inf)
    ).astype(np.float64)
    bad = inside & (excess > bound_mm)
    cell = heightfield.cell_mm
    hf_volume = float(np.nansum(np.where(inside, top - floor, 0.0)) * cell * cell)
    findings: list[Finding] = []
    labels, n = ndimage.label(bad, structure=_EIGHT)
    xs, ys = heightfield.cell_centres()
    if n:
        flat = labels.ravel()
        order = np.argsort(flat, kind="stable")
        starts = np.searchsorted(flat[order], np.arange(1, n + 1))
        ends = np.append(starts[1:], flat.size)
        counts = np.bincount(flat, minlength=n + 1)
        dz = (exact - top).astype(np.float64).ravel()
        vols = np.bincount(flat, weights=np.abs(np.nan_to_num(dz)), minlength=n + 1) * cell * cell
        ex = excess.ravel()
        for r in range(n):
            idx = order[starts[r] : ends[r]]
            # the largest difference; among cells within 1 µm of it (a flat undercut's whole slot), the
            # one nearest the region's centre, which says where the region is
            near = idx[ex[idx] >= ex[idx].max() - 1e-3]
            jj, ii = np.divmod(near, top.shape[1])
            cj, ci = np.divmod(idx, top.shape[1])
            d2 = (jj - cj.mean()) ** 2 + (ii - ci.mean()) ** 2
            k = int(near[np.argmin(d2)])
            j, i = divmod(k, top.shape[1])
            line = int(heightfield.line[j, i])
            fi = int(heightfield.file[j, i])
            x, y, zt, ze = float(xs[i]), float(ys[j]), float(top[j, i]), float(exact[j, i])
            side = "keeps material above" if ze > zt else "has cut below"
            findings.append(
                Finding(
                    kind=FindingKind.REMOVER_DISAGREEMENT,
                    severity=Severity.WARNING,
                    message=(
                        f"the exact solid {side} the heightfield at X{x:.3f} Y{y:.3f}: top Z{ze:.3f} against "
                        f"Z{zt:.3f} ({abs(ze - zt):.3f} mm; {counts[r + 1] * cell * cell:.2f} mm², "
                        f"{vols[r + 1]:.3f} mm³; bound {bound_mm:.4f} mm)"
                        + (f", column last lowered by line {line}" if line else "")
                    ),
                    line=line,
                    position=(x, y, zt),
                    depth_mm=abs(ze - zt),
                    file=files[fi] if line and 0 <= fi < len(files) else "",
                )
            )
    findings.sort(key=lambda f: -(f.depth_mm or 0.0))
    finite = excess[inside]
    return CrossCheckResult(
        findings=tuple(findings),
        max_disagreement_mm=float(max(finite.max(), 0.0)) if finite.size else 0.0,
        bound_mm=bound_mm,
        cells_compared=int(np.count_nonzero(inside)),
        heightfield_volume_mm3=hf_volume,
        exact_volume_mm3=float(exact_volume_mm3),
    )
