"""Vectorised parameter studies: one jitted, vmapped computation over a grid,
a list of points or a Latin-hypercube sample, chunked and sharded.

A *scenario* is a dict pytree, any subset of
`{"design": GyroPendulum, "spectrum": MixedSpectrum, "motion": AbstractMotion,
"earth": Earth}`. An *axis* is a dotted path to one scalar field of it
(`"design.z_M"`, `"spectrum.bands.roll.rms"`, `"motion.lat_deg"`,
`"motion.carrier.speed"`) with a 1-D array of values. A *metric* maps one
scenario to a dict of scalars; `run_study` lifts it over all points with
`jax.vmap`, `jax.jit` and a device mesh, and returns an `xarray.Dataset`.

The physics is written once, for one scenario (STYLE.md: batch at the edge);
this module is the one place where it is batched.
"""

import math
import os
from collections.abc import Callable, Mapping, Sequence

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from .._x64 import ensure_x64
from ..carrier._earth import Earth
from ..gyro._closed_forms import modes
from ..gyro._design import GyroPendulum
from ..gyro._linear import simulate_linear
from ._objectives import DEFAULT_HORIZON, band_mean_squares

# --------------------------------------------------------------------------
# Metrics
# --------------------------------------------------------------------------


class Metric:
    """A named metric: a function of one scenario returning a dict of scalars.

    **Arguments:**

    - `fn`: `scenario -> dict[str, Scalar]`, written for ONE scenario (no batch
        axis) and traceable (no Python control flow on values). It may return a
        boolean scalar under the key `"failed"`: the point is then marked failed
        and its values set to NaN.
    - `name`: a label for messages and the dataset's attributes.
    - `units`: the unit of every output [str], or a dict output -> unit.
    - `requires`: scenario keys the metric reads (checked before work starts).
    - `description`: one line, stored as each output's `long_name` prefix.

    A plain callable is accepted wherever a `Metric` is; it is wrapped with no
    units. Metrics are compared by identity: reuse one object to reuse its
    compiled computation.
    """

    def __init__(
        self,
        fn: Callable[[dict], dict],
        *,
        name: str | None = None,
        units: str | Mapping[str, str] = "",
        requires: Sequence[str] = (),
        description: str = "",
    ):
        if not callable(fn):
            raise ValueError(f"`fn` must be callable, got {fn!r}.")
        self.fn = fn
        self.name = name or getattr(fn, "__name__", "metric")
        self.units = units
        self.requires = tuple(requires)
        self.description = description

    def __call__(self, scenario: dict) -> dict:
        return self.fn(scenario)

    def unit_of(self, output: str) -> str:
        if isinstance(self.units, str):
            return self.units
        return self.units.get(output, "")

    def __repr__(self) -> str:
        return f"Metric({self.name!r})"


def _earth_of(scenario: dict) -> Earth:
    """The scenario's Earth: the motion's own if there is a motion, else
    `scenario["earth"]`, else the default `Earth()`."""
    if "motion" in scenario:
        return scenario["motion"].earth
    return scenario.get("earth") or Earth()


def _stable_or_fallback(design: GyroPendulum, ok) -> GyroPendulum:
    """`design` where `ok`, else a cheap stable stand-in (a Schuler-tuned body
    pendulum, the slowest design there is), so that a batched solver never
    integrates an unstable or invalid point; those points are masked anyway."""
    # m = 1 kg, A = C = 1e-3 kg m^2, z_M = A/(m R), H0 = 0: T = 84.4 min.
    stand_in = (1.0, 1e-3, 1e-3, 1e-3 / 6.371e6, 0.0)
    fields = lambda d: (d.m, d.A, d.C, d.z_M, d.H0)
    return eqx.tree_at(
        fields,
        design,
        tuple(
            jnp.where(ok, x, y) for x, y in zip(fields(design), stand_in, strict=True)
        ),
    )


