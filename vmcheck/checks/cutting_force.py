"""Cutting forces per tool-path segment: engagement from the in-process stock, Kienzle's force law.

Engagement. Each segment is looked at from its midpoint (the arc's mid-angle point for an XY arc), with the
stock as the segments before it left it. The cutter's leading half is sampled at `ANGLES` points on a
circle just outside its radius (half a cell beyond it): a sample engages where the stock has material
above the tip there, and the material height above the tip, capped at the flute length, is the axial depth
b(φ) of that angle. The span of engaged angles gives the radial entry and exit angles φ_in/φ_out. To know
the stock before every segment without cutting the path one segment at a time, the kernel carries its own
copy of the heightfield and lowers it after each segment with the cutter's cylindrical envelope (a flat
bottom at the tip): the cutting edge's shape below the corner matters little for the radial engagement,
and the real remover still cuts the part.

Force. Angles follow Altintas (Manufacturing Automation, 2nd ed., §2.4): feed along +X', φ measured
clockwise from +Y' (the feed's left for an M3 spindle; mirrored for M4), a tooth at φ cuts the chip
``h = fz · sin φ``; up milling enters at φ = 0, down milling leaves at φ = π. On one tooth the tangential
force is Kienzle's ``Ft = kc1.1 · b · h^(1 − mc)`` and the radial force ``Fr = RADIAL_RATIO · Ft``; on the
tool ``Fx' = −Ft cos φ − Fr sin φ``, ``Fy' = Ft sin φ − Fr cos φ``. The segment's force is the mean over one
revolution, ``(N / 2π) ∫ F(φ) dφ`` over the engaged angles (N flutes): the static force that bends the
tool, as the paper's measured mean forces did. No helix angle, so no axial force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from numba import njit

from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.setup import Setup
from vmcheck.setup.materials import Material
from vmcheck.types import MotionMode

__all__ = ["ANGLES", "RADIAL_RATIO", "Engagement", "cutting_forces", "feed_per_tooth", "mean_force"]

F64 = npt.NDArray[np.float64]

ANGLES = 96
"""Samples over the cutter's leading half (180°): 1.9° apart."""

RADIAL_RATIO = 0.3
"""Fr / Ft: steels and aluminium alloys with positive rake, sharp edges (Altintas, Table 2.1: 0.3–0.4)."""

_ARC_CHORD_RAD = math.radians(5.0)  # the private heightfield lowers arcs as chords of this sweep at most
_TOUCH_MM = 1e-4  # material thinner than this above the tip is not a chip


@dataclass(frozen=True)
class Engagement:
    """How each segment met the stock, and the mean cutting force on the tool (all (S,) unless noted).

    `axial_mm` is the largest axial depth over the engaged angles, `phi_in`/`phi_out` the engagement's
    entry and exit angles (rad, Altintas's φ; NaN where nothing engaged), `fz_mm` the feed per tooth,
    `force_n` (S, 3) the mean force on the tool in the WCS, N.
    """

    axial_mm: F64
    phi_in: F64
    phi_out: F64
    fz_mm: F64
    force_n: F64


@njit(cache=True)
def _point(s, e, c, sweep, t, out):  # type: ignore[no-untyped-def]
    """Position at parameter t of segment s→e (an XY arc about c by `sweep` when sweep ≠ 0)."""
    if sweep == 0.0:
        for k in range(3):
            out[k] = s[k] + t * (e[k] - s[k])
        return
    a = t * sweep
    ca, sa = math.cos(a), math.sin(a)
    rx, ry = s[0] - c[0], s[1] - c[1]
    out[0] = c[0] + ca * rx - sa * ry
    out[1] = c[1] + sa * rx + ca * ry
    out[2] = s[2] + t * (e[2] - s[2])


@njit(cache=True)
def _lower(top, x0, y0, d, p, q, r):  # type: ignore[no-untyped-def]
    """Lower `top` to the flat-bottomed cylinder of radius r swept from p to q (tip z linear along it)."""
    ny, nx = top.shape
    i0 = max(math.floor((min(p[0], q[0]) - r - x0) / d), 0)
    i1 = min(math.ceil((max(p[0], q[0]) + r - x0) / d), nx - 1)
    j0 = max(math.floor((min(p[1], q[1]) - r - y0) / d), 0)
    j1 = min(math.ceil((max(p[1], q[1]) + r - y0) / d), ny - 1)
    ex, ey = q[0] - p[0], q[1] - p[1]
    l2 = ex * ex + ey * ey
    for j in range(j0, j1 + 1):
        wy = y0 + j * d - p[1]
        for i in range(i0, i1 + 1):
            wx = x0 + i * d - p[0]
            t = 0.0
            if l2 > 0.0:
                t = min(max((wx * ex + wy * ey) / l2, 0.0), 1.0)
            dx, dy = wx - t * ex, wy - t * ey
            if dx * dx + dy * dy <= r * r:
                z = p[2] + t * (q[2] - p[2])
                if top[j, i] > z:
                    top[j, i] = z


