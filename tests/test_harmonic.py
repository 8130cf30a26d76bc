"""Harmonic forcing integrated exactly (issue 16): `FastGyro` carries the
motion's harmonic lines (a machinery vibration) as oscillators inside its
exactly propagated linear part, so that its step is set by the slow
dynamics, not by the line: accuracy against a tight Dopri8 reference at steps
of 25-50 vibration periods, monotone convergence (no resonant steps), the same
step at 30-450 rad/s, gradients, and nothing changed without lines."""

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from _finite_differences import assert_derivative_close
from jaxtyping import Array

import schuler_jax as sj


class _ShakenRest(sj.AbstractEarthFixedMotion):
    """A at rest on the rotating Earth, shaken along fixed local directions:
    $p(t) = R n_0 + \\sum_k b_k (a_k/\\omega_k^2) \\sin(\\omega_k t + \\phi_k)$
    (Earth-fixed), with its lines in closed form: a user's own motion that
    reports its harmonic lines (`harmonic_frequencies`, `harmonic_kinematics`)."""

    lat_deg: Array
    displacement: Array  # (k, 3) Earth-fixed amplitude vectors [m]
    omega: Array  # (k,) [rad/s]
    phase: Array  # (k,) [rad]
    earth: sj.Earth

    def __init__(self, lat, enu, accel, freq, phase):
        self.lat_deg = jnp.asarray(lat, dtype=float)
        self.earth = sj.Earth()
        lat_r = jnp.deg2rad(self.lat_deg)
        n0 = sj.geocentric_unit(lat_r, jnp.zeros(()))
        e0, u0 = sj.carrier.east_north(jnp.zeros(()), lat_r)
        axes = jnp.stack([e0, u0, n0])  # rows: east, north, up
        self.omega = 2 * jnp.pi * jnp.asarray(freq, dtype=float)
        enu = jnp.asarray(enu, dtype=float)
        enu = enu / jnp.linalg.norm(enu, axis=-1, keepdims=True)
        amp = jnp.asarray(accel, dtype=float) / self.omega**2
        self.displacement = (enu @ axes) * amp[:, None]
        self.phase = jnp.asarray(phase, dtype=float)

    def _fixed(self, t):
        lat = jnp.deg2rad(self.lat_deg)
        n0 = sj.geocentric_unit(lat, jnp.zeros(()))
        ph = self.omega * t + self.phase
        s, c = jnp.sin(ph), jnp.cos(ph)
        b = self.displacement
        p = self.earth.R * n0 + s @ b
        pd = (self.omega * c) @ b
        pdd = -(self.omega**2 * s) @ b
        return p, pd, pdd

    def harmonic_frequencies(self):
        return self.omega

    def harmonic_kinematics(self, t):
        t = jnp.asarray(t, dtype=float)
        b, w = self.displacement, self.omega[:, None]
        p0 = b * jnp.sin(self.phase)[:, None]
        p1 = b * jnp.cos(self.phase)[:, None]
        z = jnp.broadcast_to(self.earth.Omega * jnp.array([0.0, 0.0, 1.0]), b.shape)
        cr = lambda x: jnp.cross(z, x)
        rot = jax.vmap(lambda x: sj.carrier.rot_z(self.earth.Omega * t, x))
        V = jnp.stack([rot(w * p1 + cr(p0)), rot(-w * p0 + cr(p1))], axis=1)
        A = jnp.stack(
            [
                rot(-(w**2) * p0 + 2 * w * cr(p1) + cr(cr(p0))),
                rot(-(w**2) * p1 - 2 * w * cr(p0) + cr(cr(p1))),
            ],
            axis=1,
        )
        return V, A


def _gyro(omega, m=2.0, A=4e-3, C=6e-3):
    """A Schuler-tuned (exact nu = 2 root of (25)) gyro of nutation ~ omega."""
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, sj.Earth()).z_M_nu2)


# Two lines of 0.1 m/s^2: 50 Hz vertical, 50 sqrt(2) Hz (incommensurate)
# oblique (east and up), at 45 deg N.
_F2 = 50.0 * np.sqrt(2.0)


def _two_lines(f=50.0, accel=0.1):
    f, accel = jnp.asarray(f, dtype=float), jnp.asarray(accel, dtype=float)
    return _ShakenRest(
        45.0,
        jnp.array([[0.0, 0.0, 1.0], [0.6, 0.0, 0.8]]),
        jnp.stack([accel, accel]),
        jnp.stack([f, f * np.sqrt(2.0)]),
        jnp.array([0.3, 1.0]),
    )


T1 = 6.0
SAVES = jnp.linspace(0.0, T1, 13)


@eqx.filter_jit
def _reference(design, motion):
    sol = sj.simulate_nonlinear(
        design,
        motion,
        0.0,
        T1,
        solver=dfx.Dopri8(),
        stepsize_controller=dfx.PIDController(rtol=1e-12, atol=1e-12),
        saveat=dfx.SaveAt(ts=SAVES),
        max_steps=1_000_000,
    )
    return sol.e


