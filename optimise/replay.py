"""Replay a gyro vertical along a recorded voyage (run: `python optimise/replay.py`).

With no arguments it replays the shipped synthetic voyage
(examples/voyages/voyage.csv, 20 min at 1 Hz with ~3 m GPS noise) with the
floated gyro vertical at its exact Schuler (nu = 2) tuning. The log (CSV, GPX,
NMEA 0183 or a PX4 ULog, told by its content, whatever its name, or by
`--format`) is smoothed (`SmoothedTrack.from_log`), the design
is simulated along it with the linear model (17) and the nonlinear model (8),
and the deviation's uncertainty is propagated from the smoother's (an
ensemble of noise draws plus the smoothing bias, see `sj.replay`). With
`--imu` a specific-force log gives the acceleration instead of the smoothed
positions (the track still gives the velocity); a ULog's own accelerometer
does so unless `--gps-only`. With `--truth` (a synthetic
voyage's true track, e.g. examples/voyages/truth.csv) the deviation along the
truth is replayed on the same fixes, and the figure shows the error of the
reconstruction against its reported uncertainty.

It prints the steady offset (the quasi-steady i H0 v/(R k) of the Earth's
rotation and the carrier's velocity, ~35 mrad at 54 N, which the voyage does
not cause) on its own line, and the deviation the voyage's motion causes (the
deviation minus that offset) with its reported sigma.

The two compiled programs (the linear batch and the nonlinear solve) are
compiled once per length bucket (`sj.replay` pads the fixes to a power of
two, at least 256) and stored by JAX's persistent cache
(`sj.configure_compilation`): this program sets `EQX_ON_ERROR=nan` (unless
set), so that the programs hold no host callback, which the cache does not
store; the library's checks then mark a failure as NaN, and `sj.replay`
raises on it after the run.

Writes into `--out` (default `results/replay/`), atomically: `replay.nc`
(netCDF3: deviation time series in rad, acceleration, uncertainty, with
units) and `replay.png`.
"""

import argparse
import math
import os
import re
import sys
import time
import warnings

# Before equinox is imported: a failed check inside a compiled program gives
# NaN instead of a host callback (which JAX's persistent cache does not
# store); `sj.replay` checks its results on the host after the run.
os.environ.setdefault("EQX_ON_ERROR", "nan")

import jax  # noqa: E402

# Physics in float64: deviations are micro-radians (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import numpy as np  # noqa: E402

import schuler_jax as sj  # noqa: E402

# A persistent compilation cache and faster-compiling XLA emitters: most of a
# run is compilation (schuler_jax.configure_compilation).
sj.configure_compilation()

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_LOG = os.path.join(ROOT, "examples", "voyages", "voyage.csv")
FORMATS = ("csv", "gpx", "nmea", "ulog")
# The library's argument names, as its messages spell them, and this
# program's options for them: the messages it prints name the options.
OPTIONS = {
    "`max_gap`": "`--max-gap`",
    "`optional=`": "`--optional`",
    "`optional`": "`--optional`",
    "`use_velocity=False`": "`--no-velocity`",
    "`jerk_psd`": "`--jerk-psd`",
    "`uere`": "`--uere`",
    "`urre`": "`--urre`",
    "`sigma`": "`--sigma`",
    "`tolerance`": "`--tolerance`",
    # diffrax's advice names an argument this program does not have.
    "Try increasing `max_steps`.": (
        "This program has no step limit to raise: replay a shorter `--span`, "
        "or the GPS alone (`--gps-only`)."
    ),
}
FIELDS = {"m": "kg", "A": "kg m^2", "C": "kg m^2", "z_M": "m", "H0": "kg m^2/s"}
ARCSEC = math.pi / (180 * 3600)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # One line and status 2, without the usage block.
        self.exit(2, f"replay: error: {message}\n")


