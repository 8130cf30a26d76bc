"""Benchmark of the design objective and the main job's optimisation.

Run: `python bench/bench_objectives.py`. Prints, side by side in one run:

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

import statistics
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


def main():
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
