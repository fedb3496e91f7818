"""Writing the recording beside the verification, in a forked child process, so it costs little wall time.

Importing rerun takes about a second and logging a few tenths; `verify` meanwhile interprets or reads
the input's tool path, cuts the stock, computes the deviation (seconds on a real part) and writes the
reports. So the child is forked as soon as the input is loaded: it inherits the setup and the axis stream
(nothing is pickled), imports rerun and logs the scene on the other core, then logs the motion when the
parent sends the tool path and the stock snapshots after the cut, and the end of the run (findings, final
part, target) when the parent has them; the parent then waits for the file to be closed.

Where `fork` does not exist (Windows, some macOS setups) the same steps run in-process. The parent never
imports rerun: forking a process that runs rerun's own threads would not be safe.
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


def _child(conn: Connection, out: Path, setup: Setup, stream: AxisStream, forces: bool) -> None:
    try:
        # rerun's own log lines (a warning when a failed file sink drops its data) would break the CLI's
        # one-line errors: the child's failures go back through the pipe instead
        os.environ.setdefault("RUST_LOG", "off")
        from vmcheck.viz.writer import TimelineWriter

        writer = TimelineWriter(out, setup, forces=forces)
        motion: dict[str, Any] = conn.recv()
        writer.motion(stream, motion["path"], motion["snapshots"])
        end: dict[str, Any] = conn.recv()
        target = end.pop("target")
        mesh = trimesh.Trimesh(target[0], target[1], process=False) if target is not None else None
        stats = writer.result(target=mesh, **end)
        conn.send(("ok", stats))
    except BaseException as e:  # everything goes back to the parent, which raises it
        with contextlib.suppress(OSError):
            conn.send(("error", f"{type(e).__name__}: {e}", traceback.format_exc()))
    finally:
        conn.close()
        os._exit(0)  # no atexit handlers, no flushing of the parent's inherited buffers


class BackgroundTimeline:
    """`TimelineWriter` in a forked child: `start` after loading, `motion` after the cut, then `finish`."""

    def __init__(self) -> None:
        self._conn: Connection | None = None
        self._proc: Any = None
        self._inline: Any = None  # a TimelineWriter when running in-process
        self._stream: AxisStream | None = None

    def start(self, out: Path, setup: Setup, stream: AxisStream, *, forces: bool = False) -> None:
        """Begin the recording: in a child when `fork` is available, else right here; `forces`: the
        layout gets the force plots (verify --deflection)."""
        self._stream = stream
        if "fork" in mp.get_all_start_methods():
            ctx = mp.get_context("fork")
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_child, args=(child, out, setup, stream, forces), daemon=True)
            proc.start()
            child.close()
            self._conn, self._proc = parent, proc
            return
        from vmcheck.viz.writer import TimelineWriter

        self._inline = TimelineWriter(out, setup, forces=forces)

    def _send(self, message: dict[str, Any]) -> None:
        assert self._conn is not None, "start() first"
        with contextlib.suppress(BrokenPipeError, OSError):
            self._conn.send(message)  # if the child gave up early, its reason is waiting in the pipe

    def motion(self, path: ToolPath, snapshots: Sequence[StockSnapshot]) -> None:
        """The tool path and the stock snapshots (the machine's motion comes from the stream)."""
        if self._inline is not None:
            assert self._stream is not None
            self._inline.motion(self._stream, path, snapshots)
            return
        self._send({"path": path, "snapshots": list(snapshots)})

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
        forces: Any = None,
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
            "forces": forces,
        }
        if self._inline is not None:
            return self._inline.result(target=target, **end)
        assert self._conn is not None and self._proc is not None, "start() first"
        if final_grid is not None:
            # pooled here: the child needs the display grid only, not a full-resolution copy through a pipe
            end["final_grid"], end["deviation"] = final_part_view(final_grid, deviation)
        # a trimesh with its caches does not pickle reliably; its arrays do
        end["target"] = (
            (np.asarray(target.vertices), np.asarray(target.faces)) if target is not None else None
        )
        try:
            self._send(end)
            reply = self._conn.recv()
        except (EOFError, OSError) as e:
            raise TimelineWriteError(f"the Rerun recording writer stopped: {e}") from e
        finally:
            self.abort()
        if reply[0] != "ok":
            raise TimelineWriteError(f"could not write the Rerun recording: {reply[1]}")
        return reply[1]
