"""The range of validity of Bucerius's uniform-gravity model, and why it is where
it is: refused launches name the argument, its value and its range, eagerly and
under jit; within the range the model agrees with a point-mass Earth to about
1 % in landing time and east deviation (but not in the order-omega^2 south
deviation, which the real field's gradient changes).
"""

import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from schuler_jax import FreeFall, landing
from schuler_jax.freefall import G_BAR, OMEGA_EARTH, R_EARTH

Z_MAX = R_EARTH / 200  # 31855 m
V_MAX = math.sqrt(0.01 * G_BAR * R_EARTH)  # 790.43 m/s


# -- refusal ------------------------------------------------------------------


@pytest.mark.parametrize(
    "args,kwargs,pieces",
    [
        # issue 18: `freefall --height 1e7` gave 490 km east
        ((1e7, 0.7), {}, ["`height`", "1e+07", "31855", "1 %"]),
        ((1e12, 0.7), {}, ["`height`", "1e+12", "31855"]),
        ((Z_MAX * 1.001, 0.7), {}, ["`height`", "[0, 31855] m"]),
        # issue 18: `--v0 1e5` gave -3.1e8 m south
        ((100.0, 0.7, 1e5), {}, ["`v0`", "100000", "[0, 790.431] m/s", "orbital"]),
        ((0.0, 0.7, 800.0, 0.0, 1.0, 0.0), {}, ["`v0`", "800", "790.431"]),
        # within both limits, but the apex is too high
        ((30000.0, 0.7, 300.0), {}, ["`v0` * `cos_gamma`", "34588.7", "190.742"]),
    ],
)
def test_outside_the_range_is_refused_naming_argument_value_and_range(
    args, kwargs, pieces
):
    with pytest.raises(ValueError) as err:
        FreeFall(*args, **kwargs)
    for piece in pieces:
        assert piece in str(err.value)


def test_the_range_ends_at_its_stated_limits():
    ff = FreeFall(Z_MAX, 0.7)  # exactly R/200 from rest
    np.testing.assert_allclose(ff.max_height, Z_MAX, rtol=1e-15)
    np.testing.assert_allclose(ff.max_speed, V_MAX, rtol=1e-15)
    # The fastest throw is horizontal, or vertical from the ground (apex R/200).
    FreeFall(Z_MAX, 0.7, V_MAX, 0.0, 1.0, 0.0)
    FreeFall(0.0, 0.7, V_MAX * (1 - 1e-12))
    FreeFall.from_angles(100.0, 0.7, 500.0, -1.2, 0.3)  # downward: apex = height
    # The limits scale with the planet: on a 100x larger one, 3 km is fine.
    FreeFall(3e6, 0.7, radius=100 * R_EARTH)
    with pytest.raises(ValueError, match="`radius`"):
        FreeFall(10.0, 0.7, radius=-1.0)


@pytest.mark.parametrize(
    "h,v,name",
    [(1e7, 0.0, "`height`"), (100.0, 1e5, "`v0`"), (30000.0, 300.0, "apex")],
)
def test_outside_the_range_is_refused_under_jit(h, v, name):
    f = eqx.filter_jit(lambda h, v: FreeFall(h, 0.7, v).height)
    assert float(f(jnp.asarray(100.0), jnp.asarray(10.0))) == 100.0
    with pytest.raises(Exception, match=name) as err:
        f(jnp.asarray(h), jnp.asarray(v)).block_until_ready()
    assert "R/200" in str(err.value) or "sqrt(g R)/10" in str(err.value)


# -- why there: the model against a point-mass Earth ----------------------------------


