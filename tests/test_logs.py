"""Readers of recorded voyages: round trips of the shipped example files
against the generator's values, and bad files that must fail naming the place."""

import datetime as dt
import importlib.util
import os
import re

import numpy as np
import pytest

from schuler_jax.voyage import (
    LogFormatError,
    SkippedLinesWarning,
    VoyageLog,
    read_csv,
    read_gpx,
    read_nmea,
)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
VOYAGES = os.path.join(ROOT, "examples", "voyages")
KNOT = 1852.0 / 3600.0


def _generator():
    spec = importlib.util.spec_from_file_location(
        "make_voyages", os.path.join(ROOT, "examples", "make_voyages.py")
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def generated():
    """The generator's noisy fixes, rebuilt from truth.csv and the seed."""
    gen = _generator()
    return gen, gen.observe(gen.read_truth(os.path.join(VOYAGES, "truth.csv")))


def _close(a, b, tol):
    assert a.shape == b.shape
    np.testing.assert_array_less(np.abs(a - b), tol)


# -- the generator ----------------------------------------------------------------


@pytest.mark.parametrize("name", ["truth.csv", "imu.csv"])
def test_generator_rewrites_the_shipped_file(tmp_path, name):
    """examples/make_voyages.py runs: its writers of the known truth and of
    the accelerometer log, into a temporary folder (never the tracked files),
    give the shipped files again, to one unit of each column's last written
    decimal (a last digit may round the other way on another machine)."""
    gen = _generator()
    write = {"truth.csv": gen.write_truth, "imu.csv": gen.write_imu}[name]
    path = tmp_path / name
    write(str(path))
    shipped = os.path.join(VOYAGES, name)
    new_rows = path.read_text().splitlines()
    old_rows = open(shipped).read().splitlines()
    # The declaration comment (imu.csv: '# reference: model') and the header.
    head = next(i for i, row in enumerate(old_rows) if not row.startswith("#")) + 1
    assert new_rows[:head] == old_rows[:head] and len(new_rows) == len(old_rows)
    decimals = [len(c.partition(".")[2]) for c in old_rows[head].split(",")]
    new = np.loadtxt(path, delimiter=",", skiprows=head)
    old = np.loadtxt(shipped, delimiter=",", skiprows=head)
    last = 10.0 ** -np.asarray(decimals, dtype=float)
    _close(new, old, np.broadcast_to(last + 1e-12, old.shape))


# -- round trips -------------------------------------------------------------------


def test_csv_round_trip(generated):
    _, obs = generated
    log = read_csv(os.path.join(VOYAGES, "voyage.csv"))
    np.testing.assert_array_equal(log.times, obs["time"])
    # Written with 7 decimals (lat, lon), 1 (height, course), 2 (speed, hdop).
    _close(log.lat, obs["lat"], 0.5e-7 + 1e-12)
    _close(log.lon, obs["lon"], 0.5e-7 + 1e-12)
    _close(log.height, obs["height"], 0.05 + 1e-9)
    _close(log.speed, obs["speed"], 0.005 + 1e-9)
    _close(log.course, obs["course"], 0.05 + 1e-9)
    _close(log.hdop, obs["hdop"], 1e-12)
    assert log.start is None and log.places[0] == "line 3"
    assert log.lat.flags.writeable is False


def test_gpx_round_trip(generated):
    gen, obs = generated
    log = read_gpx(os.path.join(VOYAGES, "voyage.gpx"))
    n = gen.SHORT + 1
    np.testing.assert_array_equal(log.times, obs["time"][:n])
    _close(log.lat, obs["lat"][:n], 0.5e-7 + 1e-12)
    _close(log.lon, obs["lon"][:n], 0.5e-7 + 1e-12)
    _close(log.height, obs["height"][:n], 0.05 + 1e-9)
    _close(log.hdop, obs["hdop"][:n], 1e-12)
    assert log.speed is None and log.course is None
    assert log.start == gen.GPX_START
    assert log.places[2] == "point 2 (line 6)"


def test_nmea_round_trip_through_midnight(generated):
    gen, obs = generated
    log = read_nmea(os.path.join(VOYAGES, "voyage.nmea"))
    n = gen.SHORT + 1
    # The clock passes 00:00:00 at t = 120 s; the RMC date keeps time going.
    np.testing.assert_array_equal(log.times, obs["time"][:n])
    assert log.start == gen.NMEA_START
    # ddmm.mmmmm: 0.5e-5 arc minutes.
    _close(log.lat, obs["lat"][:n], 0.5e-5 / 60 + 1e-12)
    _close(log.lon, obs["lon"][:n], 0.5e-5 / 60 + 1e-12)
    _close(log.speed, obs["speed"][:n], 0.005 * KNOT + 1e-9)
    _close(log.course, obs["course"][:n], 0.05 + 1e-9)
    _close(log.height, obs["height"][:n], 0.05 + 1e-9)
    _close(log.hdop, obs["hdop"][:n], 1e-12)
    assert log.places[:2] == ("line 1", "line 4")


def test_csv_header_mapping_and_units(tmp_path):
    p = tmp_path / "v.csv"
    p.write_text(
        "utc,Latitude [rad],Longitude [rad],sog [kn]\n"
        "2024-05-14T23:59:59Z,0.5,0.1,10\n"
        "2024-05-15T00:00:01.5Z,0.5,0.1,20\n"
        "2024-05-15T00:00:02.5Z,0.5,0.1,20\n"
    )
    log = read_csv(
        p,
        columns={"time": "utc", "lat": "Latitude", "lon": "Longitude", "speed": "sog"},
    )
    np.testing.assert_allclose(log.times, [0.0, 2.5, 3.5])
    np.testing.assert_allclose(log.lat, np.rad2deg(0.5))
    np.testing.assert_allclose(log.speed, [10 * KNOT, 20 * KNOT, 20 * KNOT])
    assert log.start == dt.datetime(2024, 5, 14, 23, 59, 59, tzinfo=dt.UTC)
    assert log.height is None and log.course is None
    with pytest.raises(LogFormatError, match=r"line 1: unit 'furlong'"):
        read_csv(
            p,
            columns={"time": "utc", "lat": "Latitude", "lon": "Longitude"},
            units={"lat": "furlong"},
        )
    with pytest.raises(LogFormatError, match=r"line 1: no column `time`"):
        read_csv(p)


def test_nmea_without_rmc_rolls_over_midnight(tmp_path):
    gen = _generator()
    lines = [
        gen._nmea("GPGGA,235959.00,5400.00000,N,01000.00000,E,1,09,1.0,0.0,M,,M,,"),
        gen._nmea("GPGGA,000000.00,5400.00100,N,01000.00000,E,1,09,1.0,0.0,M,,M,,"),
        gen._nmea("GPGGA,000001.00,5400.00200,N,01000.00000,E,1,09,1.0,0.0,M,,M,,"),
    ]
    p = tmp_path / "gga.nmea"
    p.write_text("\n".join(lines) + "\n")
    log = read_nmea(p)
    np.testing.assert_array_equal(log.times, [0.0, 1.0, 2.0])
    assert log.start is None and log.speed is None
    log = read_nmea(p, date=dt.date(2024, 1, 31))
    assert log.start == dt.datetime(2024, 1, 31, 23, 59, 59, tzinfo=dt.UTC)


# -- bad files name the place ---------------------------------------------------------


def _lines(name):
    with open(os.path.join(VOYAGES, name), newline="") as fh:
        return fh.read().splitlines()


def _write(tmp_path, name, lines):
    p = tmp_path / name
    p.write_text("\n".join(lines) + "\n")
    return p


def test_csv_truncated_line(tmp_path):
    lines = _lines("voyage.csv")
    lines[40] = lines[40][: lines[40].rindex(",")]  # line 41 loses its hdop
    with pytest.raises(LogFormatError, match=r"voyage.csv: line 41: 6 fields where"):
        read_csv(_write(tmp_path, "voyage.csv", lines))


def test_csv_backward_and_repeated_time(tmp_path):
    lines = _lines("voyage.csv")
    lines[10], lines[11] = lines[11], lines[10]  # lines 11 and 12 swapped
    with pytest.raises(LogFormatError, match=r"line 12: backward timestamp"):
        read_csv(_write(tmp_path, "a.csv", lines))
    lines = _lines("voyage.csv")
    lines[11] = lines[10]
    with pytest.raises(LogFormatError, match=r"line 12: repeated timestamp"):
        read_csv(_write(tmp_path, "b.csv", lines))


def test_csv_lat_91_and_nan(tmp_path):
    lines = _lines("voyage.csv")
    cells = lines[99].split(",")
    cells[1] = "91.0"
    lines[99] = ",".join(cells)
    with pytest.raises(LogFormatError, match=r"line 100: `lat` must be .*\[-90, 90\]"):
        read_csv(_write(tmp_path, "a.csv", lines))
    cells[1], cells[2] = "54.0", "nan"
    lines[99] = ",".join(cells)
    with pytest.raises(LogFormatError, match=r"line 100: `lon` must be finite"):
        read_csv(_write(tmp_path, "b.csv", lines))
    cells[2], cells[4] = "10.0", ""
    lines[99] = ",".join(cells)
    with pytest.raises(LogFormatError, match=r"line 100: empty `speed`"):
        read_csv(_write(tmp_path, "c.csv", lines))


def test_csv_gap(tmp_path):
    lines = _lines("voyage.csv")
    del lines[50:70]  # 20 s missing after line 50
    with pytest.raises(LogFormatError, match=r"line 51: gap of 21 s after line 50"):
        read_csv(_write(tmp_path, "a.csv", lines), max_gap=10.0)
    log = read_csv(_write(tmp_path, "a.csv", lines))  # gaps accepted by default
    assert len(log) == 1201 - 20


def test_gpx_lat_91_backward_and_truncated(tmp_path):
    lines = _lines("voyage.gpx")
    bad = list(lines)
    bad[10] = re.sub(r'lat="[^"]*"', 'lat="91.0000000"', bad[10])
    with pytest.raises(LogFormatError, match=r"point 7 \(line 11\): `lat` must be"):
        read_gpx(_write(tmp_path, "a.gpx", bad))
    bad = list(lines)
    bad[10], bad[11] = bad[11], bad[10]
    with pytest.raises(LogFormatError, match=r"point 8 \(line 12\): backward"):
        read_gpx(_write(tmp_path, "b.gpx", bad))
    text = "\n".join(lines)
    p = tmp_path / "c.gpx"
    p.write_text(text[: len(text) // 2])
    with pytest.raises(LogFormatError, match=r"c.gpx: not a readable GPX file.*line"):
        read_gpx(p)


def test_nmea_bad_checksum_and_truncated(tmp_path):
    lines = _lines("voyage.nmea")
    bad = list(lines)
    assert bad[20].startswith("$GPVTG,")
    bad[20] = bad[20].replace(",T,", ",T,7", 1)  # corrupted, checksum kept
    p = _write(tmp_path, "a.nmea", bad)
    with pytest.raises(LogFormatError, match=r"line 21: bad NMEA checksum"):
        read_nmea(p, strict=True)
    # By default the corrupted line is skipped, reported and warned about.
    with pytest.warns(SkippedLinesWarning, match=r"VTG sentence with a bad checksum"):
        log = read_nmea(p)
    assert len(log) == 301 and np.isfinite(log.speed).all()
    assert [(s.kind, s.count, s.line) for s in log.skipped] == [
        ("VTG sentence with a bad checksum", 1, 21)
    ]
    bad = list(lines)
    bad[33] = bad[33][:30]  # a truncated sentence has lost its *hh
    p = _write(tmp_path, "b.nmea", bad)
    with pytest.raises(LogFormatError, match=r"line 34: bad NMEA checksum.*missing"):
        read_nmea(p, strict=True)
    with pytest.warns(SkippedLinesWarning, match=r"RMC sentence without checksum"):
        log = read_nmea(p)
    # Line 34 was the RMC of fix 12; its GGA still gives the fix, without speed
    # (the VTG after it still gives speed and course).
    assert len(log) == 301 and log.places[11] == "line 35"


def test_nmea_backward_time_and_void_fix(tmp_path):
    gen = _generator()
    lines = _lines("voyage.nmea")
    bad = lines[:12] + lines[6:9] + lines[12:]  # the fix of line 7 again at line 13
    with pytest.raises(LogFormatError, match=r"line 13: backward timestamp"):
        read_nmea(_write(tmp_path, "a.nmea", bad))
    bad = list(lines)
    body = bad[3][1 : bad[3].index("*")].replace(",A,", ",V,", 1)
    bad[3] = gen._nmea(body)
    p = _write(tmp_path, "b.nmea", bad)
    with pytest.raises(LogFormatError, match=r"line 4: void fix \(RMC status V\)"):
        read_nmea(p, strict=True)
    with pytest.warns(SkippedLinesWarning, match=r"void fix \(RMC status V\)"):
        assert len(read_nmea(p)) == 301  # the fix keeps its GGA


def test_voyage_log_validates():
    with pytest.raises(LogFormatError, match=r"sample 1: `lat` must be"):
        VoyageLog(times=[0.0, 1.0], lat=[0.0, 91.0], lon=[0.0, 0.0])
    with pytest.raises(LogFormatError, match=r"`course` must have the shape"):
        VoyageLog(times=[0.0, 1.0], lat=[0.0, 0.0], lon=[0.0, 0.0], course=[1.0])
    with pytest.raises(LogFormatError, match=r"sample 1: repeated timestamp"):
        VoyageLog(times=[0.0, 0.0], lat=[0.0, 0.0], lon=[0.0, 0.0])


def test_missing_parser_names_the_extra(monkeypatch, tmp_path):
    import builtins

    real = builtins.__import__

    def no_gpxpy(name, *args, **kwargs):
        if name.startswith("gpxpy"):
            raise ImportError("no gpxpy")
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_gpxpy)
    with pytest.raises(ImportError, match=r"pip install schuler-jax\[logs\]"):
        read_gpx(os.path.join(VOYAGES, "voyage.gpx"))


# -- what receivers write -------------------------------------------------------------


def _fix(gen, hms, lat="5400.00000", quality="1", talker="GP"):
    return gen._nmea(
        f"{talker}GGA,{hms},{lat},N,01000.00000,E,{quality},09,1.0,5.0,M,,M,,"
    )


def test_nmea_skips_what_is_not_a_fix_and_reports_it(tmp_path):
    gen = _generator()
    lines = [
        "# Name: a receiver",
        "",
        "$GPGSV,3,1,12,28,14,150,41",  # no checksum: skipped all the same
        "!AIVDM,1,1,,B,13nUgBWP01PkHvDU7<kC4wvJ2>`<,0*27",
        "\x00\xb5b\x01\x07binary",
        gen._nmea("PGRME,15.0,M,45.0,M,25.0,M"),
        _fix(gen, "120000.00", quality="0"),
        _fix(gen, "120001.00"),
        _fix(gen, "120001.00", talker="GL"),  # the same epoch, another talker
        _fix(gen, "120002.00", lat="5400.00010"),
        _fix(gen, "120003.00", quality="8"),
        _fix(gen, "120004.00", quality="7"),
        _fix(gen, "120005.00", lat="5400.00020"),
    ]
    p = _write(tmp_path, "r.nmea", lines)
    with pytest.warns(SkippedLinesWarning) as caught:
        log = read_nmea(p)
    assert len(caught) == 1
    np.testing.assert_array_equal(log.times, [0.0, 1.0, 4.0])
    assert log.places == ("line 8", "line 10", "line 13")
    np.testing.assert_array_equal(log.quality, [1.0, 1.0, 1.0])
    got = {s.kind: (s.count, s.line) for s in log.skipped}
    assert got == {
        "comment": (1, 1),
        "blank line": (1, 2),
        "$GPGSV sentence": (1, 3),
        "!AIVDM sentence": (1, 4),
        "not an NMEA sentence": (1, 5),
        "$PGRME sentence": (1, 6),
        "void fix (GGA quality 0)": (1, 7),
        "simulated fix (GGA quality 8)": (1, 11),
        "manual fix (GGA quality 7)": (1, 12),
    }
    message = str(caught[0].message)
    assert (
        "simulated fix (GGA quality 8) (first at line 11: $GPGGA,120003.00" in message
    )
    # strict: today's reader, refusing the first line it cannot use.
    with pytest.raises(LogFormatError, match=r"line 1: a comment line: '# Name"):
        read_nmea(p, strict=True)
    with pytest.raises(LogFormatError, match=r"line 2: void fix \(GGA quality 0\)"):
        read_nmea(_write(tmp_path, "s.nmea", lines[5:]), strict=True)


def test_nmea_sentences_of_one_epoch_agree_within_tolerance(tmp_path):
    gen = _generator()
    # 0.00060' of latitude = 1.11 m apart.
    lines = [
        _fix(gen, "120001.00"),
        _fix(gen, "120001.00", lat="5400.00060", talker="GL"),
        _fix(gen, "120002.00"),
    ]
    p = _write(tmp_path, "d.nmea", lines)
    with pytest.raises(
        LogFormatError,
        match=r"line 2: lat 54.00001 disagrees with 54 from line 1 of the same fix "
        r"by 1.11 m .*`tolerance`.*: \$GLGGA,120001.00,",
    ):
        read_nmea(p)
    assert len(read_nmea(p, tolerance=1.2)) == 2


def test_nmea_partial_field_is_nan_and_strict_names_optional(tmp_path):
    gen = _generator()
    lines = [
        gen._nmea("GPRMC,120000.00,A,5400.00000,N,01000.00000,E,0.00,,140524,,,A"),
        gen._nmea("GPRMC,120001.00,A,5400.00000,N,01000.00000,E,1.00,90.0,140524,,,A"),
        gen._nmea("GPRMC,120002.00,A,5400.00000,N,01000.00000,E,1.00,91.0,140524,,,A"),
    ]
    p = _write(tmp_path, "c.nmea", lines)
    log = read_nmea(p)
    np.testing.assert_array_equal(log.course, [np.nan, 90.0, 91.0])
    assert log.quality is None and log.height is None
    with pytest.raises(LogFormatError, match=r"line 1: no course .*`optional=`"):
        read_nmea(p, strict=True)
    assert read_nmea(p, strict=True, optional=("speed",)).course is None


def test_nmea_malformed_fields_name_the_line(tmp_path):
    gen = _generator()
    good = gen._nmea("GPRMC,120001.00,A,5400.00000,N,01000.00000,E,1.0,90.0,140524,,,A")
    cases = {
        "GPRMC,120000.00,A,5400.00000,N,01000.00000,E,1.0,90.0,2208-1,,,A": (
            r"line 1: RMC date '2208-1' is not a date ddmmyy: \$GPRMC,120000.00,A"
        ),
        "GPRMC,12:00:00,A,5400.00000,N,01000.00000,E,1.0,90.0,140524,,,A": (
            r"line 1: RMC time '12:00:00' is not hhmmss"
        ),
        "GPRMC,120000.00,A,54x0.00000,N,01000.00000,E,1.0,90.0,140524,,,A": (
            r"line 1: latitude '54x0.00000' 'N' is not ddmm.mm N/S"
        ),
        "GPRMC,120000.00,A,5400.00000,N,01000.00000,E,fast,90.0,140524,,,A": (
            r"line 1: RMC speed \[kn\] 'fast' is not a number"
        ),
        "GPGGA,120000.00,5400.00000,N,01000.00000,E,9,09,1.0,5.0,M,,M,,": (
            r"line 1: GGA fix quality '9' is not one of 0-8"
        ),
    }
    for i, (body, match) in enumerate(cases.items()):
        with pytest.raises(LogFormatError, match=match):
            read_nmea(_write(tmp_path, f"m{i}.nmea", [gen._nmea(body), good]))


def test_messages_show_values_not_reprs(tmp_path):
    lines = _lines("voyage.csv")
    cells = lines[99].split(",")
    cells[1] = "91.0"
    lines[99] = ",".join(cells)
    with pytest.raises(LogFormatError) as err:
        read_csv(_write(tmp_path, "a.csv", lines))
    assert str(err.value).endswith("`lat` must be finite and in [-90, 90] deg; got 91.")
