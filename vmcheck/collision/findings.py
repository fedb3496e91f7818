"""Colliding and near moves → findings: one per contiguous episode of one body pair, placed at first contact.

An episode is a run of consecutive moves in which the same pair of bodies (by name: the two sections of a
holder are one "holder") touches, for one finding kind. Its finding carries the time, line, block and
tool-tip position (WCS) of the first contact (where the solids first touch, found by bisection in the
episode's first move before the first penetration beyond the contact tolerance), and the
deepest penetration (fcl's EPA depth of the exact solids) sampled over the episode: densely over the
contact interval of its first and last moves (a rapid through a thin plate touches only a few
millimetres of a long move), at the ends and middle of the moves between. A near miss is a run of moves
that pass closer than `[verify] clearance_mm` without touching; its finding gives the least distance. A
near miss right before or after a collision of the same bodies is that collision's approach, not reported.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from vmcheck.checks.stock_checks import BlockText, format_mm
from vmcheck.collision.contact import Narrow
from vmcheck.collision.scene import GroupPair, Scene, body_pair, finding_kind
from vmcheck.collision.sweep import Moves
from vmcheck.types import NO_LINE, AxisStream, Finding, FindingKind, Severity

__all__ = ["DEPTH_SAMPLES", "Hit", "episode_findings", "tip_wcs"]

F64 = npt.NDArray[np.float64]

DEPTH_SAMPLES = 9
"""Poses at which the depth is sampled over the contact interval of an episode's first and last moves."""
_MIDDLE_MOVES = 48  # moves between first and last of an episode whose poses are sampled for the depth


class Hit(NamedTuple):
    """A move on which solid `solid` of group pair `pair` touches obstacle `obstacle` (or passes near it)."""

    move: int
    pair: int
    solid: int
    obstacle: int
    distance_mm: float | None  # None: a collision; else the least distance of a near miss


def _pose_at(scene: Scene, pair: GroupPair, moves: Moves, move: int) -> Callable[[float], F64]:
    def at(u: float) -> F64:
        return scene.relative(scene.group_poses(moves.at(move, u)), pair)[0]

    return at


def tip_wcs(scene: Scene, q: F64, tool: int) -> tuple[float, float, float]:
    """The tool tip (the gauge line point without a known tool) in the WCS at (1, A) axis values `q`."""
    gauge = float(scene.gauge_mm[tool]) if 0 <= tool < scene.gauge_mm.shape[0] - 1 else float("nan")
    kin = scene.kinematics
    tip = kin.tool_tip_in_table(q, gauge) if np.isfinite(gauge) else kin.mount_in_table(q)
    p = tip[0] - scene.origin_table_mm
    return (float(p[0]), float(p[1]), float(p[2]))


def _runs(moves: list[int]) -> list[tuple[int, int]]:
    """Contiguous runs [first, last] of sorted unique move indices."""
    a = np.array(sorted(set(moves)), dtype=np.int64)
    cut = np.flatnonzero(np.diff(a) > 1)
    starts = np.concatenate([[0], cut + 1])
    stops = np.concatenate([cut, [a.shape[0] - 1]])
    return [(int(a[s]), int(a[e])) for s, e in zip(starts, stops, strict=True)]


def _where(stream: AxisStream, step: int, t_s: float) -> str:
    line, file = int(stream.line[step]), int(stream.file[step])
    if line == NO_LINE:
        return f"at {t_s:.3f} s"
    text = f"line {line}"
    if 0 < file < len(stream.files):
        text += f" of {stream.files[file]}"
    return text


def episode_findings(
    hits: list[Hit],
    scene: Scene,
    moves: Moves,
    stream: AxisStream,
    narrow: Narrow,
    *,
    clearance_mm: float,
    block_text: BlockText | None = None,
) -> list[Finding]:
    """One finding per episode (module docstring), in time order."""
    groups: dict[tuple[FindingKind, tuple[str, str]], list[Hit]] = defaultdict(list)
    for h in hits:
        pair = scene.pairs[h.pair]
        a, b = pair.solids[h.solid], pair.obstacles[h.obstacle]
        kind = FindingKind.NEAR_MISS if h.distance_mm is not None else finding_kind(a, b)
        groups[(kind, body_pair(a, b))].append(h)
    out: list[Finding] = []
    colliding: dict[tuple[str, str], set[int]] = defaultdict(set)
    for (kind, bodies), group in groups.items():
        if kind is not FindingKind.NEAR_MISS:
            colliding[bodies].update(h.move for h in group)
    for (kind, bodies), group in groups.items():
        by_move: dict[int, list[Hit]] = defaultdict(list)
        for h in group:
            by_move[h.move].append(h)
        for first, last in _runs(list(by_move)):
            if kind is FindingKind.NEAR_MISS:
                # the approach to (or retreat from) a collision of the same bodies is part of that crash
                crash = colliding.get(bodies, set())
                if first - 1 in crash or last + 1 in crash:
                    continue
                out.append(
                    _near(scene, moves, stream, by_move, first, last, bodies, clearance_mm, block_text)
                )
            else:
                out.append(_collision(scene, moves, stream, narrow, by_move, first, last, kind, bodies,
                                      block_text))
    out.sort(key=lambda f: (f.time_s, f.kind.value))
    return out