def acceleration_deviation(
    n: int = 32, horizon: float | None = DEFAULT_HORIZON
) -> Metric:
    """Frequency-domain metric: RMS acceleration-induced deviation under the
    scenario's spectrum, per band and in total (Magnus (1966), the
    acceleration terms of (24)), from `band_mean_squares`: the mean square over
    an exponential memory of `horizon` $T$ from the quasi-steady start, with the
    free nutation and precession that the forcing excites.

    **Arguments:**

    - `n`: Gauss-Legendre nodes per quadrature panel (static).
    - `horizon`: $T$ [s] (default 4 h, as `FrequencyObjective`), or `None` for
        the stationary variance $\\int |G_{acc}|^2 S\\,dW$
        (`band_acceleration_variances`).

    **Returns:** a `Metric` with outputs `acc_rms_<band>` for each band and
    `acc_rms` (root of the summed mean squares) [rad]; failed where the design
    is unstable. Needs `design` and `spectrum`.

    The model is undamped, so a natural frequency inside a band makes the
    stationary variance infinite: `horizon=None` then returns a large,
    node-dependent number (speckle in a map over $(z_M, H_0)$). The finite
    memory keeps every stable design finite and smooth: the resonance peaks,
    of width $\\sim 1/T$, are resolved on nodes graded towards the design's
    poles, wherever they fall.
    """

    if horizon is not None and not (math.isfinite(horizon) and horizon > 0):
        raise ValueError(
            f"`horizon` must be > 0 s and finite, or None; got {horizon!r}."
        )

    def fn(s):
        design, earth = s["design"], _earth_of(s)
        var = band_mean_squares(design, s["spectrum"], earth, horizon=horizon, n=n)
        out = {f"acc_rms_{k}": jnp.sqrt(v) for k, v in var.items()}
        out["acc_rms"] = jnp.sqrt(sum(var.values(), jnp.zeros(())))
        out["failed"] = ~modes(design, earth).stable
        return out

    memory = "stationary" if horizon is None else f"{horizon / 3600:g} h memory"
    return Metric(
        fn,
        name="acceleration_deviation",
        units="rad",
        requires=("design", "spectrum"),
        description=f"RMS acceleration-induced deviation (frequency domain, {memory})",
    )


def velocity_error(t0: float = 0.0) -> Metric:
    """The velocity (Earth-rate and speed) error of Magnus (1966) (24),
    $|iH_0 v/(Rk)|$, at the start `t0` [s] of the motion: the modulus of the
    `quasi_steady_state` deviation, with $v$ the inertial horizontal velocity.

    **Returns:** a `Metric` with output `velocity_error` [rad]; failed where the
    design is unstable or $k = 0$. Needs `design` and `motion`.
    """

    def fn(s):
        design, motion = s["design"], s["motion"]
        md = modes(design, motion.earth)
        t = jnp.asarray(t0, dtype=float)
        # |d0| of quasi_steady_state, d0 = i H0 v/(R k): its modulus needs only
        # the horizontal part of the inertial v, not the transported frame.
        v, n = motion.velocity(t), motion.n(t)
        v_h = jnp.linalg.norm(v - (v @ n) * n)
        err = jnp.abs(design.H0 / (motion.earth.R * md.k)) * v_h
        return {"velocity_error": err, "failed": ~md.stable | (md.k == 0)}

    return Metric(
        fn,
        name="velocity_error",
        units="rad",
        requires=("design", "motion"),
        description="velocity (Earth-rate and speed) error |i H0 v/(R k)|",
    )


