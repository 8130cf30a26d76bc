"""Linear model (17): diffrax vs closed form (22)/(24) vs frequency response."""

import math
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj
from schuler_jax import (
    Course,
    LinearModelWarning,
    SpeedChange,
    Turn,
    linear_closed_form,
    quasi_steady_state,
    simulate_linear,
    stationary_band_variances,
    stationary_variance,
    transfer_function,
)

R, G = 6.371e6, 9.81


def slow_gyro(spin_factor=1.0, mistune=0.0):
    """A gyro with nutation ~30 rad/s (fast enough to be a gyro, slow enough
    for a tight explicit solve in a test), tuned at nu = 2 unless mistuned."""
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.12 * spin_factor)
    z = sj.tuning(g).z_M_nu2
    return g.replace(z_M=z * (1 + mistune))


@pytest.fixture(scope="module")
def manoeuvre():
    # 10 m/s, +5 m/s over 60 s at t = 30 s, 90 deg turn at 2 deg/s from t = 100 s
    # (done at t = 160 s).
    return Course(
        lat=45.0,
        heading=30.0,
        speed=10.0,
        speed_changes=(SpeedChange(30.0, 5.0, 60.0),),
        turns=(Turn(100.0, 90.0, rate=2.0, ramp=15.0),),
    )


# --- frequency domain ------------------------------------------------------


def test_transfer_function_solves_17():
    d = slow_gyro(mistune=0.3)
    W = jnp.array([-0.7, -1e-3, 2e-4, 0.05, 3.0, 55.0])
    tf = transfer_function(d, W)
    k = float(sj.stiffness(d))
    A, H0 = 4e-3, 0.12
    # Substituting d = G e^{iWt}, vdot = e^{iWt}, v = e^{iWt}/(iW) into (17):
    lhs = (k + H0 * W - A * W**2) * tf.total.real
    rhs = float(d.m * d.z_M) - A / R + H0 / (R * W)
    np.testing.assert_allclose(np.asarray(lhs.real), np.asarray(rhs), rtol=1e-12)
    np.testing.assert_allclose(
        np.asarray(tf.velocity.real + tf.acceleration.real),
        np.asarray(tf.total.real),
        rtol=1e-12,
    )
    np.testing.assert_allclose(
        np.asarray(tf.velocity.real), H0 / (R * k * np.asarray(W)), rtol=1e-14
    )
    # The acceleration part is finite at W = 0.
    assert np.isfinite(complex(transfer_function(d, 0.0).acceleration))


def test_tuned_body_pendulum_has_zero_transfer():
    bp = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3)
    bp = bp.replace(z_M=sj.body_pendulum_tuning(bp))
    W = jnp.logspace(-5, 3, 50)
    for tf in (transfer_function(bp, W), transfer_function(bp, -W)):
        assert float(jnp.max(jnp.abs(tf.total))) < 1e-19
        assert float(jnp.max(jnp.abs(tf.acceleration))) < 1e-19


def test_pole_zero_cancellation_at_tuning():
    tuned, mistuned = slow_gyro(), slow_gyro(mistune=1e-3)
    w2 = float(sj.modes(tuned).omega_precession)
    near = w2 * (1 + 1e-9)
    g_tuned = abs(complex(transfer_function(tuned, near).acceleration))
    g_mis = abs(
        complex(
            transfer_function(
                mistuned, float(sj.modes(mistuned).omega_precession) * (1 + 1e-9)
            ).acceleration
        )
    )
    assert g_mis > 1e4 * g_tuned


