"""Readers for recorded voyages: CSV tables, GPX tracks and NMEA 0183 logs.

Each reader returns a `VoyageLog`: the samples as they are in the file, in
file order, with times in seconds from the first sample. Nothing is dropped,
reordered or repaired: a truncated line, a bad checksum, a repeated or
backward timestamp, a gap longer than `max_gap`, a latitude outside
[-90, 90] deg, a longitude outside [-180, 360) deg or a missing value raises
`LogFormatError`, whose message names the file and the line (CSV, NMEA) or the
track point (GPX) where it occurs.

GPX and NMEA use the parsers `gpxpy` and `pynmea2`, the optional extra
`pip install schuler-jax[logs]`; CSV needs nothing beyond the standard library.
"""

import csv
import dataclasses
import datetime as dt
import math
import os
import re
from collections.abc import Mapping, Sequence

import numpy as np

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
    - `start`: the UTC time of the first sample (a timezone-aware `datetime`),
        or None when the file gives none (a CSV of seconds, NMEA without RMC).
    - `source`: the file read, or None.
    - `places`: for each sample, where it is in the file ("line 12",
        "point 7 (line 30)"), so later checks can name it.

    The arrays are read-only float64 NumPy arrays. The record is validated when
    built: equal lengths, at least 2 samples, finite values in range and
    strictly increasing times (a `LogFormatError` naming the sample's place).
    """

    times: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    height: np.ndarray | None = None
    speed: np.ndarray | None = None
    course: np.ndarray | None = None
    hdop: np.ndarray | None = None
    start: dt.datetime | None = None
    source: str | None = None
    places: tuple[str, ...] | None = None

    def __post_init__(self):
        for name in ("times", "lat", "lon", *_OPTIONAL):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        n = self.times.shape[0] if self.times.ndim == 1 else -1
        if n < 2:
            raise LogFormatError(
                self.source,
                None,
                f"`times` must be 1-d with >= 2 samples, got shape {self.times.shape}.",
            )
        for name in ("lat", "lon", *_OPTIONAL):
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
        _check_values(self)
        _check_times(self.times, self.places, self.source, None)

    def __len__(self) -> int:
        return int(self.times.shape[0])

    def place(self, i: int) -> str:
        """Where sample `i` is in the source file ("line 12", "point 7")."""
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
        cut = {
            name: None if getattr(self, name) is None else getattr(self, name)[:n]
            for name in ("times", "lat", "lon", *_OPTIONAL)
        }
        return dataclasses.replace(self, **cut, places=self.places[:n])

    def recorded_track(self, earth=None):
        """The exact interpolation of these fixes, `RecordedTrack` (a natural
        cubic spline through every sample: for clean, simulated data only;
        see `check_acceleration`)."""
        from ._recorded import RecordedTrack

        return RecordedTrack(self.times, self.lat, self.lon, self.height, earth)


_RANGES = {
    "lat": (lambda a: np.abs(a) <= 90, "in [-90, 90] deg"),
    "lon": (lambda a: (a >= -180) & (a < 360), "in [-180, 360) deg"),
    "height": (lambda a: np.abs(a) < 1e6, "real, |height| < 1e6 m"),
    "speed": (lambda a: a >= 0, ">= 0 m/s"),
    "course": (lambda a: (a >= -180) & (a < 360), "in [-180, 360) deg"),
    "hdop": (lambda a: a > 0, "> 0"),
}


def _check_values(log: VoyageLog):
    for name, (ok, allowed) in _RANGES.items():
        a = getattr(log, name)
        if a is None:
            continue
        bad = ~(np.isfinite(a) & ok(np.where(np.isfinite(a), a, 0.0)))
        if bad.any():
            i = int(np.argmax(bad))
            raise LogFormatError(
                log.source,
                log.places[i],
                f"`{name}` must be finite and {allowed}; got {a[i]!r}.",
            )


def _check_times(times, places, source, max_gap):
    """Strictly increasing finite times; no step longer than `max_gap` [s]."""
    times = np.asarray(times, dtype=np.float64)
    bad = ~np.isfinite(times)
    if bad.any():
        i = int(np.argmax(bad))
        raise LogFormatError(source, places[i], f"time is not finite: {times[i]!r}.")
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
    (float seconds or datetimes), time unit, places, source).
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
    body = [(n, s) for n, s in lines if s.strip() and not s.lstrip().startswith("#")]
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
    return values, times, tunit, tuple(places), source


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
    max_gap: float | None = 10.0,
    start: dt.datetime | None = None,
    delimiter: str = ",",
) -> VoyageLog:
    """Read a voyage from a CSV table with a header row.

    Header cells are `name [unit]` (the unit in brackets may be left out). The
    default names and units are `DEFAULT_COLUMNS`: `time [s]`, `lat [deg]`,
    `lon [deg]` (required), and `height [m]`, `speed [m/s]`, `course [deg]`,
    `hdop` (optional: a column that is absent gives None). Other columns are
    ignored. Lines that are blank or start with `#` are skipped (and still
    counted for line numbers).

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
    values, times, tunit, places, source = _read_table(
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
    )


# --------------------------------------------------------------------------
# GPX
# --------------------------------------------------------------------------


def _all_or_none(name, values, places, source):
    """An optional field must be given at every sample or at none."""
    have = [v is not None for v in values]
    if not any(have):
        return None
    if not all(have):
        raise LogFormatError(
            source,
            places[have.index(False)],
            f"no `{name}` here, though other samples have one (a field is given "
            "at every sample or at none).",
        )
    return np.array(values, dtype=np.float64)


def read_gpx(path, *, max_gap: float | None = 10.0) -> VoyageLog:
    """Read the track points of a GPX file (all tracks and segments, in file
    order), with the parser `gpxpy`.

    Each point needs `lat`, `lon` and a `<time>`; `<ele>` gives the height
    [m], `<hdop>` the HDOP, and GPX 1.0's `<speed>` [m/s] and `<course>` [deg]
    the speed and course over ground, each at every point or at none. Routes
    and waypoints are not read. Points are named `point i (line n)`: the i-th
    `<trkpt>` of the file, counting from 0.

    **Arguments:**

    - `path`: the file.
    - `max_gap`: longest accepted step between points [s]; None accepts any.

    **Returns:** a `VoyageLog`.

    **Raises:** `ImportError` without `gpxpy` (`pip install schuler-jax[logs]`);
    `LogFormatError` for malformed XML (with the parser's line and column), no
    track points, a point without time, out-of-range values, repeated or
    backward times and gaps.
    """
    _require("gpxpy")
    import gpxpy
    import gpxpy.gpx

    source = _source_name(path)
    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    try:
        gpx = gpxpy.parse(text)
    except gpxpy.gpx.GPXException as err:
        raise LogFormatError(source, None, f"not a readable GPX file: {err}") from None
    points = [
        p for track in gpx.tracks for segment in track.segments for p in segment.points
    ]
    if len(points) < 2:
        raise LogFormatError(source, None, f"{len(points)} track points; need >= 2.")
    # Source lines of the <trkpt> tags, in document order (gpxpy keeps none).
    starts = [m.start() for m in re.finditer(r"<(?:\w+:)?trkpt\b", text)]
    if len(starts) == len(points):
        lines = np.cumsum(
            [
                text.count("\n", a, b)
                for a, b in zip([0, *starts[:-1]], starts, strict=True)
            ]
        )
        places = tuple(f"point {i} (line {n + 1})" for i, n in enumerate(lines))
    else:
        places = tuple(f"point {i}" for i in range(len(points)))
    for p, place in zip(points, places, strict=True):
        if p.time is None:
            raise LogFormatError(source, place, "track point without <time>.")
        if p.latitude is None or p.longitude is None:
            raise LogFormatError(source, place, "track point without lat/lon.")
    times = [
        p.time.replace(tzinfo=_UTC) if p.time.tzinfo is None else p.time for p in points
    ]
    secs = np.array([(t - times[0]).total_seconds() for t in times])
    _check_times(secs, places, source, max_gap)
    return VoyageLog(
        times=secs,
        lat=[p.latitude for p in points],
        lon=[p.longitude for p in points],
        height=_all_or_none("ele", [p.elevation for p in points], places, source),
        speed=_all_or_none("speed", [p.speed for p in points], places, source),
        course=_all_or_none("course", [p.course for p in points], places, source),
        hdop=_all_or_none(
            "hdop", [p.horizontal_dilution for p in points], places, source
        ),
        start=times[0].astimezone(_UTC),
        source=source,
        places=places,
    )


# --------------------------------------------------------------------------
# NMEA 0183
# --------------------------------------------------------------------------

# Data fields each sentence needs up to the last one read (RMC: to the date;
# GGA: to the altitude unit; VTG: to the km/h speed).
_MIN_FIELDS = {"RMC": 9, "GGA": 10, "VTG": 8}
# Printed resolutions within which two sentences of one epoch must agree.
_POS_TOL_DEG = 1e-6
_SPEED_TOL = 0.06 * _KNOT
_COURSE_TOL = 0.15


@dataclasses.dataclass
class _Epoch:
    line: int
    tod: dt.time
    date: dt.date | None = None
    lat: float | None = None
    lon: float | None = None
    height: float | None = None
    speed: float | None = None
    course: float | None = None
    hdop: float | None = None
    seen: set = dataclasses.field(default_factory=set)


def _num(value, what, source, place):
    if value is None or value == "":
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        raise LogFormatError(
            source, place, f"{what} is not a number: {value!r}."
        ) from None


def _merge(epoch, field, value, tol, source, place):
    if value is None:
        return
    old = getattr(epoch, field)
    if old is not None and abs(old - value) > tol:
        raise LogFormatError(
            source,
            place,
            f"{field} {value!r} disagrees with {old!r} from line {epoch.line} of "
            "the same fix.",
        )
    if old is None:
        setattr(epoch, field, value)


def read_nmea(
    path,
    *,
    max_gap: float | None = 10.0,
    date: dt.date | None = None,
    optional: Sequence[str] = _OPTIONAL,
) -> VoyageLog:
    """Read GPS fixes from an NMEA 0183 log (RMC, GGA and VTG sentences), with
    the parser `pynmea2`.

    Every line must be a sentence with a valid checksum (`*hh`); sentences of
    other types (GSA, GSV, ...) are checked and then not used. Consecutive
    RMC and GGA sentences with the same UTC time of day form one fix, and a
    VTG belongs to the fix before it. From a fix: latitude and longitude (RMC
    or GGA; they must agree), height = GGA's altitude above mean sea level [m]
    (the geoid separation is not added: heights are above the model's sphere,
    i.e. above sea level), HDOP (GGA), speed (RMC or VTG, knots or km/h, to
    m/s) and true course (RMC or VTG). A void fix (RMC status V, GGA quality 0)
    is an error, not skipped.

    Dates come from the RMC sentences, so a log through midnight (time of day
    back to 00:00:00) keeps increasing. A fix without an RMC takes the date
    of the nearest RMC fix before it (or after it, for leading fixes), moved
    on by a day where its time of day is more than 12 h earlier (or later).
    Without any RMC, `date` (or, if None, an unknown date with `start` None)
    is used in the same way.

    **Arguments:**

    - `path`: the file.
    - `max_gap`: longest accepted step between fixes [s]; None accepts any.
    - `date`: the UTC date of the first fix, for logs without RMC sentences.
    - `optional`: which of "height", "speed", "course", "hdop" to read; each
        must then be in every fix or in none (else an error naming the fix).

    **Returns:** a `VoyageLog` whose `places` are the lines where the fixes
    begin.

    **Raises:** `ImportError` without `pynmea2` (`pip install schuler-jax[logs]`);
    `LogFormatError` naming the line: a bad or missing checksum (a truncated
    sentence has lost its `*hh`), too few fields, a void fix, sentences of
    one fix that disagree, out-of-range values, repeated or backward times,
    gaps.
    """
    pynmea2 = _require("pynmea2")
    source = _source_name(path)
    unknown = set(optional) - set(_OPTIONAL)
    if unknown:
        raise ValueError(f"`optional` must be a subset of {_OPTIONAL}, got {unknown}.")
    epochs: list[_Epoch] = []
    with open(path, encoding="ascii", errors="replace") as fh:
        for n, raw in enumerate(fh, start=1):
            line = raw.strip()
            if not line:
                continue
            place = f"line {n}"
            try:
                msg = pynmea2.parse(line, check=True)
            except pynmea2.ChecksumError as err:
                raise LogFormatError(
                    source, place, f"bad NMEA checksum ({err.args[0]}): {line!r}."
                ) from None
            except pynmea2.ParseError as err:
                raise LogFormatError(
                    source,
                    place,
                    f"not an NMEA 0183 sentence ({err.args[0]}): {line!r}.",
                ) from None
            kind = getattr(msg, "sentence_type", None)
            if kind not in _MIN_FIELDS:
                continue
            if len(msg.data) < _MIN_FIELDS[kind]:
                raise LogFormatError(
                    source,
                    place,
                    f"{kind} sentence with {len(msg.data)} fields, needs "
                    f">= {_MIN_FIELDS[kind]} (truncated?).",
                )
            if kind == "VTG":
                if not epochs:
                    raise LogFormatError(
                        source, place, "VTG before any timed fix (RMC or GGA)."
                    )
                ep = epochs[-1]
                if "VTG" in ep.seen:
                    raise LogFormatError(
                        source, place, f"second VTG for the fix of line {ep.line}."
                    )
                ep.seen.add("VTG")
                kts = _num(msg.spd_over_grnd_kts, "speed", source, place)
                kmh = _num(msg.spd_over_grnd_kmph, "speed", source, place)
                speed = kts * _KNOT if kts is not None else None
                if speed is None and kmh is not None:
                    speed = kmh / 3.6
                _merge(ep, "speed", speed, _SPEED_TOL, source, place)
                course = _num(msg.true_track, "course", source, place)
                _merge(ep, "course", course, _COURSE_TOL, source, place)
                continue
            try:
                tod = msg.timestamp
            except (ValueError, TypeError):
                tod = None
            if not isinstance(tod, dt.time):
                raise LogFormatError(
                    source, place, f"{kind} without a valid UTC time: {line!r}."
                )
            if not epochs or epochs[-1].tod != tod or kind in epochs[-1].seen:
                epochs.append(_Epoch(line=n, tod=tod))
            ep = epochs[-1]
            ep.seen.add(kind)
            try:
                lat, lon = msg.latitude, msg.longitude
            except (ValueError, TypeError):
                raise LogFormatError(
                    source, place, f"{kind} with an unreadable position: {line!r}."
                ) from None
            if kind == "RMC":
                if msg.status != "A":
                    raise LogFormatError(
                        source, place, f"void fix (RMC status {msg.status!r})."
                    )
                try:
                    ep.date = msg.datestamp
                except (ValueError, TypeError):
                    raise LogFormatError(
                        source, place, f"RMC with an unreadable date: {line!r}."
                    ) from None
                kts = _num(msg.spd_over_grnd, "speed", source, place)
                _merge(
                    ep,
                    "speed",
                    None if kts is None else kts * _KNOT,
                    _SPEED_TOL,
                    source,
                    place,
                )
                course = _num(msg.true_course, "course", source, place)
                _merge(ep, "course", course, _COURSE_TOL, source, place)
            else:  # GGA
                if _num(msg.gps_qual, "fix quality", source, place) in (None, 0.0):
                    raise LogFormatError(
                        source, place, f"void fix (GGA quality {msg.gps_qual!r})."
                    )
                alt = _num(msg.altitude, "altitude", source, place)
                if alt is not None and msg.altitude_units not in ("M", "m"):
                    raise LogFormatError(
                        source,
                        place,
                        f"altitude unit {msg.altitude_units!r}, expected 'M'.",
                    )
                ep.height = alt
                ep.hdop = _num(msg.horizontal_dil, "HDOP", source, place)
            _merge(ep, "lat", lat, _POS_TOL_DEG, source, place)
            _merge(ep, "lon", lon, _POS_TOL_DEG, source, place)

    if len(epochs) < 2:
        raise LogFormatError(source, None, f"{len(epochs)} fixes; need >= 2.")
    places = tuple(f"line {e.line}" for e in epochs)
    stamps = _fill_dates(epochs, date)
    t0 = stamps[0]
    secs = np.array([(s - t0).total_seconds() for s in stamps])
    _check_times(secs, places, source, max_gap)
    get = lambda f: _all_or_none(f, [getattr(e, f) for e in epochs], places, source)
    return VoyageLog(
        times=secs,
        lat=[e.lat for e in epochs],
        lon=[e.lon for e in epochs],
        **{f: (get(f) if f in optional else None) for f in _OPTIONAL},
        start=t0 if (date is not None or any(e.date for e in epochs)) else None,
        source=source,
        places=places,
    )


def _fill_dates(epochs: list[_Epoch], date: dt.date | None) -> list[dt.datetime]:
    """UTC datetimes of the fixes: RMC dates where given, else the nearest
    dated fix's date (earlier one first), rolled by a day over midnight."""
    day = dt.timedelta(days=1)
    half = dt.timedelta(hours=12)

    def stamp(d, tod):
        return dt.datetime.combine(d, tod.replace(tzinfo=None), tzinfo=_UTC)

    dated = [i for i, e in enumerate(epochs) if e.date is not None]
    if not dated:
        anchor_date = date if date is not None else dt.date(1970, 1, 1)
        out = [stamp(anchor_date, epochs[0].tod)]
        for e in epochs[1:]:
            s = stamp(out[-1].date(), e.tod)
            out.append(s + day if s < out[-1] - half else s)
        return out
    out: list[dt.datetime | None] = [None] * len(epochs)
    for i in dated:
        out[i] = stamp(epochs[i].date, epochs[i].tod)
    first = dated[0]
    for i in range(first + 1, len(epochs)):  # forward from the previous fix
        if out[i] is None:
            s = stamp(out[i - 1].date(), epochs[i].tod)
            out[i] = s + day if s < out[i - 1] - half else s
    for i in range(first - 1, -1, -1):  # leading fixes, backward
        s = stamp(out[i + 1].date(), epochs[i].tod)
        out[i] = s - day if s > out[i + 1] + half else s
    return out


__all__ = [
    "DEFAULT_COLUMNS",
    "LogFormatError",
    "VoyageLog",
    "read_csv",
    "read_gpx",
    "read_nmea",
]
