"""Readers for recorded voyages: CSV tables, GPX tracks and NMEA 0183 logs.

Each reader returns a `VoyageLog`: the samples as they are in the file, in
file order, with times in seconds from the first sample. Nothing is reordered
or repaired: a truncated line, a repeated or backward timestamp, a gap longer
than `max_gap`, a latitude outside [-90, 90] deg, a longitude outside
[-180, 360) deg or a malformed value raises `LogFormatError`, whose message
names the file and the line (CSV, NMEA) or the track point (GPX) and quotes
it. What a reader passes over (comment lines, sentences that are not fixes,
void fixes) it lists in the log's `skipped` report, and it warns once with
that report (`SkippedLinesWarning`) unless only comments and blank lines were
passed over; `strict=True` refuses them instead.

GPX and ULog use the parsers `gpxpy` and `pyulog`, the optional extra
`pip install schuler-jax[logs]`; CSV and NMEA 0183 need nothing beyond the
standard library.
"""

import csv
import dataclasses
import datetime as dt
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence

import numpy as np

from ..carrier import RecordedTrack

_UTC = dt.UTC

# Unit conversions to the SI value of a field (lat/lon/course to degrees, the
# unit VoyageLog keeps them in, as the motion constructors do). The knot is
# exactly 1852 m/h (international nautical mile).
_KNOT = 1852.0 / 3600.0
_ANGLE_UNITS = {"deg": 1.0, "rad": 180.0 / math.pi}
_UNITS = {
    "lat": _ANGLE_UNITS,
    "lon": _ANGLE_UNITS,
    "course": _ANGLE_UNITS,
    "height": {"m": 1.0, "ft": 0.3048},
    "speed": {"m/s": 1.0, "kn": _KNOT, "km/h": 1.0 / 3.6},
    "hdop": {"": 1.0, "1": 1.0, "-": 1.0},
}
_TIME_UNITS = ("s", "iso", "unix")
_OPTIONAL = ("height", "speed", "course", "hdop")
# Per-sample fields that may be None (not in the file) or NaN at some samples.
_PER_FIX = (*_OPTIONAL, "quality")
DEFAULT_COLUMNS = {
    "time": "time [s]",
    "lat": "lat [deg]",
    "lon": "lon [deg]",
    "height": "height [m]",
    "speed": "speed [m/s]",
    "course": "course [deg]",
    "hdop": "hdop",
}


class LogFormatError(ValueError):
    """A recorded log that cannot be read as it stands: the message names the
    file and the line or track point, and what is wrong there.

    **Attributes:** `source` (the file, or None), `place` (e.g. "line 12",
    "point 7"), `reason` (the sentence without them).
    """

    def __init__(self, source: str | None, place: str | None, reason: str):
        self.source, self.place, self.reason = source, place, reason
        where = ": ".join(str(x) for x in (source, place) if x)
        super().__init__(f"{where}: {reason}" if where else reason)


class SkippedLinesWarning(UserWarning):
    """A reader passed over lines that could have held data (sentences that
    are not fixes, void or simulated fixes, corrupted lines); the message lists
    them by kind, and the returned log's `skipped` holds the same report."""


@dataclasses.dataclass(frozen=True)
class SkippedLines:
    """One kind of line a reader passed over, in a log's `skipped` report.

    **Fields:** `kind` (e.g. "comment", "GPGSV sentence", "void fix (RMC
    status V)"), `count` (how many lines of that kind), `line` (the first
    one's line number, from 1), `text` (that line, shortened to 72 characters,
    non-printable bytes as `?`).
    """

    kind: str
    count: int
    line: int
    text: str

    def __str__(self) -> str:
        return f"{self.count} x {self.kind} (first at line {self.line}: {self.text})"


# Kinds that hold no data: listed in the report, but no warning for them.
_QUIET_KINDS = ("blank line", "comment")


def _quote(text: str, width: int = 72) -> str:
    """A line as a message quotes it: printable ASCII, shortened."""
    clean = "".join(c if " " <= c <= "~" else "?" for c in text.strip())
    return clean if len(clean) <= width else clean[: width - 3] + "..."


