"""Readers of satellite-navigation logs: GPX tracks (gpxpy) and NMEA 0183
sentences RMC/GGA/VTG (the standard library), into a `VoyageLog` (see
`_logs.py`).
"""

import dataclasses
import datetime as dt
import math
import re
from collections.abc import Sequence

import numpy as np

from .._constants import R_EARTH
from ._logs import (
    _KNOT,
    _OPTIONAL,
    _UTC,
    LogFormatError,
    VoyageLog,
    _check_times,
    _quote,
    _require,
    _Skips,
    _source_name,
)

# --------------------------------------------------------------------------
# GPX
# --------------------------------------------------------------------------


def _per_point(name, values, places, source, strict):
    """An optional field: None if no point has it; else NaN where absent (or,
    with `strict`, a `LogFormatError` there)."""
    have = [v is not None for v in values]
    if not any(have):
        return None
    if strict and not all(have):
        raise LogFormatError(
            source,
            places[have.index(False)],
            f"no `{name}` here, though other points have one; `strict=True` wants "
            "a field at every point or at none (strict=False: NaN where absent).",
        )
    return np.array([np.nan if v is None else v for v in values], dtype=np.float64)


def read_gpx(path, *, max_gap: float | None = None, strict: bool = False) -> VoyageLog:
    """Read the track points of a GPX file (all tracks and segments, in file
    order), with the parser `gpxpy`.

    Each point needs `lat`, `lon` and a `<time>`; `<ele>` gives the height
    [m], `<hdop>` the HDOP, and GPX 1.0's `<speed>` [m/s] and `<course>` [deg]
    the speed and course over ground; a field given at some points only is
    NaN at the others. Points without `<time>` and points whose `<fix>` is
    `none` are skipped and listed in the log's `skipped` (with a
    `SkippedLinesWarning`). Routes and waypoints are not read. Points are
    named `point i (line n)`: the i-th `<trkpt>` of the file, counting from 0.

    **Arguments:**

    - `path`: the file.
    - `max_gap`: longest accepted step between points [s]; None accepts any.
    - `strict`: refuse (`LogFormatError`) the points the default skips, and a
        field given at some points only.

    **Returns:** a `VoyageLog`.

    **Raises:** `ImportError` without `gpxpy` (`pip install schuler-jax[logs]`);
    `LogFormatError` for malformed XML (with the parser's line and column),
    fewer than 2 track points, out-of-range values, repeated or backward
    times and gaps.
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
    # Source lines of the <trkpt> tags, in document order (gpxpy keeps none).
    starts = [m.start() for m in re.finditer(r"<(?:\w+:)?trkpt\b", text)]
    if len(starts) == len(points):
        lines = 1 + np.cumsum(
            [
                text.count("\n", a, b)
                for a, b in zip([0, *starts[:-1]], starts, strict=True)
            ]
        )
        places = [f"point {i} (line {n})" for i, n in enumerate(lines)]
        quoted = [text[a : text.find(">", a) + 1] for a in starts]
    else:
        lines = np.zeros(len(points), dtype=int)
        places = [f"point {i}" for i in range(len(points))]
        quoted = ["<trkpt>"] * len(points)
    skips = _Skips(source, strict, "read_gpx")
    keep = []
    for i, p in enumerate(points):
        if p.latitude is None or p.longitude is None:
            raise LogFormatError(source, places[i], "track point without lat/lon.")
        if p.time is None:
            skips.add("track point without <time>", int(lines[i]), quoted[i])
        elif p.type_of_gpx_fix == "none":
            skips.add("track point with <fix>none</fix>", int(lines[i]), quoted[i])
        else:
            keep.append(i)
    skips.require_two(len(keep), "track points with a time and a fix")
    points = [points[i] for i in keep]
    places = tuple(places[i] for i in keep)
    times: list[dt.datetime] = []
    for p in points:
        assert p.time is not None  # points without time were skipped above
        times.append(p.time.replace(tzinfo=_UTC) if p.time.tzinfo is None else p.time)
    secs = np.array([(t - times[0]).total_seconds() for t in times])
    _check_times(secs, places, source, max_gap)

    def per_point(name, values):
        return _per_point(name, values, places, source, strict)

    log = VoyageLog(
        times=secs,
        lat=np.array([p.latitude for p in points]),
        lon=np.array([p.longitude for p in points]),
        height=per_point("ele", [p.elevation for p in points]),
        speed=per_point("speed", [p.speed for p in points]),
        course=per_point("course", [p.course for p in points]),
        hdop=per_point("hdop", [p.horizontal_dilution for p in points]),
        start=times[0].astimezone(_UTC),
        source=source,
        places=places,
        skipped=skips.report(),
    )
    skips.warn()
    return log


# --------------------------------------------------------------------------
# NMEA 0183
# --------------------------------------------------------------------------

# A sentence: `$` (or `!`, AIS) and its address field (talker and type, or P
# and a maker's code for proprietary ones), up to the first comma or `*`.
_SENTENCE = re.compile(r"[$!](?P<address>[A-Za-z0-9]+)[,*]")
_FIX_TYPES = ("RMC", "GGA", "VTG")
# Data fields each fix sentence needs up to the last one read (RMC: to the date;
# GGA: to the altitude unit; VTG: to the km/h speed).
_MIN_FIELDS = {"RMC": 9, "GGA": 10, "VTG": 8}
# GGA fix quality (NMEA 0183 v4.1): 0 invalid, 1 GPS, 2 differential, 3 PPS,
# 4 RTK fixed, 5 RTK float, 6 estimated (dead reckoning), 7 manual input,
# 8 simulator. 7 and 8 are not measurements of where the receiver was.
_NOT_MEASURED = {
    "7": "manual fix (GGA quality 7)",
    "8": "simulated fix (GGA quality 8)",
}
# The mode indicator of RMC and VTG (NMEA 2.3 and later), where it says the
# same: N not valid, M manual input, S simulator.
_MODES = {
    "N": "void fix ({} mode N)",
    "M": "manual fix ({} mode M)",
    "S": "simulated fix ({} mode S)",
}
_TOD = re.compile(r"(\d\d)(\d\d)(\d\d(?:\.\d*)?)")
_DATE = re.compile(r"(\d\d)(\d\d)(\d\d)")
_ANGLE = re.compile(r"(\d+)(\d\d(?:\.\d*)?)")
# Metres per radian of arc on the model's sphere, for the position tolerance.
_R = R_EARTH


@dataclasses.dataclass
class _Epoch:
    """The sentences of one UTC time of day: field -> (value, the printed
    resolution of that value, line)."""

    line: int
    tod: float  # seconds of the UTC day
    date: dt.date | None = None
    values: dict = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class _Line:
    source: str
    n: int
    text: str

    def error(self, reason: str) -> LogFormatError:
        return LogFormatError(
            self.source, f"line {self.n}", f"{reason}: {_quote(self.text)}"
        )


def _resolution(text: str) -> float:
    """The printed resolution of a decimal number: 0.01 for "12.34"."""
    dot = text.find(".")
    return 1.0 if dot < 0 else 10.0 ** -(len(text) - dot - 1)


def _number(text: str, what: str, at: _Line) -> tuple[float, float] | None:
    """(value, printed resolution) of a decimal field; None where empty."""
    text = text.strip()
    if not text:
        return None
    if not re.fullmatch(r"[+-]?(\d+\.?\d*|\.\d+)", text):
        raise at.error(f"{what} {text!r} is not a number")
    return float(text), _resolution(text)


def _time_of_day(text: str, kind: str, at: _Line) -> float | None:
    text = text.strip()
    if not text:
        return None
    m = _TOD.fullmatch(text)
    if m is None or int(m[1]) > 23 or int(m[2]) > 59 or float(m[3]) >= 61:
        raise at.error(f"{kind} time {text!r} is not hhmmss[.ss] UTC")
    return 3600.0 * int(m[1]) + 60.0 * int(m[2]) + float(m[3])


def _date(text: str, at: _Line) -> dt.date | None:
    text = text.strip()
    if not text:
        return None
    m = _DATE.fullmatch(text)
    try:
        if m is None:
            raise ValueError
        # Two-digit years as POSIX strptime reads them: 69-99 -> 19yy.
        yy = int(m[3])
        return dt.date(yy + (1900 if yy >= 69 else 2000), int(m[2]), int(m[1]))
    except ValueError:
        raise at.error(f"RMC date {text!r} is not a date ddmmyy") from None


def _angle(value: str, hemi: str, lat: bool, at: _Line):
    """(degrees, printed resolution [deg]) of ddmm.mm / dddmm.mm and N/S, E/W;
    None where both are empty."""
    value, hemi = value.strip(), hemi.strip()
    name, signs = ("latitude", "NS") if lat else ("longitude", "EW")
    if not value and not hemi:
        return None
    m = _ANGLE.fullmatch(value)
    if m is None or len(hemi) != 1 or hemi not in signs or float(m[2]) >= 60:
        raise at.error(
            f"{name} {value!r} {hemi!r} is not {'dd' if lat else 'ddd'}mm.mm {'/'.join(signs)}"
        )
    deg = int(m[1]) + float(m[2]) / 60.0
    return (-deg if hemi == signs[1] else deg), _resolution(m[2]) / 60.0


def _merge(ep: _Epoch, field: str, new, tol: float, at: _Line):
    """Put (value, resolution) into the epoch; a second value of the same
    field must agree within `tol` plus the two printed resolutions, and the
    finer-printed one is kept."""
    if new is None:
        return
    value, res = new
    old = ep.values.get(field)
    if old is None:
        ep.values[field] = (value, res, at.n)
        return
    diff = abs(value - old[0])
    if field == "course":
        diff = abs((value - old[0] + 180.0) % 360.0 - 180.0)
    scale = 1.0
    if field in ("lat", "lon"):  # degrees to metres on the sphere
        scale = math.radians(_R)
        if field == "lon":
            scale *= math.cos(math.radians(ep.values.get("lat", (0.0,))[0]))
    allowed = tol + 0.5 * (res + old[1]) * scale
    if diff * scale > allowed * (1 + 1e-9):
        unit = {"lat": "m", "lon": "m", "height": "m", "speed": "m/s", "course": "deg"}[
            field
        ]
        raise at.error(
            f"{field} {value:.10g} disagrees with {old[0]:.10g} from line {old[2]} of "
            f"the same fix by {diff * scale:.3g} {unit} (more than {allowed:.3g} {unit}: "
            "`tolerance` and the printed resolutions)"
        )
    if res < old[1]:
        ep.values[field] = (value, res, at.n)


def read_nmea(
    path,
    *,
    max_gap: float | None = None,
    date: dt.date | None = None,
    optional: Sequence[str] = _OPTIONAL,
    tolerance: float = 1.0,
    strict: bool = False,
) -> VoyageLog:
    """Read GPS fixes from an NMEA 0183 log: the RMC, GGA and VTG sentences of
    any talker (GP, GL, GA, GB, BD, GN, IN, ...).

    A log is read as receivers write it. Passed over, counted by kind in the
    log's `skipped` and announced in one `SkippedLinesWarning`: blank and
    comment (`#`) lines, lines that are not sentences (binary blocks, text),
    sentences of other types (GSV, GSA, proprietary `$P...`, AIS `!...`, with
    or without a checksum: they are not decoded), fix sentences whose
    checksum `*hh` is missing or wrong (a truncated or garbled line), void
    fixes (RMC status V, GGA quality 0, mode N) while the receiver acquires,
    fixes without time or position, and fixes that are no measurement:
    simulator (GGA quality 8, mode S) and manual input (GGA quality 7, mode
    M). A VTG of a skipped fix is skipped with it.

    Consecutive fix sentences with the same UTC time of day, of any talker,
    form one fix; a VTG (which has no time) belongs to the fix before it.
    Values given twice in one fix must agree within the printed resolutions
    (and, for positions and heights, `tolerance`), else `LogFormatError`; the
    more finely printed one is kept. From a fix: latitude and longitude (RMC
    or GGA), height = GGA's altitude above mean sea level [m] (the geoid
    separation is not added: heights are above the model's sphere, i.e.
    above sea level), HDOP and fix quality (GGA), speed (RMC or VTG, knots or
    km/h, to m/s) and true course (RMC or VTG). A field given in some fixes
    only is NaN in the others (e.g. the course, which receivers leave empty
    when standing still).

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
    - `optional`: which of "height", "speed", "course", "hdop" to read.
    - `tolerance`: how far two sentences of one fix may place it apart [m]
        (beyond their printed resolution), e.g. a GPGGA and a GLGGA.
    - `strict`: read nothing but valid fix sentences and checksummed
        sentences of other types, with each optional field in every fix or in
        none: any other line is a `LogFormatError` (for logs a program wrote).

    **Returns:** a `VoyageLog` whose `places` are the lines where the fixes
    begin and whose `skipped` lists what was passed over.

    **Raises:** `LogFormatError` naming the line and quoting it: a malformed
    field (time, date, position, number, altitude unit, fix quality), a fix
    sentence with too few fields, sentences of one fix that disagree,
    out-of-range values, repeated or backward times, gaps, fewer than 2
    fixes (the message lists what was skipped).
    """
    source = _source_name(path)
    unknown = set(optional) - set(_OPTIONAL)
    if unknown:
        raise ValueError(
            f"`optional` must be a subset of {_OPTIONAL}, got {sorted(unknown)}."
        )
    tolerance = float(tolerance)
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"`tolerance` must be finite and >= 0 m, got {tolerance:g}.")
    skips = _Skips(source, strict, "read_nmea")
    epochs: list[_Epoch] = []
    last_tod: float | None = None  # of the last RMC/GGA, read or skipped
    with open(path, "rb") as fh:
        data = fh.read()
    chunks = data.split(b"\n")
    if chunks and not chunks[-1]:
        chunks.pop()  # the end of the last line, not a line of its own
    for n, raw in enumerate(chunks, start=1):
        text = raw.decode("ascii", errors="replace")
        line = text.strip()
        if not line:
            skips.add("blank line", n, text, fatal=False)
            continue
        if line.startswith("#"):
            skips.add("comment", n, text, why="a comment line")
            continue
        m = _SENTENCE.match(line)
        if m is None:
            # Receivers that mix binary and NMEA output can glue a sentence to
            # the end of a binary block: read it if its checksum holds.
            m = next(
                (
                    x
                    for x in _SENTENCE.finditer(line)
                    if not _checksum(line[x.start() :])
                ),
                None,
            )
            if m is None:
                skips.add(
                    "not an NMEA sentence", n, text, why="not an NMEA 0183 sentence"
                )
                continue
            skips.add(
                "binary or text before a sentence",
                n,
                text,
                why="binary or text before the sentence on this line",
            )
            line = line[m.start() :]
            m = _SENTENCE.match(line)
            assert m is not None  # found at this position above
        address = m["address"]
        fix = line[0] == "$" and len(address) == 5 and address[0] != "P"
        kind = address[2:] if fix else None
        check = _checksum(line)
        if kind not in _FIX_TYPES:
            # Not decoded; strict mode wants the checksum of every sentence.
            skips.add(
                f"{line[0]}{address} sentence",
                n,
                text,
                why=check,
                fatal=check is not None,
            )
            continue
        if check is not None:
            how = "without checksum" if "missing" in check else "with a bad checksum"
            skips.add(f"{kind} sentence {how}", n, text, why=check)
            continue
        at = _Line(source, n, line)
        fields = line[1 : line.rindex("*")].split(",")[1:]
        count = len(fields)
        fields += [""] * 16  # fields a sentence leaves out read as empty

        if kind == "VTG":
            mode = fields[8].strip()
            if not epochs or last_tod is None or last_tod != epochs[-1].tod:
                skips.add(
                    "VTG without a fix before it",
                    n,
                    text,
                    why="VTG of no fix (it follows a skipped or no fix)",
                )
                continue
            if mode in _MODES:
                skips.add(_MODES[mode].format("VTG"), n, text)
                continue
            if count < _MIN_FIELDS[kind]:
                raise at.error(
                    f"VTG sentence with {count} fields, needs >= {_MIN_FIELDS[kind]}"
                )
            ep = epochs[-1]
            kts = _number(fields[4], "VTG speed [kn]", at)
            kmh = _number(fields[6], "VTG speed [km/h]", at)
            speed = None
            if kts is not None:
                speed = (kts[0] * _KNOT, kts[1] * _KNOT)
            elif kmh is not None:
                speed = (kmh[0] / 3.6, kmh[1] / 3.6)
            # A VTG has no time: one that disagrees with the fix before it
            # belongs to another (the receiver's cycle began with it, or a
            # sentence between was lost); it is not taken, and reported.
            before = dict(ep.values)
            try:
                _merge(ep, "speed", speed, 0.0, at)
                course = _number(fields[0], "VTG true course", at)
                _merge(ep, "course", course, 0.0, at)
            except LogFormatError as err:
                ep.values = before
                skips.add(
                    "VTG disagreeing with the fix before it", n, text, why=err.reason
                )
            continue

        # RMC or GGA: a timed fix, unless void or no measurement.
        why = quality = None
        if kind == "RMC":
            status, mode = fields[1].strip(), fields[11].strip()
            if mode in ("M", "S"):  # what it is, whether or not marked void
                why = _MODES[mode].format("RMC")
            elif status != "A":
                why = f"void fix (RMC status {status or 'empty'})"
            elif mode == "N":
                why = _MODES[mode].format("RMC")
        else:
            quality = fields[5].strip()
            if quality in ("", "0"):
                why = f"void fix (GGA quality {quality or 'empty'})"
            elif quality in _NOT_MEASURED:
                why = _NOT_MEASURED[quality]
            elif len(quality) != 1 or quality not in "123456":
                raise at.error(f"GGA fix quality {quality!r} is not one of 0-8")
        try:
            last_tod = _time_of_day(fields[0], kind, at)
        except LogFormatError:
            if why is None:
                raise
            last_tod = None  # a skipped sentence's time is not read
        if why is not None:
            skips.add(why, n, text)
            continue
        if count < _MIN_FIELDS[kind]:
            raise at.error(
                f"{kind} sentence with {count} fields, needs >= {_MIN_FIELDS[kind]}"
            )
        if last_tod is None:
            skips.add(f"fix without time ({kind})", n, text)
            continue
        k = 2 if kind == "RMC" else 1
        lat = _angle(fields[k], fields[k + 1], True, at)
        lon = _angle(fields[k + 2], fields[k + 3], False, at)
        if lat is None or lon is None:
            skips.add(f"fix without position ({kind})", n, text)
            last_tod = None  # its VTG goes with it
            continue
        if not epochs or epochs[-1].tod != last_tod:
            epochs.append(_Epoch(line=n, tod=last_tod))
        ep = epochs[-1]
        _merge(ep, "lat", lat, tolerance, at)
        _merge(ep, "lon", lon, tolerance, at)
        if kind == "RMC":
            day = _date(fields[8], at)
            if day is not None and ep.date is not None and day != ep.date:
                raise at.error(
                    f"RMC date {day} disagrees with {ep.date} of the same fix"
                )
            ep.date = day if day is not None else ep.date
            kts = _number(fields[6], "RMC speed [kn]", at)
            speed = None if kts is None else (kts[0] * _KNOT, kts[1] * _KNOT)
            _merge(ep, "speed", speed, 0.0, at)
            _merge(ep, "course", _number(fields[7], "RMC true course", at), 0.0, at)
        else:
            alt = _number(fields[8], "GGA altitude", at)
            if alt is not None and fields[9].strip() not in ("M", "m"):
                raise at.error(f"GGA altitude unit {fields[9]!r}, expected 'M'")
            _merge(ep, "height", alt, tolerance, at)
            hdop = _number(fields[7], "GGA HDOP", at)
            if hdop is not None and hdop[0] == 0.0:
                hdop = None  # some receivers write 0.0 for "unknown"
            _merge(ep, "hdop", hdop, 0.0, at)
            assert quality is not None  # read above for every GGA
            _merge(ep, "quality", (float(quality), 0.0), 0.0, at)

    skips.require_two(len(epochs), "fixes")
    places = tuple(f"line {e.line}" for e in epochs)
    stamps = _fill_dates(epochs, date)
    t0 = stamps[0]
    secs = np.array([(s - t0).total_seconds() for s in stamps])
    _check_times(secs, places, source, max_gap)

    def column(name):
        have = [name in e.values for e in epochs]
        if not any(have):
            return None
        if strict and not all(have) and name != "quality":
            i = have.index(False)
            raise LogFormatError(
                source,
                places[i],
                f"no {name} in this fix, though other fixes have one; `strict=True` "
                f"wants each field in every fix or in none (leave it out with "
                f"`optional=`, or read with strict=False: NaN where absent).",
            )
        return np.array([e.values.get(name, (np.nan,))[0] for e in epochs])

    log = VoyageLog(
        times=secs,
        lat=np.array([e.values["lat"][0] for e in epochs]),
        lon=np.array([e.values["lon"][0] for e in epochs]),
        **{f: (column(f) if f in optional else None) for f in _OPTIONAL},
        quality=column("quality"),
        start=t0 if (date is not None or any(e.date for e in epochs)) else None,
        source=source,
        places=places,
        skipped=skips.report(),
    )
    skips.warn()
    return log


def _checksum(line: str) -> str | None:
    """None if the sentence ends in a valid `*hh`, else what is wrong."""
    star = line.rfind("*")
    if star < 0:
        return "bad NMEA checksum (missing: a truncated sentence loses its *hh)"
    written = line[star + 1 :]
    want = 0
    for ch in line[1:star]:
        want ^= ord(ch)
    if not re.fullmatch(r"[0-9A-Fa-f]{2}", written):
        return f"bad NMEA checksum ({written!r} after '*' is not 2 hex digits)"
    if int(written, 16) != want:
        return f"bad NMEA checksum (written {written}, computed {want:02X})"
    return None


def _fill_dates(epochs: list[_Epoch], date: dt.date | None) -> list[dt.datetime]:
    """UTC datetimes of the fixes: RMC dates where given, else the nearest
    dated fix's date (earlier one first), rolled by a day over midnight."""
    day = dt.timedelta(days=1)
    half = dt.timedelta(hours=12)

    def stamp(d: dt.date, tod: float) -> dt.datetime:
        midnight = dt.datetime.combine(d, dt.time(), tzinfo=_UTC)
        return midnight + dt.timedelta(seconds=tod)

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
