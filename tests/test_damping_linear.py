"""Damping, erection and velocity correction (physics.md 1b) in the closed forms
and the linear model (17): the complex modes and their stability verdict, the
three forms of (17) against each other, the decay and growth a simulation
shows, the tuning with a corrector, and gradients with respect to the torques."""

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj

R, G = 6.371e6, 9.81
STILL = dict(R=R, g=G, Omega=0.0)


def slow_gyro(**torques):
    """A gyro of nutation ~30 rad/s, z_M 1.2 times its nu = 2 tuning, with
    the given torques."""
    g = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.12)
    return g.replace(z_M=1.2 * sj.tuning(g).z_M_nu2, **torques)


# Damped (nutation ~2 s, precession ~40 s), erected and 60 % corrected.
DAMPED = dict(damping=2e-3, erection=3e-3, velocity_correction=0.6)


class Circular(sj.AbstractMotion):
    """A fixed point of a non-rotating Earth, forced by a circularly polarised
    horizontal acceleration $a e^{iWt}$, given as the forcing of (17) itself
    (its own `horizontal`, so psi = 0 and no quadrature). Fields are arrays:
    one compilation for every W."""

    earth: sj.Earth
    W: jax.Array
    a: jax.Array

    def __init__(self, W, a=0.1):
        self.earth = sj.Earth(**STILL)
        self.W = jnp.asarray(W, dtype=float)
        self.a = jnp.asarray(a, dtype=float)

    def position(self, t):
        return jnp.array([0.0, 0.0, R]) + 0.0 * t

    def horizontal(self, t):
        ph = jax.lax.complex(jnp.cos(self.W * t), jnp.sin(self.W * t))
        z = jnp.zeros(())
        vdot = ph * jax.lax.complex(self.a, z)
        v = vdot / jax.lax.complex(z, self.W)
        return sj.HorizontalKinematics(v=v, vdot=vdot, psi=z, lat=z, lon=z, twist=z)


TIGHT = dict(
    solver=diffrax.Dopri8(),
    stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-16),
)


@eqx.filter_jit
def _linear(design, motion, ts, d0, d0_dot):
    """simulate_linear at `ts` from (d0, d0_dot), unstable designs allowed:
    one compilation shared by the tests of this file."""
    return sj.simulate_linear(
        design,
        motion,
        ts[0],
        ts[-1],
        saveat=diffrax.SaveAt(ts=ts),
        d0=d0,
        d0_dot=d0_dot,
        allow_unstable=True,
        max_steps=200_000,
        **TIGHT,
    )


def linear(design, motion, ts, d0=0j, d0_dot=0j):
    c = jnp.complex128
    return _linear(design, motion, ts, jnp.asarray(d0, c), jnp.asarray(d0_dot, c))


def _char(design, w, earth=None):
    k = float(sj.stiffness(design, earth))
    c, kappa = float(design.damping), float(design.erection)
    return float(design.A) * w**2 - (float(design.H0) + 1j * c) * w - (k - 1j * kappa)


# --------------------------------------------------------------------------
# Closed forms: complex modes, stability verdict, tuning
# --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "torques",
    [
        dict(damping=2e-3),
        dict(erection=3e-3),
        DAMPED,
        dict(damping=0.4, erection=1e-2),  # heavy: nutation overdamped-ish
    ],
)
def test_complex_roots_solve_the_characteristic_equation(torques):
    d = slow_gyro(**torques)
    md = sj.modes(d)
    for w in (complex(md.root_nutation), complex(md.root_precession)):
        scale = float(d.A) * abs(w) ** 2 + float(sj.stiffness(d)) + 1e-30
        assert abs(complex(_char(d, w))) < 1e-14 * scale
    # Vieta: w1 + w2 = (H0 + ic)/A, w1 w2 = -(k - i kappa)/A.
    w1, w2 = complex(md.root_nutation), complex(md.root_precession)
    s = (float(d.H0) + 1j * float(d.damping)) / float(d.A)
    assert abs(w1 + w2 - s) < 1e-13 * abs(s)
    p = -(float(sj.stiffness(d)) - 1j * float(d.erection)) / float(d.A)
    assert abs(w1 * w2 - p) < 1e-12 * abs(p)
    assert float(md.omega_nutation) == w1.real
    assert float(md.decay_time_nutation) == pytest.approx(1 / w1.imag, rel=1e-15)
    assert float(md.decay_time_precession) == pytest.approx(1 / w2.imag, rel=1e-15)


