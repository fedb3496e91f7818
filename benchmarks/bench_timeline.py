"""Timeline benchmark: what `verify --rerun` costs on the reference parts, against `verify` alone.

For each reference part the same verification runs without and with `--rerun` in this process, after a
warm-up run (numba's cache, the target loader), interleaved and best of `repeats`. Printed per part:

- wall: verify's wall time without and with the recording, and the extra as a share of the time without:
  what the user waits for. The recording is written by a forked child beside the tool path, the cut and
  the deviation (vmcheck.viz.background), so on a machine with a free core this is the cost that matters.
- cpu: the verify process's own CPU time without and with (slicing the cut, the snapshots, the fork, the
  pipe), as a share; and the child's CPU (importing rerun, about 1 s, and logging), which a free core
  absorbs.
- the file size.

Goals (issue 7), on every part: the verify process's extra CPU under 20 % (it does not depend on what else
the machine runs), the wall share under 20 % when the machine has a core to spare (load average below the
core count; on a busier machine the wall figures are printed but not judged: they measure the neighbours),
and the file under `GOAL_MB`.

    python benchmarks/bench_timeline.py            # pocket, pocket_gouge, plate and the 20-minute surface
    python benchmarks/bench_timeline.py --quick    # without the surface
"""

from __future__ import annotations

import os
import resource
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


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def timed(program: Path, setup: Path, target: Path, rerun: Path | None) -> tuple[float, float, float]:
    """(wall s, this process's CPU s, reaped children's CPU s) of one verification."""
    w, c, k = time.perf_counter(), time.process_time(), _children_cpu()
    verify(program, setup=setup, target=target, rerun=rerun)
    return time.perf_counter() - w, time.process_time() - c, _children_cpu() - k


def main() -> int:
    quick = "--quick" in sys.argv[1:]
    cases = [c for c in CASES if not (quick and c[0] == "surface")]
    timed(ROOT / "plate/plate.mpf", ROOT / "plate/setup.toml", ROOT / "plate/target.stl", None)  # warm-up
    cores = os.cpu_count() or 1
    failed: list[str] = []
    print(
        f"{'part':<13}{'wall s':>7}{'+rerun':>8}{'share':>7}{'cpu s':>8}{'+rerun':>8}{'share':>7}"
        f"{'child cpu':>10}{'file MB':>9}{'load':>6}  goal"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for name, prog, setup, target, repeats in cases:
            args = (ROOT / prog, ROOT / setup, ROOT / target)
            out = Path(tmp) / f"{name}.rrd"
            base = [float("inf")] * 2
            with_rr = [float("inf")] * 3
            for _ in range(repeats):  # interleaved, so a busy moment of the machine hits both
                b = timed(*args, None)
                base = [min(base[0], b[0]), min(base[1], b[1])]
                r = timed(*args, out)
                with_rr = [min(x, y) for x, y in zip(with_rr, r, strict=True)]
            load = os.getloadavg()[0]
            wall_share = (with_rr[0] - base[0]) / base[0]
            cpu_share = (with_rr[1] - base[1]) / base[1]
            mb = out.stat().st_size / 1e6
            judge_wall = load < cores
            ok = cpu_share < GOAL_SHARE and mb < GOAL_MB and (wall_share < GOAL_SHARE or not judge_wall)
            if not ok:
                failed.append(name)
            note = "" if judge_wall else f", wall not judged: load {load:.1f} on {cores} cores"
            print(
                f"{name:<13}{base[0]:>7.2f}{with_rr[0]:>8.2f}{wall_share:>7.1%}{base[1]:>8.2f}{with_rr[1]:>8.2f}"
                f"{cpu_share:>7.1%}{with_rr[2]:>10.2f}{mb:>9.2f}{load:>6.1f}  {'ok' if ok else 'MISSED'}"
                f" (< {GOAL_SHARE:.0%}, < {GOAL_MB:g} MB{note})"
            )
    if failed:
        print(f"goal missed: {', '.join(failed)}")
        return 1
    print("all goals met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