def linear_time_domain(
    t1: float = 10.0,
    *,
    t0: float = 0.0,
    n_save: int = 101,
    rtol: float = 1e-8,
    atol: float = 1e-12,
    max_steps: int = 100_000,
) -> Metric:
    """Time-domain metric with the linear model (17) (`simulate_linear`, diffrax
    Tsit5, `throw=False`): peak and RMS of the acceleration-induced deviation
    (`LinearSolution.acceleration_term`) over `n_save` equally spaced times in
    [`t0`, `t1`] [s], starting from the quasi-steady state.

    **Returns:** a `Metric` with outputs `acc_peak`, `acc_rms_t` [rad]; failed
    where the solver failed (`sol.result`, e.g. `max_steps`) or the design is
    unstable. Needs `design` and `motion`.
    """

    def fn(s):
        design, motion = s["design"], s["motion"]
        ok = modes(design, motion.earth).stable
        sol = simulate_linear(
            _stable_or_fallback(design, ok),
            motion,
            t0,
            t1,
            saveat=diffrax.SaveAt(ts=jnp.linspace(t0, t1, n_save)),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            max_steps=max_steps,
            throw=False,
        )
        a = jnp.abs(sol.acceleration_term)
        return {
            "acc_peak": jnp.max(a),
            "acc_rms_t": jnp.sqrt(jnp.mean(a**2)),
            "failed": ~ok | (sol.result != diffrax.RESULTS.successful),
        }

    return Metric(
        fn,
        name="linear_time_domain",
        units="rad",
        requires=("design", "motion"),
        description=f"acceleration-induced deviation, linear (17), {t0}..{t1} s",
    )


def nonlinear_time_domain(
    t1: float = 10.0,
    *,
    t0: float = 0.0,
    n_save: int = 101,
    rtol: float = 1e-8,
    atol: float = 1e-11,
    max_steps: int = 100_000,
) -> Metric:
    """Time-domain metric with the nonlinear model (8) (`simulate_nonlinear`,
    the `FastGyro` solver, `throw=False`): peak and RMS of the angle between
    indicated and true vertical over `n_save` times in [`t0`, `t1`] [s],
    started on the vertical.

    **Returns:** a `Metric` with outputs `nl_peak`, `nl_rms` [rad]; failed
    where `sol.result` is not successful (solver failure, unstable design,
    deviation bound exceeded). Needs `design` and `motion`.
    """
    from ..gyro._nonlinear import NonlinearResults, simulate_nonlinear

    def fn(s):
        design, motion = s["design"], s["motion"]
        ok = modes(design, motion.earth).stable
        sol = simulate_nonlinear(
            _stable_or_fallback(design, ok),
            motion,
            t0,
            t1,
            saveat=diffrax.SaveAt(ts=jnp.linspace(t0, t1, n_save)),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            max_steps=max_steps,
            throw=False,
        )
        a = sol.deviation_angle
        return {
            "nl_peak": jnp.max(a),
            "nl_rms": jnp.sqrt(jnp.mean(a**2)),
            "failed": ~ok | (sol.result != NonlinearResults.successful),
        }

    return Metric(
        fn,
        name="nonlinear_time_domain",
        units="rad",
        requires=("design", "motion"),
        description=f"deviation angle, nonlinear (8), {t0}..{t1} s",
    )


# --------------------------------------------------------------------------
# Axes: paths into the scenario
# --------------------------------------------------------------------------

# Units of the scalar fields an axis may name, by (class, field).
_UNITS = {
    ("GyroPendulum", "m"): "kg",
    ("GyroPendulum", "A"): "kg m^2",
    ("GyroPendulum", "C"): "kg m^2",
    ("GyroPendulum", "z_M"): "m",
    ("GyroPendulum", "H0"): "kg m^2/s",
    ("Earth", "R"): "m",
    ("Earth", "g"): "m/s^2",
    ("Earth", "Omega"): "rad/s",
    ("*", "lat_deg"): "deg",
    ("*", "lon_deg"): "deg",
    ("*", "heading_deg"): "deg",
    ("*", "speed"): "m/s",
    ("*", "rms"): "m/s^2",
    ("*", "period"): "s",
    ("*", "peak_period"): "s",
    ("*", "width"): "1",
    ("*", "gamma"): "1",
    ("*", "asymmetry"): "1",
}

# Allowed ranges of fields outside the design (whose own constructor is used),
# as (low, high, low inclusive, high inclusive), mirroring the constructors.
_BOUNDS = {
    ("Earth", "R"): (0.0, math.inf, False, True),
    ("Earth", "g"): (0.0, math.inf, False, True),
    ("*", "lat_deg"): (-90.0, 90.0, True, True),
    ("*", "speed"): (0.0, math.inf, True, True),
    ("*", "rms"): (0.0, math.inf, True, True),
    ("*", "period"): (0.0, math.inf, False, True),
    ("*", "peak_period"): (0.0, math.inf, False, True),
    ("*", "width"): (0.0, math.inf, False, True),
    ("*", "gamma"): (1.0, math.inf, True, True),
    ("*", "asymmetry"): (-1.0, 1.0, True, True),
}


