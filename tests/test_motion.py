"""Carrier kinematics: exact derivatives, closed forms, the non-twisting frame."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import schuler_jax as sj
from schuler_jax import AbstractMotion
from schuler_jax.carrier import (
    east_north as _east_north,
    latlon as _latlon,
    rot_z as _rot_z,
)

OMEGA_Z = lambda e: jnp.stack([0.0 * e.Omega, 0.0 * e.Omega, e.Omega])

# Times go in as strong float64 arrays: a Python float is weakly typed and
# would trigger a second compilation of the same function.
_f = lambda t: jnp.asarray(t, dtype=float)
_horizontal = jax.jit(lambda m, t: m.horizontal(t))
horizontal = lambda m, t: _horizontal(m, _f(t))
_speed = jax.jit(lambda m, t: jax.value_and_grad(m.speed_at)(t))
speed = lambda m, t: _speed(m, _f(t))
_dpsi_dt = jax.jit(jax.grad(lambda m, t: m.psi(t), argnums=1))
dpsi_dt = lambda m, t: _dpsi_dt(m, _f(t))


def east_north(m, t):
    # East + i North of A's inertial horizontal acceleration.
    h = horizontal(m, t)
    return complex(np.exp(1j * float(h.psi)) * complex(h.vdot))


_kin = jax.jit(lambda m, t: (m.position(t), m.velocity(t), m.acceleration(t)))
kin = lambda m, t: _kin(m, _f(t))


@pytest.fixture(scope="module")
def course():
    # Great circle with a speed change, then a turn: the scenario's carrier.
    return sj.ship_scenario(lat=45.0, heading=30.0).carrier


@pytest.fixture(scope="module")
def great():
    # Same pytree structure as `course` (a zero-angle turn), so the jitted
    # kinematics compile once for both.
    return sj.Course(
        40.0,
        10.0,
        60.0,
        12.0,
        (sj.SpeedChange(100.0, -4.0, 200.0),),
        (sj.Turn(0.0, 0.0),),
    )


# -- at rest ---------------------------------------------------------------


def test_at_rest_closed_forms_and_ad():
    e = sj.Earth()
    m = sj.AtRest(45.0, 20.0)
    t = 1234.5
    lat = np.deg2rad(45.0)
    r, v, a = kin(m, t)
    # Closed forms vs autodiff of R(t) (the base-class default).
    v_ad = AbstractMotion.velocity(m, t)
    a_ad = AbstractMotion.acceleration(m, t)
    np.testing.assert_allclose(v_ad, v, atol=1e-12)
    np.testing.assert_allclose(a_ad, a, atol=1e-15)
    assert abs(jnp.linalg.norm(v) - e.Omega * e.R * np.cos(lat)) < 1e-10
    rho = r.at[2].set(0.0)
    np.testing.assert_allclose(a, -(e.Omega**2) * rho, rtol=1e-14)
    # Horizontal: closed form vs the generic projection + quadrature of psi.
    h = m.horizontal(t)
    hg = AbstractMotion.horizontal(m, t)
    assert abs(h.v - hg.v) < 1e-9 and abs(h.vdot - hg.vdot) < 1e-13
    assert abs(h.psi - hg.psi) < 1e-14
    assert abs(h.psi + e.Omega * np.sin(lat) * t) < 1e-15
    en = m.to_east_north(h.vdot, t)
    assert abs(en - 1j * float(e.Omega**2 * e.R) * np.cos(lat) * np.sin(lat)) < 1e-15


# -- great circle ------------------------------------------------------------


def test_great_circle_exact(great):
    e = great.earth
    # Surface motion, |R| = R, and the great circle keeps its (Earth-fixed)
    # plane: n . (n0 x t0) = 0.
    n0, e0, u0 = great._frame0()
    chi = np.deg2rad(60.0)
    normal = jnp.cross(n0, np.sin(chi) * e0 + np.cos(chi) * u0)
    for t in (0.0, 700.0, 3600.0):
        r = kin(great, t)[0]
        assert abs(jnp.linalg.norm(r) / e.R - 1) < 1e-15
        fixed = _rot_z(-e.Omega * t, r / e.R)
        assert abs(fixed @ normal) < 1e-15
    # Earth-relative speed is V(t), and the acceleration has the closed form
    # a = V' T - V^2/R n + 2 Omega x v_rel + Omega x (Omega x R).
    w = OMEGA_Z(e)
    for t in (50.0, 150.0, 250.0, 1000.0):
        r, v, a = kin(great, t)
        vrel = v - jnp.cross(w, r)
        V, dV = speed(great, t)
        assert abs(jnp.linalg.norm(vrel) - V) < 1e-11
        T, n = vrel / V, r / e.R
        a_cf = dV * T - V**2 / e.R * n + 2 * jnp.cross(w, vrel)
        a_cf = a_cf + jnp.cross(w, jnp.cross(w, r))
        np.testing.assert_allclose(a, a_cf, atol=1e-13)


def test_great_circle_course_is_the_course_in_closed_form(great):
    # The same great circle as `Course` (its quadrature and exponential map),
    # with closed-form v and vdot equal to autodiff of its own position.
    m = sj.GreatCircleCourse(
        40.0, 10.0, 60.0, 12.0, (sj.SpeedChange(100.0, -4.0, 200.0),)
    )
    ad = jax.jit(
        lambda m, t: (
            jax.jacfwd(m.position)(t),
            jax.jacfwd(jax.jacfwd(m.position))(t),
        )
    )
    e = m.earth
    for t in (0.0, 150.0, 250.0, 3600.0):
        r, v, a = kin(m, t)
        tols = (1e-6, 1e-9, 1e-11)  # m, m/s, m/s^2
        for x, y, tol in zip((r, v, a), kin(great, t), tols, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=tol)
        dv, da = ad(m, _f(t))
        np.testing.assert_allclose(dv, v, rtol=0, atol=1e-9)
        np.testing.assert_allclose(da, a, rtol=0, atol=1e-11)
        vrel = v - jnp.cross(OMEGA_Z(e), r)
        assert float(vrel @ m.forward(t)) == pytest.approx(float(m.speed_at(t)))
        assert abs(horizontal(m, t).psi - horizontal(great, t).psi) < 1e-12
    # s = V0 t + dV (t - start - duration/2) once the change is over.
    assert float(m.distance(400.0)) == pytest.approx(12 * 400 - 4 * 200, rel=1e-14)
    steady = m.steady()
    assert float(steady.speed_at(400.0)) == 12.0
    assert float(steady.distance(400.0)) == pytest.approx(4800.0, rel=1e-14)


def test_course_derivatives_exact(course):
    # v and vdot (autodiff through the exact-derivative quadrature) agree with
    # central differences of R(t) and v(t), during the turn and the speed change.
    for t in (660.0, 1850.0, 1900.0):
        r, v, a = kin(course, t)
        h = 1e-2
        fd_v = (kin(course, t + h)[0] - kin(course, t - h)[0]) / (2 * h)
        fd_a = (kin(course, t + h)[1] - kin(course, t - h)[1]) / (2 * h)
        np.testing.assert_allclose(fd_v, v, atol=1e-5)
        np.testing.assert_allclose(fd_a, a, atol=1e-8)
        assert abs(jnp.linalg.norm(r) - course.earth.R) < 1e-8
    # During the turn the Earth-relative speed is V and the turn is exact to
    # (d/R)^2 of the development map.
    t = 1900.0
    r, v, _ = kin(course, t)
    vrel = v - jnp.cross(OMEGA_Z(course.earth), r)
    assert abs(jnp.linalg.norm(vrel) / course.speed_at(t) - 1) < 3e-6


def test_course_is_c1_in_acceleration(course):
    # At the edges of the speed change and turn, the jerk is continuous.
    jerk = jax.jit(jax.jacfwd(lambda t: course.acceleration(t)))
    for edge in (600.0, 720.0, 1800.0, 1830.0):
        np.testing.assert_allclose(
            jerk(edge - 1e-6), jerk(edge + 1e-6), atol=1e-9, rtol=1e-5
        )


# -- the transported frame -----------------------------------------------------


def _f1(motion, t):
    h = horizontal(motion, t)
    r = kin(motion, t)[0]
    lat, lon = _latlon(r)
    east, north = _east_north(lon, lat)
    return jnp.cos(h.psi) * east + jnp.sin(h.psi) * north, r / jnp.linalg.norm(r)


def test_frame_does_not_twist(course):
    # Angular velocity of (f1, f2, n) about n = f1' . f2, by central differences
    # of the frame built from psi: zero, while E/N twist at w_z.
    f1 = lambda t: _f1(course, t)
    for t in (300.0, 1900.0, 3500.0):
        h = 1e-1
        a, n = f1(t)
        d = (f1(t + h)[0] - f1(t - h)[0]) / (2 * h)
        f2 = jnp.cross(n, a)
        w_z = horizontal(course, t).twist
        # E/N would give w_z ~ 5e-5 rad/s here; the transported frame < 1e-12.
        assert abs(d @ f2) < 1e-12
        assert abs(w_z) > 4e-5


def test_psi_rate_and_accuracy(course):
    e = course.earth
    # psi' = -(Omega + dlon/dt) sin(lat), dlon/dt by central differences.
    for t in (200.0, 1900.0):
        h = 0.02
        lon = lambda s: horizontal(course, s).lon
        dlon = (lon(t + h) - lon(t - h)) / (2 * h)
        k = horizontal(course, t)
        dpsi = dpsi_dt(course, t)
        assert abs(dpsi + (e.Omega + dlon) * jnp.sin(k.lat)) < 1e-13
    # Quadrature accuracy of psi over one hour, against an independent rule:
    # 200-node Gauss-Legendre per interval (the library uses 24).
    x, w = np.polynomial.legendre.leggauss(200)
    pts = [0.0] + sorted(float(b) for b in course._breakpoints()) + [3600.0]
    nodes, weights = [], []
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        nodes.append(0.5 * (a + b) + 0.5 * (b - a) * x)
        weights.append(0.5 * (b - a) * w)
    tw = jax.jit(jax.vmap(lambda m, s: m.twist(s), (None, 0)))
    ref = float(np.sum(np.concatenate(weights) * tw(course, np.concatenate(nodes))))
    assert abs(horizontal(course, 3600.0).psi + ref) < 1e-13
    assert horizontal(course, 0.0).psi == 0.0


def test_parallel_transport_ode():
    # Integrate df1/dt = -(n' . f1) n from f1(0) = East: it matches psi.
    m = sj.RhumbLine(50.0, 0.0, 70.0, 20.0, (sj.SpeedChange(300.0, 10.0, 100.0),))

    def rhs(t, f, args):
        n, dn = jax.jvp(m.n, (t,), (jnp.ones_like(t),))
        return -(dn @ f) * n

    east0 = _f1(m, 0.0)[0]
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(rhs),
        diffrax.Tsit5(),
        0.0,
        3600.0,
        10.0,
        east0,
        stepsize_controller=diffrax.PIDController(rtol=1e-12, atol=1e-14),
        max_steps=100000,
        saveat=diffrax.SaveAt(t1=True),
    )
    f1_ode = sol.ys[0]
    f1_psi, _ = _f1(m, 3600.0)
    assert jnp.linalg.norm(f1_ode - f1_psi) < 1e-10


# -- rhumb line ----------------------------------------------------------------


def test_rhumb_line():
    e = sj.Earth()
    m = sj.RhumbLine(30.0, 0.0, 90.0, 15.0)  # due east: a parallel of latitude
    r, v, a = kin(m, 1000.0)
    assert abs(np.rad2deg(_latlon(r)[0]) - 30.0) < 1e-12
    vrel = v - jnp.cross(OMEGA_Z(e), r)
    assert abs(jnp.linalg.norm(vrel) - 15.0) < 1e-10
    # Constant heading: the Earth-relative velocity stays along `forward`.
    m = sj.RhumbLine(30.0, 0.0, 45.0, 15.0)
    for t in (0.0, 5000.0):
        r, v, _ = kin(m, t)
        vrel = v - jnp.cross(OMEGA_Z(e), r)
        assert abs(vrel @ m.forward(t) - 15.0) < 1e-9
    # A rhumb line cannot cross the pole: a message, never NaN.
    m = sj.RhumbLine(89.9, 0.0, 0.0, 100.0)
    with pytest.raises(Exception, match="pole"):
        jax.block_until_ready(kin(m, 1000.0))


def test_course_through_pole():
    # A meridian great circle over the pole: inertial kinematics regular; East/
    # North quantities fail with a message exactly at the pole, never NaN.
    m = sj.Course(
        89.0, 0.0, 0.0, 100.0, (sj.SpeedChange(0.0, 0.0, 1.0),), (sj.Turn(0.0, 0.0),)
    )
    t_pole = np.deg2rad(1.0) * m.earth.R / 100.0
    for t in (t_pole - 10.0, t_pole, t_pole + 10.0):
        r, v, a = kin(m, t)
        assert jnp.all(jnp.isfinite(jnp.concatenate([r, v, a])))
    assert np.isfinite(horizontal(m, t_pole - 10.0).vdot)
    start_at_pole = sj.Course(
        90.0, 0.0, 180.0, 10.0, (sj.SpeedChange(0.0, 0.0, 1.0),), (sj.Turn(0.0, 0.0),)
    )
    with pytest.raises(Exception, match="pole"):
        jax.block_until_ready(horizontal(start_at_pole, 0.0).psi)


# -- short-period motion ---------------------------------------------------------


def _perturbations(roll, heave, vibration):
    # One pytree structure for all composites below: compiled once.
    return (
        sj.Roll(roll, 10.0),
        sj.Heave(heave, 8.0),
        sj.Vibration([[0.0, vibration, 0.0]], [50.0]),
    )


def test_heave_and_roll():
    e = sj.Earth()
    rest = sj.AtRest(45.0)
    roll = sj.Composite(rest, _perturbations(5.0, 1.5, 0.0))
    r, v, a = kin(roll, 2.0)
    # (at t = 2 s the roll angle is not zero, so subtract its vertical part)
    r = r - (10.0 * (np.cos(np.deg2rad(5.0) * np.sin(0.4 * np.pi)) - 1)) * r / e.R
    assert abs(jnp.linalg.norm(r) - e.R - 1.5) < 1e-6  # |R| varies
    radial = (a - kin(rest, 2.0)[2]) @ (r / jnp.linalg.norm(r))
    th = lambda t: np.deg2rad(5.0) * jnp.sin(2 * np.pi * t / 10.0)
    up = jax.grad(jax.grad(lambda t: 10.0 * (jnp.cos(th(t)) - 1)))(2.0)
    assert abs(radial - (-1.5 * (2 * np.pi / 8) ** 2 + up)) < 1e-4
    # Roll 5 deg / 10 s seen 10 m up, ship heading north: A swings east-west,
    # x_E = 10 sin(theta); the extra horizontal acceleration is its second
    # derivative (to Coriolis and curvature terms, < 1e-3 of it).
    xe = jax.grad(jax.grad(lambda t: 10.0 * jnp.sin(th(t))))
    for t in (1.0, 2.5, 7.0):
        d = east_north(roll, t) - east_north(rest, t)
        assert abs(d - float(xe(t))) < 1e-3 * 0.35
    # Transported frame of A: the correction keeps psi within the carrier's
    # psi to ~ the longitude swing (1.6e-6 rad here), and the frame untwisted.
    dpsi = horizontal(roll, 2.5).psi - horizontal(rest, 2.5).psi
    assert 1e-8 < abs(dpsi) < 2e-6


def test_vibration_superposes():
    m = sj.Composite(sj.AtRest(10.0), _perturbations(0.0, 0.0, 1e-4))
    t = 0.013
    d = east_north(m, t) - east_north(sj.AtRest(10.0), t)
    # left = west for a north heading
    expect = complex(1e-4 * (2 * np.pi * 50) ** 2 * np.sin(2 * np.pi * 50 * t))
    assert abs(d - expect) < 1e-6 * abs(expect) + 1e-9


def test_ship_scenario(course):
    s = sj.ship_scenario()
    h = horizontal(s, 1900.0)
    assert np.isfinite(h.vdot) and abs(h.vdot) > 0.01
    lat = np.rad2deg(float(h.lat))
    assert 45.0 < lat < 45.3
    # C^1: the scenario carrier's jerk is continuous (checked above); the roll
    # adds a smooth sine.
    assert abs(s.carrier.heading_at(3600.0) - np.deg2rad(90.0)) < 1e-14


# -- recorded trajectory -----------------------------------------------------------


def test_recorded_track_replays():
    great = sj.RhumbLine(40.0, 10.0, 60.0, 12.0, (sj.SpeedChange(100.0, -4.0, 200.0),))
    ts = jnp.linspace(0.0, 600.0, 121)
    lat, lon = jax.vmap(great._latlon_fixed)(ts)
    rec = sj.RecordedTrack(ts, np.rad2deg(lat), np.rad2deg(lon))
    for t in (123.4, 301.0):
        r1, v1, a1 = kin(rec, t)
        r0, v0, a0 = kin(great, t)
        # Spline error h^4 f''''/384 with 5 s samples: ~5e-5 m.
        assert jnp.linalg.norm(r1 - r0) < 1e-4
        assert jnp.linalg.norm(v1 - v0) < 1e-4
        assert jnp.linalg.norm(a1 - a0) < 1e-4
    assert abs(horizontal(rec, 301.0).psi - horizontal(great, 301.0).psi) < 1e-11


# -- bad input ------------------------------------------------------------------


@pytest.mark.parametrize(
    "build, name",
    [
        (lambda: sj.AtRest(91.0), "lat"),
        (lambda: sj.Course(-90.5), "lat"),
        (lambda: sj.Course(10.0, speed=-1.0), "speed"),
        (lambda: sj.SpeedChange(0.0, 1.0, -5.0), "duration"),
        (
            lambda: sj.Course(
                0.0, speed=2.0, speed_changes=(sj.SpeedChange(0.0, -3.0, 5.0),)
            ),
            "speed_changes",
        ),
        (lambda: sj.Turn(0.0, 90.0, rate=-1.0), "rate"),
        (lambda: sj.Roll(5.0, -10.0), "period"),
        (lambda: sj.RecordedTrack([0.0, 2.0, 1.0], [0.0] * 3, [0.0] * 3), "times"),
        (
            lambda: sj.RecordedTrack([0.0, 1.0, 2.0], [0.0, np.nan, 0.0], [0.0] * 3),
            "lat",
        ),
    ],
)
def test_bad_input_names_argument(build, name):
    with pytest.raises(ValueError, match=f"`{name}`"):
        build()


def test_traced_bad_latitude_raises():
    f = jax.jit(lambda lat: sj.AtRest(lat).position(0.0))
    with pytest.raises(Exception, match="lat"):
        jax.block_until_ready(f(95.0))


# -- jit / vmap / grad ------------------------------------------------------------


def test_vmap_over_motions_and_grad():
    lats = jnp.array([0.0, 30.0, 60.0])
    out = jax.jit(
        jax.vmap(lambda lat: sj.RhumbLine(lat, 0.0, 45.0, 10.0).horizontal(600.0).vdot)
    )(lats)
    single = jnp.array(
        [horizontal(sj.RhumbLine(float(x), 0.0, 45.0, 10.0), 600.0).vdot for x in lats]
    )
    np.testing.assert_allclose(out, single, rtol=1e-12)
    batch = jax.vmap(lambda lat: sj.AtRest(lat))(lats)
    v = jax.vmap(lambda m: m.horizontal(10.0).v)(batch)
    np.testing.assert_allclose(
        jnp.abs(v),
        float(sj.Earth().Omega * sj.Earth().R) * np.cos(np.deg2rad(lats)),
        rtol=1e-3,
    )
    # Differentiable in parameters: d|R_east|/d speed against central differences.
    pos = jax.jit(lambda V: sj.RhumbLine(20.0, 0.0, 30.0, V).position(500.0)[1])
    g = jax.jit(jax.grad(pos))(10.0)
    fd = (pos(10.0 + 1e-3) - pos(10.0 - 1e-3)) / 2e-3
    assert abs(g - fd) < 1e-6 * abs(fd)


def test_plot_track(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from schuler_jax import plot_track

    rhumb = sj.RhumbLine(40.0, 10.0, 60.0, 12.0)
    ax = plot_track([rhumb, sj.AtRest(40.0, 10.0)], jnp.linspace(0.0, 600.0, 11))
    assert "[deg" in ax.get_xlabel() and ax.get_legend() is not None
    ax.figure.savefig(tmp_path / "track.png")
