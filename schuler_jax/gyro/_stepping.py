"""Step-size control that steps onto the carrier motion's breakpoints.

A manoeuvre's acceleration is C^1 (quintic smoothstep ramps): at the start
and end of each ramp a low time derivative of the forcing jumps. A solver
stage that straddles such a kink loses the method's order there: with
`FastGyro` at a 1 s step landing on the documented `ship_scenario()`'s
ramps that was 2.8e-6 rad, and the error did not fall steadily with the
step. Every motion reports its kinks (`AbstractMotion.breakpoints`); the
simulators hand them to diffrax through `with_breakpoints` so that every
kink is a step end:

- an adaptive controller is wrapped in `diffrax.ClipStepSizeController` with
  the kinks as `step_ts` (diffrax 0.7; the kinks are of derivatives, the
  vector field is continuous, so `step_ts`, not `jump_ts`);
- `diffrax.ConstantStepSize` becomes `ConstantStepsWithBreakpoints`: the same
  grid ($t_0 + k(t_1 - t_0)/N$, $N = \\lceil (t_1 - t_0)/dt_0 \\rceil$, as
  diffrax's) with the kinks inserted as extra step ends.

A motion that reports none keeps the caller's controller untouched. The step
times carry no gradient (`stop_gradient`): where a step ends is a numerical
choice, not part of the solution.
"""

import diffrax
import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from ..carrier import AbstractMotion

# A kink closer than this fraction of a step to a grid point is not inserted:
# the grid point itself is within round-off of it.
_SNAP = 1e-9


class ConstantStepsWithBreakpoints(diffrax.AbstractStepSizeController):
    """Constant steps of about `dt0` with extra step ends at `breakpoints`.

    The grid is diffrax's `ConstantStepSize` grid, $t_0 + k(t_1 - t_0)/N$ with
    $N = \\lceil (t_1 - t_0)/dt_0 \\rceil$; a breakpoint strictly inside a grid
    interval splits it in two. Used by the simulators in place of
    `ConstantStepSize` when the motion reports kinks of its acceleration.

    **Arguments:**

    - `breakpoints`: times [s] to step onto, any order; those outside the
        span are ignored.
    """

    breakpoints: Float[Array, " k"]

    def __init__(self, breakpoints):
        self.breakpoints = jnp.sort(jnp.asarray(breakpoints, dtype=float))

    def wrap(self, direction):
        return ConstantStepsWithBreakpoints(self.breakpoints * direction)

    def _clip(self, t, grid, dt):
        """The first breakpoint strictly between `t` and the grid point
        `grid`, else `grid`."""
        bps = self.breakpoints
        if bps.shape[0] == 0:
            return grid
        i = jnp.searchsorted(bps, t + _SNAP * dt, side="right")
        bp = jnp.where(i < bps.shape[0], bps[jnp.minimum(i, bps.shape[0] - 1)], jnp.inf)
        return jnp.where(bp < grid - _SNAP * dt, bp, grid)

    def _next(self, t, state):
        t_start, t_end, num = state
        dt = (t_end - t_start) / num
        # The next grid point strictly after t (t on a grid point moves on).
        k = jnp.floor((t - t_start) / dt + _SNAP) + 1
        grid = jnp.where(k >= num, t_end, t_start + (t_end - t_start) * (k / num))
        return self._clip(t, grid, dt)

    def init(self, terms, t0, t1, y0, dt0, args, func, error_order):
        del terms, y0, args, func, error_order
        if dt0 is None:
            raise ValueError(
                "Constant steps need a step: pass `dt0` [s] (the grid spacing)."
            )
        num = jnp.maximum(jnp.ceil((t1 - t0) / jnp.abs(dt0) - _SNAP), 1.0)
        state = (t0, t1, num)
        # diffrax's first constant step is dt0 itself, the later ones
        # (t1 - t0)/num: the same here.
        first = jnp.minimum(t0 + dt0, t1)
        return self._clip(t0, first, (t1 - t0) / num), state

    def adapt_step_size(
        self, t0, t1, y0, y1_candidate, args, y_error, error_order, controller_state
    ):
        del t0, y0, y1_candidate, args, y_error, error_order
        next_t1 = self._next(t1, controller_state)
        return (
            True,
            t1,
            next_t1,
            False,
            controller_state,
            diffrax.RESULTS.successful,
        )


def with_breakpoints(
    controller: diffrax.AbstractStepSizeController, motion: AbstractMotion
) -> diffrax.AbstractStepSizeController:
    """`controller`, made to step onto `motion.breakpoints()`: adaptive ones
    wrapped in `ClipStepSizeController(step_ts=...)`, `ConstantStepSize`
    replaced by `ConstantStepsWithBreakpoints`; any other controller (`StepTo`,
    an already clipped one), or a motion without breakpoints, unchanged."""
    bps = jnp.asarray(motion.breakpoints(), dtype=float)
    if bps.shape[0] == 0:
        return controller
    bps = jax.lax.stop_gradient(bps)
    if isinstance(controller, diffrax.ConstantStepSize):
        return ConstantStepsWithBreakpoints(bps)
    if isinstance(controller, diffrax.ClipStepSizeController):
        return controller
    if isinstance(controller, diffrax.AbstractAdaptiveStepSizeController):
        return diffrax.ClipStepSizeController(controller, step_ts=bps)
    return controller


__all__ = ["ConstantStepsWithBreakpoints", "with_breakpoints"]
