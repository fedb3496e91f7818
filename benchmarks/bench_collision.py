"""Collision benchmark: the reference parts with the whole assembly (machine bodies, tools, holders, vise).

For each reference program (reference_parts/*/, the good program with its setup) this runs the whole
`verify` pipeline and reports the collision stage's wall time, its real-time factor (machining time ÷
collision wall time; goal issue 6: ≥ 100×) and its share of the verify wall time. It then runs the same
stream (its first `DENSE_SAMPLES`) with `clearance_mm` = 25 mm, which sends many moves through fcl (every
pass near the vise jaws becomes a near-miss query), to print fcl calls per second of the narrow phase.

Baseline, measured in the same run: discrete collision at every stream sample without culling, the
textbook approach (pose every moving solid, query fcl's dynamic AABB tree of its obstacles), timed on a
slice of the samples and scaled to the whole stream. It tunnels through thin obstacles between samples;
the swept hulls do not, and are still faster because the numpy culling spares fcl almost every move.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import fcl
import numpy as np

from vmcheck.collision import build_scene, detect_collisions
from vmcheck.nc.program import run_program
from vmcheck.pipeline.verify import verify
from vmcheck.setup import load_setup
from vmcheck.types import AxisStream

GOAL_RTF = 100.0
ROOT = Path(__file__).resolve().parents[1] / "reference_parts"
CASES = [("pocket", "pocket.mpf"), ("plate", "plate.mpf"), ("surface", "surface.mpf")]
BASELINE_SAMPLES = 4000
DENSE_SAMPLES = 30000  # the near-miss run takes each stream's first samples (all of surface: 7 minutes)


def baseline_s(stream: AxisStream, setup_path: Path) -> tuple[float, float]:
    """Seconds for discrete collision at every sample (scaled from a slice), and its fcl queries per s."""
    setup = load_setup(setup_path)
    scene = build_scene(setup, stream.tool_ids)
    n = len(stream)
    idx = np.linspace(0, n - 1, min(BASELINE_SAMPLES, n)).astype(np.int64)
    q = stream.positions[idx]
    tools = stream.tool[idx]
    calls = 0
    t0 = time.perf_counter()
    poses = scene.group_poses(q)
    for pair in scene.pairs:
        rel = scene.relative(poses, pair)
        objects = [fcl.CollisionObject(s.eroded_geometry) for s in pair.solids]
        for k in range(q.shape[0]):
            for s, solid in enumerate(pair.solids):
                if solid.tool >= 0 and solid.tool != tools[k]:
                    continue
                m = rel[k] @ solid.pose
                objects[s].setTransform(fcl.Transform(np.ascontiguousarray(m[:3, :3]), m[:3, 3].copy()))
                data = fcl.CollisionData()
                pair.managers[s].collide(objects[s], data, fcl.defaultCollisionCallback)
                calls += 1
    wall = time.perf_counter() - t0
    return wall * n / q.shape[0], calls / wall


def main() -> int:
    ok = True
    print("reference parts, whole assembly (DMP 45 V bodies, tools with shank and holders, fixtures, stock)")
    print(f"{'case':10s}{'machining':>11s}{'samples':>9s}{'moves':>8s}{'collide':>9s}{'RTF':>8s}{'share':>7s}"
          f"{'baseline':>10s}{'b. RTF':>9s}{'ratio':>8s}")
    dense = []
    rates: list[tuple[str, float]] = []
    for folder, program in CASES:
        d = ROOT / folder
        result = verify(d / program, setup=d / "setup.toml", target=d / "target.stl", resolution_mm=0.1)
        assert result.verdict == "pass", [f.message for f in result.errors]
        t = result.timings_s
        collision_s = t["collision_s"]
        share = collision_s / sum(t.values())
        setup = load_setup(d / "setup.toml")
        stream = run_program(d / program, setup, ipo_s=0.004).stream
        report = detect_collisions(stream, setup)
        base_s, base_rate = baseline_s(stream, d / "setup.toml")
        rates.append((folder, base_rate))
        rtf = result.machining_time_s / collision_s
        base_rtf = result.machining_time_s / base_s
        print(f"{folder:10s}{result.machining_time_s:10.1f}s{len(stream):9d}{report.stats.moves:8d}"
              f"{collision_s:8.2f}s{rtf:7.0f}×{share:6.0%} {base_s:8.2f}s{base_rtf:8.1f}×"
              f"{rtf / base_rtf:7.0f}×")
        ok &= rtf >= GOAL_RTF
        near = detect_collisions(stream.slice(0, min(len(stream), DENSE_SAMPLES)), setup, clearance_mm=25.0)
        dense.append((folder, near))
    print("\nwith clearance_mm = 25 (near-miss queries through fcl):")
    print(f"{'case':10s}{'candidates':>11s}{'narrow':>8s}{'fcl calls':>10s}{'hulls':>7s}{'wall':>8s}"
          f"{'calls/s':>10s}"
          f"{'warnings':>9s}")
    for folder, near in dense:
        st = near.stats
        rate = st.fcl_calls / st.wall_s if st.wall_s > 0 else 0.0
        print(f"{folder:10s}{st.culled_candidates:11d}{st.narrow:8d}{st.fcl_calls:10d}{st.hulls:7d}"
              f"{st.wall_s:7.2f}s{rate:10.0f}{len(near.findings):9d}")
    print("\nbaseline: dynamic AABB tree queries per second (a posed primitive per solid and sample)")
    for folder, rate in rates:
        print(f"{folder:10s}{rate:10.0f}")
    print(f"\ngoal: collision stage ≥ {GOAL_RTF:.0f}× real time on every part: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
