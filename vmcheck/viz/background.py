"""Writing the recording beside the verification, in a forked child process, so it costs next to no wall time.

Importing rerun takes about a second and logging the motion a few tenths; `verify` meanwhile still has
the stock checks, the deviation (seconds on a real part) and the reports to do. Forked right after the
cut, the child inherits the stream, the setup, the tool path and the snapshots (nothing is pickled),
imports rerun and logs the motion on the other core; the parent sends the end of the run (findings,
final stock, deviation, target) through a pipe when it has them and waits for the file to be closed.

Where `fork` does not exist (Windows, some macOS setups) or is refused, the same two steps run in-process.
The parent never imports rerun: forking a process that runs rerun's own threads would not be safe.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import traceback
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import trimesh

from vmcheck.errors import VmcheckError
from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.setup import Setup
from vmcheck.types import AxisStream, Finding
from vmcheck.viz.stock import StockSnapshot, final_part_view

__all__ = ["BackgroundTimeline", "TimelineWriteError"]


class TimelineWriteError(VmcheckError):
    """Writing the Rerun recording failed (an unwritable path, a full disk)."""


def _child(
    conn: Connection,
    out: Path,
    setup: Setup,
    stream: AxisStream,
    path: ToolPath,
    snapshots: Sequence[StockSnapshot],
) -> None:
    try:
        # rerun's own log lines (a warning when a failed file sink drops its data) would break the CLI's
        # one-line errors: the child's failures go back through the pipe instead
        os.environ.setdefault("RUST_LOG", "off")
        from vmcheck.viz.writer import TimelineWriter

        writer = TimelineWriter(out, setup)
        writer.motion(stream, path, snapshots)
        end: dict[str, Any] = conn.recv()
        target = end.pop("target")
        mesh = trimesh.Trimesh(target[0], target[1], process=False) if target is not None else None
        stats = writer.result(target=mesh, **end)
        conn.send(("ok", stats))
    except BaseException as e:  # everything goes back to the parent, which raises it
        conn.send(("error", f"{type(e).__name__}: {e}", traceback.format_exc()))
    finally:
        conn.close()
        os._exit(0)  # no atexit handlers, no flushing of the parent's inherited buffers


class BackgroundTimeline:
    """`TimelineWriter` in a forked child: `start` after the cut, `finish` at the end of the run."""

    def __init__(self) -> None:
        self._conn: Connection | None = None
        self._proc: Any = None
        self._inline: Any = None  # a TimelineWriter when running in-process

    def start(
        self, out: Path, setup: Setup, stream: AxisStream, path: ToolPath, snapshots: Sequence[StockSnapshot]
    ) -> None:
        """Begin the recording: in a child when `fork` is available, else right here."""
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_child, args=(child, out, setup, stream, path, snapshots), daemon=True)
            proc.start()
            child.close()
            self._conn, self._proc = parent, proc
            return
        from vmcheck.viz.writer import TimelineWriter

        self._inline = TimelineWriter(out, setup)
        self._inline.motion(stream, path, snapshots)

    def abort(self) -> None:
        """Stop the child (if any) without finishing the file: for a run that failed midway."""
        if self._conn is not None:
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join()
            self._proc = None

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown there is nothing left to clean up
            self.abort()

    def finish(
        self,
        findings: Sequence[Finding],
        *,
        final_grid: StockGrid | None,
        deviation: npt.NDArray[np.float32] | None,
        target: trimesh.Trimesh | None,
        gouge_tol_mm: float,
        leftover_tol_mm: float,
    ) -> Any:
        """Send the end of the run, wait until the file is written; returns the `TimelineStats`.

        Raises:
            TimelineWriteError: when the recording could not be written.
        """
        end: dict[str, Any] = {
            "findings": list(findings),
            "final_grid": final_grid,
            "deviation": deviation,
            "gouge_tol_mm": gouge_tol_mm,
            "leftover_tol_mm": leftover_tol_mm,
        }
        if self._inline is not None:
            return self._inline.result(target=target, **end)
        if final_grid is not None:
            # pooled here: the child needs the display grid only, not a full-resolution copy through a pipe
            end["final_grid"], end["deviation"] = final_part_view(final_grid, deviation)
        assert self._conn is not None and self._proc is not None, "start() first"
        # a trimesh with its caches does not pickle reliably; its arrays do
        end["target"] = (
            (np.asarray(target.vertices), np.asarray(target.faces)) if target is not None else None
        )
        try:
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(end)  # if the child gave up early, its reason is waiting in the pipe
            reply = self._conn.recv()
        except (EOFError, OSError) as e:
            raise TimelineWriteError(f"the Rerun recording writer stopped: {e}") from e
        finally:
            self.abort()
        if reply[0] != "ok":
            raise TimelineWriteError(f"could not write the Rerun recording: {reply[1]}")
        return reply[1]
