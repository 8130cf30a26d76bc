"""Bucerius (1950): exact free fall and throw on the rotating Earth.

Every comparison is component by component (south, east, up), each with its own
relative tolerance, so that the micrometre south deviation is tested as hard as
the centimetre east deviation.
"""

import json
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _finite_differences import assert_derivative_close, ridders
from hypothesis import example, given, settings, strategies as st

from schuler_jax import (
    FreeFall,
    aim_throw,
    classical_deviation,
    east_coriolis_leading,
    landing,
    landing_sensitivity,
    landing_time,
    solve_freefall,
)
from schuler_jax.cli import main
from schuler_jax.freefall import (
    G_BAR,
    OMEGA_EARTH,
    eta_as_printed,
    printed_trajectory,
    residual_eq3,
)

W, G = OMEGA_EARTH, G_BAR
LAT45 = math.radians(45.0)
COMPONENTS = ("south", "east", "up")


def assert_components(actual, desired, rel, floor, what=""):
    """|a_i - d_i| <= rel |d_i| + floor_i for each component i separately."""
    a, d = np.asarray(actual, dtype=float), np.asarray(desired, dtype=float)
    f = np.broadcast_to(np.asarray(floor, dtype=float), d.shape)
    err = np.abs(a - d)
    bad = err > rel * np.abs(d) + f
    if bad.any():
        idx = tuple(np.argwhere(bad)[0])
        comp = COMPONENTS[idx[-1]]
        raise AssertionError(
            f"{what}: {comp} component off at {idx}: {a[idx]!r} vs {d[idx]!r} "
            f"(relative error {err[idx] / max(abs(d[idx]), 1e-300):.3e})"
        )


def natural_sizes(ff: FreeFall, T: float) -> np.ndarray:
    """Leading-order size of each deviation component over a flight of T s."""
    s, c = abs(math.sin(ff.latitude)), abs(math.cos(ff.latitude))
    w, g, h, u = abs(float(ff.omega)), float(ff.g), float(ff.height), float(ff.v0)
    th = w * T
    cb, cd = abs(float(ff.cos_beta)), abs(float(ff.cos_delta))
    core = th**2 * (g * T**2 + h)
    vel = u * T * (cb * th + cd * th**2)
    east = u * T * (cb * th**2 + cd * th) + c * g * T**2 * th
    sizes = np.array([s * (vel + c * core), east, c * (vel + c * core)])
    # A component that vanishes with sin(lat) (the south deviation at the
    # equator) is still computed with the absolute error of the whole state:
    # its scale is never taken below 1e-6 of the largest component (at
    # lat ~ 1e-295 it would be subnormal, and no float64 solver resolves that).
    return np.maximum(sizes, 1e-6 * sizes.max())


@pytest.fixture(scope="module")
def position():
    return eqx.filter_jit(lambda ff, t, model="exact": ff.position(t, model))


@pytest.fixture(scope="module")
def deviation():
    return eqx.filter_jit(lambda ff, t, model="exact": ff.deviation(t, model))


# -- strategies ---------------------------------------------------------------

heights = st.floats(0.0, 4.0).map(lambda x: 10.0**x)  # 1 m .. 10 km
lats = st.floats(-89.0, 89.0)
speeds = st.one_of(st.just(0.0), st.floats(0.0, 2.5).map(lambda x: 10.0**x))
elevations = st.floats(-80.0, 89.0)
azimuths = st.floats(-180.0, 180.0)


def make(h, lat_deg, v0, elev_deg, az_deg, **kw):
    return FreeFall.from_angles(
        h, math.radians(lat_deg), v0, math.radians(elev_deg), math.radians(az_deg), **kw
    )


# -- closed forms (18), corrected (20) against the diffrax solution of (3) -----


@settings(max_examples=6)
@given(heights, lats, speeds, elevations, azimuths)
@example(100.0, 45.0, 0.0, 90.0, 0.0)  # the classical drop
@example(1000.0, -60.0, 0.0, 90.0, 0.0)  # a mine shaft, southern hemisphere
@example(1.0, 45.0, 100.0, 89.0, 0.0)  # near-vertical throw
@example(50.0, 10.0, 300.0, 30.0, 60.0)  # a long oblique throw
@example(1.0, 8.955642187522527e-296, 0.0, 0.0, 0.0)  # south ~ 1e-308 (subnormal)
def test_closed_form_matches_ode(position, deviation, h, lat, v0, elev, az):
    ff = make(h, lat, v0, elev, az)
    t_land = float(landing_time(ff))
    ts = t_land * jnp.array([0.25, 0.5, 0.75, 1.0])
    sol = solve_freefall(ff, ts, stop_at_landing=False)
    assert sol.result == diffrax.RESULTS.successful
    size = natural_sizes(ff, t_land)
    # The deviation from the parabola: where all the physics is.
    assert_components(sol.deviation, deviation(ff, ts), 1e-9, 1e-12 * size, "deviation")
    # The position itself (up only before the landing, where it is not ~0).
    exact = position(ff, ts)
    assert_components(sol.position, exact, 1e-9, 1e-12 * size, "position")
    # (The solver's own landing event is tested through the CLI, --method ode.)


