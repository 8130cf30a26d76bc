"""Replay a gyro vertical along a recorded voyage (run: `python optimise/replay.py`).

With no arguments it replays the shipped synthetic voyage
(examples/voyages/voyage.csv, 20 min at 1 Hz with ~3 m GPS noise) with the
floated gyro vertical at its exact Schuler (nu = 2) tuning. The log (CSV, GPX
or NMEA 0183, by extension) is smoothed (`SmoothedTrack.from_log`), the design
is simulated along it with the linear model (17) and the nonlinear model (8),
and the deviation's uncertainty is propagated from the smoother's (an
ensemble of noise draws plus the smoothing bias, see `sj.replay`). With
`--imu` a specific-force log gives the acceleration instead of the smoothed
positions (the track still gives the velocity).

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
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import schuler_jax as sj  # noqa: E402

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
        return design.replace(z_M=sj.tuning(design).z_M_nu2) if tune else design
    except ValueError as err:
        raise ValueError(f"--design: {err}") from None


def load(args, say):
    path = args.log
    ext = os.path.splitext(path)[1].lower()
    if ext not in READERS:
        raise ValueError(f"LOG: unknown format {ext!r} of {path}; use {list(READERS)}")
    if not os.path.isfile(path):
        raise ValueError(f"LOG: no such file: {path}")
    log = READERS[ext](path)
    if args.span is not None:
        if not (math.isfinite(args.span) and args.span > 0):
            raise ValueError(f"--span must be > 0 s, got {args.span}")
        log = log.head(args.span)
    if args.sigma is not None and not (math.isfinite(args.sigma) and args.sigma > 0):
        raise ValueError(f"--sigma must be > 0 m, got {args.sigma}")
    if args.ensemble < 0:
        raise ValueError(f"--ensemble must be >= 0, got {args.ensemble}")
    say(f"smoothing {len(log)} fixes of {path}")
    kwargs = {} if args.sigma is None else {"sigma": args.sigma}
    track = sj.SmoothedTrack.from_log(log, **kwargs)
    motion = None
    if args.imu is not None:
        if not os.path.isfile(args.imu):
            raise ValueError(f"--imu: no such file: {args.imu}")
        if not math.isfinite(args.imu_offset):
            raise ValueError(f"--imu-offset must be finite [s], got {args.imu_offset}")
        imu = sj.read_specific_force(args.imu)
        motion = sj.SpecificForceReplay.from_log(track, imu, args.imu_offset)
    return log, track, motion


def figure(ds, path, source):
    axes = sj.plot_replay(
        ds, title=f"Gyro vertical replayed along {os.path.basename(source)}"
    )
    tmp = path + ".tmp.png"  # atomic: render, then rename
    axes[0].figure.savefig(tmp, dpi=120)
    os.replace(tmp, path)
    plt.close(axes[0].figure)


def main(argv=None) -> int:
    args = parse(argv)
    t0 = time.time()

    def say(line):
        print(f"[{time.time() - t0:6.1f} s] {line}", flush=True)

    try:
        design = build_design(args.design)
        log, track, motion = load(args, say)
        ds = sj.replay(
            design,
            track,
            motion=motion,
            ensemble=args.ensemble,
            seed=args.seed,
            progress=say,
        )
    except (ValueError, ImportError) as err:
        print(f"replay: error: {err}", file=sys.stderr)
        return 2
    ds.attrs.update(source=os.path.abspath(args.log), imu=args.imu or "")
    os.makedirs(args.out, exist_ok=True)
    nc = sj.write_netcdf(ds, os.path.join(args.out, "replay.nc"))
    figure(ds, os.path.join(args.out, "replay.png"), args.log)

    def rms(name):
        d = np.hypot(ds[f"{name}_east"].values, ds[f"{name}_north"].values)
        return float(np.sqrt(np.mean(d**2))) / ARCSEC

    print(
        f"design: z_M = {float(design.z_M):.6g} m, H0 = {float(design.H0):.6g} kg m^2/s"
    )
    for model in ("linear", "nonlinear"):
        print(f"  rms deviation, {model:9s} {rms(f'deviation_{model}'):12.2f} arcsec")
    diff = np.hypot(
        *(
            ds[f"deviation_nonlinear_{a}"].values - ds[f"deviation_linear_{a}"].values
            for a in ("east", "north")
        )
    )
    print(f"  max |nonlinear - linear|  {diff.max() / ARCSEC:10.3f} arcsec")
    if args.ensemble:
        print(f"  rms reported sigma        {rms('deviation_sigma'):10.3f} arcsec")
    say(f"wrote {nc} and replay.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
