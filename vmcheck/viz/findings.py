"""Findings in the recording: a labelled marker at the place and time of each, and a text log line.

Markers live in the workpiece frame (``wcs/findings``) because findings are reported in WCS coordinates;
one row per finding at its time, and the blueprint shows the entity with an accumulating time range, so a
marker appears when the machine gets there and stays. A finding without a position (over-travel) is
marked at the tool tip at its time. The log (``log/findings``) carries kind, line, depth and the message,
with the finding's severity as the log level, on both timelines.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import rerun as rr

from vmcheck.removal.base import ToolPath
from vmcheck.types import NO_LINE, Finding, Severity
from vmcheck.viz.colours import SEVERITY_RGB

__all__ = ["FINDINGS_LOG", "finding_label", "log_findings", "marker_positions"]

F64 = npt.NDArray[np.float64]

FINDINGS_LOG = "log/findings"
_LEVEL = {Severity.ERROR: "ERROR", Severity.WARNING: "WARN", Severity.INFO: "INFO"}


def finding_label(f: Finding) -> str:
    """Short marker text: kind, line, depth ("gouge L44 0.30 mm")."""
    where = f" L{f.line}" if f.line != NO_LINE else ""
    if f.file and f.line != NO_LINE:
        where = f" {f.file}:{f.line}"
    depth = f" {f.depth_mm:.2f} mm" if f.depth_mm is not None else ""
    axes = f" axis {','.join(f.bodies)}" if f.position is None and f.bodies else ""
    return f"{f.kind.value}{where}{depth}{axes}"


def _tip_at(path: ToolPath, t: F64) -> F64:
    """(K, 3) tool tip (WCS) at times `t`, linear within the segment running then; NaN without one."""
    out = np.full((t.shape[0], 3), np.nan)
    if len(path) == 0:
        return out
    k = np.clip(np.searchsorted(path.t1_s, t), 0, len(path) - 1)
    span = np.maximum(path.t1_s[k] - path.t0_s[k], 1e-12)
    u = np.clip((t - path.t0_s[k]) / span, 0.0, 1.0)[:, None]
    out[:] = path.start[k] + u * (path.end[k] - path.start[k])
    return out


def marker_positions(findings: Sequence[Finding], path: ToolPath) -> F64:
    """(F, 3) where to mark each finding (WCS, mm): its position, else the tool tip at its time."""
    pos = np.array(
        [f.position if f.position is not None else (np.nan,) * 3 for f in findings], dtype=np.float64
    )
    pos = pos.reshape(-1, 3)
    missing = np.flatnonzero(~np.all(np.isfinite(pos), axis=1))
    if missing.shape[0]:
        pos[missing] = _tip_at(path, np.array([findings[int(i)].time_s for i in missing], dtype=np.float64))
    return pos


def log_findings(rec: rr.RecordingStream, findings: Sequence[Finding], path: ToolPath, wcs: str) -> int:
    """Markers and log lines of `findings`; returns the markers logged (findings with a known place)."""
    if not findings:
        return 0
    order = sorted(range(len(findings)), key=lambda i: findings[i].time_s)
    fs = [findings[i] for i in order]
    t = np.array([f.time_s for f in fs], dtype=np.float64)
    line = np.array([f.line for f in fs], dtype=np.int64)
    indexes = [rr.TimeColumn("machine_time", duration=t), rr.TimeColumn("line", sequence=line)]
    rec.send_columns(
        FINDINGS_LOG,
        indexes=indexes,
        columns=rr.TextLog.columns(
            text=[f"{finding_label(f)}: {f.message}" for f in fs], level=[_LEVEL[f.severity] for f in fs]
        ),
    )
    pos = marker_positions(fs, path)
    ok = np.flatnonzero(np.all(np.isfinite(pos), axis=1))
    if ok.shape[0] == 0:
        return 0
    rec.log(f"{wcs}/findings", rr.Points3D.from_fields(show_labels=True), static=True)
    rec.send_columns(
        f"{wcs}/findings",
        indexes=[rr.TimeColumn("machine_time", duration=t[ok]), rr.TimeColumn("line", sequence=line[ok])],
        columns=rr.Points3D.columns(
            positions=pos[ok],
            radii=np.full(ok.shape[0], -8.0, np.float32),
            colors=np.array([SEVERITY_RGB[fs[i].severity] for i in ok], np.uint8),
            labels=[finding_label(fs[i]) for i in ok],
        ),
    )
    return int(ok.shape[0])