@njit(cache=True)
def _engage(  # type: ignore[no-untyped-def]
    top, floor, x0, y0, d, start, end, centre, sweep, tool, radius, flute, active, fz, handed,
    kc11, mc, kr, flutes, n_ang, axial, phi_in, phi_out, force,
):
    """Engagement and mean force of every segment, in order, on a private copy of the heightfield."""
    ny, nx = top.shape
    mid = np.empty(3)
    tan_a = np.empty(3)
    tan_b = np.empty(3)
    p = np.empty(3)
    q = np.empty(3)
    dphi = math.pi / n_ang
    for k in range(start.shape[0]):
        ti = tool[k]
        if ti < 0:
            continue
        r = radius[ti]
        sw = sweep[k]
        if active[k] and fz[k] > 0.0:
            _point(start[k], end[k], centre[k], sw, 0.5, mid)
            _point(start[k], end[k], centre[k], sw, 0.499, tan_a)
            _point(start[k], end[k], centre[k], sw, 0.501, tan_b)
            fx, fy = tan_b[0] - tan_a[0], tan_b[1] - tan_a[1]
            fl = math.sqrt(fx * fx + fy * fy)
            if fl > 0.0:
                fx, fy = fx / fl, fy / fl
                # Y' is the feed's left for M3 (clockwise seen from +Z), its right for M4
                lx, ly = -fy * handed[k], fx * handed[k]
                rr = r + 0.5 * d
                zt = mid[2]
                amax, pin, pout = 0.0, math.nan, math.nan
                sx, sy = 0.0, 0.0
                for a in range(n_ang):
                    phi = (a + 0.5) * dphi
                    # tooth position R (sin φ, cos φ) in (X', Y')
                    qx = mid[0] + rr * (math.sin(phi) * fx + math.cos(phi) * lx)
                    qy = mid[1] + rr * (math.sin(phi) * fy + math.cos(phi) * ly)
                    i = math.floor((qx - x0) / d + 0.5)
                    j = math.floor((qy - y0) / d + 0.5)
                    if i < 0 or j < 0 or i >= nx or j >= ny:
                        continue
                    t0 = top[j, i]
                    if not (t0 > zt + _TOUCH_MM):
                        continue
                    b = min(t0, zt + flute[ti]) - max(zt, floor[j, i])
                    if not (b > _TOUCH_MM):
                        continue
                    amax = max(amax, b)
                    if math.isnan(pin):
                        pin = phi - 0.5 * dphi
                    pout = phi + 0.5 * dphi
                    h = fz[k] * math.sin(phi)
                    ft = kc11 * b * h ** (1.0 - mc)
                    fr = kr * ft
                    sx += -ft * math.cos(phi) - fr * math.sin(phi)
                    sy += ft * math.sin(phi) - fr * math.cos(phi)
                w = flutes[ti] * dphi / (2.0 * math.pi)
                sx, sy = sx * w, sy * w
                axial[k], phi_in[k], phi_out[k] = amax, pin, pout
                force[k, 0] = sx * fx + sy * lx
                force[k, 1] = sx * fy + sy * ly
        # then the segment removes its material from the private copy
        n = 1
        if sw != 0.0:
            n = max(1, math.ceil(abs(sw) / _ARC_CHORD_RAD))
        _point(start[k], end[k], centre[k], sw, 0.0, p)
        for c in range(1, n + 1):
            _point(start[k], end[k], centre[k], sw, c / n, q)
            _lower(top, x0, y0, d, p, q, r)
            p[:] = q


