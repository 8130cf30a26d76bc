"""Erection as it is built (physics.md 1c, issue 26): per-axis (square)
saturation, smooth cut-offs in accelerations and turns, a first-order lag of
the levels and a start-up gain, in (8) and (17) (time domain), with their
gradients.

The instrument: the floated gyro vertical (H0 = 2.51 kg m^2/s, nutation
628 rad/s) velocity-corrected (s = 1) at z_M = A/(m R), so that the erection
is the only path of the accelerations (the pendulum's bracket is zero and
there is no velocity term), with H0/kappa = 120 s and its nutation damped in
0.5 s (c = A/0.5).
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj

LAT = 45.0
T_TURN = 1200.0  # the turn starts 10 erection times after the start [s]


def _instrument(**fields):
    base = sj.GyroPendulum.floated_gyro_vertical()
    ideal = dict(
        z_M=sj.body_pendulum_tuning(base),
        damping=base.A / 0.5,
        erection=base.H0 / 120,
        velocity_correction=1.0,
    )
    return base.replace(**{**ideal, **fields})


def _course(speed, turn):
    return sj.Course(
        LAT,
        heading=0.0,
        speed=speed,
        speed_changes=(sj.SpeedChange(0.0, 0.0, 1.0),),
        turns=(turn,),
    )


# The ship's 90 deg turn at 0.5 deg/s and 10 m/s, and the aircraft's 360 deg
# turn at 1 deg/s and 80 m/s: (speed [m/s], angle [deg], rate [deg/s],
# ramp [s]).
CARRIERS = {"ship": (10.0, 90.0, 0.5, 20.0), "aircraft": (80.0, 360.0, 1.0, 5.0)}
SPAN = 900.0  # simulated after the turn's start [s]
TS = jnp.linspace(T_TURN - 100.0, T_TURN + SPAN, 441)
# Cut-offs: the horizontal specific force above 0.04 m/s^2 (the Earth's
# centripetal 0.017 m/s^2 at rest at 45 deg stays below), the yaw rate above
# 0.1 deg/s; `inf` for none (the same pytree, one compile).
CUTOFFS = {
    "none": {},
    "acceleration": {"erection_cutoff_acceleration": 0.04},
    "turn rate": {"erection_cutoff_turn_rate": np.radians(0.1)},
}


def _with_cutoff(kind):
    fields = {
        "erection_cutoff_acceleration": jnp.inf,
        "erection_cutoff_turn_rate": jnp.inf,
        **CUTOFFS[kind],
    }
    return _instrument(**fields)


@pytest.fixture(scope="module")
def turn_linear():
    @eqx.filter_jit
    def run(design, motion):
        return sj.simulate_linear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            max_steps=100_000,
        )

    return run


def _turn_error(run, design, carrier):
    """The deviation the turn causes, against the same course without it
    (East + i North [rad]), from the same quasi-steady start."""
    speed, angle, rate, ramp = CARRIERS[carrier]
    turn = _course(speed, sj.Turn(T_TURN, angle, rate, ramp))
    straight = _course(speed, sj.Turn(T_TURN, 0.0, rate, ramp))
    return np.asarray(run(design, turn).deviation - run(design, straight).deviation)


@eqx.filter_jit
def _east_north_acceleration(motion, ts):
    """The inertial acceleration of A in East + i North [m/s^2] and the
    twist $w_z$ of those axes [rad/s] at `ts` (cheap: no quadrature), and the
    frame angle $\\psi$ at `ts[0]`."""

    def one(t):
        _, east, north = sj.local_axes(motion, t)
        a = motion.acceleration(t)
        return jax.lax.complex(a @ east, a @ north), motion.twist(t)

    a, w = jax.vmap(one)(ts)
    return a, w, motion.psi(ts[0])


def _transported(motion, grid):
    """The horizontal acceleration in the transported frame of (17) on
    `grid` (equal steps): East/North turned by $-\\psi$, with
    $\\psi(t) = \\psi(t_0) - \\int w_z$ by the trapezoidal rule (the twist is
    smooth: within 3e-10 rad of `psi` over the aircraft's run at the 0.125 s
    step), instead of `horizontal`'s quadrature per time."""
    a, w, psi0 = (np.asarray(x) for x in _east_north_acceleration(motion, grid))
    h = grid[1] - grid[0]
    psi = psi0 - np.concatenate([[0.0], np.cumsum(h * (w[1:] + w[:-1]) / 2)])
    return a * np.exp(-1j * psi)


