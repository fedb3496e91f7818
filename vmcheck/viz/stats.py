"""What went into a Rerun recording: the writer's answer to verify, in a module without rerun.

The recording is written in a child process (`vmcheck.viz.background`) and this is what it sends back:
unpickling it in the parent imports this module only, so the parent never imports rerun (which costs
a third of a second and would make forking unsafe).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["TimelineStats"]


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
