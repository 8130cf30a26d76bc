"""`read_ulog` on a real PX4 flight log (tests/data/ulog, from pyulog's
tests): the GPS against the raw topic, and the frame conversion against the
project's own `body_to_level` driven by PX4's Euler angles, converted by the
declared convention (FRD = (x, -y, -z) of FLU; PX4 pitch = -pitch)."""

import os
import warnings

import numpy as np
import pytest

import schuler_jax as sj

pyulog = pytest.importorskip("pyulog")

FLIGHT = os.path.join(
    os.path.dirname(os.path.abspath(__file__)), "data", "ulog", "sample_log_small.ulg"
)


@pytest.fixture(scope="module")
def flight():
    with warnings.catch_warnings():
        warnings.simplefilter("error", sj.SkippedLinesWarning)  # nothing skipped
        return sj.read_ulog(FLIGHT)


@pytest.fixture(scope="module")
def raw():
    return pyulog.ULog(FLIGHT)


def test_gps_is_the_topic(flight, raw):
    gps = raw.get_dataset("vehicle_gps_position").data
    log = flight.gps
    assert np.all(gps["fix_type"] == 3) and len(log) == gps["timestamp"].size == 32
    np.testing.assert_array_equal(log.lat, gps["lat"] * 1e-7)
    np.testing.assert_array_equal(log.lon, gps["lon"] * 1e-7)
    np.testing.assert_allclose(log.height, gps["alt"] * 1e-3)
    np.testing.assert_allclose(
        log.times, (gps["timestamp"] - gps["timestamp"][0]) / 1e6
    )
    np.testing.assert_allclose(log.speed, gps["vel_m_s"], rtol=1e-7)
    np.testing.assert_array_equal(log.quality, 1.0)  # 3D fix
    first_utc = gps["time_utc_usec"][0] / 1e6
    assert log.start.timestamp() == pytest.approx(first_utc, abs=1e-6)
    assert log.places[5] == "vehicle_gps_position[5]"


def _px4_euler(q):
    """PX4's Euler angles (roll, pitch, yaw) [deg] of quaternions FRD -> NED."""
    w, x, y, z = q.T
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1, 1))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.rad2deg(np.stack([roll, pitch, yaw], axis=1))


def test_frame_conversion_is_the_declared_convention(flight, raw):
    imu = flight.imu
    assert imu is not None and imu.frame == "level" and imu.reference == "plumb"
    comb = raw.get_dataset("sensor_combined").data
    att = raw.get_dataset("vehicle_attitude").data
    # At the attitude's own samples (no interpolation): sensor_combined and
    # vehicle_attitude share their timestamps in this log.
    t_acc = comb["timestamp"] + comb["accelerometer_timestamp_relative"]
    frd = np.stack([comb[f"accelerometer_m_s2[{i}]"] for i in range(3)], axis=1)
    q = np.stack([att[f"q[{i}]"] for i in range(4)], axis=1).astype(float)
    i = np.flatnonzero(np.isin(t_acc, att["timestamp"]))
    assert i.size > 100
    j = np.searchsorted(att["timestamp"], t_acc[i])
    px4 = _px4_euler(q[j])
    # The project's axes: FLU = (x, -y, -z) of FRD; roll and yaw as PX4's,
    # pitch the opposite sign (bow down positive).
    flu = frd[i] * np.array([1.0, -1.0, -1.0])
    attitude = px4 * np.array([1.0, -1.0, 1.0])
    level = np.einsum("kij,kj->ki", sj.voyage.body_to_level(attitude), flu)
    row = {place: n for n, place in enumerate(imu.places)}
    got = imu.force[[row[f"sensor_combined[{k}]"] for k in i]]
    np.testing.assert_allclose(got, level, rtol=0, atol=1e-5)


def test_levelled_force_on_the_ground(flight):
    imu = flight.imu
    assert imu is not None
    f = imu.force.mean(axis=0)
    # A vehicle barely moving (GPS speed < 0.3 m/s): levelled to the plumb
    # line, the horizontal specific force is the IMU's bias, not the model's
    # 0.0137 m/s^2 North at 63.4 N; Up is the local gravity.
    assert np.hypot(f[0], f[1]) < 0.02
    assert f[2] == pytest.approx(9.7, abs=0.2)
    # One clock: the accelerometer starts 0.145 s before the first fix.
    assert (imu.start - flight.gps.start).total_seconds() == pytest.approx(
        -0.144932, abs=1e-6
    )


def test_not_a_ulog(tmp_path):
    p = tmp_path / "x.ulg"
    p.write_bytes(b"not a ulog at all")
    with pytest.raises(sj.LogFormatError, match="not a readable ULog file"):
        sj.read_ulog(p)
