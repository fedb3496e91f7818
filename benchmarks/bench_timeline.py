"""Timeline benchmark: what `verify --rerun` costs on the reference parts, against `verify` alone.

For each reference part the same verification runs without and with `--rerun` in this process (after a
warm-up run that loads numba's cache), best of `REPEATS`; the cost is the extra wall time with the
recording, as a share of the time without. The recording is written by a forked child beside the
deviation and the reports (vmcheck.viz.background), so the share is what the user waits for, not the
CPU the child used. Goals (issue 7): the share stays under 20 % and the file under `GOAL_MB` on every part.

    python benchmarks/bench_timeline.py            # pocket, plate and the 20-minute surface
    python benchmarks/bench_timeline.py --quick    # without the surface
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from vmcheck.pipeline.verify import verify

ROOT = Path(__file__).resolve().parent.parent / "reference_parts"
GOAL_SHARE = 0.20
GOAL_MB = 12.0
CASES = (  # (name, program, setup, target, repeats)
    ("pocket", "pocket/pocket.mpf", "pocket/setup.toml", "pocket/target.stl", 3),
    ("pocket_gouge", "pocket/pocket_gouge.mpf", "pocket/setup.toml", "pocket/target.stl", 3),
    ("plate", "plate/plate.mpf", "plate/setup.toml", "plate/target.stl", 3),
    ("surface", "surface/surface.mpf", "surface/setup.toml", "surface/target.stl", 2),
)


def timed(program: Path, setup: Path, target: Path, rerun: Path | None) -> tuple[float, dict[str, float]]:
    t = time.perf_counter()
    result = verify(program, setup=setup, target=target, rerun=rerun)
    return time.perf_counter() - t, result.timings_s


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    cases = [c for c in CASES if not (quick and c[0] == "surface")]
    timed(ROOT / "plate/plate.mpf", ROOT / "plate/setup.toml", ROOT / "plate/target.stl", None)  # warm-up
    failed: list[str] = []
    print(f"{'part':<14}{'verify s':>10}{'+rerun s':>10}{'share':>8}{'wait s':>8}{'file MB':>9}  goal")
    with tempfile.TemporaryDirectory() as tmp:
        for name, prog, setup, target, repeats in cases:
            args = (ROOT / prog, ROOT / setup, ROOT / target)
            out = Path(tmp) / f"{name}.rrd"
            base, with_rr, wait = float("inf"), float("inf"), 0.0
            for _ in range(repeats):  # interleaved, so a busy moment of the machine hits both
                base = min(base, timed(*args, None)[0])
                t, stages = timed(*args, out)
                if t < with_rr:
                    with_rr, wait = t, stages.get("timeline_s", 0.0)
            share = (with_rr - base) / base
            mb = out.stat().st_size / 1e6
            ok = share < GOAL_SHARE and mb < GOAL_MB
            if not ok:
                failed.append(name)
            print(f"{name:<14}{base:>10.2f}{with_rr:>10.2f}{share:>7.1%}{wait:>8.2f}{mb:>9.2f}  "
                  f"{'ok' if ok else 'MISSED'} (< {GOAL_SHARE:.0%}, < {GOAL_MB:g} MB)")
    if failed:
        print(f"goal missed: {', '.join(failed)}")
        return 1
    print("all goals met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
