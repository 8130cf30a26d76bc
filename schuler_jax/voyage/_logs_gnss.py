"""Readers of satellite-navigation logs: GPX tracks (gpxpy) and NMEA 0183
sentences RMC/GGA/VTG (pynmea2), into a `VoyageLog` (see `_logs.py`).
"""

import dataclasses
import datetime as dt
import re
from collections.abc import Sequence

import numpy as np

from ._logs import (
    _KNOT,
    _OPTIONAL,
    _UTC,
    LogFormatError,
    VoyageLog,
    _check_times,
    _require,
    _source_name,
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
    times: list[dt.datetime] = []
    for p, place in zip(points, places, strict=True):
        if p.time is None:
            raise LogFormatError(source, place, "track point without <time>.")
        if p.latitude is None or p.longitude is None:
            raise LogFormatError(source, place, "track point without lat/lon.")
        times.append(p.time.replace(tzinfo=_UTC) if p.time.tzinfo is None else p.time)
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
        # A missing position (None) becomes NaN, which the log rejects.
        lat=np.array([e.lat for e in epochs], dtype=np.float64),
        lon=np.array([e.lon for e in epochs], dtype=np.float64),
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

    def stamp(d: dt.date, tod: dt.time) -> dt.datetime:
        return dt.datetime.combine(d, tod.replace(tzinfo=None), tzinfo=_UTC)

    given = {
        i: stamp(e.date, e.tod) for i, e in enumerate(epochs) if e.date is not None
    }
    if not given:
        anchor_date = date if date is not None else dt.date(1970, 1, 1)
        out = [stamp(anchor_date, epochs[0].tod)]
        for e in epochs[1:]:
            s = stamp(out[-1].date(), e.tod)
            out.append(s + day if s < out[-1] - half else s)
        return out
    first = min(given)
    out = [given[first]]
    for i in range(first + 1, len(epochs)):  # forward from the previous fix
        s = given.get(i)
        if s is None:
            s = stamp(out[-1].date(), epochs[i].tod)
            s = s + day if s < out[-1] - half else s
        out.append(s)
    lead: list[dt.datetime] = []  # leading fixes, backward from the first dated
    for i in range(first - 1, -1, -1):
        nxt = lead[-1] if lead else out[0]
        s = stamp(nxt.date(), epochs[i].tod)
        lead.append(s - day if s > nxt + half else s)
    return lead[::-1] + out


__all__ = ["read_gpx", "read_nmea"]