@eqx.filter_jit
def _fast(design, motion, h, solver=sj.FastGyro()):
    sol = sj.simulate_nonlinear(
        design,
        motion,
        0.0,
        T1,
        solver=solver,
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=h,
        saveat=dfx.SaveAt(ts=SAVES),
    )
    return sol.e, sol.stats["num_steps"]


def _err(e, ref):
    return float(jnp.max(jnp.linalg.norm(e - ref, axis=-1)))


def test_user_motion_lines_reassemble_its_kinematics():
    # The contract of `harmonic_kinematics`: the lines at their phasors plus
    # a slow rest give the motion's kinematics; here the rest is exactly
    # `AtRest`'s.
    m, rest = _two_lines(), sj.AtRest(45.0)
    field = sj.GyroField(_gyro(125.0), m)

    @jax.jit
    def parts(t):
        u = sj.harmonic_phasors(m.harmonic_frequencies(), t)
        V, A = m.harmonic_kinematics(t)
        whole = field.with_harmonics(field.harmonic_kinematics(t), u)
        return (
            m.velocity(t) - sj.harmonic_sum(V, u) - rest.velocity(t),
            m.acceleration(t) - sj.harmonic_sum(A, u) - rest.acceleration(t),
            whole - field.kinematics(t),
        )

    for t in (0.0, 0.0123, 3.7):
        dv, da, dk = parts(jnp.asarray(t))
        assert float(jnp.max(jnp.abs(dv))) < 1e-12  # of 3e-4 m/s
        assert float(jnp.max(jnp.abs(da))) < 1e-12  # of 0.1 m/s^2
        assert float(jnp.max(jnp.abs(dk))) < 1e-12


def test_composite_carries_the_vibration_and_heave_lines():
    # `Composite` maps the lines of a `Vibration` and a `Heave` through the
    # carrier's turning axes; what it leaves in the rest is the kinematics
    # without them, to the first order in offset / R: 2e-7 m/s^2 of a 1 m/s^2
    # heave line (the heave lengthens the roll's arc by h/R; slow, and 1e-13
    # without the roll) and 4e-9 m/s^2 of the 0.1 m/s^2 vibration lines.
    ship = sj.ship_scenario()
    amp = 0.1 / (2 * np.pi * jnp.array([50.0, 37.3])) ** 2
    vib = sj.Vibration(
        jnp.array([[0.0, 0.0, 1.0], [0.5, -0.3, 0.0]]) * amp[:, None],
        jnp.array([50.0, 37.3]),
        jnp.array([0.3, 1.1]),
    )
    heave = sj.Heave(1.5, 8.0, 0.4)
    m = sj.Composite(ship.carrier, ship.perturbations + (vib, heave))
    # The ship's 10 s roll: its first ROTATION_HARMONICS harmonics (one sine).
    roll_lines = 2 * np.pi / 10.0 * np.arange(1, 7)
    np.testing.assert_allclose(ship.harmonic_frequencies(), roll_lines, rtol=1e-15)
    np.testing.assert_allclose(
        m.harmonic_frequencies(),
        np.concatenate([roll_lines, 2 * np.pi * np.array([50.0, 37.3, 1 / 8.0])]),
        rtol=1e-15,
    )
    for motion in (sj.AtRest(45.0), ship.carrier):
        assert motion.harmonic_frequencies().shape == (0,)

    def lines(motion, t):
        u = sj.harmonic_phasors(motion.harmonic_frequencies(), t)
        V, A = motion.harmonic_kinematics(t)
        return sj.harmonic_sum(V, u), sj.harmonic_sum(A, u)

    @jax.jit
    def rest(t):
        (Vm, Am), (Vs, As) = lines(m, t), lines(ship, t)
        return (
            (m.velocity(t) - Vm) - (ship.velocity(t) - Vs),
            (m.acceleration(t) - Am) - (ship.acceleration(t) - As),
            jnp.linalg.norm(Am - As),
        )

    # Before the manoeuvres, and in the turn's roll-in (1800-1830 s).
    for t in (0.0123, 1.9, 1815.37):
        dv, da, line = rest(jnp.asarray(t))
        assert float(line) > 0.01
        assert float(jnp.max(jnp.abs(dv))) < 1e-7
        assert float(jnp.max(jnp.abs(da))) < 5e-7