def test_first_order_decay_rates_and_fast_gyro_modes():
    # Im w1 = (c w1 - kappa)/(A (w1 - w2)), Im w2 = (kappa - c w2)/(A (w1 - w2))
    # to first order (module docstring of the closed forms).
    free = slow_gyro()
    m0 = sj.modes(free)
    w1, w2 = float(m0.omega_nutation), float(m0.omega_precession)
    c, kappa = 1e-6, 1e-6
    md = sj.modes(free.replace(damping=c, erection=kappa))
    A = float(free.A)
    assert float(md.root_nutation.imag) == pytest.approx(
        (c * w1 - kappa) / (A * (w1 - w2)), rel=1e-4
    )
    assert float(md.root_precession.imag) == pytest.approx(
        (kappa - c * w2) / (A * (w1 - w2)), rel=1e-4
    )
    fg = sj.fast_gyro_modes(slow_gyro(**DAMPED))
    ex = sj.modes(slow_gyro(**DAMPED))
    # Fast-gyro leading terms: c/A - kappa/H0 and kappa/H0 + c k/H0^2.
    np.testing.assert_allclose(
        float(fg.root_nutation.imag), float(ex.root_nutation.imag), rtol=2e-3
    )
    np.testing.assert_allclose(
        float(fg.root_precession.imag), float(ex.root_precession.imag), rtol=2e-3
    )


def test_undamped_modes_unchanged_and_neutral():
    d = slow_gyro()
    md = sj.modes(d)
    assert complex(md.root_nutation) == float(md.omega_nutation)
    assert complex(md.root_precession) == float(md.omega_precession)
    assert math.isinf(float(md.decay_time_nutation))
    assert math.isinf(float(md.decay_time_precession))
    assert bool(md.stable) and bool(md.nutation_stable)
    assert sj.modes(d).verdict().startswith("stable: the nutation is undamped")
    assert bool(sj.tuning(d).exact) and not bool(sj.tuning(slow_gyro(**DAMPED)).exact)


def test_erection_alone_makes_the_nutation_grow_and_the_threshold_is_exact():
    kappa = 3e-3
    d = slow_gyro(erection=kappa)
    md = sj.modes(d)
    assert not bool(md.stable)
    assert not bool(md.nutation_stable) and bool(md.precession_stable)
    # Growth at about kappa/H0 (fast gyro): e-folding 40 s for 3e-3/0.12.
    assert -float(md.decay_time_nutation) == pytest.approx(0.12 / kappa, rel=1e-3)
    words = md.verdict()
    assert "unstable" in words and "nutation GROWS" in words
    assert "kappa/omega_1" in words and "precession decays" in words
    # The damping threshold kappa/omega_1 is where the nutation root crosses
    # the real axis: just below it grows, just above it decays.
    thr = float(md.damping_threshold)
    w1 = float(sj.modes(slow_gyro()).omega_nutation)
    assert thr == pytest.approx(kappa / w1, rel=1e-15)
    below = sj.modes(d.replace(damping=thr * (1 - 1e-6)))
    above = sj.modes(d.replace(damping=thr * (1 + 1e-6)))
    assert not bool(below.nutation_stable) and bool(above.nutation_stable)
    assert bool(above.stable)
    # A top (k < 0, gyroscopically stable) loses its stability to damping.
    top = sj.GyroPendulum(2.0, 4e-3, 3e-3, -1e-6, 0.05)
    assert bool(sj.modes(top).stable)
    damped_top = sj.modes(top.replace(damping=1e-4))
    assert not bool(damped_top.precession_stable)
    assert "destroys the gyroscopic stability" in damped_top.verdict()


def test_simulate_linear_refuses_a_growing_design_by_name():
    d = slow_gyro(erection=3e-3)
    with pytest.raises(ValueError, match="not stable.*nutation GROWS"):
        sj.simulate_linear(d, sj.AtRest(45.0), 0.0, 1.0)
    with pytest.raises(ValueError, match="nutation GROWS"):
        sj.linear_closed_form(d, sj.AtRest(45.0), jnp.linspace(0.0, 1.0, 3))