def parse(argv):
    p = _Parser(prog="python optimise/replay.py", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "log",
        nargs="?",
        default=DEFAULT_LOG,
        help="voyage log: CSV, GPX, NMEA 0183 or PX4 ULog (told by its content)",
    )
    p.add_argument(
        "--format", choices=FORMATS, help="the log's format, if not told by content"
    )
    p.add_argument(
        "--max-gap",
        type=float,
        help="refuse a log with a step between fixes longer than this [s]",
    )
    p.add_argument(
        "--optional",
        help="NMEA: the optional fields to read, comma-separated, of "
        "height,speed,course,hdop (default: all)",
    )
    p.add_argument(
        "--tolerance",
        type=float,
        default=1.0,
        help="NMEA: how far two sentences of one fix may place it apart [m] "
        "(%(default)s)",
    )
    p.add_argument(
        "--no-velocity",
        action="store_true",
        help="smooth the positions only, not the logged speed and course",
    )
    p.add_argument(
        "--jerk-psd",
        type=float,
        help="horizontal white-jerk density [m^2/s^5] (default: most likely)",
    )
    p.add_argument(
        "--uere",
        type=float,
        default=4.0,
        help="user-equivalent range error [m]: position noise HDOP x UERE / sqrt 2 "
        "per axis (%(default)s)",
    )
    p.add_argument(
        "--urre",
        type=float,
        default=sj.voyage.DEFAULT_URRE,
        help="user range-rate error [m/s]: velocity noise HDOP x URRE / sqrt 2 "
        "per axis (%(default)s)",
    )
    p.add_argument(
        "--gps-only",
        action="store_true",
        help="ULog: leave the flight's accelerometer out (the track's acceleration)",
    )
    p.add_argument(
        "--design",
        default="z_M=tuned",
        help="fields of the floated gyro vertical to change, e.g. 'H0=5,z_M=tuned' "
        "(m [kg], A, C [kg m^2], z_M [m] or 'tuned' for the exact nu = 2 root, "
        "H0 [kg m^2/s]) (%(default)s)",
    )
    p.add_argument("--imu", help="specific-force log (CSV, read_specific_force)")
    p.add_argument(
        "--imu-offset",
        type=float,
        default=0.0,
        help="time of the IMU log's first sample on the voyage's clock [s]",
    )
    p.add_argument(
        "--truth", help="true track (CSV: time, lat, lon) on the log's clock"
    )
    p.add_argument("--span", type=float, help="replay the first SPAN seconds only")
    p.add_argument(
        "--sigma", type=float, help="GPS noise per axis [m] (default: from HDOP)"
    )
    p.add_argument("--ensemble", type=int, default=32, help="noise draws (%(default)s)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws")
    p.add_argument("--out", default="results/replay", help="folder (%(default)s)")
    return p.parse_args(argv)


def build_design(spec: str) -> sj.GyroPendulum:
    """The floated gyro vertical with the fields of `spec` changed."""
    base = sj.GyroPendulum.floated_gyro_vertical()
    fields, tune = {}, False
    for item in filter(None, (s.strip() for s in spec.split(","))):
        name, _, value = (x.strip() for x in item.partition("="))
        if name not in FIELDS:
            raise ValueError(f"--design: unknown field {name!r}; use {list(FIELDS)}")
        if name == "z_M" and value == "tuned":
            tune = True
            continue
        try:
            fields[name] = float(value)
        except ValueError:
            raise ValueError(
                f"--design: {name} must be a number [{FIELDS[name]}], got {value!r}"
            ) from None
    try:
        design = base.replace(**fields)
        design = design.replace(z_M=sj.tuning(design).z_M_nu2) if tune else design
    except ValueError as err:
        raise ValueError(f"--design: {err}") from None
    if not bool(sj.modes(design).stable):
        raise ValueError("--design: not stable (H0^2 + 4 A k < 0); raise z_M or H0")
    return design


