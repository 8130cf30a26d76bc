"""Nonlinear (8) vs linear (17): the small-amplitude limit, and the split of
their difference into exactly the effects (17) drops (physics.md), each
checked against its own closed form or scaling law."""

import diffrax as dfx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj
from schuler_jax import geocentric_unit

# One tight reference for (8), shared by every test (one compilation).
NL = dict(
    nonlinear_solver=dfx.Dopri8(),
    nonlinear_controller=dfx.PIDController(rtol=1e-12, atol=1e-15),
)


class Track(sj.AbstractMotion):
    """A great circle heading east from latitude `lat` [deg] at speed
    `V + dV * softplus((t - 60)/30) * 30 / t`-like ramp (arc length
    s = V t + 30 dV log(1 + exp((t - 60)/30)) [m]), with heave
    `heave * sin(2 pi t / heave_period)` [m] of the radius. Analytic, so
    velocity and acceleration are exact derivatives. Every field is an array,
    so all tests share one compilation."""

    earth: sj.Earth
    V: jax.Array
    dV: jax.Array
    heave: jax.Array
    heave_period: jax.Array
    lat: jax.Array

    def __init__(self, earth, V, dV=0.0, heave=0.0, heave_period=8.0, lat=45.0):
        self.earth = earth
        self.V, self.dV = jnp.asarray(V, float), jnp.asarray(dV, float)
        self.heave = jnp.asarray(heave, float)
        self.heave_period = jnp.asarray(heave_period, float)
        self.lat = jnp.asarray(lat, float)

    def position(self, t):
        t = jnp.asarray(t, dtype=float)
        E = self.earth
        n0 = geocentric_unit(jnp.deg2rad(self.lat), jnp.zeros(()))
        east0 = jnp.array([0.0, 1.0, 0.0])
        s = self.V * t + self.dV * 30.0 * jnp.logaddexp(0.0, (t - 60.0) / 30.0)
        r = E.R + self.heave * jnp.sin(2 * jnp.pi * t / self.heave_period)
        P = r * (jnp.cos(s / E.R) * n0 + jnp.sin(s / E.R) * east0)
        c, sn = jnp.cos(E.Omega * t), jnp.sin(E.Omega * t)
        return jnp.stack([c * P[0] - sn * P[1], sn * P[0] + c * P[1], P[2]])


@pytest.fixture(scope="module")
def still():
    return sj.Earth(Omega=0.0)


def _body_pendulum(earth, ratio=2.0, m=2.0, A=4e-3, C=3e-3):
    """A mistuned body pendulum (H0 = 0, z_M = ratio * A/(m R)): free period
    ~50 min, no velocity term, so a free oscillation of any size can be set."""
    return sj.GyroPendulum(m, A, C, ratio * A / (m * earth.R), 0.0)


def _gyro(earth, mistune=1.0, nutation=5.0):
    """A gyro of nutation ~`nutation` [rad/s], z_M = `mistune` times the exact
    nu = 2 (Schuler) root of (25)."""
    base = sj.GyroPendulum(2.0, 4e-3, 6e-3, 0.0, 4e-3 * nutation)
    return base.replace(z_M=mistune * sj.tuning(base, earth).z_M_nu2)


def _peak(z):
    return float(jnp.max(jnp.abs(z)))


def test_small_amplitude_limit_residual_is_third_order(still):
    # A mistuned gyro (nutation 5 rad/s) on a speed change, non-rotating
    # Earth, the whole disturbance scaled by eps: d ~ eps, and every term (17)
    # drops is of relative order |d|^2 or |v|^2/(gR), both ~ eps^2, so
    # |(8) - (17)| ~ eps^3 (halving eps divides it by 8).
    design = _gyro(still, mistune=1.5)
    ts = jnp.linspace(0.0, 400.0, 201)
    peaks, diffs = [], []
    for eps in (1.0, 0.5, 0.25):
        cmp = sj.compare_models(design, Track(still, 10.0 * eps, 5.0 * eps), ts, **NL)
        peaks.append(_peak(cmp.linear))
        diffs.append(_peak(cmp.difference))
        split = cmp.speed + cmp.heave + cmp.higher_order
        np.testing.assert_allclose(split, cmp.difference, rtol=0, atol=1e-20)
    assert peaks[0] > 1e-3  # a real deviation, not a trivial one
    np.testing.assert_allclose(np.array(peaks[:-1]) / peaks[1:], 2.0, rtol=1e-6)
    order = np.log2(np.array(diffs[:-1]) / diffs[1:])
    np.testing.assert_allclose(order, 3.0, atol=0.05)
    # Relative residual: ~ eps^2, 3e-6 at eps = 1 (|v|^2/(gR) = 4e-6).
    assert diffs[0] / peaks[0] < 1e-5


