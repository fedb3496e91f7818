"""The collision scene: every solid of the machine, the tool assemblies and the setup, grouped by motion.

A *group* is a set of solids that never move relative to each other: a body with a joint and every body
rigidly attached below it (on the DMP 45 V: bed + column, the Y saddle, the X slide, the table with the
fixtures and the stock, the Z slide with the spindle head and the tool). Only solids of two different
groups can collide, so the scene lists the *group pairs* whose relative pose changes and, per pair, which
solid of the *moving* group is checked against which solids of the *reference* group (the checked pairs):

- bodies of one kinematic chain that are parent and child do not collide (a slide rides on its guide);
- tool parts (flute, shank, holder) are not checked against the stock: the heightfield remover sees the
  in-process material, the raw stock box would report every cut (`vmcheck.checks.stock_checks` reports
  shank and holder in material);
- everything else is: tool parts against fixtures, the table and the machine; the spindle head and the
  slides against the stock (the raw stock: an upper bound on the material at any time), the fixtures,
  the table and each other.

The moving group of a pair is the one carrying the spindle, else the one with fewer meshes (its solids are
swept as convex hulls, so primitives sweep exactly), else the deeper one. Every solid is kept in its own
frame (`Solid.pose` places it in its group's frame) with three shapes: its exact fcl geometry (obstacle
role and penetration depth), an *eroded* one shrunk by the contact tolerance (penetration below it is a
touch, not a collision) and a bounding primitive (the cheap inflated test). Cylinders sweep as
circumscribed polygons fine enough that the polygon stays within the chord tolerance of the circle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

import fcl
import numpy as np
import numpy.typing as npt
import trimesh

from vmcheck.machine import Kinematics, MachineModel
from vmcheck.machine.kinematics import frame_from_z, invert_rigid
from vmcheck.machine.model import Box, Cylinder, MeshGeometry
from vmcheck.setup import Box as SetupBox
from vmcheck.setup import MeshShape as SetupMesh
from vmcheck.setup import Setup
from vmcheck.tooling import Tool
from vmcheck.types import FindingKind

__all__ = [
    "Category",
    "GroupPair",
    "Scene",
    "Solid",
    "box_solid",
    "build_scene",
    "convex_geometry",
    "cylinder_solid",
    "polygon_sides",
    "tool_solids",
]

F64 = npt.NDArray[np.float64]


class Category(StrEnum):
    """What a solid is, for the pair rules and the finding kind."""

    FLUTE = "flute"
    SHANK = "shank"
    HOLDER = "holder"
    SPINDLE = "spindle"  # a machine body with role spindle
    MACHINE = "machine"  # any other machine body, table included
    FIXTURE = "fixture"
    STOCK = "stock"


_TOOL = (Category.FLUTE, Category.SHANK, Category.HOLDER)
_SETUP = (Category.FIXTURE, Category.STOCK)


def polygon_sides(radius_mm: float, chord_tol_mm: float) -> int:
    """Sides of a circumscribed polygon whose corners stay within `chord_tol_mm` of the circle (12..256)."""
    if radius_mm <= 0:
        return 12
    if chord_tol_mm <= 0:
        return 256
    n = math.pi / math.acos(1.0 / (1.0 + chord_tol_mm / radius_mm))
    return int(min(max(math.ceil(n), 12), 256))


def _ring(radius: float, z: float, sides: int) -> F64:
    """(sides, 3) corners of a polygon circumscribing the circle of `radius` at height z (local z axis)."""
    a = np.arange(sides) * (2 * math.pi / sides)
    r = radius / math.cos(math.pi / sides)
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.full(sides, z)])


def convex_geometry(vertices: F64) -> fcl.Convex:
    """An fcl Convex standing for the convex hull of (V, 3) points.

    fcl's GJK, EPA and distance queries only evaluate the support function (the farthest vertex along a
    direction), which without faces is a scan over the points: exactly the hull of the points. Handing
    fcl no faces saves qhull (8 ms for a 560-point holder sweep) and fcl's face bookkeeping (13 ms);
    tests/test_collision_geometry.py checks the answers against a hull with faces.
    """
    pts = np.ascontiguousarray(vertices, dtype=np.float64)
    return fcl.Convex(pts, 0, np.zeros(0, dtype=np.int64))


def _bvh(mesh: trimesh.Trimesh) -> fcl.BVHModel:
    b = fcl.BVHModel()
    b.beginModel(len(mesh.vertices), len(mesh.faces))
    b.addSubModel(np.asarray(mesh.vertices, np.float64), np.asarray(mesh.faces, np.int32))
    b.endModel()
    return b


@dataclass(eq=False)
class Solid:
    """One convex (or meshed) solid in its own frame, placed in its group by `pose`.

    Attributes:
        name: how findings name it ("flute", "holder", a body or fixture name, "stock").
        category: what it is.
        body: the machine body it rides on.
        pose: (4, 4) solid frame → group frame.
        vertices: (V, 3) points whose hull is the solid (polygons circumscribe cylinders), solid frame.
        eroded: (V', 3) the same shrunk by the contact tolerance (meshes: not shrunk).
        geometry: the exact fcl geometry (primitive, Convex or BVHModel).
        eroded_geometry: fcl geometry of the eroded solid (a Convex hull for meshes).
        bound: ("cylinder", radius, half length) or ("box", hx, hy, hz) about `bound_centre`, containing it.
        tool: the tool index (AxisStream.tool) for tool parts, -1 for everything else.
        parent: the body's parent body, for the parent/child rule.
    """

    name: str
    category: Category
    body: str
    pose: F64
    vertices: F64
    eroded: F64
    geometry: fcl.CollisionGeometry
    eroded_geometry: fcl.CollisionGeometry
    bound: tuple[Literal["cylinder", "box"], float, float, float]
    bound_centre: F64
    tool: int = -1
    parent: str | None = None
    is_mesh: bool = False
    cones: F64 | None = None  # (V, G, 3) generators of each vertex's normal cone (boxes, cylinders)

    @property
    def is_tool(self) -> bool:
        return self.category in _TOOL

    @property
    def is_setup(self) -> bool:
        return self.category in _SETUP

    def local_corners(self) -> F64:
        """(8, 3) corners of the solid's bounding box in its own frame."""
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])


