"""Where and when a fall or throw lands, its sensitivities, and the throw that
lands on a given ground point, for the solutions of Bucerius (1950).
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from .._custom_types import Array, Float, Scalar, ScalarLike, Vector3
from .._validate import as_scalar, check, finite, is_concrete, positive
from ._model import G_BAR, FreeFall, Model, check_model, require

# ---------------------------------------------------------------------------
# Landing time: Newton on stop-gradient'ed values, then one implicit step
# ---------------------------------------------------------------------------

_GRID = 256  # log-spaced scan for the first downward crossing
_POLISH_ITERS = 48  # Newton kept in the bracket; bisection alone: 2^-48


def _landing_core(ff: FreeFall, model: str):
    ffc = jax.lax.stop_gradient(ff)
    pos_c = lambda t: ffc.position(t, model)
    zdz = lambda t: jax.jvp(lambda s: pos_c(s)[2], (t,), (jnp.ones_like(t),))

    # 1. The first downward crossing of zeta = 0 on a log-spaced grid from
    # 1e-3 of the parabola's flight time to the horizon (spacing 7 % for a 100 m
    # fall and a one-day horizon: only a dip below ground and back up within
    # one spacing could hide an earlier landing).
    t_p = ffc.parabola_time()
    t_lo = 1e-3 * jnp.minimum(t_p, ffc.horizon)
    u = jnp.linspace(0.0, 1.0, _GRID)
    grid = t_lo * (ffc.horizon / t_lo) ** u
    below = pos_c(grid)[:, 2] <= 0
    found = jnp.any(below)
    k = jnp.argmax(below)
    b = grid[k]
    a = jnp.where(k > 0, grid[jnp.maximum(k - 1, 0)], 0.0)

    # 2. Newton inside the bracket (bisection where Newton would leave it),
    # from the parabola's landing if it lies inside, on stop_gradient'ed values.
    def polish(_, abt):
        a, b, t = abt
        z, dz = zdz(t)
        a, b = jnp.where(z > 0, t, a), jnp.where(z > 0, b, t)
        t_new = t - z / jnp.where(dz != 0, dz, 1.0)
        inside = (t_new > a) & (t_new < b) & (dz != 0)
        return a, b, jnp.where(inside, t_new, (a + b) / 2)

    t0 = jnp.where((t_p > a) & (t_p < b), t_p, (a + b) / 2)
    _, _, t = jax.lax.fori_loop(0, _POLISH_ITERS, polish, (a, b, t0))
    p, v = jax.jvp(pos_c, (t,), (jnp.ones_like(t),))
    ok = (
        found
        & jnp.isfinite(t)
        & (t > 0)
        & (t <= ffc.horizon)
        & (v[2] < 0)
        & (jnp.abs(p[2]) <= 1e-10 * ffc.length_scale(t))
    )
    # One implicit-function step: its value is t (zeta(t) = 0 to round-off), its
    # derivative -d(zeta)/d(params) / zeta'(t), exactly the implicit derivative.
    # The landing point follows to first order in the (round-off) step.
    p_live = ff.position(t, model)
    dz = jnp.where(ok, v[2], -1.0)
    t_star = t - p_live[2] / dz
    return t_star, ok, p_live + v * (t_star - t)


_landing_core_jit = eqx.filter_jit(_landing_core)


def landing_time(ff: FreeFall, model: Model = "exact") -> Scalar:
    """Landing time [s], the root of $\\zeta(t) = 0$ for the solution `model`.

    Newton's method kept inside a bracket (fixed iterations, no gradient), then one implicit step, so `grad` gives the exact implicit
    derivative without differentiating the iteration. The root is bracketed as the
    first downward crossing on a log-spaced grid of 256 times up to `horizon`
    (so an earlier landing hides only if the body dips below ground and back up
    between two of them).

    Raises `ValueError` (or, under `jit`, a run-time error) naming `horizon` if
    the body does not come down within `ff.horizon` seconds.
    """
    return _landing_checked(ff, model)[0]


def _landing_checked(ff: FreeFall, model: str):
    check_model(model, ff.v0)
    t, ok, p = _landing_core_jit(ff, model)
    within = f" = {float(ff.horizon)} s" if is_concrete(ff.horizon) else " seconds"
    msg = (
        "`horizon` must be longer than the flight: the body does not come down to "
        f"the ground (zeta = 0, model {model!r}) within `horizon`{within} (raise "
        "`horizon`, or lower `v0`)"
    )
    t = require(
        t,
        ok,
        lambda: (
            msg
            + (
                f"; the landing-time estimate [s] is {float(t)}."
                if bool(jnp.isfinite(t))
                else "."
            )
        ),
        msg,
    )
    return t, p


class Landing(eqx.Module):
    """Where and when a fall or throw lands.

    **Fields:**

    - `t`: landing time [s].
    - `south`, `east`: landing point [m] (west is negative east).
    - `position`: (south, east, up) at `t` [m]; up is 0 to round-off.
    """

    t: Scalar
    south: Scalar
    east: Scalar
    position: Vector3


def landing(ff: FreeFall, model: Model = "exact") -> Landing:
    """Landing time and point of the solution `model` (see `FreeFall.position`).

    Differentiable in every field of `ff` (implicitly through the landing time).
    """
    t, p = _landing_checked(ff, model)
    return Landing(t=t, south=p[0], east=p[1], position=p)


# ---------------------------------------------------------------------------
# The textbook deviations, for comparison
# ---------------------------------------------------------------------------


def east_coriolis_leading(ff: FreeFall, t: Float[Array, "*t"]) -> Float[Array, "*t"]:
    """Leading east deviation of a fall from rest,
    $\\tfrac13 \\bar g t^3 \\omega\\cos\\varphi$ [m] at time `t` [s], shared by the
    exact and Coriolis-only solutions (Bucerius (19), (19a)). A throw deviates
    otherwise.
    """
    return ff.g * t**3 * ff.omega * jnp.cos(ff.latitude) / 3


def classical_deviation(ff: FreeFall) -> Scalar:
    """The textbook leading-order east deviation at landing [m], from rest or for a
    vertical throw from the ground.

    Fall from height $h$: $+\\tfrac13\\omega\\cos\\varphi\\sqrt{8h^3/\\bar g}$ (east).
    Vertical throw with speed $v_0$ from $h = 0$:
    $-\\tfrac43\\omega\\cos\\varphi\\, v_0^3/\\bar g^2$ (west). For other launches the
    formula for the matching case is returned: the fall if `v0` = 0, the throw
    otherwise (the height is then ignored).
    """
    c = jnp.cos(ff.latitude)
    fall = ff.omega * c * jnp.sqrt(8 * ff.height**3 / ff.g) / 3
    throw = -4 / 3 * ff.omega * c * ff.v0**3 / ff.g**2
    return jnp.where(ff.v0 == 0, fall, throw)


def landing_sensitivity(ff: FreeFall, model: Model = "exact") -> Landing:
    """Derivatives of the landing (time and point) with respect to every field of
    `ff`, by forward-mode AD through the implicit landing time.

    **Returns:** a `Landing` whose fields are `FreeFall`s of derivatives: e.g.
    `landing_sensitivity(ff).east.height` is $\\partial\\eta_{land}/\\partial h$
    [m/m] and `.east.latitude` is $\\partial\\eta_{land}/\\partial\\varphi$ [m/rad].
    """
    return _sensitivity_jit(ff, model)


@eqx.filter_jit
def _sensitivity_jit(ff: FreeFall, model: str) -> Landing:
    return jax.jacfwd(lambda f: landing(f, model))(ff)


class Aim(eqx.Module):
    """A throw aimed at a ground point, from `aim_throw`.

    **Fields:**

    - `throw`: the `FreeFall` that lands there.
    - `elevation`, `azimuth`: launch direction [rad] (azimuth from south to east).
    - `landing`: its `Landing` (exact solution).
    - `miss`: distance from the target [m] (round-off when converged).
    """

    throw: FreeFall
    elevation: Scalar
    azimuth: Scalar
    landing: Landing
    miss: Scalar


def aim_throw(
    height: ScalarLike,
    latitude: ScalarLike,
    v0: ScalarLike,
    target_south: ScalarLike,
    target_east: ScalarLike,
    *,
    n_iter: int = 8,
    **kwargs,
) -> Aim:
    """The launch direction (low arc) that lands exactly on a ground point, on the
    rotating Earth (exact solution): Newton on (elevation, azimuth) with the
    Jacobian of the landing point by AD, from the flat-Earth aim.

    **Arguments:**

    - `height` [m], `latitude` [rad], `v0` [m/s]: as in `FreeFall`.
    - `target_south`, `target_east`: the target on the ground [m].
    - `n_iter`: Newton iterations (quadratic convergence; 8 is plenty).
    - `**kwargs`: `g`, `omega`, `horizon` for `FreeFall`.

    **Returns:** an `Aim`. Raises `ValueError` naming the target if the flat-Earth
    throw cannot reach it.
    """
    h = as_scalar("height", height)
    v = positive("v0", v0, "m/s")
    xs = finite("target_south", target_south, "m")
    xe = finite("target_east", target_east, "m")
    g = as_scalar("g", kwargs.get("g", G_BAR))
    dist = jnp.hypot(xs, xe)
    # Flat Earth, launch h above the target: tan(e) = (v^2 - sqrt(D))/(g d).
    disc = v**4 - g * (g * dist**2 - 2 * h * v**2)
    dist = check(
        "target_south, target_east",
        dist,
        (disc >= 0) & (dist > 0),
        "a ground point away from the launch point and within the reach of `v0` "
        "(flat-Earth range); got a distance [m] of",
    )
    e0 = jnp.arctan2(v**2 - jnp.sqrt(jnp.maximum(disc, 0.0)), g * dist)
    a0 = jnp.arctan2(xe, xs)

    fields = {
        k: as_scalar(k, kwargs.pop(k)) for k in ("g", "omega", "horizon") if k in kwargs
    }
    if kwargs:
        raise ValueError(f"`aim_throw` got unexpected arguments {sorted(kwargs)}.")
    lat = as_scalar("latitude", latitude)
    p0 = jnp.stack([e0, a0])
    p = _aim_newton(h, lat, v, jnp.stack([xs, xe]), p0, fields, n_iter)
    ff = FreeFall.from_angles(h, lat, v, p[0], p[1], **fields)
    ld = landing(ff)
    miss = jnp.hypot(ld.south - xs, ld.east - xe)
    return Aim(throw=ff, elevation=p[0], azimuth=p[1], landing=ld, miss=miss)


@eqx.filter_jit
def _aim_newton(h, lat, v, target, p0, fields, n_iter):
    def point(p):
        ld = landing(FreeFall.from_angles(h, lat, v, p[0], p[1], **fields))
        return jnp.stack([ld.south, ld.east])

    def step(_, p):
        J = jax.jacfwd(point)(p)
        return p - jnp.linalg.solve(J, point(p) - target)

    return jax.lax.fori_loop(0, n_iter, step, p0)
