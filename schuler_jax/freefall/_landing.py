"""Where and when a fall or throw lands, its sensitivities, and the throw that
lands on a given ground point, for the solutions of Bucerius (1950).

Both inverse problems are root finds by `optimistix.Newton` from a close first
guess (the flat-Earth parabola), differentiated by optimistix's implicit adjoint:
`grad` and `jacfwd` give the derivative of the root by the implicit-function
theorem, never by differentiating the iteration. A solve that does not converge
is an error that says so and why: a `ValueError` where the values are concrete,
a run-time error (`eqx.error_if`) under `jit` and `vmap`.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._custom_types import Array, Float, Scalar, ScalarLike, Vector3
from .._validate import as_scalar, check, finite, is_concrete, positive
from ._model import (
    G_BAR,
    MODEL_NAMES,
    FreeFall,
    Model,
    check_model,
    direction_cosines,
)

_GRID = 256  # log-spaced scan for the first downward crossing
# Newton stops when a step is below atol + rtol |y| and the residual below atol.
# The residuals are relative (zeta / length_scale, miss / distance) and their
# round-off is a few 1e-16: 1e-13 is reached in 3-5 steps from the parabola.
_RTOL = 1e-13
_ATOL = 1e-13
# A landing must put the body on the ground to this (relative) residual.
_ON_GROUND = 1e-10
# An aim must hit its target to this fraction of its distance.
_ON_TARGET = 1e-10
MAX_STEPS = 64


# ---------------------------------------------------------------------------
# Failures: status codes, and their messages eagerly and under jit
# ---------------------------------------------------------------------------

_OK, _NOT_DOWN, _MAX_STEPS, _FAILED, _NOT_A_ROOT = range(5)


def _solver_status(result: optx.RESULTS, ok):
    """The status of a root find: max steps reached, another failure, or not a
    root although optimistix was content (`ok` false), else fine.
    """
    return jnp.where(
        result == optx.RESULTS.nonlinear_max_steps_reached,
        _MAX_STEPS,
        jnp.where(
            result != optx.RESULTS.successful,
            _FAILED,
            jnp.where(ok, _OK, _NOT_A_ROOT),
        ),
    )


_TRACED_SOLVER = {
    _MAX_STEPS: "it reached `max_steps` (raise `max_steps`)",
    _FAILED: "optimistix's Newton failed (divergence, a singular derivative or "
    "a non-finite value)",
}


def _raise_or_thread(x, status, messages, traced):
    """Raise `ValueError(messages())` for a concrete failing `status`, or thread
    a run-time error with `traced[status]` onto `x` (`eqx.branched_error_if`).
    """
    if is_concrete(status):
        if int(status) != _OK:
            raise ValueError(messages())
        return x
    msgs = [""] + [
        traced[k] + " (checked under jit)." for k in range(1, max(traced) + 1)
    ]
    return eqx.branched_error_if(x, status != _OK, status, msgs)


# ---------------------------------------------------------------------------
# The landing time
# ---------------------------------------------------------------------------


class _LandingReport(eqx.Module):
    status: jax.Array
    result: optx.RESULTS
    steps: jax.Array
    residual: jax.Array
    descent: jax.Array
    parabola_time: jax.Array


def _bracket(ff: FreeFall, model: Model):
    """The first downward crossing of $\\zeta = 0$ on a log-spaced grid from 1e-3
    of the parabola's flight time to the horizon (spacing 7 % for a 100 m fall and
    a one-day horizon: only a dip below ground and back up within one spacing
    could hide an earlier landing), and the first guess inside it.
    """
    t_p = ff.parabola_time()
    t_lo = 1e-3 * jnp.minimum(t_p, ff.horizon)
    grid = t_lo * (ff.horizon / t_lo) ** jnp.linspace(0.0, 1.0, _GRID)
    below = ff.position(grid, model)[:, 2] <= 0
    k = jnp.argmax(below)
    a = jnp.where(k > 0, grid[jnp.maximum(k - 1, 0)], 0.0)
    b = grid[k]
    t0 = jnp.where((t_p > a) & (t_p < b), t_p, (a + b) / 2)
    return jnp.any(below), a, b, t0


def _landing_core(ff: FreeFall, model: Model, max_steps: int):
    """Landing time and point, unchecked, with a `_LandingReport` of how it went.

    Newton's iterates are clipped to the bracket; the bracket and first guess
    carry no derivative (the implicit adjoint gives it).
    """
    ffc = jax.lax.stop_gradient(ff)
    found, a, b, t0 = _bracket(ffc, model)
    scale = ffc.length_scale(t0)
    sol = optx.root_find(
        lambda t, args: args[0].position(t, model)[2] / args[1],
        optx.Newton(rtol=_RTOL, atol=_ATOL),
        t0,
        args=(ff, scale),
        options=dict(lower=a, upper=b),
        max_steps=max_steps,
        adjoint=optx.ImplicitAdjoint(),
        throw=False,
    )
    t = sol.value
    p = ff.position(t, model)
    tc = jax.lax.stop_gradient(t)
    residual = jax.lax.stop_gradient(p[2]) / scale
    descent = ffc.velocity(tc, model)[2]
    root = (
        jnp.isfinite(tc)
        & (tc > 0)
        & (tc <= ffc.horizon)
        & (descent < 0)
        & (jnp.abs(residual) <= _ON_GROUND)
    )
    status = jnp.where(found, _solver_status(sol.result, root), _NOT_DOWN)
    report = _LandingReport(
        status=status,
        result=sol.result,
        steps=sol.stats["num_steps"],
        residual=residual,
        descent=descent,
        parabola_time=ffc.parabola_time(),
    )
    return t, p, report


_landing_core_jit = eqx.filter_jit(_landing_core)


def _landing_checked(ff: FreeFall, model: Model, max_steps: int):
    check_model(model, ff.v0)
    if not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(f"`max_steps` must be an integer >= 1, got {max_steps!r}.")
    t, p, rep = _landing_core_jit(ff, model, max_steps)
    what = MODEL_NAMES[model]

    def messages():
        s = int(rep.status)
        if s == _NOT_DOWN:
            return (
                "`horizon` must be longer than the flight: the body does not come "
                f"down to the ground (zeta = 0, {what}) within `horizon` = "
                f"{float(ff.horizon):.6g} s; the flat-Earth parabola lands after "
                f"{float(rep.parabola_time):.6g} s (raise `horizon`)."
            )
        head = (
            f"the landing time did not converge ({what}): optimistix's Newton "
            f"root find of zeta(t) = 0 stopped after {int(rep.steps)} step(s)"
        )
        if s == _NOT_A_ROOT:
            return (
                f"{head} at t = {float(t):.17g} s, which is not a descent through "
                f"the ground (zeta/scale = {float(rep.residual):.3g}, zeta' = "
                f"{float(rep.descent):.6g} m/s)."
            )
        return f"{head}: {optx.RESULTS[rep.result]}"

    head = f"the landing time did not converge ({what}): "
    traced = {
        _NOT_DOWN: "`horizon` must be longer than the flight: the body does not "
        f"come down to the ground (zeta = 0, {what}) within `horizon`",
        _MAX_STEPS: head + _TRACED_SOLVER[_MAX_STEPS],
        _FAILED: head + _TRACED_SOLVER[_FAILED],
        _NOT_A_ROOT: head + "the root found is not a descent through the ground",
    }
    return _raise_or_thread((t, p), rep.status, messages, traced)


def landing_time(
    ff: FreeFall, model: Model = "exact", *, max_steps: int = MAX_STEPS
) -> Scalar:
    """Landing time [s], the first root of $\\zeta(t) = 0$ for the solution `model`
    (see `FreeFall.position`).

    The root is bracketed as the first downward crossing on a log-spaced grid of
    256 times up to `ff.horizon` (an earlier landing hides only if the body dips
    below ground and back up between two of them), then found by
    `optimistix.Newton` from the parabola's landing time, clipped to the bracket.
    `grad` and `jacfwd` give the exact implicit derivative (optimistix's implicit
    adjoint).

    **Arguments:**

    - `ff`: the fall or throw.
    - `model`: `"exact"`, `"series"`, `"coriolis"` or `"sommerfeld"`.
    - `max_steps`: the most Newton steps (3 to 5 are usual).

    Raises `ValueError` (or, under `jit`, a run-time error) naming `horizon` if
    the body does not come down within `ff.horizon` seconds, and saying why if
    the root find does not converge.
    """
    return _landing_checked(ff, model, max_steps)[0]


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


def landing(
    ff: FreeFall, model: Model = "exact", *, max_steps: int = MAX_STEPS
) -> Landing:
    """Landing time and point of the solution `model` (see `FreeFall.position`).

    Differentiable in every field of `ff` (implicitly through the landing time).
    Arguments and errors as `landing_time`.
    """
    t, p = _landing_checked(ff, model, max_steps)
    return Landing(t=t, south=p[0], east=p[1], position=p)


def landing_sensitivity(
    ff: FreeFall, model: Model = "exact", *, max_steps: int = MAX_STEPS
) -> Landing:
    """Derivatives of the landing (time and point) with respect to every field of
    `ff`, by forward-mode AD through the implicit landing time.

    **Returns:** a `Landing` whose fields are `FreeFall`s of derivatives: e.g.
    `landing_sensitivity(ff).east.height` is $\\partial\\eta_{land}/\\partial h$
    [m/m] and `.east.latitude` is $\\partial\\eta_{land}/\\partial\\varphi$ [m/rad].
    """
    if is_concrete(*jax.tree_util.tree_leaves(ff)):
        # A failing landing is a ValueError here, not a run-time error of the jit.
        landing(ff, model, max_steps=max_steps)
    return _sensitivity_jit(ff, model, max_steps)


@eqx.filter_jit
def _sensitivity_jit(ff: FreeFall, model: Model, max_steps: int) -> Landing:
    return jax.jacfwd(lambda f: landing(f, model, max_steps=max_steps))(ff)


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


# ---------------------------------------------------------------------------
# Aiming
# ---------------------------------------------------------------------------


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


@eqx.filter_jit
def _aim_core(ff0: FreeFall, target, p0, max_steps: int):
    """Newton on (elevation, azimuth) for the exact landing point, from `p0`."""
    scale = jax.lax.stop_gradient(jnp.hypot(target[0], target[1]))

    def aimed(p, ff0):
        # ff0 is validated; only the direction changes, at unit norm.
        cosines = direction_cosines(p[0], p[1])
        return eqx.tree_at(
            lambda f: (f.cos_alpha, f.cos_beta, f.cos_gamma), ff0, cosines
        )

    def miss(p, args):
        ff0, target = args
        _, pos, _ = _landing_core(aimed(p, ff0), "exact", MAX_STEPS)
        return (pos[:2] - target) / scale

    sol = optx.root_find(
        miss,
        optx.Newton(rtol=_RTOL, atol=_ATOL),
        p0,
        args=(ff0, target),
        max_steps=max_steps,
        adjoint=optx.ImplicitAdjoint(),
        throw=False,
    )
    off = jax.lax.stop_gradient(scale * jnp.hypot(*miss(sol.value, (ff0, target))))
    status = _solver_status(sol.result, jnp.isfinite(off) & (off <= _ON_TARGET * scale))
    return sol.value, status, sol.result, sol.stats["num_steps"], off


def aim_throw(
    height: ScalarLike,
    latitude: ScalarLike,
    v0: ScalarLike,
    target_south: ScalarLike,
    target_east: ScalarLike,
    *,
    max_steps: int = 32,
    **kwargs,
) -> Aim:
    """The launch direction (low arc) that lands exactly on a ground point, on the
    rotating Earth (exact solution): `optimistix.Newton` on (elevation, azimuth)
    from the flat-Earth aim, with the Jacobian of the landing point by AD.
    Differentiable in every argument (optimistix's implicit adjoint).

    **Arguments:**

    - `height` [m], `latitude` [rad], `v0` [m/s]: as in `FreeFall`.
    - `target_south`, `target_east`: the target on the ground [m].
    - `max_steps`: the most Newton steps (quadratic convergence: 3 to 5 are
        usual).
    - `**kwargs`: `g`, `omega`, `horizon`, `radius` for `FreeFall`.

    **Returns:** an `Aim`. Raises `ValueError` naming the target if the flat-Earth
    throw cannot reach it, and saying why if the Newton solve does not converge
    (a run-time error under `jit`).
    """
    if not isinstance(max_steps, int) or max_steps < 1:
        raise ValueError(f"`max_steps` must be an integer >= 1, got {max_steps!r}.")
    fields = {
        k: as_scalar(k, kwargs.pop(k))
        for k in ("g", "omega", "horizon", "radius")
        if k in kwargs
    }
    if kwargs:
        raise ValueError(f"`aim_throw` got unexpected arguments {sorted(kwargs)}.")
    h = as_scalar("height", height)
    v = positive("v0", v0, "m/s")
    xs = finite("target_south", target_south, "m")
    xe = finite("target_east", target_east, "m")
    g = fields.get("g", as_scalar("g", G_BAR))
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
    lat = as_scalar("latitude", latitude)
    # The flat-Earth throw, validated (height, speed, apex); Newton turns it.
    ff0 = FreeFall.from_angles(h, lat, v, e0, a0, **fields)
    target = jnp.stack([xs, xe])
    p, status, result, steps, off = _aim_core(
        ff0, target, jnp.stack([e0, a0]), max_steps
    )

    def messages():
        if int(status) == _NOT_A_ROOT:
            reason = "the miss is above round-off."
        else:
            reason = optx.RESULTS[result]
        return (
            "the aim did not converge: optimistix's Newton on (elevation, azimuth) "
            f"stopped after {int(steps)} step(s), {float(off):.3g} m from the "
            f"target ({float(xs):.6g}, {float(xe):.6g}) m (a target near the edge "
            f"of the reach of `v0` may be out of reach on the rotating Earth): "
            f"{reason}"
        )

    head = "the aim did not converge: "
    traced = {
        _NOT_DOWN: head + "a throw did not land",
        _MAX_STEPS: head + _TRACED_SOLVER[_MAX_STEPS],
        _FAILED: head + _TRACED_SOLVER[_FAILED],
        _NOT_A_ROOT: head + "the miss is above round-off",
    }
    p = _raise_or_thread(p, status, messages, traced)
    ff = FreeFall.from_angles(h, lat, v, p[0], p[1], **fields)
    ld = landing(ff)
    miss = jnp.hypot(ld.south - xs, ld.east - xe)
    return Aim(throw=ff, elevation=p[0], azimuth=p[1], landing=ld, miss=miss)
