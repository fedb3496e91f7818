"""Deviation of an as-cut *solid* from the target part: gouges = target − cut, leftovers = cut − target.

The exact remover's counterpart of `vmcheck.checks.deviation` (same finding kinds, same report figures).
Each difference is one manifold3d boolean; its regions are the connected components of the resulting
mesh. A region's `depth_mm` is the largest distance of its vertices to the target surface (for a
leftover: to the target or the stock floor, whichever is nearer, as the heightfield check counts it);
the difference's vertices lie on the cut surface or on the target, and its faces are flat, so the
distance over a region peaks at a vertex up to the target's own curvature between its vertices.

Exact distances (`trimesh.proximity.closest_point`, 15–100 µs a point) are computed only where needed:
every vertex first gets a cheap upper bound, the distance to the first target surface a ray from it meets
along ±x, ±y or ±z (embree), and only vertices whose bound exceeds the tolerance are queried. A thin
scallop layer of a whole surface thus costs six ray casts per vertex and almost no queries.

A gouge names the program line whose sweep reaches its deepest point: among the path segments whose
bounding box holds the point, the one whose cutter comes closest to containing it (sampled along the
segment), i.e. whose surface passes through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import manifold3d as mf
import numpy as np
import numpy.typing as npt
import trimesh
from scipy import sparse  # type: ignore[import-untyped]  # no stubs installed; scipy ships none

from vmcheck.removal.base import ToolPath
from vmcheck.types import Finding, FindingKind, Severity

__all__ = ["SolidDeviationResult", "compare_solids", "responsible_lines"]

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

_QUERY_CHUNK = 2048  # closest_point points per call, under trimesh's candidate-face memory limit
_RAY_BACKOFF_MM = 1e-4  # rays start this far behind a vertex so one lying on the target hits it at once
_SAMPLES = 65  # positions per segment when finding the sweep through a point
_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64)


@dataclass(frozen=True)
class SolidDeviationResult:
    """Gouges and leftovers of a cut solid against a target, and the figures of the report (mm, mm³)."""

    findings: tuple[Finding, ...]  # largest depth first
    max_gouge_mm: float
    max_leftover_mm: float
    gouge_volume_mm3: float
    leftover_volume_mm3: float
    regions: int  # connected components of both differences, findings or not
    warnings: tuple[str, ...] = ()

    def summary(self) -> dict[str, float]:
        """The `deviation` object of the JSON report (design.md §5)."""
        return {
            "max_gouge_mm": self.max_gouge_mm,
            "max_leftover_mm": self.max_leftover_mm,
            "gouge_volume_mm3": self.gouge_volume_mm3,
            "leftover_volume_mm3": self.leftover_volume_mm3,
        }


def _to_manifold(mesh: trimesh.Trimesh) -> mf.Manifold:
    m = mf.Manifold(
        mf.Mesh(
            vert_properties=np.require(mesh.vertices, np.float32, ["C", "W"]),
            tri_verts=np.require(mesh.faces, np.uint32, ["C", "W"]),
        )
    )
    if m.status() != mf.Error.NoError:
        raise ValueError(
            f"the target is not a closed manifold ({m.status().name}): the solid deviation needs one"
        )
    return m


def _components(faces: I64, n_vertices: int) -> tuple[int, I64]:
    """Connected components of a triangle mesh: (count, label per vertex)."""
    a = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    b = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = sparse.coo_matrix((np.ones(a.shape[0], np.int8), (a, b)), shape=(n_vertices, n_vertices))
    n, labels = sparse.csgraph.connected_components(graph, directed=False)
    return int(n), np.asarray(labels, np.int64)


def _ray_bound(target: trimesh.Trimesh, pts: F64) -> F64:
    """Upper bound on each point's distance to the target surface: its nearest ray hit along the axes."""
    best = np.full(pts.shape[0], np.inf)
    for d in _AXES:
        org = pts - d * _RAY_BACKOFF_MM
        dirs = np.broadcast_to(d, org.shape)
        loc, ray, _ = target.ray.intersects_location(org, dirs, multiple_hits=False)
        if ray.shape[0]:
            dist = np.linalg.norm(loc - pts[ray], axis=1)
            np.minimum.at(best, ray, dist)
    return best


def _exact_distance(target: trimesh.Trimesh, pts: F64, bound: F64) -> F64:
    out = bound.copy()
    for a in range(0, pts.shape[0], _QUERY_CHUNK):
        b = min(a + _QUERY_CHUNK, pts.shape[0])
        try:
            _, dist, _ = trimesh.proximity.closest_point(target, pts[a:b])
        except MemoryError:  # trimesh's candidate-face limit: keep the (upper) bound for this batch
            continue
        out[a:b] = np.minimum(out[a:b], dist)
    return out