def _chase(carrier, design):
    """An independent reference: (17) without its A d'' term (relative size
    A/(H0 tau) ~ 1e-5), a first-order equation
    (c - i H0) d' + (k - i kappa) d = (m z_M - A/R - i kappa/g) vdot, solved
    by RK4 on a 0.25 s grid with the course's vdot (transported frame): the
    gyro chasing the apparent vertical, which turns with the heading. Returns
    max |turn error| [rad]."""
    speed, angle, rate, ramp = CARRIERS[carrier]
    earth = sj.Earth()
    grid = np.arange(T_TURN - 100.0, T_TURN + SPAN + 1e-9, 0.125)
    # The turn's own acceleration, transported frame.
    u = _transported(_course(speed, sj.Turn(T_TURN, angle, rate, ramp)), grid)
    u = u - _transported(_course(speed, sj.Turn(T_TURN, 0.0, rate, ramp)), grid)
    A, H0, c = float(design.A), float(design.H0), float(design.damping)
    R, g = float(earth.R), float(earth.g)
    k, kappa = float(sj.stiffness(design, earth)), float(design.erection)
    pend = float(design.m * design.z_M) - A / R - 1j * kappa / g

    def rhs(d, f):
        return (pend * f - (k - 1j * kappa) * d) / (c - 1j * H0)

    d, ds = 0j, [0j]
    for j in range(0, len(grid) - 2, 2):  # step 0.25 s, midpoints on the grid
        f0, f1, f2 = u[j], u[j + 1], u[j + 2]
        h = grid[j + 2] - grid[j]
        k1 = rhs(d, f0)
        k2 = rhs(d + h / 2 * k1, f1)
        k3 = rhs(d + h / 2 * k2, f1)
        k4 = rhs(d + h * k3, f2)
        d = d + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ds.append(d)
    # |d| is the same in every horizontal frame.
    return float(np.max(np.abs(np.asarray(ds))))


def test_turn_error_and_what_a_cutoff_removes(turn_linear):
    # Without a cut-off the erection chases the apparent vertical, which
    # leans a/g into the turn AND turns with the heading: 6.2 mrad for the
    # ship, 76.7 mrad for the aircraft, as the independent first-order chase
    # says. physics.md's 6.9 and 135 mrad are the estimate
    # (a/g)(1 - exp(-T/tau)) that lets the apparent vertical stand still
    # (reproduced here), an overestimate by 11 % and 76 %; the rotating
    # target's steady lag is (a/g)/|1 + i r tau|.
    design = _with_cutoff("none")
    tau = float(design.H0 / design.erection)
    for carrier, quoted, measured in (
        ("ship", 6.9e-3, 6.2e-3),
        ("aircraft", 135e-3, 76.7e-3),
    ):
        speed, angle, rate, _ = CARRIERS[carrier]
        r = np.radians(rate)
        a_g = speed * r / 9.81
        estimate = a_g * (1 - np.exp(-np.radians(angle) / r / tau))
        np.testing.assert_allclose(estimate, quoted, rtol=5e-3)
        err = np.abs(_turn_error(turn_linear, design, carrier)).max()
        chase = _chase(carrier, design)
        assert abs(err / chase - 1) < 5e-4, (carrier, err, chase)  # 5e-5
        assert abs(err / measured - 1) < 1e-2, (carrier, err)
        for kind in ("acceleration", "turn rate"):
            cut = np.abs(_turn_error(turn_linear, _with_cutoff(kind), carrier)).max()
            # The cut-off removes at least 90 % (measured: 96.7 / 97.6 % on
            # the ship, 99.9 / 99.8 % on the aircraft).
            assert cut < 0.1 * err, (carrier, kind, cut / err)


