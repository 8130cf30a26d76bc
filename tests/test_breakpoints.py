"""Manoeuvre kinks: one-sided ramp derivatives, breakpoints and the solvers
that step onto them."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj

_f = lambda t: jnp.asarray(t, dtype=float)


@pytest.fixture(scope="module")
def tie_scenario():
    # The turn's rate ramp ends exactly at t = 60 + 30 = 90 s.
    return sj.ship_scenario(speed_change_start=10.0, turn_start=60.0)


def test_heading_rate_at_the_end_of_a_ramp_is_one_sided(tie_scenario):
    course = tie_scenario.carrier
    rate = jax.jit(jax.grad(course.heading_at))
    # The plateau rate, 0.5 deg/s, exactly where the ramp ends and where the
    # roll-out starts (closed form: r(t) = r0 [S(x) - S(x - D/tau)]).
    for t in (90.0, 60.0 + 180.0):
        np.testing.assert_allclose(rate(_f(t)), np.deg2rad(0.5), rtol=1e-13)
    # Before the turn and after it: zero.
    for t in (60.0, 60.0 + 180.0 + 30.0):
        assert float(rate(_f(t))) == 0.0


def test_forward_rate_and_acceleration_at_a_tie_match_eager(tie_scenario):
    m = tie_scenario
    dfwd = lambda t: jax.jvp(m.carrier.forward, (t,), (jnp.ones_like(t),))[1]
    t = _f(90.0)
    np.testing.assert_allclose(jax.jit(dfwd)(t), dfwd(t), rtol=1e-12, atol=1e-18)
    # The forward vector's inertial rate at the plateau: the turn rate less
    # the Earth rate's vertical part (the turn is clockwise seen from above),
    # up to the transport rate V tan(lat)/R ~ 1.6e-6 rad/s (2e-4 relative).
    expected = np.deg2rad(0.5) - float(m.earth.Omega) * np.sin(np.deg2rad(45.0))
    assert abs(float(jnp.linalg.norm(dfwd(t))) / expected - 1) < 5e-4
    acc = jax.jit(lambda mm, s: mm.acceleration(s))
    a = acc(m, t)
    # The acceleration is C^1 in time: its mean over t -+ 1e-6 s equals its
    # value to O(1e-12 s^2 * jerk'); the bug was 0.06 m/s^2 off.
    mean = 0.5 * (acc(m, t - 1e-6) + acc(m, t + 1e-6))
    np.testing.assert_allclose(a, mean, rtol=0, atol=1e-10)


def test_smoothstep_pieces_unchanged_off_the_ties():
    # The where-based pieces equal the quintic and its integral in the interior.
    c = sj.Course(
        45.0,
        turns=(sj.Turn(0.0, 90.0, 0.5, 30.0),),
        speed_changes=(sj.SpeedChange(0.0, 2.0, 50.0),),
    )
    x = 0.3
    S = x**3 * (10 - 15 * x + 6 * x**2)
    np.testing.assert_allclose(c.speed_at(_f(15.0)), 10.0 + 2.0 * S, rtol=1e-15)
    S1 = x**4 * (2.5 - 3 * x + x**2)
    expected = np.deg2rad(0.5) * 30.0 * S1
    np.testing.assert_allclose(c.heading_at(_f(9.0)), expected, rtol=1e-14)


def test_motions_report_their_kinks():
    m = sj.ship_scenario()
    bps = np.sort(np.asarray(m.breakpoints()))
    # Speed change 600 -> 720 s; turn 1800 s, ramps 30 s, 90 deg at 0.5 deg/s.
    np.testing.assert_allclose(bps, [600.0, 720.0, 1800.0, 1830.0, 1980.0, 2010.0])
    assert sj.AtRest(45.0).breakpoints().shape == (0,)
    gc = sj.GreatCircleCourse(45.0, speed_changes=(sj.SpeedChange(5.0, 1.0, 10.0),))
    np.testing.assert_allclose(np.sort(np.asarray(gc.breakpoints())), [5.0, 15.0])


def _step_ends(controller, dt0, t1=10.0):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, args: jnp.ones_like(y)),
        diffrax.Heun(),
        0.0,
        t1,
        dt0,
        jnp.zeros(()),
        stepsize_controller=controller,
        saveat=diffrax.SaveAt(steps=True),
    )
    ts = np.asarray(sol.ts)
    return ts[np.isfinite(ts)]


def test_constant_steps_with_breakpoints_grid():
    c = sj.ConstantStepsWithBreakpoints(jnp.array([7.25, 3.5, 4.0, -1.0, 12.0]))
    ts = _step_ends(c, 1.0)
    # The 1 s grid, 3.5 and 7.25 inserted, 4.0 (on the grid) once, those
    # outside the span ignored.
    expected = np.sort(np.r_[np.arange(1.0, 11.0), 3.5, 7.25])
    np.testing.assert_allclose(ts, expected, rtol=0, atol=1e-12)
    # Without breakpoints: diffrax's own constant grid, bit for bit.
    ref = _step_ends(diffrax.ConstantStepSize(), 0.7)
    np.testing.assert_array_equal(
        _step_ends(sj.ConstantStepsWithBreakpoints(jnp.zeros((0,))), 0.7), ref
    )


def test_adaptive_controller_steps_onto_breakpoints():
    m = sj.Course(45.0, speed_changes=(sj.SpeedChange(2.3, 1.0, 4.1),))
    pid = diffrax.PIDController(rtol=1e-3, atol=1e-3)
    ts = _step_ends(sj.with_breakpoints(pid, m), None)
    for b in (2.3, 6.4):
        assert np.min(np.abs(ts - b)) < 1e-12
    # A motion without kinks keeps the controller itself.
    assert sj.with_breakpoints(pid, sj.AtRest(45.0)) is pid


def _tuned(omega):
    d = sj.GyroPendulum(2.0, 4e-3, 6e-3, 0.0, 4e-3 * omega)
    return d.replace(z_M=sj.tuning(d, sj.Earth()).z_M_nu2)


@pytest.fixture(scope="module")
def roll_in():
    # The documented ship scenario over its turn's roll-in (kinks at 1800 and
    # 1830 s), from a start 0.37 s off the whole seconds so that the kinks
    # fall inside the 1 s grid's intervals and are inserted; 125 rad/s.
    motion = sj.ship_scenario()
    d = _tuned(125.0)
    t0, t1 = 1790.37, 1840.37
    ts = jnp.linspace(t0, t1, 51)
    kw = dict(saveat=diffrax.SaveAt(ts=ts), max_steps=1_000_000)
    ref = sj.simulate_nonlinear(
        d,
        motion,
        t0,
        t1,
        solver=diffrax.Dopri8(),
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-12),
        **kw,
    ).e

    @jax.jit
    def fast(h):
        sol = sj.simulate_nonlinear(
            d,
            motion,
            t0,
            t1,
            solver=sj.FastGyro(),
            stepsize_controller=diffrax.ConstantStepSize(),
            dt0=h,
            **kw,
        )
        return jnp.max(jnp.linalg.norm(sol.e - ref, axis=-1))

    return fast


def test_fast_gyro_on_kinks_converges_monotonically(roll_in):
    fast = roll_in
    errs = [float(fast(jnp.asarray(h))) for h in (2.0, 1.0, 0.5, 0.25)]
    assert errs[1] <= 1e-8
    # Falls with the step, at about the method's order (4: x16 per halving;
    # at least x4 asked, below the reference's own 1e-11 floor excepted).
    for coarse, fine in zip(errs[:-1], errs[1:], strict=True):
        assert fine < coarse / 4 or fine < 1e-11
