"""Reader of PX4 flight logs (ULog, through `pyulog`): the GPS fixes into a
`VoyageLog`, the accelerometer with the attitude into a `SpecificForceLog`.

Axes. PX4 writes the accelerometer in body axes FRD (forward, right, down)
and the attitude as the quaternion from FRD to NED (North, East, Down), its
Down along the measured gravity (the plumb line). schuler-jax's axes are FLU
(forward, left, up) and ENU (East, North, Up), so PX4's body axes are (x, -y,
-z) of the project's, and PX4's pitch (nose up positive) is the opposite of
the project's (bow down positive, `body_to_level`); roll and yaw agree. The
reader converts once: $f_{ENU} = P\\,C(q)\\,f_{FRD}$ with $C(q)$ the
quaternion's rotation matrix and $P$ the swap NED -> ENU, and returns the
force in level axes ENU against the plumb line (`reference="plumb"`).
"""

import datetime as dt
import os
from typing import NamedTuple

import numpy as np

from ._imu import SpecificForceLog
from ._logs import (
    _UTC,
    LogFormatError,
    VoyageLog,
    _check_times,
    _require,
    _Skips,
)

# PX4 `fix_type` (0-1 no fix, 2 2D, 3 3D, 4 RTCM code differential, 5 RTK
# float, 6 RTK fixed, 8 extrapolated) as the NMEA GGA quality `VoyageLog`
# keeps: 1 GPS, 2 differential, 5 RTK float, 4 RTK fixed, 6 estimated.
_QUALITY = {2: 1.0, 3: 1.0, 4: 2.0, 5: 5.0, 6: 4.0, 8: 6.0}
_GPS_TOPICS = ("vehicle_gps_position", "sensor_gps")
_IMU_TOPICS = ("sensor_combined", "vehicle_acceleration")


class FlightLog(NamedTuple):
    """What `read_ulog` returns: `gps` (a `VoyageLog` of the GPS fixes) and
    `imu` (a `SpecificForceLog` in level axes ENU against the plumb line, or
    None when the log has no accelerometer or attitude). Both `start`s come
    from one clock, so the accelerometer's first sample lies
    `(imu.start - gps.start).total_seconds()` after the first fix (the
    `time_offset` of `SpecificForceReplay.from_log`)."""

    gps: VoyageLog
    imu: SpecificForceLog | None


def _topic(ulog, names, source, what):
    data = {(d.name, d.multi_id): d for d in ulog.data_list}
    for name in names:
        if (name, 0) in data:
            return name, data[(name, 0)].data
    have = sorted({d.name for d in ulog.data_list})
    raise LogFormatError(
        source, None, f"no {what} topic ({' or '.join(names)}); the log has {have}."
    )


def _field(data, names, topic, source):
    for name in names:
        if name in data:
            return np.asarray(data[name])
    raise LogFormatError(source, None, f"topic {topic} has none of {list(names)}.")


def _quaternion_matrices(q):
    """(K, 3, 3) rotation matrices of unit quaternions (w, x, y, z): body
    axes to the reference axes (PX4: FRD to NED)."""
    w, x, y, z = (q[:, i] for i in range(4))
    return np.stack(
        [
            np.stack(
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1
            ),
            np.stack(
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1
            ),
            np.stack(
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1
            ),
        ],
        axis=-2,
    )


