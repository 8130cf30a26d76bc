"""Work-precision benchmark of the nonlinear model (8): max error against a
Dopri8 rtol = atol = 1e-12 reference versus wall time.

Methods: `FastGyro` at constant steps (with the motion's breakpoints), diffrax
Dopri8 and Kvaerno5 with PID controllers, and scipy's `solve_ivp` DOP853 (on
the same `SphereField`, jitted right-hand side). Scenarios, none of them moved
to suit a solver:

- `ship`: `ship_scenario()` exactly as documented (45 deg N, 10 -> 15 m/s from
  600 s, 90 deg turn from 1800 s with 30 s ramps, 10 s roll of 5 deg);
- `ship+vib`: the same with a 50 Hz, 0.1 m/s^2 vertical machinery vibration
  of the suspension point;
- `rest+vib`: at rest at 45 deg N with the same vibration, from 0 to 60 s;
- `aircraft`: 200 m/s, a sharp 90 deg turn in 60 s (1.5 deg/s, 5 s ramps)
  from t = 10 s;

at nutation rates 30, 125 and 450 rad/s (Schuler-tuned gyros).

The vibration is a harmonic line of the motion (`Vibration.harmonic_lines`),
which `FastGyro` propagates exactly inside its linear part (issue 16); on
scenarios with lines the bench also runs `FastGyro(harmonic=False)`, the
former treatment (the line as forcing that the step must resolve), and prints
for each FastGyro step the wall time Dopri8 needs for the same error
(log-log interpolation between its tolerances) and the ratio of the two.

Errors are max |e - e_ref| over the save times [rad]. Wall times are medians
of `--repeats` compiled calls (compilation excluded). One-hour Dopri8
references at 450 rad/s take many minutes on 2 cores, so by default each
scenario runs over a WINDOW that holds its sharpest manoeuvre: the ship from
1790 s to 1850 s (the turn's roll-in at 1800-1830 s, both its kinks, six roll
periods), the aircraft from 0 to 90 s; `--full` runs the ship over the hour.
The run starts from the quasi-steady state at the window's start, so the
window is an honest sample of the scenario, not all of it.

Run: `python bench/bench_work_precision.py` (a few minutes on an idle 2-core
machine); `--rates 450 --scenarios ship` for a subset. Saves
`docs/figures/work_precision.png` and prints a table.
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

SAVES = 121


def tuned_gyro(omega, earth, m=2.0, A=4e-3, C=6e-3):
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, earth).z_M_nu2)


def vibration(freq=50.0, accel=0.1):
    # Vertical (body up) displacement amplitude a / (2 pi f)^2 [m].
    amp = accel / (2 * np.pi * freq) ** 2
    return sj.Vibration(jnp.array([[0.0, 0.0, amp]]), jnp.array([freq]))


def scenarios(full):
    ship = sj.ship_scenario()
    vib = sj.Composite(ship.carrier, ship.perturbations + (vibration(),))
    air = sj.Course(45.0, 0.0, 0.0, 200.0, turns=(sj.Turn(10.0, 90.0, 1.5, 5.0),))
    rest = sj.Composite(sj.AtRest(45.0), (vibration(),))
    span = (0.0, 3600.0) if full else (1790.0, 1850.0)
    return {
        "ship": (ship, span),
        "ship+vib": (vib, span),
        "rest+vib": (rest, (0.0, 60.0)),
        "aircraft": (air, (0.0, 90.0)),
    }


@eqx.filter_jit
def run_fast(design, motion, t0, t1, h, ts, solver=sj.FastGyro()):
    sol = sj.simulate_nonlinear(
        design,
        motion,
        t0,
        t1,
        solver=solver,
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=h,
        saveat=dfx.SaveAt(ts=ts),
        max_steps=2_000_000,
    )
    return sol.e, sol.stats["num_steps"]


def _adaptive(solver):
    @eqx.filter_jit
    def run(design, motion, t0, t1, tol, ts):
        sol = sj.simulate_nonlinear(
            design,
            motion,
            t0,
            t1,
            solver=solver,
            stepsize_controller=dfx.PIDController(rtol=tol, atol=tol),
            saveat=dfx.SaveAt(ts=ts),
            max_steps=20_000_000,
        )
        return sol.e, sol.stats["num_steps"]

    return run


run_dopri8 = _adaptive(dfx.Dopri8())
run_kvaerno5 = _adaptive(dfx.Kvaerno5())


def run_scipy(design, motion, t0, t1, tol, ts, repeats):
    from scipy.integrate import solve_ivp

    field = SphereField(design, motion)

    @jax.jit
    def rhs(t, y):
        de, dd = field(t, (y[:3], y[3:]), None)
        return jnp.concatenate([de, dd])

    e0, edot0 = sj.nonlinear_quasi_steady_state(design, motion, t0)
    y0 = np.concatenate([np.asarray(e0), np.asarray(edot0)])
    rhs(t0, jnp.asarray(y0)).block_until_ready()
    f = lambda t, y: np.asarray(rhs(t, jnp.asarray(y)))
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        r = solve_ivp(
            f, (t0, t1), y0, method="DOP853", rtol=tol, atol=tol, t_eval=np.asarray(ts)
        )
        walls.append(time.perf_counter() - t)
    return r.y[:3].T, r.nfev, float(np.median(walls))


def timed(f, repeats, *args):
    out = jax.block_until_ready(f(*args))  # compile + first run
    walls = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = jax.block_until_ready(f(*args))
        walls.append(time.perf_counter() - t)
    return out, float(np.median(walls))


def err(e, ref):
    return float(np.max(np.linalg.norm(np.asarray(e) - ref, axis=-1)))


def same_error_wall(rows, err_target):
    """Dopri8's wall time [s] at `err_target`, by log-log interpolation over
    its tolerance sweep `rows`; `(wall, exact)`, with `exact` False where
    the target lies outside the sweep (then the nearest end: a lower bound
    of the ratio if every Dopri8 run was less accurate)."""
    pts = sorted((r[5], r[6]) for r in rows)
    errs = np.log([max(p[0], 1e-16) for p in pts])
    walls = np.log([p[1] for p in pts])
    x = np.log(max(err_target, 1e-16))
    if x < errs[0] or x > errs[-1] or len(pts) < 2:
        return float(np.exp(walls[0] if x < errs[0] else walls[-1])), False
    return float(np.exp(np.interp(x, errs, walls))), True


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rates", default="30,125,450", help="nutation rates [rad/s]")
    p.add_argument("--scenarios", default="ship,ship+vib,rest+vib,aircraft")
    p.add_argument("--steps", default="2,1,0.5,0.25", help="FastGyro steps [s]")
    p.add_argument("--tols", default="1e-7,1e-9", help="Dopri8/Kvaerno5 tolerances")
    p.add_argument("--scipy-tols", default="1e-8", help="DOP853 tolerances")
    p.add_argument("--no-kvaerno", action="store_true", help="skip Kvaerno5")
    p.add_argument("--no-scipy", action="store_true", help="skip scipy DOP853")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--full", action="store_true", help="the ship over the hour")
    p.add_argument("--out", default="docs/figures/work_precision.png")
    a = p.parse_args()
    earth = sj.Earth()
    rates = [float(x) for x in a.rates.split(",")]
    steps = [float(x) for x in a.steps.split(",")]
    tols = [float(x) for x in a.tols.split(",")]
    stols = [float(x) for x in a.scipy_tols.split(",")] if not a.no_scipy else []
    scen = scenarios(a.full)
    names = a.scenarios.split(",")
    rows = []  # (scenario, rate, method, setting, steps, error, wall)
    f64 = lambda x: jnp.asarray(x, dtype=float)
    for name in names:
        motion, (t0, t1) = scen[name]
        ts = jnp.linspace(t0, t1, SAVES)
        for w in rates:
            d = tuned_gyro(w, earth)
            ref, n_ref = run_dopri8(d, motion, f64(t0), f64(t1), f64(1e-12), ts)
            ref = np.asarray(ref)
            print(f"# {name} {w:g} rad/s: reference {int(n_ref)} Dopri8 steps")
            lined = motion.harmonic_frequencies().shape[0] > 0
            variants = [("FastGyro", sj.FastGyro())]
            if lined:
                variants.append(("FastGyro-nolines", sj.FastGyro(harmonic=False)))
            for label, solver in variants:
                for h in steps:
                    (e, n), wall = timed(
                        run_fast,
                        a.repeats,
                        d,
                        motion,
                        f64(t0),
                        f64(t1),
                        f64(h),
                        ts,
                        solver,
                    )
                    rows.append((name, w, label, h, int(n), err(e, ref), wall))
            for tol in tols:
                for label, fn in (("Dopri8", run_dopri8), ("Kvaerno5", run_kvaerno5)):
                    if label == "Kvaerno5" and a.no_kvaerno:
                        continue
                    (e, n), wall = timed(
                        fn, a.repeats, d, motion, f64(t0), f64(t1), f64(tol), ts
                    )
                    rows.append((name, w, label, tol, int(n), err(e, ref), wall))
            for tol in stols:
                e, nfev, wall = run_scipy(d, motion, t0, t1, tol, ts, a.repeats)
                rows.append(
                    (name, w, "scipy DOP853", tol, int(nfev), err(e, ref), wall)
                )
            for r in rows:
                if r[0] == name and r[1] == w:
                    print(
                        f"{r[0]:9s} {r[1]:5g} {r[2]:16s} {r[3]:8.3g} "
                        f"steps {r[4]:9d} err {r[5]:9.2e} rad wall {r[6]:9.4f} s",
                        flush=True,
                    )
    print("# FastGyro against Dopri8 at the same error")
    for name in names:
        for w in rates:
            dop = [r for r in rows if r[:3] == (name, w, "Dopri8")]
            for r in rows:
                if r[:3] != (name, w, "FastGyro") or not dop:
                    continue
                wall, exact = same_error_wall(dop, r[5])
                if exact:
                    bound = ""
                elif r[5] < min(x[5] for x in dop):
                    bound = " (>=: no Dopri8 run this accurate)"
                else:
                    bound = " (<=: Dopri8 more accurate at its loosest tol)"
                print(
                    f"{name:9s} {w:5g} h {r[3]:6.3g} s err {r[5]:9.2e} "
                    f"FastGyro {r[6]:8.4f} s Dopri8 {wall:8.4f} s "
                    f"ratio {wall / r[6]:7.1f}{bound}",
                    flush=True,
                )
    plot(rows, names, rates, a.out)


def plot(rows, names, rates, out):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(names), figsize=(4.2 * len(names), 3.8), squeeze=False
    )
    markers = {
        "FastGyro": "o",
        "FastGyro-nolines": "v",
        "Dopri8": "s",
        "Kvaerno5": "^",
        "scipy DOP853": "x",
    }
    shades = dict(zip(rates, ("C0", "C1", "C3", "C2"), strict=False))
    for ax, name in zip(axes[0], names, strict=True):
        for method, mk in markers.items():
            for w in rates:
                pts = [(r[6], r[5]) for r in rows if r[:3] == (name, w, method)]
                if not pts:
                    continue
                x, y = zip(*sorted(pts), strict=True)
                ax.loglog(
                    x,
                    np.maximum(y, 1e-16),
                    marker=mk,
                    color=shades[w],
                    label=f"{method}, {w:g} rad/s",
                )
        ax.set_title(name)
        ax.set_xlabel("wall time [s] (median, compiled)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("max |e - e_ref| [rad]")
    # One legend for every method on any panel (not all run on every one).
    seen = {}
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(label, handle)
    axes[0][-1].legend(seen.values(), seen.keys(), fontsize=6, loc="best")
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"saved {out}")


if __name__ == "__main__":
    main()
