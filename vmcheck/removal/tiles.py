"""Stock minus many sweeps, fast: XY tiles, one balanced boolean per tile, tiles on all cores.

Subtracting sweeps one by one from the whole stock costs about N^1.5 (every boolean walks a stock that
keeps growing in triangles). A tile sees only the sweeps whose bounding box meets it, so its booleans stay
small; the tile's stock minus its sweeps is one `batch_boolean` (manifold3d unions the subtrahends in a
balanced tree), and the tiles, which are independent, run in worker processes. Sweeps whose bounding box
misses the stock (rapids above it, moves beside it) are skipped before any hull is built. The tile results
touch only on the tile planes; their union is the as-cut solid.

Workers are spawned, not forked: manifold3d runs its booleans on a TBB thread pool, and a forked child of
a process that already started one can deadlock.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
from dataclasses import dataclass

import manifold3d as mf
import numpy as np
import numpy.typing as npt

from vmcheck.removal.sweep_solids import Runs

__all__ = ["SWEEPS_PER_TILE", "TileStats", "cut_tiled", "manifold_from_arrays", "manifold_to_arrays"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
MeshArrays = tuple[npt.NDArray[np.float32], npt.NDArray[np.uint32]]

SWEEPS_PER_TILE = 256
"""Aimed-for sweeps per tile: small enough that a tile's boolean stays cheap, large enough that tile
overheads (the tile's own stock, the seams) stay a small share."""

_IN_PROCESS_BELOW = 1500  # sweeps: below this, starting worker processes costs more than it saves
_MIN_TILE_MM = 1.0
_TILE_PER_TOOL = 3.0  # a tile spans at least this many cutter diameters: a sweep then meets ~1.8 tiles,
# not the ~3 of tiles the size of the tool (measured: 44,387 hulls for 14,807 sweeps at 12.5 mm, Ø10)


def manifold_to_arrays(m: mf.Manifold) -> MeshArrays:
    mesh = m.to_mesh()
    # copies: to_mesh's views are read-only, and nanobind refuses read-only arrays on the way back in
    return (
        np.array(np.asarray(mesh.vert_properties)[:, :3], dtype=np.float32, order="C"),
        np.array(np.asarray(mesh.tri_verts), dtype=np.uint32, order="C"),
    )


def manifold_from_arrays(vertices: npt.ArrayLike, faces: npt.ArrayLike) -> mf.Manifold:
    """A Manifold from (V, 3) vertices and (F, 3) faces (manifold3d wants float32 and uint32)."""
    return mf.Manifold(
        mf.Mesh(
            vert_properties=np.require(vertices, np.float32, ["C", "W"]),
            tri_verts=np.require(faces, np.uint32, ["C", "W"]),
        )
    )


@dataclass(frozen=True)
class TileStats:
    """What `cut_tiled` did: sweeps given, skipped (missing the stock), tiles, hulls built, workers."""

    sweeps: int
    skipped: int
    tiles: int
    hulls: int
    workers: int


@dataclass(frozen=True)
class _Job:
    stock: MeshArrays
    stock_is_box: bool
    boxes: F64  # (T, 2, 3)
    members: tuple[I64, ...]  # run indices per tile
    points: F64
    offset: I64
    count: I64
    tool: I64
    cutters: tuple[F64, ...]


_JOB: _Job | None = None


def _init(job: _Job) -> None:
    global _JOB
    _JOB = job


def _hull(job: _Job, r: int) -> mf.Manifold:
    pts = job.points[job.offset[r] : job.offset[r] + job.count[r] + 1]
    cloud = (job.cutters[int(job.tool[r])][None, :, :] + pts[:, None, :]).reshape(-1, 3)
    return mf.Manifold.hull_points(cloud)


def _cut_tile(t: int) -> tuple[int, MeshArrays, int]:
    job = _JOB
    assert job is not None
    lo, hi = job.boxes[t]
    box = mf.Manifold.cube(tuple(float(v) for v in hi - lo)).translate(tuple(float(v) for v in lo))
    stock = box if job.stock_is_box else manifold_from_arrays(*job.stock) ^ box
    members = job.members[t]
    hulls = [_hull(job, int(r)) for r in members]
    out = mf.Manifold.batch_boolean([stock, *hulls], mf.OpType.Subtract) if hulls else stock
    return t, manifold_to_arrays(out), len(hulls)


def _aabbs(runs: Runs, cutters: tuple[F64, ...]) -> tuple[F64, F64]:
    """(R, 3) lower and upper corners of every run's swept solid."""
    r = runs.first.shape[0]
    idx = np.repeat(np.arange(r), runs.count + 1)
    lo = np.full((r, 3), np.inf)
    hi = np.full((r, 3), -np.inf)
    np.minimum.at(lo, idx, runs.points)
    np.maximum.at(hi, idx, runs.points)
    clo = np.array([c.min(0) for c in cutters]) if cutters else np.zeros((0, 3))
    chi = np.array([c.max(0) for c in cutters]) if cutters else np.zeros((0, 3))
    return lo + clo[runs.tool], hi + chi[runs.tool]


def _plan(bounds: F64, lo: F64, hi: F64, per_tile: int, min_side: float) -> tuple[F64, tuple[I64, ...]]:
    """Tile boxes over the stock's XY (full stock height) and the runs meeting each, busiest first."""
    size = bounds[1] - bounds[0]
    n = max(lo.shape[0], 1)
    side = max(math.sqrt(float(size[0] * size[1]) * per_tile / n), _MIN_TILE_MM, min_side)
    gx = max(1, math.ceil(float(size[0]) / side))
    gy = max(1, math.ceil(float(size[1]) / side))
    ex = np.linspace(bounds[0, 0], bounds[1, 0], gx + 1)
    ey = np.linspace(bounds[0, 1], bounds[1, 1], gy + 1)
    ix0 = np.clip(np.searchsorted(ex, lo[:, 0], side="right") - 1, 0, gx - 1)
    ix1 = np.clip(np.searchsorted(ex, hi[:, 0], side="left") - 1, 0, gx - 1)
    iy0 = np.clip(np.searchsorted(ey, lo[:, 1], side="right") - 1, 0, gy - 1)
    iy1 = np.clip(np.searchsorted(ey, hi[:, 1], side="left") - 1, 0, gy - 1)
    nx, ny = ix1 - ix0 + 1, iy1 - iy0 + 1
    cnt = nx * ny
    run = np.repeat(np.arange(lo.shape[0]), cnt)
    k = np.arange(run.shape[0]) - np.repeat(np.cumsum(cnt) - cnt, cnt)
    tx = ix0[run] + k % nx[run]
    ty = iy0[run] + k // nx[run]
    tile = ty * gx + tx
    order = np.argsort(tile, kind="stable")  # stable: a tile's runs stay in time order
    tile_sorted, run_sorted = tile[order], run[order]
    cuts = np.searchsorted(tile_sorted, np.arange(gx * gy + 1))
    boxes, members = [], []
    for t in range(gx * gy):
        j, i = divmod(t, gx)
        boxes.append([[ex[i], ey[j], bounds[0, 2]], [ex[i + 1], ey[j + 1], bounds[1, 2]]])
        members.append(run_sorted[cuts[t] : cuts[t + 1]])
    busiest = np.argsort([-m.shape[0] for m in members], kind="stable")
    return np.asarray(boxes, dtype=np.float64)[busiest], tuple(members[i] for i in busiest)


def cut_tiled(
    stock: mf.Manifold,
    stock_is_box: bool,
    runs: Runs,
    cutters: tuple[F64, ...],
    *,
    workers: int | None = None,
    per_tile: int = SWEEPS_PER_TILE,
    tiled: bool = True,
    in_process_below: int = _IN_PROCESS_BELOW,
) -> tuple[mf.Manifold, TileStats]:
    """`stock` minus the swept hull of every run (cutter point sets by tool index), and what it took.

    `tiled=False` is the reference: one batch subtraction of every sweep from the whole stock. Below
    `in_process_below` sweeps the tiles run in this process (starting workers would cost more).
    """
    bounds = np.asarray(stock.bounding_box(), dtype=np.float64).reshape(2, 3)
    lo, hi = _aabbs(runs, cutters)
    # a run whose box misses the stock (or only touches it) removes nothing
    meets = np.all((lo < bounds[1]) & (hi > bounds[0]), axis=1)
    keep = np.flatnonzero(meets)
    skipped = int(lo.shape[0] - keep.shape[0])
    arrays = manifold_to_arrays(stock)
    if not tiled:
        job = _Job(arrays, stock_is_box, bounds[None], (keep,), runs.points, runs.offset, runs.count,
                   runs.tool, cutters)
        hulls = [_hull(job, int(r)) for r in keep]
        out = mf.Manifold.batch_boolean([stock, *hulls], mf.OpType.Subtract) if hulls else stock
        return out, TileStats(lo.shape[0], skipped, 1, len(hulls), 1)
    width = max((float(np.ptp(c[:, :2], axis=0).max()) for c in cutters), default=0.0)
    boxes, members = _plan(bounds, lo[keep], hi[keep], per_tile, _TILE_PER_TOOL * width)
    members = tuple(keep[m] for m in members)
    job = _Job(arrays, stock_is_box, boxes, members, runs.points, runs.offset, runs.count, runs.tool,
               cutters)
    n_workers = max(1, min(workers or os.cpu_count() or 1, len(members)))
    if keep.shape[0] < in_process_below:
        n_workers = 1
    pieces: list[mf.Manifold] = []
    built = 0
    if n_workers == 1:
        _init(job)
        results = [_cut_tile(t) for t in range(len(members))]
    else:
        with mp.get_context("spawn").Pool(n_workers, initializer=_init, initargs=(job,)) as pool:
            results = list(pool.imap_unordered(_cut_tile, range(len(members))))
    for _, arr, h in sorted(results, key=lambda x: x[0]):
        built += h
        if arr[1].shape[0]:
            pieces.append(manifold_from_arrays(*arr))
    out = mf.Manifold.batch_boolean(pieces, mf.OpType.Add) if pieces else mf.Manifold()
    return out, TileStats(lo.shape[0], skipped, len(members), built, n_workers)
