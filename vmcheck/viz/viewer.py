"""Opening a recording in the Rerun viewer, or saying how to open it elsewhere.

The viewer is the `rerun` executable of the rerun-sdk package (it ships in the same environment as
vmcheck, see api-notes). It needs a display: on Linux an X11 or Wayland session (``DISPLAY`` or
``WAYLAND_DISPLAY``); macOS and Windows always have one. Without either, `open_in_viewer` spawns nothing
and returns the one line that tells the user how to open the file on a desktop or in the web viewer.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

__all__ = ["ViewOutcome", "elsewhere_hint", "find_viewer", "has_display", "open_in_viewer"]


@dataclass(frozen=True)
class ViewOutcome:
    """What `open_in_viewer` did: `spawned` True when a viewer process was started, and a line for people."""

    spawned: bool
    message: str


def find_viewer() -> str | None:
    """Path of the `rerun` executable: beside this Python (a venv's bin), else on PATH; None if neither."""
    here = Path(sys.executable).parent / ("rerun.exe" if os.name == "nt" else "rerun")
    if here.is_file() and os.access(here, os.X_OK):
        return str(here)
    return shutil.which("rerun")


def has_display(env: Mapping[str, str] | None = None, platform: str | None = None) -> bool:
    """Whether a window can open here: always on macOS and Windows, with DISPLAY or WAYLAND_DISPLAY else."""
    env = os.environ if env is None else env
    platform = sys.platform if platform is None else platform
    if platform == "darwin" or platform.startswith("win"):
        return True
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def _sdk_version() -> str:
    try:
        return metadata.version("rerun-sdk")
    except metadata.PackageNotFoundError:
        return "0.41.0"


def elsewhere_hint(rrd: Path) -> str:
    """How to open `rrd` on another machine: the desktop viewer of the same version, or the web viewer."""
    v = _sdk_version()
    return (
        f"open {rrd} on a desktop with `rerun {rrd.name}` (pip install rerun-sdk=={v}), "
        f"or drop it onto https://app.rerun.io/version/{v}"
    )


def open_in_viewer(
    rrd: Path, *, env: Mapping[str, str] | None = None, platform: str | None = None
) -> ViewOutcome:
    """Start the viewer on `rrd` in the background when there is one and a display; else say how."""
    exe = find_viewer()
    if not has_display(env, platform):
        return ViewOutcome(False, f"no display here: {elsewhere_hint(rrd)}")
    if exe is None:
        return ViewOutcome(False, f"the Rerun viewer is not installed here: {elsewhere_hint(rrd)}")
    # detached: the viewer outlives `vmcheck view`, and its log chatter stays out of the terminal
    subprocess.Popen(
        [exe, str(rrd)],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    return ViewOutcome(True, f"opened {rrd} in the Rerun viewer ({exe})")
