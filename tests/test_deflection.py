"""Cutting force and deflection: closed forms of the cantilever and of Kienzle's mean force, engagement
from the stock, and the slotting case whose wall error is the analytic tip deflection."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate, special  # type: ignore[import-untyped]

from vmcheck.checks.cutting_force import RADIAL_RATIO, cutting_forces, mean_force
from vmcheck.checks.deflection import (
    EFFECTIVE_DIAMETER,
    cantilever_mm,
    machine_compliance_mm_n,
    tool_compliance_mm_n,
)
from vmcheck.cli import EXIT_BAD_INPUT, run
from vmcheck.files import MemorySource
from vmcheck.pipeline.deflect import as_cut
from vmcheck.removal.base import StockGrid, ToolPath
from vmcheck.removal.heightfield import HeightfieldRemover
from vmcheck.removal.toolpath import tool_shape
from vmcheck.setup import Setup, setup_from_dict
from vmcheck.setup.materials import Material

C45 = Material("C45", 2220.0, 0.14, bundled=True)


def slot_setup(stock: tuple[list[float], list[float]], *, d: float = 6.0, length: float = 30.0,
               material: str = "carbide") -> Setup:
    spec: dict[str, Any] = {
        "machine": {"model": "dmp45v"},
        "work_offsets": {"G54": [-300.0, -250.0, -400.0]},
        "stock": {"box": {"min": stock[0], "max": stock[1]}},
        "tools": [{"number": 1, "type": "flat", "diameter": d, "flute_length": 15.0, "length": length,
                   "flutes": 2, "tool_material": material}],
        "material": {"name": "C45"},
    }
    return setup_from_dict(spec, source=MemorySource({}))


def line_path(setup: Setup, pts: np.ndarray, feed_mm_min: float, rpm: float) -> ToolPath:
    s = pts.shape[0] - 1
    tool = setup.tools.get("1")
    assert tool is not None
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    t = np.concatenate([[0.0], np.cumsum(seg / (feed_mm_min / 60.0))])
    return ToolPath(
        start=pts[:-1].copy(), end=pts[1:].copy(), arc_centre=np.full((s, 3), np.nan),
        arc_normal=np.zeros((s, 3)), arc_sweep=np.zeros(s), tool=np.zeros(s, np.int16),
        motion=np.full(s, 2, np.uint8), spindle_rpm=np.full(s, rpm), line=np.arange(1, s + 1, dtype=np.int32),
        file=np.zeros(s, np.int16), t0_s=t[:-1], t1_s=t[1:], sample0=np.arange(s),
        tools=(tool_shape(tool, "1"),), files=("t.mpf",),
    )


# -- closed forms ------------------------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(st.floats(1.0, 500.0), st.floats(10.0, 100.0), st.floats(0.0, 1.0))
def test_cantilever_is_the_beam_equation(force: float, length: float, s: float) -> None:
    e_gpa, inertia = 600.0, 50.0
    u = cantilever_mm(force, length, e_gpa, inertia, s * length)
    # the tip value, zero at the clamp, and the beam equation E I u'' = M = F (l − x)·… checked numerically
    assert cantilever_mm(force, length, e_gpa, inertia, 0.0) == pytest.approx(
        force * length**3 / (3 * e_gpa * 1e3 * inertia))
    assert cantilever_mm(force, length, e_gpa, inertia, length) == pytest.approx(0.0, abs=1e-12)
    h = 1e-3 * length
    x = min(max(s * length, h), length - h)
    u_at = [cantilever_mm(force, length, e_gpa, inertia, x + k * h) for k in (-1, 0, 1)]
    curv = (u_at[0] - 2 * u_at[1] + u_at[2]) / h**2
    assert curv * e_gpa * 1e3 * inertia == pytest.approx(force * x, rel=1e-4)  # moment F·x about the tip
    assert 0.0 <= u <= force * length**3 / (3 * e_gpa * 1e3 * inertia) + 1e-12


def test_tool_compliance_uses_the_effective_diameter() -> None:
    d_eff = EFFECTIVE_DIAMETER * 10.0
    inertia = math.pi * d_eff**4 / 64
    assert tool_compliance_mm_n(10.0, 50.0, 600.0) == pytest.approx(50.0**3 / (3 * 600e3 * inertia))


def test_machine_springs_come_from_the_machine_file() -> None:
    s = slot_setup(([0.0, 0.0, -10.0], [10.0, 10.0, 0.0]))
    k = {a: float(s.machine.stiffness_n_um[s.machine.axis_index(a)]) for a in "XYZ"}
    np.testing.assert_allclose(machine_compliance_mm_n(s.machine), [1 / (k[a] * 1e3) for a in "XYZ"])


def slot_force_closed_form(fz: float, b: float, flutes: int, m: Material) -> tuple[float, float]:
    """Full immersion (φ 0 … π): ∫ sin^(2−mc) = B(½, (3−mc)/2), ∫ sin^(1−mc) cos = 0."""
    k = m.kc11_n_mm2 * b * fz ** (1 - m.mc)
    beta = special.beta(0.5, (3 - m.mc) / 2)
    return -flutes / (2 * math.pi) * RADIAL_RATIO * k * beta, flutes / (2 * math.pi) * k * beta


@pytest.mark.parametrize(("phi_in", "phi_out"), [(0.0, math.pi), (0.0, math.pi / 3), (math.pi / 2, math.pi)])
def test_mean_force_is_the_kienzle_integral(phi_in: float, phi_out: float) -> None:
    fz, b = 0.05, 3.0

    def comp(sel: int) -> float:
        def f(phi: float) -> float:
            ft = C45.kc11_n_mm2 * b * (fz * math.sin(phi)) ** (1 - C45.mc)
            fr = RADIAL_RATIO * ft
            if sel == 0:
                return -ft * math.cos(phi) - fr * math.sin(phi)
            return ft * math.sin(phi) - fr * math.cos(phi)

        return 2 / (2 * math.pi) * integrate.quad(f, phi_in, phi_out)[0]

    fx, fy = mean_force(fz, b, phi_in, phi_out, 2, C45)
    assert fx == pytest.approx(comp(0), rel=1e-4)
    assert fy == pytest.approx(comp(1), rel=1e-4)
    if (phi_in, phi_out) == (0.0, math.pi):
        assert (fx, fy) == pytest.approx(slot_force_closed_form(fz, b, 2, C45), rel=1e-4)


# -- engagement from the stock -----------------------------------------------------------------------


def test_engagement_of_a_slot_and_of_a_side_cut() -> None:
    s = slot_setup(([0.0, -10.0, -10.0], [30.0, 10.0, 0.0]))
    assert s.stock is not None
    hf = HeightfieldRemover(s.stock, resolution_mm=0.05)
    # a slot along +X at y = 0, 3 mm deep, then a side cut back along −X with 1.5 mm radial depth on its right
    xs = np.linspace(-5.0, 35.0, 41)
    slot = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, -3.0)])
    side = np.column_stack([xs[::-1], np.full_like(xs, 4.5), np.full_like(xs, -2.0)])
    pts = np.vstack([slot, side])
    path = line_path(s, pts, 300.0, 3000.0)
    eng = cutting_forces(path, hf.stock_grid(), s, C45)
    fz = 300.0 / 3000.0 / 2
    np.testing.assert_allclose(eng.fz_mm[eng.fz_mm > 0], fz, rtol=1e-9)
    mid_slot = 20  # x 15 … 16
    assert eng.axial_mm[mid_slot] == pytest.approx(3.0, abs=1e-3)
    assert eng.phi_in[mid_slot] == pytest.approx(0.0, abs=0.05)
    assert eng.phi_out[mid_slot] == pytest.approx(math.pi, abs=0.05)
    ref = slot_force_closed_form(fz, 3.0, 2, C45)
    np.testing.assert_allclose(eng.force_n[mid_slot, :2], ref, rtol=0.01)
    # side cut, feed −X at y = 4.5 above the slot: the cutter spans y 1.5 … 7.5, the material is y > 3 on
    # the feed's right, so M3 is down milling: exit at π, entry at π − acos((R − ae)/R)
    k = 41 + 20
    ae = 7.5 - 3.0
    assert eng.axial_mm[k] == pytest.approx(2.0, abs=1e-3)
    assert eng.phi_out[k] == pytest.approx(math.pi, abs=0.05)
    assert eng.phi_in[k] == pytest.approx(math.pi - math.acos((3.0 - ae) / 3.0), abs=0.06)


# -- the slotting validation case --------------------------------------------------------------------


def _walls(grid: StockGrid, x: float, below: float) -> tuple[float, float]:
    """y of the slot's two walls at column x: the outer edges of the cells cut below `below`."""
    xs, ys = grid.cell_centres()
    i = int(np.argmin(np.abs(xs - x)))
    cut = np.flatnonzero(grid.top[:, i] < below)
    return float(ys[cut[0]] - grid.cell_mm / 2), float(ys[cut[-1]] + grid.cell_mm / 2)


