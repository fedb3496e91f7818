"""The crash cases of issue 6 on the DMP 45 V: each gives the right kind, line, bodies and first contact.

Streams are made by hand (one sample per programmed point, as a sparse recording would give) or by the
interpreter from a program, so both the long single move and the 4 ms IPO stream are exercised.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from collision_cases import G54, stream_through, write_setup

import vmcheck
from vmcheck.collision import detect_collisions
from vmcheck.machine import bundled_machines
from vmcheck.nc.program import run_program
from vmcheck.types import AxisStream, FindingKind, Severity

GAUGE = 100.0  # EM10 of collision_cases: 40 mm stick-out + 60 mm holder


def _errors(report: object) -> list:
    return [f for f in report.findings if f.severity == Severity.ERROR]  # type: ignore[attr-defined]


def test_a_thin_plate_crossed_by_one_long_rapid_is_found_at_first_contact(tmp_path: Path) -> None:
    # a 1 mm plate standing across the path; the rapid's two samples lie 250 mm either side of it
    setup = write_setup(tmp_path, '[[fixtures]]\nname = "plate"\nbox = { min = [50.0, -60.0, -40.0], '
                                  'max = [51.0, 140.0, 10.0] }\n')
    stream = stream_through([(-200.0, 40.0, -10.0), (300.0, 40.0, -10.0)], gauge_mm=GAUGE, lines=[7, 8])
    report = detect_collisions(stream, setup)
    errors = _errors(report)
    assert [(f.kind, f.bodies, f.line) for f in errors] == [
        (FindingKind.FIXTURE_COLLISION, ("flute", "plate"), 8)
    ]
    f = errors[0]
    # the flute (r = 5) first touches the plate's face x = 50 with its tip at x = 45
    assert f.position is not None
    assert math.dist(f.position, (45.0, 40.0, -10.0)) <= 0.05  # the bound
    assert math.dist(f.position, (45.0, 40.0, -10.0)) <= 0.012  # polygon ≤ 0.005 + bisection ≤ 0.005
    assert f.time_s == pytest.approx((45.0 + 200.0) / 500.0, abs=0.05 / 500.0)
    assert f.depth_mm is not None and f.depth_mm > 0.5


def test_the_plate_crossed_by_an_interpreted_rapid(tmp_path: Path) -> None:
    setup = write_setup(tmp_path, '[[fixtures]]\nname = "plate"\nbox = { min = [50.0, -60.0, -40.0], '
                                  'max = [51.0, 140.0, 10.0] }\n')
    prog = tmp_path / "cross.mpf"
    prog.write_text("T1 D1\nM6\nG54 G0 X-100 Y40 Z50\nG0 Z-10\nG0 X200\nM30\n")
    run = run_program(prog, setup, ipo_s=0.004)
    errors = _errors(detect_collisions(run.stream, setup))
    assert [(f.kind, f.line, f.bodies) for f in errors] == [
        (FindingKind.FIXTURE_COLLISION, 5, ("flute", "plate"))
    ]
    assert errors[0].position is not None
    assert math.dist(errors[0].position, (45.0, 40.0, -10.0)) <= 0.05


VISE = """
[stock]
box = { min = [0.0, 0.0, -30.0], max = [100.0, 80.0, 0.0] }

[[fixtures]]
name = "vise_fixed_jaw"
box = { min = [-10.0, 80.0, -50.0], max = [110.0, 105.0, -5.0] }