@pytest.mark.parametrize("band, spin_factor", [("roll", 20.0), ("vibration", 0.1)])
def test_stationary_variance_gradient_matches_finite_differences(band, spin_factor):
    from schuler_jax import MixedSpectrum, default_ship_spectrum

    full = default_ship_spectrum()
    # The model is undamped: a pole of G_acc inside a band makes its variance a
    # node-dependent spike. Each band is paired with a gyro whose nutation and
    # precession lie outside it (roll 0.3-62 rad/s; vibration 9.5-1e4 rad/s).
    sp = MixedSpectrum({band: full.bands[band]})
    base = slow_gyro(spin_factor=spin_factor, mistune=0.05)
    f = jax.jit(lambda d: stationary_variance(d, sp))
    g = jax.grad(f)(base)
    for field in ("z_M", "H0", "A", "C"):
        x0 = float(getattr(base, field))
        assert_derivative_close(
            float(getattr(g, field)),
            lambda x, field=field: f(base.replace(**{field: x})),
            x0,
            1e-3 * abs(x0),
        )
    bands = stationary_band_variances(base, sp)
    assert set(bands) == set(sp.bands)
    assert sum(float(v) for v in bands.values()) == pytest.approx(
        float(f(base)), rel=1e-14
    )
    # At the exact nu = 2 tuning the manoeuvre band's variance is a sharp
    # minimum (the pole-zero cancellation).
    tuned = slow_gyro(spin_factor=20.0)
    man = jax.jit(lambda d: stationary_band_variances(d, full)["manoeuvre"])
    z = float(tuned.z_M)
    v0 = float(man(tuned))
    for eps in (1e-7, -1e-7, 1e-5, -1e-5):
        assert float(man(tuned.replace(z_M=z * (1 + eps)))) > v0


# --- time domain vs closed form ----------------------------------------------


@pytest.fixture(scope="module")
def pair(manoeuvre):
    d = slow_gyro(spin_factor=0.5, mistune=0.2)
    ts = jnp.linspace(0.0, 200.0, 41)
    sol = simulate_linear(
        d,
        manoeuvre,
        0.0,
        200.0,
        saveat=diffrax.SaveAt(ts=ts),
        solver=diffrax.Dopri8(),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-16),
    )
    cf = linear_closed_form(d, manoeuvre, ts, panels=64)
    return d, sol, cf


def test_diffrax_agrees_with_closed_form(pair):
    _, sol, cf = pair
    assert sol.result == diffrax.RESULTS.successful
    scale = float(jnp.max(jnp.abs(sol.d)))
    assert float(jnp.max(jnp.abs(sol.d - cf.d))) < 1e-9 * scale
    # The acceleration-induced part, a small difference, agrees too.
    acc_scale = float(jnp.max(jnp.abs(cf.acceleration_term)))
    assert (
        float(jnp.max(jnp.abs(sol.acceleration_term - cf.acceleration_term)))
        < 1e-8 * acc_scale
    )


def test_decomposition_24_sums_to_22(pair):
    _, _, cf = pair
    total = cf.free_term + cf.velocity_term + cf.acceleration_term
    assert float(jnp.max(jnp.abs(total - cf.d))) < 1e-11 * float(jnp.max(jnp.abs(cf.d)))
    # Quasi-steady start: no free oscillation.
    assert float(jnp.max(jnp.abs(cf.free_term))) < 1e-15


def test_schuler_tuning_removes_precession_ringing():
    # A speed change on a great circle of a non-rotating Earth: after it ends
    # (t = 90 s) the horizontal acceleration is exactly zero, so whatever the
    # design does then is free ringing.
    earth = sj.Earth(Omega=0.0)
    motion = Course(
        lat=45.0,
        heading=30.0,
        speed=10.0,
        speed_changes=(SpeedChange(30.0, 5.0, 60.0),),
        earth=earth,
    )
    ts = jnp.linspace(0.0, 3000.0, 61)
    tuned_d = slow_gyro().replace()
    mis_d = slow_gyro(mistune=0.1)
    # Only the slow precession term is inspected: 32 panels per 50 s resolve
    # w2 (1e-3 rad/s) and the manoeuvre, not the 30 rad/s nutation.
    tuned = linear_closed_form(tuned_d, motion, ts, panels=32)
    mis = linear_closed_form(mis_d, motion, ts, panels=32)
    # Acceleration term 2 (precession) vanishes at the nu = 2 tuning.
    a2_mis = float(jnp.max(jnp.abs(mis.acceleration_term_2)))
    assert a2_mis > 1e-6
    assert float(jnp.max(jnp.abs(tuned.acceleration_term_2))) < 1e-12 * a2_mis
    # The mistuned design rings at its precession frequency after the
    # manoeuvre: a2(t + dt) = a2(t) exp(i w2 dt), with |w2| ~ k/H0 ~ 1.1 w_S.
    w2 = float(sj.modes(mis_d, earth).omega_precession)
    late = mis.acceleration_term_2[ts > 100.0]
    ratio = late[1:] / late[:-1]
    np.testing.assert_allclose(np.asarray(ratio), np.exp(1j * w2 * 50.0), rtol=1e-9)
    T_S = 2 * math.pi * math.sqrt(R / G)
    assert 2 * math.pi / abs(w2) == pytest.approx(T_S / 1.1, rel=1e-3)