def test_slot_wall_error_is_the_analytic_deflection() -> None:
    """Full-immersion slot, flat carbide D6 with 30 mm stick-out in C45: the as-cut walls move sideways by
    the mean force's F_y times tool tip compliance plus the Y axis's, within 10 %."""
    res = 0.01
    s = slot_setup(([0.0, -5.0, -10.0], [20.0, 5.0, 0.0]))
    assert s.stock is not None
    xs = np.linspace(-5.0, 25.0, 31)
    pts = np.column_stack([xs, np.zeros_like(xs), np.full_like(xs, -3.0)])
    path = line_path(s, pts, 300.0, 3000.0)
    nominal = HeightfieldRemover(s.stock, resolution_mm=res)
    nominal.cut(path)
    run = as_cut(path, s, nominal.stock_grid(copy=False), resolution_mm=res)

    fz = 300.0 / 3000.0 / 2
    _, fy = slot_force_closed_form(fz, 3.0, 2, C45)
    tool = s.tools.get("1")
    assert tool is not None
    d_eff = EFFECTIVE_DIAMETER * tool.diameter_mm
    tip = fy * tool.length_mm**3 / (3 * tool.young_modulus_gpa * 1e3 * math.pi * d_eff**4 / 64)
    machine = fy / (float(s.machine.stiffness_n_um[s.machine.axis_index("Y")]) * 1e3)
    expected = tip + machine  # mm, +Y: M3 slotting pushes the tool to the feed's left
    assert expected > 0.05  # well above the cell size, so the heightfield can show it

    lo0, hi0 = _walls(nominal.stock_grid(), 10.0, -2.5)
    lo1, hi1 = _walls(run.grid, 10.0, -2.5)
    assert hi0 - lo0 == pytest.approx(6.0, abs=2 * res)
    for shift in (lo1 - lo0, hi1 - hi0):
        assert shift == pytest.approx(expected, rel=0.10)
    fig = run.figures
    force = math.hypot(*slot_force_closed_form(fz, 3.0, 2, C45))
    assert fig["max_force_n"] == pytest.approx(force, rel=0.02)
    assert fig["max_tool_um"] == pytest.approx(force * tip / fy * 1e3, rel=0.02)
    print(f"slot: expected wall shift {expected * 1e3:.1f} µm, simulated {(lo1 - lo0) * 1e3:.1f} / "
          f"{(hi1 - hi0) * 1e3:.1f} µm; F = {fig['max_force_n']:.1f} N")


