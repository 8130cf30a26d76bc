"""An independent reading of NMEA 0183 fixes, for checking `read_nmea` on real
receiver captures: plain string splitting and the XOR checksum, written apart
from the library's reader (no shared code).

A fix is one UTC time of day at which the file has at least one valid RMC
(status A) or GGA (quality 1-6) sentence with a position, from any talker;
consecutive sentences with the same time of day are one fix. Sentences whose
checksum is missing or wrong, and all other sentence types, are ignored; a
sentence is read from the last `$` of its line (receivers glue sentences to
binary output).
GGA quality 7 (manual input) and 8 (simulator) are not fixes; `simulated`
counts the times of day that have them.
"""

import dataclasses


def _checksum_ok(line: str) -> bool:
    star = line.rfind("*")
    if star < 0 or len(line) - star - 1 != 2:
        return False
    want = 0
    for ch in line[1:star]:
        want ^= ord(ch)
    try:
        return int(line[star + 1 :], 16) == want
    except ValueError:
        return False


def _degrees(value: str, hemisphere: str, width: int) -> float | None:
    """ddmm.mmm (width 2) or dddmm.mmm (width 3), N/E positive."""
    if len(value) <= width or hemisphere not in ("N", "S", "E", "W"):
        return None
    try:
        deg = int(value[:width]) + float(value[width:]) / 60.0
    except ValueError:
        return None
    return -deg if hemisphere in ("S", "W") else deg


def _seconds_of_day(hhmmss: str) -> float | None:
    try:
        h, m, s = int(hhmmss[0:2]), int(hhmmss[2:4]), float(hhmmss[4:])
    except ValueError:
        return None
    if not (0 <= h < 24 and 0 <= m < 60 and 0 <= s < 61):
        return None
    return 3600.0 * h + 60.0 * m + s


@dataclasses.dataclass
class ReferenceFixes:
    """Fixes in file order: `times` (seconds of day, a day added at each
    backward jump of more than 12 h), `lat`, `lon` [deg] (the first valid
    sentence of the fix), `lines` (1-based line of that sentence);
    `simulated`: the number of GGA sentences of quality 7 or 8."""

    times: list[float]
    lat: list[float]
    lon: list[float]
    lines: list[int]
    simulated: int

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def span(self) -> float:
        return self.times[-1] - self.times[0] if self.times else 0.0


def reference_fixes(path) -> ReferenceFixes:
    with open(path, "rb") as fh:
        raw = fh.read().decode("ascii", errors="replace")
    times: list[float] = []
    lat: list[float] = []
    lon: list[float] = []
    lines: list[int] = []
    last_tod = None
    simulated = 0
    # Lines end at "\n" only (binary blocks hold other control bytes).
    for n, text in enumerate(raw.split("\n"), start=1):
        # A sentence may follow binary output on the same line: from its `$`.
        line = text.strip()
        line = line[line.rfind("$") :] if "$" in line else line
        if len(line) < 7 or line[0] != "$" or not _checksum_ok(line):
            continue
        fields = line[: line.rfind("*")].split(",")
        kind = fields[0][3:]
        if kind == "RMC" and len(fields) >= 7:
            ok = fields[2] == "A"
            la, lo = (
                _degrees(fields[3], fields[4], 2),
                _degrees(fields[5], fields[6], 3),
            )
        elif kind == "GGA" and len(fields) >= 7:
            quality = fields[6]
            simulated += quality in ("7", "8")
            ok = quality in ("1", "2", "3", "4", "5", "6")
            la, lo = (
                _degrees(fields[2], fields[3], 2),
                _degrees(fields[4], fields[5], 3),
            )
        else:
            continue
        tod = _seconds_of_day(fields[1])
        if not ok or tod is None or la is None or lo is None:
            continue
        if tod == last_tod:
            continue
        last_tod = tod
        day = times[-1] - times[-1] % 86400.0 if times else 0.0
        t = day + tod
        if times and t < times[-1] - 43200.0:
            t += 86400.0
        times.append(t)
        lat.append(la)
        lon.append(lo)
        lines.append(n)
    return ReferenceFixes(times, lat, lon, lines, simulated)