def test_small_amplitude_limit_with_damping_erection_and_correction(still):
    # The same limit with all three torques of physics.md 1b on, and the
    # corrector's measured velocity carrying an error of its own (a bias and
    # a line), everything scaled by eps. The torques enter both models the same
    # way, so the split stays exact, and (8) - (17) still falls like eps^3:
    # the erection's apparent vertical adds terms of second order in its tilt
    # |vdot_h|/g ~ eps, the same order as |d|^2.
    design = _gyro(still, mistune=1.5).replace(
        damping=2e-3, erection=2e-3, velocity_correction=0.5
    )
    assert bool(sj.modes(design, still).stable)
    ts = jnp.linspace(0.0, 400.0, 201)
    peaks, diffs = [], []
    for eps in (1.0, 0.5, 0.25):
        err = sj.VelocityMeasurementError(bias=0.05 * eps, W=[0.3], c=[0.02j * eps])
        cmp = sj.compare_models(
            design,
            Track(still, 10.0 * eps, 5.0 * eps),
            ts,
            measurement_error=err,
            **NL,
        )
        peaks.append(_peak(cmp.linear))
        diffs.append(_peak(cmp.difference))
        split = cmp.speed + cmp.heave + cmp.higher_order
        np.testing.assert_allclose(split, cmp.difference, rtol=0, atol=1e-20)
    assert peaks[0] > 1e-4
    np.testing.assert_allclose(np.array(peaks[:-1]) / peaks[1:], 2.0, rtol=1e-6)
    order = np.log2(np.array(diffs[:-1]) / diffs[1:])
    np.testing.assert_allclose(order, 3.0, atol=0.05)
    assert diffs[0] / peaks[0] < 1e-4


def test_breakdown_is_speed_heave_and_higher_order_only(still):
    # A free oscillation eps * 10 mrad of a body pendulum on an aircraft at
    # 250 m/s with 2 m heave at 8 s: the speed and heave effects are linear in
    # d (relative |v|^2/(gR) = 1e-3, m z_M rddot / k = 2e-4), the rest is
    # O(|d|^3). So after removing speed and heave the residual must fall by 8
    # when eps halves, while the first two halve.
    design = _body_pendulum(still)
    motion = Track(still, 250.0, heave=2.0, heave_period=8.0)
    ts = jnp.linspace(0.0, 3000.0, 301)
    out = {"speed": [], "heave": [], "higher_order": []}
    for eps in (1.0, 0.5, 0.25):
        cmp = sj.compare_models(
            design, motion, ts, d0=jnp.asarray(0.01 * eps + 0j), **NL
        )
        for name in out:
            out[name].append(_peak(getattr(cmp, name)))
        if eps == 1.0:
            rel = {k: v[0] / _peak(cmp.linear) for k, v in out.items()}
    np.testing.assert_allclose(
        np.log2(np.array(out["speed"][:-1]) / out["speed"][1:]), 1.0, atol=1e-3
    )
    np.testing.assert_allclose(
        np.log2(np.array(out["heave"][:-1]) / out["heave"][1:]), 1.0, atol=1e-3
    )
    order = np.log2(np.array(out["higher_order"][:-1]) / out["higher_order"][1:])
    np.testing.assert_allclose(order, 3.0, atol=0.05)
    # Sizes as predicted: speed ~ 1e-3 of d (phase drift of a 0.07 % stiffer
    # pendulum over 50 min), heave ~ 1e-4, higher order ~ |d|^2 = 1e-4.
    assert 3e-4 < rel["speed"] < 3e-3
    assert 3e-5 < rel["heave"] < 1e-3
    assert rel["higher_order"] < 3e-4


