"""Benchmark: one hour of the ship scenario with the nonlinear model (8).

Methods, for nutation rates 30, 125 and 450 rad/s (Schuler-tuned gyros):

- (a) scipy `solve_ivp` DOP853 on the (e, edot) form, over a short span,
  extrapolated per simulated second;
- (b) diffrax Dopri8 with a PID controller (default over `--span` seconds,
  extrapolated; `--full` for the whole hour);
- (c) `FastGyro` (exponential Rosenbrock 4(3)) at a constant step, the whole
  hour;
- (d) `FastGyro` for a `vmap`ped batch of 64 designs: time per design.

Errors are the largest |e - e_ref| over the saved times [rad]. The reference
is `FastGyro` at a 0.25 s step, whose agreement with Dopri8 at rtol = atol =
1e-12 (about 5e-11 rad) tests/test_nonlinear.py checks; `--dopri-reference`
uses Dopri8 at 1e-12 instead (slow: minutes per hour at 450 rad/s).

Wall times are of a second, compiled call. Run: `python bench/bench_nonlinear.py`
(about 5 minutes on 2 cores), `--full` for (b) over the whole hour.
"""

import argparse
import time

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

# Physics in float64 (see README: float64 policy).
jax.config.update("jax_enable_x64", True)

import schuler_jax as sj  # noqa: E402
from schuler_jax import SphereField  # noqa: E402

HOUR = 3600.0
RATES = (30.0, 125.0, 450.0)


def tuned_gyro(omega, earth, m=2.0, A=4e-3, C=6e-3):
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, earth).z_M_nu2)


def scenario():
    # ship_scenario (45 deg N, 10 -> 15 m/s, 90 deg turn, 10 s roll) with its
    # manoeuvre times moved by 0.37 s off the step grid: the motion's
    # acceleration is evaluated as a two-sided mean exactly at a manoeuvre
    # breakpoint, which a fixed step landing there turns into an O(h) error.
    return sj.ship_scenario(speed_change_start=600.37, turn_start=1800.37)


def timed(f, *args):
    out = jax.block_until_ready(f(*args))  # compile + run
    t = time.perf_counter()
    out = jax.block_until_ready(f(*args))
    return out, time.perf_counter() - t


@eqx.filter_jit
def fast(design, motion, t1, h, ts):
    sol = sj.simulate_nonlinear(
        design,
        motion,
        0.0,
        t1,
        solver=sj.FastGyro(),
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=h,
        saveat=dfx.SaveAt(ts=ts),
        max_steps=200_000,
    )
    return sol.e, sol.stats["num_steps"]


@eqx.filter_jit
def dopri8(design, motion, t1, tol, ts):
    sol = sj.simulate_nonlinear(
        design,
        motion,
        0.0,
        t1,
        solver=dfx.Dopri8(),
        stepsize_controller=dfx.PIDController(rtol=tol, atol=tol),
        saveat=dfx.SaveAt(ts=ts),
        max_steps=20_000_000,
    )
    return sol.e, sol.stats["num_steps"]


def scipy_dop853(design, motion, t1, tol, ts):
    from scipy.integrate import solve_ivp

    field = SphereField(design, motion)

    @jax.jit
    def rhs(t, y):
        de, dd = field(t, (y[:3], y[3:]), None)
        return jnp.concatenate([de, dd])

    e0, edot0 = sj.default_initial_state(design, motion, 0.0)
    y0 = np.concatenate([np.asarray(e0), np.asarray(edot0)])
    rhs(0.0, jnp.asarray(y0)).block_until_ready()
    f = lambda t, y: np.asarray(rhs(t, jnp.asarray(y)))
    t = time.perf_counter()
    r = solve_ivp(f, (0.0, t1), y0, method="DOP853", rtol=tol, atol=tol, t_eval=ts)
    wall = time.perf_counter() - t
    return r.y[:3].T, r.nfev, wall


