"""Metrics of a parameter study: functions of ONE scenario that return a dict
of scalars, with their units (`run_study` batches them).

A *scenario* is a dict pytree, any subset of
`{"design": GyroPendulum, "spectrum": MixedSpectrum, "motion": AbstractMotion,
"earth": Earth}`. The built-in metrics measure the acceleration-induced
deviation three ways (the frequency domain of (17), and (17) and (8) in the
time domain), the velocity error of (24), or any `AbstractObjective`.
"""

import math
from collections.abc import Callable, Mapping, Sequence

import diffrax
import equinox as eqx
import jax.numpy as jnp

from .._constants import R_EARTH
from ..carrier import Earth
from ..gyro import (
    DEFAULT_HORIZON,
    GyroPendulum,
    NonlinearResults,
    horizon_mean_squares,
    modes,
    quasi_steady_state,
    simulate_linear,
    simulate_nonlinear,
)
from ._base import AbstractObjective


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
    stand_in = (1.0, 1e-3, 1e-3, 1e-3 / R_EARTH, 0.0)
    fields = lambda d: (d.m, d.A, d.C, d.z_M, d.H0)
    return eqx.tree_at(
        fields,
        design,
        tuple(
            jnp.where(ok, x, y) for x, y in zip(fields(design), stand_in, strict=True)
        ),
    )


def frequency_domain(n: int = 32, horizon: float | None = DEFAULT_HORIZON) -> Metric:
    """Frequency-domain metric: RMS acceleration-induced deviation under the
    scenario's spectrum, per band and in total (Magnus (1966), the
    acceleration terms of (24)), from `horizon_mean_squares`: the mean square over
    an exponential memory of `horizon` $T$ from the quasi-steady start, with the
    free nutation and precession that the forcing excites.

    **Arguments:**

    - `n`: Gauss-Legendre nodes per quadrature panel (static).
    - `horizon`: $T$ [s] (default 4 h, as `FrequencyObjective`), or `None` for
        the stationary variance $\\int |G_{acc}|^2 S\\,dW$
        (`stationary_band_variances`).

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
        var = horizon_mean_squares(design, s["spectrum"], earth, horizon=horizon, n=n)
        out = {f"acc_rms_{k}": jnp.sqrt(v) for k, v in var.items()}
        out["acc_rms"] = jnp.sqrt(sum(var.values(), jnp.zeros(())))
        out["failed"] = ~modes(design, earth).stable
        return out

    memory = "stationary" if horizon is None else f"{horizon / 3600:g} h memory"
    return Metric(
        fn,
        name="frequency_domain",
        units="rad",
        requires=("design", "spectrum"),
        description=f"RMS acceleration-induced deviation (frequency domain, {memory})",
    )


# The name before `frequency_domain` (it reads like `acceleration_variance`).
acceleration_deviation = frequency_domain


def velocity_error(t0: float = 0.0) -> Metric:
    """The velocity (Earth-rate and speed) error of Magnus (1966) (24) at the
    start `t0` [s] of the motion: the modulus of the `quasi_steady_state`
    deviation, the one velocity term (`velocity_term`)
    $|i(1 - s)H_0v/(R(k - i\\kappa))|$ with the velocity corrector's gain $s$
    and the erection $\\kappa$ (physics.md 1b), $v$ the inertial horizontal
    velocity [m/s]; without either it is Magnus's $|iH_0v/(Rk)|$.

    **Returns:** a `Metric` with output `velocity_error` [rad]; failed where the
    design is unstable or $k - i\\kappa = 0$. Needs `design` and `motion`.
    """

    def fn(s):
        design, motion = s["design"], s["motion"]
        md = modes(design, motion.earth)
        d0, _ = quasi_steady_state(design, motion, jnp.asarray(t0, dtype=float))
        singular = (md.k == 0) & (design.erection == 0)
        return {"velocity_error": jnp.abs(d0), "failed": ~md.stable | singular}

    return Metric(
        fn,
        name="velocity_error",
        units="rad",
        requires=("design", "motion"),
        description="velocity (Earth-rate and speed) error |i(1-s) H0 v/(R(k-i kappa))|",
    )


def _simulate_one(simulate, t0, t1, n_save, rtol, atol, max_steps):
    """`scenario -> (solution, stable)`: `simulate` (`simulate_linear` or
    `simulate_nonlinear`) on the scenario's design and motion with a PID
    controller, `throw=False`, saved at `n_save` times in [`t0`, `t1`]; an
    unstable design is replaced by a stable stand-in (its point is masked)."""

    def run(s):
        design, motion = s["design"], s["motion"]
        ok = modes(design, motion.earth).stable
        sol = simulate(
            _stable_or_fallback(design, ok),
            motion,
            t0,
            t1,
            saveat=diffrax.SaveAt(ts=jnp.linspace(t0, t1, n_save)),
            stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
            max_steps=max_steps,
            throw=False,
        )
        return sol, ok

    return run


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
    run = _simulate_one(simulate_linear, t0, t1, n_save, rtol, atol, max_steps)

    def fn(s):
        sol, ok = run(s)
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
    starting from the quasi-steady state (`nonlinear_quasi_steady_state`,
    the default of `simulate_nonlinear`: the axis deviated by the velocity
    term, no free nutation or precession).

    **Returns:** a `Metric` with outputs `nl_peak`, `nl_rms` [rad]; failed
    where `sol.result` is not successful (solver failure, unstable design,
    deviation bound exceeded). Needs `design` and `motion`.
    """
    run = _simulate_one(simulate_nonlinear, t0, t1, n_save, rtol, atol, max_steps)

    def fn(s):
        sol, ok = run(s)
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


def objective_metric(objective: AbstractObjective, name: str = "objective") -> Metric:
    """A design objective as a metric: $\\sqrt{J}$ and the root of each of its
    terms (`AbstractObjective.evaluate`), e.g. to map a `FrequencyObjective`
    over $(z_M, H_0)$ with `run_study`.

    **Arguments:**

    - `objective`: an `AbstractObjective` (`FrequencyObjective`,
        `TimeObjective`), evaluated on `scenario["design"]`; its own spectrum,
        scenarios and Earth are used, not the scenario's.
    - `name`: the prefix of the outputs and the metric's label.

    **Returns:** a `Metric` with outputs `<name>_rms` ($\\sqrt{J}$) and
    `<name>_rms_<term>` for each term [rad]; failed where the design is
    unstable on the scenario's Earth (`scenario["earth"]`, default `Earth()`)
    or a value is not finite. Needs `design`.
    """
    if not isinstance(objective, AbstractObjective):
        raise ValueError(
            f"`objective` must be an AbstractObjective, got {type(objective).__name__}."
        )

    def fn(s):
        design = s["design"]
        J, terms = objective.evaluate(design)
        out = {f"{name}_rms_{k}": jnp.sqrt(v) for k, v in terms.items()}
        out[f"{name}_rms"] = jnp.sqrt(J)
        out["failed"] = ~modes(design, _earth_of(s)).stable
        return out

    return Metric(
        fn,
        name=name,
        units="rad",
        requires=("design",),
        description=f"root of the design objective {type(objective).__name__}",
    )


__all__ = [
    "Metric",
    "acceleration_deviation",
    "frequency_domain",
    "linear_time_domain",
    "nonlinear_time_domain",
    "objective_metric",
    "velocity_error",
]