def _lookup(table, owner, field):
    return table.get((type(owner).__name__, field), table.get(("*", field)))


def _step(node, part):
    """One step of a dotted path: a dict key, a tuple index or an attribute.
    Properties are refused: `tree_at` can only replace stored fields."""
    if isinstance(node, Mapping):
        return node[part]
    if isinstance(node, (tuple, list)):
        return node[int(part)]
    if isinstance(node, eqx.Module):
        names = [f for f in type(node).__dataclass_fields__]
        if part not in names:
            raise KeyError(part)
        return getattr(node, part)
    raise KeyError(part)


def _fields_of(node) -> list[str]:
    if isinstance(node, Mapping):
        return [str(k) for k in node]
    if isinstance(node, (tuple, list)):
        return [str(i) for i in range(len(node))]
    if isinstance(node, eqx.Module):
        return list(type(node).__dataclass_fields__)
    return []


def _resolve(scenario: dict, path: str):
    """(owner, field, leaf) of a dotted path, or a ValueError naming it."""
    if not isinstance(path, str) or not path:
        raise ValueError(f"axis names must be dotted paths (str), got {path!r}.")
    parts = path.split(".")
    node, owner = scenario, None
    for i, part in enumerate(parts):
        try:
            owner, node = node, _step(node, part)
        except (KeyError, IndexError, ValueError, TypeError):
            where = ".".join(parts[:i]) or "the scenario"
            raise ValueError(
                f"axis `{path}` names no field: `{where}` has no `{part}`; its "
                f"fields are {_fields_of(node)}."
            ) from None
    if not (isinstance(node, jax.Array) and node.shape == ()):
        raise ValueError(
            f"axis `{path}` must name a scalar array field; it names {node!r}."
        )
    if not jnp.issubdtype(node.dtype, jnp.floating):
        raise ValueError(f"axis `{path}` names a {node.dtype} field, not a real one.")
    return owner, parts[-1], node


def _getter(path: str):
    parts = path.split(".")

    def get(s):
        for part in parts:
            s = _step(s, part)
        return s

    return get


def _set_point(scenario: dict, paths: tuple[str, ...], row) -> dict:
    """The scenario with the fields at `paths` replaced by `row` (one value
    each). `tree_at` bypasses constructors: values are validated up front."""
    getters = [_getter(p) for p in paths]
    return eqx.tree_at(
        lambda s: tuple(g(s) for g in getters),
        scenario,
        tuple(row[i] for i in range(len(paths))),
    )


def _check_values(scenario: dict, path: str, values: np.ndarray) -> None:
    """Validate an axis's values before any work: the design's own constructor
    (`replace`) for design fields, the constructors' ranges for the rest."""
    owner, field, _ = _resolve(scenario, path)
    if isinstance(owner, GyroPendulum):
        # Each field's allowed set is an interval: its ends decide.
        for v in (values.min(), values.max()):
            try:
                owner.replace(**{field: float(v)})
            except ValueError as err:
                raise ValueError(
                    f"axis `{path}`: value {v:g} not allowed: {err}"
                ) from None
        return
    bounds = _lookup(_BOUNDS, owner, field)
    if bounds is None:
        return
    lo, hi, lo_in, hi_in = bounds
    ok = (values >= lo if lo_in else values > lo) & (
        values <= hi if hi_in else values < hi
    )
    if not np.all(ok):
        bad = values[~ok][0]
        rng = f"{'[' if lo_in else '('}{lo:g}, {hi:g}{']' if hi_in else ')'}"
        unit = _lookup(_UNITS, owner, field) or ""
        raise ValueError(
            f"axis `{path}`: value {bad:g} is outside the allowed range {rng} {unit}."
        )