def feed_per_tooth(path: ToolPath, flutes: npt.NDArray[np.int64]) -> F64:
    """(S,) feed per tooth, mm: the segment's path length over its duration, per spindle turn and flute.

    `flutes` (T,) by tool index; 0 where the spindle stands, the tool is unknown or the segment took no time.
    """
    chord = np.linalg.norm(path.end - path.start, axis=1)
    arc = np.abs(path.arc_sweep) * np.linalg.norm((path.start - path.arc_centre)[:, :2], axis=1)
    length = np.where(np.isnan(path.arc_centre[:, 0]), chord, np.hypot(arc, (path.end - path.start)[:, 2]))
    dt = path.t1_s - path.t0_s
    tool = path.tool.astype(np.int64)
    n = np.where(tool >= 0, flutes[np.clip(tool, 0, max(len(flutes) - 1, 0))] if len(flutes) else 0, 0)
    turns = np.abs(path.spindle_rpm) / 60.0 * dt
    with np.errstate(divide="ignore", invalid="ignore"):
        fz = np.where((turns > 0) & (n > 0), length / (turns * np.maximum(n, 1)), 0.0)
    return np.nan_to_num(fz, nan=0.0, posinf=0.0)


def _xy_sweep(path: ToolPath) -> F64:
    """(S,) sweep about +Z of XY arcs (G17 helices included); 0 for lines and arcs in other planes,
    which the engagement takes as their chord."""
    nz = path.arc_normal[:, 2] if len(path) else np.zeros(0)
    xy = np.abs(np.abs(nz) - 1.0) < 1e-9
    sweep = np.where(xy & ~np.isnan(path.arc_centre[:, 0]), path.arc_sweep * np.sign(nz), 0.0)
    return np.ascontiguousarray(np.nan_to_num(sweep), np.float64)


def _tool_tables(path: ToolPath, setup: Setup) -> tuple[F64, F64, npt.NDArray[np.int64]]:
    t = max(len(path.tools), 1)
    radius, flute = np.zeros(t), np.zeros(t)
    flutes = np.zeros(t, np.int64)
    for i, shape in enumerate(path.tools):
        if shape is None:
            continue
        radius[i], flute[i] = shape.radius, shape.flute_length
        tool = setup.tools.get(shape.key)
        flutes[i] = tool.flutes if tool is not None else 2
    return radius, flute, flutes


def cutting_forces(path: ToolPath, grid: StockGrid, setup: Setup, material: Material) -> Engagement:
    """Engagement and mean cutting force of every segment of `path`, cut in order from `grid`.

    `grid` is the stock before the path (it is copied, not changed). Segments in rapid, without spindle or
    without a known tool get no force (a rapid in material is a finding of its own).
    """
    s = len(path)
    radius, flute, flutes = _tool_tables(path, setup)
    fz = feed_per_tooth(path, flutes)
    tool = np.where(np.isin(path.tool, np.flatnonzero(radius > 0)), path.tool, -1).astype(np.int64)
    active = (path.motion != MotionMode.RAPID) & (path.spindle_rpm != 0) & (tool >= 0)
    handed = np.where(path.spindle_rpm < 0, -1.0, 1.0)
    axial = np.zeros(s)
    phi_in, phi_out = np.full(s, np.nan), np.full(s, np.nan)
    force = np.zeros((s, 3))
    top = np.array(grid.top, dtype=np.float32, copy=True)
    _engage(
        top, np.asarray(grid.floor, np.float32), grid.x0, grid.y0, grid.cell_mm,
        np.ascontiguousarray(path.start, np.float64), np.ascontiguousarray(path.end, np.float64),
        np.ascontiguousarray(path.arc_centre, np.float64), _xy_sweep(path),
        tool, radius, flute, active, fz, handed, float(material.kc11_n_mm2), float(material.mc),
        RADIAL_RATIO, flutes, ANGLES, axial, phi_in, phi_out, force,
    )
    return Engagement(axial, phi_in, phi_out, fz, force)


def mean_force(
    fz_mm: float, axial_mm: float, phi_in: float, phi_out: float, flutes: int, material: Material,
    *, radial_ratio: float = RADIAL_RATIO, samples: int = 4096,
) -> tuple[float, float]:
    """(Fx', Fy') mean force on the tool over a revolution, N, feed along X' (the closed form's integral,
    by the midpoint rule): the reference the kernel is tested against and the docs' worked example."""
    phi = phi_in + (np.arange(samples) + 0.5) * (phi_out - phi_in) / samples
    ft = material.kc11_n_mm2 * axial_mm * (fz_mm * np.sin(phi)) ** (1.0 - material.mc)
    fr = radial_ratio * ft
    w = flutes / (2.0 * math.pi) * (phi_out - phi_in) / samples
    fx = float(np.sum(-ft * np.cos(phi) - fr * np.sin(phi)) * w)
    fy = float(np.sum(ft * np.sin(phi) - fr * np.cos(phi)) * w)
    return fx, fy