@pytest.fixture(scope="module")
def residuals():
    # One compilation for both: (3) applied to the exact solution and to (20)
    # as printed.
    f = eqx.filter_jit(
        lambda ff, t: (residual_eq3(ff, t), residual_eq3(ff, t, printed_trajectory))
    )
    return lambda ff, t: f(ff, jnp.asarray(t))  # a Python float would be static


def test_printed_eta_line_violates_eq3(residuals):
    # A vertical throw: the printed eta line of (20) starts with half the
    # Coriolis acceleration (3) demands, and lands EAST; the truth lands west.
    ff = FreeFall(0.0, LAT45, 50.0)
    expected = float(W * ff.v0 * ff.cos_delta)  # residual of eta'' at t = 0
    for t in (0.0, 3.0, 7.0):
        good, bad = residuals(ff, t)
        assert np.all(np.abs(np.asarray(good)) < 1e-15 * G)
        assert abs(float(bad[1])) > 0.5 * expected  # ~ 2.6e-3 m/s^2
    np.testing.assert_allclose(residuals(ff, 0.0)[1][1], expected, rtol=1e-12)
    t = landing_time(ff)
    assert float(eta_as_printed(ff, t)) > 0 > float(ff.position(t)[1])


def test_throw_satisfies_eq3_and_initial_conditions(residuals):
    ff = make(300.0, 30.0, 20.0, 40.0, 120.0)
    for t in (0.0, 1.0, 5.0):
        assert np.all(np.abs(np.asarray(residuals(ff, t)[0])) < 1e-15 * G)
    np.testing.assert_array_equal(ff.position(0.0), [0.0, 0.0, 300.0])
    v0 = ff.v0 * jnp.stack([ff.cos_alpha, ff.cos_beta, ff.cos_gamma])
    np.testing.assert_allclose(ff.velocity(0.0), v0, rtol=1e-15, atol=1e-15)


# -- an independent float64 reference: the Taylor series of (3) ------------------


def taylor_deviation(ff: FreeFall, t: float, order: int = 80) -> np.ndarray:
    """Deviation from the parabola by the Taylor series of the ODE (3) itself.

    d'' = M (p + d) + C (p' + d') with p the parabola (a quadratic), so with
    d = sum d_n t^n: (n+2)(n+1) d_{n+2} = M d_n + (n+1) C d_{n+1} + F_n. No
    closed form is used; no large terms cancel.
    """
    s, c = math.sin(ff.latitude), math.cos(ff.latitude)
    w, g, h, u = float(ff.omega), float(ff.g), float(ff.height), float(ff.v0)
    M = w**2 * np.array([[s * s, 0, s * c], [0, 1, 0], [s * c, 0, c * c]])
    C = 2 * w * np.array([[0, s, 0], [-s, 0, -c], [0, c, 0]])
    dirn = np.array([float(ff.cos_alpha), float(ff.cos_beta), float(ff.cos_gamma)])
    p0, p1, p2 = np.array([0, 0, h]), u * dirn, np.array([0, 0, -g / 2])
    F = [M @ p0 + C @ p1, M @ p1 + 2 * C @ p2, M @ p2]
    d = [np.zeros(3), np.zeros(3)]
    for n in range(order):
        Fn = F[n] if n < 3 else 0.0
        d.append((M @ d[n] + (n + 1) * C @ d[n + 1] + Fn) / ((n + 2) * (n + 1)))
    return sum(dn * t**n for n, dn in reversed(list(enumerate(d))))