class _Skips:
    """Counts what a reader passes over, by kind, in file order of first
    appearance; with `strict`, the first one is a `LogFormatError` instead."""

    def __init__(self, source, strict: bool, reader: str):
        self.source, self.strict, self.reader = source, strict, reader
        self._kinds: dict[str, list] = {}

    def add(
        self,
        kind: str,
        line: int,
        text: str,
        why: str | None = None,
        fatal: bool = True,
    ):
        """Count one line of `kind`; with `strict` and `fatal`, raise instead
        (`why`: the error's reason, default `kind`)."""
        if self.strict and fatal:
            raise LogFormatError(
                self.source,
                f"line {line}",
                f"{why or kind}: {_quote(text)!r} (`strict=True` reads no line "
                "it cannot use; the default skips it and reports it).",
            )
        entry = self._kinds.get(kind)
        if entry is None:
            self._kinds[kind] = [1, line, _quote(text)]
        else:
            entry[0] += 1

    def report(self) -> tuple[SkippedLines, ...]:
        return tuple(SkippedLines(k, c, n, t) for k, (c, n, t) in self._kinds.items())

    def summary(self, limit: int = 8) -> str:
        """The report in one line, the kinds that could hold data first."""
        report = sorted(self.report(), key=lambda x: x.kind in _QUIET_KINDS)
        items = [str(x) for x in report]
        if len(items) > limit:
            items = items[:limit] + [f"... and {len(items) - limit} more kinds"]
        return "; ".join(items)

    def require_two(self, count: int, what: str) -> None:
        """Refuse a log with fewer than two usable fixes (`count` of `what`,
        e.g. "fixes"), saying what was skipped."""
        if count >= 2:
            return
        why = f"{count} {what}; need >= 2."
        if self.report():
            why += f" Skipped: {self.summary()}."
        raise LogFormatError(self.source, None, why)

    def warn(self):
        loud = [x for x in self.report() if x.kind not in _QUIET_KINDS]
        if loud:
            lines = "\n  ".join(str(x) for x in loud)
            warnings.warn(
                SkippedLinesWarning(
                    f"{self.reader}: {self.source}: skipped {sum(x.count for x in loud)}"
                    f" lines it could not use (the log's `skipped` lists them; "
                    f"`strict=True` refuses them):\n  {lines}"
                ),
                stacklevel=3,
            )


def _require(module: str):
    try:
        return __import__(module)
    except ImportError as err:
        raise ImportError(
            f"reading this format needs the parser `{module}`, an optional "
            "dependency: `pip install schuler-jax[logs]`."
        ) from err