def test_velocity_error_at_rest_45deg():
    d = slow_gyro(spin_factor=20.0)  # a real, fast gyro; (17) at rest is cheap
    at_rest = sj.AtRest(45.0)
    d0, d0_dot = quasi_steady_state(d, at_rest)
    k = float(sj.stiffness(d))
    v = 7.292115e-5 * R * math.cos(math.radians(45.0))
    assert abs(complex(d0)) == pytest.approx(float(d.H0) * v / (R * k), rel=1e-14)
    assert abs(complex(d0)) == pytest.approx(0.0416, abs=5e-5)
    # The velocity error points along n x v: north of an eastward v (+i).
    assert complex(at_rest.to_east_north(d0, 0.0)).imag > 0
    ts = jnp.linspace(0.0, 200.0, 5)
    cf = linear_closed_form(d, at_rest, ts)
    np.testing.assert_allclose(np.abs(np.asarray(cf.d)), abs(complex(d0)), rtol=1e-6)


def test_gradient_through_diffrax_matches_fd_and_frequency_domain():
    # Forcing: a circular acceleration of 0.1 m/s^2 at W; from the steady state
    # d = G a e^{iWt} the solution stays on it, so |d(T)| = |G(W)| a.
    W, a = 0.2, 0.1

    class Circular(sj.AbstractMotion):
        earth: sj.Earth

        def position(self, t):
            return jnp.array([0.0, 0.0, R]) + 0.0 * t

        def horizontal(self, t):
            from schuler_jax import HorizontalKinematics

            ph = jax.lax.complex(jnp.cos(W * t), jnp.sin(W * t))
            z = jnp.zeros(())
            return HorizontalKinematics(
                v=ph * (-1j * a / W), vdot=ph * a, psi=z, lat=z, lon=z, twist=z
            )

    motion = Circular(sj.Earth())

    def metric(dsg):
        G0 = transfer_function(dsg, W).total
        sol = simulate_linear(
            dsg,
            motion,
            0.0,
            20.0,
            d0=G0 * a,
            d0_dot=1j * W * G0 * a,
            solver=diffrax.Dopri8(),
            stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-16),
        )
        return jnp.abs(sol.d[-1])

    base = slow_gyro(mistune=0.3)
    m = jax.jit(metric)
    val = float(m(base))
    assert val == pytest.approx(
        abs(complex(transfer_function(base, W).total)) * a, rel=1e-9
    )
    g_td = jax.grad(m)(base)
    g_fd = jax.grad(lambda d: jnp.abs(transfer_function(d, W).total) * a)(base)
    for field in ("z_M", "H0", "A", "C"):
        x0 = float(getattr(base, field))
        # Central difference with a Richardson step: the solver's own noise
        # (rtol 1e-12) limits how small h can be.
        h = 1e-3 * abs(x0)

        def mm(x, field=field):
            return float(m(base.replace(**{field: x})))

        d1 = (mm(x0 + h) - mm(x0 - h)) / (2 * h)
        d2 = (mm(x0 + h / 2) - mm(x0 - h / 2)) / h
        fd = (4 * d2 - d1) / 3
        assert float(getattr(g_td, field)) == pytest.approx(fd, rel=1e-6), field
        assert float(getattr(g_td, field)) == pytest.approx(
            float(getattr(g_fd, field)), rel=1e-7
        ), field


# --- bad input ---------------------------------------------------------------


def test_unstable_design_is_refused():
    top = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, z_M=-1e-3, H0=0.0)
    with pytest.raises(Exception, match="not stable"):
        simulate_linear(top, sj.AtRest(45.0), 0.0, 1.0)


