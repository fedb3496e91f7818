"""SINUMERIK Solution Line Trace XML exports: IPO- and servo-rate signals of an 840D sl.

Layout (../shared/docs/sinumerik-reference.md §2.2, checked against a real export): a ``<traceSession>``
whose capture setup holds the sample rates and the signals (key, BTSS-style name such as
``/Nck/!SEMA/measPos1 [u1, 7]``, event 1 = IPO or 255 = servo, data type and units), and a ``<traceData>``
of ``<dataFrame>``s: a ``frameHeader`` with the start time, ``dataSignal``s mapping the row attribute ids
(``f1`` …) to the signals, then ``<rec time="s" f1="v" …/>`` rows that carry **only the values that
changed**: a signal missing from a row holds its last value.

`read_trace` parses with a streaming parser (a trace of a long run is hundreds of MB) and returns one
array pair per signal; `axis_positions` picks the position signal of each machine axis.
"""

from __future__ import annotations

import datetime as dt
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np
import numpy.typing as npt

from vmcheck.errors import RecordingError

__all__ = [
    "EVENT_IPO",
    "EVENT_SERVO",
    "POSITION_PREFERENCE",
    "Trace",
    "TraceError",
    "TraceSignal",
    "read_trace",
]

EVENT_IPO: Final = 1
EVENT_SERVO: Final = 255
# The position of a machine axis, best first: the IPO-rate actual value of measuring system 1, then 2,
# then the servo-rate setpoint (what the controller commanded, not where the axis was).
POSITION_PREFERENCE: Final = (
    "measPos1",
    "measPos2",
    "nckServoDataActPos1stEnc64",
    "nckServoDataCmdPos2ndEnc64",
    "nckServoDataCmdPos1stEnc64",
)
_NAME = re.compile(r"^\s*(?P<path>/[^\[\s]+)\s*(?:\[\s*u(?P<unit>\d+)\s*(?:,\s*(?P<index>\d+)\s*)?\])?\s*$")
F64 = npt.NDArray[np.float64]


class TraceError(RecordingError):
    """A trace file cannot be read."""


@dataclass(frozen=True)
class TraceSignal:
    """One traced signal: its samples (times from the frame start, seconds) and what it is."""

    key: str  # s1 … as in the capture setup
    name: str  # as written: "/Nck/!SEMA/measPos1 [u1, 7]"
    variable: str  # last path part: "measPos1"
    unit: int | None  # u1: channel / TO unit
    index: int | None  # the machine-axis (or parameter) index, 1-based
    event: int  # 1 IPO, 255 servo
    data_type: str
    units_type: str  # posn, velo, current, accel, none …
    interval_s: float
    t_s: F64
    values: F64

    @property
    def rate(self) -> str:
        return "ipo" if self.event == EVENT_IPO else "servo" if self.event == EVENT_SERVO else str(self.event)


@dataclass(frozen=True)
class Trace:
    path: Path
    version: str
    start_time: str  # ISO 8601 as written, UTC
    start_ns: int  # the same, epoch nanoseconds (0 when absent)
    duration_s: float
    sample_rates_s: dict[str, float]  # servoSampleRate, ipo1SampleRate, …
    signals: tuple[TraceSignal, ...]

    def signal(self, variable: str, index: int | None = None) -> TraceSignal | None:
        return next(
            (s for s in self.signals if s.variable == variable and (index is None or s.index == index)), None
        )

    def axis_positions(self) -> dict[int, TraceSignal]:
        """Machine-axis index → its position signal (by `POSITION_PREFERENCE`)."""
        out: dict[int, TraceSignal] = {}
        for variable in reversed(POSITION_PREFERENCE):
            for s in self.signals:
                if s.variable == variable and s.index is not None and s.units_type in ("posn", ""):
                    out[s.index] = s
        return dict(sorted(out.items()))


def _parse_name(name: str) -> tuple[str, int | None, int | None]:
    m = _NAME.match(name)
    if not m:
        return name.rsplit("/", 1)[-1], None, None
    variable = m["path"].rsplit("/", 1)[-1]
    return variable, int(m["unit"]) if m["unit"] else None, int(m["index"]) if m["index"] else None


