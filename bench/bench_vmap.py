"""Benchmark: the main job's objective vmapped by hand against
`FrequencyObjective.batch`, and why they differ.

Run: `python bench/bench_vmap.py [N]` (default N = 10,000 designs).

Prints, side by side in one run, designs/s (medians of repeats, compile
excluded) of value + gradient of the default `FrequencyObjective` of
`optimise/tune_gyro.py` over the same N designs:

- `jax.jit(jax.vmap(jax.value_and_grad(objective)))`: a JAX user's first
  attempt, one vector of N designs;
- `objective.batch(designs, gradient=True)`: `jax.lax.map` with
  `batch_size=chunk` (vmapped within a chunk of 512, sequential over chunks),
  and the same with other chunks, so that the throughput is seen as a
  function of the vector's width;

with the temporaries of each compiled program (XLA's memory analysis) [MB].
The difference is the vector's width, not the code: both trace the same
function for one design. A width of N designs keeps N copies of every
intermediate (458 MB of temporaries for 1e4 designs, 46 kB each) and
streams them through memory operation by operation; a chunk of a few hundred
fits the CPU's caches (512: 24 MB), a smaller one pays the loop's overhead.
Measured (2 cores, load 8): the vmap 8.1e3 designs/s, `batch` 1.9e4 / 4.2e4
/ 1.8e4 / 9.9e3 at chunks of 64 / 512 / 2048 / 1e4.
"""

import statistics
import sys
import time

import jax

# Physics in float64 (README, float64 policy).
jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

import schuler_jax as sj  # noqa: E402


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t)
    return statistics.median(ts)


def main(n: int, repeats: int = 5):
    sj.configure_compilation()
    base = sj.GyroPendulum.floated_gyro_vertical(z_M=1e-4)
    obj = sj.FrequencyObjective(sj.default_ship_spectrum())
    z = jnp.linspace(0.8, 1.2, n) * float(sj.tuning(base).z_M_nu2)
    c = jnp.linspace(0.0, 0.05, n)
    designs = jax.vmap(lambda z, c: base.replace(z_M=z, damping=c, erection=c / 20))(
        z, c
    )
    cases = {
        "jax.jit(jax.vmap(jax.value_and_grad(objective)))": jax.jit(
            jax.vmap(jax.value_and_grad(obj))
        ),
    }
    for chunk in (64, 512, 2048, n):
        cases[f"objective.batch(designs, gradient=True, chunk={chunk})"] = jax.jit(
            lambda d, k=chunk: obj.batch(d, gradient=True, chunk=k)
        )
    print(f"value + gradient of the main job's objective over {n} designs (CPU)")
    print(f"   {'function measured':<58}{'designs/s':>11}{'temporaries [MB]':>18}")
    results = {}
    for name, fn in cases.items():
        compiled = fn.lower(designs).compile()
        ma = compiled.memory_analysis()
        temp = ma.temp_size_in_bytes / 1e6 if ma is not None else float("nan")
        out = compiled(designs)
        jax.block_until_ready(out)
        results[name] = out
        t = median_time(lambda f=compiled: f(designs), repeats)
        print(f"   {name:<58}{n / t:>11.3g}{temp:>18.1f}")
    # The same numbers from every form, to the largest elementwise relative
    # difference over value and gradient (measured 1.4e-9 at chunks below
    # 1e4, 3.7e-11 at 1e4; where in the gradient, not analysed).
    ref = jax.tree.leaves(next(iter(results.values())))
    for name, out in results.items():
        worst = max(
            float(jnp.nanmax(jnp.abs(a - b) / jnp.maximum(jnp.abs(b), 1e-300)))
            for a, b in zip(jax.tree.leaves(out), ref, strict=True)
        )
        print(
            f"   largest relative difference to the vmap, {name[:40]}...: {worst:.2g}"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