def test_turn_error_in_8_agrees_with_17(turn_linear):
    # Slow: (8) with FastGyro on the same turns, with and without the
    # cut-offs. They agree to what (17) drops: O(|d|^2) of the aircraft's
    # 77 mrad (0.8 %), the speed term |v|^2/(gR).
    @eqx.filter_jit
    def nonlinear(design, motion):
        return sj.simulate_nonlinear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            max_steps=100_000,
        )

    for carrier in CARRIERS:
        for kind in CUTOFFS:
            design = _with_cutoff(kind)
            e17 = _turn_error(turn_linear, design, carrier)
            e8 = _turn_error(nonlinear, design, carrier)
            scale = np.abs(e17).max()
            tol = 1e-2 if (carrier, kind) == ("aircraft", "none") else 3e-3
            assert np.abs(e8 - e17).max() < tol * scale, (carrier, kind)


# --- the lag, the start-up gain and the square limit on a still Earth -------

STILL_TS = jnp.linspace(0.0, 400.0, 401)


def _still():
    return sj.AtRest(LAT, earth=sj.Earth(Omega=0.0))


def _built(level_lag=5.0, startup=None, axis_limit=jnp.inf):
    """The instrument with a level lag, a start-up mode and an axis limit
    (one pytree structure for every test below)."""
    H0 = sj.GyroPendulum.floated_gyro_vertical().H0
    gain, duration = (H0 / 120, 1.0) if startup is None else startup
    return _instrument(
        level_lag=level_lag,
        startup_erection=gain,
        startup_duration=duration,
        erection_axis_limit=axis_limit,
    )


@pytest.fixture(scope="module")
def still_linear():
    @eqx.filter_jit
    def run(design, d0):
        return sj.simulate_linear(
            design,
            _still(),
            0.0,
            STILL_TS[-1],
            saveat=diffrax.SaveAt(ts=STILL_TS),
            d0=d0,
            d0_dot=jnp.zeros_like(d0),
        )

    return run


def _lag_root(design, kappa):
    """The precession root l (d ~ e^{lt}) of (17) with the levels' lag:
    (A l^2 + (c - i H0) l + k)(1 + T_L l) = i kappa (a cubic)."""
    A, H0, c = float(design.A), float(design.H0), float(design.damping)
    k, T = float(sj.stiffness(design, sj.Earth(Omega=0.0))), float(design.level_lag)
    poly = np.polymul([A, c - 1j * H0, k], [T, 1.0])
    poly[-1] -= 1j * kappa
    roots = np.roots(poly)
    return roots[np.argmin(np.abs(roots))]


def _fitted_rate(ts, d, window):
    """The complex rate l of d ~ e^{lt} fitted over `window` [s]."""
    ts, d = np.asarray(ts), np.asarray(d)
    sel = (ts >= window[0]) & (ts <= window[1])
    re = np.polyfit(ts[sel], np.log(np.abs(d[sel])), 1)[0]
    im = np.polyfit(ts[sel], np.unwrap(np.angle(d[sel])), 1)[0]
    return complex(re, im)


