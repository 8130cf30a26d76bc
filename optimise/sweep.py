"""Map the design space before optimising in it (run: `python optimise/sweep.py`).

Default study, no arguments needed:

1. RMS acceleration-induced deviation of the floated gyro vertical over a
   log grid of (z_M, H0) around the Schuler (nu = 2) tuning curve, under the
   default ship spectrum (frequency domain, per band and total), the mean
   square over a 4 h memory from a quasi-steady start (`horizon_mean_squares`):
   finite and smooth where a design's pole lies inside a band, where the
   stationary variance of the undamped model is infinite;
2. the velocity (Earth-rate and speed) error |i H0 v/(R k)| of the tuned
   design over latitude x speed (northbound course).

Writes into `--out` (default `results/sweep/`): `deviation_zM_H0.nc`,
`velocity_lat_speed.nc` (netCDF3, xarray) and the heat maps
`deviation_zM_H0.png`, `velocity_lat_speed.png`.
"""

import argparse
import os
import sys

import jax

# Physics in float64: z_M is tens of micrometres (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LogNorm  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import frequency_domain, run_study, velocity_error, write_netcdf  # noqa: E402

# A persistent compilation cache and faster-compiling XLA emitters: most of a
# run is compilation (schuler_jax.configure_compilation).
sj.configure_compilation()


def schuler_curve(design, H0):
    """The exact nu = 2 tuning z_M(H0) [m] (root of the cubic (25))."""
    tuned = jax.vmap(lambda h: sj.tuning(design.replace(H0=h)).z_M_nu2)
    return np.asarray(tuned(np.asarray(H0)))


def plot_deviation(ds, design, path):
    names = ["acc_rms", "acc_rms_manoeuvre", "acc_rms_roll", "acc_rms_vibration"]
    z = ds["design.z_M"].values
    h = ds["design.H0"].values
    curve = schuler_curve(design, h)
    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5), sharex=True, sharey=True)
    for ax, name in zip(axes.ravel(), names, strict=True):
        v = ds[name].values.T  # rows: H0, columns: z_M
        finite = v[np.isfinite(v) & (v > 0)]
        norm = LogNorm(finite.min(), finite.max()) if finite.size else None
        mesh = ax.pcolormesh(z, h, v, norm=norm, shading="nearest", cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=f"{name} [{ds[name].attrs['units']}]")
        ax.plot(curve, h, "w--", lw=1.5, label="Schuler tuning (25), nu = 2")
        ax.plot(design.z_M, design.H0, "r*", ms=10, label="tuned design")
        ax.set(xscale="log", yscale="log", title=name.replace("acc_rms", "RMS"))
    for ax in axes[1]:
        ax.set_xlabel("z_M [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("H0 [kg m^2/s]")
    axes[0, 0].legend(loc="lower right", fontsize=8)
    fig.suptitle("Acceleration-induced deviation, default ship spectrum (4 h memory)")
    fig.tight_layout()
    sj.save_figure(fig, path, dpi=120, close=True)


def plot_velocity(ds, path):
    v = ds["velocity_error"].values.T  # rows: speed, columns: latitude
    fig, ax = plt.subplots(figsize=(7.5, 5))
    finite = v[np.isfinite(v) & (v > 0)]
    mesh = ax.pcolormesh(
        ds["motion.lat_deg"].values,
        ds["motion.speed"].values,
        v,
        norm=LogNorm(finite.min(), finite.max()),
        shading="nearest",
        cmap="magma",
    )
    fig.colorbar(mesh, ax=ax, label="velocity error |i H0 v/(R k)| [rad]")
    ax.set(
        xlabel="latitude [deg]",
        ylabel="speed over ground (northbound) [m/s]",
        title="Earth-rate and speed error of the Schuler-tuned gyro",
    )
    fig.tight_layout()
    sj.save_figure(fig, path, dpi=120, close=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="results/sweep", help="folder (%(default)s)")
    p.add_argument("--n-zm", type=int, default=48, help="z_M values (%(default)s)")
    p.add_argument("--n-h0", type=int, default=40, help="H0 values (%(default)s)")
    p.add_argument("--n-lat", type=int, default=33, help="latitudes (%(default)s)")
    p.add_argument("--n-speed", type=int, default=31, help="speeds (%(default)s)")
    p.add_argument(
        "--chunk-size", type=int, default=256, help="points per device (%(default)s)"
    )
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")
    args = p.parse_args(argv)
    for name in ("n_zm", "n_h0", "n_lat", "n_speed", "chunk_size"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1")

    # The programs' floated gyro vertical, with z_M below its tuning.
    design = sj.GyroPendulum.floated_gyro_vertical(z_M=1e-5)
    tuned = design.replace(z_M=sj.tuning(design).z_M_nu2)
    progress = not args.no_progress
    os.makedirs(args.out, exist_ok=True)

    # 1. Deviation over z_M x H0: two decades of H0 about the design, three of
    # z_M about the tuning curve (z_M ~ H0 / (m sqrt(g R)), eq. (26)).
    H0 = np.geomspace(0.25, 25.0, args.n_h0)
    z_M = np.geomspace(5e-6, 5e-3, args.n_zm)
    dev = run_study(
        frequency_domain(),
        {"design": tuned, "spectrum": sj.default_ship_spectrum()},
        {"design.z_M": z_M, "design.H0": H0},
        chunk_size=args.chunk_size,
        progress=progress,
    )
    write_netcdf(dev, os.path.join(args.out, "deviation_zM_H0.nc"))
    plot_deviation(dev, tuned, os.path.join(args.out, "deviation_zM_H0.png"))

    # 2. Velocity error over latitude x speed (poles excluded: East/North,
    # and so the course, are undefined there).
    vel = run_study(
        velocity_error(),
        {"design": tuned, "motion": sj.Course(0.0, heading=0.0, speed=10.0)},
        {
            "motion.lat_deg": np.linspace(-80.0, 80.0, args.n_lat),
            "motion.speed": np.linspace(0.0, 30.0, args.n_speed),
        },
        chunk_size=args.chunk_size,
        progress=progress,
    )
    write_netcdf(vel, os.path.join(args.out, "velocity_lat_speed.nc"))
    plot_velocity(vel, os.path.join(args.out, "velocity_lat_speed.png"))

    at = dev.sel(
        {"design.z_M": float(tuned.z_M), "design.H0": float(tuned.H0)},
        method="nearest",
    )
    print(
        f"deviation grid: {dev.attrs['n_points']} points, {dev.attrs['n_failed']} failed"
    )
    print(
        f"  total RMS near the tuned design: {float(at['acc_rms']):.3g} rad "
        "(4 h memory; the valley along the curve is the nu = 2 tuning)"
    )
    at45 = vel["velocity_error"].sel({"motion.lat_deg": 45.0}, method="nearest")
    print(
        f"velocity grid: {vel.attrs['n_points']} points; at 45 deg, "
        f"{float(at45.min()):.4g} .. {float(at45.max()):.4g} rad over speed"
    )
    print(f"wrote {args.out}/deviation_zM_H0.{{nc,png}}, velocity_lat_speed.{{nc,png}}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
