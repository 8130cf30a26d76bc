"""Vectorised parameter studies: one jitted, vmapped computation over a grid,
a list of points or a Latin-hypercube sample, chunked and sharded.

A *scenario* is a dict pytree, any subset of
`{"design": GyroPendulum, "spectrum": MixedSpectrum, "motion": AbstractMotion,
"earth": Earth}`. An *axis* is a dotted path to one scalar field of it
(`"design.z_M"`, `"spectrum.bands.roll.rms"`, `"motion.lat_deg"`,
`"motion.carrier.speed"`) with a 1-D array of values. A *metric* (`Metric`)
maps one scenario to a dict of scalars; `run_study` lifts it over all points
with `jax.vmap`, `jax.jit` and a device mesh, and returns an `xarray.Dataset`.

The physics is written once, for one scenario (STYLE.md: batch at the edge);
this module is the one place where it is batched.
"""

import math
import os
from collections.abc import Mapping

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P

from .._sharding import POINTS, map_over_points, points_mesh
from .._x64 import ensure_x64
from ._axes import as_axis, check_values, points_valid, set_point, unit_label
from ._metrics import Metric

# --------------------------------------------------------------------------
# The batched computation
# --------------------------------------------------------------------------


def _evaluate_one(metrics, paths, scenario, row):
    s = set_point(scenario, paths, row)
    values, failed = {}, ~points_valid(s, paths)
    for metric in metrics:
        out = dict(metric(s))
        if "failed" in out:
            failed = failed | jnp.asarray(out.pop("failed"), dtype=bool)
        for k, v in out.items():
            v = jnp.asarray(v, dtype=jnp.float64)
            failed = failed | ~jnp.isfinite(v)
            values[k] = v
    values = {k: jnp.where(failed, jnp.nan, v) for k, v in values.items()}
    return values, failed


def _evaluate_chunk(metrics, paths, mesh, scenario, rows):
    # Each device evaluates its own `chunk_size` points (`_sharding.py`: the
    # same numbers on 1 or N devices).
    def local(s, rows):
        return jax.vmap(lambda r: _evaluate_one(metrics, paths, s, r))(rows)

    return map_over_points(local, scenario, rows, mesh)


_evaluate_chunk_jit = eqx.filter_jit(_evaluate_chunk)
_COMPILED: dict = {}


def _compiled_chunk(metrics, paths, mesh, scenario, rows):
    """The compiled chunk function, cached across studies with the same
    metrics (by identity), paths, scenario structure and chunk sharding."""
    dyn, static = eqx.partition(scenario, eqx.is_array)
    leaves, treedef = jax.tree_util.tree_flatten(dyn)
    key = (
        tuple(id(m) for m in metrics),
        paths,
        treedef,
        jax.tree_util.tree_structure(static),
        tuple(jax.tree_util.tree_leaves(static)),
        tuple((x.shape, x.dtype) for x in leaves),
        rows.shape,
        rows.sharding,
    )
    hit = _COMPILED.get(key)
    if hit is None:
        compiled = _evaluate_chunk_jit.lower(
            metrics, paths, mesh, scenario, rows
        ).compile()
        if len(_COMPILED) > 64:
            _COMPILED.clear()
        # Keep the metrics alive with the entry, so their ids stay theirs.
        hit = _COMPILED[key] = (compiled, metrics)
    return hit[0]


def _memory_of(compiled) -> int | None:
    """Bytes one chunk needs on a device (arguments, outputs, temporaries)."""
    try:
        st = compiled.compiled.memory_analysis()
        return int(
            st.argument_size_in_bytes + st.output_size_in_bytes + st.temp_size_in_bytes
        )
    except Exception:  # not every backend reports it
        return None


