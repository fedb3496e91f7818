"""The report directory's PNG pictures, drawn headless with matplotlib (Agg): no display, no GUI toolkit.

- `deviation_map`: a top view of the cut part (height, mm) beside its signed deviation from the target in
  the tolerance bands of `vmcheck.viz.colours`, with a colour bar in mm and every finding marked and
  labelled with its kind, line and depth.
- `motion_plot`: axis positions, commanded feed (rapid moves shaded) and spindle speed over machine time,
  tool changes and findings marked at their times.

Both pool their data to about the picture's pixel count first (`vmcheck.viz.stock.pool_extreme`; the
deviation by largest magnitude, so a one-cell gouge survives), which keeps them fast on fine grids.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # before pyplot: headless in CI and over ssh

import matplotlib.pyplot as plt
import numpy as np
import numpy.typing as npt
from matplotlib.colors import BoundaryNorm, ListedColormap

from vmcheck.removal.base import StockGrid
from vmcheck.types import AxisStream, Finding, MotionMode
from vmcheck.viz.colours import DEVIATION_RGB, SEVERITY_RGB, deviation_band_edges
from vmcheck.viz.stock import pool_extreme

__all__ = ["DPI", "PIXELS", "ZOOM_HALF_MM", "deviation_map", "finding_text", "motion_plot"]

F64 = npt.NDArray[np.float64]

DPI = 110
PIXELS = 600
"""Grid cells kept along the longer side of a map (about its width in pixels)."""
_MAX_PLOT_POINTS = 20_000
ZOOM_HALF_MM = 6.0
"""Half the side of the zoom window around the deepest deviation finding."""
_LABELLED = 12  # findings labelled by text; the rest are marked only (a broken program has thousands)


def finding_text(f: Finding) -> str:
    """Short label: "gouge L44 0.30 mm"."""
    line = f" L{f.line}" if f.line else ""
    depth = f" {f.depth_mm:.2f} mm" if f.depth_mm is not None else ""
    return f"{f.kind.value}{line}{depth}"


def _rgb(c: tuple[int, int, int]) -> tuple[float, float, float]:
    return (c[0] / 255, c[1] / 255, c[2] / 255)


def _mark(ax: plt.Axes, findings: Sequence[Finding]) -> None:
    placed = [f for f in findings if f.position is not None]
    for n, f in enumerate(sorted(placed, key=lambda f: -(f.depth_mm or 0.0))):
        assert f.position is not None
        x, y = f.position[0], f.position[1]
        ax.plot(x, y, marker="X", ms=11, mec="black", mfc=_rgb(SEVERITY_RGB[f.severity]), mew=1.2, zorder=5)
        if n < _LABELLED:
            ax.annotate(
                finding_text(f),
                (x, y),
                xytext=(8, 8),
                textcoords="offset points",
                fontsize=8,
                zorder=6,
                bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "0.4", "alpha": 0.9},
            )


def _worst(findings: Sequence[Finding]) -> Finding | None:
    """The deepest gouge or leftover with a position, None when there is none."""
    dev = [f for f in findings if f.kind.value in ("gouge", "leftover") and f.position is not None]
    return max(dev, key=lambda f: f.depth_mm or 0.0) if dev else None


def deviation_map(
    out: Path,
    grid: StockGrid,
    diff: npt.NDArray[np.float32],
    findings: Sequence[Finding],
    *,
    gouge_tol_mm: float,
    leftover_tol_mm: float,
    title: str = "",
) -> Path:
    """Write the top view of the cut part, its deviation from the target and, when a deviation finding
    exists, a full-resolution zoom at the deepest one, to `out` (PNG)."""
    f = max(1, int(np.ceil(max(grid.shape) / PIXELS)))
    top = pool_extreme(grid.top, f, "min")
    dev = pool_extreme(diff, f, "abs")
    d = grid.cell_mm
    x0, y0 = grid.x0 - d / 2, grid.y0 - d / 2
    ext = (x0, x0 + top.shape[1] * f * d, y0, y0 + top.shape[0] * f * d)
    aspect = (ext[3] - ext[2]) / max(ext[1] - ext[0], 1e-9)
    worst = _worst(findings)
    fig, axes = plt.subplots(
        1,
        3 if worst is not None else 2,
        figsize=(18.0 if worst is not None else 12.5, max(3.6, 5.6 * aspect) + 0.9),
        dpi=DPI,
        constrained_layout=True,
    )
    ax_z, ax_d = axes[0], axes[1]
    im = ax_z.imshow(top, origin="lower", extent=ext, cmap="viridis", interpolation="nearest")
    fig.colorbar(im, ax=ax_z, label="height of the cut part Z (mm)", shrink=0.85)
    ax_z.set_title("cut part, top view")
    edges = deviation_band_edges(gouge_tol_mm, leftover_tol_mm)
    lo = min(float(np.nanmin(dev)) if np.isfinite(dev).any() else 0.0, 1.5 * edges[0])
    hi = max(float(np.nanmax(dev)) if np.isfinite(dev).any() else 0.0, 1.5 * edges[-1])
    bounds = np.concatenate([[lo], edges, [hi]])
    cmap = ListedColormap([_rgb(c) for c in DEVIATION_RGB]).with_extremes(bad=(0.88, 0.88, 0.88))
    im = ax_d.imshow(
        np.ma.masked_invalid(dev),
        origin="lower",
        extent=ext,
        cmap=cmap,
        norm=BoundaryNorm(bounds, len(DEVIATION_RGB)),
        interpolation="nearest",
    )
    bar = fig.colorbar(im, ax=ax_d, shrink=0.85, ticks=bounds, spacing="uniform")
    bar.set_label("cut − target (mm): < 0 gouge, > 0 leftover; green within tolerance")
    bar.ax.set_yticklabels([f"{v:+.2f}" for v in bounds])
    n_err = sum(1 for x in findings if x.kind.value in ("gouge", "leftover"))
    ax_d.set_title(
        f"deviation from the target, tolerance −{gouge_tol_mm:g} / +{leftover_tol_mm:g} mm\n"
        f"{n_err} finding{'s' if n_err != 1 else ''}"
    )
    shown = [ax_z, ax_d]
    if worst is not None and worst.position is not None:
        # the deepest finding at full resolution: a 0.2 mm gouge under three points is a few cells wide,
        # less than a pixel of the whole-part map
        ax_w = axes[2]
        wx, wy = worst.position[0], worst.position[1]
        half = max(ZOOM_HALF_MM, 20 * d)
        i0, i1 = (int(np.floor((v - grid.x0) / d)) for v in (wx - half, wx + half))
        j0, j1 = (int(np.floor((v - grid.y0) / d)) for v in (wy - half, wy + half))
        i0, j0 = max(i0, 0), max(j0, 0)
        i1, j1 = min(i1, grid.shape[1] - 1), min(j1, grid.shape[0] - 1)
        win = diff[j0 : j1 + 1, i0 : i1 + 1]
        zext = (x0 + i0 * d, x0 + (i1 + 1) * d, y0 + j0 * d, y0 + (j1 + 1) * d)
        ax_w.imshow(
            np.ma.masked_invalid(win),
            origin="lower",
            extent=zext,
            cmap=cmap,
            norm=BoundaryNorm(bounds, len(DEVIATION_RGB)),
            interpolation="nearest",
        )
        ax_w.set_title(f"at the deepest finding, {2 * half:.0f} × {2 * half:.0f} mm, {d:g} mm cells")
        shown.append(ax_w)
    for ax in shown:
        ax.set_xlabel("X (mm, WCS)")
        ax.set_ylabel("Y (mm, WCS)")
        _mark(ax, findings)
    if len(shown) == 3:
        ax_w = shown[2]
        ax_w.set_xlim(zext[0], zext[1])
        ax_w.set_ylim(zext[2], zext[3])
    if title:
        fig.suptitle(title)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out


def _spans(mask: npt.NDArray[np.bool_], t: F64) -> list[tuple[float, float]]:
    """Time intervals where `mask` holds."""
    if not mask.any():
        return []
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    on = np.flatnonzero(np.diff(m) == 1)
    off = np.flatnonzero(np.diff(m) == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(on, off, strict=True)]


def motion_plot(out: Path, stream: AxisStream, findings: Sequence[Finding], *, title: str = "") -> Path:
    """Write axis positions, feed and spindle speed over machine time to `out` (PNG)."""
    n = len(stream)
    step = max(1, int(np.ceil(n / _MAX_PLOT_POINTS)))
    t_all = (stream.t_ns - stream.t_ns[0]).astype(np.float64) / 1e9 if n else np.zeros(0)
    k = np.arange(0, n, step)
    t = t_all[k]
    fig, (ax_p, ax_f, ax_s) = plt.subplots(
        3, 1, figsize=(12.5, 7.5), dpi=DPI, sharex=True, height_ratios=[3, 2, 1.4], constrained_layout=True
    )
    for a, name in enumerate(stream.axes):
        unit = "°" if name in ("A", "B", "C") else "mm"
        ax_p.plot(t, stream.positions[k, a], lw=1.1, label=f"{name} ({unit})")
    ax_p.set_ylabel("axis position, MCS (mm)")
    ax_p.legend(loc="upper right", ncols=len(stream.axes), fontsize=8)
    ax_f.plot(t, stream.feed_mm_min[k], lw=1.0, color=_rgb((40, 120, 230)), label="commanded feed")
    for i, (a0, a1) in enumerate(_spans(stream.motion[k] == MotionMode.RAPID, t)):
        ax_f.axvspan(
            a0, a1, color=_rgb((230, 70, 60)), alpha=0.18, lw=0, label="rapid (G0)" if i == 0 else None
        )
    ax_f.set_ylabel("feed (mm/min)")
    ax_f.legend(loc="upper right", fontsize=8)
    ax_s.plot(t, stream.spindle_rpm[k], lw=1.0, color="0.25")
    ax_s.set_ylabel("spindle (rpm)")
    ax_s.set_xlabel("machine time (s)")
    change = np.flatnonzero(stream.tool[1:] != stream.tool[:-1]) + 1 if n else np.zeros(0, np.int64)
    for c in change:
        ti = int(stream.tool[c])
        label = f"T{stream.tool_ids[ti]}" if 0 <= ti < len(stream.tool_ids) else "no tool"
        for ax in (ax_p, ax_f, ax_s):
            ax.axvline(t_all[c], color="0.35", ls="--", lw=0.9)
        ax_p.annotate(
            label,
            (t_all[c], 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(3, -12),
            textcoords="offset points",
            fontsize=8,
            color="0.25",
        )
    for i, fd in enumerate(sorted(findings, key=lambda f: f.time_s)):
        for ax in (ax_p, ax_f, ax_s):
            ax.axvline(fd.time_s, color=_rgb(SEVERITY_RGB[fd.severity]), lw=1.3, alpha=0.8)
        if i < _LABELLED:
            ax_p.annotate(
                finding_text(fd),
                (fd.time_s, 0.0),
                xycoords=("data", "axes fraction"),
                xytext=(3, 4 + 11 * (i % 3)),
                textcoords="offset points",
                fontsize=8,
                color=_rgb(SEVERITY_RGB[fd.severity]),
            )
    for ax in (ax_p, ax_f, ax_s):
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(f"{title}: axis positions, feed and spindle over machine time")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    plt.close(fig)
    return out