@pytest.mark.parametrize("direction", ["along", "across"])
def test_speed_effect_matches_the_shifted_stiffness(still, direction):
    # On the equator, heading east at constant V on a non-rotating Earth, a
    # free oscillation of the body pendulum stays in the plane it starts in.
    # Along track the stiffness is k - m z_M V^2/R, across track
    # k - (m z_M - A/R) V^2/R (module docstring); (17) has k. So the speed term
    # is d0 (cos w' t - cos w t) exactly, and the frame twist is zero (East/North
    # axes do not turn on the equator).
    design = _body_pendulum(still)
    V, d0 = 250.0, (0.01 + 0j) if direction == "along" else 0.01j
    motion = Track(still, V, lat=0.0)
    ts = jnp.linspace(0.0, 3000.0, 301)
    cmp = sj.compare_models(design, motion, ts, d0=jnp.asarray(d0), **NL)
    R, m, z, A = still.R, design.m, design.z_M, design.A
    k = float(sj.stiffness(design, still))
    dk = m * z * V**2 / R if direction == "along" else (m * z - A / R) * V**2 / R
    t = np.asarray(ts)
    w, w_ = np.sqrt(k / A), np.sqrt((k - dk) / A)
    expected = d0 * (np.cos(w_ * t) - np.cos(w * t))
    assert _peak(expected) > 1e-6
    np.testing.assert_allclose(cmp.speed, expected, rtol=0, atol=1e-9 * _peak(expected))
    np.testing.assert_allclose(cmp.linear, d0 * np.cos(w * t), rtol=0, atol=1e-12)
    assert _peak(cmp.frame_twist) < 1e-15
    assert _peak(cmp.heave) < 1e-15


def test_frame_twist_is_the_missing_rotation_of_the_east_north_axes(still):
    # At 45 deg the East/North axes turn at w_z = V tan(lat)/R about the
    # vertical. A free oscillation keeps its plane in the transported frame:
    # (17) there gives d_EN = exp(i psi(t)) d0 cos(w t); (17) applied in
    # East/North axes, from the same state (d' = i psi'(0) d0), gives
    # d0 [cos(w t) + i psi'(0) sin(w t)/w]. Their difference is `frame_twist`;
    # its size grows like |psi| (0.12 rad after 50 min at 250 m/s).
    design = _body_pendulum(still)
    motion = Track(still, 250.0, lat=45.0)
    ts = jnp.linspace(0.0, 3000.0, 301)
    d0 = 0.01 + 0j
    cmp = sj.compare_models(design, motion, ts, d0=jnp.asarray(d0), **NL)
    k = float(sj.stiffness(design, still))
    w = np.sqrt(k / design.A)
    t = np.asarray(ts)
    psi = np.asarray(jax.vmap(motion.psi)(ts))
    psi_dot0 = -float(motion.twist(0.0))
    correct = np.exp(1j * psi) * d0 * np.cos(w * t)
    naive = d0 * (np.cos(w * t) + 1j * psi_dot0 * np.sin(w * t) / w)
    np.testing.assert_allclose(cmp.linear, correct, rtol=0, atol=1e-12)
    np.testing.assert_allclose(cmp.frame_twist, naive - correct, rtol=0, atol=1e-12)
    assert 0.1 < _peak(cmp.frame_twist) / abs(d0) < 0.15
    # The comparison's figure: both models on top, every term on a log axis.
    import matplotlib

    matplotlib.use("Agg")
    fig = sj.plot_comparison(cmp, unit="mrad")
    top, bottom = fig.axes
    assert top.get_ylabel() == "deviation [mrad]" and bottom.get_yscale() == "log"
    assert len(bottom.get_lines()) == 5 and bottom.get_xlabel() == "t [min]"
    np.testing.assert_allclose(
        bottom.get_lines()[4].get_ydata()[1:],
        np.abs(np.asarray(cmp.frame_twist))[1:],
        rtol=1e-15,
    )
    matplotlib.pyplot.close(fig)


