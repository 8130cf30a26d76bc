"""Benchmark: the linear model (17) in the frequency and the time domain.

(A) Frequency domain: throughput of the objective `stationary_variance`
    (variance of the acceleration-induced deviation under
    `default_ship_spectrum()`, 3 bands x 32 Gauss-Legendre nodes x both senses)
    and of its value and gradient with respect to the design, `jit(vmap(...))`
    over a batch of designs (1 and 10^4; z_M and H0 varied), in designs per
    second.

(B) Time domain: `ship_scenario()` (45 deg N, 10 -> 15 m/s, 90 deg turn, 5 deg
    roll at 10 s) with a Schuler-tuned, moderately fast gyro (m = 2 kg,
    A = 4e-3 kg m^2, C = 3e-3 kg m^2, H0 = 0.4 kg m^2/s: nutation 100 rad/s,
    precession 84.4 min), started in the quasi-steady state:
    - `simulate_linear` with its defaults (`FastGyro(project=False)`, PID
      rtol 1e-8, atol 1e-10) over the whole hour: its step follows the
      manoeuvres and the roll's harmonic lines, not the nutation;
    - diffrax: `simulate_linear(..., solver=Tsit5())` (PID controller);
    - scipy: `solve_ivp` RK45 on the same equation (17) as a real 4-state ODE
      (Re d, Im d, Re d', Im d'), with the forcing v, v' of the transported
      frame from a jitted function of t (`motion.horizontal(t)`, whose psi is
      a quadrature of the twist rate at every call) called once per
      right-hand side;
    both at the same rtol/atol. An explicit solver's step is set by the
    nutation (about 3 ms at rtol = 1e-8 here, whatever the manoeuvre), so the
    cost per simulated second is nearly uniform: by default both run over a
    `--span` s window inside the speed change and are extrapolated to one hour
    by the ratio of durations (`--full` runs diffrax over the whole hour; at
    ~1.3 M steps that takes most of an hour on 2 cores).

Times are medians of `--repeats` runs of a compiled call (compilation is
reported separately). Run: `python bench/bench_linear.py` (about 3 minutes
on 2 cores, 8 under load from other jobs).
"""

import argparse
import statistics
import time

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np

# Physics in float64 (see README: float64 policy): deviations are micro-radians.
jax.config.update("jax_enable_x64", True)

import scipy.integrate  # noqa: E402

import schuler_jax as sj  # noqa: E402
from schuler_jax import quasi_steady_state, simulate_linear, stationary_variance  # noqa: E402

HOUR = 3600.0


def tuned_gyro(omega_nutation=100.0, m=2.0, A=4e-3, C=3e-3):
    g = sj.GyroPendulum(m, A, C, 0.0, A * omega_nutation)
    return g.replace(z_M=sj.tuning(g).z_M_nu2)


def median_time(f, repeats):
    times = []
    out = None
    for _ in range(repeats):
        t = time.perf_counter()
        out = jax.block_until_ready(f())
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


# --- (A) frequency domain ------------------------------------------------------


def bench_frequency(design, repeats):
    spectrum = sj.default_ship_spectrum()
    obj = lambda d: stationary_variance(d, spectrum)
    value = jax.jit(jax.vmap(obj))
    value_grad = jax.jit(jax.vmap(jax.value_and_grad(obj)))
    rows = []
    for batch in (1, 10_000):
        s = jnp.linspace(0.8, 1.2, batch)
        designs = jax.vmap(
            lambda f: design.replace(z_M=design.z_M * f, H0=design.H0 * (2 - f))
        )(s)
        for name, fn in (("value", value), ("value+grad", value_grad)):
            t = time.perf_counter()
            jax.block_until_ready(fn(designs))
            compile_s = time.perf_counter() - t
            med, _ = median_time(lambda fn=fn, x=designs: fn(x), repeats)
            rows.append((name, batch, compile_s, med, batch / med))
    # Check: the gradient is a number (the undamped nutation pole inside the
    # vibration band makes the value large, but finite at the nodes).
    v, g = value_grad(designs)
    assert bool(jnp.all(jnp.isfinite(v))) and bool(jnp.all(jnp.isfinite(g.z_M)))
    return rows


# --- (B) time domain -----------------------------------------------------------


def bench_diffrax(design, motion, t0, t1, rtol, atol, repeats, solver=None):
    """`simulate_linear` with `solver` (None: its default, `FastGyro`
    (project=False)) and a PID controller at rtol/atol (None: the default)."""
    ctrl = None if rtol is None else dfx.PIDController(rtol=rtol, atol=atol)

    def run():
        return simulate_linear(
            design,
            motion,
            t0,
            t1,
            solver=solver,
            stepsize_controller=ctrl,
            max_steps=4_000_000,
        )

    t = time.perf_counter()
    sol = jax.block_until_ready(run())
    first = time.perf_counter() - t
    med, sol = median_time(run, repeats)
    return dict(
        first=first,
        median=med,
        steps=int(sol.stats["num_steps"]),
        d1=complex(sol.d[-1]),
    )