def test_tuning_moves_with_the_corrector():
    base = sj.GyroPendulum(m=2.0, A=4e-3, C=3e-3, H0=0.12)
    # s = 1: the body pendulum's A/(mR) for any H0 (a double root of the cubic).
    tn = sj.tuning(base.replace(velocity_correction=1.0))
    assert float(tn.z_M_nu2) == pytest.approx(float(tn.z_M_body), rel=1e-7)
    # s = 0.5: the root of the corrected cubic, the corrected residual of (25)
    # vanishes there, and the paper's quadratic with (1 - s) h is close.
    half = base.replace(velocity_correction=0.5)
    tn = sj.tuning(half)
    z = float(tn.z_M_nu2)
    assert abs(float(sj.tuning_cubic(z, half))) < 1e-12 * float(
        sj.stiffness(half.replace(z_M=z)) * (2 * z * R) ** 2
    )
    res = float(sj.tuning_residual(half.replace(z_M=z), 2))
    assert abs(res) < 1e-10 * 2 * z
    assert float(tn.z_M_quadratic) == pytest.approx(z, rel=1e-3)
    assert float(tn.z_M_fast_gyro) == pytest.approx(
        math.sqrt(0.5) * float(sj.fast_gyro_tuning(half)), rel=1e-15
    )
    # ...and there the precession bracket of (24) vanishes: pole-zero cancellation.
    b1, b2 = sj.acceleration_brackets(half.replace(z_M=z))
    assert abs(complex(b2)) < 1e-10 * abs(complex(b1))
    # With damping the bracket does not vanish at that z_M: no exact tuning.
    _, b2d = sj.acceleration_brackets(half.replace(z_M=z, damping=1e-3))
    assert abs(complex(b2d)) > 1e-6 * abs(complex(b1))


def test_perfect_corrector_at_the_body_tuning_lifts_magnus_impossibility():
    # z_M = A/(mR), s = 1, no erection: G = 0 at every frequency, for a gyro
    # (H0 != 0), damped or not. With 1 % velocity error: (1 - s) H0/(RW).
    W = jnp.concatenate([-jnp.logspace(-5, 3, 40), jnp.logspace(-5, 3, 40)])
    for c in (0.0, 2e-3):
        g = sj.GyroPendulum(2.0, 4e-3, 3e-3, 4e-3 / (2.0 * R), 0.12, damping=c)
        tf = sj.transfer_function(g.replace(velocity_correction=1.0), W)
        assert float(jnp.max(jnp.abs(tf.total))) < 1e-19
        tf = sj.transfer_function(g.replace(velocity_correction=0.99), W)
        Wn, k = np.asarray(W), float(sj.stiffness(g))
        expected = (
            (1 - 0.99) * 0.12 / (R * Wn) / (k + 0.12 * Wn - 4e-3 * Wn**2 + 1j * c * Wn)
        )
        np.testing.assert_allclose(np.asarray(tf.total), expected, rtol=1e-12)


# --------------------------------------------------------------------------
# The three forms of (17) agree for a damped, erected, corrected design
# --------------------------------------------------------------------------