def test_fast_gyro_with_two_lines_converges_monotonically():
    # 125 rad/s at rest with the two lines, steps of 125 down to 12.5 periods
    # of the 50 Hz line: at 0.5 s within 1e-8 rad of Dopri8 (the lines'
    # response is ~4e-9 rad), and falling with the step at every halving (no
    # resonant steps: each of these steps holds a whole number of 50 Hz
    # periods, where the forcing treated as a polynomial was worst).
    d, m = _gyro(125.0), _two_lines()
    ref = _reference(d, m)
    errs = [_err(_fast(d, m, jnp.asarray(h))[0], ref) for h in (1.0, 0.5, 0.25, 0.125)]
    assert errs[1] <= 1e-8, errs
    for coarse, fine in zip(errs[:-1], errs[1:], strict=True):
        assert fine < coarse or fine < 1e-11, errs
    # Without the lines in the linear part, the same solver is off by far
    # more than the response itself at a step off the lines' periods.
    old = _fast(d, m, jnp.asarray(0.37), sj.FastGyro(harmonic=False))[0]
    assert _err(old, ref) > 1e-7


def test_one_step_for_every_nutation_rate():
    # The same 0.5 s step at 30, 125 and 450 rad/s (15x the nutation rate,
    # the same cost), batched over the designs with `vmap`: within 1e-8 rad
    # of each rate's Dopri8 reference.
    designs = [_gyro(w) for w in (30.0, 125.0, 450.0)]
    m = _two_lines()
    batch = jax.tree.map(lambda *x: jnp.stack(x), *designs)
    es, steps = eqx.filter_vmap(_fast, in_axes=(0, None, None))(
        batch, m, jnp.asarray(0.5)
    )
    assert np.all(np.asarray(steps) == 12)
    for i, d in enumerate(designs):
        assert _err(es[i], _reference(d, m)) <= 1e-8
    # vmap changes nothing: the 125 rad/s member equals the unbatched run.
    one = _fast(designs[1], m, jnp.asarray(0.5))[0]
    np.testing.assert_allclose(es[1], one, rtol=0, atol=1e-14)


def test_gradients_through_the_lines_match_finite_differences():
    # d/df and d/da of the east component of the axis after 5 s (ten 0.5 s
    # steps) of a 1 m/s^2 two-line vibration at frequency f, through the
    # oscillators (their frequency sits in the Jacobian, their phase in the
    # initial phasors), against Ridders' extrapolated central differences.
    d = _gyro(125.0)

    @jax.jit
    def east(f, a):
        sol = sj.simulate_nonlinear(
            d,
            _two_lines(f, a),
            0.0,
            5.0,
            solver=sj.FastGyro(),
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=0.5,
            saveat=dfx.SaveAt(t1=True),
        )
        return jnp.dot(sol.e[-1], sol.east[-1])

    f0, a0 = 50.0, 1.0
    gf, ga = jax.jit(jax.grad(east, argnums=(0, 1)))(jnp.asarray(f0), jnp.asarray(a0))
    assert_derivative_close(
        gf, lambda f: east(jnp.asarray(f), jnp.asarray(a0)), f0, h=1e-2, levels=8
    )
    assert_derivative_close(
        ga, lambda a: east(jnp.asarray(f0), jnp.asarray(a)), a0, h=0.1, levels=8
    )


def test_without_lines_nothing_changes():
    # A motion that reports no lines takes the former path, bit for bit.
    d, m = _gyro(125.0), sj.AtRest(45.0)

    def run(solver):
        sol = sj.simulate_nonlinear(
            d,
            m,
            0.0,
            10.0,
            solver=solver,
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=1.0,
            saveat=dfx.SaveAt(ts=jnp.linspace(0.0, 10.0, 7)),
        )
        return sol.e, sol.H

    for new, old in zip(
        run(sj.FastGyro()), run(sj.FastGyro(harmonic=False)), strict=True
    ):
        np.testing.assert_array_equal(new, old)


def test_linear_model_propagates_the_lines_exactly():
    # (17) with FastGyro(project=False): the lines' horizontal acceleration
    # (here of the oblique line) is carried by oscillators as in (8); against
    # a tight Dopri8 solve of (17), the same 0.5 s step that misses by 1.7e-6
    # rad without them is within 1e-9 (3e-11) of the 1.6e-8 rad response.
    d, m = _gyro(125.0), _two_lines()
    kw = dict(saveat=dfx.SaveAt(ts=SAVES), max_steps=1_000_000)
    ref = sj.simulate_linear(
        d,
        m,
        0.0,
        T1,
        solver=dfx.Dopri8(),
        stepsize_controller=dfx.PIDController(rtol=1e-12, atol=1e-14),
        **kw,
    ).d

    @eqx.filter_jit
    def err(h, solver):
        sol = sj.simulate_linear(
            d,
            m,
            0.0,
            T1,
            solver=solver,
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=h,
            **kw,
        )
        return jnp.max(jnp.abs(sol.d - ref))

    errs = [float(err(jnp.asarray(h), sj.FastGyro(project=False))) for h in (1.0, 0.5)]
    assert errs[1] < errs[0] and errs[1] <= 1e-9, errs
    old = float(err(jnp.asarray(0.5), sj.FastGyro(project=False, harmonic=False)))
    assert old > 1e-7
