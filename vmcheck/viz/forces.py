"""What the force and displacement plots of `verify --deflection` show: plain arrays, no rerun import (the
pipeline builds them; the recording writer, in its own process, logs them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from vmcheck.checks.deflection import Deflection
from vmcheck.removal.base import ToolPath

__all__ = ["ForcePlot"]

F64 = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ForcePlot:
    """Per tool path segment (S,) each, at the segment's start."""

    t_s: F64  # s from the stream's start
    line: npt.NDArray[np.int64]
    force_n: F64  # magnitude of the cutting force
    tool_um: F64  # magnitude of the tool's deflection at the tip
    machine_um: F64  # magnitude of the machine's displacement

    @classmethod
    def of(cls, path: ToolPath, deflection: Deflection) -> ForcePlot:
        return cls(
            t_s=np.asarray(path.t0_s, np.float64),
            line=np.asarray(path.line, np.int64),
            force_n=np.linalg.norm(deflection.engagement.force_n, axis=1),
            tool_um=np.linalg.norm(deflection.tool_mm, axis=1) * 1e3,
            machine_um=np.linalg.norm(deflection.machine_mm, axis=1) * 1e3,
        )
