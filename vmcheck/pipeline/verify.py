"""`vmcheck verify`: a recording or a program, through the machine model and the material remover, into
findings and reports.

Data flows one way (design.md §1): input → AxisStream → tool path in the WCS → remover and checks →
deviation from the target → `VerifyResult` → JSON / JUnit / terminal.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Literal

import numpy as np

from vmcheck.checks.deviation import DeviationResult, compare
from vmcheck.checks.limits import overtravel_findings
from vmcheck.checks.solid_deviation import SolidDeviationResult
from vmcheck.checks.stock_checks import stock_findings
from vmcheck.checks.target import load_target
from vmcheck.errors import UsageError
from vmcheck.nc.program import run_program
from vmcheck.pipeline.exact_checks import exact_checks
from vmcheck.pipeline.outputs import refuse_inputs_as_output
from vmcheck.recording import read_recording
from vmcheck.removal.base import Remover, ToolPath
from vmcheck.removal.exact import DEFAULT_CHORD_TOL_MM, DEFAULT_FACET_TOL_MM, ExactRemover
from vmcheck.removal.export import check_export_path
from vmcheck.removal.heightfield import HeightfieldRemover
from vmcheck.removal.toolpath import toolpath_from_stream
from vmcheck.report.json_report import write_json
from vmcheck.report.junit import write_junit
from vmcheck.report.model import VerifyResult
from vmcheck.setup import Setup, load_setup, load_setup_from
from vmcheck.types import AxisStream, Finding

__all__ = ["DEFAULT_RESOLUTION_MM", "RemoverName", "verify"]

RemoverName = Literal["heightfield", "exact", "both"]
DEFAULT_RESOLUTION_MM = 0.1
SETUP_ATTACHMENT = "setup.toml"


@dataclass(frozen=True)
class _Input:
    """What verify needs from its input, wherever it came from."""

    stream: AxisStream
    setup: Setup
    texts: dict[str, list[str]]  # program file name → lines, for the findings' block text
    machining_time_s: float
    warnings: list[str]


def _load(path: Path, setup_path: Path | None, ipo_s: float) -> _Input:
    if path.suffix.lower() == ".mcap":
        rec = read_recording(path)
        setup = (
            load_setup(setup_path)
            if setup_path is not None
            else load_setup_from(rec.source(), SETUP_ATTACHMENT)
        )
        texts = {
            name: data.decode("utf-8", "replace").splitlines()
            for name, data in rec.attachments_under("program/").items()
        }
        return _Input(rec.stream, setup, texts, rec.stream.duration_s, list(rec.warnings))
    if setup_path is None:
        raise UsageError(
            f"verify {path.name}: a program needs --setup SETUP.toml (a recording carries its own)"
        )
    setup = load_setup(setup_path)
    run = run_program(path, setup, ipo_s=ipo_s)
    texts = {path.name: run.text.splitlines()}
    for sub in run.interpretation.stats.subprogram_paths:
        texts[sub.name] = sub.read_text("utf-8", "replace").splitlines()
    return _Input(run.stream, setup, texts, run.machining_time_s, [])


def _timed(finding: Finding, path: ToolPath) -> Finding:
    """A deviation finding names the line that cut there: give it the time that line first cut."""
    if finding.line <= 0 or len(path) == 0:
        return finding
    hits = np.flatnonzero(path.line == finding.line)
    return replace(finding, time_s=float(path.t0_s[hits[0]])) if hits.size else finding


def _block_text(texts: dict[str, list[str]], files: tuple[str, ...]) -> Callable[[int, int], str]:
    def text(file: int, line: int) -> str:
        lines = texts.get(files[file] if 0 <= file < len(files) else "", [])
        return lines[line - 1].strip() if 0 < line <= len(lines) else ""

    return text


def verify(
    input_path: Path,
    *,
    setup: Path | None = None,
    target: Path | None = None,
    remover: RemoverName = "heightfield",
    resolution_mm: float | None = None,
    tolerance_mm: float | None = None,
    report_json: Path | None = None,
    junit: Path | None = None,
    ipo_s: float = 0.004,
    chord_tol_mm: float | None = None,
    facet_tol_mm: float | None = None,
    export_stock: Path | None = None,
) -> VerifyResult:
    """Verify a recording (`.mcap`) or an NC program against its setup and, when given, the target part.

    `remover`: "heightfield", "exact" (a manifold3d solid; `chord_tol_mm` for arcs,
    `facet_tol_mm` for the polygonised cutters) or "both" (the exact
    deviation plus `remover_disagreement` findings where the engines differ); `export_stock` writes the
    as-cut solid (exact and both only).
    """
    refuse_inputs_as_output([report_json, junit, export_stock], [input_path, setup, target])
    if export_stock is not None and remover == "heightfield":
        raise UsageError("--export-stock writes the exact solid: use it with --remover exact or both")
    if export_stock is not None:
        check_export_path(export_stock)
    timings: dict[str, float] = {}
    t = time.perf_counter()
    inp = _load(input_path, setup, ipo_s)
    timings["input_s"] = time.perf_counter() - t
    s = inp.setup
    thresholds = s.verify
    gouge_tol = tolerance_mm if tolerance_mm is not None else thresholds.gouge_tolerance_mm
    leftover_tol = tolerance_mm if tolerance_mm is not None else thresholds.leftover_tolerance_mm
    resolution = resolution_mm or DEFAULT_RESOLUTION_MM
    stream = inp.stream
    block = _block_text(inp.texts, stream.files)
    warnings = list(inp.warnings)

    t = time.perf_counter()
    findings: list[Finding] = list(overtravel_findings(stream, s.machine, block_text=block))
    path = toolpath_from_stream(stream, s)
    timings["toolpath_s"] = time.perf_counter() - t
    deviation: DeviationResult | SolidDeviationResult | None = None
    checks = ["overtravel"]
    if s.stock is None:
        warnings.append("the setup has no [stock]: only the machine limits were checked")
        if target is not None:
            warnings.append("--target ignored: without a stock there is nothing to compare")
    else:
        t = time.perf_counter()
        hf: Remover = (
            HeightfieldRemover(s.stock, resolution_mm=resolution)
            if remover == "heightfield"
            else ExactRemover(
                s.stock,
                resolution_mm=resolution,
                chord_tol_mm=chord_tol_mm or DEFAULT_CHORD_TOL_MM,
                facet_tol_mm=facet_tol_mm or DEFAULT_FACET_TOL_MM,
            )
        )
        cut = hf.cut(path)
        timings["remove_s"] = time.perf_counter() - t
        findings += stock_findings(
            path, cut, contact_tolerance_mm=thresholds.contact_tolerance_mm, block_text=block
        )
        checks += ["rapid_in_material", "spindle_off_cut", "shank_collision", "holder_collision"]
        if isinstance(hf, ExactRemover):
            mesh = None
            if target is not None:
                mesh, target_warnings = load_target(target)
                warnings += target_warnings
            outcome = exact_checks(
                hf,
                target=mesh,
                gouge_tol_mm=gouge_tol,
                leftover_tol_mm=leftover_tol,
                cross=remover == "both",
                export_stock=export_stock,
                files=stream.files,
            )
            deviation = outcome.deviation
            findings += [_timed(f, path) for f in outcome.findings]
            checks += outcome.checks
            warnings += outcome.warnings
            timings.update(outcome.timings_s)
        elif target is not None:
            t = time.perf_counter()
            mesh, target_warnings = load_target(target)
            warnings += target_warnings
            deviation = compare(
                hf.stock_grid(),
                mesh,
                gouge_tol_mm=gouge_tol,
                leftover_tol_mm=leftover_tol,
                files=stream.files,
            )
            findings += [_timed(f, path) for f in deviation.findings]
            checks += ["gouge", "leftover"]
            timings["deviation_s"] = time.perf_counter() - t
    result = VerifyResult.build(
        input=str(input_path),
        remover=remover,
        resolution_mm=resolution,
        machining_time_s=inp.machining_time_s,
        samples=len(stream),
        lines=sum(len(v) for v in inp.texts.values()),
        findings=findings,
        deviation=deviation,
        checks=tuple(checks),
        work_offsets={k: list(map(float, v)) for k, v in s.work_offsets.items()},
        placed_automatically=s.placed_automatically,
        timings_s=timings,
        warnings=warnings,
    )
    if report_json is not None:
        write_json(result, report_json)
    if junit is not None:
        write_junit(result, junit)
    return result