def _interval(scene: Scene, moves: Moves, narrow: Narrow, h: Hit) -> tuple[float, float]:
    """The move parameters of the first and last penetration beyond the contact tolerance."""
    pair = scene.pairs[h.pair]
    at = _pose_at(scene, pair, moves, h.move)
    solid, obstacle = pair.solids[h.solid], pair.objects[h.obstacle]
    return narrow.first_contact(solid, at, obstacle), narrow.last_contact(solid, at, obstacle)


def _touch(scene: Scene, moves: Moves, narrow: Narrow, h: Hit, upper: float) -> float:
    """The first touch (the solid itself, not eroded) before the penetration found at `upper`."""
    pair = scene.pairs[h.pair]
    at = _pose_at(scene, pair, moves, h.move)
    return narrow.first_contact(pair.solids[h.solid], at, pair.objects[h.obstacle], eroded=False, upper=upper)


def _depth(scene: Scene, moves: Moves, narrow: Narrow, h: Hit, us: F64) -> float:
    pair = scene.pairs[h.pair]
    at = _pose_at(scene, pair, moves, h.move)
    solid, obstacle = pair.solids[h.solid], pair.objects[h.obstacle]
    return max(narrow.depth(solid, at(float(u)), obstacle) for u in us)


def _collision(
    scene: Scene, moves: Moves, stream: AxisStream, narrow: Narrow, by_move: dict[int, list[Hit]],
    first: int, last: int, kind: FindingKind, bodies: tuple[str, str], block_text: BlockText | None,
) -> Finding:
    t_first = 1.0
    depth = 0.0
    for h in by_move[first]:
        a, b = _interval(scene, moves, narrow, h)
        t_first = min(t_first, _touch(scene, moves, narrow, h, a))
        end = b if first == last else 1.0
        depth = max(depth, _depth(scene, moves, narrow, h, np.linspace(a, max(a, end), DEPTH_SAMPLES)))
    if last != first:
        for h in by_move[last]:
            a, b = _interval(scene, moves, narrow, h)
            depth = max(depth, _depth(scene, moves, narrow, h, np.linspace(0.0, max(b, 0.0), DEPTH_SAMPLES)))
        middle = [m for m in range(first + 1, last) if m in by_move]
        if len(middle) > _MIDDLE_MOVES:
            middle = [middle[i] for i in np.linspace(0, len(middle) - 1, _MIDDLE_MOVES).astype(int)]
        for m in middle:
            for h in by_move[m]:
                depth = max(depth, _depth(scene, moves, narrow, h, np.array([0.0, 0.5, 1.0])))
    step = int(moves.step[first])
    t_s = moves.time_s(first, t_first)
    tool = int(stream.tool[step])
    pos = tip_wcs(scene, moves.at(first, t_first), tool)
    line, file = int(stream.line[step]), int(stream.file[step])
    block = block_text(file, line) if block_text is not None and line != NO_LINE else ""
    tool_text = f" (tool {stream.tool_ids[tool]})" if 0 <= tool < len(stream.tool_ids) else ""
    message = (
        f"{bodies[0]}{tool_text} hits {bodies[1]}, {format_mm(depth)} mm deep, {_where(stream, step, t_s)}"
    )
    return Finding(
        kind=kind, severity=Severity.ERROR, message=message, line=line, block=block, time_s=t_s,
        position=pos, bodies=bodies, depth_mm=depth,
        file=stream.files[file] if 0 <= file < len(stream.files) else "",
    )


def _near(
    scene: Scene, moves: Moves, stream: AxisStream, by_move: dict[int, list[Hit]], first: int, last: int,
    bodies: tuple[str, str], clearance_mm: float, block_text: BlockText | None,
) -> Finding:
    d = min(
        h.distance_mm for m in range(first, last + 1) for h in by_move.get(m, []) if h.distance_mm is not None
    )
    step = int(moves.step[first])
    t_s = moves.time_s(first, 0.0)
    tool = int(stream.tool[step])
    line, file = int(stream.line[step]), int(stream.file[step])
    block = block_text(file, line) if block_text is not None and line != NO_LINE else ""
    message = (
        f"{bodies[0]} passes {format_mm(d)} mm from {bodies[1]} (clearance {format_mm(clearance_mm)} mm), "
        f"{_where(stream, step, t_s)}"
    )
    return Finding(
        kind=FindingKind.NEAR_MISS, severity=Severity.WARNING, message=message, line=line, block=block,
        time_s=t_s, position=tip_wcs(scene, moves.at(first, 0.0), tool), bodies=bodies, depth_mm=None,
        file=stream.files[file] if 0 <= file < len(stream.files) else "",
    )