@pytest.mark.parametrize(
    "case",
    [
        dict(h=100.0, lat=45.0, v0=0.0, el=90.0, az=0.0, omega=W),
        dict(h=1000.0, lat=-72.0, v0=0.0, el=90.0, az=0.0, omega=W),
        dict(h=0.0, lat=30.0, v0=80.0, el=90.0, az=0.0, omega=W),
        dict(h=20.0, lat=60.0, v0=200.0, el=35.0, az=-40.0, omega=W),
        # omega t ~ 0.3 and ~ 1.3: both branches of the switched functions.
        dict(h=500.0, lat=40.0, v0=30.0, el=60.0, az=100.0, omega=3e-2),
        dict(h=2000.0, lat=-20.0, v0=0.0, el=90.0, az=0.0, omega=6e-2),
    ],
)
def test_closed_form_matches_taylor_series_of_eq3(deviation, case):
    ff = make(case["h"], case["lat"], case["v0"], case["el"], case["az"])
    ff = eqx.tree_at(lambda f: f.omega, ff, jnp.asarray(case["omega"]))
    T = float(landing_time(ff))
    size = natural_sizes(ff, T)
    for frac in (0.3, 1.0):
        t = frac * T
        assert_components(
            deviation(ff, jnp.asarray(t)),
            taylor_deviation(ff, t),
            1e-12,
            1e-15 * size,
            f"t = {t}",
        )


# -- limits -----------------------------------------------------------------------


def test_omega_zero_is_the_parabola(position):
    for ff in (FreeFall(100.0, 0.7, omega=0.0), make(5.0, 20.0, 30.0, 40.0, 70.0)):
        ff = eqx.tree_at(lambda f: f.omega, ff, jnp.asarray(0.0))
        ts = jnp.linspace(0.0, 4.0, 9)
        for model in ("exact", "coriolis", "sommerfeld"):
            np.testing.assert_array_equal(position(ff, ts, model), ff.parabola(ts))
        np.testing.assert_allclose(landing_time(ff), ff.parabola_time(), rtol=1e-15)
    # and omega -> 0 approaches it: east ~ omega, south ~ omega^2.
    dev = [FreeFall(100.0, 0.7, omega=w).deviation(4.0) for w in (1e-7, 0.5e-7)]
    ratio = np.asarray(dev[0]) / np.asarray(dev[1])
    np.testing.assert_allclose(ratio, [4.0, 2.0, 4.0], rtol=1e-6)


@pytest.mark.parametrize("lat", [90.0, -90.0])
def test_pole_has_no_east_deviation(lat):
    at_pole = landing(FreeFall.from_degrees(100.0, lat))
    at_45 = landing(FreeFall.from_degrees(100.0, 45.0))
    assert abs(float(at_pole.east)) < 1e-15 * float(at_45.east)
    assert abs(float(at_pole.south)) < 1e-15 * float(at_45.south)


@pytest.mark.parametrize("model,ref", [("series", "exact"), ("sommerfeld", "coriolis")])
def test_series_agree_to_their_truncation_order(deviation, model, ref):
    # (19) vs (18), (19a) vs the exact Coriolis-only solution: the remainder is
    # O(omega^4) in south and up and O(omega^5) in east, at fixed t.
    t = jnp.asarray(30.0)
    err = []
    for w in (2e-3, 1e-3):
        ff = eqx.tree_at(lambda f: f.omega, FreeFall(3000.0, 0.6), jnp.asarray(w))
        err.append(np.asarray(deviation(ff, t, ref) - deviation(ff, t, model)))
        rel = np.abs(err[-1] / np.asarray(deviation(ff, t, ref)))
        assert np.all(rel < 2 * (w * 30.0) ** 2 + 1e-12)
    np.testing.assert_allclose(err[0] / err[1], [16.0, 32.0, 16.0], rtol=0.01)


def test_leading_east_term_is_shared_and_south_differs_at_order_omega2():
    h = 100.0
    ff = FreeFall(h, LAT45)
    ex, co = landing(ff, "exact"), landing(ff, "coriolis")
    s, c = math.sin(LAT45), math.cos(LAT45)
    for ld in (ex, co):
        lead = float(east_coriolis_leading(ff, ld.t))
        assert abs(float(ld.east) / lead - 1) < 1e-6
    # The south deviations differ at order omega^2: exact (3/2) w^2 h^2 sc/g,
    # Coriolis-only (2/3) w^2 h^2 sc/g (Bucerius, after (19a)).
    np.testing.assert_allclose(ex.south, 1.5 * W**2 * h**2 * s * c / G, rtol=1e-4)
    np.testing.assert_allclose(co.south, 2 / 3 * W**2 * h**2 * s * c / G, rtol=1e-4)
    # Southern hemisphere: still east, and towards the equator (north).
    south_hemi = landing(FreeFall(h, -LAT45))
    assert float(south_hemi.east) > 0 > float(south_hemi.south)