def _default_max_memory() -> int:
    """Half of the physical memory of this host [bytes]."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2
    except (ValueError, OSError, AttributeError):
        return 8 * 2**30


def _lhs(key, n: int, lows: np.ndarray, highs: np.ndarray) -> np.ndarray:
    """A Latin-hypercube sample: n points, one in each of n equal strata per
    dimension, strata randomly paired across dimensions (reproducible)."""
    d = lows.shape[0]
    k_perm, k_u = jax.random.split(key)
    perms = jax.vmap(lambda k: jax.random.permutation(k, n))(
        jax.random.split(k_perm, d)
    )
    u = jax.random.uniform(k_u, (d, n), dtype=jnp.float64)
    x = (np.asarray(perms).astype(np.float64) + np.asarray(u)) / n
    return (lows[:, None] + x * (highs - lows)[:, None]).T


# --------------------------------------------------------------------------
# The study
# --------------------------------------------------------------------------


def run_study(
    metrics,
    base: dict,
    axes: Mapping[str, object],
    *,
    mode: str = "grid",
    n_samples: int | None = None,
    key=None,
    chunk_size: int = 256,
    progress: bool = True,
    devices=None,
    units: Mapping[str, str] | None = None,
    max_memory: int | None = None,
):
    """Evaluate metrics over a parameter study in one vmapped, jitted, sharded
    computation, chunk by chunk, and return a labelled `xarray.Dataset`.

    **Arguments:**

    - `metrics`: a `Metric` (e.g. `frequency_domain()`, `objective_metric()`,
        `velocity_error()`, `linear_time_domain()`, `nonlinear_time_domain()`),
        a plain callable `scenario -> dict of scalars`, or a sequence of them.
    - `base`: the base scenario, a dict with any of `"design"`
        (`GyroPendulum`), `"spectrum"`, `"motion"`, `"earth"`. With a motion
        the metrics use the motion's Earth (vary `motion.earth.g`, not
        `earth.g`), so giving both is refused.
    - `axes`: dict dotted path -> 1-D values in the field's unit, e.g.
        `{"design.z_M": z [m], "design.H0": h [kg m^2/s]}`. Values are checked
        before work starts (finite, in the allowed range that the field's
        class states, `constraints_of`); a point where axes combine to break
        a constraint is marked failed.
    - `mode`: `"grid"` (the outer product of the axes; dims named after them),
        `"points"` (equal-length axes, point i takes element i of each; dim
        `point`), or `"lhs"` (a Latin-hypercube sample of `n_samples` points
        in the box [min, max] of each axis; dim `point`).
    - `n_samples`, `key`: for `"lhs"`: the sample size and a `jax.random` key
        (default `jax.random.key(0)`).
    - `chunk_size`: points per DEVICE per step; memory is bounded by one
        chunk. Each device always runs the same chunk shape, so results are
        identical, point for point, on 1 or N devices.
    - `progress`: show a tqdm bar (stderr).
    - `devices`: `None` (all of `jax.devices()`, which under
        `jax.distributed` spans every host), a number of them, or a list.
    - `units`: units of axes, for fields whose class states none
        (`constraints_of`).
    - `max_memory`: refuse studies whose chunk (per device) or whole result
        would need more bytes than this (default: half the host's memory).

    **Returns:** an `xarray.Dataset` with one float64 variable per metric
    output (NaN where failed), a boolean `failed` (solver failure, unstable or
    invalid design, non-finite output), axis coordinates with `units`, and
    attributes `study_mode`, `n_devices`, `chunk_size`, `metrics`.

    **Scale-out.** Each chunk is laid out over a 1-D `jax.sharding.Mesh` of
    the devices (`NamedSharding(mesh, P("points"))`); the user code does not
    change. For several hosts, start every process with
    `jax.distributed.initialize(coordinator_address, num_processes,
    process_id)` (or no arguments on a managed cluster such as Slurm) before
    any other JAX call, then call `run_study` with the same arguments in every
    process: each builds the same points, computes its devices' share, and
    receives the whole result; write the file from process 0 only
    (`jax.process_index() == 0`).
    """
    ensure_x64()
    import xarray as xr
    from tqdm.auto import tqdm

    metrics = _as_metrics(metrics)
    base = _check_base(base, metrics)
    if not isinstance(axes, Mapping) or not axes:
        raise ValueError("`axes` must be a non-empty dict of dotted path -> values.")
    paths = tuple(axes)
    values = {p: as_axis(p, axes[p]) for p in paths}
    units = dict(units or {})
    for p in paths:
        check_values(base, p, values[p])
    if not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise ValueError(
            f"`chunk_size` must be a positive integer, got {chunk_size!r}."
        )

    # The points, as a function chunk index range -> rows (never all at once).
    if mode == "grid":
        shape = tuple(values[p].size for p in paths)
        n_points = math.prod(shape)

        def rows_of(lo, hi):
            idx = np.unravel_index(np.arange(lo, hi), shape)
            return np.stack([values[p][i] for p, i in zip(paths, idx, strict=True)], 1)

    elif mode in ("points", "lhs"):
        if mode == "points":
            sizes = {values[p].size for p in paths}
            if len(sizes) != 1:
                lens = {p: values[p].size for p in paths}
                raise ValueError(f"mode='points' needs equal-length axes, got {lens}.")
            table = np.stack([values[p] for p in paths], 1)
        else:
            if not isinstance(n_samples, (int, np.integer)) or n_samples < 1:
                raise ValueError(
                    f"mode='lhs' needs `n_samples`, a positive integer; got {n_samples!r}."
                )
            key = jax.random.key(0) if key is None else key
            lows = np.array([values[p].min() for p in paths])
            highs = np.array([values[p].max() for p in paths])
            table = _lhs(key, int(n_samples), lows, highs)
        n_points = table.shape[0]

        def rows_of(lo, hi):
            return table[lo:hi]

    else:
        raise ValueError(f"`mode` must be 'grid', 'points' or 'lhs', got {mode!r}.")

    mesh = points_mesh(devices)
    n_dev = mesh.devices.size
    per_device = int(min(chunk_size, -(-n_points // n_dev)))
    step = per_device * n_dev
    n_chunks = -(-n_points // step)
    max_memory = _default_max_memory() if max_memory is None else int(max_memory)

    def too_large(n_outputs):
        need = n_points * (n_outputs * 8 + 1)
        if need > max_memory:
            raise ValueError(
                f"the study has {n_points:,} points whose results need "
                f"{need / 2**30:.3g} GiB, more than `max_memory` = "
                f"{max_memory / 2**30:.3g} GiB: use fewer points (or mode='lhs')."
            )

    too_large(1)  # before tracing anything
    # Output names, from an abstract evaluation (no work, no compilation).
    metric_of = {}
    for m in metrics:
        for k in jax.eval_shape(m, base):
            if k == "failed":
                continue
            if k in metric_of:
                raise ValueError(
                    f"metrics `{metric_of[k].name}` and `{m.name}` both give `{k}`."
                )
            metric_of[k] = m
    names = list(metric_of)
    too_large(len(names))

    row_sharding = NamedSharding(mesh, P(POINTS, None))

    def put(rows):
        # Pad to the full chunk with copies of its first point (valid, so no
        # spurious failures), then lay it out across the mesh; every process
        # holds the same rows, so this works across hosts too.
        pad = step - rows.shape[0]
        if pad:
            rows = np.concatenate([rows, np.repeat(rows[:1], pad, 0)])
        return jax.make_array_from_callback(rows.shape, row_sharding, lambda i: rows[i])

    first = put(rows_of(0, min(step, n_points)))
    compiled = _compiled_chunk(metrics, paths, mesh, base, first)
    need = _memory_of(compiled)
    if need is not None and need > max_memory:
        raise ValueError(
            f"one chunk of {per_device} points per device needs {need / 2**30:.3g} "
            f"GiB, more than `max_memory` = {max_memory / 2**30:.3g} GiB: lower "
            "`chunk_size`."
        )

    out = {k: np.empty(n_points) for k in names}
    failed = np.empty(n_points, dtype=bool)
    bar = tqdm(total=n_points, unit="pt", desc="study", disable=not progress)
    pending = None
    try:
        for c in range(n_chunks):
            lo, hi = c * step, min((c + 1) * step, n_points)
            arr = first if c == 0 else put(rows_of(lo, hi))
            res = compiled(metrics, paths, mesh, base, arr)  # async dispatch
            if pending is not None:
                _collect(pending, out, failed, bar)
            pending = (res, lo, hi)
        if pending is not None:
            _collect(pending, out, failed, bar)
    finally:
        bar.close()

    def label(p):
        return unit_label(base, p, units)

    if mode == "grid":
        dims = paths
        coords = {p: (p, values[p], {"units": label(p), "long_name": p}) for p in paths}
        reshape = shape
    else:
        dims = ("point",)
        coords = {
            p: ("point", table[:, i], {"units": label(p), "long_name": p})
            for i, p in enumerate(paths)
        }
        coords["point"] = ("point", np.arange(n_points), {})
        reshape = (n_points,)
    data = {}
    for k in names:
        m = metric_of[k]
        attrs = {"units": m.unit_of(k), "long_name": k}
        if m.description:
            attrs["description"] = m.description
        data[k] = (dims, out[k].reshape(reshape), attrs)
    data["failed"] = (
        dims,
        failed.reshape(reshape),
        {"long_name": "point failed (solver, unstable or invalid design, non-finite)"},
    )
    return xr.Dataset(
        data,
        coords=coords,
        attrs={
            "study_mode": mode,
            "n_points": int(n_points),
            "n_failed": int(failed.sum()),
            "n_devices": int(n_dev),
            "chunk_size": int(per_device),
            "chunk_bytes": -1 if need is None else int(need),
            "metrics": ", ".join(m.name for m in metrics),
            "created_by": "schuler_jax.run_study",
        },
    )


def _collect(pending, out, failed, bar):
    (vals, fl), lo, hi = pending
    n = hi - lo
    for k, v in vals.items():
        out[k][lo:hi] = np.asarray(v)[:n]
    failed[lo:hi] = np.asarray(fl)[:n]
    bar.update(n)


def _as_metrics(metrics) -> tuple[Metric, ...]:
    if isinstance(metrics, Metric) or callable(metrics):
        metrics = (metrics,)
    try:
        metrics = tuple(metrics)
    except TypeError:
        raise ValueError(
            f"`metrics` must be a Metric or a list of them, got {metrics!r}."
        ) from None
    if not metrics:
        raise ValueError("`metrics` is empty: give at least one metric.")
    out = []
    for m in metrics:
        if not callable(m):
            raise ValueError(f"`metrics` holds {m!r}, which is not callable.")
        out.append(m if isinstance(m, Metric) else Metric(m))  # pyright: ignore[reportArgumentType]  # any callable scenario -> dict is a metric
    return tuple(out)


def _check_base(base, metrics) -> dict:
    allowed = ("design", "spectrum", "motion", "earth")
    if not isinstance(base, Mapping) or not base:
        raise ValueError(f"`base` must be a non-empty dict with keys among {allowed}.")
    extra = [k for k in base if k not in allowed]
    if extra:
        raise ValueError(f"`base` has unknown keys {extra}; allowed are {allowed}.")
    if "motion" in base and "earth" in base:
        raise ValueError(
            "`base` gives both `earth` and `motion`: the motion carries its own "
            "Earth (`motion.earth`); drop `earth` and vary `motion.earth.*`."
        )
    for m in metrics:
        missing = [k for k in m.requires if k not in base]
        if missing:
            raise ValueError(f"metric `{m.name}` needs `base[{missing[0]!r}]`.")
    return dict(base)


__all__ = ["run_study"]