def _pose(rot: F64, t: F64) -> F64:
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = t
    return m


def box_solid(name: str, cat: Category, body: str, pose: F64, lo: F64, hi: F64, tol: float) -> Solid:
    centre = (lo + hi) / 2
    half = (hi - lo) / 2
    p = pose @ _pose(np.eye(3), centre)
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    eh = np.maximum(half - tol, 1e-6)
    return Solid(
        name=name, category=cat, body=body, pose=p, vertices=corners * half, eroded=corners * eh,
        geometry=fcl.Box(*(2 * half)), eroded_geometry=fcl.Box(*(2 * eh)),
        bound=("box", float(half[0]), float(half[1]), float(half[2])), bound_centre=np.zeros(3),
        cones=np.einsum("vi,ij->vij", corners, np.eye(3)),
    )


def _ring_cones(sides: int, cap: float) -> F64:
    """(sides, 3, 3) normal-cone generators of a ring's vertices: both side faces and the cap (±z)."""
    a = np.arange(sides) * (2 * math.pi / sides)
    out = np.zeros((sides, 3, 3))
    for k, off in enumerate((-math.pi / sides, math.pi / sides)):
        out[:, k, 0], out[:, k, 1] = np.cos(a + off), np.sin(a + off)
    out[:, 2, 2] = cap
    return out


