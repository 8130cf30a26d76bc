"""Nonlinear model (8) and the fast-gyro solver: exact solutions, modes (18),
invariants, agreement with a tight generic reference, convergence order,
gradients and failure reporting."""

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close

import schuler_jax as sj
from schuler_jax import FastGyro, NonlinearResults, geocentric_unit, simulate_nonlinear

N_SAVE = 401


class _Manoeuvre(sj.AbstractMotion):
    """A violent but smooth manoeuvre on the sphere |R| = R (analytic position):
    a planar track (speed-up, 90 deg blended turn, 3 s lateral shaking of
    several g) carried onto the sphere by the gnomonic map, on the rotating
    Earth."""

    earth: sj.Earth
    shake: float = 5.0  # [m] amplitude of the 3 s lateral oscillation: 2.2 g

    def position(self, t):
        t = jnp.asarray(t, dtype=float)
        E = self.earth
        n0 = geocentric_unit(jnp.deg2rad(45.0), jnp.zeros(()))
        east0 = jnp.array([0.0, 1.0, 0.0])
        north0 = jnp.cross(n0, east0)
        s = 20.0 * t + 30.0 * 10.0 * jnp.logaddexp(0.0, (t - 20.0) / 10.0)
        sig = 0.5 * (1 + jnp.tanh((t - 40.0) / 8.0))
        s40 = 20.0 * 40.0 + 300.0 * jnp.logaddexp(0.0, 2.0)
        x = (1 - sig) * s + sig * s40 + self.shake * jnp.sin(2 * jnp.pi * t / 3.0)
        y = sig * (s - s40)
        u = n0 + (x * east0 + y * north0) / E.R
        P = E.R * u / jnp.linalg.norm(u)
        c, sn = jnp.cos(E.Omega * t), jnp.sin(E.Omega * t)
        return jnp.stack([c * P[0] - sn * P[1], sn * P[0] + c * P[1], P[2]])


class _NaNAfter(sj.AbstractMotion):
    """At rest, then NaN kinematics from t = 5 s (a broken input)."""

    earth: sj.Earth

    def position(self, t):
        t = jnp.asarray(t, dtype=float)
        p = self.earth.R * geocentric_unit(jnp.deg2rad(45.0), self.earth.Omega * t)
        return jnp.where(t > 5.0, jnp.nan, 1.0) * p


def _gyro(omega, earth, m=2.0, A=4e-3, C=6e-3):
    """A Schuler-tuned (exact nu = 2 root of (25)) gyro of nutation ~ omega."""
    d = sj.GyroPendulum(m, A, C, 0.0, A * omega)
    return d.replace(z_M=sj.tuning(d, earth).z_M_nu2)


def fast(design, motion, t1, h, e0, edot0, ts):
    """FastGyro at a constant step `h` [s]; one compilation per motion type
    and initial-state kind (times passed as arrays, not static floats)."""
    return _fast(design, motion, jnp.asarray(t1), jnp.asarray(h), e0, edot0, ts)


@eqx.filter_jit
def _fast(design, motion, t1, h, e0, edot0, ts):
    sol = simulate_nonlinear(
        design,
        motion,
        ts[0],
        t1,
        solver=FastGyro(),
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=h,
        saveat=dfx.SaveAt(ts=ts),
        e0=e0,
        edot0=edot0,
        max_steps=100_000,
    )
    return sol


def _mode_state(motion, omega, amp, t0=0.0):
    """Initial state on one circular mode d = amp exp(i omega t) of (17):
    e0 = n + amp * east, edot0 = omega * n x (amp * east)."""
    n = motion.n(t0)
    east = jnp.cross(jnp.array([0.0, 0.0, 1.0]), n)
    east = east / jnp.linalg.norm(east)
    d0 = amp * east
    return n + d0, omega * jnp.cross(n, d0)


def _phase_rate(sol):
    """Mean rate of the phase of d_E + i d_N [rad/s] (a fit of a line to the
    unwrapped phase; exact for a pure circular mode)."""
    t = np.asarray(sol.ts)
    ph = np.unwrap(np.angle(np.asarray(sol.deviation)))
    return np.polyfit(t - t[0], ph, 1)[0]


