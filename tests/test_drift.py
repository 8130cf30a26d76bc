"""The gyro's drift (physics.md 1c, issue 26): a disturbing torque M_d
perpendicular to the axis, declared as a drift rate eps = M_d/H0 in the units
of the trade, in (8), (17), the closed form and FastGyro.

The closed forms: a torque constant in the transported frame tilts the gyro
by d = -i m_d/(k - i kappa) (|d| = H0 eps/|k - i kappa|: 8.1 as per 0.01 deg/h
at the main job's optimum); one fixed in geographic axes turns there at
W = Omega sin(lat), d = -i m_d/(k - i kappa + (H0 + i c) W - A W^2) in
East/North. Random drift: white (angle random walk), first-order Gauss-Markov
and random-walk drift rates as seeded multi-sines.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.special

import schuler_jax as sj

ARCSEC = np.pi / (180 * 3600)
DEG_H = np.pi / 180 / 3600  # deg/h -> rad/s
N_LINES = 16  # every drift of the module: one pytree structure, one compile
TS = jnp.linspace(0.0, 60.0, 7)
# Quadrature panels per 10 s save interval: a quarter period of the fastest
# nutation here (783 rad/s) per panel, one count for every design (one compile).
PANELS = 5000


def _optimum(**fields):
    """The main job's nominal optimum (z_M 198.23 um, H0 3.134 kg m^2/s,
    c 0.0125 N m s, no erection)."""
    d = sj.GyroPendulum.floated_gyro_vertical(z_M=198.23e-6)
    return d.replace(H0=3.134, damping=0.0125, **fields)


def _with_lines(drift, n=N_LINES):
    """`drift`'s bias with `n` zero lines (the module's pytree structure)."""
    b = complex(float(drift.bias[0]), float(drift.bias[1]))
    return sj.GyroDrift(b, jnp.zeros(n), jnp.zeros(n, complex), axes=drift.axes)


def _lines(drift):
    """The lines' complex amplitudes (numpy)."""
    c = np.asarray(drift.c)
    return c[:, 0] + 1j * c[:, 1]


@pytest.fixture(scope="module")
def linear():
    @eqx.filter_jit
    def run(design, motion, d0, d0_dot, drift):
        return sj.simulate_linear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            d0=d0,
            d0_dot=d0_dot,
            drift=drift,
            # Tighter than the default (atol 1e-10 rad): the drift's response
            # is 1e-5 rad here.
            stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-16),
        )

    return run


@pytest.fixture(scope="module")
def nonlinear():
    @eqx.filter_jit
    def run(design, motion, d0, d0_dot, drift):
        e0, edot0 = sj.nonlinear_initial_state(motion, 0.0, d0, d0_dot, 0.0)
        return sj.simulate_nonlinear(
            design,
            motion,
            0.0,
            TS[-1],
            saveat=diffrax.SaveAt(ts=TS),
            e0=e0,
            edot0=edot0,
            drift=drift,
        )

    return run


@pytest.fixture(scope="module")
def closed():
    @eqx.filter_jit
    def run(design, motion, d0, d0_dot, drift):
        return sj.linear_closed_form(
            design, motion, TS, d0=d0, d0_dot=d0_dot, panels=PANELS, drift=drift
        )

    return run


