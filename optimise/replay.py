"""Replay a gyro vertical along a recorded voyage (run: `python optimise/replay.py`).

With no arguments it replays the shipped synthetic voyage
(examples/voyages/voyage.csv, 20 min at 1 Hz with ~3 m GPS noise) with the
floated gyro vertical at its exact Schuler (nu = 2) tuning. The log (CSV, GPX
or NMEA 0183, by extension) is smoothed (`SmoothedTrack.from_log`), the design
is simulated along it with the linear model (17) and the nonlinear model (8),
and the deviation's uncertainty is propagated from the smoother's (an
ensemble of noise draws plus the smoothing bias, see `sj.replay`). With
`--imu` a specific-force log gives the acceleration instead of the smoothed
positions (the track still gives the velocity). With `--truth` (a synthetic
voyage's true track, e.g. examples/voyages/truth.csv) the deviation along the
truth is replayed on the same fixes, and the figure shows the error of the
reconstruction against its reported uncertainty.

Writes into `--out` (default `results/replay/`), atomically: `replay.nc`
(netCDF3: deviation time series in rad, acceleration, uncertainty, with
units) and `replay.png`.
"""

import argparse
import math
import os
import sys
import time

import jax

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
READERS = {".csv": sj.read_csv, ".gpx": sj.read_gpx, ".nmea": sj.read_nmea}
FIELDS = {"m": "kg", "A": "kg m^2", "C": "kg m^2", "z_M": "m", "H0": "kg m^2/s"}
ARCSEC = math.pi / (180 * 3600)


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        # One line and status 2, without the usage block.
        self.exit(2, f"replay: error: {message}\n")


def parse(argv):
    p = _Parser(prog="python optimise/replay.py", description=__doc__.split("\n\n")[0])
    p.add_argument(
        "log", nargs="?", default=DEFAULT_LOG, help="voyage log: .csv, .gpx or .nmea"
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


def check(args):
    """Every argument checked before any work, so bad input fails at once."""
    ext = os.path.splitext(args.log)[1].lower()
    if ext not in READERS:
        raise ValueError(f"LOG: unknown format {ext!r}; use one of {list(READERS)}")
    for name, path in (("LOG", args.log), ("--imu", args.imu), ("--truth", args.truth)):
        if path is not None and not os.path.isfile(path):
            raise ValueError(f"{name}: no such file: {path}")
    for name, value, unit in (("--span", args.span, "s"), ("--sigma", args.sigma, "m")):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be > 0 {unit}, got {value}")
    if not math.isfinite(args.imu_offset):
        raise ValueError(f"--imu-offset must be finite [s], got {args.imu_offset}")
    for name, value in (("--ensemble", args.ensemble), ("--seed", args.seed)):
        if value < 0:
            raise ValueError(f"{name} must be >= 0, got {value}")


def load(args, say):
    log = READERS[os.path.splitext(args.log)[1].lower()](args.log)
    if args.span is not None:
        try:
            log = log.head(args.span)
        except ValueError as err:
            raise ValueError(f"--span: {err}") from None
    imu = None if args.imu is None else sj.read_specific_force(args.imu)
    say(f"smoothing {len(log)} fixes of {args.log}")
    kwargs = {} if args.sigma is None else {"sigma": args.sigma}
    track = sj.SmoothedTrack.from_log(log, **kwargs)
    if imu is None:
        return track, None
    return track, sj.SpecificForceReplay.from_log(track, imu, args.imu_offset)


def summary(ds) -> dict[str, float]:
    """rms over the voyage of |d| (East and North) [arcsec] of some series."""
    parts = {
        "deviation, linear (17)": ("deviation_linear", None),
        "deviation, nonlinear (8)": ("deviation_nonlinear", None),
        "nonlinear - linear": ("deviation_nonlinear", "deviation_linear"),
        "reported sigma": ("deviation_sigma", None),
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
    except (ValueError, ImportError, OSError) as err:
        print(f"replay: error: {err}", file=sys.stderr)
        return 2
    ds.attrs.update(source=args.log, imu=args.imu or "", truth=args.truth or "")
    nc = sj.write_netcdf(ds, os.path.join(args.out, "replay.nc"))
    axes = sj.plot_replay(ds, title=f"Replay along {os.path.basename(args.log)}")
    png = sj.save_figure(
        axes[0].figure, os.path.join(args.out, "replay.png"), dpi=120, close=True
    )
    print(
        f"design: z_M = {float(design.z_M):.6g} m, H0 = {float(design.H0):.6g} kg m^2/s"
    )
    for label, value in summary(ds).items():
        print(f"  rms {label:26s} {value:12.3f} arcsec")
    say(f"wrote {nc} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
