"""A checkpointed optax loop for design optimisation.

The loss lives in the library (`FrequencyObjective`, ...); this loop only
drives optax, shows progress, and writes an atomic checkpoint every few steps
so an interrupted run resumes where it stopped and ends on the same design.
"""

import functools
import hashlib
import json
import math
import os
import sys
from collections.abc import Callable

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._io import atomic_write
from .._x64 import ensure_x64
from ._objectives import DesignSpace


class CheckpointError(ValueError):
    """A checkpoint that cannot be resumed: corrupt (truncated, garbage, a
    checksum that does not match its arrays) or written for another problem.
    Its message names the file and how to start over (`fresh=True`, the
    programs' `--fresh`)."""


class OptimisationInterrupted(KeyboardInterrupt):
    """Ctrl-C during `optimise`: the checkpoint holds the last completed step
    (`step`, at `checkpoint`), so the same call resumes from there."""

    def __init__(self, step: int, checkpoint: str | None):
        super().__init__(step, checkpoint)
        self.step = step
        self.checkpoint = checkpoint


# A checkpoint is one file, written atomically: this magic line, one line of
# JSON (problem key, step, SHA-256 and size of the arrays), then the arrays as
# equinox serialises them. One file, so a kill can never pair the arrays of one
# step with the metadata of another.
_MAGIC = b"schuler-jax checkpoint 1\n"


def _fresh_hint(path):
    return f"delete {path} or start over with `fresh=True` (the programs' `--fresh`)."


def _read_checkpoint(path: str, key: str, template):
    """The arrays of the checkpoint at `path` for the problem `key`, checked."""
    with open(path, "rb") as f:
        blob = f.read()
    if not blob.startswith(_MAGIC):
        raise CheckpointError(
            f"{path} is not a schuler-jax checkpoint (or is corrupt): "
            + _fresh_hint(path)
        )
    head, sep, leaves = blob[len(_MAGIC) :].partition(b"\n")
    try:
        meta = json.loads(head) if sep else None
    except ValueError:
        meta = None
    if not isinstance(meta, dict) or not {"key", "step", "sha256", "size"} <= set(meta):
        raise CheckpointError(f"{path} has a corrupt header: " + _fresh_hint(path))
    if meta["key"] != key:
        raise CheckpointError(
            f"{path} was written for a different problem (other options or "
            "start): rerun with the same options to resume it, or " + _fresh_hint(path)
        )
    if (
        len(leaves) != meta["size"]
        or hashlib.sha256(leaves).hexdigest() != meta["sha256"]
    ):
        raise CheckpointError(
            f"{path} is corrupt or was altered (its arrays do not match their "
            "checksum): " + _fresh_hint(path)
        )
    import io

    try:
        return eqx.tree_deserialise_leaves(io.BytesIO(leaves), template)
    except Exception as err:  # a checksum-valid file of another structure
        raise CheckpointError(
            f"{path} does not fit this problem ({type(err).__name__}): "
            + _fresh_hint(path)
        ) from None