def _frozen(a):
    if a is None:
        return None
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True, eq=False)
class VoyageLog:
    """A recorded voyage as read from a file: GPS fixes in file order.

    **Fields:**

    - `times`: seconds from the first sample [s], strictly increasing, starting
        at 0.
    - `lat`: latitude [deg], in [-90, 90] (taken as geocentric on the model's
        sphere, as everywhere in schuler-jax).
    - `lon`: longitude [deg], in [-180, 360).
    - `height`: height above the sphere (the receiver's height above mean sea
        level) [m], or None.
    - `speed`: speed over ground [m/s], >= 0, or None.
    - `course`: course over ground, clockwise from true North [deg], in
        [-180, 360), or None.
    - `hdop`: horizontal dilution of precision [-], > 0, or None.
    - `quality`: the receiver's fix quality (NMEA GGA: 1 GPS, 2 differential,
        3 PPS, 4 RTK fixed, 5 RTK float, 6 estimated/dead reckoning), or None.
        Manual (7) and simulated (8) fixes are never read as fixes.
    - `start`: the UTC time of the first sample (a timezone-aware `datetime`),
        or None when the file gives none (a CSV of seconds, NMEA without RMC).
    - `source`: the file read, or None.
    - `places`: for each sample, where it is in the file ("line 12",
        "point 7 (line 30)"), so later checks can name it.
    - `skipped`: what the reader passed over, one `SkippedLines` per kind
        (empty when it read every line).

    The arrays are read-only float64 NumPy arrays. An optional field given at
    some samples only is NaN where the file has no value (an RMC without
    course while the receiver stands still, a fix without its GGA). The record
    is validated when built: equal lengths, at least 2 samples, finite times,
    positions and (where given) values in range, and strictly increasing times
    (a `LogFormatError` naming the sample's place).
    """

    times: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    height: np.ndarray | None = None
    speed: np.ndarray | None = None
    course: np.ndarray | None = None
    hdop: np.ndarray | None = None
    quality: np.ndarray | None = None
    start: dt.datetime | None = None
    source: str | None = None
    places: tuple[str, ...] | None = None
    skipped: tuple[SkippedLines, ...] = ()

    def __post_init__(self):
        for name in ("times", "lat", "lon", *_PER_FIX):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        n = self.times.shape[0] if self.times.ndim == 1 else -1
        if n < 2:
            raise LogFormatError(
                self.source,
                None,
                f"`times` must be 1-d with >= 2 samples, got shape {self.times.shape}.",
            )
        for name in ("lat", "lon", *_PER_FIX):
            a = getattr(self, name)
            if a is not None and a.shape != (n,):
                raise LogFormatError(
                    self.source,
                    None,
                    f"`{name}` must have the shape of `times` ({n},), got {a.shape}.",
                )
        places = self.places
        if places is None:
            places = tuple(f"sample {i}" for i in range(n))
        elif len(places) != n:
            raise LogFormatError(
                self.source, None, f"`places` must name {n} samples, got {len(places)}."
            )
        object.__setattr__(self, "places", tuple(places))
        object.__setattr__(self, "skipped", tuple(self.skipped))
        _check_values(self)
        _check_times(self.times, self.places, self.source, None)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def place(self, i: int) -> str:
        """Where sample `i` is in the source file ("line 12", "point 7")."""
        assert self.places is not None  # a tuple once built (`__post_init__`)
        return self.places[i]

    def head(self, span: float) -> "VoyageLog":
        """The samples of the first `span` seconds (time <= `span` [s], > 0), as
        a `VoyageLog` of the same file and places (e.g. to replay part of a
        long voyage)."""
        span = float(span)
        if not (math.isfinite(span) and span > 0):
            raise ValueError(f"`span` must be finite and > 0 s, got {span!r}.")
        n = int(np.searchsorted(self.times, span, side="right"))
        if n < 2:
            raise ValueError(
                f"`span` = {span:g} s keeps fewer than 2 samples (the second is at "
                f"t = {self.times[1]:.6g} s)."
            )
        cut = {}
        for name in ("times", "lat", "lon", *_PER_FIX):
            value = getattr(self, name)
            cut[name] = None if value is None else value[:n]
        assert self.places is not None  # filled in __post_init__
        return dataclasses.replace(self, **cut, places=self.places[:n])

    def recorded_track(self, earth=None):
        """The exact interpolation of these fixes, `RecordedTrack` (a natural
        cubic spline through every sample: for clean, simulated data only;
        see `check_acceleration`)."""
        return RecordedTrack(self.times, self.lat, self.lon, self.height, earth)


_RANGES = {
    "lat": (lambda a: np.abs(a) <= 90, "in [-90, 90] deg"),
    "lon": (lambda a: (a >= -180) & (a < 360), "in [-180, 360) deg"),
    "height": (lambda a: np.abs(a) < 1e6, "real, |height| < 1e6 m"),
    "speed": (lambda a: a >= 0, ">= 0 m/s"),
    "course": (lambda a: (a >= -180) & (a < 360), "in [-180, 360) deg"),
    "hdop": (lambda a: a > 0, "> 0"),
    "quality": (lambda a: np.isin(a, np.arange(1.0, 7.0)), "one of 1-6"),
}


def _check_values(log: VoyageLog):
    assert log.places is not None  # a tuple once built (`__post_init__`)
    for name, (ok, allowed) in _RANGES.items():
        a = getattr(log, name)
        if a is None:
            continue
        # NaN: not logged at that sample (optional fields only); +-inf never.
        absent = np.isnan(a) if name in _PER_FIX else np.zeros(a.shape, bool)
        bad = ~absent & ~(np.isfinite(a) & ok(np.where(np.isfinite(a), a, 0.0)))
        if bad.any():
            i = int(np.argmax(bad))
            what = "finite and " if name in ("lat", "lon") else ""
            raise LogFormatError(
                log.source,
                log.places[i],
                f"`{name}` must be {what}{allowed}; got {float(a[i]):g}.",
            )