def test_base_model_is_simulate_linear_and_models_start_together(earth):
    # The (17) of the comparison is the (17) of `simulate_linear`, on the
    # rotating Earth (velocity term 0.04 rad), and (8) starts from the same
    # state to all orders.
    design = _gyro(earth)
    motion = Track(earth, 10.0, 5.0)
    ts = jnp.linspace(0.0, 200.0, 101)
    cmp = sj.compare_models(design, motion, ts, **NL)
    lin = sj.simulate_linear(
        design,
        motion,
        0.0,
        200.0,
        saveat=dfx.SaveAt(ts=ts),
        stepsize_controller=dfx.PIDController(rtol=1e-11, atol=1e-15),
    )
    assert _peak(cmp.linear) > 0.03
    np.testing.assert_allclose(cmp.linear, lin.d_east_north, rtol=0, atol=1e-11)
    assert abs(complex(cmp.nonlinear[0] - cmp.linear[0])) < 1e-16
    sol = cmp.nonlinear_solution
    assert float(jnp.max(jnp.abs(sol.norm_drift))) < 1e-12
    # Earth rotation: |v|^2/(gR) = 1.7e-3 and |d|^2 = 1.7e-3, both visible.
    s = cmp.summary()
    assert 1e-4 < s["speed_rel"] < 1e-2
    assert s["max_speed_ratio"] == pytest.approx(329.0 / 7905.7, rel=0.05)


def test_initial_state_is_exact():
    earth = sj.Earth()
    motion = Track(earth, 20.0, lat=30.0)
    d0, d0_dot, psi0 = 0.3 + 0.2j, 1e-3 - 2e-3j, 0.7
    e0, edot0 = sj.nonlinear_initial_state(motion, 0.0, d0, d0_dot, psi0)
    np.testing.assert_allclose(jnp.dot(e0, e0), 1.0, rtol=0, atol=1e-15)
    np.testing.assert_allclose(jnp.dot(e0, edot0), 0.0, rtol=0, atol=1e-17)
    # Horizontal projection of e - n, and its rate in the transported frame
    # (f1 = East turned by psi0, f1' = -(n'.f1) n), recover d0 and d0_dot.
    n = motion.n(0.0)
    east = jnp.cross(jnp.array([0.0, 0.0, 1.0]), n)
    east = east / jnp.linalg.norm(east)
    north = jnp.cross(n, east)
    f1 = np.cos(psi0) * east + np.sin(psi0) * north
    f2 = jnp.cross(n, f1)
    v = motion.velocity(0.0)
    ndot = (v - jnp.dot(v, n) * n) / jnp.linalg.norm(motion.position(0.0))
    en = jnp.dot(e0, n)
    got = complex(jnp.dot(e0, f1), jnp.dot(e0, f2))
    rate = complex(
        jnp.dot(edot0, f1) - jnp.dot(ndot, f1) * en,
        jnp.dot(edot0, f2) - jnp.dot(ndot, f2) * en,
    )
    assert abs(got - d0) < 1e-15
    assert abs(rate - d0_dot) < 1e-17


def test_bad_input_is_refused(still):
    unstable = sj.GyroPendulum(2.0, 4e-3, 6e-3, 1e-12, 0.0)  # k < 0, no spin
    motion = Track(still, 10.0)
    with pytest.raises(ValueError, match="unstable"):
        sj.compare_models(unstable, motion, jnp.linspace(0.0, 10.0, 3))
    design = _body_pendulum(still)
    with pytest.raises(ValueError, match="increasing"):
        sj.compare_models(design, motion, jnp.array([0.0, 5.0, 5.0]))
    with pytest.raises(ValueError, match="1-D"):
        sj.compare_models(design, motion, jnp.zeros(()))
