"""The linear model's time domain with its defaults: `simulate_linear` steps
with `FastGyro(project=False)` onto the motion's breakpoints, its step set by
the forcing (manoeuvres; a roll through its harmonic lines), not by the
nutation; checked against the closed form (22) and finite differences."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj

jax.config.update("jax_enable_x64", True)
FAST = sj.FastGyro(project=False)


def tuned_gyro(omega, m=2.0, A=4e-3, C=6e-3):
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, sj.Earth()).z_M_nu2)


@pytest.fixture(scope="module")
def aircraft():
    # 200 m/s, a standard-rate (3 deg/s) 180 deg turn from t = 60 s, 5 s ramps.
    return sj.Course(45.0, 0.0, 0.0, 200.0, turns=(sj.Turn(60.0, 180.0, 3.0, 5.0),))


def test_default_agrees_with_closed_form_through_a_sharp_turn(aircraft):
    # The roll-in (60-65 s) and 13 s of the turn, from the quasi-steady state
    # at 58 s; the closed form resolves the nutation by its panels.
    ts = jnp.linspace(58.0, 78.0, 21)
    steps = {}
    for omega in (30.0, 450.0):
        d = tuned_gyro(omega)
        sol = sj.simulate_linear(
            d, aircraft, ts[0], ts[-1], saveat=diffrax.SaveAt(ts=ts)
        )
        cf = sj.linear_closed_form(d, aircraft, ts)
        scale = float(jnp.max(jnp.abs(cf.d)))
        err = float(jnp.max(jnp.abs(sol.d - cf.d)))
        assert err < 1e-9 * scale, (omega, err, scale)
        steps[omega] = int(sol.stats["num_steps"])
    # The step is set by the turn, not by the nutation: 15x the nutation
    # rate costs less than 3x the steps (a resolving solver: 15x).
    assert steps[450.0] < 3 * steps[30.0], steps


def test_default_keeps_the_torques(aircraft):
    # Damping and erection (linear) and the velocity correction: the default
    # path agrees with the closed form's complex modes as well.
    d = tuned_gyro(125.0).replace(damping=2e-3, erection=1e-5, velocity_correction=0.5)
    ts = jnp.linspace(55.0, 85.0, 16)
    sol = sj.simulate_linear(d, aircraft, ts[0], ts[-1], saveat=diffrax.SaveAt(ts=ts))
    cf = sj.linear_closed_form(d, aircraft, ts)
    scale = float(jnp.max(jnp.abs(cf.d)))
    assert float(jnp.max(jnp.abs(sol.d - cf.d))) < 1e-9 * scale


def test_gradient_through_the_fast_path_at_constant_steps(aircraft):
    # d|d(T)|/d z_M through FastGyro(project=False) at constant steps with the
    # turn's kinks inserted (ConstantStepsWithBreakpoints), against Ridders'
    # extrapolated central differences. (Through the adaptive default the
    # two differ by 2.5e-5 relative at rtol 1e-12: see the report.)
    base = tuned_gyro(125.0)
    z0 = float(base.z_M)

    @jax.jit
    def f(z):
        sol = sj.simulate_linear(
            base.replace(z_M=z),
            aircraft,
            58.0,
            66.0,
            solver=FAST,
            stepsize_controller=diffrax.ConstantStepSize(),
            dt0=0.25,
        )
        return jnp.abs(sol.d[-1])

    g = float(jax.grad(f)(jnp.asarray(z0)))
    assert_derivative_close(
        g, lambda z: float(f(jnp.asarray(z))), z0, h=1e-3 * z0, rtol=1e-6, levels=6
    )


def _against_closed_form(d, motion, t1, n):
    ts = jnp.linspace(0.0, t1, n)
    sol = sj.simulate_linear(d, motion, 0.0, t1, saveat=diffrax.SaveAt(ts=ts))
    cf = sj.linear_closed_form(d, motion, ts)
    rel = float(jnp.max(jnp.abs(sol.d - cf.d)) / jnp.max(jnp.abs(cf.d)))
    return rel, int(sol.stats["num_steps"])


def test_defaults_run_five_minutes_of_the_aircraft_with_a_fast_gyro(aircraft):
    # Five minutes of the standard-rate 180 deg turn at 200 m/s with a
    # 450 rad/s gyro: Tsit5, the former default, stops at its 1e6-step limit.
    # Measured: 957 steps (30 rad/s: 709), 2.2e-12 relative to the closed form.
    rel, steps = _against_closed_form(tuned_gyro(450.0), aircraft, 300.0, 61)
    print(f"aircraft, 450 rad/s: {steps} steps, {rel:.1e} relative")
    assert rel < 1e-9
    assert steps < 3000


def test_defaults_run_the_documented_ship_hour_in_steps_set_by_the_motion():
    # `ship_scenario()` as documented, one hour, 30 and 450 rad/s. Measured:
    # 6579 and 6597 steps (the 10 s roll, through its harmonic lines, sets
    # them; 55,825 with the roll as forcing), 1.8e-10 and 9.5e-11 relative.
    ship = sj.ship_scenario()
    out = {
        w: _against_closed_form(tuned_gyro(w), ship, 3600.0, 121) for w in (30.0, 450.0)
    }
    print(out)
    for rel, _ in out.values():
        assert rel < 1e-9
    steps = [s for _, s in out.values()]
    assert max(steps) < 1.2 * min(steps)  # flat in the nutation rate
    assert max(steps) < 20_000


def test_rotation_lines_reassemble_the_offset():
    # One sine: Jacobi-Anger to ROTATION_HARMONICS harmonics, exact but for
    # the constant (J0(a) - 1) p_c and 2 J_7(a) (1.2e-13 of the lever at
    # 5 deg). A multi-sine angle: its first-order lines only, the rest second
    # order in the angle.
    ts = jnp.linspace(0.0, 37.0, 201)

    def residual(p):
        w, P = p.harmonic_lines()
        lines = jax.vmap(lambda t: sj.harmonic_sum(P, sj.harmonic_phasors(w, t)))(ts)
        r = jax.vmap(p.offset)(ts) - lines
        return r - r.mean(axis=0, keepdims=True), w

    lever = (3.0, -2.0, 10.0)
    for cls in (sj.Roll, sj.Pitch):
        r, w = residual(cls(5.0, 10.0, 0.3, lever))
        np.testing.assert_allclose(w, 2 * np.pi / 10.0 * np.arange(1, 7), rtol=1e-15)
        assert float(jnp.max(jnp.abs(r))) < 1e-11
        big, _ = residual(cls(30.0, 10.0, -1.1, lever))
        assert float(jnp.max(jnp.abs(big))) < 1e-6
    two = sj.Roll(jnp.array([3.0, 2.0]), jnp.array([10.0, 7.3]), 0.0, lever)
    r, w = residual(two)
    assert w.shape == (2,)
    # Second order: about |lever| (5 deg)^2 / 2, well below the 0.9 m lines.
    assert 1e-4 < float(jnp.max(jnp.abs(r))) < 0.05