# --------------------------------------------------------------------------
# Exact solution: the tuned body pendulum stays on the vertical
# --------------------------------------------------------------------------


def test_tuned_body_pendulum_follows_the_vertical_exactly(earth):
    # H0 = 0, z_M = A/(m R): e = n solves (8) exactly for any motion on the
    # sphere (physics.md). A correct solver stays there under 2 g shaking.
    m, A, C = 2.0, 4e-3, 3e-3
    design = sj.GyroPendulum(m, A, C, A / (m * earth.R), 0.0)
    motion = _Manoeuvre(earth)
    a = jax.vmap(motion.acceleration)(jnp.linspace(0.0, 80.0, 801))
    assert float(jnp.max(jnp.linalg.norm(a, axis=-1))) > 20.0  # violent indeed
    ts = jnp.linspace(0.0, 80.0, N_SAVE)
    sol = fast(design, motion, 80.0, 0.01, None, None, ts)
    assert sol.result == NonlinearResults.successful
    assert float(jnp.max(jnp.linalg.norm(sol.d, axis=-1))) < 1e-10
    # ...while a mistuned pendulum (z_M 1 % off) is thrown off visibly.
    off = fast(
        design.replace(z_M=1.01 * design.z_M), motion, 80.0, 0.01, None, None, ts
    )
    assert float(jnp.max(jnp.linalg.norm(off.d, axis=-1))) > 1e-6


# --------------------------------------------------------------------------
# Free motion: modes (18), invariants over 24 hours
# --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def still_earth():
    # Gravity only: a non-rotating Earth, A at rest, so vdot = 0 and n fixed.
    return sj.Earth(Omega=0.0)


@pytest.mark.parametrize("omega", [30.0, 450.0])
def test_precession_mode_and_invariants_over_24_hours(still_earth, omega):
    motion = sj.AtRest(45.0, earth=still_earth)
    design = _gyro(omega, still_earth)
    w2 = float(sj.modes(design, still_earth).omega_precession)
    e0, edot0 = _mode_state(motion, w2, 1e-6)
    day = 86400.0
    ts = jnp.linspace(0.0, day, N_SAVE)  # 216 s apart: ~23 samples per period
    # A 20 s step spans 100-1400 nutation periods.
    sol = fast(design, motion, day, 20.0, e0, edot0, ts)
    assert sol.result == NonlinearResults.successful
    assert abs(_phase_rate(sol) / w2 - 1) < 1e-6
    assert float(jnp.max(jnp.abs(sol.norm_drift))) < 1e-12
    assert float(jnp.max(jnp.abs(sol.H_axial - design.H0))) < 1e-13 * float(design.H0)
    # The amplitude stays put (no numerical damping or growth of the mode).
    amp = jnp.abs(sol.deviation)
    assert float(jnp.max(jnp.abs(amp / 1e-6 - 1))) < 1e-5


@pytest.mark.parametrize(
    "case", ["gravity-30", "gravity-450", "torque-free-125", "body-pendulum"]
)
def test_nutation_mode_frequency(still_earth, case):
    motion = sj.AtRest(45.0, earth=still_earth)
    if case.startswith("gravity"):
        design = _gyro(float(case.split("-")[1]), still_earth)
        w = float(sj.modes(design, still_earth).omega_nutation)
    elif case == "torque-free-125":
        # z_M = 0 and C = A: no torque at all; e cones about the fixed H at
        # H0/A (|H| = H0 up to the amplitude squared).
        design = sj.GyroPendulum(2.0, 4e-3, 4e-3, 0.0, 4e-3 * 125.0)
        w = float(sj.modes(design, still_earth).omega_nutation)
        assert w == pytest.approx(125.0, rel=1e-15)
    else:
        # H0 = 0: both modes are +-sqrt(k/A), a 42-84 min pendulum; take +.
        design = sj.GyroPendulum(2.0, 4e-3, 3e-3, 4e-3 / (2.0 * still_earth.R), 0.0)
        w = float(sj.modes(design, still_earth).omega_nutation)
    period = 2 * np.pi / abs(w)
    t1 = 200 * period
    ts = jnp.linspace(0.0, t1, N_SAVE)  # two samples per period
    e0, edot0 = _mode_state(motion, w, 1e-6)
    sol = fast(design, motion, t1, 0.75 * period, e0, edot0, ts)
    # Sampling at half periods aliases the phase; unwrap it with the expected
    # advance per sample, then fit.
    t = np.asarray(sol.ts)
    z = np.asarray(sol.deviation) * np.exp(-1j * w * t)
    rate = w + np.polyfit(t, np.unwrap(np.angle(z)), 1)[0]
    assert abs(rate / w - 1) < 1e-6
    assert float(jnp.max(jnp.abs(sol.norm_drift))) < 1e-12


