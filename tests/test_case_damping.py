"""The damping reference (physics.md 1c, issue 26): a passive damper acts
against the instrument's case, which rolls and pitches with the carrier, not
against the level frame. The difference is a forcing, -i c (omega_case - i v/R)
on the right of (17); a roll theta about the forward axis f gives -i c theta' f
and, well above the precession, the tilt d = (c/H0) theta f: 14 as per degree
of roll at the main job's optimum.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

ARCSEC = np.pi / (180 * 3600)
PERIOD = 10.0  # the roll's [s]
TS = jnp.linspace(0.0, 30.0, 31)
# Quadrature panels per 1 s save interval (783 rad/s nutation).
PANELS = 600


def _optimum(reference="case"):
    """The main job's nominal optimum (z_M 198.23 um, H0 3.134 kg m^2/s,
    c 0.0125 N m s)."""
    d = sj.GyroPendulum.floated_gyro_vertical(z_M=198.23e-6)
    return d.replace(H0=3.134, damping=0.0125, damping_reference=reference)


def _rolling(amplitude=1.0, lever=(0.0, 0.0, 0.0)):
    """A roll of `amplitude` deg and 10 s about the forward axis (North) at
    rest on a non-rotating Earth (no velocity term: the small-angle limit);
    with a zero lever arm A does not move, only the case turns."""
    still = sj.Earth(Omega=0.0)
    return sj.Composite(
        sj.AtRest(45.0, earth=still), (sj.Roll(amplitude, PERIOD, 0.0, lever),)
    )


def _steady(design, motion, amplitude):
    """The steady response of (17) to the case forcing -i c theta' f of a roll
    theta0 sin(W t) about f = North: theta' = theta0 W (e^{iWt} + e^{-iWt})/2,
    each sense through 1/(k + H0 W - A W^2 + i c W). Returns d(t), d'(t) and
    the amplitudes of the two senses."""
    k = float(sj.stiffness(design, motion.earth))
    A, H0, c = float(design.A), float(design.H0), float(design.damping)
    W, th0, f = 2 * np.pi / PERIOD, np.radians(amplitude), 1j

    def G(w):
        return 1 / (k + H0 * w - A * w**2 + 1j * c * w)

    ap = -1j * c * th0 * W * f / 2 * G(W)
    am = -1j * c * th0 * W * f / 2 * G(-W)

    def d(t):
        return ap * np.exp(1j * W * t) + am * np.exp(-1j * W * t)

    def d_dot(t):
        return 1j * W * (ap * np.exp(1j * W * t) - am * np.exp(-1j * W * t))

    return d, d_dot, (ap, am)


@pytest.fixture(scope="module")
def linear():
    @eqx.filter_jit
    def run(design, motion, d0, d0_dot):
        return sj.simulate_linear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            d0=d0,
            d0_dot=d0_dot,
        )

    return run


def test_the_case_turns_with_the_carrier():
    # The horizontal part of the body axes' rate is exactly the level
    # frame's, n x n' (so a course's turns and the Earth's rotation do not
    # drive a case-referenced damper); a roll adds theta' f, exactly.
    course = sj.Course(
        45.0, heading=30.0, speed=80.0, turns=(sj.Turn(10.0, 90.0, 3.0, 5.0),)
    )
    roll = sj.Roll(3.0, 8.0, 0.4, (0.0, 0.0, 10.0))
    pitch = sj.Pitch(1.0, 6.0, 0.2)
    ship = sj.Composite(course, (roll, pitch, sj.Heave(1.0, 9.0)))

    @jax.jit
    def rates(t):
        w = course.case_angular_velocity(t)
        n, v = course.n(t), course.velocity(t)
        ndot = (v - (v @ n) * n) / jnp.linalg.norm(course.position(t))
        level = jnp.cross(n, ndot)
        f = course.forward(t)
        left = jnp.cross(n, f)
        extra = ship.case_angular_velocity(t) - w
        lines = sj.harmonic_sum(
            ship.harmonic_case_rates(t),
            sj.harmonic_phasors(ship.harmonic_frequencies(), t),
        )
        return (
            w - (w @ n) * n - level,
            w @ n,
            extra - roll.rate(t) * f - pitch.rate(t) * left,
            extra - lines,
            jnp.linalg.norm(extra),
            jnp.linalg.norm(w),
        )

    for t, yaw in ((0.0, None), (20.0, -np.radians(3.0))):
        horizontal, w_up, roll_pitch, rest, size, w = rates(jnp.asarray(t))
        assert float(jnp.max(jnp.abs(horizontal))) < 1e-12 * float(w)
        assert float(jnp.max(jnp.abs(roll_pitch))) < 1e-15 * float(size)
        # A roll's and a pitch's rates are lines of the motion (FastGyro
        # propagates them exactly): nothing of them is left in the rest.
        assert float(jnp.max(jnp.abs(rest))) < 1e-15 * float(size)
        if yaw is not None:  # turning to starboard on the plateau
            w_earth = 7.292115e-5 * np.sin(np.radians(45.0))
            assert abs(float(w_up) - yaw) < 2 * w_earth
    # At rest: the Earth's rotation, the default formula's value too.
    rest = sj.AtRest(30.0)
    np.testing.assert_allclose(
        sj.AbstractMotion.case_angular_velocity(rest, 5.0),
        rest.case_angular_velocity(5.0),
        atol=1e-18,
    )


def test_a_roll_drives_a_case_damped_gyro_by_c_theta_over_H0():
    design, motion = _optimum(), _rolling()
    d, d_dot, (ap, am) = _steady(design, motion, 1.0)
    ts = np.asarray(TS)
    # Well above the precession (H0 W = 2 N m >> k = 4e-3 N m/rad): the tilt
    # is c theta/H0 along the roll axis, 14 as per degree of roll.
    per_degree = (abs(ap) + abs(am)) / ARCSEC
    c_over_H0 = float(design.damping / design.H0) * 3600  # as per degree
    assert abs(per_degree - 14.36) < 0.01 and abs(per_degree / c_over_H0 - 1) < 1e-4
    # Along the roll axis (North), in phase with the roll: d ~ (c/H0) theta f.
    quarter = PERIOD / 4
    np.testing.assert_allclose(
        d(quarter) / (1j * np.radians(1.0) * float(design.damping / design.H0)),
        1.0,
        atol=5e-3,
    )
    # The closed form of (17), from the steady start, against the formula
    # (simulate_linear and (8): the slow test below).
    cf = sj.linear_closed_form(
        design, motion, TS, d0=d(0.0), d0_dot=d_dot(0.0), panels=PANELS
    )
    err = float(np.max(np.abs(np.asarray(cf.d) - d(ts)))) / (abs(ap) + abs(am))
    assert err < 1e-8, err
    np.testing.assert_allclose(cf.case_term + cf.free_term, cf.d, atol=1e-20)


def test_case_damping_in_8_agrees_with_17_in_the_small_angle_limit(linear):
    # Slow: (17) with FastGyro against the formula, and (8) with the fast-gyro
    # solver on the rolling case, with no lever arm (the case forcing alone)
    # and a 10 m one (the ship's: the roll's accelerations too), both from
    # the steady start of the case forcing.
    design = _optimum()
    motion = _rolling()
    d, d_dot, (ap, am) = _steady(design, motion, 1.0)
    lin = linear(design, motion, jnp.asarray(d(0.0)), jnp.asarray(d_dot(0.0)))
    err = float(np.max(np.abs(np.asarray(lin.d) - d(np.asarray(TS)))))
    assert err < 1e-8 * (abs(ap) + abs(am)), err
    # FastGyro propagates the roll's rate line exactly: steps set by the
    # (absent) slow motion, not by the 10 s roll (1166 steps with the rate
    # as forcing, measured before the rate lines).
    assert int(lin.stats["num_steps"]) < 20

    @eqx.filter_jit
    def nonlinear(motion, d0, d0_dot):
        e0, edot0 = sj.nonlinear_initial_state(motion, 0.0, d0, d0_dot, 0.0)
        return sj.simulate_nonlinear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            e0=e0,
            edot0=edot0,
        )

    for lever in ((0.0, 0.0, 0.0), (0.0, 0.0, 10.0)):
        motion = _rolling(1.0, lever)
        d, d_dot, _ = _steady(design, motion, 1.0)
        d0, d0_dot = jnp.asarray(d(0.0)), jnp.asarray(d_dot(0.0))
        lin = linear(design, motion, d0, d0_dot)
        nl = nonlinear(motion, d0, d0_dot)
        scale = float(jnp.max(jnp.abs(lin.deviation)))
        err = float(jnp.max(jnp.abs(nl.deviation - lin.deviation))) / scale
        assert err < 1e-6, (lever, err)


def test_compare_models_carries_the_built_instrument():
    # Slow: the model comparison with every new source at once (a case
    # damper on the rolling ship's 10 m lever arm, erection through a 2 s
    # level lag, a 0.1 deg/h drift) on a non-rotating Earth: its four linear
    # models and (8) see the same instrument, so what (17) drops stays at
    # the small-angle level: with erection, second order in the apparent
    # vertical's tilt, |vdot_h|/g = 7 mrad on the lever arm (measured 1.5e-5
    # of the response).
    design = _optimum().replace(erection=3.134 / 120, level_lag=2.0)
    motion = _rolling(1.0, (0.0, 0.0, 10.0))
    drift = sj.GyroDrift.from_rate(0.1j, design.H0)
    ts = jnp.linspace(0.0, 20.0, 21)
    cmp = sj.compare_models(design, motion, ts, d0=0j, d0_dot=0j, drift=drift)
    s = cmp.summary()
    assert s["linear"] > 1e-6  # the drift's and the roll's response
    assert s["higher_order_rel"] < 1e-4 and s["heave_rel"] < 1e-4, s
    assert s["difference_rel"] < 1e-4, s
