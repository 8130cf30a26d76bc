"""Benchmark of the design objective and the main job's optimisation.

Run: `python bench/bench_objectives.py` (`--skip-optimum` for part 0 only).
Prints, side by side in one run:

0. the main job's objective (the default `FrequencyObjective` of
   `optimise/tune_gyro.py`: `default_ship_spectrum()`, bands manoeuvre, roll,
   vibration, horizon 4 h) at batch 1, 100 and 10,000, value and value +
   gradient, designs/s (medians, compile excluded), method "exact" (the
   default) against method "quadrature" (the former default; batch 10,000 of
   it is skipped: minutes per repeat); the peak memory of each compiled
   batch (XLA's memory analysis: arguments + outputs + temporaries) and the
   process's peak resident memory; and the largest relative error against a
   slow adaptive reference (`tests/_frequency_reference.py`, scipy quad at
   epsrel 1e-13) over a grid of designs with resonances inside the bands,
   undamped, lightly and heavily damped;
1. the cost of the frequency-domain objective and of its gradient (the ratio
   is what reverse-mode AD charges for the gradient);
2. time to the optimum of the main job's problem (z_M/z_26, H0 under the
   default ship spectrum) for optax L-BFGS with AD gradients, the same L-BFGS
   fed central finite-difference gradients (jitted and vmapped, as fair as
   AD), and scipy.optimize L-BFGS-B on the same jitted objective with scipy's
   own finite differences. Evaluation counts of the optax runs exclude the
   line search's.

Medians of repeats; compile time reported separately.
"""

import os
import resource
import statistics
import sys
import time

import jax

# Physics in float64 (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import optax  # noqa: E402
import scipy.optimize  # noqa: E402

import schuler_jax as sj  # noqa: E402


def median_time(fn, repeats=20):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def throughput(repeats=3):
    """Part 0 (module docstring)."""
    base = sj.GyroPendulum.floated_gyro_vertical(z_M=1e-4)
    spectrum = sj.default_ship_spectrum()
    print(
        "0. The main job's objective (FrequencyObjective, default ship spectrum, 4 h)"
    )
    print(
        f"   {'method':<11}{'batch':>7}  {'value [designs/s]':>18}  "
        f"{'value+grad [designs/s]':>23}  {'peak memory [MB]':>17}"
    )
    for method in ("exact", "quadrature"):
        obj = sj.FrequencyObjective(spectrum, method=method)
        for n in (1, 100, 10_000):
            if method == "quadrature" and n == 10_000:
                print(f"   {method:<11}{n:>7}  (skipped: minutes per repeat)")
                continue
            z = jnp.linspace(0.8, 1.2, n) * float(sj.tuning(base).z_M_nu2)
            c = jnp.linspace(0.0, 0.05, n)
            designs = jax.vmap(
                lambda z, c: base.replace(z_M=z, damping=c, erection=c / 20)
            )(z, c)
            row = []
            mem = 0.0
            for grad in (False, True):
                if n == 1:
                    one = jax.tree.map(lambda x: x[0], designs)
                    fn = jax.jit(
                        lambda d, o=obj, g=grad: (jax.value_and_grad(o) if g else o)(d)
                    )
                    arg = one
                else:
                    # The default chunk of `FrequencyObjective.batch`.
                    fn = jax.jit(lambda d, o=obj, g=grad: o.batch(d, gradient=g))
                    arg = designs
                compiled = fn.lower(arg).compile()
                ma = compiled.memory_analysis()
                if ma is not None:
                    mem = max(
                        mem,
                        (
                            ma.argument_size_in_bytes
                            + ma.output_size_in_bytes
                            + ma.temp_size_in_bytes
                        )
                        / 1e6,
                    )
                jax.block_until_ready(compiled(arg))
                t = median_time(lambda f=compiled, a=arg: f(a), repeats)
                row.append(n / t)
            print(
                f"   {method:<11}{n:>7}  {row[0]:>18.3g}  {row[1]:>23.3g}  {mem:>17.1f}"
            )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3
    print(f"   peak resident memory of this process: {rss:.0f} MB")
    accuracy(spectrum)