def cylinder_solid(
    name: str, cat: Category, body: str, pose: F64, radius: float, length: float, tol: float
) -> Solid:
    """A cylinder centred on its frame's origin along local z (the fcl convention)."""
    n = polygon_sides(radius, tol / 2)
    h = length / 2
    verts = np.vstack([_ring(radius, -h, n), _ring(radius, h, n)])
    er, eh = max(radius - tol, 1e-6), max(h - tol, 1e-6)
    eroded = np.vstack([_ring(er, -eh, n), _ring(er, eh, n)])
    return Solid(
        name=name, category=cat, body=body, pose=pose, vertices=verts, eroded=eroded,
        geometry=fcl.Cylinder(radius, length), eroded_geometry=fcl.Cylinder(er, 2 * eh),
        bound=("cylinder", radius, h, 0.0), bound_centre=np.zeros(3),
        cones=np.concatenate([_ring_cones(n, -1.0), _ring_cones(n, 1.0)]),
    )


def _mesh_solid(name: str, cat: Category, body: str, pose: F64, mesh: trimesh.Trimesh) -> Solid:
    hull = np.asarray(mesh.convex_hull.vertices, dtype=np.float64)
    lo, hi = hull.min(axis=0), hull.max(axis=0)
    half = (hi - lo) / 2
    return Solid(
        name=name, category=cat, body=body, pose=pose, vertices=hull, eroded=hull,
        geometry=_bvh(mesh), eroded_geometry=convex_geometry(hull),
        bound=("box", float(half[0]), float(half[1]), float(half[2])), bound_centre=(lo + hi) / 2,
        is_mesh=True,
    )


