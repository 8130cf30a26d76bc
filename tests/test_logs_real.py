"""`read_nmea` on real receiver captures (tests/data/nmea, from gpsd's
regression tests): fix count, time span and positions against an independent
parse (`_nmea_reference`), and the refusals with their reasons."""

import math
import os
import warnings

import numpy as np
import pytest
from _nmea_reference import reference_fixes

import schuler_jax as sj

HERE = os.path.dirname(os.path.abspath(__file__))
NMEA = os.path.join(HERE, "data", "nmea")
R = 6.371e6  # m, to express position differences in metres

# Captures the plain call reads (every one must match the independent parse).
READ = [
    "ac12.log",
    "bu353-glonass.log",
    "sirfstarv-nmea.log",
    "beidou-bd.log",
    "rst39.log",
    "haicom-305N.log",
    "garmin-10x.log",
    "firefly-II.log",
    "ublox-lea-5h.log",
    "gp-320fw-2019-04-07-coldboot.log",
    "ublox-zed-f9p_hpg1.11-lines1-170.log",
]
# Captures the plain call refuses, and the reason the message must give.
REFUSED = {
    "GPSmap-76S.log": r"0 fixes; need >= 2\. Skipped: 12 x simulated fix \(RMC mode S\)"
    r".*12 x simulated fix \(GGA quality 8\)",
    "ais_unpack_sixbit.log": r"0 fixes.*!AIVDM sentence",
    "april6_2019.log": r"line 15: RMC date '2208-1' is not a date ddmmyy: \$GPRMC,",
    "humminbird-M37.log": r"line 85: backward timestamp",
    "bundg_zeus_9.log": r"line 57: lat .* disagrees with .* from line 31 of the same "
    r"fix by 1\.48 m .*`tolerance`",
    "hp58534a.log": r"0 fixes.*GGA sentence without checksum",
}


def _read(name, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sj.SkippedLinesWarning)
        return sj.read_nmea(os.path.join(NMEA, name), **kwargs)


def test_every_shipped_capture_is_listed():
    assert sorted(os.listdir(NMEA)) == sorted([*READ, *REFUSED])


@pytest.mark.parametrize("name", READ)
def test_fixes_agree_with_the_independent_parse(name):
    ref = reference_fixes(os.path.join(NMEA, name))
    log = _read(name)
    assert len(log) == ref.count
    assert log.places == tuple(f"line {n}" for n in ref.lines)
    # The same time stamps (from the same strings, parsed twice).
    np.testing.assert_allclose(
        log.times, np.subtract(ref.times, ref.times[0]), atol=1e-9
    )
    # Positions: the reference takes a fix's first sentence, the reader the
    # most finely printed one; they agree within the 1 m tolerance and the
    # printed resolution (1e-4 arc minute = 0.19 m).
    north = np.deg2rad(log.lat - np.array(ref.lat)) * R
    east = np.deg2rad(log.lon - np.array(ref.lon)) * R * np.cos(np.deg2rad(log.lat))
    assert float(np.max(np.hypot(north, east))) < 1.2
    # Never a manual or simulated fix.
    if log.quality is not None:
        q = log.quality[np.isfinite(log.quality)]
        assert np.all((q >= 1) & (q <= 6))


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_refusals_name_the_reason(name):
    with pytest.raises(sj.LogFormatError, match=REFUSED[name]) as err:
        _read(name)
    # Messages quote lines, never Python reprs of internals.
    assert "np.float64" not in str(err.value) and "(('" not in str(err.value)


def test_a_looser_tolerance_reads_the_moving_boat():
    name = "bundg_zeus_9.log"
    ref = reference_fixes(os.path.join(NMEA, name))
    log = _read(name, tolerance=3.0)
    assert len(log) == ref.count == 148
    assert log.times[-1] == pytest.approx(ref.span)
    # 5.6 kn on about 230 deg: the fixes' own speed and course.
    assert np.nanmedian(log.speed) == pytest.approx(5.6 * 1852 / 3600, abs=0.2)
    d_north = np.deg2rad(log.lat[-1] - log.lat[0]) * R
    d_east = np.deg2rad(log.lon[-1] - log.lon[0]) * R * math.cos(np.deg2rad(log.lat[0]))
    assert np.hypot(d_north, d_east) / log.times[-1] == pytest.approx(
        5.6 * 1852 / 3600, rel=0.15
    )


def test_skip_report_and_warning():
    path = os.path.join(NMEA, "bu353-glonass.log")
    with pytest.warns(sj.SkippedLinesWarning) as caught:
        log = sj.read_nmea(path)
    assert len(caught) == 1  # one warning per read
    kinds = {s.kind: s for s in log.skipped}
    assert kinds["comment"].line == 1 and kinds["comment"].text.startswith("# Name: BU")
    assert "void fix (RMC status V)" in kinds and "$GNGSA sentence" in kinds
    assert "void fix (RMC status V)" in str(caught[0].message)
    # Comment lines alone hold no data: reported, but no warning.
    text = open(path, encoding="ascii").read().splitlines()
    assert kinds["comment"].count == sum(t.startswith("#") for t in text)
    # Fixes without their GGA: NaN there, the rest read.
    assert np.isnan(log.height).any() and np.isfinite(log.height).any()
    assert np.all(np.isnan(log.height) == np.isnan(log.hdop))
    with pytest.raises(sj.LogFormatError, match=r"line 1: a comment line"):
        sj.read_nmea(path, strict=True)


def test_talkers_of_one_epoch_merge():
    # SiRFstar V: GPGGA and GLGGA of each epoch, then a GNRMC.
    ref = reference_fixes(os.path.join(NMEA, "sirfstarv-nmea.log"))
    log = _read("sirfstarv-nmea.log")
    assert len(log) == ref.count == 59
    assert not any("GGA" in s.kind for s in log.skipped)
    assert np.isfinite(log.height).all() and np.isfinite(log.speed).all()