def _check_times(times, places, source, max_gap):
    """Strictly increasing finite times; no step longer than `max_gap` [s]."""
    times = np.asarray(times, dtype=np.float64)
    bad = ~np.isfinite(times)
    if bad.any():
        i = int(np.argmax(bad))
        raise LogFormatError(source, places[i], f"time is not finite: {times[i]:g}.")
    step = np.diff(times)
    if (step <= 0).any():
        i = int(np.argmax(step <= 0)) + 1
        kind = "repeated" if step[i - 1] == 0 else "backward"
        raise LogFormatError(
            source,
            places[i],
            f"{kind} timestamp: t = {times[i]:.6g} s after t = {times[i - 1]:.6g} s "
            f"at {places[i - 1]}; times must increase strictly (the log is not "
            "reordered).",
        )
    if max_gap is not None and (step > max_gap).any():
        i = int(np.argmax(step > max_gap)) + 1
        raise LogFormatError(
            source,
            places[i],
            f"gap of {step[i - 1]:.6g} s after {places[i - 1]} (t = {times[i - 1]:.6g}"
            f" s), longer than `max_gap` = {max_gap:g} s; pass a larger `max_gap` "
            "(or None) to accept it.",
        )


def _source_name(path) -> str:
    return os.fspath(path)


# --------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------

_HEADER = re.compile(r"^\s*(?P<name>[^\[\]]*?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")


def _split_header(cell: str) -> tuple[str, str | None]:
    m = _HEADER.match(cell)
    if m is None:
        return cell.strip(), None
    unit = m.group("unit")
    return m.group("name"), None if unit is None else unit.strip()


def _parse_time(value: str, unit: str, source, place):
    """Seconds (unit 's' or 'unix') or a UTC datetime (unit 'iso')."""
    if unit in ("s", "unix"):
        try:
            return float(value)
        except ValueError:
            raise LogFormatError(
                source, place, f"`time` is not a number of seconds: {value!r}."
            ) from None
    try:
        t = dt.datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
    except ValueError:
        raise LogFormatError(
            source, place, f"`time` is not an ISO 8601 date-time: {value!r}."
        ) from None
    return t.replace(tzinfo=_UTC) if t.tzinfo is None else t.astimezone(_UTC)


def _read_table(
    path,
    fields: Mapping[str, Mapping[str, float]],
    required: Sequence[str],
    columns: Mapping[str, str] | None,
    units: Mapping[str, str] | None,
    delimiter: str,
):
    """Read a delimited table with a header row of `name [unit]` cells.

    Returns (values: field -> float array in the field's first unit, times
    (float seconds or datetimes), time unit, places, source, the skipped
    comment and blank lines).
    """
    source = _source_name(path)
    columns = dict(columns or {})
    units = dict(units or {})
    for arg, given in (("columns", columns), ("units", units)):
        unknown = set(given) - set(fields) - {"time"}
        if unknown:
            raise ValueError(
                f"`{arg}` names unknown fields {sorted(unknown)}; the fields are "
                f"{['time', *fields]}."
            )
    with open(path, newline="", encoding="utf-8") as fh:
        lines = list(enumerate(fh, start=1))
    skips = _Skips(source, False, "read_csv")
    body = []
    for n, text in lines:
        if not text.strip():
            skips.add("blank line", n, text)
        elif text.lstrip().startswith("#"):
            skips.add("comment", n, text)
        else:
            body.append((n, text))
    if not body:
        raise LogFormatError(source, None, "no header row (the file is empty).")
    head_line, head_text = body[0]
    header = next(csv.reader([head_text], delimiter=delimiter))
    names = [_split_header(c) for c in header]
    index = {name: (i, unit) for i, (name, unit) in enumerate(names)}

    want = {}  # field -> (column index, unit)
    for field in ("time", *fields):
        name = columns.get(field, field)
        if name not in index:
            if field in required:
                raise LogFormatError(
                    source,
                    f"line {head_line}",
                    f"no column `{name}` for the {field} (header: {header}); name "
                    f"it with `columns={{'{field}': ...}}`.",
                )
            continue
        i, unit = index[name]
        unit = units.get(field, unit)
        allowed = _TIME_UNITS if field == "time" else tuple(fields[field])
        if unit is None:
            unit = None if field == "time" else allowed[0]
        if unit is not None and unit not in allowed:
            raise LogFormatError(
                source,
                f"line {head_line}",
                f"unit {unit!r} of column `{name}` is not one of {list(allowed)}.",
            )
        want[field] = (i, unit)

    rows, places = [], []
    for n, text in body[1:]:
        cells = next(csv.reader([text], delimiter=delimiter))
        if len(cells) != len(header):
            raise LogFormatError(
                source,
                f"line {n}",
                f"{len(cells)} fields where the header has {len(header)} "
                "(truncated or malformed line).",
            )
        rows.append(cells)
        places.append(f"line {n}")
    if not rows:
        raise LogFormatError(source, None, "no data rows below the header.")

    ti, tunit = want["time"]
    if tunit is None:  # numbers are seconds, anything else ISO 8601
        try:
            float(rows[0][ti])
            tunit = "s"
        except ValueError:
            tunit = "iso"
    times = []
    for cells, place in zip(rows, places, strict=True):
        v = cells[ti].strip()
        if not v:
            raise LogFormatError(source, place, "empty `time`.")
        times.append(_parse_time(v, tunit, source, place))

    values = {}
    for field, (i, unit) in want.items():
        if field == "time":
            continue
        scale = fields[field][unit]
        out = np.empty(len(rows))
        for k, (cells, place) in enumerate(zip(rows, places, strict=True)):
            v = cells[i].strip()
            if not v:
                raise LogFormatError(source, place, f"empty `{field}`.")
            try:
                out[k] = float(v) * scale
            except ValueError:
                raise LogFormatError(
                    source, place, f"`{field}` is not a number: {v!r}."
                ) from None
        values[field] = out
    return values, times, tunit, tuple(places), source, skips.report()


