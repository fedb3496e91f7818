"""SINUMERIK Trace XML import: the committed excerpt of a real export, and the full export when present."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vmcheck.cli import EXIT_BAD_INPUT, EXIT_OK, run
from vmcheck.live.trace_xml import EVENT_IPO, EVENT_SERVO, TraceError, held_values, read_trace
from vmcheck.recording import read_recording

ROOT = Path(__file__).resolve().parent.parent
EXCERPT = ROOT / "tests" / "data" / "trace" / "emg_test_excerpt.xml"
FULL = ROOT.parent / "shared" / "data" / "sinumerik-trace" / "Tav23362_2140_frenata_15_4_26_EmgTest.xml"


def test_excerpt_signals_rates_and_sparse_rows() -> None:
    tr = read_trace(EXCERPT)
    assert tr.version == "01.00.03.02"
    assert tr.start_time == "2012-01-20T20:01:47.526Z"
    assert tr.sample_rates_s["servoSampleRate"] == 0.002 and tr.sample_rates_s["ipo1SampleRate"] == 0.004
    assert len(tr.signals) == 10
    assert {s.index for s in tr.signals} == {7} and {s.unit for s in tr.signals} == {1}
    pos = tr.signal("measPos1", 7)
    assert pos is not None and pos.event == EVENT_IPO and pos.units_type == "posn"
    assert pos.t_s[0] == pytest.approx(0.002) and pos.values[0] == pytest.approx(-0.0056)
    assert np.allclose(np.diff(pos.t_s), 0.004)  # an IPO signal: every 4 ms
    curr = tr.signal("nckServoDataActCurr32")
    assert curr is not None and curr.event == EVENT_SERVO
    # rows carry changed values only: the following error is absent from some rows and holds its value
    flw = tr.signal("nckServoDataFlwErr64")
    assert flw is not None and len(flw.t_s) < 305
    held = held_values(flw, [0.0, 0.001, 0.002, 0.003])
    assert held[1] == held[0] and held[3] == held[2]
    assert set(tr.axis_positions()) == {7} and tr.axis_positions()[7].variable == "measPos1"


@pytest.mark.skipif(not FULL.exists(), reason="the full export lives in ../shared beside a checkout")
def test_full_real_export() -> None:
    tr = read_trace(FULL)
    pos = tr.signal("measPos1", 7)
    assert pos is not None and len(pos.t_s) == 11354  # = the file's datapointCount for f8
    assert tr.duration_s == pytest.approx(45.416)
    assert pos.values[-1] == pytest.approx(179.99236)


def test_record_trace_round_trip(tmp_path: Path) -> None:
    out = tmp_path / "trace.mcap"
    setup = ROOT / "reference_parts" / "pocket" / "setup.toml"
    assert run(["record", "--trace", str(EXCERPT), "-o", str(out), "--setup", str(setup)]) == EXIT_OK
    rec = read_recording(out)
    assert rec.metadata["source"] == "trace" and rec.metadata["ipo_cycle_ns"] == "4000000"
    assert rec.stream.axes == ("MA7",)  # axis 7 of a 3-axis machine keeps its index
    pos = read_trace(EXCERPT).signal("measPos1", 7)
    assert pos is not None
    np.testing.assert_array_equal(rec.stream.positions[:, 0], pos.values)
    assert rec.stream.t_ns[0] == 1327089707526000000 + 2_000_000
    assert "trace/emg_test_excerpt.xml" in rec.attachments


def test_bad_trace_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.xml"
    bad.write_text("<notATrace/>")
    with pytest.raises(TraceError, match="not a SINUMERIK trace"):
        read_trace(bad)
    bad.write_text("<traceSession><traceData><dataFrame><rec time=")
    assert run(["record", "--trace", str(bad), "-o", str(tmp_path / "x.mcap")]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "not well-formed XML" in err and len(err.strip().splitlines()) == 1