def test_vertical_throw_west_and_fall_east_classical_magnitudes():
    throw = FreeFall(0.0, LAT45, 60.0)
    ld = landing(throw)
    assert float(ld.east) < 0
    classic = -4 / 3 * W * math.cos(LAT45) * 60.0**3 / G**2
    np.testing.assert_allclose(ld.east, classic, rtol=1e-6)
    np.testing.assert_allclose(classical_deviation(throw), classic, rtol=1e-15)
    fall = FreeFall(250.0, LAT45)
    ld = landing(fall)
    assert float(ld.east) > 0
    classic = W * math.cos(LAT45) * math.sqrt(8 * 250.0**3 / G) / 3
    np.testing.assert_allclose(ld.east, classic, rtol=1e-6)


# -- landing time and derivatives --------------------------------------------------


def test_landing_time_is_a_root_and_differentiable():
    ff = make(120.0, 50.0, 15.0, 30.0, 45.0)
    t = landing_time(ff)
    assert abs(float(ff.position(t)[2])) < 1e-12 * 120.0

    def t_of(h, lat, omega=W):
        return landing_time(FreeFall(h, lat, 15.0, *dirs(ff), omega=omega))

    grad = jax.jit(jax.grad(t_of, argnums=(0, 1)))
    g_h, g_lat = grad(120.0, 0.87)
    assert_derivative_close(float(g_h), lambda h: t_of(h, 0.87), 120.0, 1.0)
    # dt/dlat is ~1e-8 s/rad (the rotation's effect alone): compared absolutely.
    ref, err = ridders(lambda lat: t_of(120.0, lat), 0.87, 1e-2)
    assert abs(float(g_lat) - ref) <= max(1e-4 * abs(ref), 4 * err, 1e-15)
    # grad == jacfwd
    np.testing.assert_allclose(jax.jacfwd(t_of)(120.0, 0.87), g_h, rtol=1e-12)
    # At omega = 0 the throw's dt/dh is the parabola's 1/sqrt(vu^2 + 2 g h).
    vu = 15.0 * float(ff.cos_gamma)
    flat = grad(120.0, 0.87, 0.0)[0]
    np.testing.assert_allclose(flat, 1 / math.sqrt(vu**2 + 2 * G * 120.0))


def dirs(ff):
    return (float(ff.cos_alpha), float(ff.cos_beta), float(ff.cos_gamma))


def test_east_deviation_sensitivity_matches_finite_differences():
    ff = FreeFall(200.0, 0.8)
    sens = landing_sensitivity(ff).east
    east = lambda h, lat: float(landing(FreeFall(h, lat)).east)
    assert_derivative_close(
        float(sens.height), lambda h: east(h, 0.8), 200.0, 1.0, rtol=1e-7
    )
    assert_derivative_close(
        float(sens.latitude), lambda lat: east(200.0, lat), 0.8, 1e-2, rtol=1e-7
    )
    # leading order: east = (1/3) w cos(lat) sqrt(8 h^3/g) => d/dh = 3/2 east/h
    np.testing.assert_allclose(sens.height, 1.5 * east(200.0, 0.8) / 200.0, rtol=1e-5)


def test_vmap_and_jit_over_heights():
    hs = jnp.array([10.0, 100.0, 1000.0])
    east = jax.jit(jax.vmap(lambda h: landing(FreeFall(h, LAT45)).east))(hs)
    one = [float(landing(FreeFall(float(h), LAT45)).east) for h in hs]
    np.testing.assert_allclose(east, one, rtol=1e-14)


def test_aim_throw_hits_the_target_that_flat_earth_aim_misses():
    aim = aim_throw(10.0, LAT45, 300.0, 2000.0, 4000.0)
    assert float(aim.miss) < 1e-6
    np.testing.assert_allclose(aim.landing.south, 2000.0, rtol=1e-12)
    np.testing.assert_allclose(aim.landing.east, 4000.0, rtol=1e-12)
    flat = aim_throw(10.0, LAT45, 300.0, 2000.0, 4000.0, omega=0.0)
    rotating = landing(
        FreeFall.from_angles(10.0, LAT45, 300.0, flat.elevation, flat.azimuth)
    )
    miss = math.hypot(float(rotating.south) - 2000.0, float(rotating.east) - 4000.0)
    assert miss > 1.0  # rotation moves a 4.5 km shot by metres


