"""Shared builders for the collision tests: setups written as TOML files, and streams made by hand."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vmcheck.setup import Setup, load_setup
from vmcheck.types import AxisStream, MotionMode

G54 = (250.0, 200.0, -350.0)  # 200 mm above the table centre of the DMP 45 V (docs/machine-format.md)

TOOL_EM10 = """
[[tools]]
number = 1
name = "EM10"
type = "flat"
diameter = 10.0
flute_length = 25.0
length = 40.0
shank_diameter = 10.0
holder = [{ diameter = 40.0, length = 60.0 }]
"""


def write_setup(folder: Path, body: str, *, machine: str = "dmp45v", tools: str = TOOL_EM10,
                verify: str = "") -> Setup:
    """A setup with explicit G54, the given fixtures/stock TOML `body`, tools and [verify] lines."""
    text = (
        f'[machine]\nmodel = "{machine}"\n\n[work_offsets]\nG54 = {list(G54)}\n\n{body}\n{tools}\n'
        f"[verify]\ncontact_tolerance_mm = 0.01\n{verify}\n"
    )
    path = folder / "setup.toml"
    path.write_text(text)
    return load_setup(path)


def stream_through(points_wcs: list[tuple[float, float, float]], *, gauge_mm: float | None, tool: int = 0,
                   step_s: float = 1.0, lines: list[int] | None = None,
                   motion: MotionMode = MotionMode.RAPID) -> AxisStream:
    """A stream visiting tool-tip points (WCS, G54) one sample each; no tool when `gauge_mm` is None."""
    p = np.asarray(points_wcs, dtype=np.float64) + np.asarray(G54)
    if gauge_mm is not None:
        p[:, 2] += gauge_mm
    n = p.shape[0]
    return AxisStream.from_positions(
        np.arange(n, dtype=np.int64) * int(step_s * 1e9), ("X", "Y", "Z"), p,
        tool=np.full(n, tool if gauge_mm is not None else -1, np.int16),
        motion=np.full(n, int(motion), np.uint8),
        line=np.asarray(lines if lines is not None else np.arange(1, n + 1), np.int32),
        tool_ids=("1",), files=("test.mpf",),
    )