def test_drift_rates_in_the_units_of_the_trade():
    H0 = 3.134
    d = sj.GyroDrift.from_rate(0.01 + 0.02j, H0)
    assert d.axes == "level" and not d.integrated
    np.testing.assert_allclose(
        complex(d.torque(123.0)), H0 * (0.01 + 0.02j) * DEG_H, rtol=1e-15
    )
    # A negative H0 (the rotor spun the other way) keeps the drift's
    # direction: the torque turns with it.
    neg = sj.GyroDrift.from_rate(0.01j, -H0, axes="body")
    np.testing.assert_allclose(complex(neg.torque(0.0)), -H0 * 0.01j * DEG_H)
    # Body axes: forward + i left; at rest forward is North, left is West.
    north = jnp.asarray(0.0 + 1.0j)
    np.testing.assert_allclose(complex(neg.east_north(0.0, north)), H0 * 0.01 * DEG_H)
    m = sj.AtRest(45.0)
    n, east, north_v = sj.local_axes(m, 0.0)
    vec = neg.inertial(0.0, east, north_v, m.forward(0.0))
    np.testing.assert_allclose(vec, H0 * 0.01 * DEG_H * east, atol=1e-22)
    # The static tilt of a pendulous gyro: 8.1 as per 0.01 deg/h at the
    # optimum (physics.md 1c), H0 eps / k.
    k = float(sj.stiffness(_optimum()))
    assert abs(H0 * 0.01 * DEG_H / k / ARCSEC - 8.1) < 0.05


def test_random_drift_realisations_have_their_spectra():
    H0, key = 2.0, jax.random.PRNGKey(3)
    N, W_max = 0.01, 0.5  # deg/sqrt(h), rad/s
    white = sj.GyroDrift.white(N, W_max, H0, key, n_lines=64)
    c = _lines(white)
    # Every realisation has the mean square of its spectrum exactly:
    # E|eps|^2 = 2 W_max N^2 / pi for white noise of angle random walk N.
    N_si = N * np.pi / 180 / 60
    np.testing.assert_allclose(
        np.sum(np.abs(c) ** 2), H0**2 * 2 * W_max * N_si**2 / np.pi, rtol=1e-13
    )
    assert float(jnp.max(jnp.abs(white.W))) <= W_max
    gm = sj.GyroDrift.gauss_markov(0.1, 600.0, H0, key, bias_rate=0.05)
    cg = _lines(gm)
    np.testing.assert_allclose(np.sum(np.abs(cg) ** 2), (H0 * 0.1 * DEG_H) ** 2)
    np.testing.assert_allclose(float(gm.bias[0]), H0 * 0.05 * DEG_H)
    # The random walk starts at its bias at t = 0 and its rate is the white
    # realisation of its lines (d/dt of (e^{iWt} - 1)/(iW) = e^{iWt}).
    K = 0.02  # deg/h/sqrt(h)
    rw = sj.GyroDrift.random_walk(K, W_max, H0, key, bias_rate=0.1)
    assert rw.integrated
    np.testing.assert_allclose(complex(rw.torque(0.0)), H0 * 0.1 * DEG_H, rtol=1e-15)
    cr = _lines(rw)
    for t in (0.0, 17.0, 3000.0):
        _, rate = jax.jvp(rw.torque, (jnp.asarray(t),), (jnp.asarray(1.0),))
        np.testing.assert_allclose(
            complex(rate), np.sum(cr * np.exp(1j * np.asarray(rw.W) * t)), rtol=1e-10
        )
    # Its ensemble spreads as E|eps(t) - eps(0)|^2 = rms^2 (4t Si(W t) -
    # 4(1 - cos W t)/W)/(2W), W = W_max, which tends to 2 K^2 t.
    t = 4000.0
    walks = jax.vmap(
        lambda k: sj.GyroDrift.random_walk(K, W_max, 1.0, k, n_lines=64).torque(t)
    )(jax.random.split(key, 400))
    x2 = np.abs(np.asarray(walks)) ** 2
    K_si = K * DEG_H / 60
    rms2 = 2 * W_max * K_si**2 / np.pi
    expected = (
        rms2
        * (
            4 * t * scipy.special.sici(W_max * t)[0]
            - 4 * (1 - np.cos(W_max * t)) / W_max
        )
        / (2 * W_max)
    )
    assert abs(expected / (2 * K_si**2 * t) - 1) < 2e-3  # the 2 K^2 t limit
    assert abs(x2.mean() - expected) < 4 * x2.std() / np.sqrt(x2.size)