def test_lag_and_startup_gain_move_the_precession_root(still_linear):
    # A tilt of 10 mrad decays at the precession root of the cubic with the
    # lag: -0.00871 1/s for T_L = 5 s (without the lag -kappa/H0 = -0.00833):
    # during a 200 s start-up at 2 kappa, then at the running gain.
    H0 = float(sj.GyroPendulum.floated_gyro_vertical().H0)
    kappa = H0 / 120
    design = _built(startup=(2 * kappa, 200.0))
    sol = still_linear(design, jnp.asarray(1e-2 + 0j))
    # Each window starts once the lag's own mode (-0.19 1/s) has gone and
    # keeps 2 widths of the switch (0.99 at 190 s, 0.01 at 210 s) away.
    for window, gain in (((80.0, 160.0), 2 * kappa), ((290.0, 400.0), kappa)):
        fitted = _fitted_rate(sol.ts, sol.d, window)
        root = _lag_root(design, gain)
        assert abs(fitted / root - 1) < 1e-6, (window, fitted, root)
    assert abs(_lag_root(design, kappa) / (-kappa / H0) - 1) > 0.04  # the lag's
    # The levels' reading is the filtered tilt: it lags d by T_L (the state
    # starts on the reading, d0).
    assert sol.level is not None
    np.testing.assert_allclose(complex(sol.level[0] * 1j), 1e-2)  # forward = North


def test_square_limit_saturates_each_axis(still_linear):
    # A tilt of 20 mrad along the diagonal of the case's axes (North-West:
    # forward North, left West), with each level clipped at 1 mrad: the
    # erection torque is kappa sqrt(2) delta_a (the square's corner), not the
    # circle's kappa delta_a, so the tilt shrinks at
    # |d'| = kappa sqrt(2) delta_a/|c - i H0| along the diagonal.
    delta = 1e-3
    design = _built(axis_limit=delta)
    d0 = 2e-2 * (-1 + 1j) / np.sqrt(2)
    sol = still_linear(design, jnp.asarray(d0))
    ts, d = np.asarray(sol.ts), np.asarray(sol.d)
    kappa, H0, c = float(design.erection), float(design.H0), float(design.damping)
    sel = (ts >= 20.0) & (ts <= 120.0)
    rate = np.polyfit(ts[sel], np.abs(d[sel]), 1)[0]
    expected = -kappa * np.sqrt(2) * delta / abs(c - 1j * H0)
    # The pendulum's k d (k = 1.8e-8 N m/rad) and the lag's delay are 1e-4.
    assert abs(rate / expected - 1) < 1e-3, (rate, expected)


def test_lag_and_square_limit_in_8_agree_with_17(still_linear):
    # Slow: (8) with FastGyro on the two still-Earth runs above.
    @eqx.filter_jit
    def nonlinear(design, d0):
        motion = _still()
        e0, edot0 = sj.nonlinear_initial_state(motion, 0.0, d0, 0j, 0.0)
        return sj.simulate_nonlinear(
            design,
            motion,
            0.0,
            STILL_TS[-1],
            saveat=diffrax.SaveAt(ts=STILL_TS),
            e0=e0,
            edot0=edot0,
        )

    H0 = float(sj.GyroPendulum.floated_gyro_vertical().H0)
    for design, d0 in (
        (_built(startup=(H0 / 30, 200.0)), 1e-2 + 0j),
        (_built(axis_limit=1e-3), 2e-2 * (-1 + 1j) / np.sqrt(2)),
    ):
        lin = still_linear(design, jnp.asarray(d0))
        nl = nonlinear(design, jnp.asarray(d0))
        # O(|d|^2) of a 10-20 mrad tilt.
        err = float(jnp.max(jnp.abs(nl.deviation - lin.deviation)))
        assert err < 1e-3 * abs(d0), err
        np.testing.assert_allclose(
            np.asarray(nl.level[:, 0]) + 1j * np.asarray(nl.level[:, 1]),
            np.asarray(lin.level),
            atol=1e-3 * abs(d0),
        )


# --- gradients through the cut-off and the lag --------------------------------