def _design_valid(scenario: dict):
    """Traced validity of a design built by `tree_at` when several of m, A, C
    vary together (each axis alone was checked eagerly)."""
    d = scenario.get("design")
    if d is None:
        return jnp.asarray(True)
    finite = jnp.isfinite(d.m) & jnp.isfinite(d.A) & jnp.isfinite(d.C)
    return finite & (d.m > 0) & (d.A > 0) & (d.C >= 0) & (d.C <= 2 * d.A)


# --------------------------------------------------------------------------
# The batched computation
# --------------------------------------------------------------------------


def _evaluate_one(metrics, paths, scenario, row):
    s = _set_point(scenario, paths, row)
    values, failed = {}, ~_design_valid(s)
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
    dyn, static = eqx.partition(scenario, eqx.is_array)

    def local(dyn, rows):
        s = eqx.combine(dyn, static)
        return jax.vmap(lambda r: _evaluate_one(metrics, paths, s, r))(rows)

    # shard_map, not sharding propagation: every device runs the same program
    # on its own `chunk_size` points whatever the number of devices, so the
    # results are identical, bit for bit, on 1 or N devices (propagation was
    # free to gather the chunk and vectorise it differently).
    out = jax.shard_map(
        local,
        mesh=mesh,
        in_specs=(P(), P("points")),
        out_specs=P("points"),
        check_vma=False,
    )(dyn, rows)
    # Gather to every device (and every host, under jax.distributed), so each
    # process can read the whole chunk back.
    return jax.lax.with_sharding_constraint(out, NamedSharding(mesh, P()))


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


# --------------------------------------------------------------------------
# Points
# --------------------------------------------------------------------------


def _as_axis(path, values) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"axis `{path}` must be a 1-D array of numbers.") from None
    if arr.ndim != 1:
        raise ValueError(f"axis `{path}` must be 1-D, got shape {arr.shape}.")
    if arr.size == 0:
        raise ValueError(f"axis `{path}` is empty: give at least one value.")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr))[:5].tolist()
        raise ValueError(f"axis `{path}` has non-finite values at indices {bad}.")
    return arr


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


def _mesh(devices) -> Mesh:
    if devices is None:
        devs = jax.devices()
    elif isinstance(devices, int):
        all_devs = jax.devices()
        if not 1 <= devices <= len(all_devs):
            raise ValueError(
                f"`devices` = {devices}, but {len(all_devs)} device(s) are available."
            )
        devs = all_devs[:devices]
    else:
        devs = list(devices)
        if not devs:
            raise ValueError("`devices` is empty.")
    return Mesh(np.asarray(devs), ("points",))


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

    - `metrics`: a `Metric` (e.g. `acceleration_deviation()`,
        `velocity_error()`, `linear_time_domain()`, `nonlinear_time_domain()`),
        a plain callable `scenario -> dict of scalars`, or a sequence of them.
    - `base`: the base scenario, a dict with any of `"design"`
        (`GyroPendulum`), `"spectrum"`, `"motion"`, `"earth"`. With a motion
        the metrics use the motion's Earth (vary `motion.earth.g`, not
        `earth.g`), so giving both is refused.
    - `axes`: dict dotted path -> 1-D values in the field's unit, e.g.
        `{"design.z_M": z [m], "design.H0": h [kg m^2/s]}`. Values are checked
        before work starts (finite, in the field's allowed range).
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
    - `units`: units for axes the built-in table does not know.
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
    values = {p: _as_axis(p, axes[p]) for p in paths}
    units = dict(units or {})
    for p in paths:
        _check_values(base, p, values[p])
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

    mesh = _mesh(devices)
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

    row_sharding = NamedSharding(mesh, P("points", None))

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
        owner, field, _ = _resolve(base, p)
        return units.get(p, _lookup(_UNITS, owner, field) or "")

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
        coords["point"] = ("point", np.arange(n_points))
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
        out.append(m if isinstance(m, Metric) else Metric(m))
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


__all__ = [
    "Metric",
    "acceleration_deviation",
    "linear_time_domain",
    "nonlinear_time_domain",
    "run_study",
    "velocity_error",
]