def _interpolate_quaternions(t_q, q, t):
    """Unit quaternions at times `t` [us]: normalised linear interpolation
    between the logged ones, after choosing each sign (q and -q are one
    attitude) continuous with the one before."""
    q = np.array(q, dtype=np.float64)
    for k in range(1, q.shape[0]):
        if q[k] @ q[k - 1] < 0:
            q[k] = -q[k]
    out = np.stack([np.interp(t, t_q, q[:, i]) for i in range(4)], axis=1)
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def read_ulog(
    path,
    *,
    gps_topic: str | None = None,
    imu_topic: str | None = None,
    max_gap: float | None = None,
    imu_max_gap: float | None = 1.0,
) -> FlightLog:
    """Read a PX4 flight log (ULog, with the parser `pyulog`).

    GPS: `vehicle_gps_position` (or `sensor_gps`; `gps_topic` chooses):
    latitude, longitude, height above mean sea level, speed and course over
    ground, HDOP and fix quality (PX4 `fix_type` as the NMEA quality of
    `VoyageLog.quality`), at the sample times (`timestamp_sample` where
    logged). Samples without a fix (`fix_type` < 2) and repeats of the
    previous fix (the same `time_utc_usec`) are skipped and listed in
    `gps.skipped`. `gps.start` is the UTC time of the first fix.

    Accelerometer: `sensor_combined` (or `vehicle_acceleration`; `imu_topic`
    chooses), the specific force in body axes FRD, turned by the attitude
    `vehicle_attitude` (quaternion FRD -> NED, interpolated to the
    accelerometer's times) into level axes ENU once (see the module notes);
    its vertical is the plumb line (`reference="plumb"`).

    **Arguments:**

    - `path`: the `.ulg` file.
    - `gps_topic`, `imu_topic`: the topics to read (None: the first present).
    - `max_gap`: longest accepted step between fixes [s]; None accepts any.
    - `imu_max_gap`: longest accepted step between accelerometer samples [s].

    **Returns:** a `FlightLog` (`gps`, `imu`; `imu` None without an
    accelerometer or attitude topic).

    **Raises:** `ImportError` without `pyulog` (`pip install
    schuler-jax[logs]`); `LogFormatError` for a file pyulog cannot read, no
    GPS topic, fewer than 2 fixes, non-finite values, backward times, gaps.
    """
    _require("pyulog")
    import pyulog

    source = os.fspath(path)
    try:
        ulog = pyulog.ULog(source)
    except Exception as err:  # pyulog raises bare exceptions on bad files
        raise LogFormatError(source, None, f"not a readable ULog file: {err}") from None

    topic, gps = _topic(ulog, (gps_topic,) if gps_topic else _GPS_TOPICS, source, "GPS")
    stamp = _field(gps, ("timestamp_sample", "timestamp"), topic, source).astype(
        np.int64
    )
    utc = _field(gps, ("time_utc_usec",), topic, source).astype(np.int64)
    fix = _field(gps, ("fix_type",), topic, source).astype(int)
    if "latitude_deg" in gps:
        lat, lon = np.asarray(gps["latitude_deg"]), np.asarray(gps["longitude_deg"])
    else:  # older PX4: integers of 1e-7 deg
        lat, lon = np.asarray(gps["lat"]) * 1e-7, np.asarray(gps["lon"]) * 1e-7
    if "altitude_msl_m" in gps:
        height = np.asarray(gps["altitude_msl_m"], dtype=np.float64)
    else:  # older PX4: mm
        height = np.asarray(gps["alt"], dtype=np.float64) * 1e-3
    skips = _Skips(source, False, "read_ulog")
    keep = []
    for i in range(stamp.size):
        text = f"{topic}[{i}]: fix_type {fix[i]}, time_utc_usec {utc[i]}"
        if fix[i] < 2:
            skips.add(f"no fix ({topic} fix_type < 2)", i, text)
        elif keep and utc[i] == utc[keep[-1]]:
            skips.add(f"repeated fix ({topic}, same time_utc_usec)", i, text)
        else:
            keep.append(i)
    skips.require_two(len(keep), f"GPS fixes in {topic}")
    k = np.array(keep)
    if utc[k[0]] <= 0:
        raise LogFormatError(source, f"{topic}[{k[0]}]", "no UTC time (time_utc_usec).")
    # One clock for both logs: boot time [us] -> UTC, from the first fix.
    boot_to_utc = int(utc[k[0]] - stamp[k[0]])
    start = dt.datetime(1970, 1, 1, tzinfo=_UTC) + dt.timedelta(
        microseconds=int(stamp[k[0]]) + boot_to_utc
    )
    times = (stamp[k] - stamp[k[0]]) * 1e-6
    places = tuple(f"{topic}[{i}]" for i in k)
    _check_times(times, places, source, max_gap)
    course = (
        np.asarray(gps["cog_rad"], dtype=np.float64)[k] if "cog_rad" in gps else None
    )
    voyage = VoyageLog(
        times=times,
        lat=lat[k],
        lon=lon[k],
        height=height[k],
        speed=np.asarray(gps["vel_m_s"], dtype=np.float64)[k]
        if "vel_m_s" in gps
        else None,
        course=None if course is None else np.mod(np.rad2deg(course), 360.0),
        hdop=np.asarray(gps["hdop"], dtype=np.float64)[k] if "hdop" in gps else None,
        quality=np.array([_QUALITY.get(int(f), 1.0) for f in fix[k]]),
        start=start,
        source=source,
        places=places,
        skipped=skips.report(),
    )
    skips.warn()

    names = {d.name for d in ulog.data_list}
    imu_names = (imu_topic,) if imu_topic else _IMU_TOPICS
    if "vehicle_attitude" not in names or not any(n in names for n in imu_names):
        return FlightLog(voyage, None)
    itopic, imu = _topic(ulog, imu_names, source, "accelerometer")
    if itopic == "sensor_combined":
        t_imu = np.asarray(imu["timestamp"], dtype=np.int64) + np.asarray(
            imu["accelerometer_timestamp_relative"], dtype=np.int64
        )
        f_frd = np.stack([imu[f"accelerometer_m_s2[{i}]"] for i in range(3)], axis=1)
    else:
        t_imu = _field(imu, ("timestamp_sample", "timestamp"), itopic, source)
        f_frd = np.stack([imu[f"xyz[{i}]"] for i in range(3)], axis=1)
    _, att = _topic(ulog, ("vehicle_attitude",), source, "attitude")
    t_att = _field(att, ("timestamp_sample", "timestamp"), "vehicle_attitude", source)
    q = np.stack([att[f"q[{i}]"] for i in range(4)], axis=1).astype(np.float64)
    # Only where the attitude is known: no extrapolation of the quaternion.
    inside = (t_imu >= t_att[0]) & (t_imu <= t_att[-1])
    t_imu, f_frd = t_imu[inside].astype(np.int64), f_frd[inside].astype(np.float64)
    if t_imu.size < 2:
        return FlightLog(voyage, None)
    frd_to_ned = _quaternion_matrices(_interpolate_quaternions(t_att, q, t_imu))
    f_ned = np.einsum("kij,kj->ki", frd_to_ned, f_frd)
    f_enu = np.stack([f_ned[:, 1], f_ned[:, 0], -f_ned[:, 2]], axis=1)
    iplaces = tuple(f"{itopic}[{i}]" for i in np.flatnonzero(inside))
    bad = ~np.all(np.isfinite(f_enu), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise LogFormatError(
            source, iplaces[i], "non-finite accelerometer or attitude."
        )
    t_rel = (t_imu - t_imu[0]) * 1e-6
    _check_times(t_rel, iplaces, source, imu_max_gap)
    imu_start = dt.datetime(1970, 1, 1, tzinfo=_UTC) + dt.timedelta(
        microseconds=int(t_imu[0]) + boot_to_utc
    )
    return FlightLog(
        voyage,
        SpecificForceLog(
            t_rel, f_enu, "level", None, imu_start, source, iplaces, "plumb"
        ),
    )


__all__ = ["FlightLog", "read_ulog"]