# --------------------------------------------------------------------------
# Fast-gyro solver vs a tight-tolerance generic reference, and its order
# --------------------------------------------------------------------------

T_SHIP = 150.0


@pytest.fixture(scope="module")
def short_ship():
    # The ship scenario compressed into 150 s: speed change from 10 s over
    # 40 s, 90 deg turn from 50 s at 1.5 deg/s, 10 s roll throughout. The manoeuvre
    # times are offset by 0.37 s so that no step boundary falls exactly on one
    # (at such a point the motion's acceleration is currently evaluated as the
    # mean of its one-sided limits, an O(h) error for any fixed-step method).
    return sj.ship_scenario(
        speed_change_start=10.37,
        speed_change_duration=40.0,
        turn_start=50.37,
        turn_rate=1.5,
        turn_ramp=20.0,
    )


@eqx.filter_jit
def _reference(design, motion, ts):
    sol = simulate_nonlinear(
        design,
        motion,
        ts[0],
        ts[-1],
        solver=dfx.Dopri8(),
        stepsize_controller=dfx.PIDController(rtol=1e-11, atol=1e-11),
        saveat=dfx.SaveAt(ts=ts),
        max_steps=2_000_000,
    )
    return sol.e


@pytest.mark.slow
@pytest.mark.parametrize("omega", [30.0, 500.0])
def test_fast_gyro_matches_tight_reference_and_is_fourth_order(short_ship, omega):
    design = _gyro(omega, short_ship.earth)
    ts = jnp.linspace(0.0, T_SHIP, 31)
    ref = _reference(design, short_ship, ts)
    errs = []
    hs = [2.0, 1.0, 0.5]
    for h in hs:
        sol = fast(design, short_ship, T_SHIP, h, None, None, ts)
        errs.append(float(jnp.max(jnp.linalg.norm(sol.e - ref, axis=-1))))
    # 1e-7 rad already at h = 1 s, i.e. 5-80 nutation periods per step.
    assert errs[1] < 1e-7
    # Empirical order from the two larger steps (the smallest is near the
    # reference's own error): design order 4.
    order = np.log2(errs[0] / errs[1])
    assert 3.5 < order < 4.6, (errs, order)
    assert errs[2] < errs[1]


# --------------------------------------------------------------------------
# Gradients
# --------------------------------------------------------------------------


def test_gradient_of_deviation_metric_matches_finite_differences(earth):
    motion = sj.AtRest(45.0, earth=earth)
    base = _gyro(125.0, earth)
    ts = jnp.linspace(0.0, 600.0, 21)

    def metric(p):
        design = base.replace(z_M=p[0], H0=p[1])
        sol = simulate_nonlinear(
            design,
            motion,
            0.0,
            600.0,
            solver=FastGyro(),
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=5.0,
            saveat=dfx.SaveAt(ts=ts),
            max_steps=200,
        )
        # Mean square deviation [rad^2]: dominated by the Earth-rate error.
        return jnp.mean(jnp.abs(sol.deviation) ** 2)

    p = jnp.stack([base.z_M, base.H0])
    f = eqx.filter_jit(metric)
    grad = eqx.filter_jit(jax.grad(metric))(p)
    # The metric feels H0 also through the nutation phase, H0 t / A ~ 1e5 rad
    # per unit H0 here: the H0 steps start small. Ridders' extrapolation gives
    # a reference with its own error (a single central difference is good to
    # only ~3e-6 at its best step, and which step is best varies by CPU).
    rel_steps = (1e-3, 1e-5)
    for i in range(2):
        e = np.zeros(2)
        e[i] = 1.0
        x0 = float(p[i])
        assert_derivative_close(
            float(grad[i]),
            lambda x, e=e, x0=x0: f(p + (x - x0) * e),
            x0,
            rel_steps[i] * abs(x0),
            levels=6,  # converged by then (error estimates 4e-10, 3e-12 relative)
        )
    assert all(abs(float(g)) > 0 for g in grad)


