"""`vmcheck view`: a Rerun recording (.rrd) into the viewer; a recording (.mcap) first into a .rrd.

An MCAP recording carries its setup, so it is verified without a target (limits and stock checks) with
`--rerun` into a temporary folder, or to `out` when given; that .rrd is then opened like any other.
"""

from __future__ import annotations

import tempfile
from collections.abc import Mapping
from pathlib import Path

from vmcheck.errors import UsageError
from vmcheck.viz.viewer import ViewOutcome, open_in_viewer

__all__ = ["VIEWABLE", "view"]

VIEWABLE = (".rrd", ".mcap")


def view(
    path: Path,
    *,
    out: Path | None = None,
    env: Mapping[str, str] | None = None,
    platform: str | None = None,
) -> tuple[Path, ViewOutcome]:
    """Open `path` (.rrd, or .mcap converted to `out` or a temporary .rrd); returns the .rrd and outcome.

    Raises:
        UsageError: for a missing file or another suffix.
    """
    suffix = path.suffix.lower()
    if suffix not in VIEWABLE:
        raise UsageError(f"view {path}: give a Rerun recording (.rrd) or a vmcheck recording (.mcap)")
    if not path.is_file():
        raise UsageError(f"view {path}: no such file")
    rrd = path
    if suffix == ".mcap":
        from vmcheck.pipeline.verify import verify

        if out is None:
            out = Path(tempfile.mkdtemp(prefix="vmcheck-view-")) / f"{path.stem}.rrd"
        elif out.suffix.lower() != ".rrd":
            raise UsageError(f"view --out {out}: the converted recording is a .rrd file")
        verify(path, rerun=out)
        rrd = out
    elif out is not None:
        raise UsageError("view --out converts a .mcap recording; a .rrd opens as it is")
    return rrd, open_in_viewer(rrd, env=env, platform=platform)