def point_mass_landing(h, lat_geographic_guess, v0=0.0, elev=90.0, az=0.0):
    """Landing of a body on a rotating spherical point-mass Earth (inverse-square
    gravity), in Bucerius's local frame: the plumb line at the launch point is
    e3, the ground is the sphere through it. Returns the FreeFall with the same
    g_bar and geographic latitude, and (t, south, east) of the full model.
    """
    R, w = R_EARTH, OMEGA_EARTH
    phic = math.radians(lat_geographic_guess)
    P = R * np.array([math.cos(phic), 0.0, math.sin(phic)])
    GM = 9.82 * R**2
    geff = -GM * P / R**3 + w**2 * np.array([P[0], P[1], 0.0])
    gbar = float(np.linalg.norm(geff))
    e3 = -geff / gbar
    e2 = np.array([0.0, 1.0, 0.0])
    e1 = np.cross(e2, e3)
    ff = FreeFall.from_angles(
        h, math.asin(e3[2]), v0, math.radians(elev), math.radians(az), g=gbar
    )
    dirn = [float(ff.cos_alpha), float(ff.cos_beta), float(ff.cos_gamma)]
    u = v0 * (dirn[0] * e1 + dirn[1] * e2 + dirn[2] * e3)

    def rhs(t, y):
        Y, V = y[:3], y[3:]
        # g(P + Y) - g(P) without cancellation: |P + Y|^2 / R^2 = 1 + s.
        s = (2 * P @ Y + Y @ Y) / R**2
        f = math.expm1(-1.5 * math.log1p(s))
        dg = -GM / R**3 * (P * f + Y * (1 + f))
        a = geff + dg + w**2 * np.array([Y[0], Y[1], 0.0]) - 2 * np.cross([0, 0, w], V)
        return np.concatenate([V, a])

    def ground(t, y):
        Y = y[:3]
        return (2 * P @ Y + Y @ Y) / (R + np.linalg.norm(P + Y))

    ground.terminal, ground.direction = True, -1
    sol = solve_ivp(
        rhs,
        (0.0, 1e4),
        np.concatenate([h * e3, u]),
        method="DOP853",
        rtol=1e-13,
        atol=1e-12,
        events=ground,
    )
    Y = sol.y_events[0][0][:3]
    return ff, (sol.t_events[0][0], Y @ e1, Y @ e2)


def test_a_drop_lands_early_by_five_sixths_h_over_R():
    # Uniform gravity is stronger than the real field above the ground.
    h = 1000.0
    ff, (t, _, east) = point_mass_landing(h, 45.0)
    ld = landing(ff)
    # (to relative O(w^2 R/g) = 3e-3: the centrifugal part of g_bar does not
    # fall off with height)
    np.testing.assert_allclose((t - float(ld.t)) / t, 5 / 6 * h / R_EARTH, rtol=5e-3)
    assert abs(float(ld.east) / east - 1) < h / R_EARTH


@pytest.mark.parametrize(
    "h,v0,elev,az",
    [
        (Z_MAX, 0.0, 90.0, 0.0),  # the highest drop
        (0.0, 790.0, 90.0, 0.0),  # the fastest vertical throw
        (10.0, 790.0, 45.0, 90.0),  # the longest lob, 64 km east
        (31800.0, 790.0, 0.0, 90.0),  # horizontal from the top
    ],
)
def test_at_the_limits_the_dropped_terms_are_about_one_percent(h, v0, elev, az):
    ff, (t, _, east) = point_mass_landing(h, 45.0, v0, elev, az)
    ld = landing(ff)
    # Landing time and east deviation (or range): within 1 % at the corners.
    assert abs(float(ld.t) / t - 1) < 1e-2
    assert abs(float(ld.east) / east - 1) < 1e-2
    # ... and not far inside it: the limits are not needlessly tight.
    assert abs(float(ld.t) / t - 1) > 2e-3


def test_the_south_deviation_is_the_models_not_the_earths():
    # Order omega^2, like the south-up coupling of the real field's gradient
    # that uniform gravity drops: a point-mass Earth drops a body
    # 4 w^2 h^2 sc/g south, Bucerius's model (3/2) w^2 h^2 sc/g.
    h = 100.0
    ff, (_, south, _) = point_mass_landing(h, 45.0)
    s, c = math.sin(float(ff.latitude)), math.cos(float(ff.latitude))
    k = OMEGA_EARTH**2 * h**2 * s * c / float(ff.g)
    np.testing.assert_allclose(south, 4 * k, rtol=5e-3)  # to O(w^2 R/g)
    np.testing.assert_allclose(landing(ff).south, 1.5 * k, rtol=1e-3)
