"""The workpiece in the recording: stock snapshots while cutting, and the final part by signed deviation.

``wcs/stock`` is one mesh entity whose triangles are logged once (static) and whose vertex positions and
colours are logged per snapshot, so the cut progresses on the timeline at a bounded cost
(`vmcheck.viz.stock.MAX_SNAPSHOTS`). ``wcs/part`` is the final stock at the end of the program, its
vertices coloured by the deviation band of the cell (`vmcheck.viz.colours`), beside the faint
``wcs/target``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr

from vmcheck.removal.base import StockGrid
from vmcheck.viz.colours import STOCK_RGB, deviation_rgb, hillshade
from vmcheck.viz.stock import DisplayGrid, StockSnapshot, final_part_view, height_mesh

__all__ = ["log_final_part", "log_snapshots"]

U8 = npt.NDArray[np.uint8]


def _shaded(grid: DisplayGrid, rgb: U8, cells: npt.NDArray[np.int64]) -> U8:
    """(V, 3) vertex colours: the cell's colour `rgb` (ny·nx, 3) darkened by the relief."""
    shade = hillshade(grid.top, grid.cell_mm).reshape(-1)[cells]
    return np.clip(rgb[cells].astype(np.float64) * shade[:, None], 0, 255).astype(np.uint8)


def log_snapshots(
    rec: rr.RecordingStream, snapshots: Sequence[StockSnapshot], wcs: str, line_at: npt.ArrayLike
) -> int:
    """The stock at each snapshot; `line_at[k]` is the program line of snapshot k (for the line timeline)."""
    if not snapshots:
        return 0
    mesh = height_mesh(snapshots[0].grid)
    entity = f"{wcs}/stock"
    rec.log(entity, rr.Mesh3D.from_fields(triangle_indices=mesh.triangles), static=True)
    n_cells = snapshots[0].grid.top.size
    base = np.broadcast_to(np.array(STOCK_RGB, np.uint8), (n_cells, 3))
    positions = [mesh.vertices(s.grid.top) for s in snapshots]
    colours = [_shaded(s.grid, np.asarray(base), mesh.top_cells) for s in snapshots]
    counts = np.array([p.shape[0] for p in positions], np.int64)
    rec.send_columns(
        entity,
        indexes=[
            rr.TimeColumn("machine_time", duration=np.array([s.time_s for s in snapshots])),
            rr.TimeColumn("line", sequence=np.asarray(line_at, np.int64)),
        ],
        columns=[
            *rr.Mesh3D.columns(vertex_positions=np.concatenate(positions)).partition(counts),
            *rr.Mesh3D.columns(vertex_colors=np.concatenate(colours)).partition(counts),
        ],
    )
    return len(snapshots)


def log_final_part(
    rec: rr.RecordingStream,
    grid: StockGrid | DisplayGrid,
    diff: npt.NDArray[np.float32] | None,
    *,
    gouge_tol_mm: float,
    leftover_tol_mm: float,
    wcs: str,
    time_s: float,
    line: int,
) -> None:
    """The cut part at `time_s` (the end), coloured by deviation band (uniform stock colour without one).

    `grid` and `diff` are the remover's grid and `DeviationResult.diff`, or already pooled by
    `final_part_view`. Hides the stock snapshots from then on (they show the same surface, uncoloured).
    """
    shown, diff = final_part_view(grid, diff) if isinstance(grid, StockGrid) else (grid, diff)
    mesh = height_mesh(shown)
    if diff is not None:
        rgb = deviation_rgb(diff, gouge_tol_mm, leftover_tol_mm).reshape(-1, 3)
    else:
        rgb = np.broadcast_to(np.array(STOCK_RGB, np.uint8), (shown.top.size, 3))
    rec.set_time("machine_time", duration=time_s)
    rec.set_time("line", sequence=line)
    rec.log(
        f"{wcs}/part",
        rr.Mesh3D(
            vertex_positions=mesh.vertices(shown.top),
            triangle_indices=mesh.triangles,
            vertex_colors=_shaded(shown, np.asarray(rgb), mesh.top_cells),
        ),
    )
    rec.log(f"{wcs}/stock", rr.Clear(recursive=False))
    rec.reset_time()