def _profile_height(r: F64, pr: F64, ph: F64) -> F64:
    return np.interp(r, pr, ph)


def _positions(path: ToolPath, seg: I64, t: F64) -> F64:
    """Tool-tip positions (len(seg), len(t), 3) along segments `seg` at parameters `t` (lines and arcs)."""
    a, b = path.start[seg], path.end[seg]
    pos = a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]
    arc = np.isfinite(path.arc_centre[seg]).all(1) & (path.arc_sweep[seg] != 0)
    if np.any(arc):
        i = np.flatnonzero(arc)
        s = seg[i]
        c, n = path.arc_centre[s], path.arc_normal[s]
        n = n / np.linalg.norm(n, axis=1, keepdims=True)
        rel0 = path.start[s] - c
        ax0 = (rel0 * n).sum(1)
        ax1 = ((path.end[s] - c) * n).sum(1)
        u = rel0 - ax0[:, None] * n
        w = np.cross(n, u)
        ang = path.arc_sweep[s][:, None] * t[None, :]
        pos[i] = (
            c[:, None, :]
            + u[:, None, :] * np.cos(ang)[..., None]
            + w[:, None, :] * np.sin(ang)[..., None]
            + (ax0[:, None] + (ax1 - ax0)[:, None] * t[None, :])[..., None] * n[:, None, :]
        )
    return pos


def responsible_lines(paths: tuple[ToolPath, ...], points: F64) -> list[tuple[int, str]]:
    """For each point, the (line, file) of the segment whose cutter surface passes closest through it.

    (0, "") where no segment's cutter reaches within its radius of the point.
    """
    out: list[tuple[int, str]] = []
    t = np.linspace(0.0, 1.0, _SAMPLES)
    for p in points:
        best, who = -np.inf, (0, "")
        for path in paths:
            tools = path.tools
            reach = np.array([(s.radius, s.flute_length) if s is not None else (-1.0, -1.0) for s in tools])
            if reach.shape[0] == 0:
                continue
            ti = path.tool.astype(np.int64)
            ok = (ti >= 0) & (ti < len(tools))
            rr = np.where(ok, reach[np.clip(ti, 0, len(tools) - 1), 0], -1.0)
            hh = np.where(ok, reach[np.clip(ti, 0, len(tools) - 1), 1], -1.0)
            lo = np.minimum(path.start, path.end)
            hi = np.maximum(path.start, path.end)
            arc: npt.NDArray[np.bool_] = np.asarray(np.isfinite(path.arc_centre).all(1))
            if np.any(arc):  # an arc's box: its centre ± its radius (loose, but only a prefilter)
                rad = np.linalg.norm(path.start - np.where(arc[:, None], path.arc_centre, 0.0), axis=1)
                span = rad[:, None] + np.abs(path.end - path.start)
                lo = np.where(arc[:, None], path.arc_centre - span, lo)
                hi = np.where(arc[:, None], path.arc_centre + span, hi)
            cand = np.flatnonzero(
                (rr > 0)
                & np.asarray(np.all(p[None, :2] >= lo[:, :2] - rr[:, None] - 1e-6, axis=1))
                & np.asarray(np.all(p[None, :2] <= hi[:, :2] + rr[:, None] + 1e-6, axis=1))
                & (p[2] >= lo[:, 2] - 1e-6)
                & (p[2] <= hi[:, 2] + hh + 1e-6)
            )
            if cand.shape[0] == 0:
                continue
            pos = _positions(path, cand, t)  # (C, T, 3)
            rel = p[None, None, :] - pos
            r = np.hypot(rel[..., 0], rel[..., 1])
            margin = np.full(r.shape, -np.inf)
            for k, c in enumerate(cand):
                shape = tools[int(ti[c])]
                assert shape is not None
                h = _profile_height(np.minimum(r[k], shape.radius), shape.profile_r, shape.profile_h)
                z = rel[k, :, 2]
                margin[k] = np.minimum.reduce([z - h, shape.radius - r[k], shape.flute_length - z])
            m = margin.max(1)
            # ties (passes over the same spot): the later segment, which left the surface as it is
            k = int(np.flatnonzero(m >= m.max() - 1e-6)[-1])
            if m[k] > best:
                seg = int(cand[k])
                best = float(m[k])
                f = int(path.file[seg])
                who = (int(path.line[seg]), path.files[f] if 0 <= f < len(path.files) else "")
        out.append(who)
    return out


@dataclass(frozen=True)
class _Region:
    depth: float
    volume: float
    area: float
    point: F64