def _flute_cones(r: F64, h: F64, sides: int) -> F64:
    """(1 + J·sides, 4, 3) normal-cone generators of a revolved profile's vertices (tip point, then rings).

    A ring vertex touches the band faces below and above it on both sides; a band between rings
    (r1, h1) and (r2, h2) at azimuth φ has the outward normal (dh·cos φ, dh·sin φ, −dr), the top ring's
    upper faces are the cap (+z). The tip gets ±z, so it is always kept (keeping extra points is safe).
    """
    a = np.arange(sides) * (2 * math.pi / sides)
    out = [np.array([[[0.0, 0.0, -1.0], [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]])]
    for j in range(1, r.shape[0]):
        g = np.zeros((sides, 4, 3))
        bands = [(r[j - 1], h[j - 1], r[j], h[j])]
        bands.append((r[j], h[j], r[j + 1], h[j + 1]) if j + 1 < r.shape[0] else None)  # type: ignore[arg-type]
        for b, band in enumerate(bands):
            for k, off in enumerate((-math.pi / sides, math.pi / sides)):
                if band is None:
                    g[:, 2 * b + k] = (0.0, 0.0, 1.0)
                    continue
                dr, dh = band[2] - band[0], band[3] - band[1]
                norm = math.hypot(dr, dh) or 1.0
                g[:, 2 * b + k, 0] = dh / norm * np.cos(a + off)
                g[:, 2 * b + k, 1] = dh / norm * np.sin(a + off)
                g[:, 2 * b + k, 2] = -dr / norm
        out.append(g)
    return np.concatenate(out)


def _flute_solid(tool: Tool, index: int, body: str, mount: F64, tol: float) -> Solid:
    """The cutting part as the revolved profile up to the flute length (convex: the profiles are)."""
    radius = tool.radius_mm
    prof = tool.profile
    n = polygon_sides(radius, tol / 2)
    # ring radii: dense where the profile bends (ball, bull), the two ends where it is straight
    if tool.type in ("ball", "bull"):
        rf = float(prof.flat_radius_mm)
        rc = radius - rf
        steps = max(4, math.ceil((math.pi / 2) / (2 * math.acos(max(1 - tol / 2 / max(rc, 1e-9), -1.0)))))
        r = rf + rc * np.sin(np.linspace(0, math.pi / 2, steps + 1))
        r = np.concatenate([[0.0], r]) if rf > 0 else r
    else:
        r = np.array([0.0, radius])
    h = np.asarray(prof.height(r), dtype=np.float64)
    fl = float(tool.flute_length_mm)
    rr, hh = np.append(r, radius), np.append(h, fl)  # profile rings (r[0] = 0: the tip), then the top
    verts = np.vstack([np.zeros((1, 3))] + [_ring(ri, hi, n) for ri, hi in zip(rr[1:], hh[1:], strict=True)])
    eroded = np.vstack(
        [np.array([[0.0, 0.0, tol]])]
        + [_ring(max(ri - tol, 1e-6), hi + (tol if j < len(rr) - 2 else -tol), n)
           for j, (ri, hi) in enumerate(zip(rr[1:], hh[1:], strict=True))]
    )
    cones = _flute_cones(rr, hh, n)
    # tool frame (z up from the tip) → mount frame: the tip lies gauge_length below the mount origin
    pose = mount @ _pose(np.eye(3), np.array([0.0, 0.0, -tool.gauge_length_mm]))
    return Solid(
        name="flute", category=Category.FLUTE, body=body, pose=pose, vertices=verts, eroded=eroded,
        geometry=convex_geometry(verts), eroded_geometry=convex_geometry(eroded),
        bound=("cylinder", radius / math.cos(math.pi / n), fl / 2, 0.0),
        bound_centre=np.array([0.0, 0.0, fl / 2]), tool=index, cones=cones,
    )


def tool_solids(tool: Tool, index: int, body: str, mount: F64, tol: float) -> list[Solid]:
    """Flutes, shank and holder sections of `tool` (tool index `index`), placed by the mount pose (4, 4)."""
    out = [_flute_solid(tool, index, body, mount, tol)]
    for s in tool.sections():
        if s.part == "flute":
            continue
        z_mid = (s.z_min_mm + s.z_max_mm) / 2 - tool.gauge_length_mm
        pose = mount @ _pose(np.eye(3), np.array([0.0, 0.0, z_mid]))
        cat = Category.SHANK if s.part == "shank" else Category.HOLDER
        solid = cylinder_solid(s.part, cat, body, pose, s.diameter_mm / 2, s.z_max_mm - s.z_min_mm, tol)
        solid.tool = index
        out.append(solid)
    return out


@dataclass(eq=False)
class GroupPair:
    """Two groups in relative motion: solids of `moving` checked against obstacles of `reference`.

    `checks[i]` lists the obstacle indices (into `obstacles`) that moving solid `solids[i]` is checked
    against; `managers[i]` is fcl's dynamic AABB tree of exactly those, in the reference group's frame.
    """

    moving: int
    reference: int
    solids: list[Solid]
    obstacles: list[Solid]
    checks: list[list[int]]
    objects: list[fcl.CollisionObject] = field(default_factory=list)
    managers: list[fcl.DynamicAABBTreeCollisionManager] = field(default_factory=list)
    geometry_index: dict[int, int] = field(default_factory=dict)  # id(obstacle geometry) → obstacle

    def __post_init__(self) -> None:
        self.objects = [fcl.CollisionObject(o.geometry, _transform(o.pose)) for o in self.obstacles]
        self.geometry_index = {id(o.geometry): j for j, o in enumerate(self.obstacles)}
        for ids in self.checks:
            m = fcl.DynamicAABBTreeCollisionManager()
            m.registerObjects([self.objects[j] for j in ids])
            m.setup()
            self.managers.append(m)

    def obstacle_bounds(self) -> tuple[F64, F64]:
        """(O, 3) lower and upper corners of each obstacle's box in the reference group frame."""
        lo, hi = [], []
        for o in self.obstacles:
            p = o.local_corners() @ o.pose[:3, :3].T + o.pose[:3, 3]
            lo.append(p.min(axis=0))
            hi.append(p.max(axis=0))
        return np.array(lo).reshape(-1, 3), np.array(hi).reshape(-1, 3)


def _transform(m: F64) -> fcl.Transform:
    return fcl.Transform(np.ascontiguousarray(m[:3, :3]), np.ascontiguousarray(m[:3, 3]))


def finding_kind(a: Solid, b: Solid) -> FindingKind:
    """The finding kind of a collision between solids a and b (design.md §5)."""
    cats = {a.category, b.category}
    setup = cats & set(_SETUP)
    if setup and Category.FLUTE in cats:
        return FindingKind.FIXTURE_COLLISION
    if setup and Category.SHANK in cats:
        return FindingKind.SHANK_COLLISION
    if setup and (Category.HOLDER in cats or Category.SPINDLE in cats):
        return FindingKind.HOLDER_COLLISION
    return FindingKind.MACHINE_COLLISION


_ORDER = {Category.FLUTE: 0, Category.SHANK: 1, Category.HOLDER: 2, Category.SPINDLE: 3,
          Category.MACHINE: 4, Category.FIXTURE: 5, Category.STOCK: 6}


def body_pair(a: Solid, b: Solid) -> tuple[str, str]:
    """The finding's `bodies`: the tool or machine side first, the setup side last."""
    x, y = sorted((a, b), key=lambda s: _ORDER[s.category])
    return (x.name, y.name)


def _checked(a: Solid, b: Solid) -> bool:
    """Whether the pair rules of the module docstring let solids a and b (of different groups) collide."""
    if (a.is_tool and b.category is Category.STOCK) or (b.is_tool and a.category is Category.STOCK):
        return False
    machine = (Category.SPINDLE, Category.MACHINE)
    if a.category in machine and b.category in machine:
        return a.parent != b.body and b.parent != a.body
    return True


@dataclass(eq=False)
class Scene:
    """Groups of solids and the group pairs to check. `group_root[g]` is the body giving group g's frame."""

    kinematics: Kinematics
    group_root: list[str]
    pairs: list[GroupPair]
    origin_table_mm: F64  # (3,) the WCS origin in the table frame
    gauge_mm: F64  # (T + 1,) gauge length per tool index, NaN for unknown tools and at index -1
    chord_tol_mm: float
    contact_tol_mm: float
    solids: list[Solid]

    def group_poses(self, q: F64) -> list[F64]:
        """(N, 4, 4) world pose of every group frame at (N, A) axis values."""
        return [self.kinematics.body_pose(name, q) for name in self.group_root]

    def relative(self, poses: list[F64], pair: GroupPair) -> F64:
        """(N, 4, 4) pose of the pair's moving group frame in its reference group frame."""
        return np.asarray(invert_rigid(poses[pair.reference]) @ poses[pair.moving])


def _groups(machine: MachineModel) -> dict[str, str]:
    """Body name → the name of its group's root body (nearest ancestor-or-self with a joint, else root)."""
    by_name = {b.name: b for b in machine.bodies}
    out: dict[str, str] = {}
    for b in machine.bodies:
        cur = b
        while cur.joint is None and cur.parent is not None:
            cur = by_name[cur.parent]
        out[b.name] = cur.name
    return out


def build_scene(
    setup: Setup,
    tool_ids: tuple[str, ...],
    *,
    work_offset: str = "G54",
    contact_tol_mm: float | None = None,
    chord_tol_mm: float | None = None,
) -> Scene:
    """The collision scene of `setup` for a stream whose tools are `tool_ids` (AxisStream.tool_ids).

    Args:
        contact_tol_mm: penetration up to this is a touch (default: the setup's `[verify]` value).
        chord_tol_mm: how far polygons and chords may stray from circles and arcs (default half of it).
    """
    machine = setup.machine
    kin = Kinematics(machine)
    tol = setup.verify.contact_tolerance_mm if contact_tol_mm is None else contact_tol_mm
    chord = tol / 2 if chord_tol_mm is None else chord_tol_mm
    group_of = _groups(machine)
    roots = list(dict.fromkeys(group_of[b.name] for b in machine.bodies))
    home = kin.body_poses(machine.home[None, :])
    in_root = {b.name: invert_rigid(home[group_of[b.name]][0]) @ home[b.name][0] for b in machine.bodies}

    solids: list[Solid] = []
    for b in machine.bodies:
        cat = Category.SPINDLE if b.role == "spindle" else Category.MACHINE
        base = in_root[b.name]
        for g in b.geometry:
            if isinstance(g, Box):
                s = box_solid(b.name, cat, b.name, base, g.min_mm, g.max_mm, tol)
            elif isinstance(g, Cylinder):
                pose = base @ _pose(frame_from_z(g.axis), g.base_mm + g.axis * g.length_mm / 2)
                s = cylinder_solid(b.name, cat, b.name, pose, g.radius_mm, g.length_mm, tol)
            else:
                assert isinstance(g, MeshGeometry)
                s = _mesh_solid(b.name, cat, b.name, base, g.mesh)
            s.parent = b.parent
            solids.append(s)

    g54 = setup.work_offset_mcs(work_offset)
    origin_table = np.asarray(machine.mcs_to_table(g54[None, :]), dtype=np.float64)[0]
    table = machine.table_surface.body
    wcs = in_root[table] @ _pose(np.eye(3), origin_table)
    shapes = [(f.name, Category.FIXTURE, f.shape) for f in setup.fixtures]
    if setup.stock is not None:
        shapes.append(("stock", Category.STOCK, setup.stock))
    for name, cat, shape in shapes:
        if isinstance(shape, SetupBox):
            b_ = shape.bounds_mm
            solids.append(box_solid(name, cat, table, wcs, b_[0], b_[1], tol))
        else:
            assert isinstance(shape, SetupMesh)
            solids.append(_mesh_solid(name, cat, table, wcs, shape.mesh))

    spindle = machine.tool_mount.body
    mount = in_root[spindle] @ machine.tool_mount.frame
    gauge = []
    for i, key in enumerate(tool_ids):
        tool = setup.tools.get(key)
        gauge.append(np.nan if tool is None else tool.gauge_length_mm)
        if tool is not None:
            solids += tool_solids(tool, i, spindle, mount, tol)
    group_index = {r: i for i, r in enumerate(roots)}

    def group(s: Solid) -> int:
        return group_index[group_of[s.body]]

    depth = {b.name: 0 for b in machine.bodies}
    for b in machine.bodies:
        if b.parent is not None:
            depth[b.name] = depth[b.parent] + 1
    spindle_group = group_index[group_of[spindle]]
    members: list[list[Solid]] = [[s for s in solids if group(s) == g] for g in range(len(roots))]
    pairs: list[GroupPair] = []
    for ga in range(len(roots)):
        for gb in range(ga + 1, len(roots)):
            meshes = [sum(s.is_mesh for s in members[g]) for g in (ga, gb)]
            if spindle_group in (ga, gb):
                mov = spindle_group
            elif meshes[0] != meshes[1]:
                mov = ga if meshes[0] < meshes[1] else gb
            else:
                mov = ga if depth[roots[ga]] >= depth[roots[gb]] else gb
            ref = gb if mov == ga else ga
            movers, obstacles = members[mov], members[ref]
            checks = [[j for j, o in enumerate(obstacles) if _checked(s, o)] for s in movers]
            keep = [i for i, c in enumerate(checks) if c]
            if not keep:
                continue
            used = sorted({j for i in keep for j in checks[i]})
            remap = {j: k for k, j in enumerate(used)}
            pairs.append(GroupPair(
                moving=mov, reference=ref, solids=[movers[i] for i in keep],
                obstacles=[obstacles[j] for j in used],
                checks=[[remap[j] for j in checks[i]] for i in keep],
            ))
    gauge_arr = np.array([*gauge, np.nan], dtype=np.float64)
    return Scene(kin, roots, pairs, origin_table, gauge_arr, chord, tol, solids)