def test_gradient_through_the_lag_and_the_cutoff():
    # The cheap sibling of the next test: at rest on the rotating Earth at
    # 45 deg the horizontal specific force is the Earth's centripetal
    # 0.0169 m/s^2; an acceleration cut-off at 0.018 m/s^2 (a switch 25 %
    # wide) sits on its slope there (gate 0.75), so the decay of a 10 mrad
    # tilt through a 5 s level lag depends on both. Forward-mode derivatives
    # of the decay's mean square with respect to T_L and the threshold, at
    # constant steps (a smooth discrete map), against Ridders' extrapolation;
    # one compiled function gives the values and both tangents.
    ts = jnp.linspace(0.0, 60.0, 61)
    motion = sj.AtRest(LAT)

    def J(p):
        design = _built(level_lag=p[0]).replace(
            erection_cutoff_acceleration=p[1], erection_switch_width=0.25
        )
        sol = sj.simulate_linear(
            design,
            motion,
            0.0,
            ts[-1],
            saveat=diffrax.SaveAt(ts=ts),
            d0=jnp.asarray(1e-2 + 0j),
            d0_dot=jnp.asarray(0j),
            stepsize_controller=diffrax.ConstantStepSize(),
            dt0=0.5,
            adjoint=diffrax.ForwardMode(),
        )
        return jnp.mean(jnp.abs(sol.d) ** 2)

    @jax.jit
    def value_and_tangents(p):
        values, tangents = jax.vmap(lambda u: jax.jvp(J, (p,), (u,)))(jnp.eye(2))
        return values[0], tangents

    p0 = np.array([5.0, 0.018])
    J0, (dT, dx) = value_and_tangents(jnp.asarray(p0))

    def along(i):
        return lambda x: value_and_tangents(jnp.asarray(p0).at[i].set(x))[0]

    # Both matter: relative sensitivities d ln J/d ln p above 1e-3.
    assert abs(float(dT)) * p0[0] > 1e-3 * float(J0)
    assert abs(float(dx)) * p0[1] > 1e-3 * float(J0)
    assert_derivative_close(dT, along(0), p0[0], 0.5, rtol=1e-6)
    assert_derivative_close(dx, along(1), p0[1], 0.001, rtol=1e-6)


def test_gradients_through_the_cutoff_and_the_lag():
    # Slow: the time objective of a 60 deg aircraft turn at 3 deg/s (centripetal
    # 4.2 m/s^2, 20 s ramps) whose specific force crosses the cut-off's
    # threshold (1 m/s^2, a switch 25 % wide) in the ramps, with a 2 s level
    # lag, against the straight course, at constant steps (a smooth discrete
    # map): dJ/d(the threshold) and dJ/d(T_L) against Ridders' extrapolation.
    H0 = float(sj.GyroPendulum.floated_gyro_vertical().H0)

    def course(angle):
        return sj.Course(
            LAT,
            speed=80.0,
            speed_changes=(sj.SpeedChange(0.0, 0.0, 1.0),),
            turns=(sj.Turn(5.0, angle, 3.0, 20.0),),
        )

    scenario = sj.TimeScenario(course(60.0), (0.0, 40.0), n=81, reference=course(0.0))
    obj = sj.TimeObjective({"turn": scenario}, dt=0.25, gradient="reverse")
    base = _instrument(
        erection=H0 / 20,
        erection_cutoff_acceleration=1.0,
        erection_switch_width=0.25,
        level_lag=2.0,
    )

    @jax.jit
    def J(x, T):
        return obj(
            eqx.tree_at(
                lambda d: (d.erection_cutoff_acceleration, d.level_lag), base, (x, T)
            )
        )

    grad = jax.jit(jax.grad(J, argnums=(0, 1)))
    x0, T0 = jnp.asarray(1.0), jnp.asarray(2.0)
    gx, gT = grad(x0, T0)
    # Both matter: the threshold sets when the erection stops chasing.
    assert abs(float(gx)) * 0.1 > 1e-3 * float(J(x0, T0))
    assert abs(float(gT)) * 0.2 > 1e-3 * float(J(x0, T0))
    assert_derivative_close(gx, lambda x: J(x, T0), 1.0, 0.05, rtol=1e-5)
    assert_derivative_close(gT, lambda T: J(x0, T), 2.0, 0.2, rtol=1e-5)


