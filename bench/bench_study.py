"""Benchmark: points per second of `run_study`, vmapped vs a Python loop, and
over 1, 2 and 8 forced host devices.

Metrics: the frequency-domain acceleration deviation (default ship spectrum),
and the linear (17) and nonlinear (8) time-domain metrics over a short window
(`--window` s, at rest at 45 deg; a fast gyro's nutation, 628 rad/s, sets the
step). Batch sizes 1, 100 and 10^4 (time-domain 10^4 only with `--full`; by
default it is extrapolated from 100 and marked so). Times are of a second,
compiled call; the Python loop calls the jitted single-point metric and is
timed on up to 100 points. The device table runs in a subprocess with
`XLA_FLAGS=--xla_force_host_platform_device_count=8` (on a 2-core machine,
more than 2 devices cannot run faster).

Run: `python bench/bench_study.py` (about 3 minutes on 2 cores).
"""

import argparse
import os
import subprocess
import sys
import time

import jax

# Physics in float64 (see README: float64 policy).
jax.config.update("jax_enable_x64", True)

import numpy as np  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import (  # noqa: E402
    frequency_domain,
    linear_time_domain,
    nonlinear_time_domain,
    run_study,
)

DESIGN = dict(m=2.0, A=4e-3, C=1.5e-3, z_M=1.6e-4, H0=2.5)


def base_for(kind):
    d = sj.GyroPendulum(**DESIGN)
    if kind == "frequency":
        return {"design": d, "spectrum": sj.default_ship_spectrum()}
    return {"design": d, "motion": sj.AtRest(45.0)}


def axes(n):
    return {"design.z_M": np.geomspace(1.2e-4, 2.2e-4, n)}


def timed_study(metric, base, n, **kw):
    run_study(metric, base, axes(n), progress=False, **kw)  # compile
    t = time.perf_counter()
    ds = run_study(metric, base, axes(n), progress=False, **kw)
    return time.perf_counter() - t, ds


def timed_loop(metric, base, n):
    one = jax.jit(metric)
    zs = axes(n)["design.z_M"]
    pts = [dict(base, design=base["design"].replace(z_M=z)) for z in zs]
    jax.block_until_ready(one(pts[0]))
    t = time.perf_counter()
    for p in pts:
        jax.block_until_ready(one(p))
    return time.perf_counter() - t


def devices_table(n_freq, n_time, window):
    """Run in the 8-device subprocess: points/s on 1, 2, 8 devices."""
    rows = []
    for kind, metric, n in (
        ("frequency", frequency_domain(), n_freq),
        ("linear", linear_time_domain(t1=window), n_time),
    ):
        for nd in (1, 2, 8):
            dt, _ = timed_study(metric, base_for(kind), n, devices=nd, chunk_size=1024)
            rows.append((kind, n, nd, n / dt))
    for kind, n, nd, pps in rows:
        print(f"DEV {kind} {n} {nd} {pps:.6g}", flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--window", type=float, default=0.5, help="time-domain span [s]")
    p.add_argument("--full", action="store_true", help="time-domain at 10^4 too")
    p.add_argument("--_devices", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args._devices:
        devices_table(10_000, 200, args.window)
        return 0

    metrics = {
        "frequency": frequency_domain(),
        "linear": linear_time_domain(t1=args.window),
        "nonlinear": nonlinear_time_domain(t1=args.window),
    }
    print(f"{'metric':<10} {'batch':>6} {'vmapped pt/s':>13} {'loop pt/s':>10}  note")
    for kind, metric in metrics.items():
        base = base_for(kind)
        loop_pps = vm_100 = None
        for n in (1, 100, 10_000):
            note = ""
            if kind != "frequency" and n == 10_000 and not args.full:
                pps = vm_100
                note = "extrapolated from 100 (--full to run)"
            else:
                dt, ds = timed_study(metric, base, n, chunk_size=1024)
                pps = n / dt
                if int(ds.attrs["n_failed"]):
                    note = f"{ds.attrs['n_failed']} failed"
            if n == 100:
                vm_100 = pps
            if n <= 100:
                loop_pps = n / timed_loop(metric, base, n)
                loop = f"{loop_pps:10.4g}"
            else:
                loop = f"{loop_pps:10.4g}"
                note = (note + "; " if note else "") + "loop: rate at 100"
            print(f"{kind:<10} {n:>6} {pps:13.4g} {loop}  {note}", flush=True)

    env = dict(os.environ)
    env["XLA_FLAGS"] = (
        env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=8"
    )
    env["JAX_PLATFORMS"] = "cpu"
    r = subprocess.run(
        [sys.executable, __file__, "--_devices", "--window", str(args.window)],
        env=env,
        capture_output=True,
        text=True,
    )
    if r.returncode:
        print(r.stderr[-2000:])
        return 1
    print(
        f"\n{'metric':<10} {'points':>6} {'devices':>7} {'pt/s':>10}  (host CPU devices)"
    )
    for line in r.stdout.splitlines():
        if line.startswith("DEV "):
            _, kind, n, nd, pps = line.split()
            print(f"{kind:<10} {int(n):>6} {int(nd):>7} {float(pps):10.4g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
