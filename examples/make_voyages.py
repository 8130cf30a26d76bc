"""Generate the example voyage logs in examples/voyages/ from a known truth.

The truth is a ship on `sj.Course` from 54 N 10 E: 8 m/s on 060, a turn of
+70 deg at 0.3 deg/s from t = 150 s, a speed-up to 12 m/s from t = 500 s over
150 s, a turn of -90 deg at 0.4 deg/s from t = 750 s (40 s rate ramps), 20
minutes at 1 Hz. A receiver sees it with Gaussian noise of sigma =
HDOP * UERE / sqrt(2) per horizontal axis (UERE 4 m, HDOP 0.9-1.2, so about
3 m), twice that in height, 0.1 m/s in speed and 1 deg in course. Written:

- `truth.csv`: time, true lat/lon [deg], Earth-relative velocity and
  acceleration East/North [m/s, m/s^2];
- `voyage.csv`: the noisy fixes (time, lat, lon, height, speed, course, hdop);
- `voyage.gpx`: the first 300 s as a GPX 1.1 track (lat, lon, ele, time, hdop);
- `voyage.nmea`: the first 300 s as NMEA 0183 RMC/GGA/VTG, with the clock
  set to start at 23:58:00 UTC so that the log runs through midnight;
- `imu.csv`: the true specific force f = a - g (inertial acceleration less
  gravity) in East/North/Up [m/s^2] at 1 Hz (noise-free), in the model's
  geocentric axes (declared `# reference: model`; a real IMU's are the plumb
  line's).

The noise is drawn from the seeded generator applied to the truth *as written*
(`observe(read_truth(...))`), so the tests rebuild the generated values
exactly from `truth.csv` and the seed. Run from the repository root:
`python examples/make_voyages.py` (about 10 s).
"""

import csv
import datetime as dt
import math
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "voyages")
SEED = 19
DURATION = 1200  # s, at 1 Hz
SHORT = 300  # s in the GPX and NMEA files
IMU_SPAN = DURATION  # s in the accelerometer log
UERE = 4.0  # m
SPEED_SIGMA = 0.1  # m/s
COURSE_SIGMA = 1.0  # deg
GPX_START = dt.datetime(2024, 5, 14, 9, 30, 0, tzinfo=dt.UTC)
NMEA_START = dt.datetime(2024, 5, 14, 23, 58, 0, tzinfo=dt.UTC)
KNOT = 1852.0 / 3600.0


def _f(x, decimals: int) -> str:
    """`x` with `decimals` decimals, never "-0.000" (round-off signs of zero
    would make the files change between runs for nothing)."""
    return f"{round(float(x), decimals) + 0.0:.{decimals}f}"


def truth_course():
    """The true carrier, an `sj.Course`."""
    import schuler_jax as sj

    return sj.Course(
        54.0,
        10.0,
        60.0,
        8.0,
        (sj.SpeedChange(500.0, 4.0, 150.0),),
        (sj.Turn(150.0, 70.0, 0.3, 40.0), sj.Turn(750.0, -90.0, 0.4, 40.0)),
    )


def write_truth(path):
    import jax
    import jax.numpy as jnp

    from schuler_jax.voyage import earth_relative_kinematics

    course = truth_course()
    ts = jnp.arange(0.0, DURATION + 1.0)
    omega = float(course.earth.Omega)
    r = np.asarray(jax.jit(jax.vmap(course.position))(ts))
    # Earth-fixed: undo the rotation since t = 0.
    c, s = np.cos(-omega * np.asarray(ts)), np.sin(-omega * np.asarray(ts))
    x, y = c * r[:, 0] - s * r[:, 1], s * r[:, 0] + c * r[:, 1]
    lat = np.rad2deg(np.arctan2(r[:, 2], np.hypot(x, y)))
    lon = np.rad2deg(np.arctan2(y, x))
    kin = np.asarray(
        jax.jit(jax.vmap(lambda t: earth_relative_kinematics(course, t)))(ts)
    )
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(
            [
                "time [s]",
                "lat [deg]",
                "lon [deg]",
                "v_east [m/s]",
                "v_north [m/s]",
                "a_east [m/s^2]",
                "a_north [m/s^2]",
            ]
        )
        for k, t in enumerate(np.asarray(ts)):
            w.writerow(
                [
                    f"{t:.0f}",
                    _f(lat[k], 9),
                    _f(lon[k], 9),
                    _f(kin[k, 0, 0], 5),
                    _f(kin[k, 0, 1], 5),
                    _f(kin[k, 1, 0], 7),
                    _f(kin[k, 1, 1], 7),
                ]
            )