@pytest.mark.parametrize("erected", [False, True], ids=["pendulous", "erected"])
def test_constant_drift_gives_the_steady_tilt_in_every_model(
    erected, linear, nonlinear, closed
):
    # A non-rotating Earth at rest: no velocity term, nothing but the drift.
    # A North torque on the pendulous gyro tilts it East (d = -i m_d/k: the
    # pendulum's torque k (delta x n) balances it); erection turns the tilt
    # towards the torque by arg(k + i kappa).
    still = sj.Earth(Omega=0.0)
    motion = sj.AtRest(45.0, earth=still)
    design = _optimum(erection=3.134 / 120 if erected else 0.0)
    drift = _with_lines(sj.GyroDrift.from_rate(0.01j, design.H0))
    m_d = complex(drift.torque(0.0))
    k, kappa = float(sj.stiffness(design, still)), float(design.erection)
    steady = -1j * m_d / (k - 1j * kappa)
    np.testing.assert_allclose(
        abs(steady), float(design.H0) * 0.01 * DEG_H / abs(k - 1j * kappa), rtol=1e-14
    )
    if not erected:
        assert steady.real > 0 and abs(steady.imag) < 1e-12 * abs(steady)
        assert abs(abs(steady) / ARCSEC - 8.1) < 0.05
    else:  # turned from East towards the (North) torque by arg(k + i kappa)
        np.testing.assert_allclose(np.angle(steady), np.angle(k + 1j * kappa))
        assert 0 < np.angle(steady) < np.pi / 2
    d0, d0_dot = jnp.asarray(steady), jnp.asarray(0j)
    lin = linear(design, motion, d0, d0_dot, drift)
    cf = closed(design, motion, d0, d0_dot, drift)
    nl = nonlinear(design, motion, d0, d0_dot, drift)
    for name, d in (
        ("(17)", lin.d),
        ("closed form", cf.d),
        ("(8), FastGyro", nl.deviation),
    ):
        err = float(jnp.max(jnp.abs(d / steady - 1)))
        assert err < 1e-8, (name, err)
    # The closed form's split: the drift's response is all there is.
    np.testing.assert_allclose(cf.drift_term + cf.free_term, cf.d, atol=1e-20)
    # Without the drift the same start is a free precession (the start is
    # not steady): the drift is what holds the gyro there.
    free = linear(design, motion, d0, d0_dot, drift.zero())
    assert float(jnp.max(jnp.abs(free.d / steady - 1))) > 1e-3


