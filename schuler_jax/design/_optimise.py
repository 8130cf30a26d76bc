"""A checkpointed optax loop for design optimisation.

The loss lives in the library (`FrequencyObjective`, ...); this loop only
drives optax, shows progress, and writes an atomic checkpoint every few steps
so an interrupted run resumes where it stopped and ends on the same design.
"""

import functools
import hashlib
import json
import os
import sys
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._x64 import ensure_x64
from ._io import atomic_write, atomic_write_json


class OptimisationResult(eqx.Module):
    """Outcome of `optimise`.

    **Fields:** `theta` (final parameters); `value` (final loss); `path` (the
    parameters after each step, shape `(steps + 1, n)`, row 0 the start);
    `values` (loss at each row of `path`); `steps` (steps taken); `resumed_from`
    (step of the checkpoint resumed from, 0 for a fresh run).
    """

    theta: jax.Array
    value: jax.Array
    path: jax.Array
    values: jax.Array
    steps: int = eqx.field(static=True)
    resumed_from: int = eqx.field(static=True)


def make_optimiser(name: str, learning_rate: float = 0.05, steps: int = 100):
    """An optax optimiser by name: "lbfgs" (default of the programs: copes with
    the narrow Schuler valley through its curvature model) or "adam" (cosine
    decayed from `learning_rate` over `steps`). The same arguments return the
    same object, so compiled steps are reused."""
    if name == "lbfgs":
        return _lbfgs()
    if name == "adam":
        return _adam(float(learning_rate), int(steps))
    raise ValueError(f"`optimiser` must be 'lbfgs' or 'adam', got {name!r}.")


@functools.cache
def _lbfgs():
    return optax.lbfgs()


@functools.cache
def _adam(learning_rate, steps):
    return optax.adam(optax.cosine_decay_schedule(learning_rate, steps, alpha=1e-4))


def _strong(x):
    """`x` without a weak type (same value and dtype)."""
    return jnp.array(x, dtype=jnp.result_type(x)) if eqx.is_array(x) else x


@eqx.filter_jit
def _value(loss, theta):
    return loss(theta)


@eqx.filter_jit
def _step(loss, opt, theta, state):
    if optax.tree_utils.tree_get(state, "value") is None:
        # No line search (Adam): nothing to reuse from the state.
        value, grad = jax.value_and_grad(loss)(theta)
    else:
        # L-BFGS: its line search already evaluated the loss and gradient here.
        value, grad = optax.value_and_grad_from_state(loss)(theta, state=state)
    updates, state = opt.update(
        grad, state, theta, value=value, grad=grad, value_fn=loss
    )
    return optax.apply_updates(theta, updates), state, value


class LogObjective(eqx.Module):
    """$\\theta \\mapsto \\log J(\\mathrm{space.to\\_design}(\\theta))$: the loss the
    programs minimise (the objective spans decades; its log is well scaled).

    **Arguments:** `objective` (design -> positive scalar, e.g.
    `FrequencyObjective`), `space` (a `DesignSpace`).
    """

    objective: eqx.Module
    space: eqx.Module

    def __call__(self, theta):
        return jnp.log(self.objective(self.space.to_design(theta)))