def _seconds(times, tunit, start):
    """Seconds from the first sample, and the start as a UTC datetime (or None)."""
    if tunit == "iso":
        t0 = times[0]
        return np.array([(t - t0).total_seconds() for t in times]), t0
    secs = np.asarray(times, dtype=np.float64)
    if tunit == "unix":
        start = dt.datetime.fromtimestamp(secs[0], tz=_UTC)
    return secs - secs[0], start


def read_csv(
    path,
    *,
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    max_gap: float | None = None,
    start: dt.datetime | None = None,
    delimiter: str = ",",
) -> VoyageLog:
    """Read a voyage from a CSV table with a header row.

    Header cells are `name [unit]` (the unit in brackets may be left out). The
    default names and units are `DEFAULT_COLUMNS`: `time [s]`, `lat [deg]`,
    `lon [deg]` (required), and `height [m]`, `speed [m/s]`, `course [deg]`,
    `hdop` (optional: a column that is absent gives None). Other columns are
    ignored. Lines that are blank or start with `#` (a comment header) are
    skipped, still counted for line numbers and listed in the log's
    `skipped`.

    Units: `time` in `s` (seconds, any origin), `unix` (seconds since
    1970-01-01 UTC) or `iso` (ISO 8601 date-times; naive ones are taken as
    UTC); without a unit, numbers are seconds and anything else ISO 8601.
    `lat`, `lon`, `course` in `deg` or `rad`; `height` in `m` or `ft`; `speed`
    in `m/s`, `kn` (1852 m/h) or `km/h`.

    **Arguments:**

    - `path`: the file.
    - `columns`: field -> column name for headers that differ, e.g.
        `{"time": "utc", "lat": "Latitude"}` (names without the unit).
    - `units`: field -> unit, overriding the header's (e.g. `{"speed": "kn"}`).
    - `max_gap`: longest accepted step between samples [s]; None accepts any.
    - `start`: the UTC datetime of the first sample when `time` is in `s`.
    - `delimiter`: the field separator.

    **Returns:** a `VoyageLog` (speed in m/s, angles in degrees).

    **Raises:** `LogFormatError` naming the line: a line with a different
    number of fields than the header (truncated), an empty or non-numeric
    value, a value out of range, a repeated or backward time, a gap.
    """
    fields = {k: _UNITS[k] for k in ("lat", "lon", *_OPTIONAL)}
    values, times, tunit, places, source, skipped = _read_table(
        path, fields, ("time", "lat", "lon"), columns, units, delimiter
    )
    secs, start = _seconds(times, tunit, start)
    _check_times(secs, places, source, max_gap)
    return VoyageLog(
        times=secs,
        lat=values["lat"],
        lon=values["lon"],
        **{k: values.get(k) for k in _OPTIONAL},
        start=start,
        source=source,
        places=places,
        skipped=skipped,
    )


__all__ = [
    "DEFAULT_COLUMNS",
    "LogFormatError",
    "SkippedLines",
    "SkippedLinesWarning",
    "VoyageLog",
    "read_csv",
]
