"""The watch look-ahead without a program: straight on at the current velocity (no server needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from vmcheck.live.watch import Lookahead, segments_hit_box
from vmcheck.setup import load_setup
from vmcheck.types import AxisStream

SETUP = Path(__file__).resolve().parent.parent / "reference_parts" / "pocket" / "setup.toml"


def _piece(z_wcs_tip: list[float], dt_s: float, feed: float) -> tuple[AxisStream, float]:
    setup = load_setup(SETUP)
    g54 = setup.work_offset_mcs("G54")
    length = setup.tools["1"].gauge_length_mm
    n = len(z_wcs_tip)
    pos = np.tile(g54 + [50.0, 40.0, 0.0], (n, 1))
    pos[:, 2] = g54[2] + np.asarray(z_wcs_tip) + length
    t = (np.arange(n) * dt_s * 1e9).astype(np.int64)
    return AxisStream.from_positions(
        t,
        ("X", "Y", "Z"),
        pos,
        tool=np.zeros(n, np.int16),
        feed_mm_min=np.full(n, feed),
        line=np.full(n, 7, np.int32),
        edge=np.ones(n, np.int16),
    ), length


def test_rapid_towards_the_block_is_imminent_and_a_feed_is_not() -> None:
    look = Lookahead(load_setup(SETUP), reaction_s=0.5)
    piece, _ = _piece([150.0, 100.0], 0.1, feed=1000.0)  # 500 mm/s down, block top 100 mm below
    hit = look.check(AxisStream(**{**piece.__dict__, "tool_ids": ("1",)}))
    assert hit is not None and "rapid into the stock" in hit.reason and 0.15 < hit.in_s <= 0.3
    slow = Lookahead(load_setup(SETUP), reaction_s=0.5)
    piece, _ = _piece([2.0, 1.0], 0.1, feed=1000.0)  # 10 mm/s = 600 mm/min < the programmed feed: cutting
    assert slow.check(AxisStream(**{**piece.__dict__, "tool_ids": ("1",)})) is None


@given(st.lists(st.floats(-50, 50), min_size=6, max_size=6))
def test_slab_test_agrees_with_dense_sampling(v: list[float]) -> None:
    a, b = np.array([v[:3]]), np.array([v[3:]])
    lo, hi = np.array([-10.0, -10.0, -10.0]), np.array([10.0, 10.0, 10.0])
    s = np.linspace(0, 1, 20001)[:, None]
    pts = a + s * (b - a)
    dense = bool(np.any(np.all((pts >= lo - 1e-9) & (pts <= hi + 1e-9), axis=1)))
    hit = bool(segments_hit_box(a, b, lo, hi)[0])
    if dense:
        assert hit
    if hit and not dense:  # only a graze thinner than the sampling step
        d = np.min(np.max(np.maximum(lo - pts, pts - hi), axis=1))
        assert d < 0.01
