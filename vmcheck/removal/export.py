"""Writing the as-cut solid for CAD tools: STL (binary) or 3MF, through trimesh."""

from __future__ import annotations

from pathlib import Path

import manifold3d as mf
import trimesh

from vmcheck.errors import UsageError

__all__ = ["EXPORT_SUFFIXES", "check_export_path", "write_solid"]

EXPORT_SUFFIXES = {".stl": "stl", ".3mf": "3mf"}


def check_export_path(path: Path) -> str:
    """The trimesh file type for `path`, checked before any work is done.

    Raises:
        UsageError: an unsupported suffix, or a folder that does not exist.
    """
    path = Path(path)
    kind = EXPORT_SUFFIXES.get(path.suffix.lower())
    if kind is None:
        raise UsageError(f"--export-stock {path}: write .stl or .3mf, not {path.suffix or 'no suffix'}")
    if not path.parent.is_dir():
        raise UsageError(f"--export-stock {path}: the folder {path.parent} does not exist")
    return kind


def write_solid(solid: mf.Manifold, path: Path) -> int:
    """Write `solid` (mm) to `path` by its suffix (see `check_export_path`); returns the triangle count."""
    kind = check_export_path(path)
    mesh = solid.to_mesh()
    tm = trimesh.Trimesh(mesh.vert_properties[:, :3], mesh.tri_verts, process=False)
    tm.export(path, file_type=kind)
    return len(tm.faces)