[[fixtures]]
name = "vise_moving_jaw"
box = { min = [-10.0, -25.0, -50.0], max = [110.0, 0.0, -5.0] }
"""


def test_a_rapid_into_the_vise_jaw(tmp_path: Path) -> None:
    setup = write_setup(tmp_path, VISE)
    prog = tmp_path / "vise.mpf"
    prog.write_text("T1 D1\nM6\nS5000 M3\nG54 G0 X50 Y-12 Z20\nG0 Z-8\nG0 Z20\nM30\n")
    run = run_program(prog, setup, ipo_s=0.004)
    lines = prog.read_text().splitlines()
    errors = _errors(detect_collisions(run.stream, setup, block_text=lambda _file, n: lines[n - 1]))
    assert [(f.kind, f.line, f.bodies) for f in errors] == [
        (FindingKind.FIXTURE_COLLISION, 5, ("flute", "vise_moving_jaw"))
    ]
    f = errors[0]
    assert f.position is not None and math.dist(f.position, (50.0, -12.0, -5.0)) <= 0.05
    assert f.depth_mm == pytest.approx(3.0, abs=0.05)
    assert f.block == "G0 Z-8"


def test_a_holder_crash_in_a_deep_slot_between_fixtures(tmp_path: Path) -> None:
    # two 50 mm high blocks 30 mm apart: the flute and shank (r 5) fit, the Ø40 holder does not
    body = (
        '[[fixtures]]\nname = "left"\nbox = { min = [-40.0, 0.0, -50.0], max = [-15.0, 80.0, 0.0] }\n'
        '[[fixtures]]\nname = "right"\nbox = { min = [15.0, 0.0, -50.0], max = [40.0, 80.0, 0.0] }\n'
    )
    setup = write_setup(tmp_path, body)
    prog = tmp_path / "deep.mpf"
    prog.write_text("T1 D1\nM6\nS5000 M3\nG54 G0 X0 Y40 Z10\nG1 Z-45 F500\nG0 Z10\nM30\n")
    run = run_program(prog, setup, ipo_s=0.004)
    errors = _errors(detect_collisions(run.stream, setup))
    got = sorted((f.kind, f.line, f.bodies) for f in errors)
    assert got == [
        (FindingKind.HOLDER_COLLISION, 5, ("holder", "left")),
        (FindingKind.HOLDER_COLLISION, 5, ("holder", "right")),
    ]
    for f in errors:
        # the holder face (40 mm above the tip) reaches the blocks' top at tip z = -40
        assert f.position is not None and math.dist(f.position, (0.0, 40.0, -40.0)) <= 0.05
        assert f.depth_mm == pytest.approx(5.0, abs=0.1)


def test_the_spindle_head_hits_the_table_at_low_z(tmp_path: Path) -> None:
    # the bundled machine stops Z 100 mm above the table; this one travels 250 mm further
    assert "dmp45v" in bundled_machines()
    text = (Path(vmcheck.__file__).parent / "machines" / "dmp45v.toml").read_text()
    assert "joint.travel = [-450.0, 0.0]" in text
    (tmp_path / "longz.toml").write_text(text.replace("[-450.0, 0.0]", "[-700.0, 0.0]"))
    setup = write_setup(tmp_path, "", machine="longz.toml")
    # no tool in the spindle: the gauge line goes from 200 mm above the work zero to 230 mm below it;
    # the table surface lies 200 mm below the work zero (G54 Z-350, machine zero 550 above the table)
    stream = stream_through([(0.0, 0.0, 200.0), (0.0, 0.0, -230.0)], gauge_mm=None, lines=[3, 4])
    errors = _errors(detect_collisions(stream, setup))
    assert [(f.kind, f.line, f.bodies) for f in errors] == [
        (FindingKind.MACHINE_COLLISION, 4, ("spindle_head", "table"))
    ]
    f = errors[0]
    assert f.position is not None and math.dist(f.position, (0.0, 0.0, -200.0)) <= 0.05
    assert f.depth_mm == pytest.approx(30.0, abs=0.1)
    assert G54[2] == -350.0


SLOT_TOOL = """
[[tools]]
number = 1
type = "flat"
diameter = 10.0
flute_length = 10.0
length = 40.0
shank_diameter = 10.0
holder = [{ diameter = 40.0, length = 60.0 }]
"""


def test_no_false_positive_when_the_shank_is_exactly_as_wide_as_the_slot(tmp_path: Path) -> None:
    # a slot 10 mm wide and 25 mm deep: cut in the stock in three passes, and formed by two fixture blocks
    # touching the shank on both sides; the shank (Ø10, above the 10 mm flutes) rides in it at the end
    body = (
        "[stock]\nbox = { min = [0.0, 0.0, -40.0], max = [100.0, 60.0, 0.0] }\n"
        '[[fixtures]]\nname = "left"\nbox = { min = [120.0, 0.0, -40.0], max = [145.0, 60.0, 0.0] }\n'
        '[[fixtures]]\nname = "right"\nbox = { min = [155.0, 0.0, -40.0], max = [180.0, 60.0, 0.0] }\n'
    )
    setup = write_setup(tmp_path, body, tools=SLOT_TOOL)
    del setup
    prog = tmp_path / "slot.mpf"
    prog.write_text(
        "T1 D1\nM6\nS6000 M3\nG54 G0 X-10 Y30 Z5\nG1 Z-8 F300\nG1 X110 F800\nG1 Z-16\nG1 X-10\n"
        "G1 Z-25\nG1 X110\nG0 Z5\nG0 X150 Y30\nG1 Z-25 F300\nG1 Y5\nG1 Y55\nG0 Z5\nM30\n"
    )
    from vmcheck.pipeline.verify import verify

    result = verify(prog, setup=tmp_path / "setup.toml", resolution_mm=0.25)
    assert result.errors == [], [f.message for f in result.errors]
    assert "collision_s" in result.timings_s


def _rotary_table_machine(folder: Path) -> None:
    """The DMP 45 V with a rotary C table (about the table centre), written next to the setup."""
    text = (Path(vmcheck.__file__).parent / "machines" / "dmp45v.toml").read_text()
    text = text.replace('axes = ["X", "Y", "Z"]', 'axes = ["X", "Y", "Z", "C"]')
    text = text.replace("change_position = [0.0, 0.0, 0.0]", "change_position = [0.0, 0.0, 0.0, 0.0]")
    joint = (
        'table_surface.y = [-250.0, 250.0]\njoint.axis = "C"\njoint.direction = [0.0, 0.0, 1.0]\n'
        "joint.travel = [-360.0, 360.0]\njoint.home = 0.0\njoint.rapid_mm_min = 7200.0\n"
        "joint.accel_mm_s2 = 2000.0\njoint.jerk_mm_s3 = 20000.0\njoint.stiffness_n_um = 20.0\n"
    )
    assert "table_surface.y = [-250.0, 250.0]\n" in text
    (folder / "rotary.toml").write_text(text.replace("table_surface.y = [-250.0, 250.0]\n", joint))


def test_a_rotary_table_turns_a_post_into_the_tool(tmp_path: Path) -> None:
    _rotary_table_machine(tmp_path)
    # WCS origin: table frame (0, -25, 200), so the C pivot (the table centre) is at WCS (0, 25); a post
    # 100 mm from it along +x, the tool 100 mm from it along +y: turning C by +90° brings the post there
    body = '[[fixtures]]\nname = "post"\nbox = { min = [95.0, 20.0, -200.0], max = [105.0, 30.0, -30.0] }\n'
    setup = write_setup(tmp_path, body, machine="rotary.toml")
    tip = np.array(G54) + np.array([0.0, 125.0, -50.0 + GAUGE])
    pos = np.array([[*tip, 0.0], [*tip, 120.0]])
    stream = AxisStream.from_positions(np.array([0, 12 * 10**9]), ("X", "Y", "Z", "C"), pos,
                                       tool=np.zeros(2, np.int16), line=np.array([1, 2], np.int32),
                                       tool_ids=("1",))
    errors = _errors(detect_collisions(stream, setup))
    assert [(f.kind, f.line, f.bodies) for f in errors] == [
        (FindingKind.FIXTURE_COLLISION, 2, ("flute", "post"))
    ]
    c_found = errors[0].time_s * 10.0  # 120° in 12 s
    # analytic: relative to the table the tool centre turns to angle 90° − C at 100 mm from the pivot; the
    # flute (r 5) first touches the post's square x 95..105, y −5..5 (pivot frame)
    c = np.linspace(60.0, 90.0, 300_001)
    a = np.radians(90.0 - c)
    px, py = 100 * np.cos(a), 100 * np.sin(a)
    dx = np.maximum(np.maximum(95.0 - px, px - 105.0), 0.0)
    dy = np.maximum(np.maximum(-5.0 - py, py - 5.0), 0.0)
    c_true = float(c[np.argmax(np.hypot(dx, dy) <= 5.0)])
    assert abs(c_found - c_true) * math.pi / 180 * 100.0 <= 0.05, (c_found, c_true)


def test_a_holder_in_the_stock_is_reported_once() -> None:
    # pocket_holder.mpf: the heightfield reports the Ø27 holder nose entering the block; the collision
    # engine leaves tool parts against the stock to it, so there is exactly one holder finding
    from vmcheck.pipeline.verify import verify

    folder = Path(__file__).resolve().parents[1] / "reference_parts" / "pocket"
    result = verify(folder / "pocket_holder.mpf", setup=folder / "setup_short.toml", resolution_mm=0.25)
    holder = [f for f in result.errors if f.kind is FindingKind.HOLDER_COLLISION]
    assert [(f.line, f.bodies) for f in holder] == [(53, ("holder", "stock"))]