# -- verify --deflection, end to end -----------------------------------------------------------------

SLOT_SETUP = """
[machine]
model = "dmp45v"

[stock]
box = { min = [0.0, -10.0, -10.0], max = [40.0, 10.0, 0.0] }

[[tools]]
number = 1
type = "flat"
diameter = 6.0
flute_length = 15.0
length = 30.0
flutes = 2
tool_material = "carbide"
holder = [{ diameter = 40.0, length = 80.0 }]   # the spindle nose stays within the Z travel
"""

SLOT_PROGRAM = """N10 G90 G94 G17 G71
N20 T1 D1
N30 M6
N40 S3000 M3
N50 G54 G0 X-5 Y0
N60 G0 Z1
N70 G1 Z-3 F300
N80 G1 X45
N90 G0 Z20
N100 M30
"""


def test_verify_deflection_reports_the_slot_force(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    prog = tmp_path / "slot.mpf"
    prog.write_text(SLOT_PROGRAM)
    setup = tmp_path / "setup.toml"
    setup.write_text(SLOT_SETUP)
    report = tmp_path / "r.json"
    assert run(["verify", str(prog), "--setup", str(setup), "--deflection"]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "[material]" in err[0] and "Traceback" not in err[0]

    setup.write_text(SLOT_SETUP + '\n[material]\nname = "C45"\n')
    run(["verify", str(prog), "--setup", str(setup), "--report", str(report)])
    assert "deflection" not in json.loads(report.read_text())
    run(["verify", str(prog), "--setup", str(setup), "--deflection", "--report", str(report)])
    d = json.loads(report.read_text())["deflection"]
    assert set(d) >= {"max_force_n", "max_tool_um", "max_machine_um", "max_total_um"}
    force = math.hypot(*slot_force_closed_form(300.0 / 3000.0 / 2, 3.0, 2, C45))
    assert d["max_force_n"] == pytest.approx(force, rel=0.03)
    assert d["max_total_um"] >= d["max_tool_um"] > d["max_machine_um"] > 0.0


def test_measured_forces_replace_the_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A dynamometer CSV (force on the workpiece) drives the deflection without a [material]."""
    prog = tmp_path / "slot.mpf"
    prog.write_text(SLOT_PROGRAM)
    setup = tmp_path / "setup.toml"
    setup.write_text(SLOT_SETUP)
    csv_file = tmp_path / "dyn.csv"
    csv_file.write_text("# Kistler 9257B, table frame = WCS\ntime_s,fx_n,fy_n,fz_n,trigger\n"
                        "0.0,0.0,-200.0,0.0,1\n1000.0,0.0,-200.0,0.0,1\n")
    report = tmp_path / "r.json"
    run(["verify", str(prog), "--setup", str(setup), "--forces", str(csv_file), "--report", str(report)])
    d = json.loads(report.read_text())["deflection"]
    assert d["max_force_n"] == pytest.approx(200.0)
    assert d["max_tool_um"] == pytest.approx(200.0 * tool_compliance_mm_n(6.0, 30.0, 600.0) * 1e3, rel=1e-6)
    assert d["max_machine_um"] == pytest.approx(200.0 / 30.0, rel=1e-6)  # the DMP 45 V's Y: 30 N/µm

    csv_file.write_text("time_s,fx_n,fy_n,fz_n\n0.0,1.0,2.0,3.0\n0.5,1.0,x,3.0\n")
    assert run(["verify", str(prog), "--setup", str(setup), "--forces", str(csv_file)]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip().splitlines()[0]
    assert "dyn.csv:3:9: fy_n: 'x' is not a finite number" in err


def test_deflection_findings_name_the_line_that_cut_out_of_tolerance(tmp_path: Path) -> None:
    """Against the slot as designed, the deflected cut gouges one wall and leaves material on the other:
    both are `deflection` findings of line 8 (N80), and the nominal cut has no finding at all."""
    prog = tmp_path / "slot.mpf"
    prog.write_text(SLOT_PROGRAM)
    setup = tmp_path / "setup.toml"
    setup.write_text(SLOT_SETUP + '\n[material]\nname = "C45"\n')
    parts = [((-1, -10, -10), (41, -3, 0)), ((-1, 3, -10), (41, 10, 0)), ((-1, -3, -10), (41, 3, -3))]
    boxes = [trimesh.creation.box(bounds=np.array(b, dtype=float)) for b in parts]
    target = tmp_path / "slot.stl"
    trimesh.util.concatenate(boxes).export(target)
    report = tmp_path / "r.json"
    args = ["verify", str(prog), "--setup", str(setup), "--target", str(target), "--report", str(report)]
    run(args)
    assert json.loads(report.read_text())["findings"] == []
    run([*args, "--deflection"])
    rep = json.loads(report.read_text())
    found = [f for f in rep["findings"] if f["kind"] == "deflection"]
    assert len(found) == 2 and {f["line"] for f in found} == {8}  # the gouged wall and the leftover one
    shift_mm = rep["deflection"]["max_total_um"] / 1e3
    assert max(f["depth_mm"] for f in found) == pytest.approx(shift_mm, abs=0.06)  # cells of 0.1 mm
    assert "deflection" in rep["checks"]
