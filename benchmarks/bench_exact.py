"""Exact remover benchmark: a 100,000-segment finishing program, tiled and parallel, against per-segment
subtraction (issue 5).

The part is the issue's case: a 10 mm flat end mill on a 100 × 100 × 30 mm box, finishing a smooth
freeform z(x, y) (1.5 … 4.5 mm deep) as a zig-zag raster, 0.5 mm stepover, 0.2 mm G1 steps along X. The
tool path is built straight from the programmed points (what `toolpath_from_stream` gives for a G64
program of plain G1 moves: one segment per move), so the figures are the remover's alone.

The baseline is per-segment subtraction (`ExactRemover(tiled=False)`: one manifold3d batch subtraction of
every hull from the whole stock, the fastest of the whole-stock strategies in api-notes §4) on the first
`BASELINE_SEGMENTS` segments of the same path, measured in this run and extrapolated by the N^1.5 law the
issue states (2,000 hulls ≈ 5 s, 20,000 ≈ 114 s on this machine). Goals: the full program in
≤ `GOAL_S` and ≥ `GOAL_RATIO`× faster than the extrapolated baseline. `VMCHECK_BENCH_SEGMENTS` runs a
smaller program (the figures then say so and the goals are not judged).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from vmcheck.removal.base import ToolPath, ToolShape
from vmcheck.removal.exact import ExactRemover
from vmcheck.setup import Box
from vmcheck.types import MotionMode

GOAL_S = 120.0
GOAL_RATIO = 10.0
SEGMENTS = 100_000
BASELINE_SEGMENTS = 2_000
SIZE_MM = 100.0
STEPOVER_MM = 0.5
STEP_MM = 0.2


def em10() -> ToolShape:
    return ToolShape(
        key="EM10", radius=5.0, profile_r=np.array([0.0, 5.0]), profile_h=np.array([0.0, 0.0]),
        flute_length=25.0, length=60.0, shank_radius=5.0, holder_z0=np.array([60.0]),
        holder_z1=np.array([100.0]), holder_radius=np.array([20.0]),
    )


def surface(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return -3.0 + 1.2 * np.sin(x / 11.0) * np.cos(y / 13.0) + 0.3 * np.sin((x + y) / 29.0)


def finishing_path(segments: int) -> ToolPath:
    """The zig-zag raster's first `segments` moves as a ToolPath (one segment per G1 move)."""
    xs = np.arange(0.0, SIZE_MM + 1e-9, STEP_MM)
    ys = np.arange(0.0, SIZE_MM + 1e-9, STEPOVER_MM)
    rows = []
    for j, y in enumerate(ys):
        xr = xs if j % 2 == 0 else xs[::-1]
        rows.append(np.column_stack([xr, np.full(xr.shape, y), surface(xr, np.full(xr.shape, y))]))
    pts = np.vstack(rows)
    while pts.shape[0] <= segments:  # a second pass over the same raster if more are asked for
        pts = np.vstack([pts, pts[::-1]])
    pts = pts[: segments + 1]
    n = segments
    t0 = np.arange(n) * 0.004
    return ToolPath(
        start=pts[:-1], end=pts[1:], arc_centre=np.full((n, 3), np.nan), arc_normal=np.zeros((n, 3)),
        arc_sweep=np.zeros(n), tool=np.zeros(n, np.int16), motion=np.full(n, int(MotionMode.FEED), np.uint8),
        spindle_rpm=np.full(n, 12000.0), line=np.arange(1, n + 1, dtype=np.int32), file=np.zeros(n, np.int16),
        t0_s=t0, t1_s=t0 + 0.004, sample0=np.arange(n, dtype=np.int64), tools=(em10(),),
        files=("finish.mpf",),
    )


def slice_path(p: ToolPath, n: int) -> ToolPath:
    f = {k: getattr(p, k) for k in ToolPath.__dataclass_fields__}
    return ToolPath(**{k: (v[:n] if isinstance(v, np.ndarray) else v) for k, v in f.items()})


def timed_solid(path: ToolPath, tiled: bool) -> tuple[float, ExactRemover]:
    stock = Box(min_mm=(0.0, 0.0, -30.0), max_mm=(SIZE_MM, SIZE_MM, 0.0))
    ex = ExactRemover(stock, resolution_mm=0.5, tiled=tiled)
    ex.cut(path)
    t = time.perf_counter()
    ex.solid()
    return time.perf_counter() - t, ex


def main() -> int:
    n = int(os.environ.get("VMCHECK_BENCH_SEGMENTS", SEGMENTS))
    path = finishing_path(n)
    base_n = min(BASELINE_SEGMENTS, n)
    base_s, _ = timed_solid(slice_path(path, base_n), tiled=False)
    extrapolated = base_s * (SEGMENTS / base_n) ** 1.5
    print(f"baseline: per-segment subtraction of {base_n} sweeps {base_s:.1f} s "
          f"→ {SEGMENTS} extrapolated by N^1.5: {extrapolated:.0f} s")
    tiled_s, ex = timed_solid(path, tiled=True)
    st = ex.stats
    tiles = st.tiles
    assert tiles is not None
    print(f"tiled:    {n} segments → {st.runs} sweeps after merging, {tiles.skipped} skipped, "
          f"{tiles.tiles} tiles, {tiles.hulls} hulls on {tiles.workers} worker(s): {tiled_s:.1f} s, "
          f"{st.triangles} triangles")
    full = tiled_s * SEGMENTS / n
    ratio = extrapolated / full
    print(f"ratio:    {ratio:.1f}× faster than per-segment subtraction (goal ≥ {GOAL_RATIO:g}×); "
          f"{SEGMENTS} segments {'measured' if n == SEGMENTS else 'scaled linearly'}: {full:.1f} s "
          f"(goal ≤ {GOAL_S:g} s)")
    if n != SEGMENTS:
        print(f"(VMCHECK_BENCH_SEGMENTS={n}: goals not judged)")
        return 0
    return 0 if full <= GOAL_S and ratio >= GOAL_RATIO else 1


if __name__ == "__main__":
    sys.exit(main())
