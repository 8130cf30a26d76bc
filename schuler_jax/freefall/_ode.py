"""The numerical solution of Bucerius's equations of motion (3) with diffrax,
independent of the closed forms (the reference they are tested against).

??? cite "References"

    H. Bucerius, "Der freie Fall auf der rotierenden Erde", Sitzungsberichte der
    math.-naturw. Klasse der Bayerischen Akademie der Wissenschaften (1950),
    77-83.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._custom_types import Array, Float, Scalar, Vector3
from ._model import FreeFall


class FreeFallSolution(eqx.Module):
    """The numerical solution of Bucerius's eq. (3), from `solve_freefall`.

    **Fields:**

    - `ts`: the requested save times [s] (`inf` for those after the landing when
        the solve stopped there).
    - `position`, `velocity`: (south, east, up) at `ts` [m], [m/s].
    - `deviation`: `position` minus the flat parabola [m] (the integrated state).
    - `t_end`: where the solve ended [s]: the landing time (diffrax event with a
        root find) when it stopped at the landing, else `ts[-1]`.
    - `end_position`, `end_velocity`: the state at `t_end` [m], [m/s].
    - `result`: diffrax's `RESULTS` (`event_occurred` at a landing).
    - `num_steps`: accepted + rejected steps.
    """

    ts: Float[Array, " n"]
    position: Float[Array, "n 3"]
    velocity: Float[Array, "n 3"]
    deviation: Float[Array, "n 3"]
    t_end: Scalar
    end_position: Vector3
    end_velocity: Vector3
    result: diffrax.RESULTS
    num_steps: jax.Array


def _state_scales(ff: FreeFall, T):
    """Natural size of each deviation component (and of its rate) over a flight of
    `T` seconds: the ODE is integrated in these units, so that one rtol = atol
    is a relative tolerance per component, micrometre south deviation included.
    """
    s, c = jnp.abs(jnp.sin(ff.latitude)), jnp.abs(jnp.cos(ff.latitude))
    w, g, h, u = jnp.abs(ff.omega), ff.g, ff.height, ff.v0
    th = w * T
    cb, cd = jnp.abs(ff.cos_beta), jnp.abs(ff.cos_delta)
    core = th**2 * (g * T**2 / 8 + h / 2)
    vel = u * T * (cb * th + cd * th**2 / 2)
    sx = s * (vel + c * core)
    se = u * T * (cb * th**2 / 2 + cd * th) + c * (g + h * w**2) * T**2 * th / 3
    sz = c * (vel + c * core)
    pos = jnp.stack([sx, se, sz])
    # A component with no forcing at all stays exactly 0; any unit will do.
    pos = jnp.where(pos > 0, pos, 1.0)
    return jnp.concatenate([pos, pos / T])


def _vector_field(t, Y, args):
    ff, S = args
    y = Y * S
    vpar = jnp.stack(
        [ff.v0 * ff.cos_alpha, ff.v0 * ff.cos_beta, ff.v0 * ff.cos_gamma - ff.g * t]
    )
    # Eq. (3) minus the parabola's acceleration (0, 0, -g): only small terms left.
    a = ff.inertial_terms(ff.parabola(t) + y[:3], vpar + y[3:])
    return jnp.concatenate([y[3:], a]) / S


def _full(ff, t, Y, S):
    y = Y * jnp.reshape(S, (1,) * (Y.ndim - 1) + (6,))
    vpar = jnp.stack(
        [
            ff.v0 * ff.cos_alpha * jnp.ones_like(t),
            ff.v0 * ff.cos_beta * jnp.ones_like(t),
            ff.v0 * ff.cos_gamma - ff.g * t,
        ],
        axis=-1,
    )
    return ff.parabola(t) + y[..., :3], vpar + y[..., 3:], y[..., :3]


_DOPRI8 = diffrax.Dopri8()


@eqx.filter_jit
def solve_freefall(
    ff: FreeFall,
    ts: Float[Array, " n"] | None = None,
    *,
    stop_at_landing: bool = True,
    solver: diffrax.AbstractSolver = _DOPRI8,
    rtol: float = 1e-13,
    atol: float = 1e-13,
    max_steps: int = 16384,
    throw: bool = True,
) -> FreeFallSolution:
    """Solve Bucerius's eq. (3) numerically with diffrax (independent of the closed
    forms).

    The state is the deviation from the flat parabola, in units of its natural
    size per component (`rtol`, `atol` are relative per component).

    **Arguments:**

    - `ff`: the problem.
    - `ts`: save times [s], increasing, from 0 (optional when stopping at the
        landing).
    - `stop_at_landing`: stop at the first downward crossing of $\\zeta = 0$
        (diffrax event, root found by Newton on the dense output); `False`
        integrates to `ts[-1]` regardless of the ground.
    - `solver`, `rtol`, `atol`, `max_steps`, `throw`: as in `diffrax.diffeqsolve`.

    **Returns:** a `FreeFallSolution`.
    """
    T = jnp.minimum(ff.parabola_time(), ff.horizon)
    S = _state_scales(ff, T)
    if ts is None:
        if not stop_at_landing:
            raise ValueError("`ts` is needed when `stop_at_landing` is False.")
        ts_ = jnp.reshape(T, (1,))
    else:
        ts_ = jnp.asarray(ts, dtype=jnp.float64)
    if stop_at_landing:
        t1 = ff.horizon

        def cond_fn(t, y, args, **kwargs):
            return (ff.parabola(t)[2] + y[2] * S[2]) / ff.length_scale(T)

        event = diffrax.Event(
            cond_fn, root_finder=optx.Newton(rtol=1e-14, atol=1e-14), direction=False
        )
    else:
        t1 = ts_[-1]
        event = None
    # Two sub-saves: diffrax drops the `ts` after an event, so `t1` must not
    # share their buffer.
    saveat = diffrax.SaveAt(
        subs=[diffrax.SubSaveAt(ts=ts_), diffrax.SubSaveAt(t1=True)]
    )
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        solver,
        t0=0.0,
        t1=t1,
        dt0=T / 32,
        y0=jnp.zeros(6),
        args=(ff, S),
        saveat=saveat,
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=event,
        max_steps=max_steps,
        throw=throw,
    )
    # Both sub-saves save something, so neither is None.
    assert sol.ts is not None and sol.ys is not None
    (ts_out, t_end), (ys_out, y_end) = sol.ts, sol.ys
    finite_t = jnp.where(jnp.isfinite(ts_out), ts_out, 0.0)
    pos, vel, dev = _full(ff, finite_t, ys_out, S)
    keep = jnp.isfinite(ts_out)[:, None]
    pos, vel, dev = (jnp.where(keep, x, jnp.inf) for x in (pos, vel, dev))
    t_end = t_end[0]
    end_pos, end_vel, _ = _full(ff, t_end, y_end[0], S)
    return FreeFallSolution(
        ts=ts_out,
        position=pos,
        velocity=vel,
        deviation=dev,
        t_end=t_end,
        end_position=end_pos,
        end_velocity=end_vel,
        result=sol.result,
        num_steps=sol.stats["num_steps"],
    )