def _write_checkpoint(path: str, key: str, step: int, tree) -> None:
    import io

    buf = io.BytesIO()
    eqx.tree_serialise_leaves(buf, tree)
    leaves = buf.getvalue()
    meta = {
        "key": key,
        "step": int(step),
        "sha256": hashlib.sha256(leaves).hexdigest(),
        "size": len(leaves),
    }
    atomic_write(path, _MAGIC + json.dumps(meta).encode() + b"\n" + leaves)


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

    objective: Callable[..., jax.Array]
    space: DesignSpace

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
    fresh: bool = False,
) -> OptimisationResult:
    """Minimise `loss(theta)` with optax, with progress and checkpoints.

    **Arguments:**

    - `loss`: a scalar, differentiable function of the parameter vector.
    - `theta0`: start [unconstrained parameters, e.g. of a `DesignSpace`].
    - `optimiser`: "lbfgs" or "adam" (`make_optimiser`).
    - `steps`: number of optimiser steps.
    - `checkpoint`: path of a checkpoint file; if it exists, the run resumes
        from it (and says so on stderr). Written atomically, as one file with a
        checksum of its arrays, every `checkpoint_every` steps, at the end and
        on Ctrl-C.
    - `config`: a JSON-able description of the problem (its hash guards against
        resuming a different problem).
    - `stop_after`: stop (as if interrupted) after this many steps of this call;
        for tests of resuming.
    - `fresh`: ignore (and overwrite) an existing checkpoint.

    **Returns:** an `OptimisationResult`.

    **Raises:** `ValueError` for `steps` < 1 or a non-finite or non-positive
    `learning_rate`; `CheckpointError` for a checkpoint that is corrupt,
    altered or of another problem (nothing is resumed silently);
    `OptimisationInterrupted` on Ctrl-C, after saving the checkpoint;
    `FloatingPointError` when the loss becomes NaN or infinite.
    """
    if isinstance(steps, bool) or not isinstance(steps, int | np.integer) or steps < 1:
        raise ValueError(f"`steps` must be an integer >= 1; got {steps!r}.")
    if not (math.isfinite(learning_rate) and learning_rate > 0):
        raise ValueError(
            f"`learning_rate` must be finite and > 0; got {learning_rate!r}."
        )
    if (
        isinstance(checkpoint_every, bool)
        or not isinstance(checkpoint_every, int | np.integer)
        or checkpoint_every < 1
    ):
        raise ValueError(
            f"`checkpoint_every` must be an integer >= 1; got {checkpoint_every!r}."
        )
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
        theta, start = theta0, 0
        template = (
            theta,
            state,
            jnp.asarray(path),
            jnp.asarray(values),
            jnp.zeros((), int),
        )
        if checkpoint and not fresh and os.path.exists(checkpoint):
            theta, state, p, v, s = _read_checkpoint(checkpoint, key, template)
            path, values, start = np.asarray(p).copy(), np.asarray(v).copy(), int(s)
            print(
                f"resuming from step {start} of {steps} ({checkpoint})",
                file=sys.stderr,
            )
        else:
            # After the checkpoint is read: a bad one is refused before any
            # compilation.
            values[0] = float(loss_jit(theta0))

        def save(k):
            if checkpoint:
                tree = (theta, state, jnp.asarray(path), jnp.asarray(values))
                _write_checkpoint(checkpoint, key, k, (*tree, jnp.asarray(k)))

        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(
                total=steps, initial=start, desc=f"optax {optimiser}", file=sys.stderr
            )
        done = 0
        k = start
        try:
            for k in range(start, steps):
                if stop_after is not None and done >= stop_after:
                    save(k)
                    break
                new_theta, new_state, _ = step(theta, state)
                value = float(loss_jit(new_theta))
                if not np.isfinite(value):
                    raise FloatingPointError(
                        f"the loss became {value} at step {k + 1}: check the "
                        "bounds and the spectrum (an unstable or degenerate "
                        "design?)."
                    )
                # Committed only once the step is complete: an interrupt above
                # leaves theta, state, path and values at step k.
                theta, state = new_theta, new_state
                path[k + 1] = np.asarray(theta)
                values[k + 1] = value
                done += 1
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(loss=f"{values[k + 1]:.6g}")
                if (k + 1) % checkpoint_every == 0:
                    save(k + 1)
            else:
                k = steps
                save(steps)
        except KeyboardInterrupt:
            if bar is not None:
                bar.close()
            last = int(np.flatnonzero(np.isfinite(values))[-1])
            save(last)
            raise OptimisationInterrupted(last, checkpoint) from None
        if bar is not None:
            bar.close()
        n = k if stop_after is not None and k < steps else steps
        return OptimisationResult(
            theta=jnp.asarray(theta),
            value=jnp.asarray(values[n]),
            path=jnp.asarray(path[: n + 1]),
            values=jnp.asarray(values[: n + 1]),
            steps=n,
            resumed_from=start,
        )


__all__ = [
    "CheckpointError",
    "LogObjective",
    "OptimisationInterrupted",
    "OptimisationResult",
    "make_optimiser",
    "optimise",
]
