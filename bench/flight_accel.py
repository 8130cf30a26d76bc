"""A real PX4 flight: the horizontal specific force from the GPS (smoothed
track) against the accelerometer's (levelled by the attitude), below 0.05 Hz.

    python bench/flight_accel.py [FLIGHT.ulg]

(default: tests/data/ulog/sample_log_small.ulg, 6.2 s of GPS at 63.4 N).
Both in the model's level axes ENU: the GPS track's `sj.specific_force`
(the track's acceleration less gravitation), and the accelerometer replayed
along the track (`SpecificForceReplay`, the log against the plumb line,
converted once). Below 0.05 Hz a record of a few seconds holds only its
mean, so the means over the fixes are compared, against the smoother's
reported 1-sigma of the smoothed acceleration (`acceleration_sigma`, its
mean over the fixes). Printed: the difference as read (the plumb-line log
taken as the model's axes, the error physics.md 1c describes) and with the
declared conversion.
"""

import os
import sys
import warnings

import jax
import jax.numpy as jnp
import numpy as np

import schuler_jax as sj

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "tests", "data", "ulog", "sample_log_small.ulg")


def main(argv=None) -> int:
    jax.config.update("jax_enable_x64", True)  # schuler-jax computes in float64
    argv = sys.argv[1:] if argv is None else argv
    path = argv[0] if argv else DEFAULT
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", sj.SkippedLinesWarning)
        gps, imu = sj.read_ulog(path)
    if imu is None:
        print(f"{path}: no accelerometer and attitude")
        return 1
    track = sj.SmoothedTrack.from_log(gps)
    offset = (imu.start - gps.start).total_seconds()
    plumb = sj.SpecificForceReplay.from_log(track, imu, offset, degree=1)
    as_read = sj.SpecificForceReplay(
        track, imu.times + offset, imu.force, degree=1, reference="model"
    )
    inside = (gps.times >= offset) & (gps.times <= offset + imu.times[-1])
    ts = jnp.asarray(gps.times[inside])
    f_gps = np.asarray(jax.vmap(lambda t: sj.specific_force(track, t))(ts))
    # The accelerometer averaged over the same span as the fixes (its 200 Hz
    # samples, not the spline at the fixes: the mean below 0.05 Hz).
    t_imu = jnp.asarray(imu.times + offset)
    keep = (t_imu >= ts[0]) & (t_imu <= ts[-1])
    f_imu = np.asarray(jax.vmap(plumb.specific_force)(t_imu[keep]))
    f_raw = np.asarray(jax.vmap(as_read.specific_force)(t_imu[keep]))
    sigma = np.asarray(track.acceleration_sigma)[inside, :2].mean(axis=0)
    gps_mean = f_gps[:, :2].mean(axis=0)
    print(f"{path}")
    print(
        f"  {len(gps)} fixes over {gps.times[-1]:.2f} s, {imu.times.size} accelerometer "
        f"samples over {imu.times[-1]:.2f} s, at {np.mean(gps.lat):.3f} N; "
        f"{int(inside.sum())} fixes inside the accelerometer's span"
    )
    print(
        f"  horizontal specific force, mean over {float(ts[-1] - ts[0]):.2f} s "
        "(East, North) [m/s^2]:"
    )
    print(
        f"    GPS (smoothed track, model axes):    {gps_mean[0]: .5f} {gps_mean[1]: .5f}"
    )
    print(f"    smoother's reported 1-sigma:          {sigma[0]: .5f} {sigma[1]: .5f}")
    for name, f in (
        ("as read (plumb taken as model)", f_raw),
        ("converted (reference='plumb')", f_imu),
    ):
        m = f[:, :2].mean(axis=0)
        diff = m - gps_mean
        ratio = np.hypot(*diff) / np.hypot(*sigma)
        each = np.abs(diff) / sigma
        print(
            f"    IMU {name + ':':33s}{m[0]: .5f} {m[1]: .5f}  difference "
            f"{diff[0]: .5f} {diff[1]: .5f} ({each[0]:.2f}, {each[1]:.2f} sigma; "
            f"{ratio:.2f} of the horizontal sigma)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
