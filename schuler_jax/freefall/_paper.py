"""Checks of Bucerius (1950) as printed: his eq. (20) with its wrong eta line, and
the residual of any trajectory in his equations of motion (3).

For tests and the free-fall notebook: exported from `schuler_jax.freefall`, not
from `schuler_jax`. Use `FreeFall.position` for the physics.
"""

import jax
import jax.numpy as jnp

from .._custom_types import Array, Float, Scalar, ScalarLike, Vector3
from ._functions import exact_functions
from ._model import FreeFall


def eta_as_printed(ff: FreeFall, t: Float[Array, "*t"]) -> Float[Array, "*t"]:
    """The eta line of Bucerius's eq. (20) AS PRINTED [m] at time `t` [s]. It is
    wrong.

    $\\eta = (v_0\\cos\\delta/\\omega)(1 - \\cos\\omega t - \\omega t\\sin\\omega t) +
    v_0 t \\cos\\beta\\cos\\omega t + (\\cos\\varphi/\\omega^2)(\\bar g - h\\omega^2)
    (\\sin\\omega t - \\omega t\\cos\\omega t)$ starts with half the Coriolis
    acceleration $-2\\omega v_0\\cos\\delta$ that (3) demands, and sends a vertical
    throw east instead of west. Kept only so that a test can show its residual in
    (3) (`residual_eq3`); use `FreeFall.position` instead.
    """
    _, c = ff._trig()
    w, g, h, u = ff.omega, ff.g, ff.height, ff.v0
    th = w * t
    _, G, H = exact_functions(th)
    # (1/w)(1 - cos - th sin) = -w t^2 G(th), without the 1/w.
    return (
        -u * ff.cos_delta * w * t**2 * G
        + u * t * ff.cos_beta * jnp.cos(th)
        + c * (g - h * w**2) * t**2 * th * H
    )


def printed_trajectory(ff: FreeFall, t: Scalar) -> Vector3:
    """(xi, eta, zeta) [m] of eq. (20) as printed at time `t` [s]: the correct xi
    and zeta lines with the wrong printed eta line (`eta_as_printed`).
    """
    return ff.position(t).at[1].set(eta_as_printed(ff, t))


def residual_eq3(ff: FreeFall, t: ScalarLike, trajectory=None) -> Vector3:
    """Residual of the equations of motion (3) [m/s^2] of a trajectory at time `t`
    [s].

    `trajectory(ff, t) -> (xi, eta, zeta)` [m] (default: the exact solution,
    `FreeFall.position`) is differentiated twice by AD; the result is its
    acceleration minus the right-hand side of Bucerius's eq. (3) (constant
    centrifugal terms absorbed into $\\bar g$), zero for a solution.
    """
    if trajectory is None:
        trajectory = lambda f, t: f.position(t)
    traj = lambda t: trajectory(ff, t)
    t = jnp.asarray(t, dtype=jnp.float64)
    r = traj(t)
    v = jax.jacfwd(traj)(t)
    a = jax.jacfwd(jax.jacfwd(traj))(t)
    rhs = ff.inertial_terms(r, v).at[2].add(-ff.g)
    return a - rhs