def err(e, ref):
    return float(jnp.max(jnp.linalg.norm(jnp.asarray(e) - ref, axis=-1)))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--h", type=float, default=1.0, help="FastGyro step [s]")
    p.add_argument("--tol", type=float, default=1e-9, help="Dopri8 rtol = atol")
    p.add_argument("--span", type=float, default=60.0, help="Dopri8 span [s]")
    p.add_argument("--scipy-span", type=float, default=5.0, help="DOP853 span [s]")
    p.add_argument("--scipy-tol", type=float, default=1e-10)
    p.add_argument("--full", action="store_true", help="Dopri8 over the whole hour")
    p.add_argument("--dopri-reference", action="store_true")
    p.add_argument("--batch", type=int, default=64)
    args = p.parse_args()

    motion = scenario()
    earth = motion.earth
    ts = jnp.linspace(0.0, HOUR, 361)
    span = HOUR if args.full else args.span
    ts_span = jnp.linspace(0.0, span, int(span // 10) + 1)
    ts_sp = jnp.linspace(0.0, args.scipy_span, 11)
    # One save grid for every FastGyro run (one compilation), holding the
    # hour's grid and the two short spans' grids.
    ts_all = jnp.unique(jnp.concatenate([ts, ts_span, ts_sp]))
    idx = lambda sub: jnp.searchsorted(ts_all, sub)
    T = jnp.asarray(HOUR)
    rows = []
    for omega in RATES:
        design = tuned_gyro(omega, earth)
        if args.dopri_reference:
            ref, _ = dopri8(design, motion, T, 1e-12, ts_all)
        else:
            ref, _ = fast(design, motion, T, jnp.asarray(0.25), ts_all)
        (e_c, n_c), w_c = timed(fast, design, motion, T, jnp.asarray(args.h), ts_all)
        (e_b, n_b), w_b = timed(
            dopri8, design, motion, jnp.asarray(span), args.tol, ts_span
        )
        e_a, nfev_a, w_a = scipy_dop853(
            design, motion, args.scipy_span, args.scipy_tol, ts_sp
        )
        per_a = HOUR / args.scipy_span
        per_b = HOUR / span
        rows.append(
            dict(
                omega=omega,
                a=(nfev_a / 12 * per_a, w_a * per_a, err(e_a, ref[idx(ts_sp)])),
                b=(int(n_b) * per_b, w_b * per_b, err(e_b, ref[idx(ts_span)])),
                c=(int(n_c), w_c, err(e_c, ref)),
            )
        )
        print(f"omega = {omega:5.0f} rad/s done", flush=True)

    # (d) a batch of designs around the 125 rad/s gyro (z_M spread +-1 %).
    base = tuned_gyro(125.0, earth)
    zs = base.z_M * jnp.linspace(0.99, 1.01, args.batch)

    @eqx.filter_jit
    def batch(zs):
        return jax.vmap(
            lambda z: fast(base.replace(z_M=z), motion, T, jnp.asarray(args.h), ts)[0]
        )(zs)

    _, w_d = timed(batch, zs)

    ext = "" if args.full else f" (over {span:.0f} s, x {HOUR / span:.0f})"
    print()
    print(
        f"One hour of ship_scenario; error = max |e - e_ref| [rad]. Device: {jax.devices()[0]}"
    )
    hdr = f"{'nutation':>9} | {'method':<44} | {'steps/h':>10} | {'wall/h [s]':>10} | {'error':>8}"
    print(hdr)
    print("-" * len(hdr))
    for r in rows:
        lab = {
            "a": f"(a) scipy DOP853 rtol {args.scipy_tol:g} ({args.scipy_span:.0f} s, extrap.)",
            "b": f"(b) diffrax Dopri8 PID rtol {args.tol:g}{ext}",
            "c": f"(c) FastGyro h = {args.h:g} s",
        }
        for k in "abc":
            n, w, e = r[k]
            print(
                f"{r['omega']:9.0f} | {lab[k]:<44} | {n:10.3g} | {w:10.3g} | {e:8.1e}"
            )
        a, b, c = r["a"][1], r["b"][1], r["c"][1]
        print(f"{'':9} | speed-up (c) vs (b): {b / c:.0f}x, vs (a): {a / c:.0f}x")
    print(
        f"(d) vmapped batch of {args.batch} designs (125 rad/s), FastGyro h = {args.h:g} s:"
        f" {w_d:.3g} s total, {w_d / args.batch * 1e3:.3g} ms per design-hour"
    )
    print("(a) steps/h counts right-hand-side evaluations / 12 (DOP853 stages).")


if __name__ == "__main__":
    main()
