"""Collision detection of the whole machine, tool assembly and setup with python-fcl, with no tunnelling.

Layer 6 beside `checks` (design.md §2): reads the machine, setup and tooling models and an AxisStream.
See docs/collision.md for what is checked against what and the continuous guarantee.
"""

from vmcheck.collision.detect import CollisionReport, CollisionStats, detect_collisions
from vmcheck.collision.scene import Scene, build_scene
from vmcheck.collision.solids import Category, Solid

__all__ = [
    "Category",
    "CollisionReport",
    "CollisionStats",
    "Scene",
    "Solid",
    "build_scene",
    "detect_collisions",
]
