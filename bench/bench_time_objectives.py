"""Benchmark of the time-domain objectives (`TimeObjective`), linear (17) and
nonlinear (8), and a FAIR finite-difference comparison.

Run: `python bench/bench_time_objectives.py`. For each model, on a seeded
realisation scenario (`DisturbedRest`, 20 s window, slow-rotor gyro with 5
rad/s nutation, adaptive steps), prints medians of repeats of:

- the forward objective and its reverse-mode value-and-gradient w.r.t.
  (z_M, H0), and their ratio;
- the same gradient by central finite differences, as ONE jitted function
  that evaluates all 2n perturbed designs vmapped, side by side.

Compile times are reported separately.
"""

import statistics
import time

import jax

# Physics in float64 (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import equinox as eqx  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import LogNormalBand, MixedSpectrum, realise_lines  # noqa: E402


def timed(fn, repeats):
    t = time.perf_counter()
    jax.block_until_ready(fn())
    compile_s = time.perf_counter() - t
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), compile_s


def main(repeats=5):
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.02)
    base = g.replace(z_M=sj.tuning(g).z_M_nu2)
    band = MixedSpectrum({"swell": LogNormalBand(rms=0.05, period=8.0, width=0.15)})
    lines = realise_lines(band, jax.random.PRNGKey(3), n_lines=12)
    sc = sj.TimeScenario(
        sj.DisturbedRest(45.0, lines), (5.0, 25.0), n=101, reference=sj.AtRest(45.0)
    )
    x0 = jnp.array([base.z_M, base.H0])

    def design(x):
        return eqx.tree_at(lambda d: (d.z_M, d.H0), base, (x[0], x[1]))

    print(
        f"{'model':<10}{'forward':>12}{'AD v+g':>12}{'AD/fwd':>8}"
        f"{'FD (jit,vmap)':>15}{'FD/fwd':>8}   compile fwd / AD / FD [s]"
    )
    for model in ("linear", "nonlinear"):
        obj = sj.TimeObjective(
            {"swell": sc}, peak_weights={"swell": 0.5}, model=model, max_steps=20000
        )
        f = eqx.filter_jit(lambda x, o: o(design(x)))
        vg = eqx.filter_jit(jax.value_and_grad(lambda x, o: o(design(x))))

        @eqx.filter_jit
        def fd(x, o):
            # All 2n central differences in one vmapped, jitted evaluation.
            h = 1e-3 * jnp.abs(x)
            E = jnp.diag(h)
            pts = jnp.concatenate([x + E, x - E])
            vals = jax.vmap(lambda p: o(design(p)))(pts)
            n = x.size
            return o(design(x)), (vals[:n] - vals[n:]) / (2 * h)

        tf, cf = timed(lambda f=f, o=obj: f(x0, o), repeats)
        tg, cg = timed(lambda vg=vg, o=obj: vg(x0, o), repeats)
        tfd, cfd = timed(lambda fd=fd, o=obj: fd(x0, o), repeats)
        ga, gf = vg(x0, obj)[1], fd(x0, obj)[1]
        rel = float(jnp.max(jnp.abs(ga / gf - 1)))
        print(
            f"{model:<10}{tf * 1e3:>10.1f}ms{tg * 1e3:>10.1f}ms{tg / tf:>8.2f}"
            f"{tfd * 1e3:>13.1f}ms{tfd / tf:>8.2f}   {cf:.1f} / {cg:.1f} / {cfd:.1f}"
            f"   (AD vs FD max rel {rel:.1e})"
        )


if __name__ == "__main__":
    main()