def _regions(
    diff: mf.Manifold, target: trimesh.Trimesh, tol: float, floor_z: float | None
) -> tuple[list[_Region], int]:
    """The regions of one difference solid deeper than `tol`, and how many regions it had in all."""
    mesh = diff.to_mesh()
    v = np.asarray(mesh.vert_properties, np.float64)[:, :3]
    f = np.asarray(mesh.tri_verts, np.int64)
    if f.shape[0] == 0:
        return [], 0
    n, label = _components(f, v.shape[0])
    bound = _ray_bound(target, v)
    if floor_z is not None:
        bound = np.minimum(bound, np.maximum(v[:, 2] - floor_z, 0.0))
    deep = np.flatnonzero(bound > tol)
    dist = np.zeros(v.shape[0])
    if deep.shape[0]:
        dist[deep] = _exact_distance(target, v[deep], bound[deep])
    fl = label[f[:, 0]]
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol = np.bincount(fl, weights=np.einsum("ij,ij->i", p0, np.cross(p1, p2)) / 6.0, minlength=n)
    area = np.bincount(fl, weights=np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1) / 2.0, minlength=n)
    out = []
    for lab in np.unique(label[deep]) if deep.shape[0] else []:
        members = deep[label[deep] == lab]
        k = int(members[np.argmax(dist[members])])
        if dist[k] > tol:
            # a thin region's face area is half its surface area
            out.append(_Region(float(dist[k]), abs(float(vol[lab])), float(area[lab]) / 2.0, v[k]))
    return out, n


def compare_solids(
    cut: mf.Manifold,
    stock: mf.Manifold,
    target: trimesh.Trimesh,
    *,
    gouge_tol_mm: float,
    leftover_tol_mm: float,
    paths: tuple[ToolPath, ...] = (),
) -> SolidDeviationResult:
    """Compare the as-cut solid `cut` with the target mesh (both WCS, mm): gouges and leftovers.

    `stock` is the solid before cutting: target beyond it is not compared (a warning says how much), and
    its lowest z is the floor a leftover's distance may also count to. `paths` name the gouges' lines.
    """
    if gouge_tol_mm < 0 or leftover_tol_mm < 0:
        raise ValueError("deviation tolerances must be ≥ 0")
    if len(target.faces) == 0:
        raise ValueError("the target mesh has no triangles")
    tgt = _to_manifold(target)
    warnings: list[str] = []
    beyond = (tgt - stock).volume()
    if beyond > 1e-6:
        warnings.append(f"the target reaches beyond the stock by {beyond:.1f} mm³ (not compared there)")
    floor_z = float(np.asarray(stock.bounding_box())[2])
    findings: list[Finding] = []
    figures: dict[FindingKind, tuple[float, float]] = {}
    total = 0
    for kind, diff, tol in (
        (FindingKind.GOUGE, (tgt ^ stock) - cut, gouge_tol_mm),
        (FindingKind.LEFTOVER, cut - tgt, leftover_tol_mm),
    ):
        regions, n = _regions(diff, target, tol, floor_z if kind is FindingKind.LEFTOVER else None)
        total += n
        lines = []
        if kind is FindingKind.GOUGE and regions:
            lines = responsible_lines(paths, np.array([r.point for r in regions]))
        for i, r in enumerate(regions):
            line, file = lines[i] if lines else (0, "")
            findings.append(_finding(kind, r, line, file))
        figures[kind] = (max((r.depth for r in regions), default=0.0), sum(r.volume for r in regions))
    findings.sort(key=lambda f: -(f.depth_mm or 0.0))
    return SolidDeviationResult(
        findings=tuple(findings),
        max_gouge_mm=figures[FindingKind.GOUGE][0],
        max_leftover_mm=figures[FindingKind.LEFTOVER][0],
        gouge_volume_mm3=figures[FindingKind.GOUGE][1],
        leftover_volume_mm3=figures[FindingKind.LEFTOVER][1],
        regions=total,
        warnings=tuple(warnings),
    )


def _finding(kind: FindingKind, r: _Region, line: int, file: str) -> Finding:
    x, y, z = (float(c) for c in r.point)
    where = f"X{x:.3f} Y{y:.3f} Z{z:.3f}"
    size = f"{r.area:.2f} mm², {r.volume:.3f} mm³, exact solid"
    if kind is FindingKind.LEFTOVER:
        message = f"leftover {r.depth:.3f} mm above the target at {where} ({size})"
    elif line:
        message = f"gouge {r.depth:.3f} mm into the target at {where} ({size}), cut by line {line}"
    else:
        message = (
            f"gouge {r.depth:.3f} mm into the target at {where} ({size}): "
            "no sweep reaches this point, so the stock is smaller than the target there"
        )
    return Finding(
        kind=kind,
        severity=Severity.ERROR,
        message=message,
        line=line if kind is FindingKind.GOUGE else 0,
        position=(x, y, z),
        depth_mm=r.depth,
        file=file if kind is FindingKind.GOUGE else "",
    )