def test_level_axes_drift_turns_in_the_transported_frame(linear, nonlinear, closed):
    # At rest at 45 deg on the rotating Earth, a torque fixed in East/North
    # turns at W = Omega sin(lat) in the frame of (17): the steady tilt in
    # East/North is -i m_d/(k - i kappa + (H0 + i c) W - A W^2). The design
    # is corrected (s = 1) and at z_M = A/(mR), so it stays on the vertical
    # without the drift (physics.md 1b), and erected so the tilt is bounded.
    earth = sj.Earth()
    motion = sj.AtRest(45.0, earth=earth)
    base = sj.GyroPendulum.floated_gyro_vertical()
    design = base.replace(
        z_M=sj.body_pendulum_tuning(base),
        damping=float(base.A) / 0.5,
        erection=float(base.H0) / 120,
        velocity_correction=1.0,
    )
    drift = _with_lines(sj.GyroDrift.from_rate(0.1 + 0.05j, design.H0))
    m_d = complex(drift.torque(0.0))
    W = float(earth.Omega) * np.sin(np.radians(45.0))
    A, H0, c = float(design.A), float(design.H0), float(design.damping)
    k, kappa = float(sj.stiffness(design, earth)), float(design.erection)
    steady = -1j * m_d / (k - 1j * kappa + (H0 + 1j * c) * W - A * W**2)
    # In the transported frame it turns at W: d = steady e^{iWt}.
    d0, d0_dot = jnp.asarray(steady), jnp.asarray(1j * W * steady)
    z = jnp.asarray(0j)
    lin = linear(design, motion, d0, d0_dot, drift)
    ref = linear(design, motion, z, z, drift.zero())
    cf = closed(design, motion, d0, d0_dot, drift)
    cf_ref = closed(design, motion, z, z, drift.zero())
    for name, dev in (
        ("(17)", lin.deviation - ref.deviation),
        ("closed form", jax.vmap(motion.to_east_north)(cf.d - cf_ref.d, TS)),
    ):
        err = float(jnp.max(jnp.abs(dev / steady - 1)))
        assert err < 1e-8, (name, err)
    # (8) agrees to what (17) drops: the stiffness change |v|^2/(gR), and the
    # apparent vertical's 1.7 mrad tilt at second order.
    nl = nonlinear(design, motion, d0, d0_dot, drift)
    nl_ref = nonlinear(design, motion, z, z, drift.zero())
    err8 = float(jnp.max(jnp.abs((nl.deviation - nl_ref.deviation) / steady - 1)))
    assert err8 < 5e-3, err8
    # The constant torque is forcing to FastGyro: its steps stay the motion's.
    assert abs(int(nl.stats["num_steps"]) - int(nl_ref.stats["num_steps"])) <= 2
    assert abs(int(lin.stats["num_steps"]) - int(ref.stats["num_steps"])) <= 2


def test_random_drift_is_integrated_exactly(linear, closed):
    # A seeded Gauss-Markov drift (1 min correlation) on the optimum at rest
    # on a non-rotating Earth (the drift's response is all there is):
    # simulate_linear (FastGyro) against the closed form's quadrature.
    motion = sj.AtRest(45.0, earth=sj.Earth(Omega=0.0))
    design = _optimum()
    drift = sj.GyroDrift.gauss_markov(
        0.1, 60.0, design.H0, jax.random.PRNGKey(7), n_lines=N_LINES
    )
    d0, d0_dot = jnp.asarray(0j), jnp.asarray(0j)
    lin = linear(design, motion, d0, d0_dot, drift)
    cf = closed(design, motion, d0, d0_dot, drift)
    scale = float(jnp.max(jnp.abs(cf.drift_term)))
    assert scale > 1e-7  # several arcsec
    assert float(jnp.max(jnp.abs(lin.d - cf.d))) < 1e-8 * scale


def test_a_time_scenario_with_a_drift_measures_its_response(linear):
    # At rest with itself as reference: the deviation the drift alone causes.
    motion = sj.AtRest(45.0)
    design = _optimum()
    drift = sj.GyroDrift.gauss_markov(
        0.1, 60.0, design.H0, jax.random.PRNGKey(1), n_lines=N_LINES
    )
    plain = sj.TimeScenario(motion, (30.0, 60.0), n=4, reference=motion)
    assert plain.undisturbed_reason() is not None
    s = sj.TimeScenario(motion, (30.0, 60.0), n=4, reference=motion, drift=drift)
    assert s.undisturbed_reason() is None
    obj = sj.TimeObjective({"drift": s}, rtol=1e-8, atol=1e-10)
    J = float(obj(design))
    d0, d0_dot = sj.quasi_steady_state(design, motion, 0.0)
    a = (
        linear(design, motion, d0, d0_dot, drift).d
        - linear(design, motion, d0, d0_dot, drift.zero()).d
    )
    # TS[3:] are the window's samples (30, 40, 50, 60 s).
    x2 = np.abs(np.asarray(a[3:])) ** 2
    w = np.array([0.5, 1, 1, 0.5]) / 3
    np.testing.assert_allclose(J, np.sum(w * x2), rtol=1e-6)
    with pytest.raises(ValueError, match="`drift` must be a GyroDrift"):
        sj.TimeScenario(motion, (30.0, 60.0), drift=0.1)