@pytest.mark.parametrize("W", [29.0, -0.05, 0.3, -1.5])
def test_diffrax_closed_form_and_frequency_response_agree(W):
    # From the steady state d = G a e^{iWt} every form must stay on it.
    d = slow_gyro(**DAMPED)
    motion = Circular(W)
    a = 0.1
    G_ = complex(sj.transfer_function(d, W, motion.earth).total)
    # The frequency response solves the complete (17) of physics.md 1b.
    k = float(sj.stiffness(d, motion.earth))
    c, kappa, s = 2e-3, 3e-3, 0.6
    lhs = (k - 1j * kappa + 0.12 * W - 4e-3 * W**2 + 1j * c * W) * G_
    rhs = float(d.m * d.z_M) - 4e-3 / R + (1 - s) * 0.12 / (R * W) - 1j * kappa / G
    assert abs(lhs - rhs) < 1e-13 * abs(rhs)
    ts = jnp.linspace(0.0, 20.0, 41)
    steady = G_ * a * np.exp(1j * W * np.asarray(ts))
    sol = linear(d, motion, ts, G_ * a, 1j * W * G_ * a)
    cf = sj.linear_closed_form(
        d,
        motion,
        ts,
        d0=jnp.asarray(G_ * a),
        d0_dot=jnp.asarray(1j * W * G_ * a),
        panels=16,
    )
    scale = np.max(np.abs(steady))
    assert np.max(np.abs(np.asarray(sol.d) - steady)) < 1e-9 * scale
    assert np.max(np.abs(np.asarray(cf.d) - steady)) < 1e-9 * scale
    # (24): free + velocity + acceleration terms are d, and the steady
    # velocity term is the velocity part of G.
    total = cf.free_term + cf.velocity_term + cf.acceleration_term
    assert float(jnp.max(jnp.abs(total - cf.d))) < 1e-12 * scale
    tf = sj.transfer_function(d, W, motion.earth)
    v_steady = complex(tf.velocity) * a * np.exp(1j * W * np.asarray(ts))
    np.testing.assert_allclose(np.asarray(cf.velocity_term), v_steady, rtol=1e-12)


def test_transients_agree_from_the_quasi_steady_start():
    # From the default start (velocity term, no free oscillation) both time
    # forms carry the same decaying nutation and precession the forcing
    # excites, and the free term is zero.
    d = slow_gyro(**DAMPED)
    motion = Circular(0.3)
    ts = jnp.linspace(0.0, 20.0, 41)
    d0, d0_dot = sj.quasi_steady_state(d, motion)
    vt = sj.velocity_term(d, motion.earth, motion.horizontal(0.0).v)
    assert complex(d0) == complex(vt)
    k = float(sj.stiffness(d, motion.earth))
    expected = 1j * 0.4 * 0.12 * complex(motion.horizontal(0.0).v) / (R * (k - 3e-3j))
    assert abs(complex(vt) - expected) < 1e-14 * abs(expected)
    sol = linear(d, motion, ts, d0, d0_dot)
    cf = sj.linear_closed_form(d, motion, ts, panels=16)
    scale = float(jnp.max(jnp.abs(cf.d)))
    assert float(jnp.max(jnp.abs(sol.d - cf.d))) < 1e-9 * scale
    assert float(jnp.max(jnp.abs(cf.free_term))) < 1e-15
    assert float(jnp.max(jnp.abs(sol.acceleration_term - cf.acceleration_term))) < (
        1e-8 * float(jnp.max(jnp.abs(cf.acceleration_term)))
    )


def test_velocity_measurement_error_in_time_and_frequency_domain():
    # A bias and one noise line: the closed form's measurement term is the
    # response to -i s (H0/R) dv, diffrax carries the same, and the line's
    # steady response is TransferFunction.measurement.
    d = slow_gyro(**DAMPED)
    motion = Circular(0.3, a=0.0)
    W_e, c_e = 0.7, 0.05 + 0.02j
    err = sj.VelocityMeasurementError(bias=0.2 - 0.1j, W=[W_e], c=[c_e])
    ts = jnp.linspace(0.0, 400.0, 101)
    cf = sj.linear_closed_form(d, motion, ts, panels=32, measurement_error=err)
    sol = sj.simulate_linear(
        d,
        motion,
        0.0,
        400.0,
        saveat=diffrax.SaveAt(ts=ts),
        measurement_error=err,
        **TIGHT,
    )
    scale = float(jnp.max(jnp.abs(cf.d)))
    assert scale > 1e-9
    assert float(jnp.max(jnp.abs(sol.d - cf.d))) < 1e-9 * scale
    np.testing.assert_allclose(
        np.asarray(cf.measurement_term), np.asarray(cf.d), rtol=0, atol=1e-12 * scale
    )
    # Long after the transients (precession decays in 40 s, e^-10 left): the bias's
    # steady response (W = 0) plus the line's.
    tf_line = complex(sj.transfer_function(d, W_e, motion.earth).measurement)
    tf_bias = complex(sj.transfer_function(d, 0.0, motion.earth).measurement)
    t_end = float(ts[-1])
    steady = tf_bias * (0.2 - 0.1j) + tf_line * c_e * np.exp(1j * W_e * t_end)
    assert abs(complex(cf.d[-1]) - steady) < 2e-4 * abs(steady)