def sniff(path: str) -> str | None:
    """The format of the log at `path` from its first bytes (its name is not
    looked at: receivers write `.log`, `.txt`, `.nmea`, ...): PX4 ULog by its
    magic bytes, GPX by its `<gpx` element, CSV by a header row naming `lat`,
    NMEA by a sentence (`$GPRMC,`, `$GNGGA,`, ...) anywhere in the first MB
    (binary blocks and comments around it allowed). None if none fits."""
    with open(path, "rb") as fh:
        head = fh.read(1 << 20)
    if head.startswith(b"ULog"):
        return "ulog"
    text = head[:8192].decode("utf-8", "replace")
    if re.search(r"<gpx[\s>]", text):
        return "gpx"
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if "lat" in line.lower() and ("," in line or ";" in line) and "$" not in line:
            return "csv"
        break
    if re.search(rb"[$!][A-Z]{2}[A-Z]{3},", head):
        return "nmea"
    return None


def check(args):
    """Every argument checked before any work, so bad input fails at once."""
    for name, path in (("LOG", args.log), ("--imu", args.imu), ("--truth", args.truth)):
        if path is not None and not os.path.isfile(path):
            raise ValueError(f"{name}: no such file: {path}")
    if args.format is None:
        args.format = sniff(args.log)
        if args.format is None:
            raise ValueError(
                f"LOG: unknown format: {args.log} is not a PX4 ULog, GPX, a CSV "
                "with a header row naming lat, or NMEA 0183; pass --format"
            )
    if args.format != "nmea" and args.optional is not None:
        raise ValueError(f"--optional: for NMEA logs only (this is {args.format})")
    if args.optional is not None:
        args.optional = tuple(
            filter(None, (x.strip() for x in args.optional.split(",")))
        )
        bad = set(args.optional) - {"height", "speed", "course", "hdop"}
        if bad:
            raise ValueError(
                f"--optional: unknown field(s) {sorted(bad)}; use height, speed, "
                "course, hdop"
            )
    for name, value, unit in (
        ("--span", args.span, "s"),
        ("--sigma", args.sigma, "m"),
        ("--max-gap", args.max_gap, "s"),
        ("--jerk-psd", args.jerk_psd, "m^2/s^5"),
        ("--uere", args.uere, "m"),
        ("--urre", args.urre, "m/s"),
    ):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0 {unit}, got {value}")
    if not (math.isfinite(args.tolerance) and args.tolerance >= 0):
        raise ValueError(f"--tolerance must be >= 0 m, got {args.tolerance}")
    if args.imu is not None and args.format == "ulog" and not args.gps_only:
        raise ValueError("--imu: a ULog holds its own accelerometer; add --gps-only")
    if not math.isfinite(args.imu_offset):
        raise ValueError(f"--imu-offset must be finite [s], got {args.imu_offset}")
    for name, value in (("--ensemble", args.ensemble), ("--seed", args.seed)):
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value}")


def read(args):
    """The voyage log, and the ULog's accelerometer log with its offset."""
    gap = {"max_gap": args.max_gap}
    if args.format == "ulog":
        flight = sj.read_ulog(args.log, **gap)
        if args.gps_only or flight.imu is None:
            return flight.gps, None, 0.0
        offset = (flight.imu.start - flight.gps.start).total_seconds()
        return flight.gps, flight.imu, offset
    if args.format == "nmea":
        extra = {"tolerance": args.tolerance}
        if args.optional is not None:
            extra["optional"] = args.optional
        return sj.read_nmea(args.log, **gap, **extra), None, 0.0
    reader = sj.read_csv if args.format == "csv" else sj.read_gpx
    return reader(args.log, **gap), None, 0.0