def test_out_of_range_warns_and_max_steps_fails():
    d = slow_gyro()
    with pytest.warns(LinearModelWarning, match="nonlinear model"):
        simulate_linear(d, sj.AtRest(45.0), 0.0, 1.0, d0=0.3 + 0j)
    fast = Course(lat=0.0, heading=90.0, speed=2000.0)  # |v| = 0.29 sqrt(gR)
    with pytest.warns(LinearModelWarning, match="sqrt"):
        simulate_linear(d, fast, 0.0, 1.0)
    # The former default (Tsit5) resolves the nutation: 10 steps fall short.
    # (The default FastGyro needs only a few at rest.)
    tsit = diffrax.Tsit5()
    with pytest.raises(Exception, match="max_steps"):
        simulate_linear(d, sj.AtRest(45.0), 0.0, 100.0, max_steps=10, solver=tsit)
    sol = simulate_linear(
        d, sj.AtRest(45.0), 0.0, 100.0, max_steps=10, throw=False, solver=tsit
    )
    assert sol.result != diffrax.RESULTS.successful
    assert bool(jnp.all(jnp.isnan(sol.d)))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ok = simulate_linear(d, sj.AtRest(45.0), 0.0, 1.0)
    assert bool(ok.within_linear_range)
    assert eqx.is_array(ok.d)


# The state is real; diffrax warns only because the motion carries the complex
# line amplitudes of the realisation.
@pytest.mark.filterwarnings("ignore:Complex dtype support in Diffrax")
def test_random_realisation_rms_matches_frequency_domain_variance():
    # A seeded realisation of the roll band drives (17) through diffrax from its
    # exact steady state; the time-mean square of the acceleration-induced part
    # (d minus the velocity term) is compared with the frequency-domain variance
    # within the realisation's statistical error. The gyro's nutation (0.15
    # rad/s) and precession lie outside the band (0.31-62 rad/s).
    from schuler_jax import (
        HorizontalKinematics,
        MixedSpectrum,
        default_ship_spectrum,
        realise_lines,
    )

    band = MixedSpectrum({"roll": default_ship_spectrum().bands["roll"]})
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=4e-3 * 0.15)
    d = g.replace(z_M=sj.tuning(g).z_M_nu2)
    lines = realise_lines(band, jax.random.PRNGKey(7), n_lines=48)

    class Forcing(sj.AbstractMotion):
        earth: sj.Earth
        lines: object

        def position(self, t):
            return jnp.array([R, 0.0, 0.0]) + 0.0 * t

        def horizontal(self, t):
            z = jnp.zeros(())
            return HorizontalKinematics(
                v=self.lines.velocity(t),
                vdot=self.lines.acceleration(t),
                psi=z,
                lat=z,
                lon=z,
                twist=z,
            )

    motion = Forcing(sj.Earth(), lines)
    G = transfer_function(d, lines.W)
    d0 = jnp.sum(G.total * lines.c)
    iW = jax.lax.complex(jnp.zeros_like(lines.W), lines.W)
    d0_dot = jnp.sum(iW * G.total * lines.c)
    T = 2000.0
    ts = jnp.linspace(0.0, T, 20001)
    sol = simulate_linear(
        d,
        motion,
        0.0,
        T,
        saveat=diffrax.SaveAt(ts=ts),
        d0=d0,
        d0_dot=d0_dot,
        stepsize_controller=diffrax.PIDController(rtol=1e-9, atol=1e-14),
    )
    acc = sol.d - sol.velocity_term
    ms_time = float(jnp.mean(jnp.abs(acc) ** 2))
    per_line = jnp.abs(G.acceleration) ** 2 * jnp.abs(lines.c) ** 2
    # The lines' own sum: equal up to cross terms of order 1/(dW T).
    assert ms_time == pytest.approx(float(jnp.sum(per_line)), rel=0.03)
    # The spectrum's integral: Gaussian amplitudes make sum |c|^2 fluctuate
    # with sd sqrt(sum (E|G c|^2)^2) around it.
    expected = float(stationary_band_variances(d, band)["roll"])
    sigma = float(jnp.sqrt(jnp.sum(per_line**2)))
    assert abs(ms_time - expected) < 4 * sigma + 0.03 * expected
    assert sigma < 0.5 * expected  # the comparison has teeth