def write_imu(path):
    import jax
    import jax.numpy as jnp

    from schuler_jax import specific_force

    course = truth_course()
    ts = jnp.arange(0.0, IMU_SPAN + 1.0)
    f = np.asarray(jax.jit(jax.vmap(lambda t: specific_force(course, t)))(ts))
    with open(path, "w", newline="") as fh:
        # The model's own geocentric axes, not a levelled IMU's plumb line
        # (read_specific_force reads this declaration).
        fh.write("# reference: model (specific_force of the true course)\n")
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["time [s]", "f_east [m/s^2]", "f_north [m/s^2]", "f_up [m/s^2]"])
        for k, t in enumerate(np.asarray(ts)):
            w.writerow([f"{t:.0f}"] + [_f(v, 6) for v in f[k]])


def read_truth(path) -> dict:
    """The columns of truth.csv as float arrays, keyed by name without unit."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    names = [h.split(" [")[0] for h in rows[0]]
    data = np.array(rows[1:], dtype=np.float64)
    return {n: data[:, i] for i, n in enumerate(names)}


def observe(truth: dict, seed: int = SEED) -> dict:
    """The receiver's noisy fixes of `truth` (full precision, before any
    format rounds them): time, lat, lon [deg], height [m], speed [m/s],
    course [deg], hdop (rounded to 0.01, as logged), sigma [m]."""
    from schuler_jax.carrier import R_EARTH  # the default Earth's sphere [m]

    rng = np.random.default_rng(seed)
    t = truth["time"]
    n = t.shape[0]
    hdop = np.round(
        1.05
        + 0.12 * np.sin(2 * np.pi * t / 700.0 + 0.7)
        + 0.02 * rng.standard_normal(n),
        2,
    )
    sigma = hdop * UERE / math.sqrt(2.0)
    d_east = sigma * rng.standard_normal(n)
    d_north = sigma * rng.standard_normal(n)
    height = 2.0 * sigma * rng.standard_normal(n)
    lat = truth["lat"] + np.rad2deg(d_north / R_EARTH)
    lon = truth["lon"] + np.rad2deg(
        d_east / (R_EARTH * np.cos(np.deg2rad(truth["lat"])))
    )
    ve, vn = truth["v_east"], truth["v_north"]
    speed = np.abs(np.hypot(ve, vn) + SPEED_SIGMA * rng.standard_normal(n))
    course = np.mod(
        np.rad2deg(np.arctan2(ve, vn)) + COURSE_SIGMA * rng.standard_normal(n), 360.0
    )
    return dict(
        time=t,
        lat=lat,
        lon=lon,
        height=height,
        speed=speed,
        course=course,
        hdop=hdop,
        sigma=sigma,
    )


def write_csv(path, obs):
    with open(path, "w", newline="") as fh:
        fh.write(
            "# synthetic voyage, see examples/make_voyages.py; truth in truth.csv\n"
        )
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(
            [
                "time [s]",
                "lat [deg]",
                "lon [deg]",
                "height [m]",
                "speed [m/s]",
                "course [deg]",
                "hdop",
            ]
        )
        for k in range(obs["time"].shape[0]):
            w.writerow(
                [
                    _f(obs["time"][k], 0),
                    _f(obs["lat"][k], 7),
                    _f(obs["lon"][k], 7),
                    _f(obs["height"][k], 1),
                    _f(obs["speed"][k], 2),
                    _f(obs["course"][k], 1),
                    _f(obs["hdop"][k], 2),
                ]
            )


def write_gpx(path, obs):
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        '<gpx version="1.1" creator="schuler-jax examples/make_voyages.py" '
        'xmlns="http://www.topografix.com/GPX/1/1">',
        "<trk><name>synthetic voyage</name><trkseg>",
    ]
    for k in range(SHORT + 1):
        stamp = (GPX_START + dt.timedelta(seconds=float(obs["time"][k]))).strftime(
            "%Y-%m-%dT%H:%M:%SZ"
        )
        lines.append(
            f'<trkpt lat="{obs["lat"][k]:.7f}" lon="{obs["lon"][k]:.7f}">'
            f"<ele>{obs['height'][k]:.1f}</ele><time>{stamp}</time>"
            f"<hdop>{obs['hdop'][k]:.2f}</hdop></trkpt>"
        )
    lines += ["</trkseg></trk>", "</gpx>", ""]
    with open(path, "w", newline="") as fh:
        fh.write("\n".join(lines))


def _nmea(body: str) -> str:
    checksum = 0
    for ch in body:
        checksum ^= ord(ch)
    return f"${body}*{checksum:02X}"


def _angle(value: float, width: int, hemis: str) -> str:
    """ddmm.mmmmm (lat, width 2) or dddmm.mmmmm (lon, width 3) and N/S or E/W."""
    a = abs(value)
    deg = int(a)
    minutes = round((a - deg) * 60.0, 5)
    if minutes >= 60.0:
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{width}d}{minutes:08.5f}", hemis[0] if value >= 0 else hemis[1]


def write_nmea(path, obs):
    out = []
    for k in range(SHORT + 1):
        stamp = NMEA_START + dt.timedelta(seconds=float(obs["time"][k]))
        hms = stamp.strftime("%H%M%S.00")
        date = stamp.strftime("%d%m%y")
        lat, ns = _angle(obs["lat"][k], 2, "NS")
        lon, ew = _angle(obs["lon"][k], 3, "EW")
        kn = obs["speed"][k] / KNOT
        crs = obs["course"][k]
        out.append(
            _nmea(f"GPRMC,{hms},A,{lat},{ns},{lon},{ew},{kn:.2f},{crs:.1f},{date},,,A")
        )
        out.append(
            _nmea(
                f"GPGGA,{hms},{lat},{ns},{lon},{ew},1,09,{obs['hdop'][k]:.2f},"
                f"{obs['height'][k]:.1f},M,39.5,M,,"
            )
        )
        out.append(_nmea(f"GPVTG,{crs:.1f},T,,M,{kn:.2f},N,{kn * 1.852:.2f},K,A"))
    with open(path, "w", newline="") as fh:
        fh.write("\r\n".join(out) + "\r\n")


def main():
    import jax

    jax.config.update("jax_enable_x64", True)  # schuler-jax computes in float64
    os.makedirs(OUT, exist_ok=True)
    truth_path = os.path.join(OUT, "truth.csv")
    write_truth(truth_path)
    obs = observe(read_truth(truth_path))
    write_csv(os.path.join(OUT, "voyage.csv"), obs)
    write_gpx(os.path.join(OUT, "voyage.gpx"), obs)
    write_nmea(os.path.join(OUT, "voyage.nmea"), obs)
    write_imu(os.path.join(OUT, "imu.csv"))
    total = 0
    for name in sorted(os.listdir(OUT)):
        size = os.path.getsize(os.path.join(OUT, name))
        total += size
        print(f"{name:12s} {size / 1024:7.1f} KiB")
    print(f"{'total':12s} {total / 1024:7.1f} KiB")


if __name__ == "__main__":
    sys.exit(main())