def _epoch_ns(text: str) -> int:
    if not text:
        return 0
    try:
        stamp = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        return 0
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=dt.UTC)
    return int(stamp.timestamp()) * 1_000_000_000 + stamp.microsecond * 1000


def read_trace(path: Path) -> Trace:
    """Read a Trace XML export (every data frame, concatenated).

    Raises:
        TraceError: missing, not XML, not a trace session, a row without a time or with a bad number.
    """
    path = Path(path)
    if not path.is_file():
        raise TraceError("trace file not found", file=path)
    setup: dict[str, dict[str, str]] = {}  # key → signal attributes of the capture setup
    rates: dict[str, float] = {}
    ids: dict[str, dict[str, str]] = {}  # row attribute id → dataSignal attributes
    times: dict[str, list[float]] = {}
    values: dict[str, list[float]] = {}
    version, start, stop_inc = "", "", 0.0
    frame_offset = 0.0
    root_seen = False
    rows = 0
    try:
        for event, el in ET.iterparse(path, events=("start", "end")):
            tag = el.tag
            if event == "start":
                if not root_seen:
                    if tag != "traceSession":
                        raise TraceError(
                            f"not a SINUMERIK trace (root <{tag}>, expected <traceSession>)", file=path
                        )
                    root_seen, version = True, el.get("version", "")
                continue
            if tag == "rec":
                t = el.get("time")
                if t is None:
                    raise TraceError(f"<rec> {rows + 1} has no time", file=path)
                tt = float(t) + frame_offset
                for k, v in el.attrib.items():
                    if k != "time" and k in ids:
                        times[k].append(tt)
                        values[k].append(float(v))
                rows += 1
                el.clear()
            elif tag == "signal" and "key" in el.attrib:
                setup.setdefault(el.get("key", ""), dict(el.attrib))
            elif tag == "sampleRateSettings":
                rates.update({k: float(v) for k, v in el.attrib.items()})
            elif tag == "frameHeader":
                if not start:
                    start = el.get("startTime", "")
                frame_offset = stop_inc  # a following frame continues after the previous one
                stop_inc += float(el.get("stopInc", "0") or 0)
            elif tag == "dataSignal":
                fid = el.get("id", "")
                ids[fid] = dict(el.attrib)
                times.setdefault(fid, [])
                values.setdefault(fid, [])
    except ET.ParseError as e:
        raise TraceError(f"not well-formed XML: {e}", file=path) from None
    except ValueError as e:
        raise TraceError(f"bad number in a <rec> row: {e}", file=path) from None
    if not root_seen:
        raise TraceError("empty file", file=path)
    signals = []
    for fid, attrs in ids.items():
        meta = {**setup.get(attrs.get("key", ""), {}), **attrs}
        name = meta.get("name", fid)
        variable, unit, index = _parse_name(name)
        signals.append(
            TraceSignal(
                key=meta.get("key", fid),
                name=name,
                variable=variable,
                unit=unit,
                index=index,
                event=int(meta.get("event", "0") or 0),
                data_type=meta.get("dataType", ""),
                units_type=meta.get("unitsType", ""),
                interval_s=float(meta.get("interval", "0") or 0),
                t_s=np.asarray(times[fid], dtype=np.float64),
                values=np.asarray(values[fid], dtype=np.float64),
            )
        )
    return Trace(path, version, start, _epoch_ns(start), stop_inc, rates, tuple(signals))


def held_values(signal: TraceSignal, t_s: Sequence[float] | F64) -> F64:
    """The signal sampled at `t_s` with hold-last-value (NaN before its first sample)."""
    t = np.asarray(t_s, dtype=np.float64)
    i = np.searchsorted(signal.t_s, t, side="right") - 1
    out = np.full(len(t), np.nan)
    ok = i >= 0
    out[ok] = signal.values[i[ok]]
    return out