def accuracy(spectrum):
    """Largest relative error of both methods against the adaptive reference."""
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from _frequency_reference import band_mean_squares as reference

    base = sj.GyroPendulum.floated_gyro_vertical(z_M=1e-4)
    grid = {
        "undamped": base,
        "Schuler nu=2": base.replace(z_M=float(sj.tuning(base).z_M_nu2)),
        "nutation at the roll peak": base.replace(H0=2.5e-3, z_M=1e-5),
        "same, damped": base.replace(H0=2.5e-3, z_M=1e-5, damping=1e-4),
        "light damping": base.replace(damping=1e-4, erection=1e-5),
        "heavy damping": base.replace(damping=1.0, erection=0.05),
        "corrected": base.replace(damping=1e-3, erection=1e-3, velocity_correction=1.0),
        "precession damped": base.replace(
            z_M=1.7e-4, damping=2e-2, erection=2e-3, velocity_correction=0.5
        ),
    }
    worst = {"exact": 0.0, "quadrature": 0.0}
    for d in grid.values():
        ref = reference(d, spectrum, 4 * 3600.0)
        for method in worst:
            got = sj.horizon_mean_squares(d, spectrum, method=method)
            for b in spectrum.bands:
                worst[method] = max(worst[method], abs(float(got[b]) / ref[b] - 1))
    print(
        f"   max relative error vs the adaptive reference over {len(grid)} designs x "
        f"{len(spectrum.bands)} bands: exact {worst['exact']:.1e}, quadrature "
        f"(n = 32) {worst['quadrature']:.1e}"
    )


def main():
    throughput()
    if "--skip-optimum" in sys.argv:
        return
    base = sj.GyroPendulum.floated_gyro_vertical(z_M=1e-4)
    objective = sj.FrequencyObjective(sj.default_ship_spectrum())
    space = sj.DesignSpace(base, {"z_M/z_26": (0.01, 50.0), "H0": (0.5, 10.0)})
    loss = sj.LogObjective(objective, space)
    theta0 = space.from_design(base)

    f = eqx.filter_jit(lambda th: loss(th))
    g = eqx.filter_jit(jax.value_and_grad(lambda th: loss(th)))
    t = time.perf_counter()
    jax.block_until_ready(f(theta0))
    c_f = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(g(theta0))
    c_g = time.perf_counter() - t
    tf = median_time(lambda: f(theta0))
    tg = median_time(lambda: g(theta0))
    print("1. Objective cost (one design)")
    print(f"   forward        {tf * 1e3:8.3f} ms   (compile {c_f:.1f} s)")
    print(f"   value + grad   {tg * 1e3:8.3f} ms   (compile {c_g:.1f} s)")
    print(f"   ratio grad/forward: {tg / tf:.2f}")

    def report(name, theta, seconds, evals):
        d = space.to_design(jnp.asarray(theta))
        rel = float(d.z_M / sj.tuning(d).z_M_nu2 - 1)
        print(
            f"   {name:<34}{seconds:8.2f} s {evals:>6d} evals  loss {float(f(jnp.asarray(theta))):.6f}"
            f"  H0 {float(d.H0):.4f}  z_M/z_nu2-1 {rel:+.1e}"
        )

    print("2. Time to optimum (main-job problem, 40 L-BFGS steps)")
    # (a) optax L-BFGS with AD gradients (warm: compile excluded).
    sj.optimise(loss, theta0, steps=40, progress=False)  # compile
    t = time.perf_counter()
    res = sj.optimise(loss, theta0, steps=40, progress=False)
    report("optax L-BFGS, AD gradients", res.theta, time.perf_counter() - t, 40)

    # (b) the same optimiser fed central finite differences (2n evaluations
    # per gradient), as fair as AD: the differences are one vmapped call and
    # the whole step (differences, L-BFGS update, line search) is jitted.
    eps = 1e-6
    opt = optax.lbfgs(
        linesearch=optax.scale_by_backtracking_linesearch(max_backtracking_steps=20)
    )

    def fd_grad(th):
        e = jnp.eye(th.size) * eps
        return (jax.vmap(loss)(th + e) - jax.vmap(loss)(th - e)) / (2 * eps)

    @eqx.filter_jit
    def fd_step(th, state):
        val, gr = loss(th), fd_grad(th)
        upd, state = opt.update(gr, state, th, value=val, grad=gr, value_fn=loss)
        return optax.apply_updates(th, upd), state

    with jax.numpy_dtype_promotion("standard"):

        def fd_run():
            th, state = theta0, opt.init(theta0)
            for _ in range(40):
                th, state = fd_step(th, state)
            return jax.block_until_ready(th)

        fd_run()  # compile
        t = time.perf_counter()
        th = fd_run()
        report(
            "optax L-BFGS, jitted central FD",
            th,
            time.perf_counter() - t,
            40 * (2 * theta0.size + 1),
        )

    # (c) scipy.optimize L-BFGS-B with its own finite differences.
    calls = [0]

    def fun(x):
        calls[0] += 1
        return float(f(jnp.asarray(x)))

    t = time.perf_counter()
    r = scipy.optimize.minimize(
        fun, np.asarray(theta0), method="L-BFGS-B", options={"maxiter": 40}
    )
    report("scipy L-BFGS-B, finite differences", r.x, time.perf_counter() - t, calls[0])


if __name__ == "__main__":
    main()
