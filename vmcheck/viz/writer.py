"""`write_timeline`: one verification run as a Rerun recording (``.rrd``), the entry `verify --rerun` uses.

Everything is logged into a file sink with wall-clock log times off (they would make two runs of the same
program differ), then flushed; the default blueprint (`vmcheck.viz.blueprint`) travels in the file. What is
logged where: docs/timeline.md.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import rerun as rr
import trimesh

from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.setup import Setup
from vmcheck.types import AxisStream, Finding
from vmcheck.viz.blueprint import timeline_blueprint
from vmcheck.viz.findings import log_findings
from vmcheck.viz.motion import (
    PATH_ENTITIES,
    display_samples,
    log_joints,
    log_path,
    log_plots,
    log_tools,
    stream_seconds,
)
from vmcheck.viz.part import log_final_part, log_snapshots
from vmcheck.viz.scene import body_paths, log_scene
from vmcheck.viz.stock import StockSnapshot

__all__ = ["APPLICATION_ID", "TimelineStats", "write_timeline"]

APPLICATION_ID = "vmcheck"


@dataclass(frozen=True)
class TimelineStats:
    """What went into a recording, for the benchmark and the terminal."""

    path: Path
    bytes: int
    seconds: float  # wall time of logging and writing
    display_samples: int
    path_strips: dict[str, int]
    snapshots: int
    markers: int
    tool_changes: int


def write_timeline(
    out: Path,
    *,
    stream: AxisStream,
    setup: Setup,
    path: ToolPath,
    findings: Sequence[Finding] = (),
    snapshots: Sequence[StockSnapshot] = (),
    final_grid: StockGrid | None = None,
    deviation: npt.NDArray[np.float32] | None = None,
    target: trimesh.Trimesh | None = None,
    gouge_tol_mm: float = 0.05,
    leftover_tol_mm: float = 0.05,
    recording_id: str | None = None,
) -> TimelineStats:
    """Write the recording of one run to `out` (overwritten).

    Args:
        stream: the axis stream verified (its first sample is machine_time 0).
        setup: machine, tools, fixtures and work offset G54 (the WCS the path and findings are in).
        path: the tool path (WCS) the remover cut.
        findings: every finding of the run.
        snapshots: stock snapshots from `vmcheck.viz.stock.cut_with_snapshots`.
        final_grid: the stock after the program, shown as the final part.
        deviation: (ny, nx) signed deviation of `final_grid` from the target (`DeviationResult.diff`).
        target: the target part (WCS), shown as a faint overlay.
        gouge_tol_mm, leftover_tol_mm: the tolerance bands of the deviation colours.
        recording_id: fixed id for reproducible files; default: derived from the output name.
    """
    t_start = time.perf_counter()
    out = Path(out)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id or out.stem, send_properties=False)
    bounds = setup.stock.bounds_mm if setup.stock is not None else setup.bounds_mm()
    # the blueprint goes in with the sink, before any data: the entity paths come from the machine alone
    paths = body_paths(setup.machine)
    wcs = f"{paths[setup.machine.table_surface.body]}/wcs"
    tool = f"{paths[setup.machine.tool_mount.body]}/tool_mount/tool"
    # overrides name single entities (no globs in 0.41): every path entity, and the markers
    accumulate = [f"{wcs}/path/{m}" for m in dict.fromkeys(PATH_ENTITIES.values())] + [f"{wcs}/findings"]
    rec.save(out, default_blueprint=timeline_blueprint(wcs, tool, accumulate, bounds))
    rec.set_log_time_enabled(False)
    tree = log_scene(rec, setup, target=target)
    idx = display_samples(stream)
    if idx.shape[0]:
        log_joints(rec, setup, stream, idx, tree)
        log_plots(rec, stream, idx)
    changes = log_tools(rec, setup, stream, path, tree)
    strips = log_path(rec, path, tree)
    line_at = [
        int(path.line[s.segment]) if s.segment < len(path) else (int(path.line[-1]) if len(path) else 0)
        for s in snapshots
    ]
    n_snap = log_snapshots(rec, snapshots, tree.wcs, line_at)
    t_end = float(stream_seconds(stream)[-1]) if len(stream) else 0.0
    if final_grid is not None:
        log_final_part(
            rec,
            final_grid,
            deviation,
            gouge_tol_mm=gouge_tol_mm,
            leftover_tol_mm=leftover_tol_mm,
            wcs=tree.wcs,
            time_s=t_end,
            line=int(stream.line[-1]) if len(stream) else 0,
        )
    markers = log_findings(rec, findings, path, tree.wcs)
    rec.flush()
    rec.disconnect()
    return TimelineStats(
        path=out,
        bytes=out.stat().st_size,
        seconds=time.perf_counter() - t_start,
        display_samples=int(idx.shape[0]),
        path_strips=strips,
        snapshots=n_snap,
        markers=markers,
        tool_changes=changes,
    )