# -- bad input ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "kwargs,name",
    [
        (dict(height=-1.0, latitude=0.5), "`height`"),
        (dict(height=0.0, latitude=0.5), "`height`"),
        (dict(height=0.0, latitude=0.5, v0=5.0, cos_gamma=-1.0), "`height`"),
        (dict(height=10.0, latitude=1.6), "`latitude`"),
        (dict(height=10.0, latitude=0.5, v0=3.0, cos_alpha=0.6), "`cos_alpha`"),
        (dict(height=10.0, latitude=0.5, g=0.0), "`g`"),
        (dict(height=10.0, latitude=0.5, v0=-2.0), "`v0`"),
        (dict(height=float("nan"), latitude=0.5), "`height`"),
    ],
)
def test_bad_input_names_the_argument(kwargs, name):
    with pytest.raises(ValueError, match=name):
        FreeFall(**kwargs)


def test_no_landing_within_horizon():
    with pytest.raises(ValueError, match="`horizon`"):
        landing(FreeFall(1000.0, 0.5, horizon=10.0))
    with pytest.raises(ValueError, match="`horizon`"):
        # (v0 = 1e4 m/s, as here before, is now refused as above the model's range)
        landing(FreeFall(1.0, 0.5, 300.0, horizon=30.0))  # 2 v0/g ~ 61 s
    with pytest.raises(ValueError, match="`v0`"):
        landing(FreeFall(10.0, 0.5, 1.0, 1.0, 0.0, 0.0), "series")


def test_bad_traced_input_raises_at_run_time():
    f = jax.jit(lambda h: FreeFall(h, 0.5).height)
    assert float(f(3.0)) == 3.0
    with pytest.raises(Exception, match="height"):
        jax.block_until_ready(f(-3.0))


# -- command line --------------------------------------------------------------------


def run_cli(capsys, *argv):
    rc = main(["freefall", *argv])
    out, err = capsys.readouterr()
    return rc, out, err


def test_cli_json_contract(capsys):
    rc, out, _ = run_cli(capsys, "--height", "100", "--lat", "45", "--json")
    assert rc == 0
    data = json.loads(out)
    ff = FreeFall.from_degrees(100.0, 45.0)
    ex, som = landing(ff), landing(ff, "sommerfeld")
    np.testing.assert_allclose(data["t_land"], ex.t, rtol=1e-15)
    np.testing.assert_allclose(data["south"], ex.south, rtol=1e-15)
    np.testing.assert_allclose(data["east"], ex.east, rtol=1e-15)
    np.testing.assert_allclose(
        data["east_coriolis_leading"], G * ex.t**3 * W * math.cos(LAT45) / 3, rtol=1e-14
    )
    np.testing.assert_allclose(data["east_sommerfeld"], som.east, rtol=1e-15)
    np.testing.assert_allclose(data["south_sommerfeld"], som.south, rtol=1e-15)
    assert "(18)" in data["method"]
    # (19a) at its own landing time: the centrifugal terms change the south one.
    assert data["south"] / data["south_sommerfeld"] == pytest.approx(9 / 4, rel=1e-3)


def test_cli_vertical_throw_ode_agrees_with_exact(capsys):
    argv = ("--height", "0", "--lat", "45", "--v0", "50", "--json")
    exact = json.loads(run_cli(capsys, *argv)[1])
    rc, out, _ = run_cli(capsys, *argv, "--method", "ode")
    ode = json.loads(out)
    assert rc == 0 and "(20)" in exact["method"] and "diffrax" in ode["method"]
    assert exact["east"] < 0
    for key in ("t_land", "south", "east"):
        np.testing.assert_allclose(ode[key], exact[key], rtol=1e-9)


@pytest.mark.parametrize(
    "argv,name",
    [
        (("--height", "-5", "--lat", "45"), "`height`"),
        (("--height", "0", "--lat", "45"), "`height`"),
        (("--height", "10", "--lat", "91"), "`--lat`"),  # issue 18: not latitude_deg
        (("--height", "10", "--lat", "45", "--v0", "3", "--cos-beta", "0.5"), "norm"),
        (("--height", "1000", "--lat", "45", "--horizon", "5"), "`horizon`"),
    ],
)
def test_cli_bad_input_exits_2(capsys, argv, name):
    rc, _, err = run_cli(capsys, *argv)
    assert rc == 2
    assert name in err and "error" in err