# --------------------------------------------------------------------------
# Bad input and failure
# --------------------------------------------------------------------------


def test_unstable_design_is_refused(earth):
    motion = sj.AtRest(45.0, earth=earth)
    # Body pendulum with C > 4A/3 and z_M tuned: k < 0 (physics.md, eq. 14).
    bad = sj.GyroPendulum(2.0, 4e-3, 6e-3, 4e-3 / (2.0 * earth.R), 0.0)
    with pytest.raises(ValueError, match="unstable"):
        simulate_nonlinear(bad, motion, 0.0, 10.0)


def test_deviation_bound_and_max_steps_and_nan_are_reported(earth):
    motion = sj.AtRest(45.0, earth=earth)
    design = _gyro(125.0, earth)
    kw = dict(
        solver=FastGyro(),
        stepsize_controller=dfx.ConstantStepSize(),
        dt0=1.0,
        saveat=dfx.SaveAt(ts=jnp.linspace(0.0, 100.0, 11)),
    )
    # Started 0.2 rad off the vertical, with a 0.1 rad bound.
    e0 = jnp.asarray(motion.n(0.0)) + jnp.array([0.2, 0.0, 0.0])
    sol = simulate_nonlinear(
        design, motion, 0.0, 100.0, e0=e0, max_deviation=0.1, throw=False, **kw
    )
    assert sol.result == NonlinearResults.deviation_bound_exceeded
    with pytest.raises(RuntimeError, match="max_deviation"):
        simulate_nonlinear(design, motion, 0.0, 100.0, e0=e0, max_deviation=0.1, **kw)
    with pytest.raises(RuntimeError, match="max_steps"):
        simulate_nonlinear(design, motion, 0.0, 100.0, max_steps=10, **kw)
    broken = simulate_nonlinear(design, _NaNAfter(earth), 0.0, 100.0, throw=False, **kw)
    assert broken.result != NonlinearResults.successful


def test_float32_is_refused(earth):
    design = _gyro(125.0, earth)
    motion = sj.AtRest(45.0, earth=earth)
    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(sj.Float64RequiredError):
            simulate_nonlinear(design, motion, 0.0, 10.0)
    finally:
        jax.config.update("jax_enable_x64", True)


def test_vmapped_designs_report_failures_per_design(earth):
    motion = sj.AtRest(45.0, earth=earth)
    good = _gyro(125.0, earth)
    # The second cannot stand: M above A (k < 0) and a rotor too slow to hold
    # it, H0^2 + 4 A k < 0. (A z_M of -3 m, as before, is no rigid body:
    # C <= 2 (A - m z_M^2).)
    zs = jnp.stack([good.z_M, -good.z_M])

    @eqx.filter_jit
    @jax.vmap
    def run(z):
        sol = simulate_nonlinear(
            good.replace(z_M=z, H0=jnp.where(z > 0, good.H0, 1e-3)),
            motion,
            0.0,
            20.0,
            solver=FastGyro(),
            stepsize_controller=dfx.ConstantStepSize(),
            dt0=1.0,
            saveat=dfx.SaveAt(ts=jnp.linspace(0.0, 20.0, 5)),
            throw=False,
        )
        return sol.result == NonlinearResults.successful

    ok = run(zs)
    assert bool(ok[0]) and not bool(ok[1])