def optimise(
    loss: Callable[[jax.Array], jax.Array],
    theta0: jax.Array,
    *,
    optimiser: str = "lbfgs",
    steps: int = 60,
    learning_rate: float = 0.05,
    checkpoint: str | None = None,
    checkpoint_every: int = 5,
    config: dict | None = None,
    progress: bool = True,
    stop_after: int | None = None,
) -> OptimisationResult:
    """Minimise `loss(theta)` with optax, with progress and checkpoints.

    **Arguments:**

    - `loss`: a scalar, differentiable function of the parameter vector.
    - `theta0`: start [unconstrained parameters, e.g. of a `DesignSpace`].
    - `optimiser`: "lbfgs" or "adam" (`make_optimiser`).
    - `steps`: number of optimiser steps.
    - `checkpoint`: path of a checkpoint file; if it exists and was written
        for the same `config`, the run resumes from it. Written atomically every
        `checkpoint_every` steps and at the end.
    - `config`: a JSON-able description of the problem (its hash guards against
        resuming a different problem).
    - `stop_after`: stop (as if interrupted) after this many steps of this call;
        for tests of resuming.

    **Returns:** an `OptimisationResult`.
    """
    ensure_x64()
    # optax's internal counters mix int32 and int64, which a caller's strict
    # dtype promotion (as in this project's tests) would reject; the physics in
    # `loss` is float64 throughout, so standard promotion is safe here.
    with jax.numpy_dtype_promotion("standard"):
        theta0 = jnp.asarray(theta0, dtype=jnp.float64)
        opt = make_optimiser(optimiser, learning_rate, steps)
        # A loss that is an equinox Module (e.g. `LogObjective`) is a pytree: the
        # compiled step is then reused by every call with the same structure.
        step = functools.partial(_step, loss, opt)
        loss_jit = functools.partial(_value, loss)

        key = hashlib.sha256(
            json.dumps(
                {
                    "config": config,
                    "optimiser": optimiser,
                    "steps": steps,
                    "lr": learning_rate,
                    "theta0": np.asarray(theta0).tolist(),
                },
                sort_keys=True,
                default=str,
            ).encode()
        ).hexdigest()
        # Strong types: optax's init gives some scalars weak types that its
        # update makes strong, so the second step would compile `_step` again
        # (twice the compile time, minutes for a time-domain objective).
        state = jax.tree.map(_strong, opt.init(theta0))
        path = np.full((steps + 1, theta0.size), np.nan)
        values = np.full(steps + 1, np.nan)
        path[0] = np.asarray(theta0)
        values[0] = float(loss_jit(theta0))
        theta, start = theta0, 0
        template = (
            theta,
            state,
            jnp.asarray(path),
            jnp.asarray(values),
            jnp.zeros((), int),
        )
        if (
            checkpoint
            and os.path.exists(checkpoint)
            and os.path.exists(checkpoint + ".json")
        ):
            with open(checkpoint + ".json") as f:
                meta = json.load(f)
            if meta.get("key") == key:
                theta, state, p, v, s = eqx.tree_deserialise_leaves(
                    checkpoint, template
                )
                path, values, start = np.asarray(p).copy(), np.asarray(v).copy(), int(s)

        def save(k):
            if not checkpoint:
                return
            # The leaves first, then the metadata that validates them; both atomic.
            import io

            buf = io.BytesIO()
            eqx.tree_serialise_leaves(
                buf,
                (theta, state, jnp.asarray(path), jnp.asarray(values), jnp.asarray(k)),
            )
            atomic_write(checkpoint, buf.getvalue())
            atomic_write_json(checkpoint + ".json", {"key": key, "step": k})

        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=steps, initial=start, desc=f"optax {optimiser}", file=sys.stderr
            )
        done = 0
        k = start
        for k in range(start, steps):
            if stop_after is not None and done >= stop_after:
                save(k)
                break
            theta, state, _ = step(theta, state)
            path[k + 1] = np.asarray(theta)
            values[k + 1] = float(loss_jit(theta))
            if not np.isfinite(values[k + 1]):
                raise FloatingPointError(
                    f"the loss became {values[k + 1]} at step {k + 1}: check the "
                    "bounds and the spectrum (an unstable or degenerate design?)."
                )
            done += 1
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{values[k + 1]:.6g}")
            if (k + 1) % checkpoint_every == 0:
                save(k + 1)
        else:
            k = steps
            save(steps)
        if bar is not None:
            bar.close()
        n = k if stop_after is not None and k < steps else steps
        return OptimisationResult(
            theta=theta,
            value=jnp.asarray(values[n]),
            path=jnp.asarray(path[: n + 1]),
            values=jnp.asarray(values[: n + 1]),
            steps=n,
            resumed_from=start,
        )


__all__ = [
    "LogObjective",
    "OptimisationResult",
    "make_optimiser",
    "optimise",
]
