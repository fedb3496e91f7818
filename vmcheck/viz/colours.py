"""The colours both pictures share, so the Rerun scene and the PNGs read the same way.

Motion modes (the tool path), finding severities (markers), and the signed-deviation bands of the final
part: the tolerance band is green, gouges (too deep, negative) run orange → dark red at 1, 2 and 4 × the
gouge tolerance, leftovers (material left, positive) light → dark blue at 1, 2 and 4 × the leftover
tolerance. Fixed multiples of the tolerance rather than a scale stretched to the worst cell: a band means
the same thing on every part, and a 0.3 mm gouge does not wash out a 2.5 mm leftover on the same picture.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from vmcheck.types import MotionMode, Severity

__all__ = [
    "BAND_MULTIPLES",
    "DEVIATION_RGB",
    "MOTION_RGB",
    "SEVERITY_RGB",
    "STOCK_RGB",
    "deviation_band_edges",
    "deviation_bands",
    "deviation_rgb",
    "hillshade",
]

U8 = npt.NDArray[np.uint8]
F64 = npt.NDArray[np.float64]

MOTION_RGB: dict[MotionMode, tuple[int, int, int]] = {
    MotionMode.RAPID: (230, 70, 60),
    MotionMode.FEED: (40, 120, 230),
    MotionMode.ARC: (20, 170, 110),
    MotionMode.OTHER: (150, 150, 150),
    MotionMode.NONE: (150, 150, 150),
}
SEVERITY_RGB: dict[Severity, tuple[int, int, int]] = {
    Severity.ERROR: (235, 30, 30),
    Severity.WARNING: (245, 170, 20),
    Severity.INFO: (40, 170, 230),
}
STOCK_RGB = (196, 200, 206)  # machined aluminium
BAND_MULTIPLES = (4.0, 2.0, 1.0)
"""Gouge band edges at −4, −2, −1 × the gouge tolerance; leftover edges at 1, 2, 4 × the leftover one."""

# From the deepest gouge band to the highest leftover band: 7 bands, the middle one the tolerance band.
DEVIATION_RGB: tuple[tuple[int, int, int], ...] = (
    (140, 0, 20),
    (215, 40, 40),
    (250, 150, 50),
    (90, 190, 90),
    (130, 190, 240),
    (40, 110, 210),
    (20, 40, 130),
)


def deviation_band_edges(gouge_tol_mm: float, leftover_tol_mm: float) -> F64:
    """(6,) inner band edges, mm, increasing: −4g, −2g, −g, l, 2l, 4l (a zero tolerance gives 1 µm)."""
    g = max(gouge_tol_mm, 1e-3)
    lt = max(leftover_tol_mm, 1e-3)
    return np.array([-m * g for m in BAND_MULTIPLES] + [m * lt for m in reversed(BAND_MULTIPLES)])


def deviation_bands(
    diff_mm: npt.ArrayLike, gouge_tol_mm: float, leftover_tol_mm: float
) -> npt.NDArray[np.int8]:
    """Band index 0 … 6 of each signed deviation (3 is within tolerance), −1 where NaN."""
    d = np.asarray(diff_mm, dtype=np.float64)
    edges = deviation_band_edges(gouge_tol_mm, leftover_tol_mm)
    # the tolerance itself is in tolerance (deviation.compare's strict rule): ≥ on the gouge side, > above
    with np.errstate(invalid="ignore"):
        band = (d[..., None] >= edges[:3]).sum(-1) + (d[..., None] > edges[3:]).sum(-1)
    band = band.astype(np.int8)
    band[~np.isfinite(d)] = -1
    return band


def deviation_rgb(diff_mm: npt.ArrayLike, gouge_tol_mm: float, leftover_tol_mm: float) -> U8:
    """(…, 3) uint8 colour of each signed deviation; grey where NaN (not compared)."""
    band = deviation_bands(diff_mm, gouge_tol_mm, leftover_tol_mm)
    table = np.array([*DEVIATION_RGB, (160, 160, 160)], dtype=np.uint8)
    return table[np.where(band < 0, len(DEVIATION_RGB), band)]


def hillshade(
    z: npt.ArrayLike, cell_mm: float, *, light: tuple[float, float, float] = (-0.4, -0.6, 0.7)
) -> F64:
    """(ny, nx) brightness 0.45 … 1 of a heightfield lit from the front left, NaN-safe.

    Baked into vertex colours, so the relief of a cut reads without the viewer's lighting (a mesh logged
    without normals is drawn unlit).
    """
    h = np.nan_to_num(np.asarray(z, dtype=np.float64), nan=0.0)
    if min(h.shape) < 2:
        return np.ones(h.shape)
    gy, gx = np.gradient(h, cell_mm)
    n = np.stack([-gx, -gy, np.ones_like(h)])
    n /= np.linalg.norm(n, axis=0)
    lv = np.asarray(light, dtype=np.float64)
    lv /= np.linalg.norm(lv)
    return 0.45 + 0.55 * np.clip(np.tensordot(lv, n, axes=1), 0.0, 1.0)