# --- validation ---------------------------------------------------------------


@pytest.mark.parametrize(
    "field, bad, words",
    [
        ("erection_axis_limit", 0.0, r"> 0 rad, or inf"),
        ("erection_axis_limit", np.nan, r"> 0 rad, or inf"),
        ("erection_cutoff_acceleration", -1.0, r"> 0 m/s\^2, or inf"),
        ("erection_cutoff_turn_rate", 0.0, r"> 0 rad/s, or inf"),
        ("level_lag", 0.0, r"> 0 s"),
        ("level_lag", np.inf, r"> 0 s"),
        ("erection_switch_width", 0.0, r"in \(0, 1\]"),
        ("erection_switch_width", 1.5, r"in \(0, 1\]"),
    ],
)
def test_bad_values_of_the_built_fields_are_refused(field, bad, words):
    with pytest.raises(ValueError, match=rf"`{field}` must be finite and {words}"):
        _instrument(**{field: bad})


def test_bad_start_up_and_reference_are_refused():
    with pytest.raises(ValueError, match=r"`startup_erection` must be finite and >= 0"):
        _instrument(startup_erection=-1.0, startup_duration=10.0)
    with pytest.raises(
        ValueError, match=r"`startup_duration` must be finite and > 0 s"
    ):
        _instrument(startup_erection=1.0, startup_duration=0.0)
    with pytest.raises(ValueError, match="`startup_erection` and `startup_duration`"):
        _instrument(startup_erection=1.0)
    with pytest.raises(ValueError, match=r"`damping_reference` must be one of"):
        _instrument(damping_reference="fluid")
    with pytest.raises(ValueError, match=r"`axes` must be one of"):
        sj.GyroDrift(1e-6, axes="inertial")
    with pytest.raises(ValueError, match=r"`bias` must be finite"):
        sj.GyroDrift(complex(np.nan, 0.0))
    # Traced values are checked at run time, as every other field.
    make = jax.jit(lambda T: _instrument(level_lag=T).level_lag)
    assert float(make(2.0)) == 2.0
    with pytest.raises(Exception, match="`level_lag` must be finite and > 0 s"):
        make(-2.0).block_until_ready()
    # The defaults are the ideal instrument: nothing built, nothing to trace.
    ideal = _instrument()
    assert not ideal.has_erection_logic and ideal.damping_reference == "level"
    assert all(
        getattr(ideal, f) is None
        for f in ("erection_axis_limit", "level_lag", "startup_erection")
    )
    assert ideal.replace().erection_switch_width == 0.05


def test_the_closed_form_says_what_it_leaves_out():
    design = _instrument(level_lag=2.0, erection_cutoff_acceleration=0.5)
    # The warning comes before the computation: tracing is enough.
    with pytest.warns(sj.LinearModelWarning, match="level_lag"):
        jax.eval_shape(
            lambda: sj.linear_closed_form(
                design, _still(), jnp.linspace(0.0, 1.0, 3), panels=4
            )
        )


def test_designs_with_a_lag_batch_under_vmap(still_linear):
    # The lag's time constant is a traced leaf: a batch of designs in one
    # vmapped simulation equals the runs one by one.
    lags = jnp.array([1.0, 5.0])
    designs = jax.vmap(lambda T: _built(level_lag=T))(lags)
    d0 = jnp.asarray(1e-2 + 0j)
    batch = eqx.filter_vmap(lambda d: still_linear(d, d0).d)(designs)
    for i, T in enumerate(lags):
        one = still_linear(_built(level_lag=T), d0).d
        np.testing.assert_allclose(batch[i], one, rtol=1e-12, atol=1e-16)