def bench_scipy(design, motion, t0, t1, rtol, atol, repeats):
    earth = motion.earth
    A, H0, R = float(design.A), float(design.H0), float(earth.R)
    k = float(sj.stiffness(design, earth))
    pend = float(design.m * design.z_M) - A / R

    @jax.jit
    def forcing(t):
        # f(t) of (17) in the transported frame; psi by quadrature inside.
        hk = motion.horizontal(t)
        f = pend * hk.vdot + 1j * (H0 / R) * hk.v
        return jnp.stack([f.real, f.imag])

    def rhs(t, y):
        fr, fi = np.asarray(forcing(t))
        # A d'' = f + i H0 d' - k d, eq. (17), split into real and imaginary.
        ddr = (fr - H0 * y[3] - k * y[0]) / A
        ddi = (fi + H0 * y[2] - k * y[1]) / A
        return np.array([y[2], y[3], ddr, ddi])

    d0, d0_dot = quasi_steady_state(design, motion, t0)
    y0 = np.array([d0.real, d0.imag, d0_dot.real, d0_dot.imag], dtype=float)
    t = time.perf_counter()
    forcing(t0).block_until_ready()
    compile_s = time.perf_counter() - t
    calls = [0]

    def counted(t, y):
        calls[0] += 1
        return rhs(t, y)

    def run():
        calls[0] = 0
        return scipy.integrate.solve_ivp(
            counted, (t0, t1), y0, method="RK45", rtol=rtol, atol=atol
        )

    med, sol = median_time(run, repeats)
    return dict(
        first=compile_s,
        median=med,
        steps=int(sol.t.size - 1),
        nfev=calls[0],
        d1=complex(sol.y[0, -1], sol.y[1, -1]),
        ok=sol.success,
    )


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--repeats", type=int, default=3, help="timed repeats (median)")
    p.add_argument("--span", type=float, default=5.0, help="time-domain window [s]")
    p.add_argument("--start", type=float, default=640.0, help="window start [s]")
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--atol", type=float, default=1e-12)
    p.add_argument("--full", action="store_true", help="diffrax over the full hour")
    a = p.parse_args()

    design = tuned_gyro()
    md = sj.modes(design)
    print(
        f"gyro: m = 2 kg, A = 4e-3, C = 3e-3 kg m^2, H0 = 0.4 kg m^2/s, "
        f"z_M = {float(design.z_M):.6g} m (nu = 2 tuning); nutation "
        f"{float(md.omega_nutation):.4g} rad/s, precession "
        f"{float(md.period_precession) / 60:.4g} min"
    )
    print(
        f"JAX {jax.__version__} on {jax.devices()[0].platform}, float64; "
        f"{a.repeats} repeats, medians\n"
    )

    print("(A) frequency domain: stationary_variance(design, default_ship_spectrum())")
    print(
        f"{'':12} {'batch':>6} {'compile [s]':>12} {'time [s]':>11} {'designs/s':>11}"
    )
    for name, batch, c, med, rate in bench_frequency(design, a.repeats):
        print(f"{name:12} {batch:>6} {c:>12.2f} {med:>11.3g} {rate:>11.3g}")

    t0, t1 = a.start, a.start + a.span
    motion = sj.ship_scenario()
    print(
        f"\n(B) time domain: ship_scenario(), window [{t0:g}, {t1:g}] s "
        f"(speed change), rtol = {a.rtol:g}, atol = {a.atol:g}; "
        "one hour extrapolated by duration"
    )
    dx = bench_diffrax(
        design, motion, t0, t1, a.rtol, a.atol, a.repeats, solver=dfx.Tsit5()
    )
    sp = bench_scipy(design, motion, t0, t1, a.rtol, a.atol, a.repeats)
    scale = HOUR / a.span
    print(
        f"{'':22} {'steps':>8} {'RHS evals':>10} {'window [s]':>11} "
        f"{'1 h (extrap.) [s]':>18} {'compile+1st [s]':>16}"
    )
    print(
        f"{'diffrax Tsit5':22} {dx['steps']:>8} {6 * dx['steps']:>10} "
        f"{dx['median']:>11.3g} {dx['median'] * scale:>18.4g} {dx['first']:>16.3g}"
    )
    print(
        f"{'scipy RK45 (jit f(t))':22} {sp['steps']:>8} {sp['nfev']:>10} "
        f"{sp['median']:>11.3g} {sp['median'] * scale:>18.4g} {sp['first']:>16.3g}"
    )
    print(
        f"ratio scipy/diffrax: time {sp['median'] / dx['median']:.3g}, "
        f"steps {sp['steps'] / dx['steps']:.3g}; "
        f"per step: diffrax {1e3 * dx['median'] / dx['steps']:.3g} ms, "
        f"scipy {1e3 * sp['median'] / sp['steps']:.3g} ms"
    )
    diff = abs(dx["d1"] - sp["d1"])
    print(
        f"agreement at t1: |d_diffrax - d_scipy| = {diff:.3g} rad "
        f"(|d| = {abs(dx['d1']):.4g} rad); scipy success: {sp['ok']}"
    )
    # The documented default: FastGyro(project=False), PID rtol 1e-8, atol
    # 1e-10, over the whole hour (its steps follow the manoeuvres, so a
    # window would not extrapolate).
    fast = bench_diffrax(design, motion, 0.0, HOUR, None, None, a.repeats)
    print(
        f"simulate_linear defaults (FastGyro), the whole hour: "
        f"{fast['median']:.4g} s, {fast['steps']} steps, compile+1st "
        f"{fast['first']:.3g} s; against Tsit5 extrapolated: "
        f"{dx['median'] * scale / fast['median']:.3g}x, against scipy RK45: "
        f"{sp['median'] * scale / fast['median']:.3g}x"
    )
    if a.full:
        full = bench_diffrax(
            design, motion, 0.0, HOUR, a.rtol, a.atol, 1, solver=dfx.Tsit5()
        )
        print(
            f"diffrax Tsit5 full hour: {full['median']:.4g} s, {full['steps']} "
            f"steps (extrapolated: {dx['median'] * scale:.4g} s)"
        )


if __name__ == "__main__":
    main()