# --------------------------------------------------------------------------
# Modes against the decay and growth a simulation shows
# --------------------------------------------------------------------------


def _log_rate(ts, d):
    """Slope of log|d| [1/s] (exact for one mode)."""
    return np.polyfit(np.asarray(ts), np.log(np.abs(np.asarray(d))), 1)[0]


@pytest.mark.parametrize(
    "torques, mode",
    [(DAMPED, "nutation"), (DAMPED, "precession"), (dict(erection=3e-3), "nutation")],
)
def test_decay_and_growth_seen_in_a_simulation_match_the_modes(torques, mode):
    # Free motion at rest on a non-rotating Earth (no forcing), started on one
    # mode, d = eps e^{iwt}: |d| changes at -Im w, growing for the nutation
    # under erection alone, as the verdict says.
    d = slow_gyro(**torques)
    motion = Circular(1.0, a=0.0)
    md = sj.modes(d, motion.earth)
    w = complex(md.root_nutation if mode == "nutation" else md.root_precession)
    t_end = 20.0 if mode == "nutation" else 200.0
    ts = jnp.linspace(0.0, t_end, 41)
    eps = 1e-3
    sol = linear(d, motion, ts, eps, 1j * w * eps)
    rate = _log_rate(ts, sol.d)
    assert rate == pytest.approx(-w.imag, rel=1e-8)
    tau = float(
        md.decay_time_nutation if mode == "nutation" else md.decay_time_precession
    )
    assert rate == pytest.approx(-1 / tau, rel=1e-8)
    growing = rate > 0
    ok = bool(md.nutation_stable if mode == "nutation" else md.precession_stable)
    assert growing == (not ok)


# --------------------------------------------------------------------------
# Gradients with respect to the torques
# --------------------------------------------------------------------------

FIELDS = ("damping", "erection", "velocity_correction")


def test_gradients_of_modes_and_frequency_response_match_finite_differences():
    d = slow_gyro(**DAMPED)
    earth = sj.Earth()

    def f(dsg):
        md = sj.modes(dsg, earth)
        G1 = sj.transfer_function(dsg, 29.0, earth).total
        G2 = sj.transfer_function(dsg, -0.002, earth).total
        return (
            md.root_nutation.imag
            + 1e3 * md.root_precession.imag
            + 1e8 * jnp.abs(G1) ** 2
            + 1e4 * jnp.abs(G2) ** 2
        )

    fj = jax.jit(f)
    g = jax.grad(f)(d)
    for field in FIELDS:
        x0 = float(getattr(d, field))
        assert_derivative_close(
            float(getattr(g, field)),
            lambda x, field=field: fj(d.replace(**{field: x})),
            x0,
            1e-2 * x0,
            rtol=1e-7,
        )
    # At zero damping and erection the derivatives are the true ones too (the
    # helpers are exact, not switched, at zero).
    free = slow_gyro()
    g0 = jax.grad(lambda dsg: sj.modes(dsg, earth).root_nutation.imag)(free)
    m0 = sj.modes(free, earth)
    w1, w2 = float(m0.omega_nutation), float(m0.omega_precession)
    A = float(free.A)
    assert float(g0.damping) == pytest.approx(w1 / (A * (w1 - w2)), rel=1e-12)
    assert float(g0.erection) == pytest.approx(-1 / (A * (w1 - w2)), rel=1e-12)


def test_gradient_through_the_closed_form():
    # |d(T)|^2 of the damped design driven at W from the quasi-steady start,
    # through (22) with complex modes (and its straight-through recursion),
    # against Ridders' differences.
    d = slow_gyro(**DAMPED)
    motion = Circular(0.3)
    ts = jnp.linspace(0.0, 10.0, 5)

    @eqx.filter_jit
    def metric(dsg):
        cf = sj.linear_closed_form(dsg, motion, ts, panels=16)
        return jnp.abs(cf.d[-1]) ** 2

    g = jax.grad(metric)(d)
    for field in FIELDS:
        x0 = float(getattr(d, field))
        assert_derivative_close(
            float(getattr(g, field)),
            lambda x, field=field: metric(d.replace(**{field: x})),
            x0,
            1e-2 * x0,
            rtol=1e-7,
        )
