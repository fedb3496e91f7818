"""Deflection benchmark: the overhead of `verify --deflection` on the pocket reference part.

The pocket (reference_parts/pocket: roughing with a D10 flat, finishing with a D6 ball, aluminium) is
verified against its target at the default 0.1 mm resolution, in-process, without and with
`--deflection`; each is run `REPEATS` times after one warm-up of each (numba's compile cache, the STL
load), and the best wall time counts (the machine is shared; the best run is the one least disturbed).
The baseline is verify without the flag, measured in the same run. Goal (issue 9): with the flag at most
2× the baseline. Exits 1 when the goal is missed.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from vmcheck.pipeline.verify import verify

GOAL_RATIO = 2.0
REPEATS = 2
PART = Path(__file__).resolve().parent.parent / "reference_parts" / "pocket"


def _run(deflection: bool) -> tuple[float, dict[str, float], dict[str, float] | None]:
    t = time.perf_counter()
    result = verify(
        PART / "pocket.mpf", setup=PART / "setup.toml", target=PART / "target.stl", deflection=deflection
    )
    return time.perf_counter() - t, result.timings_s, result.deflection


def main() -> int:
    print("verify reference_parts/pocket/pocket.mpf --target target.stl, 0.1 mm, best of", REPEATS)
    for flag in (False, True):  # warm-up
        _run(flag)
    base = min((_run(False) for _ in range(REPEATS)), key=lambda r: r[0])
    defl = min((_run(True) for _ in range(REPEATS)), key=lambda r: r[0])
    ratio = defl[0] / base[0]
    for name, (wall, timings, _) in (("verify", base), ("verify --deflection", defl)):
        stages = "  ".join(f"{k} {v:.2f}" for k, v in timings.items())
        print(f"{name:22s}{wall:8.2f} s   ({stages})")
    figures = defl[2] or {}
    print("deflection: " + ", ".join(f"{k} {v:.3g}" for k, v in figures.items()))
    ok = ratio <= GOAL_RATIO
    print(f"ratio {ratio:.2f}x the baseline (goal ≤ {GOAL_RATIO:.0f}x): {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