def load(args, say):
    log, imu, offset = read(args)
    if args.span is not None:
        try:
            log = log.head(args.span)
        except ValueError as err:
            raise ValueError(f"--span: {err}") from None
    if args.imu is not None:
        imu, offset = sj.read_specific_force(args.imu), args.imu_offset
    say(f"smoothing {len(log)} fixes of {args.log} ({args.format})")
    kwargs = {"uere": args.uere, "urre": args.urre}
    if args.sigma is not None:
        kwargs["sigma"] = args.sigma
    if args.jerk_psd is not None:
        kwargs["jerk_psd"] = args.jerk_psd
    if args.no_velocity:
        kwargs["use_velocity"] = False
    track = sj.SmoothedTrack.from_log(log, **kwargs)
    if imu is None:
        return track, None
    return track, sj.SpecificForceReplay.from_log(track, imu, offset)


def options(text: str) -> str:
    """A library message with its argument names spelled as this program's
    options (`max_gap` -> `--max-gap`)."""
    for name, option in OPTIONS.items():
        text = text.replace(name, option)
    return text


def summary(ds) -> dict[str, float]:
    """rms over the voyage of |d| (East and North) [arcsec] of some series:
    the deviation the voyage's motion causes (minus the steady offset), its
    reported sigma, and the models' and the truth's differences."""
    parts = {
        "motion's deviation, linear (17)": ("deviation_linear", "deviation_steady"),
        # (8) minus the steady offset of (17): the motion's part, plus the
        # slow drift of the models' difference (the |v|^2/(gR) stiffness).
        "nonlinear (8) - steady offset": ("deviation_nonlinear", "deviation_steady"),
        "reported sigma": ("deviation_sigma", None),
        "nonlinear - linear": ("deviation_nonlinear", "deviation_linear"),
        "smoothed - truth": ("deviation_linear", "deviation_truth"),
    }
    out = {}
    for label, (a, b) in parts.items():
        if f"{a}_east" in ds and (b is None or f"{b}_east" in ds):
            sq = sum(
                (ds[f"{a}_{x}"] - (0.0 if b is None else ds[f"{b}_{x}"])) ** 2
                for x in ("east", "north")
            )
            out[label] = float(np.sqrt(sq.mean())) / ARCSEC
    return out


def main(argv=None) -> int:
    args = parse(argv)
    t0 = time.time()

    def say(line):
        print(f"[{time.time() - t0:6.1f} s] {line}", flush=True)

    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check(args)
            sj.check_writable(args.out)
            sj.remove_stale_temporaries(args.out)  # left only by a killed run
            design = build_design(args.design)
            track, motion = load(args, say)
            truth = {} if args.truth is None else {"truth": sj.read_csv(args.truth)}
            ds = sj.replay(
                design,
                track,
                motion=motion,
                ensemble=args.ensemble,
                seed=args.seed,
                references={k: v.recorded_track() for k, v in truth.items()},
                progress=say,
            )
    except (ValueError, ImportError, OSError, RuntimeError) as err:
        print(f"replay: error: {options(str(err))}", file=sys.stderr)
        return 2
    finally:
        # The readers' and the smoother's warnings, once each, in the
        # program's words.
        for w in dict.fromkeys(str(w.message) for w in caught):
            print(f"replay: warning: {options(w)}", file=sys.stderr)
    ds.attrs.update(source=args.log, imu=args.imu or "", truth=args.truth or "")
    nc = sj.write_netcdf(ds, os.path.join(args.out, "replay.nc"))
    axes = sj.plot_replay(ds, title=f"Replay along {os.path.basename(args.log)}")
    png = sj.save_figure(
        axes[0].figure, os.path.join(args.out, "replay.png"), dpi=120, close=True
    )
    print(
        f"design: z_M = {float(design.z_M):.6g} m, H0 = {float(design.H0):.6g} kg m^2/s"
    )
    steady = ds["deviation_steady_east"] + 1j * ds["deviation_steady_north"]
    mean = complex(steady.mean())
    print(
        f"steady offset (Earth rate and velocity, i H0 v/(R k)), mean over the "
        f"voyage: East {mean.real / ARCSEC:.1f}, North {mean.imag / ARCSEC:.1f} arcsec"
    )
    for label, value in summary(ds).items():
        print(f"  rms {label:34s} {value:12.3f} arcsec")
    say(f"wrote {nc} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
